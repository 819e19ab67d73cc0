"""Nesting: lay the sheet parts of a kit out on stock sheets, one material at a time.

Each material (``supply == "sheet"`` parts only; solid and purchased parts are
skipped) nests on its own sheets, of the size the config gives it.  A part is
the rectangle ``cut_size_mm`` L x W.  Two modes:

- ``guillotine`` (panel saw, the default): packingsolver ``rectangleguillotine``,
  3-staged non-exact guillotine patterns, first cut in either direction, the
  kerf plus the spacing as the cut thickness;
- ``free`` (CNC router): packingsolver ``rectangle``; every part and the sheet
  are grown by kerf + spacing, so neighbouring parts keep that gap.

The trim is cut off every sheet edge: parts are placed inside
[trim, L - trim] x [trim, W - trim].  Grain: when the material has grain (it
runs along the sheet length) a part may not rotate -- its length stays along
the sheet length, or, for a part whose ``grain`` is ``"width"``, its width
does (it is always rotated).  Without grain a part may turn 90 degrees.

Frames.  A sheet's x runs along its length, y along its width, the origin at a
corner of the untrimmed sheet.  A placement (x, y) is the corner of the part's
cut rectangle nearest that origin.  With (u, v) a point of the cut rectangle
relative to its own corner (the part frame less the banding on the left and
front edges, see ``export_dxf.band_offsets``): unrotated, (u, v) lies at
(x + u, y + v); rotated (the part's length runs along the sheet's width), the
part turned a quarter turn counter-clockwise, at (x + W - v, y + u), W the cut
width.  The part is cut top face up.  ``utilization`` is the parts' cut area
over the whole sheet's area.

Determinism (kit-format.md).  packingsolver runs its tree search alone, with a
fixed beam width and no time limit, in ``OptimizationMode.NotAnytimeSequential``
(one thread, documented by packingsolver as deterministic): the layout depends
only on the input, never on the machine's load (the anytime mode under a time
limit returns fewer or even no bins on a busy machine).  With these settings
``NotAnytimeDeterministic`` gives the very same layouts (checked on 30- and
60-part kits), on several threads and somewhat slower; left to choose its own
algorithms it runs every one of them to its end: 3.4 s instead of 0.2 s for a
30-part kit, for the same sheets.  The beam width is chosen from the number of
parts (``QUEUE_SIZES``), so large kits stay fast; the config's ``time_limit_s``
is not used.  Sheet ids follow the material names, then the sheets' contents
(fullest first); placements are sorted by y, then x.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from functools import lru_cache

from .errors import FabricationError, UsageError
from .kitmodel import Kit, Part, Placement, Sheet

log = logging.getLogger(__name__)

MODES = ("guillotine", "free")
# packingsolver works in integers: lengths are tenths of a millimetre
UNITS_PER_MM = 10
# guillotine patterns: 3 stages (rip, cross-cut, trim strip), the usual panel-saw plan
NUMBER_OF_STAGES = 3
# tree-search beam width by number of parts: (up to n parts, queue size); the
# free-placement search costs about four times as much per node
QUEUE_SIZES = {
    "guillotine": ((30, 1024), (60, 256), (120, 64), (10**9, 16)),
    "free": ((20, 1024), (40, 256), (80, 64), (10**9, 16)),
}


@dataclass(frozen=True)
class NestSettings:
    kerf_mm: float
    trim_mm: float
    spacing_mm: float
    mode: str


@dataclass(frozen=True)
class _Stock:
    material: str
    thickness_mm: float
    size_mm: tuple[float, float]  # sheet length (x) >= width (y)
    grain: bool


@dataclass(frozen=True)
class _Item:
    part: str  # part id
    label: str
    w: int  # along the sheet's x, as it is placed (units)
    h: int
    oriented: bool  # may not rotate
    fixed_rotated: bool  # oriented and turned: the part's width runs along x
    area_mm2: float


def settings(config, *, kerf_mm=None, trim_mm=None, spacing_mm=None, mode=None) -> NestSettings:
    """The nesting settings: the arguments where given, else the config's ``[nesting]``."""
    n = getattr(config, "nesting", {}) or {}
    s = NestSettings(
        kerf_mm=float(n.get("kerf_mm", 0.0) if kerf_mm is None else kerf_mm),
        trim_mm=float(n.get("trim_mm", 0.0) if trim_mm is None else trim_mm),
        spacing_mm=float(n.get("spacing_mm", 0.0) if spacing_mm is None else spacing_mm),
        mode=str(n.get("mode", "guillotine") if mode is None else mode))
    if s.mode not in MODES:
        raise UsageError(f"nesting mode {s.mode!r}: use 'guillotine' or 'free'")
    for name in ("kerf_mm", "trim_mm", "spacing_mm"):
        v = getattr(s, name)
        if not (math.isfinite(v) and v >= 0):
            raise UsageError(f"nesting {name} {v}: must be a length of 0 mm or more")
    return s


