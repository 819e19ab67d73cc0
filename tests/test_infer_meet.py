"""The rules that make a loose model's parts meet (docs/expert-rules.md, 'Making the parts
meet'), each on the smallest arrangement that needs it."""

from __future__ import annotations

import numpy as np

from flatpack.infer import (
    Draft,
    Joint,
    _split_fronts,
    close_support_gaps,
    drop_open_joints,
    fit,
    join_islands,
    joints_from_parse,
    overlay_inset_backs,
    remove_overlaps,
    shape_curved_trims,
)
from flatpack.joints import recipe_for, recipe_names


def box(key, name, lo, hi, **kw):
    return Draft(key=key, name=name, role=name, lo=np.array(lo, float), hi=np.array(hi, float), **kw)


def _surface_top_on_legs(leg_top):
    top = box("p1", "tabletop", (-400, -400, 411), (400, 400, 411.7), surface_only=True,
              thickness_mm=25.0, supply="sheet", thin_axis=2)
    legs = [box(f"p{i}", "leg", (x, y, 0), (x + 50, y + 50, leg_top), supply="solid",
                section_mm=(50.0, 50.0), thin_axis=2)
            for i, (x, y) in enumerate([(-300, -300), (250, -300), (-300, 250), (250, 250)], start=2)]
    return top, legs


def test_a_top_modelled_as_its_upper_face_grows_down_to_the_legs_ending_under_it():
    # the legs end 11 mm under the surface: the surface is the top's upper face
    top, legs = _surface_top_on_legs(400.0)
    fit([top] + legs, [], pitch=5.0, diags=[])
    assert abs(top.hi[2] - 411.7) < 0.5 and abs(top.size[2] - 25.0) < 1e-6
    # legs that reach the surface: it is the face the parts end at, the top grows up
    # from it; so too over legs far below (a frame between them, not modelled)
    for leg_top in (411.0, 300.0):
        top, legs = _surface_top_on_legs(leg_top)
        fit([top] + legs, [], pitch=5.0, diags=[])
        assert top.hi[2] > 430.0 and abs(top.size[2] - 25.0) < 1e-6


def test_a_leg_short_of_the_top_is_lengthened_and_joined():
    top = box("p1", "tabletop", (-500, -300, 706), (500, 300, 730))
    leg = box("p2", "leg", (-480, -280, 0), (-440, -240, 700))
    far = box("p3", "leg", (440, 240, 0), (480, 280, 650))  # 56 mm short: a design, not a gap
    joints, diags = [], []
    close_support_gaps([top, leg, far], joints, pitch=5.0, diags=diags)
    assert leg.hi[2] == 706 and far.hi[2] == 650
    assert [(j.a, j.b, j.axis, j.side) for j in joints] == [("p2", "p1", 2, -1)]
    assert [d["code"] for d in diags] == ["I125"]


class _Parse:
    def __init__(self, joints):
        self.joints = joints


class _Analysis:
    def __init__(self, joints):
        self.parse = _Parse(joints)


def test_an_end_butts_only_the_nearest_part():
    top = box("p1", "tabletop", (-300, -300, 572), (300, 300, 590), primitives=(1,))
    apron = box("p2", "apron", (-300, -300, 541), (-282, 300, 572), primitives=(2,))
    # drawn up through the apron to the top, as downloaded models have it
    spindle = box("p3", "spindle", (-298, -20, 150), (-284, 0, 572), primitives=(3,))
    drafts = [top, apron, spindle]
    joints = joints_from_parse(drafts, _Analysis([[3, 2, "g"], [3, 1, "default"], [2, 1, "g"]]),
                               tol=5.0)
    ends = {(j.a, j.b) for j in joints}
    assert ("p3", "p2") in ends and ("p3", "p1") not in ends and ("p2", "p1") in ends


