"""Lexical analysis (paper section 3.1): voxels to primitives.

The paper scans the voxels with a minimum shape per primitive type and expands
it until the maximum shape or the empty-voxel limit, larger pieces first.  We do
the same in three vectorised steps:

1. Seeds.  Every filled voxel is classified by the lengths of the runs of
   filled voxels through it along x, y and z: thin along one axis only is a
   panel voxel (h, v or f by the thin axis), thin along two is a stick voxel
   (leg or pole), thin along none is a junction (where panels meet) or a
   block.  The connected pieces of each class are the seeds: one per panel,
   leg or rail, found without any scanning order.
2. Expansion.  Each seed's box grows one voxel layer at a time on each of its
   six faces while the new layer is mostly filled (``LEX.layer_fill``) and the
   box stays within its maximum shape, so panels run through the junctions to
   their true ends.  Shapes may overlap at corners and T-junctions.
3. Selection.  Boxes are taken largest first; a box that adds too few new
   voxels is dropped, a pair of parallel faces of one hollow panel is merged.
   Round pieces are recognised from their cross-section (cylinders, discs).
   The remaining voxels become handles where they sit on a front, else noise.

Everything is in voxels, relative to the model: the lexer never needs the scale.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import replace
from functools import partial
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy import ndimage

from .constants import HOLDER_FILL, LEX, LOOSE_FILL, TOL
from .contacts import contact_pairs, crossing, flush_crossing, split, touching
from .groups import Groups
from .records import PANEL_KIND, Primitive, Primitives, VoxelGrid

log = logging.getLogger(__name__)

# voxel classes
EMPTY, PANEL_X, PANEL_Y, PANEL_Z, STICK_X, STICK_Y, STICK_Z, JUNCTION = range(8)


def filled_runs(filled: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """The filled voxels and, for each, the length of the run of filled voxels through it
    along x, y and z; only the filled voxels are visited.

    filled : (nx, ny, nz) bool with an empty margin (so no run wraps to the next line)
    returns (flat, runs, next_along): flat (n,) the voxels' C-order indices, sorted;
    runs (n, 3) int32; next_along[k] (m, 2) pairs of voxel rows (into flat) that are
    neighbours along axis k.
    """
    shape = filled.shape
    flat = np.flatnonzero(filled)
    coords = np.unravel_index(flat, shape)
    runs = np.empty((len(flat), 3), dtype=np.int32)
    pairs = []
    for axis in range(3):
        rest = [k for k in range(3) if k != axis]
        # the index with ``axis`` varying fastest: a line along the axis is consecutive
        key = (coords[rest[0]].astype(np.int64) * shape[rest[1]] + coords[rest[1]]) \
            * shape[axis] + coords[axis]
        order = np.argsort(key, kind="stable")
        ks = key[order]
        step = np.diff(ks) == 1
        run_id = np.concatenate(([0], np.cumsum(~step)))
        runs[order, axis] = np.bincount(run_id)[run_id]
        pairs.append(np.stack([order[:-1][step], order[1:][step]], axis=1))
    return flat, runs, pairs


class Integral:
    """Summed-volume table: filled voxels in any box in O(1), vectorised."""

    def __init__(self, mask: np.ndarray):
        s = np.zeros(tuple(d + 1 for d in mask.shape), dtype=np.int32)
        inner = s[1:, 1:, 1:]  # summed in place: no temporary grids
        np.cumsum(mask, axis=0, dtype=np.int32, out=inner)
        np.cumsum(inner, axis=1, out=inner)
        np.cumsum(inner, axis=2, out=inner)
        self.s = s
        self.shape = np.array(mask.shape)

    def count(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """lo, hi : (k, 3) int half-open boxes (clipped to the grid)."""
        lo = np.clip(lo, 0, self.shape)
        hi = np.clip(hi, 0, self.shape)
        hi = np.maximum(hi, lo)
        s = self.s
        x0, y0, z0 = lo.T
        x1, y1, z1 = hi.T
        return (s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
                + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0])


def classify_runs(runs: np.ndarray, panel_max_vox: int, stick_max_vox: int) -> np.ndarray:
    """Class of each filled voxel from its three run lengths (n, 3) (see module docstring)."""
    order = np.argsort(runs, axis=1, kind="stable")
    rs = np.take_along_axis(runs, order, axis=1)
    rmin, rmid, rmax = rs[:, 0], rs[:, 1], rs[:, 2]
    cls = np.full(len(runs), JUNCTION, dtype=np.uint8)
    panel = (rmin <= panel_max_vox) & (rmid >= 3 * rmin) & (rmid > panel_max_vox)
    stick = (~panel) & (rmid <= stick_max_vox) & (rmax >= 3 * rmid)
    cls[panel] = (PANEL_X + order[panel, 0]).astype(np.uint8)
    cls[stick] = (STICK_X + order[stick, 2]).astype(np.uint8)
    return cls


def _group_starts(keys: np.ndarray) -> np.ndarray:
    """Where each run of equal values starts in a sorted (or grouped) array."""
    return np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))


def seed_pieces(filled: np.ndarray, panel_max_vox: int, stick_max_vox: int,
                min_voxels: int) -> list[tuple[tuple, tuple, int]]:
    """(lo, hi, class) of every 6-connected piece of panel or stick voxels of one class
    with at least ``min_voxels`` voxels, by class and then in raster order of its first
    voxel (the order ``ndimage.label`` would give)."""
    flat, runs, pairs = filled_runs(filled)
    n = len(flat)
    if n == 0:
        return []
    cls = classify_runs(runs, panel_max_vox, stick_max_vox)
    label = _same_class_pieces(cls, np.concatenate(pairs), JUNCTION)
    keep = cls != JUNCTION
    if not keep.any():
        return []
    label, rows = label[keep], np.flatnonzero(keep)
    order = np.argsort(label, kind="stable")  # rows of a piece together, in raster order
    label, rows = label[order], rows[order]
    starts = _group_starts(label)
    sizes = np.diff(np.append(starts, len(label)))
    coords = np.stack(np.unravel_index(flat[rows], filled.shape), axis=1)
    lo = np.minimum.reduceat(coords, starts, axis=0)
    hi = np.maximum.reduceat(coords, starts, axis=0) + 1
    first = flat[rows[starts]]
    value = cls[rows[starts]]
    _main_layers(coords, np.repeat(np.arange(len(starts)), sizes), value, lo, hi)
    big = np.flatnonzero(sizes >= min_voxels)
    big = big[np.lexsort((first[big], value[big]))]
    return [(tuple(int(v) for v in lo[i]), tuple(int(v) for v in hi[i]), int(value[i]))
            for i in big]


@njit(cache=True, nogil=True)
def _same_class_pieces(cls, edges, junction):  # pragma: no cover
    """A label per voxel: voxels joined by ``edges`` (neighbour pairs) of one class other
    than ``junction`` share it (union-find; the labels' numbering means nothing)."""
    n = cls.shape[0]
    parent = np.arange(n)
    for e in range(edges.shape[0]):
        a, b = edges[e, 0], edges[e, 1]
        if cls[a] != cls[b] or cls[a] == junction:
            continue
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    for i in range(n):
        r = i
        while parent[r] != r:
            r = parent[r]
        parent[i] = r
    return parent


def _main_layers(coords: np.ndarray, piece: np.ndarray, value: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, share: float = LEX.seed_layer_share) -> None:
    """Narrow each seed box, across its thin axes (a panel's thickness, a stick's
    section), to the layers that hold at least ``share`` of its fullest layer's voxels.

    A piece of one class can reach past its body through a few voxels that happen to
    classify alike (where a plinth meets the bottom it stands under, the corner voxels
    are thin vertically too); its bounding box would then be several times too thick
    and grow into the neighbour.  A reach no longer than the body is left: it is the
    body's own edge (the frame under a thick top).  coords (n, 3) and piece (n,) give every voxel of
    every piece, value its class; lo, hi (pieces, 3) are narrowed in place."""
    thin = np.zeros((len(value), 3), dtype=bool)
    panel = value <= PANEL_Z
    thin[panel, (value[panel] - PANEL_X).astype(int)] = True
    stick = ~panel
    thin[stick] = True
    thin[stick, (value[stick] - STICK_X).astype(int)] = False
    span = int(coords.max()) + 1 if len(coords) else 1
    for k in range(3):
        rows = thin[piece, k]
        if not rows.any():
            continue
        key, count = np.unique(piece[rows].astype(np.int64) * span + coords[rows, k],
                               return_counts=True)
        pc, layer = key // span, key % span
        first = _group_starts(pc)
        fullest = np.maximum.reduceat(count, first)
        keep = count >= share * np.repeat(fullest, np.diff(np.append(first, len(pc))))
        kp, kl = pc[keep], layer[keep]
        starts = _group_starts(kp)
        ids = kp[starts]
        body_lo = np.minimum.reduceat(kl, starts)
        body_hi = np.maximum.reduceat(kl, starts) + 1
        # a reach no longer than the body is its own edge (the lip of a thick top)...
        far = (hi[ids, k] - lo[ids, k]) - (body_hi - body_lo) > (body_hi - body_lo)
        # ... when it runs round the panel's rim: a frame set in from the rim (aprons 90
        # mm in from a table top's edge, met by the top's voxels above their corners) is
        # parts of its own
        for j in np.flatnonzero(~far & panel[ids] & (hi[ids, k] - lo[ids, k] > body_hi - body_lo)):
            far[j] = not _reach_on_rim(coords[piece == ids[j]], k, body_lo[j], body_hi[j],
                                       lo[ids[j]], hi[ids[j]])
        lo[ids[far], k] = body_lo[far]
        hi[ids[far], k] = body_hi[far]


RIM_SHARE = 0.5  # a panel's reach past its body is its own edge when this share runs round its rim


def _reach_on_rim(coords: np.ndarray, k: int, body_lo: int, body_hi: int, lo, hi) -> bool:
    """Do a panel piece's voxels beyond its body layers (along its thin axis k) lie
    mostly round the rim of its box across its plane (within the body's thickness of
    the edge, at least 2 voxels)?"""
    out = coords[(coords[:, k] < body_lo) | (coords[:, k] >= body_hi)]
    if not len(out):
        return True
    margin = max(2, int(body_hi - body_lo))
    rim = np.zeros(len(out), dtype=bool)
    for a in range(3):
        if a != k:
            rim |= (out[:, a] < lo[a] + margin) | (out[:, a] >= hi[a] - margin)
    return bool(rim.mean() >= RIM_SHARE)


LOOSE_SHARE = 0.95  # a box holding another with this share of its voxels is a loose fit of it


def _loose_boxes(lo: np.ndarray, hi: np.ndarray, counts: np.ndarray,
                 seed_counts: np.ndarray) -> np.ndarray:
    """Grown boxes that are a front's grown box reaching further forward, holding nearly
    no more.

    A handle standing on a door grows, through the door behind it, into a box of the
    whole door and the handle's depth: a few voxels more than the door's own box, and
    so taken first, though it is the door's box made loose by a handle.  A box is loose
    when it is the box grown from a larger seed, a front-facing panel, with the same
    width and height, reaching out in front of it, and at most 1 - LOOSE_SHARE more
    voxels.  Loose boxes are taken after the others: the tight box wins, and the handle
    is left over as a handle.  (Only fronts: leg ends standing through a top are the
    legs', and the top's box may hold them.)"""
    n = len(lo)
    out = np.zeros(n, dtype=bool)
    if n < 2:
        return out
    size = hi - lo
    front = np.argmin(size, axis=1) == 1  # front-facing panels: thin along the depth
    for i in np.flatnonzero(counts > 0):
        same = np.all((lo[:, [0, 2]] == lo[i, [0, 2]]) & (hi[:, [0, 2]] == hi[i, [0, 2]]), axis=1)
        before = (lo[:, 1] > lo[i, 1]) & (hi[:, 1] == hi[i, 1])  # i reaches out in front
        out[i] = bool(np.any(front & same & before & (seed_counts > seed_counts[i])
                             & (counts >= LOOSE_SHARE * counts[i])))
    return out


def grow_boxes(integral: Integral, lo: np.ndarray, hi: np.ndarray, thin_axis: np.ndarray,
               thin_max: np.ndarray, layer_fill: float = LEX.layer_fill,
               max_iter: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Expand boxes layer by layer while each new layer is at least ``layer_fill`` filled.

    lo, hi : (k, 3) int; thin_axis : (k,) int (-1: none); thin_max : (k,) int, the
    largest size allowed along the thin axis.  Returns the grown (lo, hi).  Each box
    grows on its own (a compiled loop per box), its six faces in turn, until none moves;
    then a panel's box gives back the layers that the rest of its growth left thinly
    filled (``_settle``).
    """
    seed_lo = np.array(lo, dtype=np.int64)
    seed_hi = np.array(hi, dtype=np.int64)
    lo, hi = seed_lo.copy(), seed_hi.copy()
    _grow(integral.s, lo, hi, np.asarray(thin_axis, dtype=np.int64),
          np.asarray(thin_max, dtype=np.int64), float(layer_fill), int(max_iter))
    _settle(integral.s, lo, hi, seed_lo, seed_hi, np.asarray(thin_axis, dtype=np.int64),
            float(layer_fill))
    return lo, hi


@njit(cache=True, nogil=True)
def _layer_count(s, lo0, lo1, lo2, hi0, hi1, hi2):  # pragma: no cover
    """Filled voxels in the half-open box (summed-volume table s), clipped to the grid."""
    n0, n1, n2 = s.shape[0] - 1, s.shape[1] - 1, s.shape[2] - 1
    x0, y0, z0 = min(max(lo0, 0), n0), min(max(lo1, 0), n1), min(max(lo2, 0), n2)
    x1, y1, z1 = min(max(hi0, 0), n0), min(max(hi1, 0), n1), min(max(hi2, 0), n2)
    x1, y1, z1 = max(x1, x0), max(y1, y0), max(z1, z0)
    return (s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
            + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0])


@njit(cache=True, nogil=True)
def _slab(s, lo, hi, b, axis, l0, l1):  # pragma: no cover
    """(filled voxels, volume) of box b with its extent along ``axis`` set to l0..l1: the
    layer a face would take or give back."""
    x0, y0, z0 = lo[b, 0], lo[b, 1], lo[b, 2]
    x1, y1, z1 = hi[b, 0], hi[b, 1], hi[b, 2]
    if axis == 0:
        x0, x1 = l0, l1
    elif axis == 1:
        y0, y1 = l0, l1
    else:
        z0, z1 = l0, l1
    return _layer_count(s, x0, y0, z0, x1, y1, z1), (x1 - x0) * (y1 - y0) * (z1 - z0)


@njit(cache=True, nogil=True)
def _grow(s, lo, hi, thin_axis, thin_max, layer_fill, max_iter):  # pragma: no cover
    shape = (s.shape[0] - 1, s.shape[1] - 1, s.shape[2] - 1)
    for b in range(lo.shape[0]):
        for _ in range(max_iter):
            changed = False
            for axis in range(3):
                for side in range(2):
                    if side:
                        l0 = hi[b, axis]
                        inside = l0 + 1 <= shape[axis]
                    else:
                        l0 = lo[b, axis] - 1
                        inside = l0 >= 0
                    if not inside:
                        continue
                    cnt, area = _slab(s, lo, hi, b, axis, l0, l0 + 1)
                    if area <= 0 or cnt < layer_fill * area:
                        continue
                    if thin_axis[b] == axis and hi[b, axis] - lo[b, axis] >= thin_max[b]:
                        continue
                    changed = True
                    if side:
                        hi[b, axis] += 1
                    else:
                        lo[b, axis] -= 1
            if not changed:
                break


@njit(cache=True, nogil=True)
def _settle(s, lo, hi, seed_lo, seed_hi, thin_axis, layer_fill):  # pragma: no cover
    """Take back a panel's grown layers (never its seed's) that are not ``layer_fill``
    filled across the box as it ended, the emptiest face first.  Growth along one axis,
    then along another over the longer box, can take an L of two parts: a hutch's back
    grown down through the top's back edge into the back of the pedestal under it, then
    across the desk's whole width over that strip.  Emptiest first: a top grown out to
    its thin rim and then down through its aprons loses the aprons' layers, not its rim.
    Sticks are left to ``peel_borrowed_layers``."""
    for b in range(lo.shape[0]):
        if thin_axis[b] < 0:
            continue
        while True:
            worst, w_axis, w_side = layer_fill, -1, 0
            for axis in range(3):
                for side in range(2):
                    if side:
                        if hi[b, axis] <= seed_hi[b, axis]:
                            continue
                        l0 = hi[b, axis] - 1
                    else:
                        if lo[b, axis] >= seed_lo[b, axis]:
                            continue
                        l0 = lo[b, axis]
                    cnt, area = _slab(s, lo, hi, b, axis, l0, l0 + 1)
                    share = cnt / max(1, area)
                    if share < worst:
                        worst, w_axis, w_side = share, axis, side
            if w_axis < 0:
                break
            if w_side:
                hi[b, w_axis] -= 1
            else:
                lo[b, w_axis] += 1


PEELED_KINDS = ("leg", "pole")  # sticks: a panel's or block's layers are left as they are


def peel_borrowed_layers(items: list, filled: np.ndarray, integral: Integral,
                         layer_fill: float = LEX.layer_fill) -> list:
    """Take off a stick's outer layers that are another part's material, in two passes.

    1. A layer lying wholly inside a well-filled board (a panel filling at least
       LOOSE_FILL of its box), short of the board's outer layer on the stick's side, is
       the board's, however full: an apron's seed at a leg's top grows up through the
       tabletop above it (psb m918's aprons, 97 mm tall for 54).  The board's outer layer
       holds the stick's end too, and the face its box is refined onto.
    2. A stick loses the thinly filled layers along its length whose filled voxels all lie
       in other primitives' boxes (but a block's under HOLDER_FILL full: a lattice's
       sparse box holds nothing), but for a few at the face of a box it still touches
       without them (under LEX.seed_layer_share of the layer, as a seed's corner voxels).
       A seed where a rail runs into a leg's top spans both; grown down the leg (each
       layer of the leg filling enough of the wide box), the leg's box keeps the rail's
       width at its top, 40% deeper than the leg (psb m894, m923, m927; m918's aprons once
       out of the top).  A layer with voxels of its own (a tapered leg's outer layer near
       its wide end) stays, and so do a stick's ends: two rails meeting at a corner both
       hold it, and neither may give it up (psb m892's frame).

    No layer goes whose loss would leave a neighbour unjoined (``joined``).  Each stick
    sees the others as already peeled.
    """
    out = list(items)
    boards = [(np.array(q.lo), np.array(q.hi)) for q in out
              if q.kind in PANEL_KIND.values() and q.fill >= LOOSE_FILL]

    def in_board(i, axis, llo, lhi, nlo, nhi):
        # the board's outer layer on the stick's side is as much the stick's: a leg's top
        # layer holds the leg's end and the bottom's underside, the face the box is
        # refined onto
        step = np.eye(3, dtype=int)[axis]
        blo_in, bhi_in = (step, 0) if llo[axis] == nhi[axis] else (0, step)
        return any(np.all(blo + blo_in <= llo) and np.all(lhi <= bhi - bhi_in)
                   for blo, bhi in boards)

    def borrowed(i, axis, llo, lhi, nlo, nhi):
        if integral.count(llo[None], lhi[None])[0] >= layer_fill * np.prod(lhi - llo):
            return False
        sl = tuple(slice(int(a), int(b)) for a, b in zip(llo, lhi))
        others = [_in_line(q, out[i]) for j, q in enumerate(out)
                  if j != i and (q.kind != "block" or q.fill >= HOLDER_FILL)]
        own = np.asarray(filled[sl], dtype=bool) & ~_covered_by(llo, lhi, others)
        if not own.any():
            return True
        # a few voxels at the face of a box the stick still touches (a leg's top flaring
        # under the top) are that box's; a few that alone meet a box are a contact
        near = _covered_by(llo, lhi, [(lo - TOL.contact_gap_vox, hi + TOL.contact_gap_vox)
                                      for lo, hi in others
                                      if touching(filled, nlo, nhi, lo, hi)])
        return (own.sum() < LEX.seed_layer_share * np.prod(lhi - llo)
                and not (own & ~near).any())

    def joined(i, lo, hi, nlo, nhi, strict):
        """Does every box meeting lo..hi still meet nlo..nhi, or meet another box that does?
        A layer holding a leg's one meeting with the frame above it is not given up (psb
        m892: wire legs end at the frame's inner edge).  ``strict``: a support standing
        under the box or running up into it must also stay overlapped along as many
        axes, as a leg's top set into a rail's underside is not left standing beside it
        (m924, m926)."""
        boxes = [(q.lo, q.hi) for j, q in enumerate(out) if j != i]
        after = [b for b in boxes if _meet(nlo, nhi, *b)]
        for b in boxes:
            if not _meet(lo, hi, *b):
                continue
            if _meet(nlo, nhi, *b):
                if (strict and b[0][2] < lo[2] <= b[1][2]
                        and _overlap_axes(nlo, nhi, *b) < _overlap_axes(lo, hi, *b)):
                    return False
            elif not any(_meet(*b, *c) for c in after):
                return False
        return True

    for peel, sides_only in ((in_board, False), (borrowed, True)):
        for i, p in enumerate(out):
            if p.kind not in PEELED_KINDS:
                continue
            length = int(np.argmax(np.subtract(p.hi, p.lo)))
            axes = [k for k in range(3) if not sides_only or k != length]
            lo, hi = _peeled(i, np.array(p.lo), np.array(p.hi), peel,
                             partial(joined, strict=sides_only), axes)
            if tuple(lo) != tuple(p.lo) or tuple(hi) != tuple(p.hi):
                out[i] = _reboxed(p, filled, lo, hi, lo_mm=None, hi_mm=None)
    return out


def _meet(alo, ahi, blo, bhi) -> bool:
    """Do the voxel boxes a and b overlap or share a face, edge or corner?"""
    return bool(np.all(np.asarray(alo) <= bhi) and np.all(np.asarray(blo) <= ahi))


def _overlap_axes(alo, ahi, blo, bhi) -> int:
    """Along how many axes the voxel boxes a and b overlap."""
    return int(np.sum(np.minimum(ahi, bhi) - np.maximum(alo, blo) > 0))


def _in_line(q: Primitive, p: Primitive) -> tuple:
    """q's box, and for a stick touching p, on along its length through p's box: where a
    side rail butts into a front rail that runs on past it to the corner (psb m918), the
    corner's voxels are in line with both."""
    lo, hi = np.array(q.lo), np.array(q.hi)
    if q.kind not in PEELED_KINDS or not _meet(lo - 1, hi + 1, p.lo, p.hi):
        return lo, hi
    a = int(np.argmax(hi - lo))
    lo[a], hi[a] = min(lo[a], p.lo[a]), max(hi[a], p.hi[a])
    return lo, hi


def _peeled(i, lo, hi, peel, joined, axes) -> tuple[np.ndarray, np.ndarray]:
    """The box lo..hi without the outer layers across ``axes`` that ``peel(i, axis,
    layer_lo, layer_hi, new_lo, new_hi)`` takes and whose loss leaves the primitive
    ``joined(i, lo, hi, new_lo, new_hi)``, as long as any is taken (never thinner than
    one layer)."""
    changed = True
    while changed:
        changed = False
        for axis in axes:
            for side in (0, 1):
                if hi[axis] - lo[axis] <= 1:
                    continue
                nlo, nhi = lo.copy(), hi.copy()
                llo, lhi = lo.copy(), hi.copy()  # the layer: what the new box leaves out
                if side:
                    nhi[axis] -= 1
                    llo[axis] = nhi[axis]
                else:
                    nlo[axis] += 1
                    lhi[axis] = nlo[axis]
                if peel(i, axis, llo, lhi, nlo, nhi) and joined(i, lo, hi, nlo, nhi):
                    lo, hi = nlo, nhi
                    changed = True
    return lo, hi


def _covered_by(lo, hi, boxes) -> np.ndarray:
    """A mask over the box lo..hi (voxels) of the cells lying in any of ``boxes``
    ((lo, hi) pairs)."""
    lo, hi = np.asarray(lo), np.asarray(hi)
    out = np.zeros(tuple(int(v) for v in hi - lo), dtype=bool)
    for blo, bhi in boxes:
        a = np.maximum(blo, lo) - lo
        b = np.minimum(bhi, hi) - lo
        if np.all(b > a):
            out[tuple(slice(int(x), int(y)) for x, y in zip(a, b))] = True
    return out


def _box_overlap(alo, ahi, blo, bhi) -> int:
    d = np.minimum(ahi, bhi) - np.maximum(alo, blo)
    return int(np.prod(np.maximum(d, 0)))


def lex(grid: VoxelGrid, *, layer_fill: float = LEX.layer_fill, mesh=None) -> Primitives:
    """Primitives of the voxels; ``mesh`` (the PlacedMesh) lets seams split touching parts."""
    filled = np.asarray(grid.filled)
    dims = np.array(filled.shape) - 2  # without the margin
    big = int(dims.max())
    panel_max = max(2, int(round(0.1 * big)))
    stick_max = max(3, int(round(0.2 * big)))
    integral = Integral(filled)
    total = int(integral.s[-1, -1, -1])

    # 1. seeds
    min_seed = max(LEX.min_voxels, int(0.00002 * total))
    seeds = seed_pieces(filled, panel_max, stick_max, min_seed)  # (lo, hi, class)
    if not seeds:
        return Primitives(grid=grid, items=(), handle_voxels=total, filled_voxels=total,
                          notes=("no panel or stick found in the voxels",))
    lo = np.array([s[0] for s in seeds], dtype=np.int64)
    hi = np.array([s[1] for s in seeds], dtype=np.int64)
    vals = np.array([s[2] for s in seeds])
    thin_axis = np.where(vals <= PANEL_Z, vals - PANEL_X, -1)
    thick0 = np.where(thin_axis >= 0, (hi - lo)[np.arange(len(lo)), np.maximum(thin_axis, 0)], 0)
    thin_max = np.maximum(thick0 + 1, panel_max)

    # 2. expansion
    glo, ghi = grow_boxes(integral, lo, hi, thin_axis, thin_max, layer_fill)

    # 3. selection, largest first
    counts = integral.count(glo, ghi)
    loose = _loose_boxes(glo, ghi, counts, integral.count(lo, hi))
    order = sorted(range(len(seeds)), key=lambda i: (bool(loose[i]), -int(counts[i]),
                                                      tuple(glo[i]), int(vals[i])))
    claimed = np.zeros(filled.shape, dtype=bool)
    chosen = []
    for i in order:
        sl = tuple(slice(int(a), int(b)) for a, b in zip(glo[i], ghi[i]))
        box_filled = filled[sl]
        new = int((box_filled & ~claimed[sl]).sum())
        n_box = int(box_filled.sum())
        if n_box < LEX.min_voxels:
            continue
        if new < LEX.min_new_share * n_box:
            if thin_axis[i] >= 0:
                continue
            freed = free_stick(glo[i], ghi[i], chosen, filled)
            if freed is None:
                continue
            chosen, claimed = freed
        claimed[sl] |= box_filled
        chosen.append((glo[i].copy(), ghi[i].copy(), int(vals[i]), n_box))

    chosen = _merge_twins(chosen, filled, panel_max)
    chosen = merge_overlapping(chosen, integral)
    chosen = cut_coplanar_overlaps(chosen, filled)
    samples = _seam_points(mesh, grid.pitch_mm) if mesh is not None else None
    planes = FacePlanes(mesh) if mesh is not None else None
    chosen = trim_butt_ends(chosen, filled, grid, planes)
    items = []
    for pid, (blo, bhi, val, n_box) in enumerate(chosen, start=1):
        items.append(_make_primitive(pid, blo, bhi, val, n_box, grid, dims))
    if samples is not None:
        items = split_at_seams(items, grid, samples, planes=planes)
        items = join_stacked_panels(items, grid, samples, planes=planes)
        items = cut_at_crossings(items, grid, samples, planes=planes)
    items, n_joined = join_top_boards(items)
    items, handles, absorbed, noise = _leftovers(filled, items)
    items, handles = gather_bar_handles(items, handles)
    items += [_make_handle(len(items) + 1 + j, h, grid) for j, h in enumerate(handles)]
    items = [replace(p, id=i) for i, p in enumerate(items, start=1)]
    items, props = drop_separate_objects(items, grid)
    items, n_inside = drop_contained(items, filled)
    items = [replace(p, id=i) for i, p in enumerate(items, start=1)]
    items = peel_borrowed_layers(items, filled, integral, layer_fill)
    items = [_shrink_to_voxels(p, filled, grid, dims) for p in items]
    if planes is not None:
        items = [_thin_board(refine_box(p, grid, planes), grid, planes) for p in items]
        items, n_framed = join_framed_panels(items, grid)
        items = [replace(p, id=i) for i, p in enumerate(items, start=1)]
    else:
        n_framed = 0
    items = [shape_segments(p, filled) for p in items]
    handle_vox = sum(h[2] for h in handles)
    notes = []
    if n_joined:
        notes.append(f"{n_joined} boards of the top joined into one panel")
    if absorbed:
        notes.append(f"{absorbed} left-over voxels joined the primitive they sit on")
    if n_framed:
        notes.append(f"{n_framed} stile(s), rail(s) and panel(s) of framed fronts joined into "
                     "their fronts")
    if n_inside:
        notes.append(f"{n_inside} primitive(s) lying wholly inside others were dropped")
    if noise:
        notes.append(f"{noise} left-over voxels belong to no part and were dropped")
    if props:
        notes.append(f"{props[0]} primitive(s) in {props[1]} group(s) touching nothing of the "
                     f"piece ({props[2]:.1%} of the voxels: an object set in or beside it) "
                     "were left out")
    return Primitives(grid=grid, items=tuple(items), handle_voxels=handle_vox,
                      filled_voxels=total, notes=tuple(notes))


SHAPED_KINDS = ("leg", "pole", "block")  # sticks and chunks; panels become sheet parts
SHAPED_FILL = 0.8  # a box filled less than this may be a turned, splayed or bent piece
SEGMENT_GAIN = 0.8  # segments are kept when they hold at most this share of the box
MAX_SEGMENTS = 16  # slabs across a piece
MAX_BOXES = 4 * MAX_SEGMENTS  # for one piece (a box shell cut twice): a shape, not its voxels
MIN_COVERED = 64  # voxels of a box worth cutting into slabs


# a post is solid: every cross-section of its box at least this filled.  The corner where
# a cabinet side's and its back's edges meet, which a foot's stick grows up, fills 0.7
POST_FILL = 0.9


def free_stick(lo: np.ndarray, hi: np.ndarray, chosen: list, filled: np.ndarray):
    """The boxes ``chosen`` so far cut back to let through the stick lo..hi they swallowed,
    and the filled voxels they claim then, or None.  Panels grown over a thin post they are let into (a pedestal's back frame and
    sides in its corner posts' middles: psb m770) take the post's voxels first, being
    larger, and the post would be dropped as adding nothing new.  A panel the stick lies
    along the edge of (across the panel's plane) ends at the stick's face instead, when:

    - the stick runs on past all those panels along its length, further than it is thick
      (down to the floor).  A stile of a framed panel ends with it; a tray's rim runs
      from one half of the tray into the other; a hutch's post only into the boards it is
      let into;
    - the stick then adds its share of new voxels.

    A board the stick only pokes into (for no more than it is thick: a top, a shelf), or
    that passes behind it, is left as it is; a stick that is no solid post (POST_FILL)
    is not let through."""
    length = int(np.argmax(hi - lo))
    thick = int(np.max(np.delete(hi - lo, length)))
    box = filled[tuple(slice(int(x), int(y)) for x, y in zip(lo, hi))]
    if box.mean(axis=tuple(k for k in range(3) if k != length)).min() < POST_FILL:
        return None  # no post: the corner where a side's and a back's edges meet
    out = list(chosen)
    for k, (blo, bhi, val, _n) in enumerate(chosen):
        if _box_overlap(lo, hi, blo, bhi) <= 0 or val > PANEL_Z:
            continue
        if min(hi[length], bhi[length]) - max(lo[length], blo[length]) <= thick:
            continue  # the stick's end let into a board (a top, a shelf): the board's
        t = val - PANEL_X
        a = 3 - length - t
        if t == length or 3 * (hi[a] - lo[a]) > bhi[a] - blo[a]:
            continue  # not lying along the panel's edge
        nlo, nhi = blo.copy(), bhi.copy()
        if hi[a] >= bhi[a] - 1 and lo[a] > blo[a]:
            nhi[a] = lo[a]
        elif lo[a] <= blo[a] + 1 and hi[a] < bhi[a]:
            nlo[a] = hi[a]
        else:
            continue  # a board passing behind the stick keeps its voxels
        sl = tuple(slice(int(x), int(y)) for x, y in zip(nlo, nhi))
        out[k] = (nlo, nhi, val, int(filled[sl].sum()))
    carved = [c for o, c in zip(out, chosen) if o is not c]
    if not carved:
        return None
    if not (lo[length] < min(c[0][length] for c in carved) - thick
            or hi[length] > max(c[1][length] for c in carved) + thick):
        return None  # the stick ends within the boards: a stile of a framed panel
    claimed = _claimed(out, filled)
    sl = tuple(slice(int(x), int(y)) for x, y in zip(lo, hi))
    if int((filled[sl] & ~claimed[sl]).sum()) < LEX.min_new_share * int(filled[sl].sum()):
        return None
    return out, claimed


def _claimed(chosen: list, filled: np.ndarray) -> np.ndarray:
    """The filled voxels inside any of the ``chosen`` boxes."""
    mask = np.zeros(filled.shape, dtype=bool)
    for blo, bhi, _val, _n in chosen:
        mask[tuple(slice(int(x), int(y)) for x, y in zip(blo, bhi))] = True
    return mask & filled


def _slab_boxes(sub: np.ndarray, axis: int) -> list[tuple[list, list]]:
    """Tight boxes of the filled voxels of ``sub`` in at most MAX_SEGMENTS slabs across
    ``axis``, one per connected piece of a slab's section (offsets inside ``sub``)."""
    n = sub.shape[axis]
    step = -(-n // MAX_SEGMENTS)
    moved = np.moveaxis(sub, axis, 0)
    slabs = -(-n // step)
    pad = np.zeros((slabs * step,) + moved.shape[1:], dtype=bool)
    pad[:n] = moved
    sections = pad.reshape((slabs, step) + moved.shape[1:]).any(axis=1)
    plane = np.zeros((3, 3, 3), dtype=bool)
    plane[1] = True  # pieces connect within a section, never from one slab to the next
    labels, _ = ndimage.label(sections, structure=plane)
    other = [k for k in range(3) if k != axis]
    out: list[tuple[list, list]] = []
    for ss, rs, cs in ndimage.find_objects(labels):
        lo, hi = [0, 0, 0], [0, 0, 0]
        lo[axis], hi[axis] = ss.start * step, min(n, ss.stop * step)
        lo[other[0]], hi[other[0]] = rs.start, rs.stop
        lo[other[1]], hi[other[1]] = cs.start, cs.stop
        out.append((lo, hi))
    return out


def _volume(boxes) -> float:
    """The summed volume of (lo, hi) boxes."""
    return float(sum(np.prod(np.subtract(hi, lo)) for lo, hi in boxes))


class _Runs:
    """Boxes laid down in order along ``axis``; one that abuts the last with the same
    extents across the axis grows it instead of adding a box."""

    def __init__(self, axis: int):
        self.axis, self.boxes, self._last = axis, [], {}
        self._other = [k for k in range(3) if k != axis]

    def add(self, lo: list, hi: list) -> None:
        key = tuple((lo[k], hi[k]) for k in self._other)
        j = self._last.get(key)
        if j is not None and self.boxes[j][1][self.axis] == lo[self.axis]:
            self.boxes[j][1][self.axis] = hi[self.axis]
            return
        self._last[key] = len(self.boxes)
        self.boxes.append((list(lo), list(hi)))


def _refined(crop: np.ndarray, slabs: list, axis: int, depth: int) -> list | None:
    """The slab boxes of ``crop`` each covered again ``depth`` levels down, or None when
    that takes over MAX_BOXES boxes."""
    if depth <= 0:
        return None
    runs = _Runs(axis)
    for b_lo, b_hi in slabs:
        part = crop[tuple(slice(a, b) for a, b in zip(b_lo, b_hi))]
        for r_lo, r_hi in _cover(part, depth, axis):
            runs.add([r + b for r, b in zip(r_lo, b_lo)], [r + b for r, b in zip(r_hi, b_lo)])
        if len(runs.boxes) > MAX_BOXES:
            return None
    return runs.boxes


def _cover(sub: np.ndarray, depth: int, skip: int = -1) -> list[tuple[list, list]]:
    """Boxes covering the filled voxels of ``sub`` with the least volume found in at
    most MAX_BOXES boxes: its tight box, or the slab boxes across one axis (not
    ``skip``), each covered again ``depth - 1`` levels down while still sparse (offsets
    inside ``sub``).  Slabbing twice follows what one pass cannot: a sparse piece joined
    across every slab by one full layer (the underside of the top a leg's box reaches
    into), or an X of two frames whose every level is one piece."""
    tight = _filled_box(sub, (0, 0, 0), sub.shape)
    if tight is None:
        return []
    lo, hi = [int(v) for v in tight[0]], [int(v) for v in tight[1]]
    n_filled = tight[2]
    crop = sub[tuple(slice(a, b) for a, b in zip(lo, hi))]
    best = [(list(lo), list(hi))]
    best_vol = float(crop.size)
    if depth <= 0 or crop.size < MIN_COVERED or n_filled >= SHAPED_FILL * crop.size:
        return best
    for axis in range(3):
        if crop.shape[axis] < 3 or axis == skip:
            continue
        slabs = _slab_boxes(crop, axis)
        if len(slabs) < 2:
            continue
        slabs.sort(key=lambda b: b[0][axis])
        plain = _Runs(axis)
        for b_lo, b_hi in slabs:
            plain.add(b_lo, b_hi)
        plain_vol = _volume(plain.boxes)
        # slab boxes already mostly full leave a second pass little to gain
        again = depth > 1 and plain_vol * SHAPED_FILL > n_filled
        for boxes in ((_refined(crop, slabs, axis, depth - 1) if again else None), plain.boxes):
            if boxes is None:
                continue
            vol = _volume(boxes)
            if vol < best_vol and len(boxes) <= MAX_BOXES:
                best = [([a + o for a, o in zip(b_lo, lo)], [b + o for b, o in zip(b_hi, lo)])
                        for b_lo, b_hi in boxes]
                best_vol = vol
    return best


SEGMENT_DEPTH = 2  # slab passes: one follows a turned or splayed leg, two a jointed frame


def shape_segments(p: Primitive, filled: np.ndarray) -> Primitive:
    """Give a sparsely filled stick or block the tight boxes of its voxels in slabs.

    A turned leg narrows between its bulges, a splayed leg runs across its box on the
    slant, a bent leg turns inside it: the box is mostly air and its faces lie far from
    the surface.  Slabs across the axis that makes their boxes smallest follow the
    piece (see ``_cover``); they are kept when they hold at most SEGMENT_GAIN of the box.
    """
    if p.kind not in SHAPED_KINDS or p.fill >= SHAPED_FILL:
        return p
    sub = filled[tuple(slice(a, b) for a, b in zip(p.lo, p.hi))]
    if not sub.any():
        return p
    boxes = _cover(sub, SEGMENT_DEPTH)
    if len(boxes) < 2 or _volume(boxes) > SEGMENT_GAIN * float(sub.size):
        return p
    base = np.asarray(p.lo)
    segs = tuple((tuple(int(v) for v in base + lo), tuple(int(v) for v in base + hi))
                 for lo, hi in boxes)
    return replace(p, segments=segs)


CONTAINED_SHARE = 0.98  # a primitive with this share of its voxels in other boxes adds nothing


def drop_contained(items: list, filled: np.ndarray, share: float = CONTAINED_SHARE):
    """Drop primitives whose voxels lie inside the boxes of the others.

    A mesh often draws a front strip or a crossing block as its own faces over a panel
    that is already whole (a shelf's front edge, a divider's front where the shelves
    cross it): the strip becomes a token that explains no voxel the panels do not, and
    a part the grammar has no place for.  Smallest first, so that of two boxes that
    hold each other the larger stays; handles are kept (a handle recessed in a door is
    still hardware).  Only boxes at least HOLDER_FILL full hold anything: a sparse box
    is a poor token, and the pieces inside it may be the real parts.  Discs and
    cylinders hold only what their round shape holds, so they hold nothing here.
    Returns (items kept, how many were dropped)."""
    kept = list(items)
    for p in sorted(items, key=lambda q: (q.voxels, q.id)):
        if p.kind == "handle":
            continue
        sl = tuple(slice(a, b) for a, b in zip(p.lo, p.hi))
        mine = np.asarray(filled[sl], dtype=bool)
        n = int(mine.sum())
        if not n:
            continue
        held = _covered_by(p.lo, p.hi, [(q.lo, q.hi) for q in kept if q is not p
                                        and q.shape not in ("disc", "cylinder")
                                        and q.fill >= HOLDER_FILL])
        if int((mine & held).sum()) >= share * n:
            kept.remove(p)
    return kept, len(items) - len(kept)


FRAME_SHARE = 0.35  # a stile or rail is at most this share of its front's width or height
FRAME_COVER = 0.9  # the frame and its panels fill at least this share of the front's rectangle
FRAME_DEPTH = 3.0  # a frame member is at most this many times as thick as the panel it holds
RECESS_MM = 1.0  # a panel set back at least this far behind its frame's face is framed


def _mm(p: Primitive) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(p.lo_mm, dtype=float), np.asarray(p.hi_mm, dtype=float)


def _covered_share(rects: list, lo: np.ndarray, hi: np.ndarray) -> float:
    """The share of the rectangle lo..hi (2D) that the rectangles (lo, hi) cover."""
    xs = np.unique(np.clip([lo[0], hi[0], *[r[0][0] for r in rects], *[r[1][0] for r in rects]],
                           lo[0], hi[0]))
    ys = np.unique(np.clip([lo[1], hi[1], *[r[0][1] for r in rects], *[r[1][1] for r in rects]],
                           lo[1], hi[1]))
    cx, cy = 0.5 * (xs[:-1] + xs[1:]), 0.5 * (ys[:-1] + ys[1:])
    covered = np.zeros((len(cx), len(cy)), dtype=bool)
    for rlo, rhi in rects:
        covered |= (((cx > rlo[0]) & (cx < rhi[0]))[:, None]
                    & ((cy > rlo[1]) & (cy < rhi[1]))[None, :])
    area = np.outer(np.diff(xs), np.diff(ys))
    return float(area[covered].sum() / max(float(np.prod(hi - lo)), 1e-9))


def _framed_group(p: Primitive, items: list, pitch: float, solid=None):
    """The frame around panel ``p`` and everything it frames: (the pieces, the front's
    rectangle (lo, hi in mm), the cuts of stiles running on past it), or None.

    A frame-and-panel front (a Shaker or HEMNES door or drawer front, a glazed door, a framed
    side) is drawn as its stiles, rails and panels.  ``p`` (thin axis t) is framed when
    pieces of its layer border it on all four sides (on three, where it reaches as far as
    the stiles on the fourth: its box grew over a rail there), they and what lies between
    them fill a rectangle (FRAME_COVER), each border is a narrow flat strip of it
    (FRAME_SHARE, no thicker than it is wide), and ``p`` is set back from every border's
    face on one side or the other (RECESS_MM): a flush panel between flush pieces is a front
    among fronts (a sideboard's drawers between its doors).  Boxes are the refined ones (mm).

    A rail the lexer gave to the board the front rests on (the bottom rail of a hutch's
    doors, in one with the hutch's shelf behind them) leaves a gap between the panel and
    the stiles' level ends: with ``solid`` (the filled share of a box in mm) the gap counts
    as that rail when it is solid across the panel's width in the frame's layer."""
    t = p.axis
    u, w = (a for a in range(3) if a != t)
    plo, phi = _mm(p)
    thick = max(phi[t] - plo[t], pitch)

    def layer(q) -> bool:
        qlo, qhi = _mm(q)
        return (qhi[t] >= plo[t] - pitch and qlo[t] <= phi[t] + pitch
                and qhi[t] - qlo[t] <= FRAME_DEPTH * thick)

    pool = [q for q in items if q is not p and q.shape == "box" and q.lo_mm is not None
            and q.kind not in ("handle", "wheel", "disc") and layer(q)]
    ring: dict = {}
    for q in pool:
        qlo, qhi = _mm(q)
        for a, b in ((u, w), (w, u)):
            along = min(qhi[b], phi[b]) - max(qlo[b], plo[b])
            if along < 0.5 * (phi[b] - plo[b]):
                continue
            if abs(qhi[a] - plo[a]) <= pitch and qlo[a] < plo[a]:
                ring.setdefault((a, 0), []).append(q)
            elif abs(qlo[a] - phi[a]) <= pitch and qhi[a] > phi[a]:
                ring.setdefault((a, 1), []).append(q)
    missing = [(a, e) for a in (u, w) for e in (0, 1) if (a, e) not in ring]
    if len(missing) > 1:
        return None
    rlo, rhi = plo.copy(), phi.copy()
    absorbed = []  # the rectangle of a rail another part took, (lo, hi) across u, w
    if missing:
        # a rail the panel's box grew over (its middle layer is the panel's): the panel
        # reaches the frame's edge there, as far as the stiles on either side of it
        (a, e), = missing
        b = w if a == u else u
        stiles = ring[(b, 0)] + ring[(b, 1)]
        ends = [(_mm(q)[1][a] if e else _mm(q)[0][a]) for q in stiles]
        edge = phi[a] if e else plo[a]
        if any(abs(x - edge) > pitch for x in ends):
            end = max(ends) if e else min(ends)
            if solid is None or any(abs(x - end) > pitch for x in ends):
                return None
            blo, bhi = plo.copy(), phi.copy()
            blo[a], bhi[a] = (phi[a], end) if e else (end, plo[a])
            # in the layer of the rail opposite (rails may be thinner than stiles)
            like = ring.get((a, 1 - e), stiles)
            blo[t] = min(_mm(q)[0][t] for q in like)
            bhi[t] = max(_mm(q)[1][t] for q in like)
            if (bhi[a] - blo[a] > FRAME_SHARE * (max(end, phi[a]) - min(end, plo[a]))
                    or solid(blo, bhi) < FRAME_COVER):
                return None
            if e:
                rhi[a] = end
            else:
                rlo[a] = end
            absorbed.append((blo[[u, w]], bhi[[u, w]]))
    # a stile two fronts share (the meeting stiles of a pair of doors, drawn as one piece)
    # has another panel of this one's layer against its far edge: this front takes the
    # half on its side, up to the stile's middle
    shared: dict = {}
    for (a, e), side in ring.items():
        b = w if a == u else u
        for q in side:
            qlo, qhi = _mm(q)
            far = qlo[a] if e == 0 else qhi[a]
            for r in pool:
                if r is q or r.kind != p.kind:
                    continue
                rlo_, rhi_ = _mm(r)
                near = rhi_[a] if e == 0 else rlo_[a]
                along = min(rhi_[b], phi[b]) - max(rlo_[b], plo[b])
                # r is a panel set back behind q as p is (q's twin stile is no panel)
                if (abs(near - far) <= pitch and along >= 0.5 * (phi[b] - plo[b])
                        and abs(rlo_[t] - plo[t]) <= pitch and abs(rhi_[t] - phi[t]) <= pitch
                        and (rlo_[t] - qlo[t] >= RECESS_MM or qhi[t] - rhi_[t] >= RECESS_MM)):
                    shared[id(q)] = 0.5 * (qlo[a] + qhi[a])
                    break
    # the front's rectangle: out to the borders' outer edges (a shared stile's middle),
    # the panel's edge where it is its own border
    for (a, e), side in ring.items():
        if e:
            rhi[a] = max(shared.get(id(q), _mm(q)[1][a]) for q in side)
        else:
            rlo[a] = min(shared.get(id(q), _mm(q)[0][a]) for q in side)
    frame = list({id(q): q for side in ring.values() for q in side}.values())
    for (a, end), side in ring.items():
        border = plo[a] - rlo[a] if end == 0 else rhi[a] - phi[a]
        depth = max(_mm(q)[1][t] - _mm(q)[0][t] for q in side)
        # a stile or rail is a flat strip, wider than it is thick: a deep narrow piece
        # round a panel is an apron or a carcass wall, not a frame
        if border > FRAME_SHARE * (rhi[a] - rlo[a]) or depth > border + pitch:
            return None
    # a stile running on past the front (into the next front's frame, across a gap finer
    # than a voxel) is cut at the front's edge: the rest is the next front's
    cuts = []
    for q in frame:
        qlo, qhi = _mm(q)
        for c in (u, w):
            for e, past in ((0, rlo[c] - qlo[c]), (1, qhi[c] - rhi[c])):
                if past > pitch:
                    if (c, e) in ring and q in ring[(c, e)] and id(q) not in shared:
                        return None  # a border running on outwards: not this front's
                    cuts.append((q, c, e, float(rhi[c] if e else rlo[c])))
    cut_ids = {id(q) for q, *_ in cuts}
    group = [p] + [q for q in pool if id(q) in cut_ids or all(
        _mm(q)[0][c] >= rlo[c] - pitch and _mm(q)[1][c] <= rhi[c] + pitch for c in (u, w))]
    rects = [(np.maximum(_mm(q)[0][[u, w]], rlo[[u, w]]), np.minimum(_mm(q)[1][[u, w]], rhi[[u, w]]))
             for q in group] + absorbed
    if _covered_share(rects, rlo[[u, w]], rhi[[u, w]]) < FRAME_COVER:
        return None
    # every border stands proud of the panel on a face: a front flush with what lies
    # beside it is a front among fronts, however its neighbours stand out elsewhere (a
    # sideboard's middle door between the other two, over the plinth set back under them)
    if any(plo[t] - _mm(q)[0][t] < RECESS_MM and _mm(q)[1][t] - phi[t] < RECESS_MM
           for q in frame):
        return None
    return group, (rlo, rhi), cuts


def _cut_to_fronts(q: Primitive, fronts: list, grid: VoxelGrid, filled) -> Primitive:
    """q cut back to the face of the framed fronts it grew into.  Their stiles and rails
    were too narrow for ``trim_butt_ends`` to take as panels, so a side or a top behind an
    overlay frame grew on through them.  q is cut when its end lies inside the fronts'
    layer and they cover at least half of that end; a part beside an inset front, or
    running on past the fronts, keeps its length."""
    pitch = grid.pitch_mm
    qlo, qhi = _mm(q)
    if q.kind not in PANEL_KIND.values():
        return q
    for f in fronts:
        t = f.axis
        flo, fhi = _mm(f)
        if q.axis == t:
            continue
        o = [k for k in range(3) if k != t]
        if flo[t] - pitch <= qlo[t] < fhi[t] - 0.5 * pitch and qhi[t] > fhi[t] + pitch:
            end, face = 0, fhi[t]
        elif flo[t] + 0.5 * pitch < qhi[t] <= fhi[t] + pitch and qlo[t] < flo[t] - pitch:
            end, face = 1, flo[t]
        else:
            continue
        layer = [g for g in fronts if g.axis == t and abs(_mm(g)[0][t] - flo[t]) <= pitch
                 and abs(_mm(g)[1][t] - fhi[t]) <= pitch]
        rects = [(_mm(g)[0][o], _mm(g)[1][o]) for g in layer]
        if _covered_share(rects, qlo[o], qhi[o]) < 0.5:
            continue
        return _beyond_cut(q, t, 1 - end, face, grid, filled, keep_layer=True)
    return q


def _beyond_cut(q: Primitive, c: int, e: int, at: float, grid: VoxelGrid, filled,
                keep_layer: bool = False) -> Primitive:
    """The part of q past ``at`` (mm) along axis c, on its high side (e = 1) or low side.
    Its voxel box ends at the voxel boundary nearest ``at``, or, with ``keep_layer``, keeps
    the voxel layer ``at`` lies in."""
    lo, hi = list(q.lo), list(q.hi)
    lo_mm, hi_mm = list(q.lo_mm), list(q.hi_mm)
    x = (at - grid.origin_mm[c]) / grid.pitch_mm
    if e:
        lo[c] = int(np.floor(x + 1e-6)) if keep_layer else int(np.rint(x))
        lo_mm[c] = at
    else:
        hi[c] = int(np.ceil(x - 1e-6)) if keep_layer else int(np.rint(x))
        hi_mm[c] = at
    return _reboxed(q, filled, lo, hi, lo_mm=tuple(lo_mm), hi_mm=tuple(hi_mm))


def _voxel_box(grid: VoxelGrid, lo_mm, hi_mm) -> tuple[np.ndarray, np.ndarray]:
    """The voxel box (lo, hi indices, half-open) nearest a box in mm."""
    return (np.rint((np.asarray(lo_mm) - grid.origin_mm) / grid.pitch_mm).astype(int),
            np.rint((np.asarray(hi_mm) - grid.origin_mm) / grid.pitch_mm).astype(int))


def _bordered_all_round(i: int, lo: np.ndarray, hi: np.ndarray, ok: np.ndarray, t: int,
                        pitch: float) -> bool:
    """Whether box i (mm, thin axis t) has a piece of its layer along three or four of its
    edges: ``_framed_group``'s first test, over all boxes at once (most panels fail it)."""
    plo, phi = lo[i], hi[i]
    thick = max(phi[t] - plo[t], pitch)
    layer = (ok & (hi[:, t] >= plo[t] - pitch) & (lo[:, t] <= phi[t] + pitch)
             & (hi[:, t] - lo[:, t] <= FRAME_DEPTH * thick))
    layer[i] = False
    u, w = (a for a in range(3) if a != t)
    sides = 0
    for a, b in ((u, w), (w, u)):
        along = np.minimum(hi[:, b], phi[b]) - np.maximum(lo[:, b], plo[b])
        near = layer & (along >= 0.5 * (phi[b] - plo[b]))
        sides += bool((near & (np.abs(hi[:, a] - plo[a]) <= pitch) & (lo[:, a] < plo[a])).any())
        sides += bool((near & (np.abs(lo[:, a] - phi[a]) <= pitch) & (hi[:, a] > phi[a])).any())
    return sides >= 3


def join_framed_panels(items: list, grid: VoxelGrid) -> tuple[list, int]:
    """Each frame-and-panel front or side as one panel: its stiles, rails and panels
    (``_framed_group``) become one box as thick as the frame, of the panels' kind, and the
    parts that grew into it are cut back to its face (``_cut_to_fronts``).  The kit makes
    it of one sheet, as a flat-pack maker would.  Needs the boxes refined onto the mesh
    (the recess is finer than a voxel).  Returns (items, pieces joined away)."""
    filled = np.asarray(grid.filled)

    def solid(lo_mm, hi_mm) -> float:
        lo, hi = _voxel_box(grid, lo_mm, hi_mm)  # the voxels whose centres lie in the box
        lo, hi = np.clip(lo, 0, filled.shape), np.clip(np.maximum(hi, lo + 1), 0, filled.shape)
        box = filled[tuple(slice(a, b) for a, b in zip(lo, hi))]
        return float(box.mean()) if box.size else 0.0

    out = list(items)
    fronts: list = []
    joined = 0
    changed = True
    while changed:
        changed = False
        usable = [q.shape == "box" and q.lo_mm is not None
                  and q.kind not in ("handle", "wheel", "disc") for q in out]
        box_lo = np.array([q.lo_mm if u else (0.0, 0.0, 0.0) for q, u in zip(out, usable)], float)
        box_hi = np.array([q.hi_mm if u else (0.0, 0.0, 0.0) for q, u in zip(out, usable)], float)
        ok = np.array(usable, dtype=bool)
        index = {id(q): i for i, q in enumerate(out)}
        for p in sorted(out, key=lambda q: (-q.voxels, q.id)):
            if p.kind not in PANEL_KIND.values() or p.shape != "box" or p.lo_mm is None:
                continue
            if not _bordered_all_round(index[id(p)], box_lo, box_hi, ok, p.axis, grid.pitch_mm):
                continue
            got = _framed_group(p, out, grid.pitch_mm, solid)
            if got is None:
                continue
            group, (rlo, rhi), cuts = got
            t = p.axis
            lo_mm, hi_mm = rlo.copy(), rhi.copy()
            lo_mm[t] = min(q.lo_mm[t] for q in group)
            hi_mm[t] = max(q.hi_mm[t] for q in group)
            lo, hi = _voxel_box(grid, lo_mm, hi_mm)
            lo[t] = min(q.lo[t] for q in group)
            hi[t] = max(q.hi[t] for q in group)
            one = _reboxed(p, filled, lo, hi, kind=PANEL_KIND[t], surface_only=False,
                           lo_mm=tuple(float(v) for v in lo_mm),
                           hi_mm=tuple(float(v) for v in hi_mm), segments=())
            rest = [_beyond_cut(q, c, e, at, grid, filled) for q, c, e, at in cuts]
            gone = {id(q) for q in group}
            out = [one if q is p else q for q in out if q is p or id(q) not in gone] + rest
            fronts.append(one)
            joined += len(group) - 1 - len(rest)
            changed = True
            break
    if fronts:
        mine = {id(f) for f in fronts}
        out = [q if id(q) in mine else _cut_to_fronts(q, fronts, grid, filled) for q in out]
    return out, joined


def drop_separate_objects(items: list, grid: VoxelGrid, share: float = 0.02):
    """Primitives that touch nothing of the piece (a vase or a box of books standing in a
    shelf, a lamp on a desk, drawn floating a little above it): groups of primitives in
    contact with each other only, together under ``share`` of the filled voxels, while
    the largest group holds more than half.  Returns (items kept, (primitives dropped,
    groups, their share of the voxels)) or (items, None)."""
    if len(items) < 2:
        return items, None
    prims = Primitives(grid=grid, items=tuple(items), handle_voxels=0, filled_voxels=0)
    groups = Groups(p.id for p in items)
    find = groups.find
    for a, b in contact_pairs(prims):
        groups.join(a, b)
    size: dict = {}
    for p in items:
        size[find(p.id)] = size.get(find(p.id), 0) + p.voxels
    total = sum(size.values())
    main = max(size, key=lambda k: (size[k], -k))
    if len(size) < 2 or size[main] <= 0.5 * total:
        return items, None
    small = {k for k, v in size.items() if k != main and v < share * total}
    if not small or sum(size[k] for k in small) >= share * total:
        return items, None
    kept = [p for p in items if find(p.id) not in small]
    gone = len(items) - len(kept)
    return kept, (gone, len(small), sum(size[k] for k in small) / max(total, 1))


def merge_pairs(items: list, merged) -> list:
    """Merge pairs until none is left: ``merged(a, b, current)`` is the one item the two
    make, or None (``current``: the items as they are now).  The first pair found merges
    first, and the search starts again."""
    out = list(items)
    changed = True
    while changed:
        changed = False
        for i in range(len(out)):
            for k in range(i + 1, len(out)):
                m = merged(out[i], out[k], out)
                if m is not None:
                    out[i] = m
                    del out[k]
                    changed = True
                    break
            if changed:
                break
    return out


def join_top_boards(items: list) -> tuple[list, int]:
    """The top of a piece modelled as several boards (a framed or lipped table top, breadboard
    ends, a top of tiles) is one panel: horizontal panels at the very top of the piece, of
    one thickness, lying edge to edge along a common side are joined, until no two are.
    Panels lower down (shelves, a bottom) are left as they are.  Returns (items, joins)."""
    if not items:
        return items, 0
    top = max(p.hi[2] for p in items)

    def joinable(a, b):
        if a.kind != "h" or b.kind != "h" or a.shape != "box" or b.shape != "box":
            return None
        if a.hi[2] < top - 1 or b.hi[2] < top - 1 or abs(a.lo[2] - b.lo[2]) > 1 \
                or abs(a.hi[2] - b.hi[2]) > 1:
            return None
        for u, w in ((0, 1), (1, 0)):
            if abs(a.lo[w] - b.lo[w]) > 1 or abs(a.hi[w] - b.hi[w]) > 1:
                continue
            if abs(a.hi[u] - b.lo[u]) <= 1 or abs(b.hi[u] - a.lo[u]) <= 1:
                return u
        return None

    joins = [0]

    def merged(a, b, _current):
        if joinable(a, b) is None:
            return None
        lo = tuple(min(x, y) for x, y in zip(a.lo, b.lo))
        hi = tuple(max(x, y) for x, y in zip(a.hi, b.hi))
        vox = a.voxels + b.voxels
        vol = float(np.prod(np.subtract(hi, lo)))
        joins[0] += 1
        return replace(a, lo=lo, hi=hi, voxels=vox, fill=round(vox / max(vol, 1.0), 4),
                       surface_only=a.surface_only and b.surface_only)

    out = merge_pairs(items, merged)
    return out, joins[0]


def _seam_points(mesh, pitch: float):
    """Points sampled on the mesh faces that are perpendicular to an axis, per axis:
    {axis: (points (k, 3), area per point (k,))}.  A fixed barycentric lattice, so
    the result is the same every run."""
    v = np.asarray(mesh.vertices_mm)
    tri = v[np.asarray(mesh.faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1) / 2
    out = {}
    for u in range(3):
        sel = (area > 0) & (np.abs(n[:, u]) > 0.95 * 2 * np.maximum(area, 1e-300))
        if not sel.any():
            continue
        t = tri[sel]
        a = area[sel]
        pts, wts = [], []
        for k in np.unique(np.clip(np.ceil(np.sqrt(a / (0.25 * pitch * pitch))), 1, 40).astype(int)):
            grp = np.ceil(np.sqrt(a / (0.25 * pitch * pitch))).clip(1, 40).astype(int) == k
            i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
            keep = i + j < k
            b1 = (i[keep] + 1 / 3) / k
            b2 = (j[keep] + 1 / 3) / k
            tg = t[grp]
            p = (tg[:, None, 0] + b1[None, :, None] * (tg[:, None, 1] - tg[:, None, 0])
                 + b2[None, :, None] * (tg[:, None, 2] - tg[:, None, 0]))
            pts.append(p.reshape(-1, 3))
            wts.append(np.repeat(a[grp] / len(b1), len(b1)))
        out[u] = (np.concatenate(pts), np.concatenate(wts))
    return out


@njit(cache=True, nogil=True)
def _clip_area(tris, t, lo, hi, pts, nxt_pts) -> float:  # pragma: no cover
    """Area of the 2D triangle ``tris[t]`` clipped to the rectangle [lo, hi]
    (Sutherland-Hodgman: four half-planes leave at most seven corners); ``pts`` and
    ``nxt_pts`` (8, 2) are scratch."""
    n = 3
    for v in range(3):
        pts[v, 0], pts[v, 1] = tris[t, v, 0], tris[t, v, 1]
    for axis in range(2):
        for side in range(2):
            bound = lo[axis] if side == 0 else hi[axis]
            m = 0
            for i in range(n):
                j = (i + 1) % n
                cur, nxt = pts[i, axis], pts[j, axis]
                cin = cur >= bound if side == 0 else cur <= bound
                nin = nxt >= bound if side == 0 else nxt <= bound
                if cin:
                    nxt_pts[m, 0], nxt_pts[m, 1] = pts[i, 0], pts[i, 1]
                    m += 1
                if cin != nin:
                    f = (bound - cur) / (nxt - cur)
                    nxt_pts[m, 0] = pts[i, 0] + f * (pts[j, 0] - pts[i, 0])
                    nxt_pts[m, 1] = pts[i, 1] + f * (pts[j, 1] - pts[i, 1])
                    m += 1
            n = m
            pts[:n] = nxt_pts[:n]
            if n < 3:
                return 0.0
    acc = 0.0
    for i in range(n):
        j = (i + 1) % n
        acc += pts[i, 0] * pts[j, 1] - pts[i, 1] * pts[j, 0]
    return 0.5 * abs(acc)


@njit(cache=True, nogil=True)
def _rows_over(c_sorted, order, bmin_s, bmax_s, i0, i1, face, window, lo, hi,
               cap):  # pragma: no cover
    """The triangles of sorted rows i0..i1 within ``window`` of ``face`` whose boxes
    overlap the rectangle [lo, hi], in the mesh's order (at most ``cap``)."""
    ids = np.empty(i1 - i0, dtype=np.int64)
    m = 0
    for j in range(i0, i1):
        if (abs(c_sorted[j] - face) <= window and bmax_s[j, 0] > lo[0] and bmax_s[j, 1] > lo[1]
                and bmin_s[j, 0] < hi[0] and bmin_s[j, 1] < hi[1]):
            ids[m] = order[j]
            m += 1
    return np.sort(ids[:m])[:cap]


@njit(cache=True, nogil=True)
def _plane_hits(ids, corners, bmin, bmax, area, lo, hi, grow):  # pragma: no cover
    """Of the triangles ``ids`` (see ``_rows_over``): their areas clipped to the
    rectangle [lo, hi], and whether each lies wholly inside it grown by ``grow``."""
    a = np.empty(len(ids))
    inner = np.empty(len(ids), dtype=np.bool_)
    pts = np.empty((8, 2))
    nxt_pts = np.empty((8, 2))
    for r in range(len(ids)):
        i = ids[r]
        whole = (bmin[i, 0] >= lo[0] and bmin[i, 1] >= lo[1]
                 and bmax[i, 0] <= hi[0] and bmax[i, 1] <= hi[1])
        a[r] = area[i]
        if a[r] > 1.0 and not whole:  # a triangle wholly inside needs no clipping
            a[r] = _clip_area(corners, i, lo, hi, pts, nxt_pts)
        inner[r] = (bmin[i, 0] >= lo[0] - grow and bmin[i, 1] >= lo[1] - grow
                    and bmax[i, 0] <= hi[0] + grow and bmax[i, 1] <= hi[1] + grow)
    return a, inner


class _Facing(NamedTuple):
    """The mesh's triangles square to one axis and facing one way."""

    c: np.ndarray  # (n,) plane coordinate
    corners: np.ndarray  # (n, 3, 2) corners across the axis
    bmin: np.ndarray  # (n, 2) their box
    bmax: np.ndarray
    area: np.ndarray  # (n,)
    order: np.ndarray  # indices sorting c
    c_sorted: np.ndarray
    bmin_sorted: np.ndarray  # bmin and bmax in the order of c_sorted
    bmax_sorted: np.ndarray


class FacePlanes:
    """The mesh's axis-aligned triangles by axis and facing (``by[(axis, sign)]``)."""

    def __init__(self, mesh):
        v = np.asarray(mesh.vertices_mm)
        tri = v[np.asarray(mesh.faces)]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1)
        self.by = {}
        self.refined: dict = {}  # refine_box's answers, by voxel box and grid
        for k in range(3):
            o = [j for j in range(3) if j != k]
            for sign in (1, -1):
                sel = (norm > 0) & (sign * n[:, k] > 0.95 * norm)
                t = tri[sel]
                c = t[:, :, k].mean(axis=1)
                order = np.argsort(c, kind="stable")
                bmin, bmax = t[:, :, o].min(axis=1), t[:, :, o].max(axis=1)
                self.by[(k, sign)] = _Facing(c, t[:, :, o], bmin, bmax, norm[sel] / 2, order,
                                             c[order], bmin[order], bmax[order])

    def rows_over(self, k, sign, face, window, lo2, hi2, cap: int) -> np.ndarray:
        """The triangles facing ``sign`` along axis k within ``window`` of the plane
        ``face`` whose boxes overlap the rectangle lo2..hi2, in the mesh's order (at most
        ``cap``): found in the sorted plane coordinates."""
        f = self.by[(k, sign)]
        i0 = int(np.searchsorted(f.c_sorted, face - window, side="left"))
        i1 = int(np.searchsorted(f.c_sorted, face + window, side="right"))
        if i1 <= i0:
            return np.empty(0, dtype=np.int64)
        return _rows_over(f.c_sorted, f.order, f.bmin_sorted, f.bmax_sorted, i0, i1,
                          float(face), float(window), np.asarray(lo2, dtype=np.float64),
                          np.asarray(hi2, dtype=np.float64), cap)

    def area_by_plane(self, k, sign, face, window, lo2, hi2, own: dict | None = None) -> dict:
        """Area of the triangles on each plane near ``face`` clipped to the rectangle
        lo2..hi2; ``own`` (when given) gets, per plane, the area of the triangles lying
        wholly inside the rectangle grown by ``window`` (a part's own face, not one of a
        larger part running on past it)."""
        f = self.by[(k, sign)]
        lo2, hi2 = np.asarray(lo2, dtype=np.float64), np.asarray(hi2, dtype=np.float64)
        idx = self.rows_over(k, sign, face, window, lo2, hi2, 2000)
        if not len(idx):
            return {}
        a, inner = _plane_hits(idx, f.corners, f.bmin, f.bmax, f.area, lo2, hi2, float(window))
        out: dict = {}
        for ci, ai, ii in zip(f.c[idx].tolist(), a.tolist(), inner.tolist()):
            if ai > 0:
                key = round(ci * 4) / 4
                out[key] = out.get(key, 0.0) + ai
                if own is not None and ii:
                    own[key] = own.get(key, 0.0) + ai
        return out


def refine_box(p: Primitive, grid: VoxelGrid, planes: FacePlanes, window: float = 1.5) -> Primitive:
    """Move each face of a primitive's box onto the mesh plane it stands for.

    A voxel box is off by up to a voxel; the mesh's axis-aligned faces are exact.
    For each face, the plane facing the same way with the most area over the box's
    footprint, within ``window`` voxels inside the face or half a voxel outside it,
    wins.  A face with no such plane keeps its voxel position.  Many downloaded meshes
    are wound inside out, part by part: where the planes facing the wrong way find both
    faces of an axis and those facing the right way do not, they are taken.
    """
    loose = p.fill < LOOSE_FILL
    key = (tuple(p.lo), tuple(p.hi), window, grid.pitch_mm, tuple(grid.origin_mm.tolist()), loose)
    if key not in planes.refined:  # the box alone decides: the lexer asks again and again
        planes.refined[key] = _refined_faces(p, grid, planes, window, deep=loose)
    lo_mm, hi_mm = planes.refined[key]
    return replace(p, lo_mm=lo_mm, hi_mm=hi_mm)


def _thin_board(p: Primitive, grid: VoxelGrid, planes: FacePlanes, share: float = 0.5) -> Primitive:
    """A panel one voxel thick is a surface in the voxels; the mesh may show a board, its
    two faces a millimetre or more apart and facing away from each other (a 3 mm back
    drawn as a box), which keeps its thickness and both faces."""
    if not p.surface_only or p.kind not in PANEL_KIND.values() or p.lo_mm is None:
        return p
    t = p.axis
    lo, hi = np.array(p.lo_mm), np.array(p.hi_mm)
    if hi[t] - lo[t] < 1.0:
        return p
    a, b = _inset(lo, hi, grid.pitch_mm, skip=t)
    for pair in ((-1, 1), (1, -1)):  # or wound inside out
        if _facing(planes, t, (lo[t], hi[t]), pair, a, b, grid.pitch_mm, share):
            return replace(p, surface_only=False)
    return p


def _refined_faces(p: Primitive, grid: VoxelGrid, planes: FacePlanes, window: float,
                   deep: bool = False):
    """refine_box's faces (lo_mm, hi_mm) of a primitive's voxel box; ``deep``: a loose box
    (filling under LOOSE_FILL of it) may have its face further in (_axis_planes)."""
    pitch = grid.pitch_mm
    lo = grid.to_mm(p.lo)
    hi = grid.to_mm(p.hi)
    new_lo, new_hi, moved = _refine_faces(lo, hi, lambda k: _across(grid, p, k), planes, pitch,
                                          window, deep)
    if moved.any():
        # again over the footprint the faces found: the voxel box overhangs the part by up
        # to a voxel, so over it a neighbour's broad face (a top over a side's end) carries
        # more area than the part's own end face, which a tie would have let win
        first_lo, first_hi = new_lo, new_hi
        new_lo, new_hi, moved = _refine_faces(
            lo, hi, lambda k: _footprint(first_lo, first_hi, k, pitch), planes, pitch, window,
            deep)
    _refine_edges(new_lo, new_hi, moved, planes, pitch)
    return tuple(float(v) for v in new_lo), tuple(float(v) for v in new_hi)


def _refine_faces(lo, hi, footprint, planes: FacePlanes, pitch: float, window: float,
                  deep: bool = False):
    """refine_box's faces: (new lo, new hi, which faces moved), each axis's planes
    looked up over ``footprint(k)``."""
    new_lo, new_hi = lo.copy(), hi.copy()
    moved = np.zeros((3, 2), dtype=bool)
    for k in range(3):
        lo2, hi2 = footprint(k)
        got = _axis_planes(planes, k, lo[k], hi[k], lo2, hi2, pitch, window, 1)
        if got[0] is None or got[1] is None:
            flipped = _axis_planes(planes, k, lo[k], hi[k], lo2, hi2, pitch, window, -1)
            if flipped[0] is not None and flipped[1] is not None:
                got = flipped
            elif deep and (got[0] is None) != (got[1] is None):
                got = _axis_planes(planes, k, lo[k], hi[k], lo2, hi2, pitch, window, 1, deep=True)
        for high, plane in enumerate(got):
            if plane is None:
                continue
            if high:
                new_hi[k] = plane
            else:
                new_lo[k] = plane
            moved[k, high] = True
        if new_hi[k] < new_lo[k]:
            new_lo[k], new_hi[k] = lo[k], hi[k]
            moved[k] = False
    return new_lo, new_hi, moved


OWN_TIE = 0.75  # planes within this share of the best footprint area are alike (a round end: pi/4)


def _axis_planes(planes: FacePlanes, k: int, lo_k: float, hi_k: float, lo2, hi2, pitch: float,
                 window: float, outward: int, deep: bool = False) -> list:
    """The planes of a box's low and high faces across axis k (None where there is no
    such plane); ``outward`` -1 looks for planes wound inside out.  ``deep`` looks a voxel
    further in still, for a plane carrying half the footprint: a loose box whose face
    stands off its part by more than two voxels (a vase or a lamp on a tabletop, lexed
    into its box: psb m910's top read 32 mm thick, its face 18 mm above the model's)."""
    foot = float(np.prod(hi2 - lo2))
    out: list = [None, None]
    for high in (False, True):
        face = hi_k if high else lo_k
        found = {}
        # look in the box's outer voxel layers first, then deeper: a part that grew
        # through a small gap into its neighbour has its own face further inside
        reaches = [(window, 0.2), (window + 1.0, 0.2)] + ([(window + 2.0, 0.5)] if deep else [])
        for reach, share in reaches:
            own: dict = {}
            cand = planes.area_by_plane(k, outward * (1 if high else -1), face, reach * pitch,
                                        lo2, hi2, own)
            # the part's own face lies in the box's outermost voxel layer: a plane more
            # than half a voxel outside the box is the face of a part in front of it
            # (a door over a side's front edge), not this part's; and a plane must
            # carry a good share of the footprint, not a stray sliver
            found = {c: a for c, a in cand.items()
                     if (c <= face + 0.5 * pitch if high else c >= face - 0.5 * pitch)
                     and a >= share * foot}
            if found:
                break
        if found:
            # of planes carrying about as much of the footprint, the part's own face (its
            # triangles end within the footprint) beats the face of a larger part running
            # on past it (a side's outer face beyond the end of the bottom between the
            # sides), then the nearer
            best = max(found.values())
            out[int(high)] = max(found.items(), key=lambda kv: (
                kv[1] >= OWN_TIE * best, own.get(kv[0], 0.0) >= 0.5 * kv[1], kv[1],
                -abs(kv[0] - face)))[0]
    return out


def _refine_edges(lo, hi, moved, planes: FacePlanes, pitch: float) -> None:
    """Place the edges of a panel that has no edge faces (a surface-only quad, or a
    panel whose edge faces are missing) where its broad faces end.

    The triangles lying in the panel's broad planes, over its footprint, end at the
    panel's true edges.  An edge moves only when those triangles end within the box's
    outer voxel layers; triangles running on past the box belong to a coplanar neighbour
    as well, and then the edge keeps its voxel position.  ``lo``/``hi`` change in place.
    """
    t = int(np.argmin(hi - lo))
    o = [j for j in range(3) if j != t]
    for sign in (1, -1):
        f = planes.by[(t, sign)]
        c, bmin, bmax, area = f.c, f.bmin, f.bmax, f.area
        sel = ((c >= lo[t] - 0.5 * pitch) & (c <= hi[t] + 0.5 * pitch)
               & np.all(bmax > lo[o], axis=1) & np.all(bmin < hi[o], axis=1))
        if not sel.any():
            continue
        foot = float(np.prod(hi[o] - lo[o]))
        if float(area[sel].sum()) < 0.5 * foot:
            continue  # not this panel's own face
        for j, u in enumerate(o):
            elo, ehi = float(bmin[sel, j].min()), float(bmax[sel, j].max())
            if not moved[u, 0] and lo[u] - 0.5 * pitch <= elo <= lo[u] + 1.5 * pitch:
                lo[u] = elo
                moved[u, 0] = True
            if not moved[u, 1] and hi[u] - 1.5 * pitch <= ehi <= hi[u] + 0.5 * pitch:
                hi[u] = ehi
                moved[u, 1] = True


def _best_seam(samples, lo, hi, t, others, pitch: float, slack: float, share: float,
               axes=(0, 1, 2), across_thin: bool = False, slab=None):
    """The strongest seam across a panel box (mm) of thin axis ``t``, cut across one of
    ``axes`` (and across ``t`` itself when ``across_thin``): (score, axis, position), or
    None.  Faces of the ``others`` boxes grown into it are no seams.  ``slab`` (lo, hi
    in mm along ``t``: the panel's own faces) keeps a seam across the panel inside its
    real thickness: a shelf ending against a 3 mm back lies in the back's voxel layer,
    but its faces stop at the back's face."""
    best = None
    for u, (pts, wts) in samples.items():
        if (u == t and not across_thin) or u not in axes:
            continue
        w = [k for k in range(3) if k != u]
        cross = float(np.prod([hi[k] - lo[k] for k in w]))
        if cross <= 0:
            continue
        inside = np.all((pts >= lo - 0.3 * pitch) & (pts <= hi + 0.3 * pitch), axis=1)
        if slab is not None and u != t:
            inside &= (pts[:, t] >= slab[0]) & (pts[:, t] <= slab[1])
        idx = np.flatnonzero(inside)
        sub = pts[idx]
        for olo, ohi in others:  # faces of another part (grown into this box) are not seams
            if len(sub) == 0:
                break
            if np.any(olo - slack > hi + 0.3 * pitch) or np.any(ohi + slack < lo - 0.3 * pitch):
                continue  # a part that does not reach this box
            keep = ~np.all((sub >= olo - slack) & (sub <= ohi + slack), axis=1)
            idx, sub = idx[keep], sub[keep]
        if len(idx) == 0:
            continue
        pos = sub[:, u]
        bins = np.round((pos - lo[u]) / (0.5 * pitch)).astype(int)
        rel = bins - bins.min()
        w_in = wts[idx]
        raw = np.bincount(rel, weights=w_in)
        # a window of three bins (1.5 voxels): the end faces of two parts with a gap
        # between them (two doors hung 2 to 5 mm apart) are one seam
        pad = np.concatenate([raw, [0.0, 0.0]])
        sums = raw + pad[1:len(raw) + 1] + pad[2:len(raw) + 2]
        for off in np.argsort(-sums, kind="stable"):
            if sums[off] < share * cross:
                break
            # the seam's place: the mean of the faces in the window, so that the voxel
            # holding a gap goes to the part filling most of it
            win = (rel >= off) & (rel <= off + 2)
            x = float(np.average(pos[win], weights=w_in[win]))
            # the panel's own ends (across the thickness, its own broad faces, which
            # lie within a voxel of the box: a panel on a block may be under two thick)
            end = 1.25 * pitch if u == t else 2.5 * pitch
            if x - lo[u] < end or hi[u] - x < end:
                continue
            score = sums[off] / cross
            if best is None or score > best[0]:
                best = (score, u, x)
            break
    return best


# a panel box this many voxels thick or more may be two parts stacked flat, fused by the
# voxels (a bottom on a solid plinth block): a seam across its thickness splits it
THICK_SEAM_VOX = 5
PANEL_LAYER_VOX = 4  # the thickest layer that is a panel lying on the block (3 + a voxel of rounding)


def split_at_seams(items: list, grid: VoxelGrid, samples, share: float = 0.6,
                   planes=None) -> list:
    """Split a panel where the mesh has an internal seam: the end faces of two parts that
    touch edge to edge (two doors side by side, a door above a drawer front) lie in one
    plane right across the panel.  Voxels cannot see such a seam; the mesh's faces can.
    The panel is cut at its strongest seam, then each piece is searched again (a
    guillotine split), so that a seam between two doors does not cut the drawers below.
    """
    pitch = grid.pitch_mm
    filled = np.asarray(grid.filled)
    slack = (0.25 if planes is not None else 0.5) * pitch  # boxes on the mesh's planes are exact

    def split(lo_v, hi_v, t, depth, others, only_thin=False, slab=None):
        lo, hi = grid.to_mm(lo_v), grid.to_mm(hi_v)
        thick = hi_v[t] - lo_v[t] >= THICK_SEAM_VOX
        seam = (_best_seam(samples, lo, hi, t, others, pitch, slack, share, across_thin=thick,
                           axes=(t,) if only_thin else (0, 1, 2), slab=slab)
                if depth < 8 else None)
        if seam is None:
            return [(lo_v, hi_v)]
        _, u, x = seam
        c = int(round((x - grid.origin_mm[u]) / pitch))
        a_hi = list(hi_v)
        a_hi[u] = c
        b_lo = list(lo_v)
        b_lo[u] = c
        if u == t and not _layers_differ(filled, (list(lo_v), a_hi), (b_lo, list(hi_v)), t):
            return [(lo_v, hi_v)]
        out = []
        for plo, phi in ((list(lo_v), a_hi), (b_lo, list(hi_v))):
            if u == t:  # two layers: each is whole (the faces of the parts standing on
                out.append((plo, phi))  # a bottom, let into it, are no seams in it)
            elif phi[u] - plo[u] >= 2:  # thinner is the gap between two fronts
                out += split(plo, phi, t, depth + 1, others, slab=slab)
        return out

    out = []
    mm = {id(q): _mm_box(q, grid, planes) for q in items
          if q.kind in ("h", "v", "f", "leg", "pole")}
    for p in items:
        if p.kind in ("h", "v", "f"):
            t = p.axis
        elif p.kind in ("pole", "block") and p.shape == "box":
            # a panel fused with the block under it may be classed a stick or a block, a
            # flat one (a square leg is no such thing): only a seam across its thinnest
            # axis can part them
            size = np.subtract(p.hi, p.lo)
            t = int(np.argmin(size))
            thin, mid = np.sort(size)[:2]
            if thin < THICK_SEAM_VOX or mid < 2 * thin:
                out.append(p)
                continue
        else:
            out.append(p)
            continue
        boxes = [mm[id(q)] for q in items if q is not p and id(q) in mm]
        slab = None
        if planes is not None and p.kind in ("h", "v", "f"):
            # the panel's own faces, when the mesh has both: a seam lies between them
            own = _axis_planes(planes, t, *grid.to_mm(p.lo)[[t]], *grid.to_mm(p.hi)[[t]],
                               *_across(grid, p, t), pitch, 1.5, 1)
            if own[0] is not None and own[1] is not None and own[0] <= own[1]:
                slab = (own[0] - 0.05 * pitch, own[1] + 0.05 * pitch)
        pieces = split(list(p.lo), list(p.hi), t, 0, boxes, only_thin=p.kind not in ("h", "v", "f"),
                       slab=slab)
        if len(pieces) == 1:
            out.append(p)
            continue
        others = [q for q in items if q is not p]
        keep = []
        for plo, phi in pieces:
            vol = max(1, int(np.prod(np.subtract(phi, plo))))
            # (each box may fall a voxel short of its part's faces: two voxels between them)
            inside = max((_box_overlap(np.array(plo), np.array(phi), np.array(q.lo) - 2,
                                       np.array(q.hi) + 2) for q in others), default=0)
            if inside < 0.8 * vol:  # a piece that is only the overlap with a neighbour goes
                keep.append((plo, phi))
        for plo, phi in keep or pieces:
            if phi[t] - plo[t] < p.hi[t] - p.lo[t]:
                out.append(_layer_piece(p, filled, plo, phi, grid))
            else:
                out.append(_reboxed(p, filled, plo, phi))
    return out


def _footprint(lo, hi, k: int, pitch: float):
    """The footprint of a box (mm) across axis k, a quarter voxel in from its edges, as
    refine_box takes it."""
    o = [j for j in range(3) if j != k]
    lo, hi = np.asarray(lo)[o], np.asarray(hi)[o]
    lo2, hi2 = lo + 0.25 * pitch, hi - 0.25 * pitch
    return (lo2, hi2) if np.all(hi2 > lo2) else (lo, hi)  # a sliver: its whole footprint


def _across(grid: VoxelGrid, p: Primitive, k: int):
    """The footprint of a primitive's voxel box across axis k (see _footprint)."""
    return _footprint(grid.to_mm(p.lo), grid.to_mm(p.hi), k, grid.pitch_mm)


def _layers_differ(filled: np.ndarray, a, b, t: int, by: int = 3) -> bool:
    """Are two layers of a box (lo, hi in voxels, stacked along t) a panel on a block:
    footprints that differ by ``by`` voxels or more at some edge, the wider layer panel
    thin, the narrower one thicker than it?  A bottom over a recessed plinth
    block is; a thick top modelled as two slabs (one part to a workshop) is not, nor a
    top with a raised field or bevel on its face."""
    boxes = [_filled_box(filled, lo, hi) for lo, hi in (a, b)]
    if any(bx is None for bx in boxes):
        return False
    (alo, ahi, _), (blo, bhi, _) = boxes
    if not any(abs(int(alo[k]) - int(blo[k])) >= by or abs(int(ahi[k]) - int(bhi[k])) >= by
               for k in range(3) if k != t):
        return False
    foot = [float(np.prod([hi[k] - lo[k] for k in range(3) if k != t])) for lo, hi, _ in boxes]
    small = int(np.argmin(foot))
    (small_lo, small_hi, _), (big_lo, big_hi, _) = boxes[small], boxes[1 - small]
    # the wider layer a panel (a thick top over a recessed apron box stays one part: the
    # legs run up through both), the narrower one a block thicker than it, no raised field
    # or bevel on its face
    big_t, small_t = int(big_hi[t] - big_lo[t]), int(small_hi[t] - small_lo[t])
    return big_t <= PANEL_LAYER_VOX and small_t > max(1, big_t)


def _filled_box(filled: np.ndarray, lo, hi):
    """The box of the filled voxels inside lo..hi (voxels) and their count, or None."""
    idx = np.argwhere(filled[tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))])
    if len(idx) == 0:
        return None
    return np.asarray(lo) + idx.min(axis=0), np.asarray(lo) + idx.max(axis=0) + 1, len(idx)


def _layer_piece(p: Primitive, filled: np.ndarray, lo, hi, grid: VoxelGrid) -> Primitive:
    """One layer of a thick box cut across its thickness: its filled voxels' own box,
    classified afresh (the slab of a plinth block under a bottom is no panel's half)."""
    box = _filled_box(filled, lo, hi)
    if box is None:
        return _reboxed(p, filled, lo, hi)
    return _make_primitive(p.id, box[0], box[1], 0, box[2], grid, None)


def join_stacked_panels(items: list, grid: VoxelGrid, samples, planes=None,
                        share: float = 0.6) -> list:
    """One panel that box growth left in two: where a coplanar neighbour ends (a door
    standing open in the plane of a side, a front flush with a side), the layers of the
    plane are only partly filled, growth stops there and the panel comes out as two boxes
    with a thin band between them.  Two panels of one kind and thickness, with the same
    extent along one side of the plane, end to end across at most two voxels of filled
    band, are one panel unless the mesh has a seam between them (two doors one above
    the other: their end faces cross the panel there)."""
    if samples is None:
        return items
    pitch = grid.pitch_mm
    filled = np.asarray(grid.filled)
    slack = (0.25 if planes is not None else 0.5) * pitch
    refined: dict = {}

    def mm_box(q):
        key = (q.lo, q.hi, q.kind, q.axis)
        if key not in refined:
            refined[key] = _mm_box(q, grid, planes)
        return refined[key]

    def joint(a, b):
        """The axis and voxel position where b continues a, or None."""
        t = a.axis
        if (a.kind != b.kind or a.kind not in ("h", "v", "f") or a.shape != "box"
                or b.shape != "box" or b.axis != t):
            return None
        if abs(a.lo[t] - b.lo[t]) > 1 or abs(a.hi[t] - b.hi[t]) > 1:
            return None
        for u in range(3):
            if u == t:
                continue
            w = 3 - t - u
            if abs(a.lo[w] - b.lo[w]) > 1 or abs(a.hi[w] - b.hi[w]) > 1:
                continue
            first, second = (a, b) if a.lo[u] <= b.lo[u] else (b, a)
            gap = second.lo[u] - first.hi[u]
            if not 0 <= gap <= 2:
                continue
            if gap > 0:
                lo = [min(a.lo[k], b.lo[k]) for k in range(3)]
                hi = [max(a.hi[k], b.hi[k]) for k in range(3)]
                lo[u], hi[u] = first.hi[u], second.lo[u]
                band = filled[tuple(slice(x, y) for x, y in zip(lo, hi))]
                if band.mean() < 0.5:
                    continue
            return u, 0.5 * (first.hi[u] + second.lo[u])
        return None

    def merged(a, b, current):
        got = joint(a, b)
        if got is None:
            return None
        u, at = got
        lo = tuple(min(x, y) for x, y in zip(a.lo, b.lo))
        hi = tuple(max(x, y) for x, y in zip(a.hi, b.hi))
        # a window across the junction, for the mesh's seam
        wlo, whi = list(lo), list(hi)
        wlo[u] = max(lo[u], int(np.floor(at - 4)))
        whi[u] = min(hi[u], int(np.ceil(at + 4)))
        mlo, mhi = grid.to_mm(np.array(wlo)), grid.to_mm(np.array(whi))
        boxes = [mm_box(q) for q in current
                 if q is not a and q is not b and q.kind in ("h", "v", "f", "leg", "pole")
                 and all(q.lo[k] <= whi[k] + 2 and wlo[k] <= q.hi[k] + 2 for k in range(3))]
        seam = _best_seam(samples, mlo, mhi, a.axis, boxes, pitch, slack, share, axes=(u,))
        x_at = grid.to_mm(np.array([at] * 3, dtype=float))[u]
        if seam is not None and abs(seam[2] - x_at) <= 1.5 * pitch:
            return None
        return _reboxed(a, filled, lo, hi, surface_only=a.surface_only and b.surface_only)

    out = merge_pairs(items, merged)
    return out


def _reboxed(p: Primitive, filled: np.ndarray, lo, hi, **changes) -> Primitive:
    """p with the box lo..hi (voxels), its voxel count and fill taken from that box."""
    lo, hi = tuple(int(v) for v in lo), tuple(int(v) for v in hi)
    vox = int(filled[tuple(slice(a, b) for a, b in zip(lo, hi))].sum())
    vol = int(np.prod(np.subtract(hi, lo)))
    return replace(p, lo=lo, hi=hi, voxels=vox, fill=round(vox / max(1, vol), 4), **changes)


def _face_share(samples, axis: int, lo, hi, pitch: float) -> float:
    """How much mesh surface facing along ``axis`` lies inside the box lo..hi (mm), as a
    share of the box's cross-section: about 2 where a panel's two faces run through the
    box, 1 for a one-sheet panel, 0 where no face does."""
    got = samples.get(axis)
    if got is None:
        return 0.0
    pts, wts = got
    inner_lo = np.array(lo, dtype=float) + 0.25 * pitch
    inner_hi = np.array(hi, dtype=float) - 0.25 * pitch
    inner_lo[axis] = lo[axis] - 0.5 * pitch
    inner_hi[axis] = hi[axis] + 0.5 * pitch
    cross = float(np.prod([inner_hi[k] - inner_lo[k] for k in range(3) if k != axis]))
    if cross <= 0:
        return 0.0
    inside = np.all((pts > inner_lo) & (pts < inner_hi), axis=1)
    return float(wts[inside].sum()) / cross


def cut_at_crossings(items: list, grid: VoxelGrid, samples, planes=None,
                     through: float = 0.5, absent: float = 0.1) -> list:
    """Where two primitives cross (a shelf and a divider forming a +), the mesh often
    says which one runs through: its faces go on across the crossing, while the other's
    stop at them (a divider made of pieces between the shelves).  The piece the mesh
    shows cut is cut there, as the parser would in one of its two readings.  Where the
    mesh cannot tell (one welded shell, or two boxes that both run through), the
    crossing is left to the parser's readings (contacts.contacts)."""
    if samples is None:
        return items
    pitch = grid.pitch_mm
    filled = np.asarray(grid.filled)
    out = list(items)
    kept = set()  # flush pairs left whole: no piece of the cut rejoined its panel
    made = {}  # the ids of pieces of flush cuts -> the axis they were cut along
    for _ in range(4 * len(out)):
        cut_one, flush = None, False
        for a, b in itertools.combinations(out, 2):
            if a.shape != b.shape or a.shape != "box":
                continue
            c = crossing(a, b)
            (alo, ahi), (blo, bhi) = _mm_box(a, grid, planes), _mm_box(b, grid, planes)
            rlo, rhi = np.maximum(alo, blo), np.minimum(ahi, bhi)
            if np.any(rhi <= rlo):
                continue
            if c is None:
                if frozenset((a.id, b.id)) in kept:
                    continue
                cut_one = _flush_cut(a, b, rlo, rhi, samples, pitch, through, absent)
                if cut_one is not None:
                    flush = True
                    break
                continue
            # a's faces across b's path (normal to the axis b runs through a) and b's
            ax_a, ax_b = c
            a_on = _face_share(samples, ax_b, rlo, rhi, pitch)
            b_on = _face_share(samples, ax_a, rlo, rhi, pitch)
            if a_on >= through and b_on <= absent:
                cut_one = (a, b, ax_b)
            elif b_on >= through and a_on <= absent:
                cut_one = (b, a, ax_a)
            if cut_one is not None:
                break
        if cut_one is None:
            break
        keep, cut, ax = cut_one
        lo, hi = max(keep.lo[ax], cut.lo[ax]), min(keep.hi[ax], cut.hi[ax])
        if flush:
            # each piece keeps the voxel layer holding the board's face it stands
            # against, so that its box is refined onto that face
            klo, khi = _mm_box(keep, grid, planes)
            lo = max(lo, int(np.ceil((klo[ax] - grid.origin_mm[ax]) / pitch - 1e-6)))
            hi = min(hi, int(np.floor((khi[ax] - grid.origin_mm[ax]) / pitch + 1e-6)))
            if hi <= lo:
                kept.add(frozenset((keep.id, cut.id)))
                continue
        pieces = []
        for q in split(cut, ax, lo, hi, max(p.id for p in out) + 1):
            q = _reboxed(q, filled, q.lo, q.hi)
            if q.hi[ax] - q.lo[ax] >= 1 and q.voxels >= LEX.min_voxels:
                pieces.append(q)
        i = out.index(cut)
        trial = out[:i] + pieces + out[i + 1:]
        if flush:
            # the box grown through the board is cut only where it took part of a panel
            # whose rest lies beside it: a desk's side under the top, a hutch side on it.
            # A side in one piece between shelves running to its outer face (blocks
            # stacked in a ladder: psb m853) is the same side the mesh cuts; it stays
            # whole, for the parser's readings
            joined = _rejoin_pieces(trial, {q.id for q in pieces}, grid, samples, absent)
            if len(joined) == len(trial):
                kept.add(frozenset((keep.id, cut.id)))
                continue
            trial = joined
            made.update({q.id: ax for q in pieces})
        out = trial
    if made and planes is not None:
        # the pieces were grown as one box, past what butts against them (the hutch side
        # on into the doors before it, where the desk's side below stands clear of them):
        # each is cut back as boxes are before they are cut
        idx = {k: made[p.id] for k, p in enumerate(out) if p.id in made}
        boxes = [(np.array(p.lo), np.array(p.hi), None, p.voxels) for p in out]
        for k, (lo, hi, _, _) in enumerate(trim_butt_ends(boxes, filled, grid, planes, only=idx)):
            if k in idx and (tuple(lo) != out[k].lo or tuple(hi) != out[k].hi):
                out[k] = _reboxed(out[k], filled, lo, hi)
    return out


def _rejoin_pieces(items: list, ids: set, grid: VoxelGrid, samples, absent: float) -> list:
    """A piece of a flush cut joined to the panel lying edge to edge with it in its plane,
    as thick and as long along their common edge, with no mesh seam between them: the
    box grown through the top took only part of a desk's side, which boxes of its own
    cover beside it."""
    pitch = grid.pitch_mm
    filled = np.asarray(grid.filled)

    def merged(a, b, _current):
        if not ({a.id, b.id} & ids) or a.kind != b.kind or a.kind not in PANEL_KIND.values() \
                or a.shape != "box" or b.shape != "box":
            return None
        t = a.axis
        if b.axis != t or abs(a.lo[t] - b.lo[t]) > 1 or abs(a.hi[t] - b.hi[t]) > 1:
            return None
        for u in range(3):
            w = 3 - t - u
            if u == t or abs(a.lo[w] - b.lo[w]) > 1 or abs(a.hi[w] - b.hi[w]) > 1:
                continue
            if abs(a.hi[u] - b.lo[u]) <= 1:
                at = b.lo[u]
            elif abs(b.hi[u] - a.lo[u]) <= 1:
                at = a.lo[u]
            else:
                continue
            lo = np.minimum(grid.to_mm(a.lo), grid.to_mm(b.lo))
            hi = np.maximum(grid.to_mm(a.hi), grid.to_mm(b.hi))
            lo[u] = hi[u] = grid.to_mm(np.full(3, at))[u]
            if _face_share(samples, u, lo, hi, pitch) > absent:
                return None  # two parts meeting edge to edge
            ids.add(a.id)
            return _reboxed(a, filled, np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))
        return None

    return merge_pairs(items, merged)


def _flush_cut(a, b, rlo, rhi, samples, pitch: float, through: float, absent: float):
    """(keep, cut, axis) where one of a and b runs through the other's thickness and the
    other reaches across it flush with its far face (contacts.flush_crossing), and the
    mesh shows which is whole: the faces of the one reaching across run on through the
    common box, while the other's face that it runs past is missing there.  The outer
    face both share is no evidence: the mesh has it either way."""
    for p, q in ((a, b), (b, a)):
        c = flush_crossing(p, q)
        if c is None:
            continue
        ax_p, ax_q, side = c
        p_on = _face_share(samples, ax_q, rlo, rhi, pitch)
        plane = rhi[ax_p] if side == 1 else rlo[ax_p]
        wlo, whi = rlo.copy(), rhi.copy()
        wlo[ax_p] = whi[ax_p] = plane
        q_on = _face_share(samples, ax_p, wlo, whi, pitch)
        if p_on >= through and q_on <= absent:
            return p, q, ax_q
    return None


def _panel_axis(lo, hi) -> int | None:
    """The thin axis of a panel-shaped box (voxels), None for a stick or a block."""
    size = np.subtract(hi, lo)
    order = np.argsort(size, kind="stable")
    a, b = int(size[order[0]]), int(size[order[1]])
    return int(order[0]) if b >= 3 * a else None


def trim_butt_ends(chosen, filled, grid: VoxelGrid, faces, cover: float = 0.85,
                   through: float = 0.5, across: float = 0.75, only=None) -> list:
    """Cut back a box that grew into the panel it butts against.

    Layer growth runs a box through every filled layer, so a shelf grows on into the
    back or the door in front of it, a leg up through the tabletop, an apron into the
    top: its end then lies inside a panel B whose thin axis u is along that end.  The
    box is cut back to B's face when B (with other panels flat across the same end: two
    doors side by side) covers at least ``cover`` of the box's voxels past that face, and
    the part does not go on inside B: the mesh shows no faces of its own past B's face
    (for a thin axis of the box, its two broad faces do not both carry on into that
    slab over ``through`` of it), while the two faces of B do lie across the part's end
    over ``across`` of it (B runs on in front of it, not into a groove).  So a shelf modelled as a box running through the side
    keeps its length, a shelf that stops at the back is cut back, and at a flush corner
    the part whose faces stop is the one cut (the top between two full-height sides; a
    side behind an overlay door).  Without a mesh only a T is cut: B runs on past the
    box on both sides of its thin axes.  When two boxes could each be cut back by the
    other, neither is.  Lengths are voxels: the scale is never needed.  ``only``: the
    indices of the boxes that may be cut, each with an axis along which it may not (the
    others still cut them).
    """
    pitch = grid.pitch_mm
    boxes = [(np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64)) for lo, hi, _, _ in chosen]
    panels = [(i, _panel_axis(lo, hi)) for i, (lo, hi) in enumerate(boxes)]
    panels = [(i, u) for i, u in panels if u is not None]
    cuts = {}  # (i, axis, side) -> (new bound, set of cutter indices)
    ref: dict = {}

    def refined(k):
        if k not in ref:
            lo, hi = boxes[k]
            p = Primitive(id=0, kind="block", lo=tuple(int(x) for x in lo),
                          hi=tuple(int(x) for x in hi), voxels=0)
            q = refine_box(p, grid, faces)
            ref[k] = (np.array(q.lo_mm), np.array(q.hi_mm))
        return ref[k]

    def cut_back(i, alo, ahi, thin, u, side, cutters, covering):
        """Where box i is cut back at the cutters' face (or None): what it loses must be
        covered by the covering boxes, and the mesh must show the part stopping there."""
        slo, shi = alo.copy(), ahi.copy()
        if side:
            c = min(int(boxes[j][0][u]) for j in cutters)
            slo[u] = c
        else:
            c = max(int(boxes[j][1][u]) for j in cutters)
            shi[u] = c
        if (c - alo[u] if side else ahi[u] - c) < 2:
            return None  # too little would be left
        sl = tuple(slice(int(a), int(b)) for a, b in zip(slo, shi))
        slab = np.asarray(filled[sl])
        n = int(slab.sum())
        if n == 0:
            return None
        mask = np.zeros(slab.shape, dtype=bool)
        for j in covering:
            blo, bhi = boxes[j][0].copy(), boxes[j][1].copy()
            for k in range(3):  # a voxel of slack across the end: a flush overlay
                if k != u:
                    blo[k] -= 1
                    bhi[k] += 1
            lo_ = np.maximum(blo, slo) - slo
            hi_ = np.minimum(bhi, shi) - slo
            if np.all(hi_ > lo_):
                mask[tuple(slice(int(a), int(b)) for a, b in zip(lo_, hi_))] = True
        # the voxel layer at the cut is shared: it holds the face the box stands against,
        # and the box's own end (a divider under the doors it is grown into)
        inner = [slice(None)] * 3
        if slab.shape[u] > 1:
            inner[u] = slice(1, None) if side else slice(None, -1)
        inner = tuple(inner)
        if (slab[inner] & mask[inner]).sum() < cover * max(1, int(slab[inner].sum())):
            return None
        if faces is None:
            ok = any(all(boxes[j][0][k] < alo[k] and boxes[j][1][k] > ahi[k] for k in thin)
                     for j in cutters)
        else:
            # the planes: the mesh faces the voxel boxes stand for (a voxel box
            # overhangs its part's faces by up to a voxel)
            rlo, rhi = refined(i)
            js = sorted(cutters, key=lambda j: refined(j)[0][u])
            near_p = refined(js[0])[0][u] if side else refined(js[-1])[1][u]
            far_p = refined(js[-1])[1][u] if side else refined(js[0])[0][u]
            sec_lo, sec_hi = _inset(rlo, rhi, 0.1 * pitch, skip=u)
            # across the end where the box has material past the face only: a divider
            # grown forward into the doors over its upper half ends, below them, in
            # empty voxels that say nothing of what it butts against
            where = (grid.to_mm(slo), slab[inner].any(axis=u))
            slab_lo, slab_hi = rlo.copy(), rhi.copy()
            if side:
                slab_lo[u] = near_p
            else:
                slab_hi[u] = near_p
            ok = (not _goes_on(faces, thin, slab_lo, slab_hi, pitch, through, (rlo, rhi))
                  and _faces_across(faces, u, (near_p, far_p), sec_lo, sec_hi, pitch, across,
                                    where))
            # the box ends in the voxel layer holding the face it stands against
            x = (near_p - grid.origin_mm[u]) / pitch
            if side:
                if np.ceil(x - 1e-6) >= ahi[u]:
                    return None  # it ends in that layer already (a 3 mm back's)
                c = int(np.clip(np.ceil(x - 1e-6), c, ahi[u] - 1))
            else:
                if np.floor(x + 1e-6) <= alo[u]:
                    return None
                c = int(np.clip(np.floor(x + 1e-6), alo[u] + 1, c))
        return (c, set(cutters)) if ok else None

    for i, (alo, ahi) in enumerate(boxes):
        if only is not None and i not in only:
            continue
        thin = _thin_axes(alo, ahi)
        if not thin:
            continue
        for u in range(3):
            # a panel one voxel thick (a 3 mm back) is cut back along its length too: a
            # hutch's back flush with the desk top's back edge grows down through it
            if u in thin or ahi[u] - alo[u] < 2 or (only is not None and only[i] == u):
                continue
            for side in (0, 1):
                # the panels flat across this end, with the end inside them; or, when the
                # box runs on through a panel (a leg up through the bottom it carries and on
                # along the side's back edge), the panel it runs through, provided that what
                # lies past it belongs to other boxes
                cutters, passed = [], []
                for j, bu in panels:
                    if j == i or bu != u:
                        continue
                    blo, bhi = boxes[j]
                    if side:
                        inside = alo[u] + 1 < blo[u] < ahi[u] <= bhi[u] + 1
                        runs_on = alo[u] + 1 < blo[u] and bhi[u] + 1 < ahi[u]
                    else:
                        inside = blo[u] - 1 <= alo[u] < bhi[u] < ahi[u] - 1
                        runs_on = blo[u] - 1 > alo[u] and bhi[u] < ahi[u] - 1
                    if not (inside or runs_on):
                        continue
                    o = [k for k in range(3) if k != u]
                    if all(min(ahi[k], bhi[k]) > max(alo[k], blo[k]) for k in o):
                        (cutters if inside else passed).append(j)
                options = []  # (cutters, the boxes that must cover what is cut off)
                if passed:
                    near = min(passed, key=lambda j: boxes[j][0][u] if side else -boxes[j][1][u])
                    options.append(([near], [j for j in range(len(boxes)) if j != i]))
                if cutters:
                    options.append((cutters, cutters))
                for cutters, covering in options:
                    cut = cut_back(i, alo, ahi, thin, u, side, cutters, covering)
                    if cut is not None:
                        cuts[(i, u, side)] = cut
                        break
    drop = set()
    for (i, u, side), (_, js) in cuts.items():
        for (i2, _, _), (_, js2) in cuts.items():
            if i2 in js and i in js2:
                drop.add((i, u, side))
    out = []
    for i, (lo, hi, val, n_box) in enumerate(chosen):
        lo, hi = np.array(lo).copy(), np.array(hi).copy()
        changed = False
        for (k, u, side), (c, _) in cuts.items():
            if k != i or (k, u, side) in drop:
                continue
            if side:
                hi[u] = c
            else:
                lo[u] = c
            changed = True
        if changed and np.all(hi > lo):
            sl = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
            out.append((lo, hi, val, int(np.asarray(filled[sl]).sum())))
        else:
            out.append((np.array(chosen[i][0]), np.array(chosen[i][1]), val, n_box))
    return out


