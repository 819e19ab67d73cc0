"""STEP files: ``assembly.step`` (the kit in the kit frame) and ``parts/<label>.step``.

Both are written by build123d's ``export_step`` (OCCT's STEPCAFControl writer:
AP214 ``AUTOMOTIVE_DESIGN`` schema, millimetres, names and colours through the
XCAF document):

- ``assembly.step`` is one assembly named after the kit whose components are
  one solid per part, each its own STEP product named with the part's label
  and placed by ``part.transform``;
- ``parts/<label>.step`` holds that part's solid alone, in its part frame.

Each solid is coloured with the part's ``colour`` when set (by role), else its
material's colour from the config, else ``DEFAULT_COLOUR``.

Every placed solid owns its topology (``build.placed_solid``): the XCAF writer
turns solids that share their topology into instances of ONE product, under one
name, and the labels of identical parts (four legs) would be lost.

Files are written only through ``OutDir.write_bytes``.  STEP files are not
byte-identical run to run (kit-format.md allows it): the header carries a
timestamp (``timestamp`` fixes it), OCCT numbers assembly usages with a
process-wide counter and orders colour styles by memory address.
"""

from __future__ import annotations

import io
import logging
import re
import time

from .build import part_solid, placed_solid
from .kitmodel import Kit, Part
from .outdir import OutDir, part_stems, safe_name

log = logging.getLogger(__name__)

DEFAULT_COLOUR = "#b4b4b4"
_HEX = re.compile(r"^#[0-9a-fA-F]{6}$")


def part_colour(part: Part, materials: dict) -> str:
    """'#rrggbb': the part's own colour, else its material's, else DEFAULT_COLOUR."""
    if _HEX.match(part.colour or ""):
        return part.colour.lower()
    material = materials.get(part.material) or {}
    colour = material.get("colour", "") if isinstance(material, dict) else \
        getattr(material, "colour", "")
    return colour.lower() if _HEX.match(colour or "") else DEFAULT_COLOUR


def part_relpath(part: Part, stem: str | None = None) -> str:
    """The part's file inside OUT: ``parts/<label>.step``."""
    return f"parts/{stem or safe_name(part.label)}.step"


def step_bytes(shape, timestamp: str | None = None) -> bytes:
    """A build123d shape or assembly as STEP file contents (mm, names and colours)."""
    from build123d import Unit, export_step

    buf = io.BytesIO()
    export_step(shape, buf, unit=Unit.MM, timestamp=timestamp)
    return buf.getvalue()


def assembly(kit: Kit):
    """The kit as a build123d Compound: one labelled, coloured solid per part, kit frame."""
    from build123d import Color, Compound

    children = []
    for part in kit.parts:
        solid = placed_solid(part)
        solid.color = Color(part_colour(part, kit.materials))
        children.append(solid)
    return Compound(children=children, label=kit.name or "kit")


def export(kit: Kit, od: OutDir, *, timestamp: str | None = None) -> dict:
    """Write ``assembly.step`` and ``parts/<label>.step`` for every part.

    Returns counts and seconds: ``{"files", "parts", "holes", "bytes", "timings_s":
    {"build", "assembly", "parts"}}`` (``build``: the solids, cut once per part
    geometry; the rest: writing STEP).  Raises ``build.GeometryError`` for a part
    that cannot be built, before anything is written.
    """
    from build123d import Color

    stems = part_stems(kit.parts)

    t0 = time.perf_counter()
    solids = []
    for part in kit.parts:
        solid = part_solid(part).solid()
        solid.label = part.label
        solid.color = Color(part_colour(part, kit.materials))
        solids.append(solid)
    asm = assembly(kit)
    t1 = time.perf_counter()

    written = od.write_bytes("assembly.step", step_bytes(asm, timestamp))
    size = written.stat().st_size
    t2 = time.perf_counter()

    for part, solid in zip(kit.parts, solids, strict=True):
        size += od.write_bytes(part_relpath(part, stems[part.id]),
                               step_bytes(solid, timestamp)).stat().st_size
    t3 = time.perf_counter()

    stats = {"files": 1 + len(kit.parts), "parts": len(kit.parts),
             "holes": sum(len(p.holes) for p in kit.parts), "bytes": size,
             "timings_s": {"build": round(t1 - t0, 3), "assembly": round(t2 - t1, 3),
                           "parts": round(t3 - t2, 3)}}
    log.info("STEP: %d parts, %d holes, %d files in %.2f s", stats["parts"], stats["holes"],
             stats["files"], t3 - t0)
    return stats
