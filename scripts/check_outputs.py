"""What a workshop would get from every model of a manifest: run `flatpack kit` on each,
then check the files of every kit written.

    .venv/bin/python scripts/check_outputs.py [MANIFEST] [--jobs N] [--keep DIR]

Per kit: assembly.step opened by FreeCAD (`freecadcmd`, via tests/freecad_probe.py) with
one valid solid per part, labelled as the part; every DXF read by ezdxf with no audit
error; sheets per material at most the area bound + 1 (the bound: the parts' area over
one sheet's usable area, rounded up); the booklet's page count as pdfinfo reports it.
Prints one line per model and a summary, with the mean sheet utilization.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLATPACK = ROOT / ".venv" / "bin" / "flatpack"
PROBE = ROOT / "tests" / "freecad_probe.py"


def run_kit(row: dict, base: Path, out_root: Path) -> tuple[dict, Path | None, str]:
    out = out_root / Path(row["file"]).stem
    r = subprocess.run([str(FLATPACK), "kit", str(base / row["file"]), "-o", str(out), "-q",
                        "--type", row.get("type", "auto")], capture_output=True, text=True)
    first = (r.stderr.strip().splitlines() or [""])[0]
    return row, (out if r.returncode == 0 else None), first or f"exit {r.returncode}"


def sheet_bound(kit: dict) -> dict:
    """material -> (sheets used, area bound)."""
    area: dict = {}
    for p in kit["parts"]:
        if p["supply"] == "sheet":
            L, W, _ = p["cut_size_mm"]
            area[p["material"]] = area.get(p["material"], 0.0) + L * W
    out = {}
    for m, a in area.items():
        used = [s for s in kit["sheets"] if s["material"] == m]
        if not used:
            continue
        sL, sW = used[0]["size_mm"]
        trim = used[0].get("trim_mm", 0.0)
        usable = (sL - 2 * trim) * (sW - 2 * trim)
        out[m] = (len(used), math.ceil(a / usable) if usable > 0 else 0)
    return out


def dxf_problems(folder: Path) -> list[str]:
    import ezdxf
    bad = []
    for f in sorted(folder.rglob("*.dxf")):
        try:
            doc = ezdxf.readfile(f)
            auditor = doc.audit()
            if auditor.has_errors:
                bad.append(f"{f.name}: {len(auditor.errors)} audit errors")
        except Exception as exc:  # noqa: BLE001 - any failure to read is the finding
            bad.append(f"{f.name}: {exc}")
    return bad


def probe(files: list[Path], tmp: Path) -> dict:
    request, result = tmp / "request.json", tmp / "result.json"
    request.write_text(json.dumps({"files": [str(f) for f in files], "out": str(result)}))
    subprocess.run(["freecadcmd", str(PROBE)], env=dict(os.environ, FLATPACK_PROBE_IN=str(request)),
                   capture_output=True, text=True, timeout=1800, cwd=tmp)
    return json.loads(result.read_text())["files"] if result.exists() else {}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("manifest", nargs="?", default=str(ROOT.parent / "shared" / "data" / "meshes"
                                                        / "MANIFEST.tsv"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--keep", help="write the kits here instead of a temporary folder")
    args = ap.parse_args(argv)
    manifest = Path(args.manifest)
    with manifest.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    out_root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="flatpack-check-"))
    out_root.mkdir(parents=True, exist_ok=True)
    with cf.ThreadPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(lambda r: run_kit(r, manifest.parent, out_root), rows))
    kits = [(row, out) for row, out, _ in runs if out is not None]
    have_freecad = shutil.which("freecadcmd") is not None
    report = probe([out / "assembly.step" for _, out in kits], out_root) if have_freecad and kits else {}
    ok_all, utils, lines = 0, [], []
    for row, out, first in runs:
        if out is None:
            lines.append(f"{row['file']:<34} no kit: {first}")
            continue
        kit = json.loads((out / "kit.json").read_text())
        problems = []
        step = report.get(str(out / "assembly.step"))
        labels = {p["label"] for p in kit["parts"]}
        if not have_freecad:
            problems.append("FreeCAD absent: STEP not opened")
        elif not step or not step.get("ok"):
            problems.append(f"STEP: {step.get('error') if step else 'no probe result'}")
        else:
            objs = step["objects"]
            if sorted(o["label"] for o in objs) != sorted(labels) or any(
                    o["solids"] != 1 or not o["valid"] for o in objs):
                problems.append(f"STEP: {len(objs)} objects for {len(labels)} parts")
        problems += dxf_problems(out)
        for m, (used, bound) in sheet_bound(kit).items():
            if used > bound + 1:
                problems.append(f"{m}: {used} sheets, bound {bound}")
        pages = subprocess.run(["pdfinfo", str(out / "booklet.pdf")], capture_output=True,
                               text=True).stdout
        npages = next((ln.split()[-1] for ln in pages.splitlines() if ln.startswith("Pages")), "?")
        u = kit["summary"].get("utilization")
        if u is not None and kit["sheets"]:
            utils.append(u)
        ok_all += not problems
        lines.append(f"{row['file']:<34} {len(kit['parts']):>3} parts, {len(kit['sheets'])} sheets "
                     f"(utilization {u}), booklet {npages} pages, "
                     + ("all files ok" if not problems else "; ".join(problems[:3])))
    print("\n".join(lines))
    mean_u = sum(utils) / len(utils) if utils else float("nan")
    print(f"\n{len(kits)} kits of {len(rows)} models; {ok_all} with every file ok; "
          f"mean sheet utilization {mean_u:.3f}")
    if not args.keep:
        shutil.rmtree(out_root, ignore_errors=True)
    return 0 if ok_all == len(kits) else 1


if __name__ == "__main__":
    sys.exit(main())
