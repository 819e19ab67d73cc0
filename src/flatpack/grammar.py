"""Furniture grammars as data: load, validate, augment (paper sections 2 and 3.2.1).

A grammar file (TOML, format documented in ``grammars/README.md``) declares
nonterminals, terminals, supertypes, which lexer primitive kinds may stand for
which terminal, and rules.  A rule rewrites one nonterminal (``lhs``) into a
small graph: named nodes (``rhs``), required contacts between them, geometric
relations, joint directions (which part butts against which), part names for
labels, and symmetric pairs that structure completion may generate.

The loader collects every problem of a file before it raises, each with the
file, the rule and the field (like lark's "used but not defined").

Augmentation (section 3.2.1): every subtype is replaced by its supertype (hb,
ht, ha -> h), and every rule whose right side holds a nonterminal that has an
empty rule is copied with every combination of such nonterminals removed;
the empty rules themselves are then dropped.  A variant records which empty
rules it stands for, so that derivations list them as the paper does
({8, 6, 6, 2, ...}).
"""

from __future__ import annotations

import hashlib
import itertools
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError

GRAMMAR_DIR = Path(__file__).resolve().parents[2] / "grammars"

# predicate name -> number of node arguments (extra literal arguments are allowed
# where the second element says so: "axis" = one of x, y, z)
PREDICATES = {
    "below": (2, ()), "above": (2, ()), "left_of": (2, ()), "right_of": (2, ()),
    "front_of": (2, ()), "behind": (2, ()),
    "spans": (3, ("axis",)), "between": (3, ("axis",)), "within": (2, ("axis",)),
    "overlaps": (2, ("axis",)), "level": (2, ("axis",)), "smaller": (2, ("axis",)),
    "on_floor": (1, ()), "off_floor": (1, ()), "at_back": (2, ()), "at_front": (2, ()),
    "in_back": (1, ()), "in_front": (1, ()),
    "covers": (2, ("plane",)), "bounded": (1, ("symbol", "axis")), "enclosed": (1, ("symbol",)),
    "has_neighbour": (1, ("symbol", "side")), "no_neighbour": (1, ("symbol", "side")),
    "mirror": (2, ("axis",)), "long": (1, ("axis",)), "centred": (1, ("axis",)),
    "near_top": (1, ()), "tall": (1, ()), "upright": (1, ()), "elongated": (1, ()), "flanked": (1, ("symbol", "axis")),
    "unflanked": (1, ("symbol", "side")), "precedes": (2, ()), "low": (1, ()),
    "sticks_out": (1, ("side",)), "nearest": (2, ("side",)), "settled": (1, ("side",)),
    "nearest_not": (1, ("symbol", "side")), "nearest_free": (1, ("symbol", "side")),
    "touches": (2, ()), "reaches": (3, ()), "bridges": (1, ("symbol",)), "rail": (1, ()), "strip": (1, ()),
    "under": (1, ("symbol",)), "over": (1, ("symbol",)), "not_over": (1, ("symbol",)), "hangs_from": (1, ("symbol",)), "stands_on": (1, ("symbol",)), "shallower": (1, ("symbol",)),
    "holds": (3, ("symbol",)), "holds_none": (2, ("symbol",)),
    "carried_end": (2, ("side",)), "proud": (2, ()), "as_deep": (2, ()),
}
AXES = ("x", "y", "z")
PLANES = ("xy", "xz", "yz")
SIDES = ("below", "above", "left", "right", "front", "back", "any")

_REL = re.compile(r"^\s*([a-z_]+)\s*\(([^()]*)\)\s*$")


@dataclass(frozen=True)
class Relation:
    name: str
    nodes: tuple[str, ...]
    literals: tuple[str, ...]

    def text(self) -> str:
        return f"{self.name}({', '.join(self.nodes + self.literals)})"


