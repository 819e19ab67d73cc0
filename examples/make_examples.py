"""Generate the example furniture models and their truth files.

Each model is one parametric description (a function below) that lays out its parts as
axis-aligned boxes in the kit frame: millimetres, Z up, floor at z = 0, front towards -Y,
X left to right seen from the front, centred on x = y = 0.  From that one description come

- ``<name>.obj``: a single triangle soup, as downloaded models are: no groups, no object
  names, no materials, no comments.  Each part is its own closed box (or a single
  zero-thickness quad for a surface-only part, or a 24-sided cylinder for a wheel); parts
  touch exactly where they join and share no vertices.  The file is written in millimetres
  in the model's own convention (Z up or Y up, front along some file axis, arbitrary offset).
- ``<name>.parts.json``: the truth: every part's name, grammar role and box in the kit frame,
  and ``model_to_kit``, the 4x4 matrix taking file coordinates to the kit frame.

Deterministic: the same bytes on every run (fixed part and vertex order, "%.4f" numbers).

    .venv/bin/python examples/make_examples.py        # from the repository root
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SEGMENTS = 24  # cylinder sides; a multiple of 4, so the polygon reaches its bounding box

# name -> grammar terminal (cabinet-3d and table-3d); "side" depends on the furniture type
CABINET_ROLES = {
    "side": "v", "top": "ht", "bottom": "hb", "shelf": "ha", "fixed-shelf": "ha", "divider": "v",
    "back": "k", "door": "fdoor", "drawer": "fdrawer", "handle": "fhandle", "leg": "leg", "wheel": "wheel",
    "plinth": "plinth", "rail": "rail", "back-rail": "srail",
}
TABLE_ROLES = {
    "tabletop": "top", "leg": "leg", "apron": "apron", "foot": "ph", "stretcher": "stretcher",
    "side": "vs", "modesty": "modesty", "shelf": "shelf", "case-side": "cw", "bottom": "shelf",
    "back": "hd", "drawer": "hf", "handle": "knob", "hutch-side": "hv", "hutch-top": "hh",
    "hutch-shelf": "ha", "hutch-divider": "hv", "hutch-back": "hd", "door": "hf",
}
AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Part:
    """One part: its box in the kit frame (mm) and how it is drawn.

    shape: "box" (a closed box), "quad" (surface-only: one zero-thickness rectangle, lo and hi
    equal along its thin axis) or "cylinder" (axis along ``axis``, diameter = the box's other
    two extents).  ``nominal_thickness_mm``: the real thickness a surface-only part stands for.
    """

    name: str
    label: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    shape: str = "box"
    axis: int = 2
    normal_sign: int = 1
    nominal_thickness_mm: float | None = None


@dataclass(frozen=True)
class Model:
    name: str
    object_type: str  # "cabinet" | "table"
    description: str
    sources: tuple[str, ...]
    up: str  # file axis that is up: "y" | "z"
    front: str  # file axis pointing to the viewer: "x", "-y", "z", ...
    offset: tuple[float, float, float]  # file coordinates of the kit origin
    parts: tuple[Part, ...] = field(default=())


def box(name, label, lo, hi, **kw) -> Part:
    return Part(name, label, tuple(float(v) for v in lo), tuple(float(v) for v in hi), **kw)


def mirror_x(p: Part, label: str) -> Part:
    """The part mirrored left-right about x = 0."""
    lo = (-p.hi[0], p.lo[1], p.lo[2])
    hi = (-p.lo[0], p.hi[1], p.hi[2])
    return Part(p.name, label, lo, hi, p.shape, p.axis, p.normal_sign, p.nominal_thickness_mm)


# ---------------------------------------------------------------------------- the models


def alve(W=800.0, D_carcass=400.0, H=1800.0, T=18.0, base=50.0, front_t=18.0, handle_d=32.0,
         gap=4.0, drawer_h=256.0, handle_l=143.0, handle_w=12.0) -> Model:
    """An IKEA ALVE-like cabinet (Lau et al. 2011, figure 1): two doors over two drawers.

    The sides stand on the floor; the bottom is raised ``base`` mm between them.  A fixed
    shelf closes the drawer section; two adjustable shelves (set back 10 mm) divide the door
    section.  Full-overlay fronts with ``gap`` mm reveals; bar handles stand proud of them.
    The back is surface-only: one quad on the carcass's back plane.
    """
    D = D_carcass + front_t + handle_d
    y_front = -D / 2 + handle_d + front_t  # front plane of the carcass
    y_back = D / 2
    y_door = y_front - front_t  # front face of the doors
    xi = W / 2 - T  # inner face of a side
    parts = []
    side = box("side", "side-left", (-W / 2, y_front, 0), (-xi, y_back, H))
    parts += [side, mirror_x(side, "side-right")]
    parts.append(box("bottom", "bottom", (-xi, y_front, base), (xi, y_back, base + T)))
    parts.append(box("top", "top", (-xi, y_front, H - T), (xi, y_back, H)))
    # fronts, bottom up: two drawers, then two doors up to 2 mm under the top
    d1 = (base, base + drawer_h)
    d2 = (d1[1] + gap, d1[1] + gap + drawer_h)
    doors = (d2[1] + gap, H - gap / 2)
    z_fixed = (d2[1] + gap / 2) - T / 2  # fixed shelf behind the drawer/door reveal
    parts.append(box("shelf", "shelf-fixed", (-xi, y_front, z_fixed), (xi, y_back, z_fixed + T)))
    inner_lo, inner_hi = z_fixed + T, H - T
    room = (inner_hi - inner_lo - 2 * T) / 3
    for i in (1, 2):
        z = round(inner_lo + i * room + (i - 1) * T)
        parts.append(box("shelf", f"shelf-{i}", (-xi, y_front + 10, z), (xi, y_back, z + T)))
    parts.append(box("back", "back", (-W / 2, y_back, base), (W / 2, y_back, H), shape="quad",
                     axis=1, normal_sign=1, nominal_thickness_mm=3.0))
    x_out = W / 2 - gap / 2
    door = box("door", "door-left", (-x_out, y_door, doors[0]), (-gap / 2, y_front, doors[1]))
    parts += [door, mirror_x(door, "door-right")]
    for k, (z0, z1) in enumerate((d1, d2), start=1):
        parts.append(box("drawer", f"drawer-{k}", (-x_out, y_door, z0), (x_out, y_front, z1)))
    y_h = (-D / 2, y_door)
    hz = 1050.0
    handle = box("handle", "handle-door-left", (-62.0, y_h[0], hz),
                 (-62.0 + handle_w, y_h[1], hz + handle_l))
    parts += [handle, mirror_x(handle, "handle-door-right")]
    for k, (z0, z1) in enumerate((d1, d2), start=1):
        zc = (z0 + z1) / 2
        parts.append(box("handle", f"handle-drawer-{k}", (-handle_l / 2, y_h[0], zc - handle_w / 2),
                         (handle_l / 2, y_h[1], zc + handle_w / 2)))
    return Model(
        "alve", "cabinet",
        "IKEA ALVE-like cabinet: two doors over two drawers, three shelves, surface-only back",
        ("Lau et al. 2011 figure 1 (IKEA ALVE cabinet; its dimensions are not in the facts)",
         "width 800 as BILLY 80 (764 mm inner span; rules.md section 1), depth 450 and "
         "height 1800 from the brief, close to HEMNES glass-door cabinet with 3 drawers "
         "900x370x1970",
         "drawer fronts 256 mm (8 x 32 mm, System 32 rules.md section 4), 143 mm handles "
         "(BAGGANAS handle 143 mm)"),
        up="y", front="z", offset=(150.0, 0.0, 225.0), parts=tuple(parts))


def plinth_carcass(W, H, T, y0, y1, base) -> list[Part]:
    """Sides to the floor, a bottom raised ``base`` mm on a front plinth rail between them,
    and a top between them; the carcass runs from y0 (front) to y1 (back)."""
    xi = W / 2 - T
    side = box("side", "side-left", (-W / 2, y0, 0), (-xi, y1, H))
    return [side, mirror_x(side, "side-right"),
            box("bottom", "bottom", (-xi, y0, base), (xi, y1, base + T)),
            box("top", "top", (-xi, y0, H - T), (xi, y1, H)),
            box("plinth", "plinth", (-xi, y0, 0), (xi, y0 + T, base))]


def billy(W=800.0, D=280.0, H=2020.0, T=18.0, back_t=3.0, plinth_h=60.0, shelves=5,
          shelf_d=260.0) -> Model:
    """A BILLY-like bookcase: sides to the floor, the bottom raised on a front plinth rail,
    five shelves (the middle one fixed and full depth), a 3 mm back nailed on behind."""
    y0, y1 = -D / 2, D / 2 - back_t  # carcass depth; the back behind it
    xi = W / 2 - T
    parts = plinth_carcass(W, H, T, y0, y1, plinth_h)
    z_lo, z_hi = plinth_h + T, H - T
    room = math.floor((z_hi - z_lo - shelves * T) / (shelves + 1))
    fixed = (shelves + 1) // 2
    for i in range(1, shelves + 1):
        z = z_lo + i * room + (i - 1) * T
        if i == fixed:
            parts.append(box("shelf", f"shelf-{i}-fixed", (-xi, y0, z), (xi, y1, z + T)))
        else:
            parts.append(box("shelf", f"shelf-{i}", (-xi, y1 - shelf_d, z), (xi, y1, z + T)))
    parts.append(box("back", "back", (-W / 2, y1, plinth_h), (W / 2, D / 2, H)))
    return Model(
        "billy", "cabinet",
        "IKEA BILLY-like bookcase: plinth rail, five shelves (one fixed), 3 mm back",
        ("BILLY bookcase 80x28x202 cm (ikea_products.csv)",
         "BILLY extra shelf 76x26 cm: shelves 260 deep; '1 fixed shelf and 4 adjustable "
         "shelves' (rules.md section 1)",
         "3 mm back (brief; rules.md back panels 2-3 mm)"),
        up="z", front="-y", offset=(400.0, 140.0, 0.0), parts=tuple(parts))


def bookcase_niche(W=1200.0, D=280.0, H=1470.0, T=18.0, back_t=3.0, plinth_h=60.0,
                   cell_w=380.0, cell_h=342.0) -> Model:
    """An asymmetric bookcase: a fixed shelf across the middle; in each half a low cell of
    its own, closed by a shelf from a side onto the top of a short divider, beside a bay
    that runs up to the shelf or top above (an L-shaped junction: the divider stops under
    the shelf, the shelf stops on the divider).  The lower cell is on the left, the upper
    one on the right.  A 3 mm back behind the carcass."""
    y0, y1 = -D / 2, D / 2 - back_t
    xi = W / 2 - T
    parts = plinth_carcass(W, H, T, y0, y1, plinth_h)
    z_mid = round((plinth_h + H) / 2 - T / 2)
    parts.append(box("fixed-shelf", "shelf-fixed", (-xi, y0, z_mid), (xi, y1, z_mid + T)))
    floor_lo, floor_hi = plinth_h + T, z_mid + T  # the tops of the two floors
    d_lo = -xi + cell_w  # lower cell: its divider's left face
    parts.append(box("divider", "divider-lower", (d_lo, y0, floor_lo),
                     (d_lo + T, y1, floor_lo + cell_h)))
    parts.append(box("fixed-shelf", "shelf-lower-cell", (-xi, y0, floor_lo + cell_h),
                     (d_lo + T, y1, floor_lo + cell_h + T)))
    d_hi = xi - cell_w - T  # upper cell: its divider's left face
    parts.append(box("divider", "divider-upper", (d_hi, y0, floor_hi),
                     (d_hi + T, y1, floor_hi + cell_h)))
    parts.append(box("fixed-shelf", "shelf-upper-cell", (d_hi, y0, floor_hi + cell_h),
                     (xi, y1, floor_hi + cell_h + T)))
    parts.append(box("back", "back", (-W / 2, y1, plinth_h), (W / 2, D / 2, H)))
    return Model(
        "bookcase-niche", "cabinet",
        "asymmetric bookcase: in each half a low cell closed by a shelf resting on a short "
        "divider, beside a tall bay; plinth rail, fixed middle shelf, 3 mm back",
        ("KALLAX shelving unit 77x147 cm for the height, BILLY 80x28x202 cm for the depth, "
         "plinth and back (ikea_products.csv)",
         "cells 380 wide: every shelf span under the 610 mm particleboard carries without "
         "sag, the bays' 766 mm as BILLY 80's (rules.md section 1)"),
        up="z", front="x", offset=(100.0, -50.0, 0.0), parts=tuple(parts))


def room_divider(W=800.0, D_face=280.0, H=1470.0, T=18.0, levels=5, plinth_h=60.0,
                 rail_h=80.0) -> Model:
    """A double-faced open bookcase (a room divider, a library stack): two sides the full
    depth; a top and a bottom across the full depth; between them, at each level, two
    shelves, one facing front and one facing back, that butt a spine of two rails at
    mid-depth (one under the top, one on the bottom) squaring the frame; a kickboard front
    and back under the bottom.  No back: both faces are open.  As in every open shelf unit
    hung between two sides, the top and bottom are shelves to the grammar; they are fixed
    shelves in the kit, as they hold the sides together."""
    yr = T / 2  # the spine rails' faces; the shelves butt them
    y0, y1 = -yr - D_face, yr + D_face
    xi = W / 2 - T
    side = box("side", "side-left", (-W / 2, y0, 0), (-xi, y1, H))
    parts = [side, mirror_x(side, "side-right"),
             box("fixed-shelf", "bottom", (-xi, y0, plinth_h), (xi, y1, plinth_h + T)),
             box("fixed-shelf", "top", (-xi, y0, H - T), (xi, y1, H))]
    step = (H - T - plinth_h) / (levels - 1)
    for i in range(1, levels - 1):
        z = round(plinth_h + i * step)
        parts.append(box("shelf", f"shelf-{i}-front", (-xi, y0, z), (xi, -yr, z + T)))
        parts.append(box("shelf", f"shelf-{i}-back", (-xi, yr, z), (xi, y1, z + T)))
    parts.append(box("back-rail", "spine-top", (-xi, -yr, H - T - rail_h), (xi, yr, H - T)))
    parts.append(box("back-rail", "spine-bottom", (-xi, -yr, plinth_h + T),
                     (xi, yr, plinth_h + T + rail_h)))
    parts.append(box("plinth", "plinth-front", (-xi, y0, 0), (xi, y0 + T, plinth_h)))
    parts.append(box("plinth", "plinth-back", (-xi, y1 - T, 0), (xi, y1, plinth_h)))
    return Model(
        "room-divider", "cabinet",
        "double-faced open bookcase: shelves facing front and back at each level, a spine "
        "of two rails between them, kickboards front and back",
        ("KALLAX shelving unit 77x147 cm for the width and height (ikea_products.csv)",
         "each face 280 deep, as BILLY 80x28x202 cm (ikea_products.csv)",
         "shelf spans 764 mm, as BILLY 80's (rules.md section 1); the spine rails' height "
         "is a tool choice"),
        up="z", front="-x", offset=(0.0, 300.0, 0.0), parts=tuple(parts))


def cabinet_wheels(W=800.0, D=400.0, H=600.0, T=18.0, r=35.0, wheel_w=24.0, inset=60.0,
                   shelf_z=(300.0, 380.0)) -> Model:
    """A low cabinet on four wheels (the paper's figure 5 in 3D): a divider in the middle and
    one shelf on each side at different heights; no back (open at the back)."""
    zb = 2 * r  # the bottom rests on the wheels
    xi = W / 2 - T
    parts = []
    side = box("side", "side-left", (-W / 2, -D / 2, zb), (-xi, D / 2, H))
    parts += [side, mirror_x(side, "side-right")]
    parts.append(box("bottom", "bottom", (-xi, -D / 2, zb), (xi, D / 2, zb + T)))
    parts.append(box("top", "top", (-xi, -D / 2, H - T), (xi, D / 2, H)))
    parts.append(box("divider", "divider", (-T / 2, -D / 2, zb + T), (T / 2, D / 2, H - T)))
    parts.append(box("shelf", "shelf-left", (-xi, -D / 2, shelf_z[0]),
                     (-T / 2, D / 2, shelf_z[0] + T)))
    parts.append(box("shelf", "shelf-right", (T / 2, -D / 2, shelf_z[1]),
                     (xi, D / 2, shelf_z[1] + T)))
    xc = W / 2 - inset
    for tag, yc in (("front", -D / 2 + inset), ("back", D / 2 - inset)):
        wheel = box("wheel", f"wheel-{tag}-left", (-xc - wheel_w / 2, yc - r, 0),
                    (-xc + wheel_w / 2, yc + r, 2 * r), shape="cylinder", axis=0)
        parts += [wheel, mirror_x(wheel, f"wheel-{tag}-right")]
    return Model(
        "cabinet-wheels", "cabinet",
        "low cabinet on four wheels: one divider, one shelf each side, no back",
        ("the paper's figure 5 (carcass, divider, a shelf each side at different heights, "
         "wheels), made 3D",
         "800 wide as MALM chest 80x78 (ikea_products.csv), 400 deep, 600 high",
         "wheels 70 mm diameter, 24 wide (brief: radius 30-40 mm)"),
        up="z", front="x", offset=(-50.0, 20.0, 0.0), parts=tuple(parts))


def table_4legs(W=1200.0, D=750.0, H=740.0, top_t=30.0, leg=60.0, leg_inset=40.0,
                apron_h=100.0, apron_t=20.0) -> Model:
    """A four-leg table with aprons: the legs under the top, the aprons between the legs,
    flush with the legs' outer faces."""
    zt = H - top_t
    x0, y0 = W / 2 - leg_inset, D / 2 - leg_inset  # outer faces of the legs
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, H))]
    for tag, (ylo, yhi) in (("front", (-y0, -y0 + leg)), ("back", (y0 - leg, y0))):
        lg = box("leg", f"leg-{tag}-left", (-x0, ylo, 0), (-x0 + leg, yhi, zt))
        parts += [lg, mirror_x(lg, f"leg-{tag}-right")]
    za = (zt - apron_h, zt)
    parts.append(box("apron", "apron-front", (-x0 + leg, -y0, za[0]), (x0 - leg, -y0 + apron_t,
                                                                        za[1])))
    parts.append(box("apron", "apron-back", (-x0 + leg, y0 - apron_t, za[0]), (x0 - leg, y0,
                                                                               za[1])))
    ap = box("apron", "apron-left", (-x0, -y0 + leg, za[0]), (-x0 + apron_t, y0 - leg, za[1]))
    parts += [ap, mirror_x(ap, "apron-right")]
    return Model(
        "table-4legs", "table",
        "four-leg table with aprons: 30 mm top, 60x60 mm legs",
        ("1200 x 750 x 740: MELLTORP table 125x75 cm, height 740 (ikea_products.csv)",
         "tabletop >= 25 mm (ADILS leg, rules.md section 6)"),
        up="y", front="-z", offset=(0.0, -370.0, 0.0), parts=tuple(parts))


