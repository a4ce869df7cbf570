"""Command line: `python -m fgrn_warp <command> …` (see `--help`)."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading

from fgrn_warp.errors import FgrnError
from fgrn_warp.fgrn.genome import load_genome_record
from fgrn_warp.fgrn.options import FgrnOptions, FgrnOptionsError, options_of_record


class UsageError(FgrnError):
    """Bad command-line input, reported as `error: …` with exit status 2."""


def _inputs(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--inputs must be comma-separated numbers, got {text!r}") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"--inputs needs at least one value, each in [0, 1]; got {text!r}")
    return values


def _argument_type(name: str, parse, accept, expected: str):
    """An argparse type: `parse` the text (int or float), refused unless `accept`s it,
    with "expected <expected>, got '<text>'"."""

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            value = None
        if value is None or not accept(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    convert.__name__ = name
    return convert


_positive = _argument_type("_positive", int, lambda v: v > 0, "a positive integer")
finite_arg = _argument_type("finite_arg", float, math.isfinite, "a finite number")
seconds_arg = _argument_type("seconds_arg", float, lambda v: math.isfinite(v) and v > 0, "a positive number of seconds")
generation_arg = _argument_type("generation_arg", int, lambda v: v >= 0, "a generation number ≥ 0")


def add_fgrn_set(p, what: str = "the cells") -> None:
    """`--set fgrn.KEY=VALUE` on a command that runs FGRN cells (docs/model.md, Options)."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="fgrn.KEY=VALUE",
        dest="fgrn_set",
        help=f"an FGRN rule for {what}: fgrn.behavioural_ct_check=true|false, fgrn.command_threshold=θ "
        "(repeatable; default: the rules the genome file was evolved under, else the project's)",
    )


def fgrn_options(sets, base: FgrnOptions | None = None) -> FgrnOptions:
    """`base` (default: the project's rules) with `--set fgrn.KEY=VALUE` applied; a key
    outside `fgrn.` or a bad value is a UsageError naming it."""
    from fgrn_warp.config import apply_override

    data = {"fgrn": (base or FgrnOptions()).to_dict()}
    for item in sets:
        if not item.startswith("fgrn."):
            raise UsageError(
                f"--set {item}: this command takes only FGRN rules, fgrn.KEY=VALUE "
                "(fgrn.behavioural_ct_check, fgrn.command_threshold)"
            )
        apply_override(data, item, "--set")
    return FgrnOptions.from_dict(data["fgrn"], source=f"--set {' '.join(sets)}" if sets else "fgrn")


def recorded_options(record: dict | None) -> FgrnOptions | None:
    """The rules a champion or best-of-run record was evolved under (the first rules for
    one written before the options existed); None for a bare genome."""
    if record is None:
        return None
    try:
        return options_of_record(record.get("fgrn"))
    except FgrnOptionsError as exc:
        raise UsageError(f"the genome file's record: {exc}") from None


def cmd_trace(args) -> int:
    genome, record = load_genome_record(args.genome)
    options = fgrn_options(args.fgrn_set, recorded_options(record))
    if args.reference:
        from fgrn_warp.fgrn.trace import trace_reference

        ticks = trace_reference(genome, args.inputs, args.ticks, options)
        device = "numpy reference"
    else:
        from fgrn_warp.devices import init_warp
        from fgrn_warp.fgrn.trace import trace_cells

        device = init_warp(args.device)
        ticks = trace_cells([genome], [args.inputs], args.ticks, device, options)[0]
    if args.json:
        print(json.dumps({"fgrn": options.to_dict(), "ticks": ticks}))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.genome} on {device}, inputs {args.inputs}; {options.describe()}")
    for col in ("tick", "output", "command", "regulatory"):
        table.add_column(col, justify="right" if col != "regulatory" else "left")
    names = {1: "right", -1: "left", 0: "stop"}
    for k, t in enumerate(ticks, 1):
        table.add_row(str(k), f"{t['output']:.4f}", names[t["command"]], " ".join(f"{c:.3f}" for c in t["regulatory"]))
    Console().print(table)
    return 0