def nest(kit: Kit, config, *, kerf_mm: float | None = None, trim_mm: float | None = None,
         spacing_mm: float | None = None, mode: str | None = None) -> tuple[Sheet, ...]:
    """Nest the kit's sheet parts; None takes the config's value.

    Raises FabricationError when a part does not fit its material's sheet.
    """
    s = settings(config, kerf_mm=kerf_mm, trim_mm=trim_mm, spacing_mm=spacing_mm, mode=mode)
    sheets: list[Sheet] = []
    for stock, items in _groups(kit, config, s):
        t0 = time.perf_counter()
        bins, _bound = _solve_group(stock, items, s)
        layouts = []
        for content in bins:  # content: ((item index, x, y, rotated), ...)
            placements = []
            area = 0.0
            for idx, x, y, rot in content:
                it = items[idx]
                placements.append(Placement(part=it.part, x_mm=round(_mm(x) + s.trim_mm, 4),
                                            y_mm=round(_mm(y) + s.trim_mm, 4), rotated=rot))
                area += it.area_mm2
            placements.sort(key=lambda p: (p.y_mm, p.x_mm, p.part))
            layouts.append((area, placements))
        sheet_area = stock.size_mm[0] * stock.size_mm[1]
        for area, placements in layouts:
            sheets.append(Sheet(
                id=f"S{len(sheets) + 1}", material=stock.material,
                thickness_mm=stock.thickness_mm, size_mm=stock.size_mm, kerf_mm=s.kerf_mm,
                trim_mm=s.trim_mm, spacing_mm=s.spacing_mm,
                utilization=round(area / sheet_area, 4), placements=tuple(placements),
                mode=s.mode))
        log.debug("nested %d %s parts on %d sheets in %.2f s", len(items), stock.material,
                  len(layouts), time.perf_counter() - t0)
    return tuple(sheets)


def sheet_bound(kit: Kit, config, *, kerf_mm: float | None = None, trim_mm: float | None = None,
                spacing_mm: float | None = None, mode: str | None = None) -> dict[str, int]:
    """A lower bound on the number of sheets of each material.

    The larger of packingsolver's bin-packing bound (dual feasible functions)
    and the area bound ceil(total part area / usable sheet area).  The solve is
    shared with ``nest`` (cached), so calling both costs one solve.
    """
    s = settings(config, kerf_mm=kerf_mm, trim_mm=trim_mm, spacing_mm=spacing_mm, mode=mode)
    out = {}
    for stock, items in _groups(kit, config, s):
        _bins, bound = _solve_group(stock, items, s)
        out[stock.material] = bound
    return out


# --- grouping and checks


def _units(mm: float) -> int:
    """mm -> integer units, rounded up: a part is never made smaller than it is."""
    return int(math.ceil(round(mm * UNITS_PER_MM, 6)))


def _units_floor(mm: float) -> int:
    return int(math.floor(round(mm * UNITS_PER_MM, 6)))


def _mm(units: int) -> float:
    return round(units / UNITS_PER_MM, 4)


def _stock(name: str, kit: Kit, config) -> _Stock:
    m = (getattr(config, "materials", {}) or {}).get(name)
    if m is not None:
        return _Stock(name, float(m.thickness_mm), (float(m.sheet_mm[0]), float(m.sheet_mm[1])),
                      bool(m.grain))
    rec = (kit.materials or {}).get(name)
    if rec and "sheet_mm" in rec:
        a, b = (float(v) for v in rec["sheet_mm"])
        return _Stock(name, float(rec.get("thickness_mm", 0.0)), (max(a, b), min(a, b)),
                      bool(rec.get("grain", False)))
    raise FabricationError(f"material {name!r} has no sheet size: define it under [materials] "
                           "in the config file", stage="nest")


