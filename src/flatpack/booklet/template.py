"""The booklet's template: page layout, styles and wording as data.

``templates/booklet.toml`` holds every size, colour, line width, font and word
the booklet prints; these frozen dataclasses are its schema.  A shop's own
template is merged over the default one, then the whole is validated at once:
unknown keys, missing keys, wrong types, bad colours, out-of-range layout
numbers and unknown ``{placeholders}`` in the wording are collected and raised
as one ``TemplateError`` (a usage error, exit 2) naming each key.
"""

from __future__ import annotations

import string
import typing
from dataclasses import MISSING, dataclass, field, fields, is_dataclass
from pathlib import Path

from ..errors import UsageError
from ..tomlfiles import merge, read_toml

_HERE = Path(__file__).resolve()
TEMPLATE_DIR = _HERE.parents[1] / "templates_data"
if not TEMPLATE_DIR.exists():  # editable install: the repository's templates/
    TEMPLATE_DIR = _HERE.parents[3] / "templates"
DEFAULT_TEMPLATE = TEMPLATE_DIR / "booklet.toml"

FONT_KEYS = ("regular", "bold", "italic")
SUPPLIES = ("sheet", "solid", "purchased")


class TemplateError(UsageError):
    """A booklet template that cannot be used; ``details`` lists every problem."""


@dataclass(frozen=True)
class TextStyle:
    font: str  # "regular" | "bold" | "italic"
    size_pt: float
    colour: str  # "#rrggbb"


@dataclass(frozen=True)
class Style:
    stroke: str  # "#rrggbb" or "" (no outline)
    fill: str  # "#rrggbb", "" (no fill) or "material"
    width_pt: float
    dash: tuple[float, ...] = ()  # on, off lengths in pt; () is a solid line
    cap: str = "butt"  # line ends: "butt" | "round" | "square"


@dataclass(frozen=True)
class Paper:
    a4: tuple[float, float]
    letter: tuple[float, float]


@dataclass(frozen=True)
class PageLayout:
    margin_mm: float
    header_mm: float
    footer_mm: float
    gap_mm: float


@dataclass(frozen=True)
class Fonts:
    regular: str
    bold: str
    italic: str


@dataclass(frozen=True)
class TextStyles:
    title: TextStyle
    subtitle: TextStyle
    step_number: TextStyle
    heading: TextStyle
    body: TextStyle
    small: TextStyle
    label: TextStyle
    count: TextStyle
    quantity: TextStyle
    dimension: TextStyle
    table_header: TextStyle
    footer: TextStyle


@dataclass(frozen=True)
class Styles:
    new_part: Style
    old_part: Style
    part: Style
    hole: Style
    old_hole: Style
    connector: Style
    hidden_connector: Style
    arrow: Style
    leader: Style
    hidden_leader: Style
    label_box: Style
    panel_box: Style
    rule: Style
    dimension: Style
    extension: Style
    face: Style
    edge_face: Style
    drill_hole: Style
    sheet: Style
    trim: Style
    sheet_part: Style
    hardware_metal: Style
    hardware_wood: Style
    hardware_detail: Style
    hardware_box: Style
    scale_bar: Style
    cell: Style


@dataclass(frozen=True)
class View:
    azimuth_deg: float
    elevation_deg: float
    light: tuple[float, float, float]
    ambient: float
    hole_segments: int
    cylinder_segments: int
    step_explode: float
    exploded_factor: float
    connector_min_mm: float
    arrow_head_mm: float


@dataclass(frozen=True)
class Layout:
    steps_per_page: int
    sheets_per_page: int
    parts_per_page: int
    hardware_columns: int
    hardware_rows: int
    drilling_supplies: tuple[str, ...]
    table_row_mm: float
    box_line_mm: float
    scale_bar_mm: float


def _w(*names: str):
    """A wording field and the placeholders it may use."""
    return field(metadata={"fields": names})