def test_stretchers_at_a_corner_leg_keep_their_joints_to_the_leg():
    leg = box("p1", "leg", (-395, -330, 0), (-365, -300, 486), primitives=(1,))
    along_x = box("p2", "stretcher", (-388, -321, 440), (397, -306, 455), primitives=(2,))
    along_y = box("p3", "stretcher", (-388, -321, 440), (-373, 308, 455), primitives=(3,))
    joints = joints_from_parse([leg, along_x, along_y],
                               _Analysis([[2, 1, "g"], [3, 1, "g"], [2, 3, "default"]]), tol=8.9)
    pairs = {(j.a, j.b) for j in joints}
    assert {("p2", "p1"), ("p3", "p1")} <= pairs  # both butt the leg
    assert ("p2", "p3") not in pairs  # they only meet inside it


def test_a_rail_along_a_leg_is_not_cut_to_nothing():
    leg = box("p1", "leg", (-395, -330, 0), (-365, -300, 486))
    rail = box("p2", "stretcher", (-392, -318, 440), (-377, 312, 455))
    # the derivation says the rail butts the leg across its thickness (x): that cut
    # would leave nothing; cutting its end (y) keeps the rail
    remove_overlaps([leg, rail], [Joint("p2", "p1", 0, 1, "g")], [])
    assert min(rail.size) >= 15 - 1e-9
    assert rail.lo[1] == -300


def test_a_bought_lattice_gives_way_to_the_legs_it_runs_between():
    # psb m892: a wire lattice between four legs, bought (2% of its box filled); its box
    # reaches over the legs.  The legs keep their length; the lattice's box is cut
    legs = [box(f"p{i}", "leg", (x, y, 0), (x + 15, y + 15, 370), supply="solid")
            for i, (x, y) in enumerate([(-254, -212), (248, -212), (-254, 205), (248, 205)], 1)]
    lattice = box("p5", "stretcher", (-264, -226, 15), (273, 227, 309), supply="purchased",
                  fill=0.02)
    remove_overlaps(legs + [lattice], [Joint("p1", "p5", 2, 1, "g")], [])
    for leg in legs:
        assert leg.lo[2] == 0 and leg.hi[2] == 370
        ov = np.minimum(leg.hi, lattice.hi) - np.maximum(leg.lo, lattice.lo)
        assert not np.all(ov > 0.1)
    assert lattice.size[0] >= 480 and lattice.size[1] >= 400  # cut between the legs


def test_a_part_left_apart_is_joined_to_what_it_touches():
    side = box("p1", "side", (0, 0, 0), (18, 400, 700))
    trim = box("p2", "trim", (18, 0, 650), (40, 400, 700))
    door = box("p3", "door", (-2, -20, 0), (400, 0, 700))
    joints, diags = [], []
    join_islands([side, trim, door], joints, tol=5.0, diags=diags)
    assert [(j.a, j.b) for j in joints] == [("p2", "p1")] or [(j.a, j.b) for j in joints] == [("p1", "p2")]
    assert all("door" not in (j.a, j.b) for j in joints)


def test_a_part_joined_across_a_small_gap_is_made_to_meet_it():
    side = box("p1", "side", (0, 0, 0), (18, 400, 700), thickness_mm=18, thin_axis=0)
    trim = box("p2", "trim", (18.3, 0, 650), (40, 400, 700), supply="solid")
    joints = []
    join_islands([side, trim], joints, tol=5.0, diags=[])
    assert len(joints) == 1
    assert trim.lo[0] == 18 and side.hi[0] == 18  # the smaller part moved, not the panel


def _feet_blocks_shelf(shelf_z):
    # a block (section 172 x 101 mm, snapped from the voxels) on each foot under one
    # shelf; the right foot came out 1 mm thinner than its mirror
    feet = [box(f"f{i}", "foot", (x, 0, 0), (x + 36, 172, h), supply="solid", thin_axis=1,
                section_mm=(36.0, h)) for i, (x, h) in enumerate(((0, 50), (700, 49)))]
    blocks = [box(f"b{i}", "leg", (x, 0, 49), (x + 36, 172, 150), supply="solid", thin_axis=0,
                  section_mm=(172.0, 101.0)) for i, x in enumerate((0, 700))]
    shelf = box("s", "shelf", (0, -20, shelf_z), (736, 180, shelf_z + 18), thickness_mm=18)
    joints = [Joint(f"b{i}", f"f{i}", 2, 1, "g") for i in range(2)]
    joints += [Joint("s", f"b{i}", 2, 1, "g") for i in range(2)]
    return feet, blocks, shelf, joints


