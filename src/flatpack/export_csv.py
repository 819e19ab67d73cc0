"""The shop's lists: cutlist.csv, hardware.csv, drilling.csv.

Fixed columns with a header row (the contract's fields first, extra ones after),
lengths in millimetres with two decimals, "\\n" line endings, rows sorted: the
same kit gives the same bytes.

- ``cutlist.csv``: one row per sheet part: label, role, material,
  thickness_mm, cut_length_mm, cut_width_mm, finished_length_mm,
  finished_width_mm, grain, edge_banding (faces joined by ``+``), sheet (the id
  of the sheet it is nested on, empty when not nested); then id, sheet_x_mm,
  sheet_y_mm, rotated.  Sorted by label (numbers in labels compared as numbers).
- ``hardware.csv``: one row per bought item type (``Kit.hardware()``): type,
  size (the size part of the catalogue type: ``dowel-8x30`` -> ``8x30``), count.
- ``drilling.csv``: one row per hole of every part: part (label), face, x_mm,
  y_mm, z_mm (the centre on the face it enters, part frame), axis (into the
  material: ``-z`` ...), diameter_mm, depth_mm, connector; then through, kind,
  part_id.  Sorted by part label, face, position.
"""

from __future__ import annotations

import csv
import io
import re

from .kitmodel import Kit

CUTLIST_COLUMNS = ("label", "role", "material", "thickness_mm", "cut_length_mm",
                   "cut_width_mm", "finished_length_mm", "finished_width_mm", "grain",
                   "edge_banding", "sheet", "id", "sheet_x_mm", "sheet_y_mm", "rotated")
HARDWARE_COLUMNS = ("type", "size", "count")
DRILLING_COLUMNS = ("part", "face", "x_mm", "y_mm", "z_mm", "axis", "diameter_mm", "depth_mm",
                    "connector", "through", "kind", "part_id")
FILES = ("cutlist.csv", "hardware.csv", "drilling.csv")


def export(kit: Kit, od) -> list[str]:
    """Write the three lists into the output folder; returns their paths."""
    od.write_text("cutlist.csv", cutlist_csv(kit))
    od.write_text("hardware.csv", hardware_csv(kit))
    od.write_text("drilling.csv", drilling_csv(kit))
    return list(FILES)


def mm(v: float) -> str:
    """A length: two decimals, never ``-0.00``."""
    r = round(float(v), 2) + 0.0
    return "0.00" if r == 0 else f"{r:.2f}"


def natural_key(s: str):
    """'A2' before 'A10': digit runs compare as numbers."""
    return tuple((0, int(t), t) if t.isdigit() else (1, 0, t)
                 for t in re.split(r"(\d+)", str(s)) if t)


def axis_name(axis) -> str:
    """``-z`` for an axis along a frame axis, else its three components."""
    a = [float(v) for v in axis]
    for i, name in enumerate("xyz"):
        others = [abs(a[j]) for j in range(3) if j != i]
        if abs(abs(a[i]) - 1.0) < 1e-9 and max(others) < 1e-9:
            return ("+" if a[i] > 0 else "-") + name
    return " ".join(f"{round(v, 4) + 0.0:.4f}" for v in a)


def hardware_size(item_type: str) -> str:
    """The size part of a catalogue type: ``dowel-8x30`` -> ``8x30``, ``hanger-bolt-m8`` -> ``m8``."""
    parts = str(item_type).split("-")
    for i, t in enumerate(parts):
        if i > 0 and re.match(r"^(\d|[mM]\d)", t):
            return "-".join(parts[i:])
    return ""


def _write(columns, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n", quoting=csv.QUOTE_MINIMAL)
    w.writerow(columns)
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def cutlist_csv(kit: Kit) -> str:
    placed = {}
    for s in kit.sheets:
        for p in s.placements:
            placed[p.part] = (s.id, p)
    rows = []
    for part in kit.parts:
        if part.supply != "sheet":
            continue
        sheet_id, pl = placed.get(part.id, ("", None))
        rows.append((
            part.label, part.role, part.material, mm(part.thickness_mm),
            mm(part.cut_size_mm[0]), mm(part.cut_size_mm[1]),
            mm(part.size_mm[0]), mm(part.size_mm[1]), part.grain,
            "+".join(part.edge_banding), sheet_id, part.id,
            mm(pl.x_mm) if pl else "", mm(pl.y_mm) if pl else "",
            ("yes" if pl.rotated else "no") if pl else ""))
    rows.sort(key=lambda r: (natural_key(r[0]), r))
    return _write(CUTLIST_COLUMNS, rows)


def hardware_csv(kit: Kit) -> str:
    rows = []
    for h in kit.hardware():
        t = str(h["type"])
        size = str(h["size"]) if h.get("size") not in (None, "") else hardware_size(t)
        rows.append((t, size, str(int(h["count"]))))
    rows.sort()
    return _write(HARDWARE_COLUMNS, rows)


def drilling_csv(kit: Kit) -> str:
    rows = []
    for part in kit.parts:
        for h in part.holes:
            x, y, z = h.position_mm
            rows.append((
                part.label, h.face, mm(x), mm(y), mm(z), axis_name(h.axis),
                mm(h.diameter_mm), mm(h.depth_mm), h.connector,
                "yes" if h.through else "no", h.kind, part.id))
    rows.sort(key=lambda r: (natural_key(r[0]), r[1], float(r[2]), float(r[3]), float(r[4]),
                             r))
    return _write(DRILLING_COLUMNS, rows)
