"""`robot` commands: `robot show ROBOT` and `robot drive ROBOT --commands …`.

`add_parser(subparsers)` registers them on the main command line (fgrn_warp/cli.py).
ROBOT is the name of a packaged robot (assets/robots) or the path of a robot YAML file
(docs/robots.md).
"""

from __future__ import annotations

import dataclasses
import math

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot.morphology import analyse, available_robots, describe, load_robot
from fgrn_warp.sim.trial import TrialSteps

COMMAND_WORDS = {"right": 1, "left": -1, "stop": 0, "+1": 1, "1": 1, "-1": -1, "0": 0}


def parse_commands(text: str, module_names: list[str]) -> list[int]:
    """'wheel1=left,wheel2=right' -> one command per module (unlisted modules stop).

    Raises ConfigError naming the module or word that is wrong.
    """
    commands = [0] * len(module_names)
    given = set()
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        name, sep, word = item.partition("=")
        if not sep:
            raise ConfigError(f"--commands: '{item}' must look like MODULE=left|right|stop")
        if name not in module_names:
            raise ConfigError(f"--commands: no module named {name!r}; modules: {', '.join(module_names)}")
        if name in given:
            raise ConfigError(f"--commands: module {name!r} is given twice")
        given.add(name)
        if word.strip().lower() not in COMMAND_WORDS:
            raise ConfigError(f"--commands: module {name!r}: unknown command {word!r}; use left, right or stop")
        commands[module_names.index(name)] = COMMAND_WORDS[word.strip().lower()]
    return commands


def cmd_show(args) -> int:
    morph = analyse(load_robot(args.robot))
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

    morph = analyse(load_robot(args.robot))
    commands = parse_commands(args.commands, morph.module_names)
    import numpy as np

    failed = np.zeros(morph.n_modules, bool)
    for name in args.failed:
        if failed[morph.module_index(name)]:
            raise ConfigError(f"--failed: module {name!r} is named twice")
        failed[morph.module_index(name)] = True
    if args.failed_at_s is not None and not args.failed:
        raise ConfigError("--failed-at-s needs --failed MODULE…: the modules that fail at that time")
    if args.failed_at_s is not None and not args.failed_at_s < args.seconds:
        raise ConfigError(
            f"--failed-at-s {args.failed_at_s:g}: outside the drive, 0 ≤ T < --seconds ({args.seconds:g})"
        )

    from fgrn_warp.config import apply_override
    from fgrn_warp.devices import init_warp
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig, read_yaml, stated_timing
    from fgrn_warp.sim.physics import InvalidReason
    from fgrn_warp.sim.trial import Trial, run_trial

    device = init_warp(args.device)
    data = read_yaml(args.sim_config) if args.sim_config else {}
    sets = {"simulation": dict(data)}
    for item in args.sim_set:
        if not item.startswith("simulation."):
            raise ConfigError(f"--set {item}: robot drive takes only simulation settings, simulation.KEY=VALUE")
        apply_override(sets, item, "--set")
    source = " ".join([str(args.sim_config)] * bool(args.sim_config) + [f"--set {s}" for s in args.sim_set])
    cfg = SimConfig.from_dict(sets["simulation"], source=source or "simulation")
    # The settling and the period a --sim-config states (old names), else the paper's.
    trial = Trial.lasting(args.seconds, **stated_timing(data))
    viewer = None
    if args.usd:
        viewer = _usd_viewer(args.usd, fps=30)
        if viewer is None:
            raise ConfigError("--usd needs usd-core: pip install usd-core (or pip install -e .[usd])")
    import warnings

    warnings.filterwarnings("ignore", module="newton")  # solver set-up notes, not errors
    rw = robot_worlds(morph, 1, cfg, trial, device=device)
    steps = drive_steps(rw.steps, args.seconds)
    if args.failed_at_s is None:
        rw.set_failed(failed)
    else:  # docs/atron.md §6: they fail that many seconds after settling
        rw.set_failing(failed)
        rw.schedule_failure(steps.settle + round(args.failed_at_s / steps.dt))
    frame_steps = max(1, round(1.0 / 30 / steps.dt))
    sim_time = 0.0
    start = None

    def on_period(d: int):
        """After settling: the start position, and the commands of every period."""
        nonlocal start
        if d == 0:
            start = rw.com().numpy()[0].copy()
            rw.set_commands(np.array(commands))

    def logged_steps(n: int):
        """n physics steps, a USD frame every 1/30 s."""
        nonlocal sim_time
        done = 0
        while done < n:
            k = min(frame_steps, n - done)
            rw.run_steps(k)
            done += k
            sim_time += k * steps.dt
            viewer.begin_frame(sim_time)
            viewer.log_state(rw.state_0)
            viewer.end_frame()

    if viewer is not None:
        viewer.set_model(rw.model)
        viewer.begin_frame(0.0)
        viewer.log_state(rw.state_0)
        viewer.end_frame()
    run_trial(rw, steps, on_period=on_period, run_steps=None if viewer is None else logged_steps)
    end = rw.com().numpy()[0]
    drive_time = (steps.total - steps.settle) * steps.dt
    if viewer is not None:
        viewer.close()
    names = {1: "right", -1: "left", 0: "stop"}
    print(f"robot {morph.spec.name} on {device} ({rw.backend}), dt {steps.dt * 1000:g} ms")
    print("commands: " + ", ".join(f"{n}={names[c]}" for n, c in zip(morph.module_names, commands)))
    if args.failed:
        when = "from the start" if args.failed_at_s is None else f"at {args.failed_at_s:g} s"
        print(f"failed {when}: {', '.join(args.failed)}")
    print(
        f"drove {drive_time:g} s after settling {trial.settle_s:g} s; COM moved "
        f"({end[0] - start[0]:+.4f}, {end[1] - start[1]:+.4f}) m"
    )
    hinge = rw.hinge_angles.numpy()[0]
    print("hinge angles (deg): " + ", ".join(f"{n}={math.degrees(a):.0f}" for n, a in zip(morph.module_names, hinge)))
    reason = int(rw.invalid.numpy()[0])
    if reason:
        print(f"invalid: {InvalidReason(reason).description}")
    if viewer is not None:
        print(f"usd: {args.usd}")
    velocity = float(np.linalg.norm((end - start)[:2]) / drive_time)
    print(f"velocity: {velocity:.5f} m/s")
    return 0 if reason == 0 else 1


