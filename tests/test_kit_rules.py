"""Expert rules and joinery: exact fit, real holes, buildable kits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from boxes import carcass_boxes, side_table_boxes
from conftest import EXAMPLES, example_generator
from flatpack.config import load_config
from flatpack.errors import InputError
from flatpack.kitmodel import FACE_AXIS
from flatpack.samplekit import sample_kit
from flatpack.solve import AxisSystem, BoxSystem
from flatpack.verify import check

PARSING_EXAMPLES = ["alve", "billy", "cabinet-wheels", "desk-panels", "table-4legs", "trestle-table",
                    "wardrobe", "desk-pedestal", "bookcase-niche", "room-divider", "desk-hutch",
                    "desk-hutch-doors", "desk-pedestal-hutch", "desk-legs-pedestal"]


def _match(kit, truth):
    """Pair each kit part with the truth part whose box overlaps it most (IoU)."""
    pairs = []
    for p in kit.parts:
        lo, hi = p.box_kit()
        best = None
        for q in truth["parts"]:
            qlo, qhi = np.array(q["min_mm"]), np.array(q["max_mm"])
            plo, phi = lo, hi
            if q.get("surface_only"):
                # a surface has no thickness: compare the two in-plane extents, and only if
                # the part lies within its nominal thickness (plus a voxel) of the surface
                thin = int(np.argmin(qhi - qlo))
                reach = 2.0 * q.get("nominal_thickness_mm", 3.0) + 10.0
                if lo[thin] > qhi[thin] + reach or hi[thin] < qlo[thin] - reach:
                    continue
                keep = [a for a in range(3) if a != thin]
                plo, phi, qlo, qhi = lo[keep], hi[keep], qlo[keep], qhi[keep]
            ov = np.prod(np.clip(np.minimum(phi, qhi + 1) - np.maximum(plo, qlo - 1), 0, None))
            union = np.prod(np.maximum(phi - plo, 1)) + np.prod(np.maximum(qhi - qlo, 1)) - ov
            iou = ov / union
            if best is None or iou > best[0]:
                best = (iou, q)
        pairs.append((p, best[1], best[0]))
    return pairs


def _truth_config():
    """The default stock plus the sheet thicknesses the generated examples use, so that
    the comparison measures fitting, not the choice of stock."""
    from dataclasses import replace
    cfg = load_config()
    extra = dict(cfg.materials)
    base = cfg.materials["particleboard-white-18"]
    for t in (16.0, 20.0, 30.0):
        name = f"particleboard-test-{t:g}"
        extra[name] = replace(base, name=name, thickness_mm=t)
    return replace(cfg, materials=extra)


def _snap(thickness, material_kind, config):
    same = [m.thickness_mm for m in config.materials.values() if m.kind == material_kind]
    return min(same, key=lambda t: (abs(t - thickness), t))


# the lexer reads desk-legs-pedestal's back (18 mm, framed between the 50 mm back legs, its
# lower end beside the shelf's back edge) as 53 mm thick and grows the shelf into it, so the
# fit ends the shelf at the legs (400 wide, not 432): known, and strict, so a fix shows
DIMENSION_EXAMPLES = [pytest.param(n, marks=pytest.mark.xfail(
    strict=True, reason="lexer: a back framed between legs beside a shelf's edge"))
    if n == "desk-legs-pedestal" else n for n in PARSING_EXAMPLES]


@pytest.mark.parametrize("name", DIMENSION_EXAMPLES)
def test_example_dimensions_match_the_truth(name):
    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    config = _truth_config()
    _, kit = build_kit(str(EXAMPLES / f"{name}.obj"), AnalysisOptions(units="mm"), config,
                       nest_parts=False)
    truth = json.loads((EXAMPLES / f"{name}.parts.json").read_text())
    assert len(kit.parts) >= len(truth["parts"])
    for part, q, iou in _match(kit, truth):
        if part.completed:
            continue
        assert iou > 0.5, (part.label, q["name"], iou)
        assert part.name == q["name"] or {part.name, q["name"]} <= {"stretcher", "foot"}, \
            (part.label, q["name"])
        if part.supply == "purchased":
            continue
        mine = sorted(part.size_mm, reverse=True)
        real = sorted(q["size_mm"], reverse=True)
        mat = config.materials.get(part.material)
        if part.supply == "sheet" and not q.get("surface_only"):
            # thickness after snapping both to the stock sheets of the material's kind
            real[2] = _snap(real[2], mat.kind, config)
        if q.get("surface_only"):
            real[2] = mine[2]  # a surface has no thickness to compare
        for m, r in zip(mine, real):
            assert abs(m - r) <= 1.0, (part.label, mine, real)


@pytest.mark.parametrize("name", PARSING_EXAMPLES)
def test_example_kits_are_buildable(example_kits, name):
    _, kit, err = example_kits[name]
    assert err is None, err
    report = check(kit)
    assert report["interpenetrating_pairs"] == []
    assert report["loose_connectors"] == []
    assert report["islands"] == []
    assert report["holes_outside"] == [] and report["blind_too_deep"] == []
    assert report["not_coaxial"] == []
    assert report["worst_overlap_mm"] <= 0.1 and report["worst_connector_gap_mm"] <= 0.1
    assert report["connectors"] > 0 and report["holes"] >= report["connectors"]


def test_every_connector_drills_every_part_it_joins(example_kits):
    _, kit, _ = example_kits["billy"]
    parts = {p.id: p for p in kit.parts}
    for c in kit.connectors:
        holed = {pid for pid in c.parts if any(h.connector == c.id for h in parts[pid].holes)}
        drilled = [pid for pid in c.parts if parts[pid].supply != "purchased"]
        if c.type.startswith("shelf-pin"):
            assert holed == {c.parts[0]}  # the wall; the shelf rests on the pins
        else:
            assert holed == set(drilled), (c.id, c.type, holed, drilled)


@pytest.mark.parametrize("name", ["billy", "room-divider"])
def test_every_shelf_on_pins_rests_on_two_pins_under_it(example_kits, name):
    """Each shelf on pins has two, in front of and behind its middle, both under it: a
    double-faced unit's shelves are half as deep as the walls whose columns they miss."""
    _, kit, _ = example_kits[name]
    parts = {p.id: p for p in kit.parts}
    pins: dict = {}
    for c in kit.connectors:
        if c.type.startswith("shelf-pin"):
            pins.setdefault((c.parts[1], c.parts[0]), []).extend(c.positions_mm)
    assert pins
    shelves = {shelf for shelf, _ in pins}
    assert shelves == {p.id for p in kit.parts if p.name == "shelf"}
    for (shelf, wall), pts in pins.items():
        lo, hi = parts[shelf].box_kit()
        ys = sorted(p[1] for p in pts)
        assert len(ys) == 2 and ys[0] < (lo[1] + hi[1]) / 2 < ys[1], (shelf, wall, ys)
        assert all(lo[1] < y < hi[1] for y in ys), (shelf, wall, ys, lo[1], hi[1])


def test_an_open_unit_holds_its_sides_with_fixed_shelves_at_top_and_bottom(example_kits):
    """room-divider: no top or bottom of the grammar's; its highest and lowest boards are
    fixed shelves (doweled and cam-locked), every other shelf lies on pins."""
    _, kit, _ = example_kits["room-divider"]
    names = {p.id: p.name for p in kit.parts}
    boards = [p for p in kit.parts if p.name in ("shelf", "fixed-shelf")]
    z = {p.id: round(float(p.box_kit()[0][2])) for p in boards}
    ends = {min(z.values()), max(z.values())}
    assert {p.id for p in boards if p.name == "fixed-shelf"} == {k for k, v in z.items() if v in ends}
    for c in kit.connectors:
        if "fixed-shelf" in {names[q] for q in c.parts}:
            assert not c.type.startswith("shelf-pin"), c


