"""Physics-step check (docs/atron.md §4): halving the step must change each robot's
scripted-gait velocity by less than 5 %.

For each robot: settle 1 s, drive with a fixed command per module re-issued every
control period, velocity = horizontal COM displacement / driving time. Runs the
default step, half of it and (for information) twice it; prints velocities, the
ratio and whether each step passes. Also prints the cost per step.

    .venv/bin/python benchmarks/physics_check.py [--seconds 30] [--backend auto] [--device cpu] [--set FIELD=VALUE ...]

`--set` overrides a SimConfig field for every run (e.g. the settings before issue 14:
`--set cone=pyramidal --set impratio=1 --set ls_iterations=5 --set noslip_iterations=5
--set friction=1 --set tyre=hull`). The two-wheeler's heading drift (yaw of its axle
body over the drive) is printed beside its velocity.

`--cost W1,W2,...` instead measures the wall time per physics step of the quadruped
for those batch sizes (with MuJoCo-Warp the control period is captured as a graph).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# docs/atron.md §4's step check is on the three robots of the paper; crawler_both_arms_down is an
# extra: its scripted gait is chaotic with plastic-shell friction (no step gives it a
# converged velocity, docs/robots.md), so it is reported but does not decide the check.
CHECKED = ("two_wheeler", "quadruped", "crawler")
# Scripted gaits: the fastest constant-direction pattern of each robot (tests/test_physics.py).
GAITS = {
    "two_wheeler": [0, -1, 1],
    "quadruped": [1, -1, 1, -1, 1, 1, 1, 1],
    "crawler": [1, 1, -1, 1, -1],
    "crawler_both_arms_down": [1, 1, -1, 1, -1],
}


def period_runner(rw):
    """(run one control period, whether it is a captured graph): with MuJoCo-Warp the
    period is captured once (not run while capturing) and replayed, as the episode does."""
    import warp as wp

    if not rw.captures:
        return rw.step_control_period, False
    with wp.ScopedCapture(device=rw.device) as capture:
        rw.step_control_period()
    return (lambda: wp.capture_launch(capture.graph)), True


def _yaw(rw) -> float:
    """Yaw (rad) of the robot's root body (body 0 of world 0)."""
    x, y, z, w = (float(v) for v in rw.body_q.numpy()[0, 3:7])
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def load_robot_with(robot: str, overrides: dict | None = None):
    """The robot of assets/robots/<robot>.yaml, with its module `overrides` (torque,
    speed, …; docs/robots.md) replaced where given."""
    import yaml

    from fgrn_warp.robot.morphology import resolve_robot_path, robot_from_dict

    path = resolve_robot_path(robot)
    data = yaml.safe_load(path.read_text())
    if overrides:
        data["overrides"] = {**(data.get("overrides") or {}), **overrides}
    return robot_from_dict(data, source=str(path))


def gait_velocity(
    robot: str,
    substeps: int,
    seconds: float,
    backend: str,
    device: str,
    changes: dict | None = None,
    overrides: dict | None = None,
    windows: int = 1,
) -> tuple[float, float, float]:
    """(velocity m/s, wall seconds per physics step, heading drift deg) of `robot`'s
    scripted gait, with SimConfig `changes` and robot-file `overrides` (e.g. torque).

    `windows` > 1 drives `windows` × `seconds` and gives the mean of the consecutive
    windows' velocities (each window's COM distance over `seconds`): for a chaotic gait
    whose heading wanders, the velocity of a trial-length drive averaged over windows."""
    from fgrn_warp.robot.morphology import analyse
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig

    cfg = SimConfig().replace(**(changes or {}), substeps=substeps, backend=backend)
    rw = robot_worlds(analyse(load_robot_with(robot, overrides)), 1, cfg, device=device)
    period_s = rw.trial.control_period_s
    rw.settle()
    start = rw.com().numpy()[0].copy()
    yaw0 = _yaw(rw)
    rw.set_commands(np.array(GAITS[robot]))
    periods = max(1, round(seconds / period_s))
    period, _ = period_runner(rw)
    t0 = time.perf_counter()
    velocities = []
    for _ in range(windows):
        for _ in range(periods):
            period()
        end = rw.com().numpy()[0].copy()
        velocities.append(float(np.linalg.norm((end - start)[:2]) / (periods * period_s)))
        start = end
    wall = (time.perf_counter() - t0) / (windows * periods * substeps)
    drift = math.degrees(abs(math.remainder(_yaw(rw) - yaw0, 2 * math.pi)))
    if rw.invalid.numpy()[0]:
        return float("nan"), wall, drift
    return float(np.mean(velocities)), wall, drift


