"""Boxes for tests: primitive graphs straight from boxes (in voxels), for grammar and parser
tests, and closed box meshes (in model units) for the loader and voxelizer tests."""

from __future__ import annotations

import numpy as np

from flatpack.contacts import contact_pairs
from flatpack.records import (
    ContactGraphs,
    Primitive,
    PrimitiveGraph,
    Primitives,
    VoxelGrid,
    frozen_array,
)


def graph_from_boxes(boxes, pitch_mm: float = 10.0, margin: int = 1) -> ContactGraphs:
    """boxes: list of (kind, lo, hi) in voxels; ids are 1, 2, ... in order."""
    hi_all = np.max([hi for _, _, hi in boxes], axis=0) + 2 * margin
    filled = np.zeros(tuple(int(x) for x in hi_all), dtype=bool)
    items = []
    for pid, (kind, lo, hi) in enumerate(boxes, start=1):
        lo = tuple(int(v) + margin for v in lo)
        hi = tuple(int(v) + margin for v in hi)
        filled[tuple(slice(a, b) for a, b in zip(lo, hi))] = True
        axis = int(np.argmin(np.subtract(hi, lo))) if kind in ("h", "v", "f") else 2
        items.append(Primitive(id=pid, kind=kind, lo=lo, hi=hi,
                               voxels=int(np.prod(np.subtract(hi, lo))), axis=axis))
    grid = VoxelGrid(filled=frozen_array(filled), surface=frozen_array(filled),
                     origin_mm=frozen_array(np.zeros(3)), pitch_mm=pitch_mm)
    prims = Primitives(grid=grid, items=tuple(items), handle_voxels=0,
                       filled_voxels=int(filled.sum()))
    graph = PrimitiveGraph(primitives=prims, contacts=tuple(contact_pairs(prims)))
    return ContactGraphs(graphs=(graph,))


# Figure 5 of the paper, in the x-z plane (y is a shallow depth): a carcass with a
# vertical divider, one shelf in each compartment at different heights, and one
# wheel under the bottom; its mirror twin is missing.
FIGURE5 = [
    ("h", (0, 0, 4), (40, 6, 6)),      # 1 hb
    ("h", (0, 0, 42), (40, 6, 44)),    # 2 ht
    ("v", (0, 0, 4), (2, 6, 44)),      # 3 v left
    ("v", (38, 0, 4), (40, 6, 44)),    # 4 v right
    ("v", (19, 0, 6), (21, 6, 42)),    # 5 divider
    ("h", (2, 0, 20), (19, 6, 22)),    # 6 ha left
    ("h", (21, 0, 26), (38, 6, 28)),   # 7 ha right
    ("wheel", (3, 0, 0), (7, 6, 4)),   # 8 wheel (left)
]


def box_mesh(lo, hi):
    """A closed axis-aligned box: 8 vertices, 12 outward triangles."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return v, f


def side_table_boxes(W: float = 500.0, T: float = 25.0, H: float = 600.0,
                     L: float = 40.0, side_aprons: bool = True, D: float | None = None,
                     front_gap: float = 5.0) -> list:
    """A side table W x D (square unless D is given; mm, Z up, front -y): a top
    overhanging its aprons by 20 mm all round, four L x L legs, a back apron and
    (``side_aprons``) two 20 mm side aprons flush with the legs' outer faces, all 100 mm
    tall, and a drawer front between the front legs (no box drawn, ``front_gap`` above the
    aprons' lower edges) with a knob 25 mm proud."""
    D = W if D is None else D
    a, b, c, d = -W / 2 + 20, W / 2 - 20, -D / 2 + 20, D / 2 - 20
    z0 = H - T - 100
    boxes = [((-W / 2, -D / 2, H - T), (W / 2, D / 2, H))]
    boxes += [((x, y, 0), (x + L, y + L, H - T)) for x in (a, b - L) for y in (c, d - L)]
    boxes += [((a + L, d - 20, z0), (b - L, d, H - T))]
    if side_aprons:
        boxes += [((a, c + L, z0), (a + 20, d - L, H - T)), ((b - 20, c + L, z0), (b, d - L, H - T))]
    boxes += [((a + L, c, z0 + front_gap), (b - L, c + 20, H - T - 3)),  # the drawer front
              ((-12, c - 25, z0 + 39), (12, c, z0 + 63))]  # its knob
    return boxes


def door_cabinet_boxes(W: float, D: float, H: float, z0: float = 0.0,
                       shelf: bool = True, T: float = 18.0) -> list:
    """A carcass W x D x H standing z0 up (mm, Z up, front -y): sides, bottom, top, a shelf
    at 290 mm (or not), a 3 mm back, one overlay door and a knob 25 mm proud near its
    right edge at mid-height of the shelf."""
    y0, y1 = -D / 2, D / 2
    boxes = [((-W / 2, y0, z0), (-W / 2 + T, y1, z0 + H)), ((W / 2 - T, y0, z0), (W / 2, y1, z0 + H)),
             ((-W / 2 + T, y0, z0), (W / 2 - T, y1, z0 + T)),
             ((-W / 2 + T, y0, z0 + H - T), (W / 2 - T, y1, z0 + H)),
             ((-W / 2, y1, z0), (W / 2, y1 + 3, z0 + H)),
             ((-W / 2, y0 - T, z0), (W / 2, y0, z0 + H)),
             ((228, y0 - T - 25, z0 + 288), (252, y0 - T, z0 + 312))]
    if shelf:
        boxes.append(((-W / 2 + T, y0, z0 + 290), (W / 2 - T, y1, z0 + 308)))
    return boxes


def carcass_boxes(W: float, D: float, H: float, z0: float = 0.0, shelves=(), dividers=(),
                  T: float = 18.0) -> list:
    """A carcass W x D x H standing z0 up (mm, Z up, front -y): sides, top and bottom
    between them, a 3 mm back, shelves (heights above z0) across the whole inner width and
    dividers (x of their mid-planes) from the bottom to the top."""
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    boxes = [((x0, y0, z0), (x0 + T, y1, z0 + H)), ((x1 - T, y0, z0), (x1, y1, z0 + H)),
             ((x0 + T, y0, z0 + H - T), (x1 - T, y1, z0 + H)), ((x0 + T, y0, z0), (x1 - T, y1, z0 + T)),
             ((x0, y1, z0), (x1, y1 + 3, z0 + H))]
    boxes += [((x0 + T, y0, z0 + z), (x1 - T, y1, z0 + z + T)) for z in shelves]
    boxes += [((x - T / 2, y0, z0 + T), (x + T / 2, y1, z0 + H - T)) for x in dividers]
    return boxes
