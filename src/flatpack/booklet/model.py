"""The booklet as a page model: pages of vector elements, built from a kit and a template.

This is the front end of the booklet (the renderer is the back end, as in
ezdxf's drawing add-on): it decides everything that is drawn -- which parts, in
which style, where every word goes -- and produces plain frozen records that a
test can inspect without rendering a PDF.  Page coordinates are millimetres
from the bottom-left corner of the page, y up; line widths and font sizes are
points.  Every word comes from the template's ``[words]``, every size and
colour from its other tables.

The pages, in order (``page_plan`` counts them):

- cover: the assembled piece in isometric view, its name, overall size, counts;
- parts: one row per group of identical parts (``layout.parts_per_page`` rows a page);
- hardware: every bought item drawn, at actual size where it fits, with its count
  (``hardware_columns`` x ``hardware_rows`` a page);
- cutting diagrams: ``layout.sheets_per_page`` of ``kit.sheets`` a page (none without sheets);
- drilling: one page per part with holes whose supply is in ``layout.drilling_supplies``;
- steps: ``layout.steps_per_page`` steps a page; the parts already placed in grey,
  the new parts in colour moved back along the step's direction with arrows,
  the step's hardware at its positions, labels and counts ("8x dowel-8x30");
- an exploded view of the whole kit; the finished piece.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kitmodel import Kit, Part, Sheet, Step
from . import hardware as hw
from .draw import Camera, Drawing, Look, Shading, Solid, box_half_extent, draw_solids, hidden
from .fonts import PT_MM, Fonts
from .template import Style, Template, Words

NICE_SCALES = (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 60, 80, 100,
               150, 200)
DEFAULT_PART_FILL = "#dcc7a1"


# ---------------------------------------------------------------- the elements

@dataclass(frozen=True)
class Poly:
    """A polyline, or a polygon when ``closed``; filled only when closed."""

    points: tuple[tuple[float, float], ...]
    style: Style
    closed: bool = True


@dataclass(frozen=True)
class Circle:
    centre: tuple[float, float]
    radius_mm: float
    style: Style


@dataclass(frozen=True)
class Text:
    pos: tuple[float, float]  # the baseline point the anchor refers to
    text: str
    font: str  # "regular" | "bold" | "italic"
    size_pt: float
    colour: str
    anchor: str = "start"  # "start" | "middle" | "end"
    angle_deg: float = 0.0  # counter-clockwise about pos


@dataclass(frozen=True)
class Group:
    """Elements that show one thing: a part, a connector, an arrow, a dimension..."""

    kind: str  # "part" | "connector" | "arrow" | "label" | "dimension" | "glyph" | ...
    ref: str  # what: a part id, a connector type, a dimension's value
    elements: tuple


Element = Poly | Circle | Text | Group


@dataclass(frozen=True)
class Page:
    kind: str  # "cover" | "parts" | "hardware" | "sheets" | "drilling" | "step" | "exploded" | "finished"
    size_mm: tuple[float, float]
    title: str
    elements: tuple
    parts: tuple[str, ...] = ()  # part ids featured (a step page: the parts it adds)
    hardware: tuple[tuple, ...] = ()  # hardware pages: (type, count); steps: (type, cut, count)
    steps: tuple[int, ...] = ()  # step numbers on this page
    sheets: tuple[str, ...] = ()  # sheet ids on this page
    number: int = 0  # 1-based, set once all pages exist

    def walk(self):
        """Every element, groups opened."""
        stack = list(reversed(self.elements))
        while stack:
            e = stack.pop()
            yield e
            if isinstance(e, Group):
                stack.extend(reversed(e.elements))

    def texts(self) -> list[str]:
        return [e.text for e in self.walk() if isinstance(e, Text)]

    def groups(self, kind: str) -> list[Group]:
        return [e for e in self.walk() if isinstance(e, Group) and e.kind == kind]


@dataclass(frozen=True)
class Rect:
    x: float
    y: float
    w: float
    h: float

    @property
    def top(self) -> float:
        return self.y + self.h

    @property
    def right(self) -> float:
        return self.x + self.w

    def inset(self, dx: float, dy: float | None = None) -> Rect:
        dy = dx if dy is None else dy
        return Rect(self.x + dx, self.y + dy, max(self.w - 2 * dx, 1e-3), max(self.h - 2 * dy, 1e-3))


@dataclass(frozen=True)
class Fit:
    """View mm -> page mm."""

    scale: float
    ox: float
    oy: float

    def __call__(self, pts) -> np.ndarray:
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        return p * self.scale + (self.ox, self.oy)


def fit_box(bbox, rect: Rect, max_scale: float | None = None) -> Fit:
    x0, y0, x1, y1 = bbox
    bw, bh = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
    s = min(rect.w / bw, rect.h / bh)
    if max_scale is not None:
        s = min(s, max_scale)
    return Fit(s, rect.x + (rect.w - bw * s) / 2 - x0 * s, rect.y + (rect.h - bh * s) / 2 - y0 * s)


def _pts(arr) -> tuple[tuple[float, float], ...]:
    a = np.round(np.asarray(arr, dtype=float).reshape(-1, 2), 3) + 0.0  # + 0.0: no -0.0
    return tuple(map(tuple, a.tolist()))


def _rect_pts(r: Rect):
    return _pts([(r.x, r.y), (r.right, r.y), (r.right, r.top), (r.x, r.top)])


def num(v: float) -> str:
    """A length for print: at most one decimal, no trailing zero."""
    r = round(float(v), 1)
    if r == 0:
        r = 0.0
    return f"{r:.1f}".rstrip("0").rstrip(".")


# ---------------------------------------------------------------- the context

class _Ctx:
    def __init__(self, kit: Kit, t: Template, paper: str):
        self.kit, self.t, self.w = kit, t, t.words
        self.paper = paper
        self.size = t.paper_mm(paper)
        self.fonts = Fonts(t)
        self.cam = Camera.from_angles(t.view.azimuth_deg, t.view.elevation_deg)
        self.shading = Shading(t.view.light, t.view.ambient, t.view.hole_segments,
                               t.view.cylinder_segments)
        self.ids = {p.id for p in kit.parts}
        self.kit_size = np.maximum(kit.size_mm() if kit.parts else (1.0, 1.0, 1.0), 1.0)
        self.extent = float(self.kit_size.max())

    # text
    def text(self, pos, s: str, role: str, anchor: str = "start", angle: float = 0.0,
             size: float | None = None) -> Text:
        ts = getattr(self.t.text, role)
        return Text((round(pos[0], 3), round(pos[1], 3)), s, ts.font,
                    size if size is not None else ts.size_pt, ts.colour, anchor, angle)

    def width(self, s: str, role: str, size: float | None = None) -> float:
        ts = getattr(self.t.text, role)
        return self.fonts.width_mm(s, ts.font, size if size is not None else ts.size_pt)

    def height(self, role: str, size: float | None = None) -> float:
        """Cap height of a text role, mm (about 0.72 em)."""
        return 0.72 * (size if size is not None else getattr(self.t.text, role).size_pt) * PT_MM

    def fit_size(self, s: str, role: str, max_w: float, min_pt: float = 3.5) -> float:
        size = getattr(self.t.text, role).size_pt
        w = self.width(s, role)
        if w <= max_w or w <= 0:
            return size
        return max(min_pt, size * max_w / w)

    def wrap(self, s: str, role: str, max_w: float, sep: str = " ") -> list[str]:
        words, lines, cur = s.split(sep), [], ""
        for word in words:
            cand = word if not cur else cur + sep + word
            if cur and self.width(cand, role) > max_w:
                lines.append(cur + (sep.rstrip() if sep.strip() else ""))
                cur = word
            else:
                cur = cand
        if cur:
            lines.append(cur)
        return lines

    def style(self, name: str) -> Style:
        return getattr(self.t.style, name)

    # page furniture
    def content(self) -> Rect:
        p, (W, H) = self.t.page, self.size
        top = H - p.margin_mm - p.header_mm - p.gap_mm
        bottom = p.margin_mm + p.footer_mm + p.gap_mm
        return Rect(p.margin_mm, bottom, W - 2 * p.margin_mm, top - bottom)

    def full(self) -> Rect:
        """The page inside its margins, above the footer."""
        p, (W, H) = self.t.page, self.size
        bottom = p.margin_mm + p.footer_mm + p.gap_mm
        return Rect(p.margin_mm, bottom, W - 2 * p.margin_mm, H - p.margin_mm - bottom)

    def header(self, title: str) -> list:
        p, (W, H) = self.t.page, self.size
        y_rule = H - p.margin_mm - p.header_mm
        size = self.fit_size(title, "title", W - 2 * p.margin_mm)
        return [self.text((p.margin_mm, y_rule + 4.0), title, "title", size=size),
                Poly(_pts([(p.margin_mm, y_rule), (W - p.margin_mm, y_rule)]), self.style("rule"),
                     closed=False)]

    def footer(self, page: int, pages: int) -> list:
        p, (W, _) = self.t.page, self.size
        y = p.margin_mm + p.footer_mm
        base = p.margin_mm + 1.5
        return [Poly(_pts([(p.margin_mm, y), (W - p.margin_mm, y)]), self.style("rule"),
                     closed=False),
                self.text((p.margin_mm, base), self.w.footer.format(name=self.kit.name), "footer"),
                self.text((W - p.margin_mm, base),
                          self.w.page_number.format(page=page, pages=pages), "footer",
                          anchor="end")]

    def continued(self, title: str, n: int, total: int) -> str:
        return title if total <= 1 else self.w.continued.format(title=title, n=n, total=total)

    # parts and looks
    def material_colour(self, part: Part) -> str:
        m = self.kit.materials.get(part.material) or {}
        c = m.get("colour") if isinstance(m, dict) else None
        return c or part.colour or DEFAULT_PART_FILL

    def look(self, style: str, part: Part, hole_style: str = "hole") -> Look:
        st, hs = self.style(style), self.style(hole_style)
        fill = self.material_colour(part) if st.fill == "material" else st.fill
        return Look(fill, st.stroke, st.width_pt, hs.fill, hs.stroke, hs.width_pt)

    def draw(self, solids: list[Solid], cam: Camera | None = None) -> Drawing:
        return draw_solids(solids, cam or self.cam, self.shading)


def _drawing_elements(d: Drawing, fit: Fit) -> list[Group]:
    """The drawing's shapes on the page, grouped by solid.  Holes that come out small on
    the page keep fewer of their polygon's points (a 1 mm hole needs no 24-gon)."""
    out, cur, key = [], [], None
    for s in d.shapes:
        if s.key != key and cur:
            out.append(Group("part", key, tuple(cur)))
            cur = []
        key = s.key
        pts = fit(s.points)
        if s.kind == "hole" and len(pts) >= 16:
            size = float(np.ptp(pts, axis=0).max())
            step = 4 if size < 1.5 else 2 if size < 5.0 else 1
            pts = pts[::step]
        cur.append(Poly(_pts(pts), Style(s.stroke, s.fill, s.width_pt), s.closed))
    if cur:
        out.append(Group("part", key, tuple(cur)))
    return out


