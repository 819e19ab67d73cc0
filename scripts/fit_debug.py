"""Where do the parts of a kit end up?  The draft boxes (mm, kit frame) of the parts whose
name contains one of NAMES, and their joints, before and after the expert rules' fit.

    .venv/bin/python scripts/fit_debug.py MODEL TYPE NAME [NAME ...]

e.g. ``scripts/fit_debug.py ../shared/data/meshes/psb_m771.off table hutch`` shows the hutch
top lying on both sides' ends and covering their edges (docs/expert-rules.md)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
import flatpack.infer as I  # noqa: E402
from flatpack.config import load_config  # noqa: E402
from flatpack.pipeline import AnalysisOptions, analyse  # noqa: E402

path, ftype, names = sys.argv[1], sys.argv[2], sys.argv[3:]
fit = I.fit_without_collapse


def show(drafts, joints, when):
    chosen = [d for d in drafts if any(n in d.name for n in names)]
    keys = {d.key for d in chosen}
    print("==", when)
    for d in chosen:
        print(f"  {d.key} {d.name} {[round(float(x), 1) for x in d.lo]} "
              f"{[round(float(x), 1) for x in d.hi]} {d.thickness_mm} mm")
    for j in joints:
        if j.a in keys or j.b in keys:
            print(f"   joint {j.a} {j.b} along {'xyz'[j.axis]}, side {j.side:+d} ({j.source})")


def traced_fit(drafts, joints, *args, **kwargs):
    show(drafts, joints, "before the fit")
    out = fit(drafts, joints, *args, **kwargs)
    show(drafts, joints, "after the fit")
    return out


I.fit_without_collapse = traced_fit
I.infer(analyse(path, AnalysisOptions(furniture_type=ftype)), load_config(None), None)
