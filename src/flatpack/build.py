"""Parametric solids: every part becomes a build123d solid with its holes cut.

A part's solid is built in its PART frame (kitmodel, kit-format.md) from the
part record alone, with build123d's algebra API (shapes and operators, no
builder contexts with hidden state):

- ``panel``: the box [0, L] x [0, W] x [0, T];
- ``cylinder``: ``size_mm`` = [D, D, length], axis along Z through (D/2, D/2),
  from z = 0 to z = length;
- ``profile``: the closed polygon ``part.outline`` (part x, y) extruded from
  z = 0 to z = T.

Each hole is a cylinder of the hole's diameter that starts ``HOLE_LEAD_MM``
outside its face (no coplanar faces for the boolean to trip on) and ends
``depth_mm`` into the material along ``axis``; a through hole runs past the far
face.  Every kind -- ``drill``, ``cup`` (35 mm hinge cup), ``housing`` (cam
housing) -- is modelled FLAT-BOTTOMED: no 118-degree drill tip.  A drill's
``depth_mm`` is then the full-diameter depth that ``drilling.csv`` and the DXF
layers promise, a hole's volume is exactly pi r^2 depth, and the 2 mm wall the
joints leave is the wall in the model.  build123d's ``Hole`` is not used: it is
centred on its location and cuts twice its depth.  All hole tools of a part go
into ONE boolean cut (OCCT's general fuse intersects them together, which is
both faster and more robust than fusing them first or cutting one by one).

A hole is checked before it is cut; a hole that is not on the face it names,
points out of the material, or -- blind -- would break through the far face
raises ``GeometryError`` (a ``ValueError`` and a ``FabricationError``, exit
code 5).  ``hole_wall_mm`` tells how much material a blind hole leaves.

``placed_solid`` moves a copy into the kit frame by ``part.transform``.  Built
solids are cached by their geometry (shape, size, outline, holes -- not label
or material), so the four identical legs of a table are built once; every
call still returns its own wrapper, and every placed solid its own copy of the
topology (a STEP writer would otherwise merge identical solids into one
product and lose their labels).

Imports of build123d/OCP (seconds) happen inside the functions, so importing
this module is cheap.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from .errors import FabricationError
from .kitmodel import FACE_AXIS, Hole

if TYPE_CHECKING:  # pragma: no cover
    from build123d import Part as B3dPart
    from build123d import Solid

    from .kitmodel import Part

HOLE_KINDS = ("drill", "cup", "housing")
SHAPES = ("panel", "cylinder", "profile")
# a hole tool starts this far outside its face and a through hole ends this far
# beyond the far face: the cut never meets a face exactly in its own plane
HOLE_LEAD_MM = 1.0
# a hole's centre may lie this far off the face it names (positions are rounded
# to 1e-4 mm in kit.json; joints compute them in floating point)
ON_FACE_TOL_MM = 0.01
# a blind hole leaving less material than this breaks through the far face
BREAKTHROUGH_MM = 0.01
CACHE_SIZE = 256


class GeometryError(FabricationError, ValueError):
    """A part that cannot be built as specified (a hole off its face, a breakthrough...)."""

    stage = "build"


# ---------------------------------------------------------------- checks


def _unit(v, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(3)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < 1e-9:
        raise GeometryError(f"{what}: the axis {tuple(v)} has no direction")
    return a / n


def _outline(part: Part) -> np.ndarray:
    """(n, 2) polygon of a profile part, without a repeated closing point."""
    pts = np.asarray(part.outline, dtype=float).reshape(-1, 2)
    if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    if len(pts) < 3 or not np.all(np.isfinite(pts)):
        raise GeometryError(f"{part.label}: a profile needs a closed outline of >= 3 points")
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if abs(area) < 1e-6:
        raise GeometryError(f"{part.label}: the profile outline encloses no area")
    return pts


def _check_size(part: Part) -> tuple[float, float, float]:
    if part.shape not in SHAPES:
        raise GeometryError(f"{part.label}: unknown shape {part.shape!r} "
                            f"(known: {', '.join(SHAPES)})")
    L, W, T = (float(v) for v in part.size_mm)
    if not all(math.isfinite(v) and v > 0 for v in (L, W, T)):
        raise GeometryError(f"{part.label}: size {part.size_mm} must be positive")
    if part.shape == "cylinder" and abs(L - W) > 1e-6:
        raise GeometryError(f"{part.label}: a cylinder's size is [D, D, length], got "
                            f"{part.size_mm}")
    return L, W, T


def _exit_distance(part: Part, p: np.ndarray, a: np.ndarray) -> float:
    """How far the ray p + t a (p on the surface, a unit, pointing in) runs in the material."""
    L, W, T = (float(v) for v in part.size_mm)
    ts = []
    hi = np.array([L, W, T])
    if part.shape == "panel":
        axes = range(3)
    else:  # cylinder and profile: only the z slab is a pair of planes
        axes = (2,)
    for i in axes:
        if a[i] > 1e-12:
            ts.append((hi[i] - p[i]) / a[i])
        elif a[i] < -1e-12:
            ts.append(-p[i] / a[i])
    if part.shape == "cylinder":
        r = L / 2
        d = p[:2] - (r, r)
        u = a[:2]
        uu = float(u @ u)
        if uu > 1e-12:  # |d + t u| = r, the larger root
            b = float(d @ u)
            disc = b * b - uu * (float(d @ d) - r * r)
            ts.append((-b + math.sqrt(max(disc, 0.0))) / uu)
    elif part.shape == "profile":
        u = a[:2]
        if float(u @ u) > 1e-12:
            pts = _outline(part)
            q = np.roll(pts, -1, axis=0)
            e = q - pts  # edges pts[i] -> q[i]
            den = u[0] * e[:, 1] - u[1] * e[:, 0]
            w = pts - p[:2]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
                s = (w[:, 0] * u[1] - w[:, 1] * u[0]) / den
            ok = (np.abs(den) > 1e-12) & (s >= -1e-9) & (s <= 1 + 1e-9) & (t > 1e-6)
            if ok.any():
                ts.append(float(t[ok].min()))
    return max(0.0, min(ts)) if ts else math.inf


def _check_hole(part: Part, i: int | str, hole: Hole) -> tuple[np.ndarray, np.ndarray, float]:
    """(entry point, unit axis, material along the axis) of a hole, or GeometryError."""
    what = f"{part.label}: hole {i} ({hole.face}, connector {hole.connector})"
    if hole.kind not in HOLE_KINDS:
        raise GeometryError(f"{what}: unknown kind {hole.kind!r} (known: {', '.join(HOLE_KINDS)})")
    if not (math.isfinite(hole.diameter_mm) and hole.diameter_mm > 0):
        raise GeometryError(f"{what}: diameter {hole.diameter_mm} must be positive")
    if not hole.through and not (math.isfinite(hole.depth_mm) and hole.depth_mm > 0):
        raise GeometryError(f"{what}: depth {hole.depth_mm} must be positive")
    p = np.asarray(hole.position_mm, dtype=float).reshape(3)
    a = _unit(hole.axis, what)
    L, W, T = (float(v) for v in part.size_mm)
    planes = {"top": (2, T), "bottom": (2, 0.0), "front": (1, 0.0), "back": (1, W),
              "left": (0, 0.0), "right": (0, L)}
    if hole.face not in planes:
        raise GeometryError(f"{what}: unknown face {hole.face!r}")
    if not np.all(np.isfinite(p)) or np.any(p < -ON_FACE_TOL_MM) or \
            np.any(p > np.array([L, W, T]) + ON_FACE_TOL_MM):
        raise GeometryError(f"{what}: centre {tuple(p)} lies outside the part "
                            f"[0, {L:g}] x [0, {W:g}] x [0, {T:g}]")
    if part.shape == "cylinder" and hole.face in ("top", "bottom") and \
            math.hypot(p[0] - L / 2, p[1] - L / 2) > L / 2 + ON_FACE_TOL_MM:
        raise GeometryError(f"{what}: centre {tuple(p)} lies outside the {hole.face} disc")
    edge_of_profile = part.shape == "profile" and hole.face not in ("top", "bottom")
    if not edge_of_profile:  # a profile's edge faces are its outline, not box planes
        k, v = planes[hole.face]
        if abs(p[k] - v) > ON_FACE_TOL_MM:
            raise GeometryError(f"{what}: centre {tuple(p)} is not on the {hole.face} face "
                                f"({'xyz'[k]} = {v:g})")
        if float(a @ np.asarray(FACE_AXIS[hole.face])) <= 1e-9:
            raise GeometryError(f"{what}: axis {tuple(hole.axis)} does not point into the "
                                f"material from the {hole.face} face")
    extent = _exit_distance(part, p, a)
    if not hole.through and hole.depth_mm >= extent - BREAKTHROUGH_MM:
        raise GeometryError(f"{what}: a blind hole {hole.depth_mm:g} mm deep breaks through "
                            f"the far face ({extent:g} mm of material along its axis)")
    return p, a, extent


def hole_wall_mm(part: Part, hole: Hole) -> float:
    """Material left beyond a blind hole along its axis (0 for a through hole).

    Raises ``GeometryError`` for a hole that is off its face or breaks through.
    """
    i = part.holes.index(hole) if hole in part.holes else "?"
    _, _, extent = _check_hole(part, i, hole)
    return 0.0 if hole.through else extent - float(hole.depth_mm)


# ---------------------------------------------------------------- solids


def _geometry_key(part: Part) -> tuple:
    """Everything the solid depends on, as plain rounded floats (hashable)."""
    def r(v):
        return round(float(v), 6) + 0.0
    holes = tuple((tuple(r(v) for v in h.position_mm), tuple(r(v) for v in h.axis),
                   r(h.diameter_mm), r(h.depth_mm), bool(h.through), h.kind)
                  for h in part.holes)
    outline = tuple((r(x), r(y)) for x, y in part.outline) if part.shape == "profile" else ()
    return (part.shape, tuple(r(v) for v in part.size_mm), outline, holes)


def _base(part: Part) -> Solid:
    """The uncut solid, in the part frame, its geometry in place (identity location)."""
    from build123d import Face, Plane, Solid, Wire

    L, W, T = _check_size(part)
    if part.shape == "panel":
        return Solid.make_box(L, W, T)
    if part.shape == "cylinder":
        return Solid.make_cylinder(L / 2, T, Plane(origin=(L / 2, L / 2, 0.0)))
    pts = [(float(x), float(y), 0.0) for x, y in _outline(part)]
    return Solid.extrude(Face(Wire.make_polygon(pts, close=True)), (0.0, 0.0, T))


def _hole_tool(p: np.ndarray, a: np.ndarray, diameter_mm: float, length_mm: float) -> Solid:
    """A cylinder from HOLE_LEAD_MM before p to length_mm after it, along a."""
    from build123d import Plane, Solid

    start = p - HOLE_LEAD_MM * a
    plane = Plane(origin=tuple(float(v) for v in start), z_dir=tuple(float(v) for v in a))
    return Solid.make_cylinder(diameter_mm / 2, length_mm + HOLE_LEAD_MM, plane)


def hole_tools(part: Part) -> list:
    """The cutting tools of a part's holes (build123d solids, part frame), checked."""
    tools = []
    for i, hole in enumerate(part.holes):
        p, a, extent = _check_hole(part, i, hole)
        length = extent + HOLE_LEAD_MM if hole.through else float(hole.depth_mm)
        tools.append(_hole_tool(p, a, float(hole.diameter_mm), length))
    return tools