def _bbox_union(*boxes):
    boxes = [b for b in boxes if b is not None]
    return (min(b[0] for b in boxes), min(b[1] for b in boxes),
            max(b[2] for b in boxes), max(b[3] for b in boxes))


def _pts_bbox(pts):
    p = np.asarray(pts, dtype=float).reshape(-1, 2)
    if not len(p):
        return None
    return (float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()), float(p[:, 1].max()))


def _glyph_elements(ctx: _Ctx, g: hw.Glyph, rect: Rect, scale: float | None = None,
                    ref: str = "") -> Group:
    """A hardware glyph in ``rect``: at ``scale`` (page mm per mm), or fitted."""
    roles = {"metal": "hardware_metal", "wood": "hardware_wood", "detail": "hardware_detail",
             "box": "hardware_box"}
    fit = fit_box(g.bbox(), rect) if scale is None else None
    if fit is None:
        x0, y0, x1, y1 = g.bbox()
        fit = Fit(scale, rect.x + (rect.w - (x1 - x0) * scale) / 2 - x0 * scale,
                  rect.y + (rect.h - (y1 - y0) * scale) / 2 - y0 * scale)
    els = tuple(Poly(_pts(fit(s.points)), ctx.style(roles[s.role]), s.closed) for s in g.shapes)
    return Group("glyph", ref or g.family, els)


def _arrow(ctx: _Ctx, a, b, style: Style, head_mm: float, ref: str = "") -> Group:
    """A page arrow from a to b (page mm), the head at b."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    v = b - a
    n = float(np.linalg.norm(v))
    if n < 1e-6:
        return Group("arrow", ref, ())
    u = v / n
    head = min(head_mm, 0.6 * n)
    base = b - u * head
    perp = np.array([-u[1], u[0]])
    tri = [b, base + perp * head * 0.42, base - perp * head * 0.42]
    return Group("arrow", ref, (
        Poly(_pts([a, base + u * 0.2]), Style(style.stroke, "", style.width_pt, style.dash,
                                              style.cap), closed=False),
        Poly(_pts(tri), Style(style.stroke, style.fill or style.stroke, 0.3))))


def _place_labels(ctx: _Ctx, items, draw_rect: Rect, frame: Rect, role: str = "label") -> list:
    """Boundary labels: text boxes in columns left and right of the drawing, leaders to anchors.

    items: (key, text, anchor page point, visible).  Each side is spaced top-down so boxes
    never overlap; the leader to a part hidden behind others is dashed.
    """
    out = []
    if not items:
        return out
    mid = draw_rect.x + draw_rect.w / 2
    ts = getattr(ctx.t.text, role)
    hbox = ts.size_pt * PT_MM + 2.2
    gap = 1.4
    leader, box = ctx.style("leader"), ctx.style("label_box")
    hidden_leader = ctx.style("hidden_leader")
    for side in ("left", "right"):
        group = [it for it in items if (it[2][0] < mid) == (side == "left")]
        group.sort(key=lambda it: -it[2][1])
        ys, prev = [], frame.top - hbox / 2
        for _, _, a, _ in group:
            y = min(a[1], prev)
            ys.append(y)
            prev = y - hbox - gap
        lowest = frame.y + hbox / 2
        for k in range(len(ys) - 1, -1, -1):  # push up what fell off the bottom
            floor = lowest if k == len(ys) - 1 else ys[k + 1] + hbox + gap
            ys[k] = max(ys[k], floor)
        for (key, text, a, seen), y in zip(group, ys, strict=True):
            size = ctx.fit_size(text, role, max(draw_rect.x - frame.x, frame.right - draw_rect.right)
                                - 4.0)
            tw = ctx.width(text, role, size)
            if side == "left":
                bx1 = draw_rect.x - 1.5
                bx0 = bx1 - tw - 2.4
                edge = bx1
            else:
                bx0 = draw_rect.right + 1.5
                bx1 = bx0 + tw + 2.4
                edge = bx0
            r = Rect(bx0, y - hbox / 2, bx1 - bx0, hbox)
            out.append(Group("label", key, (
                Poly(_pts([(edge, y), a]), leader if seen else hidden_leader, closed=False),
                Circle((round(a[0], 3), round(a[1], 3)), 0.55,
                       Style(leader.stroke, leader.stroke or "#000000", 0.1)),
                Poly(_rect_pts(r), box),
                ctx.text((bx0 + 1.2, y - 0.36 * size * PT_MM), text, role, size=size))))
    return out


# ---------------------------------------------------------------- grouping and counts

def _hole_key(h):
    return (h.face, tuple(round(v, 2) for v in h.position_mm), round(h.diameter_mm, 2),
            round(h.depth_mm, 2), h.through, h.kind)


def _banding_words(w, p) -> str:
    """Banded edges by length, as a maker reads them: the front and back faces of the part
    frame are its long edges (along L), left and right its short ones (along W)."""
    faces = set(p.edge_banding)
    if {"front", "back", "left", "right"} <= faces:
        return w.band_all
    out = []
    n_long = len(faces & {"front", "back"})
    n_short = len(faces & {"left", "right"})
    if n_long:
        out.append(w.band_long.format(count=n_long, length=num(p.size_mm[0])))
    if n_short:
        out.append(w.band_short.format(count=n_short, length=num(p.size_mm[1])))
    return w.band_join.join(out)


def part_groups(kit: Kit) -> list[list[Part]]:
    """Identical parts (shape, supply, sizes, material, banding, holes, outline) together."""
    groups: dict = {}
    for p in kit.parts:
        key = (p.shape, p.supply, tuple(round(v, 2) for v in p.size_mm),
               tuple(round(v, 2) for v in p.cut_size_mm), p.material,
               tuple(sorted(p.edge_banding)), tuple(sorted(_hole_key(h) for h in p.holes)),
               tuple(p.outline))
        groups.setdefault(key, []).append(p)
    return list(groups.values())


def drilling_parts(kit: Kit, template: Template) -> list[Part]:
    return [p for p in kit.parts if p.holes and p.supply in template.layout.drilling_supplies]


def step_hardware(kit: Kit, step: Step) -> list[tuple[str, float | None, int]]:
    """(type, cut length or None, count) of the step's connectors: by type, and apart
    those cut shorter to fit their holes (I303)."""
    counts: dict[tuple[str, float | None], int] = {}
    for cid in step.connectors:
        try:
            c = kit.connector(cid)
        except KeyError:
            continue
        counts[(c.type, c.cut_mm)] = counts.get((c.type, c.cut_mm), 0) + c.count
    order = sorted(counts, key=lambda k: (k[0], k[1] is not None, k[1] or 0.0))
    return [(typ, cut, counts[(typ, cut)]) for typ, cut in order]


def step_count_text(w: Words, typ: str, cut: float | None, count: int) -> str:
    """A step box's hardware line: "8x dowel-8x30", or with its cut length."""
    if cut is None:
        return w.step_count.format(count=count, type=typ)
    return w.step_count_cut.format(count=count, type=typ, length=num(cut))


