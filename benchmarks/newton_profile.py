"""Where a control period of the Newton engine goes, kernel by kernel (docs/benchmarks.md,
"Newton per kernel"): W robots driving a scripted gait for one period, every kernel's time
summed by name.

    .venv/bin/python benchmarks/newton_profile.py [--device cpu|cuda:0] [--robot crawler_both_arms_down]
        [--worlds 160] [--experiment crawler_both_arms_down] [--set FIELD=VALUE ...] [--top 15]

On a GPU one period is launched under Warp's kernel timing
(`wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)`, which records launches, not a graph's
nodes), and the wall time is the captured period's (as the episode runs it). On the CPU, where a
kernel launch returns when the kernel is done, every `wp.launch` and `wp.launch_tiled` of
one uncaptured period is timed on the host; what is left of the period (array clears and
copies, Python) is the row "(outside kernels)". The simulation settings are the
experiment's (`--experiment`, default the robot's own packaged experiment where there is
one: `crawler` for crawler_both_arms_down), changed by `--set`. Prints a table: kernel,
calls, ms a call, ms a period, share.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def simulation_settings(experiment: str | None, changes: list[str]) -> dict:
    """The `simulation` section of `experiment` (none: the engine's defaults), changed by
    `--set FIELD=VALUE` items (YAML values); newton_cost.py reads its settings so too."""
    import yaml

    from fgrn_warp.config import load_experiment

    base = dict(load_experiment(experiment).simulation) if experiment else {}
    return base | {key: yaml.safe_load(value) for key, _, value in (item.partition("=") for item in changes)}


def _worlds(args):
    import warp as wp

    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig

    morph = analyse(load_robot(args.robot))
    sim = SimConfig.from_dict(simulation_settings(args.experiment, args.set), source="newton_profile")
    rw = robot_worlds(morph, args.worlds, sim, device=args.device)
    rw.set_commands(np.ones((args.worlds, morph.n_modules), dtype=np.int32))
    rw.step_control_period()  # warm-up: every kernel compiled and loaded
    wp.synchronize_device(rw.device)
    return rw, sim


def profile_cuda(rw) -> tuple[dict, float]:
    """{kernel: [calls, ms]} of one captured period on a GPU, and the period's wall ms."""
    import warp as wp

    with wp.ScopedCapture(device=rw.device) as capture:
        rw.step_control_period()
    wp.capture_launch(capture.graph)
    wp.synchronize_device(rw.device)
    t0 = time.perf_counter()
    wp.capture_launch(capture.graph)
    wp.synchronize_device(rw.device)
    wall = (time.perf_counter() - t0) * 1e3
    # Warp's activity timing records launches, not a graph's nodes: one period launched.
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    rw.step_control_period()
    results = wp.timing_end()
    table = defaultdict(lambda: [0, 0.0])
    for r in results:
        table[r.name][0] += 1
        table[r.name][1] += r.elapsed
    return dict(table), wall


def profile_cpu(rw) -> tuple[dict, float]:
    """{kernel: [calls, ms]} of one uncaptured period on the CPU, timed launch by launch,
    and the period's wall ms (the rest of it is the row '(outside kernels)')."""
    import warp as wp

    table = defaultdict(lambda: [0, 0.0])
    originals = {name: getattr(wp, name) for name in ("launch", "launch_tiled")}

    def timed(original):
        def launch(kernel, *args, **kwargs):
            t0 = time.perf_counter()
            result = original(kernel, *args, **kwargs)
            entry = table[getattr(kernel, "key", str(kernel))]
            entry[0] += 1
            entry[1] += (time.perf_counter() - t0) * 1e3
            return result

        return launch

    for name, original in originals.items():
        setattr(wp, name, timed(original))
    try:
        t0 = time.perf_counter()
        rw.step_control_period()
        wall = (time.perf_counter() - t0) * 1e3
    finally:
        for name, original in originals.items():
            setattr(wp, name, original)
    outside = wall - sum(ms for _, ms in table.values())
    table["(outside kernels)"] = [0, max(outside, 0.0)]
    return dict(table), wall


def render(table: dict, wall_ms: float, top: int) -> str:
    total = sum(ms for _, ms in table.values())
    rows = sorted(table.items(), key=lambda kv: -kv[1][1])
    lines = ["| kernel | calls | ms a call | ms a period | share |", "| --- | ---: | ---: | ---: | ---: |"]
    for name, (calls, ms) in rows[:top]:
        per_call = f"{ms / calls:.4f}" if calls else ""
        lines.append(f"| `{name}` | {calls} | {per_call} | {ms:.1f} | {100 * ms / total:.1f} % |")
    rest = rows[top:]
    if rest:
        calls, ms = sum(c for _, (c, _) in rest), sum(m for _, (_, m) in rest)
        lines.append(f"| {len(rest)} others | {calls} | | {ms:.1f} | {100 * ms / total:.1f} % |")
    launches = sum(c for c, _ in table.values())
    lines.append(f"\n{launches} launches, {total:.1f} ms summed, the period {wall_ms:.1f} ms wall")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--robot", default="crawler_both_arms_down")
    parser.add_argument("--experiment", default=None, help="whose simulation settings (default: the robot's own)")
    parser.add_argument("--worlds", type=int, default=160)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="SimConfig override")
    parser.add_argument("--top", type=int, default=15)
    args = parser.parse_args(argv)
    if args.experiment is None:
        from fgrn_warp.config import available_experiments, robot_experiment

        own = robot_experiment(args.robot)
        args.experiment = own if own in available_experiments() else None
    import warp as wp

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    rw, sim = _worlds(args)
    table, wall = (profile_cuda if rw.device.is_cuda else profile_cpu)(rw)
    changed = {k: v for k, v in sim.to_dict().items() if k in ("backend", *(s.partition("=")[0] for s in args.set))}
    print(f"{args.robot}, W={args.worlds}, {rw.device} ({args.experiment or 'defaults'} {changed}): one period")
    print(render(table, wall, args.top))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