@dataclass(frozen=True)
class Words:
    doc_title: str = _w("name")
    doc_subject: str = _w("name")
    cover_title: str = _w("name")
    cover_subtitle: str = _w("name")
    cover_size: str = _w("width", "depth", "height")
    cover_counts: str = _w("parts", "connectors", "types", "steps", "sheets")
    footer: str = _w("name")
    page_number: str = _w("page", "pages")
    continued: str = _w("title", "n", "total")
    parts_title: str = _w()
    part_size: str = _w("length", "width", "thickness")
    cylinder_size: str = _w("diameter", "length")
    part_material: str = _w("material")
    part_banding: str = _w("edges")
    band_all: str = _w()
    band_long: str = _w("count", "length")
    band_short: str = _w("count", "length")
    band_join: str = _w()
    part_quantity: str = _w("count")
    hardware_title: str = _w()
    hardware_count: str = _w("count")
    hardware_actual: str = _w()
    hardware_scaled: str = _w("scale")
    scale_bar: str = _w("length")
    sheets_title: str = _w()
    sheet_heading: str = _w("id", "material", "length", "width", "thickness")
    sheet_notes: str = _w("kerf", "trim", "spacing", "count", "utilization", "mode")
    sheet_part_size: str = _w("length", "width")
    drilling_title: str = _w("label")
    drilling_info: str = _w("length", "width", "thickness", "material", "holes")
    drilling_top: str = _w()
    drilling_bottom: str = _w()
    drilling_scale: str = _w("scale")
    hole_face: str = _w()
    hole_count: str = _w()
    hole_diameter: str = _w()
    hole_depth: str = _w()
    hole_for: str = _w()
    hole_diameter_value: str = _w("diameter")
    hole_depth_value: str = _w("depth")
    hole_through: str = _w()
    hole_edge_face: str = _w("face", "offset")
    face_top: str = _w()
    face_bottom: str = _w()
    face_front: str = _w()
    face_back: str = _w()
    face_left: str = _w()
    face_right: str = _w()
    step_title: str = _w("n", "total")
    step_new_parts: str = _w()
    step_hardware: str = _w()
    step_part: str = _w("label", "name")
    step_count: str = _w("count", "type")
    step_count_cut: str = _w("count", "type", "length")
    step_no_hardware: str = _w()
    exploded_title: str = _w()
    finished_title: str = _w()
    finished_size: str = _w("width", "depth", "height")

    def face(self, face: str) -> str:
        return getattr(self, f"face_{face}")


@dataclass(frozen=True)
class Template:
    paper: Paper
    page: PageLayout
    fonts: Fonts
    text: TextStyles
    style: Styles
    view: View
    layout: Layout
    words: Words
    path: str = ""  # the user template merged over the default, if any

    def paper_mm(self, name: str) -> tuple[float, float]:
        try:
            return getattr(self.paper, name.lower())
        except AttributeError:
            raise TemplateError(f"paper {name!r} is not one of: "
                                f"{', '.join(f.name for f in fields(Paper))}") from None


# ---------------------------------------------------------------- loading


def _is_colour(v: str) -> bool:
    return (len(v) == 7 and v[0] == "#"
            and all(c in string.hexdigits for c in v[1:]))


def _convert(value, hint, where: str, problems: list[str], fallback=None):
    """``value`` checked against the type ``hint``; None (and a problem) when it fails."""
    origin = typing.get_origin(hint)
    if is_dataclass(hint):
        return _build(hint, value, where, problems, fallback)
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is str:
        if isinstance(value, str):
            return value
    elif origin is tuple:
        args = typing.get_args(hint)
        if isinstance(value, list):
            if len(args) == 2 and args[1] is Ellipsis:
                items = [_convert(v, args[0], f"{where}[{i}]", problems)
                         for i, v in enumerate(value)]
            elif len(value) == len(args):
                items = [_convert(v, a, f"{where}[{i}]", problems)
                         for i, (v, a) in enumerate(zip(value, args, strict=True))]
            else:
                problems.append(f"{where}: expected a list of {len(args)} values, "
                                f"got {len(value)}")
                return None
            return None if any(i is None for i in items) else tuple(items)
    name = getattr(hint, "__name__", str(hint))
    problems.append(f"{where}: expected {name}, got {type(value).__name__} ({value!r})")
    return None


