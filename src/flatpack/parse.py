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
from dataclasses import dataclass, field, replace

import numpy as np

from .constants import LIMITS
from .errors import ParseError
from .grammar import Grammar, Rule, augment, builtin_grammars, load_grammar
from .records import PANEL_KIND, PrimitiveGraph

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
    roles: frozenset = frozenset()  # terminal symbols of the parts gathered in a nonterminal
    c: tuple = field(default=(), compare=False)  # the centre, set from the box

    def __post_init__(self):
        object.__setattr__(self, "c", tuple((a + b) / 2 for a, b in zip(self.lo, self.hi)))


@dataclass(frozen=True)
class Applied:
    """One backward step: a rule, the nodes it matched, the node it made."""

    rule: Rule
    mapping: dict  # rhs node name -> PNode (generated nodes included)
    made: PNode


@dataclass
class Budget:
    """Matching steps, which decide where a search stops, and a safety deadline on
    ``Budget.clock`` (the CPU seconds of this process) against steps far dearer than
    usual.  Shares are handed out in steps, never in seconds, so a loaded or slow
    machine makes a search slower but never changes which tier (and so which
    derivation) it ends in."""
    max_steps: int
    deadline: float
    steps: int = 0

    clock = staticmethod(time.process_time)

    @classmethod
    def within(cls, max_steps: int, seconds: float, steps: int = 0) -> Budget:
        return cls(max_steps=max_steps, deadline=cls.clock() + seconds, steps=steps)

    def share(self, parts: int) -> Budget:
        """One of ``parts`` equal shares of the steps left, under the same deadline."""
        left = max(1, (self.max_steps - self.steps) // max(1, parts))
        return Budget(max_steps=self.steps + left, deadline=self.deadline, steps=self.steps)

    def spent(self) -> bool:
        return self.steps >= self.max_steps or self.clock() > self.deadline

    def tick(self) -> None:
        self.steps += 1
        if self.steps > self.max_steps or (self.steps % 256 == 0 and self.clock() > self.deadline):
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
        shorter one: boxes grown into a neighbour's thickness do not count as beside it.
        A range thinner than the tolerance (a panel one voxel thick, seen edge on) counts
        when it lies wholly inside the other."""
        ov = min(a.hi[ax], b.hi[ax]) - max(a.lo[ax], b.lo[ax])
        short = min(a.hi[ax] - a.lo[ax], b.hi[ax] - b.lo[ax])
        return ov >= 0.25 * short and (ov > self.tol or 0 < short <= ov + 1e-6)

    def level(self, a, b, ax):
        t = self.tol
        return abs(a.lo[ax] - b.lo[ax]) <= t and abs(a.hi[ax] - b.hi[ax]) <= t

    def smaller(self, a, b, ax):
        return (a.hi[ax] - a.lo[ax]) < (b.hi[ax] - b.lo[ax])

    def as_deep(self, a, b):
        """a is at least half as deep (across y) as b: a cabinet's side carries its top
        over most of its depth, a table's end frame stands under the middle of it."""
        return (a.hi[1] - a.lo[1]) >= 0.5 * (b.hi[1] - b.lo[1])

    def proud(self, a, b):
        """a stands out before b's face by less than b is wide or tall: a handle on a
        front, not a rail running away from it (a side apron beside a back apron)."""
        face = min(b.hi[0] - b.lo[0], b.hi[2] - b.lo[2])
        return a.hi[1] - a.lo[1] < max(face, self.tol)

    def on_floor(self, a):
        return a.lo[2] <= self.lo[2] + self.tol

    def near_top(self, a):
        return a.hi[2] >= self.hi[2] - max(self.tol, 0.02 * self.size[2])

    def tall(self, a):
        return (a.hi[2] - a.lo[2]) >= 0.5 * self.size[2]

    def upright(self, a):
        """Not a stick lying along: a stick (its longest extent three times its next) is
        upright when that extent is its height; a panel or a block always is."""
        size = [a.hi[k] - a.lo[k] for k in range(3)]
        first, second = sorted(size, reverse=True)[:2]
        return first < 3 * second or size[2] >= first

    def elongated(self, a):
        """Seen from above, twice as long as it is wide: a board or a rail along, not a
        foot or a post about square in plan."""
        w, d = a.hi[0] - a.lo[0], a.hi[1] - a.lo[1]
        return max(w, d) >= 2 * min(w, d)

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


SIDE_AX = {"left": (0, -1), "right": (0, 1), "front": (1, -1), "back": (1, 1),
           "below": (2, -1), "above": (2, 1)}
OPPOSITE = {"left": "right", "right": "left", "front": "back", "back": "front",
            "below": "above", "above": "below"}

SIDE_TEST = {
    "below": lambda g, a, n: g.below(n, a), "above": lambda g, a, n: g.below(a, n),
    "left": lambda g, a, n: g.left_of(n, a), "right": lambda g, a, n: g.left_of(a, n),
    "front": lambda g, a, n: g.front_of(n, a), "back": lambda g, a, n: g.front_of(a, n),
    "any": lambda g, a, n: True,
}


# ---------------------------------------------------------------- the search

# the relations read off the nodes' boxes alone: (geometry, nodes, literals) -> bool
GEOMETRIC = {
    "below": lambda g, a, lit: g.below(a[0], a[1]),
    "above": lambda g, a, lit: g.below(a[1], a[0]),
    "left_of": lambda g, a, lit: g.left_of(a[0], a[1]),
    "right_of": lambda g, a, lit: g.left_of(a[1], a[0]),
    "front_of": lambda g, a, lit: g.front_of(a[0], a[1]),
    "behind": lambda g, a, lit: g.front_of(a[1], a[0]),
    "spans": lambda g, a, lit: g.spans(a[0], a[1], a[2], AX[lit[0]]),
    "between": lambda g, a, lit: g.between(a[0], a[1], a[2], AX[lit[0]]),
    "within": lambda g, a, lit: g.within(a[0], a[1], AX[lit[0]]),
    "overlaps": lambda g, a, lit: g.overlaps(a[0], a[1], AX[lit[0]]),
    "level": lambda g, a, lit: g.level(a[0], a[1], AX[lit[0]]),
    "smaller": lambda g, a, lit: g.smaller(a[0], a[1], AX[lit[0]]),
    "as_deep": lambda g, a, lit: g.as_deep(a[0], a[1]),
    "proud": lambda g, a, lit: g.proud(a[0], a[1]),
    "on_floor": lambda g, a, lit: g.on_floor(a[0]),
    "off_floor": lambda g, a, lit: not g.on_floor(a[0]),
    "near_top": lambda g, a, lit: g.near_top(a[0]),
    "tall": lambda g, a, lit: g.tall(a[0]),
    "upright": lambda g, a, lit: g.upright(a[0]),
    "elongated": lambda g, a, lit: g.elongated(a[0]),
    "long": lambda g, a, lit: g.long(a[0], AX[lit[0]]),
    "centred": lambda g, a, lit: g.centred(a[0], AX[lit[0]]),
    "low": lambda g, a, lit: a[0].hi[2] <= g.lo[2] + 0.25 * g.size[2],
    "at_back": lambda g, a, lit: g.at_back(a[0], a[1]),
    "at_front": lambda g, a, lit: g.at_front(a[0], a[1]),
    "in_back": lambda g, a, lit: a[0].c[1] > g.centre[1],
    "in_front": lambda g, a, lit: a[0].c[1] < g.centre[1],
    "covers": lambda g, a, lit: g.covers(a[0], a[1], lit[0]),
    "mirror": lambda g, a, lit: g.mirror(a[0], a[1], AX[lit[0]]),
}


class State:
    """One state of the search: the current nodes, with the lookups the matcher repeats
    (candidates per symbol, neighbours, nearest node per side) computed once."""

    __slots__ = ("nodes", "cand", "nb", "nbid", "owner", "near", "held")

    def __init__(self, nodes: dict):
        self.nodes = nodes
        self.cand: dict = {}
        self.nb: dict = {}
        self.nbid: dict = {}  # node id -> the ids of its neighbours
        self.owner: dict | None = None  # primitive id -> the id of the node holding it
        self.near: dict = {}
        self.held: dict = {}  # unique role -> some nonterminal already holds it


class Tracer:
    def __init__(self, grammar: Grammar, graph: PrimitiveGraph, budget: Budget,
                 fallback: bool = False):
        self.g = grammar
        self.all_rules = tuple(r for r in augment(grammar) if fallback or not r.fallback)
        self.rules = self.all_rules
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
        self._touch: dict = {}
        self._areas: dict = {}  # primitives -> their side area (y-z), for _mean_depth
        # which rules consume each nonterminal, and whether each use needs the node to
        # touch a terminal of some symbol (a dead node -- one no rule can ever take -- is
        # never made: the search would explore every subset of such nodes)
        self._index_consumers()
        # a collecting rule makes one list node; a second one of the same symbol is dead
        # unless some rule takes two nodes of that symbol
        multi = set()
        for r in self.rules:
            syms = [s for _, s in r.rhs]
            multi |= {s for s in syms if syms.count(s) > 1}
        self.single_list = {r.lhs for r in self.rules if r.collect} - multi
        # which grammar supertype symbols a lexer kind can stand for
        self.kinds_of = {}
        for sym in set(grammar.super_of(t) for t in grammar.terminals):
            for k in grammar.kinds_for(sym):
                self.kinds_of.setdefault(k, set()).add(sym)
        self.together = self._together()
        self._symtest: dict = {}
        self._plans: dict = {}
        self.positions: dict = {}  # primitive id -> the rule positions it may fill
        # (rule id, node name) -> ids of the primitives that may fill it (once ``untakeable``
        # has looked at the nodes)
        self.fits: dict | None = None
        self.position_needs: dict = {}
        self.position_live: dict = {}
        self.attached: dict = {}  # trim primitive id -> host primitive id
        self.stable_leaf: set = set()
        self._witness: dict = {}  # leaf-only primitive id -> (rule, a match that took it)
        self.leaf_only: set = set()
        self.relaxed = False  # relations that may still come true count as true
        self.goals = self._leaf_goals()
        # the needed leaf-made nodes first (the top): once the top is made, no other
        # board still stands for it, and whatever hangs from it has one place to hang
        goal_syms = {sym for sym, _, _ in self.goals}
        self.all_rules = tuple(sorted(self.all_rules, key=lambda r: r.lhs not in goal_syms))
        self.rules = self.all_rules
        self.unique_roles = self._unique_roles()
        self._state: State | None = None  # the state relations are being tested in

    def _together(self) -> set:
        """Pairs of nonterminals that can stand side by side in one sentential form: some
        rule derives one from one node of its right side and the other from another (or,
        for a list rule, from two of its items).  A state holding a pair that cannot is
        no step of any derivation (a G of an open shelf unit beside an X of a carcass)."""
        reach = {a: {a} for a in self.nonterminals}
        changed = True
        while changed:
            changed = False
            for r in self.rules:
                for _, s in r.rhs:
                    if s in self.nonterminals and not reach[s] <= reach[r.lhs]:
                        reach[r.lhs] |= reach[s]
                        changed = True
        pairs = set()
        for r in self.rules:
            subs = [reach[s] for _, s in r.rhs if s in self.nonterminals]
            if r.collect:
                subs = subs * 2
            for i, a in enumerate(subs):
                for b in subs[i + 1:]:
                    pairs |= {frozenset((x, y)) for x in a for y in b}
        return pairs

    def _unique_roles(self) -> set:
        """Terminal symbols a derivation holds at most once (the tabletop): once a
        nonterminal holds one, no other primitive may still stand for it in a relation
        (the hutch's shelf is no top for a case wall to hang from)."""
        occ = {self.g.start: 1}  # an upper bound of each symbol's count, 2 meaning many
        for _ in range(len(self.nonterminals) + 2):
            new = {self.g.start: 1}
            for lhs in {r.lhs for r in self.rules}:
                n = occ.get(lhs, 0)
                if not n:
                    continue
                most: dict = {}
                for r in self.rules:
                    if r.lhs != lhs:
                        continue
                    syms = [x for _, x in r.rhs]
                    for x in set(syms):
                        k = 2 if r.collect else syms.count(x)
                        most[x] = max(most.get(x, 0), k)
                for x, k in most.items():
                    new[x] = min(2, new.get(x, 0) + n * k)
            if new == occ:
                break
            occ = new
        return {x for x, n in occ.items() if n == 1 and x not in self.nonterminals}

    def _held(self, sym: str) -> bool:
        st = self._state
        if st is None:
            return False
        got = st.held.get(sym)
        if got is None:
            got = any(not n.terminal and sym in n.roles for n in st.nodes.values())
            st.held[sym] = got
        return got

    def _leaf_goals(self) -> list:
        """The nonterminals every derivation needs (on the right of every start rule) that
        only leaf rules make (the tabletop): [(symbol, its rules, the roles they give)]."""
        starts = [r for r in self.rules if r.lhs == self.g.start]
        need = set.intersection(*[{s for n, s in r.rhs if n not in r.optional} for r in starts]) \
            if starts else set()
        out = []
        for sym in sorted(need & self.nonterminals):
            rules = [r for r in self.rules if r.lhs == sym]
            if rules and all(s not in self.nonterminals for r in rules for _, s in r.rhs):
                out.append((sym, rules, frozenset(s for r in rules for _, s in r.rhs)))
        return out

    def goal_dead(self, st: State) -> bool:
        """Is a needed leaf-made nonterminal (the tabletop) neither made nor still makeable?
        Taking the only board that could be the top as a pedestal's bottom leaves a
        state no derivation completes; without this test the search explores every way
        of reducing the rest before it finds out."""
        for _sym, rules, roles in self.goals:
            if any(not n.terminal and not roles.isdisjoint(n.roles) for n in st.nodes.values()):
                continue  # made, and maybe taken into a larger node already
            self.relaxed = True
            try:
                if not any(next(iter(self.matches(r, st)), None) is not None for r in rules):
                    return True
            finally:
                self.relaxed = False
        return False

    def apart(self, nodes, made: PNode) -> bool:
        """Does the node just made stand beside a nonterminal it never can?"""
        together = self.together
        return any(not n.terminal and n.nid != made.nid
                   and frozenset((n.sym, made.sym)) not in together for n in nodes.values())

    # -- nodes and adjacency
    def initial(self):
        nodes = {}
        prims = self.graph.primitives
        for p in prims.items:
            lo, hi = prims.box_mm(p)
            nodes[p.id] = PNode(nid=p.id, sym=p.kind, prims=frozenset([p.id]),
                                lo=tuple(float(v) for v in lo), hi=tuple(float(v) for v in hi),
                                terminal=True)
        return nodes

    def touching(self, a: PNode, b: PNode) -> bool:
        if a.generated or b.generated:
            return False
        key = (a.nid, b.nid) if a.nid < b.nid else (b.nid, a.nid)
        hit = self._touch.get(key)
        if hit is None:
            adj = self.adj
            hit = any(not adj[p].isdisjoint(b.prims) for p in a.prims)
            self._touch[key] = hit
        return hit

    def neighbours(self, st: State, a: PNode):
        """The nodes touching ``a`` (in no particular order), read off the contacts of
        its primitives."""
        got = st.nb.get(a.nid)
        if got is None:
            ids = self.neighbour_ids(st, a)
            got = [st.nodes[i] for i in sorted(ids)]
            st.nb[a.nid] = got
        return got

    def neighbour_ids(self, st: State, a: PNode) -> set:
        got = st.nbid.get(a.nid)
        if got is None:
            got = set()
            if not a.generated:
                if st.owner is None:
                    st.owner = {p: n.nid for n in st.nodes.values() for p in n.prims}
                owner, adj = st.owner, self.adj
                got = {owner[q] for p in a.prims for q in adj[p] if q in owner} - {a.nid}
            st.nbid[a.nid] = got
        return got

    def accepts(self, sym: str, node: PNode) -> bool:
        if sym in self.nonterminals:
            return (not node.terminal) and node.sym == sym
        return node.terminal and sym in self.kinds_of.get(node.sym, ())

    def candidates(self, st: State, sym: str):
        got = st.cand.get(sym)
        if got is None:
            got = [x for x in sorted(st.nodes.values(), key=lambda x: x.nid) if self.accepts(sym, x)]
            st.cand[sym] = got
        return got

    def attach(self, nodes, attached: dict):
        """Nodes with each attached piece inside its host: the host's box takes the
        piece in (a leg with its foot stands on the floor) and its contacts."""
        out = {k: v for k, v in nodes.items() if k not in attached}
        self._touch.clear()  # a host keeps its id, not its primitives
        for t, h in attached.items():
            seen = {t}
            while h in attached and h not in seen:  # a piece attached to a piece: its host
                seen.add(h)
                h = attached[h]
            if h not in out:
                continue  # a ring of pieces: none is a host
            host, piece = out[h], nodes[t]
            out[h] = PNode(nid=host.nid, sym=host.sym, prims=host.prims | piece.prims,
                           lo=tuple(min(a, b) for a, b in zip(host.lo, piece.lo)),
                           hi=tuple(max(a, b) for a, b in zip(host.hi, piece.hi)),
                           terminal=True)
        return out

    @staticmethod
    def key(nodes):
        return frozenset((n.sym, n.prims) for n in nodes.values())

    def _index_consumers(self) -> None:
        """Which rules consume each nonterminal, and whether each use needs the node to
        touch a terminal of some symbol."""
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
                self.consumers.setdefault(sym, []).append((r, needs))

    def _prune_rules(self, nodes) -> None:
        """Keep only the rules some derivation could use.  A rule can fire when each of its
        required terminal positions has a primitive that may fill it and each nonterminal
        of its right side can be made; it is of use when its left side is the start or
        the right side of a rule of use.  A desk grammar's hutch rules, on a table with
        nothing that could be a hutch's side, then never make a hutch compartment the
        search would carry about (ikea liden)."""
        filled = {(r.id, name) for x in nodes.values() for r, name, _ in self.positions[x.nid]}

        made: set = set()  # nonterminals some firable rule makes

        def can_fire(r):
            return all(name in r.optional or (sym in made if sym in self.nonterminals
                                              else (r.id, name) in filled)
                       for name, sym in r.rhs)

        changed = True
        while changed:
            changed = False
            for r in self.all_rules:
                if r.lhs not in made and can_fire(r):
                    made.add(r.lhs)
                    changed = True
        if self.g.start not in made:
            return  # no derivation at all: the search runs, to say what came nearest
        firable = [r for r in self.all_rules if can_fire(r)]
        wanted, used = {self.g.start}, set()
        changed = True
        while changed:
            changed = False
            for r in firable:
                if r.id not in used and r.lhs in wanted:
                    used.add(r.id)
                    wanted |= {sym for _, sym in r.rhs if sym in self.nonterminals}
                    changed = True
        self.rules = tuple(r for r in self.all_rules if r.id in used)
        self._index_consumers()

    # -- fail fast: a primitive no rule can ever take
    STATIC_UNARY = ("on_floor", "off_floor", "in_front", "in_back", "near_top", "tall", "upright", "elongated", "long",
                    "centred", "low", "rail", "strip")
    # about the node and its neighbours' kinds: true on the primitives as they are, or never
    NEIGHBOUR_UNARY = ("shallower", "over")

    def untakeable(self, nodes) -> list:
        """Primitives that no position of any rule accepts: wrong kind, or a relation of
        that position about the node alone (on the floor, tall, ...) that its box fails.
        No derivation can exist while one is left; the search is not started."""
        positions = []
        self.position_needs = {}
        self.position_live = {}
        st0 = State(nodes)
        for r in self.all_rules:
            for name, sym in r.rhs:
                if sym in self.nonterminals:
                    continue
                unary = [x for x in r.relations if x.name in self.STATIC_UNARY + self.NEIGHBOUR_UNARY
                         and x.nodes == (name,)]
                positions.append((r, sym, name, unary))
                needs = []
                for a, b in r.contacts:
                    other = b if a == name else a if b == name else None
                    if other is not None and r.symbol(other) not in self.nonterminals:
                        needs.append(r.symbol(other))
                self.position_needs[(r.id, name)] = needs
                # what the state round the node must still give it (a neighbour of a
                # kind, a top above): once false, false for good
                self.position_live[(r.id, name)] = [
                    x for x in r.relations if x.nodes == (name,) and x.name in self.PER_NODE
                    and x.name in self.MONOTONE]
        out = []
        self.positions = {}
        syms = {sym for _, sym, _, _ in positions}
        for x in nodes.values():
            ok = {sym for sym in syms if self.accepts(sym, x)}
            mine = [(r, name, sym) for r, sym, name, unary in positions
                    if sym in ok and all(self.relation(u, {name: x}, st0) for u in unary)]
            self.positions[x.nid] = mine
            if not mine:
                out.append(x)
        self._prune_rules(nodes)
        # by identity: comparing rules (and nodes) field by field made this the parser's
        # hot spot on large models (psb m859: 0.9 of its 1.2 s per reading)
        kept = {id(r) for r in self.rules}
        gone = {x.nid for x in out}
        for x in nodes.values():
            self.positions[x.nid] = [(r, name, sym) for r, name, sym in self.positions[x.nid]
                                     if id(r) in kept]
            if not self.positions[x.nid] and x.nid not in gone:
                out.append(x)
        self.fits = {}
        for x in nodes.values():
            for r, name, _sym in self.positions[x.nid]:
                self.fits.setdefault((r.id, name), set()).add(x.nid)
        self._leaf_only()
        return out

    # -- matching
    def matches(self, rule: Rule, st: State, pin: tuple | None = None):
        """Every way the rule's right side matches in this state (``pin``: (node name,
        node) fixes one node)."""
        if rule.collect:
            yield from self._collect(rule, st)
            return
        names, sym, optional, order, rel_at, con_at, touch_need = self._plan(rule)
        # a required node without candidates: no match (an optional one may be generated)
        if any(n not in optional and not self.candidates(st, sym[n]) for n in names):
            self._near_note(rule, 0, len(names))
            return
        assign: dict = {}
        used: set = set()
        best = [0]
        nodes = st.nodes

        def check(i):
            for a, b in con_at.get(i, ()):
                if not self.touching(assign[a], assign[b]):
                    return False
            for r in rel_at.get(i, ()):
                if not self.relation(r, assign, st):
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
            cands = self.position_candidates(st, rule, n, sym[n])
            if pin is not None and n == pin[0]:
                cands = [x for x in cands if x.nid == pin[1].nid]
            # restrict to neighbours of an assigned node it must touch
            for other in touch_need.get(n, ()):
                if not assign[other].generated:
                    nb = self.neighbour_ids(st, assign[other])
                    cands = [x for x in cands if x.nid in nb]
            for x in cands:
                if x.nid in used:
                    continue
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
        if pin is None:
            self._near_note(rule, best[0], len(names))

    def position_candidates(self, st: State, rule: Rule, name: str, sym: str) -> list:
        """The candidates for one node of a rule: for a terminal, only the primitives
        whose box passes the node's relations about itself alone (``untakeable`` found
        them), which a match would otherwise test again in every state."""
        if sym in self.nonterminals or self.fits is None:
            return self.candidates(st, sym)
        key = (rule.id, name)
        got = st.cand.get(key)
        if got is None:
            ok = self.fits.get(key, ())
            got = [x for x in self.candidates(st, sym) if x.nid in ok]
            st.cand[key] = got
        return got

    def _plan(self, rule: Rule):
        """The order in which a rule's nodes are matched, and where each contact and
        relation is checked: each node after one it must touch, when there is one, else
        required nonterminals first (they have few candidates), then file order."""
        key = rule.id
        got = self._plans.get(key)
        if got is not None:
            return got
        names = [n for n, _ in rule.rhs]
        sym = dict(rule.rhs)
        optional = set(rule.optional)
        order = []
        rest = list(names)
        while rest:
            pick = None
            for n in rest:
                if any((n, m) in rule.contacts or (m, n) in rule.contacts for m in order):
                    pick = n
                    break
            if pick is None:
                pick = min(rest, key=lambda n: (n in optional, sym[n] not in self.nonterminals,
                                                names.index(n)))
            order.append(pick)
            rest.remove(pick)
        pos = {n: i for i, n in enumerate(order)}
        rel_at: dict = {}
        for r in rule.relations:
            last = max(pos[n] for n in r.nodes)
            rel_at.setdefault(last, []).append(r)
        con_at: dict = {}
        for a, b in rule.contacts:
            con_at.setdefault(max(pos[a], pos[b]), []).append((a, b))
        touch_need: dict = {}
        for a, b in rule.contacts:
            if pos[a] < pos[b]:
                touch_need.setdefault(b, []).append(a)
            else:
                touch_need.setdefault(a, []).append(b)
        got = (names, sym, optional, order, rel_at, con_at, touch_need)
        self._plans[key] = got
        return got

    def _near_note(self, rule, matched, total):
        key = rule.base or rule.id
        if matched > self.near.get(key, (0, 0))[0]:
            self.near[key] = (matched, total)

    def _collect(self, rule: Rule, st: State):
        """A list rule: every eligible node at once (the recursive rule applied n times,
        without its n! orders and 2^n partial lists)."""
        if rule.lhs in self.single_list and any(
                not n.terminal and n.sym == rule.lhs for n in st.nodes.values()):
            return
        name, sym = rule.rhs[0]
        items = []
        for x in self.candidates(st, sym):
            self.budget.tick()
            if all(self.relation(r, {name: x}, st) for r in rule.relations):
                items.append(x)
        if items:
            yield {f"{name}#{i}": x for i, x in enumerate(items)}

    def _overlaps_real(self, gen: PNode, real: PNode) -> bool:
        """A generated part must not stand where a real part of its kind already is."""
        d = [min(gen.hi[k], real.hi[k]) - max(gen.lo[k], real.lo[k]) for k in range(3)]
        return all(x > 0 for x in d)

    # relations about one node and the state round it (its neighbours, the nodes above
    # it), not about the rest of a match: true or false once per state
    PER_NODE = frozenset(("bridges", "stands_on", "shallower", "under", "over", "not_over", "has_neighbour",
                          "no_neighbour", "flanked", "unflanked", "hangs_from"))

    def relation(self, r, assign, st) -> bool:
        if self.relaxed and r.name not in self.MONOTONE:
            return True
        self._state = st
        name = r.name
        simple = GEOMETRIC.get(name)
        if simple is not None:
            return simple(self.geo, [assign[n] for n in r.nodes], r.literals)
        if name in self.PER_NODE:
            node = assign[r.nodes[0]]
            if node.generated:  # nid -1: not a key
                return self._relation(r, assign, st)
            key = (name, node.nid, r.literals)
            got = st.near.get(key)
            if got is None:
                got = self._relation(r, assign, st)
                st.near[key] = got
            return got
        return self._relation(r, assign, st)

    def _relation(self, r, assign, st) -> bool:
        g = self.geo
        a = [assign[n] for n in r.nodes]
        lit = r.literals
        name = r.name
        if name in ("nearest", "nearest_not", "nearest_free", "settled"):
            node = a[0]
            if node.generated:
                return True
            side = lit[-1]
            near = self._nearest(st, node, side)
            if name == "nearest":
                return near is not None and near.nid == a[1].nid
            if name == "nearest_not":
                return near is None or not self._sym_test(lit[0])(near)
            if name == "nearest_free":
                return near is None or not near.terminal or not self._sym_test(lit[0])(near)
            return near is None or not self._sibling(st, near, node, side)
        if name == "rail":
            return (a[0].hi[2] - a[0].lo[2]) <= g.size[2] / 3
        if name == "strip":  # a rail, not a drawer front: eight times as long as it is wide
            ext = sorted(a[0].hi[k] - a[0].lo[k] for k in range(3))
            return ext[2] >= 8 * ext[1]
        if name == "bridges":
            node = a[0]
            if node.generated:
                return True
            # along its length, or across the box of a diagonal brace between two legs
            sym_ok = self._sym_test(lit[0])
            ends = [n for n in self.neighbours(st, node) if sym_ok(n)]
            return any(max(n.c[k] for n in ends) - min(n.c[k] for n in ends)
                       >= 0.5 * (node.hi[k] - node.lo[k]) > 0 for k in range(3)) if ends else False
        if name in ("stands_on", "shallower"):
            node = a[0]
            if node.generated:
                return True
            sym_ok = self._sym_test(lit[0])
            if name == "stands_on":
                # a neighbour below, much longer than a is thick across some horizontal
                # axis: a rail or a shelf it stands on, not a foot the size of its own end
                def fits(n):
                    return any((n.hi[k] - n.lo[k]) >= 3 * (node.hi[k] - node.lo[k]) for k in (0, 1))
            else:
                # a neighbour below a quarter deeper or more: a hutch on the back of a desk
                # top, not the upper frame of a table as deep as its lower shelf.  A side
                # that slopes back (deep at the desk top, shallow at the hutch's top) is
                # as deep as it is on average: its area over its height
                depth = self._mean_depth(node)

                def fits(n):
                    return depth <= 0.75 * (n.hi[1] - n.lo[1])
            return any(sym_ok(n) and g.below(n, node) and fits(n)
                       for n in self.neighbours(st, node))
        if name == "hangs_from":
            node = a[0]
            if node.generated:
                return True
            sym_ok = self._sym_test(lit[0])
            # a rail of the frame under a top: a third of the top's height at most (not
            # the piece's: a hutch on a desk doubles it, psb m768, m772).  The top's upper
            # face: the node may hold parts hung under it as trims (psb m914's posts)
            return any(sym_ok(n) and g.below(node, n)
                       and node.hi[2] - node.lo[2] <= (n.hi[2] - g.lo[2]) / 3
                       for n in self.neighbours(st, node))
        if name == "not_over":
            return not self._relation(replace(r, name="over"), assign, st)
        if name in ("under", "over"):
            node = a[0]
            sym_ok = self._sym_test(lit[0])
            # under: lower, reaching no higher than its upper face, and overlapping it
            # across x and across y or meeting it there (a drawer front flush in front of
            # the top's edge, covering it, is under the top); over: the same upside down
            # (a hutch's door stands over the desk top, a pedestal's front under it)
            up = name == "over"
            return any(n.nid != node.nid and sym_ok(n)
                       and (n.c[2] < node.c[2] if up else n.c[2] > node.c[2])
                       and (node.lo[2] >= n.lo[2] - g.tol if up else node.hi[2] <= n.hi[2] + g.tol)
                       and g.overlaps(node, n, 0)
                       and (g.overlaps(node, n, 1) or max(node.lo[1], n.lo[1])
                            - min(node.hi[1], n.hi[1]) <= g.tol)
                       for n in st.nodes.values())
        if name in ("holds", "holds_none"):
            return self._holds(a, lit[0], assign, st)
        if name == "carried_end":
            return self._carried_end(st, a[0], a[1], lit[0])
        if name == "touches":
            return self.touching(a[0], a[1])
        if name == "reaches":
            return (self.touching(a[0], a[1])
                    or (self.touching(a[0], a[2]) and self.touching(a[2], a[1])))
        if name == "precedes":
            return _order_key(a[0]) < _order_key(a[1])
        if name == "sticks_out":
            side = lit[0]
            ax = {"left": 0, "right": 0, "front": 1, "back": 1, "below": 2, "above": 2}[side]
            node = a[0]
            # a twin beside it, as far out (two doors standing open, or one of them already
            # reduced to a front), does not hide it; a horizontal panel level with it does
            # (a divider flush with the shelves is no door standing open)
            others = [n for n in st.nodes.values() if n.nid != node.nid and not n.generated
                      and (not g.level(n, node, ax) or n.sym == "h")]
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
            others = [n for n in st.nodes.values() if n.nid != node.nid and sym_ok(n)]
            if name == "unflanked":
                got = not any(SIDE_TEST[lit[1]](g, node, n) and self._facing(node, n, lit[1])
                              for n in others)
            else:
                ax = lit[1]
                sides = {"x": ("left", "right"), "y": ("front", "back"), "z": ("below", "above")}[ax]
                got = all(any(SIDE_TEST[s](g, node, n) and self._facing(node, n, s) for n in others)
                          for s in sides)
            return got
        if name in ("bounded", "enclosed", "has_neighbour", "no_neighbour"):
            node = a[0]
            if node.generated:
                return True
            sym_ok = self._sym_test(lit[0])
            if name in ("bounded", "enclosed"):
                matched = {x.nid for x in assign.values()}
                ax = lit[1] if name == "bounded" else "x"
                sides = {"x": ("left", "right"), "y": ("front", "back"), "z": ("below", "above")}[ax]
                near = [n for n in self.neighbours(st, node) if n.nid not in matched and sym_ok(n)]
                # beside it at its height (across z, at its width): a board lying on the
                # walls' ends is not between them
                k = 0 if ax == "z" else 2

                def level_with(n):
                    if name == "enclosed" and n.hi[2] <= node.hi[2] + g.tol:
                        return False  # the wall ends at the board: the board is its top
                    if node.hi[k] - node.lo[k] < g.tol:  # a thin board: its middle
                        return n.lo[k] - 1.0 <= node.c[k] <= n.hi[k] + 1.0
                    return g.overlaps(node, n, k)
                return all(any(SIDE_TEST[s](g, node, n) and level_with(n) for n in near)
                           for s in sides)
            found = any(sym_ok(n) and SIDE_TEST[lit[1]](g, node, n)
                        for n in self.neighbours(st, node))
            return found if name == "has_neighbour" else not found
        raise AssertionError(name)

    def _mean_depth(self, node: PNode) -> float:
        """The depth (y) of a node's pieces, on average over its height: each piece's box
        depth times its fill, weighted by its height."""
        height = node.hi[2] - node.lo[2]
        if not node.prims or height <= 0:
            return node.hi[1] - node.lo[1]
        area = self._areas.get(node.prims)
        if area is None:
            prims = self.graph.primitives
            area = 0.0
            for pid in node.prims:
                p = prims.by_id(pid)
                lo, hi = prims.box_mm(p)
                area += p.fill * (hi[1] - lo[1]) * (hi[2] - lo[2])
            self._areas[node.prims] = area
        return min(node.hi[1] - node.lo[1], area / height)

    def _holds(self, a: list, symbol: str, assign: dict, st: State) -> bool:
        """``holds(x, l, r, symbol)``: no node of symbol but x lies between the walls l
        and r: its centre between theirs across x and inside l's height and depth (for
        ``holds_none`` the walls alone, x absent).  A carcass then closes round its whole
        compartment, not round one cell of it while the rest waits outside: a search
        would otherwise try the carcass round every partial compartment of a grid."""
        left, right = a[-2:]
        sym_ok = self._sym_test(symbol)
        taken = {x.nid for x in assign.values()}
        for n in st.nodes.values():
            if n.nid in taken or n.generated or not sym_ok(n):
                continue
            c = n.c
            if (left.c[0] < c[0] < right.c[0] and left.lo[2] <= c[2] <= left.hi[2]
                    and left.lo[1] <= c[1] <= left.hi[1]):
                return False
        return True

    def _carried_end(self, st: State, s: PNode, d: PNode, side: str) -> bool:
        """``carried_end(s, d, side)``: shelf s ends on its ``side`` on the top of d, a short
        divider standing on a floor, and on its other side against a wall; d carries s
        alone (no shelf goes on past d at that level: an L-shaped junction, not a grid's
        cross)."""
        if s.generated or d.generated:
            return True
        g, t = self.geo, self.geo.tol
        end = s.hi[0] if side == "right" else s.lo[0]
        if not d.lo[0] - t <= end <= d.hi[0] + t:
            return False
        if d.lo[0] - t <= (s.lo[0] if side == "right" else s.hi[0]) <= d.hi[0] + t:
            return False  # d is as wide as s: not one end of it
        if not (s.lo[2] >= d.hi[2] - t and s.c[2] > d.c[2]):
            return False  # s lies on d's top
        wall = "left" if side == "right" else "right"
        is_v = self._sym_test("v")
        if not any(n.nid != d.nid and n.terminal and is_v(n) and SIDE_TEST[wall](g, s, n)
                   for n in self.neighbours(st, s)):
            return False
        on_d = self.neighbours(st, d)
        if any(n.nid != s.nid and n.lo[2] >= d.hi[2] - t and n.c[2] > d.c[2] for n in on_d):
            return False  # something else on d's top: a shelf going on past it
        is_h = self._sym_test("h")
        return any(is_h(n) and n.hi[2] <= d.lo[2] + t and n.c[2] < d.c[2] for n in on_d)

    def _beyond(self, a: PNode, n: PNode, side: str) -> bool:
        """n lies wholly past a on ``side`` (it may overlap a by less than half a)."""
        ax, sign = SIDE_AX[side]
        t = self.geo.tol
        if sign > 0:
            return n.c[ax] > a.hi[ax] and n.lo[ax] >= a.c[ax] - t
        return n.c[ax] < a.lo[ax] and n.hi[ax] <= a.c[ax] + t

    def _nearest(self, st: State, a: PNode, side: str):
        """The nearest node facing a on ``side`` (overlapping it across the other axes)."""
        key = (a.nid, side)
        if key in st.near:
            return st.near[key]
        ax, sign = SIDE_AX[side]
        best, best_gap = None, None
        for n in st.nodes.values():
            if n.nid == a.nid or n.generated or not self._beyond(a, n, side):
                continue
            if not all(self.geo.overlaps(a, n, k) for k in range(3) if k != ax):
                continue
            gap = (n.lo[ax] - a.hi[ax]) if sign > 0 else (a.lo[ax] - n.hi[ax])
            if best is None or (gap, n.nid) < (best_gap, best.nid):
                best, best_gap = n, gap
        st.near[key] = best
        return best

    def _sibling(self, st: State, n: PNode, a: PNode, side: str) -> bool:
        """n is another piece like a in the same run (a shelf among shelves): a terminal
        of a's kind with a node of its kind, or a nonterminal, beyond it on both sides."""
        if not n.terminal or n.sym != a.sym:
            return False
        for sd in (side, OPPOSITE[side]):
            m = self._nearest(st, n, sd)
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
        """Does a node stand for ``symbol`` (a supertype, a terminal, a nonterminal or *)?

        A terminal symbol stands for a primitive that may still take that role (its kind
        fits) or for a nonterminal holding a part that took it: a leg gathered into a pair
        of legs is still a leg to the apron beside it, so that whether the legs or the
        aprons were reduced first does not change what the relations say."""
        got = self._symtest.get(symbol)
        if got is not None:
            return got
        if "|" in symbol:  # any of several symbols
            tests = [self._sym_test(x) for x in symbol.split("|")]
            got = lambda n: any(t(n) for t in tests)  # noqa: E731
        elif symbol == "*":
            got = lambda n: True  # noqa: E731
        elif symbol in self.nonterminals:
            got = lambda n: (not n.terminal) and n.sym == symbol  # noqa: E731
        else:
            sup = self.g.super_of(symbol)
            kinds = self.kinds_of

            unique = sup in self.unique_roles

            def got(n):
                if n.terminal:
                    return sup in kinds.get(n.sym, ()) and not (unique and self._held(sup))
                return sup in n.roles
        self._symtest[symbol] = got
        return got

    def alive(self, st: State, made: PNode, sym: str | None = None) -> bool:
        """Can some rule still take this node (as ``sym``, by default its own symbol)?
        (Only terminal contact partners are checked: a nonterminal partner may still be
        made.)"""
        sym = sym or made.sym
        if sym == self.g.start:
            return True
        uses = self.consumers.get(sym, [])
        if not uses:
            return False
        for r, needs in uses:
            if r.collect and r.lhs in self.single_list and self._has_list(st, r.lhs):
                continue  # its list is made: an item made now stays out of it
            if not needs:
                return True
            neigh = self.neighbours(st, made)
            if all(any(n.terminal and s in self.kinds_of.get(n.sym, ()) for n in neigh)
                   for s in needs):
                return True
        return False

    @staticmethod
    def _has_list(st: State, sym: str) -> bool:
        key = ("list", sym)
        got = st.near.get(key)
        if got is None:
            got = any(not n.terminal and n.sym == sym for n in st.nodes.values())
            st.near[key] = got
        return got

    def term_alive(self, st: State, x: PNode) -> bool:
        """Can some rule still take this primitive?  A position it may fill needs its
        terminal contact partners among its neighbours, and a one-node rule must make a
        node some rule can take (a handle whose door was taken without it is dead)."""
        nb = None
        for r, name, _sym in self.positions.get(x.nid, ()):
            needs = self.position_needs[(r.id, name)]
            if needs:
                if nb is None:
                    nb = self.neighbours(st, x)
                if not all(any(n.terminal and s in self.kinds_of.get(n.sym, ()) for n in nb)
                           for s in needs):
                    continue
            if len(r.rhs) == 1 and not self.alive(st, x, r.lhs):
                continue
            if not all(self.relation(u, {name: x}, st) for u in self.position_live[(r.id, name)]):
                continue
            return True
        return False

    # relations whose truth for a match of primitives can only be lost, never gained, as
    # other nodes are reduced (a neighbour's roles are among the roles its kind allowed)
    MONOTONE = {"below", "above", "left_of", "right_of", "front_of", "behind", "spans",
                "between", "within", "overlaps", "level", "smaller", "as_deep", "proud", "mirror", "at_back", "in_back", "in_front",
                "at_front", "covers", "precedes", "touches", "reaches", "on_floor",
                "off_floor", "near_top", "tall", "upright", "elongated", "long", "centred", "low",
                "rail", "strip", "has_neighbour", "bounded", "enclosed", "bridges", "under", "over",
                "stands_on", "shallower", "hangs_from"}

    def _leaf_only(self):
        """Primitives that only rules of terminals (leaf rules) can take.  Such a rule's
        match, with its other relations taken as true (they may still come true as the
        state changes), can only be lost as other nodes are reduced: once none matches a
        primitive, none ever will."""
        leaf = {r.id for r in self.rules if all(s not in self.nonterminals for _, s in r.rhs)}
        self.stable_leaf = leaf
        self.leaf_only = {pid for pid, pos in self.positions.items()
                          if pos and all(r.id in leaf for r, _, _ in pos)}

    def _still_matches(self, rule: Rule, m: dict, st: State) -> bool:
        """Does a match found in an earlier state hold in this one: its nodes all still
        here, its relations true (contacts and kinds cannot change)?"""
        nodes = st.nodes
        if any(not x.generated and nodes.get(x.nid) is not x for x in m.values()):
            return False
        return all(self.relation(r, m, st) for r in rule.relations)

    def leaf_dead(self, st: State):
        """A primitive that only leaf rules can take, left with no match at all (or None).
        The match that kept a primitive alive in an earlier state is tried first: while
        it holds, no search is needed (nodes reduced elsewhere seldom touch it)."""
        for x in st.nodes.values():
            if not x.terminal or x.nid not in self.leaf_only:
                continue
            ok = False
            self.relaxed = True
            try:
                seen = self._witness.get(x.nid)
                if seen is not None and self._still_matches(seen[0], seen[1], st):
                    continue
                for r, name, _sym in self.positions[x.nid]:
                    if r.collect:
                        if (r.lhs in self.single_list and self._has_list(st, r.lhs)):
                            continue
                        if all(self.relation(q, {name: x}, st) for q in r.relations):
                            ok = True
                            break
                        continue
                    m = next(iter(self.matches(r, st, pin=(name, x))), None)
                    if m is not None:
                        self._witness[x.nid] = (r, m)
                        ok = True
                        break
            finally:
                self.relaxed = False
            if not ok:
                return x
        return None

    def dead_around(self, st: State, made: PNode) -> bool:
        """Did this contraction leave a neighbour that no rule can take any more?"""
        for n in self.neighbours(st, made):
            if n.generated:
                continue
            if n.terminal:
                if not self.term_alive(st, n):
                    return True
            elif not self.alive(st, n):
                return True
        return False

    def contract(self, nodes, rule: Rule, m: dict):
        real = [x for x in m.values() if not x.generated]
        lo = tuple(min(x.lo[k] for x in m.values()) for k in range(3))
        hi = tuple(max(x.hi[k] for x in m.values()) for k in range(3))
        roles = set()
        for name, x in m.items():
            if x.generated:
                continue
            if x.terminal:
                roles.add(rule.symbol(name.split("#")[0]))
            else:
                roles |= x.roles
        made = PNode(nid=self.next_id, sym=rule.lhs, prims=frozenset().union(*(x.prims for x in real)),
                     lo=lo, hi=hi, terminal=False, roles=frozenset(roles))
        self.next_id += 1
        gone = {x.nid for x in real}
        new = {k: v for k, v in nodes.items() if v.nid not in gone}
        new[made.nid] = made
        return new, Applied(rule=rule, mapping=dict(m), made=made)

    def solve(self, nodes, trail, st: State | None = None):
        if len(nodes) == 1:
            only = next(iter(nodes.values()))
            if only.sym == self.g.start and not only.terminal:
                return trail
        key = self.key(nodes)
        if key in self.failed:
            return None
        if self.best_nodes is None or len(nodes) < len(self.best_nodes):
            self.best_nodes = nodes
        st = st or State(nodes)
        for rule in self.rules:
            if rule.lhs == self.g.start and len(rule.rhs) < len(nodes) - len(rule.optional):
                continue  # the start rule must take every node that is left
            for m in self.matches(rule, st):
                if rule.lhs == self.g.start and len([x for x in m.values() if not x.generated]) != len(nodes):
                    continue
                new, app = self.contract(nodes, rule, m)
                if self.apart(new, app.made):
                    continue
                nst = State(new)
                if (not self.alive(nst, app.made) or self.dead_around(nst, app.made)
                        or self.leaf_dead(nst) is not None or self.goal_dead(nst)):
                    continue
                found = self.solve(new, trail + [app], nst)
                if found is not None:
                    return found
        self.failed.add(key)
        return None


# ---------------------------------------------------------------- results

TRIM = "trim"  # the part name and role of an attached piece
FRONTS = ("door", "drawer")  # the part names of fronts, which carry handles
THIN_FILL = 0.25  # a block filling less of its box is a curved or diagonal piece


def _result(grammar: Grammar, graph: PrimitiveGraph, trail: list[Applied], geo: Geometry,
            attached: dict | None = None) -> ParseResult:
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
                (pid,) = [p for p in node.prims if p not in (attached or {})]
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
        la, lb = res.labels[a], res.labels[b]
        if frozenset((la, lb)) in grammar.joint_none:
            continue  # they touch, but nothing joins them (a shelf behind a door)
        through = runs_through(prims.by_id(a), prims.by_id(b))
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
    # attached pieces: part of their host, fixed to it, added in the host's step.  A piece
    # the lexer took for a handle, on a door or drawer, is its handle: a front drawn over a
    # stack of drawers carries one for each (psb m770), and the hinge side and the door or
    # drawer rule read them
    handle = next(((r.symbol(n), lab) for r in grammar.rules for n, lab in r.labels.items()
                   if lab == "handle"), None)
    for t, h in sorted((attached or {}).items()):
        if handle and prims.by_id(t).kind == "handle" and res.labels.get(h) in FRONTS:
            res.roles[t], res.labels[t] = handle
        else:
            res.roles[t] = TRIM
            res.labels[t] = TRIM
        joints[(t, h)] = "attachment"
    res.joints = sorted([a, b, s] for (a, b), s in joints.items()
                        if isinstance(a, int) and isinstance(b, int))
    res.steps = assembly_steps(trail, grammar, keys)
    if attached:
        for step in res.steps:
            step += [t for t, h in sorted(attached.items()) if h in step]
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
    for _, idxs in groups:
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


def _under_middle(p, h) -> bool:
    """Does h's box hold p's centre across at least two axes (a handle's middle over a
    door's face, whichever way the door faces)?"""
    c = [(a + b) / 2 for a, b in zip(p.lo, p.hi)]
    inside = [h.lo[k] <= c[k] <= h.hi[k] for k in range(3)]
    return sum(inside) >= 2


def _continues(p, h) -> bool:
    """p's box carries on h's: the same extent across two axes (within a voxel) and
    against or into h along the third."""
    same = [abs(p.lo[k] - h.lo[k]) <= 1 and abs(p.hi[k] - h.hi[k]) <= 1 for k in range(3)]
    if sum(same) != 2:
        return False
    k = same.index(False)
    return p.lo[k] <= h.hi[k] + 1 and p.hi[k] >= h.lo[k] - 1



def edge_strips(graph: PrimitiveGraph, share: float = 0.2) -> dict:
    """Pieces that are the edge of a panel, split off by the lexer (a rounded or sloped
    front edge): a piece in the panel's plane, as long as the panel's edge and against
    it, with at most ``share`` of its voxels.  They join the panel in every tier of the
    search, as part of it: taken alone they would stand for legs or posts of their own.
    Returns {strip primitive id: panel id}."""
    prims = graph.primitives
    by_id = {p.id: p for p in prims.items}
    out = {}
    for a, b in graph.contacts:
        for q, h in ((a, b), (b, a)):
            p, host = by_id[q], by_id[h]
            if (host.kind not in PANEL_KIND.values() or p.voxels > share * host.voxels
                    or not _continues(p, host)):
                continue
            thin = int(np.argmin(np.subtract(host.hi, host.lo)))
            if abs(p.lo[thin] - host.lo[thin]) > 1 or abs(p.hi[thin] - host.hi[thin]) > 1:
                continue  # across the panel's face, not in its plane
            if q not in out or by_id[out[q]].voxels < host.voxels:
                out[q] = h
    # a strip's host is itself no strip
    return {q: h for q, h in out.items() if h not in out}


def attachments(graph: PrimitiveGraph, candidates=None, share: float = 0.2,
                tiny: float = 0.01) -> dict:
    """Small pieces that become part of a larger part they sit on: trims, caps, mouldings,
    face-frame stiles, a foot under a leg, a knob on an apron.  A piece of at most
    ``tiny`` of the model's voxels is attached to its largest neighbour (its host) when it
    has at most ``share`` of its voxels, and of every other part it touches, other small
    pieces aside (a thinly filled block is no host); the smallest go first, and an attached piece's
    contacts count as its host's, so that a foot made of several fragments joins its leg
    piece by piece; a tiny group of pieces touching nothing else joins the nearest part.
    Pieces bound to a part by their shape join it whatever their size (``bound_to``).
    With ``candidates`` (pieces no rule can take) a piece only needs to be that small
    against its host, its largest neighbour.  Returns {trim primitive id: host id}."""
    prims = graph.primitives
    by_id = {p.id: p for p in prims.items}
    nb: dict = {p.id: set() for p in prims.items}
    for a, b in graph.contacts:
        nb[a].add(b)
        nb[b].add(a)

    size = {p.id: p.voxels for p in prims.items}  # grows as pieces join a host

    def small(x, y):
        return size[x] <= share * size[y]

    out: dict = {}
    root = {p.id: p.id for p in prims.items}
    total = sum(p.voxels for p in prims.items)

    def fragment(q):
        """q is another tiny piece (a fragment of the same trim, a piece of a face frame)."""
        return size[q] <= tiny * total

    def dangling(q):
        """Pieces hanging on q alone: neighbours of q that touch nothing but q and each
        other (the two halves of a foot pad under a bent leg end)."""
        out_d = {root[x] for x in nb[q]} - {q}
        changed = True
        while changed:
            changed = False
            for x in list(out_d):
                if not ({root[y] for y in nb[x]} - {x} <= out_d | {q}):
                    out_d.discard(x)
                    changed = True
        return out_d

    def bound_to(q):
        """The part q is bound to by its shape, whatever else it touches, and the pieces
        hanging on q that go with it; or None:
        - the leg or pole that is q's only neighbour, when q lies within its length and
          section (a leg's mounting block, a ferrule, the bulb of a turned leg), at most
          half its size;
        - for a thinly filled block (a curved piece in its bounding box): its only
          neighbour, pieces hanging on it aside (the bent foot of a leg, with its pad),
          or a panel or disc it lies flat against, within its outline (the rim under a
          round top, which the legs meet); at most the part's size."""
        p = by_id[q]
        hosts = {root[x] for x in nb[q]} - {q}
        thin = p.kind == "block" and p.fill < THIN_FILL
        if len(hosts) == 1:
            h = by_id[next(iter(hosts))]
            if h.kind in ("leg", "pole") and size[q] <= 0.5 * size[h.id]:
                ax = int(np.argmax(np.subtract(h.hi, h.lo)))
                if all(p.lo[k] >= h.lo[k] - g and p.hi[k] <= h.hi[k] + g
                       for k in range(3) for g in [1 if k == ax else max(1, 0.25 * (h.hi[k] - h.lo[k]))]):
                    return h.id, set()
        if not thin:
            if p.kind == "block":
                # a board under a top, within its outline and thin beside it (a sub-top)
                flat = _flat_under(q, hosts)
                if flat is not None:
                    return flat, set()
            return None
        hang = dangling(q)
        held = hosts - hang
        mass = size[q] + sum(size[x] for x in hang)
        if len(held) == 1:
            h = next(iter(held))
            return (h, hang) if mass <= size[h] else None
        flat = _flat_under(q, hosts, against=False)
        return None if flat is None else (flat, set())

    def _flat_under(q, hosts, against=True):
        """The largest panel or disc among ``hosts`` q lies flat against, within its
        outline and thin beside it (``against``: lying on its face or under it)."""
        p = by_id[q]
        for hid in sorted(hosts, key=lambda x: (-size[x], x)):
            h = by_id[hid]
            if h.kind not in ("h", "disc"):
                continue
            span = min(h.hi[0] - h.lo[0], h.hi[1] - h.lo[1])
            if (all(p.lo[k] >= h.lo[k] - 1 and p.hi[k] <= h.hi[k] + 1 for k in (0, 1))
                    and p.hi[2] - p.lo[2] <= 0.1 * span and size[q] <= size[hid]
                    and (not against or abs(p.hi[2] - h.lo[2]) <= 1 or abs(p.lo[2] - h.hi[2]) <= 1)):
                return hid
        return None

    def attach_to(pid, host):
        out[pid] = host
        for q, r in root.items():
            if r == pid:
                root[q] = host
        size[host] += size[pid]
        for q in nb[pid]:  # the host now touches what the piece touched
            if q != host:
                nb[host].add(q)
                nb[q].add(host)

    order = sorted(by_id, key=lambda q: (size[q], q))
    for pid in order:
        if candidates is not None and pid not in candidates:
            continue
        bound = bound_to(pid) if candidates is None else None
        if bound is not None:
            for x in sorted(bound[1]):
                attach_to(x, pid)
            attach_to(pid, bound[0])
            continue
        if candidates is None and size[pid] > tiny * total:
            continue
        hosts = {root[q] for q in nb[pid]} - {pid}
        # a thinly filled block (a diagonal brace, a curved rim in its bounding box)
        # holds only a piece that touches nothing else: its box says little
        if len(hosts) > 1:
            hosts = {q for q in hosts if by_id[q].fill >= THIN_FILL or by_id[q].kind != "block"} or hosts
        if not hosts:
            continue
        # the part it carries on goes first: a piece as wide and as long as a neighbour,
        # lying against its end or edge, is that part's edge strip (the rounded front
        # edge of a desk side), whatever larger part it also touches
        # a handle on the meeting edges of two doors belongs to the one under its middle
        host = max(hosts, key=lambda q: (_continues(by_id[pid], by_id[q]),
                                         by_id[pid].kind == "handle" and _under_middle(by_id[pid], by_id[q]),
                                         size[q], -q))
        if not small(pid, host):
            continue
        # a part it touches that is not small beside it holds it as much as the host
        # does (a rail between two legs is no trim of either); other small pieces
        # beside it are fragments of the same trim, and so, on a leg, are pieces small
        # beside the leg and fixed to it (the plates of a leg's mounting, around its
        # bracket)
        stick = by_id[host].kind in ("leg", "pole")
        if candidates is None and not all(
                small(pid, q) or fragment(q)
                or (stick and small(q, host) and host in {root[y] for y in nb[q]})
                for q in hosts if q != host):
            continue
        attach_to(pid, host)
    if candidates is None:
        # a small piece the mesh leaves floating apart from the piece (an ornament, a knob
        # not quite touching): a tiny component of the contact graph joins the nearest part
        comp: dict = {}
        for p0 in by_id:
            if p0 in comp:
                continue
            todo, seen = [p0], {p0}
            while todo:
                x = todo.pop()
                for y in nb[x]:
                    if y not in seen:
                        seen.add(y)
                        todo.append(y)
            for x in seen:
                comp[x] = frozenset(seen)
        groups = set(comp.values())
        if len(groups) > 1:
            main = max(groups, key=lambda c: (sum(by_id[x].voxels for x in c), min(c)))
            for c in groups:
                if c == main or sum(by_id[x].voxels for x in c) > tiny * total:
                    continue
                lo_c = np.min([prims.box_mm(by_id[x])[0] for x in c], axis=0)
                hi_c = np.max([prims.box_mm(by_id[x])[1] for x in c], axis=0)

                def gap(q, lo_c=lo_c, hi_c=hi_c):
                    qlo, qhi = prims.box_mm(by_id[q])
                    d = np.maximum(0, np.maximum(qlo - hi_c, lo_c - qhi))
                    return float(np.linalg.norm(d))
                near = min((q for q in main if q not in out), key=lambda q: (gap(q), q), default=None)
                if near is not None:
                    for x in c:
                        out[x] = near
                        root[x] = root[near]
    # every trim points at a host that is itself a part
    return {t: root[t] for t in out}


def parse_graph(grammar: Grammar, graph: PrimitiveGraph, budget: Budget) -> ParseResult:
    """Backward tracing in tiers, each tried only when the ones before find nothing:
    the regular rules; then with the fallback rules (the paper's extra rules 17-19);
    then with attachments: first the pieces no rule can take at all, then every small
    piece touching one part only, become trims of the part they sit on.  Each tier has
    half the steps left (the last all of them): the earlier a tier, the likelier it is
    to derive the model."""
    t0 = time.perf_counter()
    steps0 = budget.steps
    reason = ""
    trail = None
    has_fallback = any(r.fallback for r in grammar.rules)
    tiers = [(False, "none")] + ([(True, "none")] if has_fallback else [])
    tiers += [(has_fallback, "stuck"), (has_fallback, "small")]
    stuck: list = []
    attached: dict = {}
    strips = edge_strips(graph)
    tracer = None
    best_tracer = None  # the tier that came nearest, for the failure report
    nodes = None
    done_keys = set()
    for k, (fallback, attach) in enumerate(tiers):
        tracer = Tracer(grammar, graph, budget, fallback=fallback)
        nodes = tracer.initial()
        stuck_now = tracer.untakeable(nodes)
        attached = {}
        if attach != "none":
            if attach == "stuck":
                attached = attachments(graph, {n.nid for n in stuck_now})
            else:
                attached = attachments(graph)
                attached.update({t: h for t, h in attachments(
                    graph, {n.nid for n in stuck_now} - set(attached)).items() if t not in attached})
            if not attached:
                continue
        if strips:
            attached = {t: h for t, h in attached.items() if t not in strips and h not in strips}
            attached.update({t: attached.get(h, h) for t, h in strips.items()})
        if attached:
            nodes = tracer.attach(nodes, attached)
            # what each part may be is decided again on the parts with their trims
            left_stuck = tracer.untakeable(nodes)
        else:
            left_stuck = stuck_now
        if attach == "none":
            stuck = left_stuck
        key = (fallback, frozenset(attached))
        if left_stuck or key in done_keys:
            continue  # no rule of this tier can take them: fail without a search
        done_keys.add(key)
        tracer.attached = attached
        left = len(tiers) - k
        tier_budget = budget.share(min(2, left))
        tracer.budget = tier_budget
        try:
            st0 = State(nodes)
            dead = tracer.leaf_dead(st0)
            if dead is not None:
                trail = None
                if attach == "none":
                    stuck = [dead]  # no rule can take it, whatever else is reduced
            else:
                trail = tracer.solve(nodes, [], st0)
        except _OutOfBudget:
            trail = None
            reason = f"search limit reached after {tier_budget.steps} matching steps"
        budget.steps = tier_budget.steps
        if trail is not None:
            break
        if tracer.best_nodes is not None and (
                best_tracer is None or len(tracer.best_nodes) < len(best_tracer.best_nodes)):
            best_tracer = tracer
        if budget.spent():
            break
    if trail is not None:
        res = _result(grammar, graph, trail, tracer.geo, attached)
    else:
        if best_tracer is not None:
            tracer = best_tracer
        best = tracer.best_nodes or nodes
        left = sorted(p for n in best.values() if n.terminal for p in n.prims)
        if stuck and not reason:
            left = sorted(p for n in stuck for p in n.prims)
        near = max(tracer.near.items(), key=lambda kv: (kv[1][0] / max(1, kv[1][1]), kv[0]),
                   default=(None, (0, 0)))
        prims = graph.primitives
        desc = ", ".join(_describe(prims, p) for p in left[:6]) + (" ..." if len(left) > 6 else "")
        if reason and left and not stuck:
            # out of budget: say what the search came nearest to, as a failure must
            reason += f"; at best {len(left)} primitive(s) left unmatched: {desc}"
        if not reason or (stuck and left):
            if left:
                reason = f"{len(left)} primitive(s) left unmatched: {desc}"
            else:
                groups = sorted((sorted(n.prims), n.sym) for n in best.values() if n.prims)
                reason = (f"no rule combines the {len(groups)} groups found: "
                          + "; ".join(f"{sym} ({', '.join(f'P{p}' for p in ps[:4])}"
                                      f"{' ...' if len(ps) > 4 else ''})" for ps, sym in groups[:5]))
        res = ParseResult(ok=False, grammar=grammar.name, grammar_sha256=grammar.sha256,
                          furniture_type=grammar.furniture_type, reason=reason,
                          unmatched=left, variant=graph.variant, graph=graph)
        if near[0] is not None:
            res.nearest = f"rule {near[0]} ({near[1][0]} of {near[1][1]} nodes matched)"
    res.search_steps = budget.steps - steps0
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


def rank_results(candidates) -> ParseResult:
    """The best of several parses, each given with the model size it was parsed at
    (``ranked_results``' first)."""
    return ranked_results(candidates)[0]


def ranked_results(candidates) -> list[ParseResult]:
    """Several parses, each given with the model size it was parsed at, best first.

    A parse that reaches S beats one that does not; among those that do, the model's
    proportions against real products of each type decide, then fewer completed parts,
    then the grammar's name (so the choice never depends on the order tried).  Among
    failures the one that left fewest primitives unmatched comes first."""
    from .orient import proportion_distance

    def rank(pair):
        r, size = pair
        if not r.ok:
            return (1, len(r.unmatched), 0.0, 0, r.grammar)
        prop = proportion_distance(size, r.furniture_type) if r.furniture_type else 0.0
        return (0, 0, round(prop, 3), len(r.completed), r.grammar)
    return [r for r, _ in sorted(candidates, key=rank)]


def parse(analysis, furniture_type: str = "auto", grammars: list[Grammar] | None = None,
          max_steps: int = LIMITS.parse_steps,
          time_limit_s: float = LIMITS.parse_safety_s) -> ParseResult:
    """Parse every primitive graph with every candidate grammar; the first that reaches S.

    With ``--type auto`` every grammar is tried; when several parse, the tie is
    broken by the model's proportions against real products of each type, then
    by fewer completed parts (docs/grammars.md).  The search is bounded by
    ``max_steps`` matching steps in all, each grammar and each of its primitive graphs
    its share of the steps left (so the first cannot starve the others), and by
    ``time_limit_s`` CPU seconds as a safety net; it fails cleanly at either limit.
    """
    grammars = grammars if grammars is not None else load_builtin(furniture_type)
    if not grammars:
        raise ParseError(f"no grammar for furniture type {furniture_type!r}")
    results = []
    total = Budget.within(max_steps, time_limit_s)
    graphs = analysis.graphs.graphs
    for k, g in enumerate(grammars):
        budget = total.share(len(grammars) - k)
        best = None
        for gi, graph in enumerate(graphs):
            # each alternative graph its share too: a first that derives nothing must not
            # leave the next without steps
            share = budget.share(len(graphs) - gi)
            r = parse_graph(g, graph, share)
            budget.steps = share.steps
            r.graph_index = gi
            if r.ok:
                best = r
                break
            if best is None or len(r.unmatched) < len(best.unmatched):
                best = r
            if budget.spent():
                break
        total.steps = budget.steps
        results.append(best)
    tried = [[r.grammar, r.ok, r.reason] for r in results]
    chosen = rank_results([(r, analysis.placed.extents_mm) for r in results])
    chosen.tried = tried
    return chosen
