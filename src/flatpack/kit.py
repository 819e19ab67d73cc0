"""``flatpack kit``: every stage, then every file, written atomically into OUT."""

from __future__ import annotations

import itertools
import json
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path

from .errors import FabricationError, ParseError
from .kitmodel import Diagnostic

log = logging.getLogger(__name__)


def build_kit(model: str, options, config, *, material=None, timer=None, nest_opts=None,
              nest_parts: bool = True, analysis=None):
    """Analysis, expert rules, joinery and nesting: the Kit in memory (no files).

    ``analysis``: the model's analysis when the caller already has it (it is not redone).
    """
    from .infer import infer
    from .joints import join
    from .pipeline import Timer, analyse, other_stands, source_block

    timer = timer or Timer()
    if analysis is None:
        analysis = analyse(model, options, timer)
    parse = analysis.parse
    if not parse.ok:
        from .unsupported import recognise
        # only when the type was left to flatpack: a model the user calls a table is
        # reported as a table that did not parse
        what = recognise(analysis.primitives) if options.furniture_type == "auto" else None
        if what:
            raise ParseError(f"this looks like {what}, which flatpack does not make "
                             "(cabinets, bookcases, shelf units, tables and desks only)",
                             details=f"no derivation: {parse.reason}", stage="parse")
        detail = f"nearest rule: {parse.nearest}" if parse.nearest else ""
        tried = "; ".join(f"{g}: {r}" for g, ok, r in parse.tried if not ok) if len(parse.tried) > 1 else ""
        raise ParseError(f"no derivation as {options.furniture_type if options.furniture_type != 'auto' else 'any known furniture type'}: {parse.reason}",
                         details="\n".join(x for x in (detail, tried) if x), stage="parse")
    from .verify import check, problems

    def assemble(a):
        with timer.stage("infer"):
            sized = infer(a, config, material)
        with timer.stage("joints"):
            k = join(sized, config, name=Path(model).stem, source=source_block(a.placed))
        report = check(k)
        return k, (None if report["ok"] else problems(report, {p.id: p.label for p in k.parts}))

    kit, why = assemble(analysis)
    if why is not None:
        # another reading: with --type auto the next nearest type that parsed (a kitchen
        # base cabinet on legs also parses as a table whose "drawers" reach the floor),
        # then, with the up axis inferred, the model stood on its next best axes
        for code, alt in itertools.chain(
                (("I140", a) for a in analysis.runners_up),
                (("I141", a) for a in other_stands(analysis, options, timer))):
            alt_kit, alt_why = assemble(alt)
            if alt_why is None:
                if code == "I140":
                    message = (f"made as {alt.parse.furniture_type} ({alt.parse.grammar}): as "
                               f"{parse.furniture_type}, the nearest type by its proportions, "
                               f"the parts would not go together ({why})")
                else:
                    message = (f"stood on {alt.placed.up} as {alt.parse.furniture_type}: on "
                               f"{analysis.placed.up}, the best scoring up axis, the parts "
                               f"would not go together ({why})")
                note = Diagnostic(code=code, stage="parse", message=message)
                analysis, kit = alt, replace(alt_kit, diagnostics=alt_kit.diagnostics + (note,))
                break
        else:
            raise FabricationError("the parts found would not go together as a kit: " + why,
                                   stage="joints",
                                   details=f"grammar {parse.grammar}: {parse.summary()}")
    if nest_parts:
        from .nest import nest
        with timer.stage("nest"):
            sheets = nest(kit, config, **(nest_opts or {}))
        kit = replace(kit, sheets=tuple(sheets))
    return analysis, kit


def run_kit(args, options) -> int:
    from .config import load_config
    from .outdir import OutDir, check_target, safe_name
    from .pipeline import Timer

    t0 = time.perf_counter()
    out = Path(args.out) if args.out else Path("out") / safe_name(Path(args.model).stem, "model")
    check_target(out, [args.model])
    config = load_config(args.config)
    if config.limits:
        options = replace(options, max_faces=int(config.limits.get("max_faces", options.max_faces)),
                          max_voxels=int(config.limits.get("max_voxels", options.max_voxels)))
    timer = Timer()
    nest_opts = {"kerf_mm": args.kerf_mm, "trim_mm": args.trim_mm, "mode": args.nest}
    analysis, kit = build_kit(args.model, options, config, material=args.material, timer=timer,
                              nest_opts=nest_opts, nest_parts=not args.no_nest)
    from . import export_csv, export_dxf, export_step
    with OutDir(out, [args.model]) as od:
        od.write_json("kit.json", kit.to_json())
        with timer.stage("step"):
            export_step.export(kit, od)
        with timer.stage("dxf"):
            export_dxf.export(kit, config, od)
        with timer.stage("csv"):
            export_csv.export(kit, od)
        if not args.no_pdf:
            from . import booklet
            with timer.stage("booklet"):
                booklet.write(kit, config, od, paper=args.paper)
        timings = {k: round(v, 4) for k, v in timer.seconds.items()}
        timings["total"] = round(time.perf_counter() - t0, 4)
        od.write_json("timings.json", {"seconds": timings})
    s = kit.summary()
    log.info("%s: %d parts, %d connectors (%d items), %d steps, %d sheets -> %s",
             Path(args.model).name, s["parts"], s["connectors"], s["hardware_items"], s["steps"],
             s["sheets"], out)
    for d in kit.diagnostics:
        log.info("  %s %s", d.code, d.message)
    if args.json:
        print(json.dumps(s, sort_keys=True), file=sys.stdout)
    return 0
