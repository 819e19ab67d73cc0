"""``flatpack eval``: run ``kit`` on many models and say how it went.

The input is a manifest (TSV with a header: ``file`` and optionally ``type``,
``set``, ``category``, ``source``; paths relative to the manifest, ``type`` given
as ``--type``) or a folder of mesh files (``--type auto``, the set is the
sub-folder).  Each model runs as its own ``flatpack kit`` process, several at a
time, each with a time limit after which it is killed.  Per model the report
keeps the exit code, the failing stage and the first line of the error, the
seconds per stage (OUT/timings.json), part and connector counts, how faithful
the kit is to the input (``fidelity``: coverage and precision as kit-format.md
defines them) and, where the true parts are known (the IKEA models: one OBJ group
per real part), part recall and precision by box IoU.

Everything written goes under REPORT_DIR: report.json, report.md, report.html
and thumbs/ (an input thumbnail beside a thumbnail of the kit's part boxes).
Rows follow the manifest (or sorted file) order whatever order the runs end in.
"""

from __future__ import annotations

import csv
import html
import io
import json
import logging
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, UsageError

log = logging.getLogger(__name__)

FORMAT = "flatpack-eval/1"
MESH_SUFFIXES = (".obj", ".off", ".stl", ".ply", ".glb", ".gltf", ".dae", ".3mf")
STAGE_BY_EXIT = {1: "internal", 2: "usage", 3: "load", 4: "parse", 5: "fabricate"}
KNOWN_STAGES = ("load", "orient", "voxelize", "lex", "contacts", "parse", "infer", "joints",
                "build", "export", "nest", "booklet", "fabricate", "usage")
THUMB_PX = 160


@dataclass(frozen=True)
class Model:
    index: int  # 1-based position in the manifest / sorted folder listing
    path: Path
    name: str  # as written in the manifest, or relative to the folder
    set: str
    category: str
    furniture_type: str  # the --type given to kit
    true_parts: bool  # the file's groups are its real parts


def kit_command(model: str, out: str, furniture_type: str) -> list[str]:
    """The command run for one model (tests replace it with a fake)."""
    return [sys.executable, "-m", "flatpack", "kit", model, "-o", out, "--json", "-q",
            "--type", furniture_type]


# ---------------------------------------------------------------- the models

def _knows_true_parts(row: dict) -> bool:
    flag = (row.get("true_parts") or row.get("parts") or "").strip().lower()
    if flag:
        return flag in ("groups", "obj-groups", "yes", "true", "1")
    return (row.get("set", "").lower().startswith("ikea")
            or "group per real part" in row.get("source", "").lower())


def read_models(source: str | os.PathLike) -> list[Model]:
    """The models of a manifest TSV, a folder of meshes, or one mesh file."""
    src = Path(source)
    if not src.exists():
        raise UsageError(f"{src}: no such manifest or folder")
    if src.is_dir():
        files = sorted((p for p in src.rglob("*")
                        if p.is_file() and p.suffix.lower() in MESH_SUFFIXES
                        and not any(part.startswith(".") for part in p.relative_to(src).parts)),
                       key=lambda p: p.relative_to(src).as_posix())
        models = []
        for i, p in enumerate(files, start=1):
            rel = p.relative_to(src)
            folder = rel.parent.as_posix()
            models.append(Model(index=i, path=p, name=rel.as_posix(),
                                set=src.name if folder == "." else folder, category="",
                                furniture_type="auto", true_parts=False))
        return models
    if src.suffix.lower() in MESH_SUFFIXES:
        return [Model(1, src, src.name, src.parent.name or "models", "", "auto", False)]
    try:
        text = src.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{src}: cannot be read as a manifest: {exc}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{src}: the manifest is empty")
    reader = csv.DictReader(lines, delimiter="\t")
    if not reader.fieldnames or "file" not in [f.strip() for f in reader.fieldnames]:
        raise InputError(f"{src}: a manifest is tab-separated with a header naming at least "
                         "a 'file' column (and optionally type, set, category, source)")
    models = []
    for i, row in enumerate(reader, start=1):
        row = {(k or "").strip(): (v or "").strip() for k, v in row.items()}
        name = row.get("file", "")
        if not name:
            continue
        ftype = row.get("type") or "auto"
        if ftype not in ("auto", "cabinet", "table"):
            raise InputError(f"{src}: row {i} ({name}): type {ftype!r} is not auto, cabinet "
                             "or table")
        path = Path(name) if Path(name).is_absolute() else src.parent / name
        models.append(Model(index=len(models) + 1, path=path, name=name,
                            set=row.get("set") or "all", category=row.get("category", ""),
                            furniture_type=ftype, true_parts=_knows_true_parts(row)))
    if not models:
        raise InputError(f"{src}: the manifest lists no files")
    return models


