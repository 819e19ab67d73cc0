"""Loading, orientation and scale, voxels, primitives, contacts: issue 2's invariants."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import trimesh

from boxes import door_cabinet_boxes, side_table_boxes
from conftest import EXAMPLES, SHARED, example_generator, manifest, needs_shared
from flatpack import catalog
from flatpack.mesh_io import load_mesh
from flatpack.orient import OrientOptions, orient, table_height
from flatpack.parse import TRIM as P_TRIM
from flatpack.pipeline import AnalysisOptions, analyse
from flatpack.records import MeshInput, PlacedMesh, VoxelGrid, frozen_array
from flatpack.voxelize import surface_voxels, voxelize


def _placed(mesh: trimesh.Trimesh) -> PlacedMesh:
    m = MeshInput(path="x", sha256="", file_format="obj",
                  vertices=frozen_array(np.asarray(mesh.vertices, float)),
                  faces=frozen_array(np.asarray(mesh.faces, np.int64)), units="mm")
    return PlacedMesh(source=m, vertices_mm=m.vertices, model_to_kit=np.eye(4),
                      scale_mm_per_unit=1.0, scale_source="units", units="mm", up="z",
                      up_inferred=False, front="-y", front_inferred=False)


@pytest.mark.parametrize("size", [(100.0, 60.0, 40.0), (37.0, 91.0, 13.0), (50.0, 50.0, 50.0)])
def test_closed_box_volume_within_one_voxel_layer(size):
    box = trimesh.creation.box(extents=size)
    box.apply_translation(np.array(size) / 2 + 3.3)
    g = voxelize(_placed(box), pitch_mm=2.0)
    vol = np.asarray(g.filled).sum() * 8.0
    area = 2 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
    assert abs(vol - np.prod(size)) <= area * 2.0  # one voxel layer over the surface


def test_single_face_panel_is_one_voxel_thick():
    quad = trimesh.Trimesh([[0, 0, 5.3], [100, 0, 5.3], [100, 60, 5.3], [0, 60, 5.3]],
                           [[0, 1, 2], [0, 2, 3]])
    g = voxelize(_placed(quad), pitch_mm=2.0)
    layers = np.nonzero(np.asarray(g.surface).any(axis=(0, 1)))[0]
    assert len(layers) == 1


def test_open_box_is_not_filled_and_closed_panel_is():
    # an open box of five thin panels: its inside reaches the outside, nothing to fill
    parts = []
    for ext, pos in [((100, 60, 2), (50, 30, 1)), ((2, 60, 80), (1, 30, 40)),
                     ((2, 60, 80), (99, 30, 40)), ((100, 2, 80), (50, 59, 40)),
                     ((100, 60, 2), (50, 30, 79))]:
        b = trimesh.creation.box(extents=ext)
        b.apply_translation(pos)
        parts.append(b)
    g = voxelize(_placed(trimesh.util.concatenate(parts)), pitch_mm=1.0)
    filled = np.asarray(g.filled)
    assert filled[50 + 1, 30 + 1, 40 + 1] == 0 or not filled[40:60, 10:40, 20:60].all()
    assert filled.sum() < 0.4 * 100 * 60 * 80


def test_surface_voxels_stay_in_the_grid():
    rng = np.random.default_rng(0)
    tri = rng.uniform(0.6, 9.4, size=(200, 3, 3))
    occ = surface_voxels(tri, (11, 11, 11))
    assert occ.any() and occ.shape == (11, 11, 11)


def test_voxel_budget_coarsens_instead_of_running_out():
    box = trimesh.creation.box(extents=(3000, 2000, 1000))
    g = voxelize(_placed(box), resolution=600, max_voxels=200_000)
    assert np.prod(g.shape) <= 200_000 * 1.05
    assert any("coarsened" in n for n in g.notes)


@needs_shared()
def test_billy_height_and_scales_inside_real_products():
    a = analyse(SHARED / "ikea_bookcase_billy_0191.obj", AnalysisOptions(furniture_type="cabinet"),
                structural=False)
    assert abs(a.placed.extents_mm[2] - 2020) / 2020 <= 0.10
    for row in manifest():
        m = load_mesh(SHARED / row["file"])
        p = orient(m, OrientOptions(furniture_type=row["type"]))
        lo, hi = catalog.size_range(row["type"])
        w, d, h = p.extents_mm
        if row["type"] == "table":
            w, d = max(w, d), min(w, d)
            # a desk is sized by its working top, a hutch standing behind it
            h = table_height(np.asarray(p.vertices_mm)[np.unique(m.faces)])
        size = np.array([w, d, h])
        # proportions no real product of the type has cannot fit the range on every axis:
        # then the scale splits the difference, the worst axis as little out as possible
        e = np.array([w, d, h], float) / p.scale_mm_per_unit
        if row["type"] == "table":
            e[:2] = sorted(e[:2], reverse=True)
        s_min, s_max = np.max(lo / e), np.min(hi / e)
        if s_min <= s_max:
            assert np.all(size >= lo * 0.999) and np.all(size <= hi * 1.001), (row["file"], size)
        else:
            assert abs(p.scale_mm_per_unit - np.sqrt(s_min * s_max)) <= 0.01 * p.scale_mm_per_unit


def _nightstand_boxes() -> list:
    """A nightstand 450 x 400 x 600 (mm, Z up, front -y) on four 40 mm legs 150 tall: a
    carcass with a drawer over an open shelf and a knob."""
    W, D, T = 450.0, 400.0, 18.0
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    boxes = [((x, y, 0), (x + 40, y + 40, 150)) for x in (x0 + 20, x1 - 60) for y in (y0 + 20, y1 - 60)]
    boxes += [((x0, y0, 150), (x0 + T, y1, 600)), ((x1 - T, y0, 150), (x1, y1, 600)),
              ((x0 + T, y0, 150), (x1 - T, y1, 150 + T)), ((x0 + T, y0, 600 - T), (x1 - T, y1, 600)),
              ((x0 + T, y0, 400), (x1 - T, y1, 400 + T)), ((x0, y1, 150), (x1, y1 + 3, 600)),
              ((x0, y0 - T, 420), (x1, y0, 600)), ((-12, y0 - T - 25, 500), (12, y0 - T, 524))]
    return boxes


@pytest.mark.parametrize("units, mm", [(1.0, 1.0), (0.1, 10.0), (1 / 25.4, 25.4)])
def test_a_small_cabinet_drawn_in_a_whole_unit_is_read_in_that_unit(units, mm):
    # the products nearest a nightstand's proportions are 1.8 times its size; drawn in mm,
    # cm or inches it reads as real furniture in that unit, and only there (in cm it
    # also reads as a cabinet in inches, 1 m deep: no cabinet's typical size)
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b) * units)
                                     for b in _nightstand_boxes()])
    m = MeshInput(path="nightstand.obj", sha256="", file_format="obj",
                  vertices=frozen_array(np.asarray(mesh.vertices, float)),
                  faces=frozen_array(np.asarray(mesh.faces, np.int64)), units="none")
    p = orient(m, OrientOptions(furniture_type="cabinet"))
    assert abs(p.scale_mm_per_unit - mm) <= 1e-6 * mm, p.scale_evidence
    assert np.allclose(sorted(p.extents_mm), sorted([450.0, 446.0, 600.0]), atol=1.0)


@pytest.mark.parametrize("name, up, front", [("desk-hutch-doors.obj", "z", "-y"),
                                             ("desk-hutch.obj", "y", "z"),
                                             ("desk-pedestal-hutch.obj", "z", "x")])
def test_a_desk_with_a_hutch_stands_up_at_the_first_guess(name, up, front):
    # seen from above, only the hutch's top lies at the top, and the desk lying on its back
    # shows a flat back, covered all over: the desk top a step below the hutch's covers
    # the rest, on a level of its own
    p = orient(load_mesh(EXAMPLES / name), OrientOptions(furniture_type="table"))
    assert (p.up, p.front) == (up, front), p.scale_evidence


@pytest.mark.parametrize("name, up", [("desk-hutch-doors.obj", "z"), ("desk-hutch.obj", "y")])
def test_desk_with_hutch_sized_by_its_working_top(name, up):
    # drawn in mm and read without --units: the hutch doubles the height, and a table
    # of that height has other proportions; the working top at the front is a desk's
    m = load_mesh(EXAMPLES / name)
    p = orient(m, OrientOptions(furniture_type="table", up=up))
    assert p.scale_mm_per_unit == 1.0, p.scale_evidence
    assert any("working top" in e for e in p.scale_evidence)
    flat = orient(load_mesh(EXAMPLES / "table-4legs.obj"), OrientOptions(furniture_type="table"))
    assert not any("working top" in e for e in flat.scale_evidence)


@needs_shared()
@pytest.mark.parametrize("name", ["ikea_bookcase_billy_0191.obj", "psb_m902.off",
                                  "psb_m865.off"])
def test_primitives_contacts_and_overlaps(name):
    a = analyse(SHARED / name, AnalysisOptions(), structural=False)
    prims = a.primitives
    ids = {p.id for p in prims.items}
    assert len(ids) == len(prims.items)
    for g in a.graphs.graphs:
        gid = {p.id for p in g.primitives.items}
        for x, y in g.contacts:
            assert x in gid and y in gid and x < y
    # primitives overlap only at corners and T-junctions: never more than their two
    # thicknesses' worth of each other
    items = [p for p in prims.items if p.kind in ("h", "v", "f")]
    for i, p in enumerate(items):
        for q in items[i + 1:]:
            ov = np.minimum(p.hi, q.hi) - np.maximum(p.lo, q.lo)
            if np.all(ov > 0):
                vol = np.prod(ov)
                assert vol <= 0.5 * min(np.prod(np.subtract(p.hi, p.lo)), np.prod(np.subtract(q.hi, q.lo)))
    assert prims.handle_voxels <= 0.05 * prims.filled_voxels


def test_inspect_writes_json_and_png(tmp_path):
    out = tmp_path / "insp"
    r = subprocess.run([sys.executable, "-m", "flatpack", "inspect", str(EXAMPLES / "billy.obj"),
                        "--units", "mm", "-o", str(out), "-q"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "inspect.json").read_text())
    assert data["format"] == "flatpack-inspect/1"
    assert data["source"]["scale_source"] == "units" and data["source"]["units"] == "mm"
    assert data["parse"]["ok"] and data["parse"]["unmatched"] == []
    assert {"load", "voxelize", "lex", "contacts", "parse"} <= set(data["timings_s"])
    png = (out / "inspect.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_model_to_kit_lays_the_kit_over_the_mesh():
    a = analyse(EXAMPLES / "trestle-table.obj", AnalysisOptions(units="mm"), structural=False)
    m = np.asarray(a.placed.model_to_kit)
    v = np.asarray(a.mesh.vertices)
    mapped = v @ m[:3, :3].T + m[:3, 3]
    assert np.allclose(mapped, a.placed.vertices_mm)
    assert abs(mapped[:, 2].min()) < 1e-6 and abs(mapped[:, 0].min() + mapped[:, 0].max()) < 1e-6


def test_the_boards_of_a_lipped_top_become_one_panel_and_shelves_stay_apart():
    from flatpack.lex import join_top_boards
    from flatpack.records import Primitive

    def h(pid, lo, hi):
        return Primitive(id=pid, kind="h", lo=lo, hi=hi, voxels=int(np.prod(np.subtract(hi, lo))))
    board = h(1, (5, 3, 50), (95, 57, 53))
    ends = [h(2, (0, 3, 50), (5, 57, 53)), h(3, (95, 3, 50), (100, 57, 53))]
    lips = [h(4, (0, 0, 50), (100, 3, 53)), h(5, (0, 57, 50), (100, 60, 53))]
    shelves = [h(6, (5, 3, 20), (50, 57, 23)), h(7, (50, 3, 20), (95, 57, 23))]  # below the top
    out, joins = join_top_boards([board, *ends, *lips, *shelves])
    assert joins == 4
    tops = [p for p in out if p.lo[2] == 50]
    assert len(tops) == 1 and tops[0].lo == (0, 0, 50) and tops[0].hi == (100, 60, 53)
    assert tops[0].voxels == 100 * 60 * 3
    assert sorted(p.id for p in out if p.lo[2] == 20) == [6, 7]


def _bottom_on_plinth(plinth_height: int) -> np.ndarray:
    """Voxels of a bottom panel (2 voxels thick) on a plinth ring (front and two sides,
    2 voxels wide) of the given height, with an empty margin."""
    f = np.zeros((44, 34, 20), dtype=bool)
    top = 1 + plinth_height
    f[2:42, 2:32, top:top + 2] = True  # the bottom
    f[3:41, 3:5, 1:top] = True  # the plinth front
    f[3:5, 3:31, 1:top] = True  # its sides
    f[39:41, 3:31, 1:top] = True
    return f


def test_a_panel_seed_does_not_reach_down_a_plinth_through_corner_voxels():
    from flatpack.lex import PANEL_Z, seed_pieces
    # the corner voxels of a tall plinth ring classify as horizontal panel too; the
    # bottom's seed keeps to its own two layers
    seeds = seed_pieces(_bottom_on_plinth(6), panel_max_vox=10, stick_max_vox=20, min_voxels=6)
    bottom = [s for s in seeds if s[2] == PANEL_Z and s[1][0] - s[0][0] > 30]
    assert bottom and bottom[0][0][2] == 7 and bottom[0][1][2] == 9
    # a reach no longer than the body (a low frame under a thick top) stays
    seeds = seed_pieces(_bottom_on_plinth(2), panel_max_vox=10, stick_max_vox=20, min_voxels=6)
    bottom = [s for s in seeds if s[2] == PANEL_Z and s[1][0] - s[0][0] > 30]
    assert bottom and bottom[0][0][2] == 1 and bottom[0][1][2] == 5


def test_legs_and_aprons_drawn_through_the_top_and_each_other_come_apart():
    # a download's table of overlapping boxes: legs 60 x 60 run up through the 30 mm top,
    # aprons 20 x 100 run into the legs' middles and 10 mm up into the top.  Each leg
    # comes out 60 x 60 under the top, each apron ends under it
    from flatpack.lex import lex
    W, D, H, T, L = 1400.0, 800.0, 760.0, 30.0, 60.0
    parts = [((-W / 2, -D / 2, H - T), (W / 2, D / 2, H))]
    for x in (-W / 2 + 50, W / 2 - 50 - L):
        for y in (-D / 2 + 50, D / 2 - 50 - L):
            parts.append(((x, y, 0), (x + L, y + L, H)))
    x0, x1, y0, y1 = -W / 2 + 50, W / 2 - 50, -D / 2 + 50, D / 2 - 50
    z0, z1 = H - T - 100, H - T + 10
    parts += [((x0 + L / 2, y0, z0), (x1 - L / 2, y0 + 20, z1)),
              ((x0 + L / 2, y1 - 20, z0), (x1 - L / 2, y1, z1)),
              ((x0, y0 + L / 2, z0), (x0 + 20, y1 - L / 2, z1)),
              ((x1 - 20, y0 + L / 2, z0), (x1, y1 - L / 2, z1))]
    mesh = trimesh.util.concatenate([trimesh.creation.box(
        bounds=np.array([lo, hi], float)) for lo, hi in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    size = {p.id: np.subtract(p.hi_mm, p.lo_mm) for p in prims.items}
    legs = [p for p in prims.items if p.kind == "leg"]
    assert len(legs) == 4
    for p in legs:
        assert np.allclose(size[p.id][:2], L, atol=2), size[p.id]
        assert abs(p.hi_mm[2] - (H - T)) < 3, p.hi_mm
    aprons = [p for p in prims.items if p.kind in ("f", "v", "pole")]
    assert len(aprons) == 4
    assert all(p.hi_mm[2] < H - T + 3 for p in aprons), [p.hi_mm for p in aprons]


def test_corner_posts_with_the_pedestal_sides_and_back_let_into_them_stay_posts():
    from flatpack.lex import lex
    # a desk whose drawer pedestal stands on four 27 mm corner posts, its thin sides and its
    # back frame (rails and a panel) let into the posts' middles (psb m770).  The back's and
    # sides' boxes, larger, take the back posts' voxels first: each post must still come
    # out whole, from the floor to the top
    W, D, H, P, T, R = 714.0, 350.0, 423.0, 27.0, 7.0, 14.0
    x0, x1 = 76.0, 330.0
    parts = [((-W / 2, -D / 2, H - 14), (W / 2, D / 2, H)),  # desk top
             ((-357, -20, 936), (357, D / 2 - 10, 950))]  # hutch top on its sides
    parts += [((x, -20, H), (x + 14, D / 2 - 10, 936)) for x in (-343, 330)]
    posts = [(x, y) for x in (x0, x1 - P, -330) for y in (-D / 2, D / 2 - P)]
    parts += [((x, y, 0), (x + P, y + P, H - 14)) for x, y in posts]
    parts += [((x, -D / 2 + P / 2, 50), (x + T, D / 2 - P / 2, H - 14))
              for x in (x0 + P / 2 - T / 2, x1 - P / 2 - T / 2)]
    yb = D / 2 - P / 2
    parts += [((x0 + P / 2, yb - R / 2, 50), (x1 - P / 2, yb + R / 2, 104)),
              ((x0 + P / 2, yb - R / 2, H - 68), (x1 - P / 2, yb + R / 2, H - 14)),
              ((x0 + P / 2, yb - T / 2, 104), (x1 - P / 2, yb + T / 2, H - 68)),
              ((x0 + P, -D / 2 + P, 50), (x1 - P, D / 2 - P, 58))]  # pedestal bottom
    mesh = trimesh.util.concatenate([trimesh.creation.box(
        bounds=np.array([lo, hi], float)) for lo, hi in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    for x, y in posts:
        found = [p for p in prims.items if np.allclose(p.lo_mm, (x, y, 0), atol=3)
                 and np.allclose(p.hi_mm, (x + P, y + P, H - 14), atol=3)]
        assert len(found) == 1 and found[0].kind == "leg" and found[0].fill > 0.85, (
            (x, y), [(p.kind, p.lo_mm, p.hi_mm, p.fill) for p in prims.items])


def test_a_hutch_back_in_one_plane_with_the_pedestal_back_keeps_above_the_top():
    # examples/desk-pedestal-hutch.obj: the hutch's 3 mm back and the pedestal's stand in
    # one plane, flush with the top's back edge.  A seed of the hutch back grows down
    # through the top's edge into the pedestal's back (mostly filled under the seed), then
    # sideways over the longer box: an L across the knee space, where nothing is
    a = analyse(EXAMPLES / "desk-pedestal-hutch.obj", AnalysisOptions(
        furniture_type="table", up="z", front="x", units="mm"), structural=False)
    prims = a.primitives
    top = max((p for p in prims.items if p.kind == "h"), key=lambda p: p.voxels)
    y_back = max(p.hi_mm[1] for p in prims.items)
    backs = [p for p in prims.items if p.kind == "f" and p.hi_mm[1] > y_back - 2
             and p.hi_mm[1] - p.lo_mm[1] < 10]
    hutch = [p for p in backs if p.lo_mm[2] > top.lo_mm[2]]
    below = [p for p in backs if p.lo_mm[2] < top.lo_mm[2]]
    assert len(hutch) == 1 and len(below) == 1, [(p.lo_mm, p.hi_mm) for p in backs]
    assert abs(hutch[0].lo_mm[2] - top.hi_mm[2]) < 2, (hutch[0].lo_mm, top.hi_mm)
    # the pedestal's back, 420 mm wide, under the top only
    ped = below[0]
    assert ped.hi_mm[0] - ped.lo_mm[0] < 450 and ped.hi_mm[2] <= top.hi_mm[2] + 1


def test_a_leg_does_not_run_on_up_the_side_through_the_bottom_it_carries():
    from flatpack.lex import lex
    # a cabinet on four legs whose back legs sit right under the sides' back edges and the
    # back: growing up through the bottom, the leg's box finds the layers above mostly
    # filled (side and back) and would run to the top
    W, D, H = 1100.0, 520.0, 1220.0
    parts = [((-W / 2, -D / 2, 300), (W / 2, D / 2, 330)),  # bottom
             ((-W / 2, -D / 2, 330), (-W / 2 + 30, D / 2, H - 30)),  # sides
             ((W / 2 - 30, -D / 2, 330), (W / 2, D / 2, H - 30)),
             ((-W / 2 + 30, D / 2 - 8, 330), (W / 2 - 30, D / 2, H - 30)),  # back
             ((-W / 2, -D / 2, H - 30), (W / 2, D / 2, H))]  # top
    for x in (-W / 2, W / 2 - 60):
        for y in (-D / 2, D / 2 - 60):
            parts.append(((x, y, 0), (x + 60, y + 60, 300)))  # legs
    mesh = trimesh.util.concatenate([trimesh.creation.box(
        bounds=np.array([lo, hi], float)) for lo, hi in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    legs = [p for p in prims.items if p.kind in ("leg", "pole")
            and max(p.hi_mm[k] - p.lo_mm[k] for k in (0, 1)) < 100]
    assert len(legs) == 4
    assert all(abs(p.hi_mm[2] - 300) < 5 for p in legs), [p.hi_mm for p in legs]


def test_a_side_with_two_doors_open_in_its_plane_stays_one_panel_and_the_doors_two():
    from flatpack.lex import lex
    # a tall cabinet whose two doors stand open at right angles, in the plane of the right
    # side: the side's layers are only a third filled at the band between the doors, so
    # growth stops there; the side is still one panel (no seam crosses it), and the doors,
    # whose end faces do cross the plane there, stay two
    W, D, H, T = 560.0, 280.0, 1700.0, 24.0
    parts = [((-W / 2, 0, 0), (-W / 2 + T, D, H)),  # left side
             ((W / 2 - T, 0, 0), (W / 2, D, H)),  # right side
             ((-W / 2 + T, 0, 10), (W / 2 - T, D - 12, 10 + T)),  # bottom
             ((-W / 2 + T, 0, H - T), (W / 2 - T, D, H)),  # top
             ((-W / 2 + T, 0, 1140), (W / 2 - T, D - 12, 1140 + T)),  # shelf
             ((-W / 2 + T, D - 12, 10 + T), (W / 2 - T, D, H - T)),  # back
             ((W / 2 - T, -W, 0), (W / 2, -1, 1140)),  # lower door, open
             ((W / 2 - T, -W, 1164), (W / 2, -1, H))]  # upper door, open
    mesh = trimesh.util.concatenate([trimesh.creation.box(
        bounds=np.array([lo, hi], float)) for lo, hi in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    right = [p for p in prims.items if p.kind == "v" and p.lo_mm[0] > 0]
    side = [p for p in right if p.lo_mm[1] > -20]
    doors = [p for p in right if p.hi_mm[1] < 20]
    assert len(side) == 1 and side[0].hi_mm[2] - side[0].lo_mm[2] > H - 20, [p.lo_mm for p in right]
    assert len(doors) == 2
    assert not [p for p in prims.items if p.kind == "handle"]


def test_a_cut_piece_keeps_its_share_of_the_voxels():
    # a 24 mm stub cut off a divider is small (a trim of the top it sits under), not as
    # large as the whole divider: attachments weigh pieces by their voxels
    from boxes import graph_from_boxes
    from flatpack.contacts import split
    divider = graph_from_boxes([("v", (0, 0, 0), (2, 30, 100))]).main.primitives.items[0]
    lo = divider.lo[2]
    a, b = split(divider, 2, lo + 40, lo + 50, next_id=9)
    assert (a.voxels, b.voxels) == (2 * 30 * 40, 2 * 30 * 50)
    assert (a.id, b.id) == (divider.id, 9)


def test_a_handle_over_two_doors_meeting_edges_is_the_door_under_its_middle():
    # psb m770: a handle reaches a voxel past its door's edge onto the next, larger door;
    # it belongs to the door it mostly sits on, not to the larger
    from boxes import graph_from_boxes
    from flatpack.parse import attachments
    g = graph_from_boxes([("f", (0, 3, 0), (30, 5, 60)), ("f", (31, 3, 0), (60, 5, 70)),
                          ("handle", (26, 0, 30), (31, 3, 34))]).main
    assert attachments(g) == {3: 1}


def test_a_trim_buried_in_another_part_after_the_fit_goes():
    # a sliver drawn twice, one copy inside the other, and a strip pushed into a leg: each
    # is the other part's material; a trim beside a part stays
    from flatpack.infer import Draft, Joint, _drop_buried_trims

    def draft(key, name, lo, hi):
        return Draft(key=key, name=name, role=name, lo=np.array(lo, float), hi=np.array(hi, float))
    leg = draft("p1", "leg", (0, 0, 0), (50, 50, 700))
    outer = draft("p2", "trim", (100, 0, 600), (220, 18, 620))
    inner = draft("p3", "trim", (100, 0, 600), (160, 18, 620))
    strip = draft("p4", "trim", (0, -15, 300), (49, 0, 315))  # before the leg: stays
    pushed = draft("p5", "trim", (0, 0, 400), (49, 15, 415))  # inside the leg
    drafts = [leg, outer, inner, strip, pushed]
    joints = [Joint("p3", "p2", 0, 1, "attachment"), Joint("p5", "p1", 1, 1, "attachment"),
              Joint("p4", "p1", 1, -1, "attachment")]
    diags: list = []
    _drop_buried_trims(drafts, joints, diags)
    assert [d.key for d in drafts] == ["p1", "p2", "p4"]
    assert [(j.a, j.b) for j in joints] == [("p4", "p1")]
    assert [d["code"] for d in diags] == ["I131", "I131"]


def test_a_surface_drawn_across_a_solid_part_cuts_nothing():
    # a zero-thickness band across the front of a leg (psb m770) touches it; two solid
    # parts crossing the same way are still read both ways, each cut in one reading
    from dataclasses import replace

    from boxes import graph_from_boxes
    from flatpack.contacts import contacts
    g = graph_from_boxes([("leg", (0, 0, 0), (5, 5, 70)), ("h", (-20, 2, 60), (30, 3, 62))]).main
    prims = g.primitives
    solid = contacts(prims)
    assert solid.crossings == ((1, 2),) and len(solid.graphs) == 2
    band = replace(prims.items[1], surface_only=True)
    got = contacts(replace(prims, items=(prims.items[0], band)))
    assert got.crossings == ()
    assert len(got.graphs) == 1 and [p.id for p in got.graphs[0].primitives.items] == [1, 2]
    assert (1, 2) in got.graphs[0].contacts


@pytest.mark.parametrize("through", ["shelves", "divider", "both"])
def test_a_crossing_is_cut_where_the_mesh_shows_the_cut(through):
    from flatpack.contacts import contacts
    from flatpack.lex import lex
    # a cube-shelf unit: a middle divider crossing two shelves; the mesh models either the
    # divider in three pieces between the shelves (the shelves run through), or the shelves
    # in halves (the divider runs through), or both whole (two boxes through each other)
    W, D, H, T = 800.0, 400.0, 1200.0, 20.0
    parts = [((-W / 2, 0, 0), (-W / 2 + T, D, H)), ((W / 2 - T, 0, 0), (W / 2, D, H)),
             ((-W / 2 + T, 0, 0), (W / 2 - T, D, T)), ((-W / 2 + T, 0, H - T), (W / 2 - T, D, H))]
    levels = [T, 400.0, 420.0, 800.0, 820.0, H - T]  # floor, shelf 1, shelf 2, ceiling
    shelves = [(400.0, 420.0), (800.0, 820.0)]
    if through in ("shelves", "both"):
        parts += [((-W / 2 + T, 0, z0), (W / 2 - T, D, z1)) for z0, z1 in shelves]
    else:
        parts += [((x0, 0, z0), (x1, D, z1)) for z0, z1 in shelves
                  for x0, x1 in ((-W / 2 + T, -T / 2), (T / 2, W / 2 - T))]
    if through in ("divider", "both"):
        parts.append(((-T / 2, 0, T), (T / 2, D, H - T)))
    else:
        parts += [((-T / 2, 0, z0), (T / 2, D, z1)) for z0, z1 in zip(levels[::2], levels[1::2])]
    mesh = trimesh.util.concatenate([trimesh.creation.box(
        bounds=np.array([lo, hi], float)) for lo, hi in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    divider = [p for p in prims.items if p.kind == "v" and abs(p.lo_mm[0] + p.hi_mm[0]) < T]
    flat = [p for p in prims.items if p.kind == "h" and 300 < p.lo_mm[2] < 900]
    readings = contacts(prims)
    if through == "shelves":
        assert len(divider) == 3 and len(flat) == 2, (divider, flat)
        assert len(readings.graphs) == 1
    elif through == "divider":
        assert len(divider) == 1 and len(flat) == 4, (divider, flat)
        assert len(readings.graphs) == 1
    else:  # the mesh cannot tell: both readings stay for the parser
        assert len(divider) == 1 and len(flat) == 2
        assert len(readings.graphs) == 2


@pytest.mark.parametrize("inverted", [False, True])
def test_panel_faces_are_found_on_a_mesh_wound_inside_out(inverted):
    from flatpack.lex import lex
    # many downloaded models are wound inside out: the side panels' refined boxes must
    # still lie on their two faces, not on one face and a voxel boundary
    W, D, H, T = 900.0, 400.0, 750.0, 15.0
    parts = [((-W / 2, 0, 0), (-W / 2 + T, D, H - T)), ((W / 2 - T, 0, 0), (W / 2, D, H - T)),
             ((-W / 2, 0, H - T), (W / 2, D, H))]
    boxes = [trimesh.creation.box(bounds=np.array([lo, hi], float)) for lo, hi in parts]
    mesh = trimesh.util.concatenate(boxes)
    if inverted:
        mesh.invert()
    placed = _placed(mesh)
    prims = lex(voxelize(placed, resolution=160), mesh=placed)
    sides = sorted((p for p in prims.items if p.kind == "v"), key=lambda p: p.lo_mm[0])
    assert len(sides) == 2
    for p, (lo, hi) in zip(sides, parts[:2]):
        assert abs(p.lo_mm[0] - lo[0]) < 0.5 and abs(p.hi_mm[0] - hi[0]) < 0.5, (p.lo_mm, p.hi_mm)


def test_an_object_standing_free_in_a_shelf_is_left_out_of_the_primitives():
    from flatpack.lex import lex
    # a vase drawn floating 30 mm above the shelf it stands on touches nothing of the
    # piece: it is no part of the kit
    W, D, H, T = 800.0, 300.0, 900.0, 18.0
    parts = [((-W / 2, 0, 0), (-W / 2 + T, D, H)), ((W / 2 - T, 0, 0), (W / 2, D, H)),
             ((-W / 2 + T, 0, 0), (W / 2 - T, D, T)), ((-W / 2 + T, 0, H - T), (W / 2 - T, D, H)),
             ((-W / 2 + T, 0, 450), (W / 2 - T, D, 450 + T))]
    vase = ((-40.0, 100.0, 500.0), (0.0, 140.0, 620.0))
    for with_vase in (False, True):
        boxes = parts + ([vase] if with_vase else [])
        mesh = trimesh.util.concatenate([trimesh.creation.box(
            bounds=np.array([lo, hi], float)) for lo, hi in boxes])
        placed = _placed(mesh)
        prims = lex(voxelize(placed), mesh=placed)
        assert len(prims.items) == len(parts)
        assert any("touching nothing" in n for n in prims.notes) == with_vase


def _desk_with_hutch(door_gap: float = 2.0, mid: float = 0.0, door_t: float = 18.0):
    """A desk whose sides rise at the back to carry a hutch (each side an L of two boxes
    in one plane, as downloaded desks are drawn), the hutch closed by two doors hung
    ``door_gap`` apart."""
    W, D, H, T = 1200.0, 600.0, 1500.0, 18.0
    desk_h, hutch_d = 740.0, 300.0
    parts = []
    for x0 in (-W / 2, W / 2 - T):
        parts += [((x0, 0, 0), (x0 + T, D, desk_h)),  # the desk side, full depth
                  ((x0, D - hutch_d, desk_h), (x0 + T, D, H))]  # rising at the back
    parts += [((-W / 2 + T, 0, desk_h - T), (W / 2 - T, D, desk_h)),  # desk top
              ((-W / 2 + T, D - hutch_d, H - T), (W / 2 - T, D, H)),  # hutch top
              ((-W / 2 + T, D - T, desk_h), (W / 2 - T, D, H - T))]  # hutch back
    zd = (desk_h + 300.0, H - T)
    y0 = D - hutch_d - door_t
    parts += [((-W / 2 + T, y0, zd[0]), (mid - door_gap / 2, D - hutch_d, zd[1])),
              ((mid + door_gap / 2, y0, zd[0]), (W / 2 - T, D - hutch_d, zd[1]))]
    return W, D, H, T, desk_h, hutch_d, parts


def test_an_l_shaped_side_is_two_panels_that_do_not_share_wood():
    from flatpack.lex import lex
    W, D, H, T, desk_h, hutch_d, parts = _desk_with_hutch()
    # each side an L in one plane: box growth makes two rectangles that overlap where
    # the arms meet; the smaller is cut back to the larger one's edge
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    for side_x in (-W / 2 + T / 2, W / 2 - T / 2):
        panels = sorted((p for p in prims.items if p.kind == "v"
                         and p.lo_mm[0] - 1 < side_x < p.hi_mm[0] + 1), key=lambda p: p.lo_mm[2])
        assert len(panels) == 2, [(p.lo_mm, p.hi_mm) for p in panels]
        low, high = panels
        assert high.lo_mm[2] >= low.hi_mm[2] - 1.0, (low.hi_mm, high.lo_mm)  # no shared wood
        assert high.hi_mm[1] - high.lo_mm[1] < hutch_d + 20


@pytest.mark.parametrize("mid, gap", [(0.0, 2.0), (2.0, 2.0), (3.0, 2.0), (7.0, 2.0), (8.0, 2.0),
                                      (11.0, 2.0), (0.0, 5.0), (3.0, 5.0), (6.0, 5.0)])
def test_two_doors_hung_a_little_apart_are_two_fronts(mid, gap):
    from flatpack.lex import lex
    # 11 mm doors 2 or 5 mm apart: each end face covers under half the voxel box's
    # section, and where the gap falls on the seam search's bins decides whether the two
    # faces are counted together (at these positions they fall in two or three bins)
    *_, parts = _desk_with_hutch(door_gap=gap, mid=mid, door_t=11.0)
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    fronts = [p for p in prims.items if p.kind == "f" and p.lo_mm[2] > 1000]
    assert len(fronts) == 2, [(p.lo_mm, p.hi_mm) for p in fronts]


def test_a_stepped_desk_faces_away_from_its_hutch():
    from flatpack.orient import _coarse_occupancy, choose_front, height_step
    W, D, H, T, desk_h, hutch_d, parts = _desk_with_hutch()
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    v = np.asarray(mesh.vertices, float)
    occ = _coarse_occupancy(v, np.asarray(mesh.faces))
    assert height_step(occ, 1, (2, 1)) > 0.25  # taller at +y, where the hutch stands
    front, why = choose_front(occ, v.max(0) - v.min(0), (2, 1), "table")
    assert front == (1, -1) and "step" in why, why


@needs_shared()
def test_a_desk_lying_on_its_side_is_stood_on_the_axis_that_parses():
    # psb m771 is psb m772 turned in its file: its side panels score as well for up as its
    # true up does, and only the true up gives a derivation
    for ftype in ("table", "auto"):
        a = analyse(SHARED / "psb_m771.off", AnalysisOptions(furniture_type=ftype))
        assert a.parse.ok and a.parse.furniture_type == "table", a.parse.reason
        w, d, h = a.placed.extents_mm
        assert h / max(w, d) == pytest.approx(950 / 740, rel=0.05)  # the hutch stands up
        assert any("next best guess" in e for e in a.placed.scale_evidence)


@needs_shared()
def test_a_desk_lying_on_its_back_is_stood_up_and_parsed_as_a_desk(monkeypatch):
    # psb m769 lies on its back in its file: its flat back up reads as a coffee table's
    # top, and its true up scores far below.  The up axes with any evidence for them are
    # tried in turn; standing, it is a desk on two side panels, the rounded front edge of
    # each a strip of it, with a hutch on the top and an open case under it.
    # The retries share out steps, not seconds: on a machine five times slower (its CPU
    # clock runs five times faster here) the same up and the same derivation are found
    # (with shares in seconds this failed on a slow CI machine)
    from flatpack import parse as parse_mod
    clock = parse_mod.Budget.clock
    monkeypatch.setattr(parse_mod.Budget, "clock", staticmethod(lambda: 5.0 * clock()))
    a = analyse(SHARED / "psb_m769.off", AnalysisOptions(furniture_type="table"))
    assert a.parse.ok, a.parse.reason
    assert a.placed.up == "y" and any("next best guess" in e for e in a.placed.scale_evidence)
    labels = set(a.parse.labels.values())
    assert {"side", "hutch-side", "hutch-shelf", "case-side", P_TRIM} <= labels, labels
    assert not labels & {"leg", "spindle", "foot"}, labels


@needs_shared()
def test_a_wide_bookcase_standing_on_its_end_at_first_is_stood_up(tmp_path):
    # psb m849 (a grid bookcase 2.9 m wide, 1.9 m tall) saved as OBJ, z up: with no
    # format prior its end scores best as the top (standing 2.9 m tall it derives
    # nothing), and the first retry, on its true up, needs 19k matching steps: the
    # retries share the steps of one more parse, the first retry half of them
    m = trimesh.load(SHARED / "psb_m849.off", process=False)
    v = np.asarray(m.vertices)
    path = tmp_path / "bookcase.obj"
    trimesh.Trimesh(np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1), m.faces,
                    process=False).export(path)
    a = analyse(path, AnalysisOptions(furniture_type="cabinet"))
    assert a.parse.ok, a.parse.reason
    assert a.placed.up == "z" and any("next best guess" in e for e in a.placed.scale_evidence)
    assert a.placed.extents_mm[0] > a.placed.extents_mm[2]  # wider than tall


@needs_shared()
def test_the_fronts_of_a_hutch_are_its_doors_and_the_one_under_the_top_a_drawer():
    # psb m768: two doors in the hutch, a drawer with its handle in the case under the top
    a = analyse(SHARED / "psb_m768.off", AnalysisOptions(furniture_type="table"))
    assert a.parse.ok, a.parse.reason
    prims = {p.id: p for p in a.primitives.items}
    top = next(prims[k] for k, v in a.parse.labels.items() if v == "tabletop")
    fronts = {k: v for k, v in a.parse.labels.items() if v in ("door", "drawer")}
    above = sorted(v for k, v in fronts.items() if prims[k].lo_mm[2] > top.hi_mm[2] - 1)
    below = sorted(v for k, v in fronts.items() if prims[k].lo_mm[2] <= top.hi_mm[2] - 1)
    assert above == ["door", "door"] and below == ["drawer"], fronts
    assert sorted(a.parse.labels.values()).count("handle") == 3


@needs_shared()
def test_a_hutch_top_flush_with_the_sides_upper_ends_is_its_top_not_a_shelf(tmp_path):
    # psb m771 is wound inside out; saved outwards, as most exporters write it, its hutch
    # sides read 9 mm and reach 2 mm past the top set between them.  The top is then no
    # hutch shelf (``enclosed``): the handles stay handles on the doors, not trims, and the
    # kit goes together (read as a shelf too, the search ran out of steps and fell back)
    m = trimesh.load(SHARED / "psb_m771.off", process=False)
    path = tmp_path / "psb_m771.off"
    trimesh.Trimesh(m.vertices, np.asarray(m.faces)[:, ::-1], process=False).export(path)
    a = analyse(path, AnalysisOptions(furniture_type="table", up="z"))
    assert a.parse.ok, a.parse.reason
    prims = {p.id: p for p in a.primitives.items}
    top = next(k for k, v in a.parse.labels.items() if v == "hutch-top")
    sides = [prims[k] for k, v in a.parse.labels.items() if v == "hutch-side"]
    assert len(sides) == 2 and all(s.hi_mm[2] > prims[top].hi_mm[2] for s in sides)
    labels = sorted(a.parse.labels.values())
    assert labels.count("handle") == 2 and labels.count("door") == 2, labels
    assert P_TRIM not in labels, labels


@needs_shared()
def test_auto_tries_other_up_axes_only_when_no_type_parses_as_the_model_stands():
    # psb m904, a plant stand, parses upright as a table; lying on its side it would
    # also parse as a cabinet, which must not win
    a = analyse(SHARED / "psb_m904.off", AnalysisOptions(furniture_type="auto"))
    assert a.parse.ok and a.parse.furniture_type == "table"
    assert not any("next best guess" in e for e in a.placed.scale_evidence)


def test_a_bar_handle_of_a_bar_and_two_posts_is_one_handle():
    from flatpack.lex import lex
    # a cabinet door with a bar pull: a 12 mm bar standing 25 mm off the door on two posts;
    # the bar fits as a stick and the posts are left over, and together they are one handle
    W, D, H, T = 600.0, 400.0, 800.0, 18.0
    parts = [((-W / 2, 0, 0), (-W / 2 + T, D, H)), ((W / 2 - T, 0, 0), (W / 2, D, H)),
             ((-W / 2 + T, 0, 0), (W / 2 - T, D, T)), ((-W / 2 + T, 0, H - T), (W / 2 - T, D, H)),
             ((-W / 2 + T, D - 6, T), (W / 2 - T, D, H - T)),  # back
             ((-W / 2, -T, 0), (W / 2, 0, H))]  # door
    x0, z0, z1 = 200.0, 300.0, 500.0
    parts += [((x0, -T - 25, z0 - 12), (x0 + 12, -T - 13, z1 + 12)),  # the bar
              ((x0, -T - 13, z0 - 12), (x0 + 12, -T, z0)),  # lower post
              ((x0, -T - 13, z1), (x0 + 12, -T, z1 + 12))]  # upper post
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    handles = [p for p in prims.items if p.kind == "handle"]
    sticks = [p for p in prims.items if p.kind in ("leg", "pole") and p.hi_mm[1] < -T + 1]
    assert len(handles) == 1 and not sticks, [(p.kind, p.lo_mm, p.hi_mm) for p in prims.items]
    assert handles[0].hi_mm[2] - handles[0].lo_mm[2] > z1 - z0  # bar and posts together


@pytest.mark.parametrize("W, H", [(2800.0, 1900.0), (1600.0, 1200.0)])
def test_a_bottom_on_a_solid_plinth_block_is_two_parts(W, H):
    from flatpack.lex import lex
    # a bookcase whose plinth is modelled as a closed box, set back 80 mm under the bottom:
    # the voxels fuse the two; the bottom's lower face, right across the box, parts them
    # (at the finer voxels of the smaller case the fused box is a stick, not a panel)
    D, T, P = 460.0, 29.0, 118.0
    parts = [((-W / 2, 0, P), (-W / 2 + T, D, H)), ((W / 2 - T, 0, P), (W / 2, D, H)),
             ((-W / 2 + T, 0, P), (W / 2 - T, D, P + T)),  # bottom
             ((-W / 2 + T, 0, H - T), (W / 2 - T, D, H)),  # top
             ((-W / 2 + T, 0, 900), (W / 2 - T, D, 900 + T)),  # shelf
             ((-W / 2, 80, 0), (W / 2, D, P))]  # the plinth block, set back at the front
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    low = sorted((p for p in prims.items if p.lo_mm[2] < P + T + 5 and p.kind == "h"),
                 key=lambda p: p.lo_mm[2])
    assert len(low) == 2, [(p.kind, p.lo_mm, p.hi_mm) for p in prims.items]
    block, bottom = low
    assert bottom.hi_mm[2] - bottom.lo_mm[2] < 2 * T and bottom.lo_mm[1] < 20  # the full bottom
    assert block.hi_mm[2] <= P + 15 and block.lo_mm[1] > 50  # the block, set back


def test_a_top_with_a_raised_field_stays_one_panel():
    from flatpack.lex import lex
    # a 40 mm table top whose upper face is a field 20 mm proud, set in 30 mm from the
    # edges (a bevelled or fielded top): a face plane runs right across the box, but the
    # narrower layer is thinner than the top, no block: one part
    W, D, H = 1600.0, 800.0, 420.0
    parts = [((-W / 2, 0, H - 60), (W / 2, D, H - 20)),  # the top
             ((-W / 2 + 30, 30, H - 20), (W / 2 - 30, D - 30, H))]  # its raised field
    for x in (-W / 2 + 40, W / 2 - 100):
        for y in (40, D - 100):
            parts.append(((x, y, 0), (x + 60, y + 60, H - 60)))  # legs
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    tops = [p for p in prims.items if p.kind == "h"]
    assert len(tops) == 1, [(p.kind, p.lo_mm, p.hi_mm) for p in prims.items]


@pytest.mark.parametrize("yaw_deg", [10.0, 30.0])
def test_a_table_turned_about_its_up_axis_is_squared_by_its_few_upright_faces(yaw_deg):
    # the top carries most of the face area, the edges and legs a few per cent: they
    # still agree on one direction, and squaring to it tightens the box
    from flatpack.orient import principal_frame
    # a low table: its upright faces carry under 8% of the area
    parts = [((-900, -500, 400), (900, 500, 420))] + [
        ((x, y, 0), (x + 30, y + 30, 400)) for x in (-870, 840) for y in (-470, 440)]
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in parts])
    t = np.radians(yaw_deg)
    turn = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])
    v = np.asarray(mesh.vertices, float) @ turn.T
    frame, agreed = principal_frame(v, np.asarray(mesh.faces))
    assert agreed
    assert frame is not None
    squared = v @ frame.T
    ext = squared.max(0) - squared.min(0)
    assert ext == pytest.approx([1800, 1000, 420], abs=1.0)


def test_an_up_axis_tied_with_its_opposite_is_retried_last():
    # a bookcase wider than tall, covered top and bottom: x and -x score the same, so
    # when x gives no derivation the next guess worth a parse is another axis
    from flatpack.orient import _mirrors_last
    scores = {(0, 1): (2.19, ""), (0, -1): (2.19, ""), (2, 1): (1.78, ""), (1, 1): (1.57, ""),
              (2, -1): (1.47, ""), (1, -1): (1.27, "")}
    ranked = sorted(scores, key=lambda k: -scores[k][0])
    assert _mirrors_last(ranked, scores)[:2] == [(0, 1), (2, 1)]
    assert _mirrors_last(ranked, scores)[-1] == (0, -1)
    scores[(0, -1)] = (2.0, "")  # an opposite that scores lower keeps its rank
    ranked = sorted(scores, key=lambda k: -scores[k][0])
    assert _mirrors_last(ranked, scores) == ranked


def _round_table(turn_deg: float, legs: bool = True) -> trimesh.Trimesh:
    parts = [trimesh.creation.cylinder(radius=500, height=20, sections=96,
                                       transform=trimesh.transformations.translation_matrix(
                                           [0, 0, 730]))]
    t = np.radians(turn_deg)
    for x, y in ([(300, 300), (-300, 300), (300, -300), (-300, -300)] if legs else []):
        # a leg, and an apron board from it to the next corner
        for size, at in (([40, 40, 720], [x, y, 360]),
                         ([20, 560, 80], [x, 0, 680]) if y > 0 else ([560, 20, 80], [0, y, 680])):
            piece = trimesh.creation.box(
                extents=size, transform=trimesh.transformations.translation_matrix(at))
            piece.apply_transform(trimesh.transformations.rotation_matrix(t, [0, 0, 1]))
            parts.append(piece)
    if not legs:  # a pedestal
        parts.append(trimesh.creation.cylinder(radius=60, height=720, sections=48,
                     transform=trimesh.transformations.translation_matrix([0, 0, 360])))
    return trimesh.util.concatenate(parts)


@pytest.mark.parametrize("turn_deg", [0.0, 10.0, 30.0])
def test_a_round_top_on_a_square_frame_is_turned_onto_the_frame(turn_deg):
    # turning to the legs' and aprons' faces leaves the box of the round top as it was, so
    # the box cannot confirm them; the slabs through the frame decide: pieces whose boxes
    # are least when the frame stands square on the axes
    from flatpack.orient import section_turn
    mesh = _round_table(turn_deg)
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces)
    turn = section_turn(v, f, 2)
    assert abs(((turn - turn_deg + 45) % 90) - 45) <= 0.5, turn
    placed = orient(MeshInput(path="t.obj", sha256="", file_format="obj", vertices=v,
                              faces=f, units="mm"),
                    OrientOptions(furniture_type="table", up="z", front="-y"))
    kit = np.asarray(placed.vertices_mm)
    legs = kit[kit[:, 2] < 300]
    assert np.ptp(legs[:, 0]) == pytest.approx(640, abs=2)  # square on the axes


def test_a_round_pedestal_table_is_not_turned():
    from flatpack.orient import section_turn
    mesh = _round_table(0.0, legs=False)
    assert section_turn(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), 2) == 0.0


def test_a_bookcase_saved_as_a_triangle_soup_wound_at_random_parses_as_saved_whole(tmp_path):
    # no shared vertex, every other face backwards: the lexer reads which way faces look
    whole = analyse(EXAMPLES / "billy.obj", AnalysisOptions(furniture_type="cabinet"))
    v = np.asarray(whole.mesh.vertices, float)
    f = np.asarray(whole.mesh.faces)
    soup = np.arange(3 * len(f)).reshape(-1, 3)
    soup[1::2] = soup[1::2, ::-1]
    path = tmp_path / "soup.obj"
    trimesh.Trimesh(v[f].reshape(-1, 3), soup, process=False).export(path)
    a = analyse(path, AnalysisOptions(furniture_type="cabinet", units=whole.mesh.units
                                      if whole.mesh.units != "none" else "mm"))
    assert whole.parse.ok and a.parse.ok, a.parse.reason
    assert sorted(a.parse.roles.values()) == sorted(whole.parse.roles.values())


def _splayed_leg(top, foot, side: float = 40.0) -> trimesh.Trimesh:
    """A square stick from the point ``top`` down to ``foot``, its section level."""
    top, foot = np.asarray(top, float), np.asarray(foot, float)
    h = top[2] - foot[2]
    leg = trimesh.creation.box(extents=(side, side, h))
    leg.apply_translation((0, 0, h / 2))  # z from 0 (foot) to h (top)
    shear = np.eye(4)
    shear[:2, 2] = (top[:2] - foot[:2]) / h  # x, y move with z: a slanted prism
    leg.apply_transform(shear)
    leg.apply_translation(foot)
    return leg


@pytest.mark.parametrize("splay", [0.0, 120.0])
def test_a_splayed_leg_is_described_by_segments_that_follow_it(splay):
    from flatpack.fidelity import primitive_coverage
    from flatpack.lex import lex
    W, D, H, T = 900.0, 600.0, 450.0, 25.0
    parts = [trimesh.creation.box(bounds=np.array([(-W / 2, -D / 2, H - T), (W / 2, D / 2, H)]))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            top = (sx * (W / 2 - 120), sy * (D / 2 - 120), H - T)
            foot = (top[0] + sx * splay, top[1] + sy * splay, 0.0)  # out on the diagonal
            parts.append(_splayed_leg(top, foot, side=50.0))
    mesh = trimesh.util.concatenate(parts)
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    sticks = [p for p in prims.items if p.kind in ("leg", "block")
              and p.lo_mm[2] < 10 and p.hi_mm[2] > H - T - 30]
    assert len(sticks) == 4, [(p.kind, p.lo_mm, p.hi_mm) for p in prims.items]
    boxes = [b for p in prims.items for b in prims.shape_boxes_mm(p)]
    plain = [prims.box_mm(p) for p in prims.items]
    cov = primitive_coverage(placed.vertices_mm, placed.faces, boxes)["coverage"]
    if not splay:  # a straight leg is its box
        assert all(not p.segments for p in sticks)
        assert cov >= 0.99
        return
    # the leg's box is mostly air; its segments hold a fraction of it and lie on its
    # surface, where the plain boxes leave the slanted faces far from any face
    for p in sticks:
        vol = sum(np.prod(b - a) for a, b in prims.shape_boxes_mm(p))
        lo, hi = prims.box_mm(p)
        assert p.segments and vol < 0.6 * np.prod(hi - lo)
    assert cov >= 0.98
    plain_cov = primitive_coverage(placed.vertices_mm, placed.faces, plain)["coverage"]
    assert cov > plain_cov + 0.1, (cov, plain_cov)  # about 0.8 with the boxes alone


def _prism_with_cap(kind: str) -> np.ndarray:
    """A leg's voxels under one full layer of the top its box reaches into: a three-cornered
    prism ("wedge") or two crossed diagonal plates ("x"), 24 voxels square, 40 high."""
    n, h = 24, 40
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    section = j <= i if kind == "wedge" else (abs(i - j) <= 1) | (abs(i + j - (n - 1)) <= 1)
    filled = np.zeros((n, n, h + 1), dtype=bool)
    filled[:, :, :h] = section[:, :, None]
    filled[:, :, h] = True
    return filled


@pytest.mark.parametrize("kind", ["wedge", "x"])
def test_segments_cut_twice_through_a_layer_that_joins_every_slab(kind):
    # One pass of slabs cannot part the piece: every slab's section meets the full layer,
    # so each is one piece as large as the box.  A second pass across another axis does.
    from flatpack.lex import MAX_BOXES, SHAPED_FILL, shape_segments
    from flatpack.records import Primitive
    filled = _prism_with_cap(kind)
    box = filled.size
    p = Primitive(id=1, kind="leg", lo=(0, 0, 0), hi=filled.shape, voxels=int(filled.sum()),
                  fill=float(filled.sum()) / box)
    assert p.fill < SHAPED_FILL
    segs = shape_segments(p, filled).segments
    assert segs and len(segs) <= MAX_BOXES
    held = np.zeros_like(filled)
    for lo, hi in segs:
        held[tuple(slice(a, b) for a, b in zip(lo, hi))] = True
    assert held[filled].all()  # every voxel of the piece lies in a segment
    vol = int(held.sum())
    assert vol < (p.fill + (1 - p.fill) * 0.3) * box, (vol / box, p.fill)


def test_a_primitive_lying_inside_the_others_is_dropped_unless_they_are_mostly_air():
    from flatpack.lex import drop_contained
    from flatpack.records import Primitive
    filled = np.zeros((40, 20, 30), dtype=bool)
    filled[0:40, 0:20, 10:12] = True  # a shelf
    filled[0:2, 0:20, 0:30] = True  # a side

    def prim(pid, kind, lo, hi, fill=1.0):
        n = int(filled[tuple(slice(a, b) for a, b in zip(lo, hi))].sum())
        return Primitive(id=pid, kind=kind, lo=lo, hi=hi, voxels=n, fill=fill)

    shelf = prim(1, "h", (0, 0, 10), (40, 20, 12))
    side = prim(2, "v", (0, 0, 0), (2, 20, 30))
    strip = prim(3, "f", (2, 0, 10), (40, 1, 12))  # the shelf's front edge drawn again
    corner = prim(4, "pole", (0, 0, 10), (2, 20, 12))  # where side and shelf cross
    knob = prim(5, "handle", (10, 0, 10), (12, 1, 12))
    kept, gone = drop_contained([shelf, side, strip, corner, knob], filled)
    assert gone == 2 and [p.id for p in kept] == [1, 2, 5]
    # a sparse box (bent or scattered pieces) holds nothing: its pieces may be the parts
    airy = prim(1, "block", (0, 0, 10), (40, 20, 12), fill=0.3)
    kept, gone = drop_contained([airy, strip], filled)
    assert gone == 0
    # a box half outside the others stays
    filled[20:40, 0:1, 12:20] = True
    tall = prim(6, "f", (20, 0, 10), (40, 1, 20))
    kept, gone = drop_contained([shelf, side, tall], filled)
    assert gone == 0


def test_a_leg_box_gives_back_the_rail_end_it_grew_round():
    # a leg 10 x 10 voxels, and a rail along y running into its top: the leg's box, grown
    # from a seed spanning both, is 16 deep with the rail's end in its last 6 layers
    from flatpack.lex import Integral, peel_borrowed_layers
    from flatpack.records import Primitive
    filled = np.zeros((12, 60, 64), dtype=bool)
    filled[0:10, 0:10, 0:62] = True  # the leg
    filled[2:10, 10:60, 48:62] = True  # the rail, its end against the leg

    def prim(pid, kind, lo, hi):
        n = int(filled[tuple(slice(a, b) for a, b in zip(lo, hi))].sum())
        return Primitive(id=pid, kind=kind, lo=lo, hi=hi, voxels=n,
                         fill=round(n / np.prod(np.subtract(hi, lo)), 4))

    leg = prim(1, "leg", (0, 0, 0), (10, 16, 62))
    rail = prim(2, "pole", (2, 6, 48), (10, 60, 62))
    assert leg.fill < 0.75
    out = peel_borrowed_layers([leg, rail], filled, Integral(filled))
    assert (out[0].lo, out[0].hi) == ((0, 0, 0), (10, 10, 62)) and out[0].fill == 1.0
    assert out[1] is rail  # it fills its box: nothing taken off
    # without the rail's box round them, those voxels are the leg's own: it keeps them
    out = peel_borrowed_layers([leg], filled, Integral(filled))
    assert out[0] is leg
    # a panel's layers are never taken off, however loose its box
    slab = replace(leg, kind="v")
    assert peel_borrowed_layers([slab, rail], filled, Integral(filled))[0] is slab


def _vox_prim(filled, pid, kind, lo, hi):
    from flatpack.records import Primitive
    n = int(filled[tuple(slice(a, b) for a, b in zip(lo, hi))].sum())
    return Primitive(id=pid, kind=kind, lo=lo, hi=hi, voxels=n,
                     fill=round(n / np.prod(np.subtract(hi, lo)), 4))


@pytest.mark.parametrize("thick", [4, 1])
def test_an_apron_gives_the_top_back_the_layers_it_grew_into(thick):
    # an apron 6 voxels tall under a top; its box grew up through the top.  The top's
    # lowest layer holds the apron's end and the top's underside, the face the box is
    # refined onto: it stays the apron's, and a top drawn as one sheet keeps nothing
    from flatpack.lex import Integral, peel_borrowed_layers
    filled = np.zeros((40, 20, 30), dtype=bool)
    filled[:, :, 24:24 + thick] = True
    filled[:, 0:2, 18:24] = True
    top = _vox_prim(filled, 1, "h", (0, 0, 24), (40, 20, 24 + thick))
    apron = _vox_prim(filled, 2, "pole", (0, 0, 18), (40, 2, 24 + thick))
    out = peel_borrowed_layers([top, apron], filled, Integral(filled))
    assert out[0] is top
    assert out[1].hi == (40, 2, 25)


@pytest.mark.parametrize("side_rail", [True, False])
def test_a_front_rail_gives_up_the_corner_a_side_rail_runs_into(side_rail):
    # a leg in the corner, a front rail along x and a side rail along y butting into the
    # rail's back face; the front rail's box grew 4 voxels deep round the leg's top and
    # the side rail's end.  In line with the side rail, its end is the side rail's.  The
    # leg shares a layer of voxels with the rail, as parts touching face to face do
    from flatpack.lex import Integral, peel_borrowed_layers
    filled = np.zeros((30, 30, 40), dtype=bool)
    filled[2:6, 1:5, :] = True  # the leg
    filled[:, 0:2, 32:40] = True  # the front rail
    filled[0:2, 2:30, 32:40] = side_rail  # the side rail, or its end left alone
    if not side_rail:
        filled[0:2, 2:6, 32:40] = True
    leg = _vox_prim(filled, 1, "leg", (2, 1, 0), (6, 5, 40))
    front = _vox_prim(filled, 2, "pole", (0, 0, 32), (30, 6, 40))
    items = [leg, front]
    if side_rail:
        items.append(_vox_prim(filled, 3, "pole", (0, 5, 32), (2, 30, 40)))
    assert front.fill < 0.75
    out = peel_borrowed_layers(items, filled, Integral(filled))
    # without the side rail, the corner's voxels are the front rail's own: it keeps them
    assert out[1].hi == ((30, 2, 40) if side_rail else front.hi)
    assert out[0] is leg


@pytest.mark.parametrize("inset, kept", [(0, True), (10, False)])
def test_a_top_keeps_a_lip_round_its_rim_but_not_a_frame_set_in_from_it(inset, kept):
    # a top 6 voxels thick over 60 x 30, and the corners of a frame 6 voxels deep under it
    # (the voxels where two of its rails meet classify as the top's, thin across z with long
    # runs across x and y, and join its seed): at the rim, the top's own lip (a thick edge);
    # 10 voxels in, the corners of aprons set in under it (psb m918)
    from flatpack.lex import PANEL_Z, _main_layers
    top = np.zeros((60, 30, 12), dtype=bool)
    top[:, :, 6:12] = True
    for x in (inset, 58 - inset):
        for y in (inset, 28 - inset):
            top[x:x + 2, y:y + 2, 0:6] = True
    coords = np.argwhere(top)
    piece = np.zeros(len(coords), dtype=np.int64)
    lo, hi = coords.min(axis=0)[None].copy(), (coords.max(axis=0) + 1)[None].copy()
    _main_layers(coords, piece, np.array([PANEL_Z]), lo, hi)
    assert (int(lo[0, 2]), int(hi[0, 2])) == ((0, 12) if kept else (6, 12))


def test_a_stick_the_seeds_missed_is_a_pole_when_it_runs_between_two_primitives():
    # an end rail under a desk top, cut by the long rails crossing it: each piece runs from
    # one of them to the other; a sliver beside a leg stands on the floor at one end
    from flatpack.lex import _between_two
    from flatpack.records import Primitive

    def prim(pid, lo, hi):
        return Primitive(id=pid, kind="pole", lo=lo, hi=hi, voxels=1, fill=1.0)

    rails = [prim(1, (0, 10, 20), (40, 14, 24)), prim(2, (0, 50, 20), (40, 54, 24))]
    assert _between_two((5, 14, 20), (9, 50, 24), rails)  # 36 long between them
    assert not _between_two((5, 14, 20), (9, 30, 24), rails)  # meets one only
    assert not _between_two((5, 14, 20), (15, 26, 24), rails)  # no stick: a block
    leg = prim(3, (20, 20, 0), (26, 26, 80))
    assert not _between_two((26, 20, 0), (28, 26, 80), [leg])  # beside it, on the floor


@pytest.mark.parametrize("turned", [False, True])
def test_a_closed_wardrobe_faces_the_way_its_handles_stand_out(turned):
    # doors as covered as the back: the handles standing proud of the doors tell the front
    mesh = load_mesh(EXAMPLES / "wardrobe.obj")  # Y up, front -z
    v = np.asarray(mesh.vertices, float)
    if turned:  # a half turn about the up axis: the front is now +z
        v = v * np.array([-1.0, 1.0, -1.0])
    m = MeshInput(path="w.obj", sha256="", file_format="obj", vertices=frozen_array(v),
                  faces=mesh.faces, units="mm")
    placed = orient(m, OrientOptions(units="mm", furniture_type="cabinet"))
    assert placed.up == "y"
    assert placed.front == ("z" if turned else "-z")
    assert any("handles stand proud" in e for e in placed.scale_evidence)


@pytest.mark.parametrize("deep,high,legs", [(400.0, 900.0, False), (380.0, 600.0, True)])
def test_a_cabinet_with_a_knob_stands_on_its_bottom_and_faces_its_door(deep, high, legs):
    # a 600 mm wide cabinet with one door, a shelf and a knob 25 mm proud (Z up, front -y).
    # Seen from the front, the layers nearest hold the knob only: the door behind it must
    # count as the face's cover, or the front looks as open as a cabinet's underside on
    # legs, and the cabinet is laid on its back.  Legs seen from below stay legs (on four
    # 100 mm legs).  A closed cube is left out: nothing but its knob tells its sides apart
    W, z0 = 600.0, (100.0 if legs else 0.0)
    y0, y1 = -deep / 2, deep / 2
    parts = door_cabinet_boxes(W, deep, high, z0)
    if z0:
        parts += [((x, y, 0), (x + 40, y + 40, z0)) for x in (-W / 2, W / 2 - 40)
                  for y in (y0, y1 - 40)]
    mesh = _box_soup(parts)
    m = MeshInput(path="c.obj", sha256="", file_format="obj",
                  vertices=frozen_array(np.asarray(mesh.vertices, float)),
                  faces=frozen_array(np.asarray(mesh.faces, np.int64)), units="mm")
    placed = orient(m, OrientOptions(units="mm", furniture_type="cabinet"))
    assert (placed.up, placed.front) == ("z", "-y"), placed.scale_evidence


@pytest.mark.parametrize("turned", [False, True])
def test_a_cabinet_square_from_above_faces_the_end_its_knob_stands_out_at(turned):
    # 600 wide, 580 deep with its door: the knob makes the depth the longer extent, so the
    # shorter one says nothing; the knob standing proud at one end of the other axis does
    parts = door_cabinet_boxes(600.0, 580.0, 600.0, shelf=False)
    assert _front_turned(parts, turned, "cabinet") == ("x" if turned else "-y")


@pytest.mark.parametrize("turned", [False, True])
def test_a_square_side_table_faces_the_drawer_in_its_apron(turned):
    # a 500 mm square top overhanging its aprons by 20 mm all round, a drawer front between
    # the front legs with a knob 25 mm proud: the top's edge stands out at every end as far
    # as the knob, so only what lies under the top tells the front
    assert _front_turned(side_table_boxes(), turned, "table") == ("x" if turned else "-y")


def _front_turned(parts, turned: bool, ftype: str) -> str:
    """The front orient finds for the boxes (mm, Z up given), turned a quarter about z
    (what faced -y then faces +x) when ``turned``."""
    mesh = _box_soup(parts)
    v = np.asarray(mesh.vertices, float)
    if turned:
        v = v[:, [1, 0, 2]] * np.array([-1.0, 1.0, 1.0])
    m = MeshInput(path="t.obj", sha256="", file_format="obj", vertices=frozen_array(v),
                  faces=frozen_array(np.asarray(mesh.faces, np.int64)), units="mm")
    return orient(m, OrientOptions(units="mm", up="z", furniture_type=ftype)).front


def _overhung_pedestal_desk(gen, W=1400.0, D=650.0, H=740.0, T=18.0):
    """A desk on a side panel and a three-drawer pedestal with a kick board, under a top
    15 mm over the carcass at the front and the back and 30 mm at the ends (z up, front
    -y): the knee space and the pedestal's back leave its ends as covered as each other."""
    b = gen.box
    x0, x1, zt = W / 2 - 420, W / 2, H - 25
    parts = [b("tabletop", "top", (-W / 2 - 30, -D / 2 - 15, zt), (W / 2 + 30, D / 2 + 15, H)),
             b("side", "side-l", (-W / 2, -D / 2, 0), (-W / 2 + T, D / 2, zt)),
             b("case-side", "case", (x0, -D / 2, 0), (x0 + T, D / 2, zt)),
             b("side", "side-r", (x1 - T, -D / 2, 0), (x1, D / 2, zt)),
             b("bottom", "bottom", (x0 + T, -D / 2, 60), (x1 - T, D / 2, 60 + T)),
             b("back", "back", (x0 + T, D / 2 - 3, 60 + T), (x1 - T, D / 2, zt)),
             b("plinth", "kick", (x0 + T, -D / 2 + 30, 0), (x1 - T, -D / 2 + 30 + T, 60)),
             b("modesty", "modesty", (-W / 2 + T, D / 2 - 40, 350), (x0, D / 2 - 22, zt))]
    h = (zt - 60 - 6) / 3
    for i in range(3):
        z = 60 + i * (h + 3)
        parts.append(b("drawer", f"d{i}", (x0 + 1.5, -D / 2 - T, z), (x1 - 1.5, -D / 2, z + h)))
        parts.append(b("handle", f"h{i}", (x0 + 160, -D / 2 - T - 25, z + h / 2 - 6),
                       (x0 + 260, -D / 2 - T, z + h / 2 + 6)))
    return gen.Model("overhung-desk", "table", "", (), up="z", front="-y", offset=(0.0, 0.0, 0.0),
                     parts=tuple(parts))