@pytest.mark.parametrize("name", ["billy", "room-divider"])
def test_banded_edges_face_out_of_the_piece(example_kits, name):
    """Edge banding goes on the edges a viewer sees: the front plane of the piece, and in
    an open-backed room divider its back plane too, never the edges at its spine."""
    _, kit, _ = example_kits[name]
    lo = np.min([p.box_kit()[0] for p in kit.parts], axis=0)
    hi = np.max([p.box_kit()[1] for p in kit.parts], axis=0)
    planes = {"billy": [lo[1]], "room-divider": [lo[1], hi[1]]}[name]
    seen = set()
    for p in kit.parts:
        plo, phi = p.box_kit()
        for face in p.edge_banding:
            n = -(p.matrix[:3, :3] @ np.array(FACE_AXIS[face], float))
            assert abs(n[1]) > 0.9, (p.label, face)  # a front or back edge
            y = phi[1] if n[1] > 0 else plo[1]
            assert min(abs(y - q) for q in planes) <= 25.0, (p.label, face, y)
            seen.add(round(float(np.sign(n[1]))))
    assert seen == ({-1} if name == "billy" else {-1, 1})
    if name == "room-divider":
        shelves = [p for p in kit.parts if p.name == "shelf"]
        assert all(len(p.edge_banding) == 1 for p in shelves)


def test_two_parts_side_by_side_in_depth_are_named_front_and_back(example_kits):
    # room-divider: a kickboard at the front and one at the back, at one height
    _, kit, _ = example_kits["room-divider"]
    plinths = {p.label.split("-", 2)[-1]: p.box_kit()[0][1] for p in kit.parts if p.name == "plinth"}
    assert set(plinths) == {"front", "back"} and plinths["front"] < plinths["back"]


def test_holes_are_on_their_faces_and_point_inwards(example_kits):
    _, kit, _ = example_kits["billy"]
    for p in kit.parts:
        L, W, T = p.size_mm
        for h in p.holes:
            assert tuple(h.axis) == FACE_AXIS[h.face]
            k = int(np.argmax(np.abs(h.axis)))
            plane = 0.0 if h.axis[k] > 0 else (L, W, T)[k]
            assert abs(h.position_mm[k] - plane) < 1e-6


def test_transforms_are_rigid_and_parts_unique(example_kits):
    for name in PARSING_EXAMPLES:
        _, kit, _ = example_kits[name]
        labels = [p.label for p in kit.parts]
        assert len(labels) == len(set(labels))
        for p in kit.parts:
            m = p.matrix
            assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)
            assert abs(np.linalg.det(m[:3, :3]) - 1) < 1e-9
            if p.shape == "panel" and p.supply == "sheet":
                L, W, T = p.size_mm
                assert L >= W >= T > 0


def test_shelves_of_one_cabinet_come_out_equal(example_kits):
    _, kit, _ = example_kits["billy"]
    sides = [p for p in kit.parts if p.name == "side"]
    assert len(sides) == 2 and sides[0].size_mm == sides[1].size_mm
    shelves = {tuple(p.size_mm[:1]) for p in kit.parts if p.name in ("shelf", "top", "bottom")}
    assert len(shelves) == 1


def test_the_check_catches_a_broken_kit():
    kit = sample_kit()
    assert check(kit)["interpenetrating_pairs"] == []
    from dataclasses import replace
    moved = list(kit.parts)
    p = moved[2]  # the bottom, pushed into the left side
    t = np.array(p.transform)
    t[0][3] -= 10.0
    moved[2] = replace(p, transform=tuple(tuple(r) for r in t))
    bad = check(replace(kit, parts=tuple(moved)))
    assert bad["interpenetrating_pairs"] and not bad["ok"]


def test_axis_system_keeps_offsets_and_refuses_contradictions():
    s = AxisSystem(4)
    assert s.equal(1, 0, 18.0)
    assert s.equal(2, 1, 0.0)
    assert not s.equal(2, 0, 0.0)  # 2 is 18 above 0
    assert s.fix(0, 100.0)
    vals = s.solve(np.array([0.0, 0.0, 0.0, 5.0]), np.ones(4))
    assert vals[:3].tolist() == [100.0, 118.0, 118.0] and vals[3] == 5.0


def test_box_system_butt_joint():
    # a side 0..2 with 1.8 stock; a top measured 1..10 butting it: the top starts at the side
    s = BoxSystem(np.array([[0, 0, 0], [1, 0, 9]]), np.array([[2, 5, 10], [10, 5, 10]]))
    s.size(0, 0, 1.8, "t")
    s.equal_faces(1, False, 0, True, 0, "butt")
    lo, hi = s.solve()
    assert abs((hi[0, 0] - lo[0, 0]) - 1.8) < 1e-9 and abs(lo[1, 0] - hi[0, 0]) < 1e-9


def test_kit_json_is_deterministic(example_kits):
    from flatpack.kit import build_kit
    from flatpack.outdir import dumps
    from flatpack.pipeline import AnalysisOptions
    _, k1 = build_kit(str(EXAMPLES / "trestle-table.obj"), AnalysisOptions(units="mm"),
                      load_config(), nest_parts=False)
    _, k2 = build_kit(str(EXAMPLES / "trestle-table.obj"), AnalysisOptions(units="mm"),
                      load_config(), nest_parts=False)
    assert dumps(k1.to_json()) == dumps(k2.to_json())


def test_holes_stay_blind_and_never_run_into_another_connector():
    import numpy as np

    from flatpack.infer import Draft
    from flatpack.joints import HoleSink, frame_for
    d = Draft(key="p1", name="bottom", role="bottom", lo=np.array([0.0, 0.0, 0.0]),
              hi=np.array([800.0, 400.0, 12.0]), thickness_mm=12.0, thin_axis=2)
    sink = HoleSink(frames={"p1": frame_for(d, np.array([400.0, 200.0, 500.0]))},
                    parts={"p1": d})
    assert sink.add("p1", (34, 64, 12), (0, 0, -1), 15.0, 10.0, "C1", kind="housing")
    # a dowel from below, next to the cam housing from above: they would meet inside
    assert not sink.add("p1", (32, 53, 0), (0, 0, 1), 8.0, 12.0, "C2")
    assert "collide" in sink.problems[-1]
    # asked 12 mm deep into a 12 mm panel, a dowel hole stops 2 mm short of the far face
    assert sink.add("p1", (300, 53, 0), (0, 0, 1), 8.0, 12.0, "C2")
    h = sink.holes["p1"][-1]
    assert not h.through and h.depth_mm == 10.0
    # the holes of one connector position go in together or not at all
    e = Draft(key="p2", name="plinth", role="plinth", lo=np.array([0.0, 50.0, -80.0]),
              hi=np.array([800.0, 62.0, 0.0]), thickness_mm=12.0, thin_axis=1)
    sink.frames["p2"], sink.parts["p2"] = frame_for(e, np.array([400.0, 200.0, 500.0])), e
    before = len(sink.holes["p1"])
    assert not sink.add_all([("p2", (34, 56, 0), (0, 0, -1), 8.0, 20.0, "C3", "drill"),
                             ("p1", (34, 56, 0), (0, 0, 1), 8.0, 12.0, "C3", "drill")])
    assert len(sink.holes["p1"]) == before and "p2" not in sink.holes