def step_cost(robot: str, n_worlds: int, backend: str, device: str, periods: int, changes: dict | None = None) -> dict:
    """Wall time per physics step of `n_worlds` robots driving their scripted gait."""
    import warp as wp

    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig

    cfg = SimConfig().replace(**(changes or {}), backend=backend)
    t0 = time.perf_counter()
    rw = robot_worlds(analyse(load_robot(robot)), n_worlds, cfg, device=device)
    build = time.perf_counter() - t0
    rw.set_commands(np.array(GAITS[robot]))
    rw.step_control_period()  # warm-up: compiles kernels
    wp.synchronize_device(rw.device)
    period, captured = period_runner(rw)
    t0 = time.perf_counter()
    for _ in range(periods):
        period()
    wp.synchronize_device(rw.device)
    wall = time.perf_counter() - t0
    steps = periods * rw.steps.period
    return {
        "robot": robot,
        "worlds": n_worlds,
        "backend": str(rw.backend),
        "device": str(rw.device),
        "graph": captured,
        "build_s": build,
        "ms_per_step": wall / steps * 1000,
        "robot_s_per_s": n_worlds * steps * rw.dt / wall,
        "invalid": int((rw.invalid.numpy() != 0).sum()),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="driving time per run (default 30 s)")
    parser.add_argument("--backend", default="auto", help="auto, mujoco_batch, mujoco_cpu or mujoco_warp")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--robots", default=",".join(GAITS), help="comma-separated robot names")
    parser.add_argument(
        "--substeps", type=int, default=None, help="steps per control period to check (default: SimConfig)"
    )
    parser.add_argument("--cost", metavar="W,...", help="measure per-step cost for these batch sizes instead")
    parser.add_argument("--cost-robot", default="quadruped")
    parser.add_argument("--periods", type=int, default=2, help="control periods timed per --cost run")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="SimConfig override")
    parser.add_argument(
        "--windows", type=int, default=1, help="drive this many consecutive windows of --seconds, mean velocity"
    )
    args = parser.parse_args(argv)
    import yaml

    changes = {}
    for item in args.set:
        key, _, value = item.partition("=")
        changes[key] = yaml.safe_load(value)

    import warp as wp

    from fgrn_warp.sim.config import SimConfig
    from fgrn_warp.sim.trial import Trial

    wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    if args.cost:
        backends = ["mujoco_cpu", "mujoco_warp"] if args.backend == "both" else [args.backend]
        for backend in backends:
            for n in (int(v) for v in args.cost.split(",")):
                r = step_cost(args.cost_robot, n, backend, args.device, args.periods, changes)
                print(
                    f"{r['robot']} W={r['worlds']:<5} {r['backend']:<11} {r['device']:<7} graph={r['graph']!s:<5} "
                    f"build {r['build_s']:6.1f} s  {r['ms_per_step']:8.3f} ms/step  "
                    f"{r['robot_s_per_s']:9.1f} robot-s/s  invalid {r['invalid']}",
                    flush=True,
                )
        return 0
    default = args.substeps or int(changes.get("substeps", SimConfig().substeps))
    period = Trial().control_period_s
    steps = {"2dt": default // 2, "dt": default, "dt/2": default * 2}
    print(
        f"default dt = {period / default * 1000:g} ms; driving {args.seconds:g} s per run"
        + (f" (mean of {args.windows} windows)" if args.windows > 1 else "")
        + f"; backend {args.backend}"
        + (f"; {' '.join(args.set)}" if args.set else "")
    )
    print(f"{'robot':<24} {'dt [ms]':>8} {'v(dt)':>9} {'v(dt/2)':>9} {'ratio':>7}  pass   ms/step  drift(dt) [deg]")
    ok = True
    for robot in args.robots.split(","):
        v = {}
        cost = {}
        drift = {}
        for key, n in steps.items():
            v[key], cost[key], drift[key] = gait_velocity(
                robot, n, args.seconds, args.backend, args.device, changes, windows=args.windows
            )
        for coarse, fine in (("dt", "dt/2"), ("2dt", "dt")):
            ratio = v[fine] / v[coarse] if v[coarse] > 0 else float("nan")
            passed = abs(ratio - 1.0) < 0.05
            if coarse == "dt" and robot in CHECKED:
                ok &= passed
            dt_ms = period / steps[coarse] * 1000
            print(
                f"{robot:<24} {dt_ms:>8g} {v[coarse]:>9.5f} {v[fine]:>9.5f} {ratio:>7.3f}  "
                f"{'yes' if passed else 'NO ':<5} {cost[coarse] * 1000:>7.3f}  {drift[coarse]:>6.1f}"
                + ("" if coarse == "dt" else "   (coarser step, for information)")
                + ("" if robot in CHECKED or coarse != "dt" else "   (extra robot, for information)")
            )
    print("default step passes" if ok else "default step FAILS the 5 % check")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
