"""A catalogue of bad and hostile inputs, each run through the real command line.

The contract (kit-format.md): exit 2 usage, 3 unreadable or invalid input, 4 not
furniture, 5 cannot be fabricated; every non-zero exit prints one clear line
first (``flatpack: ...``, naming the file or the problem), then details; no
Python traceback unless ``-v``; a failed run writes nothing into OUT.

Every input is generated here, in a temporary folder, except the few copied
from ``examples/`` (good furniture used around a bad option).  All cases run
once per session, two at a time, in a pool (``_runs``); each test only checks
its case's result.  Cases the current code gets wrong are ``xfail(strict=True)``
with the observed behaviour as the reason: fix the code and the test fails
loudly, so the mark can go.
"""

from __future__ import annotations

import concurrent.futures as cf
import io
import os
import shutil
import struct
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from boxes import box_mesh

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
FIXTURES = Path(__file__).resolve().parent / "fixtures"
WORKERS = 2  # the machine has two cores, shared
MEMORY_LIMIT = 8 << 30  # address space of each run (the 5M-face STL peaks at ~1.8 GB RSS)


# ----------------------------------------------------------------- mesh writers

box = box_mesh  # a closed axis-aligned box mesh (tests/boxes.py)


def merge(parts):
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def obj_text(v, f) -> str:
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(v, float).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(f).tolist()]
    return "\n".join(lines) + "\n"


def off_text(v, f) -> str:
    return (f"OFF\n{len(v)} {len(f)} 0\n"
            + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in np.asarray(v, float).tolist())
            + "".join(f"3 {a} {b} {c}\n" for a, b, c in np.asarray(f).tolist()))


def ply_ascii(v, f) -> str:
    head = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty float x\n"
            f"property float y\nproperty float z\nelement face {len(f)}\n"
            "property list uchar int vertex_indices\nend_header\n")
    return (head + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in np.asarray(v, float).tolist())
            + "".join(f"3 {a} {b} {c}\n" for a, b, c in np.asarray(f).tolist()))


def ply_binary(v, f, n_vertices=None, n_faces=None) -> bytes:
    head = (f"ply\nformat binary_little_endian 1.0\n"
            f"element vertex {len(v) if n_vertices is None else n_vertices}\n"
            "property float x\nproperty float y\nproperty float z\n"
            f"element face {len(f) if n_faces is None else n_faces}\n"
            "property list uchar int vertex_indices\nend_header\n").encode()
    rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"] = 3
    rec["i"] = f
    return head + np.asarray(v, "<f4").tobytes() + rec.tobytes()


def stl_binary(v, f) -> bytes:
    rec = np.zeros(len(f), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = np.asarray(v)[np.asarray(f)]
    return b"\0" * 80 + struct.pack("<I", len(f)) + rec.tobytes()


def stl_ascii(v, f) -> str:
    out = ["solid m"]
    for t in np.asarray(v)[np.asarray(f)]:
        out.append(" facet normal 0 0 0\n  outer loop")
        out += [f"   vertex {a!r} {b!r} {c!r}" for a, b, c in t.tolist()]
        out.append("  endloop\n endfacet")
    return "\n".join(out + ["endsolid m"]) + "\n"


def glb_bytes(v, f) -> bytes:
    import trimesh
    return trimesh.Trimesh(v, f, process=False).export(file_type="glb")


def threemf_bytes(v, f, unit="millimeter") -> bytes:
    """A minimal valid 3MF package (written by hand: trimesh needs lxml to export one)."""
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in v.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in f.tolist())
    model = ('<?xml version="1.0" encoding="UTF-8"?>'
             f'<model unit="{unit}" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             f'<resources><object id="1" type="model"><mesh><vertices>{verts}</vertices>'
             f'<triangles>{tris}</triangles></mesh></object></resources>'
             '<build><item objectid="1"/></build></model>')
    types = ('<?xml version="1.0" encoding="UTF-8"?>'
             '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
             '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
             '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
             '</Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?>'
            '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
            '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("[Content_Types].xml", types)
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)
    return buf.getvalue()


def write(d: Path, name: str, data) -> str:
    (d / name).write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return name


def cabinet_box():
    """A plain closed box of bookcase size (mm): 800 x 280 x 2020."""
    return box((0, 0, 0), (800, 280, 2020))


def billy(extent=None):
    """examples/billy.obj as arrays (11 closed boxes, mm, Z up); ``extent``: rescaled so
    that its largest extent is that many units, from the origin."""
    import trimesh
    m = trimesh.load(EXAMPLES / "billy.obj", process=False)
    v = np.asarray(m.vertices, float)
    if extent is not None:
        v = (v - v.min(0)) / np.ptp(v, axis=0).max() * extent
    return v, np.asarray(m.faces)


def chair():
    """A chair from boxes (mm, Z up): seat, four legs, a backrest."""
    parts = [box((0, 0, 420), (450, 450, 450))]
    for x, y in [(0, 0), (410, 0), (0, 410), (410, 410)]:
        parts.append(box((x, y, 0), (x + 40, y + 40, 420)))
    parts.append(box((0, 420, 450), (450, 450, 900)))
    return merge(parts)


