"""Known furniture that flatpack does not make: say what it is instead of a bare failure.

A model that parses as nothing gets one more look: does it have the shape of a kind
of furniture outside the grammars?  Today: chairs (and benches with a back) — a seat
panel at about knee height covering most of the footprint, a back panel rising from
one edge of the seat to the top, and supports below the seat.  Every orientation of
the primitive boxes is tried, because a chair's cues are not what the orientation
stage looks for.
"""

from __future__ import annotations

import itertools

import numpy as np


def _orientations():
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            m = np.zeros((3, 3))
            for i, (p, s) in enumerate(zip(perm, signs)):
                m[i, p] = s
            if np.linalg.det(m) > 0:
                yield m


def _is_chair(lo: np.ndarray, hi: np.ndarray) -> bool:
    size = hi - lo
    base = lo.min(axis=0)
    top = hi.max(axis=0)
    span = top - base
    height = span[2]
    if height <= 0:
        return False
    foot = span[0] * span[1]
    for i in range(len(lo)):
        t = size[i]
        if not (t[2] < 0.15 * height and t[0] * t[1] > 0.45 * foot):
            continue  # not a seat: thin, horizontal, most of the footprint
        seat_top = (hi[i, 2] - base[2]) / height
        if not 0.3 <= seat_top <= 0.7:
            continue
        backs = [j for j in range(len(lo)) if j != i
                 and lo[j, 2] >= hi[i, 2] - 0.05 * height and hi[j, 2] >= top[2] - 0.05 * height
                 and (size[j, 0] < 0.2 * span[0] or size[j, 1] < 0.2 * span[1])
                 and (size[j, 0] > 0.5 * span[0] or size[j, 1] > 0.5 * span[1])]
        under = [j for j in range(len(lo)) if j != i and hi[j, 2] <= hi[i, 2] + 0.05 * height
                 and lo[j, 2] <= base[2] + 0.05 * height]
        if backs and under and not any(lo[j, 2] > hi[i, 2] + 0.05 * height for j in range(len(lo))
                                       if j not in backs and j != i and size[j, 2] < 0.1 * height
                                       and size[j, 0] * size[j, 1] > 0.3 * foot):
            return True
    return False


def recognise(primitives) -> str | None:
    """'a chair' when the primitives have a chair's shape in some orientation, else None."""
    items = [p for p in primitives.items if p.kind != "handle"]
    if len(items) < 3:
        return None
    boxes = [primitives.box_mm(p) for p in items]
    lo = np.array([b[0] for b in boxes])
    hi = np.array([b[1] for b in boxes])
    for m in _orientations():
        a, b = lo @ m.T, hi @ m.T
        if _is_chair(np.minimum(a, b), np.maximum(a, b)):
            return "a chair"
    return None
