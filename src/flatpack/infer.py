"""Expert rules (paper sections 2.1 and 3.2.1): from the fabricatable graph to real parts.

For every labelled primitive (and every part structure completion generated)
a draft part is made: its name and role from the derivation, its material and
thickness from the catalogue and the shop's stock, its shape.  Then the rules a
cabinet maker would apply:

* fronts are told apart: door or drawer front, by the k nearest real fronts
  (part examples of the catalogue, by height and width) and by the handle;
  a door gets its hinge side, an open door is closed onto its hinge;
* a surface-only panel gets a real stock thickness; solid parts are planed to
  whole millimetres; bought parts take the nearest catalogue size;
* parts are re-positioned so that they meet exactly (``solve``): a panel is its
  stock thickness, a part butting against another starts at its face, nearly
  coplanar faces become coplanar, parts on the floor stand at z = 0, and equal
  parts come out equal;
* drawer boxes are generated behind drawer fronts, with slide clearance;
* dimensions are verified: sides of equal height, shelf spacing against the
  height, shelf spans against sag limits, parts against the sheet sizes.

Every decision keeps its evidence, so ``flatpack inspect`` can say why a part
is 18 mm thick and why a front is a drawer.
"""

from __future__ import annotations

import functools
import logging
import math
import tomllib
from dataclasses import dataclass, field, replace

import numpy as np

from . import catalog
from .catalog import CATALOG_DIR
from .config import Config
from .constants import HOLDER_FILL, LOOSE_FILL, TOL
from .errors import FabricationError, InputError, ParseError
from .groups import Groups
from .parse import FRONTS
from .parse import THIN_FILL as CURVED_FILL  # a block filling less of its box is curved
from .parse import TRIM as PARSE_TRIM
from .solve import BoxSystem
from .verify import gap_between

log = logging.getLogger(__name__)

SHEET_EPS = 0.05


@dataclass
class Draft:
    """A part before joinery: an axis-aligned box in the kit frame (mm)."""

    key: str  # "p7" for primitive 7, "g1" for a generated part
    name: str  # side, shelf, door, leg ...
    role: str  # grammar terminal
    lo: np.ndarray
    hi: np.ndarray
    shape: str = "panel"  # panel | cylinder | profile
    supply: str = "sheet"
    material: str = ""
    thickness_mm: float = 0.0
    thin_axis: int = 2  # panels: the thickness axis; sticks/cylinders: the long axis
    completed: bool = False
    primitives: tuple = ()
    surface_only: bool = False
    fill: float = 1.0  # the share of its box the model fills (low: a curved or diagonal piece)
    evidence: list = field(default_factory=list)
    qualifier: str = ""  # left, right, upper ... for the label
    hinge: str = ""  # doors: "left" | "right"
    banding: tuple = ()
    outline: tuple = ()
    section_mm: tuple = ()  # solid and bought parts: their cross-section (fixed)
    parent: str = ""  # generated parts: the part they belong to (a drawer box's front)

    @property
    def size(self) -> np.ndarray:
        return self.hi - self.lo

    @property
    def centre(self) -> np.ndarray:
        return (self.lo + self.hi) / 2


@dataclass(frozen=True)
class Joint:
    """Part a butts against part b along ``axis``; a's body lies on side ``side`` of b."""

    a: str
    b: str
    axis: int
    side: int
    source: str


@dataclass
class SizedKit:
    object_type: str
    drafts: list
    joints: list
    steps: list  # lists of draft keys, in assembly order
    diagnostics: list
    grammar: dict
    pitch_mm: float


@functools.lru_cache(maxsize=1)
def part_rules() -> dict:
    path = CATALOG_DIR / "parts.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    rules = data.get("parts", {})
    allowed = {"stock", "supply", "banding", "anchor", "group"}
    for name, r in rules.items():
        bad = set(r) - allowed
        if bad:
            raise InputError(f"{path}: parts.{name}: unknown keys {sorted(bad)}")
        if r.get("supply") not in ("sheet", "solid", "purchased"):
            raise InputError(f"{path}: parts.{name}.supply must be sheet, solid or purchased")
    return rules


def rule_for(name: str) -> dict:
    rules = part_rules()
    return rules.get(name, rules.get(name.split("-")[-1], {"stock": "carcass", "supply": "sheet",
                                                             "banding": [], "anchor": "centre",
                                                             "group": "X"}))


def _diag(diags, code, message, parts=()):
    diags.append({"code": code, "stage": "infer", "message": message, "parts": list(parts)})


# ---------------------------------------------------------------- drafts

def _round_extent(lo, hi, vertices, pitch):
    """A round part's box from the mesh vertices inside it: a cylinder has no plane at its
    tangent faces for the voxel box to be refined onto."""
    sel = np.all((vertices >= lo - 0.5 * pitch) & (vertices <= hi + 0.5 * pitch), axis=1)
    if sel.sum() < 4:
        return lo, hi
    v = vertices[sel]
    return v.min(axis=0), v.max(axis=0)


def make_drafts(analysis) -> list[Draft]:
    parse = analysis.parse
    prims = parse.graph.primitives
    vertices = np.asarray(analysis.placed.vertices_mm)
    pitch = analysis.grid.pitch_mm
    drafts = []
    for pid, name in sorted(parse.labels.items()):
        p = prims.by_id(pid)
        lo, hi = prims.box_mm(p)
        shape = "panel"
        if p.shape == "cylinder" or (p.kind == "wheel"):
            shape = "cylinder"
        if p.kind == "disc":
            shape = "profile"
        if shape == "cylinder":
            lo, hi = _round_extent(lo, hi, vertices, pitch)
        thin = p.axis
        drafts.append(Draft(key=f"p{pid}", name=name, role=parse.roles[pid], lo=lo.copy(),
                            hi=hi.copy(), shape=shape, thin_axis=int(thin),
                            primitives=(pid,), surface_only=p.surface_only, fill=float(p.fill)))
    for g in parse.completed:
        lo, hi = np.array(g["min_mm"], float), np.array(g["max_mm"], float)
        src = next((d for d in drafts if d.primitives == (g["mirror_of"],)), None)
        d = Draft(key=f"g{g['key'][1:]}", name=g["label"], role=g["role"], lo=lo, hi=hi,
                  shape=src.shape if src else "panel", thin_axis=src.thin_axis if src else 2,
                  completed=True)
        d.evidence.append(f"completed: mirror of P{g['mirror_of']} across {g['axis']} "
                          f"(rule {g['rule']}: a symmetric part may be missing)")
        drafts.append(d)
    return drafts


def _box_overlap(a: Draft, b: Draft) -> float:
    """The volume (mm^3) the boxes of a and b share."""
    return float(np.prod(np.clip(np.minimum(a.hi, b.hi) - np.maximum(a.lo, b.lo), 0, None)))


def _note_inside(diags: list, d: Draft, e: Draft) -> None:
    """I131: the small piece d, lying inside e's box, is e's material and goes."""
    share = _box_overlap(d, e) / float(np.prod(d.size))
    _diag(diags, "I131", f"{d.key} (a small piece {share:.0%} inside {e.key}) is part of "
                         f"{e.key} ({e.name})", [d.key, e.key])


SMALL_INSIDE = 0.1  # a part this share of another's volume or less, mostly inside its box, is its
WHOLLY = 0.9  # ... lying this share inside the box (a trim: half); a rail whose box grew half
# into the top above it (FREDRIK's) is still a rail


def shape_curved_trims(drafts: list[Draft], analysis, tol: float, diags: list) -> list[Draft]:
    """A trim that is a thinly filled block (a curved piece in its bounding box: the bent
    end of a leg, a quarter of the rim under a round top) is no block a workshop could cut:
    its box is mostly air, and two such boxes run into each other.  It is shaped into the
    part it belongs to instead: the part reaches over it along its length (a leg down
    through its bent foot to the floor) or across its plane (a round top out to its rim),
    and trims that touch nothing else but it (the pads under that foot) go with it.  So
    are the pieces of the rim under a round top.  A trim lying mostly inside another
    part's box (a collar cut out of a leg, a bead inside a turned foot) is that part's
    already and goes.  Returns the drafts left."""
    parse = analysis.parse
    prims = parse.graph.primitives
    host_of = {a: b for a, b, src in parse.joints if src == "attachment"}
    by_prim = {d.primitives[0]: d for d in drafts if d.primitives}

    def rim(d, h):
        """d is a piece of a round top's rim, which the top's profile includes: against its
        underside with its middle within the top's box, or beside it in its plane (the
        lexer squares a disc into a middle board and the caps either side)."""
        if h.shape != "profile" or not _touch(d, h, tol):
            return False
        under = (d.hi[2] >= h.lo[2] - tol and d.lo[2] < h.lo[2]
                 and all(h.lo[k] <= d.centre[k] <= h.hi[k] for k in (0, 1)))
        beside = d.lo[2] >= h.lo[2] - tol and d.hi[2] <= h.hi[2] + tol
        return under or beside

    def solid(e):
        """e's box is mostly its material (a tapered leg), not mostly air (a lattice
        brace's box round the legs)"""
        return bool(e.primitives) and all(prims.by_id(q).fill >= HOLDER_FILL for q in e.primitives)

    gone: set = set()
    # a bead or collar the lexer cut out of a part lies mostly inside another part's box:
    # it is that part's material already
    for _, d in sorted(by_prim.items()):
        if d.key in gone:
            continue
        vol = float(np.prod(d.size))
        inside = [e for e in drafts if e is not d and e.key not in gone
                  and _box_overlap(d, e) >= (0.5 if d.name == PARSE_TRIM else WHOLLY) * vol > 0
                  and (d.name == PARSE_TRIM or (vol <= SMALL_INSIDE * float(np.prod(e.size))
                                                and solid(e)))]
        if inside:
            e = max(inside, key=lambda f: _box_overlap(d, f))
            gone.add(d.key)
            _note_inside(diags, d, e)
    curved = [pid for pid, d in sorted(by_prim.items())
              if d.name == PARSE_TRIM and host_of.get(pid) in by_prim and d.key not in gone
              and by_prim[host_of[pid]].key not in gone
              and (prims.by_id(pid).fill < CURVED_FILL or rim(d, by_prim[host_of[pid]]))]
    for pid in curved:
        d, h = by_prim[pid], by_prim[host_of[pid]]
        pieces = [d] + [e for e in drafts if e.name == PARSE_TRIM and e is not d
                        and e.key not in gone
                        and host_of.get(e.primitives[0] if e.primitives else None) == host_of[pid]
                        and _touch(e, d, tol) and not _touch(e, h, tol)
                        and not any(_touch(e, f, tol) for f in drafts
                                    if f is not d and f is not e and f.name != PARSE_TRIM)]
        # a stick reaches over it along its length, a panel (one thin side) across its plane
        order = [int(k) for k in np.argsort(h.size)]
        axes = order[1:] if h.size[order[1]] >= 3 * h.size[order[0]] else order[2:]
        for e in pieces:
            for ax in axes:
                h.lo[ax] = min(h.lo[ax], e.lo[ax])
                h.hi[ax] = max(h.hi[ax], e.hi[ax])
            gone.add(e.key)
        what = (f"a curved piece, {prims.by_id(pid).fill:.0%} of its box filled"
                if prims.by_id(pid).fill < CURVED_FILL else "a piece of the rim under a round top")
        _diag(diags, "I131", f"{', '.join(e.key for e in pieces)} ({what}) shaped into {h.key} "
                             f"({h.name}), which reaches over it", [e.key for e in pieces] + [h.key])
    return [d for d in drafts if d.key not in gone]


# ---------------------------------------------------------------- fronts

def _knn_front(height, width, k=5):
    """Share of drawer fronts among the k real fronts nearest in (log height, log width)."""
    rows = []
    for kind, label in (("door", "door"), ("drawer_front", "drawer")):
        for e in catalog.part_examples(kind):
            if e.length_mm and e.width_mm:
                rows.append((math.hypot(math.log(height / e.length_mm), math.log(width / e.width_mm)),
                             label, e.product))
    rows.sort()
    near = rows[:k]
    share = sum(1 for r in near if r[1] == "drawer") / max(1, len(near))
    return share, near


HINGE_END_MM = 80.0  # hardware.csv (Indaux): a hinge at least 80 mm from the door's ends


@functools.cache
def _widest_door() -> float:
    """The widest door among the real fronts (part_examples.csv)."""
    return max((e.width_mm for e in catalog.part_examples("door") if e.width_mm), default=600.0)


