"""Where does the parser's search go?  .venv/bin/python scripts/search_stats.py MODEL TYPE"""
import collections
import sys
import time

from parse_rates import load_model  # first: it puts src/ on sys.path
from flatpack import parse as parse_mod
import flatpack.orient  # noqa: F401

name, ftype = sys.argv[1], sys.argv[2]
a = load_model(name, ftype)
apps = collections.Counter()
states = [0]
depths = collections.Counter()
orig_contract = parse_mod.Tracer.contract
orig_solve = parse_mod.Tracer.solve


def contract(self, nodes, rule, m):
    apps[rule.id] += 1
    return orig_contract(self, nodes, rule, m)


def solve(self, nodes, trail, st=None):
    states[0] += 1
    depths[len(trail)] += 1
    return orig_solve(self, nodes, trail, st)


parse_mod.Tracer.contract = contract
parse_mod.Tracer.solve = solve
t0 = time.perf_counter()
res = parse_mod.parse(a, ftype)
print(res.ok, res.reason[:200], res.search_steps, f"{time.perf_counter() - t0:.3f}s", res.nearest)
print("states", states[0], "depths", sorted(depths.items()))
for k, v in apps.most_common(30):
    print(f"  {k:<30} {v}")
if res.ok:
    print(" ".join(res.derivation))
    for pid, lab in sorted(res.labels.items()):
        print(f"   P{pid}: {lab}")