# ---------------------------------------------------------------- one run

def first_error_line(stderr: str) -> str:
    """The one clear line of a failed run: the first 'flatpack: ...' line, else the first."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith("flatpack:"):
            return ln
    return lines[0] if lines else ""


def failing_stage(exit_code: int, message: str) -> str:
    text = message[len("flatpack:"):].strip() if message.startswith("flatpack:") else message
    m = re.match(r"(?:error in |stage )?([a-z][a-z-]*)\s*:", text)
    if m and m.group(1) in KNOWN_STAGES:
        return m.group(1)
    if text.startswith("internal error"):
        return "internal"
    if text.startswith("no derivation"):
        return "parse"
    if exit_code < 0:
        return "crashed"
    return STAGE_BY_EXIT.get(exit_code, "run")


def _read_timings(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if isinstance(data, dict):
        for key in ("timings_s", "stages", "seconds"):
            if isinstance(data.get(key), dict):
                data = data[key]
                break
        return {str(k): float(v) for k, v in sorted(data.items())
                if isinstance(v, (int, float)) and not isinstance(v, bool)}
    return {}


_RUNNING: dict[int, subprocess.Popen] = {}  # kit processes still running, by pid
_RUNNING_LOCK = threading.Lock()


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # the run and anything it started
    except (ProcessLookupError, PermissionError):
        try:
            proc.kill()
        except ProcessLookupError:
            pass


def _run_kit(model: Model, out: Path, timeout_s: float) -> dict:
    cmd = kit_command(str(model.path), str(out), model.furniture_type)
    env = dict(os.environ, MPLBACKEND="Agg")
    t0 = time.perf_counter()
    timed_out = False
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                stdin=subprocess.DEVNULL, start_new_session=True, env=env)
    except OSError as exc:
        return {"exit_code": None, "stage": "run", "wall_s": 0.0,
                "message": f"cannot start the kit command: {exc}", "stdout": "", "stderr": ""}
    with _RUNNING_LOCK:
        _RUNNING[proc.pid] = proc
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        timed_out = True
        _kill(proc)
        stdout, stderr = proc.communicate()
    finally:
        with _RUNNING_LOCK:
            _RUNNING.pop(proc.pid, None)
    wall = time.perf_counter() - t0
    stdout = stdout.decode("utf-8", "replace")
    stderr = stderr.decode("utf-8", "replace")
    rc = proc.returncode
    res = {"exit_code": None if timed_out else rc, "wall_s": wall, "stdout": stdout,
           "stderr": stderr}
    if timed_out:
        res.update(stage="timeout", message=f"no result within {timeout_s:g} s; killed")
    elif rc == 0 and (out / "kit.json").is_file():
        res.update(stage="", message="")
    elif rc == 0:
        res.update(stage="output", message="exit 0 but no kit.json in OUT")
    else:
        line = first_error_line(stderr)
        if not line and rc < 0:
            line = f"killed by signal {-rc}"
        message = line[len("flatpack:"):].strip() if line.startswith("flatpack:") else line
        res.update(stage=failing_stage(rc, line), message=message or f"exit code {rc}")
    return res


def _kit_counts(kit: dict) -> dict:
    parts = kit.get("parts", [])
    conns = kit.get("connectors", [])
    return {"parts": len(parts),
            "parts_completed": sum(1 for p in parts if p.get("completed")),
            "connectors": len(conns),
            "hardware_items": int(sum(h.get("count", 0) for h in kit.get("hardware", []))),
            "steps": len(kit.get("steps", [])), "sheets": len(kit.get("sheets", [])),
            "object_type": kit.get("object_type", "")}


def evaluate_model(model: Model, tmp_root: Path, timeout_s: float, thumbs_dir: Path | None,
                   thumb_stem: str) -> dict:
    """Run kit on one model and measure the result; never raises for a bad model."""
    from .fidelity import fidelity, group_boxes, kit_part_boxes, part_recall_precision

    out = tmp_root / f"run-{model.index:04d}"
    run = _run_kit(model, out, timeout_s)
    row = {"index": model.index, "model": model.name, "set": model.set,
           "category": model.category, "type": model.furniture_type,
           "exit_code": run["exit_code"], "ok": run["stage"] == "", "stage": run["stage"],
           "message": run["message"], "wall_s": run["wall_s"], "timings_s": {},
           "kit_s": None, "counts": None, "fidelity": None, "faithful_surface": None,
           "true_parts": None, "thumbs": {}, "notes": []}
    if not row["ok"]:
        row["stderr_head"] = "\n".join(run["stderr"].splitlines()[:12])[:2000]
    row["timings_s"] = _read_timings(out / "timings.json")
    if row["timings_s"]:
        row["kit_s"] = row["timings_s"].get("total", sum(row["timings_s"].values()))
    kit = None
    if row["ok"]:
        try:
            kit = json.loads((out / "kit.json").read_text(encoding="utf-8"))
            row["counts"] = _kit_counts(kit)
        except (OSError, ValueError) as exc:
            row.update(ok=False, stage="output", message=f"kit.json cannot be read: {exc}")
    shutil.rmtree(out, ignore_errors=True)
    mesh = None
    try:
        from .mesh_io import load_mesh
        mesh = load_mesh(model.path)
    except Exception as exc:  # noqa: BLE001 -- the kit run already reported why
        row["notes"].append(f"input not loaded for measuring: {exc}")
    m2k = None
    if kit is not None:
        m2k = np.asarray(kit.get("source", {}).get("model_to_kit", np.eye(4)), dtype=float)
    if kit is not None and mesh is not None:
        try:
            t0 = time.perf_counter()
            fid = fidelity(mesh.vertices, mesh.faces, m2k, kit)
            fid["seconds"] = time.perf_counter() - t0
            row["fidelity"] = {k: v for k, v in fid.items() if k != "parts"}
            row["fidelity_parts"] = fid["parts"]
            row["faithful_surface"] = fid["faithful_surface"]
        except Exception as exc:  # noqa: BLE001
            row["notes"].append(f"fidelity failed: {type(exc).__name__}: {exc}")
        if model.true_parts and mesh.group_ids is not None and len(mesh.group_names) > 1:
            try:
                true_b = group_boxes(mesh.vertices, mesh.faces, mesh.group_ids, m2k)
                found_b = kit_part_boxes(kit)
                v = mesh.vertices @ m2k[:3, :3].T + m2k[:3, 3]
                largest = float((v.max(0) - v.min(0)).max())
                row["true_parts"] = part_recall_precision(true_b, found_b, largest)
            except Exception as exc:  # noqa: BLE001
                row["notes"].append(f"part matching failed: {type(exc).__name__}: {exc}")
    if thumbs_dir is not None:
        try:
            row["thumbs"] = write_thumbs(thumbs_dir, thumb_stem, mesh, m2k, kit,
                                         model.furniture_type)
        except Exception as exc:  # noqa: BLE001
            row["notes"].append(f"thumbnail failed: {type(exc).__name__}: {exc}")
    return row


# ---------------------------------------------------------------- thumbnails

_RENDER_LOCK = threading.Lock()  # matplotlib is not thread-safe
_PALETTE = ("#c8a36a", "#8fb3d9", "#d98f8f", "#9fcf8f", "#c79fd9", "#d9c36a", "#8fd9cf",
            "#d9a88f", "#a8a8d9", "#b5b5b5")


def _view():
    az, el = math.radians(-35.0), math.radians(25.0)  # from the front-left, above
    cam = np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])
    right = np.cross([0.0, 0.0, 1.0], cam)
    right /= np.linalg.norm(right)
    up = np.cross(cam, right)
    light = cam + np.array([0.4, 0.0, 0.8])
    return cam, right, up, light / np.linalg.norm(light)


def _polys_mesh(vk: np.ndarray, faces: np.ndarray, step_mm: float, max_polys: int = 12000):
    """Input triangles (n, 3, 3) cut to pieces no longer than step_mm, so depth sorting works."""
    from .fidelity import _bisect

    tris = vk[np.asarray(faces, dtype=np.int64)]
    if len(tris) < max_polys:
        tris, _ = _bisect(tris, step_mm)
    if len(tris) > max_polys:  # the largest pieces carry the shape
        area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
        tris = tris[np.sort(np.argsort(-area, kind="stable")[:max_polys])]
    return tris, np.tile(np.array([0.78, 0.80, 0.84]), (len(tris), 1)), np.ones(len(tris))


def _grid_tris(q: np.ndarray, step_mm: float) -> np.ndarray:
    """A planar quad (4, 3) cut into triangles (k, 3, 3) no longer than about step_mm."""
    o, u, v = q[0], q[1] - q[0], q[3] - q[0]
    nu = max(1, min(40, int(math.ceil(np.linalg.norm(u) / step_mm))))
    nv = max(1, min(40, int(math.ceil(np.linalg.norm(v) / step_mm))))
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = o + (i.ravel()[:, None] / nu) * u + (j.ravel()[:, None] / nv) * v
    du, dv = u / nu, v / nv
    t1 = np.stack([a, a + du, a + du + dv], axis=1)
    t2 = np.stack([a, a + du + dv, a + dv], axis=1)
    return np.concatenate([t1, t2])


def _part_polys(kit: dict, step_mm: float):
    """The kit's part solids as triangles (n, 3, 3), with a colour per role."""
    from matplotlib.colors import to_rgb

    roles = sorted({p.get("role", "") for p in kit.get("parts", [])})
    colour_of = {r: to_rgb(_PALETTE[i % len(_PALETTE)]) for i, r in enumerate(roles)}
    tris, colours, alphas = [], [], []
    for p in kit.get("parts", []):
        m = np.asarray(p["transform"], dtype=float).reshape(4, 4)
        L, W, T = (float(x) for x in p["size_mm"])
        if p.get("shape") == "cylinder":
            r, n = (L + W) / 4, 16
            ang = np.linspace(0, 2 * math.pi, n + 1)[:-1]
            ring = np.column_stack([L / 2 + r * np.cos(ang), W / 2 + r * np.sin(ang)])
            bot = np.column_stack([ring, np.zeros(n)])
            top = np.column_stack([ring, np.full(n, T)])
            centre = np.array([L / 2, W / 2, 0.0])
            parts = [np.stack([np.tile(centre, (n, 1)), bot, np.roll(bot, -1, axis=0)], axis=1),
                     np.stack([np.tile(centre + [0, 0, T], (n, 1)), top,
                               np.roll(top, -1, axis=0)], axis=1)]
            for k in range(n):
                parts.append(_grid_tris(np.array([bot[k], bot[(k + 1) % n],
                                                  top[(k + 1) % n], top[k]]), step_mm))
        else:
            c = np.array([[x, y, z] for x in (0, L) for y in (0, W) for z in (0, T)])
            idx = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                   (1, 5, 7, 3))
            parts = [_grid_tris(c[list(q)], step_mm) for q in idx]
        t = np.concatenate(parts) @ m[:3, :3].T + m[:3, 3]
        tris.append(t)
        colours.append(np.tile(colour_of[p.get("role", "")], (len(t), 1)))
        alphas.append(np.full(len(t), 0.35 if p.get("completed") else 1.0))
    return np.concatenate(tris), np.concatenate(colours), np.concatenate(alphas)