def _plinth_fronts(drafts: list[Draft], handles: list[Draft], tol: float, diags: list) -> None:
    """A front with no handle, on the floor and wholly under the carcass's bottom panel, is
    a plinth: a drawer or a door opens onto the carcass, and under its bottom there is
    nothing to open onto.  A kickboard between the sides looks to the grammar like a low
    drawer front (a front-facing board between the sides, the carcass behind it)."""
    bottoms = [d for d in drafts if d.name == "bottom"]
    if not bottoms:
        return
    floor = min(float(d.lo[2]) for d in drafts)
    for d in drafts:
        if d.name not in FRONTS or d.lo[2] > floor + tol:
            continue
        if _handles_on(d, handles, tol):
            continue
        under = [b for b in bottoms if d.hi[2] <= b.lo[2] + tol
                 and min(d.hi[0], b.hi[0]) - max(d.lo[0], b.lo[0]) >= 0.5 * d.size[0]]
        if not under:
            continue
        d.name, d.role = "plinth", "plinth"
        d.evidence.append(f"plinth: a front with no handle on the floor, under the bottom "
                          f"{under[0].key}, opens onto nothing")
        _diag(diags, "I112", f"{d.key}, parsed as a front, is a plinth: it stands on the floor "
                             f"under the bottom {under[0].key} and has no handle",
              [d.key, under[0].key])


def classify_fronts(drafts: list[Draft], diags: list, tol: float = 0.0) -> None:
    """Door or drawer front (paper: an IKEA-expert rule on dimensions and handle); a
    handle-less front under the carcass is its plinth (``_plinth_fronts``)."""
    handles = [d for d in drafts if d.name == "handle"]
    _plinth_fronts(drafts, handles, tol, diags)
    for d in drafts:
        if d.name not in FRONTS:
            continue
        w = float(d.size[0])
        h = float(d.size[2])
        if d.hinge == "open":
            continue
        share, near = _knn_front(h, w)
        mine = _handles_on(d, handles, tol)
        cue, why = 0.0, "no handle"
        if mine:
            hc = mine[0].centre
            rel_x = (hc[0] - d.lo[0]) / max(w, 1e-6)
            rel_z = (hc[2] - d.lo[2]) / max(h, 1e-6)
            horizontal = mine[0].size[0] >= mine[0].size[2]
            if 0.3 <= rel_x <= 0.7 and (horizontal or rel_z > 0.6):
                cue, why = 0.3, "handle centred"
            elif rel_x < 0.25 or rel_x > 0.75:
                cue, why = -0.4, "handle near a vertical edge"
        score = share + cue
        # the kNN extrapolates badly past the widest real door: a front wider than every
        # door of the examples and than its hinges could span (they sit at least
        # HINGE_END_MM from its ends, and Blum wants their span over the door's width,
        # rules.md section 2) is not a door.  Narrower square doors (a TV bench's, a
        # KALLAX insert's) break Blum's guide, but real doors are made so.
        widest = _widest_door()
        if w > max(widest, h - 2 * HINGE_END_MM) and score <= 0.5:
            why += (f"; {w:.0f} wide, wider than any real door ({widest:.0f} mm) and than the "
                    f"{max(h - 2 * HINGE_END_MM, 0):.0f} mm its hinges could span")
            score = 1.0
        is_drawer = score > 0.5 and w >= 0.8 * h
        new = "drawer" if is_drawer else "door"
        if new != d.name:
            d.name = new
            d.role = "fdrawer" if is_drawer else "fdoor"
        names = ", ".join(f"{r[2]} ({r[1]})" for r in near[:3])
        d.evidence.append(f"{new}: {h:.0f} high x {w:.0f} wide; {int(round(share * 5))} of the 5 "
                          f"nearest real fronts are drawer fronts ({names}); {why}")
    # hinge sides: opposite the handle, else the outer edge of a pair, else the nearer side
    doors = [d for d in drafts if d.name == "door"]
    for d in doors:
        if d.hinge in ("left", "right"):
            continue
        mine = _handles_on(d, handles, tol)
        rel = ((mine[0].centre[0] - d.lo[0]) / max(float(d.size[0]), 1e-6)) if mine else 0.5
        if abs(rel - 0.5) > 0.1:  # a handle in the middle says nothing of the side
            d.hinge = "right" if rel < 0.5 else "left"
            d.evidence.append(f"hinged {d.hinge}: opposite its handle")
            continue
        neighbours = [o for o in doors if o is not d and abs(o.lo[2] - d.lo[2]) < 0.1 * d.size[2]
                      and (abs(o.lo[0] - d.hi[0]) < 10 or abs(o.hi[0] - d.lo[0]) < 10)]
        # a door with a wall by one edge only (the inner one of a pair beside a divider,
        # between it and the other door) hangs on that wall: nothing else takes its hinges
        quarter = 0.25 * float(d.size[0])
        walls = [w for w in drafts if w.name in HINGE_WALLS and _touch(w, d, tol)
                 and d.lo[2] < w.centre[2] < d.hi[2]]
        sides = {"left" if w.centre[0] <= d.lo[0] + quarter else "right" for w in walls
                 if not d.lo[0] + quarter < w.centre[0] < d.hi[0] - quarter}
        if len(sides) == 1:
            d.hinge = sides.pop()
            d.evidence.append(f"hinged {d.hinge}: the only edge by a wall")
            continue
        if neighbours:
            o = neighbours[0]
            d.hinge = "left" if d.centre[0] < o.centre[0] else "right"
            d.evidence.append(f"hinged {d.hinge}: the outer edge of a pair of doors")
        else:
            d.hinge = "left" if d.centre[0] <= 0 else "right"
            d.evidence.append(f"hinged {d.hinge}: the side nearer the carcass side")


def close_open_doors(drafts: list[Draft], diags: list) -> None:
    """A door modelled open (a side-facing panel sticking out in front) is swung shut."""
    carcass = [d for d in drafts if d.name in ("side", "top", "bottom")]
    if not carcass:
        return
    front_y = min(d.lo[1] for d in carcass)
    for d in drafts:
        if d.role != "fopen":
            continue
        width = float(d.hi[1] - d.lo[1])  # its depth when open is its width when shut
        t = float(d.hi[0] - d.lo[0])
        left_hinge = d.centre[0] < 0
        lo = np.array([(d.lo[0] if left_hinge else d.hi[0] - width), front_y - t, d.lo[2]])
        hi = np.array([lo[0] + width, front_y, d.hi[2]])
        d.lo, d.hi = lo, hi
        d.role = "fdoor"
        d.thin_axis = 1
        d.hinge = "left" if left_hinge else "right"
        d.evidence.append(f"modelled open; swung shut onto its {d.hinge} hinge edge")
        _diag(diags, "I110", f"a door modelled open was swung shut ({d.key})", [d.key])


# ---------------------------------------------------------------- materials and sizes

def snap_solid(x: float, step: float = 1.0, minimum: float = 15.0) -> float:
    return max(minimum, round(x / step) * step)


WHEEL_DIAMETERS = (40.0, 50.0, 75.0, 100.0, 125.0)  # common castor sizes (tool default)
ROUND_LEG_DIAMETERS = (25.0, 30.0, 35.0, 40.0, 50.0, 60.0, 80.0)


def _stock_for(default, modelled: float, config: Config, slack: float = 0.35):
    """The sheet for a modelled thickness: the nearest of the default's kind, else the
    nearest sheet of any kind, when within ``slack`` of the model; None when the model is
    thicker than every sheet."""
    def nearest(mats):
        return min(mats, key=lambda m: (abs(m.thickness_mm - modelled), m.thickness_mm))
    sheets = [m for m in config.materials.values() if m.kind not in ("solid",)]
    same = nearest([m for m in sheets if m.kind == default.kind])
    if abs(same.thickness_mm - modelled) <= slack * modelled or modelled <= same.thickness_mm:
        return same, f"{modelled:.0f} mm in the model, the nearest {same.kind} stock"
    anyk = nearest(sheets)
    if abs(anyk.thickness_mm - modelled) <= slack * modelled:
        return anyk, (f"{modelled:.0f} mm in the model, thicker than {default.kind} stock: "
                      f"the nearest sheet, {anyk.kind}")
    if modelled > max(m.thickness_mm for m in sheets):
        return None, ""
    return same, f"{modelled:.0f} mm in the model, the nearest {same.kind} stock"


def assign_materials(drafts: list[Draft], config: Config, object_type: str, diags: list,
                     material_override: str | None = None) -> None:
    for d in drafts:
        rule = rule_for(d.name)
        supply = rule.get("supply", "sheet")
        # round legs and columns are bought (turned or metal legs); square ones are solid wood
        if d.name in ("leg", "column") and d.shape == "cylinder":
            supply = "purchased"
        if d.name == "leg" and object_type == "cabinet" and d.shape != "cylinder":
            supply = "solid"
        if supply == "solid" and d.fill < CURVED_FILL:
            # mostly air in its box: a diagonal X-brace, a splayed or bent leg; no block of
            # wood is cut to that box, the piece is bought (a metal base, angled legs)
            supply = "purchased"
            d.evidence.append(f"bought: the model fills {d.fill:.0%} of its box (a diagonal "
                              "or curved piece, not a block to cut)")
        d.supply = supply
        d.banding = tuple(rule.get("banding", ()))
        if supply == "sheet":
            stock = rule.get("stock", "carcass")
            mat_name = config.stock[stock]
            if material_override and stock in ("carcass", "front", "table_frame"):
                mat_name = material_override
            mat = config.material(mat_name)
            if d.shape != "profile" and d.size[d.thin_axis] > 1.5 * float(np.min(d.size)):
                d.thin_axis = int(np.argmin(d.size))  # a stick-like primitive cut from sheet
            modelled = float(d.size[d.thin_axis])
            thin_model = d.surface_only or modelled < 0.6 * mat.thickness_mm
            how = "surface only in the model: the stock default"
            if not thin_model and not material_override:
                mat, how = _stock_for(mat, modelled, config)
                if mat is None:  # thicker than any sheet: a glued-up solid board
                    d.supply = "solid"
                    solid = config.material(config.stock["solid"])
                    d.material = solid.name
                    d.thickness_mm = snap_solid(modelled, 1.0, 12.0)
                    d.section_mm = ()
                    d.evidence.append(f"{d.thickness_mm:g} mm solid {solid.name}: {modelled:.0f} mm "
                                      "in the model, thicker than every sheet")
                    if d.fill < LOOSE_FILL:
                        _diag(diags, "W204", f"{d.key} ({d.name}) is {modelled:.0f} mm thick in "
                                             f"the model but fills {d.fill:.0%} of its box: a "
                                             "lip, a frame or aprons may be drawn into it, or it "
                                             "is hollow; check its thickness", [d.key])
                    continue
            d.material = mat.name
            d.thickness_mm = mat.thickness_mm
            d.evidence.append(f"{mat.thickness_mm:g} mm: {stock} stock {mat.name} ({how})")
        elif supply == "solid":
            mat = config.material(config.stock["solid"])
            d.material = mat.name
            long_ax = int(np.argmax(d.size))
            cross = [k for k in range(3) if k != long_ax]
            sec = tuple(snap_solid(float(d.size[k])) for k in cross)
            d.section_mm = sec
            d.thin_axis = long_ax
            d.thickness_mm = min(sec)
            d.evidence.append(f"solid {mat.name}, section {sec[0]:g} x {sec[1]:g} mm planed from "
                              f"the model's {d.size[cross[0]]:.0f} x {d.size[cross[1]]:.0f} mm")
        else:
            d.material = "purchased"
            long_ax = int(np.argmax(d.size)) if d.name != "wheel" else 2
            if d.name == "wheel":
                dia = min(WHEEL_DIAMETERS, key=lambda v: abs(v - float(d.size[2])))
                width = snap_solid(float(min(d.size[0], d.size[1])), minimum=15.0)
                d.section_mm = (dia, dia, width)
                d.thin_axis = int(np.argmin(d.size[:2]))  # the wheel's axle
                d.evidence.append(f"castor {dia:g} mm: the nearest stock size to the model's "
                                  f"{d.size[2]:.0f} mm")
            elif d.shape == "cylinder":
                cross = [k for k in range(3) if k != long_ax]
                dia = min(ROUND_LEG_DIAMETERS, key=lambda v: abs(v - float(np.mean(d.size[cross]))))
                d.section_mm = (dia, dia)
                d.thin_axis = long_ax
                d.evidence.append(f"bought round {d.name} of {dia:g} mm diameter")
            else:
                d.thin_axis = long_ax
                d.section_mm = tuple(float(round(float(d.size[k]))) for k in range(3)
                                     if k != long_ax)  # the cross axes, in order
                d.evidence.append(f"bought {d.name}")
            d.thickness_mm = float(min(d.section_mm))


# ---------------------------------------------------------------- joints and geometry

def _handles_on(front: Draft, handles: list[Draft], tol: float) -> list[Draft]:
    """The handles on a front's face: centred over it, standing before it, their backs
    within ``tol`` of it (a knob's box, grown from its voxels, may stop a voxel short)."""
    f_lo, f_hi = front.lo, front.hi
    return [h for h in handles
            if all(f_lo[k] <= h.centre[k] <= f_hi[k] for k in (0, 2))
            and h.lo[1] < f_lo[1] and h.hi[1] >= f_lo[1] - max(tol, 2.0)]