def _thin_axes(lo, hi) -> list:
    """The thin axis of a panel-shaped box, the two thin axes of a stick, [] for a block."""
    size = np.subtract(hi, lo)
    order = [int(k) for k in np.argsort(size, kind="stable")]
    a, b, c = (int(size[k]) for k in order)
    if b >= 3 * a:
        return [order[0]]
    if c >= 3 * b:
        return order[:2]
    return []


def _plane_cover(planes, u: int, plane: float, lo_mm, hi_mm, pitch: float,
                 gap: bool = False, where=None, signs=(1, -1)) -> float:
    """Share of the rectangle [lo, hi] (across axis u) that the mesh's faces
    perpendicular to u, within 0.4 voxel of the plane u = ``plane``, cover: the faces
    are rasterised onto half-voxel cells, so that coincident faces (a groove's wall on a
    panel's face) are not counted twice; with ``gap`` a cell next to a covered one counts
    too (a reveal between two fronts, narrower than a voxel)."""
    o = [k for k in range(3) if k != u]
    cell = 0.5 * pitch
    n = [max(1, int(np.ceil((hi_mm[k] - lo_mm[k]) / cell - 1e-9))) for k in o]
    step = [(hi_mm[k] - lo_mm[k]) / m for k, m in zip(o, n)]
    cx = lo_mm[o[0]] + (np.arange(n[0]) + 0.5) * step[0]
    cy = lo_mm[o[1]] + (np.arange(n[1]) + 0.5) * step[1]
    hit = np.zeros((n[0], n[1]), dtype=bool)
    lo2 = np.array([lo_mm[o[0]], lo_mm[o[1]]])
    hi2 = np.array([hi_mm[o[0]], hi_mm[o[1]]])
    for sign in signs:
        f = planes.by[(u, sign)]
        rows = planes.rows_over(u, sign, plane, 0.4 * pitch, lo2, hi2, 4000)
        if len(rows):
            _raster_triangles(hit, cx, cy, f.corners, f.bmin, f.bmax, rows)
    if gap:  # a reveal narrower than a voxel (two fronts edge to edge) counts as covered
        hit = ndimage.binary_dilation(hit, structure=np.ones((3, 3), dtype=bool))
    if where is not None:
        corner, vox = where
        i = np.floor((cx - corner[o[0]]) / pitch).astype(int)
        j = np.floor((cy - corner[o[1]]) / pitch).astype(int)
        ok_i = (i >= 0) & (i < vox.shape[0])
        ok_j = (j >= 0) & (j < vox.shape[1])
        sel = np.zeros(hit.shape, dtype=bool)
        sel[np.ix_(ok_i, ok_j)] = vox[np.ix_(i[ok_i], j[ok_j])]
        if sel.any():
            return float(hit[sel].mean())
    return float(hit.mean())


