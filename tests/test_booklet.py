"""The assembly booklet: page model, template, PDF, and what each page says."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from flatpack.booklet import TemplateError, build_pages, load_template, page_plan, render_pdf, write
from flatpack.booklet.draw import Camera, Look, Solid, hidden, paint_order
from flatpack.booklet.model import (
    Circle,
    Poly,
    Text,
    num,
    part_groups,
    step_count_text,
    step_hardware,
)
from flatpack.config import load_config
from flatpack.kitmodel import Part, Placement, Sheet, Step, rigid, translation
from flatpack.outdir import OutDir
from flatpack.samplekit import sample_kit

PDFTOPPM = shutil.which("pdftoppm")
PDFTOTEXT = shutil.which("pdftotext")


# ---------------------------------------------------------------- fixtures

def kit_with_sheets():
    """The sample kit nested by hand: three sheets (two of board, one of hdf)."""
    k = sample_kit()
    sheets = (
        Sheet("S1", "particleboard-white-18", 18.0, (2800.0, 2070.0), 3.0, 10.0, 3.0, 0.42,
              (Placement("P01", 10.0, 10.0, False), Placement("P02", 10.0, 313.0, False),
               Placement("P07", 813.0, 10.0, False), Placement("P05", 813.0, 1100.0, True))),
        Sheet("S2", "particleboard-white-18", 18.0, (2800.0, 2070.0), 3.0, 10.0, 3.0, 0.06,
              (Placement("P03", 10.0, 10.0, False), Placement("P04", 10.0, 313.0, False))),
        Sheet("S3", "hdf-3", 3.0, (2440.0, 1220.0), 3.0, 10.0, 3.0, 0.16,
              (Placement("P06", 10.0, 10.0, True),)),
    )
    return dataclasses.replace(k, sheets=sheets)


def big_kit(n_shelves: int = 19):
    """The sample cabinet with ``n_shelves`` extra shelves (30 parts), one step per shelf."""
    k = sample_kit()
    shelf = k.part("P05")
    parts, steps = list(k.parts), list(k.steps[:4])
    for i in range(n_shelves):
        z = 130.0 + i * 35.0
        pid = f"P{12 + i:02d}"
        parts.append(dataclasses.replace(shelf, id=pid, label=f"E{i + 1}-shelf",
                                         transform=translation(-281.5, -150.0, z)))
        steps.append(Step(5 + i, f"Insert shelf {i + 1}", (pid,), (), (0.0, 1.0, 0.0)))
    steps.append(dataclasses.replace(k.steps[4], n=5 + n_shelves))
    return dataclasses.replace(k, parts=tuple(parts), steps=tuple(steps))


@pytest.fixture(scope="module")
def template():
    return load_template()


@pytest.fixture(scope="module")
def sheet_kit():
    return kit_with_sheets()


@pytest.fixture(scope="module")
def sheet_pages(sheet_kit, template):
    return build_pages(sheet_kit, template)


@pytest.fixture(scope="module")
def sheet_pdf(sheet_pages, template, tmp_path_factory):
    path = tmp_path_factory.mktemp("booklet") / "booklet.pdf"
    path.write_bytes(render_pdf(sheet_pages, template))
    return path


def expected_count(kit, t) -> int:
    """What the kit implies, counted here independently of the page model."""
    lay = t.layout
    groups = {}
    def mm(v):  # parts are the same part to a hundredth of a millimetre
        return tuple(round(x, 2) for x in v)
    for p in kit.parts:
        key = (p.shape, mm(p.size_mm), mm(p.cut_size_mm), p.material, tuple(sorted(p.edge_banding)),
               tuple(sorted((h.face, mm(h.position_mm), h.diameter_mm, h.depth_mm) for h in p.holes)))
        groups[key] = groups.get(key, 0) + 1
    drilled = [p for p in kit.parts if p.holes and p.supply in lay.drilling_supplies]
    return (1 + math.ceil(len(groups) / lay.parts_per_page)
            + math.ceil(len(kit.hardware()) / (lay.hardware_columns * lay.hardware_rows))
            + math.ceil(len(kit.sheets) / lay.sheets_per_page)
            + len(drilled)
            + math.ceil(len(kit.steps) / lay.steps_per_page)
            + 1 + 1)


def page_text(pdf, n: int) -> str:
    return subprocess.run([PDFTOTEXT, "-f", str(n), "-l", str(n), str(pdf), "-"],
                          check=True, capture_output=True, text=True).stdout


def labels_in(text: str, labels) -> set[str]:
    return {lab for lab in labels if re.search(rf"(?<![\w-]){re.escape(lab)}(?![\w-])", text)}


# ---------------------------------------------------------------- the template

def test_template_loads_every_key(template):
    assert template.words.step_title.format(n=3, total=5) == "Step 3"
    assert template.words.parts_title == "Parts"
    assert template.words.hardware_title == "Hardware"
    assert template.paper_mm("a4") == (210.0, 297.0)


@pytest.mark.parametrize("text, key", [
    ('[words]\nnonsense = "x"\n', "words.nonsense"),
    ('[colours]\nnew = "#ff0000"\n', "colours"),
    ('[style.new_part]\nfil = "#ff0000"\n', "style.new_part.fil"),
    ('[style.bogus]\nstroke = "#ff0000"\nfill = ""\nwidth_pt = 1.0\n', "style.bogus"),
])
def test_unknown_template_key_is_an_error(tmp_path, text, key):
    f = tmp_path / "shop.toml"
    f.write_text(text)
    with pytest.raises(TemplateError) as exc:
        load_template(f)
    assert key in exc.value.details and "unknown key" in exc.value.details
    assert exc.value.exit_code == 2


def test_template_problems_are_collected(tmp_path):
    f = tmp_path / "shop.toml"
    f.write_text('[words]\nstep_title = "Stage {m}"\n[style.arrow]\nstroke = "red"\n'
                 '[layout]\nsteps_per_page = 3\n[text.title]\nsize_pt = "big"\n')
    with pytest.raises(TemplateError) as exc:
        load_template(f)
    d = exc.value.details
    assert "words.step_title: unknown placeholder {m}" in d
    assert "style.arrow.stroke" in d
    assert "layout.steps_per_page" in d
    assert "text.title.size_pt: expected float" in d


def test_shop_template_changes_the_wording(tmp_path):
    f = tmp_path / "shop.toml"
    f.write_text('[words]\nstep_title = "Schritt {n}"\nstep_count = "{count} St. {type}"\n')
    t = load_template(f)
    pages = build_pages(sample_kit(), t)
    steps = [p for p in pages if p.kind == "step"]
    assert "Schritt 1" in steps[0].texts()
    assert "8 St. dowel-8x30" in steps[0].texts()


# ---------------------------------------------------------------- the page model

def test_page_count_is_what_the_kit_implies(template):
    for kit in (sample_kit(), kit_with_sheets()):
        pages = build_pages(kit, template)
        assert len(pages) == expected_count(kit, template) == sum(page_plan(kit, template).values())
        assert [p.number for p in pages] == list(range(1, len(pages) + 1))
    kinds = [p.kind for p in build_pages(kit_with_sheets(), template)]
    order = ["cover", "parts", "hardware", "sheets", "drilling", "step", "exploded", "finished"]
    assert kinds == sorted(kinds, key=order.index)
    assert kinds[0] == "cover" and kinds[-2:] == ["exploded", "finished"]
    assert "sheets" not in [p.kind for p in build_pages(sample_kit(), template)]


def test_two_steps_a_page(tmp_path):
    f = tmp_path / "half.toml"
    f.write_text("[layout]\nsteps_per_page = 2\nsheets_per_page = 1\n")
    t = load_template(f)
    kit = kit_with_sheets()
    pages = build_pages(kit, t)
    assert len(pages) == expected_count(kit, t)
    steps = [p for p in pages if p.kind == "step"]
    assert [p.steps for p in steps] == [(1, 2), (3, 4), (5,)]
    assert len([p for p in pages if p.kind == "sheets"]) == 3


def test_every_element_is_on_the_page(sheet_pages):
    for page in sheet_pages:
        W, H = page.size_mm
        for e in page.walk():
            if isinstance(e, Poly):
                pts = np.asarray(e.points)
                assert pts.min() >= -1e-6 and (pts[:, 0] <= W).all() and (pts[:, 1] <= H).all(), \
                    (page.number, page.kind)
            elif isinstance(e, (Text, Circle)):
                x, y = e.pos if isinstance(e, Text) else e.centre
                assert 0 <= x <= W and 0 <= y <= H, (page.number, page.kind, e)


def test_parts_inventory_lists_every_part_once(sheet_kit, sheet_pages):
    inv = [p for p in sheet_pages if p.kind == "parts"]
    listed = [pid for p in inv for pid in p.parts]
    assert sorted(listed) == sorted(p.id for p in sheet_kit.parts)
    text = " ".join(t for p in inv for t in p.texts())
    for part in sheet_kit.parts:
        assert part.label in text and part.material in text
    legs = [g for g in part_groups(sheet_kit) if g[0].name == "leg"]
    assert len(legs) == 1 and len(legs[0]) == 4
    assert "4x" in inv[0].texts()


def test_hardware_inventory_draws_every_type(sheet_kit, sheet_pages):
    hw_pages = [p for p in sheet_pages if p.kind == "hardware"]
    shown = dict(h for p in hw_pages for h in p.hardware)
    assert shown == {h["type"]: h["count"] for h in sheet_kit.hardware()}
    glyphs = {g.ref for p in hw_pages for g in p.groups("glyph")}
    assert glyphs == set(shown)
    notes = [t for p in hw_pages for t in p.texts()]
    assert notes.count("actual size") >= len(shown) - 1  # all but the largest fit at 1:1


def test_cutting_diagrams_show_every_placement(sheet_kit, sheet_pages):
    pages = [p for p in sheet_pages if p.kind == "sheets"]
    assert [s for p in pages for s in p.sheets] == ["S1", "S2", "S3"]
    for p in pages:
        placed = {g.ref for g in p.groups("placement")}
        assert placed == set(p.parts)
        text = " ".join(p.texts())
        for pid in p.parts:
            assert sheet_kit.part(pid).label in text
        assert "Kerf 3 mm" in text and "trim 10 mm" in text


def test_drilling_pages_dimension_every_hole(sheet_kit, sheet_pages, template):
    pages = [p for p in sheet_pages if p.kind == "drilling"]
    want = [p for p in sheet_kit.parts if p.holes and p.supply in template.layout.drilling_supplies]
    assert [p.parts[0] for p in pages] == [p.id for p in want]
    for page in pages:
        part = sheet_kit.part(page.parts[0])
        L, W, T = part.size_mm
        dims = {g.ref for g in page.groups("dimension")}
        assert num(L) in dims and num(W) in dims
        for h in part.holes:
            x, y, z = h.position_mm
            if h.face == "top":
                need = (x, y)
            elif h.face == "bottom":
                need = (x, W - y)
            elif h.face in ("front", "back"):
                need = (x,)
            else:
                need = (y,)
            for v in need:
                assert num(v) in dims, (part.label, h)
        assert len(page.groups("hole")) == len(part.holes) + sum(h.through for h in part.holes)


def test_step_pages_show_new_parts_in_colour(template):
    kit = sample_kit()
    pages = [p for p in build_pages(kit, template) if p.kind == "step"]
    new_fill = template.style.new_part.fill
    placed: list[str] = []
    for page, step in zip(pages, kit.steps, strict=True):
        assert page.parts == step.parts
        assert page.hardware == tuple(step_hardware(kit, step))
        drawn = {g.ref for g in page.groups("part")}
        assert drawn == set(placed) | set(step.parts)
        for g in page.groups("part"):
            fills = {e.style.fill for e in g.elements if isinstance(e, Poly)}
            coloured = any(_near(f, new_fill) for f in fills)
            assert coloured == (g.ref in step.parts), (step.n, g.ref, fills)
        n_items = sum(kit.connector(c).count for c in step.connectors)
        assert len(page.groups("connector")) == n_items
        moved = [g for g in page.groups("arrow") if g.elements]
        assert moved, f"step {step.n} has no arrow"
        labels = {g.ref for g in page.groups("label")}
        assert labels == set(step.parts)
        placed.extend(step.parts)


def _near(a: str, b: str) -> bool:
    """a is b shaded (every channel scaled by the same factor)."""
    ra = np.array([int(a[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
    rb = np.array([int(b[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
    f = ra @ rb / (rb @ rb)
    return 0.4 < f <= 1.01 and np.abs(ra - f * rb).max() <= 3


# ---------------------------------------------------------------- the views

def _block(pid, origin, size=(100.0, 100.0, 100.0)):
    return Part(id=pid, label=pid, role="x", name="x", shape="panel", supply="sheet",
                size_mm=size, cut_size_mm=size, material="m", thickness_mm=size[2],
                transform=translation(*origin))


def test_painter_paints_the_far_part_first():
    cam = Camera.from_angles(45.0, 35.264)
    look = Look("#ffffff", "#000000", 0.5, "#000000", "#000000", 0.2)
    near = Solid(_block("near", (0, -300, 0)), _block("near", (0, -300, 0)).matrix, look)
    far = Solid(_block("far", (0, 0, 0)), _block("far", (0, 0, 0)).matrix, look)
    high = Solid(_block("high", (-50, -150, 100)), _block("high", (-50, -150, 100)).matrix, look)
    for perm in ((far, high, near), (near, far, high), (high, near, far)):
        got = [perm[i].key for i in paint_order(list(perm), cam)]
        assert got.index("far") < got.index("near")  # the camera is in front: -y is nearer
        assert got.index("far") < got.index("high")  # high is above and in front of far
    # a block standing at the back of a big floor: its centre is farther from the camera than
    # the floor's, yet the floor must be painted first (sorting by centre depth gets it wrong)
    floor = _block("floor", (-1000, -1000, -10), (2000.0, 2000.0, 10.0))
    block = _block("block", (0, 800, 0))
    solids = [Solid(q, q.matrix, look) for q in (block, floor)]
    assert [solids[i].key for i in paint_order(solids, cam)] == ["floor", "block"]
    pts = np.array([[0.0, 150.0, 0.0], [50.0, -400.0, 50.0], [50.0, 50.0, 50.0]])
    # behind the far block, in front of the near one, inside the far one
    assert hidden(pts, [far, near], cam).tolist() == [True, False, True]


def test_cylinders_and_rotated_parts_draw(template):
    k = sample_kit()
    leg = dataclasses.replace(k.part("P08"), shape="cylinder", size_mm=(40.0, 40.0, 100.0))
    tilted = dataclasses.replace(k.part("P05"), id="P99", label="Z9-tilted", transform=rigid(
        np.array([[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]), (0.0, 0.0, 1200.0)))
    kit = dataclasses.replace(k, parts=tuple(p if p.id != "P08" else leg for p in k.parts)
                              + (tilted,))
    pages = build_pages(kit, template)
    assert len(pages) == expected_count(kit, template)
    cover = pages[0]
    assert {g.ref for g in cover.groups("part")} == {p.id for p in kit.parts}


# ---------------------------------------------------------------- the PDF

def test_write_letter_paper_and_config(tmp_path):
    kit = sample_kit()
    cfg = load_config()
    with OutDir(tmp_path / "a") as od:
        n = write(kit, cfg, od)
    pdf = (tmp_path / "a" / "booklet.pdf").read_bytes()
    assert n == expected_count(kit, load_template()) == pdf.count(b"/Type /Page\n")
    assert _media_boxes(pdf) == {(595.3, 841.9)}
    with OutDir(tmp_path / "b") as od:
        write(kit, cfg, od, paper="letter")
    assert _media_boxes((tmp_path / "b" / "booklet.pdf").read_bytes()) == {(612.0, 792.0)}
    letter_cfg = dataclasses.replace(cfg, booklet={"paper": "letter"})
    with OutDir(tmp_path / "c") as od:
        write(kit, letter_cfg, od)
    letter = (tmp_path / "c" / "booklet.pdf").read_bytes()
    assert _media_boxes(letter) == {(612.0, 792.0)}
    # deterministic: the same kit gives the same bytes
    with OutDir(tmp_path / "d") as od:
        write(kit, letter_cfg, od)
    assert (tmp_path / "d" / "booklet.pdf").read_bytes() == letter
    # fonts embedded, from reportlab's own files, and no other font named
    assert b"/FontFile2" in pdf and b"Vera" in pdf
    assert b"Helvetica" not in pdf and b"/Type1" not in pdf


def _media_boxes(pdf: bytes) -> set:
    boxes = re.findall(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", pdf)
    return {(round(float(w), 1), round(float(h), 1)) for w, h in boxes}


def check_renders_non_blank(pdf, pages, tmp_path):
    from PIL import Image

    subprocess.run([PDFTOPPM, "-r", "24", "-png", str(pdf), str(tmp_path / "p")], check=True)
    images = sorted(tmp_path.glob("p-*.png"))
    assert len(images) == len(pages)
    for img, page in zip(images, pages, strict=True):
        a = np.asarray(Image.open(img).convert("L"))
        inked = (a < 200).mean()
        # more than the header and footer: a drawing or a table
        assert inked > 0.01, (page.number, page.kind, inked)


def check_step_pages(kit, pdf, pages, template):
    """Each step page names exactly its step's parts and its connector counts."""
    labels = [p.label for p in kit.parts]
    all_counts = {step_count_text(template.words, *item) for s in kit.steps
                  for item in step_hardware(kit, s)}
    steps = [p for p in pages if p.kind == "step"]
    assert len(steps) == len(kit.steps)
    for page, step in zip(steps, kit.steps, strict=True):
        text = page_text(pdf, page.number)
        assert f"Step {step.n}" in text
        want = {kit.part(pid).label for pid in step.parts}
        assert labels_in(text, labels) == want, step.n
        counts = {step_count_text(template.words, *item) for item in step_hardware(kit, step)}
        def shown(c, text=text):  # "4x dowel" is shown neither by "14x dowel" nor "4x dowel, cut"
            return re.search(rf"(?<![\d.]){re.escape(c)}(?![\w,-])", text) is not None
        for c in counts:
            assert shown(c), (step.n, c)
        for c in all_counts - counts:
            assert not shown(c), (step.n, c)
    return steps


