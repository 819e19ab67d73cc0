"""Nesting: every sheet part placed once, inside the trimmed sheet, kerf apart, grain kept."""

from __future__ import annotations

import random
from dataclasses import replace
from itertools import combinations

import pytest

from flatpack import nest as nest_mod
from flatpack.config import load_config
from flatpack.errors import FabricationError
from flatpack.nest import nest, sheet_bound
from flatpack.samplekit import sample_kit

EPS = 1e-6


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def kit():
    return sample_kit()


def synthetic_kit(n: int, material: str = "particleboard-white-18", seed: int = 1,
                  width_grain_every: int = 0):
    """n sheet panels of random sizes (seeded), built from the sample kit's bottom panel."""
    base = sample_kit()
    proto = base.part("P03")
    rng = random.Random(seed)
    parts = []
    for i in range(n):
        L = float(rng.randint(200, 1900))
        W = float(rng.randint(100, int(min(L, 700))))
        grain = "width" if width_grain_every and i % width_grain_every == 0 else "length"
        if width_grain_every and grain == "width":
            L, W = min(L, 1100.0), min(W, 1100.0)
        parts.append(replace(proto, id=f"P{i + 1:03d}", label=f"X{i + 1}-panel",
                             size_mm=(L, W, 18.0), cut_size_mm=(L, W, 18.0),
                             material=material, grain=grain, holes=(), edge_banding=()))
    return replace(base, parts=tuple(parts), sheets=())


def rects(kit, sheet):
    """(x0, y0, x1, y1) of each placement, as the cut rectangle lies on the sheet."""
    out = []
    for p in sheet.placements:
        part = kit.part(p.part)
        L, W = part.cut_size_mm[0], part.cut_size_mm[1]
        w, h = (W, L) if p.rotated else (L, W)
        out.append((p.part, (p.x_mm, p.y_mm, p.x_mm + w, p.y_mm + h)))
    return out


def check_layout(kit, sheets, cfg, *, kerf, trim, spacing):
    sheet_parts = sorted(p.id for p in kit.parts if p.supply == "sheet")
    placed = sorted(pl.part for s in sheets for pl in s.placements)
    assert placed == sheet_parts, "every sheet part placed exactly once"
    gap = kerf + spacing
    for s in sheets:
        m = cfg.material(s.material)
        assert s.size_mm == m.sheet_mm
        assert s.thickness_mm == m.thickness_mm
        assert (s.kerf_mm, s.trim_mm, s.spacing_mm) == (kerf, trim, spacing)
        for pl in s.placements:
            assert kit.part(pl.part).material == s.material
        rs = rects(kit, s)
        for _, (x0, y0, x1, y1) in rs:
            assert x0 >= trim - EPS and y0 >= trim - EPS
            assert x1 <= s.size_mm[0] - trim + EPS and y1 <= s.size_mm[1] - trim + EPS
        for (a, (ax0, ay0, ax1, ay1)), (b, (bx0, by0, bx1, by1)) in combinations(rs, 2):
            sep_x = max(bx0 - ax1, ax0 - bx1)
            sep_y = max(by0 - ay1, ay0 - by1)
            assert max(sep_x, sep_y) >= gap - EPS, f"{a} and {b} closer than {gap} mm"
        area = sum(kit.part(p).cut_size_mm[0] * kit.part(p).cut_size_mm[1] for p, _ in rs)
        assert s.utilization == pytest.approx(area / (s.size_mm[0] * s.size_mm[1]), abs=1e-4)
        keys = [(p.y_mm, p.x_mm, p.part) for p in s.placements]
        assert keys == sorted(keys), "placements sorted"
    assert [s.id for s in sheets] == [f"S{i + 1}" for i in range(len(sheets))]
    mats = [s.material for s in sheets]
    assert mats == sorted(mats), "sheets grouped by material, in name order"


def test_sample_kit_guillotine(kit, cfg):
    sheets = nest(kit, cfg)
    n = cfg.nesting
    check_layout(kit, sheets, cfg, kerf=n["kerf_mm"], trim=n["trim_mm"], spacing=n["spacing_mm"])
    assert {s.material for s in sheets} == {"particleboard-white-18", "hdf-3"}
    assert all(s.mode == "guillotine" for s in sheets)
    # legs are solid stock: never nested
    assert not any(pl.part in ("P08", "P09", "P10", "P11") for s in sheets for pl in s.placements)
    bound = sheet_bound(kit, cfg)
    for mat, b in bound.items():
        assert sum(s.material == mat for s in sheets) <= b + 1


def test_sample_kit_free_mode_and_overrides(kit, cfg):
    sheets = nest(kit, cfg, mode="free", kerf_mm=6.0, trim_mm=25.0, spacing_mm=4.0)
    check_layout(kit, sheets, cfg, kerf=6.0, trim=25.0, spacing=4.0)
    assert all(s.mode == "free" for s in sheets)


@pytest.fixture(scope="module")
def kit30():
    return synthetic_kit(30)


