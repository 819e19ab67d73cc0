"""DXF export: valid files, closed outlines, every hole exactly once on its layer, stable bytes."""

from __future__ import annotations

import io
import math
import re
from collections import Counter
from dataclasses import replace

import ezdxf
import pytest

from flatpack import export_dxf
from flatpack.config import load_config
from flatpack.export_dxf import EDGE_FACES, num, place
from flatpack.kitmodel import Hole
from flatpack.nest import nest
from flatpack.outdir import OutDir, safe_name
from flatpack.samplekit import sample_kit

LAYER = re.compile(r"^(0|Defpoints|CUT_OUTER|CUT_INNER|DRILL_D\d+(\.\d+)?_(Z\d+(\.\d+)?|THRU)|"
                   r"POCKET_Z\d+(\.\d+)?|LABEL|GRAIN|SHEET|TRIM|"
                   r"EDGE_(front|back|left|right)_DRILL_D\d+(\.\d+)?_Z\d+(\.\d+)?)$")


def with_extra_holes(kit):
    """The sample kit plus a through hole from the bottom, one from the top and a front-edge hole."""
    shelf = kit.part("P05")
    holes = shelf.holes + (
        Hole("bottom", (100.0, 140.0, 0.0), (0, 0, 1), 6.0, 18.0, "C90", through=True),
        Hole("top", (460.0, 140.0, 18.0), (0, 0, -1), 4.5, 18.0, "C91", through=True),
        Hole("front", (281.5, 0.0, 9.0), (0, 1, 0), 8.0, 20.0, "C92"),
    )
    parts = tuple(replace(p, holes=holes) if p.id == "P05" else p for p in kit.parts)
    return replace(kit, parts=parts)


def export_all(kit, cfg, tmp_path, name="out"):
    target = tmp_path / name
    with OutDir(target) as od:
        written = export_dxf.export(kit, cfg, od)
    return {rel: (target / rel).read_bytes() for rel in written}


def read(data: bytes):
    return ezdxf.read(io.StringIO(data.decode("utf-8")))


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def kit(cfg):
    k = with_extra_holes(sample_kit())
    return replace(k, sheets=nest(k, cfg))


@pytest.fixture(scope="module")
def files(kit, cfg, tmp_path_factory):
    return export_all(kit, cfg, tmp_path_factory.mktemp("dxf"))


def entities(doc, layer=None, kind=None):
    return [e for e in doc.modelspace()
            if (layer is None or e.dxf.layer == layer) and (kind is None or e.dxftype() == kind)]


def point_in_polygon(x, y, poly):
    inside = False
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


def dist_to_edges(x, y, poly):
    best = math.inf
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        dx, dy = x1 - x0, y1 - y0
        t = max(0.0, min(1.0, ((x - x0) * dx + (y - y0) * dy) / (dx * dx + dy * dy or 1.0)))
        best = min(best, math.hypot(x - (x0 + t * dx), y - (y0 + t * dy)))
    return best


def circle_inside(c, poly):
    x, y = c.dxf.center.x, c.dxf.center.y
    return point_in_polygon(x, y, poly) and dist_to_edges(x, y, poly) >= c.dxf.radius - 1e-6


def outline_points(e):
    return [(p[0], p[1]) for p in e.get_points("xy")]


def test_expected_files(kit, files):
    sheet_parts = [p for p in kit.parts if p.supply == "sheet"]
    for p in sheet_parts:
        assert f"cut/{safe_name(p.label)}.dxf" in files
        has_bottom = any(h.face == "bottom" and not h.through for h in p.holes)
        assert (f"cut/{safe_name(p.label)}.bottom.dxf" in files) == has_bottom
    assert not any("leg" in rel for rel in files), "solid parts get no cut DXF"
    sheet_files = sorted(rel for rel in files if rel.startswith("sheets/"))
    assert len(sheet_files) == len(kit.sheets)
    assert "sheets/particleboard-white-18-18-1.dxf" in sheet_files
    assert "sheets/hdf-3-3-1.dxf" in sheet_files


