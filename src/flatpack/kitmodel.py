"""The kit in memory: what the exporters (STEP, DXF, nesting, CSV, booklet) read.

These records mirror ``kit.json`` (kit-format.md); ``Kit.to_json`` writes it.
All lengths are millimetres.  A part lives in its own frame -- a panel occupies
[0, L] x [0, W] x [0, T], T its thickness, its top face at z = T; a cylinder
[0, D] x [0, D] x [0, length] with its axis along Z through (D/2, D/2) -- and
``transform`` (rigid, row-major 4x4) places it in the kit frame: Z up, floor
at z = 0, front towards -Y, centred on x = y = 0.

Faces of a part in its frame: top z = T, bottom z = 0, front y = 0, back y = W,
left x = 0, right x = L.  A hole's ``position_mm`` is its centre on the face it
enters and ``axis`` points into the material; ``depth_mm`` is measured along
the axis.  Every hole names the connector that made it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

FORMAT = "flatpack-kit/1"
FACES = ("top", "bottom", "front", "back", "left", "right")
FACE_AXIS = {  # inward axis of each face in the part frame
    "top": (0.0, 0.0, -1.0), "bottom": (0.0, 0.0, 1.0), "front": (0.0, 1.0, 0.0),
    "back": (0.0, -1.0, 0.0), "left": (1.0, 0.0, 0.0), "right": (-1.0, 0.0, 0.0),
}


@dataclass(frozen=True)
class Hole:
    face: str  # one of FACES
    position_mm: tuple[float, float, float]  # centre on the face, part frame
    axis: tuple[float, float, float]  # into the material, part frame
    diameter_mm: float
    depth_mm: float
    connector: str  # connector id, e.g. "C03"
    through: bool = False
    kind: str = "drill"  # "drill" | "cup" (hinge cup, flat bottom) | "housing" (cam)

    def to_json(self) -> dict:
        return {"face": self.face, "position_mm": list(self.position_mm),
                "axis": list(self.axis), "diameter_mm": self.diameter_mm,
                "depth_mm": self.depth_mm, "connector": self.connector,
                "through": self.through, "kind": self.kind}


@dataclass(frozen=True)
class Part:
    id: str  # "P01"
    label: str  # "A1-side-left": unique, safe as a file name
    role: str  # grammar terminal: v, hb, ht, ha, k, fdoor, fdrawer, leg, wheel, top...
    name: str  # part name from the grammar: side, bottom, shelf, door, leg...
    shape: str  # "panel" | "cylinder" | "profile"
    supply: str  # "sheet" | "solid" | "purchased"
    size_mm: tuple[float, float, float]  # finished L, W, T (cylinder: D, D, length)
    cut_size_mm: tuple[float, float, float]  # as cut from the sheet (less edge banding)
    material: str
    thickness_mm: float
    transform: tuple  # 4x4 row-major, part frame -> kit frame
    grain: str = "none"  # "length" | "width" | "none"
    edge_banding: tuple[str, ...] = ()  # faces (front, back, left, right) with banding
    holes: tuple[Hole, ...] = ()
    completed: bool = False
    primitives: tuple[int, ...] = ()
    outline: tuple[tuple[float, float], ...] = ()  # profile parts: closed polygon, part x, y
    evidence: tuple[str, ...] = ()  # why it has its size, thickness, material
    colour: str = ""  # "#rrggbb" for drawings, by role

    @property
    def matrix(self) -> np.ndarray:
        return np.array(self.transform, dtype=float).reshape(4, 4)

    def corners_kit(self) -> np.ndarray:
        """(8, 3) corners of the part's box in the kit frame."""
        L, W, T = self.size_mm
        c = np.array([[x, y, z] for x in (0, L) for y in (0, W) for z in (0, T)], dtype=float)
        m = self.matrix
        return c @ m[:3, :3].T + m[:3, 3]

    def box_kit(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.corners_kit()
        return c.min(axis=0), c.max(axis=0)

    def to_kit(self, p) -> np.ndarray:
        m = self.matrix
        return np.asarray(p, dtype=float) @ m[:3, :3].T + m[:3, 3]

    def to_json(self) -> dict:
        d = {
            "id": self.id, "label": self.label, "role": self.role, "name": self.name,
            "shape": self.shape, "supply": self.supply, "size_mm": list(self.size_mm),
            "cut_size_mm": list(self.cut_size_mm), "material": self.material,
            "thickness_mm": self.thickness_mm,
            "transform": [list(r) for r in np.array(self.transform, dtype=float).reshape(4, 4)],
            "grain": self.grain, "edge_banding": list(self.edge_banding),
            "holes": [h.to_json() for h in self.holes], "completed": self.completed,
            "primitives": list(self.primitives), "evidence": list(self.evidence),
        }
        if self.outline:
            d["outline_mm"] = [list(p) for p in self.outline]
        return d


@dataclass(frozen=True)
class Connector:
    id: str  # "C03"
    type: str  # catalogue type, e.g. "dowel-8x30", "cam-lock-15", "hinge-35"
    parts: tuple[str, ...]  # part ids it joins (first: the part that runs through)
    positions_mm: tuple[tuple[float, float, float], ...]  # kit frame, one per item
    axis: tuple[float, float, float]  # kit frame, the direction it is inserted
    joint: str = ""  # "side-bottom" ...: the joint it belongs to
    evidence: tuple[str, ...] = ()  # why this type and this number
    cut_mm: float | None = None  # a pin cut to this length to fit its holes (I303)

    @property
    def count(self) -> int:
        return len(self.positions_mm)

    def to_json(self) -> dict:
        d = {"id": self.id, "type": self.type, "parts": list(self.parts),
             "positions_mm": [list(p) for p in self.positions_mm], "axis": list(self.axis),
             "count": self.count, "joint": self.joint, "evidence": list(self.evidence)}
        if self.cut_mm is not None:
            d["cut_length_mm"] = self.cut_mm
        return d


@dataclass(frozen=True)
class Step:
    n: int
    title: str
    parts: tuple[str, ...]  # part ids added in this step
    connectors: tuple[str, ...]  # connector ids used in this step
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)  # insertion, kit frame

    def to_json(self) -> dict:
        return {"n": self.n, "title": self.title, "parts": list(self.parts),
                "connectors": list(self.connectors), "direction": list(self.direction)}