def test_a_round_top_is_cut_as_the_ellipse_in_its_box_and_holes_keep_inside_it():
    from flatpack.joints import _in_ellipse
    from flatpack.kitmodel import Part, ellipse_outline, inside_outline
    part = Part(id="P1", label="T1-tabletop", role="top", name="tabletop", shape="profile",
                supply="sheet", size_mm=(900.0, 600.0, 25.0), cut_size_mm=(896.0, 596.0, 25.0),
                material="m", thickness_mm=25.0, transform=tuple(tuple(r) for r in np.eye(4)),
                edge_banding=("back", "front", "left", "right"))
    out = ellipse_outline(part)
    xs, ys = zip(*out, strict=True)
    assert (min(xs), max(xs), min(ys), max(ys)) == (2.0, 898.0, 2.0, 598.0)
    assert inside_outline(out, 450, 300, 20) and not inside_outline(out, 30, 30)
    assert not inside_outline(out, 450, 590, 20)  # inside, but too near the edge
    # the joiner keeps a hole (and its margin) inside the round face, not the box's corner
    assert _in_ellipse((450, 300), (900, 600), 6.5) and not _in_ellipse((40, 40), (900, 600), 6.5)


def test_bought_parts_of_one_size_to_the_millimetre_are_one_hardware_line():
    from flatpack.kitmodel import Kit, Part
    eye = tuple(tuple(r) for r in np.eye(4))

    def brace(pid, length):
        return Part(id=pid, label=f"T{pid[1:]}-stretcher", role="stretcher", name="stretcher",
                    shape="panel", supply="purchased", size_mm=(length, 98.0, 252.0),
                    cut_size_mm=(length, 98.0, 252.0), material="purchased", thickness_mm=252.0,
                    transform=eye)
    kit = Kit(name="k", object_type="table", source={}, grammar={}, parts=(
        brace("P1", 387.861), brace("P2", 387.6)), connectors=(), steps=())
    assert kit.hardware() == [{"type": "stretcher-388x252", "count": 2}]


def test_holes_crossing_in_a_thin_leg_collide():
    from flatpack.joints import _collide
    from flatpack.kitmodel import Hole
    size = (370.0, 15.0, 15.0)  # a 15 mm square leg
    front = Hole(face="front", position_mm=(349.5, 0.0, 7.5), axis=(0.0, 1.0, 0.0),
                 diameter_mm=8.0, depth_mm=13.0, connector="C1", through=False, kind="drill")
    side = Hole(face="bottom", position_mm=(349.5, 7.5, 0.0), axis=(0.0, 0.0, 1.0),
                diameter_mm=8.0, depth_mm=13.0, connector="C2", through=False, kind="drill")
    lower = Hole(face="bottom", position_mm=(320.0, 7.5, 0.0), axis=(0.0, 0.0, 1.0),
                 diameter_mm=8.0, depth_mm=13.0, connector="C3", through=False, kind="drill")
    assert _collide(front, side, size) and _collide(side, front, size)
    assert not _collide(front, lower, size)


def test_a_piece_stuck_on_a_front_is_screwed_to_it_and_a_shelf_is_not():
    from flatpack.joints import recipe_for
    # fronts are joined only by their hinges or drawer boxes, but a trim on a door (a knob
    # no rule took as a handle) must be fixed to it, or it is a part joined to nothing
    assert recipe_for("trim", "door")[0] == ["screw-3.5x16"]
    assert recipe_for("trim", "drawer")[0] == ["screw-3.5x16"]
    assert recipe_for("shelf", "door")[0] == []
    assert recipe_for("shelf", "post")[0] == ["screw-4x40"]


def test_a_door_with_its_handle_in_the_middle_is_hinged_on_a_wall_it_touches(tmp_path):
    # a TV bench: two outer cells with a door each, the open cell between them; the handles
    # sit in the middle of the doors, so they say nothing of the hinge side, and the right
    # door touches the right side only (its left edge clears the divider)
    import trimesh

    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    W, D, H, T, legs = 1500.0, 400.0, 450.0, 18.0, 100.0
    y0, yk = -D / 2, D / 2 - 3
    xi = W / 2 - T
    boxes = [((-W / 2, y0, legs), (-xi, yk, legs + H)), ((xi, y0, legs), (W / 2, yk, legs + H)),
             ((-xi, y0, legs), (xi, yk, legs + T)), ((-W / 2, y0, legs + H), (W / 2, D / 2, legs + H + T)),
             ((-W / 2, yk, legs), (W / 2, D / 2, legs + H))]
    boxes += [((x - 9, y0, legs + T), (x + 9, yk, legs + H)) for x in (-250, 250)]
    for a, b in ((-W / 2 + 1.5, -260.5), (260.5, W / 2 - 1.5)):
        boxes.append(((a, y0 - T, legs), (b, y0, legs + H + T)))
        mid = (a + b) / 2
        boxes.append(((mid - 50, y0 - T - 25, 400), (mid + 50, y0 - T, 412)))
    boxes += [((x, y, 0), (x + 40, y + 40, legs)) for x in (-W / 2, W / 2 - 40)
              for y in (y0, D / 2 - 40)]
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float)) for b in boxes])
    path = tmp_path / "tv-bench.obj"
    mesh.export(path)
    _, kit = build_kit(str(path), AnalysisOptions(furniture_type="cabinet", units="mm"),
                       load_config(None), nest_parts=False)
    doors = [p.id for p in kit.parts if p.role == "fdoor"]
    assert len(doors) == 2
    for d in doors:
        assert any(c.type.startswith("hinge") and d in c.parts for c in kit.connectors), d
    assert check(kit)["ok"]


def test_the_inner_door_of_a_pair_beside_a_divider_hangs_on_the_divider(tmp_path):
    # a 1200 wide cabinet, a divider in the middle and four push-to-open doors in a row, 10
    # mm apart (so that the voxels keep them apart): the inner two stand over the divider's
    # edge, beside the outer ones.  Only the divider has anything to screw their hinges to
    import trimesh

    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    W, D, H, T = 1200.0, 350.0, 700.0, 18.0
    boxes = carcass_boxes(W, D, H, dividers=(0.0,))
    y0 = -D / 2
    for a, b in ((-W / 2 + 1.5, -305.0), (-295.0, -5.0), (5.0, 295.0), (305.0, W / 2 - 1.5)):
        boxes.append(((a, y0 - T, 0.0), (b, y0, H)))
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float)) for b in boxes])
    path = tmp_path / "four-doors.obj"
    mesh.export(path)
    # with no handles the front is told by the user: the back is as plain as the doors
    options = AnalysisOptions(furniture_type="cabinet", units="mm", up="z", front="-y")
    _, kit = build_kit(str(path), options, load_config(None), nest_parts=False)
    doors = [p for p in kit.parts if p.role == "fdoor"]
    assert len(doors) == 4
    for d in doors:
        assert any(c.type.startswith("hinge") and d.id in c.parts for c in kit.connectors), d.label
    assert check(kit)["ok"]