@dataclass(frozen=True)
class Rule:
    id: str  # as written in the file ("1", "r12", ...)
    lhs: str
    rhs: tuple[tuple[str, str], ...]  # (node name, symbol), file order
    contacts: tuple[tuple[str, str], ...]
    relations: tuple[Relation, ...]
    joints: tuple[tuple[str, str], ...]  # (a, b): a butts against b (b runs through)
    labels: dict = field(default_factory=dict)  # node name -> part name
    optional: tuple[str, ...] = ()  # terminal nodes that structure completion may generate
    mirror_of: dict = field(default_factory=dict)  # optional node -> (source node, axis)
    complete: tuple[str, ...] = ()  # nonterminals generated when absent (e.g. a back)
    comment: str = ""
    fallback: bool = False  # tried only when the other rules find no derivation
    collect: str = ""  # a node matched by every eligible node at once (a list of parts)
    # augmentation
    base: str = ""  # the id of the rule this variant comes from
    epsilon: tuple[str, ...] = ()  # ids of the empty rules folded into this variant
    removed: tuple[str, ...] = ()  # node names removed by epsilon folding

    @property
    def is_empty(self) -> bool:
        return not self.rhs

    def symbol(self, name: str) -> str:
        for n, s in self.rhs:
            if n == name:
                return s
        raise KeyError(name)


@dataclass(frozen=True)
class Grammar:
    name: str
    path: str
    sha256: str
    start: str
    nonterminals: tuple[str, ...]
    terminals: tuple[str, ...]
    supertypes: dict  # subtype -> supertype
    tokens: dict  # supertype or terminal -> tuple of lexer kinds
    rules: tuple[Rule, ...]
    furniture_type: str = ""
    description: str = ""
    joint_defaults: tuple[tuple[str, str], ...] = ()  # (part a, part b): a butts against b
    joint_none: frozenset = frozenset()  # {part a, part b} that touch without a joint

    def super_of(self, symbol: str) -> str:
        return self.supertypes.get(symbol, symbol)

    def kinds_for(self, symbol: str) -> tuple[str, ...]:
        sup = self.super_of(symbol)
        return tuple(self.tokens.get(sup, self.tokens.get(symbol, ())))


class GrammarError(InputError):
    def __init__(self, path: str, problems: list[str]):
        self.problems = problems
        head = f"{path}: {len(problems)} problem{'s' if len(problems) != 1 else ''} in the grammar"
        super().__init__(head, details="\n".join(f"  {p}" for p in problems), stage="grammar")


def parse_relation(text: str) -> tuple[str, list[str]] | None:
    m = _REL.match(text)
    if not m:
        return None
    args = [a.strip() for a in m.group(2).split(",") if a.strip()]
    return m.group(1), args


# grammars read, by (path, sha256 of the file): every parse asks for them, and reading
# and validating the TOML cost more than parsing a small model (psb m922: 30 of 45 ms)
_LOADED: dict = {}
_AUGMENTED: dict = {}  # id(grammar) -> (grammar, its augmented rules)


def load_grammar(path: str | Path) -> Grammar:
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the grammar ({exc.strerror})") from None
    key = (str(p.resolve()), hashlib.sha256(raw).hexdigest())
    if key not in _LOADED:
        _LOADED[key] = _load(p, raw)
    return _LOADED[key]


def _load(p: Path, raw: bytes) -> Grammar:
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise GrammarError(str(p), [f"not valid TOML: {exc}"]) from None
    problems: list[str] = []
    g = _build(data, str(p), hashlib.sha256(raw).hexdigest(), problems)
    if problems:
        raise GrammarError(str(p), problems)
    return g


def _as_list(v, where, problems, kind=str):
    if v is None:
        return []
    if not isinstance(v, list) or not all(isinstance(x, kind) for x in v):
        problems.append(f"{where}: must be a list of {kind.__name__}s")
        return []
    return v


