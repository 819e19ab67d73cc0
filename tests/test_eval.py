"""``flatpack eval`` on a tiny manifest, with a fake ``kit`` command.

The fake writes the sample kit as kit.json for a good model, fails like the
parser for one, hangs for another (the time limit must kill it) and rejects a
file that is not a mesh, so every column of the reports is exercised without
running the real pipeline.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from flatpack import evaluate
from flatpack.cli import main as cli_main
from flatpack.samplekit import sample_kit

FAKE_KIT = textwrap.dedent('''
    import json, os, sys, time
    args = sys.argv[1:]
    model, out = args[0], args[args.index("-o") + 1]
    ftype = args[args.index("--type") + 1]
    name = os.path.basename(model)
    if "slow" in name:
        time.sleep(60)
    if "fail" in name:
        sys.stderr.write("flatpack: no derivation: 2 primitives left unmatched: P7 "
                         "(vertical panel 12x400x300 mm), P9\\n  tried cabinet-3d\\n")
        sys.exit(4)
    if "bad" in name:
        sys.stderr.write("warning: something first\\nflatpack: " + name
                         + ": not a mesh: the OBJ file has no faces\\n")
        sys.exit(3)
    kit = json.load(open(os.environ["FAKE_KIT_JSON"]))
    kit["object_type"] = ftype
    os.makedirs(out)
    json.dump(kit, open(os.path.join(out, "kit.json"), "w"))
    json.dump({"load": 0.1, "parse": 0.2, "total": 0.3},
              open(os.path.join(out, "timings.json"), "w"))
''')


def _write_obj(path: Path, kit: dict) -> None:
    """The kit's part boxes as an OBJ with one group per part (the true parts)."""
    lines, base = [], 1
    for p in kit["parts"]:
        L, W, T = p["size_mm"]
        m = trimesh.creation.box(extents=(L, W, T))
        m.apply_translation((L / 2, W / 2, T / 2))
        m.apply_transform(np.asarray(p["transform"], dtype=float))
        lines.append(f"g {p['label']}")
        lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in m.vertices]
        lines += [f"f {a + base} {b + base} {c + base}" for a, b, c in m.faces]
        base += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture()
def fake_kit(tmp_path, monkeypatch):
    kit = sample_kit().to_json()
    kit_json = tmp_path / "sample-kit.json"
    kit_json.write_text(json.dumps(kit))
    script = tmp_path / "fake_kit.py"
    script.write_text(FAKE_KIT)
    monkeypatch.setenv("FAKE_KIT_JSON", str(kit_json))
    calls = []

    def command(model, out, furniture_type):
        calls.append((Path(model).name, furniture_type))
        return [sys.executable, str(script), model, "-o", out, "--json", "-q",
                "--type", furniture_type]

    monkeypatch.setattr(evaluate, "kit_command", command)
    return kit, calls


def _manifest(tmp_path: Path, kit: dict) -> Path:
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    _write_obj(meshes / "good_cabinet.obj", kit)
    _write_obj(meshes / "fail_shelf.obj", kit)
    _write_obj(meshes / "slow_table.obj", kit)
    (meshes / "bad_model.obj").write_text("# nothing here\n")
    rows = [
        ("file", "category", "type", "set", "source"),
        ("good_cabinet.obj", "cabinet", "cabinet", "set-a", "test: one OBJ group per real part"),
        ("fail_shelf.obj", "shelves", "cabinet", "set-a", "test"),
        ("slow_table.obj", "table", "table", "set-b", "test"),
        ("bad_model.obj", "table", "table", "set-b", "test"),
    ]
    manifest = meshes / "MANIFEST.tsv"
    manifest.write_text("\n".join("\t".join(r) for r in rows) + "\n")
    return manifest


