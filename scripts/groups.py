"""Boxes of an OBJ's groups in the kit frame (the true parts of the IKEA models)."""
import sys
from pathlib import Path
import numpy as np
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
from flatpack.pipeline import analyse, AnalysisOptions
name = sys.argv[1]
a = analyse(ROOT.parent / "shared/data/meshes" / name, AnalysisOptions(furniture_type=sys.argv[2] if len(sys.argv) > 2 else "auto"), structural=False)
m = a.mesh
v = np.asarray(a.placed.vertices_mm)
f = np.asarray(m.faces)
print(a.placed.up, a.placed.front)
for gi, gname in enumerate(m.group_names):
    sel = f[np.asarray(m.group_ids) == gi]
    if len(sel) == 0:
        continue
    pts = v[np.unique(sel)]
    print(f"{gname:<30} lo {np.round(pts.min(0)).astype(int).tolist()} size {np.round(pts.max(0)-pts.min(0)).astype(int).tolist()}")