def trestle_table(W=1600.0, D=700.0, H=740.0, top_t=30.0, leg_x=600.0, foot_l=650.0,
                  foot_w=80.0, foot_h=60.0, leg_t=60.0, leg_w=120.0, str_h=80.0, str_t=30.0,
                  str_z=300.0) -> Model:
    """A trestle table: two legs, each standing on a horizontal foot running front to back,
    joined by one stretcher between their inner faces."""
    zt = H - top_t
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, H))]
    foot = box("foot", "foot-left", (-leg_x - foot_w / 2, -foot_l / 2, 0),
               (-leg_x + foot_w / 2, foot_l / 2, foot_h))
    lg = box("leg", "leg-left", (-leg_x - leg_t / 2, -leg_w / 2, foot_h),
             (-leg_x + leg_t / 2, leg_w / 2, zt))
    parts += [foot, mirror_x(foot, "foot-right"), lg, mirror_x(lg, "leg-right")]
    xs = leg_x - leg_t / 2
    parts.append(box("stretcher", "stretcher", (-xs, -str_t / 2, str_z),
                     (xs, str_t / 2, str_z + str_h)))
    return Model(
        "trestle-table", "table",
        "trestle table: two legs on feet, one stretcher",
        ("1600 x 700 x 740: table height 730-750 (rules.md section 6)",
         "the table grammar's kind (ii): two legs each standing on a horizontal foot"),
        up="z", front="y", offset=(-300.0, 1000.0, 0.0), parts=tuple(parts))


