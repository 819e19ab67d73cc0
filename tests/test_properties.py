"""Property tests (hypothesis): the loader, the voxelizer and the grammar loader on random input.

- Mesh loader: random vertex and face arrays, written as OBJ, OFF or PLY, either
  come back as a MeshInput with finite vertices and valid indices, or raise
  InputError; never another exception.
- Voxelizer: the filled volume of a closed panel- or stick-shaped box is its volume
  within one voxel layer; a closed box-shaped (cubic) box is either filled or left
  as a closed compartment, never half; a single quad is a slab one voxel thick;
  surface voxels always lie inside the grid, off its margin; filling never removes
  a surface voxel.
- Grammar loader: random mutations of the built-in grammars (deleted keys, renamed
  symbols, bad relations, wrong types, garbage TOML) either load (and augment) or
  raise GrammarError / InputError listing at least one problem.

Each property has a bounded number of examples and no deadline; the file runs in
well under a minute.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from boxes import box_mesh
from flatpack.errors import InputError
from flatpack.grammar import GrammarError, augment, load_grammar
from flatpack.mesh_io import load_mesh
from flatpack.records import MeshInput, PlacedMesh
from flatpack.voxelize import fill_cavities, surface_voxels, voxelize

REPO = Path(__file__).resolve().parents[1]
GRAMMARS = REPO / "grammars"

FAST = settings(max_examples=80, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("properties")


# ----------------------------------------------------------------- mesh loader

coord = st.one_of(
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, 1e-7, float("nan"), float("inf")]),
)


@st.composite
def soups(draw):
    """Vertex and face arrays: half of them clean (finite, valid indices), half dirty
    (NaN, infinities, huge and tiny numbers, indices out of range or negative)."""
    clean = draw(st.booleans())
    n = draw(st.integers(4 if clean else 0, 12))
    c = st.floats(-1e3, 1e3, allow_nan=False) if clean else coord
    v = np.array(draw(st.lists(st.tuples(c, c, c), min_size=n, max_size=n)),
                 dtype=float).reshape(-1, 3)
    m = draw(st.integers(1 if clean else 0, 16))
    idx = st.integers(0, max(n - 1, 0)) if clean or draw(st.booleans()) else st.integers(-3, n + 3)
    f = np.array(draw(st.lists(st.tuples(idx, idx, idx), min_size=m, max_size=m)),
                 dtype=np.int64).reshape(-1, 3)
    return v, f


def _num(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else ("nan" if x != x else ("inf" if x > 0 else "-inf"))


def _write(path: Path, fmt: str, v, f) -> None:
    vs = [" ".join(_num(c) for c in row) for row in v.tolist()]
    if fmt == "obj":
        text = "".join(f"v {r}\n" for r in vs) + "".join(
            f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in f.tolist())
    elif fmt == "off":
        text = f"OFF\n{len(v)} {len(f)} 0\n" + "".join(f"{r}\n" for r in vs) + "".join(
            f"3 {a} {b} {c}\n" for a, b, c in f.tolist())
    else:
        text = (f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty double x\n"
                f"property double y\nproperty double z\nelement face {len(f)}\n"
                "property list uchar int vertex_indices\nend_header\n"
                + "".join(f"{r}\n" for r in vs)
                + "".join(f"3 {a} {b} {c}\n" for a, b, c in f.tolist()))
    path.write_text(text, encoding="utf-8")


def _check_loaded(m):
    assert isinstance(m, MeshInput)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    assert v.ndim == 2 and v.shape[1] == 3 and np.isfinite(v).all()
    assert f.ndim == 2 and f.shape[1] == 3 and len(f) > 0
    assert f.min() >= 0 and f.max() < len(v)


@settings(FAST, max_examples=200)
@given(soup=soups(), fmt=st.sampled_from(["obj", "off", "ply"]))
def test_loader_returns_a_valid_mesh_or_input_error(scratch, soup, fmt):
    v, f = soup
    path = scratch / f"soup.{fmt}"
    _write(path, fmt, v, f)
    try:
        m = load_mesh(path)
    except InputError as exc:
        assert exc.message.startswith(str(path)) and exc.exit_code == 3
        event("InputError")
        return
    event("loaded")
    _check_loaded(m)


def _valid_file(fmt: str) -> bytes:
    import trimesh
    data = trimesh.creation.box((800, 280, 2020)).export(file_type=fmt)
    return data if isinstance(data, bytes) else data.encode("utf-8")


VALID = {}


@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fmt=st.sampled_from(["obj", "off", "ply", "stl", "glb"]), data=st.data())
def test_loader_survives_corrupted_files(scratch, fmt, data):
    """A valid file with a slice cut out, bytes overwritten, or garbage inserted."""
    if fmt not in VALID:
        VALID[fmt] = _valid_file(fmt)
    raw = bytearray(VALID[fmt])
    for _ in range(data.draw(st.integers(1, 3))):
        op = data.draw(st.sampled_from(["cut", "flip", "insert", "truncate"]))
        i = data.draw(st.integers(0, len(raw)))
        if op == "cut":
            del raw[i:i + data.draw(st.integers(1, 64))]
        elif op == "flip" and raw:
            raw[min(i, len(raw) - 1)] = data.draw(st.integers(0, 255))
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=16))
        else:
            del raw[i:]
    path = scratch / f"corrupt.{fmt}"
    path.write_bytes(bytes(raw))
    try:
        m = load_mesh(path)
    except InputError:
        event("InputError")
        return
    event("loaded")
    _check_loaded(m)


# ----------------------------------------------------------------- voxelizer

_box = box_mesh  # a closed axis-aligned box mesh (tests/boxes.py)


def _placed(v, f) -> PlacedMesh:
    v = np.asarray(v, float)
    f = np.asarray(f, np.int64)
    mesh = MeshInput(path="p.obj", sha256="", file_format="obj", vertices=v, faces=f, units="mm")
    return PlacedMesh(source=mesh, vertices_mm=v, model_to_kit=np.eye(4), scale_mm_per_unit=1.0,
                      scale_source="units", units="mm", up="z", up_inferred=False, front="-y",
                      front_inferred=False)


@st.composite
def long_boxes(draw):
    """Panel-shaped (one thin side) or stick-shaped (two thin sides) boxes, in voxels,
    in a random axis order, at a random pitch and offset."""
    pitch = draw(st.floats(0.5, 3.0))
    if draw(st.booleans()):  # panel
        t = draw(st.floats(0.3, 6.0))
        dims = [t, draw(st.floats(max(8 * t, 4), 60)), draw(st.floats(max(8 * t, 4), 60))]
    else:  # stick
        a = draw(st.floats(0.3, 5.0))
        b = draw(st.floats(a, 5.0))
        dims = [a, b, draw(st.floats(max(5 * b, 4), 80))]
    dims = draw(st.permutations(dims))
    lo = np.array([draw(st.floats(-500, 500)) for _ in range(3)])
    return pitch, lo, np.array(dims)


@FAST
@given(b=long_boxes())
def test_closed_long_box_fills_to_its_volume(b):
    pitch, lo, dims = b
    v, f = _box(lo, lo + dims * pitch)
    grid = voxelize(_placed(v, f), pitch_mm=pitch)
    n = int(np.asarray(grid.filled).sum())
    a, bb, c = dims
    assert a * bb * c <= n <= (a + 2) * (bb + 2) * (c + 2), (dims, n)


@FAST
@given(size=st.floats(6, 40), pitch=st.floats(0.5, 2.0), squash=st.tuples(
    st.floats(0.7, 1.0), st.floats(0.7, 1.0)))
def test_closed_cubic_box_is_filled_or_a_closed_compartment(size, pitch, squash):
    """A boxy cavity is a closed compartment (fill_cavities keeps it empty by design):
    the result is the surface shell or the solid, never something in between."""
    dims = np.array([size, size * squash[0], size * squash[1]])
    v, f = _box((0, 0, 0), dims * pitch)
    grid = voxelize(_placed(v, f), pitch_mm=pitch)
    filled, surf = np.asarray(grid.filled), np.asarray(grid.surface)
    solid = ndimage.binary_fill_holes(surf)
    assert (filled == surf).all() or (filled == solid).all()


@FAST
@given(axis=st.integers(0, 2), w=st.floats(0.2, 40), h=st.floats(0.2, 40),
       pitch=st.floats(0.5, 3.0), at=st.floats(-100, 100))
def test_single_quad_is_a_slab_one_voxel_thick(axis, w, h, pitch, at):
    others = [k for k in range(3) if k != axis]
    corners = np.zeros((4, 3))
    corners[:, axis] = at
    for i, (s, t) in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]):
        corners[i, others[0]] = s * w * pitch
        corners[i, others[1]] = t * h * pitch
    grid = voxelize(_placed(corners, [[0, 1, 2], [0, 2, 3]]), pitch_mm=pitch)
    surf = np.asarray(grid.surface)
    layers = np.flatnonzero(surf.any(axis=tuple(others)))
    assert len(layers) == 1  # one voxel thick
    layer = np.take(surf, layers[0], axis=axis)
    ii, jj = np.nonzero(layer)
    rect = layer[ii.min():ii.max() + 1, jj.min():jj.max() + 1]
    assert rect.all()  # a full rectangle
    assert w <= rect.shape[0] <= w + 2 and h <= rect.shape[1] <= h + 2
    assert (np.asarray(grid.filled) == surf).all()  # nothing to fill in a slab


tri_coord = st.floats(-50, 50, allow_nan=False)


@FAST
@given(tris=st.lists(st.tuples(*[st.tuples(tri_coord, tri_coord, tri_coord)] * 3),
                     min_size=1, max_size=12),
       shape=st.tuples(st.integers(1, 20), st.integers(1, 20), st.integers(1, 20)))
def test_surface_voxels_stay_in_the_grid(tris, shape):
    """Any triangles, even far outside or degenerate: a grid of the given shape, no error."""
    occ = surface_voxels(np.array(tris, float), shape)
    assert occ.shape == shape and occ.dtype == bool


@st.composite
def scenes(draw):
    """A few random boxes and loose triangles (a triangle soup with closed and open parts)."""
    parts = []
    for _ in range(draw(st.integers(1, 4))):
        lo = np.array([draw(st.floats(0, 300)) for _ in range(3)])
        size = np.array([draw(st.floats(2, 200)) for _ in range(3)])
        parts.append(_box(lo, lo + size))
    for _ in range(draw(st.integers(0, 5))):
        pts = np.array([[draw(st.floats(0, 400)) for _ in range(3)] for _ in range(3)])
        parts.append((pts, np.array([[0, 1, 2]])))
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    v, f = np.concatenate(vs), np.concatenate(fs)
    assume(np.ptp(v, axis=0).min() > 1.0)
    return v, f, draw(st.integers(24, 48))


@FAST
@given(scene=scenes())
def test_filling_keeps_the_surface_and_the_margin(scene):
    v, f, res = scene
    grid = voxelize(_placed(v, f), resolution=res)
    surf, filled = np.asarray(grid.surface), np.asarray(grid.filled)
    assert not (surf & ~filled).any()  # filling never removes a surface voxel
    # one empty voxel of margin all round: every surface voxel is inside the grid's interior
    for axis in range(3):
        assert not np.take(filled, 0, axis=axis).any()
        assert not np.take(filled, -1, axis=axis).any()
    # and every surface voxel touches the mesh's bounding box
    ijk = np.argwhere(surf)
    lo = grid.origin_mm + ijk * grid.pitch_mm
    hi = lo + grid.pitch_mm
    eps = 1e-6 * grid.pitch_mm
    assert (hi >= v.min(0) - eps).all() and (lo <= v.max(0) + eps).all()
    # fill_cavities on its own is monotone too
    assert not (surf & ~fill_cavities(surf)).any()


# ----------------------------------------------------------------- grammar loader

def _toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return _num(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, list):
        return "[" + ", ".join(_toml_value(i) for i in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in x.items()) + "}"
    raise TypeError(type(x))


def to_toml(data: dict) -> str:
    """Enough of a TOML writer for grammar files: top-level tables, arrays of tables,
    everything else inline (keys quoted, so any key survives)."""
    head, body = [], []
    for k, v in data.items():
        key = json.dumps(str(k))
        if isinstance(v, dict):
            body.append(f"[{key}]")
            body += [f"{json.dumps(str(kk))} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(i, dict) for i in v):
            for item in v:
                body.append(f"[[{key}]]")
                body += [f"{json.dumps(str(kk))} = {_toml_value(vv)}" for kk, vv in item.items()]
        else:
            head.append(f"{key} = {_toml_value(v)}")
    return "\n".join(head + body) + "\n"


BUILTIN = {p.name: tomllib.loads(p.read_text(encoding="utf-8"))
           for p in sorted(GRAMMARS.glob("*.toml"))}


def _paths(obj, prefix=()):
    """Every path (tuple of keys/indices) to a node below obj."""
    out = []
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else []
    for k, v in items:
        out.append(prefix + (k,))
        out += _paths(v, prefix + (k,))
    return out


def _get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


def _symbols(g: dict) -> list[str]:
    """The grammar's symbols, as far as the (possibly already mutated) tree still has them."""
    head = g.get("grammar")
    head = head if isinstance(head, dict) else {}
    syms = []
    for key in ("nonterminals", "terminals"):
        if isinstance(head.get(key), list):
            syms += [s for s in head[key] if isinstance(s, str)]
    if isinstance(g.get("supertypes"), dict):
        syms += [str(k) for k in g["supertypes"]]
    return syms


