"""Orientation and scale: from file coordinates to the kit frame.

Kit frame (kit-format.md): millimetres, Z up, floor at z = 0, front towards -Y,
X left to right seen from the front, centred on x = y = 0.

Three decisions, each overridable and each recorded with its evidence:

1. Alignment.  A model whose main directions are turned away from the axes is
   rotated so that the normals of its large faces fall on the axes.
2. Up and front.  The six signed axes are scored with cues that hold for real
   furniture: the top of a piece is covered (a top panel or a tabletop), a
   table stands on a few small feet, a cabinet is open (or has its doors) at the
   front and not at the top or bottom, interior panels of storage furniture are
   mostly shelves, and the proportions match real products of the type.
3. Scale.  A file with a unit uses it.  Otherwise the size comes from the
   k nearest real products of the type by proportions (kNN regression on
   the example catalogue), snapped to a plain unit when one fits closely.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import catalog
from .errors import UsageError
from .records import MeshInput, PlacedMesh, frozen_array
from .voxelize import surface_voxels

log = logging.getLogger(__name__)

UNIT_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
AXES = {"x": (0, 1), "y": (1, 1), "z": (2, 1), "-x": (0, -1), "-y": (1, -1), "-z": (2, -1)}
_COARSE_RES = 72
_ALIGN_TOL_DEG = 1.0
# a second direction is trusted when it and its perpendicular carry this share of the
# faces square to the first (or 8% of all the area)
PEAK_SHARE = 0.5
# the cross-sections that turn a model whose faces give no second direction
# (section_turn): slabs, surface samples, raster cells a side, and how much the summed
# boxes must vary with the turn for the model to have a best one (a turn away from the
# file's axes needs strong evidence: square frames vary 22-32%, psb m932's curved cross
# base 15%, and its least sum puts its feet on the diagonals)
_SECTION_SLABS = 12
_SECTION_SAMPLES = 60000
_SECTION_RES = 96
_SECTION_SHARP = 1.2
# The usual up axis of a file format, as a prior of this weight: glTF is +Y by
# its specification, OFF files of the shape benchmarks are +Y, STL/PLY/3MF come
# from CAD and printing where +Z is up.  OBJ and DAE have no convention (both
# are common), so the geometry alone decides for them.
PRIOR_WEIGHT = 0.6
TYPICAL_SHARE = 0.02  # a size typical of a type: within its products' 2nd-98th percentiles
RANGE_SLACK = 1.25  # a whole-unit reading may lie this far beyond the products' size range
# a difference in top height between the two ends of the depth axis, as a share
# of the height, that reads as a hutch or upper cabinet standing at the back
STEP_SHARE = 0.25
# a closed end whose outermost faces are under this share of its face area (handles before
# doors), the other end's over 1 - this (a flat back): the first is the front
PROUD_SHARE = 0.25
PROUD_RATIO = 4.0  # an end whose outermost share is this many times smaller is the front
SQUARE_SHARE = 0.05  # horizontal extents this close: the shorter one says nothing of the front
HANDLE_DEPTH = 0.05  # handles stand out at most this share of the largest extent ...
PROUD_LAYER_SHARE = 0.02  # ... and fill under this share of the silhouette in each layer
TOP_BAND = 0.1  # a tabletop lies in this share of a table's height, at the top
# when the best up axis gives no derivation, the others are tried in the order they
# score, up to this many, the grammar being the stronger evidence (a desk with a hutch
# lying on its side scores close to standing; one lying on its back, its flat back up,
# reads as a coffee table's top and scores its true up below 0)
UP_ALT_MAX = 5
FORMAT_UP = {"off": (1, 1), "gltf": (1, 1), "glb": (1, 1),
             "stl": (2, 1), "ply": (2, 1), "3mf": (2, 1)}


def axis_name(axis: int, sign: int) -> str:
    return ("" if sign > 0 else "-") + "xyz"[axis]


@dataclass(frozen=True)
class OrientOptions:
    up: str = "auto"
    front: str = "auto"
    units: str = "auto"
    scale: float | None = None
    height_mm: float | None = None
    size_mm: tuple[float, float, float] | None = None  # W x D x H
    furniture_type: str = "auto"  # "auto" | "cabinet" | "table"
    align: bool = True
    up_rank: int = 0  # with up "auto": take the up axis ranked this far below the best


# ---------------------------------------------------------------- a ground plane

GROUND_MARGIN = 0.15  # a ground plane reaches this share of the piece's extent past it, all round
GROUND_FLAT = 0.01  # and is at most this share of its shorter side thick
GROUND_FACES = 24  # a quad or a slab, drawn once or twice: a few faces


def without_ground(mesh: MeshInput) -> MeshInput:
    """``mesh`` without the ground plane a downloaded model stands on (a floor or shadow
    quad exported with it), or ``mesh`` itself.

    A ground plane is a piece of its own (sharing no vertex with the rest): a flat
    rectangle or slab square to one of the file's axes, all its corners at its box's
    corners, lying wholly beyond the rest at one end of that axis, and reaching
    ``GROUND_MARGIN`` of the rest's extent past it on all four sides.  Nothing a piece of
    furniture is made of lies like that: a top overhangs its legs, but not the whole of
    the rest by so much all round, and a round top is no rectangle.  Left in, the plane is
    the piece's largest face: it stands the model on its edge and is a part no grammar
    has (an exit 4 for a table that parses without it)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from .mesh_io import welded

    verts = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    weld = welded(verts)
    wf = weld[faces]
    n = int(weld.max()) + 1
    edges = np.concatenate([wf[:, [0, 1]], wf[:, [1, 2]]])
    link = coo_matrix((np.ones(len(edges), dtype=np.int8), (edges[:, 0], edges[:, 1])),
                      shape=(n, n))
    count, label = connected_components(link, directed=False)
    if count < 2:
        return mesh
    piece = label[wf[:, 0]]
    sizes = np.bincount(piece, minlength=count)
    # each piece's box, to look closer only at the few small flat ones
    corners = verts[faces].reshape(-1, 3)
    lo = np.full((count, 3), np.inf)
    hi = np.full((count, 3), -np.inf)
    np.minimum.at(lo, np.repeat(piece, 3), corners)
    np.maximum.at(hi, np.repeat(piece, 3), corners)
    ext = np.sort(hi - lo, axis=1)
    flat = (sizes > 0) & (sizes <= GROUND_FACES) & (sizes < len(faces))
    flat[flat] = ext[flat, 0] <= GROUND_FLAT * ext[flat, 1]
    best = None
    for c in np.flatnonzero(flat):
        mine = piece == c
        pts, rest = verts[np.unique(faces[mine])], verts[np.unique(faces[~mine])]
        if _is_ground(pts, rest) and (best is None or ext[c, 1] * ext[c, 2] > ext[best, 1] * ext[best, 2]):
            best = c
    if best is None:
        return mesh
    keep = piece != best
    used = np.unique(faces[keep])
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    note = (f"a ground plane under the model ({int(ext[best, 2])} x {int(ext[best, 1])} "
            f"units, {int((~keep).sum())} faces) was left out")
    log.info(note)
    groups = mesh.group_ids
    return MeshInput(
        path=mesh.path, sha256=mesh.sha256, file_format=mesh.file_format,
        vertices=frozen_array(verts[used]), faces=frozen_array(remap[faces[keep]]),
        units=mesh.units, group_ids=None if groups is None else frozen_array(np.asarray(groups)[keep]),
        group_names=mesh.group_names, dropped_faces=mesh.dropped_faces + int((~keep).sum()),
        notes=mesh.notes + (note,))