def seat_handles(drafts: list[Draft], analysis) -> None:
    """A handle the parse put on a front but whose box stops short of its face (the voxels
    of a knob's neck run into the front's slab, so the knob is lexed as its head alone,
    up to 2 of its depths off) is moved back onto the face: it is screwed on there."""
    by_prim = {d.primitives[0]: d for d in drafts if d.primitives}
    for a_pid, b_pid, _ in analysis.parse.joints:
        h, f = by_prim.get(a_pid), by_prim.get(b_pid)
        if h is None or f is None:
            continue
        if f.name == "handle":
            h, f = f, h
        if h.name != "handle" or f.name == "handle":
            continue
        k = int(np.argmin(f.size))
        gap = float(f.lo[k] - h.hi[k]) if h.centre[k] < f.centre[k] else float(h.lo[k] - f.hi[k])
        if not 0.0 < gap <= 2.0 * float(h.size[k]):
            continue
        shift = gap if h.centre[k] < f.centre[k] else -gap
        h.lo[k] += shift
        h.hi[k] += shift
        h.evidence.append(f"moved {gap:.0f} mm onto the face of {f.key}, which the model's "
                          "voxels left it short of")


def _touch(a: Draft, b: Draft, tol: float) -> bool:
    return bool(np.all(a.lo <= b.hi + tol) and np.all(b.lo <= a.hi + tol))


def contact_axis(a: Draft, b: Draft, tol: float, skip: int = -1) -> tuple[int, int] | None:
    """Where a ends at b: (axis, side of b on which a's body lies), or None.

    Among the axes along which a ends inside b's range, the one the two boxes overlap
    least on (to the tolerance) is where they meet (a door over a side's front edge meets
    it along the depth, not along the side's thin axis); ties go to a lying on b's upper
    end when it overlaps b less that way, to the millimetre (a hutch top whose end is a
    few millimetres over a side's edge lies on the side), then to the axis b is thinnest
    along.
    """
    found = []
    for k in range(3):
        if k == skip:
            continue
        # a's body lies beyond b: by the tolerance, or by half of a where a is thinner
        # (an 18 mm door before a side, measured with voxels of 12 mm or more)
        beyond = min(tol, 0.5 * float(a.hi[k] - a.lo[k]))
        starts_in = (b.lo[k] - tol <= a.lo[k] <= b.hi[k] + tol) and a.hi[k] > b.hi[k] + beyond
        ends_in = (b.lo[k] - tol <= a.hi[k] <= b.hi[k] + tol) and a.lo[k] < b.lo[k] - beyond
        overlap = max(0.0, float(min(a.hi[k], b.hi[k]) - max(a.lo[k], b.lo[k])))
        for ok, side in ((starts_in, 1), (ends_in, -1)):
            if ok:
                # (rank, then what decides) per candidate; the index keeps ties in order
                found.append(((round(overlap / max(tol, 1e-9)), float(b.hi[k] - b.lo[k]), k,
                               len(found)), k, side, overlap))
    if not found:
        return None
    rank, k, side, overlap = min(found)
    for r, k2, side2, overlap2 in found:
        if k2 == 2 and side2 > 0 and r[0] == rank[0] and overlap2 < overlap:
            return k2, side2  # a lies on b's upper end
    return k, side


def joints_from_parse(drafts: list[Draft], analysis, tol: float) -> list[Joint]:
    by_prim = {d.primitives[0]: d for d in drafts if d.primitives}
    out = []
    for a_pid, b_pid, source in analysis.parse.joints:
        a, b = by_prim.get(a_pid), by_prim.get(b_pid)
        if a is None or b is None:
            continue
        c = contact_axis(a, b, tol)
        if c is None:
            c2 = contact_axis(b, a, tol)
            if c2 is None:
                continue
            a, b, c = b, a, c2
            source += " (reversed by the geometry)"
        out.append(Joint(a.key, b.key, c[0], c[1], source))
    out = _nearest_ends(out, drafts, tol)
    # two parts that only meet inside a third (two aprons grown into the same leg) do
    # not touch; a third that itself butts into one of them (the other stretcher at a
    # leg, grown into the leg as well) is not what they meet inside
    butting = {(j.a, j.b) for j in out}
    out = [j for j in out if not _meet_inside_another(by_key(drafts, j.a), by_key(drafts, j.b),
                                                      drafts, tol, butting)]
    # completed parts join what their mirror source joins, mirrored
    for d in drafts:
        if not d.completed:
            continue
        for e in drafts:
            if e is d or e.completed or not _touch(d, e, tol):
                continue
            c = contact_axis(d, e, tol)
            if c is not None:
                out.append(Joint(d.key, e.key, c[0], c[1], "completed part"))
    return out


def split_at_middle_legs(drafts: list[Draft], joints: list[Joint], tol: float) -> None:
    """An apron drawn in two pieces either side of a middle leg, flush with its face (a
    long table's or a desk's six legs), grows together through the leg's voxels and is
    lexed as one: the leg would be set behind it.  Where an apron runs on past a leg on
    both sides, its face flush with the leg's and the leg as tall as it, it is cut in two
    at the leg, each piece butting it, as drawn."""
    g = sum(1 for d in drafts if d.key.startswith("g")) + 1
    for leg in [d for d in drafts if d.name == "leg"]:
        for a in [d for d in drafts if d.name == "apron" and d.thin_axis in (0, 1)]:
            t = a.thin_axis
            k = 1 - t
            flush = abs(a.lo[t] - leg.lo[t]) <= tol or abs(a.hi[t] - leg.hi[t]) <= tol
            if not (flush and a.lo[k] < leg.lo[k] - tol and a.hi[k] > leg.hi[k] + tol
                    and leg.lo[t] < a.hi[t] and leg.hi[t] > a.lo[t]
                    and leg.lo[2] <= a.lo[2] + tol and leg.hi[2] >= a.hi[2] - tol):
                continue
            right = replace(a, key=f"g{g}", lo=a.lo.copy(), hi=a.hi.copy(),
                            evidence=list(a.evidence))
            g += 1
            a.hi[k], right.lo[k] = leg.lo[k], leg.hi[k]
            for e in (a, right):
                e.evidence.append(f"cut at {leg.key}, a leg it runs past flush with its face: "
                                  "the model's two aprons, grown together through the leg")
            drafts.append(right)
            # a's joints go to the pieces that still touch their partners; the leg's
            # joint is replaced by the two butt joints below
            for j in [j for j in joints if a.key in (j.a, j.b)]:
                other = by_key(drafts, j.b if j.a == a.key else j.a)
                if other is leg or not _touch(a, other, tol):
                    joints.remove(j)
                if other is not leg and _touch(right, other, tol):
                    joints.append(replace(j, a=right.key if j.a == a.key else j.a,
                                          b=right.key if j.b == a.key else j.b))
            joints += [Joint(a.key, leg.key, k, -1, "cut at the leg"),
                       Joint(right.key, leg.key, k, 1, "cut at the leg")]


def fix_carrying_shelves(drafts: list[Draft], joints: list[Joint], diags: list) -> None:
    """A shelf that a divider stands on or hangs from is a fixed shelf: doweled and
    cam-locked to its walls, not laid on pins.  The divider is fixed to it, and a shelf on
    pins could be lifted out with the divider on it.  IKEA fixes the shelf that stiffens a
    case (BILLY: "1 fixed shelf and 4 adjustable shelves", rules.md section 1)."""
    by = {d.key: d for d in drafts}
    fixed = []
    for j in joints:
        a, b = by.get(j.a), by.get(j.b)
        if a is not None and b is not None and a.name == "divider" and b.name == "shelf":
            b.name = "fixed-shelf"
            b.evidence.append(f"fixed shelf: divider {a.key} is fixed to it")
            fixed.append(b.key)
    if fixed:
        _diag(diags, "I113", f"{len(fixed)} shelf(s) carrying a divider made fixed shelves "
                             f"({', '.join(fixed)})", fixed)


def fix_frame_shelves(drafts: list[Draft], joints: list[Joint], tol: float, diags: list) -> None:
    """An open unit hung between two sides, with no top, bottom or tabletop (grammar rule
    c1b, the paper's rules 17-19): its highest and its lowest shelves are what hold the sides
    together, so they are fixed (doweled and cam-locked, as a top and a bottom), not laid on
    pins.  On pins alone the sides would fall away from the shelves.  Every shelf at those
    two levels is fixed: a double-faced unit has one facing each way."""
    if any(d.name in ("top", "bottom", "tabletop") for d in drafts):
        return  # a carcass, or a desk whose top holds its sides
    by = {d.key: d for d in drafts}
    hung = set()
    for j in joints:
        a, b = by.get(j.a), by.get(j.b)
        if a is not None and b is not None and {a.name, b.name} == {"shelf", "side"}:
            hung.add(a.key if a.name == "shelf" else b.key)
    shelves = [by[k] for k in hung]
    if len(shelves) < 2:
        return
    lo = min(float(d.lo[2]) for d in shelves)
    hi = max(float(d.hi[2]) for d in shelves)
    fixed = sorted(d.key for d in shelves if d.lo[2] <= lo + tol or d.hi[2] >= hi - tol)
    for k in fixed:
        by[k].name = "fixed-shelf"
        by[k].evidence.append("fixed shelf: the highest or lowest shelf between the sides, "
                              "which holds them together")
    _diag(diags, "I135", f"{len(fixed)} shelf(s) at the top and bottom of an open unit made "
                         f"fixed shelves, to hold its sides together ({', '.join(fixed)})", fixed)


def stack_surface_panels(drafts: list[Draft], joints: list[Joint], tol: float,
                         diags: list) -> None:
    """A surface-only top over a surface-only board under it (a round top's face 21 mm
    above a mounting board's): each needs its stock thickness in the gap, and, joined to
    nothing between them, the two grow into each other.  Horizontal sheet panels lying
    over each other, closer than their thicknesses together and one of them a surface in
    the model, are stacked: the upper one rests on the lower one (the fit moves what lies
    under it down, not the upper one's face, which the model has)."""
    joined = {frozenset((j.a, j.b)) for j in joints}
    flat = [d for d in drafts if d.supply == "sheet" and d.shape in ("panel", "profile")
            and d.thin_axis == 2 and d.thickness_mm > 0]
    for up in flat:
        for low in flat:
            if up is low or frozenset((up.key, low.key)) in joined:
                continue
            if not (up.surface_only or low.surface_only) or up.lo[2] <= low.hi[2]:
                continue
            gap = float(up.lo[2] - low.hi[2])
            if gap >= up.thickness_mm + low.thickness_mm - tol:
                continue  # room for both
            ov = np.clip(np.minimum(up.hi[:2], low.hi[:2]) - np.maximum(up.lo[:2], low.lo[:2]),
                         0, None)
            if float(np.prod(ov)) < 0.5 * min(float(np.prod(d.size[:2])) for d in (up, low)):
                continue
            joints.append(Joint(up.key, low.key, 2, 1, "stacked surface panels"))
            joined.add(frozenset((up.key, low.key)))
            _diag(diags, "I133", f"{up.key} ({up.name}) rests on {low.key} ({low.name}): both are "
                                 f"surfaces in the model, {gap:.0f} mm apart, less than their "
                                 "thicknesses together", (up.key, low.key))


def _nearest_ends(joints: list[Joint], drafts: list[Draft], tol: float) -> list[Joint]:
    """One end of a part butts the nearest parts it meets there: a spindle under an apron
    under the top ends at the apron, not at both (which would squeeze the apron flat)."""
    by = {d.key: d for d in drafts}

    def reach(j):  # how far along the axis a's end goes to meet b (below b: b's low face)
        b = by[j.b]
        return float(b.lo[j.axis]) if j.side < 0 else -float(b.hi[j.axis])

    nearest: dict = {}
    for j in joints:
        end = (j.a, j.axis, j.side)
        nearest[end] = min(nearest.get(end, np.inf), reach(j))
    return [j for j in joints if reach(j) <= nearest[(j.a, j.axis, j.side)] + tol]


def by_key(drafts: list[Draft], key: str) -> Draft:
    return next(d for d in drafts if d.key == key)


def _meet_inside_another(a: Draft, b: Draft, drafts: list[Draft], tol: float,
                         butting: set = frozenset()) -> bool:
    lo = np.maximum(a.lo, b.lo) - tol
    hi = np.minimum(a.hi, b.hi) + tol
    vol = float(np.prod(np.maximum(hi - lo, 1e-9)))
    for c in drafts:
        if c is a or c is b or (c.key, a.key) in butting or (c.key, b.key) in butting:
            continue
        inside = np.prod(np.clip(np.minimum(hi, c.hi + tol) - np.maximum(lo, c.lo - tol), 0, None))
        if inside >= 0.8 * vol:
            return True
    return False