def test_a_solid_held_at_both_ends_takes_the_length_the_joints_leave():
    feet, blocks, shelf, joints = _feet_blocks_shelf(151.0)
    diags = []
    fit(feet + blocks + [shelf], joints, pitch=5.0, diags=diags)
    for f, b in zip(feet, blocks):
        assert abs(b.lo[2] - f.hi[2]) < 1e-6 and abs(b.hi[2] - shelf.lo[2]) < 1e-6
    assert [f.size[2] for f in feet] == [50, 49] and abs(shelf.size[2] - 18) < 1e-6
    assert not [d for d in diags if d["code"] == "W210"]


def test_joints_that_would_squeeze_a_solid_to_half_its_section_do_not_win():
    feet, blocks, shelf, joints = _feet_blocks_shelf(90.0)
    fit(feet + blocks + [shelf], joints, pitch=5.0, diags=[])
    assert [round(float(b.size[2]), 6) for b in blocks] == [101, 101]


def test_a_joint_across_a_gap_is_dropped_and_the_part_joined_to_what_it_touches():
    rail = box("p1", "stretcher", (0, 0, 400), (700, 20, 420), supply="solid")
    leg = box("p2", "leg", (-40, 0, 0), (0, 40, 460), supply="solid")
    trim = box("p3", "trim", (0, 0, 280), (30, 15, 340), supply="solid")  # 60 mm under the rail
    joints, diags = [Joint("p3", "p1", 2, -1, "attachment"), Joint("p1", "p2", 0, 1, "g")], []
    drop_open_joints([rail, leg, trim], joints, diags)
    assert [(j.a, j.b) for j in joints] == [("p1", "p2")] and diags[0]["code"] == "I129"
    join_islands([rail, leg, trim], joints, tol=5.0, diags=diags)
    assert {j.a for j in joints} | {j.b for j in joints} == {"p1", "p2", "p3"}


def _carcass(back_lo, back_hi, back_t=3.0):
    return [box("p1", "side", (-400, -200, 0), (-382, 200, 800), thin_axis=0),
            box("p2", "side", (382, -200, 0), (400, 200, 800), thin_axis=0),
            box("p3", "bottom", (-382, -200, 0), (382, 200, 18)),
            box("p4", "top", (-382, -200, 782), (382, 200, 800)),
            box("p5", "shelf", (-382, -200, 400), (382, 197, 418)),
            box("p6", "back", back_lo, back_hi, thin_axis=1, thickness_mm=back_t)]


def test_a_back_set_in_between_the_sides_is_laid_over_their_rear_edges():
    drafts = _carcass((-382, 197, 18), (382, 200, 782))  # on its edges only
    joints = [Joint("p6", "p1", 0, 1, "g"), Joint("p6", "p4", 2, -1, "g"),
              Joint("p5", "p6", 1, -1, "g")]
    diags = []
    overlay_inset_backs(drafts, joints, tol=5.0, diags=diags)
    back = drafts[-1]
    assert list(back.lo) == [-400, 200, 0] and list(back.hi) == [400, 203, 800]
    pairs = {(j.a, j.b, j.axis, j.side) for j in joints}
    assert {("p1", "p6", 1, -1), ("p2", "p6", 1, -1), ("p3", "p6", 1, -1),
            ("p4", "p6", 1, -1)} <= pairs
    assert ("p6", "p1", 0, 1) not in pairs and ("p5", "p6", 1, -1) in pairs  # the shelf still butts it
    assert [d["code"] for d in diags] == ["I128"]
    # a back already over the rear edges stays as it is
    drafts = _carcass((-400, 200, 0), (400, 203, 800))
    joints = [Joint("p1", "p6", 1, -1, "g")]
    overlay_inset_backs(drafts, joints, tol=5.0, diags=[])
    assert list(drafts[-1].lo) == [-400, 200, 0] and len(joints) == 1


