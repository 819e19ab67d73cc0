"""How faithful a kit is to its input mesh (kit-format.md, "How faithful a kit is").

Two shares, both measured on points sampled evenly (area-weighted, fixed seed):

coverage   points on the input surface (mapped through ``model_to_kit``) that lie
           within the tolerance of some part's surface (any part, completed or not);
precision  points on the surfaces of the parts the model contained (``completed``
           false) that lie within the tolerance of the input surface.

The tolerance is t = max(10 mm, 1% of the kit's bounding-box diagonal); for a
panel it is at least T/2 + 2 mm, because a surface-only input panel (one sheet of
triangles, zero thickness) gains thickness in the kit and then lies T/2 inside it.
A part's tolerance is used both for input points near it and for its own sample
points.

Part solids: ``transform`` applied to [0, L] x [0, W] x [0, T].  Cylinders are
measured as cylinders (diameter D = size_mm[0], axis along part Z through
(D/2, D/2)); panels, profiles and any other shape as their boxes.  The panel
rule applies to shapes "panel" and "profile"; T is the part's ``thickness_mm``
(or its smallest size when that is missing), never more than its smallest
size, so a solid leg stored as a "panel" 40 x 40 x 700 gets 20 + 2 mm.

Distances are exact: point to box (or cylinder) surface in closed form, and point
to input surface by a KD tree over the centroids of the input triangles cut by
longest-edge bisection to pieces about twice the tolerance long (coarser when a
mesh would make more than 100,000 pieces), with an exact point-to-triangle test
for the points the centroids cannot decide.  About 0.1-1 s per model.

``primitive_coverage`` is the coverage measure for the axis-aligned primitive
boxes of ``inspect``; ``part_recall_precision`` matches true part boxes (e.g. the
OBJ groups of the IKEA models) to found part boxes one to one by IoU.
"""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np

log = logging.getLogger(__name__)

MIN_TOLERANCE_MM = 10.0  # t is never below 10 mm
DIAGONAL_SHARE = 0.01  # ... nor below 1% of the kit's bounding-box diagonal
PANEL_MARGIN_MM = 2.0  # a panel's tolerance is at least T/2 + 2 mm
PANEL_SHAPES = ("panel", "profile")  # shapes that get the T/2 + 2 mm rule
FAITHFUL_SHARE = 0.9  # coverage and precision of a faithful kit
DEFAULT_SAMPLES = 20000
IOU_MATCH = 0.5  # a found part matches a true part at box IoU >= 0.5
THIN_PAD_SHARE = 0.02  # thin sides padded to 2% of the model's largest extent


# ---------------------------------------------------------------- solids

