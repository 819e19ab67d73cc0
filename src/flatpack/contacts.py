"""Contacts (paper section 3.1): which primitives touch, and the readings of crossings.

Two primitives are in contact when their boxes overlap or lie within
``TOL.contact_gap_vox`` of each other and the region between them holds
filled voxels.  Shapes may overlap at corners and T-junctions; but when two
primitives cross right through each other (a shelf and a divider forming a +),
the model can be built either way, so two primitive graphs are made: one where
the first runs through and the second is cut in two, one the other way round.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np

from .constants import TOL
from .records import ContactGraphs, Primitive, PrimitiveGraph, Primitives

MAX_READINGS = 4


def _boxes(items):
    lo = np.array([p.lo for p in items], dtype=np.int64).reshape(-1, 3)
    hi = np.array([p.hi for p in items], dtype=np.int64).reshape(-1, 3)
    return lo, hi


def contact_pairs(prims: Primitives, items=None, gap: int = TOL.contact_gap_vox):
    """Sorted id pairs of primitives in contact (``touching``)."""
    items = list(prims.items if items is None else items)
    if len(items) < 2:
        return []
    filled = np.asarray(prims.grid.filled)
    lo, hi = _boxes(items)
    pairs = []
    for i, j in itertools.combinations(range(len(items)), 2):
        if touching(filled, lo[i], hi[i], lo[j], hi[j], gap):
            pa, pb = items[i].id, items[j].id
            pairs.append((min(pa, pb), max(pa, pb)))
    return sorted(pairs)


def touching(filled: np.ndarray, alo, ahi, blo, bhi, gap: int = TOL.contact_gap_vox) -> bool:
    """Are the voxel boxes a and b in contact?  The meeting region R is the intersection
    of the two boxes, each widened by ``gap``; they touch when both hold filled voxels
    inside R (so that a third primitive's voxels between them do not count)."""
    rlo = np.maximum(np.maximum(alo, blo) - gap, 0)
    rhi = np.minimum(np.minimum(ahi, bhi) + gap, filled.shape)
    if np.any(rhi <= rlo):
        return False
    for lo, hi in ((alo, ahi), (blo, bhi)):
        a = np.maximum(rlo, lo)
        b = np.minimum(rhi, hi)
        if np.any(b <= a) or not filled[tuple(slice(int(x), int(y)) for x, y in zip(a, b))].any():
            return False
    return True


def crossing(a: Primitive, b: Primitive) -> tuple[int, int] | None:
    """(axis along which a runs through b, axis along which b runs through a) or None.

    a crosses b when both extend beyond their common box on both sides, a along
    one of its long axes and b along one of its long axes.
    """
    lo = np.maximum(a.lo, b.lo)
    hi = np.minimum(a.hi, b.hi)
    if np.any(hi <= lo):
        return None
    def through(p):
        # past the common box by more than a voxel on both sides: a voxel of overhang is
        # a box grown into the face of the panel it stands against, not a crossing
        axes = []
        for ax in range(3):
            if p.lo[ax] < lo[ax] - 1 and p.hi[ax] > hi[ax] + 1:
                axes.append(ax)
        return axes
    ta, tb = through(a), through(b)
    # each runs through the other's thickness: a shelf ending in the back it stands
    # against (a T) does not cross it, though both run past their common box
    thin_a, thin_b = _thin_axes(a), _thin_axes(b)
    for x in ta:
        for y in tb:
            if x != y and x in thin_b and y in thin_a:
                return x, y
    return None


def flush_crossing(a: Primitive, b: Primitive) -> tuple[int, int, int] | None:
    """(axis along which a runs into b, axis along which b runs through a, b's face that a
    runs past: 0 its low face, 1 its high one) when b runs through a's thickness and a
    reaches right across b's, flush with b's other face, or None.  A top flush with the
    outer faces of a desk's sides and of the hutch sides standing on it: the voxels of
    the three run together and grow one side panel through the top's end."""
    lo = np.maximum(a.lo, b.lo)
    hi = np.minimum(a.hi, b.hi)
    if np.any(hi <= lo):
        return None
    thin_a, thin_b = _thin_axes(a), _thin_axes(b)
    if len(thin_a) != 1 or len(thin_b) != 1 or thin_a == thin_b:
        return None  # two panels at right angles: a leg through a top is crossing()'s
    (y,), (x,) = thin_a, thin_b
    # b runs through a's thickness (along one of b's long axes); a runs across b's
    # thickness (along one of its own), past one of b's faces and flush with the other
    if not (b.lo[y] < a.lo[y] - 1 and b.hi[y] > a.hi[y] + 1):
        return None
    if abs(a.lo[x] - b.lo[x]) <= 1 and a.hi[x] > b.hi[x] + 1:
        return x, y, 1
    if abs(a.hi[x] - b.hi[x]) <= 1 and a.lo[x] < b.lo[x] - 1:
        return x, y, 0
    return None


def _thin_axes(p: Primitive) -> tuple:
    """The thin axis of a panel, the two thin axes of a stick, none for a block."""
    size = np.subtract(p.hi, p.lo)
    order = [int(k) for k in np.argsort(size, kind="stable")]
    a, b, c = (int(size[k]) for k in order)
    if b >= 3 * a:
        return (order[0],)
    if c >= 3 * b:
        return tuple(order[:2])
    return ()


def split(p: Primitive, axis: int, lo: int, hi: int, next_id: int,
          lo_mm: float | None = None, hi_mm: float | None = None):
    """Cut primitive p along axis around [lo, hi): two pieces (the cut region is left out).

    ``lo_mm``/``hi_mm`` are the faces of the cutting piece in millimetres: a piece keeps
    the refined millimetre box of p (when it has one) except at the cut, so that the
    parser's geometry sees the two pieces, not two copies of the whole."""
    # each piece keeps its share of the filled voxels (by length along the cut), so that
    # a 24 mm stub cut off a divider counts as small, not as the whole divider
    length = max(1, p.hi[axis] - p.lo[axis])
    v1 = round(p.voxels * max(0, lo - p.lo[axis]) / length)
    v2 = round(p.voxels * max(0, p.hi[axis] - hi) / length)
    first = replace(p, hi=tuple(lo if k == axis else v for k, v in enumerate(p.hi)), voxels=v1)
    second = replace(p, id=next_id, lo=tuple(hi if k == axis else v for k, v in enumerate(p.lo)),
                     voxels=v2)
    if p.lo_mm is not None and lo_mm is not None and hi_mm is not None:
        first = replace(first, hi_mm=tuple(lo_mm if k == axis else v for k, v in enumerate(p.hi_mm)))
        second = replace(second, lo_mm=tuple(hi_mm if k == axis else v for k, v in enumerate(p.lo_mm)))
    return first, second


def contacts(prims: Primitives) -> ContactGraphs:
    items = [p for p in prims.items]
    crosses = []
    for a, b in itertools.combinations(items, 2):
        c = crossing(a, b)
        # a zero-thickness surface drawn across a solid part's face neither cuts it nor
        # is cut: they touch (psb m770's front band over its legs and pedestal side)
        if (c is not None and a.kind != "handle" and b.kind != "handle"
                and a.surface_only == b.surface_only):
            crosses.append((a, b, c))
    readings = []
    base = PrimitiveGraph(primitives=prims, contacts=tuple(contact_pairs(prims)), variant="")
    if not crosses:
        return ContactGraphs(graphs=(base,), crossings=())
    # Two readings per orientation pair, applied to all crossings at once: the
    # horizontal (or front-facing) pieces run through, or the others do.
    policies = [("first", "runs through"), ("second", "runs through")]
    for who, _ in policies[:MAX_READINGS]:
        pieces = {p.id: [p] for p in items}  # every piece of each original primitive
        next_id = max(pieces) + 1
        notes = []
        for a, b, (ax_a, ax_b) in crosses:
            keep, cut, ax = (a, b, ax_b) if _rank(a) >= _rank(b) else (b, a, ax_a)
            if who == "second":
                keep, cut = cut, keep
                ax = ax_a if cut is a else ax_b
            for i, piece in enumerate(pieces[cut.id]):
                if crossing(keep, piece) is None:
                    continue
                lo = max(keep.lo[ax], piece.lo[ax])
                hi = min(keep.hi[ax], piece.hi[ax])
                klo, khi = prims.box_mm(keep)
                p1, p2 = split(piece, ax, lo, hi, next_id, float(klo[ax]), float(khi[ax]))
                next_id += 1
                pieces[cut.id][i:i + 1] = [p1, p2]
                notes.append(f"P{cut.id} cut by P{keep.id}")
                break
        its = tuple(sorted((q for ps in pieces.values() for q in ps), key=lambda p: p.id))
        pr = replace(prims, items=its)
        readings.append(PrimitiveGraph(primitives=pr, contacts=tuple(contact_pairs(pr)),
                                       variant="; ".join(notes)))
    return ContactGraphs(graphs=tuple(readings),
                         crossings=tuple(sorted((min(a.id, b.id), max(a.id, b.id))
                                                for a, b, _ in crosses)))


def _rank(p: Primitive) -> int:
    """Which piece runs through in the first reading: horizontal panels, then fronts."""
    return {"h": 3, "disc": 3, "f": 2, "v": 1}.get(p.kind, 0)
