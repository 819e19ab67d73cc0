"""The stages run in order, each timed; the CLI, eval and tests all come through here."""

from __future__ import annotations

import logging
import os
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from .constants import LIMITS
from .records import ContactGraphs, MeshInput, PlacedMesh, Primitives, VoxelGrid

log = logging.getLogger(__name__)


# the parse steps of the retries on the next best up axes, shared out between them: as
# many as one parse has.  A model stood up rightly parses in few steps (a grid bookcase
# of 30 parts, psb m849, in 19k: 9.4k in its first tier, which has half the steps), and
# a model that parses on no axis must not take much longer than two searches
UP_RETRY_PARSE_STEPS = LIMITS.parse_steps


def retry_budget_steps(rank: int, alternatives: int) -> int:
    """The parse steps of the retry on the ``rank``-th next best up axis (1-based) of
    ``alternatives``: each gets half the share of the one before (the better a guess
    scores, the likelier it is right), the shares adding up to the retry steps."""
    n = max(1, alternatives)
    return int(UP_RETRY_PARSE_STEPS * 2.0 ** -(rank - 1) / (2.0 * (1.0 - 2.0 ** -n)))


@dataclass(frozen=True)
class AnalysisOptions:
    furniture_type: str = "auto"  # auto | cabinet | table
    units: str = "auto"
    scale: float | None = None
    height_mm: float | None = None
    size_mm: tuple[float, float, float] | None = None
    up: str = "auto"
    front: str = "auto"
    use_groups: bool = False
    resolution: int | None = None
    max_faces: int = LIMITS.max_faces
    max_voxels: int = LIMITS.max_voxels
    up_rank: int = 0  # with up "auto": the up axis ranked this far below the best


