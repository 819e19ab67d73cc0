"""Structural-analysis parse rates on the shared models and the examples.

    .venv/bin/python scripts/parse_rates.py [--sets SET,...] [--only NAME,...] [--auto]
                                             [--save FILE] [--compare FILE] [-j N]

For every model of ../shared/data/meshes/MANIFEST.tsv (and examples/*.obj, in mm) it
runs the analysis up to the contact graphs (cached in scripts/.cache, keyed by the
source of the stages before the parser, so parser and grammar changes re-parse only),
then parses with the manifest's type (and with ``--auto``, as --type auto does: every type
oriented for itself, the next best up axes when none parses, then ranked) and prints
per model: ok, seconds, search steps, the reason of a failure; per set: the rates; and
the median and max parse time.  ``--save`` writes the outcomes as JSON, ``--compare``
prints what changed against such a file.
"""

from __future__ import annotations

import argparse
import os
import csv
import hashlib
import json
import pickle
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
MESHES = ROOT.parent / "shared" / "data" / "meshes"
CACHE = ROOT / "scripts" / ".cache"
PRE_PARSE = ["orient.py", "voxelize.py", "lex.py", "contacts.py", "mesh_io.py", "records.py",
             "constants.py", "pipeline.py"]


def _code_key() -> str:
    h = hashlib.sha256()
    for name in PRE_PARSE:
        h.update((ROOT / "src" / "flatpack" / name).read_bytes())
    return h.hexdigest()[:16]


def models():
    out = []
    with open(MESHES / "MANIFEST.tsv") as fh:
        for row in csv.DictReader(fh, delimiter="\t"):
            out.append({"name": row["file"], "path": str(MESHES / row["file"]),
                        "type": row["type"], "set": row["set"], "units": "auto"})
    for p in sorted((ROOT / "examples").glob("*.obj")):
        truth = json.loads(p.with_suffix(".parts.json").read_text())
        out.append({"name": p.name, "path": str(p), "type": truth["object_type"],
                    "set": "examples", "units": "mm"})
    return out


def analysis(m: dict, ftype: str, up_rank: int = 0):
    from flatpack.pipeline import AnalysisOptions, analyse
    up = m.get("up", "auto")
    st = Path(m["path"]).stat()  # a regenerated model is analysed again
    key = hashlib.sha256(f"{m['path']}|{st.st_size}|{st.st_mtime_ns}|{ftype}|{m['units']}|{up}|"
                         f"{up_rank}|{_code_key()}".encode()).hexdigest()[:20]
    f = CACHE / f"{Path(m['path']).stem}-{ftype}-{key}.pkl"
    if f.exists():
        try:
            return pickle.loads(f.read_bytes())
        except Exception:  # noqa: BLE001 - a stale or broken cache file is rebuilt
            pass
    a = analyse(m["path"], AnalysisOptions(furniture_type=ftype, units=m["units"], up=up,
                                           up_rank=up_rank), structural=False)
    CACHE.mkdir(parents=True, exist_ok=True)
    f.write_bytes(pickle.dumps(a))
    return a


def model_path(name: str) -> tuple[Path, str]:
    """The file of the model called NAME and its units: ../shared/data/meshes/NAME (units
    auto) if it exists, else examples/NAME (units mm)."""
    path = MESHES / name
    if path.exists():
        return path, "auto"
    return ROOT / "examples" / name, "mm"


def load_model(name: str, ftype: str):
    """The (cached) analysis of the model called NAME (see model_path) for type FTYPE."""
    path, units = model_path(name)
    return analysis({"path": str(path), "units": units, "up": os.environ.get("UP", "auto")}, ftype)


def truth_check(m: dict, res) -> str:
    """For an example: do the parsed roles agree with the truth file?  '' when they do."""
    if m["set"] != "examples" or not res.ok:
        return ""
    sys.path.insert(0, str(ROOT / "scripts"))
    from roles_check import compare_roles
    return compare_roles(Path(m["path"]), res)


def _parse_typed(m: dict, ftype: str):
    """(analysis, result, seconds) of one furniture type on its inferred up axis."""
    from flatpack import parse as parse_mod
    a = analysis(m, ftype)
    t0 = time.perf_counter()
    res = parse_mod.parse(a, ftype)
    dt = time.perf_counter() - t0
    return a, res, dt


def _restand(m: dict, ftype: str, a, res, dt):
    """As pipeline._restand: the first next best up axis that gives a derivation."""
    from flatpack import parse as parse_mod
    from flatpack.pipeline import retry_budget_steps
    for rank in range(1, a.placed.up_alternatives + 1 if m.get("up", "auto") == "auto" else 1):
        alt = analysis(m, ftype, rank)
        t0 = time.perf_counter()
        alt_res = parse_mod.parse(alt, ftype,
                                  max_steps=retry_budget_steps(rank, a.placed.up_alternatives))
        dt += time.perf_counter() - t0
        if alt_res.ok:
            return alt, alt_res, dt
    return a, res, dt


