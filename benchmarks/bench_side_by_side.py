"""Several robots' generation-sized batches run side by side against one after another,
measured in one run (issue: concurrent robots on one GPU; `evolve all`).

    python benchmarks/bench_side_by_side.py --device cuda:0          # the GPU machine
    python benchmarks/bench_side_by_side.py --device cpu --trial-s 5   # runs anywhere (ratio ~1)

Each robot gets its own episode evaluator (on a GPU: its own CUDA stream) and one batch
of `--batch` random genomes (160: ten runs' children, one GA generation of Experiment
1). After a warm-up (compiling, graph capture), each repeat times

- one after another: `evaluate` of each robot's batch in turn (what three `evolve`
  processes that took turns would cost);
- side by side: every batch started (`fgrn_warp.evaluation.start_evaluation`), then
  every result read (what `evolve two_wheeler quadruped crawler` does each generation);

and the ratio side by side / one after another (the target on a GPU is <= 0.5). The
velocities of the two ways are compared too: equal bit for bit on the CPU; on a GPU
the physics is not deterministic run to run (docs/benchmarks.md), so the largest
relative difference is printed. The result goes to
benchmarks/results/side-by-side-<device>-<time>.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from fgrn_warp.config import load_experiment, robot_experiment, with_trial_seconds
from fgrn_warp.devices import cpu_model, device_description, init_warp
from fgrn_warp.evaluation import start_evaluation
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.ga import initial_genomes

RESULTS = Path(__file__).resolve().parent / "results"


def batches(robots: list[str], size: int, seed: int) -> dict[str, list]:
    """`size` genomes at birth per robot (its experiment's genome settings)."""
    out = {}
    for k, robot in enumerate(robots):
        config = load_experiment(robot_experiment(robot))
        rng = np.random.default_rng([seed, k])
        genomes = []
        while len(genomes) < size:
            genomes += initial_genomes(rng, config.ga, config.genome.environmental_genes)
        out[robot] = genomes[:size]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None, help="Warp device (default: cuda if present, else cpu)")
    parser.add_argument("--robots", default="two_wheeler,quadruped,crawler")
    parser.add_argument("--batch", type=int, default=160, help="genomes per robot per batch (default 160)")
    parser.add_argument("--trial-s", type=float, default=50.0, help="trial length in seconds (default 50)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats of each way (median counts)")
    parser.add_argument("--workers", type=int, default=1, help="worker processes per robot (CPU; default 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for the JSON result")
    args = parser.parse_args(argv)

    device = init_warp(args.device)
    robots = args.robots.split(",")
    evaluators = {}
    for robot in robots:
        config = with_trial_seconds(
            load_experiment(robot_experiment(robot), values={"device": str(device)}), args.trial_s
        )
        evaluators[robot] = make_evaluator(config, args.workers)
    genomes = batches(robots, args.batch, args.seed)
    print(
        f"device: {device_description(device)}; {len(robots)} robots x {args.batch} genomes, {args.trial_s:g} s trials"
    )

    start = time.perf_counter()
    for robot in robots:  # compile, capture
        evaluators[robot].evaluate(genomes[robot])
    print(f"warm-up {time.perf_counter() - start:.1f} s")

    sequential, together, launched, worst = [], [], [], 0.0
    for _ in range(args.repeats):
        t = time.perf_counter()
        alone = {robot: evaluators[robot].evaluate(genomes[robot]).velocity for robot in robots}
        sequential.append(time.perf_counter() - t)
        t = time.perf_counter()
        pending = {robot: start_evaluation(evaluators[robot], genomes[robot]) for robot in robots}
        launched.append(time.perf_counter() - t)  # the host's share: until every batch is queued
        side = {robot: job.result().velocity for robot, job in pending.items()}
        together.append(time.perf_counter() - t)
        for robot in robots:
            scale = np.maximum(np.abs(alone[robot]), 1e-9)
            worst = max(worst, float(np.max(np.abs(side[robot] - alone[robot]) / scale)))
    for ev in evaluators.values():
        close = getattr(ev, "close", None)
        if close is not None:
            close()
    seq, tog = statistics.median(sequential), statistics.median(together)
    ratio = tog / seq
    print(f"one after another  {seq:8.3f} s   (median of {args.repeats}: {', '.join(f'{x:.3f}' for x in sequential)})")
    print(f"side by side       {tog:8.3f} s   (median of {args.repeats}: {', '.join(f'{x:.3f}' for x in together)})")
    print(f"ratio side by side / one after another: {ratio:.3f}")
    print(
        f"of side by side, until every batch was started (host launch work): {statistics.median(launched):.3f} s; "
        "near the whole time, the host's launching is what bounds it"
    )
    print(f"largest relative velocity difference between the two ways: {worst:.3g}")
    record = {
        "benchmark": "side-by-side",
        "device": device_description(device),
        "cpu": cpu_model(),
        "host": platform.node(),
        "python": platform.python_version(),
        "robots": robots,
        "batch": args.batch,
        "trial_s": args.trial_s,
        "workers": args.workers,
        "one_after_another_s": sequential,
        "side_by_side_s": together,
        "side_by_side_started_s": launched,
        "ratio": ratio,
        "max_relative_velocity_difference": worst,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    path = args.out / f"side-by-side-{str(device).replace(':', '')}-{stamp}.json"
    path.write_text(json.dumps(record, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
