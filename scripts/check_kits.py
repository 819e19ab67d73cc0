"""build_kit + verify.check on the examples (and any given models)."""
import sys
import time
from pathlib import Path
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
from flatpack.config import load_config  # noqa: E402
from flatpack.kit import build_kit  # noqa: E402
from flatpack.pipeline import AnalysisOptions  # noqa: E402
from flatpack import verify  # noqa: E402

names = sys.argv[1:] or [p.name for p in sorted((ROOT / "examples").glob("*.obj"))]
for name in names:
    path = ROOT / "examples" / name
    units = "mm"
    ftype = "auto"
    truth = path.with_suffix(".parts.json")
    if truth.exists():
        import json
        ftype = json.loads(truth.read_text())["object_type"]
    if not path.exists():
        path = ROOT.parent / "shared" / "data" / "meshes" / name
        units = "auto"
    t0 = time.perf_counter()
    try:
        _, kit = build_kit(path, AnalysisOptions(units=units, furniture_type=ftype), load_config(), nest_parts=False)
        rep = verify.check(kit)
        ok = rep.get("ok") if isinstance(rep, dict) else rep
        print(f"{name:<34} kit ok, {len(kit.parts)} parts, verify ok={ok}  {time.perf_counter() - t0:.1f}s")
        if not ok:
            print("   ", {k: v for k, v in rep.items() if k != "ok"})
    except Exception as exc:  # noqa: BLE001
        print(f"{name:<34} FAILED {type(exc).__name__}: {str(exc)[:300]}")