@njit(cache=True, nogil=True)
def _raster_triangles(hit, cx, cy, corners, bmin, bmax, rows) -> None:  # pragma: no cover
    """Mark the cells (centres cx x cy, both ascending) that the 2D triangles
    ``corners[rows]`` cover, edges included; ``bmin``/``bmax`` their boxes."""
    for r in range(rows.shape[0]):
        i = rows[r]
        a0 = np.searchsorted(cx, bmin[i, 0], side="left")
        a1 = np.searchsorted(cx, bmax[i, 0], side="right")
        b0 = np.searchsorted(cy, bmin[i, 1], side="left")
        b1 = np.searchsorted(cy, bmax[i, 1], side="right")
        if a1 <= a0 or b1 <= b0:
            continue
        x0, y0 = corners[i, 0, 0], corners[i, 0, 1]
        x1, y1 = corners[i, 1, 0], corners[i, 1, 1]
        x2, y2 = corners[i, 2, 0], corners[i, 2, 1]
        d = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if abs(d) < 1e-12:
            continue
        for ia in range(a0, a1):
            px = cx[ia]
            for ib in range(b0, b1):
                py = cy[ib]
                a = ((y1 - y2) * (px - x2) + (x2 - x1) * (py - y2)) / d
                b = ((y2 - y0) * (px - x2) + (x0 - x2) * (py - y2)) / d
                if a >= -1e-9 and b >= -1e-9 and 1 - a - b >= -1e-9:
                    hit[ia, ib] = True