def test_a_back_thick_enough_for_dowels_stays_between_the_sides_and_is_dowelled():
    # a 28 mm board between the sides (psb m845) is a carcass panel: it stays where the
    # model has it, and the parts it meets take the carcass's dowels, not a back's 16 mm
    # screws through 28 mm; the shelf resting against it still has no connector
    drafts = _carcass((-382, 172, 18), (382, 200, 782), back_t=28.0)
    joints = [Joint("p1", "p6", 0, 1, "g"), Joint("p4", "p6", 1, -1, "g"),
              Joint("p5", "p6", 1, -1, "g")]
    before = list(joints)
    diags = []
    overlay_inset_backs(drafts, joints, tol=5.0, diags=diags)
    by = {d.key: d for d in drafts}
    assert list(by["p6"].lo) == [-382, 172, 18] and list(by["p6"].hi) == [382, 200, 782]
    assert joints == before and diags == []
    assert recipe_for(*recipe_names(by["p1"], by["p6"]))[0] == ["dowel-8x30"]
    assert recipe_for(*recipe_names(by["p4"], by["p6"]))[0] == ["dowel-8x30"]
    assert recipe_names(by["p5"], by["p6"]) == ("shelf", "back")
    thin = _carcass((-400, 200, 0), (400, 203, 800))
    assert recipe_names(thin[0], thin[-1]) == ("side", "back")
    assert recipe_for("side", "back")[0] == ["screw-3.5x16"]


def test_slides_each_drawer_and_the_doors_are_steps_of_their_own():
    parts = [box("p1", "shelf", (0, 0, 0), (1, 1, 1)),
             box("p2", "door", (0, 0, 0), (1, 1, 1)),
             box("p3", "drawer", (0, 0, 0), (1, 1, 1)),
             box("g1", "drawer-side", (0, 0, 0), (1, 1, 1), parent="p3"),
             box("g2", "slide", (0, 0, 0), (1, 1, 1), parent="p3"),
             box("p4", "drawer", (0, 0, 0), (1, 1, 1)),
             box("g3", "drawer-back", (0, 0, 0), (1, 1, 1), parent="p4")]
    by = {d.key: d for d in parts}
    steps = _split_fronts([d.key for d in parts], by)
    assert steps == [["p1"], ["g2"], ["p3", "g1"], ["p4", "g3"], ["p2"]]
    assert _split_fronts(["p1"], by) == [["p1"]]


def test_verify_names_what_would_not_go_together():
    from dataclasses import replace

    from flatpack.samplekit import sample_kit
    from flatpack.verify import check, problems
    kit = sample_kit()
    before = check(kit)
    assert before["degenerate_parts"] == [] and kit.parts[0].id not in before["islands"]
    flat = replace(kit.parts[0], size_mm=(kit.parts[0].size_mm[0], kit.parts[0].size_mm[1], 0.0))
    alone = replace(kit, parts=(flat,) + kit.parts[1:],
                    connectors=tuple(c for c in kit.connectors if kit.parts[0].id not in c.parts))
    r = check(alone)
    assert not r["ok"] and r["degenerate_parts"] == [flat.id] and r["islands"]
    line = problems(r)
    assert "parts of no thickness" in line and "joined to nothing" in line and flat.id in line
    # named as the cut list names them, where the kit gives its labels
    named = problems(r, {p.id: p.label for p in alone.parts})
    assert flat.label in named and flat.id not in named.replace(flat.label, "")


def _parsed(fills, joints):
    """What shape_curved_trims reads of an analysis: the parse's joints, the fill of each
    primitive."""
    prims = type("Prims", (), {"by_id": lambda self, pid: type("Prim", (), {"fill": fills[pid]})()})
    parse = type("Parse", (), {"joints": joints, "graph": type("G", (), {"primitives": prims()})()})
    return type("Analysis", (), {"parse": parse()})()


