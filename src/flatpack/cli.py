"""The ``flatpack`` command: a thin layer over ``pipeline``; exit codes from ``errors``."""

from __future__ import annotations

import argparse
import logging
import re
import sys
from pathlib import Path

from . import __version__
from .errors import FlatpackError, UsageError

log = logging.getLogger("flatpack")
_HAVE_PARSE = True


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one clear line first, then the usage
        self.exit(2, f"flatpack: error: {message}\n{self.format_usage()}")


# a piece of furniture is between 1 cm and 20 m on every side
MIN_SIZE_MM, MAX_SIZE_MM = 10.0, 20_000.0


def _size(text: str):
    m = re.fullmatch(r"\s*([\d.]+)\s*[x×]\s*([\d.]+)\s*[x×]\s*([\d.]+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r}: give the size as WxDxH in mm, e.g. 800x280x2020")
    try:
        vals = tuple(float(v) for v in m.groups())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give the size as WxDxH in mm") from None
    for v in vals:
        _plausible(v, text)
    return vals


def _plausible(v: float, text: str) -> float:
    if not (MIN_SIZE_MM <= v <= MAX_SIZE_MM):
        raise argparse.ArgumentTypeError(
            f"{text!r}: a real size is between {MIN_SIZE_MM:g} mm and {MAX_SIZE_MM:g} mm")
    return v


def _height(text: str) -> float:
    return _plausible(_positive(text), text)


def _scale(text: str) -> float:
    v = _positive(text)
    if not (1e-6 <= v <= 1e9):
        raise argparse.ArgumentTypeError(f"{text!r}: a scale between 1e-6 and 1e9 mm per unit")
    return v


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0 or v != v or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def _non_negative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be zero or more")
    return v


AXIS_CHOICES = ["auto", "x", "y", "z", "-x", "-y", "-z"]


def _analysis_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("analysis options")
    g.add_argument("--type", dest="furniture_type", choices=["auto", "cabinet", "table"],
                   default="auto", help="cabinet: all storage furniture; table: tables and desks")
    g.add_argument("--units", choices=["auto", "mm", "cm", "m", "in"], default="auto",
                   help="the file's unit, when it has one")
    g.add_argument("--scale", type=_scale, metavar="MM_PER_UNIT",
                   help="the scale, when the file has no unit")
    size = g.add_mutually_exclusive_group()
    size.add_argument("--height-mm", type=_height, metavar="H", help="the real height")
    size.add_argument("--size-mm", type=_size, metavar="WxDxH", help="the real size")
    g.add_argument("--up", choices=AXIS_CHOICES, default="auto")
    g.add_argument("--front", choices=AXIS_CHOICES, default="auto")
    g.add_argument("--use-groups", action="store_true",
                   help="use the file's groups/objects as hints (off by default)")
    g.add_argument("--resolution", type=int, metavar="N",
                   help="voxels along the longest extent (default 160)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flatpack", description="Turn a furniture mesh into a buildable kit.")
    parser.add_argument("--version", action="version", version=f"flatpack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    k = sub.add_parser("kit", help="make the whole kit: parts, connectors, STEP, DXF, sheets, "
                                   "lists, booklet")
    k.add_argument("model", metavar="MODEL")
    k.add_argument("-o", "--out", metavar="OUT", help="output folder (default out/<model stem>)")
    _analysis_args(k)
    k.add_argument("--config", metavar="FILE", help="materials, stock, layer names (TOML)")
    k.add_argument("--material", metavar="NAME", help="the sheet material for carcass parts")
    k.add_argument("--kerf-mm", type=_non_negative, metavar="K", help="saw kerf for nesting")
    k.add_argument("--trim-mm", type=_non_negative, metavar="T", help="sheet edge trim")
    k.add_argument("--nest", choices=["guillotine", "free"], default=None,
                   help="guillotine (panel saw, default) or free placement (CNC)")
    k.add_argument("--paper", choices=["a4", "letter"], default=None, help="booklet paper size")
    k.add_argument("--no-pdf", action="store_true", help="skip the booklet")
    k.add_argument("--no-nest", action="store_true", help="skip nesting")
    k.add_argument("--json", action="store_true", help="print the summary block on stdout")
    _verbosity(k)

    i = sub.add_parser("inspect", help="run the analysis only; write inspect.json and inspect.png")
    i.add_argument("model", metavar="MODEL")
    i.add_argument("-o", "--out", metavar="OUT")
    _analysis_args(i)
    i.add_argument("--no-png", action="store_true", help="skip inspect.png")
    i.add_argument("--config", metavar="FILE", help="limits (max_faces, max_voxels) from a config")
    _verbosity(i)

    c = sub.add_parser("check-grammar", help="validate grammar files")
    c.add_argument("files", nargs="+", metavar="FILE")
    _verbosity(c)

    e = sub.add_parser("eval", help="run kit on many models and write reports")
    e.add_argument("source", metavar="DIR_OR_MANIFEST")
    e.add_argument("-o", "--out", metavar="REPORT_DIR", default="reports/eval")
    e.add_argument("--jobs", type=int, default=2, metavar="N")
    e.add_argument("--timeout-s", type=_positive, default=300.0, metavar="S",
                   help="time limit per model")
    e.add_argument("--limit", type=int, default=None, metavar="N", help="only the first N models")
    _verbosity(e)
    return parser