@pytest.mark.parametrize("turned", [False, True])
def test_a_desk_under_a_top_overhanging_front_and_back_faces_its_handles(turned, tmp_path):
    # both ends alike in cover, and at both the outermost faces are a small share of the
    # area (the top's edge at the back, the handles at the front): the far smaller share,
    # the handles', tells the front
    gen = example_generator()
    path = tmp_path / "desk.obj"
    path.write_text(gen.obj_text(_overhung_pedestal_desk(gen)), encoding="ascii")
    mesh = load_mesh(path)
    v = np.asarray(mesh.vertices, float)
    if turned:  # a half turn about the up axis: the front is now +y
        v = v * np.array([-1.0, -1.0, 1.0])
    m = MeshInput(path="d.obj", sha256="", file_format="obj", vertices=frozen_array(v),
                  faces=mesh.faces, units="mm")
    placed = orient(m, OrientOptions(units="mm", furniture_type="table"))
    assert placed.up == "z"
    assert placed.front == ("y" if turned else "-y"), placed.scale_evidence
    assert any("handles stand proud" in e for e in placed.scale_evidence)


def test_a_wardrobe_with_a_thin_back_and_a_top_over_the_sides_lexes_as_drawn():
    # a wardrobe with a 3 mm back: the hat shelf's faces end at the back's face but lie in
    # its voxel layer, and read as a seam right across the back; the back is one panel
    from flatpack.lex import lex
    W, D, H, T, base = 1000.0, 580.0, 2000.0, 18.0, 60.0
    xi = W / 2 - T
    parts = [((-W / 2, -D / 2, 0), (-xi, D / 2 - 3, H)), ((xi, -D / 2, 0), (W / 2, D / 2 - 3, H)),
             ((-xi, -D / 2, base), (xi, D / 2 - 3, base + T)),
             ((-W / 2, -D / 2, H), (W / 2, D / 2, H + T)),
             ((-W / 2, D / 2 - 3, base), (W / 2, D / 2, H)),  # the back
             ((-xi, -D / 2 + 20, 0), (xi, -D / 2 + 20 + T, base)),  # plinth
             ((-xi, -D / 2, 1700), (xi, D / 2 - 3, 1718)),  # hat shelf against the back
             ((-xi, -15, 1620), (xi, 15, 1650))]  # clothes rail
    for a, b in [(-W / 2 + 1.5, -1.5), (1.5, W / 2 - 1.5)]:
        parts.append(((a, -D / 2 - T, 60), (b, -D / 2, H)))  # doors
    for hx in (-60, 40):
        parts.append(((hx, -D / 2 - T - 25, 1000), (hx + 20, -D / 2 - T, 1200)))  # handles
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array([lo, hi], float))
                                     for lo, hi in parts])
    mesh.vertices -= np.array([0.0, (mesh.vertices[:, 1].max() + mesh.vertices[:, 1].min()) / 2, 0.0])
    placed = _placed(mesh)
    prims = lex(voxelize(placed), mesh=placed)
    backs = [p for p in prims.items if p.kind == "f" and p.hi_mm[1] > 250]
    assert len(backs) == 1, [(p.lo_mm, p.hi_mm) for p in backs]
    assert backs[0].hi_mm[2] - backs[0].lo_mm[2] > 1900
    # the top lies over the sides: over a side's voxel box, a voxel wider than the side,
    # the top's broad face carries more area than the side's own end face, yet the side
    # ends under the top
    sides = [p for p in prims.items if p.kind == "v" and p.hi_mm[2] - p.lo_mm[2] > 1900]
    assert len(sides) == 2 and all(abs(p.hi_mm[2] - H) < 1.0 for p in sides), \
        [(p.lo_mm, p.hi_mm) for p in sides]


