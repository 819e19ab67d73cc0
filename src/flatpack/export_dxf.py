"""DXF files for the CNC and the panel saw: one per sheet part, one per nested sheet.

What each file holds (kit-format.md, "DXF conventions"):

- ``cut/<label>.dxf``: the part's top face seen from above, DXF x, y = part x,
  y (origin at the part's (0, 0)).  The outline is the rectangle actually cut
  (``cut_size_mm``): where an edge is banded it lies inside the finished edge by
  the banding, so every hole keeps its part-frame position.  Holes entering the
  top face and every through hole (from either face) are CIRCLEs; holes entering
  an edge face are drawn beside the part, the edge face folded out flat around
  its edge (front below, back above, left and right to the sides; the face's
  top edge, z = T, against the part), on ``EDGE_<face>_DRILL_D<dia>_Z<depth>``
  layers, each view framed by a closed polyline on ``LABEL``.
- ``cut/<label>.bottom.dxf``, only when blind holes enter the bottom face: the
  panel flipped about its length axis, DXF x, y = part x, W - y, with the
  outline and those holes.
- ``sheets/<material>-<thickness>-<n>.dxf``: the sheet outline (``SHEET``), the
  trim line (``TRIM``), each placed part's cut outline with its top-face and
  through holes, turned as placed (see ``nest``), its label and grain arrow.

Layers: ``CUT_OUTER`` (closed LWPOLYLINE, arcs as bulges), ``CUT_INNER``,
``DRILL_D<dia>_Z<depth>`` (blind, from the face shown), ``DRILL_D<dia>_THRU``,
``POCKET_Z<depth>``, ``LABEL``, ``GRAIN``, ``EDGE_<face>_DRILL_D<dia>_Z<depth>``
(face in lower case as in the part frame: front, back, left, right), ``SHEET``,
``TRIM``; numbers as ``D8_Z12`` or ``D4.5_Z10``.  Every name goes through
``config.layer``.  Flat-bottomed bores -- 35 mm hinge cups, 15 mm cam housings
-- are drilled with a Forstner bit of their own diameter, so they are CIRCLEs on
``DRILL_D35_Z13`` like any other bore; ``POCKET_Z<depth>`` is kept for recesses
cleared with a smaller router bit (none are made today).  A shop that pockets
cups maps ``DRILL_D35_Z13`` to its own pocket layer in ``[dxf.layers]``.

Byte-identical output: ezdxf stamps the creation and save time, the ezdxf
version with a time, and random GUIDs into every file.  Documents are created
and written with ``ezdxf.options.write_fixed_meta_data_for_testing`` set (fixed
dates, constant GUIDs and marker); handles come from ezdxf's counter in
creation order, everything is drawn in a fixed order, and the CLASS entries,
which ezdxf orders by iterating a set (so by the hash seed), are registered
sorted before writing.
"""

from __future__ import annotations

import io
import logging
import math
import threading
from contextlib import contextmanager

from .errors import FabricationError
from .kitmodel import FACES, Hole, Kit, Part, Sheet, band_offsets
from .outdir import part_stems, safe_name

log = logging.getLogger(__name__)

EDGE_FACES = ("front", "back", "left", "right")
EDGE_VIEW_GAP_MM = 20.0  # between the part outline and an edge view beside it
SHEET_LABEL_GAP_MM = 30.0

# AutoCAD colour indices, so a viewer tells the operations apart
_COLOURS = {"CUT_OUTER": 7, "CUT_INNER": 4, "DRILL": 1, "POCKET": 6, "LABEL": 3,
            "GRAIN": 8, "EDGE": 2, "SHEET": 9, "TRIM": 5}

_FIXED_META = threading.Lock()


def num(v: float) -> str:
    """A number for a layer name: ``8``, ``4.5``, ``12.25`` (no trailing ``.0``)."""
    s = f"{round(float(v), 2) + 0.0:.2f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def hole_layer(hole: Hole) -> str:
    """The flatpack layer name of a hole (before the shop's layer map)."""
    d = num(hole.diameter_mm)
    if hole.face in EDGE_FACES:
        return f"EDGE_{hole.face}_DRILL_D{d}_Z{num(hole.depth_mm)}"
    if hole.through:
        return f"DRILL_D{d}_THRU"
    return f"DRILL_D{d}_Z{num(hole.depth_mm)}"


def in_top_view(hole: Hole) -> bool:
    """Drawn in cut/<label>.dxf as a drill hole: top-face holes and every through hole."""
    return hole.face == "top" or (hole.face == "bottom" and hole.through)


def in_bottom_view(hole: Hole) -> bool:
    return hole.face == "bottom" and not hole.through


