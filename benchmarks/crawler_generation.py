"""The default crawler's Experiment 1 generation on the CPU, before and after issue 44
(docs/benchmarks.md, "Newton on the CPU"), as ratios measured in one run.

    .venv/bin/python benchmarks/crawler_generation.py [--worlds 80] [--rounds 3] [--device cpu]

A generation is 160 children (10 runs x 16) of a 51 s trial; on two cores it is two worker
processes of 80 robots each, so a worker's 80 robots (`--worlds`) set its wall time. Each
variant builds those worlds with the crawler experiment's simulation settings, captures
one control period as a graph (as the episode does) and replays it; the rounds alternate
the variants and each keeps its fastest period. The variants:

- `before`: the settings as they were: Newton's contact sort on (`deterministic=True`,
  forced here), the mass matrix by one thread per articulation (`tile_gemm: false`);
- `no sort`: the sort off on the CPU, as the engine now runs there (it changes no bit);
- `no sort + tile`: and the mass matrix by Warp's Tile API, the experiment's setting now.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

EXPERIMENT = "crawler"  # the default crawler: crawler_both_arms_down on Newton Featherstone


@contextlib.contextmanager
def sorted_contacts():
    """Newton's collision pipelines built inside sort their contacts (as before issue 44)."""
    import newton

    original = newton.CollisionPipeline.__init__

    def init(self, model, **kwargs):
        original(self, model, **{**kwargs, "deterministic": True})

    newton.CollisionPipeline.__init__ = init
    try:
        yield
    finally:
        newton.CollisionPipeline.__init__ = original


def captured_period(robot: str, sim, worlds: int, device: str, sort: bool):
    """A replayable graph of one period of `worlds` crawlers driving every module, and its worlds."""
    import warp as wp

    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds

    morph = analyse(load_robot(robot))
    with sorted_contacts() if sort else contextlib.nullcontext():
        rw = robot_worlds(morph, worlds, sim, device=device)
    rw.set_commands(np.ones((worlds, morph.n_modules), dtype=np.int32))
    with wp.ScopedCapture(device=rw.device) as capture:
        rw.step_control_period()
    wp.capture_launch(capture.graph)  # warm-up
    wp.synchronize_device(rw.device)
    return capture.graph, rw


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--worlds", type=int, default=80)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    from fgrn_warp.config import load_experiment
    from fgrn_warp.sim.config import SimConfig

    config = load_experiment(EXPERIMENT)
    sim = SimConfig.from_dict(config.simulation, source=EXPERIMENT)
    variants = {
        "before": (sim.replace(tile_gemm=False), True),
        "no sort": (sim.replace(tile_gemm=False), False),
        "no sort + tile": (sim.replace(tile_gemm=True), False),
    }
    graphs = {
        name: captured_period(config.robot, s, args.worlds, args.device, sort) for name, (s, sort) in variants.items()
    }
    best = dict.fromkeys(variants, float("inf"))
    for _ in range(args.rounds):
        for name, (graph, rw) in graphs.items():
            t0 = time.perf_counter()
            wp.capture_launch(graph)
            wp.synchronize_device(rw.device)
            best[name] = min(best[name], time.perf_counter() - t0)
    trial = config.trial
    periods = trial.decisions + trial.settle_s / trial.control_period_s
    where = f"{EXPERIMENT} ({config.robot}) on {args.device}, {args.worlds} robots a worker"
    print(f"{where}, fastest of {args.rounds} rounds:")
    print("| variant | s a period | s a generation | ratio |\n| --- | ---: | ---: | ---: |")
    for name, seconds in best.items():
        print(f"| {name} | {seconds:.3f} | {seconds * periods:.0f} | {best['before'] / seconds:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