def _framed_front(x0, x1, z0, z1, y_face, recess, t=20.0, frame=60.0):
    """A frame-and-panel front as drawn: two stiles, two rails, a 10 mm panel ``recess`` mm
    behind the frame's face; with no recess, a panel as thick as the frame, flush with it
    (boxes lo, hi in mm; the front faces -y)."""
    y1 = y_face + t
    panel_t = 10.0 if recess else t
    return [((x0, y_face, z0), (x0 + frame, y1, z1)), ((x1 - frame, y_face, z0), (x1, y1, z1)),
            ((x0 + frame, y_face, z0), (x1 - frame, y1, z0 + frame)),
            ((x0 + frame, y_face, z1 - frame), (x1 - frame, y1, z1)),
            ((x0 + frame, y_face + recess, z0 + frame),
             (x1 - frame, y_face + recess + panel_t, z1 - frame))]


def _framed_cabinet(recess: float, drawer: bool = True) -> list:
    """A 900x400x1200 cabinet on a 60 mm plinth: a drawer (or not) under two doors, all
    framed and panelled, overlaying the carcass; a 3 mm back; two bar handles on the
    doors."""
    W, D, H, T, base, gap = 900.0, 400.0, 1200.0, 18.0, 60.0, 3.0
    xi, y0, y1 = W / 2 - T, -D / 2, D / 2
    parts = [((-W / 2, y0, 0), (-xi, y1, H)), ((xi, y0, 0), (W / 2, y1, H)),
             ((-xi, y0, base), (xi, y1, base + T)), ((-xi, y0, H - T), (xi, y1, H)),
             ((-xi, y0, 0), (xi, y0 + T, base)),  # plinth
             ((-xi, y0 + 10, 600), (xi, y1, 618)),  # shelf
             ((-W / 2, y1, base), (W / 2, y1 + 3, H))]  # back
    yf = y0 - 20
    zd = base + gap + 250 if drawer else base
    if drawer:
        parts += _framed_front(-W / 2 + gap / 2, W / 2 - gap / 2, base + gap, zd, yf, recess)
    for x0, x1 in ((-W / 2 + gap / 2, -gap / 2), (gap / 2, W / 2 - gap / 2)):
        parts += _framed_front(x0, x1, zd + gap, H - gap / 2, yf, recess)
    for x in (-60.0, 48.0):
        parts.append(((x, yf - 30, 800), (x + 12, yf, 900)))
    return parts