def part_file(part: Part, stem: str | None = None) -> str:
    return f"cut/{stem or safe_name(part.label)}.dxf"


def sheet_file(sheet: Sheet, n: int) -> str:
    return f"sheets/{safe_name(f'{sheet.material}-{num(sheet.thickness_mm)}-{n}')}.dxf"


def export(kit: Kit, config, od) -> list[str]:
    """Write every part and sheet DXF into the output folder; returns their paths."""
    written = []
    grains = _grain_materials(kit, config)
    stems = part_stems(kit.parts)
    for part in kit.parts:
        if part.supply != "sheet":
            continue
        for h in part.holes:
            if h.face not in FACES:
                raise FabricationError(f"part {part.label}: hole {h.connector} enters an unknown "
                                       f"face {h.face!r} (known: {', '.join(FACES)})",
                                       stage="export")
        rel = part_file(part, stems[part.id])
        od.write_bytes(rel, part_dxf(part, config, grain=part.material in grains))
        written.append(rel)
        if any(in_bottom_view(h) for h in part.holes):
            rel = f"cut/{stems[part.id]}.bottom.dxf"
            od.write_bytes(rel, part_dxf(part, config, bottom=True,
                                         grain=part.material in grains))
            written.append(rel)
    count: dict[tuple[str, float], int] = {}
    for sheet in kit.sheets:
        key = (sheet.material, sheet.thickness_mm)
        count[key] = count.get(key, 0) + 1
        rel = sheet_file(sheet, count[key])
        od.write_bytes(rel, sheet_dxf(sheet, kit, config, grains=grains))
        written.append(rel)
    log.debug("wrote %d DXF files", len(written))
    return written


# --- documents


@contextmanager
def _fixed_metadata():
    """ezdxf's fixed dates, GUIDs and marker while a document is built and written."""
    import ezdxf

    with _FIXED_META:
        old = ezdxf.options.write_fixed_meta_data_for_testing
        ezdxf.options.write_fixed_meta_data_for_testing = True
        try:
            yield
        finally:
            ezdxf.options.write_fixed_meta_data_for_testing = old


class _Drawing:
    """A document with flatpack layers mapped through the config, written to bytes."""

    def __init__(self, config):
        import ezdxf

        self.config = config
        self.doc = ezdxf.new(units=ezdxf.units.MM)
        self.doc.header["$INSUNITS"] = 4
        self.doc.header["$MEASUREMENT"] = 1
        self.msp = self.doc.modelspace()
        self.lo = [math.inf, math.inf]
        self.hi = [-math.inf, -math.inf]

    def layer(self, name: str) -> str:
        shop = self.config.layer(name) if self.config is not None else name
        if shop not in self.doc.layers:
            kind = name.split("_")[0] if name.split("_")[0] in _COLOURS else name
            self.doc.layers.add(shop, color=_COLOURS.get(kind, 7))
        return shop

    def _grow(self, pts):
        for x, y in pts:
            self.lo = [min(self.lo[0], x), min(self.lo[1], y)]
            self.hi = [max(self.hi[0], x), max(self.hi[1], y)]

    def polyline(self, pts, layer: str, closed: bool = True):
        pts = [(_r(x), _r(y)) for x, y in pts]
        self._grow(pts)
        self.msp.add_lwpolyline(pts, format="xy", close=closed,
                                dxfattribs={"layer": self.layer(layer)})

    def circle(self, centre, diameter: float, layer: str):
        c = (_r(centre[0]), _r(centre[1]))
        r = float(diameter) / 2.0
        self._grow([(c[0] - r, c[1] - r), (c[0] + r, c[1] + r)])
        self.msp.add_circle(c, r, dxfattribs={"layer": self.layer(layer)})

    def text(self, s: str, at, height: float, rotation: float = 0.0):
        from ezdxf.enums import TextEntityAlignment

        t = self.msp.add_text(s, height=_r(height), rotation=rotation,
                              dxfattribs={"layer": self.layer("LABEL")})
        t.set_placement((_r(at[0]), _r(at[1])), align=TextEntityAlignment.MIDDLE_CENTER)

    def arrow(self, start, end):
        """A grain arrow from start to end (GRAIN layer, not cut)."""
        (x0, y0), (x1, y1) = start, end
        length = math.hypot(x1 - x0, y1 - y0)
        if length <= 0:
            return
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        head = min(length / 4.0, 30.0)
        wing = head / 2.0
        self.polyline([start, end], "GRAIN", closed=False)
        self.polyline([(x1 - ux * head - uy * wing, y1 - uy * head + ux * wing), (x1, y1),
                       (x1 - ux * head + uy * wing, y1 - uy * head - ux * wing)],
                      "GRAIN", closed=False)

    def to_bytes(self) -> bytes:
        if self.lo[0] <= self.hi[0]:
            self.doc.header["$EXTMIN"] = (self.lo[0], self.lo[1], 0.0)
            self.doc.header["$EXTMAX"] = (self.hi[0], self.hi[1], 0.0)
            w, h = self.hi[0] - self.lo[0], self.hi[1] - self.lo[1]
            self.doc.set_modelspace_vport(
                height=_r(max(h, w / 1.5, 1.0) * 1.1),
                center=(_r((self.lo[0] + self.hi[0]) / 2), _r((self.lo[1] + self.hi[1]) / 2)))
        self._register_classes()
        stream = io.StringIO()
        self.doc.write(stream)
        return stream.getvalue().encode("utf-8")

    def _register_classes(self):
        """CLASS entries in a fixed order.

        ``Drawing.write`` registers a CLASS for each entity type in use by
        iterating a set, so their order follows the hash seed and changes from
        run to run; registering them here first, sorted, fixes it (ezdxf skips
        classes already registered).
        """
        from ezdxf.sections.classes import REQ_R2004, REQUIRED_CLASSES

        self.doc.commit_pending_changes()
        for name in REQUIRED_CLASSES.get(self.doc.dxfversion, REQ_R2004):
            self.doc.classes.add_class(name)
        for name in sorted(self.doc.entitydb.dxf_types_in_use()):
            self.doc.classes.add_class(name)