FRAMING = ("side", "top", "bottom", "divider", "fixed-shelf")  # a back is screwed to their edges


@functools.cache
def edge_pinned_thickness() -> float:
    """The thinnest back whose edges take the pins a back butting a side is joined with
    (connectors.toml): twice the pin's diameter, as a dowel is half the thickness of the
    panel it goes into (rules.md section 3)."""
    from .joints import connector_catalog, recipe_for
    cons, _ = connector_catalog()
    names, _ = recipe_for("back", "side")
    pins = [cons[n]["diameter_mm"] for n in names if cons[n]["kind"] == "pin"]
    return 2.0 * min(pins) if pins else math.inf


def carcass_back(d: Draft) -> bool:
    """Is d a back thick enough for the carcass's pins in its edges: a carcass panel that
    stays where the model has it, dowelled to the parts round it (joints.recipe_names)?"""
    return d.name == "back" and float(d.thickness_mm or d.size[d.thin_axis]) >= edge_pinned_thickness()


def overlay_inset_backs(drafts: list[Draft], joints: list[Joint], tol: float,
                        diags: list) -> None:
    """A thin back set in between the carcass parts meets them only with its edges: held
    by nothing unless the parts are grooved for it, which the kit does not machine.  It
    is laid over their rear edges instead, as on a knock-down cabinet's nailed-on back
    (rules.md), and screwed to them: it covers the carcass's rear, and the piece grows
    by its thickness in depth.  (I128)  A back thick enough for the carcass's dowels in
    its edges (a 28 mm board between the sides: psb m845; 44 mm of solid pine: m851) is a
    carcass panel: it stays where the model has it, dowelled to the parts round it
    (joints.recipe_names)."""
    for b in [d for d in drafts if d.name == "back"]:
        if carcass_back(b) or b.supply != "sheet":
            continue
        t = b.thin_axis
        others = [d for d in drafts if d is not b]
        if not others:
            continue
        # the rear is the side of the back away from the middle of the piece
        mid = (min(d.lo[t] for d in others) + max(d.hi[t] for d in others)) / 2
        up = b.centre[t] > mid
        rear = b.hi[t] if up else b.lo[t]
        frame = [d for d in others if d.name in FRAMING and _touch(d, b, tol)
                 and abs((d.hi[t] if up else d.lo[t]) - rear) <= tol]
        if len(frame) < 2:
            continue
        # inset: it sits between two frame parts across one of its axes (the sides), not
        # over their rear edges (a back that grew into the top and bottom in the voxels
        # still sits between the sides)
        o = [k for k in range(3) if k != t]
        if not any(any(d.hi[k] <= b.lo[k] + 1.0 for d in frame)
                   and any(d.lo[k] >= b.hi[k] - 1.0 for d in frame) for k in o):
            _cover_rear_edges(b, frame, o, diags)
            continue
        outside = float(max(d.hi[t] for d in frame)) if up else float(min(d.lo[t] for d in frame))
        thick = float(b.thickness_mm or b.size[t])
        old = (b.lo.copy(), b.hi.copy())
        for k in o:
            b.lo[k] = min(float(d.lo[k]) for d in frame)
            b.hi[k] = max(float(d.hi[k]) for d in frame)
        b.lo[t], b.hi[t] = (outside, outside + thick) if up else (outside - thick, outside)
        # its edge joints go; the parts that end at its face (shelves) still butt it
        keys = {d.key for d in frame}
        joints[:] = [j for j in joints if not ({j.a, j.b} & keys and b.key in (j.a, j.b))]
        joints += [Joint(d.key, b.key, t, -1 if up else 1, "back laid over the rear edges")
                   for d in frame]
        grow = [f"{b.hi[k] - b.lo[k] - (old[1][k] - old[0][k]):.0f}" for k in o]
        _diag(diags, "I128", f"{b.key} (back) sat between {', '.join(d.key for d in frame)} on its "
                             f"edges; laid over their rear edges instead (+{grow[0]} x +{grow[1]} mm), "
                             f"the piece {thick:.0f} mm deeper", (b.key,) + tuple(d.key for d in frame))


def _cover_rear_edges(b: Draft, frame: list[Draft], axes: list[int], diags: list) -> None:
    """A back over the carcass's rear edges that stops short of the frame's outer faces,
    over part of a side's edge only (a BILLY back drawn to its groove's width, 2 mm onto
    12 mm sides), leaves its screws nothing to go into: it grows out to cover those edges,
    by at most the thickness of the part it covers.  (I134)"""
    grew = []
    for k in axes:
        for end in (0, 1):
            # the frame parts whose edge (across their thickness, along k) it covers in part
            edge = [d for d in frame if d.thin_axis == k and d.shape == "panel"
                    and (d.lo[k] < b.lo[k] - 0.5 if end == 0 else d.hi[k] > b.hi[k] + 0.5)
                    and d.lo[k] < b.hi[k] and d.hi[k] > b.lo[k]]
            if not edge:
                continue
            out = min(d.lo[k] for d in edge) if end == 0 else max(d.hi[k] for d in edge)
            grew.append(f"{abs(out - (b.lo[k] if end == 0 else b.hi[k])):.0f}")
            if end == 0:
                b.lo[k] = out
            else:
                b.hi[k] = out
    if grew:
        _diag(diags, "I134", f"{b.key} (back) stopped short of the rear edges it is screwed to; "
                             f"it covers them now (+{' +'.join(grew)} mm)",
              (b.key,) + tuple(d.key for d in frame))


CARRIERS = ("leg", "column", "side", "spindle", "hutch-side")  # parts that carry what is above


def close_support_gaps(drafts: list[Draft], joints: list[Joint], pitch: float,
                       diags: list) -> None:
    """A leg (column, side...) that stops just short of the part above it carries that
    part: the gap, a voxel or two, is the model's resolution or its modeller's, not
    a design.  The support is lengthened to meet the part and joined to it."""
    joined_above = {j.a for j in joints if j.axis == 2 and j.side < 0}
    joined_above |= {j.b for j in joints if j.axis == 2 and j.side > 0}
    for d in drafts:
        if d.name not in CARRIERS or d.key in joined_above:
            continue
        cross = float(np.prod(d.size[:2]))
        best = None
        for e in drafts:
            if e is d:
                continue
            gap = float(e.lo[2] - d.hi[2])
            if not (-0.1 < gap <= 2.0 * pitch or gap > 0 and _band_beside(d, e, drafts, pitch)):
                continue
            ov = np.clip(np.minimum(d.hi[:2], e.hi[:2]) - np.maximum(d.lo[:2], e.lo[:2]), 0, None)
            if float(np.prod(ov)) >= 0.5 * cross and (best is None or gap < best[0]):
                best = (gap, e)
        if best is None:
            continue
        gap, e = best
        d.hi[2] = e.lo[2]
        joints.append(Joint(d.key, e.key, 2, -1, "support closed onto the part it carries"))
        if gap > 0.5:
            _diag(diags, "I125", f"{d.key} ({d.name}) lengthened {gap:.0f} mm to carry "
                                 f"{e.key} ({e.name}), which it stopped short of", (d.key, e.key))


def _band_beside(d: Draft, e: Draft, drafts: list[Draft], pitch: float) -> bool:
    """Does a rail or apron beside support d (touching it) span the gap up to e, from
    below d's top to e's underside?  Then the gap lies inside the frame (a leg ending
    inside the apron band of a thin top), and d reaches e within the piece's outline."""
    for f in drafts:
        if f is d or f is e or f.lo[2] > d.hi[2] or f.hi[2] < e.lo[2] - pitch:
            continue
        if _touch(f, d, pitch) and _touch(f, e, pitch):
            return True
    return False


MIN_CONTACT_MM = 10.0  # an 8 mm dowel with a millimetre of wall either side
UNGLUED = ("door", "drawer", "handle", "wheel", "slide", "drawer-side", "drawer-back",
           "drawer-bottom")  # hinged, sliding or screwed on: never doweled to a neighbour


def _contact_area(a: Draft, b: Draft, axis: int, tol: float) -> float:
    o = [k for k in range(3) if k != axis]
    ov = np.minimum(a.hi[o], b.hi[o]) - np.maximum(a.lo[o], b.lo[o])
    return float(np.prod(np.clip(ov, 0, None))) if _touch(a, b, tol) else 0.0


def drop_open_joints(drafts: list[Draft], joints: list[Joint], diags: list,
                     limit_mm: float = TOL.joint_mm) -> None:
    """A joint between parts the fit left apart (a trim the derivation attached to a rail
    it does not reach, 60 mm off) would be a connector across a gap: it is dropped, and
    the part is joined to what it does touch, if anything (``join_islands``).  (I129)"""
    by = {d.key: d for d in drafts}
    keep = []
    for j in joints:
        a, b = by.get(j.a), by.get(j.b)
        if a is None or b is None:
            continue
        gap = gap_between((a.lo, a.hi), (b.lo, b.hi))
        if gap > limit_mm:
            _diag(diags, "I129", f"{j.a} ({a.name}) and {j.b} ({b.name}) are {gap:.0f} mm apart "
                                 "after the fit: not joined", (j.a, j.b))
            continue
        keep.append(j)
    joints[:] = keep


def join_islands(drafts: list[Draft], joints: list[Joint], tol: float, diags: list) -> None:
    """Parts the derivation left unjoined to the rest of the piece (a trim glued under a
    rail, a block between two posts) are joined where they touch it face to face, the
    largest contact first, until every part hangs together or no touching pair is left.
    """
    groups = Groups(d.key for d in drafts)
    find = groups.find
    by = {d.key: d for d in drafts}

    def holds(x, y, axis):
        """Is the contact large enough for a connector: not a corner, not a sliver
        narrower than a dowel with its walls?"""
        area = _contact_area(x, y, axis, tol)
        smaller = min(float(np.prod(np.delete(d.size, axis))) for d in (x, y))
        o = [k for k in range(3) if k != axis]
        narrow = float(np.min(np.minimum(x.hi[o], y.hi[o]) - np.maximum(x.lo[o], y.lo[o])))
        return area >= max(100.0, 0.1 * smaller) and narrow >= MIN_CONTACT_MM

    for j in joints:
        # a joint across a sliver of contact (a bracket touching a leg along its corner)
        # takes no connector: it does not hold the part
        if j.a in by and j.b in by and not holds(by[j.a], by[j.b], j.axis):
            continue
        groups.join(j.a, j.b)
    while True:
        best = None
        for i, a in enumerate(drafts):
            for b in drafts[i + 1:]:
                if find(a.key) == find(b.key) or a.name in UNGLUED or b.name in UNGLUED:
                    continue
                for x, y in ((a, b), (b, a)):
                    c = contact_axis(x, y, tol)
                    if c is None:
                        continue
                    area = _contact_area(x, y, c[0], tol)
                    if holds(x, y, c[0]) and (best is None or area > best[0]):
                        best = (area, x, y, c)
        if best is None and _slide_onto_a_holder(drafts, find, holds, tol, diags):
            continue
        if best is None:
            break
        _, x, y, (axis, side) = best
        _close_onto(x, y, axis, side)
        joints.append(Joint(x.key, y.key, axis, side, "touching, joined to hold the piece together"))
        groups.join(x.key, y.key)
        _diag(diags, "I126", f"{x.key} ({x.name}) joined to {y.key} ({y.name}), which it touches: "
                             "the derivation left it apart from the rest", (x.key, y.key))


def _slide_onto_a_holder(drafts: list[Draft], find, holds, tol: float, diags: list) -> bool:
    """A part left on its own because it rests across the joint line of two others (a
    plinth strip under both a side and the bottom, 8 mm on each) is slid across, by less
    than its width, until it lies wholly on one of them: the smallest slide that
    gives a contact a connector can hold, without running into any part.  Returns
    whether a part moved."""
    sizes: dict = {}
    for d in drafts:
        sizes[find(d.key)] = sizes.get(find(d.key), 0) + 1
    main = max(sizes, key=lambda k: (sizes[k], k))
    best = None
    for d in drafts:
        if find(d.key) == main or sizes[find(d.key)] > 1 or d.name in UNGLUED:
            continue
        for e in drafts:
            if find(e.key) != main or e.name in UNGLUED:
                continue
            c = contact_axis(d, e, tol)
            if c is None:
                continue
            for u in (k for k in range(3) if k != c[0]):
                for shift in (float(e.lo[u] - d.lo[u]), float(e.hi[u] - d.hi[u])):
                    if not 0 < abs(shift) < float(d.size[u]):
                        continue
                    step = np.eye(3)[u] * shift
                    moved = replace(d, lo=d.lo + step, hi=d.hi + step)
                    if not holds(moved, e, c[0]) or any(
                            f is not d and gap_between((moved.lo, moved.hi), (f.lo, f.hi)) < -0.1
                            for f in drafts):
                        continue
                    area = _contact_area(moved, e, c[0], tol)
                    # the smallest slide; then the larger contact; then toward the middle
                    key = (round(abs(shift), 1), -round(area), abs(float(moved.centre[u])), d.key)
                    if best is None or key < best[0]:
                        best = (key, d, u, shift, e)
    if best is None:
        return False
    _, d, u, shift, e = best
    d.lo[u] += shift
    d.hi[u] += shift
    _diag(diags, "I132", f"{d.key} ({d.name}) slid {abs(shift):.0f} mm along {'xyz'[u]} to rest "
                         f"wholly on {e.key} ({e.name}): it lay across a joint line, on too "
                         "little of either part to be fixed", (d.key, e.key))
    return True


