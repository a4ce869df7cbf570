"""What a control period costs on the Newton engine (docs/fidelity.md): W robots driving a
scripted gait, the period captured as a graph (as the episode does) and replayed.

    .venv/bin/python benchmarks/newton_cost.py [--device cpu] [--robot crawler_both_arms_down]
        [--backend newton_featherstone] [--worlds 1,16,160] [--experiment NAME] [--set FIELD=VALUE ...]

The settings are the engine's defaults, or with `--experiment` that experiment's
`simulation` section (e.g. `--experiment crawler_both_arms_down`: the crawler's own), then `--set`.

Prints per W the wall seconds of one period and of one Experiment 1 generation at that
rate (34 periods and the 1 s settling of the paper's 51 s trial).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--robot", default="crawler_both_arms_down")
    parser.add_argument("--backend", default="newton_featherstone")
    parser.add_argument("--worlds", default="1,16,160")
    parser.add_argument("--experiment", default=None, help="whose simulation settings (default: the engine's)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="SimConfig override")
    args = parser.parse_args(argv)
    import warp as wp
    from newton_profile import simulation_settings

    changes = simulation_settings(args.experiment, args.set)

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds
    from fgrn_warp.sim.config import SimConfig

    morph = analyse(load_robot(args.robot))
    for w in (int(x) for x in args.worlds.split(",")):
        rw = robot_worlds(morph, w, SimConfig(**{**changes, "backend": args.backend}), device=args.device)
        rw.set_commands(np.ones((w, morph.n_modules), dtype=np.int32))
        with wp.ScopedCapture(device=rw.device) as capture:
            rw.step_control_period()
        wp.capture_launch(capture.graph)  # warm-up
        wp.synchronize_device(rw.device)
        t0 = time.perf_counter()
        wp.capture_launch(capture.graph)
        wp.synchronize_device(rw.device)
        period = time.perf_counter() - t0
        generation = period * (rw.trial.decisions + rw.trial.settle_s / rw.trial.control_period_s)
        print(
            f"{args.robot} {args.backend} {args.experiment or ''} {' '.join(args.set)} on {rw.device} W={w}: "
            f"{period:.3f} s a period, "
            f"{generation:.0f} s a 51 s generation, {w * rw.steps.period / period:.0f} world-steps/s",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
