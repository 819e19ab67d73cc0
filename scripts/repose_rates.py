"""Orientation robustness: each shared model re-posed and parsed again.

    .venv/bin/python scripts/repose_rates.py [-j N] [NAME ...]

Each model of ../shared/data/meshes/MANIFEST.tsv is analysed as given, then its kit-frame
mesh is saved as an OBJ file (a format without an up convention, so no prior helps) in
seven poses: as it stands, stood on file y, on -x, upside down on -z, and turned 10, 30
and 45 degrees about up.  Each is parsed with the manifest's type.  Per model it prints
one JSON line (parsed, part count, the up axis found); then, per pose, how many models
parse and how many of them with the same part count as the model as given.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
MESHES = ROOT.parent / "shared" / "data" / "meshes"


def _yaw(deg: float) -> np.ndarray:
    t = np.radians(deg)
    return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])


# kit frame -> file frame
POSES = {
    "as-is": np.eye(3),
    "y-up": np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "x-up": np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    "-z-up": np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
    "yaw10": _yaw(10.0),
    "yaw30": _yaw(30.0),
    "yaw45": _yaw(45.0),
}


def _outcome(a) -> list:
    return [bool(a.parse.ok), len(a.parse.roles) if a.parse.ok else 0]


def run(job: tuple[str, str]) -> dict:
    import trimesh

    from flatpack.pipeline import AnalysisOptions, analyse

    name, ftype = job
    out: dict = {"name": name}
    try:
        a = analyse(MESHES / name, AnalysisOptions(furniture_type=ftype))
    except Exception as exc:  # a model the tool rejects is reported, not fatal
        out["error"] = str(exc)[:120]
        return out
    out["given"] = _outcome(a)
    v = np.asarray(a.placed.vertices_mm)
    f = np.asarray(a.mesh.faces)
    for pose, rot in POSES.items():
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "model.obj")
            trimesh.Trimesh(v @ rot.T, f, process=False).export(path)
            try:
                b = analyse(path, AnalysisOptions(furniture_type=ftype, units="mm"))
                out[pose] = _outcome(b) + [b.placed.up]
            except Exception as exc:
                out[pose] = [False, 0, f"error: {exc}"[:80]]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="only models whose file name contains one of these")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    args = ap.parse_args()
    with open(MESHES / "MANIFEST.tsv") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    jobs = [(r["file"], r["type"]) for r in rows
            if not args.names or any(n in r["file"] for n in args.names)]
    results = []
    with ProcessPoolExecutor(args.jobs) as ex:
        for o in ex.map(run, jobs):
            print(json.dumps(o), flush=True)
            results.append(o)
    given_ok = [o for o in results if o.get("given", [False])[0]]
    print(f"{len(given_ok)} of {len(results)} models parse as given")
    for pose in POSES:
        ok = sum(1 for o in results if o.get(pose, [False])[0])
        same = sum(1 for o in given_ok if o[pose][0] and o[pose][1] == o["given"][1])
        print(f"{pose:>6}: {ok:>3} parse, {same:>3} with the part count as given")


if __name__ == "__main__":
    main()
