"""Typed records passed between the stages.

Records are frozen dataclasses; numpy arrays inside them are made read-only
(``frozen_array``) so that no stage can change what an earlier stage produced.
Shapes are stated in the field comments: ``vertices : (n, 3) float64``.

Glossary (the paper's vocabulary, used the same way everywhere):

primitive        an axis-aligned box, cylinder or disc fitted to voxels (a token)
contact          two primitives that share or neighbour voxels
primitive graph  primitives as nodes, contacts as edges
rule             a production of a furniture grammar
derivation       the rules that rebuild a primitive graph from the start symbol
fabricatable graph  parts labelled with roles, joints directed (which part runs through)
part             a piece of the kit: a sheet panel, a solid leg, a bought wheel
connector        a dowel, cam lock, hinge... joining two parts; it makes holes
hole             a drilled hole in one part, made by a connector
step             one assembly step of the booklet
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def frozen_array(a, dtype=None) -> np.ndarray:
    """A read-only copy-free view (copy when the dtype must change)."""
    arr = np.asarray(a, dtype=dtype)
    if arr.flags.writeable:
        arr = arr.view()
        arr.flags.writeable = False
    return arr


# ---------------------------------------------------------------- loading

@dataclass(frozen=True)
class MeshInput:
    """A triangle mesh as read from a file, in the file's own coordinates."""

    path: str
    sha256: str
    file_format: str
    vertices: np.ndarray  # (n, 3) float64, finite
    faces: np.ndarray  # (m, 3) int64, indexes into vertices
    units: str  # "mm" | "cm" | "m" | "in" | "none"
    group_ids: np.ndarray | None = None  # (m,) int32: group of each face
    group_names: tuple[str, ...] = ()
    dropped_faces: int = 0  # faces of the file left out (a ground plane under the piece)
    notes: tuple[str, ...] = ()  # what was left out, and why

    @property
    def extents(self) -> np.ndarray:
        return self.vertices.max(0) - self.vertices.min(0)


@dataclass(frozen=True)
class PlacedMesh:
    """The mesh in the kit frame: millimetres, Z up, front towards -Y, centred."""

    source: MeshInput
    vertices_mm: np.ndarray  # (n, 3) float64 in the kit frame
    model_to_kit: np.ndarray  # (4, 4) float64, row-major
    scale_mm_per_unit: float
    scale_source: str  # "units" | "scale" | "size" | "inferred"
    units: str
    up: str  # the file's axis that became +Z, e.g. "y" or "-z"
    up_inferred: bool
    front: str  # the file's axis that became -Y (the front)
    front_inferred: bool
    aligned_deg: float = 0.0  # rotation about up applied to square the model
    up_alternatives: int = 0  # other inferred up axes scoring close to the chosen one
    object_type_hint: str = ""  # the furniture type the scale was inferred for
    scale_evidence: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    @property
    def faces(self) -> np.ndarray:
        return self.source.faces

    @property
    def extents_mm(self) -> np.ndarray:
        return self.vertices_mm.max(0) - self.vertices_mm.min(0)


# ---------------------------------------------------------------- voxels

@dataclass(frozen=True)
class VoxelGrid:
    """Occupancy on a regular grid; voxel (i, j, k) covers origin + pitch*[i, i+1)..."""

    filled: np.ndarray  # (nx, ny, nz) bool: surface or enclosed
    surface: np.ndarray  # (nx, ny, nz) bool: touched by a triangle
    origin_mm: np.ndarray  # (3,) corner of voxel (0, 0, 0) in the kit frame
    pitch_mm: float
    notes: tuple[str, ...] = ()

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.filled.shape)

    def to_mm(self, ijk) -> np.ndarray:
        """Voxel corner indices (..., 3) to kit-frame millimetres."""
        return self.origin_mm + np.asarray(ijk, dtype=float) * self.pitch_mm


# ---------------------------------------------------------------- lexical analysis