def page_plan(kit: Kit, template: Template) -> dict[str, int]:
    """How many pages of each kind the booklet of ``kit`` has."""
    lay = template.layout
    n_hw = len(kit.hardware())
    per_hw = lay.hardware_columns * lay.hardware_rows
    return {"cover": 1,
            "parts": math.ceil(len(part_groups(kit)) / lay.parts_per_page),
            "hardware": math.ceil(n_hw / per_hw),
            "sheets": math.ceil(len(kit.sheets) / lay.sheets_per_page),
            "drilling": len(drilling_parts(kit, template)),
            "step": math.ceil(len(kit.steps) / lay.steps_per_page),
            "exploded": 1, "finished": 1}


# ---------------------------------------------------------------- cover and finished

def _cover(ctx: _Ctx) -> Page:
    kit, w = ctx.kit, ctx.w
    W, H = ctx.size
    full = ctx.full()
    els: list = []
    title = w.cover_title.format(name=kit.name)
    size = ctx.fit_size(title, "title", full.w)
    els.append(ctx.text((W / 2, full.top - 10), title, "title", anchor="middle",
                        size=size * 1.4 if ctx.width(title, "title", size * 1.4) <= full.w else size))
    els.append(ctx.text((W / 2, full.top - 19), w.cover_subtitle.format(name=kit.name),
                        "subtitle", anchor="middle"))
    els.append(Poly(_pts([(full.x, full.top - 24), (full.right, full.top - 24)]),
                    ctx.style("rule"), closed=False))
    sx, sy, sz = kit.size_mm() if kit.parts else (0.0, 0.0, 0.0)
    n_conn = sum(c.count for c in kit.connectors)
    lines = [w.cover_size.format(width=num(sx), depth=num(sy), height=num(sz)),
             w.cover_counts.format(parts=len(kit.parts), connectors=n_conn,
                                   types=len({c.type for c in kit.connectors}),
                                   steps=len(kit.steps), sheets=len(kit.sheets))]
    for i, line in enumerate(lines):
        els.append(ctx.text((W / 2, full.y + 14 - 7 * i), line, "body", anchor="middle",
                            size=ctx.fit_size(line, "body", full.w)))
    area = Rect(full.x + 6, full.y + 24, full.w - 12, full.h - 24 - 30)
    solids = [Solid(p, p.matrix, ctx.look("part", p)) for p in kit.parts]
    d = ctx.draw(solids)
    els.extend(_drawing_elements(d, fit_box(d.bbox(), area)))
    return Page("cover", ctx.size, title, tuple(els), parts=tuple(p.id for p in kit.parts))


def _finished(ctx: _Ctx) -> Page:
    kit, w = ctx.kit, ctx.w
    title = w.finished_title
    els = ctx.header(title)
    c = ctx.content()
    sx, sy, sz = kit.size_mm() if kit.parts else (0.0, 0.0, 0.0)
    line = w.finished_size.format(width=num(sx), depth=num(sy), height=num(sz))
    els.append(ctx.text((c.x + c.w / 2, c.y + 2), line, "subtitle", anchor="middle"))
    solids = [Solid(p, p.matrix, ctx.look("part", p)) for p in kit.parts]
    d = ctx.draw(solids)
    area = Rect(c.x + 8, c.y + 12, c.w - 16, c.h - 16)
    els.extend(_drawing_elements(d, fit_box(d.bbox(), area)))
    return Page("finished", ctx.size, title, tuple(els), parts=tuple(p.id for p in kit.parts))


def _exploded(ctx: _Ctx) -> Page:
    kit = ctx.kit
    title = ctx.w.exploded_title
    els = ctx.header(title)
    c = ctx.content()
    if kit.parts:
        lo = np.min([p.box_kit()[0] for p in kit.parts], axis=0)
        hi = np.max([p.box_kit()[1] for p in kit.parts], axis=0)
        centre = (lo + hi) / 2
    else:
        centre = np.zeros(3)
    solids = []
    f = ctx.t.view.exploded_factor
    half = np.maximum((hi - lo) / 2, 1.0) if kit.parts else np.ones(3)
    for p in kit.parts:
        lo_p, hi_p = p.box_kit()
        # how far out the part sits on each axis (-1 .. 1); it moves out along the axis where
        # it is farthest out, by the square of that: outer parts move most, inner ones stay
        rel = np.clip(((lo_p + hi_p) / 2 - centre) / half, -1.0, 1.0)
        a = int(np.argmax(np.abs(rel)))
        off = np.zeros(3)
        off[a] = f * ctx.extent * np.sign(rel[a]) * rel[a] ** 2
        m = p.matrix.copy()
        m[:3, 3] += off
        solids.append(Solid(p, m, ctx.look("part", p)))
    d = ctx.draw(solids)
    col = _label_column(ctx, [p.label for p in kit.parts], c)
    draw_rect = Rect(c.x + col, c.y, c.w - 2 * col, c.h)
    fit = fit_box(d.bbox(), draw_rect.inset(2))
    els.extend(_drawing_elements(d, fit))
    items = []
    for s in solids:
        v = d.visible_point(s.key)
        if v is not None:
            items.append((s.part.id, s.part.label, tuple(fit(v[0])[0]), v[1]))
    els.extend(_place_labels(ctx, items, draw_rect, c))
    return Page("exploded", ctx.size, title, tuple(els), parts=tuple(p.id for p in kit.parts))