def _close_onto(x: Draft, y: Draft, axis: int, side: int) -> None:
    """Make x, which ends at y along axis (on y's ``side``), meet it exactly: the fit is
    done when islands are joined, so the gap of a voxel or less is closed here, by the
    smaller part whose stock thickness is not on that axis (the larger one meets
    other parts with that face)."""
    gap = float(x.lo[axis] - y.hi[axis]) if side > 0 else float(y.lo[axis] - x.hi[axis])
    if gap <= 0:
        return
    # the face of each that looks at the other: x's low face when it lies above y
    faces = [(x, side < 0, y), (y, side > 0, x)]
    for d, high, other in sorted(faces, key=lambda f: float(np.prod(f[0].size))):
        if not (d.supply == "sheet" and d.thin_axis == axis):
            if high:
                d.hi[axis] = other.lo[axis]
            else:
                d.lo[axis] = other.hi[axis]
            return


def raise_onto_bought_supports(drafts: list[Draft], tol: float, diags: list) -> None:
    """A bought castor or leg has its catalogue height, not the model's: the piece it
    carries rises (or sinks) by the difference, whole, instead of being squeezed."""
    supports = [d for d in drafts if d.supply == "purchased" and d.lo[2] <= tol
                and d.name in ("wheel", "leg") and d.section_mm]
    if not supports:
        return
    deltas = []
    for d in supports:
        height = d.section_mm[0] if d.name == "wheel" else float(d.size[2])
        deltas.append(height - float(d.size[2]))
    delta = float(np.median(deltas))
    if abs(delta) < 0.01:
        return
    top = float(np.median([d.hi[2] for d in supports]))
    for d in drafts:
        if d in supports:
            continue
        if d.lo[2] >= top - tol:
            d.lo[2] += delta
            d.hi[2] += delta
    diags.append({"code": "I120", "stage": "infer", "parts": [d.key for d in supports],
                  "message": f"the piece stands {delta:+.0f} mm higher on catalogue "
                             f"{supports[0].name}s than in the model"})


def _stands_off(d: Draft, drafts: list[Draft], t: int, outer_high: bool, tol: float) -> bool:
    """Do the parts behind a surface-only panel all end short of it, by more than a voxel
    and no more than about a stock thickness?
    Then the surface is the panel's outer face and its thickness fills that gap (a table top
    modelled as its upper face, the legs ending under it), instead of growing outwards."""
    if d.thickness_mm <= 0:
        return False
    other = [k for k in range(3) if k != t]
    near = None
    for e in drafts:
        if e is d or e.name == PARSE_TRIM:
            continue
        if any(min(e.hi[k], d.hi[k]) - max(e.lo[k], d.lo[k]) <= 0 for k in other):
            continue
        face = float(e.hi[t]) if outer_high else float(e.lo[t])
        behind = face <= d.lo[t] + tol if outer_high else face >= d.hi[t] - tol
        if behind:
            near = face if near is None else (max(near, face) if outer_high else min(near, face))
    if near is None:
        return False
    gap = float(d.lo[t]) - near if outer_high else near - float(d.hi[t])
    return tol < gap <= 1.5 * d.thickness_mm + tol


def fit(drafts: list[Draft], joints: list[Joint], pitch: float, diags: list,
        exact=None) -> None:
    """Solve the face equalities (see ``solve``) and write the boxes back.

    ``exact(draft, axis, high)`` says whether a face lies on a plane of the mesh (then
    two faces are coplanar only within 1 mm); other faces are known to a voxel.
    """
    idx = {d.key: i for i, d in enumerate(drafts)}
    sys = BoxSystem(np.array([d.lo for d in drafts]), np.array([d.hi for d in drafts]))
    tol = 1.5 * pitch
    exact = exact or (lambda d, k, high: False)
    held = _held_lengths(drafts, joints, idx)
    lo_all = np.min([d.lo for d in drafts], axis=0)
    hi_all = np.max([d.hi for d in drafts], axis=0)
    # 1. thickness and sections
    for i, d in enumerate(drafts):
        if d.supply == "sheet" and d.shape in ("panel", "profile"):
            t = d.thin_axis
            if d.surface_only:
                # a surface in the model: its plane is the face that lies on the mesh
                lo_on, hi_on = exact(d, t, False), exact(d, t, True)
                if hi_on and not lo_on:
                    sys.lo0[i, t] = d.hi[t]
                elif lo_on and not hi_on:
                    sys.hi0[i, t] = d.lo[t]
            sys.size(i, t, d.thickness_mm, f"{d.key} thickness")
            anchor = rule_for(d.name).get("anchor", "centre")
            if anchor == "outer":
                # trust the face on the outside of the piece; a surface-only panel is a
                # plane the parts behind it end at, so its thickness grows outwards
                outer_high = abs(d.hi[t] - hi_all[t]) < abs(d.lo[t] - lo_all[t])
                if d.name in FRONTS and t == 1:
                    outer_high = False  # a front faces the front (a hutch's doors stand
                    # behind the middle of the desk's depth)
                elif abs(d.hi[t] - hi_all[t]) > tol and abs(d.lo[t] - lo_all[t]) > tol:
                    outer_high = d.centre[t] > (lo_all[t] + hi_all[t]) / 2
                keep = (not outer_high) if d.surface_only else outer_high
                if d.surface_only and _stands_off(d, drafts, t, outer_high, tol):
                    keep = outer_high
                sys.trust(i, keep, t, 20.0)
                sys.trust(i, not keep, t, 0.05)
        elif d.section_mm and d.name == "wheel":
            dia, _, width = d.section_mm
            axle = d.thin_axis
            for k in range(3):
                sys.size(i, k, width if k == axle else dia, f"{d.key} wheel")
        elif d.section_mm:
            for k, s in _section_sizes(d):
                if (i, k) not in held:
                    sys.size(i, k, s, f"{d.key} section")
    # 2. the floor; a part the joints stand on another (a divider grown down into the
    # plinth block it stands on) is not on it
    resting = {j.a for j in joints if j.axis == 2 and j.side > 0}
    for i, d in enumerate(drafts):
        if d.lo[2] - lo_all[2] <= tol and d.key not in resting:
            sys.fix(i, False, 2, 0.0, f"{d.key} on the floor")
    # 3. butt joints: a starts where b ends; a's own measurement of that face is the
    # voxels it grew into b, so it does not count (nor does it make faces coplanar)
    derived = set()
    for j in joints:
        derived.add((idx[j.a], j.axis, j.side < 0))
        a, b = idx[j.a], idx[j.b]
        if j.side > 0:
            sys.equal_faces(a, False, b, True, j.axis, f"{j.a} butts {j.b}")
            sys.trust(a, False, j.axis, 0.0)
            if j.axis == 2:
                _cover_edge(sys, drafts[a], a, drafts[b], b, derived)
        else:
            sys.equal_faces(a, True, b, False, j.axis, f"{j.a} butts {j.b}")
            sys.trust(a, True, j.axis, 0.0)
    # 4. a section is a measurement snapped to a millimetre: where joints hold both ends
    # of a solid part on an axis (a leg between a foot and a rail, the foot 1 mm thinner
    # than its mirror) the part takes the length the joints leave it
    for i, k in sorted(held):
        for axis, s in _section_sizes(drafts[i]):
            if axis == k:
                if not sys.size(i, k, s, f"{drafts[i].key} section held by its joints"):
                    drafts[i].evidence.append(f"{'xyz'[k]} length set by the joints at both "
                                              f"ends, not its {s:.0f} mm section")
    # 5. coplanar faces stay coplanar: touching parts, and the faces of the envelope; a
    # handle's faces are no planes of the piece (a knob's face a voxel behind the top's
    # front edge would pull the top back to it)
    n = len(drafts)
    for i in range(n):
        for k in range(n):
            if k <= i:
                continue
            di, dk = drafts[i], drafts[k]
            if "handle" in (di.name, dk.name):
                continue
            touching = _touch(di, dk, tol)
            for ax in range(3):
                for high in (False, True):
                    if (i, ax, high) in derived or (k, ax, high) in derived:
                        continue
                    vi = di.hi[ax] if high else di.lo[ax]
                    vk = dk.hi[ax] if high else dk.lo[ax]
                    both_exact = exact(di, ax, high) and exact(dk, ax, high)
                    if abs(vi - vk) > (1.0 if both_exact else tol):
                        continue
                    envelope = abs(vi - (hi_all[ax] if high else lo_all[ax])) <= tol
                    if touching or envelope:
                        if not sys.linked(i, high, k, high, ax):
                            sys.equal_faces(i, high, k, high, ax, f"{di.key}/{dk.key} coplanar")
    lo, hi = sys.solve()
    for i, d in enumerate(drafts):
        d.lo, d.hi = lo[i], hi[i]
    important = [r for r in sys.refused if "coplanar" not in r and "held by" not in r]
    if important:
        _diag(diags, "W210", f"{len(important)} fitting constraint(s) contradicted others and "
                             f"were left out: {'; '.join(important[:4])}")


def _cover_edge(sys: BoxSystem, a: Draft, ai: int, b: Draft, bi: int, derived: set) -> None:
    """a lies on the upper end of the panel b: where a's end falls within b's thickness
    (a hutch top 5 mm over a side 18 mm thick) it goes out to b's outer face, so a covers
    the edge it stands on and the dowels in the middle of that edge go into a."""
    t = b.thin_axis
    if b.supply != "sheet" or t == 2:
        return
    for high in (False, True):
        end = float(a.hi[t] if high else a.lo[t])
        inside = b.lo[t] + SHEET_EPS < end < b.hi[t] - SHEET_EPS
        beyond = a.lo[t] < b.lo[t] if high else a.hi[t] > b.hi[t]  # a's body on b's inner side
        if inside and beyond and (ai, t, high) not in derived:
            sys.equal_faces(ai, high, bi, high, t, f"{a.key} covers the edge of {b.key}")
            derived.add((ai, t, high))


def _held_lengths(drafts: list[Draft], joints: list[Joint],
                  idx: dict) -> set[tuple[int, int]]:
    """(part, axis) where joints hold both ends of a part and leave it at least half its
    measured length (which counts what it grew into its neighbours): there the joints,
    not the snapped section, decide.  Joints that would squeeze it more are the ones
    that are wrong, and the section stays."""
    by = {d.key: d for d in drafts}
    ends: dict = {}
    for j in joints:
        a, b = by[j.a], by[j.b]
        # each meets the other's face: b's high face and a's low one when a lies above
        up = j.side > 0
        ends.setdefault((idx[j.a], j.axis), {})[not up] = float(b.hi[j.axis] if up else b.lo[j.axis])
        ends.setdefault((idx[j.b], j.axis), {})[up] = float(a.lo[j.axis] if up else a.hi[j.axis])
    held = set()
    for (i, k), faces in ends.items():
        if len(faces) == 2 and faces[True] - faces[False] >= 0.5 * drafts[i].size[k]:
            held.add((i, k))
    return held


def _section_sizes(d: Draft) -> list[tuple[int, float]]:
    """(axis, size) of a solid part's section: the axes other than its thin axis."""
    if not d.section_mm or d.name == "wheel" or (d.supply == "sheet"
                                                 and d.shape in ("panel", "profile")):
        return []
    return list(zip([k for k in range(3) if k != d.thin_axis], d.section_mm))


