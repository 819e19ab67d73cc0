"""Voxelization: our own scan conversion, exact and fast, for real downloaded meshes.

Surface: a voxel is marked when its cube overlaps a triangle (separating-axis
test of Akenine-Moeller), so the surface is watertight in the 6-connected sense
even where the mesh is not, and a zero-thickness panel becomes a slab one voxel
thick.  Candidates are generated per triangle along its dominant axis (at most
three voxels per column of its projection), so the work is proportional to the
triangle's area in voxels, not to its bounding box.

Fill: every empty voxel that cannot reach the outside of the grid through
6-connected empty voxels is inside a closed shell and is filled.  Open boxes,
single faces and overlapping shells need no special case.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy import ndimage

from .constants import LIMITS, VOXELS
from .records import PlacedMesh, VoxelGrid, frozen_array

log = logging.getLogger(__name__)

_CHUNK = 1 << 21  # candidate voxels tested at once (memory ~ 0.5 GB peak at most)


def choose_pitch(extents_mm, resolution: int | None = None,
                 max_voxels: int = LIMITS.max_voxels) -> tuple[float, list[str]]:
    """Pitch (mm) giving ``resolution`` voxels along the longest extent, capped."""
    notes = []
    ext = np.maximum(np.asarray(extents_mm, dtype=float), 1e-9)
    res = int(resolution or VOXELS.resolution)
    res = max(VOXELS.min_resolution, min(res, VOXELS.max_resolution))
    pitch = float(ext.max()) / res

    def count(p):  # the grid voxelize() makes: one voxel of margin, centres on the faces
        return float(np.prod(np.floor(ext / p + 1.5) + 2))
    if count(pitch) > max_voxels:
        while count(pitch) > max_voxels:
            pitch *= max(1.01, (count(pitch) / max_voxels) ** (1 / 3))
        notes.append(
            f"voxel grid coarsened to pitch {pitch:.3g} mm to stay under {max_voxels:,} voxels"
        )
        log.warning(notes[-1])
    return pitch, notes


def face_components(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) int32: the connected shell each face belongs to.

    Faces are connected through shared vertex indices, as the file has them; a file
    with no shared vertices at all (STL) is welded by position first.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces)
    if len(np.unique(f)) == f.size and len(f) > 1:
        key = np.round(np.asarray(vertices)[f.ravel()] * 1e6).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        f = inv.reshape(f.shape)
    n = int(f.max()) + 1 if f.size else 0
    m = len(f)
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m), (rows, f.ravel())), shape=(m, n)).tocsr()
    adj = (graph @ graph.T).tocoo()
    _, labels = connected_components(adj, directed=False)
    return labels.astype(np.int32)


def surface_voxels(tri_vox: np.ndarray, shape: tuple[int, int, int],
                   components: np.ndarray | None = None):
    """Voxels overlapped by triangles.

    tri_vox : (m, 3, 3) float64, triangle corners in voxel units (voxel i spans [i, i+1))
    components : (m,) int, the shell of each face (optional)
    returns (nx, ny, nz) bool; with components also (lowest, highest) shell id per voxel
    """
    occ = np.zeros(shape, dtype=bool)
    shells = None
    if components is not None:
        shells = (np.full(shape, np.iinfo(np.int32).max, dtype=np.int32),
                  np.full(shape, -1, dtype=np.int32))
        comp = np.asarray(components, dtype=np.int32)
    if len(tri_vox) == 0:
        return (occ, shells) if shells is not None else occ
    v0, v1, v2 = tri_vox[:, 0], tri_vox[:, 1], tri_vox[:, 2]
    n = np.cross(v1 - v0, v2 - v0)
    nlen = np.linalg.norm(n, axis=1)
    good = nlen > 1e-12
    # degenerate triangles (zero area): rasterize their edges as thin slivers
    if not good.all():
        _mark_segments(occ, tri_vox[~good])
    tri_vox, n = tri_vox[good], n[good]
    comp_good = comp[good] if shells is not None else None
    if len(tri_vox) == 0:
        return (occ, shells) if shells is not None else occ
    dom = np.argmax(np.abs(n), axis=1)
    for d in range(3):
        sel = dom == d
        if sel.any():
            _scan_axis(occ, tri_vox[sel], n[sel], d, shells,
                       comp_good[sel] if comp_good is not None else None)
    return (occ, shells) if shells is not None else occ


def _mark_segments(occ, tris):
    """Mark voxels along the edges of degenerate triangles (sampled at 1/4 voxel)."""
    shape = np.array(occ.shape)
    pts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        p, q = tris[:, a], tris[:, b]
        steps = np.maximum(2, np.ceil(np.linalg.norm(q - p, axis=1) * 4).astype(int) + 1)
        for s, pi, qi in zip(steps, p, q):
            t = np.linspace(0.0, 1.0, s)[:, None]
            pts.append(pi + t * (qi - pi))
    if pts:
        ijk = np.floor(np.concatenate(pts)).astype(np.int64)
        ijk = np.clip(ijk, 0, shape - 1)
        occ[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True


def _scan_axis(occ, tri, n, d, shells=None, comp=None):
    """Scan-convert triangles whose normal is dominated by axis d."""
    a, b = [x for x in range(3) if x != d]
    shape = np.array(occ.shape)
    lo = np.floor(tri.min(axis=1)).astype(np.int64)
    hi = np.floor(tri.max(axis=1)).astype(np.int64)
    lo = np.clip(lo, 0, shape - 1)
    hi = np.clip(hi, 0, shape - 1)
    na = hi[:, a] - lo[:, a] + 1
    nb = hi[:, b] - lo[:, b] + 1
    ncol = na * nb
    # process triangles in groups whose columns fit in one chunk
    order_end = np.cumsum(ncol)
    start = 0
    while start < len(tri):
        base = order_end[start - 1] if start else 0
        stop = int(np.searchsorted(order_end, base + _CHUNK // 4, side="right"))
        stop = max(stop, start + 1)
        _scan_group(occ, tri[start:stop], n[start:stop], lo[start:stop], hi[start:stop],
                    na[start:stop], nb[start:stop], d, a, b, shells,
                    comp[start:stop] if comp is not None else None)
        start = stop


def _scan_group(occ, tri, n, lo, hi, na, nb, d, a, b, shells=None, comp=None):
    ncol = na * nb
    t_idx = np.repeat(np.arange(len(tri)), ncol)
    first = np.repeat(np.cumsum(ncol) - ncol, ncol)
    local = np.arange(len(t_idx)) - first
    ia = lo[t_idx, a] + local // nb[t_idx]
    ib = lo[t_idx, b] + local % nb[t_idx]
    # plane n.(x - v0) = 0 solved for the d coordinate at the column centre
    v0 = tri[t_idx, 0]
    nn = n[t_idx]
    ca, cb = ia + 0.5, ib + 0.5
    zc = v0[:, d] - (nn[:, a] * (ca - v0[:, a]) + nn[:, b] * (cb - v0[:, b])) / nn[:, d]
    spread = 0.5 * (np.abs(nn[:, a]) + np.abs(nn[:, b])) / np.abs(nn[:, d])
    # voxel k (cube [k, k+1]) can touch the plane over this column only if
    # k <= zc + spread and k + 1 >= zc - spread
    z0 = np.maximum(np.ceil(zc - spread - 1 - 1e-9).astype(np.int64), lo[t_idx, d])
    zmax = np.minimum(np.floor(zc + spread + 1e-9).astype(np.int64), hi[t_idx, d])
    span = np.maximum(zmax - z0 + 1, 0)
    k = np.repeat(np.arange(len(t_idx)), span)
    if len(k) == 0:
        return
    off = np.arange(len(k)) - np.repeat(np.cumsum(span) - span, span)
    cand = np.empty((len(k), 3), dtype=np.int64)
    cand[:, a] = ia[k]
    cand[:, b] = ib[k]
    cand[:, d] = z0[k] + off
    ti = t_idx[k]
    for s in range(0, len(k), _CHUNK):
        c = cand[s:s + _CHUNK]
        hit = _tri_box_overlap(tri[ti[s:s + _CHUNK]], n[ti[s:s + _CHUNK]], c + 0.5)
        c = c[hit]
        occ[c[:, 0], c[:, 1], c[:, 2]] = True
        if shells is not None:
            ids = comp[ti[s:s + _CHUNK][hit]]
            flat = np.ravel_multi_index((c[:, 0], c[:, 1], c[:, 2]), occ.shape)
            np.minimum.at(shells[0].ravel(), flat, ids)
            np.maximum.at(shells[1].ravel(), flat, ids)


def _tri_box_overlap(tri, n, centre, h=0.5):
    """Separating-axis test of triangles (k,3,3) against cubes of half-size h at centre (k,3).

    Written with elementwise operations on (k,) columns: reductions over tiny axes
    are what makes a numpy SAT slow.
    """
    eps = 1e-9
    P = [[tri[:, v, j] - centre[:, j] for j in range(3)] for v in range(3)]  # P[vertex][axis]
    ok = np.ones(len(tri), dtype=bool)
    # box normals
    for j in range(3):
        a, b, c = P[0][j], P[1][j], P[2][j]
        ok &= (np.minimum(np.minimum(a, b), c) <= h + eps)
        ok &= (np.maximum(np.maximum(a, b), c) >= -h - eps)
    # triangle normal
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    dist = nx * P[0][0] + ny * P[0][1] + nz * P[0][2]
    rad = h * (np.abs(nx) + np.abs(ny) + np.abs(nz))
    ok &= np.abs(dist) <= rad * (1 + eps) + eps
    # edge x box-axis: the axis is perpendicular to the edge, so the edge's two
    # ends project alike; the start and the opposite vertex are enough
    for v0, v1, v2 in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        ex = P[v1][0] - P[v0][0]
        ey = P[v1][1] - P[v0][1]
        ez = P[v1][2] - P[v0][2]
        for ax in range(3):
            if ax == 0:
                p0 = -ez * P[v0][1] + ey * P[v0][2]
                p2 = -ez * P[v2][1] + ey * P[v2][2]
                r = h * (np.abs(ez) + np.abs(ey))
            elif ax == 1:
                p0 = ez * P[v0][0] - ex * P[v0][2]
                p2 = ez * P[v2][0] - ex * P[v2][2]
                r = h * (np.abs(ez) + np.abs(ex))
            else:
                p0 = -ey * P[v0][0] + ex * P[v0][1]
                p2 = -ey * P[v2][0] + ex * P[v2][1]
                r = h * (np.abs(ey) + np.abs(ex))
            r = r * (1 + eps) + eps
            ok &= (np.minimum(p0, p2) <= r) & (np.maximum(p0, p2) >= -r)
    return ok


def enclosed(mask: np.ndarray, structure=None, border_axes=(0, 1, 2)) -> np.ndarray:
    """Empty voxels that cannot reach the grid's border on ``border_axes`` through empty
    voxels connected by ``structure`` (ndimage.binary_fill_holes, by labelling: ~3x faster)."""
    lab, n = ndimage.label(~mask, structure=structure)
    if n == 0:
        return np.zeros_like(mask)
    outside = np.zeros(n + 1, dtype=bool)
    for ax in border_axes:
        for idx in (0, -1):
            sl = [slice(None)] * 3
            sl[ax] = idx
            outside[np.unique(lab[tuple(sl)])] = True
    outside[0] = True
    return ~outside[lab]


def fill_cavities(surf: np.ndarray, shells=None, slab: float = 0.2, stick: float = 0.3,
                  tiny_frac: float = 0.06) -> np.ndarray:
    """Fill the closed cavities that are the inside of a part, not of the furniture.

    A cavity (empty voxels that cannot reach the outside) walled by one shell of the
    mesh is a solid's inside.  So is a cavity shaped like a part, whatever walls it:
    like a slab (its smallest extent at most ``slab`` of the middle one: a panel),
    like a stick (middle extent at most ``stick`` of the largest: a leg or rail), or
    small (under ``tiny_frac`` of the model).  A boxy cavity walled by several shells
    is a compartment closed by doors, a back and panels: it stays empty.
    """
    holes = enclosed(surf)
    out = surf.copy()
    if not holes.any():
        return out
    big = max(surf.shape)
    lab, _ = ndimage.label(holes)
    for i, sl in enumerate(ndimage.find_objects(lab), start=1):
        a, b, c = sorted(s.stop - s.start for s in sl)
        part_shaped = a <= slab * b or b <= stick * c or c <= tiny_frac * big
        if not part_shaped and shells is not None:
            grow = tuple(slice(max(0, s.start - 1), s.stop + 1) for s in sl)
            cav = lab[grow] == i
            wall = ndimage.binary_dilation(cav) & surf[grow] & ~cav
            lo_ids, hi_ids = shells[0][grow][wall], shells[1][grow][wall]
            part_shaped = bool(len(lo_ids)) and int(lo_ids.min()) == int(hi_ids.max())
        if part_shaped:
            out[sl] |= lab[sl] == i
    return out


def fill_tubes(filled: np.ndarray, max_width_frac: float = 0.2) -> np.ndarray:
    """Fill the inside of open tubes (legs and rails modelled without end caps).

    A hole enclosed within the slices across an axis, narrow (at most
    ``max_width_frac`` of the model), at least three times longer than wide,
    and standing free (little material just outside its walls) is the inside
    of a tube.  Compartments of an open cabinet or the cells of a rack are
    enclosed in slices too, but they are wide, short, or share their walls.
    """
    out = filled.copy()
    big = max(filled.shape)
    max_w = max(2, int(max_width_frac * big))
    shape = np.array(filled.shape)
    for axis in range(3):
        st = np.zeros((3, 3, 3), dtype=bool)
        st[1, 1, 1] = True
        for other in range(3):
            if other != axis:
                for d in (0, 2):
                    idx = [1, 1, 1]
                    idx[other] = d
                    st[tuple(idx)] = True
        holes = enclosed(filled, st, [o for o in range(3) if o != axis])
        if not holes.any():
            continue
        lab, _ = ndimage.label(holes)
        for i, sl in enumerate(ndimage.find_objects(lab), start=1):
            size = [s.stop - s.start for s in sl]
            width = max(size[o] for o in range(3) if o != axis)
            if width > max_w or size[axis] < 3 * width:
                continue
            lo = np.array([s.start for s in sl])
            hi = np.array([s.stop for s in sl])
            grow = np.array([0 if o == axis else 1 for o in range(3)])
            inner = tuple(slice(a, b) for a, b in zip(np.maximum(lo - 3 * grow, 0),
                                                       np.minimum(hi + 3 * grow, shape)))
            outer = tuple(slice(a, b) for a, b in zip(np.maximum(lo - 6 * grow, 0),
                                                       np.minimum(hi + 6 * grow, shape)))
            ring = filled[outer].sum() - filled[inner].sum()
            ring_vol = np.prod([s.stop - s.start for s in outer]) - \
                np.prod([s.stop - s.start for s in inner])
            if ring_vol > 0 and ring / ring_vol > 0.25:
                continue
            out[sl] |= lab[sl] == i
    return out


def voxelize(placed: PlacedMesh, *, resolution: int | None = None,
             pitch_mm: float | None = None, max_voxels: int = LIMITS.max_voxels) -> VoxelGrid:
    """Surface-voxelize and fill the placed mesh.  The grid has one empty voxel of margin."""
    verts = placed.vertices_mm
    faces = placed.faces
    used = verts[np.unique(faces)]
    vmin, vmax = used.min(0), used.max(0)
    notes: list[str] = []
    if pitch_mm is None:
        pitch_mm, notes = choose_pitch(vmax - vmin, resolution, max_voxels)
    else:
        count = np.prod(np.ceil((vmax - vmin) / pitch_mm) + 3)
        if count > max_voxels:
            pitch_mm, notes = choose_pitch(vmax - vmin, None, max_voxels)
            notes = [f"requested pitch too fine for the voxel limit; {notes[0] if notes else ''}"]
    # voxel centres on the lowest planes, one voxel of empty margin all round
    origin = vmin - 1.5 * pitch_mm
    shape = tuple(int(math.floor((vmax[i] - origin[i]) / pitch_mm)) + 2 for i in range(3))
    tri = (verts[faces] - origin) / pitch_mm
    surf, shells = surface_voxels(tri, shape, face_components(placed.source.vertices, faces))
    filled = fill_tubes(fill_cavities(surf, shells))
    return VoxelGrid(filled=frozen_array(filled), surface=frozen_array(surf),
                     origin_mm=frozen_array(origin), pitch_mm=float(pitch_mm), notes=tuple(notes))