def _verbosity(p):
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("-v", "--verbose", action="store_true", help="debug log and tracebacks")


def _options(args):
    from .pipeline import AnalysisOptions

    res = args.resolution
    if res is not None and not (24 <= res <= 600):
        raise UsageError(f"--resolution {res}: use a value from 24 to 600")
    return AnalysisOptions(
        furniture_type=args.furniture_type, units=args.units, scale=args.scale,
        height_mm=args.height_mm, size_mm=args.size_mm, up=args.up, front=args.front,
        use_groups=args.use_groups, resolution=res,
    )


def default_out(model: str, command: str) -> Path:
    stem = Path(model).stem or "model"
    from .outdir import safe_name
    return Path("out") / safe_name(stem, "model")


def cmd_inspect(args) -> int:
    from .outdir import OutDir, check_target
    from .pipeline import Timer, analyse, inspect_payload

    out = Path(args.out) if args.out else default_out(args.model, "inspect")
    check_target(out, [args.model])
    options = _options(args)
    if args.config:
        from dataclasses import replace

        from .config import load_config
        lim = load_config(args.config).limits
        options = replace(options, max_faces=int(lim.get("max_faces", options.max_faces)),
                          max_voxels=int(lim.get("max_voxels", options.max_voxels)))
    timer = Timer()
    a = analyse(args.model, options, timer, structural=_HAVE_PARSE)
    with OutDir(out, [args.model]) as od:
        od.write_json("inspect.json", inspect_payload(a, timer))
        if not args.no_png:
            from .render import inspect_png
            od.write_bytes("inspect.png", inspect_png(a))
    _summary_line(a, out)
    return 0


def _summary_line(a, out):
    kinds = {}
    for p in a.primitives.items:
        kinds[p.kind] = kinds.get(p.kind, 0) + 1
    size = "x".join(f"{v:.0f}" for v in a.placed.extents_mm)
    msg = (f"{Path(a.mesh.path).name}: {size} mm ({a.placed.scale_source} scale), "
           f"{len(a.primitives.items)} primitives "
           f"({', '.join(f'{n} {k}' for k, n in sorted(kinds.items()))})")
    if a.parse is not None:
        msg += f"; parse: {a.parse.summary()}"
    log.info("%s -> %s", msg, out)


def cmd_kit(args) -> int:
    from .kit import run_kit
    return run_kit(args, _options(args))


def cmd_check_grammar(args) -> int:
    from .grammar import check_files
    return check_files(args.files)


def cmd_eval(args) -> int:
    from .evaluate import run_eval
    return run_eval(args)


def _setup_logging(args) -> None:
    import warnings
    if not getattr(args, "verbose", False):
        # numpy's overflow and invalid-value warnings about bad input are not for the user:
        # the clear one-line error that follows is
        warnings.simplefilter("ignore")
    level = logging.DEBUG if getattr(args, "verbose", False) else (
        logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(message)s"))
    root = logging.getLogger("flatpack")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    _setup_logging(args)
    commands = {"inspect": cmd_inspect, "kit": cmd_kit, "check-grammar": cmd_check_grammar,
                "eval": cmd_eval}
    try:
        return commands[args.command](args)
    except FlatpackError as exc:
        print(f"flatpack: {exc.message}", file=sys.stderr)
        if exc.details:
            print(exc.details, file=sys.stderr)
        if getattr(args, "verbose", False):
            import traceback
            traceback.print_exc()
        return exc.exit_code
    except KeyboardInterrupt:
        print("flatpack: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("flatpack: out of memory; try a smaller --resolution", file=sys.stderr)
        return 1
    except OSError as exc:  # the disk, not flatpack: a full disk, a read-only folder
        where = str(getattr(exc, "filename", "") or "")
        where = re.sub(r"/\.([^/]+)\.tmp-[^/]+", r"/\1", where)  # name OUT, not its temp
        print(f"flatpack: cannot write the output: {exc.strerror or exc}"
              + (f" ({where})" if where else ""), file=sys.stderr)
        if getattr(args, "verbose", False):
            import traceback
            traceback.print_exc()
        return 1
    except Exception as exc:  # a bug: still one clear line, traceback only with -v
        print(f"flatpack: internal error in {args.command}: {type(exc).__name__}: {exc} "
              "(run with -v for the traceback and report it)", file=sys.stderr)
        if getattr(args, "verbose", False):
            import traceback
            traceback.print_exc()
        return 1


if __name__ == "__main__":
    sys.exit(main())