def _faces_across(faces, u: int, planes, lo_mm, hi_mm, pitch: float, share: float,
                  where=None) -> bool:
    """Do mesh faces perpendicular to u lie on each of ``planes`` across ``share`` of the
    box's section (the panel a part butts against runs on in front of its end)?
    ``where`` (the mm corner of a voxel block, and its voxels along the section that
    count): the share of those only."""
    return all(_plane_cover(faces, u, x, lo_mm, hi_mm, pitch, gap=True, where=where) >= share
               for x in planes)


def _facing(faces, a: int, planes, signs, lo_mm, hi_mm, pitch: float, share: float) -> bool:
    """Do faces facing ``signs[i]`` cover ``share`` of the box's section on ``planes[i]``?"""
    return all(_plane_cover(faces, a, x, lo_mm, hi_mm, pitch, signs=(sg,)) >= share
               for x, sg in zip(planes, signs))


def _goes_on(faces, thin, slo_mm, shi_mm, pitch: float, share: float, whole=None) -> bool:
    """Does a part carry on through the slab [slo, shi): for one of its thin axes, mesh
    faces lie on both of its broad faces' planes across ``share`` of the slab?

    A board thinner than a voxel (a 3 mm back) has its two planes in one window: where
    ``whole`` (its box) shows faces facing both ways, as a closed board has, each plane
    must carry faces facing its own way in the slab too, so that another board's end
    face lying in one of them does not carry it on (a hutch's back standing on the desk
    top, flush with its back edge).  A surface (one sheet of faces: a back drawn as a
    quad) needs its one plane, wherever the voxel box's other face was refined to."""
    for a in thin:
        lo, hi = _inset(slo_mm, shi_mm, pitch, skip=a)
        planes = (slo_mm[a], shi_mm[a])
        if shi_mm[a] - slo_mm[a] < pitch and whole is not None:
            wlo, whi = _inset(*whole, pitch, skip=a)
            pairs = [pair for pair in ((-1, 1), (1, -1))
                     if _facing(faces, a, planes, pair, wlo, whi, pitch, share)]
            if pairs:
                if any(_facing(faces, a, planes, pair, lo, hi, pitch, share) for pair in pairs):
                    return True
                continue
            sheet = [x for x in planes if _plane_cover(faces, a, x, wlo, whi, pitch) >= share]
            if any(_plane_cover(faces, a, x, lo, hi, pitch) >= share for x in sheet):
                return True
            continue
        if all(_plane_cover(faces, a, x, lo, hi, pitch) >= share for x in planes):
            return True
    return False