@pytest.mark.parametrize("name", ["alve", "wardrobe", "desk-pedestal"])
def test_fronts_go_on_after_the_carcass_its_shelves_and_back(example_kits, name):
    # the derivation may reach the doors before a shelf, a rail or the back; a workshop
    # squares the carcass with its back and hangs the fronts last
    _, kit, _ = example_kits[name]
    names = {p.id: p.name for p in kit.parts}
    fronts = {"door", "drawer", "handle", "slide", "drawer-side", "drawer-back", "drawer-bottom"}
    is_front = [all(names[pid] in fronts for pid in s.parts) for s in kit.steps]
    assert any(is_front) and not all(is_front)
    first = is_front.index(True)
    assert all(is_front[first:]), [(s.title, f) for s, f in zip(kit.steps, is_front)]
    back = next(i for i, s in enumerate(kit.steps) if any(names[p] == "back" for p in s.parts))
    assert back < first
    # a handle goes on after the front it is screwed to (a drawer's front comes with its box)
    step_of = {pid: i for i, s in enumerate(kit.steps) for pid in s.parts}
    for c in kit.connectors:
        held = [p for p in c.parts if names[p] == "handle"]
        fronts_of = [p for p in c.parts if names[p] in ("door", "drawer")]
        for h in held:
            assert all(step_of[h] > step_of[f] for f in fronts_of), (c.id, h, fronts_of)


def _front(key, name, x0, x1, z0, z1, y=-220.0, t=20.0):
    from flatpack.infer import Draft
    return Draft(key=key, name=name, role="f" + name, lo=np.array([x0, y, z0]),
                 hi=np.array([x1, y + t, z1]))


def test_a_front_under_the_bottom_with_nothing_on_it_is_the_plinth():
    from flatpack.infer import Draft, classify_fronts
    bottom = Draft(key="p1", name="bottom", role="hb", lo=np.array([-432.0, -200.0, 60.0]),
                   hi=np.array([432.0, 200.0, 78.0]))
    side = Draft(key="p2", name="side", role="v", lo=np.array([-450.0, -200.0, 0.0]),
                 hi=np.array([-432.0, 200.0, 1200.0]))
    kick = _front("p3", "drawer", -432.0, 432.0, 0.0, 60.0, y=-200.0, t=18.0)
    low = _front("p4", "drawer", -448.0, 448.0, 63.0, 313.0)  # a real drawer over the bottom
    handle = Draft(key="p5", name="handle", role="fhandle", lo=np.array([-50.0, -250.0, 180.0]),
                   hi=np.array([50.0, -220.0, 192.0]))
    diags: list = []
    classify_fronts([bottom, side, kick, low, handle], diags, tol=10.0)
    assert (kick.name, kick.role) == ("plinth", "plinth")
    assert low.name == "drawer" and any(d["code"] == "I112" for d in diags)
    # with a handle on it, it is a front however low it sits
    kick2 = _front("p3", "drawer", -432.0, 432.0, 0.0, 60.0, y=-200.0, t=18.0)
    knob = Draft(key="p6", name="handle", role="fhandle", lo=np.array([-10.0, -230.0, 20.0]),
                 hi=np.array([10.0, -200.0, 40.0]))
    classify_fronts([bottom, side, kick2, knob], [], tol=10.0)
    assert kick2.name == "drawer"


def test_a_front_wider_than_any_door_and_its_hinges_span_is_a_drawer():
    # a bare 1300 x 366 front: the nearest real fronts are doors (38 cm door/drawer fronts),
    # but it is twice as wide as the widest real door, and hinges 80 mm from its ends would
    # span 206 mm.  A bare door about as wide as tall (a TV bench's, 489 x 468) stays a door.
    from flatpack.infer import classify_fronts
    wide = _front("p1", "door", -650.0, 650.0, 100.0, 466.0)
    tall = _front("p2", "door", -650.0, -203.0, 470.0, 1600.0)
    square = _front("p3", "door", 200.0, 689.0, 100.0, 568.0)
    classify_fronts([wide, tall, square], [])
    assert wide.name == "drawer" and "hinges could span" in wide.evidence[-1]
    assert tall.name == "door" and square.name == "door"


def _draft(key, name, lo, hi, thin):
    from flatpack.infer import Draft
    lo, hi = np.array(lo, float), np.array(hi, float)
    return Draft(key=key, name=name, role=name, lo=lo, hi=hi,
                 thickness_mm=float((hi - lo)[thin]), thin_axis=thin)


def _joined(drafts, joints):
    from flatpack.infer import SizedKit
    from flatpack.joints import Joiner
    sized = SizedKit(object_type="table", drafts=drafts, joints=joints, steps=[], diagnostics=[],
                     grammar={}, pitch_mm=5.0)
    j = Joiner(sized, load_config())
    j.run()
    return j


def test_a_top_set_between_its_sides_takes_the_cam_and_the_sides_the_bolts():
    # the grammar joins a desk's sides to its top as side>tabletop (the top on the sides);
    # as sized, the top sits between them, its ends against their faces: the top is the part
    # that butts, with the cam housings in its underside and the bores in its ends
    from flatpack.infer import Joint
    top = _draft("p1", "tabletop", (16, 0, 700), (1184, 600, 725), 2)
    left = _draft("p2", "side", (0, 0, 0), (16, 600, 725), 0)
    right = _draft("p3", "side", (1184, 0, 0), (1200, 600, 725), 0)
    j = _joined([top, left, right], [Joint("p2", "p1", 0, -1, "size"), Joint("p3", "p1", 0, 1, "size")])
    assert not j.sink.problems, j.sink.problems
    housings = [h for h in j.sink.holes["p1"] if h.kind == "housing"]
    assert len(housings) >= 4 and all(h.diameter_mm == 15.0 for h in housings)
    for side in ("p2", "p3"):
        holes = j.sink.holes[side]
        assert holes and not any(h.kind == "housing" for h in holes)
        # every hole in a side is in its inner face, none in its end
        assert len({h.face for h in holes}) == 1, holes


def test_parts_touching_along_an_edge_only_get_no_connector():
    # a hutch side standing on the desk's side, beside the top it was parsed onto
    from flatpack.infer import Joint
    top = _draft("p1", "tabletop", (16, 0, 700), (1184, 600, 725), 2)
    hutch = _draft("p4", "hutch-side", (1184, 300, 725), (1200, 600, 1100), 0)
    j = _joined([top, hutch], [Joint("p4", "p1", 2, 1, "size")])
    assert not j.sink.problems and not j.connectors and j.by_joint[("p4", "p1")] == []


def test_a_joint_too_narrow_for_its_dowel_takes_the_next_smaller_pin():
    # psb m904: the plant stand's legs meet its slats on 8 mm, and an 8 mm dowel needs 9:
    # its holes lay off the slats' faces (W301).  A 6 mm dowel fits; narrower still, a
    # screw through a thin part, then a panel pin; where even that would not reach, the
    # dowel is reported
    from flatpack.infer import Joint
    leg = _draft("p1", "leg", (0, 0, 0), (30, 30, 400), 2)
    slat = _draft("p2", "spindle", (22, 0, 400), (52, 30, 800), 2)  # 8 mm over the leg
    j = _joined([leg, slat], [Joint("p2", "p1", 2, 1, "size")])
    assert not j.sink.problems, j.sink.problems
    assert [c.type for c in j.connectors] == ["dowel-6x30"]
    assert "dowel-8x30 needs 9 mm of contact" in j.connectors[0].evidence[0]
    apron = _draft("p3", "apron", (0, 0, 100), (300, 6, 112), 1)  # 6 mm thick
    rail = _draft("p4", "apron", (0, 6, 100), (6, 200, 112), 0)  # meets it on 6 mm
    j = _joined([apron, rail], [Joint("p4", "p3", 1, 1, "size")])
    assert not j.sink.problems, j.sink.problems
    assert [c.type for c in j.connectors] == ["screw-3.5x16"]
    # a rim 6 mm high and 16 mm thick (psb m926): the screw would not reach through it
    # into the rail behind; a panel pin, glued, does
    rim = _draft("p6", "apron", (0, 0, 100), (300, 16, 106), 1)
    rail = _draft("p7", "apron", (0, 16, 100), (12, 200, 106), 0)
    j = _joined([rim, rail], [Joint("p7", "p6", 1, 1, "size")])
    assert not j.sink.problems, j.sink.problems
    assert [c.type for c in j.connectors] == ["nail-1.6x30"]
    assert "screw-3.5x16 through 16 mm would not reach" in " ".join(j.connectors[0].evidence)
    block = _draft("p5", "trim", (-25, 0, 370), (0, 5, 395), 0)  # 5 mm on a 30 mm leg
    j = _joined([leg, block], [Joint("p5", "p1", 0, -1, "size")])
    assert [c.type for c in j.connectors] == [] and j.sink.problems