@dataclass
class Timer:
    seconds: dict = field(default_factory=dict)

    @contextmanager
    def stage(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0


@dataclass(frozen=True)
class Analysis:
    mesh: MeshInput
    placed: PlacedMesh
    grid: VoxelGrid
    primitives: Primitives
    graphs: ContactGraphs
    parse: object | None = None  # parse.ParseResult once structural analysis ran
    # with --type auto: the other types that parsed, nearest first (tried in turn when the
    # chosen one's parts would not go together as a kit)
    runners_up: tuple = ()


def analyse(path: str | os.PathLike, options: AnalysisOptions, timer: Timer | None = None,
            *, structural: bool = True) -> Analysis:
    """Load to parse.  With ``--type auto`` every furniture type is tried with the
    orientation and scale inferred for it (a desk and a cabinet are stood up by different
    cues); the types that parse are ranked as ``parse.parse`` documents."""
    from .mesh_io import load_mesh

    timer = timer or Timer()
    from .orient import without_ground

    with timer.stage("load"):
        mesh = without_ground(load_mesh(path, max_faces=options.max_faces))
    if options.furniture_type != "auto" or not structural:
        return _analyse_as(mesh, options, options.furniture_type, timer, structural)
    from . import catalog
    from .parse import ranked_results

    seen: dict = {}
    # every type as the model stands first; the next best up axes only when none parses
    # (a cabinet turned onto its back may parse where the table it is parses upright)
    results = [_analyse_up(mesh, options, t, timer, True, seen)
               for t in catalog.FURNITURE_TYPES]
    if options.up == "auto" and not any(a.parse.ok for a in results):
        results = [_restand(mesh, options, t, a, timer, seen)
                   for t, a in zip(catalog.FURNITURE_TYPES, results)]
    ranked = ranked_results([(a.parse, a.placed.extents_mm) for a in results])
    best = ranked[0]
    chosen = next(a for a in results if a.parse is best)
    best.tried = [x for a in results for x in a.parse.tried]
    others = tuple(next(a for a in results if a.parse is r) for r in ranked[1:] if r.ok)
    return replace(chosen, runners_up=others)


def _analyse_as(mesh, options, furniture_type, timer, structural, seen=None) -> Analysis:
    """One furniture type.  When the inferred up gives no derivation, the next up axes
    that scored nearly as well are tried in turn (a model lying on its side): the
    grammar is the stronger evidence of which way the piece stands."""
    result = _analyse_up(mesh, options, furniture_type, timer, structural, seen)
    if not structural or options.up != "auto" or result.parse.ok:
        return result
    return _restand(mesh, options, furniture_type, result, timer, seen)


def _restand(mesh, options, furniture_type, result: Analysis, timer, seen) -> Analysis:
    """``result`` gave no derivation as ``furniture_type``: the first of the next best up
    axes that gives one, or ``result``."""
    for rank in range(1, result.placed.up_alternatives + 1):
        alt = _analyse_up(mesh, replace(options, up_rank=rank), furniture_type, timer,
                          True, seen, retry_budget_steps(rank, result.placed.up_alternatives))
        if alt.parse.ok:
            log.info("stood on its next best up axis %s: the best gave no derivation",
                     alt.placed.up)
            return alt
    return result


def other_stands(result: Analysis, options: AnalysisOptions, timer: Timer):
    """The analyses of ``result``'s model on its other up axes that give a derivation, in
    the order they score, as each of the types that parsed (the chosen first): tried when
    the parts of ``result`` would not go together (a closed wall cabinet laid on its side
    parses, as two drawers over a divider that runs into the top)."""
    if options.up != "auto" or result.parse is None:
        return
    done = (result,) + tuple(result.runners_up)
    # the stands already voxelized and lexed are not lexed again
    seen = {np.asarray(a.placed.model_to_kit).round(9).tobytes(): (a.grid, a.primitives, a.graphs)
            for a in done}
    for a in done:
        ftype = a.parse.furniture_type
        n = a.placed.up_alternatives
        for rank in range(n + 1):
            opts = replace(options, up_rank=rank)
            if _analyse_up(result.mesh, opts, ftype, timer, False, seen).placed.up == a.placed.up:
                continue  # the stand that would not go together
            alt = _analyse_up(result.mesh, opts, ftype, timer, True, seen,
                              retry_budget_steps(max(rank, 1), n))
            if alt.parse.ok:
                yield alt


def _analyse_up(mesh, options, furniture_type, timer, structural, seen,
                parse_steps: int | None = None) -> Analysis:
    from .contacts import contacts
    from .lex import lex
    from .orient import OrientOptions, orient
    from .voxelize import voxelize

    with timer.stage("orient"):
        placed = orient(mesh, OrientOptions(
            up=options.up, front=options.front, units=options.units, scale=options.scale,
            height_mm=options.height_mm, size_mm=options.size_mm,
            furniture_type=furniture_type, up_rank=options.up_rank))
    key = (np.asarray(placed.model_to_kit).round(9).tobytes())
    if seen is not None and key in seen:
        grid, prims, graphs = seen[key]
    else:
        with timer.stage("voxelize"):
            grid = voxelize(placed, resolution=options.resolution, max_voxels=options.max_voxels)
        with timer.stage("lex"):
            prims = lex(grid, mesh=placed)
        with timer.stage("contacts"):
            graphs = contacts(prims)
        if seen is not None:
            seen[key] = (grid, prims, graphs)
    result = Analysis(mesh=mesh, placed=placed, grid=grid, primitives=prims, graphs=graphs)
    if structural:
        from . import parse as parse_mod
        with timer.stage("parse"):
            pr = parse_mod.parse(result, furniture_type, **(
                {"max_steps": parse_steps} if parse_steps else {}))
        result = Analysis(mesh=mesh, placed=placed, grid=grid, primitives=prims,
                          graphs=graphs, parse=pr)
    return result


def source_block(placed: PlacedMesh) -> dict:
    m = placed.source
    return {
        "path": os.path.basename(m.path),
        "sha256": m.sha256,
        "faces": int(len(m.faces)) + m.dropped_faces,
        "units": placed.units,
        "scale_mm_per_unit": float(placed.scale_mm_per_unit),
        "scale_source": placed.scale_source,
        "up": placed.up,
        "up_inferred": placed.up_inferred,
        "front": placed.front,
        "front_inferred": placed.front_inferred,
        "aligned_deg": float(placed.aligned_deg),
        "model_to_kit": np.asarray(placed.model_to_kit).tolist(),
        "size_mm": [float(x) for x in placed.extents_mm],
        "evidence": list(placed.scale_evidence),
    }


def primitive_record(prims: Primitives, p) -> dict:
    lo, hi = prims.box_mm(p)
    rec = {"id": p.id, "kind": p.kind, "shape": p.shape, "min_mm": lo.tolist(),
           "max_mm": hi.tolist(), "voxels": p.voxels, "fill": p.fill,
           "surface_only": p.surface_only}
    if p.segments:  # a shaped stick or block: the boxes its surface is made of
        rec["segments_mm"] = [[a.tolist(), b.tolist()] for a, b in prims.shape_boxes_mm(p)]
    return rec


def inspect_payload(a: Analysis, timer: Timer) -> dict:
    g = a.grid
    main = a.graphs.main
    payload = {
        "format": "flatpack-inspect/1",
        "source": source_block(a.placed),
        "voxels": {"pitch_mm": g.pitch_mm, "shape": list(g.shape),
                   "filled": int(np.asarray(g.filled).sum()),
                   "surface": int(np.asarray(g.surface).sum())},
        "primitives": [primitive_record(a.primitives, p) for p in a.primitives.items],
        "contacts": [list(c) for c in main.contacts],
        "crossings": [list(c) for c in a.graphs.crossings],
        "primitive_graphs": len(a.graphs.graphs),
        "handle_voxels": a.primitives.handle_voxels,
        "notes": (list(a.mesh.notes) + list(a.placed.notes) + list(g.notes)
                  + list(a.primitives.notes)),
        "timings_s": {k: round(v, 4) for k, v in timer.seconds.items()},
    }
    if a.parse is not None:
        payload["parse"] = a.parse.to_json()
    return payload