any_value = st.recursive(
    st.one_of(st.booleans(), st.integers(-5, 5), st.floats(allow_nan=False),
              st.text(max_size=8)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=6)

relation_text = st.one_of(
    st.text(max_size=20),
    st.builds(lambda n, a: f"{n}({', '.join(a)})",
              st.sampled_from(["below", "spans", "between", "mirror", "bounded", "wobble",
                               "nearest", "covers", ""]),
              st.lists(st.sampled_from(["s", "up", "b", "l", "r", "x", "q", "h", "*", "xy",
                                        "front", "", "zz"]), max_size=4)))


@st.composite
def mutated_grammars(draw):
    name = draw(st.sampled_from(sorted(BUILTIN)))
    g = copy.deepcopy(BUILTIN[name])
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["delete", "rename", "relation", "retype", "swap"]))
        paths = _paths(g)
        if not paths:
            break
        if op == "delete":
            path = draw(st.sampled_from(paths))
            parent = _get(g, path[:-1])
            del parent[path[-1]]
        elif op == "rename":
            syms = _symbols(g)
            strs = [p for p in paths if isinstance(_get(g, p), str) and _get(g, p) in syms]
            if not strs:
                continue
            path = draw(st.sampled_from(strs))
            new = draw(st.one_of(st.sampled_from(syms), st.text(min_size=1, max_size=6)))
            _get(g, path[:-1])[path[-1]] = new
        elif op == "relation":
            rel = [p for p in paths if len(p) >= 4 and p[0] == "rules" and p[2] == "relations"]
            if not rel:
                continue
            path = draw(st.sampled_from(rel))
            _get(g, path[:-1])[path[-1]] = draw(relation_text)
        elif op == "retype":
            path = draw(st.sampled_from(paths))
            _get(g, path[:-1])[path[-1]] = draw(any_value)
        else:  # swap two nodes of the tree (a rule's rhs where its contacts go, ...)
            a, b = draw(st.sampled_from(paths)), draw(st.sampled_from(paths))
            if a[:len(b)] == b or b[:len(a)] == a:
                continue
            pa, pb = _get(g, a[:-1]), _get(g, b[:-1])
            pa[a[-1]], pb[b[-1]] = copy.deepcopy(pb[b[-1]]), copy.deepcopy(pa[a[-1]])
    return to_toml(g)


