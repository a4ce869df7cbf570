"""`fgrn-warp list [robots|experiments|champions]`: every packaged robot, experiment and
champion, one line each: what a name given to `evolve`, `evaluate`, `replay` or `robot`
means."""

from __future__ import annotations

import json

KINDS = ("robots", "experiments", "champions")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "list", help="the packaged robots, experiments and champions, one line each (what each name means)"
    )
    p.add_argument("kinds", metavar="KIND", nargs="*", help=f"{', '.join(KINDS)} (default: all three)")
    p.set_defaults(run=cmd_list)


def robot_lines() -> list[str]:
    from fgrn_warp.robot.morphology import available_robots, load_robot

    lines = []
    for name in available_robots():
        robot = load_robot(name)
        lines.append(f"{name}: {robot.description or f'{len(robot.modules)} modules'}")
    return lines


def experiment_lines() -> list[str]:
    from fgrn_warp.config import RENAMED_EXPERIMENTS, available_experiments, load_experiment
    from fgrn_warp.sim.config import SimConfig

    old = {new: name for name, new in RENAMED_EXPERIMENTS.items()}
    lines = []
    for name in available_experiments():
        config = load_experiment(name)
        backend = SimConfig.from_dict(config.simulation, trial=config.trial).backend
        engine = "MuJoCo (auto: the device's)" if backend.value == "auto" else backend.value
        sensing = f"tilt {config.sensors.tilt}" + (", neighbours" if config.sensors.neighbours else "")
        line = (
            f"{name}: robot {config.robot} on {engine}, {sensing}, {config.runs} runs × {config.ga.generations} "
            f"generations"
        )
        robust = config.robust
        if robust.on:  # beyond the paper (docs/experiments.md, "Robust evaluation")
            line += (
                f", fitness the mean of {robust.trials} perturbed trials (yaw ±{robust.yaw_deg:g}°, friction "
                f"±{robust.friction:.0%}, servo gains ±{robust.servo_gains:.0%})"
            )
        lines.append(line + (f" (before 0.2.0: {old[name]})" if name in old else ""))
    return lines


def champion_lines() -> list[str]:
    """A champion is named by its robot (assets/champions/<robot>.json)."""
    from fgrn_warp.champions.record import champion_path
    from fgrn_warp.files import asset_names

    lines = []
    for name in asset_names("champions"):
        record = json.loads(champion_path(name).read_text())
        backend = (record.get("simulation") or {}).get("backend", "?")
        source = record.get("source") or {}
        lines.append(
            f"{name}: robot {record.get('robot')}, {record.get('cpu_velocity', float('nan')):.4f} m/s on the CPU "
            f"with {backend}, from the run folder {source.get('run_folder', '?')}"
        )
    return lines


LINES = {"robots": robot_lines, "experiments": experiment_lines, "champions": champion_lines}


def cmd_list(args) -> int:
    from fgrn_warp.errors import ConfigError

    unknown = [kind for kind in args.kinds if kind not in KINDS]
    if unknown:
        raise ConfigError(f"list {unknown[0]}: no such kind of packaged file; kinds: {', '.join(KINDS)}")
    for kind in args.kinds or KINDS:
        print(f"{kind}:")
        for line in LINES[kind]():
            print(f"  {line}")
    return 0