def _box_soup(parts) -> trimesh.Trimesh:
    return trimesh.util.concatenate([trimesh.creation.box(bounds=np.array([lo, hi], float))
                                     for lo, hi in parts])


@pytest.mark.parametrize("recess,drawer", [(5.0, False), (5.0, True), (0.0, False)])
def test_a_frame_and_panel_front_lexes_as_one_panel_and_a_flush_front_does_not(recess, drawer):
    # stiles, rails and a panel set back behind them are one front; the carcass behind the
    # overlay frame ends at the frame's back face.  Under a framed drawer the doors' outer
    # stiles line up with the drawer's across a 3 mm gap, finer than a voxel: lexed as one
    # piece each, they are cut at the drawer's edge.  Drawn flush, the same pieces could be
    # fronts among fronts (a sideboard's drawers between its doors): they stay apart.
    from flatpack.lex import lex
    placed = _placed(_box_soup(_framed_cabinet(recess, drawer=drawer)))
    prims = lex(voxelize(placed), mesh=placed)
    fronts = [p for p in prims.items if p.kind == "f" and p.hi_mm[1] < -190]
    framed = any("framed fronts" in n for n in prims.notes)
    if recess:
        sizes = sorted((round(p.hi_mm[0] - p.lo_mm[0]), round(p.hi_mm[1] - p.lo_mm[1]),
                        round(p.hi_mm[2] - p.lo_mm[2])) for p in fronts)
        door = 882 if drawer else 1136  # 1198.5 - 316 and 1198.5 - 63, rounded half to even
        want = [(447, 20, door), (447, 20, door)] + ([(897, 20, 250)] if drawer else [])
        assert framed and sizes == want, sizes
        # the sides, top and bottom behind the frame end at its back face
        carcass = [p for p in prims.items if p.kind in ("v", "h")]
        assert len(carcass) == 5 and all(p.lo_mm[1] > -200.5 for p in carcass), \
            [(p.lo_mm, p.hi_mm) for p in carcass]
    else:
        assert not framed and len(fronts) > 2