def _build(cls, data, where: str, problems: list[str], fallback=None):
    """An instance of the dataclass ``cls`` from a TOML table, every problem collected.

    A field that fails takes its value from ``fallback`` (the default template's table)
    so that the checks of the other fields still run.
    """
    if not isinstance(data, dict):
        problems.append(f"{where or 'template'}: must be a table")
        data = fallback if isinstance(fallback, dict) else {}
        fallback = None
    fallback = fallback if isinstance(fallback, dict) else {}
    hints = typing.get_type_hints(cls)
    known = [f.name for f in fields(cls) if f.name != "path"]
    for k in data:
        if k not in known:
            problems.append(f"{where + '.' if where else ''}{k}: unknown key "
                            f"(known: {', '.join(known)})")
    values = {}
    for f in fields(cls):
        if f.name == "path":
            continue
        key = f"{where}.{f.name}" if where else f.name
        if f.name not in data:
            if f.default is not MISSING or f.default_factory is not MISSING:
                continue
            problems.append(f"{key}: missing")
            continue
        v = _convert(data[f.name], hints[f.name], key, problems, fallback.get(f.name))
        if v is None and f.name in fallback:
            v = _convert(fallback[f.name], hints[f.name], key, [], None)
        if v is not None:
            values[f.name] = v
    try:
        return cls(**values)
    except TypeError:  # a missing or broken field, already reported
        return None