def _build(part: Part) -> Solid:
    base = _base(part)
    tools = hole_tools(part)
    cut = base - tools if tools else base  # one boolean for all holes
    solids = cut.solids()
    if len(solids) != 1:
        raise GeometryError(f"{part.label}: its holes cut it into {len(solids)} pieces")
    return solids[0]


class _Ref:
    """Hashes and compares as its key only, so the cache ignores label and material."""

    __slots__ = ("key", "part")

    def __init__(self, key: tuple, part: Part):
        self.key, self.part = key, part

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, _Ref) and other.key == self.key


@lru_cache(maxsize=CACHE_SIZE)
def _solid_for(ref: _Ref) -> Solid:
    return _build(ref.part)


def part_solid(part: Part) -> B3dPart:
    """The part in its PART frame, holes cut: a build123d ``Part`` holding one solid.

    ``label`` is the part's label; the geometry has an identity location and its
    topology is shared with every part of the same geometry (the cache) -- use
    ``placed_solid`` for a copy of its own.  Raises ``GeometryError`` (a
    ValueError) for a shape, size, outline or hole that cannot be built.
    """
    from build123d import Part as B3dPart

    solid = _solid_for(_Ref(_geometry_key(part), part))
    # a new wrapper around the cached topology: callers may set label/colour freely
    return B3dPart([solid], label=part.label)


