"""The shop's lists: fixed columns, one row per item, sorted, byte-identical on reruns."""

from __future__ import annotations

import csv
import io
import re
from dataclasses import replace

import pytest

from flatpack import export_csv
from flatpack.config import load_config
from flatpack.export_csv import (
    CUTLIST_COLUMNS,
    DRILLING_COLUMNS,
    HARDWARE_COLUMNS,
    axis_name,
    hardware_size,
    natural_key,
)
from flatpack.nest import nest
from flatpack.outdir import OutDir
from flatpack.samplekit import sample_kit

MM = re.compile(r"^-?\d+\.\d{2}$")


@pytest.fixture(scope="module")
def kit():
    k = sample_kit()
    return replace(k, sheets=nest(k, load_config()))


def write(kit, tmp_path, name="out"):
    target = tmp_path / name
    with OutDir(target) as od:
        written = export_csv.export(kit, od)
    assert written == ["cutlist.csv", "hardware.csv", "drilling.csv"]
    return {rel: (target / rel).read_bytes() for rel in written}


@pytest.fixture(scope="module")
def files(kit, tmp_path_factory):
    return write(kit, tmp_path_factory.mktemp("csv"))


def rows(data: bytes):
    text = data.decode("utf-8")
    return list(csv.reader(io.StringIO(text)))


def test_line_endings_and_headers(files):
    for rel, data in files.items():
        assert b"\r" not in data, rel
        assert data.endswith(b"\n"), rel
    assert tuple(rows(files["cutlist.csv"])[0]) == CUTLIST_COLUMNS
    assert tuple(rows(files["hardware.csv"])[0]) == HARDWARE_COLUMNS
    assert tuple(rows(files["drilling.csv"])[0]) == DRILLING_COLUMNS
    # the contract's fields, in its order, come first
    assert CUTLIST_COLUMNS[:11] == ("label", "role", "material", "thickness_mm", "cut_length_mm",
                                    "cut_width_mm", "finished_length_mm", "finished_width_mm",
                                    "grain", "edge_banding", "sheet")
    assert HARDWARE_COLUMNS == ("type", "size", "count")
    assert DRILLING_COLUMNS[:9] == ("part", "face", "x_mm", "y_mm", "z_mm", "axis",
                                    "diameter_mm", "depth_mm", "connector")


def test_cutlist_one_row_per_sheet_part(kit, files):
    body = [dict(zip(CUTLIST_COLUMNS, r, strict=True)) for r in rows(files["cutlist.csv"])[1:]]
    sheet_parts = {p.label: p for p in kit.parts if p.supply == "sheet"}
    assert sorted(r["label"] for r in body) == sorted(sheet_parts)
    where = {pl.part: (s.id, pl) for s in kit.sheets for pl in s.placements}
    for r in body:
        p = sheet_parts[r["label"]]
        assert (r["role"], r["material"], r["grain"]) == (p.role, p.material, p.grain)
        assert float(r["thickness_mm"]) == p.thickness_mm
        assert (float(r["cut_length_mm"]), float(r["cut_width_mm"])) == p.cut_size_mm[:2]
        assert (float(r["finished_length_mm"]), float(r["finished_width_mm"])) == p.size_mm[:2]
        assert r["edge_banding"].split("+") == list(p.edge_banding) or (
            r["edge_banding"] == "" and not p.edge_banding)
        sid, pl = where[p.id]
        assert r["sheet"] == sid and r["id"] == p.id
        assert (float(r["sheet_x_mm"]), float(r["sheet_y_mm"])) == (pl.x_mm, pl.y_mm)
        assert r["rotated"] == ("yes" if pl.rotated else "no")
        for k in ("thickness_mm", "cut_length_mm", "cut_width_mm", "finished_length_mm",
                  "finished_width_mm", "sheet_x_mm", "sheet_y_mm"):
            assert MM.match(r[k]), (k, r[k])
    labels = [r["label"] for r in body]
    assert labels == sorted(labels, key=natural_key)


def test_cutlist_without_nesting_leaves_sheet_empty(kit, tmp_path):
    files = write(replace(kit, sheets=()), tmp_path, "nonest")
    for r in rows(files["cutlist.csv"])[1:]:
        d = dict(zip(CUTLIST_COLUMNS, r, strict=True))
        assert d["sheet"] == d["sheet_x_mm"] == d["rotated"] == ""


def test_hardware_counts(kit, files):
    body = rows(files["hardware.csv"])[1:]
    want = kit.hardware()
    assert [r[0] for r in body] == sorted(h["type"] for h in want)
    assert {r[0]: int(r[2]) for r in body} == {h["type"]: h["count"] for h in want}
    sizes = {r[0]: r[1] for r in body}
    assert sizes["dowel-8x30"] == "8x30"
    assert sizes["cam-lock-15"] == "15"
    assert sizes["hanger-bolt-m8"] == "m8"


def test_hardware_size_parsing():
    assert hardware_size("nail-1.6x25") == "1.6x25"
    assert hardware_size("hinge-35-110") == "35-110"
    assert hardware_size("handle-128x10") == "128x10"
    assert hardware_size("glue") == ""


def test_drilling_one_row_per_hole(kit, files):
    body = [dict(zip(DRILLING_COLUMNS, r, strict=True)) for r in rows(files["drilling.csv"])[1:]]
    holes = [(p, h) for p in kit.parts for h in p.holes]
    assert len(body) == len(holes) > 40
    want = sorted((p.label, h.face, round(h.position_mm[0], 2), round(h.position_mm[1], 2),
                   round(h.position_mm[2], 2), h.diameter_mm, h.depth_mm, h.connector)
                  for p, h in holes)
    got = sorted((r["part"], r["face"], float(r["x_mm"]), float(r["y_mm"]), float(r["z_mm"]),
                  float(r["diameter_mm"]), float(r["depth_mm"]), r["connector"]) for r in body)
    assert got == want
    for r in body:
        for k in ("x_mm", "y_mm", "z_mm", "diameter_mm", "depth_mm"):
            assert MM.match(r[k]), (k, r[k])
        assert r["axis"] in ("+x", "-x", "+y", "-y", "+z", "-z")
    # the legs' holes are listed too (solid parts get drilled as well)
    assert any(r["part"] == "D1-leg" for r in body)
    keys = [(natural_key(r["part"]), r["face"], float(r["x_mm"]), float(r["y_mm"]))
            for r in body]
    assert keys == sorted(keys)


def test_reruns_are_byte_identical(kit, files, tmp_path):
    again = write(kit, tmp_path)
    assert again == files
    shuffled = replace(kit, parts=tuple(reversed(kit.parts)))
    assert write(shuffled, tmp_path, "shuffled") == files


def test_number_formatting():
    assert export_csv.mm(-0.0) == "0.00"
    assert export_csv.mm(-1e-9) == "0.00"
    assert export_csv.mm(22.5) == "22.50"
    assert axis_name((0.0, 0.0, -1.0)) == "-z"
    assert axis_name((1, 0, 0)) == "+x"
    assert axis_name((0.6, 0.8, 0.0)) == "0.6000 0.8000 0.0000"
    assert sorted(["A10", "A2", "A1"], key=natural_key) == ["A1", "A2", "A10"]