def test_spare_shelf_pin_holes_give_way_to_the_next_shelfs_pins():
    # two shelves 96 mm apart (three System 32 steps) in one wall: the upper shelf's spare
    # holes reach down to where the lower shelf's own pins go
    from flatpack.infer import Joint
    wall = _draft("p1", "side", (0, 0, 0), (16, 400, 1000), 0)
    low = _draft("p2", "shelf", (16, 0, 400), (800, 400, 418), 2)
    high = _draft("p3", "shelf", (16, 0, 496), (800, 400, 514), 2)
    j = _joined([wall, low, high], [Joint("p3", "p1", 0, 1, "geometry"),
                                   Joint("p2", "p1", 0, 1, "geometry")])
    assert not j.sink.problems, j.sink.problems
    assert len(j.connectors) == 2


def test_a_back_stopping_short_of_the_sides_outer_faces_grows_to_cover_their_edges():
    # the IKEA BILLY model's back is drawn to its groove's width: 2 mm onto each 12 mm
    # side's rear edge, too little for a screw; it grows out to the sides' outer faces
    from flatpack.infer import overlay_inset_backs
    left = _draft("p1", "side", (-423, -205, 0), (-411, 195, 1965), 0)
    right = _draft("p2", "side", (411, -205, 0), (423, 195, 1965), 0)
    top = _draft("p3", "top", (-411, -205, 1953), (411, 195, 1965), 2)
    bottom = _draft("p4", "bottom", (-411, -205, 96), (411, 195, 108), 2)
    back = _draft("p5", "back", (-413, 195, 96), (413, 198, 1965), 1)
    diags: list = []
    overlay_inset_backs([left, right, top, bottom, back], [], 5.0, diags)
    assert list(back.lo) == [-423, 195, 96] and list(back.hi) == [423, 198, 1965]
    assert [d["code"] for d in diags] == ["I134"]


def test_a_top_lying_on_its_sides_with_its_ends_partly_over_their_edges_covers_them():
    # psb m771's hutch top: its ends 5 and 3.5 mm over the edges of 18 mm sides.  It lies on
    # both sides' ends (the least overlap, to the millimetre, decides the axis), and goes
    # out to their outer faces, so the dowels in the middle of each edge go into it
    from flatpack.infer import Joint, contact_axis, fit
    top = _draft("p1", "hutch-top", (-360.2, -11, 912), (360.8, 186, 940), 2)
    left = _draft("p5", "hutch-side", (-373.1, -11, 472), (-355.2, 186, 912), 0)
    right = _draft("p6", "hutch-side", (357.3, -11, 472), (375.1, 186, 905), 0)
    assert contact_axis(top, left, 8.9) == contact_axis(top, right, 8.9) == (2, 1)
    diags: list = []
    fit([top, left, right], [Joint("p1", "p5", 2, 1, "default"),
                             Joint("p1", "p6", 2, 1, "default")], 6.0, diags)
    assert top.lo[0] == pytest.approx(left.lo[0]) and top.hi[0] == pytest.approx(right.hi[0])
    assert left.hi[2] == pytest.approx(top.lo[2]) and right.hi[2] == pytest.approx(top.lo[2])


def test_every_pin_fits_its_holes_and_a_too_long_one_is_refused(tmp_path, monkeypatch):
    # a pin blind at both ends longer than its two holes holds the parts apart: the M8
    # hanger bolt was 60 mm for a 14 mm insert and 30 mm in the leg, so every table's
    # legs stood 16 mm off its top
    import shutil

    from flatpack import joints
    cons, _ = joints.connector_catalog()
    for name, c in cons.items():
        if c["kind"] == "pin" and c["depth_face_mm"] > 0:
            assert c["depth_face_mm"] + c["depth_end_mm"] >= c["length_mm"], name
    bad = tmp_path / "catalog"
    shutil.copytree(joints.CATALOG_DIR, bad)
    text = (bad / "connectors.toml").read_text(encoding="utf-8")
    (bad / "connectors.toml").write_text(text.replace(
        "length_mm = 44.0", "length_mm = 60.0", 1), encoding="utf-8")
    monkeypatch.setattr(joints, "CATALOG_DIR", bad)
    joints.connector_catalog.cache_clear()
    try:
        with pytest.raises(InputError, match="hanger-bolt-m8: 60 mm long"):
            joints.connector_catalog()
    finally:
        monkeypatch.undo()
        joints.connector_catalog.cache_clear()


def test_a_dowel_in_holes_shallower_than_it_is_long_is_cut_to_them(tmp_path):
    # aprons 12 mm thick glued on the legs' outer faces: a dowel goes 10 mm into the apron
    # (2 mm short of its far face) and 15 into the leg (short of the other apron's dowel),
    # 25 mm for a 30 mm dowel; the assembler is told to cut each to 24 mm (I303)
    import trimesh

    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    W, H, L, A, T = 600.0, 720.0, 40.0, 12.0, 25.0
    z0 = H - T - 80
    boxes = [((-W / 2, -W / 2, H - T), (W / 2, W / 2, H)),
             ((-W / 2, -W / 2, z0), (W / 2, -W / 2 + A, H - T)),
             ((-W / 2, W / 2 - A, z0), (W / 2, W / 2, H - T)),
             ((-W / 2, -W / 2 + A, z0), (-W / 2 + A, W / 2 - A, H - T)),
             ((W / 2 - A, -W / 2 + A, z0), (W / 2, W / 2 - A, H - T))]
    boxes += [((x, y, 0), (x + L, y + L, H - T)) for x in (-W / 2 + A, W / 2 - A - L)
              for y in (-W / 2 + A, W / 2 - A - L)]
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float)) for b in boxes])
    path = tmp_path / "apron-table.obj"
    mesh.export(path)
    _, kit = build_kit(str(path), AnalysisOptions(furniture_type="table", units="mm"),
                       load_config(None), nest_parts=False)
    parts = {p.id: p for p in kit.parts}
    notes = {d.message.split(":")[0]: d.message for d in kit.diagnostics if d.code == "I303"}
    short = 0
    for c in kit.connectors:
        if c.type != "dowel-8x30":
            continue
        room = sum(min(h.depth_mm for h in parts[k].holes if h.connector == c.id) for k in c.parts)
        if room < 29.5:
            short += 1
            assert notes.get(c.id, "").endswith(f"cut each to {int(room) - 1} mm"), (c.id, room, notes)
            assert c.cut_mm == int(room) - 1 and c.to_json()["cut_length_mm"] == c.cut_mm
        else:
            assert c.id not in notes and c.cut_mm is None and "cut_length_mm" not in c.to_json()
    assert short >= 4 and len(notes) == short
    # the step that fits them says so: "4x dowel-8x30, cut to 24 mm"
    from flatpack.booklet import build_pages, load_template
    from flatpack.booklet.model import step_count_text
    template = load_template()
    steps = [page for page in build_pages(kit, template) if page.kind == "step"]
    shown = [item for page in steps for item in page.hardware if item[1] is not None]
    assert sum(n for _, _, n in shown) == sum(c.count for c in kit.connectors if c.cut_mm)
    assert {length for _, length, _ in shown} == {c.cut_mm for c in kit.connectors if c.cut_mm}
    texts = {t for page in steps for t in page.texts()}
    for typ, length, n in shown:
        assert step_count_text(template.words, typ, length, n) in texts
        assert f"cut to {length:g} mm" in step_count_text(template.words, typ, length, n)