def _render(tris: np.ndarray, colours: np.ndarray, alphas: np.ndarray, bounds) -> bytes:
    """Triangles (n, 3, 3) drawn far to near (painter's), shaded by their normals: a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    cam, right, up, light = _view()
    fig = Figure(figsize=(THUMB_PX / 100, THUMB_PX / 100), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    if len(tris):
        order = np.argsort(tris.mean(axis=1) @ cam, kind="stable")  # far first
        n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        nn = np.linalg.norm(n, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            shade = np.where(nn > 0, 0.45 + 0.55 * np.abs(n @ light) / nn, 0.6)
        rgba = np.column_stack([np.clip(colours * shade[:, None], 0, 1), alphas])[order]
        xy = np.stack([tris @ right, tris @ up], axis=2)[order]
        # each triangle outlined in its own colour: no hairline seams between neighbours
        ax.add_collection(PolyCollection(xy, facecolors=rgba, edgecolors=rgba,
                                         linewidths=0.25))
    lo, hi = bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    u, v = corners @ right, corners @ up
    span = max(u.max() - u.min(), v.max() - v.min(), 1e-9) * 1.06
    cu, cv = (u.max() + u.min()) / 2, (v.max() + v.min()) / 2
    ax.set_xlim(cu - span / 2, cu + span / 2)
    ax.set_ylim(cv - span / 2, cv + span / 2)
    ax.set_aspect("equal")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, facecolor="white")
    return buf.getvalue()


def write_thumbs(thumbs_dir: Path, stem: str, mesh, model_to_kit, kit, furniture_type: str
                 ) -> dict:
    """thumbs/<stem>.mesh.png (the input) and thumbs/<stem>.kit.png (part boxes), same view."""
    out = {}
    m2k = model_to_kit
    if mesh is not None and m2k is None:
        try:  # no kit: place the model as the analysis would, so it stands upright
            from .orient import OrientOptions, orient
            m2k = np.asarray(orient(mesh, OrientOptions(furniture_type=furniture_type))
                             .model_to_kit, dtype=float)
        except Exception:  # noqa: BLE001
            m2k = np.eye(4)
    pts = []
    vk = None
    if mesh is not None:
        vk = np.asarray(mesh.vertices, dtype=float) @ m2k[:3, :3].T + m2k[:3, 3]
        pts.append(vk[np.unique(np.asarray(mesh.faces))])
    has_kit = kit is not None and bool(kit.get("parts"))
    if has_kit:
        from .fidelity import kit_part_boxes
        pts += [np.array(b) for b in kit_part_boxes(kit, include_completed=True)]
    if not pts:
        return out
    allp = np.concatenate(pts)
    bounds = (allp.min(0), allp.max(0))
    step = max(float(np.linalg.norm(bounds[1] - bounds[0])) / 20.0, 1e-6)
    mesh_polys = _polys_mesh(vk, mesh.faces, step) if vk is not None else None
    kit_polys = _part_polys(kit, step) if has_kit else None
    thumbs_dir.mkdir(parents=True, exist_ok=True)
    with _RENDER_LOCK:
        if mesh_polys is not None:
            (thumbs_dir / f"{stem}.mesh.png").write_bytes(
                _render(*mesh_polys, bounds))
            out["mesh"] = f"thumbs/{stem}.mesh.png"
        if kit_polys is not None:
            (thumbs_dir / f"{stem}.kit.png").write_bytes(_render(*kit_polys, bounds))
            out["kit"] = f"thumbs/{stem}.kit.png"
    return out


# ---------------------------------------------------------------- summaries

def _median(values):
    vals = [float(v) for v in values if v is not None and not
            (isinstance(v, float) and math.isnan(v))]
    return float(np.median(vals)) if vals else None


def summarise(rows: list[dict], name: str) -> dict:
    kits = [r for r in rows if r["ok"]]
    fid = [r["fidelity"] for r in kits if r.get("fidelity")]
    tp = [r["true_parts"] for r in kits if r.get("true_parts")]
    failures: dict = {}
    for r in rows:
        if not r["ok"]:
            failures[r["stage"]] = failures.get(r["stage"], 0) + 1
    return {
        "set": name, "models": len(rows), "kits": len(kits),
        "faithful": sum(1 for r in kits if r.get("faithful_surface")),
        "median_coverage": _median(f["coverage"] for f in fid),
        "median_precision": _median(f["precision"] for f in fid),
        "median_time_s": _median(r["wall_s"] for r in rows),
        "median_time_kits_s": _median(r["wall_s"] for r in kits),
        "median_part_recall": _median(t["recall"] for t in tp),
        "median_part_precision": _median(t["precision"] for t in tp),
        "with_true_parts": len(tp),
        "failures": dict(sorted(failures.items())),
    }


def _fmt(v, nd=2, dash="–"):
    if v is None:
        return dash
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _failures_text(f: dict) -> str:
    return ", ".join(f"{k} {n}" for k, n in f.items()) or "none"


def _stage_text(t: dict) -> str:
    return " ".join(f"{k} {v:.2f}" for k, v in t.items() if k != "total")


def _md_cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def report_md(report: dict) -> str:
    tot = report["totals"]
    lines = [
        "# flatpack eval", "",
        f"Source: `{report['source']}`: {tot['models']} models, {tot['kits']} kits written, "
        f"{tot['faithful']} faithful (coverage and precision >= 0.9, kit-format.md). "
        f"Time limit {report['options']['timeout_s']:g} s per model.", "",
        "Coverage and precision are medians over the kits written; time is the median wall "
        "time of the `kit` run over all models. Part recall and precision (box IoU >= 0.5, "
        "one to one) only where the true parts are known.", "",
        "## By set", "",
        "| set | kits / models | faithful | median coverage | median precision | "
        "median time (s) | part recall | part precision | failures by stage |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in report["sets"] + [tot]:
        lines.append(
            f"| {_md_cell(s['set'])} | {s['kits']} / {s['models']} | {s['faithful']} | "
            f"{_fmt(s['median_coverage'])} | {_fmt(s['median_precision'])} | "
            f"{_fmt(s['median_time_s'], 1)} | {_fmt(s['median_part_recall'])} | "
            f"{_fmt(s['median_part_precision'])} | {_md_cell(_failures_text(s['failures']))} |")
    lines += ["", "## Models", "",
              "| # | model | set | type | result | parts | connectors | coverage | precision | "
              "part recall | part precision | time (s) | stages (s) | message |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in report["models"]:
        c = r.get("counts") or {}
        f = r.get("fidelity") or {}
        t = r.get("true_parts") or {}
        result = "kit" if r["ok"] else f"{r['stage']} (exit {_fmt(r['exit_code'])})"
        lines.append(
            f"| {r['index']} | {_md_cell(r['model'])} | {_md_cell(r['set'])} | {r['type']} | "
            f"{result} | {_fmt(c.get('parts'))} | {_fmt(c.get('connectors'))} | "
            f"{_fmt(f.get('coverage'))} | {_fmt(f.get('precision'))} | "
            f"{_fmt(t.get('recall'))} | {_fmt(t.get('precision'))} | {_fmt(r['wall_s'], 1)} | "
            f"{_md_cell(_stage_text(r.get('timings_s') or {}))} | {_md_cell(r['message'])} |")
    return "\n".join(lines) + "\n"


_HTML_HEAD = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>flatpack eval</title>
<style>
body { font: 13px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin-bottom: 2em; }
th, td { border: 1px solid #ccc; padding: 3px 6px; vertical-align: middle; }
th { background: #f0f0f0; cursor: pointer; user-select: none; white-space: nowrap; }
th.asc::after { content: " \\25B2"; } th.desc::after { content: " \\25BC"; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.fail td { background: #fff3f3; }
td.msg { max-width: 32em; font-family: monospace; font-size: 11px; }
img { display: inline-block; border: 1px solid #ddd; margin-right: 2px; }
.good { color: #176317; } .bad { color: #a01818; }
</style></head><body>
"""