def desk_panels(W=1400.0, D=650.0, H=730.0, top_t=25.0, side_t=18.0, side_setback=10.0,
                modesty_h=300.0, modesty_inset=30.0) -> Model:
    """A desk on two vertical side panels under the top, flush with its ends; a surface-only
    modesty panel between the sides, near the back, hanging from the top."""
    zt = H - top_t
    xi = W / 2 - side_t
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, H))]
    side = box("side", "side-left", (-W / 2, -D / 2 + side_setback, 0), (-xi, D / 2, zt))
    parts += [side, mirror_x(side, "side-right")]
    ym = D / 2 - modesty_inset
    parts.append(box("modesty", "modesty", (-xi, ym, zt - modesty_h), (xi, ym, zt), shape="quad",
                     axis=1, normal_sign=-1, nominal_thickness_mm=16.0))
    return Model(
        "desk-panels", "table",
        "desk on two side panels with a surface-only modesty panel",
        ("1400 x 650 x 730: MALM desk 140x65 cm, height 730 (ikea_products.csv)",
         "tabletop >= 25 mm (ADILS leg, rules.md section 6); 18 mm side panels"),
        up="z", front="-y", offset=(3200.0, 1850.0, -365.0), parts=tuple(parts))


def desk_pedestal(W=1550.0, D=650.0, H=740.0, top_t=25.0, T=18.0, back_t=3.0, ped_w=420.0,
                  base=60.0, drawers=3, gap=3.0, modesty_h=300.0, modesty_inset=40.0,
                  handle_l=128.0, handle_w=12.0, handle_d=25.0) -> Model:
    """A desk on a side panel and a drawer pedestal: the pedestal's inner wall stands on the
    floor beside the knee space, its outer wall is the desk's right side; a bottom raised
    ``base`` mm between the two walls, a thin back laid over their back edges, and a stack
    of overlay drawer fronts over the walls' front edges, a bar handle on each.  A modesty
    panel closes the knee space near the back."""
    zt = H - top_t
    y_back = (D + T + handle_d) / 2  # centred on y = 0 with the fronts and handles
    y0 = y_back - D  # the carcass front; the drawer fronts and handles stand before it
    parts = [box("tabletop", "tabletop", (-W / 2, y0, zt), (W / 2, y_back, H))]
    parts.append(box("side", "side-left", (-W / 2, y0, 0), (-W / 2 + T, y_back, zt)))
    x0, x1 = W / 2 - ped_w, W / 2  # the pedestal, outer faces of its walls
    y1 = y_back - back_t  # the walls' back edges; the back lies behind them
    parts += [box("case-side", "case-side", (x0, y0, 0), (x0 + T, y1, zt)),
              box("side", "side-right", (x1 - T, y0, 0), (x1, y1, zt)),
              box("bottom", "bottom", (x0 + T, y0, base), (x1 - T, y1, base + T)),
              box("back", "back", (x0, y1, base), (x1, y_back, zt))]
    ym = y_back - modesty_inset
    parts.append(box("modesty", "modesty", (-W / 2 + T, ym - T, zt - modesty_h), (x0, ym, zt)))
    h = (zt - base - (drawers - 1) * gap) / drawers
    xc = (x0 + x1) / 2
    for i in range(drawers):
        a = base + i * (h + gap)
        parts.append(box("drawer", f"drawer-{i + 1}", (x0 + gap / 2, y0 - T, a),
                         (x1 - gap / 2, y0, a + h)))
        zc = a + h / 2
        parts.append(box("handle", f"handle-{i + 1}", (xc - handle_l / 2, y0 - T - handle_d,
                         zc - handle_w / 2), (xc + handle_l / 2, y0 - T, zc + handle_w / 2)))
    return Model(
        "desk-pedestal", "table",
        "desk on a side panel and a three-drawer pedestal standing on the floor",
        ("1550 x 650 x 740: HEMNES desk 155x65 cm, height 740 (ikea_products.csv)",
         "a desk pedestal is a carcass of its own (rules.md section 7: 609 mm pedestals); "
         "its width, drawers and back are tool choices"),
        up="y", front="x", offset=(0.0, 0.0, 500.0), parts=tuple(parts))


