"""Check the pins and holes of written kits the way an assembler would meet them.

    .venv/bin/python scripts/check_pins.py DIR [DIR ...]

DIR holds kit folders (each with a kit.json), e.g. the output folders of ``flatpack kit``
run over ``../shared/data/meshes``.  For every pin connector (catalog/connectors.toml,
kind "pin") it checks:

- a screw or nail through one part reaches half its end depth into the other;
- a pin blind at both ends fits its holes, or the kit says what to cut it to (I303 and the
  connector's cut_length_mm, no longer than the holes);

and for every hole that a blind one stops short of its part's far face and lies on it.
It prints the failures by connector type and joint, with the models they are in; it
exits 1 when there are any.
"""

from __future__ import annotations

import collections
import json
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FACE_AXIS = {"top": 2, "bottom": 2, "front": 1, "back": 1, "left": 0, "right": 0}
WALL_MM = 2.0  # kit-format.md: a blind hole stops this short of the far face


def kit_problems(kit: dict, cons: dict) -> list[tuple[str, str]]:
    """(what, where) for each problem of one kit."""
    parts = {p["id"]: p for p in kit["parts"]}
    noted = {d["message"].split(":")[0] for d in kit.get("diagnostics", []) if d["code"] == "I303"}
    out = []
    for c in kit["connectors"]:
        con = cons.get(c["type"], {})
        if con.get("kind") != "pin":
            continue
        holes = [[h for h in parts[k]["holes"] if h["connector"] == c["id"]]
                 for k in c["parts"] if k in parts]
        if len(holes) != 2 or not all(holes):
            continue
        where = f"{c['id']} {c['type']} {c['joint']}"
        through = [hs for hs in holes if any(h["through"] for h in hs)]
        if through:
            if con["length_mm"] - through[0][0]["depth_mm"] < 0.5 * con["depth_end_mm"]:
                out.append((f"{c['type']} does not reach through", where))
            continue
        room = sum(min(h["depth_mm"] for h in hs) for hs in holes)
        cut = c.get("cut_length_mm")
        if (cut is None) != (c["id"] not in noted):
            out.append(("cut length and I303 disagree", where))
        if cut is not None and cut > room:
            out.append((f"{c['type']} cut longer than its holes", where))
        elif cut is None and room < con["length_mm"] - 0.5:
            out.append((f"{c['type']} longer than its holes, no cut length", where))
    for p in kit["parts"]:
        size = p["size_mm"]
        for h in p["holes"]:
            k = FACE_AXIS[h["face"]]
            if not h["through"] and h["depth_mm"] > size[k] - WALL_MM + 0.01:
                out.append(("blind hole breaks through", f"{p['id']} {h['connector']}"))
            r = h["diameter_mm"] / 2
            if any(h["position_mm"][j] - r < -0.01 or h["position_mm"][j] + r > size[j] + 0.01
                   for j in range(3) if j != k):
                out.append(("hole off its face", f"{p['id']} {h['connector']}"))
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    cons = tomllib.loads((ROOT / "catalog" / "connectors.toml").read_text(encoding="utf-8"))
    cons = cons["connectors"]
    found: dict = collections.defaultdict(list)
    kits = sorted(f for d in argv for f in Path(d).glob("*/kit.json"))
    for f in kits:
        for what, where in kit_problems(json.loads(f.read_text(encoding="utf-8")), cons):
            found[what].append((f.parent.name, where))
    print(f"{len(kits)} kits checked")
    for what, rows in sorted(found.items(), key=lambda kv: -len(kv[1])):
        models = sorted({m for m, _ in rows})
        print(f"{what}: {len(rows)} in {len(models)} kits ({', '.join(models[:8])}"
              f"{' ...' if len(models) > 8 else ''}); e.g. {rows[0][0]} {rows[0][1]}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
