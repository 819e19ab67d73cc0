"""Why does an intended derivation not go through?  Apply the given steps in order and,
at the first one that cannot, print which contact or relation fails.

    UP=y .venv/bin/python scripts/derive_check.py MODEL TYPE STEP [STEP ...]

A STEP is RULE:NAME=IDS[;NAME=IDS...], where IDS are the primitive ids (comma separated)
of the node to bind: a terminal's primitives, or every primitive of a nonterminal made by
an earlier step.  Augmented rules are named as the parser names them (t18b~x~back).  For a
list rule give the items as NAME=IDS/IDS/...  Attachments are applied as the parser's
last tier does (ATTACH=none: the edge strips only); GRAMMAR=FILE tries another grammar.
"""
import os
import sys

from parse_rates import load_model  # first: it puts src/ on sys.path
from flatpack import parse as P
from flatpack.grammar import load_grammar
from flatpack.parse import State


def node_of(nodes, ids):
    want = frozenset(ids)
    for n in nodes.values():
        if not n.generated and frozenset(n.prims) == want:
            return n
    return None


def main(argv) -> int:
    name, ftype, steps = argv[0], argv[1], argv[2:]
    a = load_model(name, ftype)
    g = (load_grammar(os.environ["GRAMMAR"]) if os.environ.get("GRAMMAR")
         else P.load_builtin(ftype)[0])
    graph = a.graphs.graphs[int(os.environ.get("GRAPH", "0"))]
    tr = P.Tracer(g, graph, P.Budget(10 ** 8, 1e18), fallback=True)
    nodes = tr.initial()
    att = P.edge_strips(graph)
    if os.environ.get("ATTACH", "small") != "none":
        att = {**P.attachments(graph), **att}
    if att:
        tr.attached = att
        nodes = tr.attach(nodes, att)
        print("attached:", att)
    tr.untakeable(nodes)  # what each part may be (with its trims), as the parser decides
    rules = {r.id: r for r in tr.rules}
    for step in steps:
        rid, _, spec = step.partition(":")
        rule = rules.get(rid)
        if rule is None:
            print(f"{rid}: no such rule; rules of that stem:",
                  sorted(r for r in rules if r.split("~")[0] == rid.split("~")[0]))
            return 1
        st = State(nodes)
        assign = {}
        for part in filter(None, spec.split(";")):
            nm, _, ids = part.partition("=")
            for k, group in enumerate(ids.split("/")):
                n = node_of(nodes, [int(x) for x in group.split(",")])
                if n is None:
                    print(f"{rid}: no node with primitives {group}; nodes:",
                          sorted((sorted(x.prims), x.sym) for x in nodes.values()))
                    return 1
                assign[f"{nm}#{k}" if rule.collect else nm] = n
        bad = []
        if rule.collect:
            nm = rule.rhs[0][0]
            for key, x in assign.items():
                bad += [f"{key}: {r.text()}" for r in rule.relations
                        if not tr.relation(r, {nm: x}, st)]
        else:
            for nm, sym in rule.rhs:
                if nm not in assign:
                    print(f"{rid}: {nm} ({sym}) not given")
                    return 1
                if not tr._sym_test(sym)(assign[nm]):
                    bad.append(f"{nm} is {assign[nm].sym}, not {sym}")
            bad += [f"contact {x}-{y}" for x, y in rule.contacts
                    if not tr.touching(assign[x], assign[y])]
            bad += [r.text() for r in rule.relations if not tr.relation(r, assign, st)]
        if bad:
            print(f"{rid}: fails: {bad}")
            for nm, x in sorted(assign.items()):
                print(f"   {nm}: {x.sym} {sorted(x.prims)} lo {[round(v) for v in x.lo]} "
                      f"hi {[round(v) for v in x.hi]}")
            return 1
        nodes, app = tr.contract(nodes, rule, assign)
        nst = State(nodes)
        pruned = [why for why, bad in (
            ("apart", tr.apart(nodes, app.made)),
            ("not alive", not tr.alive(nst, app.made)),
            ("dead around", tr.dead_around(nst, app.made))) if bad]
        if tr.dead_around(nst, app.made):
            who = [f"{n.sym} {sorted(n.prims)}" for n in tr.neighbours(nst, app.made)
                   if not n.generated and not (tr.term_alive(nst, n) if n.terminal else tr.alive(nst, n))]
            pruned.append(f"dead: {who}")
        if tr.goal_dead(nst):
            pruned.append("goal dead")
        dead = tr.leaf_dead(nst)
        if dead is not None:
            pruned.append(f"leaf dead: {dead.sym} {sorted(dead.prims)}")
        print(f"{rid}: ok" + (f"; the search prunes it: {pruned}" if pruned else ""))
    left = sorted((sorted(x.prims), x.sym) for x in nodes.values())
    print("left:", left)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