def teapot_blob():
    """A teapot-like blob from trimesh.creation: body, spout, handle, lid (no unit)."""
    import trimesh
    body = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    body.apply_scale([1.0, 1.0, 0.75])
    spout = trimesh.creation.capsule(height=1.0, radius=0.12)
    spout.apply_transform(trimesh.transformations.rotation_matrix(0.9, [0, 1, 0]))
    spout.apply_translation([1.1, 0, 0.2])
    handle = trimesh.creation.torus(major_radius=0.45, minor_radius=0.08)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([-1.0, 0, 0.1])
    lid = trimesh.creation.cylinder(radius=0.3, height=0.15)
    lid.apply_translation([0, 0, 0.8])
    m = trimesh.util.concatenate([body, spout, handle, lid])
    return np.asarray(m.vertices), np.asarray(m.faces)


def twisted_box():
    """A box whose top corners are pushed alternately below the floor and above it:
    one closed shell whose side faces pass through each other."""
    v, f = box((0, 0, 0), (800, 400, 700))
    v = v.copy()
    v[4:, 2] = [-300, 700, -300, 700]
    return v, f


def garbage(n=4096, seed=1) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


BAD_GRAMMAR_PROBLEMS = [  # (rule, field) of each deliberate error in fixtures/bad-grammar.toml
    ("rule 2.rhs.s", "unknown symbol 'hax'"),
    ("rule 2.contacts", "node 'dwn' is not defined in rhs"),
    ("rule 2.relations", "'bounded(s, v, q)': 'q' is not a valid axis"),
    ("rule 4.relations", "unknown relation 'wobbles'"),
    ("rule 5", "unknown field 'colour'"),
]


def bad_grammar_text() -> str:
    """grammars/cabinet-2d.toml with the five errors of BAD_GRAMMAR_PROBLEMS."""
    t = (REPO / "grammars" / "cabinet-2d.toml").read_text(encoding="utf-8")
    edits = [
        ('rhs = { s = "ha", up = "Y", down = "Y" }\ncontacts = ["s-up", "s-down"]\n'
         'relations = ["bounded(s, v, x)"',
         'rhs = { s = "hax", up = "Y", down = "Y" }\ncontacts = ["s-up", "s-dwn"]\n'
         'relations = ["bounded(s, v, q)"'),
        ('comment = "an empty compartment"', 'comment = "an empty compartment"\ncolour = "red"'),
        ('relations = ["bounded(d, h, z)"', 'relations = ["wobbles(d)", "bounded(d, h, z)"'),
    ]
    for old, new in edits:
        assert old in t, f"cabinet-2d.toml changed; update bad_grammar_text ({old[:40]!r})"
        t = t.replace(old, new, 1)
    return t


# ----------------------------------------------------------------- the catalogue

@dataclass(frozen=True)
class Case:
    id: str
    make: Callable[[Path], list]  # writes its files into the folder; returns the argv
    code: int
    expect: str  # a substring of the first stderr line
    xfail: str = ""  # observed wrong behaviour (strict xfail)
    details: tuple = ()  # substrings expected somewhere in stderr
    max_s: float = 120.0  # the run must end within this (seconds)
    big: bool = False  # delete its files after the run

    @property
    def verbose(self) -> bool:
        """Also run with -v: a sample of every kind of failure (each run costs ~1.5 s)."""
        return self.id in VERBOSE


def _inspect(name):
    return ["inspect", name, "--no-png"]


def _kit(name, *extra):
    return ["kit", name, "--no-pdf", *extra]


def _copy_example(d, name="trestle-table.obj", as_name="t.obj"):
    shutil.copyfile(EXAMPLES / name, d / as_name)
    return as_name


def _mesh_case(name, data_fn):
    return lambda d: _inspect(write(d, name, data_fn()))


def _truncate(data, frac):
    return data[: int(len(data) * frac)]


def _huge_stl(d: Path) -> list:
    """A 5,000,000-face binary STL (250 MB), written with numpy in about a second."""
    n = 5_000_000
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rng = np.random.default_rng(0)
    rec["v"] = (rng.random((n, 1, 3), dtype=np.float32) * 1000
                + np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0]], np.float32))
    with open(d / "five-million.stl", "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", n))
        fh.write(rec.tobytes())
    return _inspect("five-million.stl")


def _dust(d: Path) -> list:
    """4000 tiny closed boxes (3 mm) scattered in a 1 m cube: thousands of components."""
    rng = np.random.default_rng(3)
    v, f = merge([box(c, c + 3.0) for c in rng.uniform(0, 1000, (4000, 3))])
    return _kit(write(d, "dust.obj", obj_text(v, f)), "--units", "mm")


def _with_bad_vertex(value):
    def make():
        v, f = cabinet_box()
        v = v.copy()
        v[3, 1] = value
        return obj_text(v, f)
    return make


