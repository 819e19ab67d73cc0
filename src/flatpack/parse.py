"""Structural analysis (paper section 3.2): backward tracing of a primitive graph to S.

The current graph holds one node per primitive at first.  Backward tracing
finds a subgraph matching the right side of an augmented rule -- node symbols
respected (a primitive of lexer kind k matches the terminals whose tokens list
k), required contacts present (edge direction ignored), the rule's relations
true -- and contracts it into one node of the rule's left side, which inherits
every outside contact.  It backtracks when stuck; states already known to fail
are remembered, so the search is a bounded depth-first search over sets of
nodes.  A primitive graph that reaches a single S survives; re-applying the
rules forward gives the fabricatable graph: roles, part names, directed joints,
completed parts and assembly steps.

A symmetric part may be missing (rules 8-9): a rule lists such nodes as
``optional`` with the node they mirror; the match then generates them.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from .constants import LIMITS
from .errors import ParseError
from .grammar import Grammar, Rule, augment, builtin_grammars, load_grammar
from .records import PrimitiveGraph

log = logging.getLogger(__name__)
AX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class PNode:
    nid: int
    sym: str  # lexer kind for a primitive node, the nonterminal otherwise
    prims: frozenset
    lo: tuple  # mm
    hi: tuple
    terminal: bool
    generated: bool = False

    @property
    def c(self):
        return tuple((a + b) / 2 for a, b in zip(self.lo, self.hi))


@dataclass(frozen=True)
class Applied:
    """One backward step: a rule, the nodes it matched, the node it made."""

    rule: Rule
    mapping: dict  # rhs node name -> PNode (generated nodes included)
    made: PNode


@dataclass
class Budget:
    max_steps: int
    deadline: float
    steps: int = 0

    def tick(self) -> None:
        self.steps += 1
        if self.steps > self.max_steps or (self.steps % 256 == 0 and time.perf_counter() > self.deadline):
            raise _OutOfBudget()


class _OutOfBudget(Exception):
    pass


@dataclass
class ParseResult:
    ok: bool
    grammar: str
    grammar_sha256: str = ""
    furniture_type: str = ""
    reason: str = ""
    derivation: list = field(default_factory=list)  # backward order, as the paper lists it
    roles: dict = field(default_factory=dict)  # primitive id -> terminal symbol (subtype)
    labels: dict = field(default_factory=dict)  # primitive id -> part name
    joints: list = field(default_factory=list)  # (a, b, source): a butts against b
    completed: list = field(default_factory=list)  # generated parts
    unmatched: list = field(default_factory=list)
    steps: list = field(default_factory=list)  # lists of primitive ids (and generated keys)
    variant: str = ""
    graph_index: int = 0
    nearest: str = ""
    search_steps: int = 0
    seconds: float = 0.0
    tried: list = field(default_factory=list)  # (grammar, ok, reason) for --type auto
    applied: list = field(default_factory=list, repr=False)
    graph: PrimitiveGraph | None = field(default=None, repr=False)

    @property
    def forward(self) -> list:
        return list(reversed(self.derivation))

    def summary(self) -> str:
        if self.ok:
            n_gen = len(self.completed)
            return (f"{self.grammar}, {len(self.derivation)} rules"
                    + (f", {n_gen} completed part(s)" if n_gen else ""))
        return f"no derivation ({self.reason})"

    def to_json(self) -> dict:
        return {
            "ok": self.ok, "reason": self.reason, "grammar": self.grammar,
            "furniture_type": self.furniture_type,
            "derivation": list(self.derivation),
            "roles": {str(k): v for k, v in sorted(self.roles.items())},
            "labels": {str(k): v for k, v in sorted(self.labels.items())},
            "joints": [[a, b, s] for a, b, s in self.joints],
            "completed": self.completed,
            "unmatched": sorted(self.unmatched),
            "steps": self.steps,
            "variant": self.variant,
            "nearest_rule": self.nearest,
            "search_steps": self.search_steps,
            "tried": self.tried,
        }


# ---------------------------------------------------------------- geometry predicates

class Geometry:
    """Relations between node boxes, with a tolerance of a few voxels."""

    def __init__(self, graph: PrimitiveGraph):
        prims = graph.primitives
        self.tol = max(2.5 * prims.grid.pitch_mm, 5.0)
        boxes = [prims.box_mm(p) for p in prims.items]
        lo = np.min([b[0] for b in boxes], axis=0) if boxes else np.zeros(3)
        hi = np.max([b[1] for b in boxes], axis=0) if boxes else np.ones(3)
        self.lo, self.hi = lo, hi
        self.size = hi - lo
        self.centre = (lo + hi) / 2

    def before(self, a, b, ax):
        """a lies on the low side of b along ``ax``: its centre is lower, and it starts
        and ends no later than b (boxes may overlap where parts meet)."""
        t = self.tol
        return a.c[ax] < b.c[ax] and a.lo[ax] <= b.lo[ax] + t and a.hi[ax] <= b.hi[ax] + t

    def below(self, a, b):
        return self.before(a, b, 2)

    def left_of(self, a, b):
        return self.before(a, b, 0)

    def front_of(self, a, b):
        return self.before(a, b, 1)

    def spans(self, a, b, c, ax):
        t = self.tol
        return a.lo[ax] <= b.hi[ax] + t and a.hi[ax] >= c.lo[ax] - t and b.c[ax] < c.c[ax]

    def between(self, a, b, c, ax):
        return b.c[ax] < a.c[ax] < c.c[ax]

    def within(self, a, b, ax):
        t = self.tol
        return a.lo[ax] >= b.lo[ax] - t and a.hi[ax] <= b.hi[ax] + t

    def overlaps(self, a, b, ax):
        """The two ranges share more than the tolerance and more than a quarter of the
        shorter one: boxes grown into a neighbour's thickness do not count as beside it."""
        ov = min(a.hi[ax], b.hi[ax]) - max(a.lo[ax], b.lo[ax])
        short = min(a.hi[ax] - a.lo[ax], b.hi[ax] - b.lo[ax])
        return ov > self.tol and ov >= 0.25 * short

    def level(self, a, b, ax):
        t = self.tol
        return abs(a.lo[ax] - b.lo[ax]) <= t and abs(a.hi[ax] - b.hi[ax]) <= t

    def smaller(self, a, b, ax):
        return (a.hi[ax] - a.lo[ax]) < (b.hi[ax] - b.lo[ax])

    def on_floor(self, a):
        return a.lo[2] <= self.lo[2] + self.tol

    def near_top(self, a):
        return a.hi[2] >= self.hi[2] - max(self.tol, 0.02 * self.size[2])

    def tall(self, a):
        return (a.hi[2] - a.lo[2]) >= 0.5 * self.size[2]

    def long(self, a, ax):
        return (a.hi[ax] - a.lo[ax]) >= 0.5 * self.size[ax]

    def centred(self, a, ax):
        return abs(a.c[ax] - self.centre[ax]) <= max(self.tol, 0.08 * self.size[ax])

    def at_back(self, a, b):
        return a.hi[1] >= b.hi[1] - self.tol and a.c[1] > b.c[1]

    def at_front(self, a, b):
        return a.lo[1] <= b.lo[1] + self.tol and a.c[1] < b.c[1]

    def covers(self, a, b, plane):
        axes = [AX[p] for p in plane]
        t = max(self.tol, 0.0)
        for ax in axes:
            ext_b = b.hi[ax] - b.lo[ax]
            slack = max(t, 0.12 * ext_b)
            if a.lo[ax] > b.lo[ax] + slack or a.hi[ax] < b.hi[ax] - slack:
                return False
        return True

    def mirror(self, a, b, ax):
        """a and b mirror each other about the model's centre plane across ``ax``."""
        t = self.tol * 2
        for k in range(3):
            if k == ax:
                if abs((a.c[k] - self.centre[k]) + (b.c[k] - self.centre[k])) > t:
                    return False
            elif abs(a.c[k] - b.c[k]) > t:
                return False
            if abs((a.hi[k] - a.lo[k]) - (b.hi[k] - b.lo[k])) > t:
                return False
        return True

    def mirrored(self, a: PNode, ax: int, nid: int) -> PNode:
        lo, hi = list(a.lo), list(a.hi)
        c = self.centre[ax]
        lo[ax], hi[ax] = 2 * c - a.hi[ax], 2 * c - a.lo[ax]
        return PNode(nid=nid, sym=a.sym, prims=frozenset(), lo=tuple(lo), hi=tuple(hi),
                     terminal=True, generated=True)