def open_hutch(W, D, H, zh, T, back_t, hutch_d, shelf_z, inner) -> list[Part]:
    """A hutch standing at the back of a desk top whose upper face is at ``zh``: sides
    flush with the top's ends, a top between them, a shelf at ``shelf_z``, the parts
    ``inner(xi, yh, y1, zh)`` adds (xi: the sides' inner faces, yh and y1: the hutch's
    front and back planes), and a ``back_t`` back behind, flush with the top's back edge."""
    y1 = D / 2 - back_t  # the hutch's back plane; the back behind it
    yh = y1 - hutch_d
    xi = W / 2 - T
    side = box("hutch-side", "hutch-side-left", (-W / 2, yh, zh), (-xi, y1, H))
    return [side, mirror_x(side, "hutch-side-right"),
            box("hutch-top", "hutch-top", (-xi, yh, H - T), (xi, y1, H)),
            box("hutch-shelf", "hutch-shelf", (-xi, yh, shelf_z), (xi, y1, shelf_z + T)),
            *inner(xi, yh, y1, zh),
            box("hutch-back", "hutch-back", (-W / 2, y1, zh), (W / 2, D / 2, H))]


def desk_hutch(W=1200.0, D=600.0, H=1400.0, top_t=25.0, overhang=20.0, leg=50.0, apron_h=80.0,
               apron_t=20.0, T=18.0, back_t=3.0, hutch_d=250.0, shelf_z=1050.0) -> Model:
    """A four-leg desk with aprons, the top ``overhang`` mm over the leg frame, and a hutch
    standing on the top at the back: two sides on the top flush with its ends, a top between them, one shelf and a divider under it
    (two cubbies on the top and an open shelf above), a 3 mm back nailed on behind."""
    zt = 750.0 - top_t
    x0, y0 = W / 2 - overhang, D / 2 - overhang  # the outer faces of the legs
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, zt + top_t))]
    for tag, (ylo, yhi) in (("front", (-y0, -y0 + leg)), ("back", (y0 - leg, y0))):
        lg = box("leg", f"leg-{tag}-left", (-x0, ylo, 0), (-x0 + leg, yhi, zt))
        parts += [lg, mirror_x(lg, f"leg-{tag}-right")]
    za = (zt - apron_h, zt)
    parts.append(box("apron", "apron-front", (-x0 + leg, -y0, za[0]),
                     (x0 - leg, -y0 + apron_t, za[1])))
    parts.append(box("apron", "apron-back", (-x0 + leg, y0 - apron_t, za[0]),
                     (x0 - leg, y0, za[1])))
    ap = box("apron", "apron-left", (-x0, -y0 + leg, za[0]), (-x0 + apron_t, y0 - leg, za[1]))
    parts += [ap, mirror_x(ap, "apron-right")]
    parts += open_hutch(W, D, H, zt + top_t, T, back_t, hutch_d, shelf_z, lambda xi, yh, y1, zh: [
        box("hutch-divider", "hutch-divider", (-T / 2, yh, zh), (T / 2, y1, shelf_z))])
    return Model(
        "desk-hutch", "table",
        "four-leg desk with aprons and a hutch on the top: sides, top, a shelf over a "
        "divider, 3 mm back",
        ("1200 x 600 x 750 desk: HEMNES desk with 2 drawers 120x47 cm, height 750 "
         "(ikea_products.csv), made 600 deep to take the hutch",
         "tabletop >= 25 mm (ADILS leg, rules.md section 6); 18 mm hutch panels, 3 mm back; "
         "the hutch's 250 mm depth is a tool choice, within bookcase depths (rules.md "
         "section 7)"),
        up="y", front="z", offset=(600.0, 0.0, -300.0), parts=tuple(parts))