@pytest.mark.skipif(PDFTOPPM is None, reason="pdftoppm (poppler-utils) is not installed")
def test_every_page_renders_non_blank(sheet_pdf, sheet_pages, tmp_path):
    check_renders_non_blank(sheet_pdf, sheet_pages, tmp_path)


@pytest.mark.skipif(PDFTOTEXT is None, reason="pdftotext (poppler-utils) is not installed")
def test_step_pages_name_their_parts_and_counts(sheet_kit, sheet_pdf, sheet_pages, template):
    steps = check_step_pages(sheet_kit, sheet_pdf, sheet_pages, template)
    assert "8x dowel-8x30" in page_text(sheet_pdf, steps[0].number)
    cover = page_text(sheet_pdf, 1)
    assert sheet_kit.name in cover and "600 x 321 x 900 mm" in cover


@pytest.mark.skipif(PDFTOTEXT is None, reason="pdftotext (poppler-utils) is not installed")
def test_text_is_selectable_on_every_kind_of_page(sheet_pdf, sheet_pages):
    for page in sheet_pages:
        text = page_text(sheet_pdf, page.number)
        assert f"{page.number} / {len(sheet_pages)}" in text
        if page.kind in ("parts", "hardware", "sheets", "drilling"):
            assert page.title.split(" (")[0] in text