def test_eval_manifest_writes_three_reports(tmp_path, fake_kit):
    kit, calls = fake_kit
    manifest = _manifest(tmp_path, kit)
    out = tmp_path / "report"
    t0 = time.perf_counter()
    rc = evaluate.run_eval(Namespace(source=str(manifest), out=str(out), jobs=2,
                                     timeout_s=3.0, limit=None, quiet=True, verbose=False))
    assert rc == 0
    assert time.perf_counter() - t0 < 40
    assert sorted(calls) == sorted([("good_cabinet.obj", "cabinet"), ("fail_shelf.obj", "cabinet"),
                                    ("slow_table.obj", "table"), ("bad_model.obj", "table")])
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.json", "report.md",
                                                     "thumbs"]
    report = json.loads((out / "report.json").read_text())
    assert report["format"] == "flatpack-eval/1"
    rows = report["models"]
    assert [r["model"] for r in rows] == ["good_cabinet.obj", "fail_shelf.obj",
                                          "slow_table.obj", "bad_model.obj"]
    good, fail, slow, bad = rows
    # the kit that was written
    assert good["ok"] and good["exit_code"] == 0 and good["stage"] == ""
    assert good["counts"]["parts"] == len(kit["parts"])
    assert good["counts"]["connectors"] == len(kit["connectors"])
    assert good["counts"]["object_type"] == "cabinet"  # the manifest's type was given
    assert good["timings_s"] == {"load": 0.1, "parse": 0.2, "total": 0.3}
    assert good["fidelity"]["coverage"] >= 0.99 and good["fidelity"]["precision"] >= 0.99
    assert good["faithful_surface"] is True
    assert good["true_parts"]["recall"] == 1.0 and good["true_parts"]["precision"] == 1.0
    assert good["true_parts"]["true"] == len(kit["parts"])
    # the failures, each with its stage and its one clear line
    assert not fail["ok"] and fail["exit_code"] == 4 and fail["stage"] == "parse"
    assert fail["message"].startswith("no derivation: 2 primitives left unmatched: P7")
    assert fail["true_parts"] is None and fail["fidelity"] is None
    assert not slow["ok"] and slow["stage"] == "timeout" and slow["exit_code"] is None
    assert "3 s" in slow["message"]
    assert 2.5 < slow["wall_s"] < 20
    assert not bad["ok"] and bad["exit_code"] == 3 and bad["stage"] == "load"
    assert bad["message"] == "bad_model.obj: not a mesh: the OBJ file has no faces"
    # per set and in total
    sets = {s["set"]: s for s in report["sets"]}
    assert list(sets) == ["set-a", "set-b"]
    assert (sets["set-a"]["models"], sets["set-a"]["kits"]) == (2, 1)
    assert sets["set-a"]["failures"] == {"parse": 1}
    assert sets["set-a"]["median_coverage"] >= 0.99
    assert (sets["set-b"]["models"], sets["set-b"]["kits"]) == (2, 0)
    assert sets["set-b"]["failures"] == {"load": 1, "timeout": 1}
    assert sets["set-b"]["median_coverage"] is None
    tot = report["totals"]
    assert (tot["models"], tot["kits"], tot["faithful"]) == (4, 1, 1)
    assert tot["failures"] == {"load": 1, "parse": 1, "timeout": 1}
    # thumbnails: input and kit for the kit, input only for a failure, none for garbage
    assert set(good["thumbs"]) == {"mesh", "kit"}
    assert set(fail["thumbs"]) == {"mesh"}
    assert bad["thumbs"] == {}
    for r in rows:
        for rel in r["thumbs"].values():
            png = out / rel
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # markdown: the per-set table, then a row per model
    md = (out / "report.md").read_text()
    assert "| set-a | 1 / 2 | 1 |" in md
    assert "| set-b | 0 / 2 | 0 |" in md
    assert "load 1, timeout 1" in md
    assert "| 2 | fail_shelf.obj | set-a | cabinet | parse (exit 4) |" in md
    assert "no derivation: 2 primitives left unmatched" in md
    # html: sortable tables, relative thumbnails, no external assets
    page = (out / "report.html").read_text()
    assert page.count('<table class="sortable">') == 2
    assert f'src="{good["thumbs"]["kit"]}"' in page
    assert "http://" not in page and "https://" not in page
    assert "<script>" in page and 'class="fail"' in page
    assert "no derivation: 2 primitives left unmatched" in page


def test_eval_is_ordered_and_limited(tmp_path, fake_kit):
    kit, calls = fake_kit
    folder = tmp_path / "models"
    (folder / "b").mkdir(parents=True)
    (folder / "a").mkdir()
    _write_obj(folder / "b" / "one.obj", kit)
    _write_obj(folder / "a" / "two.obj", kit)
    _write_obj(folder / "a" / "one.obj", kit)
    (folder / "notes.txt").write_text("not a model")
    out = tmp_path / "r"
    rc = evaluate.run_eval(Namespace(source=str(folder), out=str(out), jobs=3, timeout_s=30.0,
                                     limit=2, quiet=True, verbose=False))
    assert rc == 0
    report = json.loads((out / "report.json").read_text())
    assert [r["model"] for r in report["models"]] == ["a/one.obj", "a/two.obj"]
    assert [s["set"] for s in report["sets"]] == ["a"]
    assert all(t == "auto" for _, t in calls)
    # a folder says nothing about true parts: no part matching
    assert all(r["true_parts"] is None for r in report["models"])


def test_eval_through_the_cli(tmp_path, fake_kit):
    kit, _ = fake_kit
    manifest = _manifest(tmp_path, kit)
    out = tmp_path / "cli-report"
    assert cli_main(["eval", str(manifest), "-o", str(out), "--jobs", "2", "--timeout-s", "2",
                     "--limit", "2", "-q"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["totals"]["models"] == 2
    assert cli_main(["eval", str(tmp_path / "missing.tsv"), "-o", str(out), "-q"]) == 2
    empty = tmp_path / "empty.tsv"
    empty.write_text("file\ttype\n")
    assert cli_main(["eval", str(empty), "-o", str(out), "-q"]) == 3


def test_first_error_line_and_stage():
    assert evaluate.first_error_line("warn\nflatpack: boom\ndetail\n") == "flatpack: boom"
    assert evaluate.first_error_line("\n  only this\n") == "only this"
    assert evaluate.failing_stage(4, "flatpack: no derivation: x") == "parse"
    assert evaluate.failing_stage(1, "flatpack: orient: cannot tell up") == "orient"
    assert evaluate.failing_stage(1, "flatpack: internal error in kit: KeyError") == "internal"
    assert evaluate.failing_stage(5, "flatpack: part too big") == "fabricate"
    assert evaluate.failing_stage(3, "flatpack: x.obj: no such file") == "load"
    assert evaluate.failing_stage(-9, "") == "crashed"


def test_python_m_flatpack():
    p = subprocess.run([sys.executable, "-m", "flatpack", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0
    assert p.stdout.startswith("flatpack ")