class _Solid:
    """One part solid: its frame, size, shape and tolerance."""

    __slots__ = ("inv", "matrix", "size", "shape", "tol", "key")

    def __init__(self, matrix: np.ndarray, size, shape: str, tol: float, key=""):
        self.matrix = np.asarray(matrix, dtype=float).reshape(4, 4)
        self.inv = np.linalg.inv(self.matrix)
        self.size = np.maximum(np.asarray(size, dtype=float), 0.0)
        self.shape = shape
        self.tol = float(tol)
        self.key = key

    def local(self, pts: np.ndarray) -> np.ndarray:
        return pts @ self.inv[:3, :3].T + self.inv[:3, 3]

    def surface_distance(self, pts: np.ndarray) -> np.ndarray:
        """(n,) unsigned distance from kit-frame points (n, 3) to this solid's surface."""
        q = self.local(pts)
        if self.shape == "cylinder":
            return _cylinder_surface_distance(q, self.size)
        return _box_surface_distance(q, self.size)

    def area(self) -> float:
        L, W, T = self.size
        if self.shape == "cylinder":
            r = 0.5 * (L + W) / 2
            return float(2 * math.pi * r * T + 2 * math.pi * r * r)
        return float(2 * (L * W + L * T + W * T))

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count, 3) points evenly on the surface, kit frame."""
        if count <= 0:
            return np.zeros((0, 3))
        L, W, T = self.size
        if self.shape == "cylinder":
            r = 0.5 * (L + W) / 2
            lateral, cap = 2 * math.pi * r * T, math.pi * r * r
            tot = lateral + 2 * cap
            if tot <= 0:
                return np.zeros((0, 3))
            u = rng.random((count, 3))
            which = np.searchsorted(np.cumsum([lateral, cap, cap]) / tot, u[:, 0], side="right")
            which = np.minimum(which, 2)
            ang = 2 * math.pi * u[:, 1]
            rad = np.where(which == 0, r, r * np.sqrt(u[:, 2]))
            z = np.where(which == 0, u[:, 2] * T, np.where(which == 1, 0.0, T))
            q = np.column_stack([r + rad * np.cos(ang), r + rad * np.sin(ang), z])
        else:
            faces_area = np.array([W * T, W * T, L * T, L * T, L * W, L * W])
            tot = faces_area.sum()
            if tot <= 0:
                return np.zeros((0, 3))
            u = rng.random((count, 3))
            which = np.searchsorted(np.cumsum(faces_area) / tot, u[:, 0], side="right")
            which = np.minimum(which, 5)
            axis = which // 2  # 0: x faces, 1: y faces, 2: z faces
            side = which % 2
            q = np.empty((count, 3))
            for ax in range(3):
                m = axis == ax
                others = [a for a in range(3) if a != ax]
                q[m, ax] = side[m] * self.size[ax]
                q[m, others[0]] = u[m, 1] * self.size[others[0]]
                q[m, others[1]] = u[m, 2] * self.size[others[1]]
        return q @ self.matrix[:3, :3].T + self.matrix[:3, 3]

    def corners(self) -> np.ndarray:
        L, W, T = self.size
        c = np.array([[x, y, z] for x in (0, L) for y in (0, W) for z in (0, T)], dtype=float)
        return c @ self.matrix[:3, :3].T + self.matrix[:3, 3]


def _box_surface_distance(q: np.ndarray, size: np.ndarray) -> np.ndarray:
    half = size / 2.0
    d = np.abs(q - half) - half
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    inner = d.max(axis=1)
    return np.where(inner > 0, outside, -inner)


def _cylinder_surface_distance(q: np.ndarray, size: np.ndarray) -> np.ndarray:
    r = 0.5 * (size[0] + size[1]) / 2
    radial = np.hypot(q[:, 0] - size[0] / 2, q[:, 1] - size[1] / 2)
    dr = radial - r
    dz = np.maximum(-q[:, 2], q[:, 2] - size[2])
    inside = (dr <= 0) & (dz <= 0)
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    return np.where(inside, np.minimum(-dr, -dz), outside)


def base_tolerance(diagonal_mm: float) -> float:
    """t = max(10 mm, 1% of the kit's bounding-box diagonal)."""
    return max(MIN_TOLERANCE_MM, DIAGONAL_SHARE * float(diagonal_mm))


def panel_tolerance(t_mm: float, thickness_mm: float) -> float:
    """A panel's tolerance: at least T/2 + 2 mm."""
    return max(t_mm, thickness_mm / 2.0 + PANEL_MARGIN_MM)


def _kit_solids(kit: dict) -> tuple[list[_Solid], list[bool], float, float]:
    parts = [p for p in kit.get("parts", []) if p.get("size_mm") and p.get("transform")]
    raw = []
    for p in parts:
        m = np.asarray(p["transform"], dtype=float).reshape(4, 4)
        raw.append((p, m, np.asarray(p["size_mm"], dtype=float)))
    if not raw:
        return [], [], 0.0, MIN_TOLERANCE_MM
    probe = [_Solid(m, s, "box", 0.0) for _, m, s in raw]
    corners = np.concatenate([s.corners() for s in probe])
    diag = float(np.linalg.norm(corners.max(0) - corners.min(0)))
    t = base_tolerance(diag)
    solids, completed = [], []
    for p, m, s in raw:
        shape = p.get("shape", "panel")
        tol = t
        if shape in PANEL_SHAPES:
            thick = p.get("thickness_mm")
            thick = float(thick) if isinstance(thick, (int, float)) and thick > 0 \
                else float(np.min(s))
            tol = panel_tolerance(t, min(thick, float(np.min(s))))
        solids.append(_Solid(m, s, "cylinder" if shape == "cylinder" else "box", tol,
                             key=p.get("id", "")))
        completed.append(bool(p.get("completed", False)))
    return solids, completed, diag, t


# ---------------------------------------------------------------- input surface

def _triangles(vertices_kit: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices_kit, dtype=float)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return v[f]


def _areas(tris: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                axis=1)


def sample_triangles(tris: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """(count, 3) points evenly (area-weighted) on triangles (n, 3, 3), fixed seed."""
    areas = _areas(tris)
    total = float(areas.sum())
    if count <= 0 or len(tris) == 0 or not total > 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    cum = np.cumsum(areas) / total
    idx = np.minimum(np.searchsorted(cum, rng.random(count), side="right"), len(tris) - 1)
    r1, r2 = rng.random(count), rng.random(count)
    flip = r1 + r2 > 1.0
    r1[flip], r2[flip] = 1.0 - r1[flip], 1.0 - r2[flip]
    t = tris[idx]
    return t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])