def test_flat_doors_over_a_plinth_set_back_under_them_are_doors_not_a_framed_front():
    # a sideboard: three flat doors overlaying the carcass down to its bottom's underside,
    # over a plinth flush with the carcass front, 18 mm behind the doors' faces.  The middle
    # door is flush with the doors either side of it, so it is no panel they frame, though
    # the plinth under them stands out behind it
    from flatpack.lex import lex
    W, D, H, T, base = 1500.0, 450.0, 800.0, 18.0, 60.0
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    parts = [((x0, y0, base), (x0 + T, y1, H)), ((x1 - T, y0, base), (x1, y1, H)),
             ((x0 + T, y0, H - T), (x1 - T, y1, H)), ((x0 + T, y0, base), (x1 - T, y1, base + T)),
             ((x0, y1, base), (x1, y1 + 3, H)),  # back
             ((x0 + T, y0, 0), (x1 - T, y0 + T, base))]  # plinth
    for d in (-250.0, 250.0):
        parts.append(((d - T / 2, y0, base + T), (d + T / 2, y1, H - T)))  # dividers
    for a, b in ((x0, -252.0), (-248.0, 248.0), (252.0, x1)):
        parts.append(((a, y0 - T, base), (b, y0, H)))  # doors
        k = b - 40 if a < 0 else a + 40
        parts.append(((k - 12, y0 - T - 25, 588), (k + 12, y0 - T, 612)))  # knobs
    placed = _placed(_box_soup(parts))
    prims = lex(voxelize(placed), mesh=placed)
    assert not any("framed fronts" in n for n in prims.notes), prims.notes
    doors = sorted(round(p.hi_mm[0] - p.lo_mm[0]) for p in prims.items
                   if p.kind == "f" and p.hi_mm[1] < y0 + 1 and p.hi_mm[2] - p.lo_mm[2] > 700)
    assert doors == [496, 498, 498], doors
    plinth = [p for p in prims.items if p.hi_mm[2] < base + 5 and p.hi_mm[1] < y0 + T + 5]
    assert len(plinth) == 1, plinth