def test_a_short_joint_holds_two_dowels_where_they_fit():
    from flatpack.joints import spread
    # a 60 mm rail's end: two 8 mm dowels at its thirds (a diameter from the ends, two
    # from each other); a 40 mm one has room for one only, in the middle
    assert spread(0.0, 60.0, 32.0, 152.4, 2, 8.0) == [20.0, 40.0]
    assert spread(0.0, 40.0, 32.0, 152.4, 2, 8.0) == [20.0]
    assert spread(0.0, 60.0, 32.0, 152.4, 2) == [30.0]  # no pin size: as before
    assert spread(0.0, 60.0, 32.0, 152.4, 1, 8.0) == [30.0]
    assert len(spread(0.0, 600.0, 32.0, 152.4, 2, 8.0)) == 4  # long joints as before


def test_a_shelf_spans_from_wall_to_wall_not_end_to_end():
    from flatpack.infer import WALLS, _free_span
    # a 1164 mm hutch shelf over a divider at its middle (examples/desk-hutch.obj): two
    # spans of 573 mm, under particleboard's 610; a divider standing clear of it, or one
    # only at its front edge, carries none of it
    shelf = _draft("p3", "hutch-shelf", (-582, 47, 1050), (582, 297, 1068), 2)
    under = _draft("p13", "hutch-divider", (-9, 47, 750), (9, 297, 1050), 0)
    assert "hutch-divider" in WALLS
    assert _free_span(shelf, [under]) == pytest.approx(582.0)
    apart = _draft("p13", "hutch-divider", (-9, 47, 750), (9, 297, 1000), 0)
    assert _free_span(shelf, [apart]) == pytest.approx(1164.0)
    edge = _draft("p13", "hutch-divider", (-9, 47, 750), (9, 80, 1050), 0)
    assert _free_span(shelf, [edge]) == pytest.approx(1164.0)
    over = _draft("p14", "hutch-divider", (291, 47, 1068), (309, 297, 1382), 0)
    assert _free_span(shelf, [under, over]) == pytest.approx(582.0)
    assert _free_span(shelf, [over]) == pytest.approx(882.0)


@pytest.mark.parametrize("height", [293.0, 497.0])
def test_doors_on_both_faces_of_a_divider_stagger_their_hinges(height):
    # examples/desk-hutch-doors.obj: two doors meet over a hutch divider, each hinged on
    # one of its faces; the second door's plates landed on the first's and it was left
    # unhinged (exit 5).  At 0.58 of its size (as its mm file is read without units) the
    # doors are 293 mm high: two plate spacings inwards crossed the other hinge's plates
    from flatpack.infer import Joint
    div = _draft("p1", "hutch-divider", (-9, 20, 400), (9, 320, 420 + height), 0)
    left = _draft("p2", "door", (-200, 2, 410), (-1, 20, 410 + height), 1)
    right = _draft("p3", "door", (1, 2, 410), (200, 20, 410 + height), 1)
    left.hinge, right.hinge = "right", "left"
    j = _joined([div, left, right], [Joint("p2", "p1", 0, 1, "default"),
                                     Joint("p1", "p3", 0, 1, "geometry")])
    assert not j.sink.problems, j.sink.problems
    hinged = [c for c in j.connectors if c.type.startswith("hinge")]
    assert sorted(c.parts for c in hinged) == [("p1", "p2"), ("p1", "p3")]
    plates = j.sink.holes["p1"]
    assert len(plates) == 8 and len({h.face for h in plates}) == 2  # 2 x 2 plates a face


def test_a_front_too_shallow_for_a_drawer_box_is_hung_as_a_door(tmp_path):
    # a hutch 260 mm deep: its lower cells closed by fronts wider than tall, read as
    # drawer fronts, but the shortest slide is 254 mm and wants 12.7 mm behind it.  With
    # no box behind them they were joined to nothing and the kit was refused (exit 5);
    # they are hung as doors on the walls beside them, as a flap over the cell is
    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    M = example_generator()
    base = M.desk_hutch()
    parts = [p for p in base.parts if not p.name.startswith("hutch")]
    top = next(p for p in parts if p.name == "tabletop")
    W, zh, yb = top.hi[0] - top.lo[0] - 40, top.hi[2], top.hi[1]
    T, y1, H = 18.0, yb - 3.0, 1350.0
    yh, xi = y1 - 260.0, W / 2 - T
    side = M.box("hutch-side", "hutch-side-left", (-W / 2, yh, zh), (-xi, y1, H - T))
    shelf = M.box("hutch-shelf", "hutch-shelf-left", (-xi, yh, 1050.0), (-T / 2, y1, 1068.0))
    front = M.box("door", "front-left", (-W / 2 + 2, yh - 18, zh + 2), (-1.5, yh, 1059.0))
    knob = M.box("handle", "knob-left", (-60.0, yh - 43, 950.0), (-30.0, yh - 18, 980.0))
    parts += [side, M.mirror_x(side, "hutch-side-right"), shelf, M.mirror_x(shelf, "hutch-shelf-right"),
              M.box("hutch-top", "hutch-top", (-W / 2 - 20, yh - 20, H - T), (W / 2 + 20, y1, H)),
              M.box("hutch-divider", "hutch-divider", (-T / 2, yh, zh), (T / 2, y1, H - T)),
              M.box("hutch-back", "hutch-back", (-W / 2, y1, zh), (W / 2, yb, H - T)),
              front, M.mirror_x(front, "front-right"), knob, M.mirror_x(knob, "knob-right")]
    model = M.Model("shallow-fronts", "table", "", (), up="z", front="-y", offset=(0, 0, 0),
                    parts=tuple(parts))
    path = tmp_path / "shallow-fronts.obj"
    path.write_text(M.obj_text(model))
    _, kit = build_kit(str(path), AnalysisOptions(furniture_type="table", units="mm"),
                       load_config(None), nest_parts=False)
    fronts = [p for p in kit.parts if p.role in ("fdoor", "fdrawer")]
    assert len(fronts) == 2 and all(p.role == "fdoor" for p in fronts), [p.role for p in fronts]
    for p in fronts:
        assert sum(c.count for c in kit.connectors if p.id in c.parts and c.type.startswith("hinge")) >= 2
    assert sum(d.code == "W231" and "hung as a door" in d.message for d in kit.diagnostics) == 2