def _label_column(ctx: _Ctx, texts, frame: Rect, role: str = "label") -> float:
    if not texts:
        return 0.0
    widest = max(ctx.width(t, role) for t in texts)
    return min(widest + 6.0, 0.26 * frame.w)


# ---------------------------------------------------------------- inventories

def _part_size_text(ctx: _Ctx, p: Part) -> str:
    L, W, T = p.size_mm
    if p.shape == "cylinder":
        return ctx.w.cylinder_size.format(diameter=num(L), length=num(T))
    return ctx.w.part_size.format(length=num(L), width=num(W), thickness=num(T))


def _parts_pages(ctx: _Ctx) -> list[Page]:
    groups = part_groups(ctx.kit)
    per = ctx.t.layout.parts_per_page
    chunks = [groups[i:i + per] for i in range(0, len(groups), per)]
    pages = []
    for n, chunk in enumerate(chunks, start=1):
        title = ctx.continued(ctx.w.parts_title, n, len(chunks))
        els = ctx.header(title)
        c = ctx.content()
        row_h = c.h / per
        for i, grp in enumerate(chunk):
            p = grp[0]
            r = Rect(c.x, c.top - (i + 1) * row_h, c.w, row_h - 1.5)
            els.append(Poly(_rect_pts(r), ctx.style("cell")))
            box = Rect(r.x + 2, r.y + 2, min(56.0, 0.32 * r.w), r.h - 4)
            s = Solid(p, np.eye(4), ctx.look("part", p))
            d = ctx.draw([s])
            els.extend(_drawing_elements(d, fit_box(d.bbox(), box)))
            tx = box.right + 5
            qty = ctx.w.part_quantity.format(count=len(grp))
            qw = ctx.width(qty, "quantity")
            text_w = r.right - tx - qw - 8
            y = r.top - 6
            labels = ", ".join(q.label for q in grp)
            for line in ctx.wrap(labels, "label", text_w, sep=", ")[:3]:
                els.append(ctx.text((tx, y), line, "label",
                                    size=ctx.fit_size(line, "label", text_w)))
                y -= ctx.t.text.label.size_pt * PT_MM * 1.35
            y -= 1.0
            els.append(ctx.text((tx, y), _part_size_text(ctx, p), "body"))
            y -= ctx.t.text.body.size_pt * PT_MM * 1.45
            els.append(ctx.text((tx, y), ctx.w.part_material.format(material=p.material),
                                "small"))
            y -= ctx.t.text.small.size_pt * PT_MM * 1.45
            if p.edge_banding:
                els.append(ctx.text((tx, y), ctx.w.part_banding.format(
                    edges=_banding_words(ctx.w, p)), "small"))
            els.append(ctx.text((r.right - 4, r.y + r.h / 2 - ctx.height("quantity") / 2), qty,
                                "quantity", anchor="end"))
        pages.append(Page("parts", ctx.size, title, tuple(els),
                          parts=tuple(q.id for g in chunk for q in g)))
    return pages


def _nice_scale(need: float) -> float:
    """The smallest standard reduction k (drawn 1:k) with k >= need."""
    for k in NICE_SCALES:
        if k >= need - 1e-9:
            return float(k)
    return float(math.ceil(need))


def _hardware_pages(ctx: _Ctx) -> list[Page]:
    items = ctx.kit.hardware()
    lay = ctx.t.layout
    per = lay.hardware_columns * lay.hardware_rows
    chunks = [items[i:i + per] for i in range(0, len(items), per)]
    pages = []
    for n, chunk in enumerate(chunks, start=1):
        title = ctx.continued(ctx.w.hardware_title, n, len(chunks))
        els = ctx.header(title)
        c = ctx.content()
        bar_h = 12.0
        grid = Rect(c.x, c.y + bar_h, c.w, c.h - bar_h)
        cw, ch = grid.w / lay.hardware_columns, grid.h / lay.hardware_rows
        shown = []
        for i, item in enumerate(chunk):
            col, row = i % lay.hardware_columns, i // lay.hardware_columns
            r = Rect(grid.x + col * cw, grid.top - (row + 1) * ch, cw - 2, ch - 2)
            els.append(Poly(_rect_pts(r), ctx.style("cell")))
            t, count = item["type"], int(item["count"])
            shown.append((t, count))
            els.append(ctx.text((r.x + 3, r.top - 6), t, "heading",
                                size=ctx.fit_size(t, "heading", r.w - 30)))
            els.append(ctx.text((r.right - 3, r.top - 7.5),
                                ctx.w.hardware_count.format(count=count), "quantity", anchor="end"))
            g = hw.glyph(t)
            area = Rect(r.x + 4, r.y + 8, r.w - 8, r.h - 20)
            gw, gh = g.size_mm()
            k = _nice_scale(max(gw / area.w, gh / area.h, 1.0))
            els.append(_glyph_elements(ctx, g, area, scale=1.0 / k, ref=t))
            note = ctx.w.hardware_actual if k == 1 else ctx.w.hardware_scaled.format(scale=num(k))
            els.append(ctx.text((r.x + 3, r.y + 3), note, "small"))
        els.extend(_scale_bar(ctx, c.x, c.y + 2))
        pages.append(Page("hardware", ctx.size, title, tuple(els), hardware=tuple(shown)))
    return pages


def _scale_bar(ctx: _Ctx, x: float, y: float) -> list:
    L = ctx.t.layout.scale_bar_mm
    st = ctx.style("scale_bar")
    els = []
    n = max(1, int(round(L / 10)))
    step = L / n
    for i in range(n):
        r = Rect(x + i * step, y, step, 2.0)
        els.append(Poly(_rect_pts(r), st if i % 2 == 0 else Style(st.stroke, "", st.width_pt)))
    els.append(ctx.text((x, y + 3.2), "0", "small", anchor="middle"))
    els.append(ctx.text((x + L, y + 3.2), num(L), "small", anchor="middle"))
    els.append(ctx.text((x + L + 6, y + 0.2), ctx.w.scale_bar.format(length=num(L)), "small"))
    return [Group("scale_bar", num(L), tuple(els))]


# ---------------------------------------------------------------- cutting diagrams

def _linear_dim(ctx: _Ctx, p1, p2, normal, off: float, text: str) -> Group:
    """A dimension between page points p1 and p2, its line ``off`` mm along ``normal``."""
    p1, p2, nrm = (np.asarray(v, dtype=float) for v in (p1, p2, normal))
    nrm = nrm / np.linalg.norm(nrm)
    a, b = p1 + nrm * off, p2 + nrm * off
    ext, dim = ctx.style("extension"), ctx.style("dimension")
    u = (b - a) / (np.linalg.norm(b - a) or 1.0)
    perp = np.array([-u[1], u[0]])
    head = 1.8
    els = [Poly(_pts([p1 + nrm * 1.0, a + nrm * 1.2]), ext, closed=False),
           Poly(_pts([p2 + nrm * 1.0, b + nrm * 1.2]), ext, closed=False),
           Poly(_pts([a, b]), Style(dim.stroke, "", dim.width_pt), closed=False),
           Poly(_pts([a, a + u * head + perp * 0.55, a + u * head - perp * 0.55]),
                Style(dim.stroke, dim.fill or dim.stroke, 0.1)),
           Poly(_pts([b, b - u * head + perp * 0.55, b - u * head - perp * 0.55]),
                Style(dim.stroke, dim.fill or dim.stroke, 0.1))]
    angle = math.degrees(math.atan2(u[1], u[0]))
    if angle > 90.5 or angle < -89.5:  # keep text readable from the bottom or the right
        angle -= 180.0 if angle > 0 else -180.0
    rad = math.radians(angle)
    above = np.array([-math.sin(rad), math.cos(rad)])  # the text's "up"
    tp = (a + b) / 2 + above * 0.8
    els.append(ctx.text(tuple(tp), text, "dimension", anchor="middle", angle=round(angle, 3)))
    return Group("dimension", text, tuple(els))