def test_a_curved_trim_is_shaped_into_its_leg_with_the_pads_under_it():
    # a leg standing off the floor on a bent foot (a thinly filled block) with a pad under
    # it; a solid cap on the leg's side stays a trim of its own
    leg = box("p2", "leg", (0, 0, 100), (40, 40, 700), primitives=(2,))
    foot = box("p3", "trim", (-60, -60, 12), (40, 40, 100), primitives=(3,))
    pad = box("p4", "trim", (-70, -70, 0), (-30, -30, 12), primitives=(4,))
    cap = box("p5", "trim", (40, 0, 600), (50, 40, 700), primitives=(5,))
    top = box("p1", "tabletop", (-300, -300, 700), (300, 300, 725), primitives=(1,))
    analysis = _parsed({1: 1.0, 2: 1.0, 3: 0.1, 4: 0.8, 5: 0.9},
                       [[3, 2, "attachment"], [4, 2, "attachment"], [5, 2, "attachment"],
                        [2, 1, "default"]])
    diags = []
    left = shape_curved_trims([top, leg, foot, pad, cap], analysis, tol=7.5, diags=diags)
    assert [d.key for d in left] == ["p1", "p2", "p5"]
    assert leg.lo[2] == 0 and leg.hi[2] == 700 and leg.lo[0] == 0  # along its length only
    assert [d["code"] for d in diags] == ["I131"] and set(diags[0]["parts"]) == {"p2", "p3", "p4"}


def test_a_sliver_of_contact_does_not_hold_a_part():
    # a bracket touching a leg along 5 mm of its corner is joined to nothing by that: it
    # is joined to the plate above it, which it meets face to face
    leg = box("p2", "leg", (-97, -97, 0), (-57, -57, 423))
    plate = box("p3", "trim", (-140, -140, 423), (-72, -72, 428))
    block = box("p4", "trim", (-117, -117, 399), (-92, -92, 423))
    joints = [Joint("p4", "p2", 0, -1, "attachment"), Joint("p3", "p2", 2, 1, "default")]
    join_islands([leg, plate, block], joints, tol=7.5, diags=[])
    assert ("p4", "p3") in {(j.a, j.b) for j in joints} or ("p3", "p4") in {(j.a, j.b) for j in joints}


def test_the_rim_pieces_of_a_round_top_are_shaped_into_it():
    # the lexer squares a disc top into a middle board with caps either side, and cuts the
    # rim under it into pieces: the top reaches out over the caps, the rim is its edge
    top = box("p1", "tabletop", (-388, -396, 385), (388, 396, 447), shape="profile", primitives=(1,))
    caps = [box("p2", "trim", (-419, -91, 385), (-388, 91, 447), primitives=(2,)),
            box("p3", "trim", (388, -91, 385), (419, 91, 447), primitives=(3,))]
    rim = box("p4", "trim", (-132, -410, 370), (132, -380, 386), primitives=(4,))
    leg = box("p5", "leg", (-239, -239, 0), (-177, -177, 385), primitives=(5,))
    analysis = _parsed({1: 0.8, 2: 0.9, 3: 0.9, 4: 0.6, 5: 1.0},
                       [[2, 1, "attachment"], [3, 1, "attachment"], [4, 1, "attachment"],
                        [5, 1, "default"]])
    diags = []
    left = shape_curved_trims([top, *caps, rim, leg], analysis, tol=7.5, diags=diags)
    assert [d.key for d in left] == ["p1", "p5"]
    assert (top.lo[0], top.hi[0], top.lo[2], top.hi[2]) == (-419, 419, 385, 447)
    assert top.lo[1] == -410  # out to the rim, across its plane only


def test_a_thick_top_mostly_air_in_its_box_is_made_solid_and_said_to_be_doubtful():
    # psb m918: a 49 mm top with 60 mm aprons set in under it, lexed as one 103 mm board
    # filling 56% of its box; a top as thick and full (a butcher block) is not doubted
    from flatpack.config import load_config
    from flatpack.infer import assign_materials
    for fill, codes in ((0.56, ["W204"]), (0.97, [])):
        top = box("p1", "tabletop", (-724, -350, 430), (724, 350, 533), fill=fill)
        diags = []
        assign_materials([top], load_config(), "table", diags, None)
        assert top.supply == "solid" and abs(top.thickness_mm - 103) < 1
        assert [d["code"] for d in diags] == codes
        assert not codes or "fills 56% of its box" in diags[0]["message"]