@needs_shared()
def test_framed_doors_sharing_a_stile_and_resting_on_a_shelf_lex_as_one_panel_each():
    # psb m770's hutch: four framed doors in two cupboards.  The two doors meeting across
    # the hutch's divider are drawn with one stile for both, and every door's bottom rail
    # is in one piece with the shelf it closes onto.  Each door is still one front.
    a = analyse(SHARED / "psb_m770.off", AnalysisOptions(furniture_type="table"),
                structural=False)
    k = 1000.0 / a.placed.scale_mm_per_unit  # the sizes below are the file's, read as metres
    boxes = [(p, np.array(p.lo_mm) * k, np.array(p.hi_mm) * k) for p in a.primitives.items]
    doors = sorted((round(lo[0]), round(hi[0] - lo[0]), round(hi[2] - lo[2]))
                   for p, lo, hi in boxes
                   if p.kind == "f" and lo[2] > 700 and hi[2] - lo[2] > 150 and hi[1] < 20)
    assert len(doors) == 4, doors
    assert all(150 < w < 180 and 190 < h < 210 for _, w, h in doors), doors
    # side by side across the width, the shared stile split between its two doors
    assert all(abs(b[0] - (a_[0] + a_[1])) < 3 for a_, b in zip(doors, doors[1:])), doors