def _build(data: dict, path: str, sha: str, problems: list[str]) -> Grammar | None:
    known_top = {"grammar", "supertypes", "tokens", "rules", "joints"}
    for k in data:
        if k not in known_top:
            problems.append(f"[{k}]: unknown section (known: {', '.join(sorted(known_top))})")
    head = data.get("grammar")
    if not isinstance(head, dict):
        problems.append("[grammar]: missing")
        head = {}
    for k in head:
        if k not in ("name", "start", "nonterminals", "terminals", "description", "furniture_type"):
            problems.append(f"[grammar].{k}: unknown field")
    name = head.get("name")
    if not isinstance(name, str) or not name:
        problems.append("[grammar].name: missing")
        name = Path(path).stem
    start = head.get("start", "S")
    if not isinstance(start, str):
        problems.append(f"[grammar].start: must be the name of a nonterminal, not {start!r}")
        start = "S"
    nts = _as_list(head.get("nonterminals"), "[grammar].nonterminals", problems)
    terms = _as_list(head.get("terminals"), "[grammar].terminals", problems)
    if not nts:
        problems.append("[grammar].nonterminals: missing or empty")
    if not terms:
        problems.append("[grammar].terminals: missing or empty")
    if start not in nts:
        problems.append(f"[grammar].start: {start!r} is not a nonterminal")
    for s in set(nts) & set(terms):
        problems.append(f"[grammar]: {s!r} is both a terminal and a nonterminal")
    supertypes = {}
    sup_section = data.get("supertypes", {})
    if not isinstance(sup_section, dict):
        problems.append("[supertypes]: must be a table")
        sup_section = {}
    for sup, subs in sup_section.items():
        for s in _as_list(subs, f"[supertypes].{sup}", problems):
            if s not in terms:
                problems.append(f"[supertypes].{sup}: {s!r} is not a terminal")
            if s in supertypes:
                problems.append(f"[supertypes].{sup}: {s!r} already has the supertype "
                                f"{supertypes[s]!r}")
            supertypes[s] = sup
        if sup in nts:
            problems.append(f"[supertypes].{sup}: a supertype cannot be a nonterminal")
    symbols_after = {supertypes.get(t, t) for t in terms}
    tokens = {}
    tok_section = data.get("tokens", {})
    if not isinstance(tok_section, dict):
        problems.append("[tokens]: must be a table")
        tok_section = {}
    from .records import KINDS
    for sym, kinds in tok_section.items():
        if sym not in symbols_after and sym not in terms:
            problems.append(f"[tokens].{sym}: not a terminal or supertype")
        ks = _as_list(kinds, f"[tokens].{sym}", problems)
        for k in ks:
            if k not in KINDS:
                problems.append(f"[tokens].{sym}: unknown primitive kind {k!r} "
                                f"(known: {', '.join(KINDS)})")
        tokens[sym] = tuple(ks)
    for sym in sorted(symbols_after):
        if sym not in tokens:
            problems.append(f"[tokens]: no primitive kind stands for {sym!r}")
    joint_defaults = []
    for i, j in enumerate(_as_list(data.get("joints", {}).get("defaults") if isinstance(
            data.get("joints"), dict) else None, "[joints].defaults", problems)):
        m = re.fullmatch(r"\s*([\w-]+)\s*>\s*([\w-]+)\s*", j)
        if not m:
            problems.append(f"[joints].defaults[{i}]: {j!r} is not 'part>part'")
        else:
            joint_defaults.append((m.group(1), m.group(2)))
    joint_none = set()
    jsec = data.get("joints") if isinstance(data.get("joints"), dict) else {}
    for k in jsec:
        if k not in ("defaults", "none"):
            problems.append(f"[joints].{k}: unknown field (known: defaults, none)")
    for i, j in enumerate(_as_list(jsec.get("none"), "[joints].none", problems)):
        m = re.fullmatch(r"\s*([\w-]+)\s*-\s*([\w-]+)\s*", j)
        if not m:
            problems.append(f"[joints].none[{i}]: {j!r} is not 'part-part'")
        else:
            joint_none.add(frozenset((m.group(1), m.group(2))))

    rules = []
    raw_rules = data.get("rules")
    if not isinstance(raw_rules, list) or not raw_rules:
        problems.append("[[rules]]: no rules")
        raw_rules = []
    seen_ids = set()
    for idx, r in enumerate(raw_rules):
        rule = _build_rule(r, idx, nts, terms, problems, set(supertypes.values()))
        if rule is None:
            continue
        if rule.id in seen_ids:
            problems.append(f"rule {rule.id}: duplicate rule id")
        seen_ids.add(rule.id)
        rules.append(rule)
    # every nonterminal has a rule; every rule is reachable from the start
    lhs_set = {r.lhs for r in rules}
    for nt in nts:
        if nt not in lhs_set:
            problems.append(f"nonterminal {nt!r}: no rule produces it")
    reach = {start}
    changed = True
    while changed:
        changed = False
        for r in rules:
            if r.lhs in reach:
                for _, s in r.rhs:
                    if s in nts and s not in reach:
                        reach.add(s)
                        changed = True
    for r in rules:
        if r.lhs not in reach:
            problems.append(f"rule {r.id}: unreachable from the start symbol {start!r}")
    ftype = head.get("furniture_type", "")
    if ftype and ftype not in ("cabinet", "table"):
        problems.append(f"[grammar].furniture_type: {ftype!r} is not cabinet or table")
    if problems:
        return None
    return Grammar(name=name, path=path, sha256=sha, start=start, nonterminals=tuple(nts),
                   terminals=tuple(terms), supertypes=supertypes, tokens=tokens,
                   rules=tuple(rules), furniture_type=ftype,
                   description=head.get("description", ""),
                   joint_defaults=tuple(joint_defaults), joint_none=frozenset(joint_none))


