"""Which things hang together: a union-find over hashable keys (contacts between
primitives, joints between parts)."""

from __future__ import annotations


class Groups:
    def __init__(self, keys=()):
        self.parent: dict = {k: k for k in keys}

    def find(self, k):
        parent = self.parent
        parent.setdefault(k, k)
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    def join(self, a, b) -> None:
        self.parent[self.find(a)] = self.find(b)

    def members(self) -> list[list]:
        """The groups, each a list of its keys in the order they were first seen."""
        out: dict = {}
        for k in list(self.parent):
            out.setdefault(self.find(k), []).append(k)
        return list(out.values())