def _inset(lo_mm, hi_mm, pitch: float, skip: int):
    """A box shrunk by up to a voxel on each side (keeping at least half a voxel) along
    every axis but ``skip``."""
    lo, hi = np.array(lo_mm, dtype=float), np.array(hi_mm, dtype=float)
    for k in range(3):
        if k == skip:
            continue
        d = min(pitch, max(0.0, (hi[k] - lo[k] - 0.5 * pitch) / 2))
        lo[k] += d
        hi[k] -= d
    return lo, hi


def _mm_box(p: Primitive, grid: VoxelGrid, planes):
    """A primitive's box in mm: on the mesh's planes when they are known (a voxel box
    overhangs its faces by up to a voxel, into the part in front of it)."""
    if planes is None:
        return grid.to_mm(p.lo), grid.to_mm(p.hi)
    q = refine_box(p, grid, planes)
    return np.array(q.lo_mm), np.array(q.hi_mm)


def merge_overlapping(chosen, integral: Integral, overlap: float = 0.25, fill: float = 0.9) -> list:
    """Merge two panels of one plane whose boxes overlap: the pieces one shaped part (a
    trestle leg, a curved side) leaves when its outline is not a rectangle, each grown
    from its own seed.  They are merged when they share their plane (their thickness
    ranges overlap by most of the thinner), overlap across it by at least ``overlap`` of
    the smaller, and the box of both is filled at least ``fill`` times as well as the
    two were (so two doors side by side, which do not overlap, stay two)."""
    def merged(a, b, _current):
        alo, ahi, av, an = a
        blo, bhi, bv, bn = b
        ta, tb = _panel_axis(alo, ahi), _panel_axis(blo, bhi)
        if ta is None or ta != tb:
            return None
        t = ta
        thick = min(ahi[t] - alo[t], bhi[t] - blo[t])
        if min(ahi[t], bhi[t]) - max(alo[t], blo[t]) < max(1, 0.8 * thick):
            return None
        o = [k for k in range(3) if k != t]
        ov = [min(ahi[k], bhi[k]) - max(alo[k], blo[k]) for k in o]
        if min(ov) <= 0:
            return None
        small = min(np.prod([ahi[k] - alo[k] for k in o]), np.prod([bhi[k] - blo[k] for k in o]))
        if ov[0] * ov[1] < overlap * small:
            return None
        nlo, nhi = np.minimum(alo, blo), np.maximum(ahi, bhi)
        n_new = int(integral.count(nlo[None], nhi[None])[0])
        vol = float(np.prod(nhi - nlo))
        fa = an / max(1.0, float(np.prod(ahi - alo)))
        fb = bn / max(1.0, float(np.prod(bhi - blo)))
        if n_new / vol < fill * min(fa, fb):
            return None
        return (nlo, nhi, av if an >= bn else bv, n_new)

    out = merge_pairs([(np.array(lo), np.array(hi), val, n) for lo, hi, val, n in chosen], merged)
    return out


