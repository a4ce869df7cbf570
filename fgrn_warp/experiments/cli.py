"""The `ablate`, `robustness`, `sensor-map` and `failure` commands (docs/experiments.md,
docs/runs.md). `add_parser(subparsers)` registers them (`fgrn_warp.cli` lists this module
in `COMMANDS`); bad input rises as an `FgrnError` naming the folder, module or option (`fgrn_warp.cli.main`: exit 2)."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from fgrn_warp.cli_arguments import (
    add_backend,
    add_fgrn_set,
    add_workers,
    failure_time_arg,
    fgrn_options,
    generation_arg,
)
from fgrn_warp.engines import folder_engine, on_backend
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.folders import check_out_folder, check_writable, hold


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "ablate", help="velocity of each run's best crawler with each module frozen in turn; shoulders or arms"
    )
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="crawler run folders")
    p.add_argument(
        "--modules", nargs="+", metavar="MODULE", help="modules to freeze (default: all; shoulders and arms always)"
    )
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0 (default: each folder's config)")
    p.add_argument("--out", metavar="DIR", help="also write DIR/ablation.json")
    p.add_argument("--json", action="store_true", help="print the ablation as JSON instead of a table")
    add_fgrn_set(p, "every trial (default: the rules each folder evolved under)")
    add_workers(p)
    add_backend(p, "each run folder's")
    p.set_defaults(run=cmd_ablate)

    p = subparsers.add_parser(
        "robustness",
        help="each run's best with each module failed in the middle of the trial, against intact: a table and a "
        "heat map in RUN_DIR/report/",
    )
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders (any robot)")
    p.add_argument(
        "--at-s",
        type=failure_time_arg,
        default=None,
        metavar="T",
        help="the module fails T s after the first decision (default 25)",
    )
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0 (default: each folder's config)")
    add_workers(p)
    add_backend(p, "each run folder's")
    p.set_defaults(run=cmd_robustness)

    p = subparsers.add_parser(
        "sensor-map",
        help="how well each run's best output follows each tilt input, linearly, from a recorded trace: a table in "
        "RUN_DIR/report/",
    )
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders with sensors.tilt: every_step")
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0 (default: each folder's config)")
    p.set_defaults(run=cmd_sensor_map)

    p = subparsers.add_parser(
        "failure", help="Experiment 2 (Table 3, Fig. 7): an arm fails; continue evolution and evolve from scratch"
    )
    p.add_argument(
        "run_dirs", metavar="CRAWLER_RUN_DIR", nargs="+", help="the finished crawler run folders of Experiment 1"
    )
    p.add_argument(
        "--out",
        default="runs",
        help="folder that receives experiment2-<digest>/ (default: runs/ in the current directory)",
    )
    p.add_argument(
        "--generations",
        type=int,
        default=31,
        help="generations of the continuation, generation 0 included (default 31 = 30 more)",
    )
    p.add_argument(
        "--runs", type=int, default=10, help="runs evolved from scratch with the arm failed (default 10; 0: none)"
    )
    p.add_argument("--seed", type=int, help="seed of the runs from scratch (default: the first folder's seed + 1)")
    p.add_argument(
        "--arm", metavar="MODULE", help="fail this arm everywhere (default: each selected run's more important arm)"
    )
    p.add_argument(
        "--select",
        choices=("arm-users", "all"),
        default="arm-users",
        help="runs to continue with their arm failed: the paper's (mainly arms, above the average; default) or all",
    )
    p.add_argument("--device", help="Warp device for every evaluation and child run")
    p.add_argument(
        "--stop-after",
        type=generation_arg,
        metavar="GEN",
        help="stop each child run after generation GEN (the same command continues)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    add_workers(p)
    p.set_defaults(run=cmd_failure)


def _with_workers(args, evaluator_for, made: list | None = None):
    """`evaluator_for` (default: the episode evaluator of a config) over --workers; the
    evaluators it makes are appended to `made`, for the command to close."""
    if evaluator_for is not None or getattr(args, "workers", None) is None:
        return evaluator_for
    from fgrn_warp.evaluators import make_evaluator

    def build(config):
        evaluator = make_evaluator(config, args.workers)
        if made is not None:
            made.append(evaluator)
        return evaluator

    return build


def cmd_ablate(args, evaluator_for=None) -> int:
    from fgrn_warp.experiments.ablation import ablate, ablation_record, read_best_controllers

    made = []
    evaluator_for = _with_workers(args, evaluator_for, made)
    sources = [read_best_controllers(folder) for folder in args.run_dirs]
    for source in sources:  # --set fgrn.KEY=VALUE on each folder's own rules, --backend on its simulation
        simulation = on_backend(source.config.simulation, args.backend)
        source.config = replace(
            source.config, fgrn=fgrn_options(args.fgrn_set, source.config.fgrn), simulation=simulation
        )
    out = None if args.out is None else Path(args.out)
    if out is not None:
        check_out_folder(out)
    try:
        ablations = ablate(sources, args.modules, args.device, evaluator_for)
    finally:
        from fgrn_warp.evaluators import close_evaluators

        close_evaluators(made)
    record = ablation_record(ablations, args.device)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        rf.atomic_write_json(out / "ablation.json", record)
    if args.json:
        print(json.dumps(record, indent=1))
    else:
        for source in sources:
            config = source.config
            engine = folder_engine(config.simulation, config.trial, args.device or config.device, args.backend)
            print(f"{source.folder}: {engine}")
        print_ablation(ablations)
        if out is not None:
            print(f"wrote {out / 'ablation.json'}")
    return 0


def cmd_robustness(args) -> int:
    from fgrn_warp.experiments.robustness import DEFAULT_AT_S, check_folder, measure_robustness
    from fgrn_warp.report.robustness import write_robustness

    at_s = DEFAULT_AT_S if args.at_s is None else args.at_s
    configs = [check_folder(folder, at_s)[0] for folder in args.run_dirs]  # every folder before any simulation
    with hold(*args.run_dirs):
        for folder in args.run_dirs:  # every folder found writable before any simulation
            check_writable(folder)
        for folder, config in zip(args.run_dirs, configs):
            simulation = on_backend(config.simulation, args.backend)
            print(f"{folder}: {folder_engine(simulation, config.trial, args.device or config.device, args.backend)}")
            record = measure_robustness(folder, at_s, args.device, args.workers, args.backend)
            path = write_robustness(record, folder)
            print(path.read_text())
            print(f"wrote {path}, {path.with_suffix('.png').name} and {path.with_suffix('.json').name}")
    return 0


def cmd_sensor_map(args) -> int:
    from fgrn_warp.experiments.sensor_map import check_folder, measure_sensor_map
    from fgrn_warp.report.sensor_map import write_sensor_map

    with hold(*args.run_dirs):
        for folder in args.run_dirs:  # every folder checked, and found writable, before any simulation
            check_folder(folder)
            check_writable(folder)
        for folder in args.run_dirs:
            path = write_sensor_map(measure_sensor_map(folder, args.device), folder)
            print(path.read_text())
            print(f"wrote {path} and {path.with_suffix('.json').name}")
    return 0


def print_ablation(ablations) -> None:
    from rich.console import Console
    from rich.table import Table

    modules = list(dict.fromkeys(name for a in ablations for name in a.frozen))
    table = Table(title="velocity (m/s) with each module frozen in turn")
    for column in [
        "folder",
        "run",
        "best.json",
        "intact",
        *modules,
        "shoulder loss",
        "arm loss",
        "classification",
        "more important arm",
    ]:
        table.add_column(column, justify="left" if column in ("folder", "classification") else "right", overflow="fold")
    for a in ablations:
        c = a.classification
        frozen = [f"{a.frozen[n]:.4f}" + ("*" if n in a.invalid else "") if n in a.frozen else "–" for n in modules]
        table.add_row(
            Path(a.folder).name,
            str(a.run),
            f"{a.recorded:.4f}",
            f"{a.intact:.4f}",
            *frozen,
            f"{c.shoulder_loss:.4f}",
            f"{c.arm_loss:.4f}",
            c.label,
            c.important_arm,
        )
    Console(width=max(160, Console().width)).print(table)
    print(
        "loss = max(0, intact − frozen); classification by the mean loss of the shoulders vs the arms (* = invalid "
        "trial, velocity 0)"
    )


def cmd_failure(args, evaluator_for=None) -> int:
    from fgrn_warp.evo.listeners import Checkpointer
    from fgrn_warp.experiments.failure import run_failure, settings_for
    from fgrn_warp.experiments.record import read_state
    from fgrn_warp.report.run_report import RunReport
    from fgrn_warp.report.tables import format_table3

    made = []
    evaluator_for = _with_workers(args, evaluator_for, made)
    progress = None
    if not args.quiet:
        from fgrn_warp.evo.progress import EvolutionProgress

        progress = EvolutionProgress
    settings = settings_for(args.run_dirs, args.generations, args.runs, args.seed, args.arm, args.select)
    check_out_folder(args.out)
    try:
        folder = run_failure(
            settings,
            args.out,
            args.device,
            args.stop_after,
            evaluator_for,
            progress=progress,
            argv=sys.argv,
            listeners=[Checkpointer(), RunReport()],
        )
    except KeyboardInterrupt:
        print("interrupted; run the same command again to continue", file=sys.stderr)
        return 130
    finally:
        from fgrn_warp.evaluators import close_evaluators

        close_evaluators(made)
    state = read_state(folder)
    if state["complete"]:
        print(format_table3(state["table3"]))
        print(f"done: {folder / 'experiment2.json'}; report with: python -m fgrn_warp report {folder}")
    return 0
