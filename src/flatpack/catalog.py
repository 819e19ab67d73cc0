"""The example catalogue: real products, part examples, stock and connectors.

Everything here is data in ``catalog/`` (built from the sourced facts by
``scripts/build_catalog.py`` or written by hand with a source per number),
validated when loaded.  The paper calls these ExampleDim and the connector
examples.
"""

from __future__ import annotations

import csv
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

CATALOG_DIR = Path(__file__).resolve().parent / "catalog_data"
if not CATALOG_DIR.exists():  # editable install: the repository's catalog/
    CATALOG_DIR = Path(__file__).resolve().parents[2] / "catalog"

FURNITURE_TYPES = ("cabinet", "table")


@dataclass(frozen=True)
class Product:
    name: str
    category: str
    furniture_type: str
    width_mm: float
    depth_mm: float | None
    height_mm: float
    source: str


@dataclass(frozen=True)
class PartExample:
    part_type: str
    product: str
    length_mm: float | None
    width_mm: float | None
    thickness_mm: float | None
    count: int | None
    source: str


def _float(row: dict, key: str, path: Path, line: int, required: bool) -> float | None:
    raw = (row.get(key) or "").strip()
    if not raw:
        if required:
            raise InputError(f"{path}:{line}: '{key}' is empty")
        return None
    try:
        value = float(raw)
    except ValueError:
        raise InputError(f"{path}:{line}: '{key}' = {raw!r} is not a number") from None
    if not (0 < value < 1e5):
        raise InputError(f"{path}:{line}: '{key}' = {value} mm is out of range")
    return value


@functools.cache
def products(furniture_type: str | None = None) -> tuple[Product, ...]:
    path = CATALOG_DIR / "products.csv"
    out = []
    with path.open(encoding="utf-8") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            ftype = row["furniture_type"]
            if ftype not in FURNITURE_TYPES:
                raise InputError(f"{path}:{line}: unknown furniture_type {ftype!r}")
            if not row.get("source", "").strip():
                raise InputError(f"{path}:{line}: a product without a source")
            out.append(Product(
                name=row["product"], category=row["category"], furniture_type=ftype,
                width_mm=_float(row, "width_mm", path, line, True),
                depth_mm=_float(row, "depth_mm", path, line, False),
                height_mm=_float(row, "height_mm", path, line, True),
                source=row["source"],
            ))
    if furniture_type is not None:
        out = [p for p in out if p.furniture_type == furniture_type]
    return tuple(out)


@functools.cache
def part_examples(part_type: str | None = None) -> tuple[PartExample, ...]:
    path = CATALOG_DIR / "part_examples.csv"
    out = []
    with path.open(encoding="utf-8") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            if not row.get("source", "").strip():
                raise InputError(f"{path}:{line}: a part example without a source")
            count = (row.get("count") or "").strip()
            out.append(PartExample(
                part_type=row["part_type"], product=row["product"],
                length_mm=_float(row, "length_mm", path, line, False),
                width_mm=_float(row, "width_mm", path, line, False),
                thickness_mm=_float(row, "thickness_mm", path, line, False),
                count=int(float(count)) if count else None, source=row["source"],
            ))
    if part_type is not None:
        out = [p for p in out if p.part_type == part_type]
    return tuple(out)


def size_range(furniture_type: str, share: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Min and max (width, depth, height) in mm over the products of a type; with
    ``share``, the share-th and (1 - share)-th quantiles instead (the typical sizes)."""
    rows = products(furniture_type)
    w = np.array([p.width_mm for p in rows])
    d = np.array([p.depth_mm for p in rows if p.depth_mm])
    h = np.array([p.height_mm for p in rows])
    q = [100 * share, 100 * (1 - share)]
    lo, hi = zip(*(np.percentile(a, q) for a in (w, d, h)))
    return np.array(lo), np.array(hi)