def _sheet_block(ctx: _Ctx, sheet: Sheet, area: Rect) -> list:
    w = ctx.w
    els: list = []
    SL, SW = sheet.size_mm
    head = w.sheet_heading.format(id=sheet.id, material=sheet.material, length=num(SL),
                                  width=num(SW), thickness=num(sheet.thickness_mm))
    els.append(ctx.text((area.x, area.top - 4), head, "heading",
                        size=ctx.fit_size(head, "heading", area.w)))
    notes = w.sheet_notes.format(kerf=num(sheet.kerf_mm), trim=num(sheet.trim_mm),
                                 spacing=num(sheet.spacing_mm), count=len(sheet.placements),
                                 utilization=num(100 * sheet.utilization), mode=sheet.mode)
    els.append(ctx.text((area.x, area.top - 9), notes, "small",
                        size=ctx.fit_size(notes, "small", area.w)))
    draw = Rect(area.x + 9, area.y + 9, area.w - 10, area.h - 9 - 14)
    s = min(draw.w / SL, draw.h / SW)
    ox, oy = draw.x, draw.top - SW * s
    sheet_r = Rect(ox, oy, SL * s, SW * s)
    els.append(Poly(_rect_pts(sheet_r), ctx.style("sheet")))
    if sheet.trim_mm > 0:
        t = sheet.trim_mm * s
        els.append(Poly(_rect_pts(Rect(ox + t, oy + t, SL * s - 2 * t, SW * s - 2 * t)),
                        ctx.style("trim")))
    for pl in sheet.placements:
        if pl.part not in ctx.ids:
            continue
        p = ctx.kit.part(pl.part)
        L, W = p.cut_size_mm[0], p.cut_size_mm[1]
        fw, fh = (W, L) if pl.rotated else (L, W)
        r = Rect(ox + pl.x_mm * s, oy + pl.y_mm * s, fw * s, fh * s)
        sub = [Poly(_rect_pts(r), ctx.style("sheet_part"))]
        label = p.label
        size_txt = w.sheet_part_size.format(length=num(L), width=num(W))
        vertical = r.h > r.w * 1.6 and ctx.width(label, "label") > r.w - 2
        along = (r.h if vertical else r.w) - 2
        ls = ctx.fit_size(label, "label", along, min_pt=3.0)
        ss = ctx.fit_size(size_txt, "small", along, min_pt=3.0)
        cx, cy = r.x + r.w / 2, r.y + r.h / 2
        room = (r.w if vertical else r.h) > (ls + ss) * PT_MM * 1.4
        if vertical:
            sub.append(ctx.text((cx - (0.4 if not room else -0.5) * ls * PT_MM, cy), label,
                                "label", anchor="middle", angle=90.0, size=ls))
            if room:
                sub.append(ctx.text((cx + 1.0 * ss * PT_MM + 0.4, cy), size_txt, "small",
                                    anchor="middle", angle=90.0, size=ss))
        else:
            sub.append(ctx.text((cx, cy + (0.15 if room else -0.35) * ls * PT_MM), label,
                                "label", anchor="middle", size=ls))
            if room:
                sub.append(ctx.text((cx, cy - 1.15 * ss * PT_MM), size_txt, "small",
                                    anchor="middle", size=ss))
        els.append(Group("placement", p.id, tuple(sub)))
    els.append(_linear_dim(ctx, (ox, oy), (ox + SL * s, oy), (0, -1), 4.0, num(SL)))
    els.append(_linear_dim(ctx, (ox, oy), (ox, oy + SW * s), (-1, 0), 4.0, num(SW)))
    return els


def _sheet_pages(ctx: _Ctx) -> list[Page]:
    sheets = list(ctx.kit.sheets)
    per = ctx.t.layout.sheets_per_page
    chunks = [sheets[i:i + per] for i in range(0, len(sheets), per)]
    pages = []
    for n, chunk in enumerate(chunks, start=1):
        title = ctx.continued(ctx.w.sheets_title, n, len(chunks))
        els = ctx.header(title)
        c = ctx.content()
        h = c.h / per
        ids = []
        for i, sheet in enumerate(chunk):
            area = Rect(c.x, c.top - (i + 1) * h, c.w, h - (ctx.t.page.gap_mm if per > 1 else 0))
            els.extend(_sheet_block(ctx, sheet, area))
            ids.append(sheet.id)
        placed = tuple(pl.part for s in chunk for pl in s.placements if pl.part in ctx.ids)
        pages.append(Page("sheets", ctx.size, title, tuple(els), parts=placed,
                          sheets=tuple(ids)))
    return pages


# ---------------------------------------------------------------- drilling drawings

_EDGES = ("front", "back", "left", "right")


def _face_view_holes(part: Part):
    """Holes in the two views: the top face with its edges folded out, and the bottom face.

    Returns ({"top": [(u, v, hole, face)], "bottom": [...]}): view coordinates in part mm.
    Top view: (x, y); the front edge folded down below y = 0, the back up above y = W,
    left and right out beyond x = 0 and x = L (the top face's edge on the fold line).
    Bottom view: the panel turned over about its length, (x, W - y) -- as cut/<label>.bottom.dxf.
    """
    L, W, T = part.size_mm
    top, bottom = [], []
    for h in part.holes:
        x, y, z = h.position_mm
        if h.face == "top":
            top.append((x, y, h, "top"))
            if h.through:
                bottom.append((x, W - y, h, "bottom"))
        elif h.face == "bottom":
            bottom.append((x, W - y, h, "bottom"))
            if h.through:
                top.append((x, y, h, "top"))
        elif h.face == "front":
            top.append((x, -(T - z), h, "front"))
        elif h.face == "back":
            top.append((x, W + (T - z), h, "back"))
        elif h.face == "left":
            top.append((-(T - z), y, h, "left"))
        elif h.face == "right":
            top.append((L + (T - z), y, h, "right"))
    return {"top": top, "bottom": bottom}


def _spread(values: list[float], min_gap: float, lo: float, hi: float) -> list[float]:
    """Positions near ``values`` (sorted ascending), at least ``min_gap`` apart, in [lo, hi]."""
    out = []
    for v in values:
        out.append(max(v, out[-1] + min_gap) if out else max(v, lo))
    over = out[-1] - hi if out else 0
    if over > 0:
        out = [v - over for v in out]
        for k in range(len(out) - 2, -1, -1):
            out[k] = min(out[k], out[k + 1] - min_gap)
    return out


def _ordinate_layout(pos: list[float], gap: float, span: tuple[float, float]):
    """Text positions for ordinate values at page positions ``pos`` (ascending): one tier,
    or two alternating tiers when one tier would push texts far from their lines."""
    spread = _spread(pos, gap, span[0], span[1])
    if len(pos) <= 2 or max(abs(a - b) for a, b in zip(pos, spread, strict=True)) <= 3 * gap:
        return 1, spread
    spread = [0.0] * len(pos)
    for t in (0, 1):
        idx = list(range(t, len(pos), 2))
        for i, q in zip(idx, _spread([pos[i] for i in idx], gap, span[0], span[1]), strict=True):
            spread[i] = q
    return 2, spread


def _ordinate_values(feats) -> dict[float, list[float]]:
    by_value: dict[float, list[float]] = {}
    for val, other in feats:
        by_value.setdefault(round(val, 1), []).append(other)
    return by_value


def _ordinate_depth(ctx: _Ctx, values, tiers: int) -> float:
    """How far (mm) ordinate texts reach out from their baseline."""
    if not values:
        return 0.0
    w = max(ctx.width(num(v), "dimension") for v in values)
    return 3.0 + w + (w + 2.0 if tiers == 2 else 0.0)