def cut_coplanar_overlaps(chosen, filled) -> list:
    """Cut a panel back out of a larger panel of its own plane that it overlaps at one end.

    An L-shaped part (a desk side that rises to carry the hutch at the back) grows as
    two rectangles, each from its own seed, that overlap where the two arms meet; merging
    them (``merge_overlapping``) would fill the L's notch.  Two boards cannot share
    wood, so the smaller one is cut back to the larger one's edge, when that leaves it a
    rectangle: the overlap spans it across (within a voxel) and it runs on past the
    larger one on one side only.  Boxes are voxels, largest first.
    """
    out = [(np.array(lo), np.array(hi), val, n) for lo, hi, val, n in chosen]
    for i in range(len(out)):
        alo, ahi = out[i][0], out[i][1]
        t = _panel_axis(alo, ahi)
        if t is None:
            continue
        for j in range(i + 1, len(out)):
            blo, bhi, bval, _ = out[j]
            if _panel_axis(blo, bhi) != t or min(ahi[t], bhi[t]) <= max(alo[t], blo[t]):
                continue
            o = [k for k in range(3) if k != t]
            if any(min(ahi[k], bhi[k]) - max(alo[k], blo[k]) < 2 for k in o):
                continue
            olo, ohi = np.maximum(alo, blo), np.minimum(ahi, bhi)
            vol = int(np.prod(ohi - olo))
            if any(_box_overlap(olo, ohi, out[k][0], out[k][1]) * 2 >= vol
                   for k in range(len(out)) if k not in (i, j)):
                continue  # they meet inside a third part (two shelves let into a divider)
            for a, b in (o, o[::-1]):
                if not (alo[a] - 1 <= blo[a] and bhi[a] <= ahi[a] + 1):
                    continue
                below, above = blo[b] < alo[b], bhi[b] > ahi[b]
                if below == above:
                    continue
                nlo, nhi = blo.copy(), bhi.copy()
                if above:
                    nlo[b] = ahi[b]
                else:
                    nhi[b] = alo[b]
                if nhi[b] - nlo[b] < 2 or _panel_axis(nlo, nhi) != t:
                    continue
                sl = tuple(slice(int(x), int(y)) for x, y in zip(nlo, nhi))
                out[j] = (nlo, nhi, bval, int(np.asarray(filled[sl]).sum()))
                break
    return out


