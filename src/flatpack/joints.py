"""Joinery: connectors and their holes, in every part they join (paper section 3.2.1).

For each directed joint (part a butts against part b) the catalogue's joint
rules (``catalog/connectors.toml``) choose the connectors by the two part names;
the connector recipe sets their number and positions from the joint's length
(one dowel per 152.4 mm plus one, at least two, the first 32 mm from the edge;
two cam locks inside them; System 32 rows for shelf pins and hinge plates...).
Each connector then makes its holes from one spec, like boxes.py's mating
edges: a dowel a hole in b's face and a coaxial one in a's end; a cam lock the
bolt hole in b, the bore in a's end and the housing in a's hidden face; a hinge
the 35 mm cup in the door and the plate holes in the wall.  Holes are converted
to each part's own frame; blind holes keep 2 mm of material behind them.
"""

from __future__ import annotations

import functools
import logging
import math
import tomllib
from dataclasses import dataclass, field, replace

import numpy as np

from . import __version__
from .catalog import CATALOG_DIR
from .config import Config
from .constants import TOL
from .errors import InputError
from .infer import EDGE_MM, FROM_FRONT, HINGE_WALLS, Draft, SizedKit, carcass_back, rule_for
from .kitmodel import (
    FACE_AXIS,
    PLATE_SCREW,
    Connector,
    Diagnostic,
    Hole,
    Kit,
    Part,
    Step,
    ellipse_outline,
    rigid,
)

log = logging.getLogger(__name__)

HALF_PITCH_MM = 16.0  # half the System 32 pitch (hardware.csv): clear of a 5 mm hole beside it

ROLE_COLOURS = {
    "v": "#c9a66b", "hb": "#b58c55", "ht": "#b58c55", "ha": "#d8bc8a", "k": "#8d7a5e",
    "fdoor": "#6f8fb3", "fdrawer": "#7fa6c9", "fhandle": "#444444", "leg": "#8a5a2b",
    "wheel": "#333333", "plinth": "#9c7a4a", "top": "#b07d46",
}


@functools.lru_cache(maxsize=1)
def connector_catalog() -> tuple[dict, list]:
    path = CATALOG_DIR / "connectors.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    cons = data.get("connectors", {})
    rules = data.get("joints", [])
    for r in rules:
        for c in r.get("connectors", []):
            if c not in cons:
                raise InputError(f"{path}: joint rule {r.get('pairs')} names unknown connector {c!r}")
        for pair in r.get("pairs", []):
            if ">" not in pair:
                raise InputError(f"{path}: joint pair {pair!r} is not 'a>b'")
    for name, c in cons.items():
        if c.get("kind") not in ("pin", "cam", "support", "hinge", "screwed"):
            raise InputError(f"{path}: connectors.{name}.kind {c.get('kind')!r} is unknown")
        if (c.get("kind") == "pin" and c.get("depth_face_mm", 0.0) > 0
                and c["depth_face_mm"] + c["depth_end_mm"] < c["length_mm"]):
            # blind at both ends: a pin longer than its holes holds the parts apart
            raise InputError(f"{path}: connectors.{name}: {c['length_mm']:g} mm long, its holes "
                             f"{c['depth_face_mm']:g} + {c['depth_end_mm']:g} mm deep")
        smaller = c.get("smaller")
        if smaller is not None and (c["kind"] != "pin" or cons.get(smaller, {}).get("kind") != "pin"):
            raise InputError(f"{path}: connectors.{name}.smaller {smaller!r} is no pin "
                             "for a pin")
    return cons, rules


def recipe_for(a_name: str, b_name: str) -> tuple[list[str], str]:
    _, rules = connector_catalog()
    for r in rules:
        for pair in r["pairs"]:
            pa, pb = pair.split(">")
            if pa in (a_name, "*") and pb in (b_name, "*"):
                return list(r.get("connectors", [])), pair
    return [], ""


def recipe_names(a: Draft, b: Draft) -> tuple[str, str]:
    """The names a joint's connectors are looked up by: its parts', a>b.  A back thick
    enough for the carcass's pins in its edges (infer.carcass_back) stays where the model
    has it, a carcass panel: the parts it meets are joined to it as to any other,
    back>part, not screwed on through it (side>back: a 16 mm screw through 28 or 44 mm
    would not reach).  What no connector holds (a shelf resting against it) stays so."""
    if carcass_back(b) and recipe_for(a.name, b.name)[0]:
        return b.name, a.name
    return a.name, b.name


# ---------------------------------------------------------------- part frames

@dataclass
class Frame:
    """A part's frame: columns of ``rot`` are the part axes in the kit frame."""

    rot: np.ndarray
    origin: np.ndarray
    size: np.ndarray  # L, W, T in the part frame

    def to_part(self, p) -> np.ndarray:
        return self.rot.T @ (np.asarray(p, float) - self.origin)

    def dir_to_part(self, d) -> np.ndarray:
        return self.rot.T @ np.asarray(d, float)

    def to_kit(self, p) -> np.ndarray:
        return self.rot @ np.asarray(p, float) + self.origin