def _bisect(tris: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    """Split triangles at the midpoint of their longest edge until no edge exceeds max_edge.

    Returns the pieces (k, 3, 3) and, for each, the index of the triangle it came from.
    """
    done, done_ids = [], []
    work, ids = tris, np.arange(len(tris))
    lim = max_edge * max_edge
    while len(work):
        e = np.empty((len(work), 3))
        for i in range(3):
            d = work[:, (i + 1) % 3] - work[:, i]
            e[:, i] = np.einsum("ij,ij->i", d, d)
        k = np.argmax(e, axis=1)
        ok = e[np.arange(len(work)), k] <= lim
        done.append(work[ok])
        done_ids.append(ids[ok])
        if ok.all():
            break
        w, k, ids = work[~ok], k[~ok], ids[~ok]
        order = (np.arange(3)[None, :] + k[:, None]) % 3  # longest edge first: v0-v1
        r = np.take_along_axis(w, order[:, :, None], axis=1)
        mid = 0.5 * (r[:, 0] + r[:, 1])
        n = len(w)
        work = np.empty((2 * n, 3, 3))
        work[:n, 0], work[:n, 1], work[:n, 2] = r[:, 0], mid, r[:, 2]
        work[n:, 0], work[n:, 1], work[n:, 2] = mid, r[:, 1], r[:, 2]
        ids = np.concatenate([ids, ids])
    if not done:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
    return np.concatenate(done), np.concatenate(done_ids)


def estimate_pieces(tris: np.ndarray, max_edge: float) -> float:
    """About how many pieces ``_bisect`` makes: by area, and by length for slivers."""
    if not len(tris):
        return 0.0
    longest = np.sqrt(np.max([np.einsum("ij,ij->i", d, d) for d in
                              (tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1],
                               tris[:, 0] - tris[:, 2])], axis=0))
    by_area = 4.0 * _areas(tris) / max_edge ** 2
    by_length = 4.0 * longest / max_edge
    return float(np.maximum(1.0, by_area + by_length).sum())


def point_triangle_distance(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(n,) exact distance from points p (n, 3) to triangles tri (n, 3, 3), pairwise.

    Ericson, Real-Time Collision Detection, 5.1.5 (closest point on a triangle),
    vectorised; degenerate triangles fall back to their edges.
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        closest = a + ab * v[:, None] + ac * w[:, None]  # inside the face region
        # edge regions
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    m_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    closest = np.where(m_bc[:, None], b + (c - b) * t_bc[:, None], closest)
    closest = np.where(m_ac[:, None], a + ac * t_ac[:, None], closest)
    # vertex and edge regions, applied so that Ericson's order of tests wins
    closest = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, closest)
    closest = np.where(m_ab[:, None], a + ab * t_ab[:, None], closest)
    closest = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, closest)
    closest = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, closest)
    dist = np.linalg.norm(p - closest, axis=1)
    bad = ~np.isfinite(dist)
    if bad.any():  # degenerate triangle: the nearest of its three edges
        dist[bad] = np.min([_segment_distance(p[bad], s, e) for s, e in
                            ((a[bad], b[bad]), (b[bad], c[bad]), (c[bad], a[bad]))], axis=0)
    return dist