# primitive kinds (the paper's token classes)
KINDS = ("h", "v", "f", "leg", "pole", "wheel", "disc", "block", "handle")
PANEL_KIND = {0: "v", 1: "f", 2: "h"}  # a panel's kind by its thin axis


@dataclass(frozen=True)
class Primitive:
    """A token of the lexer: an axis-aligned box of voxels with a shape class.

    ``lo``/``hi`` are voxel corner indices, half-open: the box covers
    lo <= ijk < hi.  ``kind`` is one of KINDS: h (horizontal panel), v (vertical
    side-facing panel, thin in x), f (vertical front-facing panel, thin in y),
    leg (vertical stick), pole (horizontal stick), wheel, disc (round or oval
    panel), block (a chunky box), handle (left-over voxels on a front).
    """

    id: int
    kind: str
    lo: tuple[int, int, int]
    hi: tuple[int, int, int]
    voxels: int  # filled voxels inside the box
    shape: str = "box"  # "box" | "cylinder" | "disc"
    axis: int = 2  # the thin axis of a panel, the long axis of a stick
    surface_only: bool = False  # thin as one voxel: a zero-thickness panel
    fill: float = 1.0  # voxels / box volume
    lo_mm: tuple | None = None  # faces refined onto the mesh's planes (kit frame, mm)
    hi_mm: tuple | None = None
    # a shaped stick or block (a turned, splayed or bent leg): tight boxes of its voxels
    # in slabs along one axis, in voxel corner indices like lo/hi; () for a plain box
    segments: tuple = ()

    @property
    def size_vox(self) -> tuple[int, int, int]:
        return tuple(int(b - a) for a, b in zip(self.lo, self.hi))


@dataclass(frozen=True)
class Primitives:
    grid: VoxelGrid
    items: tuple[Primitive, ...]
    handle_voxels: int  # filled voxels left to handles
    filled_voxels: int
    notes: tuple[str, ...] = ()

    def by_id(self, pid: int) -> Primitive:
        for p in self.items:
            if p.id == pid:
                return p
        raise KeyError(pid)

    def box_mm(self, p: Primitive) -> tuple[np.ndarray, np.ndarray]:
        if p.lo_mm is not None:
            return np.array(p.lo_mm, dtype=float), np.array(p.hi_mm, dtype=float)
        return self.grid.to_mm(p.lo), self.grid.to_mm(p.hi)

    def shape_boxes_mm(self, p: Primitive) -> list[tuple[np.ndarray, np.ndarray]]:
        """The boxes a primitive's surface is made of: its segments clipped to its
        (refined) box, or the box itself."""
        lo, hi = self.box_mm(p)
        if not p.segments:
            return [(lo, hi)]
        out = []
        for slo, shi in p.segments:
            a = np.maximum(self.grid.to_mm(slo), lo)
            b = np.minimum(self.grid.to_mm(shi), hi)
            if np.all(b > a):
                out.append((a, b))
        return out or [(lo, hi)]


@dataclass(frozen=True)
class PrimitiveGraph:
    """Primitives and their contacts; one of possibly several readings."""

    primitives: Primitives
    contacts: tuple[tuple[int, int], ...]  # sorted pairs of primitive ids
    variant: str = ""  # how crossing primitives were split in this reading

    def neighbours(self, pid: int) -> list[int]:
        out = []
        for a, b in self.contacts:
            if a == pid:
                out.append(b)
            elif b == pid:
                out.append(a)
        return out


@dataclass(frozen=True)
class ContactGraphs:
    graphs: tuple[PrimitiveGraph, ...]  # at least one
    crossings: tuple[tuple[int, int], ...] = ()  # pairs that cross through each other

    @property
    def main(self) -> PrimitiveGraph:
        return self.graphs[0]


@dataclass(frozen=True)
class Timings:
    seconds: dict = field(default_factory=dict)
