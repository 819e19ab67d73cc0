"""Shared fixtures.  Runs over the shared dataset convert each model once per test run."""

from __future__ import annotations

import csv
import functools
import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "meshes"
EXAMPLES = REPO / "examples"


def manifest() -> list[dict]:
    path = SHARED / "MANIFEST.tsv"
    if not path.exists():
        return []
    with path.open(encoding="utf-8") as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


def needs_shared():
    return pytest.mark.skipif(not (SHARED / "MANIFEST.tsv").exists(),
                              reason="../shared/data/meshes is not present")


@functools.lru_cache(maxsize=None)
def kit_for(path: str, furniture_type: str = "auto", units: str = "auto"):
    """(analysis, kit or None, error or None) for a model, computed once per run."""
    from flatpack.config import load_config
    from flatpack.errors import FlatpackError
    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions, analyse

    opts = AnalysisOptions(furniture_type=furniture_type, units=units)
    try:
        analysis, kit = build_kit(path, opts, load_config(), nest_parts=False)
        return analysis, kit, None
    except FlatpackError as exc:
        try:
            analysis = analyse(path, opts)
        except FlatpackError:
            analysis = None
        return analysis, None, exc


@pytest.fixture(scope="session")
def dataset_kits():
    """Every shared model through the analysis and the kit stages, once."""
    rows = manifest()
    if not rows:
        pytest.skip("../shared/data/meshes is not present")
    out = {}
    for r in rows:
        out[r["file"]] = (r, *kit_for(str(SHARED / r["file"]), r["type"]))
    return out


@pytest.fixture(scope="session")
def example_kits():
    out = {}
    for obj in sorted(EXAMPLES.glob("*.obj")):
        out[obj.stem] = kit_for(str(obj), "auto", "mm")
    return out


def have(cmd: str) -> bool:
    return shutil.which(cmd) is not None


os.environ.setdefault("MPLBACKEND", "Agg")
