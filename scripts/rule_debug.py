"""Why does a rule not match?  Reduce greedily with the given rules first, then try one
rule and report, for each of its nodes in matching order, which relation fails.
  .venv/bin/python scripts/rule_debug.py MODEL TYPE RULE [PRE_RULE ...]"""
import sys
from parse_rates import load_model  # first: it puts src/ on sys.path
from flatpack import parse as P
from flatpack.parse import State

name, ftype, target, pre = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
a = load_model(name, ftype)
g = P.load_builtin(ftype)[0]
graph = a.graphs.graphs[0]
tr = P.Tracer(g, graph, P.Budget(10**7, 1e18), fallback=True)
nodes = tr.initial()
rules = {r.id: r for r in tr.rules}
for rid in pre:
    while True:
        st = State(nodes)
        m = next(iter(tr.matches(rules[rid], st)), None)
        if m is None:
            break
        nodes, app = tr.contract(nodes, rules[rid], m)
        print("applied", rid, {k: sorted(v.prims) for k, v in m.items()})
        if rules[rid].collect:
            break
print("state:", [(n.sym, sorted(n.prims)) for n in nodes.values() if not n.terminal])
r = rules[target]
st = State(nodes)
names, sym, optional, order, rel_at, con_at, touch_need = tr._plan(r)
print("order", order)
# brute force: for each node in order, candidates and which relation kills each
import itertools
cands = {n: tr.candidates(st, sym[n]) for n in names}
print({n: [sorted(x.prims)[:3] for x in c] for n, c in cands.items()})
found = 0
for combo in itertools.product(*[cands[n] for n in order]):
    if len({x.nid for x in combo}) < len(combo):
        continue
    assign = dict(zip(order, combo))
    bad = [f"{a}-{b}" for a, b in r.contacts if not tr.touching(assign[a], assign[b])]
    bad += [x.text() for x in r.relations if not tr.relation(x, assign, st)]
    if len(bad) <= 2:
        print({n: sorted(v.prims)[:4] for n, v in assign.items()}, "fails:", bad)
        found += 1
    if found > 15:
        break
