"""Loading: any mesh file trimesh reads, to one triangle soup with its groups.

Pure I/O: no guessing of scale or orientation here (that is ``orient``).
Scenes are flattened in world coordinates; every geometry node (or OBJ group)
becomes a face group, which the analysis ignores unless ``--use-groups``.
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
    units = _units_of(scene)
    log.debug("loaded %s: %d vertices, %d faces, %d groups, units %s",
              p, len(vertices), len(faces), len(names), units)
    return MeshInput(
        path=str(p), sha256=_sha256(p), file_format=file_type,
        vertices=frozen_array(vertices), faces=frozen_array(faces),
        units=units, group_ids=frozen_array(group_ids), group_names=tuple(names),
    )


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
