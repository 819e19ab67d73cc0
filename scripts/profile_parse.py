"""Profile the parser on one model: .venv/bin/python scripts/profile_parse.py MODEL TYPE [N]"""
import cProfile
import pstats
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "scripts"))
from parse_rates import analysis  # noqa: E402
from flatpack import parse as parse_mod  # noqa: E402
import flatpack.orient  # noqa: E402,F401

name, ftype = sys.argv[1], sys.argv[2]
path = ROOT.parent / "shared" / "data" / "meshes" / name
units = "auto"
if not path.exists():
    path = ROOT / "examples" / name
    units = "mm"
a = analysis({"path": str(path), "units": units}, ftype)
pr = cProfile.Profile()
pr.enable()
res = parse_mod.parse(a, ftype)
pr.disable()
print(res.ok, res.reason, res.search_steps, f"{res.seconds:.3f}")
pstats.Stats(pr).sort_stats("cumulative").print_stats(int(sys.argv[3]) if len(sys.argv) > 3 else 25)
