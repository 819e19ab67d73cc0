"""Parametric solids and STEP files: the holes are really there, and FreeCAD reads them back.

Pure-Python tests check ``build.part_solid`` against the part's spec (volume,
bounding box, one cylindrical face per hole, refused breakthroughs); the
FreeCAD tests export ``sample_kit()`` and read it back with ``freecadcmd``
running ``freecad_probe.py`` (FreeCAD's own Python, inputs through a JSON file).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flatpack import build
from flatpack.constants import Tolerances
from flatpack.errors import FabricationError
from flatpack.kitmodel import Hole, Kit, Part, translation
from flatpack.outdir import OutDir
from flatpack.samplekit import sample_kit

FREECAD = shutil.which("freecadcmd")
PROBE = Path(__file__).with_name("freecad_probe.py")
freecad = pytest.mark.freecad
needs_freecad = pytest.mark.skipif(
    FREECAD is None, reason="freecadcmd is not on PATH: install FreeCAD (0.20+) to check that "
                            "the STEP files open in FreeCAD")


# ---------------------------------------------------------------- helpers


def make_part(shape="panel", size=(400.0, 200.0, 18.0), holes=(), outline=(), label="X1-test",
              transform=None) -> Part:
    return Part(id="P90", label=label, role="v", name="test", shape=shape, supply="sheet",
                size_mm=size, cut_size_mm=size, material="particleboard-white-18",
                thickness_mm=size[2], transform=transform or translation(0, 0, 0),
                holes=tuple(holes), outline=tuple(outline))


def top_hole(x, y, depth, d=8.0, T=18.0, through=False, kind="drill") -> Hole:
    return Hole("top", (x, y, T), (0.0, 0.0, -1.0), d, depth, "C90", through=through, kind=kind)


def base_volume(part: Part) -> float:
    L, W, T = part.size_mm
    if part.shape == "cylinder":
        return math.pi * (L / 2) ** 2 * T
    if part.shape == "profile":
        x, y = np.asarray(part.outline, dtype=float).T
        return abs(0.5 * (x @ np.roll(y, -1) - y @ np.roll(x, -1))) * T
    return L * W * T


def hole_volume(part: Part, hole: Hole) -> float:
    depth = hole.depth_mm
    if hole.through:  # the material along the axis
        axis = np.asarray(hole.axis, dtype=float)
        depth = build._exit_distance(part, np.asarray(hole.position_mm, dtype=float),
                                     axis / np.linalg.norm(axis))
    return math.pi * (hole.diameter_mm / 2) ** 2 * depth


def spec_volume(part: Part) -> float:
    """The analytic volume from the spec: the body less every hole (overlaps ignored)."""
    return base_volume(part) - sum(hole_volume(part, h) for h in part.holes)


def union_of_holes(part: Part) -> float:
    """Volume of the union of the holes inside the part, by inclusion-exclusion of pairs
    (no three holes of the sample kit meet): what the cut must remove, exactly."""
    base = build._base(part)
    tools = build.hole_tools(part)
    total = sum(hole_volume(part, h) for h in part.holes)
    boxes = [bbox(t) for t in tools]
    for i in range(len(tools)):
        for j in range(i + 1, len(tools)):
            a, b = boxes[i], boxes[j]
            if np.any(a[:3] > b[3:]) or np.any(b[:3] > a[3:]):
                continue
            total -= (base & tools[i] & tools[j]).volume
    return total


def cylindrical_faces(shape) -> int:
    from build123d import GeomType
    return sum(1 for f in shape.faces() if f.geom_type == GeomType.CYLINDER)


def bbox(shape):
    b = shape.bounding_box()
    return np.array([b.min.X, b.min.Y, b.min.Z, b.max.X, b.max.Y, b.max.Z])


# ---------------------------------------------------------------- pure Python


def test_importing_build_is_cheap():
    code = ("import sys, flatpack.build, flatpack.export_step; "
            "sys.exit(1 if 'build123d' in sys.modules or 'OCP' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("pid", [p.id for p in sample_kit().parts])
def test_sample_part_solids_match_their_spec(pid):
    part = sample_kit().part(pid)
    solid = build.part_solid(part)
    L, W, T = part.size_mm
    assert len(solid.solids()) == 1 and solid.is_valid
    assert solid.label == part.label
    assert np.allclose(bbox(solid), [0, 0, 0, L, W, T], atol=0.01)
    assert cylindrical_faces(solid) == len(part.holes)
    assert solid.volume == pytest.approx(spec_volume(part), rel=0.01)
    # the strong form: the cut removed exactly the union of the holes
    removed = base_volume(part) - solid.volume
    assert removed == pytest.approx(union_of_holes(part), rel=1e-5, abs=1e-3)


def test_sample_blind_holes_keep_the_wall_joints_promise():
    wall = Tolerances().blind_hole_wall_mm
    for part in sample_kit().parts:
        for hole in part.holes:
            assert build.hole_wall_mm(part, hole) >= wall - 1e-9, (part.label, hole)


def test_placed_solids_land_on_the_part_boxes_with_topology_of_their_own():
    kit = sample_kit()
    placed = [build.placed_solid(p) for p in kit.parts]
    for part, solid in zip(kit.parts, placed, strict=True):
        lo, hi = part.box_kit()
        assert np.allclose(bbox(solid), [*lo, *hi], atol=0.01), part.label
        assert solid.label == part.label
        assert solid.volume == pytest.approx(build.part_solid(part).volume, rel=1e-9)
    legs = [s for p, s in zip(kit.parts, placed, strict=True) if p.role == "leg"]
    assert len(legs) == 4
    for i in range(4):
        for j in range(i + 1, 4):
            assert not legs[i].wrapped.IsPartner(legs[j].wrapped)


def test_identical_parts_are_built_once():
    build.clear_cache()
    legs = [p for p in sample_kit().parts if p.role == "leg"]
    solids = [build.part_solid(p) for p in legs]
    info = build._solid_for.cache_info()
    assert (info.misses, info.hits) == (1, 3)
    assert [s.label for s in solids] == [p.label for p in legs]


def test_through_hole_and_hole_kinds():
    holes = [top_hole(50, 50, 18.0, through=True), top_hole(150, 100, 13.0, d=35.0, kind="cup"),
             top_hole(300, 100, 12.5, d=15.0, kind="housing"),
             Hole("left", (0.0, 100.0, 9.0), (1.0, 0.0, 0.0), 8.0, 30.0, "C91")]
    part = make_part(holes=holes)
    solid = build.part_solid(part)
    assert cylindrical_faces(solid) == 4
    expected = 400 * 200 * 18 - math.pi * (16 * 18 + 17.5 ** 2 * 13 + 7.5 ** 2 * 12.5 + 16 * 30)
    assert solid.volume == pytest.approx(expected, rel=1e-9)
    assert build.hole_wall_mm(part, holes[0]) == 0.0
    assert build.hole_wall_mm(part, holes[3]) == pytest.approx(370.0)


def test_cylinder_part():
    D, length = 40.0, 300.0
    holes = [Hole("top", (20.0, 20.0, length), (0, 0, -1), 7.0, 30.0, "C92"),
             Hole("front", (20.0, 0.0, 100.0), (0, 1, 0), 5.0, 25.0, "C93")]
    part = make_part("cylinder", (D, D, length), holes)
    solid = build.part_solid(part)
    assert np.allclose(bbox(solid), [0, 0, 0, D, D, length], atol=0.01)
    assert cylindrical_faces(solid) == 1 + len(holes)
    assert solid.volume == pytest.approx(spec_volume(part), rel=1e-3)
    assert build.hole_wall_mm(part, holes[1]) == pytest.approx(15.0)
    with pytest.raises(ValueError, match="breaks through"):  # radially: D = 40 mm of material
        build.part_solid(make_part("cylinder", (D, D, length),
                                   [dataclasses.replace(holes[1], depth_mm=40.0)]))
    with pytest.raises(ValueError, match="outside the top disc"):
        build.part_solid(make_part("cylinder", (D, D, length),
                                   [dataclasses.replace(holes[0], position_mm=(2.0, 2.0, length))]))
    with pytest.raises(ValueError, match=r"\[D, D, length\]"):
        build.part_solid(make_part("cylinder", (40.0, 30.0, length)))


def test_profile_part():
    outline = ((0, 0), (300, 0), (300, 100), (100, 100), (100, 250), (0, 250))  # an L
    holes = [top_hole(50, 200, 10.0), Hole("right", (300.0, 50.0, 9.0), (-1, 0, 0), 8.0, 40.0,
                                            "C94")]
    part = make_part("profile", (300.0, 250.0, 18.0), holes, outline=outline)
    solid = build.part_solid(part)
    assert np.allclose(bbox(solid), [0, 0, 0, 300, 250, 18], atol=0.01)
    assert cylindrical_faces(solid) == 2
    assert solid.volume == pytest.approx(spec_volume(part), rel=1e-9)
    # from the inner corner's edge (x = 100, y in 100..250) to the far edge x = 0: 100 mm
    edge = Hole("right", (100.0, 200.0, 9.0), (-1, 0, 0), 8.0, 100.0, "C95")
    with pytest.raises(ValueError, match="breaks through"):
        build.part_solid(dataclasses.replace(part, holes=(edge,)))
    assert build.hole_wall_mm(part, dataclasses.replace(edge, depth_mm=60.0)) == \
        pytest.approx(40.0)


@pytest.mark.parametrize("hole, message", [
    (top_hole(100, 100, 18.0), "breaks through"),
    (top_hole(100, 100, 17.995), "breaks through"),
    (Hole("left", (0.0, 100.0, 9.0), (1, 0, 0), 8.0, 400.0, "C96"), "breaks through"),
    (top_hole(100, 100, 10.0, T=17.0), "not on the top face"),
    (Hole("top", (100.0, 100.0, 18.0), (0, 0, 1), 8.0, 10.0, "C97"), "does not point into"),
    (top_hole(500, 100, 10.0), "outside the part"),
    (top_hole(100, 100, 10.0, kind="pocket"), "unknown kind"),
])
def test_bad_holes_are_refused(hole, message):
    """Blind holes that would break through the far face (or are off their face) raise
    GeometryError: a ValueError and a FabricationError (exit 5) naming part and connector."""
    with pytest.raises(build.GeometryError, match=message) as err:
        build.part_solid(make_part(holes=[hole]))
    assert isinstance(err.value, ValueError) and isinstance(err.value, FabricationError)
    assert "X1-test" in str(err.value) and "C9" in str(err.value)


def test_a_blind_hole_may_leave_a_thin_wall():
    solid = build.part_solid(make_part(holes=[top_hole(100, 100, 17.9)]))
    assert cylindrical_faces(solid) == 1


def test_non_rigid_transform_is_refused():
    m = np.eye(4)
    m[0, 0] = 2.0
    part = make_part(transform=tuple(tuple(r) for r in m))
    with pytest.raises(build.GeometryError, match="not rigid"):
        build.placed_solid(part)


# ---------------------------------------------------------------- STEP files


def big_kit(copies: int = 3) -> Kit:
    """~30 parts and ~360 holes: the sample cabinet three times, each copy's holes shifted
    (so the cache cannot share them) and its sides drilled with two System-32 rows."""
    base = sample_kit()
    parts = []
    for i in range(copies):
        for p in base.parts:
            holes = [dataclasses.replace(h, position_mm=(h.position_mm[0], h.position_mm[1] + i,
                                                         h.position_mm[2]))
                     for h in p.holes]
            if p.role == "v":
                holes += [Hole("bottom", (150.0 + 32 * k, y, 0.0), (0, 0, 1), 5.0, 10.0, "C99")
                          for y in (100.0, 200.0) for k in range(16)]
            m = p.matrix
            m[0, 3] += 700.0 * i
            parts.append(dataclasses.replace(p, id=f"{p.id}{i}", label=f"{p.label}-{i}",
                                             holes=tuple(holes),
                                             transform=tuple(tuple(r) for r in m)))
    return dataclasses.replace(base, name="big-kit", parts=tuple(parts))


def export_kit(kit: Kit, target: Path) -> dict:
    from flatpack import export_step
    with OutDir(target) as od:
        stats = export_step.export(kit, od)
    return stats


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    build.clear_cache()
    out = tmp_path_factory.mktemp("step") / "kit"
    stats = export_kit(sample_kit(), out)
    return out, stats


def step_products(path: Path) -> list[str]:
    return re.findall(r"PRODUCT\('([^']*)'", path.read_text(encoding="latin-1"))


def test_export_writes_every_file(exported):
    out, stats = exported
    kit = sample_kit()
    assert stats["files"] == 1 + len(kit.parts) and stats["parts"] == len(kit.parts)
    assert stats["holes"] == sum(len(p.holes) for p in kit.parts)
    assert set(stats["timings_s"]) == {"build", "assembly", "parts"}
    text = (out / "assembly.step").read_text(encoding="latin-1")
    assert "AUTOMOTIVE_DESIGN" in text  # AP214
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    assert sorted(step_products(out / "assembly.step")) == sorted(
        [kit.name] + [p.label for p in kit.parts])
    for p in kit.parts:
        assert step_products(out / "parts" / f"{p.label}.step") == [p.label]


def test_assembly_is_coloured_by_material(exported):
    out, _ = exported
    kit = sample_kit()
    text = (out / "assembly.step").read_text(encoding="latin-1")
    found = {tuple(round(float(v), 3) for v in m)
             for m in re.findall(r"COLOUR_RGB\('[^']*',([\d.]+),([\d.]+),([\d.]+)\)", text)}
    for material in {p.material for p in kit.parts}:
        hexc = kit.materials[material]["colour"]
        rgb = tuple(round(int(hexc[k:k + 2], 16) / 255, 3) for k in (1, 3, 5))
        assert rgb in found, (material, hexc)


def test_big_kit_exports_in_seconds(tmp_path):
    kit = big_kit()
    assert len(kit.parts) >= 30 and sum(len(p.holes) for p in kit.parts) >= 300
    build.clear_cache()
    t = time.perf_counter()
    stats = export_kit(kit, tmp_path / "big")
    seconds = time.perf_counter() - t
    print(f"\nbig kit: {stats['parts']} parts, {stats['holes']} holes, {seconds:.2f} s "
          f"{stats['timings_s']}")
    assert len(step_products(tmp_path / "big" / "assembly.step")) == 1 + len(kit.parts)
    assert seconds < 30.0  # a few seconds on 2 cores; generous for a loaded machine


# ---------------------------------------------------------------- FreeCAD


def run_probe(files: list[Path], tmp: Path) -> dict:
    request = tmp / "probe-request.json"
    result = tmp / "probe-result.json"
    request.write_text(json.dumps({"files": [str(f) for f in files], "out": str(result)}))
    env = dict(os.environ, FLATPACK_PROBE_IN=str(request))
    proc = subprocess.run([FREECAD, str(PROBE)], env=env, capture_output=True, text=True,
                          timeout=300, cwd=tmp)
    if not result.exists():
        tail = (proc.stdout + proc.stderr)[-2000:]
        pytest.fail(f"freecadcmd exited {proc.returncode} without a result:\n{tail}")
    return json.loads(result.read_text())["files"]


@pytest.fixture(scope="module")
def probed(exported, tmp_path_factory):
    if FREECAD is None:
        pytest.skip("freecadcmd is not on PATH")
    out, _ = exported
    kit = sample_kit()
    files = [out / "assembly.step"] + [out / "parts" / f"{p.label}.step" for p in kit.parts]
    report = run_probe(files, tmp_path_factory.mktemp("probe"))
    for f, r in report.items():
        assert r["ok"], f"{f}: {r['error']}"
    return out, report


@freecad
@needs_freecad
def test_freecad_opens_the_assembly(probed):
    out, report = probed
    kit = sample_kit()
    r = report[str(out / "assembly.step")]
    assert r["valid"]
    assert r["solids"] == len(kit.parts)
    assert sorted(o["label"] for o in r["objects"]) == sorted(p.label for p in kit.parts)
    by_label = {o["label"]: o for o in r["objects"]}
    for part in kit.parts:
        o = by_label[part.label]
        assert o["solids"] == 1 and o["valid"]
        assert o["volume"] == pytest.approx(spec_volume(part), rel=0.01)
        # and exactly the solid we built, holes and all
        assert o["volume"] == pytest.approx(build.part_solid(part).volume, rel=1e-6)
        assert base_volume(part) - o["volume"] == pytest.approx(union_of_holes(part), rel=1e-4)
        lo, hi = part.box_kit()
        assert np.allclose(o["bbox"], [*lo, *hi], atol=0.01), part.label
    assert r["shape"]["volume"] == pytest.approx(sum(o["volume"] for o in r["objects"]))


@freecad
@needs_freecad
def test_freecad_opens_each_part_in_its_frame(probed):
    out, report = probed
    for part in sample_kit().parts:
        r = report[str(out / "parts" / f"{part.label}.step")]
        assert r["valid"] and r["solids"] == 1
        assert [o["label"] for o in r["objects"]] == [part.label]
        L, W, T = part.size_mm
        assert np.allclose(r["shape"]["bbox"], [0, 0, 0, L, W, T], atol=0.01), part.label
        assert r["shape"]["volume"] == pytest.approx(spec_volume(part), rel=0.01)