def _fmt(v: float) -> str:
    return f"{v:g}"


def _item(part: Part, stock: _Stock, s: NestSettings) -> _Item:
    L, W = float(part.cut_size_mm[0]), float(part.cut_size_mm[1])
    if not (L > 0 and W > 0 and math.isfinite(L) and math.isfinite(W)):
        raise FabricationError(f"part {part.label}: cut size {_fmt(L)} x {_fmt(W)} mm is not a "
                               "rectangle", stage="nest")
    sl, sw = stock.size_mm
    ul, uw = sl - 2 * s.trim_mm, sw - 2 * s.trim_mm
    turned = stock.grain and part.grain == "width"
    if stock.grain:
        fits = (W <= ul and L <= uw) if turned else (L <= ul and W <= uw)
    else:
        fits = (L <= ul and W <= uw) or (W <= ul and L <= uw)
    if not fits:
        how = " with the grain" if stock.grain else ""
        raise FabricationError(
            f"part {part.label} ({_fmt(L)} x {_fmt(W)} mm) does not fit{how} on a sheet of "
            f"{stock.material} ({_fmt(sl)} x {_fmt(sw)} mm, {_fmt(ul)} x {_fmt(uw)} mm after "
            f"{_fmt(s.trim_mm)} mm trim)", stage="nest")
    w, h = (_units(W), _units(L)) if turned else (_units(L), _units(W))
    return _Item(part=part.id, label=part.label, w=w, h=h, oriented=stock.grain,
                 fixed_rotated=turned, area_mm2=L * W)


def _groups(kit: Kit, config, s: NestSettings) -> list[tuple[_Stock, tuple[_Item, ...]]]:
    by_material: dict[str, list[Part]] = {}
    for p in kit.parts:
        if p.supply == "sheet":
            by_material.setdefault(p.material, []).append(p)
    groups = []
    for name in sorted(by_material):
        stock = _stock(name, kit, config)
        parts = sorted(by_material[name], key=lambda p: (p.id, p.label))
        groups.append((stock, tuple(_item(p, stock, s) for p in parts)))
    return groups


# --- solving


def _solve_group(stock: _Stock, items: tuple[_Item, ...], s: NestSettings):
    """(bins, bound): bins sorted, each ((item index, x units, y units, rotated), ...)."""
    gap = _units(s.kerf_mm + s.spacing_mm)
    bin_w = _units_floor(stock.size_mm[0] - 2 * s.trim_mm)
    bin_h = _units_floor(stock.size_mm[1] - 2 * s.trim_mm)
    # identical rectangles share an item type, so packingsolver sees copies
    types: dict[tuple[int, int, bool], list[int]] = {}
    for i, it in enumerate(items):
        types.setdefault((it.w, it.h, it.oriented), []).append(i)
    keys = tuple(sorted(types))
    type_items = tuple((k, len(types[k])) for k in keys)
    raw, ps_bound = _run(s.mode, bin_w, bin_h, gap, type_items)
    # give the part ids of each type to its copies in a fixed order: bins are
    # sorted by their pattern first, so equal inputs give equal sheets
    patterns = sorted(raw, key=lambda b: (-sum(keys[t][0] * keys[t][1] for t, *_ in b), b))
    queues = {k: list(types[k]) for k in keys}
    bins = []
    for pattern in patterns:
        content = []
        for t, x, y, rot in sorted(pattern, key=lambda e: (e[2], e[1], e[0])):
            idx = queues[keys[t]].pop(0)
            content.append((idx, x, y, rot or items[idx].fixed_rotated))
        bins.append(tuple(content))
    if any(queues.values()):
        left = sorted(items[i].label for q in queues.values() for i in q)
        raise FabricationError(f"nesting {stock.material}: packingsolver left {len(left)} "
                               f"part(s) unplaced: {', '.join(left)}", stage="nest")
    total_area = sum(it.area_mm2 for it in items)
    usable = (stock.size_mm[0] - 2 * s.trim_mm) * (stock.size_mm[1] - 2 * s.trim_mm)
    area_bound = math.ceil(round(total_area / usable, 9)) if items else 0
    return tuple(bins), max(int(ps_bound), area_bound)