def test_every_file_is_valid_mm_dxf(files):
    for rel, data in files.items():
        doc = read(data)
        auditor = doc.audit()
        assert not auditor.has_errors, (rel, [str(e) for e in auditor.errors])
        assert doc.header["$INSUNITS"] == 4, rel
        assert doc.units == ezdxf.units.MM
        for layer in doc.layers:
            assert LAYER.match(layer.dxf.name), (rel, layer.dxf.name)
        for e in doc.modelspace():
            assert LAYER.match(e.dxf.layer), (rel, e.dxf.layer)


def test_outlines_are_closed_polylines(files):
    for rel, data in files.items():
        doc = read(data)
        for e in doc.modelspace():
            if e.dxf.layer in ("CUT_OUTER", "CUT_INNER", "SHEET", "TRIM"):
                assert e.dxftype() == "LWPOLYLINE" and e.closed, (rel, e.dxftype())
            assert e.dxftype() in ("LWPOLYLINE", "CIRCLE", "TEXT"), (rel, e.dxftype())
            if e.dxftype() == "CIRCLE":
                assert e.dxf.layer.startswith(("DRILL_", "EDGE_", "POCKET_")), rel
        if rel.startswith("cut/"):
            assert len(entities(doc, "CUT_OUTER")) == 1, rel


def test_circles_inside_their_outline(kit, files):
    for rel, data in files.items():
        doc = read(data)
        outlines = [outline_points(e) for e in entities(doc, "CUT_OUTER")]
        frames = [outline_points(e) for e in entities(doc, "LABEL", "LWPOLYLINE")]
        for c in entities(doc, kind="CIRCLE"):
            if c.dxf.layer.startswith("EDGE_"):
                # edge holes: beside the part, inside their edge view, never on the part
                assert any(circle_inside(c, f) for f in frames), (rel, c.dxf.center)
                assert not any(point_in_polygon(c.dxf.center.x, c.dxf.center.y, o)
                               for o in outlines), rel
            else:
                assert any(circle_inside(c, o) for o in outlines), (rel, c.dxf.layer,
                                                                     c.dxf.center)


def expected_circles(part):
    """(file suffix, layer, x, y, d) for every hole, computed from the contract."""
    W = part.size_mm[1]
    out = []
    for h in part.holes:
        x, y, _ = h.position_mm
        d, z = num(h.diameter_mm), num(h.depth_mm)
        if h.face in EDGE_FACES:
            out.append(("", f"EDGE_{h.face}_DRILL_D{d}_Z{z}", None, None, h.diameter_mm))
        elif h.through:
            out.append(("", f"DRILL_D{d}_THRU", x, y, h.diameter_mm))
        elif h.face == "top":
            out.append(("", f"DRILL_D{d}_Z{z}", x, y, h.diameter_mm))
        else:
            assert h.face == "bottom"
            out.append((".bottom", f"DRILL_D{d}_Z{z}", x, W - y, h.diameter_mm))
    return out


def test_every_hole_exactly_once_on_its_layer(kit, files):
    n_checked = 0
    for part in kit.parts:
        if part.supply != "sheet":
            continue
        found = []
        for suffix in ("", ".bottom"):
            rel = f"cut/{safe_name(part.label)}{suffix}.dxf"
            if rel not in files:
                continue
            for c in entities(read(files[rel]), kind="CIRCLE"):
                edge = c.dxf.layer.startswith("EDGE_")
                found.append((suffix, c.dxf.layer, None if edge else round(c.dxf.center.x, 3),
                              None if edge else round(c.dxf.center.y, 3),
                              round(2 * c.dxf.radius, 3)))
        want = [(s, layer, None if x is None else round(x, 3), None if y is None else round(y, 3),
                 round(d, 3)) for s, layer, x, y, d in expected_circles(part)]
        assert Counter(found) == Counter(want), part.label
        n_checked += len(want)
    assert n_checked == sum(len(p.holes) for p in kit.parts if p.supply == "sheet")
    assert n_checked > 40