def fit_without_collapse(drafts: list[Draft], joints: list[Joint], pitch: float, tol: float,
                         diags: list, exact=None) -> None:
    """``fit``, and where the joints pinned both ends of a part to one plane (an apron
    told to sit on the legs and to butt the top the legs carry: it comes out 0 mm high),
    the joints across that direction are moved to the next way the parts meet, or
    dropped, and the fit is done again from the model's boxes."""
    boxes = [(d.lo.copy(), d.hi.copy()) for d in drafts]
    fit(drafts, joints, pitch, diags, exact=exact)
    flat = {(d.key, k) for d, (lo, hi) in zip(drafts, boxes) for k in range(3)
            if hi[k] - lo[k] >= 5.0 and d.size[k] < max(1.0, 0.2 * (hi[k] - lo[k]))}
    if not flat:
        return
    for d, (lo, hi) in zip(drafts, boxes):
        d.lo, d.hi = lo.copy(), hi.copy()
    across = [i for i, j in enumerate(joints) if (j.a, j.axis) in flat or (j.b, j.axis) in flat]
    # the joints the grammar assumed go first; those the geometry shows stay if they can
    assumed = [i for i in across if not joints[i].source.startswith("geometry")]
    for i in assumed or across:
        j = joints[i]
        c = contact_axis(by_key(drafts, j.a), by_key(drafts, j.b), tol, skip=j.axis)
        joints[i] = None if c is None else Joint(j.a, j.b, c[0], c[1], j.source + " (moved)")
        _diag(diags, "I127", f"{j.a} and {j.b} no longer meet along {'xyz'[j.axis]}: that squeezed "
                             f"{' and '.join(sorted({k for k, _ in flat}))} flat", (j.a, j.b))
    joints[:] = [j for j in joints if j is not None]
    fit(drafts, joints, pitch, diags, exact=exact)


def _exactness(analysis):
    """A face is exact when a mesh plane facing its way lies on it (within 0.3 mm)."""
    from .lex import FacePlanes
    planes = FacePlanes(analysis.placed)

    def exact(d: Draft, k: int, high: bool) -> bool:
        o = [j for j in range(3) if j != k]
        face = d.hi[k] if high else d.lo[k]
        found = planes.area_by_plane(k, 1 if high else -1, face, 0.3, d.lo[o], d.hi[o])
        return bool(found)
    return exact


def remove_overlaps(drafts: list[Draft], joints: list[Joint], diags: list,
                    limit_mm: float = 0.1) -> None:
    """Where two parts still interpenetrate, trim the one that butts (or the smaller).
    A bought piece that is mostly air in its box (a diagonal X-brace, a wire lattice
    between the legs) always gives way: its box, not the legs it runs between, is cut
    (psb m892: the legs were cut to stubs over a lattice's box)."""
    butts = {(j.a, j.b): j for j in joints}
    for _ in range(3):
        changed = False
        for a in drafts:
            for b in drafts:
                if a is b:
                    continue
                ov = np.minimum(a.hi, b.hi) - np.maximum(a.lo, b.lo)
                if np.all(ov > limit_mm):
                    if _airy(b) and not _airy(a):
                        continue  # handled when the loop reaches (b, a): b gives way
                    if _airy(a) and not _airy(b):
                        k, side, left = _least_trim(a, b)
                        if left < 1.0:
                            continue
                    else:
                        j = butts.get((a.key, b.key))
                        if j is None and (b.key, a.key) in butts:
                            continue  # handled when the loop reaches (b, a)
                        if j is None:
                            if float(np.prod(a.size)) > float(np.prod(b.size)):
                                continue
                            k = int(np.argmin(ov))
                            side = 1 if a.centre[k] > b.centre[k] else -1
                        else:
                            k, side = j.axis, j.side
                        left = (a.hi[k] - b.hi[k]) if side > 0 else (b.lo[k] - a.lo[k])
                        if left < 1.0:
                            # the cut would leave nothing of a (a rail lying along a leg, not
                            # butting it): cut where the least of a is lost instead
                            k, side, left = _least_trim(a, b)
                            if left < 1.0:
                                continue  # a lies inside b: nothing to keep; verify reports it
                    if side > 0:
                        a.lo[k] = b.hi[k]
                    else:
                        a.hi[k] = b.lo[k]
                    changed = True
        if not changed:
            break


def _airy(d: Draft) -> bool:
    """A bought piece that fills little of its box (see ``assign_materials``)."""
    return d.supply == "purchased" and d.fill < CURVED_FILL


def _least_trim(a: Draft, b: Draft) -> tuple[int, int, float]:
    """The cut taking b's box out of a that keeps the largest share of a."""
    return max(_trims(a, b), key=lambda t: t[2] / max(a.size[t[0]], 1e-9))


def _trims(a: Draft, b: Draft) -> list[tuple[int, int, float]]:
    """The cuts that take b's box out of a: (axis, side of b that a keeps, length kept)."""
    return [(k, side, float(a.hi[k] - b.hi[k]) if side > 0 else float(b.lo[k] - a.lo[k]))
            for k in range(3) for side in (1, -1)]


# ---------------------------------------------------------------- generated parts

SLIDE_CLEARANCE_MM = 13.0  # hardware.csv: Accuride 3832 needs 12.9-13.2 mm a side
SLIDE_THICKNESS_MM = 12.7
DRAWER_DEPTH_CLEARANCE_MM = 12.7  # hardware.csv: box depth = cabinet depth - 1/2 in
DRAWER_HEIGHT_CLEARANCE_MM = 12.7  # hardware.csv: box height = opening - 1/2 in
SLIDE_STEP_MM = 50.8  # hardware.csv: slides come in 2 in steps, 254-711 mm


# the upright panels a door hangs on and a drawer runs between
WALLS = ("side", "divider", "hutch-side", "hutch-divider", "case-side")
# what a door's hinge plates screw to: a wall, or a leg beside a bay framed between legs
# (a leg-and-panel desk's pedestal door hangs on the leg: psb m770)
HINGE_WALLS = WALLS + ("leg",)


def _hang_as_door(front: Draft, diags: list, code: str, why: str) -> None:
    """A front read as a drawer's with no drawer box behind it (a hutch's cell shallower
    than the shortest slide) is hung as a door on the wall beside it, as a flap over the
    cell is: a front joined to nothing would leave no kit.  One too low for two hinges
    HINGE_END_MM from its ends (a strip of moulding read as a front) is fixed where it
    is, a trim of the parts behind it."""
    if float(front.size[2]) < 2 * HINGE_END_MM:
        front.name, front.role = PARSE_TRIM, PARSE_TRIM
        front.evidence.append(f"{why}; {front.size[2]:.0f} mm high, too low for two hinges "
                              f"{HINGE_END_MM:.0f} mm from its ends: fixed as a trim")
        _diag(diags, code, f"{why}; too low to hang, fixed as a trim", [front.key])
        return
    front.name, front.role = "door", "fdoor"
    front.evidence.append(f"{why}: hung as a door")
    _diag(diags, code, f"{why}; hung as a door", [front.key])


def _between_legs(front: Draft, drafts: list[Draft]) -> tuple[Draft, Draft] | None:
    """The two legs the front stands between, one each side (within its thickness of its
    edges), level with it: (left, right), or None."""
    slack = float(front.hi[1] - front.lo[1])
    legs = [d for d in drafts if d.name == "leg" and d.lo[2] < front.centre[2] < d.hi[2]
            and d.lo[1] <= front.hi[1] and d.hi[1] >= front.lo[1]]
    left = [d for d in legs if abs(d.hi[0] - front.lo[0]) <= slack]
    right = [d for d in legs if abs(d.lo[0] - front.hi[0]) <= slack]
    if not left or not right:
        return None
    return max(left, key=lambda d: d.hi[0]), min(right, key=lambda d: d.lo[0])


@dataclass
class _Run:
    """What a drawer's slide is screwed to on one side: a wall; a side apron with a spacer
    strip ``spacer_mm`` thick on it; or a runner ``spacer_mm`` thick between two legs
    (``legs``, front and back).  ``mount`` is the x of the slide's outer face."""

    wall: Draft
    mount: float
    spacer_mm: float = 0.0
    legs: tuple = ()


SPACER_MIN_MM = 15.0  # solid stock's thinnest strip; holds the slide's 10 mm screws
SPACER_MAX_MM = 24.0  # a 4 x 30 screw through it still bites 6 mm into the apron
RUNNER_MM = 22.0  # tool default: a runner's thickness, for dowels in its ends


def _back_leg(leg: Draft, drafts: list[Draft]) -> Draft | None:
    """The leg behind ``leg``, on its side of the piece (overlapping it across)."""
    behind = [d for d in drafts if d.name == "leg" and d is not leg and d.lo[1] > leg.hi[1]
              and d.lo[0] < leg.hi[0] and d.hi[0] > leg.lo[0]]
    return min(behind, key=lambda d: d.lo[1]) if behind else None


def _apron_runs(front: Draft, legs: tuple[Draft, Draft],
                drafts: list[Draft]) -> tuple[_Run, _Run] | None:
    """A drawer front in a table's front apron, between two legs: the side aprons its
    drawer runs between, one each side at its height, running back from the legs.  The
    slides go on the aprons; where an apron's inner face lies outside the opening (the
    legs stand in from it), a solid spacer strip on the apron brings the slide to the
    opening's edge, at least SPACER_MIN_MM thick; where that would be thicker than
    SPACER_MAX_MM (legs of 50 mm or more), a runner between the front leg and the leg
    behind it, its inner face at the opening's edge, carries the slide instead.  ``legs``:
    the two legs the front stands between (``_between_legs``).  None when a side has no
    apron (or no leg behind, for a runner)."""
    zc, y0 = front.centre[2], front.hi[1]
    aprons = [d for d in drafts if d.name == "apron" and d is not front and d.thin_axis == 0
              and d.lo[2] < zc < d.hi[2] and d.hi[1] > y0 + 100
              and d.lo[1] <= max(legs[0].hi[1], legs[1].hi[1]) + 1]
    runs = []
    for leg, sign in zip(legs, (1, -1)):
        edge = leg.hi[0] if sign > 0 else leg.lo[0]
        side = [d for d in aprons if sign * (edge - (d.hi[0] if sign > 0 else d.lo[0])) >= -1]
        if not side:
            return None
        wall = max(side, key=lambda d: sign * (d.hi[0] if sign > 0 else d.lo[0]))
        inner = float(wall.hi[0] if sign > 0 else wall.lo[0])
        gap = sign * (edge - inner)
        # whole millimetres, rounded up so the slide never stands in front of the leg
        t = 0.0 if gap < 1.0 else max(SPACER_MIN_MM, float(math.ceil(gap - 0.01)))
        if t <= SPACER_MAX_MM:
            runs.append(_Run(wall, inner + sign * t, t))
            continue
        back = _back_leg(leg, drafts)
        if back is None:
            return None
        runs.append(_Run(wall, float(edge), RUNNER_MM, (leg, back)))
    return runs[0], runs[1]