def _r(v: float) -> float:
    """Round away float noise (1e-12) so that equal inputs give equal bytes."""
    r = round(float(v), 6)
    return 0.0 if r == 0 else r


# --- geometry of a part


def cut_outline(part: Part) -> list[tuple[float, float]]:
    """The outline that is cut, in the part frame (counter-clockwise)."""
    if part.outline:
        return [(float(x), float(y)) for x, y in part.outline]
    dx, dy = band_offsets(part)
    cl, cw = part.cut_size_mm[0], part.cut_size_mm[1]
    return [(dx, dy), (dx + cl, dy), (dx + cl, dy + cw), (dx, dy + cw)]


def _label_text(part: Part) -> str:
    L, W, T = part.cut_size_mm
    return f"{part.label} {num(L)}x{num(W)}x{num(T)}"


def _text_height(w: float, h: float) -> float:
    return max(2.0, min(20.0, 0.12 * min(w, h)))


def part_dxf(part: Part, config, *, bottom: bool = False, grain: bool = False) -> bytes:
    """cut/<label>.dxf (top face) or, with bottom, cut/<label>.bottom.dxf."""
    with _fixed_metadata():
        d = _Drawing(config)
        W = float(part.size_mm[1])
        T = float(part.size_mm[2])
        if bottom:
            def tf(x, y):
                return (x, W - y)
        else:
            def tf(x, y):
                return (x, y)
        outline = [tf(x, y) for x, y in cut_outline(part)]
        d.polyline(outline, "CUT_OUTER")
        for h in sorted(part.holes, key=_hole_key):
            if (in_bottom_view(h) if bottom else in_top_view(h)):
                d.circle(tf(h.position_mm[0], h.position_mm[1]), h.diameter_mm, hole_layer(h))
        xs = [p[0] for p in outline]
        ys = [p[1] for p in outline]
        cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
        th = _text_height(max(xs) - min(xs), max(ys) - min(ys))
        d.text(_label_text(part) + (" bottom" if bottom else " top"), (cx, cy + th), th)
        _grain_arrow(d, part, grain, (min(xs), min(ys), max(xs), max(ys)), th)
        if not bottom:
            _edge_views(d, part, T)
        return d.to_bytes()


def _grain_dir(part: Part, grain: bool) -> str | None:
    if part.grain in ("length", "width"):
        return part.grain
    return "length" if grain else None


def _grain_arrow(d: _Drawing, part: Part, grain: bool, box, th: float, *,
                 rotated: bool = False):
    """The grain arrow inside box (x0, y0, x1, y1), clear of the label.

    The label runs along x, or along y on a rotated placement, through the box's
    centre, offset by th; an arrow parallel to it goes on the other side of the
    centre, a crossing one a fifth of the way in.
    """
    g = _grain_dir(part, grain)
    if g is None:
        return
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    along_x = (g == "length") != rotated
    n = max(10.0, min(200.0, (w if along_x else h) / 3.0))
    text_along_x = not rotated
    if along_x:
        y = cy - th if text_along_x else y0 + 0.2 * h
        d.arrow((cx - n / 2, y), (cx + n / 2, y))
    else:
        x = cx + th if not text_along_x else x0 + 0.2 * w
        d.arrow((x, cy - n / 2), (x, cy + n / 2))


