"""Episode benchmark: world-steps/s, evaluations/s and real-time factor against the
number of worlds W, for the coupled loop (FGRN tick -> servo -> physics) and for the
same physics with the FGRN step switched off, measured in one run.

    make bench-episode            # or: python benchmarks/bench_episode.py [--device cuda] [--worlds 1,16,256]

Each point runs one trial of W robots with random genomes (docs/model.md §7, the robot's
experiment settings); "FGRN off" replays the commands the coupled trial logged, so both
runs simulate the same motion and the FGRN's share of the time is a measured ratio
(1 - t_off / t_on, noisy on a shared CPU); "ticks alone" is the share measured
directly: decisions x the time of one tick of all cells, over the coupled trial.
The trial is shortened (`--decisions`, default 4: 6.5 s simulated with settling);
evaluations/s are given for the paper's 51 s trial (settle + 50 s) at the measured
rate. `--generation` (default on for the CPU) also times one real generation: 16
quadrupeds, the full 50 s trial. `--workers 1,2` times one generation of 16 and of 160
quadrupeds (one run's children, ten runs' children) with each number of worker
processes (fgrn_warp.workers) and gives the speed-up over one, all in one run
(`--worker-trial-s` shortens that trial; the ratio is what counts). `--backends` times
one Experiment 1 generation (`--backend-size` robots, default 160: ten runs'
children; the paper's 51 s trial) of each robot of `--backend-robots` on each of
the backend set-ups it names (`BACKEND_SETUPS`: MuJoCo-Warp, MuJoCo C and the MuJoCo C
batch on one core each, and MuJoCo-Warp over 2 workers against the batch on 2 threads),
one robot at a time, the set-ups one after another, all in one run. The result goes to
benchmarks/results/episode-<device>-<time>.json and a table is printed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import episode_hooks as testing  # benchmarks/episode_hooks.py, beside this script
import numpy as np
import warp as wp

from fgrn_warp.devices import cpu_model, device_description, init_warp
from fgrn_warp.fgrn import genome as G
from fgrn_warp.sim.episode import EpisodeEvaluator

RESULTS = Path(__file__).resolve().parent / "results"
ROBOTS = {"two_wheeler": False, "quadruped": False, "crawler": True}  # robot -> tilt input (Table 1)
PAPER_TRIAL_S = 51.0  # settle 1 s + 50 s


def genomes_for(robot: str, n: int, seed: int = 0) -> list[G.Genome]:
    rng = np.random.default_rng(seed)
    env = 10 if ROBOTS.get(robot) else 9
    return [G.random_genome(rng, env) for _ in range(n)]


def timed_run(evaluator: EpisodeEvaluator, genomes, fgrn: bool, repeats: int) -> float:
    """Best wall seconds of `repeats` trials (the first one, which compiles and
    captures, is not counted)."""
    episode = evaluator.episode(len(genomes))
    evaluator.run(genomes)  # warm-up; also logs the commands that "FGRN off" replays
    with contextlib.nullcontext() if fgrn else testing.fgrn_off(episode):
        if not fgrn:
            evaluator.run(genomes)  # capture the replaying graphs
        best = float("inf")
        for _ in range(repeats):
            wp.synchronize_device(episode.device)
            t0 = time.perf_counter()
            evaluator.run(genomes)  # returns host arrays: synchronised
            best = min(best, time.perf_counter() - t0)
    return best


def time_ticks(episode, reps: int = 20) -> float:
    """Seconds of one FGRN tick of all the episode's cells (its last batch), alone."""
    testing.fgrn_tick(episode)
    wp.synchronize_device(episode.device)
    t0 = time.perf_counter()
    for _ in range(reps):
        testing.fgrn_tick(episode)
    wp.synchronize_device(episode.device)
    return (time.perf_counter() - t0) / reps


def bench_point(robot: str, n_worlds: int, device: str, decisions: int, repeats: int) -> dict:
    trial = {"settle_s": 1.0, "control_period_s": 1.5, "decisions": decisions, "duration_s": 1.5 * decisions}
    t0 = time.perf_counter()
    ev = EpisodeEvaluator(robot, trial=trial, device=device, tilt_input=ROBOTS.get(robot, False))
    genomes = genomes_for(robot, n_worlds)
    build = time.perf_counter() - t0
    on = timed_run(ev, genomes, True, repeats)
    off = timed_run(ev, genomes, False, repeats)
    tick_s = time_ticks(ev.episode(n_worlds))
    trial_steps = ev.episode(n_worlds).steps
    steps = trial_steps.total
    sim_seconds = steps * trial_steps.dt
    return {
        "robot": robot,
        "worlds": n_worlds,
        "backend": str(ev.episode(n_worlds).worlds.backend),
        "graphs": ev.episode(n_worlds).captures,
        "build_s": build,
        "trial_sim_s": sim_seconds,
        "physics_steps": steps,
        "wall_s": on,
        "wall_fgrn_off_s": off,
        "fgrn_share": max(0.0, 1.0 - off / on),
        "fgrn_tick_s": tick_s,
        "fgrn_share_direct": decisions * tick_s / on,
        "world_steps_per_s": n_worlds * steps / on,
        "robot_s_per_s": n_worlds * sim_seconds / on,
        "evaluations_per_s": n_worlds * sim_seconds / on / PAPER_TRIAL_S,
    }


