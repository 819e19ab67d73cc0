"""Isometric views of the real part geometry: hidden surfaces by a painter's algorithm.

Every part is drawn as what it is -- a box (panel or solid), a cylinder or an
extruded profile -- with its holes, placed by its ``transform`` (possibly moved
by an explode offset) and projected orthographically.  Hidden surfaces are
removed by painting whole parts back to front: two parts whose outlines overlap
on the page are ordered by a plane that separates them (a face plane of either
part's box; parts of a kit never interpenetrate), and within a part only the
faces turned towards the camera are painted, which for a convex solid never
overlap.  Holes are drawn on the faces they enter (through holes on both).
The result is a ``Drawing``: flat polygons in painting order, in "view
millimetres" (kit millimetres on the projection plane), ready to be scaled
onto a page.
"""

from __future__ import annotations

import functools
import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from ..kitmodel import Part

TOUCH_MM = 0.5  # parts may touch or overlap this much and still count as separated


@dataclass(frozen=True)
class Camera:
    """An orthographic camera.  ``c``: unit vector from the scene towards the camera."""

    c: np.ndarray
    right: np.ndarray
    up: np.ndarray

    @classmethod
    def from_angles(cls, azimuth_deg: float, elevation_deg: float) -> Camera:
        """azimuth 0: seen from the front (-Y), 90: from the right (+X); elevation from above."""
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        c = np.array([math.cos(el) * math.sin(az), -math.cos(el) * math.cos(az), math.sin(el)])
        forward = -c
        right = np.cross(forward, (0.0, 0.0, 1.0))
        if np.linalg.norm(right) < 1e-9:  # straight down or up: keep x to the right
            right = np.array([1.0, 0.0, 0.0])
        right = right / np.linalg.norm(right)
        up = np.cross(right, forward)
        return cls(c=c, right=right, up=up / np.linalg.norm(up))

    def project(self, pts) -> np.ndarray:
        """(n, 3) kit mm -> (n, 2) view mm."""
        p = np.asarray(pts, dtype=float).reshape(-1, 3)
        return np.column_stack([p @ self.right, p @ self.up])

    def depth(self, pts) -> np.ndarray:
        """Larger is nearer the camera."""
        return np.asarray(pts, dtype=float).reshape(-1, 3) @ self.c


@dataclass(frozen=True)
class Look:
    """How one solid is painted: base fill and outline, and its holes."""

    fill: str  # "#rrggbb"; faces are shaded from it
    stroke: str
    width_pt: float
    hole_fill: str
    hole_stroke: str
    hole_width_pt: float


@dataclass(frozen=True)
class Shading:
    light: tuple[float, float, float]
    ambient: float
    hole_segments: int = 24
    cylinder_segments: int = 40


