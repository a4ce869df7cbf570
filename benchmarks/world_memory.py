"""Device memory per world of the MuJoCo-Warp episode (the GPU's engine), measured with
Warp's allocation tracker (`wp.ScopedMemoryTracker`): the bytes Warp allocates for an
episode of 1 world and of `--worlds` worlds, and the difference per extra world. It
counts Warp's own arrays (the same on the CPU and on CUDA); a CUDA context, the loaded
kernels and captured graphs are not Warp arrays: benchmarks/gpu/multigpu.sh reads them
per process from nvidia-smi. The figures go to benchmarks/results/world-memory-<device>-<time>.json
and are what `fgrn_warp.devices.GPU_WORLD_BYTES` is checked against.

    python benchmarks/world_memory.py --device cpu          # runs anywhere
    python benchmarks/world_memory.py --device cuda:0 --run # on the GPU machine, one batch run too
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
UNITS = {"B": 1, "KB": 1024, "MB": 1024**2, "GB": 1024**3}


def tracked_bytes(report: str, device: str) -> int:
    """The live bytes on `device` of a tracker report ("cpu   540 (92.98 KB)")."""
    live = report.split("Live allocations:", 1)[1]
    match = re.search(rf"^\s*{re.escape(device)}\s+\d+ \(([\d.]+) (\w+)\)", live, re.M)
    return 0 if match is None else round(float(match.group(1)) * UNITS[match.group(2)])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--robots", nargs="+", default=["two_wheeler", "quadruped", "crawler"])
    parser.add_argument("--worlds", type=int, default=17)
    parser.add_argument("--run", action="store_true", help="also run one batch (genome tables, graph capture)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    import warp as wp
    from warp._src.context import alloc_tracker_report_text

    from fgrn_warp.config import load_experiment, robot_experiment
    from fgrn_warp.devices import device_description, init_warp
    from fgrn_warp.evaluation import EvaluatorSpec
    from fgrn_warp.evo.ga import initial_genomes
    from fgrn_warp.sim.episode import EpisodeEvaluator

    device = init_warp(args.device)
    rows = {}
    for robot in args.robots:
        config = load_experiment(robot_experiment(robot))
        spec = EvaluatorSpec.of_config(config, device=device)
        evaluator = EpisodeEvaluator.from_spec(replace(spec, sim={**spec.sim, "backend": "mujoco_warp"}))
        sizes = {}
        for n in (1, args.worlds):
            with wp.ScopedMemoryTracker(f"{robot}-{n}", print=False):
                episode = evaluator.episode(n)
                if args.run:
                    rng = np.random.default_rng(0)
                    genomes = []
                    while len(genomes) < n:
                        genomes += initial_genomes(rng, config.ga, config.genome.environmental_genes)
                    episode.run(genomes[:n], evaluator.failed)
                wp.synchronize()
                sizes[n] = tracked_bytes(alloc_tracker_report_text(0, 0), str(device))
            evaluator._episodes.clear()
        per_world = (sizes[args.worlds] - sizes[1]) / (args.worlds - 1)
        rows[robot] = {"bytes_1_world": sizes[1], f"bytes_{args.worlds}_worlds": sizes[args.worlds]}
        rows[robot]["bytes_per_world"] = round(per_world)
        print(f"{robot}: {sizes[1] / 1024:.0f} KiB for 1 world, {per_world / 1024:.1f} KiB per further world")
    record = {
        "device": device_description(device),
        "backend": "mujoco_warp",
        "run": args.run,
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "robots": rows,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    name = f"world-memory-{str(device).replace(':', '')}-{datetime.now(UTC):%Y%m%d-%H%M%S}.json"
    (args.out / name).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