@pytest.mark.parametrize("gap", [0, 1])
def test_the_foot_of_a_leg_left_over_by_its_seed_is_the_legs(gap):
    # a leg 4 x 4 voxels, its box grown 3 voxels wide into a panel's edge from z = 6 up;
    # below, the leg's voxels are left over.  Solid and in the leg's section, they carry it
    # on down to the floor; a block standing apart from it, or off its section, is its own
    from flatpack.lex import _leftovers
    filled = np.zeros((20, 20, 40), dtype=bool)
    filled[2:6, 2:6, gap:40] = True  # the leg
    filled[2:10, 9:10, 6:40] = True  # the panel whose edge the box grew into
    leg = _vox_prim(filled, 1, "leg", (2, 2, 6), (6, 9, 40))
    leg = replace(leg, axis=2)
    panel = _vox_prim(filled, 2, "v", (2, 9, 6), (10, 10, 40))
    items, handles, absorbed, noise = _leftovers(filled, [leg, panel])
    assert (items[0].lo, items[0].hi) == ((2, 2, gap), (6, 9, 40))
    assert len(items) == 2 and absorbed == 4 * 4 * (6 - gap)
    # beside the leg's end, off its section: a part of its own
    filled[2:6, 2:6, 0:6] = False
    filled[10:14, 2:6, 0:6] = True
    items, _, absorbed, _ = _leftovers(filled, [leg, panel])
    assert items[0] == leg and absorbed == 0 and len(items) == 3