def _queue_size(mode: str, n_items: int) -> int:
    """The beam width of packingsolver's tree search, from the number of parts.

    A function of the input only (never of the clock), so the result stays
    deterministic while large kits stay fast: measured on 2 loaded cores, a
    30-part kit takes under 2 s, a 100-part kit about 10 s (most of it
    packingsolver's lower bound, which it computes for up to 100 parts).
    """
    limits = QUEUE_SIZES[mode]
    for n_max, q in limits:
        if n_items <= n_max:
            return q
    return limits[-1][1]


@lru_cache(maxsize=32)
def _run(mode: str, bin_w: int, bin_h: int, gap: int,
         type_items: tuple[tuple[tuple[int, int, bool], int], ...]):
    """Run packingsolver; ([[(type, x, y, rotated), ...] per bin], bin-packing bound)."""
    import packingsolver as ps

    n_items = sum(c for _, c in type_items)
    if n_items == 0:
        return (), 0
    if mode == "guillotine":
        import packingsolver.rectangleguillotine as m
    else:
        import packingsolver.rectangle as m
    b = m.InstanceBuilder()
    b.set_objective(ps.Objective.BinPacking)
    if mode == "guillotine":
        b.add_bin_type(bin_w, bin_h, copies=n_items)
        for (w, h, oriented), copies in type_items:
            b.add_item_type(w, h, oriented=oriented, copies=copies)
        b.set_cut_thickness(gap)
        b.set_number_of_stages(NUMBER_OF_STAGES)
        b.set_cut_type(m.CutType.NonExact)
        b.set_first_stage_orientation(m.CutOrientation.Any)
    else:
        # grow the sheet and every part by the gap: parts then keep the gap
        # between them and still end inside the trimmed sheet
        b.add_bin_type(bin_w + gap, bin_h + gap, copies=n_items)
        for (w, h, oriented), copies in type_items:
            b.add_item_type(w + gap, h + gap, oriented=oriented, copies=copies)
    instance = b.build()
    par = m.OptimizeParameters()
    par.optimization_mode = ps.OptimizationMode.NotAnytimeSequential
    par.verbosity_level = 0
    par.messages_to_stdout = False
    # the tree search alone, with a fixed beam: the other algorithms (sequential
    # value correction, column generation) cost ten times more for the same
    # sheet counts on furniture kits; the instance reductions cost seconds in
    # the rectangle solver and change nothing here
    par.use_tree_search = True
    par.not_anytime_tree_search_queue_size = _queue_size(mode, n_items)
    par.reduction_parameters.reduce = False
    out = m.optimize(instance, par)
    sol = out.solution
    if not sol.feasible() or sol.number_of_items() != n_items:
        raise FabricationError(f"nesting found no layout for {n_items} parts "
                               f"({sol.number_of_items()} placed)", stage="nest")
    dims = [k for k, _ in type_items]
    bins = []
    for i in range(sol.number_of_bins()):
        sb = sol.bin(i)
        if mode == "guillotine":
            content = []
            for node in sb.nodes:
                t = node.item_type_id
                if node.d <= 0 or t < 0 or node.children:
                    continue
                w, h = dims[t][0], dims[t][1]
                dw, dh = node.r - node.l, node.t - node.b
                if (dw, dh) == (w, h):
                    rot = False
                elif (dw, dh) == (h, w):
                    rot = True
                else:
                    raise FabricationError(f"nesting: packingsolver returned an item of "
                                           f"{dw} x {dh} for {w} x {h}", stage="nest")
                content.append((t, node.l, node.b, rot))
        else:
            content = [(it.item_type_id, it.x, it.y, bool(it.rotate)) for it in sb.items]
        content.sort(key=lambda e: (e[2], e[1], e[0]))
        for _ in range(sb.copies):
            bins.append(tuple(content))
    return tuple(bins), int(out.bin_packing_bound)
