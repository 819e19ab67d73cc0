"""``python -m flatpack.bench``: how fast, how big, how often it parses (``make bench``).

On the shared models (../shared/data/meshes/MANIFEST.tsv from the repository
root, or ``--manifest``) it measures, each in one run:

- stage timings (load, orient, voxelize, lex, contacts, parse) per model and
  their medians, against the goals (the lexical analysis' median, the parse's
  median and its longest), and the peak memory of each model's analysis: every model runs
  in its own process, which reports ``resource.getrusage`` peak RSS (and the RSS
  after imports, so the analysis' own share can be told apart); before its clock
  starts, the process analyses a small box once, which loads numba's compiled
  kernels (``warm_up_s`` in the report: a cost of each process, like its imports);
- the parse rate per set with the manifest's ``--type`` and with ``--type auto``,
  and how often auto picks the manifest's type;
- primitive coverage (``fidelity.primitive_coverage``: the coverage measure over
  the primitive boxes of ``inspect``) per model, summarised for the Princeton sets,
  and, where the file's groups are its real parts (IKEA), how many of those parts
  a primitive matches (``fidelity.part_recall_precision``);
- our voxelizer against trimesh's ``mesh.voxelized(pitch).fill()`` at the same
  pitch on the same placed mesh: trimesh is slow, so only on a subset (one model
  per set, then more up to 8; 3 with ``--quick``), each in its own process with a
  time limit;
- the whole ``flatpack kit`` run per model (a subprocess; seconds per stage from
  OUT/timings.json) when that command works; failures are recorded, and after two
  internal errors in a row the rest is skipped;
- how cost grows: voxelize and lex time against resolution (60..320 voxels on
  the longest extent) and against face count (one model subdivided 0..3 times
  with trimesh.remesh.subdivide), plotted to bench/scaling.png.

Everything lands in one JSON report, bench/report.json (the folder is
git-ignored), and a readable summary is printed.  Speed goals (the paper's "at
most one second" per model for the analysis; fidelity under a second) are
reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

STAGES = ("load", "orient", "voxelize", "lex", "contacts", "parse")
GOAL_ANALYSIS_S = 1.0  # the paper: "the runtime for each example is at most one second"
GOAL_LEXICAL_MEDIAN_S = 0.5  # issue 2: load + voxelize + lex + contacts, median per model
GOAL_PARSE_MEDIAN_S = 0.1  # issue 3: parse time, median per model
GOAL_PARSE_MAX_S = 5.0  # issue 3: no model's parse takes longer
GOAL_FIDELITY_S = 1.0
RESOLUTIONS = (60, 100, 160, 240, 320)
RESOLUTIONS_QUICK = (60, 120, 240)
SUBDIVISIONS = (0, 1, 2, 3)
SUBDIVISIONS_QUICK = (0, 1, 2)
VOX_MODELS, VOX_MODELS_QUICK = 8, 3
SCALING_MODEL = "ikea_bookcase_billy_0191.obj"


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def default_manifest() -> Path:
    return (repo_root() / ".." / "shared" / "data" / "meshes" / "MANIFEST.tsv").resolve()


# ---------------------------------------------------------------- workers (own process)

def _rss_mb() -> float:
    import resource
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kilobytes on Linux
    return kb / 1024.0 if sys.platform != "darwin" else kb / 1024.0 / 1024.0


def _warm_up() -> float:
    """Seconds to load the compiled kernels (numba: from its cache, or compiled on a first
    run) by analysing a box on a coarse grid (a few thousand voxels, so that the peak
    memory stays the model's): a cost of the process, like its imports, paid before the
    clock of the model starts."""
    import tempfile

    import trimesh

    from .errors import FlatpackError
    from .pipeline import AnalysisOptions, analyse

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        box = Path(tmp) / "box.obj"
        trimesh.creation.box((800.0, 400.0, 1200.0)).export(box)
        try:
            analyse(str(box), AnalysisOptions(furniture_type="cabinet", resolution=32))
        except FlatpackError:
            pass  # a box is no cabinet; the kernels ran
    return time.perf_counter() - t0


def worker_analyse(path: str, furniture_type: str) -> dict:
    """One model's analysis: stage seconds, peak memory, parse with its type and auto."""
    import scipy.ndimage  # noqa: F401 -- imports before the clock starts
    import scipy.spatial  # noqa: F401
    import trimesh  # noqa: F401

    from .fidelity import group_boxes, part_recall_precision, primitive_coverage
    from .pipeline import AnalysisOptions, Timer, analyse

    warm_up_s = _warm_up()
    base = _rss_mb()
    timer = Timer()
    out: dict = {"type": furniture_type, "warm_up_s": warm_up_s}
    try:
        a = analyse(path, AnalysisOptions(furniture_type=furniture_type), timer)
    except Exception as exc:  # noqa: BLE001 -- reported, not raised
        out.update(error=f"{type(exc).__name__}: {getattr(exc, 'message', exc)}",
                   timings_s=dict(timer.seconds), peak_rss_mb=_rss_mb(),
                   baseline_rss_mb=base)
        return out
    out["peak_rss_mb"] = _rss_mb()
    out["baseline_rss_mb"] = base
    out["timings_s"] = {k: timer.seconds.get(k, 0.0) for k in STAGES}
    out["analysis_s"] = sum(out["timings_s"].values())
    g = a.grid
    out.update(faces=int(len(a.mesh.faces)), vertices=int(len(a.mesh.vertices)),
               grid_shape=list(g.shape), pitch_mm=float(g.pitch_mm),
               filled_voxels=int(np.asarray(g.filled).sum()),
               primitives=len(a.primitives.items),
               size_mm=[float(v) for v in a.placed.extents_mm],
               parse_ok=bool(a.parse.ok) if a.parse is not None else None,
               parse_type=getattr(a.parse, "furniture_type", "") if a.parse else "",
               parse_reason=getattr(a.parse, "reason", "") if a.parse else "")
    t0 = time.perf_counter()
    boxes = [b for p in a.primitives.items for b in a.primitives.shape_boxes_mm(p)]
    pc = primitive_coverage(a.placed.vertices_mm, a.mesh.faces, boxes)
    out["primitive_coverage"] = pc["coverage"]
    out["primitive_coverage_s"] = time.perf_counter() - t0
    if a.mesh.group_ids is not None and len(a.mesh.group_names) > 1:
        # the file's groups against the primitives (meaningful where groups are real parts)
        true_b = group_boxes(a.mesh.vertices, a.mesh.faces, a.mesh.group_ids,
                             a.placed.model_to_kit)
        pr = part_recall_precision(true_b, boxes, float(np.max(a.placed.extents_mm)))
        out["primitives_vs_groups"] = {k: pr[k] for k in ("true", "found", "matched", "recall",
                                                          "precision", "mean_iou")}
    if furniture_type == "auto":
        out.update(auto_ok=out["parse_ok"], auto_type=out["parse_type"])
    else:
        try:
            b = analyse(path, AnalysisOptions(furniture_type="auto"), Timer())
            out.update(auto_ok=bool(b.parse.ok), auto_type=b.parse.furniture_type or "",
                       auto_reason=b.parse.reason)
        except Exception as exc:  # noqa: BLE001
            out.update(auto_ok=False, auto_type="", auto_reason=f"{type(exc).__name__}: {exc}")
    return out


def worker_voxels(path: str, furniture_type: str) -> dict:
    """Our voxelizer against trimesh's voxelized(pitch).fill() on the same placed mesh."""
    import trimesh

    from .mesh_io import load_mesh
    from .orient import OrientOptions, orient
    from .voxelize import voxelize

    mesh = load_mesh(path)
    placed = orient(mesh, OrientOptions(furniture_type=furniture_type))
    ours = []
    grid = None
    for _ in range(3):
        t0 = time.perf_counter()
        grid = voxelize(placed)
        ours.append(time.perf_counter() - t0)
    tm = trimesh.Trimesh(vertices=np.asarray(placed.vertices_mm), faces=np.asarray(placed.faces),
                         process=False)
    t0 = time.perf_counter()
    vg = tm.voxelized(pitch=grid.pitch_mm).fill()
    theirs = time.perf_counter() - t0
    return {"faces": int(len(mesh.faces)), "pitch_mm": float(grid.pitch_mm),
            "ours_s": min(ours), "trimesh_s": theirs, "ratio": theirs / max(min(ours), 1e-9),
            "ours_filled": int(np.asarray(grid.filled).sum()),
            "trimesh_filled": int(vg.filled_count)}


def _worker_main(argv) -> int:
    kind, path, ftype = argv
    fn = {"analyse": worker_analyse, "voxels": worker_voxels}[kind]
    try:
        res = fn(path, ftype)
    except Exception as exc:  # noqa: BLE001
        res = {"error": f"{type(exc).__name__}: {getattr(exc, 'message', exc)}"}
    sys.stdout.write(json.dumps(res) + "\n")
    return 0


def _run_worker(kind: str, path: Path, ftype: str, timeout_s: float) -> dict:
    cmd = [sys.executable, "-m", "flatpack.bench", "--worker", kind, str(path), ftype]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                           env=dict(os.environ, MPLBACKEND="Agg"), stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return {"error": f"no result within {timeout_s:g} s; killed",
                "process_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        err = (p.stderr.strip().splitlines() or [f"exit code {p.returncode}"])[-1]
        return {"error": err, "process_s": wall}
    res = json.loads(lines[-1])
    res["process_s"] = wall
    return res


# ---------------------------------------------------------------- the kit command

def run_kit(path: Path, ftype: str, timeout_s: float) -> dict:
    from .evaluate import _read_timings, failing_stage, first_error_line

    with tempfile.TemporaryDirectory(prefix="flatpack-bench-") as tmp:
        out = Path(tmp) / "kit"
        cmd = [sys.executable, "-m", "flatpack", "kit", str(path), "-o", str(out), "--json",
               "-q", "--type", ftype]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                               env=dict(os.environ, MPLBACKEND="Agg"), stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return {"ok": False, "exit_code": None, "stage": "timeout",
                    "message": f"no result within {timeout_s:g} s; killed",
                    "wall_s": time.perf_counter() - t0}
        wall = time.perf_counter() - t0
        res = {"exit_code": p.returncode, "wall_s": wall,
               "timings_s": _read_timings(out / "timings.json")}
        if p.returncode == 0 and (out / "kit.json").is_file():
            res.update(ok=True, stage="", message="")
        else:
            line = first_error_line(p.stderr)
            res.update(ok=False, stage=failing_stage(p.returncode, line),
                       message=line[len("flatpack:"):].strip() if line.startswith("flatpack:")
                       else (line or f"exit code {p.returncode}"))
        return res


# ---------------------------------------------------------------- scaling

def _best(fn, repeat: int) -> tuple[float, object]:
    best, res = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fn()
        best = min(best, time.perf_counter() - t0)
    return best, res


def scaling(path: Path, ftype: str, resolutions, subdivisions, repeat: int) -> dict:
    """Voxelize and lex time against resolution and against face count (in this process)."""
    import trimesh

    from .lex import lex
    from .mesh_io import load_mesh
    from .orient import OrientOptions, orient
    from .records import frozen_array
    from .voxelize import voxelize

    mesh = load_mesh(path)
    placed = orient(mesh, OrientOptions(furniture_type=ftype))
    by_res = []
    for res in resolutions:
        tv, grid = _best(lambda r=res: voxelize(placed, resolution=r), repeat)
        tl, prims = _best(lambda g=grid: lex(g), repeat)
        by_res.append({"resolution": res, "pitch_mm": float(grid.pitch_mm),
                       "voxels": int(np.prod(grid.shape)),
                       "filled": int(np.asarray(grid.filled).sum()),
                       "voxelize_s": tv, "lex_s": tl, "primitives": len(prims.items)})
    by_faces = []
    v_file = np.asarray(mesh.vertices, dtype=float)
    v_kit = np.asarray(placed.vertices_mm, dtype=float)
    faces = np.asarray(mesh.faces)
    level = 0
    for n in sorted(subdivisions):
        while level < n:
            v_file, f_new = trimesh.remesh.subdivide(v_file, faces)
            v_kit, _ = trimesh.remesh.subdivide(v_kit, faces)
            faces = f_new
            level += 1
        src = replace(mesh, vertices=frozen_array(v_file), faces=frozen_array(faces),
                      group_ids=None)
        pm = replace(placed, source=src, vertices_mm=frozen_array(v_kit))
        tv, grid = _best(lambda p=pm: voxelize(p), repeat)
        tl, prims = _best(lambda g=grid: lex(g), repeat)
        by_faces.append({"subdivisions": n, "faces": int(len(faces)), "voxelize_s": tv,
                         "lex_s": tl, "filled": int(np.asarray(grid.filled).sum()),
                         "primitives": len(prims.items)})
    return {"model": path.name, "type": ftype, "by_resolution": by_res, "by_faces": by_faces,
            "voxelize_exponent_resolution": _slope([r["resolution"] for r in by_res],
                                                   [r["voxelize_s"] for r in by_res]),
            "lex_exponent_resolution": _slope([r["resolution"] for r in by_res],
                                              [r["lex_s"] for r in by_res]),
            "voxelize_exponent_faces": _slope([r["faces"] for r in by_faces],
                                              [r["voxelize_s"] for r in by_faces]),
            "lex_exponent_faces": _slope([r["faces"] for r in by_faces],
                                         [r["lex_s"] for r in by_faces])}


def _slope(x, y):
    """The exponent k of y ~ x^k (least squares in log-log)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = (x > 0) & (y > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def plot_scaling(sc: dict, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), dpi=100)
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(1, 2)
    def panel(ax, rows, key, xlabel, title):
        x = [d[key] for d in rows]
        ax.loglog(x, [d["voxelize_s"] for d in rows], "o-", label="voxelize")
        ax.loglog(x, [d["lex_s"] for d in rows], "s-", label="lex")
        ax.set_xlabel(xlabel)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()

    panel(a1, sc["by_resolution"], "resolution", "voxels on the longest extent",
          f"{sc['model']}: against resolution")
    a1.set_ylabel("seconds")
    panel(a2, sc["by_faces"], "faces", "faces (subdivided 0..n times), default resolution",
          "against face count")
    fig.tight_layout()
    fig.savefig(path, format="png")


# ---------------------------------------------------------------- the run

def _median(vals):
    vals = [float(v) for v in vals if v is not None]
    return float(np.median(vals)) if vals else None


def _subset(models, per_set: int):
    seen: dict = {}
    out = []
    for m in models:
        if seen.get(m.set, 0) < per_set:
            out.append(m)
            seen[m.set] = seen.get(m.set, 0) + 1
    return out


def _vox_subset(models, n: int):
    """One model per set in manifest order, then the second of each set, ... up to n."""
    by_set: dict = {}
    for m in models:
        by_set.setdefault(m.set, []).append(m)
    out, k = [], 0
    while len(out) < n and any(len(v) > k for v in by_set.values()):
        for v in by_set.values():
            if len(v) > k and len(out) < n:
                out.append(v[k])
        k += 1
    return sorted(out, key=lambda m: m.index)


def _longest_parse(good: list[dict]) -> dict:
    """The longest parse of the models analysed: its seconds and its model."""
    worst = max(good, key=lambda r: r["timings_s"]["parse"], default=None)
    if worst is None:
        return {"parse_max_s": None, "parse_max_model": ""}
    return {"parse_max_s": worst["timings_s"]["parse"], "parse_max_model": worst["model"]}


def parse_rates(models, results) -> list[dict]:
    rows = []
    for s in dict.fromkeys(m.set for m in models):
        ms = [(m, results[m.index]) for m in models if m.set == s]
        ok = [r for _, r in ms if "error" not in r]
        rows.append({
            "set": s, "models": len(ms), "analysed": len(ok),
            "parsed_with_type": sum(1 for r in ok if r.get("parse_ok")),
            "parsed_auto": sum(1 for r in ok if r.get("auto_ok")),
            "auto_picks_type": sum(1 for m, r in ms if r.get("auto_ok")
                                   and r.get("auto_type") == m.furniture_type),
            "median_primitive_coverage": _median(r.get("primitive_coverage") for r in ok),
        })
    return rows


def run(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m flatpack.bench",
                                 description="speed, memory and parse-rate report")
    ap.add_argument("--out", default=None, help="report folder (default bench/ in the repo)")
    ap.add_argument("--manifest", default=None,
                    help="manifest TSV (default ../shared/data/meshes/MANIFEST.tsv)")
    ap.add_argument("--quick", action="store_true",
                    help="2 models per set, 3 for the trimesh comparison, fewer scaling points")
    ap.add_argument("--timeout-s", type=float, default=300.0, help="per model and measurement")
    ap.add_argument("--kit-models", type=int, default=None,
                    help="run the whole kit on only the first N models (quick: 2)")
    ap.add_argument("--no-kit", action="store_true", help="skip the kit runs")
    ap.add_argument("--no-trimesh", action="store_true", help="skip the trimesh comparison")
    ap.add_argument("--worker", nargs=3, metavar=("KIND", "MODEL", "TYPE"),
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker_main(args.worker)

    from .evaluate import read_models
    from .outdir import dumps

    manifest = Path(args.manifest) if args.manifest else default_manifest()
    if not manifest.exists():
        print(f"bench: {manifest}: no such manifest (give --manifest)", file=sys.stderr)
        return 2
    out_dir = Path(args.out) if args.out else repo_root() / "bench"
    out_dir.mkdir(parents=True, exist_ok=True)
    all_models = read_models(manifest)
    models = _subset(all_models, 2) if args.quick else all_models
    t_start = time.perf_counter()
    say = _Printer()
    say(f"bench: {len(models)} of {len(all_models)} models from {manifest}"
        + (" (quick)" if args.quick else ""))

    # 1. analysis per model, each in its own process
    results = {}
    for m in models:
        r = _run_worker("analyse", m.path, m.furniture_type, args.timeout_s)
        results[m.index] = r
        say.progress(m, r)
    per_model = []
    for m in models:
        r = dict(results[m.index])
        if not m.true_parts:  # groups that are not known to be the real parts say nothing
            r.pop("primitives_vs_groups", None)
        per_model.append({"model": m.name, "set": m.set, "type": m.furniture_type, **r})
    good = [r for r in per_model if "error" not in r]
    medians = {k: _median(r["timings_s"].get(k) for r in good) for k in STAGES}
    medians["analysis"] = _median(r["analysis_s"] for r in good)
    # the lexical analysis of the issue: load (with orient) + voxelize + lex + contacts
    medians["lexical"] = _median(r["analysis_s"] - r["timings_s"]["parse"] for r in good)
    medians["peak_rss_mb"] = _median(r["peak_rss_mb"] for r in good)
    medians["analysis_rss_mb"] = _median(r["peak_rss_mb"] - r["baseline_rss_mb"] for r in good)
    rates = parse_rates(models, results)
    psb = [r for r in per_model if r["set"].startswith("psb") and "error" not in r]

    # 2. the voxelizer against trimesh, on a subset
    vox = []
    if not args.no_trimesh:
        subset = _vox_subset(all_models if not args.quick else models,
                             VOX_MODELS_QUICK if args.quick else VOX_MODELS)
        for m in subset:
            r = _run_worker("voxels", m.path, m.furniture_type, args.timeout_s)
            vox.append({"model": m.name, "set": m.set, **r})
            say(f"  voxels {m.name}: " + (r["error"] if "error" in r else
                f"ours {r['ours_s']:.3f} s, trimesh {r['trimesh_s']:.3f} s "
                f"({r['ratio']:.1f}x), filled {r['ours_filled']} vs {r['trimesh_filled']}"))
    vox_ok = [v for v in vox if "error" not in v]

    # 3. the whole kit command
    kits = []
    if not args.no_kit:
        n = args.kit_models if args.kit_models is not None else (2 if args.quick else None)
        internal = 0
        for m in models[:n] if n is not None else models:
            if internal >= 2:
                kits.append({"model": m.name, "set": m.set, "skipped": True,
                             "message": "skipped: the kit command failed internally twice"})
                continue
            r = run_kit(m.path, m.furniture_type, args.timeout_s)
            internal = internal + 1 if r.get("exit_code") == 1 else 0
            kits.append({"model": m.name, "set": m.set, **r})
            say(f"  kit {m.name}: " + ("ok" if r["ok"] else f"{r['stage']}: {r['message']}")
                + f" ({r['wall_s']:.1f} s)")

    # 4. scaling
    sc_model = next((m for m in all_models if Path(m.name).name == SCALING_MODEL),
                    all_models[0])
    sc = scaling(sc_model.path, sc_model.furniture_type,
                 RESOLUTIONS_QUICK if args.quick else RESOLUTIONS,
                 SUBDIVISIONS_QUICK if args.quick else SUBDIVISIONS,
                 repeat=1 if args.quick else 2)
    plot_scaling(sc, out_dir / "scaling.png")

    report = {
        "format": "flatpack-bench/1",
        "quick": bool(args.quick),
        "manifest": str(manifest),
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "cpus": os.cpu_count()},
        "models": per_model,
        "medians_s": medians,
        "parse_rates": rates,
        "primitive_coverage_psb": {
            "models": len(psb), "median": _median(r["primitive_coverage"] for r in psb),
            "at_least_0_95": sum(1 for r in psb if r["primitive_coverage"] >= 0.95),
            "per_model": {r["model"]: r["primitive_coverage"] for r in psb}},
        "voxelizer_vs_trimesh": {
            "note": "trimesh voxelized(pitch).fill() at our pitch on the same placed mesh; "
                    f"a subset of {len(vox)} models because trimesh is slow",
            "models": vox, "median_ratio": _median(v["ratio"] for v in vox_ok),
            "total_ours_s": sum(v["ours_s"] for v in vox_ok),
            "total_trimesh_s": sum(v["trimesh_s"] for v in vox_ok)},
        "kit_runs": kits,
        "scaling": sc,
        "goals": {
            "analysis_at_most_s": GOAL_ANALYSIS_S,
            "analysis_within_goal": sum(1 for r in good
                                        if r["analysis_s"] - r["timings_s"]["load"]
                                        <= GOAL_ANALYSIS_S),
            "analysis_models": len(good),
            "analysis_goal_note": "the paper: at most 1 s per model; counted without load",
            "lexical_median_at_most_s": GOAL_LEXICAL_MEDIAN_S,
            "lexical_median_s": medians["lexical"],
            "lexical_note": "median of load + orient + voxelize + lex + contacts per model",
            "primitive_coverage_s_max": max((r["primitive_coverage_s"] for r in good),
                                            default=None),
            "parse_median_at_most_s": GOAL_PARSE_MEDIAN_S,
            "parse_median_s": medians["parse"],
            "parse_max_at_most_s": GOAL_PARSE_MAX_S,
            **_longest_parse(good),
        },
        "seconds": time.perf_counter() - t_start,
    }
    (out_dir / "report.json").write_text(dumps(report), encoding="utf-8")
    print_summary(report, out_dir)
    return 0


class _Printer:
    def __call__(self, text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    def progress(self, m, r) -> None:
        if "error" in r:
            self(f"  {m.name}: {r['error']}")
        else:
            self(f"  {m.name}: {r['analysis_s']:.2f} s, {r['peak_rss_mb']:.0f} MB, "
                 f"parse {'ok' if r.get('parse_ok') else 'no'}, auto {r.get('auto_type') or '-'}")


def _f(v, fmt="{:.3f}"):
    return "-" if v is None else fmt.format(v)


def _table(head, rows) -> str:
    cells = [[str(c) for c in head]] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(head))]

    def numeric(text: str) -> bool:
        try:
            float(text.rstrip("x"))
            return True
        except ValueError:
            return text in ("-", "")
    left = [not all(numeric(r[i]) for r in cells[1:]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w[i]) if left[i] else c.rjust(w[i]) for i, c in enumerate(r))
             for r in cells]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def print_summary(rep: dict, out_dir: Path) -> None:
    p = print
    p(f"\nflatpack bench{' (quick)' if rep['quick'] else ''}: {len(rep['models'])} models, "
      f"{rep['seconds']:.0f} s, {rep['machine']['cpus']} CPUs\n")
    rows = []
    for r in rep["models"]:
        if "error" in r:
            # the model, its set, a dash for the faces, each stage and four totals,
            # and the error under "prim cov"
            rows.append([r["model"], r["set"]] + ["-"] * (len(STAGES) + 5) + [r["error"][:40]])
            continue
        t = r["timings_s"]
        rows.append([r["model"], r["set"], r["faces"]] + [_f(t[k]) for k in STAGES]
                    + [_f(r["analysis_s"]), _f(r["peak_rss_mb"], "{:.0f}"),
                       "ok" if r["parse_ok"] else "no",
                       f"{r.get('auto_type') or '-'}{'' if r.get('auto_ok') else ' (no)'}",
                       _f(r["primitive_coverage"], "{:.3f}")])
    med = rep["medians_s"]
    rows.append(["median", "", ""] + [_f(med[k]) for k in STAGES]
                + [_f(med["analysis"]), _f(med["peak_rss_mb"], "{:.0f}"), "", "", ""])
    p(_table(["model", "set", "faces"] + list(STAGES) + ["total s", "peak MB", "parse",
                                                          "auto", "prim cov"], rows))
    g = rep["goals"]
    p(f"\nanalysis goal (paper: <= {g['analysis_at_most_s']:g} s per model, without load): "
      f"{g['analysis_within_goal']} / {g['analysis_models']} models; "
      f"median analysis RSS {_f(med['analysis_rss_mb'], '{:.0f}')} MB above imports")
    p(f"lexical analysis (load + orient + voxelize + lex + contacts): median "
      f"{_f(g['lexical_median_s'])} s (goal <= {g['lexical_median_at_most_s']:g} s)")
    if g.get("parse_max_s") is not None:
        p(f"parse time: median {_f(g['parse_median_s'])} s (goal <= {g['parse_median_at_most_s']:g} s), "
          f"longest {_f(g['parse_max_s'])} s on {g['parse_max_model']} "
          f"(goal: none over {g['parse_max_at_most_s']:g} s)")
    p("\nparse rate per set")
    p(_table(["set", "models", "with --type", "with auto", "auto picks type", "prim cov"],
             [[r["set"], r["models"], r["parsed_with_type"], r["parsed_auto"],
               r["auto_picks_type"], _f(r["median_primitive_coverage"])]
              for r in rep["parse_rates"]]))
    pc = rep["primitive_coverage_psb"]
    p(f"\nprimitive coverage (Princeton models): median {_f(pc['median'])}, "
      f"{pc['at_least_0_95']} / {pc['models']} at >= 0.95")
    tp = [r for r in rep["models"] if r.get("primitives_vs_groups")]
    if tp:
        p("\nprimitives against the true parts (OBJ groups; box IoU >= 0.5, one to one)")
        p(_table(["model", "true", "primitives", "matched", "recall", "precision"],
                 [[r["model"], r["primitives_vs_groups"]["true"],
                   r["primitives_vs_groups"]["found"], r["primitives_vs_groups"]["matched"],
                   _f(r["primitives_vs_groups"]["recall"], "{:.2f}"),
                   _f(r["primitives_vs_groups"]["precision"], "{:.2f}")] for r in tp]))
    v = rep["voxelizer_vs_trimesh"]
    if v["models"]:
        p(f"\nvoxelizer vs {v['note']}")
        p(_table(["model", "faces", "pitch mm", "ours s", "trimesh s", "ratio", "ours filled",
                  "trimesh filled"],
                 [[m["model"], m.get("faces", "-"), _f(m.get("pitch_mm"), "{:.1f}"),
                   _f(m.get("ours_s")), _f(m.get("trimesh_s")), _f(m.get("ratio"), "{:.1f}x"),
                   m.get("ours_filled", "-"), m.get("trimesh_filled", m.get("error", "-"))]
                  for m in v["models"]]))
        p(f"median ratio {_f(v['median_ratio'], '{:.1f}x')} (trimesh time / ours)")
    if rep["kit_runs"]:
        p("\nflatpack kit (whole run)")
        p(_table(["model", "result", "wall s", "stages (s) or message"],
                 [[k["model"], "skipped" if k.get("skipped") else
                   ("ok" if k["ok"] else f"{k['stage']} (exit {k['exit_code']})"),
                   _f(k.get("wall_s"), "{:.1f}"),
                   " ".join(f"{a} {b:.2f}" for a, b in (k.get("timings_s") or {}).items())
                   or (k.get("message") or "")[:70]]
                  for k in rep["kit_runs"]]))
    sc = rep["scaling"]
    p(f"\nscaling on {sc['model']} (plot: {out_dir / 'scaling.png'})")
    p(_table(["resolution", "pitch mm", "voxels", "voxelize s", "lex s"],
             [[r["resolution"], _f(r["pitch_mm"], "{:.1f}"), r["voxels"], _f(r["voxelize_s"]),
               _f(r["lex_s"])] for r in sc["by_resolution"]]))
    p(_table(["subdivisions", "faces", "voxelize s", "lex s"],
             [[r["subdivisions"], r["faces"], _f(r["voxelize_s"]), _f(r["lex_s"])]
              for r in sc["by_faces"]]))
    p(f"time ~ resolution^k: voxelize k = {_f(sc['voxelize_exponent_resolution'], '{:.2f}')}, "
      f"lex k = {_f(sc['lex_exponent_resolution'], '{:.2f}')}; "
      f"time ~ faces^k: voxelize k = {_f(sc['voxelize_exponent_faces'], '{:.2f}')}, "
      f"lex k = {_f(sc['lex_exponent_faces'], '{:.2f}')}")
    p(f"\nreport: {out_dir / 'report.json'}")


def main(argv=None) -> int:
    try:
        return run(argv)
    except KeyboardInterrupt:
        print("bench: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
