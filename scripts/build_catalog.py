"""Build catalog/products.csv and catalog/part_examples.csv from the sourced facts.

Run from the repository root: ``python scripts/build_catalog.py [FACTS_DIR]``
(default ``../shared/data/facts``).  Every output row keeps the source of the
input row it came from.  The outputs are committed, so flatpack never needs the
facts folder at run time; re-run this only when the facts change.
"""

from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

CABINET_CATEGORIES = {
    "Bookcases & shelving units", "Cabinets & cupboards", "Chests of drawers & drawer units",
    "TV & media furniture", "Wardrobes", "Children's furniture",
    "Sideboards, buffets & console tables",
}
TABLE_CATEGORIES = {"Tables & desks"}
# products in "Tables & desks" that are not tables (a pouffe, a set of tables without sizes)
NOT_TABLES = re.compile(r"pouffe|nest of tables", re.I)

# part names in the facts -> our part types
PART_TYPES = {
    "door": "door", "door (glass)": "door", "door (panel/glass)": "door", "door (sliding)": "door",
    "drawer front": "drawer_front", "shelf": "shelf", "shelf (glass)": "shelf",
    "shelf (fixed)": "shelf", "shelf (adjustable)": "shelf", "tabletop": "tabletop",
    "top": "top", "leg": "leg", "handle": "handle", "handle (knob)": "knob",
    "plinth": "plinth", "side": "side", "drawer": "drawer",
}

DIMS_IN_NAME = re.compile(r"(\d+(?:\.\d+)?)x(\d+(?:\.\d+)?)(?:x(\d+(?:\.\d+)?))? cm")


def _num(s: str) -> float | None:
    s = (s or "").strip()
    try:
        return float(s)
    except ValueError:
        return None


def build(facts: Path, out: Path) -> tuple[int, int]:
    rows = list(csv.DictReader((facts / "ikea_products.csv").open(encoding="utf-8")))
    products, parts = [], []
    for r in rows:
        cat = r["category"]
        if r["part"]:
            ptype = PART_TYPES.get(r["part"].strip())
            if ptype is None:
                continue
            length, width, thick = (_num(r[k]) for k in
                                    ("part_length_mm", "part_width_mm", "part_thickness_mm"))
            if length is None and width is None:
                continue
            parts.append({
                "part_type": ptype, "product": r["product"], "length_mm": length or "",
                "width_mm": width or "", "thickness_mm": thick or "",
                "count": r["count"], "source": r["source"],
            })
            continue
        if cat in CABINET_CATEGORIES:
            ftype = "cabinet"
        elif cat in TABLE_CATEGORIES and not NOT_TABLES.search(r["product"]):
            ftype = "table"
        else:
            continue
        w, d, h = (_num(r[k]) for k in ("width_mm", "depth_mm", "height_mm"))
        note = ""
        if ftype == "table":
            # the facts give a table's shorter side as its width; the name has both
            m = DIMS_IN_NAME.search(r["product"])
            if m and m.group(3) is None:
                a, b = float(m.group(1)) * 10, float(m.group(2)) * 10
                if d is None and w is not None and min(a, b) == w:
                    w, d = max(a, b), min(a, b)
                    note = "length and width from the product name"
            if w is not None and d is not None and d > w:
                w, d = d, w
        if w is None or h is None:
            continue
        products.append({
            "product": r["product"], "category": cat, "furniture_type": ftype,
            "width_mm": w, "depth_mm": d if d is not None else "", "height_mm": h,
            "note": note, "source": r["source"],
        })
    out.mkdir(parents=True, exist_ok=True)
    _write(out / "products.csv", products)
    _write(out / "part_examples.csv", parts)
    return len(products), len(parts)


def _write(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    facts = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/data/facts")
    n_products, n_parts = build(facts, Path("catalog"))
    print(f"catalog: {n_products} products, {n_parts} part examples")
