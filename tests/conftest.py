"""Shared fixtures.  Runs over the shared dataset convert each model once per test run."""

from __future__ import annotations

import csv
import functools
import multiprocessing
import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "meshes"
EXAMPLES = REPO / "examples"


@functools.cache
def example_generator():
    """examples/make_examples.py as a module (it is a script, not a package)."""
    import importlib.util
    import sys
    spec = importlib.util.spec_from_file_location("make_examples", EXAMPLES / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def manifest() -> list[dict]:
    path = SHARED / "MANIFEST.tsv"
    if not path.exists():
        return []
    with path.open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


def needs_shared():
    return pytest.mark.skipif(not (SHARED / "MANIFEST.tsv").exists(),
                              reason="../shared/data/meshes is not present")


def _kit_for(path: str, furniture_type: str = "auto", units: str = "auto"):
    from flatpack.config import load_config
    from flatpack.errors import FlatpackError
    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions, analyse

    opts = AnalysisOptions(furniture_type=furniture_type, units=units)
    try:
        analysis = analyse(path, opts)
    except FlatpackError as exc:
        return None, None, exc
    try:
        _, kit = build_kit(path, opts, load_config(), nest_parts=False, analysis=analysis)
        return analysis, kit, None
    except FlatpackError as exc:
        return analysis, None, exc


@functools.cache
def kit_for(path: str, furniture_type: str = "auto", units: str = "auto"):
    """(analysis, kit or None, error or None) for a model, computed once per run."""
    return _kit_for(path, furniture_type, units)


def _row_kit(row: dict):
    return row["file"], (row, *_kit_for(str(SHARED / row["file"]), row["type"]))


@pytest.fixture(scope="session")
def dataset_kits():
    """Every shared model through the analysis and the kit stages, once, on every core."""
    rows = manifest()
    if not rows:
        pytest.skip("../shared/data/meshes is not present")
    workers = max(1, min(len(rows), len(os.sched_getaffinity(0))))
    if workers == 1:
        return dict(map(_row_kit, rows))
    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding OCP state
    with ctx.Pool(workers, maxtasksperchild=8) as pool:
        return dict(pool.imap_unordered(_row_kit, rows, chunksize=1))


@pytest.fixture(scope="session")
def example_kits():
    out = {}
    for obj in sorted(EXAMPLES.glob("*.obj")):
        out[obj.stem] = kit_for(str(obj), "auto", "mm")
    return out


def have(cmd: str) -> bool:
    return shutil.which(cmd) is not None


os.environ.setdefault("MPLBACKEND", "Agg")