def add_drawer_boxes(drafts: list[Draft], config: Config, joints: list[Joint],
                     diags: list) -> None:
    walls = [d for d in drafts if d.name in WALLS]
    backs = [d for d in drafts if d.name == "back"]
    horizontals = [d for d in drafts if d.name in ("bottom", "top", "shelf", "fixed-shelf")]
    g = sum(1 for d in drafts if d.key.startswith("g")) + 1
    for front in [d for d in drafts if d.name == "drawer"]:
        left = [w for w in walls if w.hi[0] <= front.centre[0] and w.lo[2] < front.centre[2] < w.hi[2]]
        right = [w for w in walls if w.lo[0] >= front.centre[0] and w.lo[2] < front.centre[2] < w.hi[2]]
        y0 = front.hi[1]
        if left and right:
            wl = max(left, key=lambda w: w.hi[0])
            wr = min(right, key=lambda w: w.lo[0])
            rl, rr = _Run(wl, float(wl.hi[0])), _Run(wr, float(wr.lo[0]))
            rear = backs
        else:
            legs = _between_legs(front, drafts)
            runs = _apron_runs(front, legs, drafts) if legs else None
            if runs is None:
                if legs:
                    # a drawer front in a table's apron, between two legs, with no side
                    # aprons to run on: it is fixed as the apron it stands in, a false
                    # front, and still carries its handle
                    front.name, front.role = "apron", "apron"
                    front.evidence.append("no walls or side aprons to run on: fixed between the legs")
                    _diag(diags, "W230", f"drawer front {front.key} has no walls or side aprons "
                          "to run on; fixed between the legs as a false front (no box made)",
                          [front.key])
                    continue
                _diag(diags, "W230", f"drawer front {front.key} has no walls to run on; no box "
                      "made", [front.key])
                continue
            rl, rr = runs
            wl, wr = rl.wall, rr.wall
            # the apron across the back of the frame, behind the drawer
            rear = [d for d in drafts if d.name == "apron" and d.thin_axis == 1
                    and d.lo[1] > y0 and d.lo[0] < rr.mount and d.hi[0] > rl.mount]
        x0, x1 = rl.mount + SLIDE_CLEARANCE_MM, rr.mount - SLIDE_CLEARANCE_MM
        back_y = min([b.lo[1] for b in rear] + [max(wl.hi[1], wr.hi[1])])
        depth_room = back_y - y0 - DRAWER_DEPTH_CLEARANCE_MM
        slide = math.floor(depth_room / SLIDE_STEP_MM) * SLIDE_STEP_MM
        slide = min(max(slide, 254.0), 711.2)
        if slide > depth_room + 1e-6 or x1 - x0 < 100:
            _hang_as_door(front, diags, "W231", f"no room for a drawer box behind {front.key} "
                          f"({depth_room + DRAWER_DEPTH_CLEARANCE_MM:.0f} mm deep, "
                          f"{x1 - x0:.0f} mm between the slides)")
            continue
        side_mat = config.material(config.stock["drawer_box"])
        solid = config.material(config.stock["solid"])
        bot_mat = config.material(config.stock["drawer_bottom"])
        ts, tb = side_mat.thickness_mm, bot_mat.thickness_mm
        # the opening: from the panel below to the panel above, within the front's height
        # (an overlay front covers the edge of the bottom or shelf it closes)
        xs = (x0, x1)
        below = [h.hi[2] for h in horizontals if h.hi[2] <= front.centre[2]
                 and h.lo[0] < xs[1] and h.hi[0] > xs[0] and h.hi[1] > y0]
        above = [h.lo[2] for h in horizontals if h.lo[2] >= front.centre[2]
                 and h.lo[0] < xs[1] and h.hi[0] > xs[0] and h.hi[1] > y0]
        floor = max(below + [float(front.lo[2])])
        ceiling = min(above + [float(front.hi[2])])
        half = DRAWER_HEIGHT_CLEARANCE_MM / 2
        z0 = max(floor, float(front.lo[2])) + half + tb  # the top of the drawer bottom
        top_z = min(ceiling, float(front.hi[2])) - half
        box_h = top_z - z0
        if box_h < 40:
            _hang_as_door(front, diags, "W232", f"the opening behind drawer front {front.key} "
                          "is too low for a drawer box")
            continue
        y1 = y0 + slide
        boxes = [
            ("drawer-side", "left", [x0, y0, z0], [x0 + ts, y1, z0 + box_h], 0, side_mat),
            ("drawer-side", "right", [x1 - ts, y0, z0], [x1, y1, z0 + box_h], 0, side_mat),
            ("drawer-back", "", [x0 + ts, y1 - ts, z0], [x1 - ts, y1, z0 + box_h], 1, side_mat),
            ("drawer-bottom", "", [x0, y0, z0 - tb], [x1, y1, z0], 2, bot_mat),
        ]
        made = []
        for name, qual, lo, hi, thin, mat in boxes:
            d = Draft(key=f"g{g}", name=name, role=name, lo=np.array(lo, float),
                      hi=np.array(hi, float), thin_axis=thin, completed=True, supply="sheet",
                      material=mat.name, thickness_mm=mat.thickness_mm, qualifier=qual,
                      parent=front.key)
            d.evidence.append(f"drawer box behind {front.key}: {slide:.0f} mm slides, "
                              f"{SLIDE_CLEARANCE_MM:g} mm a side (expert rule, hardware.csv)")
            g += 1
            drafts.append(d)
            made.append(d)
        sl, sr, bk, bt = made
        joints += [Joint(bk.key, sl.key, 0, 1, "drawer box"), Joint(bk.key, sr.key, 0, -1, "drawer box"),
                   Joint(sl.key, front.key, 1, 1, "drawer box"), Joint(sr.key, front.key, 1, 1, "drawer box"),
                   Joint(sl.key, bt.key, 2, 1, "drawer box"), Joint(sr.key, bt.key, 2, 1, "drawer box"),
                   Joint(bk.key, bt.key, 2, 1, "drawer box")]
        # the slides: bought parts between the box sides and the walls
        zs = z0 + box_h / 2
        for qual, lo, hi, run in (("left", [rl.mount, y0, zs - 22.5], [x0, y0 + slide, zs + 22.5], rl),
                                  ("right", [x1, y0, zs - 22.5], [rr.mount, y0 + slide, zs + 22.5], rr)):
            sign = 1 if qual == "left" else -1
            wall = run.wall
            if run.spacer_mm:
                # a solid strip on the apron (or between the legs), as long as the apron
                # runs beside the slide (the legs stand apart), 10 mm taller than the slide
                # each way, its face at the slide's
                face = run.mount - sign * run.spacer_mm
                y_lo, y_hi = ((float(run.legs[0].hi[1]), float(run.legs[1].lo[1])) if run.legs
                              else (max(y0, float(wall.lo[1])), min(y0 + slide, float(wall.hi[1]))))
                name = "runner" if run.legs else "slide-spacer"
                sp = Draft(key=f"g{g}", name=name, role=name,
                           lo=np.array([min(face, run.mount), y_lo, max(zs - 32.5, float(wall.lo[2]))]),
                           hi=np.array([max(face, run.mount), y_hi, min(zs + 32.5, float(wall.hi[2]))]),
                           thin_axis=0, completed=True, supply="solid", material=solid.name,
                           qualifier=qual, parent=front.key)
                sp.section_mm = (run.spacer_mm, float(sp.hi[2] - sp.lo[2]))
                sp.thickness_mm = run.spacer_mm
                g += 1
                drafts.append(sp)
                if run.legs:
                    sp.evidence.append(f"runner {run.spacer_mm:g} mm between the legs: the side "
                                       "apron's inner face lies too far outside the opening for "
                                       "a spacer on it; the slide goes on the runner, at the "
                                       "opening's edge (expert rule)")
                    joints += [Joint(sp.key, run.legs[0].key, 1, 1, "slide"),
                               Joint(sp.key, run.legs[1].key, 1, -1, "slide")]
                else:
                    sp.evidence.append(f"spacer {run.spacer_mm:g} mm: the side apron's inner "
                                       "face lies outside the opening between the legs; the "
                                       "slide goes on the spacer, at the opening's edge (expert "
                                       "rule)")
                    joints.append(Joint(wall.key, sp.key, 0, -sign, "slide"))
                wall = sp
            d = Draft(key=f"g{g}", name="slide", role="slide", lo=np.array(lo, float),
                      hi=np.array(hi, float), thin_axis=0, completed=True, supply="purchased",
                      material="purchased", qualifier=qual, parent=front.key,
                      section_mm=(SLIDE_CLEARANCE_MM, 45.0, slide))
            d.evidence.append(f"ball-bearing slide {slide:.0f} mm (2 in steps, hardware.csv)")
            g += 1
            drafts.append(d)
            joints.append(Joint(d.key, wall.key, 0, sign, "slide"))
            box_side = sl if qual == "left" else sr
            joints.append(Joint(d.key, box_side.key, 0, -1 if qual == "left" else 1, "slide"))
        front.evidence.append(f"drawer box of {len(made)} parts generated behind it")


def _drop_buried_trims(drafts: list[Draft], joints: list[Joint], diags: list) -> None:
    """A trim lying half inside another part's box once the parts are fitted (a sliver
    drawn twice, one copy over the other; a strip drawn on a front, pushed into the leg
    beside it) is that part's material already, as before the fit: it goes, with its
    joints."""
    # the smallest first: of two copies one inside the other, the inner one goes
    trims = [x for x in drafts if x.name == PARSE_TRIM and x.role == PARSE_TRIM]
    for d in sorted(trims, key=lambda x: (float(np.prod(x.size)), x.key)):
        vol = float(np.prod(d.size))
        host = next((e for e in drafts if e is not d and vol > 0
                     and _box_overlap(d, e) >= 0.5 * vol), None)
        if host is None:
            continue
        drafts.remove(d)
        joints[:] = [j for j in joints if d.key not in (j.a, j.b)]
        _note_inside(diags, d, host)


# parts that may be made in pieces anywhere (at a carrier where one is near): the back
# and the plinth's boards are hidden, their joints carried by the carcass over them
SPLITTABLE = ("back", "hutch-back", "drawer-bottom", "modesty", "plinth")
# carcass panels that may be made in pieces only where a divider (or a shelf, for a cut
# across z) meets them: the joint then lies under the part that carries both pieces
ON_CARRIER = ("bottom", "top", "fixed-shelf", "shelf", "hutch-top", "hutch-shelf")


def split_oversize(drafts: list[Draft], joints: list[Joint], config: Config, tol: float,
                   diags: list) -> None:
    """A back larger than a sheet is made of pieces that meet on a divider or a shelf
    (IKEA's tall backs come in two); a bottom, top or shelf running on over dividers
    (a wide grid bookcase) is made of pieces meeting on dividers.  Other parts too
    large stay an error (verify)."""
    g = max([int(d.key[1:]) for d in drafts if d.key.startswith("g")] + [0]) + 1
    for d in list(drafts):
        if d.name not in SPLITTABLE + ON_CARRIER or d.supply != "sheet":
            continue
        mat = config.materials[d.material]
        sL, sW = mat.sheet_mm
        plane = [k for k in range(3) if k != d.thin_axis]
        dims = {k: float(d.size[k]) for k in plane}

        def fits(a, b, sL=sL, sW=sW):
            return (max(a, b) <= sL + SHEET_EPS) and (min(a, b) <= sW + SHEET_EPS)
        if fits(*dims.values()):
            continue
        if d.name in ON_CARRIER:
            cut = _carrier_cuts(d, drafts, plane, dims, fits, tol)
            if cut is None:
                continue
            k, cuts = cut
            n = len(cuts) + 1
            edges = [float(d.lo[k])] + cuts + [float(d.hi[k])]
            pieces, g = _split_draft(d, k, edges, drafts, joints, g, tol,
                                     f"{sL:.0f} x {sW:.0f} mm", on_faces=True)
            _diag(diags, "I130", f"the {d.name} is made of {n} pieces meeting on the parts "
                                 f"that carry it, to fit the {mat.name} sheets",
                  [e.key for e in pieces])
            continue
        # the fewest pieces, then the most cuts meeting on a carcass part behind the back
        # (a divider for a cut across x, a shelf for a cut across z) near the equal cuts,
        # every piece fitting a sheet
        best = None
        for k in plane:
            other = [j for j in plane if j != k][0]
            for n in range(2, 9):
                if fits(dims[k] / n, dims[other]):
                    got = _back_cuts(d, k, n, drafts, tol,
                                     lambda a, span=dims[other]: fits(a, span))
                    if best is None or (n, -got[1]) < (best[1], -best[3]):
                        best = (k, n, got[0], got[1])
                    break
        if best is None:
            continue
        k, n, cuts, _ = best
        edges = [float(d.lo[k])] + cuts + [float(d.hi[k])]
        pieces, g = _split_draft(d, k, edges, drafts, joints, g, tol, f"{sL:.0f} x {sW:.0f} mm")
        _diag(diags, "I130", f"the {d.name} is made of {n} pieces to fit the "
                             f"{mat.name} sheets", [e.key for e in pieces])


def _back_cuts(d: Draft, k: int, n: int, drafts: list[Draft], tol: float, fits) -> tuple[list, int]:
    """Cuts across axis k making d in n pieces that each fit (``fits(length along k)``):
    (sorted cuts, how many of them lie on a carrier).  Each cut moves onto the carcass
    part behind d nearest to its equal position, when that part is near and every piece
    still fits; else the cuts are equal."""
    carriers = [e for e in drafts if e is not d and e.supply == "sheet" and e.thin_axis == k
                and d.lo[k] < e.centre[k] < d.hi[k] and _touch(e, d, tol)]
    size = float(d.hi[k] - d.lo[k])
    cuts, carried = [], 0
    for i in range(1, n):
        want = float(d.lo[k]) + size * i / n
        near = min(carriers, key=lambda e: abs(e.centre[k] - want), default=None)
        if near is not None and abs(near.centre[k] - want) < size / (2 * n):
            cuts.append(float(near.centre[k]))
            carried += 1
        else:
            cuts.append(want)
    cuts.sort()
    edges = [float(d.lo[k])] + cuts + [float(d.hi[k])]
    if carried and not all(fits(b - a) for a, b in zip(edges, edges[1:])):
        return [float(d.lo[k]) + size * i / n for i in range(1, n)], 0
    return cuts, carried


def _carrier_cuts(d: Draft, drafts: list[Draft], plane: list, dims: dict, fits, tol: float):
    """Where a carcass panel too large for a sheet can be made in pieces: (axis, cuts),
    or None.  A carrier is a sheet part standing across the panel along the cut,
    touching it, well inside its ends (a divider on a bottom, under a top); each cut runs
    along a carrier's far face, so that the carrier stands wholly on the piece before
    it and its joint and holes stay whole.  The fewest carriers that leave every piece
    within a sheet are taken, each as far on as the sheet allows."""
    for k in sorted(plane, key=lambda j: -dims[j]):
        other = [j for j in plane if j != k][0]
        faces = sorted(float(e.hi[k]) for e in drafts
                       if e is not d and e.supply == "sheet" and e.thin_axis == k
                       and d.lo[k] + tol < e.centre[k] < d.hi[k] - tol and _touch(e, d, tol))
        cuts: list[float] = []
        start = float(d.lo[k])
        while not fits(float(d.hi[k]) - start, dims[other]):
            reach = [c for c in faces if c > start + tol and fits(c - start, dims[other])]
            if not reach:
                break
            cuts.append(reach[-1])
            start = reach[-1]
        else:
            if cuts:
                return k, cuts
    return None