def _merge_twins(chosen, filled, panel_max):
    """Merge two parallel panels that are the two faces of one hollow panel."""
    def merged(a, b, _current):
        if a[2] != b[2] or a[2] > PANEL_Z:
            return None
        t = a[2] - PANEL_X
        plane = [x for x in range(3) if x != t]
        alo, ahi, blo, bhi = a[0], a[1], b[0], b[1]
        ov = np.prod([max(0, min(ahi[x], bhi[x]) - max(alo[x], blo[x])) for x in plane])
        area_a = np.prod([ahi[x] - alo[x] for x in plane])
        area_b = np.prod([bhi[x] - blo[x] for x in plane])
        if ov < 0.85 * max(area_a, area_b):
            return None
        lo_t, hi_t = min(alo[t], blo[t]), max(ahi[t], bhi[t])
        if hi_t - lo_t > panel_max:
            return None
        nlo = np.minimum(alo, blo)
        nhi = np.maximum(ahi, bhi)
        sl = tuple(slice(int(p), int(q)) for p, q in zip(nlo, nhi))
        return (nlo, nhi, a[2], int(filled[sl].sum()))

    out = merge_pairs(chosen, merged)
    return out


def _make_primitive(pid, lo, hi, val, n_box, grid: VoxelGrid, dims) -> Primitive:
    """A primitive from a grown box; its kind follows the box, not the seed."""
    size = hi - lo
    vol = int(np.prod(size))
    fill = n_box / max(1, vol)
    sl = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
    order = np.argsort(size, kind="stable")
    a, b, c = (int(size[i]) for i in order)
    surface_only = False
    shape = "box"
    if b >= 3 * a:  # a panel: thin along one axis
        axis = int(order[0])
        kind = PANEL_KIND[axis]
        surface_only = bool(a <= 1)
        if axis == 2 and _is_round(grid.filled[sl], axis):
            kind, shape = "disc", "disc"
    elif c >= 3 * b:  # a stick: long along one axis
        axis = int(order[2])
        kind = "leg" if axis == 2 else "pole"
        if _is_round(grid.filled[sl], axis):
            shape = "cylinder"
    else:
        axis = int(order[0])
        kind = "block"
    return Primitive(id=pid, kind=kind, lo=tuple(int(x) for x in lo), hi=tuple(int(x) for x in hi),
                     voxels=int(n_box), shape=shape, axis=int(axis),
                     surface_only=surface_only, fill=round(float(fill), 4))