def _check(t: Template, problems: list[str]) -> None:
    for group in (t.text, t.style):
        for f in fields(group):
            item = getattr(group, f.name)
            section = "text" if group is t.text else "style"
            if isinstance(item, TextStyle):
                if item.font not in FONT_KEYS:
                    problems.append(f"{section}.{f.name}.font: {item.font!r} is not one of "
                                    f"{', '.join(FONT_KEYS)}")
                if not _is_colour(item.colour):
                    problems.append(f"{section}.{f.name}.colour: {item.colour!r} is not #rrggbb")
                if not 2.0 <= item.size_pt <= 96.0:
                    problems.append(f"{section}.{f.name}.size_pt: {item.size_pt} is out of range "
                                    "(2 to 96)")
            else:
                if item.stroke and not _is_colour(item.stroke):
                    problems.append(f"{section}.{f.name}.stroke: {item.stroke!r} is not #rrggbb "
                                    "or \"\"")
                if item.fill and item.fill != "material" and not _is_colour(item.fill):
                    problems.append(f"{section}.{f.name}.fill: {item.fill!r} is not #rrggbb, "
                                    "\"material\" or \"\"")
                if not 0.0 <= item.width_pt <= 20.0:
                    problems.append(f"{section}.{f.name}.width_pt: {item.width_pt} is out of "
                                    "range (0 to 20)")
                if item.cap not in ("butt", "round", "square"):
                    problems.append(f"{section}.{f.name}.cap: {item.cap!r} is not butt, round "
                                    "or square")
                if any(d < 0 for d in item.dash) or (item.dash and sum(item.dash) <= 0):
                    problems.append(f"{section}.{f.name}.dash: give positive on/off lengths")
    for f in fields(t.fonts):
        if not getattr(t.fonts, f.name).lower().endswith(".ttf"):
            problems.append(f"fonts.{f.name}: {getattr(t.fonts, f.name)!r} is not a .ttf file")
    for f in fields(t.paper):
        w, h = getattr(t.paper, f.name)
        if not (50 <= w <= 2000 and 50 <= h <= 2000):
            problems.append(f"paper.{f.name}: {w} x {h} mm is out of range")
    p = t.page
    for k in ("margin_mm", "header_mm", "footer_mm", "gap_mm"):
        if not 0 <= getattr(p, k) <= 60:
            problems.append(f"page.{k}: {getattr(p, k)} is out of range (0 to 60)")
    lay = t.layout
    if lay.steps_per_page not in (1, 2):
        problems.append(f"layout.steps_per_page: {lay.steps_per_page} is not 1 or 2")
    if lay.sheets_per_page not in (1, 2):
        problems.append(f"layout.sheets_per_page: {lay.sheets_per_page} is not 1 or 2")
    for k, lo, hi in (("parts_per_page", 1, 30), ("hardware_columns", 1, 4),
                      ("hardware_rows", 1, 8)):
        if not lo <= getattr(lay, k) <= hi:
            problems.append(f"layout.{k}: {getattr(lay, k)} is out of range ({lo} to {hi})")
    for k in ("table_row_mm", "box_line_mm", "scale_bar_mm"):
        if not 0 < getattr(lay, k) <= 200:
            problems.append(f"layout.{k}: {getattr(lay, k)} is out of range")
    for s in lay.drilling_supplies:
        if s not in SUPPLIES:
            problems.append(f"layout.drilling_supplies: {s!r} is not one of {', '.join(SUPPLIES)}")
    v = t.view
    if not -90 <= v.elevation_deg <= 90:
        problems.append(f"view.elevation_deg: {v.elevation_deg} is out of range (-90 to 90)")
    if not 0 <= v.ambient <= 1:
        problems.append(f"view.ambient: {v.ambient} is out of range (0 to 1)")
    if sum(c * c for c in v.light) <= 0:
        problems.append("view.light: must not be zero")
    if not 8 <= v.hole_segments <= 128 or not 8 <= v.cylinder_segments <= 256:
        problems.append("view.hole_segments / cylinder_segments: out of range (8 to 128/256)")
    for k in ("step_explode", "exploded_factor"):
        if not 0 <= getattr(v, k) <= 5:
            problems.append(f"view.{k}: {getattr(v, k)} is out of range (0 to 5)")
    for k in ("connector_min_mm", "arrow_head_mm"):
        if not 0 <= getattr(v, k) <= 60:
            problems.append(f"view.{k}: {getattr(v, k)} is out of range (0 to 60)")
    fmt = string.Formatter()
    for f in fields(Words):
        text = getattr(t.words, f.name)
        allowed = f.metadata.get("fields", ())
        try:
            used = [name for _, name, spec, conv in fmt.parse(text) if name is not None]
        except ValueError as exc:
            problems.append(f"words.{f.name}: {exc} (write a literal brace as {{{{ or }}}})")
            continue
        for name in used:
            if name not in allowed:
                problems.append(f"words.{f.name}: unknown placeholder {{{name}}} (known: "
                                f"{', '.join('{' + a + '}' for a in allowed) or 'none'})")


def load_template(path: str | Path | None = None) -> Template:
    """The default template, with the file at ``path`` (if any) merged over it."""
    default = read_toml(DEFAULT_TEMPLATE, "default booklet template", TemplateError)
    data = default
    if path is not None:
        data = merge(default, read_toml(Path(path), "booklet template", TemplateError))
    problems: list[str] = []
    t = _build(Template, data, "", problems, default)
    if t is not None:
        _check(t, problems)
    if problems or t is None:
        where = str(path) if path else str(DEFAULT_TEMPLATE)
        raise TemplateError(f"{where}: {len(problems)} problem(s) in the booklet template",
                            details="\n".join(f"  {p}" for p in problems))
    if path is not None:
        t = Template(**{f.name: getattr(t, f.name) for f in fields(Template) if f.name != "path"},
                     path=str(path))
    return t
