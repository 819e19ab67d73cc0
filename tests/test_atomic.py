"""OUT is written atomically and only inside OUT; inputs are never touched; output is deterministic.

kit-format.md: work goes to a temporary sibling folder renamed into place only
when every file is complete; a failed run leaves any earlier OUT untouched and no
half folder behind.  Runs through the real command line where the behaviour
depends on the process (kills, hash seeds); in process, through
``flatpack.cli.main``, where a fault has to be injected (an exporter that
raises, a full disk).  In-process runs reuse one real analysis of
``examples/trestle-table.obj`` and the sample kit (``_trestle``) so that each
costs milliseconds.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flatpack import cli
from flatpack.outdir import OutDir, dumps, safe_name

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
TRESTLE = EXAMPLES / "trestle-table.obj"


# ----------------------------------------------------------------- helpers

def tree(root: Path) -> dict:
    """Every file and folder under root (hidden ones too) with its sha256: a snapshot."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def earlier_out(parent: Path, name: str = "OUT") -> Path:
    """An earlier OUT: a kit-looking folder with a marker file and a sub-folder."""
    out = parent / name
    (out / "cut").mkdir(parents=True)
    (out / "kit.json").write_text('{"format": "flatpack-kit/1", "earlier": true}\n')
    (out / "cut" / "A1-top.dxf").write_bytes(b"0\nSECTION\n")
    (out / "MARKER-do-not-delete.txt").write_text("written by the user before the run\n")
    return out


def siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name != out.name)


def run_cli(argv, cwd, env=None, timeout=300) -> subprocess.CompletedProcess:
    e = dict(os.environ, MPLBACKEND="Agg")
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "flatpack", *argv], cwd=cwd, text=True,
                          capture_output=True, env=e, timeout=timeout)


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def _trestle():
    """(analysis, kit) for in-process runs: a real analysis of the trestle table (for
    ``inspect``) and the hand-built sample kit, nested (for ``kit``).  The kit does not come
    from the analysis, so these tests do not depend on the parser deriving the model."""
    from dataclasses import replace

    from flatpack.config import load_config
    from flatpack.nest import nest
    from flatpack.pipeline import AnalysisOptions, analyse
    from flatpack.samplekit import sample_kit

    analysis = analyse(str(TRESTLE), AnalysisOptions(units="mm"))
    kit = sample_kit()
    return analysis, replace(kit, sheets=tuple(nest(kit, load_config())))


@pytest.fixture
def fast_kit(monkeypatch, _trestle):
    """``flatpack kit`` in process without re-running the analysis, and without STEP
    (build123d takes seconds; STEP output is not what these tests are about)."""
    import flatpack.export_step as export_step
    import flatpack.kit as kit_mod
    import flatpack.pipeline as pipeline

    monkeypatch.setattr(kit_mod, "build_kit", lambda *a, **k: _trestle)
    monkeypatch.setattr(pipeline, "analyse", lambda *a, **k: _trestle[0])

    def fake_step(kit, od, **_):
        od.write_bytes("assembly.step", b"ISO-10303-21;\n")
        return {}
    monkeypatch.setattr(export_step, "export", fake_step)

    def run(out: Path, *extra, command="kit"):
        argv = [command, str(TRESTLE), "--units", "mm", "-o", str(out), "-q", *extra]
        if command == "kit":
            argv.append("--no-pdf")
        return cli.main(argv)
    return run


# ----------------------------------------------------------------- (a) failing runs

FAILURES = [  # (what, argv before -o, exit code)
    ("usage: missing config", lambda d: ["kit", str(TRESTLE), "--config", "nothere.toml"], 2),
    ("input: empty file", lambda d: (d / "empty.obj").write_bytes(b"")
     or ["kit", "empty.obj", "--units", "mm"], 3),
    ("input: empty file, inspect", lambda d: (d / "empty.obj").write_bytes(b"")
     or ["inspect", "empty.obj"], 3),
    ("parse: a chair", lambda d: ["kit", str(Path(__file__).parent / "fixtures" / "chair.obj"),
                                  "--units", "mm"], 4),
]


@pytest.mark.parametrize("what,make,code", FAILURES, ids=[f[0] for f in FAILURES])
def test_earlier_out_survives_a_failing_run(tmp_path, what, make, code):
    out = earlier_out(tmp_path / "outs")
    before = tree(out.parent)
    argv = make(tmp_path)
    r = run_cli(argv + ["-o", str(out), "-q", "--no-pdf" if argv[0] == "kit" else "--no-png"],
                tmp_path)
    assert r.returncode == code, r.stderr
    assert r.stderr.startswith("flatpack:"), r.stderr
    assert tree(out.parent) == before  # OUT, the marker, and nothing new beside it