def test_layer_names_as_the_contract(files):
    door = read(files["cut/C1-door.dxf"])
    assert entities(door, "DRILL_D35_Z13", "CIRCLE"), "hinge cups drilled 35 mm, 13 deep"
    bottom = read(files["cut/A3-bottom.dxf"])
    assert len(entities(bottom, "DRILL_D15_Z12.5", "CIRCLE")) == 4, "cam housings on top"
    assert len(entities(bottom, "EDGE_left_DRILL_D8_Z20", "CIRCLE")) == 2
    assert len(entities(bottom, "EDGE_right_DRILL_D8_Z34", "CIRCLE")) == 2
    under = read(files["cut/A3-bottom.bottom.dxf"])
    assert len(entities(under, "DRILL_D7_Z14", "CIRCLE")) == 4, "leg bolts from below"
    shelf = read(files["cut/A5-shelf.dxf"])
    assert entities(shelf, "DRILL_D6_THRU") and entities(shelf, "DRILL_D4.5_THRU")
    assert entities(shelf, "EDGE_front_DRILL_D8_Z20")
    assert [num(v) for v in (8.0, 4.5, 12.5, 0.0, 35, 1.25, -0.0)] == \
        ["8", "4.5", "12.5", "0", "35", "1.25", "0"]


def test_top_view_is_part_frame_and_bottom_view_is_flipped(kit, files):
    part = kit.part("P03")
    top = read(files["cut/A3-bottom.dxf"])
    (outline,) = entities(top, "CUT_OUTER")
    xs, ys = zip(*outline_points(outline), strict=True)
    # cut rectangle: 564 x 299, banded on the front (y = 0) edge by 1 mm
    assert (min(xs), max(xs), min(ys), max(ys)) == (0.0, 564.0, 1.0, 300.0)
    h = next(h for h in part.holes if h.face == "top")
    assert any(abs(c.dxf.center.x - h.position_mm[0]) < 1e-9
               and abs(c.dxf.center.y - h.position_mm[1]) < 1e-9
               for c in entities(top, kind="CIRCLE"))
    under = read(files["cut/A3-bottom.bottom.dxf"])
    (outline,) = entities(under, "CUT_OUTER")
    xs, ys = zip(*outline_points(outline), strict=True)
    assert (min(xs), max(xs), min(ys), max(ys)) == (0.0, 564.0, 0.0, 299.0)


def test_grain_arrow_only_with_grain(kit, cfg, tmp_path):
    files = export_all(kit, cfg, tmp_path)
    assert not any(entities(read(d), "GRAIN") for d in files.values())
    ply = replace(kit.part("P05"), material="plywood-12", grain="length")
    k = replace(kit, parts=(ply,), sheets=())
    k = replace(k, sheets=nest(k, cfg))
    files = export_all(k, cfg, tmp_path, "grain")
    arrows = entities(read(files["cut/A5-shelf.dxf"]), "GRAIN", "LWPOLYLINE")
    assert arrows and not any(e.closed for e in arrows)
    shaft = max(arrows, key=lambda e: len(outline_points(e)) == 2)
    (x0, y0), (x1, y1) = outline_points(shaft)
    assert y0 == y1 and x1 > x0, "the arrow runs along the part length"


def test_sheet_files_show_placed_parts(kit, files):
    count = {}
    for sheet in kit.sheets:
        count[sheet.material] = count.get(sheet.material, 0) + 1
        rel = f"sheets/{sheet.material}-{num(sheet.thickness_mm)}-{count[sheet.material]}.dxf"
        doc = read(files[rel])
        (outline,) = entities(doc, "SHEET")
        xs, ys = zip(*outline_points(outline), strict=True)
        assert (max(xs), max(ys)) == sheet.size_mm
        (trim,) = entities(doc, "TRIM")
        t = sheet.trim_mm
        tx, ty = zip(*outline_points(trim), strict=True)
        assert (min(tx), min(ty), max(tx), max(ty)) == (t, t, sheet.size_mm[0] - t,
                                                        sheet.size_mm[1] - t)
        parts = entities(doc, "CUT_OUTER")
        assert len(parts) == len(sheet.placements)
        want_circles = 0
        for pl, e in zip(sheet.placements, parts, strict=True):
            part = kit.part(pl.part)
            px, py = zip(*outline_points(e), strict=True)
            L, W = part.cut_size_mm[0], part.cut_size_mm[1]
            w, h = (W, L) if pl.rotated else (L, W)
            assert (min(px), min(py)) == pytest.approx((pl.x_mm, pl.y_mm))
            assert (max(px), max(py)) == pytest.approx((pl.x_mm + w, pl.y_mm + h))
            want_circles += sum(1 for hole in part.holes if hole.face == "top" or hole.through)
        circles = entities(doc, kind="CIRCLE")
        assert len(circles) == want_circles
        assert not any(c.dxf.layer.startswith("EDGE_") for c in circles)