@dataclass(frozen=True)
class Placement:
    part: str
    x_mm: float
    y_mm: float
    rotated: bool  # the part's length runs along the sheet's width


@dataclass(frozen=True)
class Sheet:
    id: str  # "S1"
    material: str
    thickness_mm: float
    size_mm: tuple[float, float]  # sheet length (x), width (y)
    kerf_mm: float
    trim_mm: float
    spacing_mm: float
    utilization: float
    placements: tuple[Placement, ...]
    mode: str = "guillotine"

    def to_json(self) -> dict:
        return {"id": self.id, "material": self.material, "thickness_mm": self.thickness_mm,
                "size_mm": list(self.size_mm), "kerf_mm": self.kerf_mm, "trim_mm": self.trim_mm,
                "spacing_mm": self.spacing_mm, "utilization": self.utilization, "mode": self.mode,
                "placements": [{"part": p.part, "x_mm": p.x_mm, "y_mm": p.y_mm,
                                "rotated": p.rotated} for p in self.placements]}


@dataclass(frozen=True)
class Diagnostic:
    code: str  # "W201"
    stage: str
    message: str
    parts: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"code": self.code, "stage": self.stage, "message": self.message,
                "parts": list(self.parts)}


PLATE_SCREW = "plate-screw-4x16"  # the screws of a leg's mounting plate
LEG_PLATE = "leg-plate-40"  # the plate a made leg is screwed on with (40 mm pattern)