def test_a_part_that_is_mostly_air_in_its_box_is_bought_not_cut_from_a_block():
    from flatpack.config import load_config
    from flatpack.infer import assign_materials
    brace = box("p6", "stretcher", (-126, -104, 32), (126, -6, 420), fill=0.02)
    rail = box("p7", "stretcher", (-126, -104, 0), (126, -89, 15))
    assign_materials([brace, rail], load_config(), "table", [], None)
    assert brace.supply == "purchased" and "bought" in brace.evidence[-1]
    assert rail.supply == "solid"


def test_a_strip_across_the_joint_line_of_two_parts_slides_onto_one():
    # a plinth strip set in under a cabinet's side, 8 mm under the side and 8 mm under the
    # bottom between the sides: neither contact holds a dowel; it slides onto one of them,
    # the bottom when the slides are equal (toward the middle, inside the outline)
    side = box("p1", "side", (-385, -238, 81), (-369, 228, 2233), supply="sheet", thin_axis=0)
    bottom = box("p2", "bottom", (-369, -238, 81), (369, 228, 97), supply="sheet")
    other = box("p3", "side", (369, -238, 81), (385, 228, 2233), supply="sheet", thin_axis=0)
    strip = box("p4", "plinth", (-377, -184, 0), (-361, 228, 81), supply="sheet", thin_axis=0)
    joints = [Joint("p2", "p1", 0, 1, "default"), Joint("p2", "p3", 0, -1, "default")]
    diags = []
    join_islands([side, bottom, other, strip], joints, tol=21.0, diags=diags)
    assert (strip.lo[0], strip.hi[0]) == (-369, -353)
    assert {"p4"} & {k for j in joints for k in (j.a, j.b)}
    assert "I132" in [d["code"] for d in diags]


def test_a_part_the_joints_stand_on_another_is_not_held_on_the_floor():
    # a divider grown down through the plinth block it stands on: it is cut back to the
    # block, instead of the block being squeezed flat under it
    block = box("p1", "plinth", (-700, -230, 0), (700, 230, 184), supply="solid",
                section_mm=(460.0, 184.0), thin_axis=0)
    divider = box("p2", "divider", (-250, -228, 0), (-222, 200, 472), supply="sheet",
                  thickness_mm=28.0, thin_axis=0)
    bottom = box("p3", "bottom", (-700, -230, 472), (700, 200, 500), supply="sheet",
                 thickness_mm=28.0)
    joints = [Joint("p2", "p1", 2, 1, "geometry"), Joint("p2", "p3", 2, -1, "geometry")]
    fit([block, divider, bottom], joints, pitch=13.7, diags=[])
    assert abs(block.hi[2] - 184) < 0.5 and abs(divider.lo[2] - 184) < 0.5


def test_a_small_piece_inside_another_part_is_that_part():
    # a collar the lexer cut out of the bottom of a turned leg, and a bead inside its foot
    leg = box("p2", "leg", (-268, -268, 33), (-228, -228, 585), primitives=(2,))
    foot = box("p3", "trim", (-272, -272, 0), (-226, -226, 32), primitives=(3,))
    collar = box("p4", "trim", (-258, -241, 29), (-237, -230, 40), primitives=(4,))
    bead = box("p5", "trim", (-264, -241, 10), (-233, -233, 18), primitives=(5,))
    analysis = _parsed({2: 0.3, 3: 0.3, 4: 0.64, 5: 0.8},
                       [[3, 2, "attachment"], [4, 2, "attachment"], [5, 2, "attachment"]])
    left = shape_curved_trims([leg, foot, collar, bead], analysis, tol=5.7, diags=[])
    assert [d.key for d in left] == ["p2", "p3"]
    assert leg.lo[2] == 33 and foot.hi[2] == 32  # neither grows: the pieces were inside