def _ordinates(ctx: _Ctx, feats, axis: int, origin_page: float, s: float,
               baseline: float, span: tuple[float, float]) -> list:
    """Ordinate dimensions along ``axis`` (0: x values below the view, 1: y values left of it).

    feats: (value in part mm, the feature's page coordinate across the axis); the
    extension line of a value runs from its feature nearest the baseline to ``baseline``
    (page mm), then jogs to its text; the texts spread so that they never overlap, on two
    tiers when they are dense.
    """
    ext = ctx.style("extension")
    th = ctx.t.text.dimension.size_pt * PT_MM
    by_value = _ordinate_values(feats)
    values = sorted(by_value)
    pos = [origin_page + v * s for v in values]
    tiers, spread = _ordinate_layout(pos, th * 1.3, span)
    w = max((ctx.width(num(v), "dimension") for v in values), default=0.0)
    els = []
    for i, (v, p, q) in enumerate(zip(values, pos, spread, strict=True)):
        start = min(by_value[v])
        text = num(v)
        out = 3.0 + (w + 2.0 if tiers == 2 and i % 2 else 0.0)
        if axis == 0:  # vertical lines down to the baseline, the text rotated below
            line = [(p, start), (p, baseline), (q, baseline - 2.2), (q, baseline - out + 0.8)]
            t = ctx.text((q + th * 0.36, baseline - out), text, "dimension", anchor="end",
                         angle=90.0)
        else:  # horizontal lines out to the left
            line = [(start, p), (baseline, p), (baseline - 2.2, q), (baseline - out + 0.8, q)]
            t = ctx.text((baseline - out, q - th * 0.36), text, "dimension", anchor="end")
        els.append(Group("dimension", text, (Poly(_pts(line), ext, closed=False), t)))
    return els


def _view_block(ctx: _Ctx, part: Part, which: str, holes, strips: set, k: float, ox: float,
                oy: float) -> list:
    """One drilling view drawn at 1:k with its origin (view 0, 0) at page (ox, oy)."""
    L, W, T = part.size_mm
    s = 1.0 / k
    els: list = []

    def P(u, v):
        return (ox + u * s, oy + v * s)

    face_st, edge_st, hole_st = ctx.style("face"), ctx.style("edge_face"), ctx.style("drill_hole")
    if part.shape == "profile" and len(part.outline) >= 3:
        outline = [(x, y if which == "top" else W - y) for x, y in part.outline]
        els.append(Poly(_pts([P(u, v) for u, v in outline]), face_st))
    else:
        els.append(Poly(_pts([P(0, 0), P(L, 0), P(L, W), P(0, W)]), face_st))
    strip_rects = {"front": (0, -T, L, 0), "back": (0, W, L, W + T), "left": (-T, 0, 0, W),
                   "right": (L, 0, L + T, W)}
    if which == "top":
        for e in _EDGES:
            if e in strips:
                u0, v0, u1, v1 = strip_rects[e]
                els.append(Poly(_pts([P(u0, v0), P(u1, v0), P(u1, v1), P(u0, v1)]), edge_st))
    # edge names inside the face along each edge (the bottom view has front and back
    # swapped), slid along the edge to where no hole is in the way
    small = ctx.t.text.small
    th = 0.72 * small.size_pt * PT_MM
    flip = which == "bottom"
    marks = [(P(u, v), max(h.diameter_mm / 2 * s, 0.35) + 1.0) for u, v, h, _ in holes]

    def clear(x0, y0, x1, y1):
        return all(not (x0 - r < cx < x1 + r and y0 - r < cy < y1 + r) for (cx, cy), r in marks)
    for e, (kind, at) in (("front", ("h", W if flip else 0.0)), ("back", ("h", 0.0 if flip else W)),
                          ("left", ("v", 0.0)), ("right", ("v", L))):
        name = ctx.w.face(e)
        tw = ctx.fonts.width_mm(name, "italic", small.size_pt)
        for frac in (0.5, 0.35, 0.65, 0.2, 0.8, 0.5):
            if kind == "h":
                tx = ox + L * frac * s
                ty = oy + at * s + (1.2 if at == 0.0 else -1.2 - th)
                box = (tx - tw / 2, ty, tx + tw / 2, ty + th)
                ang = 0.0
            else:
                ty = oy + W * frac * s
                tx = ox + at * s + (1.2 + th if at == 0.0 else -1.2)
                box = (tx - th, ty - tw / 2, tx, ty + tw / 2)
                ang = 90.0
            if clear(*box):
                break
        els.append(Group("edge", e, (Text((round(tx, 3), round(ty, 3)), name, "italic",
                                          small.size_pt, small.colour, "middle", ang),)))
    for u, v, h, _ in holes:
        cx, cy = P(u, v)
        r = max(h.diameter_mm / 2 * s, 0.35)
        mark = max(r + 0.8, 1.4)
        els.append(Group("hole", h.connector, (
            Circle((round(cx, 3), round(cy, 3)), round(r, 3), hole_st),
            Poly(_pts([(cx - mark, cy), (cx + mark, cy)]), ctx.style("hardware_detail"),
                 closed=False),
            Poly(_pts([(cx, cy - mark), (cx, cy + mark)]), ctx.style("hardware_detail"),
                 closed=False))))
    return els


def _drilling_page(ctx: _Ctx, part: Part) -> Page:
    w = ctx.w
    L, W, T = part.size_mm
    title = w.drilling_title.format(label=part.label)
    els = ctx.header(title)
    c = ctx.content()
    info = w.drilling_info.format(length=num(L), width=num(W), thickness=num(T),
                                  material=part.material, holes=len(part.holes))
    els.append(ctx.text((c.x, c.top - 3), info, "body", size=ctx.fit_size(info, "body", c.w)))
    views = _face_view_holes(part)
    strips = {face for _, _, _, face in views["top"] if face in _EDGES}
    blocks = []
    for which in ("top", "bottom"):
        if views[which]:
            holes = views[which]
            if which == "top":
                box = (-T if "left" in strips else 0.0, L + T if "right" in strips else L,
                       -T if "front" in strips else 0.0, W + T if "back" in strips else W)
            else:
                box = (0.0, L, 0.0, W)
            xf = [(u, v) for u, v, h, f in holes if f in ("top", "bottom", "front", "back")]
            yf = [(v, u) for u, v, h, f in holes if f in ("top", "bottom", "left", "right")]
            blocks.append((which, holes, box, xf + [(0.0, box[2])], yf + [(0.0, box[0])]))
    rows = _hole_rows(ctx, part)
    row_mm = ctx.t.layout.table_row_mm
    table_h = (len(rows) + 1) * row_mm + 3
    avail = Rect(c.x, c.y + table_h + 4, c.w, c.h - 8 - table_h - 4)
    # the scale: the largest standard one at which every view, its ordinate texts (one or
    # two tiers, as their density at that scale needs) and its overall sizes fit
    m_right, m_top, gap = 8.0, 14.0, 1.0
    th = ctx.t.text.dimension.size_pt * PT_MM
    base_need = max(max(b[2][1] - b[2][0] for b in blocks) / avail.w,
                    sum(b[2][3] - b[2][2] for b in blocks) / avail.h, 1.0)
    plan = None
    for k in [float(x) for x in NICE_SCALES if x >= _nice_scale(base_need)] + [None]:
        if k is None:  # nothing fits: the smallest scale, squeezed
            k = float(NICE_SCALES[-1])
        s = 1.0 / k
        layout = []
        for _, _, _, xf, yf in blocks:
            xs = sorted(_ordinate_values(xf))
            ys = sorted(_ordinate_values(yf))
            tx, _ = _ordinate_layout([v * s for v in xs], th * 1.3, (-1e9, 1e9))
            ty, _ = _ordinate_layout([v * s for v in ys], th * 1.3, (-1e9, 1e9))
            m_bottom = 2.0 + _ordinate_depth(ctx, xs, tx) + gap
            m_left = 2.0 + _ordinate_depth(ctx, ys, ty) + gap
            layout.append((m_left, m_bottom))
        width_ok = all((b[2][1] - b[2][0]) * s + ml + m_right <= avail.w
                       for b, (ml, _) in zip(blocks, layout, strict=True))
        height = sum((b[2][3] - b[2][2]) * s + m_top + mb
                     for b, (_, mb) in zip(blocks, layout, strict=True))
        plan = (k, layout)
        if width_ok and height <= avail.h:
            break
    k, layout = plan
    s = 1.0 / k
    y_cursor = avail.top
    for (which, holes, (u0, u1, v0, v1), xf, yf), (m_left, m_bottom) in zip(blocks, layout,
                                                                          strict=True):
        block_h = (v1 - v0) * s + m_top + m_bottom
        ox = avail.x + m_left + ((avail.w - m_left - m_right) - (u1 - u0) * s) / 2 - u0 * s
        oy = y_cursor - m_top - v1 * s
        caption = (w.drilling_top if which == "top" else w.drilling_bottom)
        caption += "  (" + w.drilling_scale.format(scale=num(k)) + ")"
        els.append(ctx.text((avail.x, y_cursor - 4), caption, "heading",
                            size=ctx.fit_size(caption, "heading", avail.w)))
        sub = _view_block(ctx, part, which, holes, strips if which == "top" else set(), k, ox, oy)
        # ordinate dimensions: x values of every hole below the view, y values left of it
        bottom_page, left_page = oy + v0 * s, ox + u0 * s
        sub += _ordinates(ctx, [(u, oy + v * s) for u, v in xf], 0, ox, s, bottom_page - 2.0,
                          (avail.x, avail.right))
        sub += _ordinates(ctx, [(v, ox + u * s) for v, u in yf], 1, oy, s, left_page - 2.0,
                          (y_cursor - block_h + 2, y_cursor - m_top + 2))
        top_page, right_page = oy + v1 * s, ox + u1 * s
        sub.append(_linear_dim(ctx, (ox, top_page), (ox + L * s, top_page), (0, 1), 5.0, num(L)))
        sub.append(_linear_dim(ctx, (right_page, oy), (right_page, oy + W * s), (1, 0), 4.0,
                               num(W)))
        els.append(Group("view", which, tuple(sub)))
        y_cursor -= block_h
    els.extend(_hole_table(ctx, rows, Rect(c.x, max(c.y, y_cursor - 4 - table_h), c.w, table_h)))
    return Page("drilling", ctx.size, title, tuple(els), parts=(part.id,))