def frame_for(d: Draft, centre: np.ndarray) -> Frame:
    """Part axes: x the length, y the width, z the thickness (or a stick's/cylinder's
    length).  A panel's z points into the piece, so its inner face is its top face:
    the face drilled from, the face its DXF shows."""
    size = d.hi - d.lo
    e = np.eye(3)
    if d.shape == "cylinder" or d.supply in ("solid",) and d.shape != "profile":
        long_ax = int(np.argmax(size)) if d.name != "wheel" else d.thin_axis
        z_ax = long_ax
        rest = [k for k in range(3) if k != z_ax]
        if d.shape == "cylinder":
            x_ax = rest[0]
        else:
            # a solid stick: x along its length, like a panel
            x_ax = z_ax
            z_ax = min(rest, key=lambda k: (size[k], k))
            rest = [k for k in range(3) if k not in (x_ax, z_ax)]
    else:
        z_ax = d.thin_axis
        rest = [k for k in range(3) if k != z_ax]
        x_ax = max(rest, key=lambda k: (size[k], -k))
    zs = 1.0
    if d.shape != "cylinder":
        off = centre[z_ax] - (d.lo[z_ax] + d.hi[z_ax]) / 2
        if abs(off) > 0.1 * max(1e-6, float(np.max(size))) or d.name in ("top", "tabletop"):
            zs = 1.0 if off > 0 else -1.0
        if d.name in ("top", "tabletop", "hutch-top"):
            zs = -1.0  # the underside takes the housings and inserts
    xdir = e[x_ax]
    zdir = zs * e[z_ax]
    ydir = np.cross(zdir, xdir)
    rot = np.column_stack([xdir, ydir, zdir])
    L = float(size[x_ax])
    T = float(size[z_ax])
    y_ax = int(np.argmax(np.abs(ydir)))
    W = float(size[y_ax])
    origin = np.empty(3)
    for col in range(3):
        k = int(np.argmax(np.abs(rot[:, col])))
        origin[k] = d.lo[k] if rot[k, col] > 0 else d.hi[k]
    return Frame(rot=rot, origin=origin, size=np.array([L, W, T]))


# ---------------------------------------------------------------- holes

@dataclass
class HoleSink:
    """Holes collected per part key, in the kit frame until converted."""

    frames: dict
    parts: dict  # key -> Draft
    holes: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)
    # the connector being placed, as messages name it (its id is given only once it is
    # made: a connector none of whose holes fit is never made, and its id goes to the next)
    what: str = "connector"
    notes: list = field(default_factory=list)  # what the assembler must know

    def add(self, key: str, point_kit, axis_kit, dia: float, depth: float, cid: str,
            kind: str = "drill", optional: bool = False) -> bool:
        return self.add_all([(key, point_kit, axis_kit, dia, depth, cid, kind)], optional)

    def add_all(self, specs, optional: bool = False) -> bool:
        """The holes of one connector position, in every part it joins: all of them or
        none (a dowel with a hole in one part only is no joint).  specs: (key, point_kit,
        axis_kit, diameter, depth, connector id, kind)."""
        made = []
        for key, point_kit, axis_kit, dia, depth, cid, kind in specs:
            if self.parts[key].supply == "purchased":
                continue  # bought parts come ready
            hole = self._hole(key, point_kit, axis_kit, dia, depth, cid, kind, optional,
                              made)
            if hole is None:
                return False
            made.append((key, hole))
        for key, hole in made:
            self.holes.setdefault(key, []).append(hole)
        return True

    def _hole(self, key, point_kit, axis_kit, dia, depth, cid, kind, optional, pending):
        fr = self.frames[key]
        p = fr.to_part(point_kit)
        ax = fr.dir_to_part(axis_kit)
        ax = np.round(ax, 9)
        face = None
        for name, inward in FACE_AXIS.items():
            if np.allclose(ax, inward, atol=1e-6):
                face = name
                break
        if face is None:
            self.problems.append(f"{key}: hole axis {ax.tolist()} is not a face normal")
            return None
        k = int(np.argmax(np.abs(ax)))
        extent = fr.size[k]
        # snap onto the face plane
        p[k] = 0.0 if ax[k] > 0 else extent
        r = dia / 2
        others = [j for j in range(3) if j != k]
        for j in others:
            if p[j] < r + 0.5 - 1e-6 or p[j] > fr.size[j] - r - 0.5 + 1e-6:
                if not optional:
                    self.problems.append(f"{key}: a {dia:g} mm hole of the {self.what} lies off the {face} face")
                return None
        if self.parts[key].shape == "profile" and not _in_ellipse(p, fr.size, r + 2.5):
            # a round or oval panel is the ellipse in its box (edge banding inside 2 mm)
            if not optional:
                self.problems.append(f"{key}: a {dia:g} mm hole of the {self.what} lies off the round {face} face")
            return None
        # a hole asked for with a depth stays blind, 2 mm short of the far face (a dowel
        # in a 12 mm bottom goes 10 mm in, not through); depth 0 asks for a through hole
        through = depth <= 0 or (kind == "drill" and extent - TOL.blind_hole_wall_mm < 3.0)
        if through:
            depth = extent
        else:
            depth = min(depth, extent - TOL.blind_hole_wall_mm)
        hole = Hole(face=face, position_mm=tuple(round(float(v), 3) for v in p),
                    axis=tuple(float(v) + 0.0 for v in ax), diameter_mm=float(dia),
                    depth_mm=round(float(depth), 3), connector=cid, through=bool(through),
                    kind=kind)
        mine = self.holes.get(key, []) + [h for k2, h in pending if k2 == key]
        if not through:
            # a blind hole that would meet one from another face (two dowels into a thin
            # leg from its front and its side) stops a millimetre short of it, if at least
            # half of it is left: the dowel is cut to length
            short = min((_depth_clear_of(hole, h, fr.size) for h in mine
                         if h.connector != cid and _crossing(h, hole)
                         and _collide(h, hole, fr.size)), default=None)
            if short is not None and short >= 0.5 * depth:
                hole = replace(hole, depth_mm=round(float(short), 3))
        for h in mine:
            if _collide(h, hole, fr.size):
                if _crossing(h, hole) and h.connector == cid:
                    continue  # one fitting's own holes meet by design (a cam and its bolt)
                if _crossing(h, hole) and not optional:
                    # no room to stagger or shorten it: the dowels meet inside the part,
                    # and are cut to fit when it is put together
                    self.notes.append(f"{key}: holes of {h.connector} and the {self.what} meet inside it: "
                                      "cut the dowels to fit")
                    continue
                if not optional and (h.connector != cid or h.diameter_mm != dia):
                    self.problems.append(f"{key}: holes of {h.connector} and the {self.what} collide")
                return None
        return hole