def desk_hutch_doors(W=1400.0, D=650.0, H=1500.0, top_t=25.0, T=18.0, back_t=3.0,
                     hutch_d=300.0, shelf_z=1000.0, modesty_h=300.0, modesty_inset=40.0,
                     gap=3.0, door_t=18.0, knob=30.0, knob_d=25.0) -> Model:
    """A desk on two side panels with a modesty panel, and a hutch on the top: sides, a
    top, a divider from the desk top up, a shelf in each half at the hutch's middle, and
    in each cell above them a pair of overlay doors meeting at the middle of the cell, a
    knob on each beside the meeting edges; a 3 mm back."""
    zt = 730.0 - top_t
    xi = W / 2 - T
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, zt + top_t))]
    side = box("side", "side-left", (-W / 2, -D / 2, 0), (-xi, D / 2, zt))
    parts += [side, mirror_x(side, "side-right")]
    ym = D / 2 - modesty_inset
    parts.append(box("modesty", "modesty", (-xi, ym - T, zt - modesty_h), (xi, ym, zt)))
    zh = zt + top_t
    y1 = D / 2 - back_t
    yh = y1 - hutch_d  # the hutch's front plane; the doors hang before it
    side = box("hutch-side", "hutch-side-left", (-W / 2, yh, zh), (-xi, y1, H))
    parts += [side, mirror_x(side, "hutch-side-right"),
              box("hutch-top", "hutch-top", (-xi, yh, H - T), (xi, y1, H)),
              box("hutch-divider", "hutch-divider", (-T / 2, yh, zh), (T / 2, y1, H - T)),
              box("hutch-back", "hutch-back", (-W / 2, y1, zh), (W / 2, D / 2, H))]
    shelf = box("hutch-shelf", "hutch-shelf-left", (-xi, yh, shelf_z), (-T / 2, y1, shelf_z + T))
    parts += [shelf, mirror_x(shelf, "hutch-shelf-right")]
    yd = yh - door_t
    zk = shelf_z + 80.0
    xm = W / 4  # the middle of the right-hand cell
    door = box("door", "door-right-inner", (gap / 2, yd, shelf_z + gap / 2),
               (xm - gap / 2, yh, H - gap / 2))
    outer = box("door", "door-right-outer", (xm + gap / 2, yd, shelf_z + gap / 2),
                (W / 2 - gap / 2, yh, H - gap / 2))
    kn = box("handle", "knob-right-inner", (xm - 50.0 - knob, yd - knob_d, zk), (xm - 50.0, yd, zk + knob))
    kn_o = box("handle", "knob-right-outer", (xm + 50.0, yd - knob_d, zk), (xm + 50.0 + knob, yd, zk + knob))
    for p, q in ((door, "door-left-inner"), (outer, "door-left-outer"), (kn, "knob-left-inner"),
                 (kn_o, "knob-left-outer")):
        parts += [p, mirror_x(p, q)]
    return Model(
        "desk-hutch-doors", "table",
        "desk on two side panels with a modesty panel and a hutch on the top: a divider, a "
        "shelf each side of it, four overlay doors with knobs in pairs over them, 3 mm back",
        ("1400 x 650 x 730 desk: MALM desk 140x65 cm, height 730 (ikea_products.csv)",
         "tabletop >= 25 mm (ADILS leg, rules.md section 6); 18 mm panels and doors, 3 mm "
         "back, 3 mm reveals as the other examples; the hutch's 300 mm depth is a tool "
         "choice, within bookcase depths (rules.md section 7)"),
        up="z", front="-y", offset=(0.0, 0.0, 0.0), parts=tuple(parts))


