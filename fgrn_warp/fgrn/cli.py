"""The FGRN's own commands: `trace GENOME --inputs …` (one cell, every tick) and
`raster X Y Z` (a fractal protein's pixels). `add_parser(subparsers)` registers them
on the main command line (`fgrn_warp.cli`)."""

from __future__ import annotations

import argparse
import json

from fgrn_warp.cli_arguments import add_fgrn_set, fgrn_options, finite_arg, positive_arg, recorded_options
from fgrn_warp.errors import ConfigError
from fgrn_warp.fgrn.genome import load_genome_record
from fgrn_warp.fields import shown


def _inputs(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--inputs must be comma-separated numbers, got {text!r}") from None
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"--inputs needs at least one value, each in [0, 1]; got {shown(text)}")
    return values


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("trace", help="run one cell of a genome and print every tick")
    p.add_argument(
        "genome", help="genome file (fgrn-genome/1, JSON or YAML; a champion file), or a packaged champion's name"
    )
    p.add_argument("--inputs", type=_inputs, required=True, help="comma-separated inputs in [0, 1], e.g. 1,0,1")
    p.add_argument("--ticks", type=positive_arg, default=10, help="developmental cycles to run (default 10)")
    p.add_argument("--device", default=None, help="Warp device: cpu or cuda (default: cuda if present)")
    p.add_argument("--reference", action="store_true", help="use the NumPy reference instead of the kernels")
    p.add_argument("--json", action="store_true", help="print the trace as JSON")
    add_fgrn_set(p, "the cell")
    p.set_defaults(run=cmd_trace)

    p = subparsers.add_parser("raster", help="print a fractal protein's 15x15 pixels or save them as an image")
    p.add_argument("x", type=finite_arg)
    p.add_argument("y", type=finite_arg)
    p.add_argument("z", type=finite_arg, help="window side (negative mirrors the window)")
    p.add_argument("--png", metavar="FILE", help="save the raster as a PNG instead of printing it")
    p.set_defaults(run=cmd_raster)


def cmd_trace(args) -> int:
    genome, record = load_genome_record(args.genome)
    options = fgrn_options(args.fgrn_set, recorded_options(record, args.genome))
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
            raise ConfigError(f"--png {args.png}: cannot write image ({exc})") from exc
        print(f"wrote {args.png}")
        return 0
    for row in pixels:
        print(" ".join(f"{v:3d}" for v in row))
    return 0