def _hole_rows(ctx: _Ctx, part: Part) -> list[tuple[str, ...]]:
    w = ctx.w
    T = part.size_mm[2]
    ctype = {c.id: c.type for c in ctx.kit.connectors}
    counts: dict = {}
    order = {"top": 0, "bottom": 1, "front": 2, "back": 3, "left": 4, "right": 5}
    for h in sorted(part.holes, key=lambda h: (order.get(h.face, 9), -h.diameter_mm)):
        if h.face in _EDGES:
            face = w.hole_edge_face.format(face=w.face(h.face), offset=num(T - h.position_mm[2]))
        else:
            face = w.face(h.face)
        key = (face, num(h.diameter_mm),
               w.hole_through if h.through else w.hole_depth_value.format(depth=num(h.depth_mm)),
               ctype.get(h.connector, h.connector))
        counts[key] = counts.get(key, 0) + 1
    return [(f, str(n), w.hole_diameter_value.format(diameter=d), dep, t)
            for (f, d, dep, t), n in counts.items()]


def _hole_table(ctx: _Ctx, rows, r: Rect) -> list:
    w = ctx.w
    head = (w.hole_face, w.hole_count, w.hole_diameter, w.hole_depth, w.hole_for)
    fracs = (0.0, 0.5, 0.6, 0.72, 0.83)
    row_mm = ctx.t.layout.table_row_mm
    els = []
    y = r.top - row_mm + 1.2
    for i, text in enumerate(head):
        els.append(ctx.text((r.x + fracs[i] * r.w, y), text, "table_header"))
    els.append(Poly(_pts([(r.x, y - 1.3), (r.right, y - 1.3)]), ctx.style("extension"),
                    closed=False))
    for row in rows:
        y -= row_mm
        for i, text in enumerate(row):
            lim = (fracs[i + 1] if i + 1 < len(fracs) else 1.0) * r.w - fracs[i] * r.w - 1.5
            els.append(ctx.text((r.x + fracs[i] * r.w, y), text, "small",
                                size=ctx.fit_size(text, "small", lim)))
    return [Group("hole_table", str(len(rows)), tuple(els))]


# ---------------------------------------------------------------- steps

def explode_offsets(kit_size, step: Step, new: list[Solid], placed: list[Solid],
                    fraction: float) -> dict[str, np.ndarray]:
    """Where each new part of a step is drawn before it goes in: kit mm to add.

    With parts already placed, every new part starts back along the step's direction
    (it moves by +direction into place).  In a first step nothing is placed yet: the
    new parts off centre along the direction start farther out on their own side
    and those in the middle stay.  The distance is ``fraction`` of the piece's size
    plus the parts' own extent, so that every new part is clear of its final place.
    """
    size = np.asarray(kit_size, dtype=float)
    extent = float(size.max())
    d = np.asarray(step.direction, dtype=float)
    out = {s.key: np.zeros(3) for s in new}
    if np.linalg.norm(d) < 1e-9 or not new:
        return out
    d = d / np.linalg.norm(d)
    along = max(float(np.abs(d) @ size), 0.5 * extent)
    k = fraction * along + 2 * max(box_half_extent(s, d) for s in new)
    if placed:
        for s in new:
            out[s.key] = -d * k
        return out
    ref = np.mean([s.centre() for s in new], axis=0)
    for s in new:
        side = float((s.centre() - ref) @ d)
        if side < -0.05 * extent:
            out[s.key] = -d * k
        elif side > 0.05 * extent:
            out[s.key] = d * k
    return out