RULE_FIELDS = {"id", "lhs", "rhs", "contacts", "relations", "joints", "labels", "optional",
               "mirror", "complete", "comment", "families", "fallback", "collect"}


def _build_rule(r, idx, nts, terms, problems, sups=frozenset()) -> Rule | None:
    if not isinstance(r, dict):
        problems.append(f"rules[{idx}]: must be a table")
        return None
    rid = str(r.get("id", f"#{idx + 1}"))
    where = f"rule {rid}"
    for k in r:
        if k not in RULE_FIELDS:
            problems.append(f"{where}: unknown field {k!r}")
    lhs = r.get("lhs")
    if lhs not in nts:
        problems.append(f"{where}.lhs: {lhs!r} is not a nonterminal")
    rhs_raw = r.get("rhs", {})
    if not isinstance(rhs_raw, dict):
        problems.append(f"{where}.rhs: must be a table of node = symbol")
        rhs_raw = {}
    rhs = []
    for name, sym in rhs_raw.items():
        if not isinstance(sym, str) or (sym not in nts and sym not in terms):
            problems.append(f"{where}.rhs.{name}: unknown symbol {sym!r}")
        rhs.append((name, sym))
    names = {n for n, _ in rhs}

    def node_ref(n, fld):
        if not isinstance(n, str):
            problems.append(f"{where}.{fld}: {n!r} is not a node name")
        elif n not in names:
            problems.append(f"{where}.{fld}: node {n!r} is not defined in rhs")

    def pairs(fld: str, sep: str, form: str) -> list[tuple[str, str]]:
        out = []
        for c in _as_list(r.get(fld), f"{where}.{fld}", problems):
            m = re.fullmatch(rf"\s*(\w+)\s*{re.escape(sep)}\s*(\w+)\s*", c)
            if not m:
                problems.append(f"{where}.{fld}: {c!r} is not {form}")
                continue
            node_ref(m.group(1), fld)
            node_ref(m.group(2), fld)
            out.append((m.group(1), m.group(2)))
        return out

    contacts = pairs("contacts", "-", "'a-b'")
    joints = pairs("joints", ">", "'a>b' (a butts against b)")
    relations = []
    for text in _as_list(r.get("relations"), f"{where}.relations", problems):
        parsed = parse_relation(text)
        if parsed is None:
            problems.append(f"{where}.relations: {text!r} is not 'name(args)'")
            continue
        pname, args = parsed
        if pname not in PREDICATES:
            problems.append(f"{where}.relations: unknown relation {pname!r} in {text!r}")
            continue
        n_nodes, lits = PREDICATES[pname]
        if len(args) != n_nodes + len(lits):
            problems.append(f"{where}.relations: {text!r} takes {n_nodes} node(s)"
                            + (f" and {', '.join(lits)}" if lits else ""))
            continue
        for a in args[:n_nodes]:
            node_ref(a, "relations")
        for kind, lit in zip(lits, args[n_nodes:]):
            ok = ((kind == "axis" and lit in AXES) or (kind == "plane" and lit in PLANES)
                  or (kind == "side" and lit in SIDES)
                  or (kind == "symbol" and all(
                      alt in nts or alt in terms or alt in sups or alt == "*"
                      for alt in lit.split("|"))))
            if not ok:
                problems.append(f"{where}.relations: {text!r}: {lit!r} is not a valid {kind}")
        relations.append(Relation(pname, tuple(args[:n_nodes]), tuple(args[n_nodes:])))
    labels = r.get("labels", {})
    if not isinstance(labels, dict):
        problems.append(f"{where}.labels: must be a table")
        labels = {}
    for n in labels:
        node_ref(n, "labels")
    optional = _as_list(r.get("optional"), f"{where}.optional", problems)
    mirror_of = {}
    for n in optional:
        node_ref(n, "optional")
        if n in names and dict(rhs)[n] not in terms:
            problems.append(f"{where}.optional: {n!r} is not a terminal node")
    for i, m in enumerate(_as_list(r.get("mirror"), f"{where}.mirror", problems, list)):
        if len(m) != 3 or not all(isinstance(x, str) for x in m) or m[2] not in AXES:
            problems.append(f"{where}.mirror[{i}]: use [missing, source, axis] (node names "
                            f"and x, y or z)")
            continue
        node_ref(m[0], "mirror")
        node_ref(m[1], "mirror")
        if m[0] not in optional:
            problems.append(f"{where}.mirror[{i}]: {m[0]!r} must be listed in optional")
        mirror_of[m[0]] = (m[1], m[2])
    for n in optional:
        if n not in mirror_of:
            problems.append(f"{where}.optional: {n!r} has no mirror source")
    collect = r.get("collect", "")
    if collect:
        if not isinstance(collect, str) or collect not in names:
            problems.append(f"{where}.collect: {collect!r} is not a node of rhs")
            collect = ""
        elif len(rhs) != 1:
            problems.append(f"{where}.collect: a collecting rule has exactly one rhs node")
    complete = _as_list(r.get("complete"), f"{where}.complete", problems)
    for n in complete:
        node_ref(n, "complete")
    if rhs and lhs in nts and any(s == lhs for _, s in rhs) and len(rhs) == 1:
        problems.append(f"{where}: {lhs} -> {lhs} is a cycle")
    return Rule(id=rid, lhs=lhs if isinstance(lhs, str) else "?", rhs=tuple(rhs),
                contacts=tuple(contacts), relations=tuple(relations), joints=tuple(joints),
                labels=dict(labels), optional=tuple(optional), mirror_of=mirror_of,
                complete=tuple(complete), comment=str(r.get("comment", "")),
                fallback=bool(r.get("fallback", False)), collect=collect)