# ----------------------------------------------------------------- (b) killed runs

def _kill_during(tmp_path: Path, when: str, argv_extra=()):
    """Start a kit run over an earlier OUT; SIGKILL it at ``when``:
    'early' (0.5 s in: analysis), 'tmp' (as soon as the temporary folder exists),
    'written' (once kit.json is in it: the exporters are running)."""
    out = earlier_out(tmp_path / "outs")
    before = tree(out)
    cmd = [sys.executable, "-m", "flatpack", "kit", str(TRESTLE), "--units", "mm",
           "-o", str(out), "--no-pdf", "-q", *argv_extra]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    t0 = time.perf_counter()
    in_write = False
    try:
        while p.poll() is None and time.perf_counter() - t0 < 120:
            tmps = [q for q in out.parent.iterdir() if q.name.startswith(".OUT.tmp-")]
            if when == "early" and time.perf_counter() - t0 > 0.5:
                break
            if when == "tmp" and tmps:
                in_write = True
                break
            if when == "written" and tmps and (tmps[0] / "kit.json").exists():
                in_write = True
                break
            time.sleep(0.005)
        finished = p.poll() is not None
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait()
        if p.stderr:
            p.stderr.close()
    return out, before, in_write, finished


@pytest.mark.parametrize("when", ["early", "tmp", "written"])
def test_sigkill_leaves_earlier_out_intact(tmp_path, when):
    out, before, in_write, finished = _kill_during(tmp_path, when)
    assert not finished, "the run ended before it could be killed; the test needs a slower phase"
    if when != "early":
        assert in_write, "the kill did not land in the write phase"
    assert out.is_dir() and tree(out) == before
    for name in siblings(out):  # a stale temporary folder may remain: hidden, never OUT
        assert name.startswith(".OUT.tmp-"), name
    assert "OUT" in [p.name for p in out.parent.iterdir()]


# ----------------------------------------------------------------- (b) in-process faults

@pytest.mark.parametrize("exc,code,first", [
    (RuntimeError("boom"), 1, "flatpack: internal error in kit: RuntimeError: boom"),
    ("fabrication", 5, "flatpack: part P01 cannot be drawn"),
    (KeyboardInterrupt(), 130, "flatpack: interrupted"),
])
def test_exporter_fault_leaves_no_temporary_folder(tmp_path, monkeypatch, capsys, fast_kit, exc,
                                                   code, first):
    import flatpack.export_dxf as export_dxf
    from flatpack.errors import FabricationError

    if exc == "fabrication":
        exc = FabricationError("part P01 cannot be drawn", stage="export")

    def boom(kit, config, od):
        od.write_bytes("cut/half-written.dxf", b"0\nSECTION\n")
        raise exc
    monkeypatch.setattr(export_dxf, "export", boom)
    out = earlier_out(tmp_path)
    before = tree(tmp_path)
    assert fast_kit(out) == code
    err = capsys.readouterr().err
    assert err.splitlines()[0].startswith(first), err
    assert "Traceback" not in err
    assert tree(tmp_path) == before  # earlier OUT intact, no .OUT.tmp-* left


def test_successful_in_process_run_replaces_out(tmp_path, fast_kit):
    """The control: with no fault, OUT is replaced as a whole (no file of the earlier OUT
    stays) and nothing is left beside it."""
    out = earlier_out(tmp_path)
    assert fast_kit(out) == 0
    assert not (out / "MARKER-do-not-delete.txt").exists()
    assert json.loads((out / "kit.json").read_text())["format"] == "flatpack-kit/1"
    assert (out / "cutlist.csv").exists() and (out / "timings.json").exists()
    assert siblings(out) == []


# ----------------------------------------------------------------- (c) full disk

def _enospc_after(monkeypatch, n_ok: int):
    real = OutDir.write_bytes
    calls = {"n": 0}

    def write_bytes(self, relative, data):
        calls["n"] += 1
        if calls["n"] > n_ok:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path(relative)))
        return real(self, relative, data)
    monkeypatch.setattr(OutDir, "write_bytes", write_bytes)