def _kitchen_base(legs_inset: float = 40.0) -> list:
    """A 600 x 560 x 820 base cabinet on four 40 x 40 x 100 mm legs set in under its bottom,
    a kickboard clipped to the front legs, a drawer over a door, a shelf and a back (Z up,
    front -y, mm)."""
    W, D, T, z0 = 600.0, 560.0, 18.0, 100.0
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    boxes = [((x0, y0, z0), (x0 + T, y1, 820)), ((x1 - T, y0, z0), (x1, y1, 820)),
             ((x0 + T, y0, 820 - T), (x1 - T, y1, 820)), ((x0 + T, y0, z0), (x1 - T, y1, z0 + T)),
             ((x0 + T, y0, 400), (x1 - T, y1, 418)), ((x0, y1, z0), (x1, y1 + 3, 820)),
             ((x0, y0 + legs_inset - 18, 0), (x1, y0 + legs_inset, z0)),  # kickboard
             ((x0, y0 - T, z0), (x1, y0, 657)), ((x0, y0 - T, 660), (x1, y0, 820)),
             ((-70, y0 - T - 25, 780), (70, y0 - T, 792)), ((228, y0 - T - 25, 588), (252, y0 - T, 612))]
    boxes += [((x, y, 0), (x + 40, y + 40, z0)) for x in (x0 + legs_inset, x1 - legs_inset - 40)
              for y in (y0 + legs_inset, y1 - legs_inset - 40)]
    return boxes


def _kit_of(tmp_path, boxes, name: str, **options):
    import trimesh

    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=np.array(b, float))
                                     for b in boxes])
    path = tmp_path / f"{name}.obj"
    mesh.export(path)
    return build_kit(str(path), AnalysisOptions(units="mm", **options), load_config(None),
                     nest_parts=False)


def test_a_cabinet_on_short_feet_stands_on_legs_screwed_on_where_bolts_would_meet_cams(tmp_path):
    # its feet, under three times as tall as they are wide, lex as blocks: legs, not
    # plinths or wheels.  Set in under the cam housings of the bottom's joints to the
    # sides, each leg's hanger bolt would meet a cam's bore: it is screwed on with a plate
    _, kit = _kit_of(tmp_path, _kitchen_base(), "kitchen-base", furniture_type="cabinet")
    names = sorted(p.name for p in kit.parts if p.name in ("leg", "plinth", "wheel"))
    assert names == ["leg"] * 4 + ["plinth"], names
    hw = {h["type"]: h["count"] for h in kit.hardware()}
    assert hw.get("leg-plate-40") == 4 and "hanger-bolt-m8" not in hw, hw
    assert sum("screwed on with a mounting plate" in d.message for d in kit.diagnostics) == 4


def test_a_cabinet_on_short_legs_is_made_as_a_cabinet(tmp_path):
    # by its proportions a kitchen base is nearer a table; it parsed as one while its sides
    # could be spindles standing on its bottom.  A spindle stands under the top, not beside
    # it, so the table reading fails and the cabinet is made at once
    analysis, kit = _kit_of(tmp_path, _kitchen_base(), "kitchen-base")
    assert analysis.parse.furniture_type == "cabinet"
    assert "I140" not in [d.code for d in kit.diagnostics]


def test_when_the_nearest_type_would_not_go_together_the_next_that_parsed_is_made(monkeypatch):
    # alve parses as a cabinet and, second, as a table.  Were the cabinet's parts not to go
    # together (verify reports them apart), the table reading is made, and the kit says why
    import flatpack.verify as verify
    from flatpack.kit import build_kit
    from flatpack.pipeline import AnalysisOptions
    real = verify.check

    def check(kit):
        report = real(kit)
        if not any(p.name == "tabletop" for p in kit.parts):  # the cabinet reading
            report = dict(report, ok=False, islands=[kit.parts[0].id])
        return report
    monkeypatch.setattr(verify, "check", check)
    analysis, kit = build_kit(str(EXAMPLES / "alve.obj"), AnalysisOptions(units="mm"),
                              load_config(None), nest_parts=False)
    assert analysis.parse.furniture_type == "table"
    notes = [d for d in kit.diagnostics if d.code == "I140"]
    assert len(notes) == 1 and "parts joined to nothing" in notes[0].message


def test_a_closed_wall_cabinet_first_laid_on_its_side_is_made_standing(tmp_path):
    # 800 x 350 x 700, two doors with knobs near their lower edges, a shelf, a back: closed
    # on every side, it scores best lying on its side, where it parses as two drawers over
    # a divider that runs into the top.  The parts would not go together, so the next best
    # up axis is tried, and there it is a cabinet with two doors and a shelf
    W, D, H, T = 800.0, 350.0, 700.0, 18.0
    x0, x1, y0, y1 = -W / 2, W / 2, -D / 2, D / 2
    boxes = [((x0, y0, 0), (x0 + T, y1, H)), ((x1 - T, y0, 0), (x1, y1, H)),
             ((x0 + T, y0, 0), (x1 - T, y1, T)), ((x0 + T, y0, H - T), (x1 - T, y1, H)),
             ((x0 + T, y0, 340), (x1 - T, y1, 358)), ((x0, y1, 0), (x1, y1 + 3, H)),
             ((x0, y0 - T, 0), (-2, y0, H)), ((2, y0 - T, 0), (x1, y0, H))]
    boxes += [((x - 12, y0 - T - 25, 48), (x + 12, y0 - T, 72)) for x in (-40.0, 40.0)]
    analysis, kit = _kit_of(tmp_path, boxes, "wall-cabinet")
    assert analysis.placed.up == "z"
    names = sorted(p.name for p in kit.parts if not p.completed)
    assert names.count("door") == 2 and names.count("shelf") == 1, names


def test_a_drawer_in_a_table_apron_runs_on_slides_on_spacers_on_the_side_aprons(tmp_path):
    # a side table's drawer front stands in its front apron's place, between the legs, with
    # no box drawn.  The side aprons, flush with the 40 mm legs' outer faces, lie 22 mm
    # outside the opening (18 mm stock): a 22 mm solid spacer on each takes the slide at the
    # opening's edge, glued and screwed through from inside, and the box runs between them
    _, kit = _kit_of(tmp_path, side_table_boxes(), "side-table", furniture_type="table")
    assert not [d for d in kit.diagnostics if d.code.startswith("W23")], kit.diagnostics
    by = {p.id: p for p in kit.parts}
    names = sorted(p.name for p in kit.parts if p.completed)
    assert names == ["drawer-back", "drawer-bottom"] + ["drawer-side"] * 2 + \
        ["slide"] * 2 + ["slide-spacer"] * 2, names
    spacers = [p for p in kit.parts if p.name == "slide-spacer"]
    assert all(p.thickness_mm == 22.0 and p.supply == "solid" for p in spacers)
    for sp in spacers:
        held = [c for c in kit.connectors if sp.id in c.parts]
        kinds = sorted({(c.type, by[next(x for x in c.parts if x != sp.id)].name) for c in held})
        assert kinds == [("screw-4x30", "apron"), ("slide-screw-3.5x16", "slide")], kinds
        # the screw runs through the spacer, not through the apron's visible outer face
        into = {h.through for h in sp.holes if h.connector in
                {c.id for c in held if c.type == "screw-4x30"}}
        apron = by[next(x for c in held if c.type == "screw-4x30" for x in c.parts if x != sp.id)]
        out = {h.through for h in apron.holes if h.connector in
               {c.id for c in held if c.type == "screw-4x30"}}
        assert into == {True} and out == {False}
    # the box goes through the opening between the front legs, clear of them
    legs = [p for p in kit.parts if p.name == "leg"]
    box = [p for p in kit.parts if p.name in ("drawer-side", "drawer-back", "drawer-bottom")]
    inner = (max(p.box_kit()[1][0] for p in legs if p.box_kit()[1][0] < 0),
             min(p.box_kit()[0][0] for p in legs if p.box_kit()[0][0] > 0))
    assert inner[0] + 13 <= min(p.box_kit()[0][0] for p in box) + 0.05
    assert max(p.box_kit()[1][0] for p in box) <= inner[1] - 13 + 0.05