# ---------------------------------------------------------------- augmentation

def augment(g: Grammar) -> tuple[Rule, ...]:
    """The rules used for parsing: supertypes in place of subtypes, empty rules folded in.

    The order is the order in which backward tracing tries them: rules whose
    right side has fewer nonterminals first, then later rules in the file first
    (leaves before the start rule).  Made once per grammar object (kept with it).
    """
    got = _AUGMENTED.get(id(g))
    if got is None or got[0] is not g:
        got = _AUGMENTED[id(g)] = (g, _augment(g))
    return got[1]


def _augment(g: Grammar) -> tuple[Rule, ...]:
    empty = {}
    for r in g.rules:
        if r.is_empty:
            empty.setdefault(r.lhs, r.id)
    out = []
    for file_pos, r in enumerate(g.rules):
        if r.is_empty:
            continue
        removable = [n for n, s in r.rhs if s in empty]
        for k in range(len(removable) + 1):
            for drop in itertools.combinations(removable, k):
                rhs = tuple((n, s) for n, s in r.rhs if n not in drop)
                if not rhs:
                    continue
                if len(rhs) == 1 and rhs[0][1] == r.lhs:
                    continue  # X -> X after folding: a cycle, not a rule
                keep = {n for n, _ in rhs}
                out.append((file_pos, Rule(
                    id=r.id if not drop else f"{r.id}~{'~'.join(drop)}",
                    lhs=r.lhs,
                    rhs=tuple((n, g.super_of(s)) for n, s in rhs),
                    contacts=tuple(c for c in r.contacts if c[0] in keep and c[1] in keep),
                    relations=_fold_relations(r, keep),
                    joints=tuple(j for j in r.joints if j[0] in keep and j[1] in keep),
                    labels={n: v for n, v in r.labels.items() if n in keep},
                    optional=r.optional, mirror_of=r.mirror_of,
                    complete=tuple(c for c in r.complete if c in drop),
                    comment=r.comment, base=r.id, fallback=r.fallback, collect=r.collect,
                    epsilon=tuple(empty[dict(r.rhs)[n]] for n in drop), removed=drop,
                )))
    nts = set(g.nonterminals)
    out.sort(key=lambda fr: (sum(1 for _, s in fr[1].rhs if s in nts), -fr[0], len(fr[1].removed)))
    return tuple(r for _, r in out)


