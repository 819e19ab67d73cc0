"""The configuration file (TOML): materials and stock, nesting, DXF layer names, booklet.

The defaults are ``catalog/default-config.toml``; a user's ``--config FILE`` is
merged over them.  Unknown keys and wrong types are reported all at once, each
with its key, as a usage error (exit 2): a typo in a shop's config must never
be silently ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .catalog import CATALOG_DIR
from .errors import UsageError
from .tomlfiles import merge, read_toml

DEFAULT_PATH = CATALOG_DIR / "default-config.toml"

MATERIAL_KEYS = {"kind": str, "thickness_mm": float, "sheet_mm": list, "grain": bool,
                 "edge_band_mm": float, "colour": str}
STOCK_KEYS = ("carcass", "front", "back", "drawer_box", "drawer_bottom", "tabletop",
              "table_frame", "solid")
SCHEMA = {
    "stock": {k: str for k in STOCK_KEYS},
    "nesting": {"mode": str, "kerf_mm": float, "trim_mm": float, "spacing_mm": float,
                "time_limit_s": float},
    "booklet": {"paper": str},
    "limits": {"max_faces": int, "max_voxels": int},
}
LAYER_NAMES = re.compile(r"^(CUT_OUTER|CUT_INNER|DRILL_.*|POCKET_.*|LABEL|GRAIN|EDGE_.*|SHEET|TRIM)$")
_SAFE_LAYER = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
_SAFE_MATERIAL = re.compile(r"^[a-z0-9][a-z0-9_.+-]{0,63}$")


@dataclass(frozen=True)
class Material:
    name: str
    kind: str
    thickness_mm: float
    sheet_mm: tuple[float, float]
    grain: bool
    edge_band_mm: float
    colour: str

    def to_json(self) -> dict:
        return {"kind": self.kind, "thickness_mm": self.thickness_mm,
                "sheet_mm": list(self.sheet_mm), "grain": self.grain,
                "edge_band_mm": self.edge_band_mm, "colour": self.colour}


@dataclass(frozen=True)
class Config:
    materials: dict  # name -> Material
    stock: dict  # part kind -> material name
    nesting: dict
    layers: dict  # flatpack layer name -> shop layer name
    booklet: dict
    limits: dict
    path: str = ""

    def material(self, name: str) -> Material:
        return self.materials[name]

    def layer(self, name: str) -> str:
        """The shop's name for a layer; rules like DRILL_* map every drill layer."""
        if name in self.layers:
            return self.layers[name]
        for k, v in self.layers.items():
            if k.endswith("*") and name.startswith(k[:-1]):
                return v + name[len(k) - 1:]
        return name


def _check_type(value, kind, where, problems):
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        problems.append(f"{where}: expected {kind.__name__}, got {type(value).__name__} "
                        f"({value!r})")
    return ok


def load_config(path: str | Path | None = None) -> Config:
    data = read_toml(DEFAULT_PATH, "default configuration")
    user = {}
    if path is not None:
        user = read_toml(Path(path), "config file")
        data = merge(data, user)
    problems: list[str] = []
    known = set(SCHEMA) | {"materials", "dxf"}
    for k in user:
        if k not in known:
            problems.append(f"[{k}]: unknown section (known: {', '.join(sorted(known))})")
    for section, keys in SCHEMA.items():
        sec = data.get(section, {})
        if not isinstance(sec, dict):
            problems.append(f"[{section}]: must be a table")
            continue
        for k, v in sec.items():
            if k not in keys:
                problems.append(f"{section}.{k}: unknown key (known: {', '.join(sorted(keys))})")
            else:
                _check_type(v, keys[k], f"{section}.{k}", problems)
    materials = {}
    for name, m in data.get("materials", {}).items():
        where = f"materials.{name}"
        if not _SAFE_MATERIAL.match(name):
            problems.append(f"{where}: a material name may use a-z, 0-9, '.', '_', '+', '-' "
                            "only (it becomes part of file names)")
            continue
        if not isinstance(m, dict):
            problems.append(f"{where}: must be a table")
            continue
        for k in m:
            if k not in MATERIAL_KEYS:
                problems.append(f"{where}.{k}: unknown key (known: {', '.join(MATERIAL_KEYS)})")
        missing = [k for k in MATERIAL_KEYS if k not in m]
        if missing:
            problems.append(f"{where}: missing {', '.join(missing)}")
            continue
        if not all(_check_type(m[k], t, f"{where}.{k}", problems) for k, t in MATERIAL_KEYS.items()):
            continue
        sheet = m["sheet_mm"]
        if (len(sheet) != 2 or not all(isinstance(x, (int, float)) for x in sheet)
                or min(sheet) <= 0):
            problems.append(f"{where}.sheet_mm: give [length, width] in mm")
            continue
        if not 0 < m["thickness_mm"] < 200:
            problems.append(f"{where}.thickness_mm: {m['thickness_mm']} is out of range")
            continue
        materials[name] = Material(name=name, kind=m["kind"], thickness_mm=float(m["thickness_mm"]),
                                   sheet_mm=(float(max(sheet)), float(min(sheet))),
                                   grain=m["grain"], edge_band_mm=float(m["edge_band_mm"]),
                                   colour=m["colour"])
    stock = dict(data.get("stock", {}))
    for k in STOCK_KEYS:
        v = stock.get(k)
        if v is None:
            problems.append(f"stock.{k}: missing")
        elif isinstance(v, str) and v not in materials and not any(
                p.startswith(f"materials.{v}") for p in problems):
            problems.append(f"stock.{k}: material {v!r} is not defined under [materials]")
    nesting = data.get("nesting", {})
    if nesting.get("mode") not in ("guillotine", "free"):
        problems.append(f"nesting.mode: {nesting.get('mode')!r} is not 'guillotine' or 'free'")
    for k in ("kerf_mm", "trim_mm", "spacing_mm"):
        v = nesting.get(k, 0)
        if isinstance(v, (int, float)) and not 0 <= v <= 50:
            problems.append(f"nesting.{k}: {v} mm is out of range (0 to 50)")
    layers = {}
    dxf = data.get("dxf", {})
    if not isinstance(dxf, dict) or any(k != "layers" for k in dxf):
        problems.append("[dxf]: only [dxf.layers] is known")
    for k, v in (dxf.get("layers", {}) if isinstance(dxf, dict) else {}).items():
        if not isinstance(v, str) or not _SAFE_LAYER.match(v):
            problems.append(f"dxf.layers.{k}: {v!r} is not a usable layer name")
        elif not LAYER_NAMES.match(k.rstrip("*") + ("X" if k.endswith("*") else "")):
            problems.append(f"dxf.layers.{k}: not a flatpack layer (CUT_OUTER, CUT_INNER, "
                            "DRILL_..., POCKET_..., LABEL, GRAIN, EDGE_..., SHEET, TRIM)")
        else:
            layers[k] = v
    booklet = data.get("booklet", {})
    if booklet.get("paper") not in ("a4", "letter"):
        problems.append(f"booklet.paper: {booklet.get('paper')!r} is not 'a4' or 'letter'")
    if problems:
        where = str(path) if path else "default configuration"
        raise UsageError(f"{where}: {len(problems)} problem(s) in the configuration",
                         details="\n".join(f"  {p}" for p in problems))
    return Config(materials=materials, stock=stock, nesting=dict(nesting), layers=layers,
                  booklet=dict(booklet), limits=dict(data.get("limits", {})),
                  path=str(path or ""))