def test_a_desk_drawer_between_thick_legs_runs_on_runners_between_the_legs(tmp_path):
    # a writing desk 1200 x 600 on 50 mm legs: its side aprons lie 32 mm outside the
    # opening, too far for a spacer a 30 mm screw holds.  A runner between the front and
    # the back leg each side, its inner face at the opening's edge, takes the slide.  The
    # knob, lexed a voxel short of the front (its neck runs into the front's slab), is
    # still screwed onto it, and the top keeps its depth
    _, kit = _kit_of(tmp_path, side_table_boxes(W=1200.0, D=600.0, H=750.0, L=50.0, front_gap=0.0),
                     "desk",
                     furniture_type="table")
    assert not [d for d in kit.diagnostics if d.code.startswith("W23")], kit.diagnostics
    by = {p.id: p for p in kit.parts}
    runners = [p for p in kit.parts if p.name == "runner"]
    assert len(runners) == 2 and not [p for p in kit.parts if p.name == "slide-spacer"]
    for r in runners:
        held = sorted((c.type, by[next(x for x in c.parts if x != r.id)].name)
                      for c in kit.connectors if r.id in c.parts)
        assert held == [("dowel-8x30", "leg")] * 2 + [("slide-screw-3.5x16", "slide")], held
    legs = [p for p in kit.parts if p.name == "leg"]
    inner = max(p.box_kit()[1][0] for p in legs if p.box_kit()[1][0] < 0)
    left = next(r for r in runners if r.box_kit()[0][0] < 0)
    assert abs(left.box_kit()[1][0] - inner) < 0.5
    front = next(p for p in kit.parts if p.name == "drawer")
    handle = next(p for p in kit.parts if p.name == "handle")
    assert [c.type for c in kit.connectors if set(c.parts) == {front.id, handle.id}] == \
        ["handle-screw-m4"]
    top = next(p for p in kit.parts if p.name == "tabletop")
    assert abs(top.box_kit()[1][1] - top.box_kit()[0][1] - 600.0) < 1.0


def test_a_drawer_front_between_two_table_legs_with_no_side_aprons_is_a_false_front(tmp_path):
    # with no side panel or side apron either side there is nothing for slides, so it is
    # fixed between the legs and keeps its knob, screwed on from behind
    _, kit = _kit_of(tmp_path, side_table_boxes(side_aprons=False), "side-table",
                     furniture_type="table")
    w230 = [d for d in kit.diagnostics if d.code == "W230"]
    assert len(w230) == 1 and "false front" in w230[0].message
    front = next(p for p in kit.parts if p.id in w230[0].parts)
    assert front.name == "apron"
    handle = next(p for p in kit.parts if p.name == "handle")
    held = [c for c in kit.connectors if set(c.parts) == {front.id, handle.id}]
    assert [c.type for c in held] == ["handle-screw-m4"]


def test_holes_from_both_faces_of_a_divider_do_not_meet(tmp_path):
    # a TV unit on a plinth: two drawers side by side over a divider, a shelf each side of
    # it at one height.  The slides and the shelf pins on the divider's two faces would
    # have their holes meet inside its 18 mm: the second face's go half a System 32
    # pitch (16 mm) along, and every hole is made
    W, D = 1200.0, 400.0
    boxes = carcass_boxes(W, D, 390.0, z0=60.0, shelves=(180.0,), dividers=(0.0,))
    boxes.append(((-W / 2 + 18, -D / 2, 0), (W / 2 - 18, -D / 2 + 18, 60)))  # the plinth
    for a, b in ((-W / 2, -2.0), (2.0, W / 2)):
        boxes.append(((a, -D / 2 - 18, 260), (b, -D / 2, 450)))
        boxes.append((((a + b) / 2 - 60, -D / 2 - 43, 350), ((a + b) / 2 + 60, -D / 2 - 18, 362)))
    _, kit = _kit_of(tmp_path, boxes, "tv-unit", furniture_type="cabinet")
    assert not [d for d in kit.diagnostics if d.code == "W301"], kit.diagnostics
    divider = next(p for p in kit.parts if p.name == "divider")
    by = {c.id: c for c in kit.connectors}
    faces = {}
    for h in divider.holes:
        if by[h.connector].type in ("shelf-pin-5", "slide-screw-3.5x16"):
            faces.setdefault((by[h.connector].type, h.face), []).append(h)
    assert sorted(faces) == [("shelf-pin-5", "bottom"), ("shelf-pin-5", "top"),
                             ("slide-screw-3.5x16", "bottom"), ("slide-screw-3.5x16", "top")]
    assert len(faces[("slide-screw-3.5x16", "bottom")]) == len(faces[("slide-screw-3.5x16", "top")]) == 3
    for c in kit.connectors:
        if c.type == "shelf-pin-5" and divider.id in c.parts:
            assert c.count == 2, c
    # no two holes from opposite faces overlap and together reach through the divider
    bottom = [h for k, hs in faces.items() if k[1] == "bottom" for h in hs]
    top = [h for k, hs in faces.items() if k[1] == "top" for h in hs]
    for h in bottom:
        for g in top:
            apart = np.hypot(h.position_mm[0] - g.position_mm[0], h.position_mm[1] - g.position_mm[1])
            if apart < (h.diameter_mm + g.diameter_mm) / 2:
                assert h.depth_mm + g.depth_mm < divider.thickness_mm, (h, g)


def test_aprons_either_side_of_a_middle_leg_stay_two(tmp_path):
    # a dining table 1800 x 900 on six 60 mm legs, a middle pair flush with the aprons'
    # faces.  The two aprons of each long side grow together through the middle leg's
    # voxels; cut at the leg again, each is dowelled into it, and the leg stays where it
    # is drawn, not set behind one long apron
    W, D, H = 1800.0, 900.0, 750.0
    a, b, c, d = -W / 2 + 40, W / 2 - 40, -D / 2 + 40, D / 2 - 40
    boxes = [((-W / 2, -D / 2, H - 30), (W / 2, D / 2, H))]
    boxes += [((x, y, 0), (x + 60, y + 60, H - 30)) for x in (a, b - 60) for y in (c, d - 60)]
    boxes += [((-30, c, 0), (30, c + 60, H - 30)), ((-30, d - 60, 0), (30, d, H - 30))]
    boxes += [((a + 60, c, H - 130), (-30, c + 20, H - 30)), ((30, c, H - 130), (b - 60, c + 20, H - 30)),
              ((a + 60, d - 20, H - 130), (-30, d, H - 30)), ((30, d - 20, H - 130), (b - 60, d, H - 30)),
              ((a, c + 60, H - 130), (a + 20, d - 60, H - 30)), ((b - 20, c + 60, H - 130), (b, d - 60, H - 30))]
    _, kit = _kit_of(tmp_path, boxes, "dining-table", furniture_type="table")
    by = {p.id: p for p in kit.parts}
    aprons = [p for p in kit.parts if p.name == "apron"]
    assert len(aprons) == 6, [p.label for p in aprons]
    legs = [p for p in kit.parts if p.name == "leg"]
    middle = [p for p in legs if abs(p.box_kit()[0][0] + 30) < 1.0]
    assert len(middle) == 2
    for leg in middle:
        near = c if leg.box_kit()[0][1] < 0 else d - 60
        assert abs(leg.box_kit()[0][1] - near) < 1.0, leg.box_kit()
        dowelled = [by[x].name for cn in kit.connectors if leg.id in cn.parts
                    for x in cn.parts if x != leg.id and cn.type == "dowel-8x30"]
        assert dowelled == ["apron", "apron"], dowelled
