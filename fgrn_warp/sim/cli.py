"""`python -m fgrn_warp evaluate GENOME --robot ROBOT …`: one trial of one genome."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from fgrn_warp.cli_arguments import add_backend, add_failure_time, add_fgrn_set, optional_bool, seconds_arg
from fgrn_warp.errors import ConfigError

COMMAND_NAMES = {1: "R", -1: "L", 0: "."}


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("evaluate", help="run one trial of a genome on a robot; print velocity and gait")
    p.add_argument(
        "genome",
        help="genome file (fgrn-genome/1, or a best.json / champion file), or a packaged champion's name "
        "(e.g. two_wheeler)",
    )
    p.add_argument(
        "--robot",
        help="a packaged robot (e.g. quadruped) or the path of a robot .yaml file (default: the robot a champion "
        "or best.json names; a bare genome file needs it)",
    )
    p.add_argument("--failed", nargs="+", default=[], metavar="MODULE", help="modules that fail (docs/atron.md §6)")
    add_failure_time(p)
    p.add_argument("--device", default=None, help="Warp device: cpu or cuda (default: cuda if present)")
    p.add_argument("--seconds", type=seconds_arg, default=50.0, help="trial length after settling (default 50)")
    p.add_argument(
        "--tilt",
        action=optional_bool(),
        default=None,
        help="give the cells the tilt input (default: the genome file's record, else the sensors.tilt of the "
        "robot's packaged experiment: on for crawlers)",
    )
    p.add_argument(
        "--trace",
        metavar="FILE.npz",
        help="save commands, outputs, the cells' inputs (sensors included), COM and hinge angles per decision",
    )
    p.add_argument("--json", action="store_true", help="print {velocity, valid, commands, backend} as JSON")
    add_backend(p, "the simulation a champion or best.json records, else the device's default")
    add_fgrn_set(p)
    p.set_defaults(run=cmd_evaluate)


def cmd_evaluate(args) -> int:
    from fgrn_warp.cli_arguments import fgrn_options, recorded_options
    from fgrn_warp.config import packaged_sensors
    from fgrn_warp.engines import engine_words, on_backend, record_simulation
    from fgrn_warp.fgrn.genome import genome_path, load_genome_record
    from fgrn_warp.sim.episode import EpisodeEvaluator
    from fgrn_warp.sim.trial import lasting_section

    path = genome_path(args.genome)
    genome, record = load_genome_record(path)
    robot = genome_robot(args.robot, record, path)
    recorded = record_simulation(record, path) if own_robot(robot, record) else None
    options = fgrn_options(args.fgrn_set, recorded_options(record, args.genome))
    if args.failed_at_s is not None and not args.failed:
        raise ConfigError("--failed-at-s needs --failed MODULE…: the modules that fail at that time")
    trace = Path(args.trace) if args.trace else None
    if trace and not trace.parent.is_dir():
        raise ConfigError(f"--trace {trace}: folder {trace.parent} does not exist")
    tilt, sensors = args.tilt, None
    if tilt is None and record and "tilt_input" in record:  # a champion's or best.json's: what it evolved with
        tilt = bool(record["tilt_input"])
        sensors = record.get("sensors") if isinstance(record.get("sensors"), dict) else None
    elif tilt is None:
        packaged = packaged_sensors(robot)
        tilt, sensors = packaged.tilt_input, packaged.to_dict()
    evaluator = EpisodeEvaluator(
        robot,
        sim=on_backend(recorded, args.backend) or None,
        trial=lasting_section(args.seconds),
        device=args.device,
        tilt_input=bool(tilt),
        sensors=sensors,
        failed_modules=args.failed,
        options=options,
        failure_at_s=args.failed_at_s,
    )
    result = evaluator.run([genome])
    robust = record.get("robust") if isinstance(record, dict) and isinstance(record.get("robust"), dict) else None
    if robust is not None:  # its recorded velocity is another measure than this trial's
        print(
            f"note: {path} was evolved for the mean of {robust.get('trials')} perturbed trials (robust, "
            "docs/experiments.md); this is one unperturbed trial, so its velocity is not the recorded one",
            file=sys.stderr,
        )
    names = evaluator.morph.module_names
    commands = {name: result.commands[0, :, m].tolist() for m, name in enumerate(names)}
    if trace:
        np.savez_compressed(
            trace,
            modules=np.array(names),
            commands=result.commands[0],
            outputs=result.outputs[0],
            inputs=result.inputs[0],  # (decisions, modules, inputs): what each cell sensed, docs/model.md §6
            input_names=np.array(evaluator.sensing.input_names()),
            com=result.com[0],
            hinge=result.hinge[0],
            velocity=result.velocity[0],
            valid=result.valid[0],
            control_period=evaluator.trial.control_period_s,
        )
    if args.json:
        print(
            json.dumps(
                {
                    "velocity": float(result.velocity[0]),
                    "valid": bool(result.valid[0]),
                    "commands": commands,
                    "fgrn": options.to_dict(),
                    "backend": evaluator.backend,
                }
            )
        )
        return 0
    print(
        f"robot {evaluator.morph.spec.name}, {len(genome)} genes, device {evaluator.device_name}, "
        f"{engine_words(evaluator.backend, evaluator.backend_name, args.backend, recorded)}, "
        f"FGRN rules: {options.describe()}"
        + (f", failed: {', '.join(args.failed)}" if args.failed else "")
        + (f" at {args.failed_at_s:g} s" if args.failed_at_s is not None else "")
    )
    width = max(len(n) for n in names)
    print(f"{'decision':>{width}}  " + "".join(str(d % 10) for d in range(result.commands.shape[1])))
    for name, row in commands.items():
        print(f"{name:>{width}}  " + "".join(COMMAND_NAMES[c] for c in row))
    print("(R = rotate right, L = rotate left, . = stop)")
    if not result.valid[0]:
        print(f"invalid: {result.reasons[0]}")
    print(f"velocity: {result.velocity[0]:.6f} m/s")
    if trace:
        print(f"wrote {trace}")
    return 0


def genome_robot(robot: str | None, record: dict | None, path) -> str:
    """The robot to run a genome on: `--robot`, else the one its champion or best.json
    record names; a bare genome file needs `--robot`."""
    named = record.get("robot") if isinstance(record, dict) and isinstance(record.get("robot"), str) else None
    if robot is None and named is None:
        raise ConfigError(
            f"{path}: a bare genome file names no robot; give --robot ROBOT (a packaged robot or the path of a "
            "robot .yaml file)"
        )
    return robot or named


def own_robot(robot: str, record: dict | None) -> bool:
    """Whether `robot` is the one `record` was measured on (its simulation then applies, as in `replay`)."""
    named = record.get("robot") if isinstance(record, dict) else None
    return isinstance(named, str) and Path(robot).stem == Path(named).stem