def _is_ground(pts: np.ndarray, rest: np.ndarray) -> bool:
    """Do the vertices ``pts`` of one piece make a ground plane under those of ``rest``?
    (see ``without_ground``)"""
    lo, hi = pts.min(0), pts.max(0)
    rlo, rhi = rest.min(0), rest.max(0)
    ext, rext = hi - lo, rhi - rlo
    k = int(np.argmin(ext))
    u, v = [j for j in range(3) if j != k]
    if ext[k] > GROUND_FLAT * min(ext[u], ext[v]) or min(rext) <= 0:
        return False
    # a rectangle: every corner at the box's corners across the plane
    tol = 0.005 * max(ext[u], ext[v])
    for j in (u, v):
        if not np.all((np.abs(pts[:, j] - lo[j]) <= tol) | (np.abs(pts[:, j] - hi[j]) <= tol)):
            return False
    # wholly beyond the rest at one end of k (touching it, or apart)
    slack = 0.02 * rext[k]
    if not (hi[k] <= rlo[k] + slack or lo[k] >= rhi[k] - slack):
        return False
    return all(lo[j] <= rlo[j] - GROUND_MARGIN * rext[j]
               and hi[j] >= rhi[j] + GROUND_MARGIN * rext[j] for j in (u, v))


# ---------------------------------------------------------------- alignment