def _order_key(n: PNode):
    """A canonical order of nodes (by their first primitive), so list rules build one way."""
    if n.prims:
        return (min(n.prims), 0)
    return (10 ** 9, n.lo)


SIDE_TEST = {
    "below": lambda g, a, n: g.below(n, a), "above": lambda g, a, n: g.below(a, n),
    "left": lambda g, a, n: g.left_of(n, a), "right": lambda g, a, n: g.left_of(a, n),
    "front": lambda g, a, n: g.front_of(n, a), "back": lambda g, a, n: g.front_of(a, n),
    "any": lambda g, a, n: True,
}


# ---------------------------------------------------------------- the search

class Tracer:
    def __init__(self, grammar: Grammar, graph: PrimitiveGraph, budget: Budget,
                 fallback: bool = False):
        self.g = grammar
        self.rules = tuple(r for r in augment(grammar) if fallback or not r.fallback)
        self.nonterminals = set(grammar.nonterminals)
        self.graph = graph
        self.geo = Geometry(graph)
        self.budget = budget
        adj = {p.id: set() for p in graph.primitives.items}
        for a, b in graph.contacts:
            adj[a].add(b)
            adj[b].add(a)
        self.adj = adj
        self.failed: set = set()
        self.next_id = max(adj) + 1 if adj else 1
        self.best_nodes = None
        self.near: dict = {}  # rule id -> (matched nodes, total)
        # which rules consume each nonterminal, and whether each use needs the node to
        # touch a terminal of some symbol (a dead node -- one no rule can ever take -- is
        # never made: the search would explore every subset of such nodes)
        self.consumers: dict = {}
        for r in self.rules:
            for name, sym in r.rhs:
                if sym not in self.nonterminals:
                    continue
                needs = []
                for a, b in r.contacts:
                    other = b if a == name else a if b == name else None
                    if other is not None and r.symbol(other) not in self.nonterminals:
                        needs.append(r.symbol(other))
                self.consumers.setdefault(sym, []).append(needs)
        # which grammar supertype symbols a lexer kind can stand for
        self.kinds_of = {}
        for sym in set(grammar.super_of(t) for t in grammar.terminals):
            for k in grammar.kinds_for(sym):
                self.kinds_of.setdefault(k, set()).add(sym)

    # -- nodes and adjacency
    def initial(self):
        nodes = {}
        prims = self.graph.primitives
        for p in prims.items:
            lo, hi = prims.box_mm(p)
            nodes[p.id] = PNode(nid=p.id, sym=p.kind, prims=frozenset([p.id]),
                                lo=tuple(lo), hi=tuple(hi), terminal=True)
        return nodes

    def touching(self, a: PNode, b: PNode) -> bool:
        if a.generated or b.generated:
            return False
        for p in a.prims:
            if self.adj[p] & b.prims:
                return True
        return False

    def neighbours(self, nodes, a: PNode):
        return [n for n in nodes.values() if n.nid != a.nid and self.touching(a, n)]

    def accepts(self, sym: str, node: PNode) -> bool:
        if sym in self.nonterminals:
            return (not node.terminal) and node.sym == sym
        return node.terminal and sym in self.kinds_of.get(node.sym, ())

    @staticmethod
    def key(nodes):
        return frozenset((n.sym, n.prims) for n in nodes.values())

    # -- matching
    def matches(self, rule: Rule, nodes):
        if rule.collect:
            yield from self._collect(rule, nodes)
            return
        names = [n for n, _ in rule.rhs]
        sym = dict(rule.rhs)
        optional = set(rule.optional)
        # order: each node after one it must touch, when there is one
        order = []
        rest = list(names)
        while rest:
            pick = None
            for n in rest:
                if any((n, m) in rule.contacts or (m, n) in rule.contacts for m in order):
                    pick = n
                    break
            if pick is None:
                # non-optional first, then the fewest candidates
                pick = min(rest, key=lambda n: (n in optional,
                                                sum(1 for x in nodes.values() if self.accepts(sym[n], x))))
            order.append(pick)
            rest.remove(pick)
        rel_at = {}
        for r in rule.relations:
            last = max(order.index(n) for n in r.nodes)
            rel_at.setdefault(last, []).append(r)
        con_at = {}
        for a, b in rule.contacts:
            last = max(order.index(a), order.index(b))
            con_at.setdefault(last, []).append((a, b))
        assign: dict = {}
        used: set = set()
        best = [0]

        def check(i):
            for a, b in con_at.get(i, ()):
                if not self.touching(assign[a], assign[b]):
                    return False
            for r in rel_at.get(i, ()):
                if not self.relation(r, assign, nodes):
                    return False
            return True

        def rec(i):
            self.budget.tick()
            if i == len(order):
                if all(assign[n].generated for n in names):
                    return
                yield dict(assign)
                return
            best[0] = max(best[0], i)
            n = order[i]
            cands = [x for x in nodes.values() if x.nid not in used and self.accepts(sym[n], x)]
            # restrict to neighbours of an assigned node it must touch
            for a, b in rule.contacts:
                other = b if a == n else a if b == n else None
                if other is not None and other in assign and not assign[other].generated:
                    cands = [x for x in cands if self.touching(x, assign[other])]
            for x in sorted(cands, key=lambda x: x.nid):
                assign[n] = x
                used.add(x.nid)
                if check(i):
                    yield from rec(i + 1)
                used.discard(x.nid)
                del assign[n]
            if n in optional:
                src, ax = rule.mirror_of[n]
                if src in assign and not assign[src].generated:
                    gen = self.geo.mirrored(assign[src], AX[ax], nid=-1)
                    if not any(self._overlaps_real(gen, y) for y in nodes.values()
                               if y.terminal and sym[n] in self.kinds_of.get(y.sym, ())):
                        assign[n] = gen
                        if check(i):
                            yield from rec(i + 1)
                        del assign[n]

        yield from rec(0)
        key = rule.base or rule.id
        if best[0] > self.near.get(key, (0, 0))[0]:
            self.near[key] = (best[0], len(names))

    def _collect(self, rule: Rule, nodes):
        """A list rule: every eligible node at once (the recursive rule applied n times,
        without its n! orders and 2^n partial lists)."""
        name, sym = rule.rhs[0]
        items = []
        for x in sorted(nodes.values(), key=lambda x: x.nid):
            self.budget.tick()
            if not self.accepts(sym, x):
                continue
            if all(self.relation(r, {name: x}, nodes) for r in rule.relations):
                items.append(x)
        if items:
            yield {f"{name}#{i}": x for i, x in enumerate(items)}

    def _overlaps_real(self, gen: PNode, real: PNode) -> bool:
        """A generated part must not stand where a real part of its kind already is."""
        d = [min(gen.hi[k], real.hi[k]) - max(gen.lo[k], real.lo[k]) for k in range(3)]
        return all(x > 0 for x in d)

    def relation(self, r, assign, nodes) -> bool:
        g = self.geo
        a = [assign[n] for n in r.nodes]
        lit = r.literals
        name = r.name
        if name == "below":
            return g.below(a[0], a[1])
        if name == "above":
            return g.below(a[1], a[0])
        if name == "left_of":
            return g.left_of(a[0], a[1])
        if name == "right_of":
            return g.left_of(a[1], a[0])
        if name == "front_of":
            return g.front_of(a[0], a[1])
        if name == "behind":
            return g.front_of(a[1], a[0])
        if name == "spans":
            return g.spans(a[0], a[1], a[2], AX[lit[0]])
        if name == "between":
            return g.between(a[0], a[1], a[2], AX[lit[0]])
        if name == "within":
            return g.within(a[0], a[1], AX[lit[0]])
        if name == "overlaps":
            return g.overlaps(a[0], a[1], AX[lit[0]])
        if name == "level":
            return g.level(a[0], a[1], AX[lit[0]])
        if name == "smaller":
            return g.smaller(a[0], a[1], AX[lit[0]])
        if name == "on_floor":
            return g.on_floor(a[0])
        if name == "off_floor":
            return not g.on_floor(a[0])
        if name == "near_top":
            return g.near_top(a[0])
        if name == "tall":
            return g.tall(a[0])
        if name == "long":
            return g.long(a[0], AX[lit[0]])
        if name == "centred":
            return g.centred(a[0], AX[lit[0]])
        if name == "at_back":
            return g.at_back(a[0], a[1])
        if name == "at_front":
            return g.at_front(a[0], a[1])
        if name == "covers":
            return g.covers(a[0], a[1], lit[0])
        if name == "mirror":
            return g.mirror(a[0], a[1], AX[lit[0]])
        if name in ("nearest", "nearest_not", "settled"):
            node = a[0]
            if node.generated:
                return True
            side = lit[-1]
            near = self._nearest(nodes, node, side)
            if name == "nearest":
                return near is not None and near.nid == a[1].nid
            if name == "nearest_not":
                return near is None or not self._sym_test(lit[0])(near)
            return near is None or not self._sibling(nodes, near, node, side)
        if name == "precedes":
            return _order_key(a[0]) < _order_key(a[1])
        if name == "low":
            return a[0].hi[2] <= g.lo[2] + 0.25 * g.size[2]
        if name == "sticks_out":
            side = lit[0]
            ax = {"left": 0, "right": 0, "front": 1, "back": 1, "below": 2, "above": 2}[side]
            node = a[0]
            others = [n for n in nodes.values() if n.nid != node.nid and not n.generated]
            if not others:
                return False
            if side in ("left", "front", "below"):
                edge = min(n.lo[ax] for n in others)
                out = edge - node.lo[ax]
            else:
                edge = max(n.hi[ax] for n in others)
                out = node.hi[ax] - edge
            return out >= 0.5 * (node.hi[ax] - node.lo[ax])
        if name in ("flanked", "unflanked"):
            node = a[0]
            sym_ok = self._sym_test(lit[0])
            others = [n for n in nodes.values() if n.nid != node.nid and sym_ok(n)]
            if name == "unflanked":
                return not any(SIDE_TEST[lit[1]](g, node, n) and self._facing(node, n, lit[1])
                               for n in others)
            ax = lit[1]
            sides = {"x": ("left", "right"), "y": ("front", "back"), "z": ("below", "above")}[ax]
            return all(any(SIDE_TEST[s](g, node, n) and self._facing(node, n, s) for n in others)
                       for s in sides)
        if name in ("bounded", "has_neighbour", "no_neighbour"):
            node = a[0]
            if node.generated:
                return True
            matched = {x.nid for x in assign.values()}
            sym_ok = self._sym_test(lit[0])
            if name == "bounded":
                ax = lit[1]
                sides = {"x": ("left", "right"), "y": ("front", "back"), "z": ("below", "above")}[ax]
                return all(any(sym_ok(n) and SIDE_TEST[s](g, node, n)
                               for n in self.neighbours(nodes, node) if n.nid not in matched)
                           for s in sides)
            found = any(sym_ok(n) and SIDE_TEST[lit[1]](g, node, n)
                        for n in self.neighbours(nodes, node))
            return found if name == "has_neighbour" else not found
        raise AssertionError(name)

    def _beyond(self, a: PNode, n: PNode, side: str) -> bool:
        """n lies wholly past a on ``side`` (it may overlap a by less than half a)."""
        ax, sign = {"left": (0, -1), "right": (0, 1), "front": (1, -1), "back": (1, 1),
                    "below": (2, -1), "above": (2, 1)}[side]
        t = self.geo.tol
        if sign > 0:
            return n.c[ax] > a.hi[ax] and n.lo[ax] >= a.c[ax] - t
        return n.c[ax] < a.lo[ax] and n.hi[ax] <= a.c[ax] + t

    def _nearest(self, nodes, a: PNode, side: str):
        """The nearest node facing a on ``side`` (overlapping it across the other axes)."""
        ax, sign = {"left": (0, -1), "right": (0, 1), "front": (1, -1), "back": (1, 1),
                    "below": (2, -1), "above": (2, 1)}[side]
        best, best_gap = None, None
        for n in nodes.values():
            if n.nid == a.nid or n.generated or not self._beyond(a, n, side):
                continue
            if not all(self.geo.overlaps(a, n, k) for k in range(3) if k != ax):
                continue
            gap = (n.lo[ax] - a.hi[ax]) if sign > 0 else (a.lo[ax] - n.hi[ax])
            if best is None or (gap, n.nid) < (best_gap, best.nid):
                best, best_gap = n, gap
        return best

    def _sibling(self, nodes, n: PNode, a: PNode, side: str) -> bool:
        """n is another piece like a in the same run (a shelf among shelves): a terminal
        of a's kind with a node of its kind, or a nonterminal, beyond it on both sides."""
        if not n.terminal or n.sym != a.sym:
            return False
        opposite = {"left": "right", "right": "left", "front": "back", "back": "front",
                    "below": "above", "above": "below"}
        for sd in (side, opposite[side]):
            m = self._nearest(nodes, n, sd)
            if m is None or not (m.sym == a.sym or not m.terminal):
                return False
        return True

    def _facing(self, a: PNode, b: PNode, side: str) -> bool:
        """b overlaps a across the other axes of ``side`` (it is beside a, not off to one side)."""
        ax = {"left": 0, "right": 0, "front": 1, "back": 1, "below": 2, "above": 2}.get(side)
        if ax is None:
            return True
        return all(self.geo.overlaps(a, b, k) for k in range(3) if k != ax)

    def _sym_test(self, symbol: str):
        """Does a node stand for ``symbol`` (a supertype, a terminal, a nonterminal or *)?"""
        if symbol == "*":
            return lambda n: True
        sup = self.g.super_of(symbol)
        if symbol in self.nonterminals:
            return lambda n: (not n.terminal) and n.sym == symbol
        return lambda n: n.terminal and sup in self.kinds_of.get(n.sym, ())

    def alive(self, nodes, made: PNode) -> bool:
        """Can some rule still take this new node?  (Only terminal contact partners are
        checked: a nonterminal partner may still be made.)"""
        if made.sym == self.g.start:
            return True
        uses = self.consumers.get(made.sym, [])
        if not uses:
            return False
        for needs in uses:
            if not needs:
                return True
            neigh = self.neighbours(nodes, made)
            if all(any(n.terminal and sym in self.kinds_of.get(n.sym, ()) for n in neigh)
                   for sym in needs):
                return True
        return False

    def contract(self, nodes, rule: Rule, m: dict):
        real = [x for x in m.values() if not x.generated]
        lo = tuple(min(x.lo[k] for x in m.values()) for k in range(3))
        hi = tuple(max(x.hi[k] for x in m.values()) for k in range(3))
        made = PNode(nid=self.next_id, sym=rule.lhs, prims=frozenset().union(*(x.prims for x in real)),
                     lo=lo, hi=hi, terminal=False)
        self.next_id += 1
        new = {k: v for k, v in nodes.items() if all(v.nid != x.nid for x in real)}
        new[made.nid] = made
        return new, Applied(rule=rule, mapping=dict(m), made=made)

    def solve(self, nodes, trail):
        if len(nodes) == 1:
            only = next(iter(nodes.values()))
            if only.sym == self.g.start and not only.terminal:
                return trail
        key = self.key(nodes)
        if key in self.failed:
            return None
        if self.best_nodes is None or len(nodes) < len(self.best_nodes):
            self.best_nodes = nodes
        for rule in self.rules:
            if rule.lhs == self.g.start and len(rule.rhs) < len(nodes) - len(rule.optional):
                continue  # the start rule must take every node that is left
            for m in self.matches(rule, nodes):
                if rule.lhs == self.g.start and len([x for x in m.values() if not x.generated]) != len(nodes):
                    continue
                new, app = self.contract(nodes, rule, m)
                if not self.alive(new, app.made):
                    continue
                found = self.solve(new, trail + [app])
                if found is not None:
                    return found
        self.failed.add(key)
        return None


