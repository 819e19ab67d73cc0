"""Robustness to the file: each shared model re-posed, re-scaled or unwelded, parsed again.

    .venv/bin/python scripts/repose_rates.py [-j N] [--variants V,...] [NAME ...]

Each model of ../shared/data/meshes/MANIFEST.tsv is analysed as given, then its kit-frame
mesh is saved as an OBJ file (a format without an up convention, so no prior helps) in
seven poses: as it stands, stood on file y, on -x, upside down on -z, and turned 10, 30
and 45 degrees about up; and as it stands in metres, centimetres and inches, with the
scale left to the tool; and as a triangle soup (no vertex shared, every other face wound
the wrong way); and standing on a ground plane (a floor quad twice its footprint, as web
models often carry, saved y-up); and wound inside out as a whole, every triangle split in
four, its coordinates rounded to 1e-4 of its size (four decimals of a model a unit across),
and every vertex moved at random by 5e-5 of its size (a Gaussian, seeded by the mesh's
vertex and face counts).  Each is parsed with the manifest's type.  Per model it prints
one JSON line (parsed, part count, the up axis found or, for a unit, the size found over
the size as given); then, per pose, how many models parse and how many of them with the
same part count as the model as given.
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
# the model as given, saved in another unit (the file says none): the scale is inferred
SCALES = {"metres": 1000.0, "cm": 10.0, "inches": 25.4}
# the mesh as given, changed the way other exporters change it
MESH_CHANGES = ("inside-out", "subdivided", "rounded", "jittered")
VARIANTS = [*POSES, "soup", "ground", *SCALES, *MESH_CHANGES]


def _variant(name: str, v: np.ndarray, f: np.ndarray):
    """(vertices, faces, units option) of a variant of the kit-frame mesh (v, f)."""
    if name in POSES:
        return v @ POSES[name].T, f, "mm"
    if name == "soup":  # no vertex shared, every other face wound the wrong way round
        soup = np.arange(3 * len(f)).reshape(-1, 3)
        soup[1::2] = soup[1::2, ::-1]
        return v[f].reshape(-1, 3), soup, "mm"
    if name == "ground":  # on a floor quad twice its footprint, then y up as OBJ files are
        lo, hi = v.min(0), v.max(0)
        c, half = (lo + hi) / 2, hi - lo
        quad = np.array([[c[0] - half[0], c[1] - half[1], lo[2]], [c[0] + half[0], c[1] - half[1], lo[2]],
                         [c[0] + half[0], c[1] + half[1], lo[2]], [c[0] - half[0], c[1] + half[1], lo[2]]])
        vv = np.concatenate([v, quad]) @ POSES["y-up"].T
        ff = np.concatenate([f, len(v) + np.array([[0, 1, 2], [0, 2, 3]])])
        return vv, ff, "mm"
    if name in SCALES:
        return v / SCALES[name], f, "auto"
    size = float(np.ptp(v, axis=0).max())
    if name == "inside-out":
        return v, f[:, ::-1], "mm"
    if name == "subdivided":
        import trimesh
        vv, ff = trimesh.remesh.subdivide(v, f)
        return vv, ff, "mm"
    if name == "rounded":
        q = 1e-4 * size
        return np.round(v / q) * q, f, "mm"
    # jittered
    rng = np.random.default_rng(len(v) * 7919 + len(f))
    return v + rng.normal(0.0, 5e-5 * size, v.shape), f, "mm"


def _outcome(a) -> list:
    return [bool(a.parse.ok), len(a.parse.roles) if a.parse.ok else 0]


def run(job: tuple[str, str, tuple]) -> dict:
    import trimesh

    from flatpack.pipeline import AnalysisOptions, analyse

    name, ftype, variants = job
    out: dict = {"name": name}
    try:
        a = analyse(MESHES / name, AnalysisOptions(furniture_type=ftype))
    except Exception as exc:  # a model the tool rejects is reported, not fatal
        out["error"] = str(exc)[:120]
        return out
    out["given"] = _outcome(a)
    v = np.asarray(a.placed.vertices_mm)
    f = np.asarray(a.mesh.faces)
    size = float(np.max(a.placed.extents_mm))
    for var in variants:
        vv, ff, units = _variant(var, v, f)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "model.obj")
            trimesh.Trimesh(vv, ff, process=False).export(path)
            try:
                b = analyse(path, AnalysisOptions(furniture_type=ftype, units=units))
            except Exception as exc:
                out[var] = [False, 0, f"error: {exc}"[:80]]
                continue
        found = (round(float(np.max(b.placed.extents_mm)) / size, 3) if var in SCALES
                 else b.placed.up)
        out[var] = _outcome(b) + [found]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="only models whose file name contains one of these")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help=f"comma-separated, of {', '.join(VARIANTS)}")
    args = ap.parse_args()
    with open(MESHES / "MANIFEST.tsv") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    variants = tuple(args.variants.split(","))
    jobs = [(r["file"], r["type"], variants) for r in rows
            if not args.names or any(n in r["file"] for n in args.names)]
    results = []
    with ProcessPoolExecutor(args.jobs) as ex:
        for o in ex.map(run, jobs):
            print(json.dumps(o), flush=True)
            results.append(o)
    given_ok = [o for o in results if o.get("given", [False])[0]]
    print(f"{len(given_ok)} of {len(results)} models parse as given")
    for pose in variants:
        ok = sum(1 for o in results if o.get(pose, [False])[0])
        same = sum(1 for o in given_ok if o[pose][0] and o[pose][1] == o["given"][1])
        print(f"{pose:>6}: {ok:>3} parse, {same:>3} with the part count as given")
    for unit in (u for u in variants if u in SCALES):
        near = sum(1 for o in results if unit in o and len(o[unit]) > 2
                   and isinstance(o[unit][2], float) and abs(o[unit][2] - 1.0) <= 0.1)
        print(f"{unit:>6}: {near:>3} of {len(results)} sized within 10% of the size as given")


if __name__ == "__main__":
    main()
