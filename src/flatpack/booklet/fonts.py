"""The template's TrueType fonts: found, registered with reportlab, measured.

Only the fonts shipped inside reportlab (or files the template names by path)
are used, never system fonts, so the booklet looks the same everywhere; they
are embedded (subset) in the PDF and the text stays selectable.  The page model
measures text with the same metrics the renderer draws it with.
"""

from __future__ import annotations

import functools
import zlib
from pathlib import Path

from .template import TemplateError

PT_MM = 25.4 / 72.0  # one point in mm


def font_file(name: str, base: Path | None = None) -> Path:
    """A bare file name is looked up in reportlab's fonts folder; a path relative to ``base``."""
    p = Path(name)
    if not p.is_absolute() and p.parent == Path("."):
        import reportlab

        cand = Path(reportlab.__file__).resolve().parent / "fonts" / name
        if cand.exists():
            return cand
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.exists():
        raise TemplateError(f"font {name!r} not found (a bare name is looked up in reportlab's "
                            "fonts folder)")
    return p


@functools.cache
def _register(path: str) -> str:
    from reportlab.pdfbase import pdfmetrics
    from reportlab.pdfbase.ttfonts import TTFError, TTFont

    # unique per file (two fonts may share a file name); the name never reaches the PDF
    name = f"FP-{Path(path).stem}-{zlib.crc32(path.encode()):08x}"
    if name not in pdfmetrics.getRegisteredFontNames():
        try:
            pdfmetrics.registerFont(TTFont(name, path))
        except (TTFError, OSError) as exc:
            raise TemplateError(f"font {path}: cannot be used ({exc})") from None
    return name


class Fonts:
    """font key ("regular", "bold", "italic") -> registered reportlab font name."""

    def __init__(self, template):
        base = Path(template.path).parent if template.path else None
        self.names = {k: _register(str(font_file(getattr(template.fonts, k), base)))
                      for k in ("regular", "bold", "italic")}

    def name(self, key: str) -> str:
        return self.names[key]

    def width_mm(self, text: str, key: str, size_pt: float) -> float:
        from reportlab.pdfbase.pdfmetrics import stringWidth

        return stringWidth(text, self.names[key], size_pt) * PT_MM
