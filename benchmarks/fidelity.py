"""Where a robot's evolved speed differs from the paper's: the physics or the search?
(issue 15, docs/experiments.md "Against the paper").

    .venv/bin/python benchmarks/fidelity.py RUN_DIR [--friction 0.3,0.5,0.75,1.0] [--out FILE.json]

For the run folder's robot, measured in one run on the CPU (the default backend, each
robot its own world, so every number is one deterministic trial):

1. the robot's scripted constant-rotation gait (benchmarks/physics_check.py's GAITS:
   every module turning the same way all trial long, no FGRN) at each shell friction,
   at lower motor torques, with a coarser and a finer hemisphere hull, the pyramidal
   friction cone and impratio 1: what the physics gives a gait that needs no search
   at all, and which of the physics settings move it;
2. each run's best genome re-evaluated under the run's own settings: its velocity, and
   how constant its gait is (the share of a module's decisions, after the first
   `--warm-up` ones, that repeat that module's most frequent command) and which
   constant pattern it is closest to;
3. the same genomes at each other friction: how much of their speed depends on it.

Prints a table and writes the numbers as JSON (default:
benchmarks/results/fidelity-<robot>-<time>.json).
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from physics_check import GAITS, gait_velocity  # noqa: E402

from fgrn_warp.devices import cpu_model, init_warp  # noqa: E402
from fgrn_warp.evo.run_folder import read_bests, read_config  # noqa: E402
from fgrn_warp.sim.config import SimConfig  # noqa: E402
from fgrn_warp.sim.episode import EpisodeEvaluator  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


# Physics variants of the scripted gait: (label, SimConfig changes, motor torque N m or None).
VARIANTS = (
    ("default", {}, None),
    ("torque 1.5 N m", {}, 1.5),
    ("torque 1.0 N m", {}, 1.0),
    ("hull 16 segments", {"hull_segments": 16}, None),
    ("hull 64 segments, 3 rings", {"hull_segments": 64, "hull_rings": 3}, None),
    ("pyramidal cone", {"cone": "pyramidal"}, None),
    ("impratio 1", {"impratio": 1.0}, None),
)


def scripted(robot: str, seconds: float, changes: dict, torque: float | None = None) -> float:
    """Velocity (m/s) of `robot`'s scripted gait with SimConfig `changes` and, where
    given, every module's torque limit overridden."""
    overrides = None if torque is None else {"torque": torque}
    return gait_velocity(robot, SimConfig().substeps, seconds, "mujoco_warp", "cpu", changes, overrides)[0]


def constancy(commands: np.ndarray, warm_up: int) -> tuple[float, list[int]]:
    """(share of module decisions equal to the module's most frequent command after
    `warm_up` decisions, that most frequent command per module) of one world's (D, M) log."""
    tail = commands[warm_up:]
    modal = []
    same = 0
    for m in range(tail.shape[1]):
        values, counts = np.unique(tail[:, m], return_counts=True)
        modal.append(int(values[np.argmax(counts)]))
        same += int(counts.max())
    return same / tail.size, modal


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--friction", default="0.3,0.5,0.75,1.0", help="shell frictions to compare")
    parser.add_argument("--warm-up", type=int, default=4, help="decisions left out of the gait's constancy")
    parser.add_argument("--gait-seconds", type=float, default=30.0, help="driving time of the scripted gait")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)

    init_warp("cpu")
    config = read_config(args.run_dir)
    bests = read_bests(args.run_dir)
    if not bests:
        raise SystemExit(f"{args.run_dir}: no run-NN/best.json")
    robot = config.robot
    frictions = [float(x) for x in args.friction.split(",")]
    default_mu = SimConfig.from_dict(config.simulation, source="simulation", trial=config.trial).friction
    if default_mu not in frictions:
        frictions.append(default_mu)
    record = {"robot": robot, "run_dir": str(args.run_dir), "cpu": cpu_model(), "default_friction": default_mu}

    record["scripted_gait"] = {"commands": GAITS[robot], "velocity": {}, "variants": {}}
    for mu in frictions:
        record["scripted_gait"]["velocity"][str(mu)] = scripted(robot, args.gait_seconds, {"friction": mu})
    for name, changes, torque in VARIANTS:
        record["scripted_gait"]["variants"][name] = scripted(robot, args.gait_seconds, changes, torque)
    genomes = [b.genome for _, b in bests]
    options = [b.fgrn for _, b in bests]
    per_mu = {}
    for mu in frictions:
        sim = {**config.simulation, "friction": mu}
        evaluator = EpisodeEvaluator(
            robot,
            sim=sim,
            trial=config.trial.to_dict(),
            device="cpu",
            tilt_input=config.sensors.tilt_input,
            failed_modules=list(config.failed_modules),
        )
        per_mu[mu] = evaluator.run(genomes, options=options)
    base = per_mu[default_mu]
    runs = []
    for k, (run, best) in enumerate(bests):
        share, modal = constancy(base.commands[k], args.warm_up)
        runs.append(
            {
                "run": run,
                "recorded": best.velocity,
                "velocity": float(base.velocity[k]),
                "constancy": share,
                "modal_commands": modal,
                "by_friction": {str(mu): float(per_mu[mu].velocity[k]) for mu in frictions},
            }
        )
    record["runs"] = runs

    gait = record["scripted_gait"]["velocity"]
    print(f"{robot}: scripted gait {GAITS[robot]}, {args.gait_seconds:g} s")
    print("   " + "   ".join(f"mu {mu:g}: {gait[str(mu)]:.4f}" for mu in frictions) + "  m/s")
    for name, v in record["scripted_gait"]["variants"].items():
        print(f"   {name:28s} {v:.4f} m/s")
    print(f"bests of {args.run_dir} re-evaluated (CPU, default backend); friction {default_mu:g} is the run's own")
    print("run  recorded  re-evaluated  constancy  modal commands     " + "  ".join(f"mu {mu:g}" for mu in frictions))
    for r in runs:
        row = "  ".join(f"{r['by_friction'][str(mu)]:.4f}" for mu in frictions)
        print(
            f"{r['run']:3d}  {r['recorded']:.4f}    {r['velocity']:.4f}        {r['constancy']:5.0%}    "
            f"{str(r['modal_commands']):18s} {row}"
        )
    means = {str(mu): float(np.mean([r["by_friction"][str(mu)] for r in runs])) for mu in frictions}
    record["mean_by_friction"] = means
    print(f"{'mean':58s}" + "  ".join(f"{means[str(mu)]:.4f}" for mu in frictions))
    out = args.out or RESULTS / f"fidelity-{robot}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(record, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