def bench_generation(device: str) -> dict:
    """One generation as the GA runs it on this device: 16 quadrupeds, the 50 s trial."""
    ev = EpisodeEvaluator("quadruped", device=device)
    genomes = genomes_for("quadruped", 16, seed=1)
    t0 = time.perf_counter()
    ev.run(genomes)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    ev.run(genomes)
    return {"robot": "quadruped", "worlds": 16, "trial_s": 50.0, "first_s": first, "wall_s": time.perf_counter() - t0}


def bench_workers(device: str, counts: list[int], sizes: list[int], trial_s: float) -> list[dict]:
    """Wall seconds of one generation of each size with each worker count (after a
    warm-up batch that starts the workers and compiles), and the speed-up over one."""
    from fgrn_warp.config import load_experiment, with_trial_seconds
    from fgrn_warp.evaluators import make_evaluator

    config = with_trial_seconds(load_experiment("quadruped", values={"device": device}), trial_s)
    rows, single = [], {}
    for count in counts:
        evaluator = make_evaluator(config, count)
        for n in sizes:
            genomes = genomes_for("quadruped", n, seed=2)
            evaluator.evaluate(genomes)  # warm-up: workers start, kernels load, graphs are captured
            t0 = time.perf_counter()
            result = evaluator.evaluate(genomes)
            wall = time.perf_counter() - t0
            single.setdefault(n, (wall, result.velocity))
            same = bool(np.array_equal(result.velocity, single[n][1]))
            rows.append(
                {
                    "workers": count,
                    "quadrupeds": n,
                    "trial_s": trial_s,
                    "wall_s": wall,
                    "speedup": single[n][0] / wall,
                    "same_velocities_as_one_worker": same,
                }
            )
            print(
                f"  workers {count}: {n:>4d} quadrupeds, {trial_s:g} s trial: {wall:7.2f} s, "
                f"speed-up {single[n][0] / wall:.2f}x, velocities {'equal' if same else 'DIFFER'}",
                flush=True,
            )
        getattr(evaluator, "close", lambda: None)()
    return rows


# name -> (simulation.backend, worker processes, evaluation.threads): what `--backends` compares.
BACKEND_SETUPS = {
    "warp-1core": ("mujoco_warp", 1, None),
    "mujocoC-1core": ("mujoco_cpu", 1, None),
    "batch-1thread": ("mujoco_batch", 1, 1),
    "warp-2workers": ("mujoco_warp", 2, None),
    "batch-2threads": ("mujoco_batch", 1, 2),
    # For a machine with more cores (the thread scaling of docs/benchmarks.md).
    "batch-4threads": ("mujoco_batch", 1, 4),
    "batch-8threads": ("mujoco_batch", 1, 8),
    "batch-16threads": ("mujoco_batch", 1, 16),
}