_HTML_JS = """<script>
document.querySelectorAll("table.sortable").forEach(function (table) {
  table.querySelectorAll("th").forEach(function (th, col) {
    th.addEventListener("click", function () {
      var asc = !th.classList.contains("asc");
      table.querySelectorAll("th").forEach(function (h) { h.classList.remove("asc", "desc"); });
      th.classList.add(asc ? "asc" : "desc");
      var num = th.dataset.type === "num";
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v, c;
        if (num) {
          x = x === "" ? -Infinity : parseFloat(x); y = y === "" ? -Infinity : parseFloat(y);
          c = x < y ? -1 : (x > y ? 1 : 0);
        } else { c = String(x).localeCompare(String(y)); }
        if (c === 0) { c = parseFloat(a.dataset.i) - parseFloat(b.dataset.i); return c; }
        return asc ? c : -c;
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
});
</script>
"""


def _td(value, text=None, num=False, cls=""):
    v = "" if value is None else (f"{value:.6g}" if isinstance(value, float) else str(value))
    shown = html.escape(text if text is not None else (_fmt(value) if num else v))
    classes = " ".join(c for c in ("num" if num else "", cls) if c)
    return f'<td data-v="{html.escape(v, quote=True)}"' + (f' class="{classes}"' if classes
                                                          else "") + f">{shown}</td>"