def run_one(args):
    m, ftype = args
    import flatpack.orient  # noqa: F401 - imported by the pipeline before the parser runs
    from flatpack import catalog
    from flatpack.parse import rank_results
    try:
        if ftype != "auto":
            a, res, dt = _parse_typed(m, ftype)
            if not res.ok:
                a, res, dt = _restand(m, ftype, a, res, dt)
        else:  # as pipeline.analyse: each type oriented for itself, then ranked
            runs = [_parse_typed(m, t) for t in catalog.FURNITURE_TYPES]
            if not any(r.ok for _, r, _ in runs):
                runs = [_restand(m, t, *run) for t, run in zip(catalog.FURNITURE_TYPES, runs)]
            best = rank_results([(r, x.placed.extents_mm) for x, r, _ in runs])
            a, res = next((x, r) for x, r, _ in runs if r is best)
            dt = sum(d for _, _, d in runs)
    except Exception as exc:  # noqa: BLE001
        return {"name": m["name"], "set": m["set"], "type": ftype, "ok": False,
                "reason": f"analysis failed: {exc}", "seconds": 0.0, "steps": 0, "chosen": ""}
    labels = sorted(set(res.labels.values())) if res.ok else []
    out = {"name": m["name"], "set": m["set"], "type": ftype, "ok": bool(res.ok),
           "reason": res.reason if not res.ok else "", "seconds": round(dt, 4),
           "steps": res.search_steps, "chosen": res.furniture_type if res.ok else "",
           "nearest": res.nearest, "labels": labels, "prims": len(a.primitives.items),
           "derivation": res.derivation if res.ok else []}
    if res.ok and m["set"] == "examples":
        try:
            out["truth"] = truth_check(m, res)
        except Exception as exc:  # noqa: BLE001
            out["truth"] = f"truth check failed: {exc}"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", default="")
    ap.add_argument("--only", default="")
    ap.add_argument("--auto", action="store_true", help="also parse with --type auto")
    ap.add_argument("--save", default="")
    ap.add_argument("--compare", default="")
    ap.add_argument("-j", type=int, default=2)
    ap.add_argument("-v", action="store_true", help="print labels and derivations")
    args = ap.parse_args(argv)
    ms = models()
    if args.sets:
        keep = set(args.sets.split(","))
        ms = [m for m in ms if m["set"] in keep]
    if args.only:
        keep = set(args.only.split(","))
        ms = [m for m in ms if m["name"] in keep or Path(m["name"]).stem in keep]
    jobs = [(m, m["type"]) for m in ms]
    if args.auto:
        jobs += [(m, "auto") for m in ms]
    with ProcessPoolExecutor(max_workers=max(1, args.j)) as ex:
        rows = list(ex.map(run_one, jobs))
    manifest_type = {m["name"]: m["type"] for m in ms}
    for r in rows:
        flag = "ok " if r["ok"] else "-- "
        extra = ""
        if r["type"] == "auto" and r["ok"]:
            extra = f" auto->{r['chosen']}" + ("" if r["chosen"] == manifest_type[r["name"]]
                                               else " WRONG TYPE")
        if r.get("truth"):
            extra += f" TRUTH: {r['truth']}"
        print(f"{flag}{r['set']:<26} {r['name']:<32} {r['type']:<7} {r['seconds']:7.3f}s "
              f"{r['steps']:>7} {r.get('prims', 0):>3}p {extra}{r['reason'][:150]}")
        if args.v and r["ok"]:
            print("      ", " ".join(r["labels"]), "|", " ".join(r["derivation"]))
    print()
    sets = []
    for r in rows:
        if r["set"] not in sets:
            sets.append(r["set"])
    for s in sets:
        typed = [r for r in rows if r["set"] == s and r["type"] != "auto"]
        auto = [r for r in rows if r["set"] == s and r["type"] == "auto"]
        line = f"{s:<26} typed {sum(r['ok'] for r in typed):>2}/{len(typed):<2}"
        if auto:
            ok = [r for r in auto if r["ok"]]
            right = sum(r["chosen"] == manifest_type[r["name"]] for r in ok)
            line += f"   auto {len(ok):>2}/{len(auto):<2} right type {right}/{len(ok)}"
        print(line)
    secs = [r["seconds"] for r in rows]
    if secs:
        worst = max(rows, key=lambda r: r["seconds"])
        print(f"parse time: median {statistics.median(secs):.3f}s, max {worst['seconds']:.3f}s "
              f"({worst['name']} {worst['type']})")
    auto_ok = [r for r in rows if r["type"] == "auto" and r["ok"]]
    if auto_ok:
        right = sum(r["chosen"] == manifest_type[r["name"]] for r in auto_ok)
        print(f"auto picks the manifest's type on {right}/{len(auto_ok)} parsed models "
              f"({100 * right / len(auto_ok):.0f}%)")
    if args.compare:
        old = {(r["name"], r["type"]): r for r in json.loads(Path(args.compare).read_text())}
        print("\nchanges against", args.compare)
        for r in rows:
            o = old.get((r["name"], r["type"]))
            if o is None:
                continue
            if o["ok"] != r["ok"] or (r["type"] == "auto" and o.get("chosen") != r.get("chosen")):
                print(f"  {r['name']:<32} {r['type']:<7} {'ok' if o['ok'] else 'fail'}"
                      f"{'/' + o['chosen'] if o.get('chosen') else ''} -> "
                      f"{'ok' if r['ok'] else 'fail'}{'/' + r['chosen'] if r.get('chosen') else ''}"
                      f"  {r['reason'][:100]}")
            elif r["ok"] and (o.get("derivation") != r.get("derivation")
                              or o.get("labels") != r.get("labels")):
                gone = sorted(set(o.get("labels", [])) - set(r.get("labels", [])))
                new = sorted(set(r.get("labels", [])) - set(o.get("labels", [])))
                print(f"  {r['name']:<32} {r['type']:<7} ok, derivation changed:"
                      f" roles {gone or '-'} -> {new or '-'}")
    if args.save:
        Path(args.save).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
