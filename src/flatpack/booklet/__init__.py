"""booklet.pdf: the assembly booklet of a kit.

A page model, then a renderer (like ezdxf's drawing front end and back ends):
``model.build_pages`` turns a ``Kit`` and a template into pages of plain vector
elements (testable without a PDF), ``draw`` makes the isometric views of the
real part geometry (hidden surfaces by a painter's algorithm), ``render`` draws
the pages with reportlab.  Layout, styles and every word live in
``templates/booklet.toml`` (``template.load_template``).

    from flatpack.booklet import write
    n_pages = write(kit, config, od)                 # OUT/booklet.pdf, A4 or config's paper
    pages = build_pages(kit, load_template())        # the page model alone
    pdf = render_pdf(pages, load_template())         # bytes
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from .model import Page, page_plan
from .model import build_pages as _build_pages
from .render import render_pdf
from .template import Template, TemplateError, load_template

__all__ = ["Page", "Template", "TemplateError", "build_pages", "load_template", "page_plan",
           "render_pdf", "write"]

log = logging.getLogger(__name__)
PAPERS = ("a4", "letter")


def build_pages(kit, template: Template | None = None, paper: str = "a4") -> list[Page]:
    """The booklet of ``kit`` as a list of pages (the default template when None)."""
    return _build_pages(kit, template if template is not None else load_template(), paper)


def write(kit, config, od, paper: str | None = None,
          template: Template | str | Path | None = None) -> int:
    """Write ``booklet.pdf`` through ``od.write_bytes``; returns the number of pages.

    ``paper``: "a4" or "letter", else the config's ``booklet.paper`` (default "a4").
    ``template``: a loaded template or a template file merged over the default one.
    """
    t0 = time.perf_counter()
    if paper is None:
        booklet = getattr(config, "booklet", None) or {}
        paper = booklet.get("paper", "a4") if isinstance(booklet, dict) else "a4"
    paper = str(paper).lower()
    if paper not in PAPERS:
        raise TemplateError(f"paper {paper!r} is not one of: {', '.join(PAPERS)}")
    if not isinstance(template, Template):
        template = load_template(template)
    pages = _build_pages(kit, template, paper)
    w = template.words
    data = render_pdf(pages, template, title=w.doc_title.format(name=kit.name),
                  subject=w.doc_subject.format(name=kit.name))
    od.write_bytes("booklet.pdf", data)
    log.info("booklet.pdf: %d pages, %d bytes, %.2f s", len(pages), len(data),
             time.perf_counter() - t0)
    return len(pages)