@dataclass(frozen=True)
class Kit:
    name: str
    object_type: str  # "cabinet" | "table"
    source: dict  # the source block of kit.json
    grammar: dict  # {"name", "sha256", "derivation"}
    parts: tuple[Part, ...]
    connectors: tuple[Connector, ...]
    steps: tuple[Step, ...]
    sheets: tuple[Sheet, ...] = ()
    diagnostics: tuple[Diagnostic, ...] = ()
    materials: dict = field(default_factory=dict)  # name -> material record (config)
    tool_version: str = ""

    def part(self, pid: str) -> Part:
        for p in self.parts:
            if p.id == pid:
                return p
        raise KeyError(pid)

    def connector(self, cid: str) -> Connector:
        for c in self.connectors:
            if c.id == cid:
                return c
        raise KeyError(cid)

    def hardware(self) -> list[dict]:
        """Bought items: connectors by type, and purchased parts by name and size."""
        counts: dict = {}
        bought = {p.id for p in self.parts if p.supply == "purchased"}
        for c in self.connectors:
            counts[c.type] = counts.get(c.type, 0) + c.count
            if c.type == PLATE_SCREW and not bought & set(c.parts):
                # a made leg screwed on: its mounting plate is bought (a bought leg has one)
                counts[LEG_PLATE] = counts.get(LEG_PLATE, 0) + 1
        for p in self.parts:
            if p.supply == "purchased":
                key = f"{p.name}-{p.size_mm[0]:.0f}x{p.size_mm[2]:.0f}"  # bought by the mm
                counts[key] = counts.get(key, 0) + 1
        return [{"type": k, "count": v} for k, v in sorted(counts.items())]

    def size_mm(self) -> tuple[float, float, float]:
        los, his = zip(*(p.box_kit() for p in self.parts)) if self.parts else ([np.zeros(3)],
                                                                                 [np.zeros(3)])
        lo, hi = np.min(los, axis=0), np.max(his, axis=0)
        return tuple(float(v) for v in hi - lo)

    def summary(self) -> dict:
        used = [s.utilization for s in self.sheets]
        return {"parts": len(self.parts), "connectors": len(self.connectors),
                "hardware_items": sum(h["count"] for h in self.hardware()),
                "steps": len(self.steps), "sheets": len(self.sheets),
                "utilization": round(float(np.mean(used)), 4) if used else 0.0,
                "size_mm": [round(v, 1) for v in self.size_mm()]}

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "tool": {"name": "flatpack", "version": self.tool_version},
            "name": self.name,
            "source": self.source,
            "object_type": self.object_type,
            "grammar": self.grammar,
            "parts": [p.to_json() for p in self.parts],
            "connectors": [c.to_json() for c in self.connectors],
            "steps": [s.to_json() for s in self.steps],
            "sheets": [s.to_json() for s in self.sheets],
            "hardware": self.hardware(),
            "materials": self.materials,
            "summary": self.summary(),
            "diagnostics": [d.to_json() for d in self.diagnostics],
        }


def translation(x: float, y: float, z: float) -> tuple:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return tuple(tuple(float(v) for v in row) for row in m)


def rigid(rotation, origin) -> tuple:
    """A transform from a 3x3 rotation (columns: part axes in the kit frame) and origin."""
    m = np.eye(4)
    m[:3, :3] = np.asarray(rotation, dtype=float)
    m[:3, 3] = np.asarray(origin, dtype=float)
    assert abs(np.linalg.det(m[:3, :3]) - 1.0) < 1e-9, "transforms are rigid"
    return tuple(tuple(float(v) for v in row) for row in m)


def band_offsets(part: Part) -> tuple[float, float]:
    """(dx, dy): where the cut rectangle starts in the part frame (banding on left, front)."""
    L, W = part.size_mm[0], part.size_mm[1]
    cl, cw = part.cut_size_mm[0], part.cut_size_mm[1]
    bands = set(part.edge_banding)

    def start(total, faces):
        lo, hi = faces
        if lo in bands and hi in bands:
            return total / 2.0
        if lo in bands:
            return total
        if hi in bands:
            return 0.0
        return total / 2.0

    return start(L - cl, ("left", "right")), start(W - cw, ("front", "back"))


def ellipse_outline(part: Part, segments: int = 96) -> tuple[tuple[float, float], ...]:
    """The cut outline of a round or oval panel: the ellipse inscribed in its cut rectangle
    (edge banding runs round it), counter-clockwise, in the part frame, to 0.01 mm."""
    dx, dy = band_offsets(part)
    a, b = part.cut_size_mm[0] / 2.0, part.cut_size_mm[1] / 2.0
    cx, cy = dx + a, dy + b
    return tuple((round(cx + a * math.cos(2 * math.pi * i / segments), 2),
                  round(cy + b * math.sin(2 * math.pi * i / segments), 2)) for i in range(segments))


def inside_outline(outline, x: float, y: float, margin: float = 0.0) -> bool:
    """Is (x, y) inside the closed polygon, at least ``margin`` from every edge?"""
    pts = np.asarray(outline, dtype=float).reshape(-1, 2)
    q = np.roll(pts, -1, axis=0)
    crosses = ((pts[:, 1] > y) != (q[:, 1] > y)) & (
        x < (q[:, 0] - pts[:, 0]) * (y - pts[:, 1]) / np.where(q[:, 1] == pts[:, 1], 1e-12, q[:, 1] - pts[:, 1]) + pts[:, 0])
    if not bool(np.count_nonzero(crosses) % 2):
        return False
    if margin <= 0:
        return True
    e = q - pts
    t = np.clip(((x - pts[:, 0]) * e[:, 0] + (y - pts[:, 1]) * e[:, 1]) / np.maximum((e * e).sum(1), 1e-12), 0, 1)
    d = np.hypot(pts[:, 0] + t * e[:, 0] - x, pts[:, 1] + t * e[:, 1] - y)
    return bool(d.min() >= margin - 1e-6)