# ---------------------------------------------------------------- results

def _result(grammar: Grammar, graph: PrimitiveGraph, trail: list[Applied], geo: Geometry) -> ParseResult:
    res = ParseResult(ok=True, grammar=grammar.name, grammar_sha256=grammar.sha256,
                      furniture_type=grammar.furniture_type, variant=graph.variant, graph=graph)
    res.applied = trail
    base_rules = {r.id: r for r in grammar.rules}
    gen_count = 0
    joints = {}
    keys: dict = {}  # (step index, rhs node name) -> primitive id or generated key
    for idx, app in enumerate(trail):
        times = len(app.mapping) if app.rule.collect else 1
        res.derivation += list(app.rule.epsilon) + [app.rule.base or app.rule.id] * times
        base = base_rules[app.rule.base or app.rule.id]
        for raw_name, node in app.mapping.items():
            name = raw_name.split("#")[0]
            sym = base.symbol(name)
            if sym in grammar.nonterminals:
                continue
            label = base.labels.get(name, sym)
            if node.generated:
                gen_count += 1
                src_name, ax = base.mirror_of[name]
                src = app.mapping[src_name]
                res.completed.append({
                    "key": f"G{gen_count}", "role": sym, "label": label,
                    "min_mm": list(node.lo), "max_mm": list(node.hi),
                    "mirror_of": sorted(src.prims)[0] if src.prims else None,
                    "axis": ax, "rule": base.id,
                })
                node_key = f"G{gen_count}"
            else:
                (pid,) = node.prims
                res.roles[pid] = sym
                res.labels[pid] = label
                node_key = pid
            keys[(idx, raw_name)] = node_key
        for a, b in base.joints:
            ka, kb = keys.get((idx, a)), keys.get((idx, b))
            if ka is not None and kb is not None:
                joints[(ka, kb)] = "rule " + base.id
    # joints between labelled primitives that touch: the rules' directions, else the
    # geometry when one part clearly runs through the other, else the grammar's
    # defaults by part name, else the smaller part butts against the larger
    defaults = {(a, b) for a, b in grammar.joint_defaults}
    prims = graph.primitives
    for a, b in graph.contacts:
        if a not in res.labels or b not in res.labels:
            continue
        if (a, b) in joints or (b, a) in joints:
            continue
        through = runs_through(prims.by_id(a), prims.by_id(b))
        la, lb = res.labels[a], res.labels[b]
        if through == "a":
            joints[(b, a)] = "geometry"
        elif through == "b":
            joints[(a, b)] = "geometry"
        elif (la, lb) in defaults:
            joints[(a, b)] = "default"
        elif (lb, la) in defaults:
            joints[(b, a)] = "default"
        else:
            va = prims.by_id(a).voxels
            vb = prims.by_id(b).voxels
            joints[(a, b) if (va, a) < (vb, b) else (b, a)] = "size"
    res.joints = sorted([a, b, s] for (a, b), s in joints.items()
                        if isinstance(a, int) and isinstance(b, int))
    res.steps = assembly_steps(trail, grammar, keys)
    return res