@pytest.mark.parametrize("command,n_ok", [("kit", 0), ("kit", 3), ("inspect", 0)])
def test_full_disk(tmp_path, monkeypatch, capsys, fast_kit, command, n_ok):
    _enospc_after(monkeypatch, n_ok)
    out = earlier_out(tmp_path)
    before = tree(tmp_path)
    code = fast_kit(out, "--no-png", command=command) if command == "inspect" else fast_kit(out)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert code != 0
    assert lines and lines[0].startswith("flatpack:"), err
    assert "No space left on device" in lines[0], err
    assert "Traceback" not in err
    assert tree(tmp_path) == before


def test_full_disk_message_is_not_an_internal_error(tmp_path, monkeypatch, capsys, fast_kit):
    _enospc_after(monkeypatch, 0)
    out = earlier_out(tmp_path)
    fast_kit(out)
    first = capsys.readouterr().err.splitlines()[0]
    assert "internal error" not in first and ".tmp-" not in first, first


# ----------------------------------------------------------------- (d) only inside OUT

@pytest.mark.parametrize("name", ["../x", "../../etc/passwd", "/etc/passwd", "..", ".", "",
                                  "a/../../b", "C:\\evil", "part\x00x", "~/.bashrc", "-rf",
                                  "shelf ü/../..", "." * 300])
def test_safe_name_never_escapes(name):
    s = safe_name(name)
    assert s and "/" not in s and "\\" not in s and "\x00" not in s
    assert s not in (".", "..") and ".." not in s
    assert not s.startswith(("-", ".")) and len(s) <= 120
    assert Path(s).name == s


@pytest.mark.parametrize("rel", ["../x", "a/../../x", "/tmp/x", "a/../b", "a//b/../../..", "..\\x/.."])
def test_outdir_path_refuses_to_leave(tmp_path, rel):
    from flatpack.errors import InputError

    with pytest.raises(InputError):
        with OutDir(tmp_path / "OUT") as od:
            od.path(rel)
    assert list(tmp_path.iterdir()) == []  # refused and cleaned up: no OUT, no temporary folder


def _hostile_kit():
    """The sample kit with labels and materials that try to leave OUT."""
    from dataclasses import replace

    from flatpack.config import load_config
    from flatpack.nest import nest
    from flatpack.samplekit import sample_kit

    kit = sample_kit()
    hostile = ["../../escaped", "/tmp/abs-escape", "a/../../b", "..", "sub/dir/part",
               "C:\\win", "ü ß", "~x"]
    parts = tuple(replace(p, label=hostile[i] if i < len(hostile) else p.label)
                  for i, p in enumerate(kit.parts))
    kit = replace(kit, parts=parts)
    cfg = load_config()
    sheets = nest(kit, cfg)
    sheets = tuple(replace(s, material="../../" + s.material) for s in sheets)
    return replace(kit, sheets=sheets), cfg


def test_hostile_labels_and_materials_stay_inside_out(tmp_path):
    from flatpack import export_csv, export_dxf

    kit, cfg = _hostile_kit()
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    out = work / "OUT"
    with OutDir(out) as od:
        od.write_json("kit.json", kit.to_json())
        export_dxf.export(kit, cfg, od)
        export_csv.export(kit, od)
    everything = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert everything
    outside = [p for p in everything if out not in p.parents]
    assert outside == []
    assert not Path("/tmp/abs-escape.dxf").exists()
    for p in everything:  # and every name is a safe name
        assert all(part == safe_name(part) for part in p.relative_to(out).parts), p


def test_labels_colliding_after_safe_name_are_not_overwritten(tmp_path):
    from dataclasses import replace

    from flatpack import export_dxf
    from flatpack.config import load_config
    from flatpack.errors import FlatpackError
    from flatpack.samplekit import sample_kit

    kit = sample_kit()
    sheet_parts = [i for i, p in enumerate(kit.parts) if p.supply == "sheet"][:2]
    parts = list(kit.parts)
    parts[sheet_parts[0]] = replace(parts[sheet_parts[0]], label="A1/x")
    parts[sheet_parts[1]] = replace(parts[sheet_parts[1]], label="A1-x")
    kit = replace(kit, parts=tuple(parts))
    try:
        with OutDir(tmp_path / "OUT") as od:
            written = export_dxf.export(kit, load_config(), od)
    except FlatpackError:
        return  # refusing is fine
    assert len(set(written)) == len(written), written


# ----------------------------------------------------------------- where OUT points

