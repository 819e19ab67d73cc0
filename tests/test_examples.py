"""The example models in examples/: reproducible, loadable, and their truth files consistent."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import trimesh

from conftest import EXAMPLES, example_generator

NAMES = ["alve", "billy", "cabinet-wheels", "table-4legs", "trestle-table", "desk-panels", "wardrobe",
         "desk-pedestal", "bookcase-niche", "room-divider", "desk-hutch", "desk-hutch-doors",
         "desk-pedestal-hutch", "desk-legs-pedestal"]
ROLES = {
    "cabinet": {"side": "v", "top": "ht", "bottom": "hb", "shelf": "ha", "fixed-shelf": "ha",
                "divider": "v",
                "back": "k", "door": "fdoor", "drawer": "fdrawer", "handle": "fhandle",
                "leg": "leg", "wheel": "wheel", "plinth": "plinth", "rail": "rail",
                "back-rail": "srail"},
    "table": {"tabletop": "top", "leg": "leg", "apron": "apron", "foot": "ph",
              "stretcher": "stretcher", "side": "vs", "modesty": "modesty", "shelf": "shelf",
              "case-side": "cw", "bottom": "shelf", "back": "hd", "drawer": "hf", "handle": "knob",
              "hutch-side": "hv", "hutch-top": "hh", "hutch-shelf": "ha", "hutch-divider": "hv",
              "hutch-back": "hd", "door": "hf"},
}
TOL_MM = 1e-3
CONTACT_MM = 0.1


def _cylinder_axis(ext) -> int:
    """A cylinder's axis: the extent unlike the other two (a wheel's width, a rail's length)."""
    return next(k for k in range(3) if np.isclose(*np.delete(np.asarray(ext, float), k)))


def _truth(name):
    return json.loads((EXAMPLES / f"{name}.parts.json").read_text())


def _boxes(truth):
    return [(np.array(p["min_mm"]), np.array(p["max_mm"])) for p in truth["parts"]]


def _overlaps(a, b):
    """Per-axis overlap of two boxes (negative: a gap)."""
    return np.minimum(a[1], b[1]) - np.maximum(a[0], b[0])


def _kit_vertices(name, truth):
    mesh = trimesh.load(EXAMPLES / f"{name}.obj", process=False)
    M = np.array(truth["model_to_kit"])
    return mesh.vertices @ M[:3, :3].T + M[:3, 3]


def test_generator_reproduces_committed_files(tmp_path):
    written = example_generator().write_all(tmp_path)
    expected = {f"{n}.obj" for n in NAMES} | {f"{n}.parts.json" for n in NAMES}
    assert {p.name for p in written} == expected
    for path in written:
        committed = EXAMPLES / path.name
        assert committed.exists(), f"{path.name} is not committed in examples/"
        assert path.read_bytes() == committed.read_bytes(), (
            f"examples/{path.name} differs from the generator's output; "
            "run .venv/bin/python examples/make_examples.py")


def test_generator_is_deterministic(tmp_path):
    gen = example_generator()
    a = [p.read_bytes() for p in gen.write_all(tmp_path / "a")]
    b = [p.read_bytes() for p in gen.write_all(tmp_path / "b")]
    assert a == b


@pytest.mark.parametrize("name", NAMES)
def test_obj_is_one_plain_mesh(name):
    path = EXAMPLES / f"{name}.obj"
    mesh = trimesh.load(path)
    assert isinstance(mesh, trimesh.Trimesh), type(mesh)
    assert len(mesh.faces) > 0
    assert np.isfinite(mesh.vertices).all()
    for line in path.read_text().splitlines():
        assert line.split(" ", 1)[0] in ("v", "f"), f"{name}.obj: unexpected line {line!r}"