def _segment_distance(p, s, e):
    d = e - s
    dd = np.einsum("ij,ij->i", d, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip(np.einsum("ij,ij->i", p - s, d) / dd, 0.0, 1.0)
    t = np.where(dd > 0, t, 0.0)
    return np.linalg.norm(p - (s + d * t[:, None]), axis=1)


class SurfaceIndex:
    """Answers "is this point within r of the input surface?" exactly.

    The input triangles are bisected into pieces no longer than ``max_edge_mm``
    and a KD tree holds the pieces' centroids; every point of a piece lies within
    ``rho`` of its centroid.  A point whose nearest centroid is within r is within
    r of the surface (the centroid lies on it); one whose nearest centroid is
    farther than r + rho is not.  The rest get exact point-to-triangle distances,
    first to the triangles of their nearest pieces, then to every triangle with a
    piece within r + rho.
    """

    K_NEAREST = 16

    def __init__(self, tris: np.ndarray, max_edge_mm: float, max_pieces: int = 100_000):
        from scipy.spatial import cKDTree

        self.tris = np.asarray(tris, dtype=float).reshape(-1, 3, 3)
        # keep the number of pieces bounded: coarser pieces only widen the band of
        # points that need the exact test; the answer stays exact
        for _ in range(12):
            est = estimate_pieces(self.tris, max_edge_mm)
            if est <= max_pieces:
                break
            max_edge_mm *= min(2.0, max(1.1, math.sqrt(est / max_pieces)))
        self.max_edge_mm = float(max_edge_mm)
        if len(self.tris):
            self.pieces, self.piece_tri = _bisect(self.tris, max_edge_mm)
        else:
            self.pieces, self.piece_tri = np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
        centroids = self.pieces.mean(axis=1)
        if len(self.pieces):
            self.rho = float(np.sqrt(np.max(np.einsum(
                "ijk,ijk->ij", self.pieces - centroids[:, None, :],
                self.pieces - centroids[:, None, :]))))
            self.tree = cKDTree(centroids)
        else:
            self.rho, self.tree = 0.0, None

    def _exact_min(self, pts, q_idx, tri_idx, n):
        dist = np.full(n, np.inf)
        chunk = 500_000
        for s in range(0, len(q_idx), chunk):
            q_s, t_s = q_idx[s:s + chunk], tri_idx[s:s + chunk]
            np.minimum.at(dist, q_s, point_triangle_distance(pts[q_s], self.tris[t_s]))
        return dist

    def within(self, pts: np.ndarray, radius) -> np.ndarray:
        """(n,) bool: is point i (pts (n, 3)) within radius[i] of the surface."""
        pts = np.asarray(pts, dtype=float).reshape(-1, 3)
        radius = np.broadcast_to(np.asarray(radius, dtype=float), (len(pts),))
        if self.tree is None or not len(pts):
            return np.zeros(len(pts), dtype=bool)
        d, _ = self.tree.query(pts)
        hit = d <= radius
        unsure = np.flatnonzero(~hit & (d <= radius + self.rho))
        if not len(unsure):
            return hit
        # 1. the triangles of the nearest pieces: settles most points that are within
        k = min(self.K_NEAREST, len(self.pieces))
        _, nn = self.tree.query(pts[unsure], k=k)
        nn = np.asarray(nn).reshape(len(unsure), k)
        q_idx = np.repeat(np.arange(len(unsure)), k)
        dist = self._exact_min(pts[unsure], q_idx, self.piece_tri[nn.ravel()], len(unsure))
        ok = dist <= radius[unsure]
        hit[unsure[ok]] = True
        unsure = unsure[~ok]
        # 2. every triangle with a piece in reach, each triangle once per point
        step = 2000
        for s in range(0, len(unsure), step):
            u = unsure[s:s + step]
            lists = self.tree.query_ball_point(pts[u], radius[u] + self.rho)
            counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(lists))
            if not counts.sum():
                continue
            qi = np.repeat(np.arange(len(u)), counts)
            pi = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.int64,
                             count=int(counts.sum()))
            key = np.unique(qi * len(self.tris) + self.piece_tri[pi])
            dist = self._exact_min(pts[u], key // len(self.tris), key % len(self.tris), len(u))
            hit[u] = dist <= radius[u]
        return hit


# ---------------------------------------------------------------- the measures

def _covered(points: np.ndarray, solids: list[_Solid]) -> np.ndarray:
    covered = np.zeros(len(points), dtype=bool)
    for s in solids:
        todo = np.flatnonzero(~covered)
        if not len(todo):
            break
        covered[todo] = s.surface_distance(points[todo]) <= s.tol
    return covered


def _map(vertices: np.ndarray, model_to_kit) -> np.ndarray:
    m = np.asarray(model_to_kit, dtype=float).reshape(4, 4)
    v = np.asarray(vertices, dtype=float)
    return v @ m[:3, :3].T + m[:3, 3]


def fidelity(mesh_vertices, mesh_faces, model_to_kit, kit_json_dict: dict,
             samples: int = DEFAULT_SAMPLES, seed: int = 0) -> dict:
    """Coverage and precision of a kit against its input mesh (kit-format.md).

    mesh_vertices : (n, 3) float, the input file's coordinates
    mesh_faces : (m, 3) int
    model_to_kit : (4, 4) row-major, file coordinates to the kit frame (mm)
    kit_json_dict : kit.json as a dict (``parts`` with ``size_mm``, ``transform``,
        ``shape``, ``completed``)

    Returns a dict: ``coverage``, ``precision``, ``tolerance_mm`` (the base t),
    ``faithful_surface`` (both >= 0.9), ``kit_diagonal_mm``, ``samples``, ``parts``
    (per part: id, tolerance_mm, precision, covers = share of input points it covers).
    """
    solids, completed, diag, t = _kit_solids(kit_json_dict)
    tris = _triangles(_map(mesh_vertices, model_to_kit), mesh_faces)
    out = {"coverage": 0.0, "precision": 0.0, "tolerance_mm": t, "kit_diagonal_mm": diag,
           "samples": int(samples), "seed": int(seed), "faithful_surface": False,
           "input_area_mm2": float(_areas(tris).sum()) if len(tris) else 0.0,
           "cylinders": "as cylinders", "parts": []}
    if not solids or not len(tris):
        return out
    pts = sample_triangles(tris, samples, seed)
    covered = _covered(pts, solids)
    out["coverage"] = float(covered.mean()) if len(pts) else 0.0
    # precision: points on the parts the model contained
    real = [s for s, c in zip(solids, completed, strict=True) if not c]
    areas = np.array([s.area() for s in real])
    per_part = []
    if real and areas.sum() > 0:
        index = SurfaceIndex(tris, max_edge_mm=2.0 * t)
        rng = np.random.default_rng(seed + 1)
        counts = rng.multinomial(samples, areas / areas.sum())
        q_all, r_all, owner = [], [], []
        for i, (s, n) in enumerate(zip(real, counts, strict=True)):
            q = s.sample(int(n), rng)
            q_all.append(q)
            r_all.append(np.full(len(q), s.tol))
            owner.append(np.full(len(q), i))
        q_all = np.concatenate(q_all)
        r_all = np.concatenate(r_all)
        owner = np.concatenate(owner)
        hit = index.within(q_all, r_all)
        out["precision"] = float(hit.mean()) if len(hit) else 0.0
        for i, s in enumerate(real):
            m = owner == i
            per_part.append({"id": s.key, "tolerance_mm": s.tol, "samples": int(m.sum()),
                             "precision": float(hit[m].mean()) if m.any() else None})
    for s, c in zip(solids, completed, strict=True):
        if c:
            per_part.append({"id": s.key, "tolerance_mm": s.tol, "samples": 0,
                             "precision": None, "completed": True})
    out["parts"] = sorted(per_part, key=lambda d: d["id"])
    out["faithful_surface"] = bool(out["coverage"] >= FAITHFUL_SHARE
                                   and out["precision"] >= FAITHFUL_SHARE)
    return out


def primitive_coverage(mesh_vertices_kit, faces, boxes_mm, samples: int = DEFAULT_SAMPLES,
                       seed: int = 0) -> dict:
    """The coverage measure for axis-aligned boxes (the primitives of ``inspect``).

    mesh_vertices_kit : (n, 3) float, already in the kit frame (mm)
    faces : (m, 3) int
    boxes_mm : iterable of (min_mm, max_mm) pairs, or an (k, 2, 3) array

    t is max(10 mm, 1% of the diagonal of the boxes' bounding box); a box whose
    smallest extent is at most a third of its middle one counts as a panel and
    gets at least T/2 + 2 mm, T its smallest extent.  Returns ``coverage``,
    ``tolerance_mm``, ``samples``, ``boxes``.
    """
    boxes = np.asarray([np.asarray(b, dtype=float).reshape(2, 3) for b in boxes_mm]
                       ).reshape(-1, 2, 3)
    tris = _triangles(mesh_vertices_kit, faces)
    if not len(boxes) or not len(tris):
        return {"coverage": 0.0, "tolerance_mm": MIN_TOLERANCE_MM, "samples": int(samples),
                "boxes": int(len(boxes))}
    lo, hi = boxes[:, 0], boxes[:, 1]
    diag = float(np.linalg.norm(hi.max(0) - lo.min(0)))
    t = base_tolerance(diag)
    solids = []
    for a, b in zip(lo, hi, strict=True):
        ext = np.sort(b - a)
        tol = panel_tolerance(t, ext[0]) if ext[0] <= ext[1] / 3.0 else t
        m = np.eye(4)
        m[:3, 3] = a
        solids.append(_Solid(m, b - a, "box", tol))
    pts = sample_triangles(tris, samples, seed)
    cov = float(_covered(pts, solids).mean()) if len(pts) else 0.0
    return {"coverage": cov, "tolerance_mm": t, "samples": int(samples),
            "boxes": int(len(boxes))}


# ---------------------------------------------------------------- part matching

def _pad(boxes: np.ndarray, pad_mm: float) -> np.ndarray:
    lo, hi = boxes[:, 0].copy(), boxes[:, 1].copy()
    ext = hi - lo
    thin = ext < pad_mm
    grow = np.where(thin, (pad_mm - ext) / 2.0, 0.0)
    return np.stack([lo - grow, hi + grow], axis=1)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) IoU of axis-aligned boxes a (n, 2, 3) and b (k, 2, 3)."""
    lo = np.maximum(a[:, None, 0], b[None, :, 0])
    hi = np.minimum(a[:, None, 1], b[None, :, 1])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    va = np.prod(a[:, 1] - a[:, 0], axis=1)
    vb = np.prod(b[:, 1] - b[:, 0], axis=1)
    union = va[:, None] + vb[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return iou


def part_recall_precision(true_boxes, found_boxes, largest_extent_mm: float,
                          iou_min: float = IOU_MATCH) -> dict:
    """One-to-one matching of true part boxes to found part boxes by IoU.

    true_boxes, found_boxes : iterables of (min_mm, max_mm), axis-aligned, kit frame
    largest_extent_mm : the model's largest extent; sides of either box thinner than
        2% of it are padded (symmetrically) to that, so a 3 mm back panel and an
        18 mm reading of it can still match.

    Hungarian assignment (scipy ``linear_sum_assignment``) on the IoU: pairs under
    iou_min weigh 0, the others 1 + IoU, so the assignment makes as many matches as
    it can and, among those, prefers the higher IoUs.  Returns ``recall``
    (matches / true), ``precision`` (matches / found), ``matched``, ``true``,
    ``found``, ``mean_iou`` (over matches) and ``pairs`` [[true index, found index,
    IoU], ...].
    """
    from scipy.optimize import linear_sum_assignment

    tb = np.asarray([np.asarray(b, dtype=float).reshape(2, 3) for b in true_boxes]
                    ).reshape(-1, 2, 3)
    fb = np.asarray([np.asarray(b, dtype=float).reshape(2, 3) for b in found_boxes]
                    ).reshape(-1, 2, 3)
    pad = THIN_PAD_SHARE * float(largest_extent_mm)
    out = {"true": int(len(tb)), "found": int(len(fb)), "matched": 0, "recall": 0.0,
           "precision": 0.0, "mean_iou": 0.0, "pairs": [], "pad_mm": pad,
           "iou_min": float(iou_min)}
    if not len(tb) or not len(fb):
        return out
    iou = box_iou(_pad(tb, pad), _pad(fb, pad))
    # weight 1 + IoU for a pair that can match, 0 otherwise: the assignment first
    # makes as many matches as it can, then prefers the better-fitting ones
    weight = np.where(iou >= iou_min, 1.0 + iou, 0.0)
    rows, cols = linear_sum_assignment(weight, maximize=True)
    pairs = [[int(r), int(c), float(iou[r, c])] for r, c in zip(rows, cols, strict=True)
             if iou[r, c] >= iou_min]
    pairs.sort()
    n = len(pairs)
    out.update(matched=n, recall=n / len(tb), precision=n / len(fb), pairs=pairs,
               mean_iou=float(np.mean([p[2] for p in pairs])) if pairs else 0.0)
    return out


def kit_part_boxes(kit_json_dict: dict, include_completed: bool = False) -> list:
    """Axis-aligned kit-frame boxes (min, max) of the kit's parts, in kit.json order."""
    boxes = []
    for p in kit_json_dict.get("parts", []):
        if p.get("completed") and not include_completed:
            continue
        s = _Solid(np.asarray(p["transform"], dtype=float), p["size_mm"], "box", 0.0)
        c = s.corners()
        boxes.append((c.min(0), c.max(0)))
    return boxes


def group_boxes(mesh_vertices, mesh_faces, group_ids, model_to_kit) -> list:
    """Kit-frame boxes (min, max) of each face group's vertices, by group id order."""
    v = _map(mesh_vertices, model_to_kit)
    f = np.asarray(mesh_faces, dtype=np.int64).reshape(-1, 3)
    g = np.asarray(group_ids)
    boxes = []
    for gid in np.unique(g):
        idx = np.unique(f[g == gid])
        if len(idx):
            boxes.append((v[idx].min(0), v[idx].max(0)))
    return boxes