def _shrink_to_voxels(p: Primitive, filled: np.ndarray, grid: VoxelGrid, dims,
                      share: float = 0.5) -> Primitive:
    """P's box cut to its voxels along each axis where they span at most SHARE of it, and
    its kind as that box gives it.  A seed spanning a rail and the legs it runs into (their
    voxels are thin front to back, as the rail's) grows a box from the rail down the legs;
    trimmed off the legs, it keeps their height with nothing in it below the rail (psb
    m770's knee rail: a front panel of 5% fill, 490 mm tall for a 30 mm rail).  A few empty
    layers at a box's edge are left for the faces' refinement onto the mesh: the box of a
    side's curved front edge, empty where the curve turns back, stays as the parser knows
    it (psb m769's hutch side)."""
    if p.kind == "handle":
        return p
    lo, hi = np.array(p.lo), np.array(p.hi)
    sub = filled[tuple(slice(a, b) for a, b in zip(lo, hi))]
    if not sub.any():
        return p
    nlo, nhi = lo.copy(), hi.copy()
    for k in range(3):
        used = np.flatnonzero(sub.any(axis=tuple(j for j in range(3) if j != k)))
        if used[-1] + 1 - used[0] <= share * (hi[k] - lo[k]):
            nlo[k], nhi[k] = lo[k] + used[0], lo[k] + used[-1] + 1
    if np.array_equal(nlo, lo) and np.array_equal(nhi, hi):
        return p
    return _make_primitive(p.id, nlo, nhi, None, int(sub.sum()), grid, dims)


def _is_round(block: np.ndarray, axis: int) -> bool:
    """A round cross-section: about pi/4 of the box filled, with empty corners."""
    sec = np.asarray(block).any(axis=axis)
    h, w = sec.shape
    if h < 5 or w < 5:
        return False
    share = sec.mean()
    c = max(1, min(h, w) // 7)
    corners = [sec[:c, :c], sec[:c, -c:], sec[-c:, :c], sec[-c:, -c:]]
    corner_fill = np.mean([x.mean() for x in corners])
    return 0.68 <= share <= 0.86 and corner_fill < 0.25


def _leftovers(filled: np.ndarray, items: list):
    """The voxels no primitive box covers (paper: "the remaining voxels are handles").

    A piece standing out from the front face of a front-facing panel is a
    handle.  A piece that sits on a primitive and stays within two voxels of
    its box is part of it (a moulding, a rounded edge): the box grows over it.
    Anything else is noise and is dropped.
    Returns (items, handles, absorbed voxels, dropped voxels).
    """
    covered = np.zeros(filled.shape, dtype=bool)
    for p in items:
        covered[tuple(slice(a, b) for a, b in zip(p.lo, p.hi))] = True
    left = filled & ~covered
    lab, n = ndimage.label(left, structure=np.ones((3, 3, 3)))
    if n == 0:
        return items, [], 0, 0
    sizes = np.bincount(lab.ravel())[1:]
    items = list(items)
    handles, blocks, absorbed, noise = [], [], 0, 0
    for i, sl in enumerate(ndimage.find_objects(lab)):
        lo = np.array([s.start for s in sl])
        hi = np.array([s.stop for s in sl])
        size = int(sizes[i])
        touching = [k for k, p in enumerate(items)
                    if np.all(lo <= np.array(p.hi)) and np.all(hi >= np.array(p.lo))]
        front = [k for k in touching if items[k].kind == "f"
                 and hi[1] <= items[k].lo[1] + 1 and lo[1] < items[k].lo[1]
                 and np.all(lo[[0, 2]] >= np.array(items[k].lo)[[0, 2]] - 1)
                 and np.all(hi[[0, 2]] <= np.array(items[k].hi)[[0, 2]] + 1)]
        if front and size >= LEX.min_voxels:
            handles.append((tuple(int(x) for x in lo), tuple(int(x) for x in hi), size))
            continue
        host = None
        for k in sorted(touching, key=lambda k: -items[k].voxels):
            if _part_of(items[k], lo, hi, size):
                host = k
                break
        if host is not None:
            p = items[host]
            nlo = tuple(int(min(a, b)) for a, b in zip(p.lo, lo))
            nhi = tuple(int(max(a, b)) for a, b in zip(p.hi, hi))
            vol = int(np.prod(np.subtract(nhi, nlo)))
            items[host] = replace(p, lo=nlo, hi=nhi, voxels=p.voxels + size,
                                  fill=round((p.voxels + size) / max(1, vol), 4))
            absorbed += size
        elif size >= max(27, int(0.0002 * filled.sum())):
            blocks.append((lo, hi, size))
        else:
            noise += size
    for lo, hi, size in blocks:
        items.append(_make_block(len(items) + 1, lo, hi, size, filled,
                                 rail=_between_two(lo, hi, items)))
    return items, handles, absorbed, noise


def _part_of(p: Primitive, lo: np.ndarray, hi: np.ndarray, size: int) -> bool:
    """Is the left-over piece in LO..HI (SIZE voxels) part of primitive P?  When it stays
    within two voxels of P's box (a moulding, a rounded edge), or when it is solid and
    carries a stick on past its end within the stick's section: the foot of a leg that a
    panel meeting the leg cut off its seed, and that growth could not reach because the
    leg's box had grown into the panel's edge (psb m770's back left leg)."""
    plo, phi = np.array(p.lo), np.array(p.hi)
    if np.all(lo >= plo - 2) and np.all(hi <= phi + 2):
        return True
    if p.kind not in ("leg", "pole") or size < POST_FILL * np.prod(hi - lo):
        return False
    across = [k for k in range(3) if k != p.axis]
    return bool(np.all(lo[across] >= plo[across] - 2) and np.all(hi[across] <= phi[across] + 2)
                and (hi[p.axis] == plo[p.axis] or lo[p.axis] == phi[p.axis]))


def _between_two(lo, hi, items: list) -> bool:
    """Is the box a stick (three times as long as it is wide) whose two ends each meet a
    primitive?  A rail the seeds missed, cut in pieces by the rails crossing it (the end
    rails under FREDRIK's top, psb m918's side aprons), not a sliver beside a leg standing
    on the floor."""
    dims = np.subtract(hi, lo)
    a = int(np.argmax(dims))
    if dims[a] < 3 * np.sort(dims)[1]:
        return False
    for end in (lo[a] - 1, hi[a]):
        slo, shi = np.array(lo), np.array(hi)
        slo[a], shi[a] = end, end + 1
        if not any(_box_overlap(slo, shi, np.array(p.lo), np.array(p.hi)) for p in items):
            return False
    return True


def gather_bar_handles(items: list, handles: list) -> tuple[list, list]:
    """Sticks standing off a front are handle pieces, and handle pieces that touch are one
    handle.  A bar pull fits as a stick (with its posts, or with the posts left over as
    handles); a stick or block wholly in front of a front-facing panel's face, within its
    outline and under half its width and height, touching nothing but fronts and handle
    pieces, is (part of) a handle, as the paper takes the voxels left in front of a front."""
    def touch(a, b):
        return all(a[0][k] <= b[1][k] and b[0][k] <= a[1][k] for k in range(3))

    def before(p, f):
        return (p.hi[1] <= f.lo[1] + 1 and p.lo[1] < f.lo[1]
                and all(f.lo[k] - 1 <= p.lo[k] and p.hi[k] <= f.hi[k] + 1
                        and 2 * (p.hi[k] - p.lo[k]) < f.hi[k] - f.lo[k] for k in (0, 2)))

    fronts = [p for p in items if p.kind == "f"]
    standing_off = {p.id for p in items if p.kind in ("leg", "pole", "block")
                    and any(before(p, f) for f in fronts)}
    pieces = [(tuple(lo), tuple(hi), n) for lo, hi, n in handles]
    taken = set()
    for p in items:
        if p.id in standing_off and not any(
                q.kind != "f" and q.id not in standing_off and touch((p.lo, p.hi), (q.lo, q.hi))
                for q in items):  # a stick that carries or joins something else stays
            pieces.append((p.lo, p.hi, p.voxels))
            taken.add(p.id)
    if not taken:
        return items, handles
    groups = Groups(range(len(pieces)))
    for i, j in itertools.combinations(range(len(pieces)), 2):
        if touch(pieces[i], pieces[j]):
            groups.join(i, j)
    out = [(tuple(int(min(pieces[i][0][k] for i in ms)) for k in range(3)),
            tuple(int(max(pieces[i][1][k] for i in ms)) for k in range(3)),
            sum(pieces[i][2] for i in ms)) for ms in groups.members()]
    return [p for p in items if p.id not in taken], out


def _make_block(pid, lo, hi, size, filled, rail: bool = False) -> Primitive:
    """A compact body the seeds missed: a block, or a wheel when it is round and low; a
    ``rail`` (a stick between two primitives) is a pole."""
    sl = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
    dims = np.subtract(hi, lo)
    kind, shape, axis = "block", "box", int(np.argmin(dims))
    if rail:
        kind, axis = "pole", int(np.argmax(dims))
    for ax in (0, 1):  # a wheel turns about a horizontal axle
        other = [k for k in range(3) if k != ax]
        if abs(int(dims[other[0]]) - int(dims[other[1]])) <= 2 and _is_round(filled[sl], ax):
            kind, shape, axis = "wheel", "cylinder", ax
            break
    vol = int(np.prod(dims))
    return Primitive(id=pid, kind=kind, lo=tuple(int(x) for x in lo),
                     hi=tuple(int(x) for x in hi), voxels=size, shape=shape, axis=axis,
                     fill=round(size / max(1, vol), 4))


def _make_handle(pid, h, grid) -> Primitive:
    lo, hi, n = h
    vol = int(np.prod(np.array(hi) - np.array(lo)))
    return Primitive(id=pid, kind="handle", lo=tuple(lo), hi=tuple(hi), voxels=n,
                     shape="box", axis=1, fill=round(n / max(1, vol), 4))