def _score_cls(v):
    if v is None:
        return ""
    return "good" if v >= 0.9 else "bad"


def report_html(report: dict) -> str:
    tot = report["totals"]
    out = [_HTML_HEAD, "<h1>flatpack eval</h1>",
           f"<p>Source <code>{html.escape(report['source'])}</code>: {tot['models']} models, "
           f"{tot['kits']} kits written, {tot['faithful']} faithful (coverage and precision "
           f"&ge; 0.9). Time limit {report['options']['timeout_s']:g} s per model. "
           "Click a column to sort.</p>",
           "<h2>By set</h2>", '<table class="sortable"><thead><tr>']
    heads = [("set", "str"), ("models", "num"), ("kits", "num"), ("faithful", "num"),
             ("median coverage", "num"), ("median precision", "num"),
             ("median time (s)", "num"), ("part recall", "num"), ("part precision", "num"),
             ("failures by stage", "str")]
    out += [f'<th data-type="{t}">{html.escape(h)}</th>' for h, t in heads]
    out.append("</tr></thead><tbody>")
    for i, s in enumerate(report["sets"] + [tot]):
        out.append(f'<tr data-i="{i}">' + "".join([
            _td(s["set"]), _td(s["models"], num=True), _td(s["kits"], num=True),
            _td(s["faithful"], num=True),
            _td(s["median_coverage"], num=True, cls=_score_cls(s["median_coverage"])),
            _td(s["median_precision"], num=True, cls=_score_cls(s["median_precision"])),
            _td(s["median_time_s"], _fmt(s["median_time_s"], 1), num=True),
            _td(s["median_part_recall"], num=True), _td(s["median_part_precision"], num=True),
            _td(_failures_text(s["failures"]))]) + "</tr>")
    out.append("</tbody></table>")
    out += ["<h2>Models</h2>", '<table class="sortable"><thead><tr>']
    heads = [("#", "num"), ("input / kit", "str"), ("model", "str"), ("set", "str"),
             ("type", "str"), ("result", "str"), ("parts", "num"), ("connectors", "num"),
             ("coverage", "num"), ("precision", "num"), ("part recall", "num"),
             ("part precision", "num"), ("time (s)", "num"), ("stages (s)", "str"),
             ("stage", "str"), ("message", "str")]
    out += [f'<th data-type="{t}">{html.escape(h)}</th>' for h, t in heads]
    out.append("</tr></thead><tbody>")
    for r in report["models"]:
        c = r.get("counts") or {}
        f = r.get("fidelity") or {}
        t = r.get("true_parts") or {}
        imgs = "".join(
            f'<img src="{html.escape(r["thumbs"][k], quote=True)}" alt="{k}" '
            f'width="{THUMB_PX}" height="{THUMB_PX}" loading="lazy">'
            for k in ("mesh", "kit") if k in r.get("thumbs", {}))
        result = "kit" if r["ok"] else f"exit {_fmt(r['exit_code'])}"
        out.append(f'<tr data-i="{r["index"]}"' + ("" if r["ok"] else ' class="fail"') + ">"
                   + "".join([
                       _td(r["index"], num=True),
                       f'<td data-v="{r["index"]}">{imgs}</td>',
                       _td(r["model"]), _td(r["set"]), _td(r["type"]), _td(result),
                       _td(c.get("parts"), num=True), _td(c.get("connectors"), num=True),
                       _td(f.get("coverage"), num=True, cls=_score_cls(f.get("coverage"))),
                       _td(f.get("precision"), num=True, cls=_score_cls(f.get("precision"))),
                       _td(t.get("recall"), num=True), _td(t.get("precision"), num=True),
                       _td(r["wall_s"], _fmt(r["wall_s"], 1), num=True),
                       _td(_stage_text(r.get("timings_s") or {})),
                       _td(r["stage"]), _td(r["message"], cls="msg")]) + "</tr>")
    out += ["</tbody></table>", _HTML_JS, "</body></html>\n"]
    return "\n".join(out)