@dataclass
class Solid:
    """One part to draw: the part, its placement (4x4, part -> kit mm) and its look."""

    part: Part
    matrix: np.ndarray
    look: Look
    key: str = ""

    def __post_init__(self):
        self.matrix = np.asarray(self.matrix, dtype=float).reshape(4, 4)
        if not self.key:
            self.key = self.part.id

    def to_kit(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        return p @ self.matrix[:3, :3].T + self.matrix[:3, 3]

    def corners(self) -> np.ndarray:
        """(8, 3) corners of the part's bounding box in the kit frame."""
        L, W, T = self.part.size_mm
        return self.to_kit([[x, y, z] for x in (0, L) for y in (0, W) for z in (0, T)])

    def centre(self) -> np.ndarray:
        L, W, T = self.part.size_mm
        return self.to_kit([L / 2, W / 2, T / 2])[0]

    def axes(self) -> np.ndarray:
        """(3, 3) rows: the part's x, y, z axes in the kit frame."""
        return self.matrix[:3, :3].T


@dataclass(frozen=True)
class Shape2D:
    points: np.ndarray  # (n, 2) view mm
    fill: str
    stroke: str
    width_pt: float
    key: str  # the solid it belongs to
    kind: str  # "face" | "hole"
    closed: bool = True


@dataclass
class Drawing:
    shapes: list[Shape2D] = field(default_factory=list)  # in painting order
    # key -> candidate points (view mm) for a label, best first
    anchors: dict[str, list[np.ndarray]] = field(default_factory=dict)
    order: list[str] = field(default_factory=list)  # keys, back to front

    def bbox(self) -> tuple[float, float, float, float]:
        if not self.shapes:
            return (0.0, 0.0, 1.0, 1.0)
        pts = np.vstack([s.points for s in self.shapes])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def visible_point(self, key: str) -> tuple[np.ndarray, bool] | None:
        """The first label candidate of ``key`` that no later-painted shape covers, and True;
        the best candidate and False when the solid is hidden altogether."""
        cands = self.anchors.get(key, [])
        if not cands:
            return None
        last = max((i for i, s in enumerate(self.shapes) if s.key == key), default=-1)
        later = [s for s in self.shapes[last + 1:] if s.kind == "face" and s.key != key]
        for p in cands:
            if not any(_inside(p, s.points) for s in later):
                return p, True
        return cands[0], False


def _inside(p, poly: np.ndarray) -> bool:
    x, y = float(p[0]), float(p[1])
    xs, ys = poly[:, 0], poly[:, 1]
    xs2, ys2 = np.roll(xs, -1), np.roll(ys, -1)
    cond = (ys > y) != (ys2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = xs + (y - ys) * (xs2 - xs) / (ys2 - ys)
    return bool(np.count_nonzero(cond & (x < xi)) % 2)


# ---------------------------------------------------------------- colours

def hex_rgb(colour: str) -> tuple[float, float, float]:
    c = colour.lstrip("#")
    return tuple(int(c[i:i + 2], 16) / 255.0 for i in (0, 2, 4))


def rgb_hex(rgb) -> str:
    return "#" + "".join(f"{int(round(min(1.0, max(0.0, v)) * 255)):02x}" for v in rgb)


def shade(colour: str, normal, shading: Shading) -> str:
    """The fill of a face with outward ``normal`` (kit frame) under the template's light."""
    if not colour:
        return ""
    light = np.asarray(shading.light, dtype=float)
    light = light / np.linalg.norm(light)
    n = np.asarray(normal, dtype=float)
    n = n / (np.linalg.norm(n) or 1.0)
    tone = shading.ambient + (1.0 - shading.ambient) * max(0.0, float(n @ light))
    return rgb_hex(np.asarray(hex_rgb(colour)) * tone)


# ---------------------------------------------------------------- geometry of one solid

_BOX_FACES = {  # face: (outward normal, quad corner indices into corners(): x*4 + y*2 + z)
    "top": ((0, 0, 1), (1, 5, 7, 3)),
    "bottom": ((0, 0, -1), (0, 2, 6, 4)),
    "front": ((0, -1, 0), (0, 4, 5, 1)),
    "back": ((0, 1, 0), (2, 3, 7, 6)),
    "left": ((-1, 0, 0), (0, 1, 3, 2)),
    "right": ((1, 0, 0), (4, 6, 7, 5)),
}
_OPPOSITE = {"top": "bottom", "bottom": "top", "front": "back", "back": "front",
             "left": "right", "right": "left"}


@functools.lru_cache(maxsize=256)
def _ring(axis: tuple[float, float, float], n: int) -> np.ndarray:
    """(n, 3) unit circle about ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / (np.linalg.norm(a) or 1.0)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = np.outer(np.cos(t), u) + np.outer(np.sin(t), v)
    ring.flags.writeable = False
    return ring


def _circle3(centre, axis, radius: float, n: int) -> np.ndarray:
    return np.asarray(centre, dtype=float) + radius * _ring(tuple(float(x) for x in axis), n)


def _hole_circles(part: Part, face: str, n: int):
    """(centre, axis) of every hole seen on ``face`` of the part (part frame)."""
    L, W, T = part.size_mm
    out = []
    for h in part.holes:
        if h.face == face:
            out.append((np.asarray(h.position_mm, dtype=float), h))
        elif h.through and _OPPOSITE.get(h.face) == face:
            p = np.asarray(h.position_mm, dtype=float).copy()
            k = {"top": 2, "bottom": 2, "front": 1, "back": 1, "left": 0, "right": 0}[face]
            p[k] = {"top": T, "bottom": 0.0, "front": 0.0, "back": W, "left": 0.0,
                    "right": L}[face]
            out.append((p, h))
    return out


_SAMPLES = sorted(((a, b) for a in (0.1, 0.3, 0.5, 0.7, 0.9) for b in (0.1, 0.3, 0.5, 0.7, 0.9)),
                  key=lambda st: ((st[0] - 0.5) ** 2 + (st[1] - 0.5) ** 2, st))


def _face_samples(quad3: np.ndarray) -> list[np.ndarray]:
    """Points inside a quad (kit mm), nearest its centre first, for label anchors."""
    a, b, c, d = quad3
    return [(1 - s) * (1 - t) * a + s * (1 - t) * b + s * t * c + (1 - s) * t * d
            for s, t in _SAMPLES]


def _hull(pts: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of (n, 2) points, counter-clockwise."""
    p = sorted(set(map(tuple, np.round(pts, 6))))
    if len(p) < 3:
        return np.array(p)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def _solid_shapes(s: Solid, cam: Camera, sh: Shading) -> tuple[list[Shape2D], list[np.ndarray]]:
    """The shapes of one solid in painting order, and its label candidates (kit mm)."""
    part, look = s.part, s.look
    rot = s.matrix[:3, :3]
    shapes: list[Shape2D] = []

    def add_holes(face: str, normal_k):
        for centre, h in _hole_circles(part, face, sh.hole_segments):
            ring = _circle3(centre, FACE_NORMAL[face], h.diameter_mm / 2, sh.hole_segments)
            ring = s.to_kit(ring) + np.asarray(normal_k) * 0.01
            shapes.append(Shape2D(cam.project(ring), look.hole_fill, look.hole_stroke,
                                  look.hole_width_pt, s.key, "hole"))

    if part.shape == "cylinder":
        D, _, length = part.size_mm
        axis_k = rot @ np.array([0.0, 0.0, 1.0])
        n = sh.cylinder_segments
        caps = [s.to_kit(_circle3((D / 2, D / 2, z), (0, 0, 1), D / 2, n)) for z in (0.0, length)]
        hull = _hull(cam.project(np.vstack(caps)))
        side_n = cam.c - (cam.c @ axis_k) * axis_k
        if np.linalg.norm(side_n) < 1e-9:
            side_n = cam.up
        shapes.append(Shape2D(hull, shade(look.fill, side_n, sh), look.stroke, look.width_pt,
                              s.key, "face"))
        mid = s.to_kit([[D / 2, D / 2, 0.0], [D / 2, D / 2, length]])
        for cap, face, nrm in ((caps[0], "bottom", -axis_k), (caps[1], "top", axis_k)):
            if float(nrm @ cam.c) > 1e-6:
                shapes.append(Shape2D(cam.project(cap), shade(look.fill, nrm, sh), look.stroke,
                                      look.width_pt, s.key, "face"))
                add_holes(face, nrm)
        cands = [mid.mean(axis=0)]
        return shapes, cands

    if part.shape == "profile" and len(part.outline) >= 3:
        T = part.size_mm[2]
        poly = np.asarray(part.outline, dtype=float)
        area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        if area < 0:
            poly = poly[::-1]
        walls = []
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            e = b - a
            if np.linalg.norm(e) < 1e-9:
                continue
            nrm = rot @ np.array([e[1], -e[0], 0.0]) / np.linalg.norm(e)
            if float(nrm @ cam.c) <= 1e-6:
                continue
            q = s.to_kit([[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], T], [a[0], a[1], T]])
            walls.append((float(cam.depth(q).mean()), q, nrm))
        for _, q, nrm in sorted(walls, key=lambda w: w[0]):
            shapes.append(Shape2D(cam.project(q), shade(look.fill, nrm, sh), look.stroke,
                                  look.width_pt, s.key, "face"))
        cands = []
        for z, face, nrm in ((T, "top", rot @ np.array([0.0, 0.0, 1.0])),
                             (0.0, "bottom", rot @ np.array([0.0, 0.0, -1.0]))):
            if float(nrm @ cam.c) > 1e-6:
                cap = s.to_kit(np.column_stack([poly, np.full(len(poly), z)]))
                shapes.append(Shape2D(cam.project(cap), shade(look.fill, nrm, sh), look.stroke,
                                      look.width_pt, s.key, "face"))
                add_holes(face, nrm)
                cands.append(cap.mean(axis=0))
        cands.append(s.centre())
        return shapes, cands

    # a box: panels, solid blocks, and anything else
    corners = s.corners()
    cands_scored = []
    for face, (n_part, quad) in _BOX_FACES.items():
        nrm = rot @ np.asarray(n_part, dtype=float)
        facing = float(nrm @ cam.c)
        if facing <= 1e-6:
            continue
        q3 = corners[list(quad)]
        shapes.append(Shape2D(cam.project(q3), shade(look.fill, nrm, sh), look.stroke,
                              look.width_pt, s.key, "face"))
        add_holes(face, nrm)
        p2 = cam.project(q3)
        area2 = 0.5 * abs(float(np.sum(p2[:, 0] * np.roll(p2[:, 1], -1)
                                       - np.roll(p2[:, 0], -1) * p2[:, 1])))
        cands_scored.append((area2, _face_samples(q3)))
    cands_scored.sort(key=lambda c: -c[0])
    cands = [p for _, samples in cands_scored for p in samples]
    return shapes, cands or [s.centre()]


FACE_NORMAL = {face: n for face, (n, _) in _BOX_FACES.items()}


# ---------------------------------------------------------------- painter's order

def _behind(a: Solid, b: Solid, ca: np.ndarray, cb: np.ndarray, cam: Camera) -> bool | None:
    """True if ``a`` must be painted before ``b``; None if no face plane separates them."""
    for axis in np.vstack([a.axes(), b.axes()]):
        s = float(axis @ cam.c)
        if abs(s) < 1e-9:
            continue
        pa, pb = ca @ axis, cb @ axis
        if pa.max() <= pb.min() + TOUCH_MM:  # a on the low side of a plane along axis
            return s > 0
        if pb.max() <= pa.min() + TOUCH_MM:
            return s < 0
    return None


def paint_order(solids: list[Solid], cam: Camera) -> list[int]:
    """Indices of ``solids`` back to front."""
    n = len(solids)
    corners = [s.corners() for s in solids]
    depth = [float(cam.depth(c).mean()) for c in corners]
    boxes2 = []
    for c in corners:
        p = cam.project(c)
        boxes2.append((*p.min(axis=0), *p.max(axis=0)))
    before: list[set[int]] = [set() for _ in range(n)]  # before[j]: indices painted before j
    after: list[set[int]] = [set() for _ in range(n)]
    for i in range(n):
        bi = boxes2[i]
        for j in range(i + 1, n):
            bj = boxes2[j]
            if bi[2] <= bj[0] or bj[2] <= bi[0] or bi[3] <= bj[1] or bj[3] <= bi[1]:
                continue  # their outlines cannot overlap on the page
            r = _behind(solids[i], solids[j], corners[i], corners[j], cam)
            if r is None:
                r = depth[i] < depth[j]
            a, b = (i, j) if r else (j, i)
            before[b].add(a)
            after[a].add(b)
    # Kahn's algorithm, the farthest ready solid first; a cycle is broken at its farthest solid
    waiting = [len(before[j]) for j in range(n)]
    ready = [(depth[j], j) for j in range(n) if waiting[j] == 0]
    heapq.heapify(ready)
    done, order = [False] * n, []
    while len(order) < n:
        if not ready:
            j = min((k for k in range(n) if not done[k]), key=lambda k: (depth[k], k))
            waiting[j] = 0
            heapq.heappush(ready, (depth[j], j))
        _, j = heapq.heappop(ready)
        if done[j]:
            continue
        done[j] = True
        order.append(j)
        for k in after[j]:
            if not done[k]:
                waiting[k] -= 1
                if waiting[k] == 0:
                    heapq.heappush(ready, (depth[k], k))
    return order


def draw_solids(solids: list[Solid], cam: Camera, shading: Shading) -> Drawing:
    """Every solid painted back to front, with label candidates for each."""
    d = Drawing()
    for i in paint_order(solids, cam):
        s = solids[i]
        shapes, cands = _solid_shapes(s, cam, shading)
        d.shapes.extend(shapes)
        d.anchors[s.key] = [cam.project(p)[0] for p in cands]
        d.order.append(s.key)
    return d


def box_half_extent(s: Solid, direction) -> float:
    """Half the solid's extent along a unit ``direction`` (kit frame)."""
    e = np.asarray(direction, dtype=float)
    p = s.corners() @ e
    return float((p.max() - p.min()) / 2)


def hidden(points, solids: list[Solid], cam: Camera, eps_mm: float = 0.3) -> np.ndarray:
    """(n,) bool: which kit points (n, 3) a solid hides from the camera (or holds inside).

    A ray from each point towards the camera is tested against every solid's box
    (slab test in the part frame, the box shrunk by ``eps_mm`` so that a point on a
    surface stays visible).  Used for hardware, which is not part of the painting.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.zeros(len(pts), dtype=bool)
    for s in solids:
        rot, t = s.matrix[:3, :3], s.matrix[:3, 3]
        size = np.asarray(s.part.size_mm, dtype=float)
        lo, hi = np.full(3, eps_mm), size - eps_mm
        if np.any(hi <= lo):
            continue
        o = (pts - t) @ rot  # part frame
        dl = rot.T @ cam.c
        t_in = np.full(len(pts), -np.inf)
        t_out = np.full(len(pts), np.inf)
        for k in range(3):
            if abs(dl[k]) < 1e-12:
                inside = (o[:, k] > lo[k]) & (o[:, k] < hi[k])
                t_in = np.where(inside, t_in, np.inf)
                continue
            a, b = (lo[k] - o[:, k]) / dl[k], (hi[k] - o[:, k]) / dl[k]
            t_in = np.maximum(t_in, np.minimum(a, b))
            t_out = np.minimum(t_out, np.maximum(a, b))
        out |= (t_out > t_in) & (t_out > 0)
    return out