def test_a_rail_end_inside_a_leg_is_the_leg_whatever_role_the_grammar_gave_it():
    # the end of a rail run through a leg's top, cut off by the side rail crossing it
    # (psb m894): parsed as an apron of its own, joined to nothing once the aprons are fitted
    leg = box("p6", "leg", (-329, -334, 0), (-278, -283, 352), primitives=(6,))
    stub = box("p4", "apron", (-329, -320, 276), (-317, -282, 353), primitives=(4,))
    rail = box("p10", "apron", (-278, -320, 276), (279, -282, 353), primitives=(10,))
    diags = []
    left = shape_curved_trims([leg, stub, rail], _parsed({6: 1.0, 4: 1.0, 10: 1.0}, []),
                              tol=5.8, diags=diags)
    assert [d.key for d in left] == ["p6", "p10"]
    assert [d["code"] for d in diags] == ["I131"] and diags[0]["parts"] == ["p4", "p6"]
    # inside a box mostly air (a lattice brace's box round the legs), a part stays a part
    left = shape_curved_trims([leg, stub, rail], _parsed({6: 0.02, 4: 1.0, 10: 1.0}, []),
                              tol=5.8, diags=[])
    assert [d.key for d in left] == ["p6", "p4", "p10"]
    # and so does a part too large to be a piece of the other (a rail as long as the leg)
    long = box("p4", "stretcher", (-329, -320, 0), (-300, -282, 300), primitives=(4,))
    left = shape_curved_trims([leg, long], _parsed({6: 1.0, 4: 1.0}, []), tol=5.8, diags=[])
    assert [d.key for d in left] == ["p6", "p4"]
    # or a rail whose box grew half into the top above it (FREDRIK's rails under its top)
    top = box("p1", "tabletop", (-686, -349, 664), (686, 349, 686), primitives=(1,))
    rail = box("p2", "stretcher", (-548, -223, 642), (548, -201, 686), primitives=(2,))
    left = shape_curved_trims([top, rail], _parsed({1: 1.0, 2: 1.0}, []), tol=7.6, diags=[])
    assert [d.key for d in left] == ["p1", "p2"]


def test_a_leg_ending_inside_the_apron_band_of_a_thin_top_reaches_the_top():
    top = box("p1", "tabletop", (-266, -266, 608), (266, 266, 614))
    apron = box("p2", "apron", (-278, -272, 577), (-264, 272, 611))
    leg = box("p3", "leg", (-268, -268, 33), (-228, -228, 585))
    loose = box("p4", "leg", (228, 228, 33), (268, 268, 585))  # no apron beside it
    joints = []
    close_support_gaps([top, apron, leg, loose], joints, pitch=3.8, diags=[])
    assert leg.hi[2] == 608 and loose.hi[2] == 585


def test_a_surface_top_over_a_surface_board_rests_on_it():
    from flatpack.infer import stack_surface_panels
    # a round top's face 21 mm above a mounting board's face: 25 + 18 mm of stock cannot
    # both fit there, so the top rests on the board and the fit moves the board down
    top = box("p1", "tabletop", (-394, -394, 450), (394, 394, 450.5), surface_only=True,
              thickness_mm=25.0, supply="sheet", thin_axis=2)
    board = box("p2", "shelf", (-171, -147, 429), (171, 145, 429.5), surface_only=True,
                thickness_mm=18.0, supply="sheet", thin_axis=2)
    shelf = box("p3", "shelf", (-171, -147, 100), (171, 145, 118), thickness_mm=18.0,
                supply="sheet", thin_axis=2)  # far below: room for both
    joints, diags = [], []
    stack_surface_panels([top, board, shelf], joints, tol=7.4, diags=diags)
    assert [(j.a, j.b, j.axis, j.side) for j in joints] == [("p1", "p2", 2, 1)]
    fit([top, board, shelf], joints, pitch=4.9, diags=[])
    assert abs(top.lo[2] - board.hi[2]) < 0.01
    assert top.size[2] == 25.0 and board.size[2] == 18.0


