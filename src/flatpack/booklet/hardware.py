"""Schematic drawings of hardware, at actual size, from the catalogue type name.

A type name carries its sizes (``dowel-8x30``: 8 mm by 30 mm, ``cam-lock-15``:
a 15 mm housing, ``hanger-bolt-m8``, ``nail-1.6x25``); each family has a
drawer that turns them into flat shapes in millimetres, side view, the item
lying along x.  Unknown types get a plain labelled box, so a new connector in
the catalogue never breaks the booklet.  Shapes carry a role (``metal``,
``wood``, ``detail``, ``box``) that the page model maps to a template style.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GlyphShape:
    role: str  # "metal" | "wood" | "detail" | "box"
    points: np.ndarray  # (n, 2) mm
    closed: bool = True


@dataclass(frozen=True)
class Glyph:
    family: str
    shapes: tuple[GlyphShape, ...]

    def bbox(self) -> tuple[float, float, float, float]:
        pts = np.vstack([s.points for s in self.shapes])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def size_mm(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.bbox()
        return (x1 - x0, y1 - y0)


_NUM = re.compile(r"(\d+(?:\.\d+)?)")


def numbers(type_name: str) -> list[float]:
    """The sizes in a type name: ``dowel-8x30`` -> [8, 30], ``hanger-bolt-m8`` -> [8]."""
    return [float(x) for x in _NUM.findall(type_name)]


FAMILIES = (  # (family, prefixes), first match wins
    ("dowel", ("dowel",)),
    ("cam", ("cam-lock", "cam", "minifix")),
    ("hinge", ("hinge",)),
    ("shelf-pin", ("shelf-pin", "shelf-support", "pin")),
    ("confirmat", ("confirmat",)),
    ("screw", ("screw", "wood-screw")),
    ("nail", ("nail", "brad", "tack")),
    ("bolt", ("hanger-bolt", "leg-bolt", "bolt", "threaded-insert", "insert", "stud")),
    ("slide", ("slide", "runner", "drawer-slide")),
    ("handle", ("handle", "pull")),
    ("knob", ("knob",)),
    ("bracket", ("bracket", "angle", "corner")),
    ("leveller", ("leveller", "leveler", "glide", "foot")),
)


def family(type_name: str) -> str:
    """The drawing family of a type: by its prefix, else by any word in it (plate-screw-4x16)."""
    t = type_name.lower()
    for fam, prefixes in FAMILIES:
        if any(t.startswith(p) for p in prefixes):
            return fam
    words = set(t.split("-"))
    for fam, prefixes in FAMILIES:
        if words & set(prefixes):
            return fam
    return "other"


def length_mm(type_name: str) -> float:
    """The length an item is drawn with in the 3D step views (along its axis)."""
    fam, n = family(type_name), numbers(type_name)
    if fam in ("dowel", "nail", "screw", "confirmat") and len(n) >= 2:
        return n[1]
    if fam == "cam":
        return 34.0
    if fam == "hinge":
        return n[0] if n else 35.0
    if fam == "shelf-pin":
        return 16.0
    if fam == "bolt":
        return n[1] if len(n) >= 2 else 60.0
    return 20.0


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _circle(cx, cy, r, n=40) -> np.ndarray:
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)])


def _rounded(x0, y0, x1, y1, r, n=6) -> np.ndarray:
    r = min(r, (x1 - x0) / 2, (y1 - y0) / 2)
    pts = []
    for cx, cy, a0 in ((x1 - r, y0 + r, -90), (x1 - r, y1 - r, 0), (x0 + r, y1 - r, 90),
                       (x0 + r, y0 + r, 180)):
        for k in range(n + 1):
            a = math.radians(a0 + 90 * k / n)
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(pts)


def _line(*pts) -> GlyphShape:
    return GlyphShape("detail", np.array(pts, dtype=float), closed=False)


def _thread(x0, x1, y0, y1, pitch) -> list[GlyphShape]:
    out, x = [], x0
    while x + pitch / 2 <= x1 + 1e-9:
        out.append(_line((x, y0), (x + pitch / 2, y1)))
        x += pitch
    return out


def _dowel(n):
    d = n[0] if n else 8.0
    L = n[1] if len(n) >= 2 else 4 * d
    c = min(1.0, d / 6)
    body = np.array([[c, 0], [L - c, 0], [L, c], [L, d - c], [L - c, d], [c, d], [0, d - c],
                     [0, c]], dtype=float)
    shapes = [GlyphShape("wood", body)]
    shapes += [_line((c + 0.5, d * f), (L - c - 0.5, d * f)) for f in (0.3, 0.5, 0.7)]
    return shapes


def _nail(n, screw=False):
    d, L = (n[0], n[1]) if len(n) >= 2 else ((n[0] if n else 2.0), 25.0)
    y0 = max(1.25 * d, d)
    shapes = []
    if screw:
        hw, hl = d, 0.9 * d
        head = np.array([[0, y0 - hw], [hl, y0 - d / 2], [hl, y0 + d / 2], [0, y0 + hw]])
        x_s = hl
    else:
        ht, hw = max(0.8, 0.5 * d), 1.25 * d
        head = _rect(0, y0 - hw, ht, y0 + hw)
        x_s = ht
    tip = min(2.0 * d, L / 4)
    body = np.array([[x_s, y0 - d / 2], [L - tip, y0 - d / 2], [L, y0], [L - tip, y0 + d / 2],
                     [x_s, y0 + d / 2]])
    shapes += [GlyphShape("metal", body), GlyphShape("metal", head)]
    if screw:
        shapes += _thread(x_s + d, L - tip, y0 - d / 2, y0 + d / 2, max(0.8, 0.45 * d))
    return shapes


def _cam(n):
    D = n[0] if n else 15.0
    r = D / 2
    shapes = [GlyphShape("metal", _circle(r, r, r)),
              GlyphShape("detail", _circle(r + 0.12 * D, r, 0.28 * D, 30)),
              _line((r - 0.18 * D, r), (r + 0.18 * D, r)),
              _line((r, r - 0.18 * D), (r, r + 0.18 * D))]
    # the cam bolt beside the housing
    x0, y0, Lb = D + 4.0, r, 34.0 if D >= 15 else 24.0
    shapes += [GlyphShape("metal", _rect(x0, y0 - 3.5, x0 + 3.0, y0 + 3.5)),
               GlyphShape("metal", _rect(x0 + 3.0, y0 - 2.0, x0 + 9.0, y0 + 2.0)),
               GlyphShape("metal", _rect(x0 + 9.0, y0 - 2.5, x0 + Lb, y0 + 2.5))]
    shapes += _thread(x0 + Lb - 11.0, x0 + Lb, y0 - 2.5, y0 + 2.5, 1.6)
    return shapes


def _hinge(n):
    D = n[0] if n else 35.0
    r = D / 2
    cx, cy = r + 1.0, r + 6.0
    shapes = [GlyphShape("metal", _rect(cx, cy - 7.0, cx + r + 33.0, cy + 7.0)),
              GlyphShape("metal", _rounded(cx + r + 26.0, cy - 18.0, cx + r + 38.0, cy + 18.0, 3)),
              GlyphShape("metal", _rounded(cx - 0.3 * D, cy - r - 5.5, cx + 0.3 * D,
                                           cy + r + 5.5, 3)),
              GlyphShape("metal", _circle(cx, cy, r)),
              GlyphShape("detail", _circle(cx, cy, 0.78 * r)),
              GlyphShape("detail", _circle(cx, cy + r + 2.8, 1.6, 16)),
              GlyphShape("detail", _circle(cx, cy - r - 2.8, 1.6, 16)),
              GlyphShape("detail", _circle(cx + r + 32.0, cy + 12.0, 1.8, 16)),
              GlyphShape("detail", _circle(cx + r + 32.0, cy - 12.0, 1.8, 16))]
    return shapes


def _shelf_pin(n):
    d = n[0] if n else 5.0
    y0 = 5.0
    return [GlyphShape("metal", _rect(0, y0 - d / 2, 8.0, y0 + d / 2)),
            GlyphShape("metal", _rect(8.0, 0.0, 9.5, 2 * y0)),
            GlyphShape("metal", _rect(9.5, 0.0, 19.0, 2.5))]


def _bolt(n, name):
    d = n[0] if n else 8.0
    L = n[1] if len(n) >= 2 else 60.0
    wood = "hanger" in name
    tip = d * 0.9 if wood else 0.0
    body = np.array([[tip, 0], [L, 0], [L, d], [tip, d], [0, d / 2]] if wood else
                    [[0, 0], [L, 0], [L, d], [0, d]], dtype=float)
    shapes = [GlyphShape("metal", body)]
    if wood:
        shapes += _thread(tip, L / 2 - 3.0, 0, d, max(1.5, 0.45 * d))
        shapes += _thread(L / 2 + 3.0, L, 0, d, max(1.0, 0.16 * d))
    else:
        shapes += _thread(1.0, L, 0, d, max(1.0, 0.16 * d))
    return shapes


def _slide(n):
    L = n[0] if n else 400.0
    return [GlyphShape("metal", _rect(0, 0, L, 12.0)),
            _line((0, 6.0), (L, 6.0))] + [
        GlyphShape("detail", _circle(x, 3.0, 1.8, 12)) for x in np.linspace(20, L - 20, 4)]


def _handle(n):
    c = n[0] if n else 128.0
    return [GlyphShape("metal", _rect(6.0, 0.0, 16.0, 26.0)),
            GlyphShape("metal", _rect(6.0 + c, 0.0, 16.0 + c, 26.0)),
            GlyphShape("metal", _rounded(0.0, 26.0, c + 22.0, 36.0, 4))]


def _knob(n):
    d = n[0] if n else 30.0
    return [GlyphShape("metal", _rect(d / 2 - 4, 0, d / 2 + 4, d * 0.6)),
            GlyphShape("metal", _rounded(0, d * 0.6, d, d * 1.1, d * 0.2))]


def _bracket(n):
    a = n[0] if n else 40.0
    t = 3.0
    body = np.array([[0, 0], [a, 0], [a, t], [t, t], [t, a], [0, a]], dtype=float)
    return [GlyphShape("metal", body),
            GlyphShape("detail", _circle(a * 0.65, t / 2, 1.2, 12)),
            GlyphShape("detail", _circle(t / 2, a * 0.65, 1.2, 12))]


def _leveller(n):
    d = n[0] if n else 30.0
    return [GlyphShape("metal", _rounded(0, 0, d, 6.0, 2.0)),
            GlyphShape("metal", _rect(d / 2 - 4, 6.0, d / 2 + 4, 26.0))] + _thread(
        d / 2 - 4, d / 2 + 4, 6.0, 26.0, 1.25)


def _other(n):
    return [GlyphShape("box", _rounded(0, 0, 24.0, 12.0, 2.5)),
            _line((3.0, 3.0), (21.0, 9.0)), _line((3.0, 9.0), (21.0, 3.0))]


def glyph(type_name: str) -> Glyph:
    """The schematic of one hardware type, in mm at actual size."""
    fam, n = family(type_name), numbers(type_name)
    t = type_name.lower()
    shapes = {
        "dowel": lambda: _dowel(n),
        "cam": lambda: _cam(n),
        "hinge": lambda: _hinge(n),
        "shelf-pin": lambda: _shelf_pin(n),
        "confirmat": lambda: _nail(n or [7.0, 50.0], screw=True),
        "screw": lambda: _nail(n or [4.0, 30.0], screw=True),
        "nail": lambda: _nail(n),
        "bolt": lambda: _bolt(n, t),
        "slide": lambda: _slide(n),
        "handle": lambda: _handle(n),
        "knob": lambda: _knob(n),
        "bracket": lambda: _bracket(n),
        "leveller": lambda: _leveller(n),
    }.get(fam, lambda: _other(n))()
    return Glyph(family=fam, shapes=tuple(shapes))