def _check_grammar_file(path: Path, record=True):
    note = event if record else (lambda _: None)
    try:
        g = load_grammar(path)
    except GrammarError as exc:
        assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
        assert exc.message.startswith(str(path))
        note("GrammarError")
        return "problems"
    except InputError as exc:
        assert exc.message
        note("InputError")
        return "unreadable"
    augment(g)  # a grammar that loads can be used
    note("loaded")
    return "ok"


def test_toml_writer_round_trips_the_builtin_grammars(scratch):
    for name, data in BUILTIN.items():
        assert tomllib.loads(to_toml(data)) == data, name
        path = scratch / name
        path.write_text(to_toml(data), encoding="utf-8")
        assert _check_grammar_file(path, record=False) == "ok", name


_GRAMMAR_CRASHES = (
    "observed: TypeError (unhashable type) escapes load_grammar from two places: "
    "grammar._build 'reach = {start}' when [grammar].start is a table or a list, and "
    "grammar._build_rule.node_ref 'if n not in names' when a mirror entry's first or second "
    "item is a list (see the two regression tests below)")


def _mutant_text(mutate) -> str:
    g = copy.deepcopy(BUILTIN["cabinet-2d.toml"])
    mutate(g)
    return to_toml(g)


# The two crashes hypothesis found, as explicit examples: random generation alone finds them
# in some runs and not in others (hypothesis mixes in constants of the modules imported).
_START_LIST = _mutant_text(lambda g: g["grammar"].__setitem__("start", ["S"]))
_MIRROR_LIST = _mutant_text(lambda g: g["rules"][7].__setitem__(
    "mirror", [[["w1"], "w2", "x"], ["w2", "w1", "x"]]))


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@example(text=_START_LIST)
@example(text=_MIRROR_LIST)
@given(text=mutated_grammars())
def test_mutated_grammar_loads_or_lists_its_problems(scratch, text):
    path = scratch / "mutant.toml"
    path.write_text(text, encoding="utf-8")
    _check_grammar_file(path)