def _config(d: Path, name: str, text: str, *extra) -> list:
    write(d, name, text)
    return _kit(_copy_example(d), "--units", "mm", "--config", name, *extra)


_EVIL_MATERIAL = ('[materials."../evil"]\nkind = "particleboard"\nthickness_mm = 18.0\n'
                  'sheet_mm = [2800.0, 2070.0]\ngrain = false\nedge_band_mm = 1.0\n'
                  'colour = "#ffffff"\n[stock]\ncarcass = "../evil"\n')
_SLASH_MATERIAL = _EVIL_MATERIAL.replace("../evil", "sub/evil")

_INF_WARNING = ("observed: exit 3, but the first stderr line is numpy's 'RuntimeWarning: invalid "
                "value encountered in matmul' (mesh_io._flatten transforms the vertices before "
                "the finiteness check); the flatpack: line comes third")


CASES = [
    # --- not a mesh at all
    Case("empty-file", lambda d: _inspect(write(d, "empty.obj", b"")), 3,
         "empty.obj: the file is empty"),
    *[Case(f"garbage-{ext}", (lambda e: lambda d: _inspect(write(d, f"garbage.{e}", garbage())))(ext),
           3, f"garbage.{ext}") for ext in ("obj", "off", "stl", "ply", "glb")],
    Case("text-as-stl", lambda d: _inspect(write(d, "hello.stl", "hello world\n" * 20)), 3,
         "hello.stl"),
    Case("binary-stl-named-obj", _mesh_case("stl-inside.obj", lambda: stl_binary(*cabinet_box())),
         3, "stl-inside.obj"),
    Case("utf16-obj", _mesh_case("utf16.obj", lambda: obj_text(*cabinet_box()).encode("utf-16")),
         3, "utf16.obj"),
    Case("vertices-only-obj", _mesh_case("points.obj", lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), 3,
         "points.obj: not a mesh"),
    # --- truncated files
    Case("truncated-obj", _mesh_case("cut.obj", lambda: _truncate(obj_text(*cabinet_box()), 0.66)),
         3, "cut.obj"),
    Case("truncated-off", _mesh_case("cut.off", lambda: _truncate(off_text(*cabinet_box()), 0.5)),
         3, "cut.off: cannot be read as OFF"),
    Case("truncated-stl-binary",
         _mesh_case("cut-bin.stl", lambda: _truncate(stl_binary(*cabinet_box()), 0.5)),
         3, "cut-bin.stl"),
    Case("truncated-stl-ascii",
         _mesh_case("cut-ascii.stl", lambda: _truncate(stl_ascii(*cabinet_box()), 0.5)),
         3, "cut-ascii.stl"),
    Case("truncated-ply-binary",
         _mesh_case("cut-bin.ply", lambda: _truncate(ply_binary(*cabinet_box()), 0.66)),
         3, "cut-bin.ply: cannot be read as PLY"),
    Case("truncated-ply-ascii",
         _mesh_case("cut-ascii.ply", lambda: _truncate(ply_ascii(*cabinet_box()), 0.5)),
         3, "cut-ascii.ply: cannot be read as PLY"),
    Case("truncated-glb", _mesh_case("cut.glb", lambda: _truncate(glb_bytes(*cabinet_box()), 0.5)),
         3, "cut.glb: cannot be read as GLB"),
    # --- hostile headers: counts far beyond the data
    Case("ply-claims-2e9-faces",
         _mesh_case("claims.ply", lambda: ply_binary(*cabinet_box(), n_vertices=2_000_000_000,
                                                     n_faces=2_000_000_000)),
         3, "claims.ply", max_s=30),
    Case("stl-claims-4e9-triangles",
         _mesh_case("claims.stl", lambda: b"\0" * 80 + struct.pack("<I", 4_000_000_000) + b"\0" * 500),
         3, "claims.stl", max_s=30),
    Case("off-claims-1e9-vertices",
         _mesh_case("claims.off", lambda: "OFF\n1000000000 1000000000 0\n0 0 0\n"),
         3, "claims.off", max_s=30),
    Case("gltf-missing-buffer", lambda d: _inspect(write(d, "nobuf.gltf", (
        '{"asset":{"version":"2.0"},"buffers":[{"uri":"nothere.bin","byteLength":96}],'
        '"bufferViews":[{"buffer":0,"byteLength":96}],"accessors":[{"bufferView":0,'
        '"componentType":5126,"count":8,"type":"VEC3","max":[1,1,1],"min":[0,0,0]}],'
        '"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],'
        '"scenes":[{"nodes":[0]}],"scene":0}'))), 3, "nobuf.gltf"),
    Case("gltf-buffer-escapes-folder", lambda d: _inspect(write(d, "escape.gltf", (
        '{"asset":{"version":"2.0"},"buffers":[{"uri":"../../../../../../../etc/passwd",'
        '"byteLength":96}],"bufferViews":[{"buffer":0,"byteLength":96}],"accessors":[{'
        '"bufferView":0,"componentType":5126,"count":8,"type":"VEC3","max":[1,1,1],'
        '"min":[0,0,0]}],"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],'
        '"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}],"scene":0}'))), 3, "escape.gltf"),
    # --- broken topology
    Case("obj-face-missing-vertex",
         _mesh_case("missing-v.obj", lambda: obj_text(*cabinet_box()) + "f 1 2 99\n"),
         3, "missing-v.obj"),
    Case("off-face-missing-vertex",
         _mesh_case("missing-v.off", lambda: off_text(cabinet_box()[0],
                                                      np.vstack([cabinet_box()[1], [[0, 1, 99]]]))),
         3, "missing-v.off"),
    Case("ply-face-missing-vertex",
         _mesh_case("missing-v.ply", lambda: ply_ascii(cabinet_box()[0],
                                                       np.vstack([cabinet_box()[1], [[0, 1, 99]]]))),
         3, "missing-v.ply: faces refer to vertices that do not exist"),
    Case("obj-negative-index-out-of-range",
         _mesh_case("neg.obj", lambda: obj_text(*cabinet_box()) + "f -1 -2 -100\n"), 3, "neg.obj"),
    Case("obj-non-numeric-index",
         _mesh_case("letters.obj", lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                           "f a b c\nf 1 2 3\nf 1 2 4\n"), 3, "letters.obj"),
    # --- non-finite and absurd coordinates
    Case("obj-nan", _mesh_case("nan.obj", _with_bad_vertex(float("nan"))), 3,
         "nan.obj: 1 vertices have non-finite coordinates"),
    Case("obj-inf", _mesh_case("inf.obj", _with_bad_vertex(float("inf"))), 3,
         "inf.obj: 1 vertices have non-finite coordinates"),
    Case("stl-nan", lambda d: _inspect(write(d, "nan.stl", stl_binary(
        *(lambda v, f: (np.where(np.arange(8)[:, None] == 3, np.nan, v), f))(*cabinet_box())))),
        3, "nan.stl: 4 vertices have non-finite coordinates"),
    Case("obj-near-float-max", _mesh_case("overflow.obj", lambda: obj_text(
        (cabinet_box()[0] / 2020 - 0.5) * 3e308, cabinet_box()[1])), 3, "overflow.obj"),
    Case("size-1e-9-units", _mesh_case("tiny.obj", lambda: obj_text(
        box((0, 0, 0), (0.4, 0.3, 1.0))[0] * 1e-9, box((0, 0, 0), (1, 1, 1))[1])), 3,
        "tiny.obj: implausible size"),
    Case("size-1e13-units", _mesh_case("huge.obj", lambda: obj_text(
        box((0, 0, 0), (0.4, 0.3, 1.0))[0] * 1e13, box((0, 0, 0), (1, 1, 1))[1])), 3,
        "huge.obj: implausible size"),
    Case("size-1e9-mm-kit", lambda d: _kit(write(d, "billy-1e9.obj", obj_text(*billy(extent=1e9))),
                                       "--units", "mm"), 5, "larger than every"),
    # --- degenerate geometry
    Case("single-triangle", _mesh_case("tri.obj", lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
         3, "tri.obj: degenerate: the model is flat"),
    Case("all-points-on-a-plane", _mesh_case("plane.obj", lambda: obj_text(
        np.c_[np.random.default_rng(2).random((40, 2)) * 1000, np.zeros(40)],
        np.random.default_rng(2).integers(0, 40, (60, 3)))), 3, "plane.obj: degenerate"),
    Case("all-points-at-one-place",
         _mesh_case("point.obj", lambda: "v 5 5 5\nv 5 5 5\nv 5 5 5\nf 1 2 3\n"), 3,
         "point.obj: degenerate: all vertices are at one point"),
    Case("five-million-faces", _huge_stl, 3, "five-million.stl: 5,000,000 faces is over the limit",
         max_s=30, big=True),
    # --- files that are not there or not files
    Case("directory", lambda d: (d / "folder.obj").mkdir() or _inspect("folder.obj"), 3,
         "folder.obj: is a folder"),
    Case("missing-file", lambda d: _inspect("nothere.obj"), 3, "nothere.obj: no such file"),
    Case("broken-symlink", lambda d: os.symlink(d / "gone.obj", d / "link.obj") or
         _inspect("link.obj"), 3, "link.obj"),
    Case("unknown-extension", lambda d: _inspect(write(d, "model.xyz", obj_text(*cabinet_box()))),
         3, "model.xyz: unknown mesh format '.xyz'"),
    Case("no-extension", lambda d: _inspect(write(d, "model", obj_text(*cabinet_box()))),
         3, "model: unknown mesh format"),
    # --- readable, but not furniture we know
    Case("sphere", lambda d: _kit(write(d, "sphere.obj", obj_text(
        *(lambda m: (m.vertices, m.faces))(__import__("trimesh").creation.icosphere(
            subdivisions=3, radius=400)))), "--units", "mm"), 4, "no derivation"),
    Case("teapot-blob", lambda d: _kit(write(d, "teapot.obj", obj_text(*teapot_blob()))), 4,
         "no derivation"),
    Case("chair", lambda d: _kit(write(d, "chair.obj", obj_text(*chair())), "--units", "mm"), 4,
         "looks like a chair"),
    Case("thousands-of-tiny-components", _dust, 4, "no derivation"),
    # --- configuration files (kit loads them before the model: exit 2, fast)
    Case("config-unknown-keys", lambda d: _config(
        d, "unknown.toml", '[nesting]\nkerf_mm = 3.0\nblade = "x"\n[foo]\nbar = 1\n'), 2,
        "unknown.toml: 2 problem(s)", details=("nesting.blade: unknown key", "[foo]: unknown section")),
    Case("config-wrong-types", lambda d: _config(
        d, "types.toml", '[nesting]\nkerf_mm = "three"\n[limits]\nmax_faces = 1.5\n'), 2,
        "types.toml: 2 problem(s)", details=("nesting.kerf_mm: expected float",
                                             "limits.max_faces: expected int")),
    Case("config-invalid-toml", lambda d: _config(d, "broken.toml", "[nesting\nkerf_mm = 3\n"), 2,
         "broken.toml: the config file is not valid TOML"),
    Case("config-missing", lambda d: _kit(_copy_example(d), "--config", "nothere.toml"), 2,
         "nothere.toml: config file not found"),
    Case("config-is-a-folder", lambda d: (d / "conf.d").mkdir() or
         _kit(_copy_example(d), "--config", "conf.d"), 2, "conf.d: cannot read the config file"),
    Case("config-material-dotdot", lambda d: _config(d, "evil.toml", _EVIL_MATERIAL), 2,
         "evil.toml: 1 problem(s)", details=("materials.../evil: a material name may use",)),
    Case("config-material-slash", lambda d: _config(d, "slash.toml", _SLASH_MATERIAL), 2,
         "slash.toml: 1 problem(s)", details=("materials.sub/evil",)),
    Case("config-stock-dotdot", lambda d: _config(
        d, "stock.toml", '[stock]\ntabletop = "../../x"\n'), 2, "stock.toml: 1 problem(s)",
        details=("stock.tabletop: material '../../x' is not defined",)),
    # --- options (argparse: exit 2 before anything is read)
    Case("size-mm-malformed", lambda d: _kit(_copy_example(d), "--size-mm", "80x28"), 2,
         "flatpack: error: argument --size-mm"),
    Case("size-mm-zero", lambda d: _kit(_copy_example(d), "--size-mm", "0x280x740"), 2,
         "--size-mm: '0x280x740': a real size is between"),
    Case("size-mm-two-dots", lambda d: _kit(_copy_example(d), "--size-mm", "1..2x3x4"), 2,
         "--size-mm"),
    Case("scale-negative", lambda d: _kit(_copy_example(d), "--scale", "-1"), 2,
         "--scale: '-1' must be a positive number"),
    Case("scale-nan", lambda d: _kit(_copy_example(d), "--scale", "nan"), 2, "--scale"),
    Case("up-invalid", lambda d: _kit(_copy_example(d), "--up", "w"), 2,
         "argument --up: invalid choice: 'w'"),
    Case("front-invalid", lambda d: _inspect(_copy_example(d)) + ["--front", "sideways"], 2,
         "argument --front: invalid choice"),
    Case("type-chair", lambda d: _kit(_copy_example(d), "--type", "chair"), 2,
         "argument --type: invalid choice: 'chair'"),
    Case("resolution-huge", lambda d: _inspect(_copy_example(d)) + ["--resolution", "100000"], 2,
         "--resolution 100000: use a value from 24 to 600"),
    Case("kerf-negative", lambda d: _kit(_copy_example(d), "--kerf-mm", "-1"), 2, "--kerf-mm"),
    Case("material-not-in-config", lambda d: _kit(_copy_example(d), "--units", "mm",
                                                  "--material", "unobtainium"), 2,
         "--material 'unobtainium': not a material of the config"),
    Case("size-mm-infinite", lambda d: _kit(_copy_example(d), "--size-mm",
                                            "1" + "0" * 400 + "x280x740"), 2, "--size-mm"),
    Case("height-mm-1e300", lambda d: _kit(_copy_example(d), "--height-mm", "1e300"), 2,
         "--height-mm", max_s=5),
    Case("height-mm-1e-300", lambda d: _kit(_copy_example(d), "--height-mm", "1e-300"), 2,
         "--height-mm"),
    # --- formats the spec lists
    Case("valid-3mf", lambda d: _inspect(write(d, "billy.3mf", threemf_bytes(*billy()))), 0, ""),
    # --- grammar files
    Case("grammar-with-errors", lambda d: ["check-grammar", write(d, "bad.toml", bad_grammar_text())],
         3, "bad.toml: 5 problems in the grammar",
         details=tuple(f"{r}: {p}" for r, p in BAD_GRAMMAR_PROBLEMS)),
    Case("grammar-garbage-and-missing", lambda d: [
        "check-grammar", write(d, "junk.toml", "x = ["), "nothere.toml"], 3,
        "junk.toml: 1 problem in the grammar",
        details=("not valid TOML", "nothere.toml: cannot read the grammar",
                 "flatpack: 2 of 2 grammar file(s) have problems")),
]

# inputs that are unusual but valid: the run must succeed (exit 0) and write OUT
ACCEPTED = [
    Case("unicode-and-spaces-in-name", lambda d: _inspect(_copy_example(d, as_name="my table ü.obj"))
         + ["--units", "mm"], 0, ""),
    Case("size-1e9-units-no-unit", lambda d: _inspect(write(d, "billy-1e9.obj",
                                                                obj_text(*billy(extent=1e9)))),
         0, ""),
    Case("self-intersecting-shells-legs-through-top", lambda d: _inspect(write(d, "pierce.obj", obj_text(
        *merge([box((0, 0, 700), (1600, 700, 740))]
               + [box((x, y, 0), (x + 60, y + 60, 760))
                  for x, y in [(50, 50), (1490, 50), (50, 590), (1490, 590)]])))) + ["--units", "mm"],
        0, "table-3d"),  # expect: the grammar that parses it
    Case("self-intersecting-twisted-box",
         lambda d: _inspect(write(d, "twist.obj", obj_text(*twisted_box()))) + ["--units", "mm"],
         0, ""),
]

VERBOSE = {  # cases also run with -v (the first flatpack: line must be the same)
    "empty-file", "truncated-glb", "obj-face-missing-vertex", "obj-inf", "size-1e-9-units",
    "config-unknown-keys", "size-mm-malformed", "size-mm-infinite", "grammar-with-errors",
}
SLOW = {  # started first (each runs the analysis, or more)
    "height-mm-1e300", "five-million-faces", "thousands-of-tiny-components", "teapot-blob",
    "sphere", "chair", "self-intersecting-shells-legs-through-top", "height-mm-1e-300",
    "material-not-in-config", "self-intersecting-twisted-box", "size-1e9-units-no-unit",
    "unicode-and-spaces-in-name", "size-1e9-mm-kit", "size-mm-infinite",
}
ALL = {c.id: c for c in CASES + ACCEPTED}
assert SLOW <= set(ALL), SLOW - set(ALL)
assert VERBOSE <= set(ALL), VERBOSE - set(ALL)
assert len(ALL) == len(CASES) + len(ACCEPTED), "duplicate case ids"


# ----------------------------------------------------------------- running

@dataclass
class Run:
    code: int
    stderr: str
    seconds: float
    out_listing: list = field(default_factory=list)  # what the run left in OUT's parent

    @property
    def first(self) -> str:
        lines = self.stderr.splitlines()
        return lines[0] if lines else ""


def run_cli(argv, cwd, timeout=300, env=None, **kw) -> subprocess.CompletedProcess:
    e = dict(os.environ, MPLBACKEND="Agg")
    if env:
        e.update(env)
    return subprocess.run([sys.executable, "-m", "flatpack", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=e, **kw)


def _limit_memory():  # in the child: a runaway allocation fails, it does not swap the machine
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _run_case(case: Case, root: Path) -> dict:
    d = root / case.id
    d.mkdir()
    argv = [str(a) for a in case.make(d)]
    results = {}
    for flag in (["-q", "-v"] if case.verbose else ["-q"]):
        outs = d / f"outs{flag}"
        outs.mkdir()
        out = ["-o", str(outs / "OUT")] if argv[0] in ("kit", "inspect") else []
        t0 = time.perf_counter()
        try:
            r = run_cli(argv + [flag] + out, d, timeout=max(2 * case.max_s, 15),
                        preexec_fn=_limit_memory)
            code, err = r.returncode, r.stderr
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else ""
            code = None
            err = f"(killed after {exc.timeout:.0f} s)\n{err}"
        run = Run(code, err, time.perf_counter() - t0, sorted(p.name for p in outs.iterdir()))
        results[flag] = run
    if case.big:
        for p in d.iterdir():
            if p.is_file():
                p.unlink()
    return results


@pytest.fixture(scope="session")
def _runs(request, tmp_path_factory):
    """Every selected case, started at once on a small pool; slow ones (kit) first."""
    root = tmp_path_factory.mktemp("bad-inputs")
    selected = {item.callspec.params["case_id"] for item in request.session.items
                if hasattr(item, "callspec") and "case_id" in item.callspec.params}
    order = sorted((c for c in ALL.values() if c.id in selected), key=lambda c: c.id not in SLOW)
    pool = cf.ThreadPoolExecutor(max_workers=WORKERS)
    futures = {c.id: pool.submit(_run_case, c, root) for c in order}
    futures["__root__"] = root
    yield futures
    pool.shutdown(wait=True, cancel_futures=True)
    _write_catalogue(futures)


def _write_catalogue(futures) -> None:
    """reports/bad-inputs.md: every case that ran, its exit code and the line it printed
    (the record the robustness issue asks for; reports/ is not committed)."""
    rows = []
    for cid, fut in futures.items():
        if cid == "__root__" or not fut.done() or fut.cancelled() or fut.exception():
            continue
        q = fut.result()["-q"]
        rows.append(f"| {cid} | {q.code} | {q.first.replace('|', '/')[:160]} |")
    if rows:
        out = REPO / "reports"
        out.mkdir(exist_ok=True)
        (out / "bad-inputs.md").write_text(
            "| case | exit | first line printed |\n| --- | --- | --- |\n" + "\n".join(sorted(rows))
            + "\n", encoding="utf-8")


def _runs_root(runs) -> Path:
    return runs["__root__"]


def _params(cases):
    out = []
    for c in cases:
        marks = [pytest.mark.xfail(strict=True, reason=c.xfail)] if c.xfail else []
        out.append(pytest.param(c.id, marks=marks, id=c.id))
    return out


@pytest.mark.parametrize("case_id", _params(CASES))
def test_bad_input(case_id, _runs):
    case = ALL[case_id]
    res = _runs[case_id].result()
    q = res["-q"]
    report = f"exit {q.code} in {q.seconds:.1f} s, stderr:\n{q.stderr[:2000]}"
    assert "Traceback" not in q.stderr, report
    assert q.code == case.code, report
    if case.code:
        assert q.first.startswith("flatpack:"), report
        assert case.expect in q.first, report
        for s in case.details:
            assert s in q.stderr, report
        # a failed run writes nothing: no OUT, no hidden half folder beside it
        assert q.out_listing == [], f"left behind: {q.out_listing}; {report}"
    assert q.seconds <= case.max_s, report
    if "-v" in res:
        v = res["-v"]
        assert v.code == q.code, v.stderr[:2000]
        flat = [ln for ln in v.stderr.splitlines() if ln.startswith("flatpack:")]
        assert flat and flat[0] == q.first, v.stderr[:2000]
        assert v.out_listing == [], v.out_listing


@pytest.mark.parametrize("case_id", _params(ACCEPTED))
def test_accepted_input(case_id, _runs):
    res = _runs[case_id].result()["-q"]
    report = f"exit {res.code} in {res.seconds:.1f} s, stderr:\n{res.stderr[:2000]}"
    assert "Traceback" not in res.stderr, report
    assert res.code == 0, report
    assert res.out_listing == ["OUT"], report  # OUT written, no temporary folder left
    if ALL[case_id].expect:  # the analysis went all the way: this grammar parsed it
        import json
        out = _runs_root(_runs) / case_id / "outs-q" / "OUT" / "inspect.json"
        parse = json.loads(out.read_text(encoding="utf-8")).get("parse", {})
        assert parse.get("ok") and parse.get("grammar") == ALL[case_id].expect, parse


def test_catalogue_is_large_enough():
    assert len(CASES) >= 30


def test_unicode_name_default_out(tmp_path):
    """Without -o, OUT is out/<safe stem>: spaces and non-ASCII never reach the folder name."""
    name = _copy_example(tmp_path, as_name="my table ü.obj")
    r = run_cli(["inspect", name, "--units", "mm", "--no-png", "-q"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    made = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert made == ["my-table"], made
    import json
    data = json.loads((tmp_path / "out" / "my-table" / "inspect.json").read_text(encoding="utf-8"))
    assert data["source"]["path"] == "my table ü.obj"


def test_check_grammar_lists_every_problem_with_rule_and_field(tmp_path):
    write(tmp_path, "bad.toml", bad_grammar_text())
    r = run_cli(["check-grammar", "bad.toml"], tmp_path)
    assert r.returncode == 3, r.stderr
    assert "Traceback" not in r.stderr
    for rule_field, problem in BAD_GRAMMAR_PROBLEMS:
        assert any(ln.strip().startswith(rule_field) and problem in ln
                   for ln in r.stderr.splitlines()), (rule_field, problem, r.stderr)
    # the fixture copy is the same file (kept for trying it by hand)
    assert (FIXTURES / "bad-grammar.toml").read_text(encoding="utf-8") == bad_grammar_text()


def test_chair_fixture_matches_generator():
    assert (FIXTURES / "chair.obj").read_text(encoding="utf-8") == obj_text(*chair())


# ----------------------------------------------------------------- limits (in process)

def test_voxel_count_capped_for_a_huge_resolution():
    """--resolution 600 (the largest allowed) on a cube: the pitch coarsens, with a note."""
    from flatpack.constants import LIMITS
    from flatpack.voxelize import choose_pitch

    ext = np.array([1000.0, 1000.0, 1000.0])
    pitch, notes = choose_pitch(ext, 600)
    shape = np.floor((ext + 1.5 * pitch) / pitch) + 2  # voxelize's own grid shape
    assert np.prod(shape) <= LIMITS.max_voxels
    assert notes and "coarsened" in notes[0]
    # resolution beyond the allowed range is clamped here (the CLI refuses it: exit 2)
    assert choose_pitch(ext, 100_000)[0] == pitch


def test_voxel_count_capped_for_a_long_thin_model():
    from flatpack.voxelize import choose_pitch

    for ext, cap in [((20000.0, 30.0, 30.0), 24_000_000), ((5000.0, 5000.0, 18.0), 2_000_000),
                     ((3000.0, 3000.0, 3000.0), 1_000_000)]:
        ext = np.array(ext)
        pitch, _ = choose_pitch(ext, 600, cap)
        shape = np.floor((ext + 1.5 * pitch) / pitch) + 2
        assert np.prod(shape) <= cap, (ext, cap, pitch, shape)


def test_voxelize_coarsens_with_a_warning(caplog):
    """A real voxelization under a small cap: the grid stays under it and says so."""
    from flatpack.records import MeshInput, PlacedMesh
    from flatpack.voxelize import voxelize

    v, f = merge([box((0, 0, 0), (1000, 18, 1000)), box((0, 0, 0), (18, 1000, 1000))])
    mesh = MeshInput(path="x.obj", sha256="", file_format="obj", vertices=v, faces=f, units="mm")
    placed = PlacedMesh(source=mesh, vertices_mm=v, model_to_kit=np.eye(4), scale_mm_per_unit=1.0,
                        scale_source="units", units="mm", up="z", up_inferred=False, front="-y",
                        front_inferred=False)
    with caplog.at_level("WARNING", logger="flatpack"):
        grid = voxelize(placed, resolution=600, max_voxels=500_000)
    assert np.prod(grid.shape) <= 500_000
    assert any("coarsened" in n for n in grid.notes)
    assert any("coarsened" in r.getMessage() for r in caplog.records)


def _parse_input(graphs, extents_mm):
    """The parts of an Analysis that parse() reads."""
    placed = SimpleNamespace(extents_mm=np.array(extents_mm))
    return SimpleNamespace(graphs=graphs, placed=placed)


def test_parser_stops_at_its_step_limit():
    """A parse that runs out of steps says so, and returns quickly."""
    from boxes import FIGURE5, graph_from_boxes
    from flatpack.grammar import load_grammar
    from flatpack.parse import parse

    A = _parse_input(graph_from_boxes(FIGURE5), (400.0, 60.0, 440.0))

    g = load_grammar(REPO / "grammars" / "cabinet-2d.toml")
    t0 = time.perf_counter()
    r = parse(A, "cabinet", grammars=[g], max_steps=3)
    assert time.perf_counter() - t0 < 5
    assert not r.ok
    assert "search limit reached" in r.reason, r.reason
    ok = parse(A, "cabinet", grammars=[g])
    assert ok.ok, ok.reason  # the same graph parses with the normal budget


def test_parser_stops_at_its_time_limit():
    """A rack of 19 shelves and 18 short dividers that no rule of cabinet-2d derives: the
    search runs into the time limit (checked every 256 steps) and says so."""
    from boxes import graph_from_boxes
    from flatpack.grammar import load_grammar
    from flatpack.parse import parse

    boxes = [("h", (0, 0, 4), (40, 6, 6)), ("h", (0, 0, 200), (40, 6, 202)),
             ("v", (0, 0, 4), (2, 6, 202)), ("v", (38, 0, 4), (40, 6, 202))]
    boxes += [("h", (2, 0, 4 + 10 * i), (38, 6, 6 + 10 * i)) for i in range(1, 20)]
    boxes += [("v", (19, 0, 6 + 10 * i), (21, 6, 14 + 10 * i)) for i in range(1, 19)]

    A = _parse_input(graph_from_boxes(boxes), (400.0, 60.0, 2020.0))

    g = load_grammar(REPO / "grammars" / "cabinet-2d.toml")
    t0 = time.perf_counter()
    r = parse(A, "cabinet", grammars=[g], time_limit_s=0.3)
    assert time.perf_counter() - t0 < 5
    assert not r.ok and "search limit reached" in r.reason, r.reason
    # and what it came nearest to: the primitives still left at best
    assert r.unmatched and f"at best {len(r.unmatched)} primitive(s) left unmatched: P" in r.reason


def test_faces_wound_at_random_are_turned_to_match_their_neighbours():
    # a closed box as a triangle soup, every other face wound backwards: welded, the
    # faces agree across every edge and all look outwards
    from flatpack.mesh_io import consistent_winding
    v, f = box(np.zeros(3), np.array([3.0, 2.0, 1.0]))
    soup_v = np.asarray(v, float)[np.asarray(f)].reshape(-1, 3)
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    soup_f[1::2] = soup_f[1::2, ::-1]
    fixed = consistent_winding(soup_v, soup_f)
    tri = soup_v[fixed]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = tri.mean(axis=1) - np.array([1.5, 1.0, 0.5])
    assert (np.einsum("ij,ij->i", normal, outward) > 0).all()
    # already consistent, even inside out as a whole: the same array comes back (the
    # lexer reads a part wound inside out as it is)
    assert consistent_winding(soup_v, fixed) is fixed
    inverted = fixed[:, ::-1]
    assert consistent_winding(soup_v, inverted) is inverted