def drive_steps(trial_steps: TrialSteps, seconds: float) -> TrialSteps:
    """The drive's steps: the trial's settling and period, then `seconds` of driving
    rounded to whole physics steps, the last period what is left of them."""
    total = max(1, round(seconds / trial_steps.dt))
    decisions = -(-total // trial_steps.period)
    return dataclasses.replace(trial_steps, decisions=decisions, last=total - (decisions - 1) * trial_steps.period)


def add_parser(subparsers) -> None:
    """Register `robot show` and `robot drive` on an argparse sub-parsers object."""
    from fgrn_warp.cli_arguments import add_failure_time, seconds_arg

    robot_help = f"a packaged robot ({', '.join(available_robots())}) or the path of a robot .yaml file"

    robot = subparsers.add_parser("robot", help="ATRON robots: show a morphology, drive it in Newton")
    sub = robot.add_subparsers(dest="robot_command", required=True, metavar="ROBOT_COMMAND")

    p = sub.add_parser("show", help="modules, connections, rigid groups and FGRN input features")
    p.add_argument("robot", help=robot_help)
    p.add_argument("--tilt", action="store_true", help="show the 10-input vector (with the tilt input 9)")
    p.set_defaults(run=cmd_show)

    p = sub.add_parser("drive", help="settle 1 s, then drive with fixed commands and print the velocity")
    p.add_argument("robot", help=robot_help)
    p.add_argument(
        "--commands",
        required=True,
        help="MODULE=left|right|stop,... re-issued every control period; unlisted modules stop",
    )
    p.add_argument("--seconds", type=seconds_arg, default=10.0, help="driving time in seconds (default 10)")
    p.add_argument("--failed", nargs="+", default=[], metavar="MODULE", help="modules that fail (docs/atron.md §6)")
    add_failure_time(p)
    p.add_argument("--usd", metavar="FILE", help="record the run to a USD file (needs usd-core)")
    p.add_argument("--device", default=None, help="Warp device: cpu or cuda (default: cuda if present)")
    p.add_argument("--sim-config", metavar="YAML", help="simulation settings (fields of SimConfig)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        dest="sim_set",
        metavar="simulation.KEY=VALUE",
        help="a simulation setting over --sim-config's (repeatable), e.g. simulation.backend=newton_featherstone",
    )
    p.set_defaults(run=cmd_drive)
