"""The fidelity measure (kit-format.md, "How faithful a kit is") and part matching by IoU.

The measure must be able to fail: a kit that is shifted, or that misses a part,
scores below 0.9 against the mesh it came from.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
import trimesh

from flatpack.fidelity import (
    SurfaceIndex,
    box_iou,
    fidelity,
    group_boxes,
    kit_part_boxes,
    part_recall_precision,
    point_triangle_distance,
    primitive_coverage,
)
from flatpack.samplekit import sample_kit


@pytest.fixture(scope="module")
def kit() -> dict:
    return sample_kit().to_json()


def _part_mesh(part: dict) -> trimesh.Trimesh:
    L, W, T = part["size_mm"]
    if part.get("shape") == "cylinder":
        m = trimesh.creation.cylinder(radius=L / 2, height=T, sections=64)
        m.apply_translation((L / 2, W / 2, T / 2))
    else:
        m = trimesh.creation.box(extents=(L, W, T))
        m.apply_translation((L / 2, W / 2, T / 2))
    m.apply_transform(np.asarray(part["transform"], dtype=float))
    return m


def _kit_mesh(kit: dict, skip=()) -> trimesh.Trimesh:
    """A closed mesh made of the kit's own part solids (in the kit frame)."""
    return trimesh.util.concatenate([_part_mesh(p) for p in kit["parts"]
                                     if p["id"] not in skip])


def _largest_part(kit: dict) -> dict:
    return max(kit["parts"], key=lambda p: float(np.prod(p["size_mm"])))


def test_kit_against_its_own_boxes_is_faithful(kit):
    mesh = _kit_mesh(kit)
    t0 = time.perf_counter()
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit)
    assert time.perf_counter() - t0 < 5.0  # < 1 s on a quiet machine
    assert r["coverage"] >= 0.99
    assert r["precision"] >= 0.99
    assert r["faithful_surface"]
    # t = max(10 mm, 1% of the diagonal of 600 x 300(+) x 900 mm)
    size = np.array(kit["summary"]["size_mm"])
    assert r["tolerance_mm"] == pytest.approx(max(10.0, 0.01 * np.linalg.norm(size)), rel=1e-6)
    assert {p["id"] for p in r["parts"]} == {p["id"] for p in kit["parts"]}


def test_model_to_kit_is_applied(kit):
    """The same mesh given in metres, Y up, with model_to_kit undoing that, is faithful."""
    mesh = _kit_mesh(kit)
    m = np.eye(4)  # kit = m @ file: file x = kit x / 1000, file y = kit z, file z = -kit y
    m[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]) * 1000.0
    m[:3, 3] = (5.0, -3.0, 0.0)
    file_v = (mesh.vertices - m[:3, 3]) @ np.linalg.inv(m[:3, :3]).T
    r = fidelity(file_v, mesh.faces, m, kit)
    assert r["coverage"] >= 0.99 and r["precision"] >= 0.99
    assert fidelity(file_v, mesh.faces, np.eye(4), kit)["coverage"] < 0.1


def test_shifted_kit_fails(kit):
    mesh = _kit_mesh(kit)
    shift = np.eye(4)
    shift[:3, 3] = 0.1 * np.array(kit["summary"]["size_mm"])  # 10% of its size
    r = fidelity(mesh.vertices, mesh.faces, shift, kit)
    assert r["coverage"] < 0.9
    assert r["precision"] < 0.9
    assert not r["faithful_surface"]


def test_kit_missing_its_largest_part_fails(kit):
    mesh = _kit_mesh(kit)
    largest = _largest_part(kit)
    smaller = copy.deepcopy(kit)
    smaller["parts"] = [p for p in kit["parts"] if p["id"] != largest["id"]]
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), smaller)
    assert r["coverage"] < 0.9  # the input's door is not covered
    assert r["precision"] >= 0.99  # what is there is right


def test_kit_with_a_part_the_model_lacks_fails_precision(kit):
    largest = _largest_part(kit)
    mesh = _kit_mesh(kit, skip=(largest["id"],))
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit)
    assert r["precision"] < 0.9
    assert r["coverage"] >= 0.99
    # ... unless the kit says the part is one it completed (not in the model)
    done = copy.deepcopy(kit)
    for p in done["parts"]:
        if p["id"] == largest["id"]:
            p["completed"] = True
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), done)
    assert r["precision"] >= 0.99