EDGE_MM = 1.0  # two parts overlapping less than this across their joint meet only along an edge


def _split_draft(d: Draft, k: int, edges: list, drafts: list[Draft], joints: list[Joint],
                 g: int, tol: float, sheet: str, on_faces: bool = False) -> tuple[list[Draft], int]:
    """Replace ``d`` by its pieces between ``edges`` along ``k`` (the first keeps its key,
    the others are g<g>, g<g+1>...), each joined to what it touches of d's partners.
    Returns the pieces and the next free g number."""
    n = len(edges) - 1
    pieces = []
    for i, (a, b) in enumerate(zip(edges, edges[1:])):
        e = replace(d, key=d.key if i == 0 else f"g{g}", lo=d.lo.copy(), hi=d.hi.copy(),
                    evidence=list(d.evidence), qualifier=f"{i + 1}of{n}")
        if i:
            g += 1
        e.lo[k], e.hi[k] = a, b
        e.evidence.append(f"piece {i + 1} of {n}: the {d.name} is larger than a {sheet} sheet")
        pieces.append(e)
    drafts.remove(d)
    drafts.extend(pieces)
    old = [j for j in joints if d.key in (j.a, j.b)]
    for j in old:
        joints.remove(j)
        for e in pieces:
            other = j.b if j.a == d.key else j.a
            o = by_key(drafts, other)
            # where the cuts run along carriers' faces, a piece meeting a carrier only
            # along its edge is not joined to it: a face to face contact overlaps across
            # the joint's axis
            over = np.minimum(e.hi, o.hi) - np.maximum(e.lo, o.lo)
            least = EDGE_MM if on_faces else -tol
            if _touch(e, o, tol) and all(over[a] > least for a in range(3) if a != j.axis):
                joints.append(Joint(e.key if j.a == d.key else j.a,
                                    e.key if j.b == d.key else j.b, j.axis, j.side, j.source))
    return pieces, g


# ---------------------------------------------------------------- verification

def _free_span(shelf: Draft, walls: list[Draft], tol: float = 2.0) -> float:
    """The longest run of a shelf between the walls that carry it: its ends, and the
    dividers standing under it or hanging it from above (a divider set on it and fixed
    to the top over it holds its middle up too)."""
    stops = [float(shelf.lo[0]), float(shelf.hi[0])]
    for w in walls:
        c = float(w.centre[0])
        if not shelf.lo[0] < c < shelf.hi[0]:
            continue
        meets = (abs(float(w.hi[2]) - float(shelf.lo[2])) <= tol
                 or abs(float(w.lo[2]) - float(shelf.hi[2])) <= tol)
        deep = min(w.hi[1], shelf.hi[1]) - max(w.lo[1], shelf.lo[1]) >= 0.5 * shelf.size[1]
        if meets and deep:
            stops.append(c)
    stops.sort()
    return max(b - a for a, b in zip(stops, stops[1:]))


SAG_SPAN_MM = {"particleboard": 610.0, "mdf": 610.0, "plywood": 762.0, "solid": 914.0}  # rules.md


def verify(drafts: list[Draft], config: Config, object_type: str, diags: list) -> None:
    sides = [d for d in drafts if d.name == "side" and object_type == "cabinet"]
    if len(sides) >= 2:
        hs = [float(d.size[2]) for d in sides]
        if max(hs) - min(hs) > 0.5:
            _diag(diags, "W201", f"the sides differ in height ({min(hs):.0f} to {max(hs):.0f} mm)",
                  [d.key for d in sides])
    shelves = sorted([d for d in drafts if d.name in ("shelf", "fixed-shelf", "hutch-shelf")],
                     key=lambda d: d.lo[2])
    walls = [w for w in drafts if w.name in WALLS]
    widest = max(max(m.sheet_mm) for m in config.materials.values())  # any stock at all
    for d in shelves:
        span = _free_span(d, walls)
        mat = config.materials.get(d.material)
        limit = SAG_SPAN_MM.get(mat.kind if mat else "", 610.0)
        if span > limit:
            _diag(diags, "W202", f"shelf {d.key} spans {span:.0f} mm, more than the {limit:.0f} mm "
                                 f"a {mat.kind if mat else ''} shelf carries without visible sag "
                                 "(rules.md); consider a divider or thicker stock", [d.key])
    gaps = [b.lo[2] - a.hi[2] for a, b in zip(shelves, shelves[1:])
            if abs(a.centre[0] - b.centre[0]) < 0.25 * a.size[0]]
    tight = [g for g in gaps if 0 < g < 150]
    if tight:
        _diag(diags, "W203", f"{len(tight)} shelf gap(s) under 150 mm: hard to use for books",
              [])
    for d in drafts:
        if d.supply == "solid":
            # solid stock comes in blanks of a length: a longer part needs longer stock or
            # a joint along it (psb m849's 2.8 m plinth); one wider than every sheet and
            # blank of the config, glued up or not, is no part to cut (a model a million
            # times too large, every panel of it thicker than any sheet)
            mat = config.materials[d.material]
            length, width = sorted((float(v) for v in d.size), reverse=True)[:2]
            if width > widest + SHEET_EPS:
                raise FabricationError(
                    f"part {d.name} ({d.key}) is {length:.0f} x {width:.0f} mm, larger than "
                    f"every sheet and blank of the config ({widest:.0f} mm at most)",
                    stage="infer", details="a model of a smaller piece, or other units")
            if length > mat.sheet_mm[0] + SHEET_EPS:
                _diag(diags, "W205", f"{d.key} ({d.name}) is {length:.0f} mm long, longer than "
                                     f"the {mat.sheet_mm[0]:.0f} mm {mat.name} blanks: use "
                                     "longer stock or join it along its length", [d.key])
            continue
        if d.supply != "sheet":
            continue
        mat = config.materials[d.material]
        L, W = sorted((float(v) for k, v in enumerate(d.size) if k != d.thin_axis), reverse=True)
        sL, sW = mat.sheet_mm
        if L > sL + SHEET_EPS or W > sW + SHEET_EPS:
            raise FabricationError(
                f"part {d.name} ({d.key}) is {L:.0f} x {W:.0f} mm, larger than every "
                f"{mat.name} sheet ({sL:.0f} x {sW:.0f} mm)", stage="infer",
                details="use a larger sheet in the config, or a model of a smaller piece")


# ---------------------------------------------------------------- the stage

def infer(analysis, config: Config, material: str | None = None) -> SizedKit:
    parse = analysis.parse
    if parse is None or not parse.ok:
        raise ParseError(f"no derivation: {parse.reason if parse else 'not parsed'}")
    diags: list = []
    pitch = analysis.grid.pitch_mm
    object_type = parse.furniture_type or "cabinet"
    if material is not None and material not in config.materials:
        from .errors import UsageError
        raise UsageError(f"--material {material!r}: not a material of the config "
                         f"({', '.join(sorted(config.materials))})")
    tol = 1.5 * pitch
    drafts = shape_curved_trims(make_drafts(analysis), analysis, tol, diags)
    seat_handles(drafts, analysis)
    close_open_doors(drafts, diags)
    classify_fronts(drafts, diags, tol)
    assign_materials(drafts, config, object_type, diags, material)
    joints = joints_from_parse(drafts, analysis, tol)
    split_at_middle_legs(drafts, joints, tol)
    fix_carrying_shelves(drafts, joints, diags)
    fix_frame_shelves(drafts, joints, tol, diags)
    stack_surface_panels(drafts, joints, tol, diags)
    overlay_inset_backs(drafts, joints, tol, diags)
    close_support_gaps(drafts, joints, pitch, diags)
    raise_onto_bought_supports(drafts, tol, diags)
    fit_without_collapse(drafts, joints, pitch, tol, diags, exact=_exactness(analysis))
    remove_overlaps(drafts, joints, diags)
    add_drawer_boxes(drafts, config, joints, diags)
    _drop_buried_trims(drafts, joints, diags)  # fronts too low to hang are trims by now
    split_oversize(drafts, joints, config, tol, diags)
    drop_open_joints(drafts, joints, diags)
    join_islands(drafts, joints, tol, diags)
    _qualify(drafts)
    verify(drafts, config, object_type, diags)
    steps = _steps(parse, drafts)
    return SizedKit(object_type=object_type, drafts=drafts, joints=joints, steps=steps,
                    diagnostics=diags, pitch_mm=pitch,
                    grammar={"name": parse.grammar, "sha256": parse.grammar_sha256,
                             "derivation": list(parse.derivation)})


def _qualify(drafts: list[Draft]) -> None:
    """left/right/upper... so that labels say which one."""
    by_name: dict = {}
    for d in drafts:
        by_name.setdefault(d.name, []).append(d)
    for ds in by_name.values():
        if len(ds) == 2 and not any(d.qualifier for d in ds):
            a, b = sorted(ds, key=lambda d: d.centre[0])
            # two of one name turned differently (a plinth's front board and its side
            # strip): each is named by the side of the piece it faces, not left and right
            turned = {int(np.argmin(d.size)) for d in ds} == {0, 1}
            if turned:
                for d in ds:
                    if int(np.argmin(d.size)) == 1:
                        d.qualifier = "front" if d.centre[1] < 0 else "back"
                    else:
                        d.qualifier = "left" if d.centre[0] < 0 else "right"
            elif abs(a.centre[0] - b.centre[0]) > 1:
                a.qualifier, b.qualifier = "left", "right"
            elif abs(a.centre[2] - b.centre[2]) <= 1 and abs(a.centre[1] - b.centre[1]) > 1:
                # side by side in depth (a double-faced unit's kickboards)
                a, b = sorted(ds, key=lambda d: d.centre[1])
                a.qualifier, b.qualifier = "front", "back"
            else:
                a, b = sorted(ds, key=lambda d: d.centre[2])
                a.qualifier, b.qualifier = "lower", "upper"


def _steps(parse, drafts: list[Draft]) -> list[list[str]]:
    """The derivation's steps in part keys; generated parts join their parent's step."""
    key_of = {d.primitives[0]: d.key for d in drafts if d.primitives}
    mirrored = [d for d in drafts if d.completed and not d.parent]
    gen_map = {c["key"]: d.key for c, d in zip(parse.completed, mirrored)}
    steps = []
    for s in parse.steps:
        keys = [key_of.get(k) if isinstance(k, int) else gen_map.get(k) for k in s]
        keys = [k for k in keys if k]
        if keys:
            steps.append(keys)
    for d in drafts:
        if d.parent:
            for s in steps:
                if d.parent in s:
                    s.append(d.key)
                    break
    placed = {k for s in steps for k in s}
    extra = [d.key for d in drafts if d.key not in placed]
    if extra:
        steps.append(extra)
    by = {d.key: d for d in drafts}
    split = [sub for s in steps for sub in _split_fronts(s, by)]
    # the fronts go on last, as a workshop fits them: the derivation may reach the doors
    # before a shelf, a rail or the back inside the carcass, which the back squares and
    # which open doors would be in the way of
    fronts = [s for s in split if all(_fitted_from_front(by[k], by) for k in s)]
    return [s for s in split if s not in fronts] + fronts


FROM_FRONT = ("door", "drawer", "handle", "slide")  # fitted from the front of the piece


def _fitted_from_front(d: Draft, by: dict) -> bool:
    """A front, its handle, a slide, or a part of a drawer's box."""
    parent = by.get(d.parent) if d.parent else None
    return d.name in FROM_FRONT or (parent is not None and parent.name == "drawer")


def _split_fronts(step: list[str], by: dict) -> list[list[str]]:
    """A step that fits slides, drawers and doors at once is three kinds of work: the
    slides go into the carcass first, each drawer is built (box and front) and slid in
    on its own, the doors are hung next, and the handles go on the fronts last.  Other
    parts of the step stay in front."""
    rest, slides, doors, drawers, handles = [], [], [], {}, []
    for k in step:
        d = by[k]
        if d.name in ("slide-spacer", "runner"):
            slides.insert(0, k)
        elif d.name == "slide":
            slides.append(k)
        elif d.name == "handle":
            handles.append(k)
        elif d.name == "drawer":
            drawers.setdefault(k, []).insert(0, k)
        elif d.parent and by.get(d.parent) is not None and by[d.parent].name == "drawer":
            drawers.setdefault(d.parent, []).append(k)
        elif d.name == "door":
            doors.append(k)
        else:
            rest.append(k)
    groups = [g for g in [rest, slides, *drawers.values(), doors, handles] if g]
    return groups if len(groups) > 1 else [step]
