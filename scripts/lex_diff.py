"""Primitives of a model with the committed lexer and contacts (read with `git show
HEAD:...`, nothing in the repository changes) and with the working ones:
    .venv/bin/python scripts/lex_diff.py MODEL TYPE"""
import sys

import numpy as np

from parse_rates import ROOT, model_path  # first: it puts src/ on sys.path
from flatpack.pipeline import AnalysisOptions


def load(name):
    """The committed version of src/flatpack/<name>.py as module flatpack.<name>_head."""
    import subprocess
    import types
    src = subprocess.run(["git", "show", f"HEAD:src/flatpack/{name}.py"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    mod = types.ModuleType(f"flatpack.{name}_head")
    mod.__package__ = "flatpack"
    sys.modules[mod.__name__] = mod
    exec(compile(src, f"HEAD:{name}.py", "exec"), mod.__dict__)
    return mod


def show(prims, graph):
    for p in prims.items:
        lo, hi = prims.box_mm(p)
        print(f"  P{p.id:<3} {p.kind:<6} lo {np.round(lo).astype(int).tolist()} size "
              f"{np.round(hi - lo).astype(int).tolist()} nb {sorted(graph.neighbours(p.id))}")


def main():
    name, ftype = sys.argv[1], sys.argv[2]
    path, units = model_path(name)
    from flatpack import pipeline
    a = pipeline.analyse(path, AnalysisOptions(furniture_type=ftype, units=units), structural=False)
    old_lex, old_con = load("lex"), load("contacts")
    p_old = old_lex.lex(a.grid, mesh=a.placed)
    g_old = old_con.contacts(p_old)
    print("OLD", g_old.main.variant)
    show(p_old, g_old.main)
    print("NEW", a.graphs.main.variant)
    show(a.primitives, a.graphs.main)


main()