def runs_through(pa, pb) -> str:
    """'a' or 'b' when that primitive extends past the other on both sides along an
    axis where the other does not extend at all (a T-joint); '' when unclear (an L)."""
    lo = [max(x, y) for x, y in zip(pa.lo, pb.lo)]
    hi = [min(x, y) for x, y in zip(pa.hi, pb.hi)]

    def both_sides(p, k):
        return p.lo[k] < lo[k] and p.hi[k] > hi[k]

    def beyond(p, k):
        return p.lo[k] < lo[k] or p.hi[k] > hi[k]

    a_through = any(both_sides(pa, k) and not beyond(pb, k) for k in range(3))
    b_through = any(both_sides(pb, k) and not beyond(pa, k) for k in range(3))
    if a_through and not b_through:
        return "a"
    if b_through and not a_through:
        return "b"
    return ""


def assembly_steps(trail: list[Applied], grammar: Grammar, keys: dict) -> list[list]:
    """Section 3.2.3, literally: the forward rule sequence (empty rules included),
    consecutive applications of one rule merged into a step, the parts (terminal
    symbols) present after each step, and a step dropped when it adds nothing.
    Each step lists the parts it adds, in the order the rules placed them.
    """
    base_rules = {r.id: r for r in grammar.rules}
    sequence = []  # (rule id, trail index or None for an empty rule)
    for idx in reversed(range(len(trail))):
        app = trail[idx]
        sequence.append((app.rule.base or app.rule.id, idx))
        sequence += [(e, None) for e in app.rule.epsilon]
    groups: list[tuple[str, list]] = []
    for rid, idx in sequence:
        if groups and groups[-1][0] == rid:
            groups[-1][1].append(idx)
        else:
            groups.append((rid, [idx]))
    steps = []
    for rid, idxs in groups:
        added = []
        for idx in idxs:
            if idx is None:
                continue
            for name in trail[idx].mapping:
                if (idx, name) in keys:
                    added.append(keys[(idx, name)])
        if added:
            steps.append(added)
    return steps