def test_surface_only_panels_are_faithful(kit):
    """An input with one sheet of triangles per panel (zero thickness), at mid-thickness."""
    pieces = []
    for p in kit["parts"]:
        L, W, T = p["size_mm"]
        if p["supply"] != "sheet":
            pieces.append(_part_mesh(p))
            continue
        quad = trimesh.Trimesh(vertices=[[0, 0, T / 2], [L, 0, T / 2], [L, W, T / 2],
                                         [0, W, T / 2]], faces=[[0, 1, 2], [0, 2, 3]])
        quad.apply_transform(np.asarray(p["transform"], dtype=float))
        pieces.append(quad)
    mesh = trimesh.util.concatenate(pieces)
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit)
    assert r["coverage"] >= 0.99
    assert r["precision"] >= 0.95
    # the T/2 + 2 mm rule is what makes a thick panel match a sheet: a 60 mm "panel" at
    # mid-thickness lies 30 mm from either face, beyond t = 11.3 mm but within 32 mm
    slab = {"parts": [{"id": "P1", "shape": "panel", "size_mm": [1000.0, 500.0, 60.0],
                       "transform": np.eye(4).tolist(), "completed": False}]}
    sheet = trimesh.Trimesh(vertices=[[0, 0, 30], [1000, 0, 30], [1000, 500, 30],
                                      [0, 500, 30]], faces=[[0, 1, 2], [0, 2, 3]])
    r = fidelity(sheet.vertices, sheet.faces, np.eye(4), slab)
    assert r["coverage"] == 1.0
    assert r["parts"][0]["tolerance_mm"] == pytest.approx(32.0)


def test_cylinders_are_measured_as_cylinders():
    part = {"id": "P1", "shape": "cylinder", "size_mm": [300.0, 300.0, 700.0],
            "transform": np.eye(4).tolist(), "completed": False}
    kit = {"parts": [part]}
    mesh = _part_mesh(part)
    r = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit)
    assert r["coverage"] >= 0.99 and r["precision"] >= 0.99
    # the box of that cylinder has edges 62 mm from the round surface (a shape that is
    # neither a cylinder nor a panel is measured as its box with the plain t)
    box = {"parts": [dict(part, shape="block")]}
    assert fidelity(mesh.vertices, mesh.faces, np.eye(4), box)["precision"] < 0.95


def test_fixed_seed_gives_the_same_numbers(kit):
    mesh = _kit_mesh(kit, skip=(_largest_part(kit)["id"],))
    a = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit, samples=4000, seed=3)
    b = fidelity(mesh.vertices, mesh.faces, np.eye(4), kit, samples=4000, seed=3)
    assert a == b


def test_point_triangle_distance_is_exact():
    rng = np.random.default_rng(0)
    tri = rng.normal(size=(400, 3, 3))
    p = rng.normal(size=(400, 3)) * 2
    d = point_triangle_distance(p, tri)
    u = np.linspace(0, 1, 120)
    uu, vv = np.meshgrid(u, u)
    keep = uu + vv <= 1
    uu, vv = uu[keep], vv[keep]
    for i in range(0, 400, 20):
        a, b, c = tri[i]
        dense = a + uu[:, None] * (b - a) + vv[:, None] * (c - a)
        brute = np.linalg.norm(dense - p[i], axis=1).min()
        assert d[i] <= brute + 1e-9
        assert brute - d[i] < 0.05
    # degenerate triangles: a segment, a point
    tri = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 0, 0]] * 3], dtype=float)
    assert point_triangle_distance(np.array([[1.0, 1, 0], [0, 0, 3]]), tri) == \
        pytest.approx([1.0, 3.0])


def test_surface_index_matches_brute_force():
    """Long slivers and big faces: the index answers exactly what brute force answers."""
    rng = np.random.default_rng(1)
    slivers = np.stack([np.zeros((50, 3)), np.tile([1500.0, 0, 0], (50, 1)),
                        np.column_stack([np.full(50, 1500.0), rng.uniform(1, 5, 50),
                                         rng.uniform(-200, 200, 50)])], axis=1)
    big = rng.uniform(-800, 800, size=(30, 3, 3))
    tris = np.concatenate([slivers, big])
    pts = rng.uniform(-900, 1600, size=(1500, 3))
    radius = rng.uniform(5, 60, size=1500)
    brute = np.array([point_triangle_distance(np.repeat(q[None], len(tris), 0), tris).min()
                      for q in pts])
    index = SurfaceIndex(tris, max_edge_mm=40.0, max_pieces=5000)
    assert np.array_equal(index.within(pts, radius), brute <= radius)