def _in_ellipse(p, size, margin: float) -> bool:
    """Is the part-frame point p (x, y) at least ``margin`` inside the ellipse inscribed
    in the part's box?  (Near enough: the semi-axes shrunk by the margin.)"""
    a, b = size[0] / 2 - margin, size[1] / 2 - margin
    if a <= 0 or b <= 0:
        return False
    return ((p[0] - size[0] / 2) / a) ** 2 + ((p[1] - size[1] / 2) / b) ** 2 <= 1.0 + 1e-9


def _span(h: Hole, k: int, extent: float) -> tuple[float, float]:
    """The range a hole occupies along its axis k (part frame)."""
    return (0.0, h.depth_mm) if h.axis[k] > 0 else (extent - h.depth_mm, extent)


def _hole_box(h: Hole, size) -> tuple[np.ndarray, np.ndarray]:
    """The box a hole occupies in its part (part frame): its depth along its axis, its
    diameter across."""
    k = int(np.argmax(np.abs(h.axis)))
    p = np.array(h.position_mm, dtype=float)
    lo, hi = p - h.diameter_mm / 2, p + h.diameter_mm / 2
    lo[k], hi[k] = _span(h, k, float(size[k]))
    return lo, hi


def _crossing(h: Hole, g: Hole) -> bool:
    return int(np.argmax(np.abs(h.axis))) != int(np.argmax(np.abs(g.axis)))


def _depth_clear_of(g: Hole, h: Hole, size) -> float:
    """How deep g may go from its face and stop a millimetre short of h's box."""
    k = int(np.argmax(np.abs(g.axis)))
    hlo, hhi = _hole_box(h, size)
    if g.axis[k] > 0:
        return float(hlo[k]) - 1.0
    return float(size[k]) - float(hhi[k]) - 1.0


def _collide(h: Hole, g: Hole, size) -> bool:
    """Two holes that run into each other: on parallel axes (the same face or the two
    opposite ones), overlapping across the axis within 1 mm and along it (a dowel from
    below into a cam housing from above); or on crossing axes, their boxes overlapping
    with a millimetre to spare (two dowels into a thin leg from its front and its side at
    one height, which would cut it apart)."""
    k = int(np.argmax(np.abs(g.axis)))
    if _crossing(h, g):
        (alo, ahi), (blo, bhi) = _hole_box(h, size), _hole_box(g, size)
        return bool(np.all(np.minimum(ahi, bhi) - np.maximum(alo, blo) > -1.0))
    o = [j for j in range(3) if j != k]
    if math.dist([h.position_mm[j] for j in o], [g.position_mm[j] for j in o]) \
            >= (h.diameter_mm + g.diameter_mm) / 2 + 1.0:
        return False
    (a0, a1), (b0, b1) = _span(h, k, float(size[k])), _span(g, k, float(size[k]))
    return min(a1, b1) > max(a0, b0)


# ---------------------------------------------------------------- geometry of a joint

def joint_line(a: Draft, b: Draft, axis: int, side: int):
    """The contact of a's end with b's face: plane coordinate, the line's axis u, its
    range, the across axis v and its middle."""
    plane = b.hi[axis] if side > 0 else b.lo[axis]
    others = [k for k in range(3) if k != axis]
    rng = {k: (max(a.lo[k], b.lo[k]), min(a.hi[k], b.hi[k])) for k in others}
    u = max(others, key=lambda k: (rng[k][1] - rng[k][0], -k))
    v = [k for k in others if k != u][0]
    return plane, u, rng[u], v, (rng[v][0] + rng[v][1]) / 2, rng[v]


