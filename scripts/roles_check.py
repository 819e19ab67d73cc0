"""Parsed part names against an example's truth file (examples/<name>.parts.json).

Each labelled primitive is matched to the truth part its box overlaps most (boxes
widened by a few millimetres, so that zero-thickness parts count); the part names must
agree, door and drawer front counting as one, and shelf and fixed shelf (the expert
rules of ``flatpack.infer`` tell them apart after parsing).  Every truth part must be covered by some primitive
of its name, or by a completed (generated) part.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SAME = {"drawer": "door", "fixed-shelf": "shelf"}


def _same(a: str) -> str:
    return SAME.get(a, a)


def _overlap(alo, ahi, blo, bhi, pad=3.0):
    d = np.minimum(ahi + pad, bhi + pad) - np.maximum(alo - pad, blo - pad)
    return float(np.prod(np.maximum(d, 0)))


def compare_roles(obj_path: Path, res) -> str:
    """'' when the parse's part names agree with the truth, else what disagrees."""
    truth = json.loads(Path(obj_path).with_suffix(".parts.json").read_text())
    parts = [(p["label"], p["name"], np.array(p["min_mm"]), np.array(p["max_mm"]))
             for p in truth["parts"]]
    prims = res.graph.primitives
    problems = []
    covered = set()
    for pid, name in sorted(res.labels.items()):
        lo, hi = prims.box_mm(prims.by_id(pid))
        best = max(parts, key=lambda t: _overlap(lo, hi, t[2], t[3]))
        if _overlap(lo, hi, best[2], best[3]) <= 0:
            problems.append(f"P{pid} {name}: on no truth part")
            continue
        if _same(best[1]) != _same(name):
            problems.append(f"P{pid} {name} is {best[0]}")
        else:
            covered.add(best[0])
    for c in res.completed:
        lo, hi = np.array(c["min_mm"]), np.array(c["max_mm"])
        best = max(parts, key=lambda t: _overlap(lo, hi, t[2], t[3]))
        if _overlap(lo, hi, best[2], best[3]) > 0 and _same(best[1]) == _same(c["label"]):
            covered.add(best[0])
    for label, name, _, _ in parts:
        if label not in covered:
            problems.append(f"{label} not found")
    return "; ".join(problems)