def desk_pedestal_hutch(hutch_h=1500.0, T=18.0, back_t=3.0, hutch_d=280.0,
                        shelf_z=1100.0) -> Model:
    """The pedestal desk with a hutch on its top: sides flush with the desk's ends, a top
    between them, a shelf across, two dividers from the desk top up to the shelf, and a
    3 mm back over the hutch's back edges, flush with the desk top's back edge and in one
    plane with the pedestal's back below it."""
    base = desk_pedestal()
    parts = list(base.parts)
    top = next(p for p in parts if p.name == "tabletop")
    W = top.hi[0] - top.lo[0]
    zh, yb = top.hi[2], top.hi[1]
    y1 = yb - back_t
    yh = y1 - hutch_d
    xi = W / 2 - T
    side = box("hutch-side", "hutch-side-left", (-W / 2, yh, zh), (-xi, y1, hutch_h))
    parts += [side, mirror_x(side, "hutch-side-right"),
              box("hutch-top", "hutch-top", (-xi, yh, hutch_h - T), (xi, y1, hutch_h)),
              box("hutch-shelf", "hutch-shelf", (-xi, yh, shelf_z), (xi, y1, shelf_z + T))]
    div = box("hutch-divider", "hutch-divider-left", (-W / 6 - T / 2, yh, zh),
              (-W / 6 + T / 2, y1, shelf_z))
    parts += [div, mirror_x(div, "hutch-divider-right"),
              box("hutch-back", "hutch-back", (-W / 2, y1, zh), (W / 2, yb, hutch_h))]
    return Model(
        "desk-pedestal-hutch", "table",
        "the pedestal desk with an open hutch: a shelf over two dividers, a 3 mm back in one "
        "plane with the pedestal's back",
        base.sources + ("the hutch's 280 mm depth and 1500 mm height are tool choices, "
                        "within bookcase depths (rules.md section 7)",),
        up="z", front="x", offset=(200.0, -100.0, 0.0), parts=tuple(parts))


