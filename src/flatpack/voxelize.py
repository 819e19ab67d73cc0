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
from numba import njit
from scipy import ndimage

from .constants import LIMITS, VOXELS
from .records import PlacedMesh, VoxelGrid, frozen_array

log = logging.getLogger(__name__)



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
    lo = np.clip(np.floor(tri.min(axis=1)).astype(np.int64), 0, shape - 1)
    hi = np.clip(np.floor(tri.max(axis=1)).astype(np.int64), 0, shape - 1)
    if shells is None:
        smin = smax = np.zeros((1, 1, 1), dtype=np.int32)
        comp = np.zeros(len(tri), dtype=np.int32)
    else:
        smin, smax = shells
    _scan_kernel(occ, smin, smax, shells is not None, np.ascontiguousarray(tri, dtype=np.float64),
                 np.ascontiguousarray(n, dtype=np.float64), lo, hi,
                 np.ascontiguousarray(comp, dtype=np.int32), d, a, b)


@njit(cache=True, nogil=True)
def _scan_kernel(occ, smin, smax, with_shells, tri, n, lo, hi, comp, d, a, b):  # pragma: no cover
    """For each triangle, the voxels over each column of its projection on the (a, b)
    plane that can touch its plane (at most three) are tested with ``_overlaps``."""
    c = np.empty(3)
    for t in range(tri.shape[0]):
        v0 = tri[t, 0]
        nn = n[t]
        spread = 0.5 * (abs(nn[a]) + abs(nn[b])) / abs(nn[d])
        for ia in range(lo[t, a], hi[t, a] + 1):
            for ib in range(lo[t, b], hi[t, b] + 1):
                ca, cb = ia + 0.5, ib + 0.5
                # the plane n.(x - v0) = 0 solved for the d coordinate at the column centre
                zc = v0[d] - (nn[a] * (ca - v0[a]) + nn[b] * (cb - v0[b])) / nn[d]
                z0 = max(int(np.ceil(zc - spread - 1 - 1e-9)), lo[t, d])
                zmax = min(int(np.floor(zc + spread + 1e-9)), hi[t, d])
                for iz in range(z0, zmax + 1):
                    c[a], c[b], c[d] = ca, cb, iz + 0.5
                    if not _overlaps(tri[t], nn, c):
                        continue
                    x, y, z = (ia, ib, iz) if d == 2 else ((ia, iz, ib) if d == 1 else (iz, ia, ib))
                    occ[x, y, z] = True
                    if with_shells:
                        smin[x, y, z] = min(smin[x, y, z], comp[t])
                        smax[x, y, z] = max(smax[x, y, z], comp[t])


@njit(cache=True, nogil=True)
def _overlaps(tri, n, centre):  # pragma: no cover
    """Separating-axis test (Akenine-Moeller) of a triangle (3, 3) with normal n against
    the unit cube at centre (3,)."""
    h, eps = 0.5, 1e-9
    P = np.empty((3, 3))
    for v in range(3):
        for j in range(3):
            P[v, j] = tri[v, j] - centre[j]
    for j in range(3):
        if min(min(P[0, j], P[1, j]), P[2, j]) > h + eps:
            return False
        if max(max(P[0, j], P[1, j]), P[2, j]) < -h - eps:
            return False
    dist = n[0] * P[0, 0] + n[1] * P[0, 1] + n[2] * P[0, 2]
    rad = h * (abs(n[0]) + abs(n[1]) + abs(n[2]))
    if abs(dist) > rad * (1 + eps) + eps:
        return False
    for v0, v1, v2 in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        ex = P[v1, 0] - P[v0, 0]
        ey = P[v1, 1] - P[v0, 1]
        ez = P[v1, 2] - P[v0, 2]
        for ax in range(3):
            if ax == 0:
                p0 = -ez * P[v0, 1] + ey * P[v0, 2]
                p2 = -ez * P[v2, 1] + ey * P[v2, 2]
                r = h * (abs(ez) + abs(ey))
            elif ax == 1:
                p0 = ez * P[v0, 0] - ex * P[v0, 2]
                p2 = ez * P[v2, 0] - ex * P[v2, 2]
                r = h * (abs(ez) + abs(ex))
            else:
                p0 = -ey * P[v0, 0] + ex * P[v0, 1]
                p2 = -ey * P[v2, 0] + ex * P[v2, 1]
                r = h * (abs(ey) + abs(ex))
            r = r * (1 + eps) + eps
            if min(p0, p2) > r or max(p0, p2) < -r:
                return False
    return True


def enclosed(mask: np.ndarray, moves=(0, 1, 2), border_axes=(0, 1, 2)) -> np.ndarray:
    """Empty voxels that cannot reach the grid's border on ``border_axes`` through empty
    voxels, stepping along ``moves`` (all three axes: closed in 3D; two: closed within
    each slice across the third).  A flood fill from the border."""
    # walled all round, so that no step leaves the array; the walls are not seeds
    walled = np.pad(np.asarray(mask, dtype=np.bool_), 1, constant_values=True)
    reached = _flood_from_border(walled, np.array([k in moves for k in range(3)]),
                                 np.array([k in border_axes for k in range(3)]))
    return ~mask & ~reached[1:-1, 1:-1, 1:-1]


@njit(cache=True, nogil=True)
def _flood_from_border(walled, moves, border):  # pragma: no cover
    nx, ny, nz = walled.shape
    wall = walled.ravel()
    seen = np.zeros(wall.size, dtype=np.bool_)
    queue = np.empty(wall.size, dtype=np.int32)
    tail = 0
    for i in range(1, nx - 1):
        for j in range(1, ny - 1):
            for k in range(1, nz - 1):
                f = (i * ny + j) * nz + k
                if wall[f]:
                    continue
                if ((border[0] and (i == 1 or i == nx - 2)) or (border[1] and (j == 1 or j == ny - 2))
                        or (border[2] and (k == 1 or k == nz - 2))):
                    seen[f] = True
                    queue[tail] = f
                    tail += 1
    steps = np.empty(6, dtype=np.int64)
    m = 0
    for axis, stride in ((0, ny * nz), (1, nz), (2, 1)):
        if moves[axis]:
            steps[m] = stride
            steps[m + 1] = -stride
            m += 2
    head = 0
    while head < tail:
        f = queue[head]
        head += 1
        for s in range(m):
            g = f + steps[s]
            if not wall[g] and not seen[g]:
                seen[g] = True
                queue[tail] = g
                tail += 1
    return seen.reshape(walled.shape)


def _label_holes(holes: np.ndarray):
    """ndimage.label of a sparse mask, done over its bounding box only: (labels, objects)
    in the coordinates of the whole grid."""
    lab = np.zeros(holes.shape, dtype=np.int32)
    idx = [np.flatnonzero(holes.any(axis=tuple(o for o in range(3) if o != k))) for k in range(3)]
    box = tuple(slice(int(i[0]), int(i[-1]) + 1) for i in idx)
    sub, _ = ndimage.label(holes[box])
    lab[box] = sub
    objects = [tuple(slice(s.start + b.start, s.stop + b.start) for s, b in zip(sl, box))
               for sl in ndimage.find_objects(sub)]
    return lab, objects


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
    lab, objects = _label_holes(holes)
    for i, sl in enumerate(objects, start=1):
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
        across = [o for o in range(3) if o != axis]
        holes = enclosed(filled, across, across)
        if not holes.any():
            continue
        lab, objects = _label_holes(holes)
        for i, sl in enumerate(objects, start=1):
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