def _fold_relations(r: Rule, keep: set) -> tuple[Relation, ...]:
    """Relations of a variant: those about removed nodes go, except ``nearest(a, b, side)``,
    which becomes ``nearest_not(a, symbol of b, side)``: an empty compartment means
    that nothing of its kind is next to a on that side; ``holds(x, l, r, symbol)``,
    which becomes ``holds_none(l, r, symbol)``: with no compartment, nothing of those
    symbols lies between the walls; and ``reaches(a, b, c)`` (a touches b, or
    touches c that touches b), which becomes ``touches(a, b)``."""
    out = []
    for x in r.relations:
        if all(n in keep for n in x.nodes):
            out.append(x)
        elif x.name == "nearest" and x.nodes[0] in keep and x.nodes[1] not in keep:
            out.append(Relation("nearest_not", (x.nodes[0],), (r.symbol(x.nodes[1]), x.literals[0])))
        elif x.name == "holds" and x.nodes[0] not in keep and all(n in keep for n in x.nodes[1:]):
            out.append(Relation("holds_none", x.nodes[1:], x.literals))
        elif x.name == "reaches" and x.nodes[0] in keep and x.nodes[1] in keep:
            out.append(Relation("touches", x.nodes[:2], ()))  # with no go-between, they touch
    return tuple(out)


def describe_rule(r: Rule, nonterminals=()) -> str:
    rhs = ", ".join(f"{s}" + (f"({n})" if n != s else "") for n, s in r.rhs)
    eps = f"   [with {', '.join(r.epsilon)} empty]" if r.epsilon else ""
    return f"{r.id}: {r.lhs} -> {rhs or 'ε'}{eps}"


def builtin_grammars() -> list[Path]:
    return sorted(p for p in GRAMMAR_DIR.glob("*.toml") if not p.name.startswith("test-"))


def check_files(files) -> int:
    """``flatpack check-grammar``: every problem of every file; exit 3 on any."""
    bad = 0
    for f in files:
        try:
            g = load_grammar(f)
        except GrammarError as exc:
            bad += 1
            print(f"flatpack: {exc.message}", file=sys.stderr)
            print(exc.details, file=sys.stderr)
            continue
        except InputError as exc:
            bad += 1
            print(f"flatpack: {exc.message}", file=sys.stderr)
            continue
        aug = augment(g)
        print(f"{f}: ok: grammar {g.name!r}, {len(g.rules)} rules "
              f"({len(aug)} after augmentation), {len(g.nonterminals)} nonterminals, "
              f"{len(g.terminals)} terminals")
    if bad:
        print(f"flatpack: {bad} of {len(files)} grammar file(s) have problems", file=sys.stderr)
        return 3
    return 0
