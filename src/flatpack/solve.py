"""Exact positions from approximate ones: equalities between box faces, solved per axis.

Every part is an axis-aligned box in the kit frame; on each axis it has a low and a
high face.  Expert rules add equalities with offsets between faces -- a panel's
two faces are its thickness apart, a part butting against another starts where
the other ends, faces that are nearly coplanar are made coplanar, parts on the
floor start at z = 0 -- in order of importance.  A union-find with offsets keeps
them; a constraint that contradicts the ones before it is refused and reported.
Each group of linked faces then takes the weighted mean of its measured
positions, so the model decides where things are and the rules decide how they
fit together.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class AxisSystem:
    """Faces on one axis: value(v) = value(root(v)) + offset(v)."""

    n: int
    parent: list = field(default_factory=list)
    offset: list = field(default_factory=list)  # offset to the parent
    fixed: dict = field(default_factory=dict)  # root -> fixed value

    def __post_init__(self):
        self.parent = list(range(self.n))
        self.offset = [0.0] * self.n

    def find(self, v: int) -> tuple[int, float]:
        off = 0.0
        path = []
        while self.parent[v] != v:
            path.append(v)
            off += self.offset[v]
            v = self.parent[v]
        # path compression
        acc = off
        for u in path:
            o = self.offset[u]
            self.parent[u] = v
            self.offset[u] = acc
            acc -= o
        return v, off

    def equal(self, u: int, v: int, c: float = 0.0, tol: float = 1e-6) -> bool:
        """Add value(u) = value(v) + c; False when it contradicts what is known."""
        ru, ou = self.find(u)
        rv, ov = self.find(v)
        if ru == rv:
            return abs(ou - (ov + c)) <= tol
        # value(ru) = value(u) - ou = value(v) + c - ou = value(rv) + ov + c - ou
        shift = ov + c - ou
        fu, fv = self.fixed.get(ru), self.fixed.get(rv)
        if fu is not None and fv is not None and abs(fu - (fv + shift)) > tol:
            return False
        self.parent[ru] = rv
        self.offset[ru] = shift
        if fu is not None and fv is None:
            self.fixed[rv] = fu - shift
        self.fixed.pop(ru, None)
        return True

    def fix(self, v: int, value: float, tol: float = 1e-6) -> bool:
        r, o = self.find(v)
        want = value - o
        if r in self.fixed:
            return abs(self.fixed[r] - want) <= tol
        self.fixed[r] = want
        return True

    def solve(self, measured: np.ndarray, weight: np.ndarray) -> np.ndarray:
        roots = {}
        for v in range(self.n):
            r, o = self.find(v)
            acc = roots.setdefault(r, [0.0, 0.0])
            acc[0] += weight[v] * (measured[v] - o)
            acc[1] += weight[v]
        value = {}
        for r, (s, w) in roots.items():
            value[r] = self.fixed[r] if r in self.fixed else (s / w if w > 0 else 0.0)
        out = np.empty(self.n)
        for v in range(self.n):
            r, o = self.find(v)
            out[v] = value[r] + o
        return out


class BoxSystem:
    """Low and high faces of k boxes on three axes.  Face index: 2 * box + (0 low, 1 high)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray):
        self.k = len(lo)
        self.lo0 = np.asarray(lo, dtype=float)
        self.hi0 = np.asarray(hi, dtype=float)
        self.axes = [AxisSystem(2 * self.k) for _ in range(3)]
        self.weight = np.ones((3, 2 * self.k))
        self.refused: list[str] = []

    @staticmethod
    def face(box: int, high: bool) -> int:
        return 2 * box + (1 if high else 0)

    def size(self, box: int, axis: int, length: float, why: str) -> bool:
        ok = self.axes[axis].equal(self.face(box, True), self.face(box, False), length)
        if not ok:
            self.refused.append(f"size {why}")
        return ok

    def equal_faces(self, a: int, a_high: bool, b: int, b_high: bool, axis: int, why: str) -> bool:
        ok = self.axes[axis].equal(self.face(a, a_high), self.face(b, b_high), 0.0)
        if not ok:
            self.refused.append(why)
        return ok

    def fix(self, box: int, high: bool, axis: int, value: float, why: str) -> bool:
        ok = self.axes[axis].fix(self.face(box, high), value)
        if not ok:
            self.refused.append(why)
        return ok

    def trust(self, box: int, high: bool, axis: int, weight: float) -> None:
        self.weight[axis, self.face(box, high)] = weight

    def linked(self, a: int, a_high: bool, b: int, b_high: bool, axis: int) -> bool:
        ra, _ = self.axes[axis].find(self.face(a, a_high))
        rb, _ = self.axes[axis].find(self.face(b, b_high))
        return ra == rb

    def solve(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.empty_like(self.lo0)
        hi = np.empty_like(self.hi0)
        for ax in range(3):
            measured = np.empty(2 * self.k)
            measured[0::2] = self.lo0[:, ax]
            measured[1::2] = self.hi0[:, ax]
            vals = self.axes[ax].solve(measured, self.weight[ax])
            lo[:, ax] = vals[0::2]
            hi[:, ax] = vals[1::2]
        return lo, hi