@FAST
@given(name=st.sampled_from(sorted(BUILTIN)), data=st.data())
def test_garbage_grammar_text_lists_a_problem(scratch, name, data):
    raw = (GRAMMARS / name).read_bytes()
    i = data.draw(st.integers(0, len(raw)))
    j = data.draw(st.integers(i, min(len(raw), i + 200)))
    junk = data.draw(st.binary(max_size=20))
    path = scratch / "garbage.toml"
    path.write_bytes(raw[:i] + junk + raw[j:])
    _check_grammar_file(path)


def _mutant(scratch, name, mutate) -> Path:
    g = copy.deepcopy(BUILTIN["cabinet-2d.toml"])
    mutate(g)
    path = scratch / f"{name}.toml"
    path.write_text(to_toml(g), encoding="utf-8")
    return path


@pytest.mark.parametrize("start", [["S"], {"h": 1}])
def test_grammar_start_that_is_not_a_string(scratch, start):
    path = _mutant(scratch, "start", lambda g: g["grammar"].__setitem__("start", start))
    with pytest.raises(GrammarError) as info:
        load_grammar(path)
    assert any("[grammar].start" in p for p in info.value.problems)


def test_grammar_mirror_entry_with_a_list_node(scratch):
    path = _mutant(scratch, "mirror", lambda g: g["rules"][7].__setitem__(
        "mirror", [[["w1"], "w2", "x"], ["w2", "w1", "x"]]))
    with pytest.raises(GrammarError) as info:
        load_grammar(path)
    assert any("rule 8.mirror" in p for p in info.value.problems), info.value.problems


@settings(FAST, max_examples=300)
@given(ext=st.tuples(*[st.floats(0.5, 1e5)] * 3), res=st.integers(24, 600),
       cap=st.integers(10_000, 24_000_000))
def test_voxel_grid_never_exceeds_the_cap(ext, res, cap):
    """The grid voxelize() allocates for a model of these extents stays under max_voxels."""
    from flatpack.voxelize import choose_pitch

    ext = np.array(ext)
    pitch, notes = choose_pitch(ext, res, cap)
    shape = np.floor((ext + 1.5 * pitch) / pitch) + 2  # as voxelize() sizes its grid
    assert np.prod(shape) <= cap, (ext, res, cap, pitch, shape)