def test_thirty_parts(template, tmp_path):
    kit = big_kit()
    assert len(kit.parts) == 30
    pages = build_pages(kit, template)
    data = render_pdf(pages, template)
    assert len(pages) == expected_count(kit, template)
    assert data.startswith(b"%PDF")


def _real_kits(kits):
    return [(name, kit) for name, kit in kits if kit is not None]


@pytest.mark.dataset
@pytest.mark.skipif(PDFTOPPM is None or PDFTOTEXT is None, reason="poppler-utils is not installed")
def test_booklets_of_the_examples_and_the_dataset(example_kits, dataset_kits, template, tmp_path):
    """For every example and every dev model that gives a kit: the page count the kit
    implies, every page inked, every step page naming its parts and counts."""
    kits = [(n, k) for n, (_, k, _) in example_kits.items()]
    kits += [(n, v[2]) for n, v in dataset_kits.items()]
    done = 0
    for name, kit in _real_kits(kits):
        pages = build_pages(kit, template)
        assert len(pages) == expected_count(kit, template), name
        pdf = tmp_path / f"{done}.pdf"
        pdf.write_bytes(render_pdf(pages, template))
        (tmp_path / f"png{done}").mkdir()
        check_renders_non_blank(pdf, pages, tmp_path / f"png{done}")
        check_step_pages(kit, pdf, pages, template)
        done += 1
    assert done >= len(example_kits)