def test_primitive_coverage():
    mesh = trimesh.creation.box(extents=(800, 400, 18))
    mesh.apply_translation((0, 0, 9))
    whole = [((-400, -200, 0), (400, 200, 18))]
    assert primitive_coverage(mesh.vertices, mesh.faces, whole)["coverage"] == 1.0
    half = [((-400, -200, 0), (0, 200, 18))]
    assert primitive_coverage(mesh.vertices, mesh.faces, half)["coverage"] == \
        pytest.approx(0.5, abs=0.05)
    assert primitive_coverage(mesh.vertices, mesh.faces, [])["coverage"] == 0.0


# ---------------------------------------------------------------- IoU matching

def _box(lo, hi):
    return (np.array(lo, dtype=float), np.array(hi, dtype=float))


def test_box_iou():
    a = np.array([[[0, 0, 0], [2, 2, 2]]], dtype=float)
    b = np.array([[[1, 0, 0], [3, 2, 2]], [[5, 5, 5], [6, 6, 6]], [[0, 0, 0], [2, 2, 2]]],
                 dtype=float)
    assert box_iou(a, b)[0] == pytest.approx([1 / 3, 0.0, 1.0])


def test_identical_parts_match_one_to_one(kit):
    boxes = kit_part_boxes(kit)
    r = part_recall_precision(boxes, boxes[::-1], 1000.0)
    assert r["recall"] == 1.0 and r["precision"] == 1.0
    assert r["matched"] == len(boxes)
    n = len(boxes)
    assert sorted((i, j) for i, j, _ in r["pairs"]) == [(i, n - 1 - i) for i in range(n)]


def test_thin_sides_are_padded():
    """A 3 mm back read as an 18 mm panel 5 mm further back still matches."""
    true = [_box((0, 0, 0), (800, 3, 2000))]
    found = [_box((0, 5, 0), (800, 23, 2000))]
    assert part_recall_precision(true, found, 1.0)["matched"] == 0  # no padding: no overlap
    r = part_recall_precision(true, found, 2000.0)  # pad to 40 mm
    assert r["matched"] == 1 and r["pad_mm"] == pytest.approx(40.0)


def test_one_found_box_cannot_match_two_true_parts():
    true = [_box((0, 0, 0), (100, 100, 18)), _box((0, 0, 18), (100, 100, 36))]
    found = [_box((0, 0, 0), (100, 100, 36))]  # the two read as one
    r = part_recall_precision(true, found, 100.0)
    assert r["matched"] == 1
    assert r["recall"] == 0.5 and r["precision"] == 1.0


def test_hungarian_beats_greedy():
    # greedy on the best IoU pairs t0-f0 (0.82) and leaves t1-f1 (0.33): one match;
    # the one-to-one assignment pairs t0-f1 and t1-f0 (0.67 each): two matches
    true = [_box((0, 0, 0), (10, 10, 10)), _box((3, 0, 0), (13, 10, 10))]
    found = [_box((1, 0, 0), (11, 10, 10)), _box((-2, 0, 0), (8, 10, 10))]
    iou = box_iou(np.array(true), np.array(found))
    assert iou[0, 0] > iou[0, 1] >= 0.5 > iou[1, 1]
    r = part_recall_precision(true, found, 10.0)
    assert r["matched"] == 2
    assert sorted((i, j) for i, j, _ in r["pairs"]) == [(0, 1), (1, 0)]


def test_far_and_empty():
    assert part_recall_precision([_box((0, 0, 0), (1, 1, 1))],
                                 [_box((5, 5, 5), (6, 6, 6))], 10.0)["matched"] == 0
    r = part_recall_precision([], [_box((0, 0, 0), (1, 1, 1))], 10.0)
    assert r["recall"] == 0.0 and r["precision"] == 0.0 and r["true"] == 0


def test_group_boxes_follow_model_to_kit():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 6]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    m = np.diag([10.0, 10.0, 10.0, 1.0])
    boxes = group_boxes(v, f, np.array([0, 1]), m)
    assert np.allclose(boxes[0][0], [0, 0, 0]) and np.allclose(boxes[0][1], [10, 10, 0])
    assert np.allclose(boxes[1][0], [50, 50, 50]) and np.allclose(boxes[1][1], [60, 60, 60])