def part_matrix(part: Part) -> np.ndarray:
    """(4, 4) ``part.transform``, checked to be rigid (GeometryError otherwise)."""
    m = np.asarray(part.transform, dtype=float).reshape(4, 4)
    r = m[:3, :3]
    if not np.all(np.isfinite(m)) or not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or \
            abs(float(np.linalg.det(r)) - 1.0) > 1e-6 or not np.allclose(m[3], (0, 0, 0, 1)):
        raise GeometryError(f"{part.label}: transform is not rigid")
    return m


def kit_location(part: Part):
    """``part.transform`` as a build123d Location (part frame -> kit frame)."""
    from build123d import Location, Plane

    m = part_matrix(part)
    plane = Plane(origin=tuple(float(v) for v in m[:3, 3]),
                  x_dir=tuple(float(v) for v in m[:3, 0]),
                  z_dir=tuple(float(v) for v in m[:3, 2]))
    return Location(plane)


def placed_solid(part: Part) -> Solid:
    """The part's solid moved into the KIT frame: a build123d ``Solid`` labelled with the
    part's label, with topology of its own (never shared with another placed part)."""
    import copy

    solid = copy.deepcopy(part_solid(part).solid())  # BRepBuilderAPI_Copy: a new TShape
    placed = solid.moved(kit_location(part))
    placed.label = part.label
    return placed


def clear_cache() -> None:
    _solid_for.cache_clear()