@pytest.mark.parametrize("name", NAMES)
def test_truth_schema(name):
    t = _truth(name)
    assert t["name"] == name and t["units"] == "mm"
    assert t["object_type"] in ROLES
    roles = ROLES[t["object_type"]]
    for p in t["parts"]:
        assert roles[p["name"]] == p["role"], p
        ext = np.array(p["max_mm"]) - np.array(p["min_mm"])
        assert (ext >= 0).all(), p
        assert p["surface_only"] == (p["shape"] == "quad") == bool((ext == 0).any()), p
        if p["shape"] == "cylinder":
            axis = _cylinder_axis(ext)
            d = float(np.delete(ext, axis)[0])
            assert p["size_mm"] == pytest.approx([d, d, float(ext[axis])]), p
            if p["name"] == "wheel":
                assert 60 <= d <= 80, "wheels: radius 30-40 mm"
        else:
            assert p["size_mm"] == pytest.approx(sorted(ext.tolist(), reverse=True)), p
    # up and front agree with model_to_kit: the file's up goes to kit +Z, its front to kit -Y
    M = np.array(t["model_to_kit"])
    R = M[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    assert t["up"] in ("y", "z")

    def axis(s):
        v = np.zeros(3)
        v["xyz".index(s[-1])] = -1.0 if s.startswith("-") else 1.0
        return v

    assert np.allclose(R @ axis(t["up"]), [0, 0, 1])
    assert np.allclose(R @ axis(t["front"]), [0, -1, 0])


def test_conventions_vary():
    ups = [_truth(n)["up"] for n in NAMES]
    assert ups.count("y") >= 2 and ups.count("z") >= 2 and ups.count("y") + ups.count("z") == len(NAMES)
    assert len({_truth(n)["front"] for n in NAMES}) >= 3


@pytest.mark.parametrize("name", NAMES)
def test_truth_box_is_the_kit_frame_extent(name):
    t = _truth(name)
    W, D, H = t["size_mm"]
    boxes = _boxes(t)
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    expect_lo, expect_hi = np.array([-W / 2, -D / 2, 0.0]), np.array([W / 2, D / 2, H])
    assert np.allclose(lo, expect_lo, atol=TOL_MM) and np.allclose(hi, expect_hi, atol=TOL_MM)
    v = _kit_vertices(name, t)
    assert np.allclose(v.min(0), expect_lo, atol=TOL_MM), v.min(0)
    assert np.allclose(v.max(0), expect_hi, atol=TOL_MM), v.max(0)


@pytest.mark.parametrize("name", NAMES)
def test_every_truth_part_is_in_the_mesh(name):
    """Each part's corners (boxes, quads) or cap centres (cylinders) are mesh vertices."""
    t = _truth(name)
    v = _kit_vertices(name, t)
    tree_points = np.round(v, 3)
    have = {tuple(row) for row in tree_points.tolist()}
    for p in t["parts"]:
        lo, hi = np.array(p["min_mm"]), np.array(p["max_mm"])
        if p["shape"] == "cylinder":
            axis = _cylinder_axis(hi - lo)
            c = (lo + hi) / 2
            points = []
            for end in (lo[axis], hi[axis]):
                q = c.copy()
                q[axis] = end
                points.append(q)
        else:
            points = [np.where([i & 1, i & 2, i & 4], hi, lo) for i in range(8)]
        for q in points:
            assert tuple(np.round(q, 3).tolist()) in have, (p["label"], q)


@pytest.mark.parametrize("name", NAMES)
def test_parts_touch_but_do_not_interpenetrate(name):
    t = _truth(name)
    boxes = _boxes(t)
    labels = [p["label"] for p in t["parts"]]
    assert len(set(labels)) == len(labels)
    n = len(boxes)
    touching = {i: set() for i in range(n)}
    for i, j in itertools.combinations(range(n), 2):
        ov = _overlaps(boxes[i], boxes[j])
        assert not (ov > CONTACT_MM).all(), f"{labels[i]} and {labels[j]} interpenetrate: {ov}"
        if (ov >= -CONTACT_MM).all():
            touching[i].add(j)
            touching[j].add(i)
    # one connected assembly
    seen, todo = {0}, [0]
    while todo:
        for j in touching[todo.pop()] - seen:
            seen.add(j)
            todo.append(j)
    assert seen == set(range(n)), [labels[i] for i in sorted(set(range(n)) - seen)]