def desk_legs_pedestal(W=1400.0, D=650.0, H=1500.0, top_t=25.0, overhang=20.0, leg=50.0,
                       T=18.0, back_t=3.0, ped_w=450.0, base=100.0, apron_h=80.0,
                       rail_h=50.0, hutch_d=297.0, shelf_z=1100.0, valance_h=60.0) -> Model:
    """A leg-and-panel desk on six legs: the middle pair stands under the pedestal's inner
    panel, off the centre line.  Each pair of legs is joined front to back: the left pair by
    a side apron and a low stretcher, the middle and right pairs by panels from ``base`` mm up
    to the top, which close the pedestal; in it a shelf on the panels, a back framed between
    the back legs, and a push-to-open file drawer front inset between the panels.  Aprons run
    front and back across the knee space.  On the top a hutch: sides flush with the top's
    ends, a top, a shelf, a valance under the top across the front, a 3 mm back."""
    zt = 750.0 - top_t
    x0, y0 = W / 2 - overhang, D / 2 - overhang  # the outer faces of the legs
    parts = [box("tabletop", "tabletop", (-W / 2, -D / 2, zt), (W / 2, D / 2, zt + top_t))]
    xm = x0 - ped_w  # the middle legs' inner (right) face
    for tag, (ylo, yhi) in (("front", (-y0, -y0 + leg)), ("back", (y0 - leg, y0))):
        lg = box("leg", f"leg-{tag}-left", (-x0, ylo, 0), (-x0 + leg, yhi, zt))
        parts += [lg, mirror_x(lg, f"leg-{tag}-right"),
                  box("leg", f"leg-{tag}-middle", (xm - leg, ylo, 0), (xm, yhi, zt))]
    yi = y0 - leg  # the legs' inner faces front and back
    xl = -x0 + leg / 2  # the left pair's centre line; the panels on the others' centre lines
    parts += [box("apron", "apron-left", (xl - T / 2, -yi, zt - apron_h), (xl + T / 2, yi, zt)),
              box("stretcher", "stretcher-left", (xl - T / 2, -yi, base), (xl + T / 2, yi, base + rail_h)),
              box("apron", "apron-front", (-x0 + leg, -y0, zt - apron_h), (xm - leg, -y0 + T, zt)),
              box("apron", "apron-back", (-x0 + leg, y0 - T, zt - apron_h), (xm - leg, y0, zt))]
    xa, xb = xm - leg / 2, x0 - leg / 2  # the pedestal's panels' centre lines
    parts += [box("case-side", "panel-middle", (xa - T / 2, -yi, base), (xa + T / 2, yi, zt)),
              box("case-side", "panel-right", (xb - T / 2, -yi, base), (xb + T / 2, yi, zt)),
              box("shelf", "pedestal-shelf", (xa + T / 2, -yi + T, base), (xb - T / 2, yi, base + T)),
              box("back", "pedestal-back", (xm, yi, base), (x0 - leg, yi + T, zt)),
              box("drawer", "drawer", (xa + T / 2, -yi, base), (xb - T / 2, -yi + T, zt))]
    parts += open_hutch(W, D, H, zt + top_t, T, back_t, hutch_d, shelf_z, lambda xi, yh, y1, zh: [
        box("apron", "valance", (-xi, yh, H - T - valance_h), (xi, yh + T, H - T))])
    return Model(
        "desk-legs-pedestal", "table",
        "leg-and-panel desk on six legs with a pedestal between panelled leg pairs and a "
        "hutch with a valance",
        ("1400 x 650 x 750 desk: HEMNES desk 155x65 cm made 1400 wide, height 750 "
         "(ikea_products.csv)",
         "legs 50 x 50, 18 mm panels and aprons, tabletop >= 25 mm (rules.md section 6); the "
         "450 mm pedestal, 100 mm base, 60 mm valance and 297 mm hutch depth are tool "
         "choices (rules.md section 7: pedestals and bookcase depths)"),
        up="z", front="-y", offset=(0.0, 0.0, 0.0), parts=tuple(parts))


def wardrobe(W=1000.0, D=580.0, H=2010.0, T=18.0, base=60.0, back_t=3.0, shelf_gap=280.0,
             rail_d=30.0, rail_drop=60.0, gap=3.0, handle_l=196.0, handle_w=12.0,
             handle_d=30.0) -> Model:
    """A PAX-like wardrobe: two doors over a carcass with a hat shelf near the top and a
    round clothes rail hung under it at mid-depth, between the sides.

    The sides stand on the floor; the bottom is raised ``base`` mm on a front plinth.  The
    rail is a cylinder ``rail_d`` across, ``rail_drop`` mm under the shelf, its ends on the
    sides' inner faces (rail sockets screw to the sides).  Full-overlay doors from the
    floor plinth's top to the top's top face; bar handles stand proud of them.
    """
    y_back = (D + T + handle_d) / 2  # centred on y = 0 with the doors and handles
    y1 = y_back - back_t  # the carcass's back plane; the back behind it
    y0 = y_back - D  # the carcass's front plane; doors and handles stand before it
    xi = W / 2 - T
    parts = plinth_carcass(W, H, T, y0, y1, base)
    z_shelf = H - T - shelf_gap - T
    parts.append(box("shelf", "shelf-hat", (-xi, y0, z_shelf), (xi, y1, z_shelf + T)))
    yc = (y0 + y1) / 2
    zr = z_shelf - rail_drop
    parts.append(box("rail", "rail", (-xi, yc - rail_d / 2, zr - rail_d), (xi, yc + rail_d / 2, zr),
                     shape="cylinder", axis=0))
    parts.append(box("back", "back", (-W / 2, y1, 0), (W / 2, y_back, H)))
    x_out = W / 2 - gap / 2
    y_door = y0 - T
    door = box("door", "door-left", (-x_out, y_door, base), (-gap / 2, y0, H))
    parts += [door, mirror_x(door, "door-right")]
    hz = 1000.0
    handle = box("handle", "handle-left", (-60.0, y_door - handle_d, hz),
                 (-60.0 + handle_w, y_door, hz + handle_l))
    parts += [handle, mirror_x(handle, "handle-right")]
    return Model(
        "wardrobe", "cabinet",
        "PAX-like wardrobe: two doors, a hat shelf, a clothes rail under it",
        ("PAX wardrobe 100x60x201 cm (ikea_products.csv): a 580 mm carcass and 18 mm doors",
         "clothes rail: IVAR shelving unit with clothes rail and BRIMNES wardrobes "
         "(ikea_products.csv); its height and socket are tool choices"),
        up="y", front="-z", offset=(0.0, 0.0, 0.0), parts=tuple(parts))


def models() -> list[Model]:
    return [alve(), billy(), cabinet_wheels(), table_4legs(), trestle_table(), desk_panels(),
            wardrobe(), desk_pedestal(), bookcase_niche(), room_divider(), desk_hutch(),
            desk_hutch_doors(), desk_pedestal_hutch(), desk_legs_pedestal()]


# ---------------------------------------------------------------------------- frames


def axis_vector(name: str) -> np.ndarray:
    sign = -1.0 if name.startswith("-") else 1.0
    v = np.zeros(3)
    v[AXES[name.lstrip("+-")]] = sign
    return v


def kit_to_file_rotation(up: str, front: str) -> np.ndarray:
    """R with file = R @ kit + offset: kit +Z goes to ``up``, kit -Y (the front) to ``front``."""
    z = axis_vector(up)
    y = -axis_vector(front)
    x = np.cross(y, z)
    R = np.column_stack([x, y, z])
    assert round(float(np.linalg.det(R))) == 1, (up, front)
    return R