def test_a_box_holds_no_empty_layers_and_takes_the_kind_of_what_it_holds():
    # a rail 3 voxels tall and 5 deep, its box (a front panel's, grown from a seed that ran
    # down the legs at its ends and trimmed off them) still 45 voxels tall: a pole
    from flatpack.lex import _shrink_to_voxels
    filled = np.zeros((70, 10, 50), dtype=bool)
    filled[2:66, 2:7, 40:43] = True
    grid = VoxelGrid(filled=frozen_array(filled), surface=frozen_array(filled),
                     origin_mm=frozen_array(np.zeros(3)), pitch_mm=10.0)
    loose = _vox_prim(filled, 7, "f", (2, 2, 0), (66, 7, 45))
    out = _shrink_to_voxels(loose, filled, grid, np.array(filled.shape) - 2)
    assert (out.id, out.kind, out.lo, out.hi, out.fill) == (7, "pole", (2, 2, 40), (66, 7, 43), 1.0)
    tight = _vox_prim(filled, 8, "pole", (2, 2, 40), (66, 7, 43))
    assert _shrink_to_voxels(tight, filled, grid, np.array(filled.shape) - 2) is tight
    # a few empty layers at its edge are left to the faces' refinement onto the mesh
    filled[2:66, 2:7, 30:43] = True
    margin = _vox_prim(filled, 9, "f", (2, 2, 28), (66, 7, 43))
    assert _shrink_to_voxels(margin, filled, grid, np.array(filled.shape) - 2) is margin


@needs_shared()
def test_a_desk_on_six_legs_has_them_all_on_the_floor_and_its_rails_as_rails():
    # psb m770 stands on six legs (the pedestal framed by four).  The back left leg was cut
    # at the panel running into it 81 mm up, and the rail under the centre drawer was a
    # front panel 490 mm tall, 5% filled
    a = analyse(SHARED / "psb_m770.off", AnalysisOptions(furniture_type="table"),
                structural=False)
    legs = [p for p in a.primitives.items if p.kind == "leg"]
    assert len(legs) == 6 and all(p.lo_mm[2] < 5 and p.hi_mm[2] > 700 for p in legs), legs
    assert all(p.fill > 0.3 for p in a.primitives.items if p.kind in ("f", "v", "h")
               and not p.surface_only)


@pytest.mark.parametrize("drawer", [False, True])
def test_a_framed_cabinet_makes_a_kit_of_its_fronts_and_its_plinth(drawer, tmp_path):
    # the kickboard under the bottom reads to the grammar like a low front with nothing on
    # it; the expert rules make it the plinth, and the bare framed drawer front, wider than
    # any door, a drawer
    from conftest import _kit_for
    path = tmp_path / "framed.obj"
    _box_soup(_framed_cabinet(5.0, drawer=drawer)).export(path)
    _, kit, err = _kit_for(str(path), "auto", "mm")
    assert err is None, err
    roles = sorted(p.role for p in kit.parts if p.role in ("fdoor", "fdrawer", "plinth", "v"))
    assert roles == ["fdoor", "fdoor"] + ["fdrawer"] * drawer + ["plinth", "v", "v"], roles
    side = next(p for p in kit.parts if p.role == "v")
    depth, height = sorted(side.size_mm)[1:]
    assert abs(depth - 400) < 2.5 and abs(height - 1200) < 1, side.size_mm


def _with_quad(mesh: trimesh.Trimesh, axis: int, at: float, grow: float) -> trimesh.Trimesh:
    """mesh and a rectangle square to ``axis`` at ``at``, ``grow`` times its footprint."""
    lo, hi = mesh.bounds
    c, half = (lo + hi) / 2, (hi - lo) * grow / 2
    u, v = [k for k in range(3) if k != axis]
    corners = []
    for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = np.zeros(3)
        p[axis], p[u], p[v] = at, c[u] + su * half[u], c[v] + sv * half[v]
        corners.append(p)
    quad = trimesh.Trimesh(np.array(corners), [[0, 2, 1], [0, 3, 2]], process=False)
    return trimesh.util.concatenate([mesh, quad])


def test_a_ground_plane_under_the_model_is_left_out(tmp_path):
    # a floor quad exported with the table (models from the web often carry one): left
    # in, the table failed to parse, and a quad four times its footprint stood it on end
    plain = analyse(EXAMPLES / "table-4legs.obj", AnalysisOptions(units="mm", furniture_type="auto"))
    table = trimesh.load(EXAMPLES / "table-4legs.obj", force="mesh")
    for grow in (1.6, 4.0):
        path = tmp_path / f"ground-{grow}.obj"
        _with_quad(table, 1, float(table.bounds[0][1]), grow).export(path)
        a = analyse(path, AnalysisOptions(units="mm", furniture_type="auto"))
        assert a.parse.ok, a.parse.reason
        assert a.mesh.dropped_faces == 2 and "ground plane" in a.mesh.notes[0]
        assert np.allclose(a.placed.extents_mm, plain.placed.extents_mm, atol=1.0)
        assert a.parse.labels == plain.parse.labels


def test_a_flat_top_overhanging_its_legs_is_no_ground_plane():
    from flatpack.orient import without_ground
    table = trimesh.load(EXAMPLES / "table-4legs.obj", force="mesh")
    lo, hi = table.bounds
    # a single-surface top over the frame, a little larger than the table all round
    for grow in (1.1, 1.25):
        m = _with_quad(table, 1, float(hi[1]) + 1.0, grow)
        mesh = MeshInput(path="x.obj", sha256="", file_format="obj",
                         vertices=frozen_array(np.asarray(m.vertices)),
                         faces=frozen_array(np.asarray(m.faces)), units="mm")
        assert without_ground(mesh) is mesh
    # a round (here six-sided) one, however large, is no rectangle
    disc = trimesh.creation.cylinder(radius=float(hi[0] - lo[0]), height=0.01, sections=6)
    disc.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    disc.apply_translation([0, float(lo[1]) - 0.01, 0])
    m = trimesh.util.concatenate([table, disc])
    mesh = MeshInput(path="x.obj", sha256="", file_format="obj",
                     vertices=frozen_array(np.asarray(m.vertices)),
                     faces=frozen_array(np.asarray(m.faces)), units="mm")
    assert without_ground(mesh) is mesh


def test_a_model_in_one_piece_with_a_stray_vertex_has_no_ground_plane():
    # a box of 12 faces and an unused vertex: the unused vertex is a "piece" of its own,
    # and the box the only piece with faces; there is no rest to lie under
    from flatpack.orient import without_ground
    box = trimesh.creation.box((800.0, 400.0, 1200.0))
    v = np.concatenate([box.vertices, [[5000.0, 5000.0, 5000.0]]])
    mesh = MeshInput(path="x.obj", sha256="", file_format="obj", vertices=frozen_array(v),
                     faces=frozen_array(np.asarray(box.faces)), units="mm")
    assert without_ground(mesh) is mesh


def test_a_stool_drawn_in_mm_is_read_in_mm():
    # 350 x 350 x 450: smaller than the smallest table of the catalogue (410 mm across),
    # but within a quarter of its range, so still real furniture when read in mm
    boxes = [((-175, -175, 425), (175, 175, 450))]
    boxes += [((x, y, 0), (x + 30, y + 30, 425)) for x in (-160, 130) for y in (-160, 130)]
    boxes += [((-130, -160, 150), (130, -140, 180)), ((-130, 140, 150), (130, 160, 180))]
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float)) for b in boxes])
    m = MeshInput(path="stool.obj", sha256="", file_format="obj",
                  vertices=frozen_array(np.asarray(mesh.vertices, float)),
                  faces=frozen_array(np.asarray(mesh.faces, np.int64)), units="none")
    p = orient(m, OrientOptions(furniture_type="table"))
    assert p.scale_mm_per_unit == 1.0, p.scale_evidence


@pytest.mark.parametrize("fill", [0.5, 0.9])
def test_a_loose_box_standing_off_its_face_finds_it_deeper_in(fill):
    # a tabletop 14 mm thick whose voxel box reaches 30 mm up (a vase on it, lexed into
    # its box, psb m910): a box filling under LOOSE_FILL of itself finds its upper face
    # 16 mm (2.7 voxels) in; a well-filled box keeps its voxel face
    from types import SimpleNamespace

    from flatpack.lex import FacePlanes, refine_box
    from flatpack.records import Primitive
    slab = trimesh.creation.box(bounds=np.array([[0.0, 0.0, 0.0], [600.0, 420.0, 14.0]]))
    planes = FacePlanes(SimpleNamespace(vertices_mm=slab.vertices, faces=slab.faces))
    filled = np.zeros((100, 70, 5), dtype=bool)
    grid = VoxelGrid(filled=frozen_array(filled), surface=frozen_array(filled),
                     origin_mm=frozen_array(np.zeros(3)), pitch_mm=6.0)
    top = Primitive(id=1, kind="h", lo=(0, 0, 0), hi=(100, 70, 5), voxels=int(fill * 35000),
                    fill=fill)
    got = refine_box(top, grid, planes)
    assert got.lo_mm[2] == pytest.approx(0.0)
    assert got.hi_mm[2] == pytest.approx(14.0 if fill < 0.75 else 30.0)