def bench_backends(device: str, setups: list[str], robots: list[str], size: int, trial_s: float) -> list[dict]:
    """Wall seconds of one generation of `size` robots (the `trial_s` trial) on each
    set-up of `BACKEND_SETUPS`, each after a warm-up batch of the same robots (workers
    started, kernels loaded, MuJoCo-Warp's per-batch-size build and graphs made: ~20 s
    a size and a process on the CPU, `setup_s`); the same genomes on every set-up."""
    from fgrn_warp.config import load_experiment, robot_experiment, with_trial_seconds
    from fgrn_warp.evaluators import make_evaluator

    rows = []
    for robot in robots:
        genomes = genomes_for(robot, size, seed=3)
        for name in setups:
            backend, workers, threads = BACKEND_SETUPS[name]
            values = {"device": device, "simulation.backend": backend, "evaluation.threads": threads}
            config = with_trial_seconds(load_experiment(robot_experiment(robot), values=values), trial_s)
            evaluator = make_evaluator(config, workers)
            t0 = time.perf_counter()
            evaluator.evaluate(genomes)  # warm-up
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            result = evaluator.evaluate(genomes)
            wall = time.perf_counter() - t0
            getattr(evaluator, "close", lambda: None)()
            steps = config.trial.steps(300).total
            row = {
                "robot": robot,
                "setup": name,
                "backend": backend,
                "workers": workers,
                "threads": threads,
                "robots": size,
                "trial_s": trial_s + config.trial.settle_s,
                "wall_s": wall,
                "setup_s": first - wall,
                "world_steps_per_s": size * steps / wall,
                "invalid": int((~result.valid).sum()),
                "mean_velocity": float(result.velocity.mean()),
            }
            rows.append(row)
            print(
                f"  {robot:<12} {name:<15} {size} robots: {wall:8.1f} s (first {first:.1f} s), "
                f"{row['world_steps_per_s']:.3g} world-steps/s, "
                f"{row['invalid']} invalid, mean velocity {row['mean_velocity']:.4f} m/s",
                flush=True,
            )
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default=None, help="Warp device (default: cuda if present, else cpu)")
    parser.add_argument("--robots", default=",".join(ROBOTS), help="comma-separated robots")
    parser.add_argument("--worlds", help="comma-separated W (default: 1..256 on the CPU, 1..16384 on a GPU)")
    parser.add_argument("--decisions", type=int, default=4, help="decisions per timed trial (default 4)")
    parser.add_argument("--repeats", type=int, default=2, help="timed trials per point, best counts (default 2)")
    parser.add_argument(
        "--generation",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also time one full generation (default: on for the CPU)",
    )
    parser.add_argument("--workers", help="comma-separated worker counts for the generation speed-up, e.g. 1,2")
    parser.add_argument("--worker-sizes", default="16,160", help="generation sizes for --workers (default 16,160)")
    parser.add_argument("--worker-trial-s", type=float, default=50.0, help="trial of the --workers timing (default 50)")
    parser.add_argument("--backends", help=f"comma-separated set-ups of one generation, of {', '.join(BACKEND_SETUPS)}")
    parser.add_argument("--backend-robots", default=",".join(ROBOTS), help="robots for --backends (default: all three)")
    parser.add_argument("--backend-size", type=int, default=160, help="robots of the --backends generation (160)")
    parser.add_argument("--backend-trial-s", type=float, default=50.0, help="trial of the --backends timing (50)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder for the JSON result")
    args = parser.parse_args(argv)

    device = init_warp(args.device)
    is_cuda = wp.get_device(device).is_cuda
    if args.worlds:
        worlds = [int(w) for w in args.worlds.split(",")]
    else:
        worlds = [1, 16, 256, 1024, 4096, 16384] if is_cuda else [1, 4, 16, 64, 256]
    card = device_description(device)
    print(f"device: {card}")
    print(
        f"{'robot':<12} {'W':>6} {'backend':<11} {'world-steps/s':>14} {'robot-s/s':>10} {'evals/s':>9} "
        f"{'FGRN off':>10} {'FGRN share':>10} {'ticks alone':>11}"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    path = args.out / f"episode-{device.replace(':', '')}-{stamp}.json"
    record = {
        "benchmark": "episode",
        "device": card,
        "host": platform.node(),
        "python": sys.version.split()[0],
        "warp": wp.config.version,
        "decisions": args.decisions,
        "points": [],
        "generation": None,
        "workers": None,
        "backends": None,
        "cpu": cpu_model(),
        "cores": len(os.sched_getaffinity(0)),
    }
    if args.backends:
        setups = args.backends.split(",")
        robots = args.backend_robots.split(",")
        print(f"one generation per backend set-up ({cpu_model()}, {len(os.sched_getaffinity(0))} cores):")
        record["backends"] = []
        for robot in robots:  # written after every robot: a cut-off run keeps its figures
            record["backends"] += bench_backends(device, setups, [robot], args.backend_size, args.backend_trial_s)
            path.write_text(json.dumps(record, indent=1))
        if not args.robots:
            print(f"wrote {path}")
            return 0
    if args.workers:
        counts = [int(c) for c in args.workers.split(",")]
        sizes = [int(n) for n in args.worker_sizes.split(",")]
        print(f"one generation with worker processes ({cpu_model()}, {len(os.sched_getaffinity(0))} cores):")
        record["workers"] = bench_workers(device, counts, sizes, args.worker_trial_s)
        path.write_text(json.dumps(record, indent=1))
        if not args.robots:
            print(f"wrote {path}")
            return 0
    for robot in filter(None, args.robots.split(",")):
        for w in worlds:
            r = bench_point(robot, w, device, args.decisions, args.repeats)
            record["points"].append(r)
            path.write_text(json.dumps(record, indent=1))  # after every point: a cut-off run keeps its figures
            print(
                f"{robot:<12} {w:>6} {r['backend']:<11} {r['world_steps_per_s']:>14.4g} {r['robot_s_per_s']:>10.4g} "
                f"{r['evaluations_per_s']:>9.4g} {r['wall_fgrn_off_s']:>9.3f}s {r['fgrn_share']:>10.1%} "
                f"{r['fgrn_share_direct']:>11.2%}",
                flush=True,
            )
    if args.generation if args.generation is not None else not is_cuda:
        generation = record["generation"] = bench_generation(device)
        path.write_text(json.dumps(record, indent=1))
        print(
            f"one generation (16 quadrupeds, 50 s trial): {generation['wall_s']:.1f} s "
            f"(first, with compilation: {generation['first_s']:.1f} s)"
        )
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