def test_a_bottom_longer_than_a_sheet_is_cut_on_the_dividers_that_stand_on_it():
    # a grid bookcase 3 m wide: its bottom runs on under three dividers; it is made of two
    # pieces meeting along the far face of a divider, which stands wholly on the first
    from flatpack.config import load_config
    from flatpack.infer import split_oversize
    config = load_config()
    mat = config.stock["carcass"]
    T = 18.0
    bottom = box("p1", "bottom", (0, 0, 0), (3000, 400, T), material=mat, thin_axis=2)
    divs = [box(f"p{i}", "divider", (x, 0, T), (x + T, 400, 700), material=mat, thin_axis=0)
            for i, x in enumerate((741.0, 1491.0, 2241.0), start=2)]
    joints = [Joint(d.key, "p1", 2, 1, "parse") for d in divs]
    drafts, diags = [bottom] + divs, []
    split_oversize(drafts, joints, config, tol=10.0, diags=diags)
    pieces = sorted((d for d in drafts if d.name == "bottom"), key=lambda d: d.lo[0])
    sheet = max(config.material(mat).sheet_mm)
    assert len(pieces) == 2 and all(p.size[0] <= sheet for p in pieces)
    cut = pieces[0].hi[0]
    assert cut == divs[2].hi[0] and pieces[1].lo[0] == cut  # the furthest divider that fits
    assert [d["code"] for d in diags] == ["I130"]
    # every divider is joined to the one piece it stands on, none along an edge
    on = {(j.a, j.b) for j in joints}
    assert on == {("p2", pieces[0].key), ("p3", pieces[0].key), ("p4", pieces[0].key)}
    # with no divider to meet on, the bottom stays whole (verify reports it)
    lone = box("p1", "bottom", (0, 0, 0), (3000, 400, T), material=mat, thin_axis=2)
    drafts = [lone]
    split_oversize(drafts, [], config, tol=10.0, diags=[])
    assert drafts == [lone]


def test_a_back_is_cut_on_the_carrier_whose_pieces_fit_the_sheet():
    # a back 1968 x 1627 over a divider two thirds across and a shelf three fifths up: cut
    # on the divider, one piece would be 1303 x 1627, too large every way for a 2440 x 1220
    # sheet; cut on the shelf, both pieces fit (psb m855 stopped with exit 5)
    from flatpack.config import load_config
    from flatpack.infer import split_oversize
    config = load_config()
    back_mat = config.stock["back"]
    T = 18.0
    back = box("p1", "back", (0, 400, 0), (1968, 403, 1627), material=back_mat, thin_axis=1)
    div = box("p2", "divider", (1294, 0, 0), (1312, 400, 980), material=config.stock["carcass"],
              thin_axis=0)
    shelf = box("p3", "shelf", (0, 0, 967), (1968, 400, 967 + T), material=config.stock["carcass"],
                thin_axis=2)
    drafts = [back, div, shelf]
    split_oversize(drafts, [], config, tol=10.0, diags=[])
    pieces = sorted((d for d in drafts if d.name == "back"), key=lambda d: d.lo[2])
    L, W = config.material(back_mat).sheet_mm
    assert len(pieces) == 2
    assert all(max(p.size[0], p.size[2]) <= L and min(p.size[0], p.size[2]) <= W for p in pieces)
    assert abs(pieces[0].hi[2] - (967 + T / 2)) < 1e-6  # on the shelf


def test_a_shelf_a_divider_is_fixed_to_is_a_fixed_shelf():
    from flatpack.infer import fix_carrying_shelves
    mid = box("p1", "shelf", (0, 0, 700), (1000, 400, 718), thin_axis=2)
    div = box("p2", "divider", (491, 0, 718), (509, 400, 1400), thin_axis=0)
    loose = box("p3", "shelf", (18, 0, 1000), (491, 400, 1018), thin_axis=2)  # on pins
    joints = [Joint("p2", "p1", 2, 1, "parse"), Joint("p3", "p2", 0, -1, "parse")]
    diags: list = []
    fix_carrying_shelves([mid, div, loose], joints, diags)
    assert (mid.name, loose.name) == ("fixed-shelf", "shelf")
    assert [d["code"] for d in diags] == ["I113"]