def _step_block(ctx: _Ctx, index: int, area: Rect) -> tuple[list, Step, list]:
    kit, w, t = ctx.kit, ctx.w, ctx.t
    step = kit.steps[index]
    els: list = []
    num_text = w.step_title.format(n=step.n, total=len(kit.steps))
    ns = t.text.step_number.size_pt
    els.append(ctx.text((area.x, area.top - ns * PT_MM * 0.8), num_text, "step_number"))
    tx = area.x + ctx.width(num_text, "step_number") + 6
    els.append(ctx.text((tx, area.top - ns * PT_MM * 0.8), step.title, "subtitle",
                        size=ctx.fit_size(step.title, "subtitle", area.right - tx)))
    band = ns * PT_MM * 0.8 + 4.5
    # the box: new parts on the left, hardware with counts on the right
    new_ids = [pid for pid in step.parts if pid in ctx.ids]
    counts = step_hardware(kit, step)
    line = t.layout.box_line_mm
    cols_p = 1 if len(new_ids) <= 6 else 2
    rows = max(math.ceil(len(new_ids) / cols_p), len(counts), 1)
    box = Rect(area.x, area.top - band - (7.5 + rows * line + 1.5), area.w, 7.5 + rows * line + 1.5)
    els.append(Poly(_rect_pts(box), ctx.style("panel_box")))
    c1, c2 = box.x + 3, box.x + box.w * 0.42
    els.append(ctx.text((c1, box.top - 5), w.step_new_parts, "heading"))
    els.append(ctx.text((c2, box.top - 5), w.step_hardware, "heading"))
    new_st = ctx.style("new_part")
    col_w = (c2 - c1 - 4) / cols_p
    for i, pid in enumerate(new_ids):
        p = kit.part(pid)
        col, row = i // rows, i % rows
        y = box.top - 7.5 - (row + 0.5) * line
        x = c1 + col * col_w
        label = w.step_part.format(label=p.label, name=p.name)
        els.append(Group("new_part", pid, (
            Poly(_rect_pts(Rect(x, y - 1.7, 3.4, 3.4)), Style(new_st.stroke, new_st.fill, 0.4)),
            ctx.text((x + 5.2, y - 1.15), label, "body",
                     size=ctx.fit_size(label, "body", col_w - 6.5)))))
    for i, (typ, cut, count) in enumerate(counts):
        y = box.top - 7.5 - (i + 0.5) * line
        g = hw.glyph(typ)
        gl = _glyph_elements(ctx, g, Rect(c2, y - line * 0.36, 15.0, line * 0.72), ref=typ)
        txt = step_count_text(w, typ, cut, count)
        els.append(Group("hardware", typ, (gl, ctx.text(
            (c2 + 18.0, y - 1.2), txt, "count",
            size=ctx.fit_size(txt, "count", box.right - c2 - 21.0)))))
    if not counts:
        els.append(ctx.text((c2, box.top - 7.5 - 0.5 * line - 1.2), w.step_no_hardware, "small"))
    # the scene
    frame = Rect(area.x, area.y, area.w, box.y - 3 - area.y)
    placed_ids = []
    for s in kit.steps[:index]:
        placed_ids.extend(pid for pid in s.parts if pid in ctx.ids and pid not in new_ids)
    placed_ids = list(dict.fromkeys(placed_ids))
    placed = [Solid(kit.part(pid), kit.part(pid).matrix, ctx.look("old_part", kit.part(pid),
                                                                  "old_hole"))
              for pid in placed_ids]
    new = [Solid(kit.part(pid), kit.part(pid).matrix, ctx.look("new_part", kit.part(pid)))
           for pid in new_ids]
    offsets = explode_offsets(ctx.kit_size, step, new, placed, t.view.step_explode)
    for s in new:
        s.matrix = s.matrix.copy()
        s.matrix[:3, 3] += offsets[s.key]
    d = ctx.draw(placed + new)
    cam = ctx.cam
    # hardware at its positions, moved with the part it runs through when that part moves
    conn_segments = []
    for cid in step.connectors:
        try:
            con = kit.connector(cid)
        except KeyError:
            continue
        axis = np.asarray(con.axis, dtype=float)
        axis = axis / (np.linalg.norm(axis) or 1.0)
        half = (con.cut_mm if con.cut_mm is not None else hw.length_mm(con.type)) / 2
        off = offsets.get(con.parts[0], np.zeros(3)) if con.parts else np.zeros(3)
        for pos in con.positions_mm:
            p = np.asarray(pos, dtype=float) + off
            conn_segments.append((con.type, p, axis, half))
    arrows3 = []
    for s in new:
        off = offsets[s.key]
        k = float(np.linalg.norm(off))
        if k < 1e-6:
            continue
        e = off / k
        h = box_half_extent(s, e)
        c0 = s.centre() - off  # the final centre
        m = 0.12 * k
        arrows3.append((s.key, cam.project([c0 + e * (k - h - m), c0 + e * (-h + m)])))
    extra = [cam.project([p - a * h, p + a * h]) for _, p, a, h in conn_segments]
    extra += [a for _, a in arrows3]
    col = _label_column(ctx, [kit.part(pid).label for pid in new_ids], frame)
    draw_rect = Rect(frame.x + col, frame.y, frame.w - 2 * col, frame.h)
    bb = _bbox_union(d.bbox(), *[_pts_bbox(e) for e in extra])
    fit = fit_box(bb, draw_rect.inset(3))
    els.extend(_drawing_elements(d, fit))
    els.extend(_connector_elements(ctx, conn_segments, placed + new, fit))
    ast = ctx.style("arrow")
    for key, seg in arrows3:
        a, b = fit(seg)
        els.append(_arrow(ctx, a, b, ast, t.view.arrow_head_mm, ref=key))
    items = []
    for s in new:
        v = d.visible_point(s.key)
        if v is not None:
            items.append((s.key, w.step_part.format(label=s.part.label, name=s.part.name),
                          tuple(fit(v[0])[0]), v[1]))
    els.extend(_place_labels(ctx, items, draw_rect, frame))
    return els, step, counts


def _connector_elements(ctx: _Ctx, segments, solids: list[Solid], fit: Fit) -> list[Group]:
    """Each item of hardware as a line along its axis: solid where it is seen, dashed where a
    part hides it (or it sits inside one); never shorter than ``view.connector_min_mm``."""
    cam = ctx.cam
    vis, hid = ctx.style("connector"), ctx.style("hidden_connector")
    min_mm = ctx.t.view.connector_min_mm
    n = 13
    out = []
    for typ, p, axis, half in segments:
        a2, b2 = fit(cam.project([p - axis * half, p + axis * half]))
        length = float(np.linalg.norm(b2 - a2))
        if length < min_mm:
            half = half * min_mm / max(length, 1e-6) if length > 1e-6 else half
            if length <= 1e-6:  # seen end on: a dot
                out.append(Group("connector", typ, (Circle(tuple(np.round(a2, 3)), min_mm / 3,
                                                           Style("", vis.stroke, 0.0)),)))
                continue
        pts3 = p + np.outer(np.linspace(-half, half, n), axis)
        hide = hidden(pts3, solids, cam)
        pts2 = fit(cam.project(pts3))
        els, start = [], 0
        for i in range(1, n + 1):
            if i == n or hide[i] != hide[start]:
                lo, hi = max(start - 0.5, 0), min(i - 0.5, n - 1)  # split halfway between samples
                seg = [pts2[0] + (pts2[-1] - pts2[0]) * lo / (n - 1),
                       pts2[0] + (pts2[-1] - pts2[0]) * hi / (n - 1)]
                els.append(Poly(_pts(seg), hid if hide[start] else vis, closed=False))
                start = i
        # the seen parts last, over the dashed ones
        els.sort(key=lambda e: e.style is vis)
        out.append(Group("connector", typ, tuple(els)))
    return out


def _step_pages(ctx: _Ctx) -> list[Page]:
    steps = ctx.kit.steps
    per = ctx.t.layout.steps_per_page
    pages = []
    for first in range(0, len(steps), per):
        full = ctx.full()
        idx = list(range(first, min(first + per, len(steps))))
        h = full.h / per
        els: list = []
        parts, hardware, numbers = [], [], []
        for j, i in enumerate(idx):
            area = Rect(full.x, full.top - (j + 1) * h, full.w,
                        h - (ctx.t.page.gap_mm * 1.5 if per > 1 else 0))
            if j > 0:
                y = full.top - j * h
                els.append(Poly(_pts([(full.x, y), (full.right, y)]), ctx.style("rule"),
                                closed=False))
                area = Rect(area.x, area.y, area.w, area.h - ctx.t.page.gap_mm)
            block, step, counts = _step_block(ctx, i, area)
            els.append(Group("step", str(step.n), tuple(block)))
            parts.extend(pid for pid in step.parts if pid in ctx.ids)
            hardware.extend(counts)
            numbers.append(step.n)
        title = " / ".join(ctx.w.step_title.format(n=n, total=len(steps)) for n in numbers)
        pages.append(Page("step", ctx.size, title, tuple(els), parts=tuple(parts),
                          hardware=tuple(hardware), steps=tuple(numbers)))
    return pages


# ---------------------------------------------------------------- the booklet

def build_pages(kit: Kit, template: Template, paper: str = "a4") -> list[Page]:
    """Every page of the booklet of ``kit``, numbered, in order (see the module docstring)."""
    ctx = _Ctx(kit, template, paper)
    pages = [_cover(ctx)]
    pages += _parts_pages(ctx)
    pages += _hardware_pages(ctx)
    pages += _sheet_pages(ctx)
    pages += [_drilling_page(ctx, p) for p in drilling_parts(kit, template)]
    pages += _step_pages(ctx)
    pages.append(_exploded(ctx))
    pages.append(_finished(ctx))
    n = len(pages)
    return [replace(p, number=i + 1, elements=p.elements + tuple(ctx.footer(i + 1, n)))
            for i, p in enumerate(pages)]
