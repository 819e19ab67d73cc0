"""Profile the parser on one model: .venv/bin/python scripts/profile_parse.py MODEL TYPE [N]"""
import cProfile
import pstats
import sys

from parse_rates import load_model  # first: it puts src/ on sys.path
from flatpack import parse as parse_mod
import flatpack.orient  # noqa: F401

name, ftype = sys.argv[1], sys.argv[2]
a = load_model(name, ftype)
pr = cProfile.Profile()
pr.enable()
res = parse_mod.parse(a, ftype)
pr.disable()
print(res.ok, res.reason, res.search_steps, f"{res.seconds:.3f}")
pstats.Stats(pr).sort_stats("cumulative").print_stats(int(sys.argv[3]) if len(sys.argv) > 3 else 25)