# ---------------------------------------------------------------- the command

_WORKER = "flatpack-eval"


class _QuietWorkers(logging.Filter):
    """Drops the stage loggers' records made in eval's worker threads."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.threadName.startswith(_WORKER)


def _thumb_stem(model: Model) -> str:
    from .outdir import safe_name
    return f"{model.index:03d}-{safe_name(Path(model.name).stem, 'model')}"


def run_eval(args) -> int:
    """``flatpack eval DIR_OR_MANIFEST [-o REPORT_DIR] [--jobs N]``; 0 once the reports exist."""
    from .outdir import dumps

    jobs = int(getattr(args, "jobs", 2) or 1)
    if jobs < 1:
        raise UsageError(f"--jobs {jobs}: give 1 or more")
    timeout_s = float(getattr(args, "timeout_s", 300.0) or 300.0)
    limit = getattr(args, "limit", None)
    if limit is not None and limit < 1:
        raise UsageError(f"--limit {limit}: give 1 or more")
    models = read_models(args.source)
    if limit is not None:
        models = models[:limit]
    report_dir = Path(getattr(args, "out", None) or "reports/eval")
    thumbs = report_dir / "thumbs"
    try:
        report_dir.mkdir(parents=True, exist_ok=True)
        if thumbs.is_dir():  # thumbnails of an earlier run
            for p in thumbs.glob("*.png"):
                p.unlink()
    except OSError as exc:
        raise UsageError(f"cannot write the reports to {report_dir}: {exc.strerror}") from None
    log.info("eval: %d models, %d at a time, %g s each at most -> %s", len(models), jobs,
             timeout_s, report_dir)
    # matplotlib's first import is not thread-safe: import it here, once
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.collections  # noqa: F401
    import matplotlib.figure  # noqa: F401

    rows: dict[int, dict] = {}
    t_start = time.perf_counter()
    quiet = _QuietWorkers()
    stage_loggers = [logging.getLogger(f"flatpack.{name}") for name in ("mesh_io", "orient")]
    for lg in stage_loggers:  # the analysis stages run again for thumbnails: not news
        lg.addFilter(quiet)
    tmp = tempfile.mkdtemp(prefix="flatpack-eval-")
    pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix=_WORKER)
    try:
        futures = {pool.submit(evaluate_model, m, Path(tmp), timeout_s, thumbs,
                               _thumb_stem(m)): m for m in models}
        for n, fut in enumerate(as_completed(futures), start=1):
            m = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 -- a bug here must not lose the rest
                row = {"index": m.index, "model": m.name, "set": m.set,
                       "category": m.category, "type": m.furniture_type,
                       "exit_code": None, "ok": False, "stage": "eval",
                       "message": f"eval failed: {type(exc).__name__}: {exc}",
                       "wall_s": 0.0, "timings_s": {}, "kit_s": None, "counts": None,
                       "fidelity": None, "faithful_surface": None, "true_parts": None,
                       "thumbs": {}, "notes": []}
            rows[m.index] = row
            log.info("[%d/%d] %s", n, len(models), _progress_line(row))
    except BaseException:
        # interrupted: the runs are in sessions of their own, so ^C does not reach them
        pool.shutdown(wait=False, cancel_futures=True)
        with _RUNNING_LOCK:
            for proc in list(_RUNNING.values()):
                _kill(proc)
        raise
    finally:
        pool.shutdown(wait=True)
        shutil.rmtree(tmp, ignore_errors=True)
        for lg in stage_loggers:
            lg.removeFilter(quiet)
    ordered = [rows[m.index] for m in models]
    set_names = list(dict.fromkeys(m.set for m in models))
    report = {
        "format": FORMAT,
        "source": str(args.source),
        "options": {"jobs": jobs, "timeout_s": timeout_s, "limit": limit},
        "sets": [summarise([r for r in ordered if r["set"] == s], s) for s in set_names],
        "totals": summarise(ordered, "all"),
        "models": ordered,
        "wall_s": time.perf_counter() - t_start,
    }
    (report_dir / "report.json").write_text(dumps(report), encoding="utf-8")
    (report_dir / "report.md").write_text(report_md(report), encoding="utf-8")
    (report_dir / "report.html").write_text(report_html(report), encoding="utf-8")
    tot = report["totals"]
    log.info("eval: %d / %d kits written, %d faithful; failures: %s -> %s",
             tot["kits"], tot["models"], tot["faithful"], _failures_text(tot["failures"]),
             report_dir / "report.html")
    return 0


def _progress_line(row: dict) -> str:
    if row["ok"]:
        c = row.get("counts") or {}
        f = row.get("fidelity") or {}
        return (f"{row['model']}: kit, {c.get('parts', 0)} parts, "
                f"{c.get('connectors', 0)} connectors, coverage {_fmt(f.get('coverage'))} "
                f"precision {_fmt(f.get('precision'))} ({row['wall_s']:.1f} s)")
    return f"{row['model']}: {row['stage']}: {row['message']} ({row['wall_s']:.1f} s)"
