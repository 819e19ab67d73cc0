"""A small, complete kit built by hand: a fixture for the exporters' tests.

A 600 x 300 x 800 mm cabinet: two sides, a top and a bottom between them on
dowels and cam locks, an adjustable shelf on four pins, a nailed back, one door
on two cup hinges with a bought handle, four solid legs on hanger bolts.  The
hole positions follow the same conventions as ``joints`` (kit-format.md), so
exporters can be developed and tested before and independently of the analysis.
"""

from __future__ import annotations

import numpy as np

from .kitmodel import Connector, Hole, Kit, Part, Step, rigid

W, D, H = 600.0, 300.0, 800.0
T = 18.0
LEG = 100.0


def _panel(pid, label, role, name, size, rot, origin, material="particleboard-white-18",
           holes=(), banding=("front",), grain="none", supply="sheet"):
    L, Wd, Th = size
    cut = (L - (1.0 if "left" in banding else 0) - (1.0 if "right" in banding else 0),
           Wd - (1.0 if "front" in banding else 0) - (1.0 if "back" in banding else 0), Th)
    return Part(id=pid, label=label, role=role, name=name, shape="panel", supply=supply,
                size_mm=size, cut_size_mm=cut, material=material, thickness_mm=Th,
                transform=rigid(rot, origin), grain=grain, edge_banding=tuple(banding),
                holes=tuple(holes))