def unit_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas (x2) of the faces, slivers (under 1e-9 of the largest) left out."""
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    keep = area > area.max(initial=0.0) * 1e-9
    return n[keep] / area[keep, None], area[keep]


def principal_frame(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """Rotation (3x3, rows = new axes in file coordinates) squaring the model, or None;
    and whether the faces square to the first direction agree on the second.

    The dominant directions are those carrying the most face area within 4
    degrees; a direction is trusted only when it carries at least 8% of the area.
    """
    n, area = unit_normals(vertices, faces)
    total = area.sum()
    if total <= 0:
        return None, False
    cos_tol = math.cos(math.radians(4.0))
    order = np.argsort(-area)[:400]

    def support(d):
        return area[np.abs(n @ d) >= cos_tol].sum()

    def refine(d):
        dots = n @ d
        sel = np.abs(dots) >= cos_tol
        v = (n[sel] * (np.sign(dots[sel]) * area[sel])[:, None]).sum(0)
        return v / np.linalg.norm(v)

    best = max(order, key=lambda i: support(n[i]))
    d1 = refine(n[best])
    if support(d1) < 0.08 * total:
        return None, False
    perp = [i for i in order if abs(n[i] @ d1) < math.sin(math.radians(4.0))]
    if not perp:
        return None, False
    best2 = max(perp, key=lambda i: support(n[i]))
    d2 = n[best2] - (n[best2] @ d1) * d1
    d2 = refine(d2 / np.linalg.norm(d2))
    d2 = d2 - (d2 @ d1) * d1
    d2 /= np.linalg.norm(d2)
    # the faces a second direction can come from are those square to the first: a
    # table's top carries most of the area, and its edges and legs are a few per cent
    square_to_d1 = area[np.abs(n @ d1) < math.sin(math.radians(4.0))].sum()
    on_d2 = support(d2) + support(np.cross(d1, d2))
    agreed = on_d2 >= PEAK_SHARE * square_to_d1
    if support(d2) < 0.08 * total and not agreed:
        # only one trusted direction: square that one, keep the rest near the file axes
        d2 = None
    frame = _frame_near_identity(d1, d2)
    angle = _turned_deg(frame)
    if angle < _ALIGN_TOL_DEG:
        return None, agreed
    return frame, agreed


def _section_boxes(pts: np.ndarray, axis: int, deg: float, slab: np.ndarray) -> float:
    """The summed area of the boxes round each piece of each slab across ``axis`` (in
    raster cells), with the model turned by ``deg`` about ``axis``; ``slab``: the slab
    of each point."""
    u, w = (axis + 1) % 3, (axis + 2) % 3
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    pu = pts[:, u] * c + pts[:, w] * s
    pw = -pts[:, u] * s + pts[:, w] * c
    res = _SECTION_RES
    cell = 1.5 * max(np.ptp(pts[:, u]), np.ptp(pts[:, w])) / res
    iu = np.clip(((pu - pu.mean()) / cell + res / 2).astype(int), 0, res - 1)
    iw = np.clip(((pw - pw.mean()) / cell + res / 2).astype(int), 0, res - 1)
    # all slabs at once, as planes of one stack that nothing joins across
    grid = np.zeros((_SECTION_SLABS, res, res), bool)
    grid[slab, iu, iw] = True
    in_plane = np.zeros((3, 3, 3), bool)
    in_plane[1] = ndimage.generate_binary_structure(2, 1)
    grid |= ndimage.binary_closing(grid, structure=in_plane)
    in_plane[1] = True
    lab, _ = ndimage.label(grid, structure=in_plane)
    return float(sum((a.stop - a.start) * (b.stop - b.start)
                     for _, a, b in ndimage.find_objects(lab)))


def section_turn(vertices: np.ndarray, faces: np.ndarray, axis: int) -> float:
    """Degrees to turn a model about ``axis`` so the pieces of its cross-sections sit
    square on the other two axes; 0.0 when it stands best as it is or shows no clear best.

    For a model whose faces give no second direction: round legs under a round top, a
    pedestal's feet, stretchers.  The model is cut into slabs across ``axis``; each piece
    of each slab gets its bounding rectangle.  The turn that makes their summed area
    least is taken when the sum varies with the turn by ``_SECTION_SHARP`` or more (legs
    and feet on a square; not bent or splayed legs, nor a pedestal) and the turn shrinks
    it by 3% or more."""
    from .fidelity import sample_triangles

    pts = sample_triangles(vertices[faces], _SECTION_SAMPLES, seed=0)
    if len(pts) < 100:
        return 0.0
    h = pts[:, axis]
    edges = np.linspace(h.min(), h.max(), _SECTION_SLABS + 1)
    slab = np.clip(np.searchsorted(edges, h, side="right") - 1, 0, _SECTION_SLABS - 1)
    coarse = {d: _section_boxes(pts, axis, d, slab) for d in range(0, 90, 5)}
    if min(coarse.values()) <= 0 or max(coarse.values()) < _SECTION_SHARP * min(coarse.values()):
        return 0.0
    best = min(coarse, key=coarse.get)
    if coarse[best] > 0.97 * coarse[0]:
        return 0.0
    # the sum grows as |turn - best| near its least, and the raster makes it flat at
    # the bottom: the V that fits the samples round it puts the turn to a degree
    degs = np.arange(best - 6, best + 7, 1.0)
    vals = np.array([_section_boxes(pts, axis, d % 90, slab) for d in degs])
    best = _v_fit(degs, vals)
    best = _face_direction_near(vertices, faces, axis, best) or best
    turn = ((best + 45.0) % 90.0) - 45.0
    return float(turn) if abs(turn) >= _ALIGN_TOL_DEG else 0.0


def _v_fit(x: np.ndarray, y: np.ndarray) -> float:
    """The x0 of the best least-squares fit y = a + b |x - x0|, to a quarter unit."""
    best, best_err = float(x[np.argmin(y)]), math.inf
    for x0 in np.arange(x[0] + 1, x[-1] - 1 + 1e-9, 0.25):
        design = np.column_stack([np.ones_like(x), np.abs(x - x0)])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        err = float(((design @ coef - y) ** 2).sum())
        if err < best_err and coef[1] > 0:
            best, best_err = float(x0), err
    return best


def _face_direction_near(vertices, faces, axis, deg, within=6.0) -> float | None:
    """The direction (degrees, as ``_section_boxes`` turns) of the faces square to
    ``axis`` nearest ``deg``, when a tenth of them lie within half a degree of it."""
    n, area = unit_normals(vertices, faces)
    u, w = (axis + 1) % 3, (axis + 2) % 3
    square = np.abs(n[:, axis]) < math.sin(math.radians(4.0))
    if not area[square].sum() > 0:
        return None
    az = np.degrees(np.arctan2(n[square, w], n[square, u])) % 90.0
    a = area[square]
    best, best_share = None, 0.1
    for d in np.arange(deg - within, deg + within + 1e-9, 0.25):
        off = np.abs(((az - d + 45.0) % 90.0) - 45.0)
        share = float(a[off <= 0.5].sum() / a.sum())
        if share > best_share:
            best, best_share = float(d), share
    if best is None:
        return None
    sel = np.abs(((az - best + 45.0) % 90.0) - 45.0) <= 0.5
    return best + float(np.average(((az[sel] - best + 45.0) % 90.0) - 45.0, weights=a[sel]))


def _turn_about(axis: int, deg: float) -> np.ndarray:
    """Rotation (rows = new axes) turning points by ``deg`` about ``axis`` the way
    ``_section_boxes`` does."""
    u, w = (axis + 1) % 3, (axis + 2) % 3
    t = math.radians(deg)
    r = np.eye(3)
    r[u, u], r[u, w], r[w, u], r[w, w] = math.cos(t), math.sin(t), -math.sin(t), math.cos(t)
    return r


def _main_axis(vertices: np.ndarray, faces: np.ndarray) -> int:
    """The axis the most face area is square to."""
    n, area = unit_normals(vertices, faces)
    along = np.abs(n) >= math.cos(math.radians(4.0))
    return int(np.argmax((along * area[:, None]).sum(0)))


def _turned_deg(frame: np.ndarray) -> float:
    """How far a rotation (3x3) turns, in degrees."""
    return math.degrees(math.acos(np.clip((np.trace(frame) - 1) / 2, -1, 1)))


def _frame_near_identity(d1, d2):
    """Rows: the new axes, each the signed direction nearest to a file axis."""
    if d2 is None:
        ax = int(np.argmax(np.abs(d1)))
        # the file axis least aligned with d1 gives a second direction
        other = np.eye(3)[(ax + 1) % 3]
        d2 = other - (other @ d1) * d1
        d2 /= np.linalg.norm(d2)
    d3 = np.cross(d1, d2)
    dirs = [d1, d2, d3]
    rows = [None, None, None]
    used = set()
    for d in sorted(dirs, key=lambda v: -np.abs(v).max()):
        ax = int(np.argmax(np.abs(d)))
        while ax in used:
            ax = (ax + 1) % 3
        used.add(ax)
        rows[ax] = d * np.sign(d[ax])
    frame = np.array(rows)
    if np.linalg.det(frame) < 0:
        worst = int(np.argmin(np.abs(np.diag(frame))))
        frame[worst] *= -1
    return frame


# ---------------------------------------------------------------- cues

def _coarse_occupancy(vertices, faces, res=_COARSE_RES):
    lo = vertices.min(0)
    ext = vertices.max(0) - lo
    pitch = ext.max() / res
    origin = lo - 1.5 * pitch
    shape = tuple(int(np.floor((vertices.max(0)[i] - origin[i]) / pitch)) + 2 for i in range(3))
    surf = surface_voxels((vertices[faces] - origin) / pitch, shape)
    return ndimage.binary_fill_holes(surf)[1:-1, 1:-1, 1:-1]


def _from_face(occ: np.ndarray, axis: int, sign: int, depth_frac: float):
    """The occupancy seen from the face (axis, sign): layers from that face inwards
    first, and the depth of the band ``depth_frac`` near it, in layers."""
    g = np.moveaxis(occ, axis, 0)
    if sign > 0:
        g = g[::-1]
    return g, max(2, int(round(depth_frac * max(occ.shape))))


def face_coverage(occ: np.ndarray, axis: int, sign: int, depth_frac: float = 0.025) -> float:
    """Share of the model's silhouette along ``axis`` backed by material near the face.

    Relative to the silhouette, not to the bounding box, so that an open door or
    an overhang does not make a covered top look open.
    """
    g, d = _from_face(occ, axis, sign, depth_frac)
    silhouette = g.any(axis=0).sum()
    if silhouette == 0:
        return 0.0
    k = _proud_layers(g, silhouette)
    return float(g[k:k + d].any(axis=0).sum() / silhouette)


def _proud_layers(g: np.ndarray, silhouette: int) -> int:
    """How many layers from the face (g: layers first) hold only a few small things standing
    proud of a face behind them: knobs and handles before a door, within HANDLE_DEPTH of the
    largest extent.  0 when no layer that deep holds PROUD_LAYER_SHARE of the silhouette: a
    cabinet's legs seen from below, a table's seen from below, are no handles."""
    share = g.sum(axis=(1, 2)) / silhouette
    deep = max(1, int(round(HANDLE_DEPTH * max(g.shape))))
    for k in range(min(deep + 1, len(share))):
        if share[k] >= PROUD_LAYER_SHARE:
            return k
    return 0


def terrace_coverage(occ: np.ndarray, axis: int, sign: int, step: float,
                     depth_frac: float = 0.025) -> float:
    """Share of the silhouette along ``axis`` whose first material from the face lies
    near the face or near the level ``step`` (a share of the height) below it: a desk's
    top before its hutch, seen from above, is covered on two levels."""
    g, d = _from_face(occ, axis, sign, depth_frac)
    hit = g.any(axis=0)
    if not hit.any():
        return 0.0
    rows = np.nonzero(g.any(axis=(1, 2)))[0]
    first = np.argmax(g, axis=0)[hit] - rows[0]
    drop = step * (rows[-1] - rows[0] + 1)
    near = (first < d) | (np.abs(first - drop) < d)
    return float(near.sum() / hit.sum())


def interior_panels(occ: np.ndarray, axis: int) -> int:
    """Interior layers perpendicular to ``axis`` that cover over 40% of the section."""
    g = np.moveaxis(occ, axis, 0)
    n = g.shape[0]
    layer = g.reshape(n, -1).mean(axis=1)
    m = max(2, int(0.06 * n))
    inner = layer[m:n - m]
    if len(inner) < 3:
        return 0
    peak = (inner[1:-1] > 0.4) & (inner[1:-1] >= inner[:-2]) & (inner[1:-1] > inner[2:])
    return int(peak.sum())


def proportion_distance(dims_whd, furniture_type: str) -> float:
    """RMS log-ratio distance of (W, D, H) to the nearest real product, scale removed."""
    best = math.inf
    for _, err, _ in _product_fits(np.asarray(dims_whd, float), furniture_type):
        best = min(best, err)
    return best


def _product_fits(dims_wdh, furniture_type):
    """(log scale, rms log error, product) for every product of the type."""
    w, d, h = dims_wdh
    if furniture_type == "table":
        w, d = max(w, d), min(w, d)
    m = np.log([w, d, h])
    out = []
    for p in catalog.products(furniture_type):
        if p.depth_mm:
            target = np.log([p.width_mm, p.depth_mm, p.height_mm])
            sel = [0, 1, 2]
        else:
            target = np.log([p.width_mm, p.height_mm])
            sel = [0, 2]
        diff = target - m[sel]
        s = diff.mean()
        err = float(np.sqrt(((diff - s) ** 2).mean()))
        out.append((float(s), err, p))
    return out


@dataclass(frozen=True)
class UpChoice:
    up: tuple[int, int]
    front: tuple[int, int]
    scores: dict
    evidence: tuple[str, ...]


def _types(furniture_type):
    return catalog.FURNITURE_TYPES if furniture_type == "auto" else (furniture_type,)


def _appendage(cover: float, depth: float) -> bool:
    """Legs, a plinth or handles: little material at the face, all of it close behind."""
    return cover < 0.6 and depth < 0.3


def score_orientations(occ: np.ndarray, extents: np.ndarray, furniture_type: str = "auto",
                       prior_up: tuple[int, int] | None = None) -> dict:
    """Score each signed up axis; higher is better.  Returns {(axis, sign): (score, why)}."""
    faces = [(a, s) for a in range(3) for s in (1, -1)]
    cov = {f: face_coverage(occ, *f) for f in faces}
    depth = {f: depth_to_cover(occ, *f) for f in faces}
    panels = [interior_panels(occ, a) for a in range(3)]
    out = {}
    for a, s in faces:
        top_f, bot_f = (a, s), (a, -s)
        top, bottom = cov[top_f], cov[bot_f]
        horiz = [b for b in range(3) if b != a]
        side_f = [(b, t) for b in horiz for t in (1, -1)]
        wd = sorted((extents[horiz[0]], extents[horiz[1]]), reverse=True)
        dims = (wd[0], wd[1], extents[a])
        per_type = {}
        for t in _types(furniture_type):
            prop = proportion_distance(dims, t)
            if t == "table":
                # a table: covered on top, a few feet below.  A desk's top before its
                # hutch lies a step below the hutch's top: seen from above, both cover it
                seen = top
                step = max(abs(height_step(occ, b, (a, s))) for b in horiz)
                if step > STEP_SHARE:
                    seen = max(top, terrace_coverage(occ, a, s, step))
                cue = 1.5 * (seen - bottom) + 0.5 * seen
            else:
                # A cabinet: its top is covered and closed; its bottom is closed
                # or stands on legs or a plinth (an appendage); its open side,
                # if any, is a side (the front); interior panels are mostly shelves.
                shelves = panels[a] - max(panels[b] for b in horiz)
                cue = (2.0 * top
                       - 1.5 * (depth[top_f] > 0.5) - 1.0 * (depth[bot_f] > 0.5)
                       + 0.8 * _appendage(bottom, depth[bot_f])
                       - 0.8 * _appendage(top, depth[top_f])
                       + 0.5 * any(depth[f] > 0.5 for f in side_f)
                       + 0.1 * float(np.clip(shelves, -3, 3)))
            per_type[t] = cue - 1.0 * prop
        best_t = max(per_type, key=per_type.get)
        score = per_type[best_t]
        if prior_up is not None and (a, s) == prior_up:
            score += PRIOR_WEIGHT
        out[(a, s)] = (score, f"top {top:.2f} bottom {bottom:.2f} as {best_t} "
                              f"{per_type[best_t]:+.2f}")
    return out


def choose_front(occ: np.ndarray, extents: np.ndarray, up: tuple[int, int],
                 furniture_type: str, vertices: np.ndarray | None = None,
                 faces: np.ndarray | None = None) -> tuple[tuple[int, int], str]:
    """The file's signed axis that faces the viewer (becomes -Y).

    An open side (clearly less covered than the sides of the other axis) is the
    front: shelves and drawers open there.  Otherwise the depth axis is the
    shorter horizontal extent, and its less covered end is the front; where both
    ends are closed alike, the end whose outermost faces are a small share of its
    face area (handles standing proud of the doors) is (``proud_shares``).
    """
    horiz = [b for b in range(3) if b != up[0]]
    cov = {(b, t): face_coverage(occ, b, t) for b in horiz for t in (1, -1)}
    low = {b: min(cov[(b, 1)], cov[(b, -1)]) for b in horiz}
    a0, a1 = horiz
    if furniture_type != "table" and abs(low[a0] - low[a1]) > 0.15:
        depth_axis = a0 if low[a0] < low[a1] else a1
        why = "the open side"
    else:
        depth_axis = min(horiz, key=lambda b: (extents[b], b))
        why = "the shorter horizontal extent"
        other = a1 if depth_axis == a0 else a0
        square = (vertices is not None
                  and extents[other] - extents[depth_axis] <= SQUARE_SHARE * extents[other])
        if square and furniture_type == "table":
            # a table's top overhangs its ends alike, as far out as a drawer's knob stands:
            # the handles are told by what lies under it (here and for the sign below)
            faces = _under_top(vertices, faces, up)
        if (square and not _handles_at(proud_shares(vertices, faces, depth_axis))
                and _handles_at(proud_shares(vertices, faces, other))):
            # square seen from above: the sides are no cue, the handles are (a side table's
            # drawer, a cube cabinet's door)
            depth_axis = other
            why = "square from above, the axis whose one end has handles standing proud"
    cov_pos, cov_neg = cov[(depth_axis, 1)], cov[(depth_axis, -1)]
    step = height_step(occ, depth_axis, up)
    if abs(step) > STEP_SHARE:
        # a desk top before its hutch, a counter before its upper cabinet: one
        # reaches over the low end, so it is the front
        sign = 1 if step < 0 else -1
        why += f", lower at {axis_name(depth_axis, sign)} (a step of {abs(step):.2f} " \
               "of the height: the tall part stands at the back)"
    elif abs(cov_pos - cov_neg) > 0.1:
        sign = 1 if cov_pos < cov_neg else -1
        why += f", less covered at {axis_name(depth_axis, sign)} " \
               f"({min(cov_pos, cov_neg):.2f} against {max(cov_pos, cov_neg):.2f})"
    else:
        proud = proud_shares(vertices, faces, depth_axis) if vertices is not None else {}
        lo_p, hi_p = (min(proud.values()), max(proud.values())) if proud else (1.0, 1.0)
        if _handles_at(proud):
            # a closed carcass, its doors as flat as its back: handles and knobs stand proud
            # of the front, while the back is flat (it goes against the wall) or only a
            # top's edge stands out over it (a desk's back under an overhanging top)
            sign = 1 if proud[1] < proud[-1] else -1
            why += (f"; the faces alike, but only {lo_p:.0%} of the face area "
                    f"at {axis_name(depth_axis, sign)} is its outermost (handles stand proud)")
        else:
            sign = 1
            why += f"; front and back alike, {axis_name(depth_axis, 1)} taken as the front"
    return (depth_axis, sign), why


def _under_top(vertices: np.ndarray, faces: np.ndarray, up: tuple[int, int]) -> np.ndarray:
    """The faces whose centres lie below the top TOP_BAND of the height (a tabletop's)."""
    h = np.asarray(vertices, float)[:, up[0]] * up[1]
    lo, hi = h[np.unique(faces)].min(), h[np.unique(faces)].max()
    below = h[np.asarray(faces)].mean(axis=1) <= hi - TOP_BAND * (hi - lo)
    return np.asarray(faces)[below] if below.any() else np.asarray(faces)


def _handles_at(proud: dict) -> bool:
    """Do the ``proud_shares`` of an axis show handles standing out at one end: little of
    that end's face area at its outermost, against a flat other end (or far more of it)?"""
    if not proud:
        return False
    lo_p, hi_p = min(proud.values()), max(proud.values())
    return lo_p < PROUD_SHARE and (hi_p > 1 - PROUD_SHARE or hi_p > PROUD_RATIO * lo_p)


def proud_shares(vertices: np.ndarray, faces: np.ndarray, axis: int, near: float = 0.01,
                 outer: float = 0.15) -> dict[int, float]:
    """For each end (sign +1, -1) of ``axis``: of the area of faces square to the axis in
    the outer ``outer`` of the depth at that end, the share within ``near`` of the depth
    of the outermost point: about 1 for a flat back, small for doors behind handles."""
    tri = np.asarray(vertices, float)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    square = np.abs(n[:, axis]) > 0.95 * np.maximum(area, 1e-300)
    centre = tri[:, :, axis].mean(axis=1)
    used = np.asarray(vertices, float)[np.unique(faces), axis]
    depth = float(np.ptp(used))
    out = {}
    for sign in (1, -1):
        pos = sign * centre
        top = float((sign * used).max())
        near_end = square & (pos >= top - outer * depth)
        total = float(area[near_end].sum())
        out[sign] = (float(area[near_end & (pos >= top - near * depth)].sum() / total)
                     if total > 0 else 1.0)
    return out


def height_step(occ: np.ndarray, axis: int, up: tuple[int, int], end_share: float = 0.2) -> float:
    """Top height at the +``axis`` end minus that at the - end, as a share of the height.

    The top height of a slice across ``axis`` is its highest material; each end is
    the median over the outer ``end_share`` of the occupied slices.
    """
    g = np.moveaxis(occ, (axis, up[0]), (0, 1))
    if up[1] < 0:
        g = g[:, ::-1]
    g = g.any(axis=tuple(range(2, g.ndim)))  # (slice, height)
    rows = np.where(g.any(axis=1))[0]
    if len(rows) < 5:
        return 0.0
    tops = np.array([np.max(np.nonzero(g[r])[0]) for r in rows], float)
    k = max(1, int(round(end_share * len(rows))))
    height = max(1.0, float(tops.max() - np.nonzero(g.any(axis=0))[0].min()))
    return float((np.median(tops[-k:]) - np.median(tops[:k])) / height)


# ---------------------------------------------------------------- scale

def infer_scale(dims_wdh_units, furniture_type: str, k: int = 5) -> tuple[float, list[str], str]:
    """mm per unit from the k products nearest in proportion (kNN in log space)."""
    fits = []
    for t in _types(furniture_type):
        fits += [(err, s, p, t) for s, err, p in _product_fits(np.asarray(dims_wdh_units), t)]
    fits.sort(key=lambda f: (f[0], f[2].name))
    best_type = fits[0][3]
    near = [f for f in fits if f[3] == best_type][:k]
    w = np.array([1.0 / (f[0] + 0.02) for f in near])
    s_log = float((w * np.array([f[1] for f in near])).sum() / w.sum())
    evidence = [f"{f[2].name} ({f[2].width_mm:.0f}x{f[2].depth_mm or 0:.0f}x"
                f"{f[2].height_mm:.0f} mm, shape error {f[0]:.3f})" for f in near]
    return math.exp(s_log), evidence, best_type


def _parse_axis(name: str, what: str) -> tuple[int, int]:
    if name not in AXES:
        raise UsageError(f"--{what} {name!r}: use one of auto, x, y, z, -x, -y, -z")
    return AXES[name]


def orient(mesh: MeshInput, options: OrientOptions = OrientOptions()) -> PlacedMesh:
    verts = np.asarray(mesh.vertices, dtype=float)
    faces = mesh.faces
    notes: list[str] = []
    # 1. alignment
    frame, agreed = principal_frame(verts, faces) if options.align else (None, False)
    align_deg = 0.0
    if frame is not None:
        # square the model only when that tightens its box: a model on the axes with
        # diagonal braces would otherwise be turned onto its braces
        used0 = verts[np.unique(faces)]
        vol0 = float(np.prod(used0.max(0) - used0.min(0)))
        rot = used0 @ frame.T
        vol1 = float(np.prod(rot.max(0) - rot.min(0)))
        if vol1 > 0.98 * vol0:
            frame, agreed = None, False  # the faces' turn is not taken: not settled
    if frame is not None:
        align_deg = _turned_deg(frame)
        verts_a = verts @ frame.T
        notes.append(f"model squared to its main face directions (rotated {align_deg:.1f} deg)")
    else:
        frame = np.eye(3)
        verts_a = verts
    if options.align and not agreed:
        # the faces left the turn about the main axis open: the cross-sections decide
        axis = _main_axis(verts_a, faces)
        turn = section_turn(verts_a, faces, axis)
        if turn:
            frame = _turn_about(axis, turn) @ frame
            verts_a = verts @ frame.T
            align_deg = _turned_deg(frame)
            notes.append(f"model turned {turn:.0f} deg about its {'xyz'[axis]} axis, where "
                         "its cross-sections are boxiest")
    used = verts_a[np.unique(faces)]
    extents = used.max(0) - used.min(0)

    # 2. up and front
    occ = None
    up_alternatives = 0
    up_inferred = options.up == "auto"
    front_inferred = options.front == "auto"
    evidence: list[str] = []
    if up_inferred or front_inferred:
        occ = _coarse_occupancy(verts_a, faces)
    if up_inferred:
        prior = FORMAT_UP.get(mesh.file_format)
        scores = score_orientations(occ, extents, options.furniture_type, prior)
        ranked = _mirrors_last(sorted(scores, key=lambda k: (-scores[k][0], k != prior)), scores)
        up_alternatives = len(ranked[1:UP_ALT_MAX + 1])
        up = ranked[min(options.up_rank, len(ranked) - 1)]
        evidence.append(f"up {axis_name(*up)}: {scores[up][1]}")
        if options.up_rank:
            evidence.append(f"up {axis_name(*up)}: the next best guess (the best, "
                            f"{axis_name(*ranked[0])}, gave no derivation)")
        evidence.append("up scores: " + ", ".join(
            f"{axis_name(*k)} {scores[k][0]:+.2f}" for k in ranked))
    else:
        up = _parse_axis(options.up, "up")
    if front_inferred:
        front, why = choose_front(occ, extents, up, options.furniture_type, verts_a, faces)
        evidence.append(f"front {axis_name(*front)}: {why}")
    else:
        front = _parse_axis(options.front, "front")
        if front[0] == up[0]:
            raise UsageError(f"--front {options.front} is along the up axis {axis_name(*up)}")

    zk = np.zeros(3)
    zk[up[0]] = up[1]
    yk = np.zeros(3)
    yk[front[0]] = -front[1]
    xk = np.cross(yk, zk)
    rot = np.array([xk, yk, zk]) @ frame  # file -> kit axes
    v_kit = verts @ rot.T
    used_kit = v_kit[np.unique(faces)]
    ext_kit = used_kit.max(0) - used_kit.min(0)  # W, D, H in file units

    # 3. scale
    scale, source, units, sev, type_hint = _scale(mesh, options, ext_kit, notes,
                                                  table_height(used_kit))
    evidence += sev
    lo, hi = used_kit.min(0), used_kit.max(0)
    centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    m2k = np.eye(4)
    m2k[:3, :3] = rot * scale
    m2k[:3, 3] = -centre * scale
    v_mm = (v_kit - centre) * scale
    placed = PlacedMesh(
        source=mesh, vertices_mm=frozen_array(v_mm), model_to_kit=frozen_array(m2k),
        scale_mm_per_unit=float(scale), scale_source=source, units=units,
        up=axis_name(*_file_axis(frame, up)), up_inferred=up_inferred,
        front=axis_name(*_file_axis(frame, front)), front_inferred=front_inferred,
        aligned_deg=round(align_deg, 3), up_alternatives=up_alternatives,
        object_type_hint=type_hint,
        scale_evidence=tuple(evidence), notes=tuple(notes),
    )
    log.info("oriented: up %s, front %s, %.4g mm/unit (%s), size %s mm",
             placed.up, placed.front, scale, source, np.round(placed.extents_mm).tolist())
    return placed


def _mirrors_last(ranked: list, scores: dict) -> list:
    """``ranked`` with each axis that scores the same as its opposite ranked above it moved
    to the end: the cues cannot tell the two apart (a bookcase wider than tall, covered top
    and bottom), so the next guess worth a parse is another axis."""
    first, later = [], []
    for k in ranked:
        opp = (k[0], -k[1])
        tied = opp in first and abs(scores[k][0] - scores[opp][0]) < 1e-9
        (later if tied else first).append(k)
    return first + later


def _file_axis(frame, ax_sign):
    """The file axis nearest to an aligned-frame axis (for the record)."""
    ax, sign = ax_sign
    d = frame[ax] * sign
    a = int(np.argmax(np.abs(d)))
    return a, int(np.sign(d[a]))


def table_height(pts: np.ndarray, share: float = 0.2) -> float:
    """The height a table is sized by (kit axes: the front at -y): over the front
    ``share`` of its depth where that stands lower than the whole by more than
    STEP_SHARE of it (a desk's working top before its hutch), else the whole height."""
    y0, y1 = float(pts[:, 1].min()), float(pts[:, 1].max())
    near = pts[:, 1] <= y0 + share * (y1 - y0)
    height = float(pts[:, 2].max() - pts[:, 2].min())
    front = float(pts[near, 2].max() - pts[:, 2].min())
    return front if front < (1 - STEP_SHARE) * height else height


def _scale(mesh, options, ext_kit, notes, table_h: float):
    """(mm per unit, source, units, evidence, furniture type used).  A table whose front
    stands lower than its back by more than STEP_SHARE of its height (a desk's top before
    its hutch) is sized by that working top: real tables' heights are their tops'."""
    ftype = options.furniture_type
    if options.size_mm is not None:
        target = np.asarray(options.size_mm, float)
        s = float(np.exp(np.mean(np.log(target / ext_kit))))
        spread = np.abs(np.log(target / (ext_kit * s))).max()
        if spread > math.log(1.05):
            notes.append(f"--size-mm does not match the model's proportions "
                         f"(off by up to {100 * (math.exp(spread) - 1):.0f}%); used the best fit")
        return s, "size", mesh.units, [f"--size-mm {options.size_mm}"], ftype
    if options.height_mm is not None:
        return options.height_mm / ext_kit[2], "size", mesh.units, \
            [f"--height-mm {options.height_mm}"], ftype
    if options.scale is not None:
        return float(options.scale), "scale", mesh.units, [f"--scale {options.scale}"], ftype
    units = mesh.units if options.units == "auto" else options.units
    if units not in ("none", "auto"):
        if units not in UNIT_MM:
            raise UsageError(f"--units {units!r}: use one of auto, mm, cm, m, in")
        return UNIT_MM[units], "units", units, [f"file unit {units}"], ftype
    dims = np.array(ext_kit, dtype=float)
    stepped = ftype == "table" and table_h < dims[2]
    if stepped:
        dims[2] = table_h
    s, ev, type_hint = infer_scale(dims, ftype)
    if stepped:
        ev.insert(0, f"sized by its working top at the front ({table_h / ext_kit[2]:.2f} of the "
                     "height): the tall part behind it is a hutch")
    lo, hi = catalog.size_range(type_hint)
    # the size must lie inside the range of real products of the type, axis by axis
    if type_hint == "table":
        dims[:2] = sorted(dims[:2], reverse=True)
    s_min = float(np.max(lo / dims))
    s_max = float(np.min(hi / dims))
    if s_min <= s_max and not (s_min <= s <= s_max):
        clamped = min(max(s, s_min), s_max)
        ev.insert(0, f"scale {s:.4g} clamped to {clamped:.4g} mm/unit to keep every dimension "
                     f"inside the range of real {type_hint}s")
        s = clamped
    elif s_min > s_max:
        s = float(np.sqrt(s_min * s_max))
        notes.append(f"no real {type_hint} has these proportions; the scale keeps the size "
                     "as close to the range of real products as it can")
    t_lo, t_hi = catalog.size_range(type_hint, TYPICAL_SHARE)
    readings = []
    for unit, mm in UNIT_MM.items():
        size = np.array([ext_kit[0], ext_kit[1], dims[2]]) * mm
        if type_hint == "table":
            size = np.array([max(size[0], size[1]), min(size[0], size[1]), size[2]])
        # the products are a sample: a size a quarter beyond their range (a stool 350 mm
        # across, the smallest table 410) still reads as furniture; metres keep the range
        slack = 1.0 if unit == "m" else RANGE_SLACK
        if np.all(size >= lo / slack) and np.all(size <= hi * slack):
            typical = bool(np.all(size >= t_lo) and np.all(size <= t_hi))
            readings.append((not typical, abs(math.log(mm / s)), unit, mm))
    # A size that reads as real furniture in a whole unit beats the proportion fit, whose
    # products of one shape vary in size by half either way (a nightstand drawn in mm fits
    # cabinets 1.8 times its size).  A model normalised to about one unit (shape
    # benchmarks: PSB's are 0.95 across) reads as furniture in no unit but metres, where it
    # always does: metres must also agree with the fit within a third.  Of several units
    # (cm and inches), one whose size is typical of the type (within the middle 96% of its
    # products' sizes) goes first, then the one nearer the fit.
    for _, dist, unit, mm in sorted(readings):
        if unit != "m" or dist < math.log(1.3):
            notes.append(f"the size fits real {type_hint}s when read as {unit}")
            return mm, "inferred", "none", [f"read as {unit}"] + ev[:3], type_hint
    return s, "inferred", "none", [f"scale from {len(ev)} nearest products"] + ev, type_hint


def depth_to_cover(occ: np.ndarray, axis: int, sign: int, level: float = 0.85) -> float:
    """How deep (share of the extent along ``axis``) one must look in from the face
    on (axis, sign) before ``level`` of the silhouette is backed by material.

    Near 0 for a closed face (a top panel), small for legs or a plinth under a
    bottom panel, near 1 for an open front whose back panel is far behind.
    """
    g = np.moveaxis(occ, axis, 0)
    if sign > 0:
        g = g[::-1]
    silhouette = g.any(axis=0).sum()
    if silhouette == 0:
        return 1.0
    seen = np.logical_or.accumulate(g, axis=0).reshape(g.shape[0], -1).sum(axis=1)
    k = int(np.argmax(seen >= level * silhouette))
    return k / max(1, g.shape[0] - 1)