def parse_graph(grammar: Grammar, graph: PrimitiveGraph, budget: Budget) -> ParseResult:
    t0 = time.perf_counter()
    reason = ""
    trail = None
    # the regular rules first; the fallback rules (the paper's extra rules 17-19)
    # only for a model the regular rules cannot derive
    passes = [False, True] if any(r.fallback for r in grammar.rules) else [False]
    for fallback in passes:
        tracer = Tracer(grammar, graph, budget, fallback=fallback)
        nodes = tracer.initial()
        try:
            trail = tracer.solve(nodes, [])
        except _OutOfBudget:
            trail = None
            reason = f"search limit reached after {budget.steps} matching steps"
            break
        if trail is not None:
            break
    if trail is not None:
        res = _result(grammar, graph, trail, tracer.geo)
    else:
        best = tracer.best_nodes or nodes
        left = sorted(p for n in best.values() if n.terminal for p in n.prims)
        near = max(tracer.near.items(), key=lambda kv: (kv[1][0] / max(1, kv[1][1]), kv[0]),
                   default=(None, (0, 0)))
        prims = graph.primitives
        desc = ", ".join(_describe(prims, p) for p in left[:6]) + (" ..." if len(left) > 6 else "")
        if not reason:
            reason = (f"{len(left)} primitive(s) left unmatched: {desc}" if left
                      else "the parts do not fit together as any rule says")
        res = ParseResult(ok=False, grammar=grammar.name, grammar_sha256=grammar.sha256,
                          furniture_type=grammar.furniture_type, reason=reason,
                          unmatched=left, variant=graph.variant, graph=graph)
        if near[0] is not None:
            res.nearest = f"rule {near[0]} ({near[1][0]} of {near[1][1]} nodes matched)"
    res.search_steps = budget.steps
    res.seconds = time.perf_counter() - t0
    return res