def test_out_holding_the_input_is_not_deleted(tmp_path):
    proj = tmp_path / "proj"
    proj.mkdir()
    model = proj / "t.obj"
    model.write_bytes(TRESTLE.read_bytes())
    (proj / "notes.txt").write_text("precious\n")
    code = cli.main(["inspect", str(model), "--units", "mm", "--no-png", "-q", "-o", str(proj)])
    assert model.exists() and (proj / "notes.txt").exists(), (code, sorted(os.listdir(proj)))


def test_out_that_is_a_file_is_refused(tmp_path, fast_kit, capsys):
    target = tmp_path / "afile"
    target.write_text("user data\n")
    code = fast_kit(target, "--no-png", command="inspect")
    assert code == 2, capsys.readouterr().err
    assert target.read_text() == "user data\n"
    assert sorted(os.listdir(tmp_path)) == ["afile"]


# ----------------------------------------------------------------- kit.json content

def test_dumps_keeps_strings_with_commas():
    payload = {"notes": ["voxel grid coarsened to stay under 24,000,000 voxels", "a,b"],
               "xs": [1.5, 2.0]}
    assert json.loads(dumps(payload)) == payload


# ----------------------------------------------------------------- (e) input untouched

def test_input_file_is_never_modified(tmp_path):
    model = tmp_path / "billy.obj"
    model.write_bytes((EXAMPLES / "billy.obj").read_bytes())
    os.utime(model, (1_000_000_000, 1_000_000_000))
    h0, st0 = sha(model), model.stat()
    r = run_cli(["inspect", "billy.obj", "--units", "mm", "-q", "-o", "out"], tmp_path)
    assert r.returncode == 0, r.stderr
    st1 = model.stat()
    assert sha(model) == h0
    assert (st1.st_mtime, st1.st_size, st1.st_mode) == (st0.st_mtime, st0.st_size, st0.st_mode)
    assert sorted(os.listdir(tmp_path)) == ["billy.obj", "out"]


# ----------------------------------------------------------------- (f) determinism

_NO_STEP = ("import sys, flatpack.export_step as s\n"
            "s.export = lambda kit, od, **k: od.write_bytes('assembly.step', b'skipped')\n"
            "from flatpack.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")


def _kit_run(cwd: Path, out: str, seed: str) -> subprocess.Popen:
    """``flatpack kit examples/billy.obj --units mm --no-pdf`` in a fresh process with its own
    hash seed; STEP export is skipped (seconds of build123d; STEP is outside the promise)."""
    env = dict(os.environ, PYTHONHASHSEED=seed, MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-c", _NO_STEP, "kit", str(EXAMPLES / "billy.obj"),
                             "--units", "mm", "--no-pdf", "-q", "-o", out], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def two_kits(tmp_path_factory):
    d = tmp_path_factory.mktemp("determinism")
    h0 = sha(EXAMPLES / "billy.obj")
    procs = [_kit_run(d, "one", "1"), _kit_run(d, "two", "12345")]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    assert sha(EXAMPLES / "billy.obj") == h0  # (e) also for the shared example
    return d / "one", d / "two"


def _files(root: Path, pattern: str) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob(pattern))}


def test_kit_json_is_byte_identical(two_kits):
    a, b = two_kits
    assert (a / "kit.json").read_bytes() == (b / "kit.json").read_bytes()


@pytest.mark.parametrize("module,pattern", [("export_dxf", "*.dxf"), ("export_csv", "*.csv")])
def test_dxf_and_csv_are_byte_identical(two_kits, module, pattern):
    import importlib

    try:
        importlib.import_module(f"flatpack.{module}")
    except ImportError:
        pytest.skip(f"flatpack.{module} does not exist yet (being written)")
    a, b = two_kits
    fa, fb = _files(a, pattern), _files(b, pattern)
    assert fa, f"no {pattern} files written"
    assert sorted(fa) == sorted(fb)
    differ = [k for k in fa if fa[k] != fb[k]]
    assert differ == [], differ


def test_kit_json_has_no_run_dependent_fields(two_kits):
    a, _ = two_kits
    text = (a / "kit.json").read_text(encoding="utf-8")
    assert str(a) not in text and "tmp-" not in text  # no absolute or temporary paths
    assert "seconds" not in json.loads(text)  # timings live in timings.json
    assert np.isfinite(json.loads((a / "timings.json").read_text())["seconds"]["total"])