@pytest.mark.parametrize("mode", ["guillotine", "free"])
def test_thirty_parts(kit30, cfg, mode):
    sheets = nest(kit30, cfg, mode=mode)
    n = cfg.nesting
    check_layout(kit30, sheets, cfg, kerf=n["kerf_mm"], trim=n["trim_mm"],
                 spacing=n["spacing_mm"])
    bound = sheet_bound(kit30, cfg, mode=mode)["particleboard-white-18"]
    assert bound >= 1
    assert len(sheets) <= bound + 1
    total = sum(p.cut_size_mm[0] * p.cut_size_mm[1] for p in kit30.parts)
    usable = (2800 - 20) * (2070 - 20)
    assert bound >= -(-total // usable), "never below the area bound"


def test_deterministic_rerun(kit30, cfg):
    """The solver itself, not the cache: same input, same sheets."""
    nest_mod._run.cache_clear()
    a = nest(kit30, cfg)
    nest_mod._run.cache_clear()
    b = nest(kit30, cfg)
    assert a == b
    nest_mod._run.cache_clear()
    c = nest(kit30, cfg, mode="free")
    nest_mod._run.cache_clear()
    assert nest(kit30, cfg, mode="free") == c


def test_part_order_does_not_matter(kit30, cfg):
    shuffled = replace(kit30, parts=tuple(reversed(kit30.parts)))
    assert nest(shuffled, cfg) == nest(kit30, cfg)


@pytest.mark.parametrize("mode", ["guillotine", "free"])
def test_grain_parts_never_rotated(cfg, mode):
    kit = synthetic_kit(16, material="plywood-12", seed=3, width_grain_every=5)
    assert cfg.material("plywood-12").grain
    sheets = nest(kit, cfg, mode=mode)
    n = cfg.nesting
    check_layout(kit, sheets, cfg, kerf=n["kerf_mm"], trim=n["trim_mm"], spacing=n["spacing_mm"])
    by_id = {p.id: p for p in kit.parts}
    seen = {"length": 0, "width": 0}
    for s in sheets:
        for pl in s.placements:
            g = by_id[pl.part].grain
            seen[g] += 1
            # the grain runs along the sheet length: a length-grain part keeps its
            # length along x, a width-grain part is always turned
            assert pl.rotated == (g == "width"), pl
    assert seen["length"] and seen["width"]
    bound = sheet_bound(kit, cfg, mode=mode)["plywood-12"]
    assert len(sheets) <= bound + 1


def test_without_grain_parts_may_turn(cfg):
    # a part longer than the sheet is wide but as narrow as it is long fits only turned
    kit = synthetic_kit(1)
    tall = replace(kit.parts[0], size_mm=(1500.0, 2700.0, 18.0), cut_size_mm=(1500.0, 2700.0, 18.0))
    sheets = nest(replace(kit, parts=(tall,)), cfg)
    assert len(sheets) == 1 and sheets[0].placements[0].rotated


def test_oversize_part_is_a_fabrication_error(cfg):
    kit = synthetic_kit(3)
    big = replace(kit.parts[1], label="X2-huge", size_mm=(2900.0, 500.0, 18.0),
                  cut_size_mm=(2900.0, 500.0, 18.0))
    kit = replace(kit, parts=(kit.parts[0], big, kit.parts[2]))
    with pytest.raises(FabricationError) as e:
        nest(kit, cfg)
    msg = str(e.value)
    assert "\n" not in msg
    assert "X2-huge" in msg and "2900 x 500" in msg and "2800 x 2070" in msg
    assert e.value.exit_code == 5


def test_trim_makes_a_part_oversize(cfg):
    # 2790 fits the 2800 sheet, not once 10 mm come off each end
    kit = synthetic_kit(1)
    p = replace(kit.parts[0], label="X1-long", size_mm=(2790.0, 300.0, 18.0),
                cut_size_mm=(2790.0, 300.0, 18.0))
    kit = replace(kit, parts=(p,))
    assert nest(kit, cfg, trim_mm=0.0)
    with pytest.raises(FabricationError, match="X1-long"):
        nest(kit, cfg, trim_mm=10.0)


def test_grain_blocks_the_turn(cfg):
    kit = synthetic_kit(1, material="plywood-12")
    # 1500 x 1190 fits plywood's 2440 x 1220 sheet (less trim) only lengthwise
    ok = replace(kit.parts[0], size_mm=(1500.0, 1190.0, 12.0), cut_size_mm=(1500.0, 1190.0, 12.0))
    assert nest(replace(kit, parts=(ok,)), cfg)
    turned = replace(ok, label="X1-across", grain="width")
    with pytest.raises(FabricationError, match="X1-across.*with the grain"):
        nest(replace(kit, parts=(turned,)), cfg)


def test_nothing_to_nest(kit, cfg):
    solid_only = replace(kit, parts=tuple(p for p in kit.parts if p.supply != "sheet"))
    assert nest(solid_only, cfg) == ()
    assert sheet_bound(solid_only, cfg) == {}


def test_identical_parts_share_sheets(cfg):
    kit = synthetic_kit(1)
    shelf = replace(kit.parts[0], size_mm=(560.0, 280.0, 18.0), cut_size_mm=(560.0, 280.0, 18.0))
    parts = tuple(replace(shelf, id=f"P{i:02d}", label=f"S{i}-shelf") for i in range(1, 41))
    kit = replace(kit, parts=parts)
    sheets = nest(kit, cfg)
    check_layout(kit, sheets, cfg, kerf=3.2, trim=10.0, spacing=0.0)
    # 40 x 560 x 280 = 6.27 m2 on 5.7 m2 sheets: two sheets
    assert len(sheets) == 2


def test_bad_mode_is_a_usage_error(kit, cfg):
    from flatpack.errors import UsageError

    with pytest.raises(UsageError):
        nest(kit, cfg, mode="laser")
