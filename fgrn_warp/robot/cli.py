"""`robot` commands: `robot show ROBOT` and `robot drive ROBOT --commands …`.

`add_parser(subparsers)` registers them on the main command line (fgrn_warp/cli.py).
ROBOT is a name in assets/robots or a path to a robot YAML file (docs/robots.md).
"""

from __future__ import annotations

import argparse
import math
import sys

from fgrn_warp.robot.morphology import RobotError, analyse, describe, load_robot

COMMAND_WORDS = {"right": 1, "left": -1, "stop": 0, "+1": 1, "1": 1, "-1": -1, "0": 0}


def parse_commands(text: str, module_names: list[str]) -> list[int]:
    """'wheel1=left,wheel2=right' -> one command per module (unlisted modules stop).

    Raises RobotError naming the module or word that is wrong.
    """
    commands = [0] * len(module_names)
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        name, sep, word = item.partition("=")
        if not sep:
            raise RobotError(f"--commands: '{item}' must look like MODULE=left|right|stop")
        if name not in module_names:
            raise RobotError(f"--commands: no module named {name!r}; modules: {', '.join(module_names)}")
        if word.strip().lower() not in COMMAND_WORDS:
            raise RobotError(f"--commands: module {name!r}: unknown command {word!r}; use left, right or stop")
        commands[module_names.index(name)] = COMMAND_WORDS[word.strip().lower()]
    return commands


def cmd_show(args) -> int:
    try:
        morph = analyse(load_robot(args.robot))
    except RobotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(describe(morph, tilt=args.tilt))
    return 0


def _usd_viewer(path: str, fps: int):
    try:
        import pxr  # noqa: F401  (usd-core)
    except ImportError:
        return None
    import newton.viewer

    return newton.viewer.ViewerUSD(path, fps=fps, up_axis="Z", num_frames=None)


def cmd_drive(args) -> int:
    try:
        morph = analyse(load_robot(args.robot))
        commands = parse_commands(args.commands, morph.module_names)
    except RobotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.seconds <= 0:
        print("error: --seconds must be positive", file=sys.stderr)
        return 2
    viewer = None
    if args.usd:
        viewer = _usd_viewer(args.usd, fps=30)
        if viewer is None:
            print("error: --usd needs usd-core: pip install usd-core (or pip install -e .[usd])", file=sys.stderr)
            return 2

    import numpy as np

    from fgrn_warp.devices import init_warp
    from fgrn_warp.errors import FgrnError
    from fgrn_warp.sim.config import SimConfig, read_yaml, stated_timing
    from fgrn_warp.sim.physics import INVALID_REASONS, RobotWorlds
    from fgrn_warp.sim.trial import Trial

    try:
        device = init_warp(args.device)
        data = read_yaml(args.sim_config) if args.sim_config else {}
        cfg = SimConfig.from_dict(data, source=str(args.sim_config))
        # The settling and the period a --sim-config states (old names), else the paper's.
        trial = Trial.lasting(args.seconds, **stated_timing(data))
    except FgrnError as exc:  # no device, a bad --sim-config
        print(f"error: {exc}", file=sys.stderr)
        return 2
    import warnings

    warnings.filterwarnings("ignore", module="newton")  # solver set-up notes, not errors
    rw = RobotWorlds(morph, 1, cfg, trial, device=device)
    dt = rw.dt

    sim_time = 0.0
    frame_steps = max(1, round(1.0 / 30 / dt))

    def run(n_steps: int, first_apply: bool):
        """Run n_steps (applying the commands first when a period starts), logging frames."""
        nonlocal sim_time
        if viewer is None:
            if first_apply:
                rw.step_control_period(n_steps)
            else:
                rw.run_steps(n_steps)
            sim_time += n_steps * dt
            return
        done = 0
        while done < n_steps:
            k = min(frame_steps, n_steps - done)
            if first_apply and done == 0:
                rw.step_control_period(k)
            else:
                rw.run_steps(k)
            done += k
            sim_time += k * dt
            viewer.begin_frame(sim_time)
            viewer.log_state(rw.state_0)
            viewer.end_frame()

    if viewer is not None:
        viewer.set_model(rw.model)
        viewer.begin_frame(0.0)
        viewer.log_state(rw.state_0)
        viewer.end_frame()
    run(rw.steps.settle, first_apply=False)
    start = rw.com().numpy()[0].copy()
    rw.set_commands(np.array(commands))
    total = max(1, round(args.seconds / dt))
    steps_left = total
    while steps_left > 0:
        n = min(rw.steps.period, steps_left)
        run(n, first_apply=True)
        steps_left -= n
    end = rw.com().numpy()[0]
    drive_time = total * dt
    if viewer is not None:
        viewer.close()
    names = {1: "right", -1: "left", 0: "stop"}
    print(f"robot {morph.spec.name} on {device} ({rw.backend}), dt {dt * 1000:g} ms")
    print("commands: " + ", ".join(f"{n}={names[c]}" for n, c in zip(morph.module_names, commands)))
    print(
        f"drove {drive_time:g} s after settling {trial.settle_s:g} s; COM moved "
        f"({end[0] - start[0]:+.4f}, {end[1] - start[1]:+.4f}) m"
    )
    hinge = rw.hinge_angles.numpy()[0]
    print("hinge angles (deg): " + ", ".join(f"{n}={math.degrees(a):.0f}" for n, a in zip(morph.module_names, hinge)))
    reason = int(rw.invalid.numpy()[0])
    if reason:
        print(f"invalid: {INVALID_REASONS[reason]}")
    if viewer is not None:
        print(f"usd: {args.usd}")
    velocity = float(np.linalg.norm((end - start)[:2]) / drive_time)
    print(f"velocity: {velocity:.5f} m/s")
    return 0 if reason == 0 else 1


def add_parser(subparsers) -> None:
    """Register `robot show` and `robot drive` on an argparse sub-parsers object."""
    robot = subparsers.add_parser("robot", help="ATRON robots: show a morphology, drive it in Newton")
    sub = robot.add_subparsers(dest="robot_command", required=True, metavar="ROBOT_COMMAND")

    p = sub.add_parser("show", help="modules, connections, rigid groups and FGRN input features")
    p.add_argument("robot", help="robot name in assets/robots (e.g. quadruped) or a path to a .yaml")
    p.add_argument("--tilt", action="store_true", help="show the 10-input vector (with the tilt input 9)")
    p.set_defaults(run=cmd_show)

    p = sub.add_parser("drive", help="settle 1 s, then drive with fixed commands and print the velocity")
    p.add_argument("robot", help="robot name in assets/robots or a path to a .yaml")
    p.add_argument(
        "--commands",
        required=True,
        help="MODULE=left|right|stop,... re-issued every control period; unlisted modules stop",
    )
    p.add_argument("--seconds", type=float, default=10.0, help="driving time in seconds (default 10)")
    p.add_argument("--usd", metavar="FILE", help="record the run to a USD file (needs usd-core)")
    p.add_argument("--device", default=None, help="Warp device: cpu or cuda (default: cuda if present)")
    p.add_argument("--sim-config", metavar="YAML", help="simulation settings (fields of SimConfig)")
    p.set_defaults(run=cmd_drive)


def main(argv=None) -> int:
    """Stand-alone entry for testing: `python -m fgrn_warp.robot.cli robot show quadruped`."""
    parser = argparse.ArgumentParser(prog="python -m fgrn_warp.robot.cli")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    raise SystemExit(main())
