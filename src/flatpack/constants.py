"""Every tolerance and default of the analysis, in one place, each with its reason.

Lengths in voxels (``*_vox``) are relative to the model: the lexer never depends
on the scale being right.  Lengths in millimetres (``*_mm``) apply after scale
inference.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    # A furniture model over a million faces is a scan or a CAD export with
    # fasteners modelled; it costs minutes and gigabytes for nothing.
    max_faces: int = 2_000_000
    # 64 M voxels = 64 MB of occupancy plus integral images (int32, 4x):
    # the resolution is coarsened, with a warning, above this.
    max_voxels: int = 24_000_000
    # subgraph-matching steps of one parse (all grammars and tiers) before the parser
    # gives up: it cannot hang, and where it stops never depends on the machine.  Every
    # shared model parses with 20k; 60k take about 2 CPU seconds on the largest graphs
    parse_steps: int = 60_000
    # CPU seconds after which a parse stops whatever its steps: a safety net only,
    # for steps far dearer than those measured
    parse_safety_s: float = 20.0
    # seconds of packingsolver search per sheet group (deterministic mode ignores it)
    nest_time_limit_s: float = 30.0


@dataclass(frozen=True)
class VoxelDefaults:
    # longest extent in voxels: 1 voxel ~ 0.6% of the model.  A 2 m bookcase
    # gets ~12.5 mm voxels: an 18 mm panel is one or two voxels, a 3 mm back one.
    resolution: int = 160
    min_resolution: int = 24
    max_resolution: int = 600


@dataclass(frozen=True)
class LexDefaults:
    # seed (minimum shape) of a panel, in voxels across its plane
    seed_panel_vox: int = 3
    # a layer joins a growing box while at least this share of it is filled
    layer_fill: float = 0.6
    # a box stops growing when more than this share of it would be empty
    max_empty: float = 0.25
    # the share of a primitive's voxels that must be new (not claimed by an
    # earlier primitive) for it to be kept
    min_new_share: float = 0.3
    # a seed spans, across its thin axes, the layers holding at least this share of its
    # fullest layer: corner voxels where a plinth meets a bottom are not the bottom
    seed_layer_share: float = 0.05
    # primitives under this many voxels are left to handles
    min_voxels: int = 6


@dataclass(frozen=True)
class Tolerances:
    # contact: primitives touch if their boxes are within this gap
    contact_gap_vox: int = 1
    # assembled kit: no gap or overlap above this at any joint
    joint_mm: float = 0.1
    # blind holes stop this short of the opposite face
    blind_hole_wall_mm: float = 2.0


# a box mostly air (a sparse block around bent or scattered pieces, a lattice brace round
# the legs) holds nothing: no piece inside it is its material
HOLDER_FILL = 0.5

LIMITS = Limits()
VOXELS = VoxelDefaults()
LEX = LexDefaults()
# a box its piece fills less than this is loose: a stick grown round what it borrowed, a
# board with a frame drawn into it (no box grows past this share empty)
LOOSE_FILL = 1.0 - LEX.max_empty
TOL = Tolerances()