def _describe(prims, pid: int) -> str:
    p = prims.by_id(pid)
    lo, hi = prims.box_mm(p)
    size = "x".join(f"{v:.0f}" for v in (hi - lo))
    names = {"h": "horizontal panel", "v": "vertical side panel", "f": "front-facing panel",
             "leg": "leg", "pole": "pole", "disc": "disc", "handle": "handle", "block": "block",
             "wheel": "wheel"}
    return f"P{pid} ({names.get(p.kind, p.kind)} {size} mm)"


def load_builtin(name_or_type: str) -> list[Grammar]:
    out = []
    for p in builtin_grammars():
        g = load_grammar(p)
        if g.name == name_or_type or g.furniture_type == name_or_type or name_or_type == "auto":
            if g.name.endswith("-2d"):
                continue
            out.append(g)
    return out


def parse(analysis, furniture_type: str = "auto", grammars: list[Grammar] | None = None,
          max_steps: int = LIMITS.max_parse_steps, time_limit_s: float = 5.0) -> ParseResult:
    """Parse every primitive graph with every candidate grammar; the first that reaches S.

    With ``--type auto`` every grammar is tried; when several parse, the tie is
    broken by the model's proportions against real products of each type, then
    by fewer completed parts (docs/parsing.md).
    """
    from .orient import proportion_distance

    grammars = grammars if grammars is not None else load_builtin(furniture_type)
    if not grammars:
        raise ParseError(f"no grammar for furniture type {furniture_type!r}")
    results = []
    deadline = time.perf_counter() + time_limit_s
    for g in grammars:
        budget = Budget(max_steps=max_steps, deadline=deadline)
        best = None
        for gi, graph in enumerate(analysis.graphs.graphs):
            r = parse_graph(g, graph, budget)
            r.graph_index = gi
            if r.ok:
                best = r
                break
            if best is None or len(r.unmatched) < len(best.unmatched):
                best = r
            if budget.steps > max_steps:
                break
        results.append(best)
    tried = [[r.grammar, r.ok, r.reason] for r in results]
    ok = [r for r in results if r.ok]
    if ok:
        size = analysis.placed.extents_mm
        def rank(r):
            prop = proportion_distance(size, r.furniture_type) if r.furniture_type else 0.0
            return (round(prop, 3), len(r.completed), r.grammar)
        chosen = min(ok, key=rank)
    else:
        chosen = min(results, key=lambda r: (len(r.unmatched), r.grammar))
    chosen.tried = tried
    return chosen