def test_rotated_placement_maps_holes(kit):
    from flatpack.kitmodel import Placement

    part = kit.part("P03")  # banded on the front: cut rectangle starts at y = 1
    pl = Placement(part="P03", x_mm=100.0, y_mm=50.0, rotated=True)
    # the cut rectangle's corner (0, 1) goes to (x + W, y); its far corner (564, 300) to (x, y + L)
    assert place(part, pl, 0.0, 1.0) == pytest.approx((100.0 + 299.0, 50.0))
    assert place(part, pl, 564.0, 300.0) == pytest.approx((100.0, 50.0 + 564.0))
    flat = Placement(part="P03", x_mm=100.0, y_mm=50.0, rotated=False)
    assert place(part, flat, 0.0, 1.0) == pytest.approx((100.0, 50.0))


def test_reruns_are_byte_identical(kit, cfg, files, tmp_path):
    import time

    time.sleep(0.01)
    again = export_all(kit, cfg, tmp_path)
    assert again.keys() == files.keys()
    for rel in files:
        assert again[rel] == files[rel], rel
    text = files["cut/A3-bottom.dxf"].decode()
    assert "@ 2000-01-01T00:00:00" in text, "ezdxf's fixed marker, not the time of writing"
    lines = text.splitlines()
    for var in ("$FINGERPRINTGUID", "$VERSIONGUID"):
        i = lines.index(var)
        assert lines[i + 2] == "{00000000-0000-0000-0000-000000000000}", var


def test_layer_map_renames_every_layer(kit, tmp_path):
    toml = tmp_path / "shop.toml"
    toml.write_text('[dxf.layers]\nCUT_OUTER = "0_OUTSIDE"\n"DRILL_*" = "BORE_"\n'
                    'LABEL = "TEXT_NOCUT"\n"EDGE_*" = "SIDE_"\n', encoding="utf-8")
    cfg = load_config(toml)
    files = export_all(kit, cfg, tmp_path, "mapped")
    names = set()
    for data in files.values():
        doc = read(data)
        names |= {layer.dxf.name for layer in doc.layers}
    assert "0_OUTSIDE" in names and "TEXT_NOCUT" in names
    assert "BORE_D35_Z13" in names and "SIDE_left_DRILL_D8_Z20" in names
    assert not any(n in ("CUT_OUTER", "LABEL") or n.startswith(("DRILL_", "EDGE_"))
                   for n in names)
    door = read(files["cut/C1-door.dxf"])
    assert entities(door, "BORE_D35_Z13", "CIRCLE")
    assert entities(door, "0_OUTSIDE", "LWPOLYLINE")


_HASH_SCRIPT = """
import hashlib, pathlib, sys, tempfile
from dataclasses import replace
from flatpack import export_csv, export_dxf
from flatpack.config import load_config
from flatpack.nest import nest
from flatpack.outdir import OutDir
from flatpack.samplekit import sample_kit
cfg = load_config()
kit = sample_kit()
kit = replace(kit, sheets=nest(kit, cfg))
target = pathlib.Path(tempfile.mkdtemp()) / "out"
with OutDir(target) as od:
    written = export_dxf.export(kit, cfg, od) + export_csv.export(kit, od)
h = hashlib.sha256()
for rel in sorted(written):
    h.update(rel.encode() + b"\\0" + (target / rel).read_bytes())
print(h.hexdigest())
"""


def test_bytes_do_not_depend_on_the_hash_seed():
    """Set iteration follows PYTHONHASHSEED: two processes must still write the same bytes."""
    import os
    import subprocess
    import sys

    digests = set()
    for seed in ("1", "4242"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = subprocess.run([sys.executable, "-c", _HASH_SCRIPT], env=env, check=True,
                             capture_output=True, text=True, timeout=120)
        digests.add(out.stdout.strip())
    assert len(digests) == 1
