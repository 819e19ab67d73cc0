"""Loading: any mesh file trimesh reads, to one triangle soup with its groups.

Pure I/O: no guessing of scale or orientation here (that is ``orient``).
Scenes are flattened in world coordinates; every geometry node (or OBJ group)
becomes a face group, which the analysis ignores unless ``--use-groups``.
One repair: faces wound against their neighbours are turned round
(``consistent_winding``); the lexer reads which way a face looks.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

import numpy as np

from .constants import LIMITS
from .errors import InputError
from .records import MeshInput, frozen_array

log = logging.getLogger(__name__)

# file suffix -> trimesh file_type; anything else is handed to trimesh as is
SUFFIXES = {
    ".obj": "obj", ".off": "off", ".stl": "stl", ".ply": "ply", ".glb": "glb",
    ".gltf": "gltf", ".dae": "dae", ".3mf": "3mf",
}

_UNIT_NAMES = {
    "mm": "mm", "millimeter": "mm", "millimeters": "mm", "millimetre": "mm",
    "cm": "cm", "centimeter": "cm", "centimeters": "cm",
    "m": "m", "meter": "m", "meters": "m", "metre": "m", "metres": "m",
    "in": "in", "inch": "in", "inches": "in",
}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _obj_declares_faces(path: Path) -> bool:
    """A cheap check that an OBJ has face lines, so garbage is not a 'scene'."""
    with path.open("rb") as fh:
        for raw in fh:
            if raw.startswith(b"f "):
                return True
    return False


def load_mesh(path: str | os.PathLike, *, max_faces: int = LIMITS.max_faces) -> MeshInput:
    """Read ``path`` into a MeshInput; InputError (exit 3) for anything unusable."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such file")
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not a mesh file")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"{p}: cannot be read ({exc.strerror})") from None
    if size == 0:
        raise InputError(f"{p}: the file is empty")
    suffix = p.suffix.lower()
    file_type = SUFFIXES.get(suffix)
    if file_type is None:
        raise InputError(
            f"{p}: unknown mesh format '{suffix or '(none)'}'; "
            f"use one of {', '.join(sorted(SUFFIXES))}"
        )
    if file_type == "obj" and not _obj_declares_faces(p):
        raise InputError(f"{p}: not a mesh: the OBJ file has no faces")

    import trimesh  # heavy; only when a model is really loaded

    try:
        with p.open("rb") as fh:
            kwargs = {"file_type": file_type, "process": False, "force": "scene"}
            if file_type == "obj":
                kwargs.update(split_groups=True, group_material=False)
            scene = trimesh.load(fh, **kwargs)
    except InputError:
        raise
    except Exception as exc:  # trimesh raises anything from IndexError to UnicodeError
        raise InputError(
            f"{p}: cannot be read as {file_type.upper()}: {type(exc).__name__}: "
            f"{str(exc).splitlines()[0][:160] if str(exc) else 'malformed data'}"
        ) from None

    vertices, faces, group_ids, names = _flatten(scene, p)
    if len(faces) == 0:
        raise InputError(f"{p}: contains no triangles (empty mesh or points only)")
    if len(faces) > max_faces:
        raise InputError(
            f"{p}: {len(faces):,} faces is over the limit of {max_faces:,}; "
            "decimate the model or raise limits.max_faces in the config"
        )
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise InputError(f"{p}: {bad} vertices have non-finite coordinates (NaN or infinity)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"{p}: faces refer to vertices that do not exist")
    used = vertices[np.unique(faces)]
    ext = used.max(0) - used.min(0)
    big = float(ext.max())
    if big <= 0.0 or not np.isfinite(big):
        raise InputError(f"{p}: degenerate: all vertices are at one point")
    if big < 1e-6 or big > 1e12:
        raise InputError(
            f"{p}: implausible size (largest extent {big:.3g} units); "
            "rescale the file or give --size-mm"
        )
    flat_axes = int((ext < 1e-4 * big).sum())
    if flat_axes >= 1:
        raise InputError(
            f"{p}: degenerate: the model is flat (extent {ext.min():.3g} against {big:.3g}); "
            "a piece of furniture needs three dimensions"
        )
    faces = consistent_winding(vertices, faces)
    units = _units_of(scene)
    log.debug("loaded %s: %d vertices, %d faces, %d groups, units %s",
              p, len(vertices), len(faces), len(names), units)
    return MeshInput(
        path=str(p), sha256=_sha256(p), file_format=file_type,
        vertices=frozen_array(vertices), faces=frozen_array(faces),
        units=units, group_ids=frozen_array(group_ids), group_names=tuple(names),
    )


def welded(vertices: np.ndarray) -> np.ndarray:
    """One index per vertex, shared by the vertices at one point (within a millionth of
    the model's size): a triangle soup's faces meet at the welded vertices."""
    big = float(np.ptp(vertices, axis=0).max())
    key = np.round(np.asarray(vertices) / (1e-6 * big)).astype(np.int64)
    _, weld = np.unique(key, axis=0, return_inverse=True)
    return weld.reshape(-1)


def consistent_winding(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``faces`` with each triangle wound as its neighbours are, and each closed piece
    wound outwards; the same array when nothing needs turning round.

    Downloaded meshes are often wound at random, face by face (exports of two-sided
    surfaces), or carry no shared vertex at all.  Vertices at one point are welded
    (within a millionth of the model's size) to find the neighbours across each edge
    two faces share; the turns that make every such pair run the edge opposite ways
    are spread over each connected piece.  A closed piece is then wound so that its
    volume is positive; an open one keeps the facing of most of its original area.
    A mesh with no pair at odds comes back as it is, even inside out as a whole
    (``lex.refine_box`` reads a part wound inside out)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    f = np.asarray(faces)
    wf = welded(vertices)[f]
    n = len(f)
    edges = np.concatenate([wf[:, [0, 1]], wf[:, [1, 2]], wf[:, [2, 0]]])
    face_of = np.tile(np.arange(n), 3)
    ok = edges[:, 0] != edges[:, 1]
    edges, face_of = edges[ok], face_of[ok]
    forward = edges[:, 0] < edges[:, 1]
    _, edge_id, uses = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True,
                                 return_counts=True)
    edge_id = edge_id.reshape(-1)
    shared = uses[edge_id] == 2
    order = np.argsort(edge_id[shared], kind="stable")
    pairs = face_of[shared][order].reshape(-1, 2)
    same_way = forward[shared][order].reshape(-1, 2)
    flip_pair = same_way[:, 0] == same_way[:, 1]  # both faces run the edge one way
    if not flip_pair.any():
        return faces
    pairs, first = np.unique(np.sort(pairs, axis=1), axis=0, return_index=True)
    flip_pair = flip_pair[first]
    pair_key = pairs[:, 0].astype(np.int64) * n + pairs[:, 1]  # sorted, as pairs are
    link = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                      shape=(n, n)).tocsr()
    pieces, piece_of = connected_components(link, directed=False)
    turn = np.zeros(n, dtype=bool)
    # one walk from the first face of each piece; a face turns as its parent did, and
    # once more where the two run their shared edge the same way
    for root in np.unique(piece_of, return_index=True)[1]:
        visit, pred = breadth_first_order(link, root, directed=False)
        rest = visit[1:]
        parent = pred[rest]
        at = np.searchsorted(pair_key, np.minimum(rest, parent) * n + np.maximum(rest, parent))
        parity = flip_pair[at]
        for face, up, par in zip(rest.tolist(), parent.tolist(), parity.tolist()):
            turn[face] = turn[up] ^ par
    tri = np.asarray(vertices)[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    volume = np.einsum("ij,ij->i", tri[:, 0], cross) * np.where(turn, -1.0, 1.0)
    open_face = np.zeros(n, dtype=bool)
    open_face[face_of[uses[edge_id] == 1]] = True
    is_open = np.bincount(piece_of, weights=open_face, minlength=pieces) > 0
    piece_volume = np.bincount(piece_of, weights=volume, minlength=pieces)
    turned_area = np.bincount(piece_of, weights=area * turn, minlength=pieces)
    piece_area = np.bincount(piece_of, weights=area, minlength=pieces)
    undo = np.where(is_open, turned_area > 0.5 * piece_area, piece_volume < 0)
    turn ^= undo[piece_of]
    if not turn.any():
        return faces
    out = f.copy()
    out[turn] = out[turn][:, ::-1]
    log.debug("turned %d of %d faces round to match their neighbours", int(turn.sum()), n)
    return out


def _units_of(scene) -> str:
    u = getattr(scene, "units", None)
    if not u:
        return "none"
    return _UNIT_NAMES.get(str(u).strip().lower(), "none")


def _flatten(scene, p: Path):
    """All triangles of a trimesh Scene in world coordinates, with a group per node."""
    import trimesh

    if isinstance(scene, trimesh.Trimesh):
        items = [("mesh", np.eye(4), scene)]
    else:
        items = []
        for node in sorted(scene.graph.nodes_geometry):
            transform, geom_name = scene.graph[node]
            geom = scene.geometry.get(geom_name)
            if isinstance(geom, trimesh.Trimesh):
                items.append((str(node), np.asarray(transform, dtype=float), geom))
    verts, faces, gids, names = [], [], [], []
    offset = 0
    for gi, (name, transform, geom) in enumerate(items):
        v = np.asarray(geom.vertices, dtype=np.float64)
        f = np.asarray(geom.faces, dtype=np.int64)
        if f.ndim != 2 or (len(f) and f.shape[1] != 3):
            raise InputError(f"{p}: faces are not triangles")
        if len(v) and not np.isfinite(v).all():
            bad = int((~np.isfinite(v)).any(axis=1).sum())
            raise InputError(f"{p}: {bad} vertices have non-finite coordinates (NaN or infinity)")
        if len(v) and np.abs(v).max() > 1e15:
            raise InputError(f"{p}: implausible coordinates (up to {np.abs(v).max():.3g}); "
                             "rescale the file")
        if len(v):
            v = v @ transform[:3, :3].T + transform[:3, 3]
        verts.append(v)
        faces.append(f + offset)
        gids.append(np.full(len(f), gi, dtype=np.int32))
        names.append(name)
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int32), []
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(gids), names