def model_to_kit(m: Model) -> np.ndarray:
    """The 4x4 matrix taking file coordinates to the kit frame."""
    R = kit_to_file_rotation(m.up, m.front)
    M = np.eye(4)
    M[:3, :3] = R.T
    M[:3, 3] = -R.T @ np.asarray(m.offset)
    return M


# ---------------------------------------------------------------------------- geometry

# unit circle, exact at the quarter points
_CIRCLE = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]


def _circle(n: int) -> list[tuple[float, float]]:
    pts = []
    for k in range(n):
        if k % (n // 4) == 0:
            pts.append(_CIRCLE[k // (n // 4)])
        else:
            a = 2.0 * math.pi * k / n
            pts.append((math.cos(a), math.sin(a)))
    return pts


def part_geometry(p: Part) -> tuple[list[tuple[float, float, float]], list[tuple[int, ...]]]:
    """Vertices (kit frame) and faces (0-based, counter-clockwise seen from outside)."""
    lo, hi = p.lo, p.hi
    if p.shape == "box":
        verts = [(hi[0] if n & 1 else lo[0], hi[1] if n & 2 else lo[1], hi[2] if n & 4 else lo[2])
                 for n in range(8)]
        faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2),
                 (1, 3, 7, 5)]
        return verts, faces
    a = p.axis
    b, c = (a + 1) % 3, (a + 2) % 3
    if p.shape == "quad":
        assert lo[a] == hi[a], p
        verts = []
        for ub, uc in ((lo[b], lo[c]), (hi[b], lo[c]), (hi[b], hi[c]), (lo[b], hi[c])):
            v = [0.0, 0.0, 0.0]
            v[a], v[b], v[c] = lo[a], ub, uc
            verts.append(tuple(v))
        face = (0, 1, 2, 3) if p.normal_sign > 0 else (0, 3, 2, 1)
        return verts, [face]
    if p.shape == "cylinder":
        rb, rc = (hi[b] - lo[b]) / 2, (hi[c] - lo[c]) / 2
        assert rb == rc, p
        cb, cc = (hi[b] + lo[b]) / 2, (hi[c] + lo[c]) / 2
        n = SEGMENTS
        verts = []
        for end in (lo[a], hi[a]):
            for cs, sn in _circle(n):
                v = [0.0, 0.0, 0.0]
                v[a], v[b], v[c] = end, cb + rb * cs, cc + rc * sn
                verts.append(tuple(v))
        for end in (lo[a], hi[a]):
            v = [0.0, 0.0, 0.0]
            v[a], v[b], v[c] = end, cb, cc
            verts.append(tuple(v))
        c_lo, c_hi = 2 * n, 2 * n + 1
        faces = []
        for i in range(n):
            j = (i + 1) % n
            faces.append((i, j, n + j, n + i))
        for i in range(n):
            j = (i + 1) % n
            faces.append((c_hi, n + i, n + j))
            faces.append((c_lo, j, i))
        return verts, faces
    raise ValueError(f"unknown shape {p.shape!r}")


def _num(x: float) -> str:
    s = f"{x:.4f}"
    return "0.0000" if s == "-0.0000" else s


def obj_text(m: Model) -> str:
    """The model as OBJ text: vertices and faces only."""
    R = kit_to_file_rotation(m.up, m.front)
    t = np.asarray(m.offset)
    v_lines, f_lines = [], []
    base = 1
    for p in m.parts:
        verts, faces = part_geometry(p)
        fv = np.asarray(verts) @ R.T + t
        v_lines += [f"v {_num(x)} {_num(y)} {_num(z)}" for x, y, z in fv]
        f_lines += ["f " + " ".join(str(base + i) for i in f) for f in faces]
        base += len(verts)
    return "\n".join(v_lines + f_lines) + "\n"


# ---------------------------------------------------------------------------- truth


def _r(x: float) -> float:
    return round(float(x), 4) + 0.0


def part_truth(m: Model, p: Part) -> dict:
    roles = CABINET_ROLES if m.object_type == "cabinet" else TABLE_ROLES
    ext = [p.hi[i] - p.lo[i] for i in range(3)]
    if p.shape == "cylinder":
        d = ext[(p.axis + 1) % 3]
        size = [d, d, ext[p.axis]]
    else:
        size = sorted(ext, reverse=True)
    out = {"name": p.name, "label": p.label, "role": roles[p.name], "shape": p.shape,
           "min_mm": [_r(v) for v in p.lo], "max_mm": [_r(v) for v in p.hi],
           "size_mm": [_r(v) for v in size], "surface_only": p.shape == "quad"}
    if p.nominal_thickness_mm is not None:
        out["nominal_thickness_mm"] = _r(p.nominal_thickness_mm)
    return out


def truth(m: Model) -> dict:
    lo = np.min([p.lo for p in m.parts], axis=0)
    hi = np.max([p.hi for p in m.parts], axis=0)
    return {
        "name": m.name, "file": f"{m.name}.obj", "object_type": m.object_type,
        "description": m.description, "sources": list(m.sources),
        "units": "mm", "up": m.up, "front": m.front,
        "size_mm": [_r(v) for v in hi - lo],
        "model_to_kit": [[_r(v) for v in row] for row in model_to_kit(m)],
        "parts": [part_truth(m, p) for p in m.parts],
    }


def truth_text(m: Model) -> str:
    """JSON, one line per top-level value and per part (keys in a fixed order)."""
    lines = []
    for key, value in truth(m).items():
        if key == "parts":
            body = ",\n".join("    " + json.dumps(p) for p in value)
            lines.append(f'  "{key}": [\n{body}\n  ]')
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


# ---------------------------------------------------------------------------- output


def write_all(folder) -> list[Path]:
    """Write every model's OBJ and truth file into ``folder``; return the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for m in models():
        for path, text in ((folder / f"{m.name}.obj", obj_text(m)),
                           (folder / f"{m.name}.parts.json", truth_text(m))):
            path.write_bytes(text.encode("ascii"))
            written.append(path)
    return written


def main() -> None:
    for path in write_all(HERE):
        print(path.relative_to(HERE.parent))


if __name__ == "__main__":
    main()
