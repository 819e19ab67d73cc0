"""The back end: the page model drawn with reportlab, one PDF page per ``Page``.

It knows nothing of kits: polylines, polygons, circles and text runs, in page
millimetres, styled as the model says.  Text is drawn as text with the
template's TrueType fonts (embedded as subsets, so it stays selectable and
searchable); ``invariant`` mode keeps dates and document ids out, so the same
pages give the same bytes.
"""

from __future__ import annotations

import functools
import io

from .fonts import Fonts
from .model import Circle, Group, Page, Poly, Text
from .template import Style, Template

MM = 72.0 / 25.4  # points per mm
_CAPS = {"butt": 0, "round": 1, "square": 2}


def render_pdf(pages: list[Page], template: Template, *, title: str = "",
               subject: str = "") -> bytes:
    """The pages as one PDF document."""
    from reportlab import rl_config
    from reportlab.pdfgen import canvas

    fonts = Fonts(template)
    buf = io.BytesIO()
    first = pages[0].size_mm if pages else template.paper_mm("a4")
    use_a85 = rl_config.useA85
    rl_config.useA85 = 0  # binary (deflated) streams: smaller, and A85 is slow in pure Python
    try:
        c = canvas.Canvas(buf, pagesize=(first[0] * MM, first[1] * MM), invariant=1,
                          pageCompression=1, initialFontName=fonts.name("regular"))
        c.setTitle(title)
        c.setSubject(subject)
        c.setAuthor("flatpack")
        c.setCreator("flatpack")
        for page in pages:
            c.setPageSize((page.size_mm[0] * MM, page.size_mm[1] * MM))
            c.setLineJoin(1)
            state = _State(c)  # every page starts from the default graphics state
            for el in page.elements:
                _draw(c, el, fonts, state)
            c.showPage()
        c.save()
    finally:
        rl_config.useA85 = use_a85
    return buf.getvalue()


@functools.lru_cache(maxsize=512)
def _colour(hex_colour: str):
    from reportlab.lib.colors import HexColor

    return HexColor(hex_colour)


class _State:
    """The canvas's current stroke and fill settings, so that unchanged ones are not
    written again for every polygon."""

    def __init__(self, c):
        self.c = c
        self.stroke = self.fill = self.width = self.dash = self.cap = None

    def apply(self, st: Style) -> tuple[bool, bool]:
        c = self.c
        stroke = bool(st.stroke) and st.width_pt > 0
        fill = bool(st.fill) and st.fill != "material"
        if stroke:
            if st.stroke != self.stroke:
                c.setStrokeColor(_colour(st.stroke))
                self.stroke = st.stroke
            if st.width_pt != self.width:
                c.setLineWidth(st.width_pt)
                self.width = st.width_pt
            if st.dash != self.dash:
                c.setDash(list(st.dash) if st.dash else [])
                self.dash = st.dash
            if st.cap != self.cap:
                c.setLineCap(_CAPS.get(st.cap, 0))
                self.cap = st.cap
        if fill:
            self.fill_colour(st.fill)
        return stroke, fill

    def fill_colour(self, colour: str) -> None:
        if colour != self.fill:
            self.c.setFillColor(_colour(colour))
            self.fill = colour


def _draw(c, el, fonts: Fonts, state: _State) -> None:
    if isinstance(el, Group):
        for sub in el.elements:
            _draw(c, sub, fonts, state)
    elif isinstance(el, Poly):
        if len(el.points) < 2:
            return
        stroke, fill = state.apply(el.style)
        fill = fill and el.closed and len(el.points) >= 3
        if not (stroke or fill):
            return
        path = c.beginPath()
        x, y = el.points[0]
        path.moveTo(x * MM, y * MM)
        for x, y in el.points[1:]:
            path.lineTo(x * MM, y * MM)
        if el.closed:
            path.close()
        c.drawPath(path, stroke=int(stroke), fill=int(fill))
    elif isinstance(el, Circle):
        stroke, fill = state.apply(el.style)
        if stroke or fill:
            c.circle(el.centre[0] * MM, el.centre[1] * MM, el.radius_mm * MM,
                     stroke=int(stroke), fill=int(fill))
    elif isinstance(el, Text):
        if not el.text:
            return
        c.setFont(fonts.name(el.font), el.size_pt)
        state.fill_colour(el.colour)
        draw = {"start": c.drawString, "middle": c.drawCentredString,
                "end": c.drawRightString}[el.anchor]
        if el.angle_deg:
            c.saveState()
            c.translate(el.pos[0] * MM, el.pos[1] * MM)
            c.rotate(el.angle_deg)
            draw(0, 0, el.text)
            c.restoreState()
        else:
            draw(el.pos[0] * MM, el.pos[1] * MM, el.text)
    else:
        raise TypeError(f"not a page element: {type(el).__name__}")