def cmd_raster(args) -> int:
    from fgrn_warp.fgrn.reference import ITERATIONS, SIDE, rasterise

    pixels = rasterise((args.x, args.y, args.z)).reshape(SIDE, SIDE)
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        try:
            plt.imsave(args.png, pixels, cmap="gray", vmin=0, vmax=ITERATIONS, origin="lower")
        except (OSError, ValueError) as exc:
            raise UsageError(f"--png {args.png}: cannot write image ({exc})") from None
        print(f"wrote {args.png}")
        return 0
    for row in pixels:
        print(" ".join(f"{v:3d}" for v in row))
    return 0


# The stack a result depends on, as `--version` names it: (name, distribution).
VERSION_STACK = (
    ("fgrn_warp", "fgrn_warp"),
    ("Warp", "warp-lang"),
    ("Newton", "newton"),
    ("MuJoCo", "mujoco"),
    ("MuJoCo-Warp", "mujoco-warp"),
)


def version_text() -> str:
    """`fgrn_warp 0.1.0, Warp 1.19.0, …`: the versions the manifest of a run records (one source)."""
    from fgrn_warp.evo.run_folder import package_versions

    versions = package_versions()
    return ", ".join(f"{name} {versions[dist] or 'not installed'}" for name, dist in VERSION_STACK)


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, help=None):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m fgrn_warp", description="Fractal gene regulatory networks for ATRON modular robots."
    )
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="print the versions of fgrn_warp, Warp, Newton, MuJoCo and MuJoCo-Warp (as a run's manifest records them)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("trace", help="run one cell of a genome and print every tick")
    p.add_argument(
        "genome", help="genome file (fgrn-genome/1, JSON or YAML; a champion file), or a packaged champion's name"
    )
    p.add_argument("--inputs", type=_inputs, required=True, help="comma-separated inputs in [0, 1], e.g. 1,0,1")
    p.add_argument("--ticks", type=_positive, default=10, help="developmental cycles to run (default 10)")
    p.add_argument("--device", default=None, help="Warp device: cpu or cuda (default: cuda if present)")
    p.add_argument("--reference", action="store_true", help="use the NumPy reference instead of the kernels")
    p.add_argument("--json", action="store_true", help="print the trace as JSON")
    add_fgrn_set(p, "the cell")
    p.set_defaults(run=cmd_trace)

    p = sub.add_parser("raster", help="print a fractal protein's 15x15 pixels or save them as an image")
    p.add_argument("x", type=finite_arg)
    p.add_argument("y", type=finite_arg)
    p.add_argument("z", type=finite_arg, help="window side (negative mirrors the window)")
    p.add_argument("--png", metavar="FILE", help="save the raster as a PNG instead of printing it")
    p.set_defaults(run=cmd_raster)

    for module in _EXTENSIONS:
        try:
            ext = __import__(module, fromlist=["add_parser"])
        except ImportError as exc:
            if exc.name != module:
                raise
            continue
        ext.add_parser(sub)
    return parser


# Commands of the other packages, each registering its own sub-parsers.
_EXTENSIONS = (
    "fgrn_warp.robot.cli",
    "fgrn_warp.sim.cli",
    "fgrn_warp.evo.cli",
    "fgrn_warp.replay.cli",
    "fgrn_warp.experiments.cli",
    "fgrn_warp.champions_cli",
)


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from fgrn_warp.workers import WorkerError

    # SIGTERM (a cluster scheduler's stop, `timeout`, `kill`) ends a command as Ctrl-C does:
    # a run stops with its last checkpoint whole and says how to resume.
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        return args.run(args)
    except FgrnError as exc:  # the one place a user error becomes exit status 2
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except WorkerError as exc:  # a worker process died or raised: not the input's fault
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
