import sys
from parse_rates import load_model  # first: it puts src/ on sys.path
from flatpack import parse as P
name, ftype = sys.argv[1], sys.argv[2]
a = load_model(name, ftype)
gi = int(sys.argv[3]) if len(sys.argv) > 3 else 0
graph = a.graphs.graphs[gi]
print("attach small:", P.attachments(graph))
g = P.load_builtin(ftype)[0]
tr = P.Tracer(g, graph, P.Budget(200000, 1e18), fallback=True)
nodes = tr.initial()
att = P.attachments(graph)
stuck = tr.untakeable(nodes)
print("stuck", [n.nid for n in stuck])
nodes = tr.attach(nodes, att)
try:
    trail = tr.solve(nodes, [])
except P._OutOfBudget:
    trail = None
    print("out of budget")
print("ok" if trail else "fail", tr.budget.steps, tr.near)
if not trail and tr.best_nodes:
    for n in tr.best_nodes.values():
        print("  best:", n.sym, sorted(n.prims))