def spread(lo: float, hi: float, first: float, spacing: float, min_count: int,
           pin_mm: float = 0.0) -> list[float]:
    """Positions along a joint: one per ``spacing`` plus one, the ends ``first`` in.  A
    joint too short for that takes one in the middle, or, for pins of ``pin_mm`` that
    should be at least two, two at its thirds where each stays a diameter from the ends
    and two diameters from the other (rules.md section 3: edge clearance at least the
    radius, past the hole; a 60 mm rail's end holds two 8 mm dowels)."""
    length = hi - lo
    if length <= 2 * first + 10:
        if min_count >= 2 and pin_mm > 0 and length >= 6 * pin_mm:
            return [lo + length / 3, lo + 2 * length / 3]
        return [(lo + hi) / 2]
    n = min(max(min_count, 1 + int(length // spacing)), 200)
    if n == 1:
        return [(lo + hi) / 2]
    a, b = lo + first, hi - first
    return [a + (b - a) * i / (n - 1) for i in range(n)]


def _staggered(pos, span, stagger: float, point, drill, quiet: bool = False) -> list:
    """Each position along a joint drilled where it fits: at it, else ``stagger`` on
    either way (within ``span``), the last try at it again reporting what is in the way
    (unless ``quiet``: the caller has another way to make the joint).
    ``point(q)`` is the kit point at q along the joint, ``drill(p, optional)`` drills all
    holes of one position there.  Returns [(q, point)] of the positions drilled."""
    out = []
    for pu in pos:
        for shift in (0.0, stagger, -stagger, None):
            q = pu + (shift or 0.0)
            if not span[0] <= q <= span[1]:
                continue
            p = point(q)
            if drill(p, shift is not None or quiet):
                out.append((q, p))
                break
    return out


def _point(axis, plane, u, pu, v, pv):
    p = np.zeros(3)
    p[axis], p[u], p[v] = plane, pu, pv
    return p


def hidden_face_dir(a: Draft, centre: np.ndarray, thin: int) -> np.ndarray:
    """The direction (kit frame) of a's face that looks into the piece."""
    e = np.zeros(3)
    off = centre[thin] - (a.lo[thin] + a.hi[thin]) / 2
    e[thin] = 1.0 if off >= 0 else -1.0
    if a.name in ("top", "tabletop", "fixed-shelf", "hutch-top"):
        e[thin] = -1.0
    if a.name == "bottom":
        e[thin] = 1.0
    return e


class Joiner:
    def __init__(self, sized: SizedKit, config: Config):
        self.sized = sized
        self.config = config
        self.parts = {d.key: d for d in sized.drafts}
        los = np.min([d.lo for d in sized.drafts], axis=0)
        his = np.max([d.hi for d in sized.drafts], axis=0)
        self.centre = (los + his) / 2
        self.frames = {d.key: frame_for(d, self.centre) for d in sized.drafts}
        self.sink = HoleSink(frames=self.frames, parts=self.parts)
        self.cons, _ = connector_catalog()
        self.connectors: list[Connector] = []
        self.by_joint: dict = {}
        self.diags: list = []
        self.spares: list = []  # spare shelf-pin holes, drilled where they fit at the end

    def new_id(self) -> str:
        return f"C{len(self.connectors) + 1:02d}"

    def emit(self, ctype, parts, positions, axis, joint, evidence) -> str:
        cid = self.new_id()
        self.connectors.append(Connector(
            id=cid, type=ctype, parts=tuple(parts),
            positions_mm=tuple(tuple(round(float(x), 3) for x in p) for p in positions),
            axis=tuple(float(x) + 0.0 for x in axis), joint=joint, evidence=tuple(evidence)))
        return cid

    def fitting_pin(self, ctype: str, a: Draft, b: Draft, axis: int) -> tuple[str, list]:
        """The pin the joint has room for (a's end meets b's face along ``axis``):
        ``ctype``, or the first of its ``smaller`` chain whose width (and a millimetre)
        the parts' contact holds.  A screw through b must still bite half its depth into
        a.  When none fits, ``ctype``: its holes are reported where they miss.  Returns
        (connector, evidence)."""
        width = _contact_width(a, b, axis)
        through = float(b.hi[axis] - b.lo[axis])
        c, why = ctype, []
        while c is not None:
            con = self.cons[c]
            need = max(con["diameter_mm"], con.get("end_diameter_mm", 0.0)) + 1.0
            reach = con["depth_face_mm"] > 0 or (
                through + 0.5 * con["depth_end_mm"] <= con["length_mm"])
            if width >= need and reach:
                return c, why
            nxt = con.get("smaller")
            if nxt:
                why.append(f"{c} needs {need:g} mm of contact, the parts meet on "
                           f"{width:.1f} mm: {nxt} instead" if width < need else
                           f"{c} through {through:.0f} mm would not reach: {nxt} instead")
            c = nxt
        return ctype, []

    # -- connector kinds
    def pins(self, ctype, a, b, axis, side, skip=(), why=(), quiet=False):
        c = self.cons[ctype]
        plane, u, (u0, u1), v, vm, _ = joint_line(a, b, axis, side)
        pos = spread(u0, u1, c["first_mm"], c["spacing_mm"], c["min_count"], c["diameter_mm"])
        pos = [p for p in pos if all(abs(p - s) > 12 for s in skip)]
        into_b = np.zeros(3)
        into_b[axis] = -float(side)
        cid = self.new_id()

        def drill(p, optional):
            return self.sink.add_all([
                (b.key, p, into_b, c["diameter_mm"], c["depth_face_mm"], cid, "drill"),
                (a.key, p, -into_b, c.get("end_diameter_mm", c["diameter_mm"]),
                 c["depth_end_mm"], cid, "drill")], optional=optional)
        # a pin that would run into another connector's hole is staggered along the joint
        # (two dowels into one shelf from the leg below and the post above)
        placed = _staggered(pos, (u0, u1), 1.5 * c["diameter_mm"] + 2.0,
                            lambda q: _point(axis, plane, u, q, v, vm), drill, quiet)
        pts = [p for _, p in placed]
        if not pts:
            return None, []
        length = u1 - u0
        ev = list(why) + [f"{len(pts)} x {ctype} over a {length:.0f} mm joint: one per "
                          f"{c['spacing_mm']:g} mm plus one, at least {c['min_count']} "
                          f"({c.get('source', '')})"]
        self.emit(ctype, (b.key, a.key), pts, -into_b, f"{a.name}-{b.name}", ev)
        return cid, pos

    def cams(self, ctype, a, b, axis, side):
        c = self.cons[ctype]
        plane, u, (u0, u1), v, vm, _ = joint_line(a, b, axis, side)
        length = u1 - u0
        if length < 100:
            return None, []
        n = 2 + (1 if length > c["extra_above_mm"] else 0)
        first = min(c["first_mm"], length / 4)
        pos = spread(u0, u1, first, max(1.0, (length - 2 * first) / max(1, n - 1)) - 1e-6, n)
        pos = pos[:n] if len(pos) >= n else pos
        into_b = np.zeros(3)
        into_b[axis] = -float(side)
        thin_a = a.thin_axis
        hide = hidden_face_dir(a, self.centre, thin_a)
        cid = self.new_id()

        def drill(p, optional):
            hp = p - into_b * c["housing_setback_mm"]
            hp[thin_a] = a.hi[thin_a] if hide[thin_a] > 0 else a.lo[thin_a]
            return self.sink.add_all([
                (b.key, p, into_b, c["bolt_diameter_mm"], c["bolt_depth_mm"], cid, "drill"),
                (a.key, p, -into_b, c["bore_diameter_mm"], c["bore_depth_mm"], cid, "drill"),
                (a.key, hp, -hide, c["housing_diameter_mm"], c["housing_depth_mm"], cid,
                 "housing")], optional=optional)
        # a cam that would run into a hole already drilled (a castor's plate screws under
        # the bottom's corner) moves along the joint, as a pin does
        placed = _staggered(pos, (u0, u1), 1.5 * c["housing_diameter_mm"] + 2.0,
                            lambda q: _point(axis, plane, u, q, v, vm), drill)
        pts, used = [p for _, p in placed], [q for q, _ in placed]
        if not pts:
            return None, []
        ev = [f"{len(pts)} x {ctype}: two centres equidistant from the edges, another on a joint "
              f"over {c['extra_above_mm']:g} mm ({c.get('source', '')})"]
        self.emit(ctype, (b.key, a.key), pts, -into_b, f"{a.name}-{b.name}", ev)
        return cid, used

    def shelf_pins(self, ctype, a, b, axis, side):
        """a (a shelf) rests on pins in b (a wall): two System 32 columns, spare holes."""
        c = self.cons[ctype]
        plane, u, (u0, u1), v, vm, (v0, v1) = joint_line(a, b, axis, side)
        if u != 1:  # the columns run front to back in the wall
            u, v = v, u
            (u0, u1), (v0, v1) = (v0, v1), (u0, u1)
        z_pin = a.lo[2] - c["below_mm"]
        wall_front, wall_back = b.lo[1], b.hi[1]
        setback = c["setback_mm"]
        # the wall's columns, where they lie under the shelf; a shelf that does not reach
        # one (a double-faced unit's, of half the wall's depth) gets a column of its own
        # as far in from its own edge
        cols = [wall_front + setback, wall_back - setback]
        cols = [y if a.lo[1] + setback / 2 <= y <= a.hi[1] - setback / 2 else
                (a.lo[1] + setback if y < a.centre[1] else a.hi[1] - setback)
                for y in cols]
        into_b = np.zeros(3)
        into_b[axis] = -float(side)
        cid = self.new_id()
        pts, spares = [], []
        for y in cols:
            p = np.zeros(3)
            p[axis], p[1], p[2] = plane, y, z_pin
            # a wall with shelves on both faces at one height (a divider) would have the
            # two pins' holes meet inside it: the second column moves in by half a pitch
            inward = 1.0 if y < b.centre[1] else -1.0
            p = self._first_free(b.key, [p, p + [0, inward * HALF_PITCH_MM, 0]], into_b,
                                 c["diameter_mm"], c["depth_mm"], cid)
            if p is not None:
                pts.append(p)
            for k in range(1, c["extra_rows"] + 1):
                for dz in (k * c["pitch_mm"], -k * c["pitch_mm"]):
                    q = p.copy()
                    q[2] = z_pin + dz
                    if b.lo[2] + 40 < q[2] < b.hi[2] - 40:
                        # drilled after every shelf's own pins: a spare gives way to them
                        spares.append((b.key, q, into_b, c["diameter_mm"], c["depth_mm"], cid))
        if not pts:
            return None, []
        self.spares += spares
        ev = [f"{len(pts)} x {ctype} on System 32 columns {c['setback_mm']:g} mm from the edges, "
              f"{c['extra_rows']} spare holes each way at {c['pitch_mm']:g} mm ({c.get('source', '')})"]
        self.emit(ctype, (b.key, a.key), pts, -into_b, f"{a.name}-{b.name}", ev)
        return cid, []

    def hinges(self, ctype, door, wall):
        c = self.cons[ctype]
        h = float(door.hi[2] - door.lo[2])
        n = 2 + sum(1 for lim in c["heights_mm"] if h > lim)
        zs = spread(door.lo[2], door.hi[2], c["end_mm"], 1e9, 2) if n == 2 else \
            [door.lo[2] + c["end_mm"] + (h - 2 * c["end_mm"]) * i / (n - 1) for i in range(n)]
        left = wall.centre[0] < door.centre[0] if door.hinge == "" else door.hinge == "left"
        edge_x = door.lo[0] if left else door.hi[0]
        cup_x = edge_x + (c["cup_edge_mm"] if left else -c["cup_edge_mm"])
        back_y = door.hi[1]
        inner_x = wall.hi[0] if wall.centre[0] < door.centre[0] else wall.lo[0]
        into_wall = np.array([-1.0 if wall.centre[0] < door.centre[0] else 1.0, 0, 0])
        plate_y = wall.lo[1] + c["plate_setback_mm"]
        cid = self.new_id()
        pts = []
        # a divider carrying doors on both faces has the other door's plates behind these:
        # the hinge moves inwards along the door, a quarter plate spacing at a time, until
        # its plates clear them, as a fitter staggers them (no nearer the middle than a
        # plate spacing: the door's hinges stay apart)
        step = c["plate_spacing_mm"] / 4
        mid = (door.lo[2] + door.hi[2]) / 2
        for z0 in zs:
            inward = step if z0 < mid else -step
            tries = max(1, int((abs(mid - z0) - c["plate_spacing_mm"]) // step) + 1)
            for k in range(tries):
                z = z0 + k * inward
                cup = np.array([cup_x, back_y, z])
                specs = [(door.key, cup, np.array([0, -1.0, 0]), c["cup_diameter_mm"],
                          c["cup_depth_mm"], cid, "cup")]
                specs += [(wall.key, np.array([inner_x, plate_y, z + dz]), into_wall,
                           c["plate_diameter_mm"], c["plate_depth_mm"], cid, "drill")
                          for dz in (-c["plate_spacing_mm"] / 2, c["plate_spacing_mm"] / 2)]
                if self.sink.add_all(specs, optional=k < tries - 1):  # the last says why not
                    pts.append(cup)
                    break
        if not pts:
            return None, []
        ev = [f"{len(pts)} hinges for a door {h:.0f} mm high (Blum chart: 2 to 5 with the height), "
              f"{c['end_mm']:g} mm from its ends ({c.get('source', '')})"]
        self.emit(ctype, (wall.key, door.key), pts, (0.0, 1.0, 0.0), "door-hinge", ev)
        return cid, []

    def screwed(self, ctype, a, b, axis, side):
        """A bought part a screwed onto b: a pattern of pilots in b's face."""
        c = self.cons[ctype]
        plane, u, (u0, u1), v, vm, (v0, v1) = joint_line(a, b, axis, side)
        into_b = np.zeros(3)
        into_b[axis] = -float(side)
        um = (u0 + u1) / 2
        pat = c.get("pattern_mm", 0.0)
        n = c.get("count", 2)
        if a.name == "slide":
            pts_uv = [(p, vm) for p in spread(u0, u1, c.get("setback_mm", 37.0), 1e9, 2)]
            pts_uv.insert(1, ((u0 + u1) / 2, vm))
        elif a.name == "handle":
            span = min(pat, max(0.0, (u1 - u0) - 20))
            pts_uv = [(um - span / 2, vm), (um + span / 2, vm)] if span > 10 else [(um, vm)]
        else:
            half = min(pat / 2, (u1 - u0) / 2 - 6, (v1 - v0) / 2 - 6)
            half = max(half, 0.0)
            pts_uv = [(um + su * half, vm + sv * half) for su in (-1, 1) for sv in (-1, 1)][:n]
        cid = self.new_id()
        pts = []
        for pu, pv in pts_uv:
            # a slide has a row of holes along it: where a screw would meet one from the
            # wall's other face (two slides back to back on a divider), the next hole
            shifts = (0.0, HALF_PITCH_MM, -HALF_PITCH_MM) if a.name == "slide" else (0.0,)
            p = self._first_free(b.key, [_point(axis, plane, u, pu + d, v, pv) for d in shifts
                                         if u0 + 6 <= pu + d <= u1 - 6 or d == 0],
                                 into_b, c["diameter_mm"], c["depth_mm"], cid)
            if p is not None:
                pts.append(p)
        if not pts:
            return None, []
        self.emit(ctype, (b.key, a.key), pts, -into_b, f"{a.name}-{b.name}",
                  [f"{len(pts)} x {ctype} ({c.get('source', '')})"])
        return cid, []

    def _first_free(self, key, points, into, dia, depth, cid):
        """The first of ``points`` where the hole fits clear of the part's other holes, or,
        when none does, the first as asked for (its problem reported); None if not made."""
        for q in points:
            if self.sink.add(key, q, into, dia, depth, cid, optional=True):
                return q
        return points[0] if self.sink.add(key, points[0], into, dia, depth, cid) else None

    # -- the joints
    def run(self):
        done_hinges = set()
        # bought parts first: a castor's or a leg's plate goes where the part stands, and
        # the carcass's dowels and cams move along their joints to clear its screws
        joints = sorted(self.sized.joints, key=lambda j: "purchased" not in (
            self.parts[j.a].supply, self.parts[j.b].supply))
        for j in joints:
            a, b = self.parts[j.a], self.parts[j.b]
            if b.name == "door" and a.name in HINGE_WALLS:
                a, b = b, a  # the parse may say the wall runs past the door's edge
            if a.name == "door" and b.name in HINGE_WALLS:
                if a.key in done_hinges or not self._hinge_wall(a, b):
                    continue
                done_hinges.add(a.key)
                self.sink.what = f"hinge-35-110 of {a.key} to {b.key}"
                cid, _ = self.hinges("hinge-35-110", a, b)
                self.by_joint[(j.a, j.b)] = [cid] if cid else []
                continue
            if _contact_width(a, b, j.axis) < EDGE_MM:
                # the parts as sized only touch along an edge (a hutch side standing on
                # the desk's side, beside the top it was parsed onto): nothing to drill
                self.by_joint[(j.a, j.b)] = []
                continue
            names, pair = recipe_for(*recipe_names(a, b))
            made = []
            skip = []
            # the connector goes by the names; its holes by the parts as they were sized:
            # where a's face meets b's end (a top between the sides, which the grammar
            # set on them), b is the part that butts (its end takes the cam's bore)
            ga, gb, gside = (b, a, -j.side) if _face_to_end(a, b, j.axis) else (a, b, j.side)
            for ctype in sorted(names, key=lambda n: self.cons[n]["kind"] != "cam"):
                kind = self.cons[ctype]["kind"]
                self.sink.what = f"{ctype} of {a.key} to {b.key}"
                if kind == "cam":
                    cid, pos = self.cams(ctype, ga, gb, j.axis, gside)
                    skip += pos
                elif kind == "pin":
                    if a.supply == "purchased" and ctype == "hanger-bolt-m8":
                        cid, _ = self.screwed(PLATE_SCREW, a, b, j.axis, j.side)
                    else:
                        fits, why = self.fitting_pin(ctype, ga, gb, j.axis)
                        self.sink.what = f"{fits} of {a.key} to {b.key}"
                        bolt = fits == "hanger-bolt-m8"
                        cid, _ = self.pins(fits, ga, gb, j.axis, gside, skip, why, quiet=bolt)
                        if cid is None and bolt:
                            # the bolt would run into another joint's hole (a leg set in
                            # under the cam housings of the bottom's joints to the sides):
                            # the leg is screwed on with a mounting plate instead
                            self.sink.what = f"{PLATE_SCREW} of {a.key} to {b.key}"
                            cid, _ = self.screwed(PLATE_SCREW, a, b, j.axis, j.side)
                            if cid:
                                self.sink.notes.append(
                                    f"{a.key}: its hanger bolt would meet another joint's "
                                    f"hole in {b.key}: screwed on with a mounting plate (bought)")
                elif kind == "support":
                    cid, _ = self.shelf_pins(ctype, a, b, j.axis, j.side)
                elif kind == "screwed":
                    cid, _ = self.screwed(ctype, a, b, j.axis, j.side)
                else:
                    cid = None
                if cid:
                    made.append(cid)
            self.by_joint[(j.a, j.b)] = made
        for key, q, into_b, dia, depth, cid in self.spares:
            self.sink.add(key, q, into_b, dia, depth, cid, optional=True)
        self.connectors = [self._cut_to_holes(c) for c in self.connectors]
        for p in self.sink.problems:
            self.diags.append({"code": "W301", "stage": "joints", "message": p,
                               "parts": [p.split(":", 1)[0]]})
        for p in self.sink.notes:
            self.diags.append({"code": "I302", "stage": "joints", "message": p, "parts": []})

    def _cut_to_holes(self, c: Connector) -> Connector:
        """A pin blind at both ends whose holes are shallower than it is long (stopped 2 mm
        inside a thin part, or short of another connector's hole) would hold its parts
        apart: the assembler is told to cut it to the shallowest pair of holes, less a
        millimetre (I303); the connector carries that length."""
        con = self.cons[c.type]
        if con["kind"] != "pin" or con.get("depth_face_mm", 0.0) <= 0:
            return c
        depths = {}
        for key in c.parts:
            mine = [h for h in self.sink.holes.get(key, []) if h.connector == c.id]
            if not mine or any(h.through for h in mine):
                return c
            depths[key] = min(h.depth_mm for h in mine)
        room = sum(depths.values())
        if room >= con["length_mm"] - 0.5:
            return c
        cut = float(math.floor(room) - 1)
        self.diags.append({
            "code": "I303", "stage": "joints", "parts": list(c.parts),
            "message": f"{c.id}: {c.count} x {c.type} between {' and '.join(c.parts)}, in holes "
                       f"{' + '.join(f'{v:g}' for v in depths.values())} mm deep: cut each to "
                       f"{cut:g} mm"})
        return replace(c, cut_mm=cut)

    def _hinge_wall(self, door: Draft, wall: Draft) -> bool:
        """The wall on the door's hinge side."""
        if door.hinge == "left":
            return wall.centre[0] <= door.lo[0] + 0.25 * (door.hi[0] - door.lo[0])
        if door.hinge == "right":
            return wall.centre[0] >= door.hi[0] - 0.25 * (door.hi[0] - door.lo[0])
        return True


# ---------------------------------------------------------------- the kit

def _contact_width(a: Draft, b: Draft, axis: int) -> float:
    """How wide the two boxes overlap across the joint: the narrower of the overlaps on
    the two axes other than ``axis``."""
    return min(float(min(a.hi[k], b.hi[k]) - max(a.lo[k], b.lo[k]))
               for k in range(3) if k != axis)


def _face_to_end(a: Draft, b: Draft, axis: int) -> bool:
    """Does panel a meet panel b with its face, b with its end (along ``axis``)?"""
    panels = ("panel", "profile")
    return (a.shape in panels and b.shape in panels and a.thin_axis == axis
            and b.thin_axis != axis)


def _labels(drafts: list[Draft]) -> dict:
    """'A1-side-left': the group letter, a number within the group, the name, which one."""
    order = sorted(drafts, key=lambda d: (rule_for(d.name).get("group", "X"), -d.centre[2],
                                          d.centre[0], d.centre[1], d.key))
    counts: dict = {}
    out = {}
    for d in order:
        g = rule_for(d.name).get("group", "X")
        counts[g] = counts.get(g, 0) + 1
        label = f"{g}{counts[g]}-{d.name}" + (f"-{d.qualifier}" if d.qualifier else "")
        out[d.key] = label
    return out


def _banding(d: Draft, fr: Frame, back_y: float | None = None,
             others: tuple = ()) -> tuple[str, ...]:
    """The edges of a part that get edge banding.  "visible": the edge facing the front of
    the piece (-Y in the kit frame); where the piece is open at the back (``back_y``: a
    cabinet with no back panel, whose back plane is there), also the edge on that plane,
    and then the front edge only if no panel stands just before it at its height (the
    shelf facing the other way, in a double-faced unit: a room divider is seen from both
    sides, and its shelves' edges at the spine face each other)."""
    rules = d.banding
    if not rules or d.supply != "sheet":
        return ()
    if "all" in rules:
        return ("back", "front", "left", "right")
    out = []
    if "visible" in rules:
        seen_from_back = back_y is not None and d.hi[1] >= back_y - TOL.joint_mm
        front_hidden = seen_from_back and any(_just_before(e, d) for e in others if e is not d)
        for face, inward in FACE_AXIS.items():
            if face in ("top", "bottom"):
                continue
            normal_kit = -(fr.rot @ np.array(inward))
            if (normal_kit[1] < -0.9 and not front_hidden) or (seen_from_back and normal_kit[1] > 0.9):
                out.append(face)
    return tuple(sorted(out))


def _just_before(e: Draft, d: Draft) -> bool:
    """Sheet panel e stands just before d's front edge (nearer than twice d's thickness: a
    spine rail's width between them), across most of its width and at its height."""
    gap_mm = 2.0 * d.thickness_mm
    if e.supply != "sheet" or not (d.lo[1] - gap_mm <= e.hi[1] <= d.lo[1] + TOL.joint_mm):
        return False
    ox = min(d.hi[0], e.hi[0]) - max(d.lo[0], e.lo[0])
    oz = min(d.hi[2], e.hi[2]) - max(d.lo[2], e.lo[2])
    return ox >= 0.5 * (d.hi[0] - d.lo[0]) and oz >= 0.5 * (d.hi[2] - d.lo[2])


def _cut_size(size, banding, band_mm):
    L, W, T = size
    dl = band_mm * sum(1 for f in banding if f in ("left", "right"))
    dw = band_mm * sum(1 for f in banding if f in ("front", "back"))
    return (round(L - dl, 3), round(W - dw, 3), T)


def join(sized: SizedKit, config: Config, *, name: str, source: dict) -> Kit:
    j = Joiner(sized, config)
    j.run()
    labels = _labels(sized.drafts)
    order = sorted(sized.drafts, key=lambda d: labels[d.key])
    open_back = sized.object_type == "cabinet" and not any(d.name == "back" for d in sized.drafts)
    back_y = float(max(d.hi[1] for d in sized.drafts)) if open_back else None
    pid = {d.key: f"P{i:02d}" for i, d in enumerate(order, start=1)}
    parts = []
    for d in order:
        fr = j.frames[d.key]
        size = tuple(round(float(v), 3) for v in fr.size)
        mat = config.materials.get(d.material)
        band = _banding(d, fr, back_y, tuple(sized.drafts))
        cut = _cut_size(size, band, mat.edge_band_mm if mat else 0.0) if d.supply == "sheet" else size
        grain = "none"
        if mat is not None and mat.grain:
            grain = "length"
        holes = sorted(j.sink.holes.get(d.key, []), key=lambda h: (h.face, h.position_mm, h.connector))
        holes = [h.__class__(**{**h.__dict__, "connector": h.connector}) for h in holes]
        shape = "cylinder" if d.shape == "cylinder" else (
            "profile" if d.outline or d.shape == "profile" else "panel")
        parts.append(Part(
            id=pid[d.key], label=labels[d.key], role=d.role, name=d.name, shape=shape,
            supply=d.supply, size_mm=size, cut_size_mm=cut, material=d.material,
            thickness_mm=round(float(size[2]), 3), transform=rigid(fr.rot, fr.origin),
            grain=grain, edge_banding=band, holes=tuple(holes), completed=d.completed,
            primitives=tuple(d.primitives), outline=d.outline, evidence=tuple(d.evidence),
            colour=(mat.colour if mat else ROLE_COLOURS.get(d.role, "#999999"))))
        if shape == "profile" and not d.outline:  # a round or oval top: the inscribed ellipse
            parts[-1] = replace(parts[-1], outline=ellipse_outline(parts[-1]))
    # connectors refer to part ids
    conns = []
    for c in j.connectors:
        conns.append(Connector(id=c.id, type=c.type, parts=tuple(pid[k] for k in c.parts),
                               positions_mm=c.positions_mm, axis=c.axis, joint=c.joint,
                               evidence=c.evidence, cut_mm=c.cut_mm))
    steps = _steps(sized, j, pid, labels)
    diags = [_named(d, pid, labels) for d in sized.diagnostics + j.diags]
    used = sorted({p.material for p in parts if p.material in config.materials})
    return Kit(name=name, object_type=sized.object_type, source=source, grammar=sized.grammar,
               parts=tuple(parts), connectors=tuple(conns), steps=tuple(steps),
               diagnostics=tuple(diags),
               materials={m: config.material(m).to_json() for m in used},
               tool_version=__version__)


def _named(d: dict, pid: dict, labels: dict) -> Diagnostic:
    """Diagnostics name parts by their labels and ids, not by the drafts' keys."""
    import re

    def sub(m):
        k = m.group(0)
        return labels.get(k, k)
    msg = re.sub(r"\b[pg]\d+\b", sub, d["message"])
    parts = tuple(pid.get(k, k) for k in d.get("parts", ()))
    return Diagnostic(code=d["code"], stage=d["stage"], message=msg, parts=parts)


def _steps(sized: SizedKit, j: Joiner, pid: dict, labels: dict) -> list[Step]:
    """Assembly steps from the derivation: each step's parts, and the connectors that
    join them to what is already there or to each other."""
    placed: set = set()
    out = []
    conn_parts = [(c.id, set(c.parts)) for c in j.connectors]
    used: set = set()
    for n, keys in enumerate(sized.steps, start=1):
        new = set(keys)
        here = placed | new
        cids = [cid for cid, ps in conn_parts if cid not in used and ps <= here and ps & new]
        used.update(cids)
        names: dict = {}
        for k in keys:
            nm = j.parts[k].name
            names[nm] = names.get(nm, 0) + 1
        title = _title(names, n == 1)
        direction = _direction([j.parts[k] for k in keys], j.centre)
        out.append(Step(n=n, title=title, parts=tuple(pid[k] for k in keys),
                        connectors=tuple(cids), direction=direction))
        placed |= new
    left = [cid for cid, _ in conn_parts if cid not in used]
    if left and out:
        last = out[-1]
        out[-1] = Step(n=last.n, title=last.title, parts=last.parts,
                       connectors=last.connectors + tuple(left), direction=last.direction)
    return out


def _plural(word: str) -> str:
    if word.endswith("f"):
        return word[:-1] + "ves"  # shelf
    return word + ("es" if word.endswith(("s", "x", "ch", "sh")) else "s")


def _title(names: dict, first: bool) -> str:
    """'Add the doors', 'Assemble the bottom, sides, top': part names in the step's
    order, plural where the step has more than one."""
    words = ", ".join((_plural(n) if count > 1 else n).replace("-", " ")
                      for n, count in names.items())
    return f"Assemble the {words}" if first else f"Add the {words}"


def _direction(ds: list[Draft], centre) -> tuple[float, float, float]:
    """How the step's parts go in: doors, drawers, slides and handles from the front
    (the kit's -y side), a back from behind, anything else towards the piece from
    where it sits."""
    names = {d.name for d in ds}
    if names & set(FROM_FRONT):
        return (0.0, 1.0, 0.0)
    if names == {"back"}:
        return (0.0, -1.0, 0.0)
    c = np.mean([d.centre for d in ds], axis=0)
    v = centre - c
    k = int(np.argmax(np.abs(v)))
    out = [0.0, 0.0, 0.0]
    out[k] = 1.0 if v[k] >= 0 else -1.0
    if abs(v[k]) < 1e-6:
        out = [0.0, 0.0, -1.0]
    return tuple(out)