def _edge_views(d: _Drawing, part: Part, T: float):
    """Edge faces folded out beside the part, with their holes (never on cut/drill layers)."""
    L, W = float(part.size_mm[0]), float(part.size_mm[1])
    g = EDGE_VIEW_GAP_MM
    # point (a, z) on a face -> drawing; a runs along the face (x for front/back, y for
    # left/right), z is the height in the panel; the face's top edge lies against the part
    fold = {
        "front": (lambda a, z: (a, -g - (T - z)), (0.0, -g - T, L, -g)),
        "back": (lambda a, z: (a, W + g + (T - z)), (0.0, W + g, L, W + g + T)),
        "left": (lambda a, z: (-g - (T - z), a), (-g - T, 0.0, -g, W)),
        "right": (lambda a, z: (L + g + (T - z), a), (L + g, 0.0, L + g + T, W)),
    }
    for face in EDGE_FACES:
        holes = sorted((h for h in part.holes if h.face == face), key=_hole_key)
        if not holes:
            continue
        f, (x0, y0, x1, y1) = fold[face]
        d.polyline([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], "LABEL")
        for h in holes:
            x, y, z = h.position_mm
            a = x if face in ("front", "back") else y
            d.circle(f(a, z), h.diameter_mm, hole_layer(h))
        th = max(2.0, min(8.0, T * 0.4))
        if face in ("front", "back"):
            ty = y0 - th * 1.5 if face == "front" else y1 + th * 1.5
            d.text(f"{face} edge", ((x0 + x1) / 2, ty), th)
        else:
            tx = x0 - th * 1.5 if face == "left" else x1 + th * 1.5
            d.text(f"{face} edge", (tx, (y0 + y1) / 2), th, rotation=90.0)


def _hole_key(h: Hole):
    return (h.face, round(h.position_mm[0], 4), round(h.position_mm[1], 4),
            round(h.position_mm[2], 4), h.diameter_mm, h.depth_mm, h.connector)


# --- sheets


def place(part: Part, placement, x: float, y: float) -> tuple[float, float]:
    """A part-frame point (x, y) on the sheet, as ``nest`` placed the part."""
    dx, dy = band_offsets(part)
    u, v = x - dx, y - dy  # relative to the cut rectangle's corner
    if placement.rotated:
        return (placement.x_mm + part.cut_size_mm[1] - v, placement.y_mm + u)
    return (placement.x_mm + u, placement.y_mm + v)


def sheet_dxf(sheet: Sheet, kit: Kit, config, *, grains=frozenset()) -> bytes:
    with _fixed_metadata():
        d = _Drawing(config)
        sl, sw = float(sheet.size_mm[0]), float(sheet.size_mm[1])
        t = float(sheet.trim_mm)
        d.polyline([(0, 0), (sl, 0), (sl, sw), (0, sw)], "SHEET")
        if t > 0:
            d.polyline([(t, t), (sl - t, t), (sl - t, sw - t), (t, sw - t)], "TRIM")
        d.text(f"{sheet.id} {sheet.material} {num(sheet.thickness_mm)} mm "
               f"{num(sl)}x{num(sw)} used {sheet.utilization * 100:.1f}%",
               (sl / 2, sw + SHEET_LABEL_GAP_MM), 20.0)
        parts = {p.id: p for p in kit.parts}
        for pl in sheet.placements:
            part = parts[pl.part]
            outline = [place(part, pl, x, y) for x, y in cut_outline(part)]
            d.polyline(outline, "CUT_OUTER")
            for h in sorted(part.holes, key=_hole_key):
                if in_top_view(h):
                    d.circle(place(part, pl, h.position_mm[0], h.position_mm[1]),
                             h.diameter_mm, hole_layer(h))
            xs = [p[0] for p in outline]
            ys = [p[1] for p in outline]
            cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
            w, h = max(xs) - min(xs), max(ys) - min(ys)
            th = _text_height(w, h)
            if pl.rotated:
                d.text(part.label, (cx - th, cy), th, rotation=90.0)
                _grain_arrow(d, part, part.material in grains,
                             (min(xs), min(ys), max(xs), max(ys)), th, rotated=True)
            else:
                d.text(part.label, (cx, cy + th), th)
                _grain_arrow(d, part, part.material in grains,
                             (min(xs), min(ys), max(xs), max(ys)), th)
        return d.to_bytes()


def _grain_materials(kit: Kit, config) -> frozenset:
    out = set()
    for p in kit.parts:
        m = (getattr(config, "materials", {}) or {}).get(p.material)
        if m is not None:
            if m.grain:
                out.add(p.material)
        elif (kit.materials or {}).get(p.material, {}).get("grain"):
            out.add(p.material)
    return frozenset(out)