def sample_kit() -> Kit:
    parts, conns = [], []
    z0 = LEG
    # sides: part x -> kit +z (height), part y -> kit y (depth), part z -> kit x (thickness);
    # the inner face of each side is its part face z = 0 (its "bottom")
    rot_left = np.column_stack([(0, 0, 1), (0, 1, 0), (-1, 0, 0)]).astype(float)
    rot_right = np.column_stack([(0, 0, 1), (0, -1, 0), (1, 0, 0)]).astype(float)
    # left side occupies x in [-W/2, -W/2+T]: origin at part (0,0,0) -> kit (-W/2+T, -D/2, z0)
    left_origin = (-W / 2 + T, -D / 2, z0)
    right_origin = (W / 2 - T, D / 2, z0)
    # horizontal panels between the sides: part x -> kit x, y -> kit y, z -> kit z
    rot_h = np.eye(3)
    inner = W - 2 * T

    # --- parts
    side_holes_l, side_holes_r, bottom_holes, top_holes = [], [], [], []
    cid = 0
    steps_conns = {1: [], 2: [], 3: [], 4: [], 5: []}

    def new_cid():
        nonlocal cid
        cid += 1
        return f"C{cid:02d}"

    # carcass joints: bottom (z in [z0, z0+T]) and top (z in [z0+H-T, z0+H])
    for h_name, hz, hole_list, hid in (("bottom", z0, bottom_holes, "P03"),
                                       ("top", z0 + H - T, top_holes, "P04")):
        for side_pid, is_left, side_list in (("P01", True, side_holes_l),
                                             ("P02", False, side_holes_r)):
            x_face = -W / 2 + T if is_left else W / 2 - T
            dowels, cams = [], []
            for y_kit in (-D / 2 + 32.0, D / 2 - 32.0):
                dowels.append((x_face, y_kit, hz + T / 2))
            for y_kit in (-D / 2 + 64.0, D / 2 - 64.0):
                cams.append((x_face, y_kit, hz + T / 2))
            axis = (1.0, 0.0, 0.0) if is_left else (-1.0, 0.0, 0.0)  # from the side into the panel
            c_d = new_cid()
            c_c = new_cid()
            conns.append(Connector(id=c_d, type="dowel-8x30", parts=(side_pid, hid),
                                   positions_mm=tuple(dowels), axis=axis, joint=f"side-{h_name}"))
            conns.append(Connector(id=c_c, type="cam-lock-15", parts=(side_pid, hid),
                                   positions_mm=tuple(cams), axis=axis, joint=f"side-{h_name}"))
            steps_conns[1].extend([c_d, c_c])
            for (_, y, z), cc, kind in [(p, c_d, "dowel") for p in dowels] + \
                                       [(p, c_c, "cam") for p in cams]:
                # side: inner face; left side's inner face is part bottom (z=0) since part z -> kit -x
                sz = z - z0  # part x of the side = height
                sy = (y + D / 2) if is_left else (D / 2 - y)
                if kind == "dowel":
                    side_list.append(Hole("bottom", (sz, sy, 0.0), (0, 0, 1), 8.0, 12.0, cc))
                else:
                    side_list.append(Hole("bottom", (sz, sy, 0.0), (0, 0, 1), 5.0, 11.0, cc))
                # horizontal panel: end face (left x=0 or right x=L) at the side
                hx = 0.0 if is_left else inner
                hy = y + D / 2
                face = "left" if is_left else "right"
                ax_in = (1.0, 0.0, 0.0) if is_left else (-1.0, 0.0, 0.0)
                if kind == "dowel":
                    hole_list.append(Hole(face, (hx, hy, T / 2), ax_in, 8.0, 20.0, cc))
                else:
                    hole_list.append(Hole(face, (hx, hy, T / 2), ax_in, 8.0, 34.0, cc))
                    hx2 = 34.0 if is_left else inner - 34.0
                    face2 = "top" if h_name == "bottom" else "bottom"
                    ax2 = (0.0, 0.0, -1.0) if face2 == "top" else (0.0, 0.0, 1.0)
                    zf = T if face2 == "top" else 0.0
                    hole_list.append(Hole(face2, (hx2, hy, zf), ax2, 15.0, 12.5, cc,
                                          kind="housing"))
    # shelf pins at mid height
    pins = new_cid()
    zs = z0 + 400.0
    pin_pos = []
    for is_left, side_list in ((True, side_holes_l), (False, side_holes_r)):
        x_face = -W / 2 + T if is_left else W / 2 - T
        for y in (-D / 2 + 37.0, D / 2 - 37.0 - 20.0):
            pin_pos.append((x_face, y, zs))
            sy = (y + D / 2) if is_left else (D / 2 - y)
            side_list.append(Hole("bottom", (zs - z0, sy, 0.0), (0, 0, 1), 5.0, 10.0, pins))
    conns.append(Connector(id=pins, type="shelf-pin-5", parts=("P01", "P02", "P05"),
                           positions_mm=tuple(pin_pos), axis=(0.0, 0.0, 1.0), joint="side-shelf"))
    steps_conns[3].append(pins)
    # back nails into sides, top and bottom
    nails = new_cid()
    nail_pos = [(x, D / 2 + 1.5, z) for x in (-W / 2 + T / 2, W / 2 - T / 2)
                for z in (z0 + 100, z0 + 400, z0 + 700)]
    conns.append(Connector(id=nails, type="nail-1.6x25", parts=("P06", "P01", "P02"),
                           positions_mm=tuple(nail_pos), axis=(0.0, -1.0, 0.0), joint="back"))
    steps_conns[2].append(nails)
    # hinges: cups in the door, plates on the left side
    hinge = new_cid()
    door_holes = []
    hinge_pos = []
    for zc in (z0 + 100.0, z0 + H - 100.0):
        hinge_pos.append((-W / 2 + 22.5, -D / 2 - T, zc))
        # door part frame: x -> kit x, y -> kit z, z -> kit -y (front face is part z=0?)
        door_holes.append(Hole("top", (22.5, zc - z0, T), (0, 0, -1), 35.0, 13.0, hinge, kind="cup"))
        side_holes_l.append(Hole("bottom", (zc - z0, 37.0, 0.0), (0, 0, 1), 5.0, 12.0, hinge))
    conns.append(Connector(id=hinge, type="hinge-35-110", parts=("P07", "P01"),
                           positions_mm=tuple(hinge_pos), axis=(0.0, 1.0, 0.0), joint="door-side"))
    steps_conns[4].append(hinge)
    # legs: hanger bolts into the bottom
    legs = new_cid()
    leg_pos = [(x, y, z0) for x in (-W / 2 + 40, W / 2 - 40) for y in (-D / 2 + 40, D / 2 - 40)]
    for (x, y, _) in leg_pos:
        bottom_holes.append(Hole("bottom", (x + inner / 2, y + D / 2, 0.0), (0, 0, 1), 7.0, 14.0, legs))
    conns.append(Connector(id=legs, type="hanger-bolt-m8", parts=("P03", "P08", "P09", "P10", "P11"),
                           positions_mm=tuple(leg_pos), axis=(0.0, 0.0, 1.0), joint="leg-bottom"))
    steps_conns[5].append(legs)

    parts.append(_panel("P01", "A1-side-left", "v", "side", (H, D, T), rot_left, left_origin,
                        holes=side_holes_l))
    parts.append(_panel("P02", "A2-side-right", "v", "side", (H, D, T), rot_right, right_origin,
                        holes=side_holes_r))
    parts.append(_panel("P03", "A3-bottom", "hb", "bottom", (inner, D, T), rot_h,
                        (-inner / 2, -D / 2, z0), holes=bottom_holes))
    parts.append(_panel("P04", "A4-top", "ht", "top", (inner, D, T), rot_h,
                        (-inner / 2, -D / 2, z0 + H - T), holes=top_holes))
    parts.append(_panel("P05", "A5-shelf", "ha", "shelf", (inner - 1.0, D - 20.0, T), rot_h,
                        (-inner / 2 + 0.5, -D / 2, zs)))
    rot_back = np.column_stack([(1, 0, 0), (0, 0, 1), (0, -1, 0)]).astype(float)
    parts.append(_panel("P06", "B1-back", "k", "back", (W, H, 3.0), rot_back,
                        (-W / 2, D / 2 + 3.0, z0), material="hdf-3", banding=()))
    rot_door = np.column_stack([(1, 0, 0), (0, 0, 1), (0, -1, 0)]).astype(float)
    parts.append(_panel("P07", "C1-door", "fdoor", "door", (W - 3.0, H - 3.0, T), rot_door,
                        (-W / 2 + 1.5, -D / 2, z0 + 1.5),
                        holes=door_holes, banding=("front", "back", "left", "right")))
    for i, (x, y, _) in enumerate(leg_pos):
        parts.append(Part(id=f"P{8 + i:02d}", label=f"D{i + 1}-leg", role="leg", name="leg",
                          shape="panel", supply="solid", size_mm=(40.0, 40.0, LEG),
                          cut_size_mm=(40.0, 40.0, LEG), material="pine-solid",
                          thickness_mm=40.0, transform=rigid(np.eye(3), (x - 20, y - 20, 0.0)),
                          grain="length",
                          holes=(Hole("top", (20.0, 20.0, LEG), (0, 0, -1), 7.0, 30.0, legs),)))
    steps = (
        Step(1, "Join the sides to the top and the bottom", ("P01", "P02", "P03", "P04"),
             tuple(steps_conns[1]), (1.0, 0.0, 0.0)),
        Step(2, "Nail on the back", ("P06",), tuple(steps_conns[2]), (0.0, -1.0, 0.0)),
        Step(3, "Insert the shelf on its pins", ("P05",), tuple(steps_conns[3]), (0.0, 1.0, 0.0)),
        Step(4, "Hang the door", ("P07",), tuple(steps_conns[4]), (0.0, 1.0, 0.0)),
        Step(5, "Screw on the legs", ("P08", "P09", "P10", "P11"), tuple(steps_conns[5]),
             (0.0, 0.0, 1.0)),
    )
    from .config import load_config
    cfg = load_config()
    used = sorted({p.material for p in parts})
    return Kit(name="sample-cabinet", object_type="cabinet",
               source={"path": "sample", "sha256": "", "faces": 0, "units": "mm",
                       "scale_mm_per_unit": 1.0, "scale_source": "units", "up": "z",
                       "up_inferred": False, "front": "-y", "model_to_kit": np.eye(4).tolist()},
               grammar={"name": "cabinet-3d", "sha256": "", "derivation": []},
               parts=tuple(parts), connectors=tuple(conns), steps=steps,
               materials={m: cfg.material(m).to_json() for m in used}, tool_version="0.1.0")
