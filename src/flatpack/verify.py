"""Checks that a kit can be built: the invariants of kit-format.md, measured.

* no two parts interpenetrate by more than 0.1 mm;
* every connector joins parts that touch (gap at most 0.1 mm);
* the parts form one assembly through connectors;
* no part is thinner than 1 mm in any direction;
* every hole lies inside its part, a blind hole stops 2 mm short of the opposite
  face, and a pin's holes are coaxial across the parts it joins.

``check(kit)`` returns a report (counts and the worst cases) rather than raising:
tests assert on it, ``flatpack eval`` records it.
"""

from __future__ import annotations

import itertools

import numpy as np

from .constants import TOL
from .kitmodel import Kit, inside_outline

PIN_KINDS = ("dowel", "cam", "screw", "hanger", "confirmat")


def _boxes(kit: Kit):
    return {p.id: p.box_kit() for p in kit.parts}


def gap_between(a, b) -> float:
    """Largest separation along an axis (negative: overlap depth, the smallest one)."""
    (alo, ahi), (blo, bhi) = a, b
    sep = np.maximum(blo - ahi, alo - bhi)
    return float(np.max(sep))


def check(kit: Kit, limit_mm: float = TOL.joint_mm) -> dict:
    boxes = _boxes(kit)
    ids = [p.id for p in kit.parts]
    worst_overlap, overlaps = 0.0, []
    for a, b in itertools.combinations(ids, 2):
        g = gap_between(boxes[a], boxes[b])
        if g < -limit_mm:
            # interpenetration depth: the smallest overlap among the axes
            (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
            depth = float(np.min(np.minimum(ahi, bhi) - np.maximum(alo, blo)))
            worst_overlap = max(worst_overlap, depth)
            overlaps.append((a, b, round(depth, 3)))
    loose, worst_gap = [], 0.0
    adj = {i: set() for i in ids}
    for c in kit.connectors:
        for a, b in itertools.combinations(c.parts, 2):
            g = gap_between(boxes[a], boxes[b])
            if g <= limit_mm:
                adj[a].add(b)
                adj[b].add(a)
        # each part must touch another part of the connector
        for a in c.parts:
            g = min(gap_between(boxes[a], boxes[b]) for b in c.parts if b != a)
            worst_gap = max(worst_gap, g)
            if g > limit_mm:
                loose.append((c.id, a, round(g, 3)))
    seen, stack = set(), [ids[0]] if ids else []
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        stack.extend(adj[n] - seen)
    islands = sorted(set(ids) - seen)
    degenerate = [p.id for p in kit.parts if min(p.size_mm) < 1.0]
    outside, wall = [], []
    holes = 0
    for p in kit.parts:
        size = np.array(p.size_mm)
        for h in p.holes:
            holes += 1
            pos = np.array(h.position_mm)
            ax = np.array(h.axis)
            k = int(np.argmax(np.abs(ax)))
            r = h.diameter_mm / 2
            for j in range(3):
                if j == k:
                    continue
                if pos[j] - r < -1e-6 or pos[j] + r > size[j] + 1e-6:
                    outside.append((p.id, h.connector))
                    break
            else:
                # a hole into the face of a round or oval panel lies within its outline
                if p.outline and k == 2 and not inside_outline(p.outline, pos[0], pos[1], r):
                    outside.append((p.id, h.connector))
            if not h.through:
                left = size[k] - h.depth_mm
                if left < TOL.blind_hole_wall_mm - 1e-6:
                    wall.append((p.id, h.connector, round(left, 3)))
    # coaxial mates: for pins, each hole's axis line in the kit frame meets a hole of the
    # same connector in another part
    parts = {p.id: p for p in kit.parts}
    not_coaxial = []
    for c in kit.connectors:
        if not any(c.type.startswith(k) for k in PIN_KINDS):
            continue
        lines = []
        for pid in c.parts:
            p = parts[pid]
            m = p.matrix
            for h in p.holes:
                if h.connector != c.id or h.kind == "housing":
                    continue
                o = m[:3, :3] @ np.array(h.position_mm) + m[:3, 3]
                d = m[:3, :3] @ np.array(h.axis)
                lines.append((pid, o, d))
        for pid, o, d in lines:
            mates = [(q, o2, d2) for q, o2, d2 in lines if q != pid]
            if parts[pid].supply == "purchased":
                continue
            if not mates and all(parts[q].supply != "purchased" for q in c.parts if q != pid):
                not_coaxial.append((c.id, pid, "no mate"))
                continue
            ok = False
            for _, o2, d2 in mates:
                if abs(abs(float(np.dot(d, d2))) - 1) < 1e-6:
                    w = o2 - o
                    off = np.linalg.norm(w - np.dot(w, d) * d)
                    if off < 0.05:
                        ok = True
                        break
            if mates and not ok:
                not_coaxial.append((c.id, pid, "off axis"))
    return {
        "parts": len(ids), "connectors": len(kit.connectors), "holes": holes,
        "interpenetrating_pairs": overlaps, "worst_overlap_mm": round(worst_overlap, 3),
        "loose_connectors": loose, "worst_connector_gap_mm": round(worst_gap, 3),
        "islands": islands, "holes_outside": outside, "blind_too_deep": wall,
        "not_coaxial": not_coaxial, "degenerate_parts": degenerate,
        "ok": not (overlaps or loose or islands or outside or wall or not_coaxial or degenerate),
    }


PROBLEMS = {  # report key: what it means to the person assembling the kit
    "interpenetrating_pairs": "parts that run into each other",
    "loose_connectors": "connectors between parts that do not touch",
    "islands": "parts joined to nothing",
    "holes_outside": "holes outside their part",
    "blind_too_deep": "blind holes too deep",
    "not_coaxial": "pin holes that do not line up",
    "degenerate_parts": "parts of no thickness",
}


def problems(report: dict, labels: dict | None = None) -> str:
    """One line naming what makes a kit unbuildable ('' when it is buildable); ``labels``
    (part id -> label) names the parts as the cut list would, as no file is written."""
    labels = labels or {}
    out = []
    for key, what in PROBLEMS.items():
        names = list(dict.fromkeys(labels.get(str(i), str(i)) for i in
                                   (x[0] if isinstance(x, tuple) else x
                                    for x in report.get(key) or [])))
        if names:
            out.append(f"{len(names)} {what} ({', '.join(names[:4])}"
                       f"{' ...' if len(names) > 4 else ''})")
    return "; ".join(out)
