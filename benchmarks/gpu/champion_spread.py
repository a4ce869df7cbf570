"""How much a champion's velocity moves on a GPU, where MuJoCo-Warp is not bit for bit
deterministic run to run: each champion in N worlds of one batch, twice, against its
CPU velocity (assets/champions/<robot>.json).

    python benchmarks/gpu/champion_spread.py [--device cuda:0] [--worlds 8] [--out FILE]
"""

import argparse
import json
from pathlib import Path

import numpy as np

from fgrn_warp import champions as C
from fgrn_warp.devices import device_description, init_warp


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda:0")
    parser.add_argument("--worlds", type=int, default=8)
    parser.add_argument("--robots", default=",".join(C.ROBOTS))
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    device = init_warp(args.device)
    rows = []
    print(device_description(device))
    for robot in args.robots.split(","):
        record = C.load_champion(C.champion_path(robot))
        ev = C.record_evaluator(record, device=device)
        genome = record.genome
        velocities, valid = [], []
        for _ in range(2):
            result = ev.run([genome] * args.worlds)
            velocities += [float(v) for v in result.velocity]
            valid += [bool(v) for v in result.valid]
        v = np.array(velocities)
        ref = record.cpu_velocity
        row = {
            "robot": robot,
            "cpu_velocity": ref,
            "velocities": velocities,
            "valid": valid,
            "mean": float(v.mean()),
            "std": float(v.std()),
            "min": float(v.min()),
            "max": float(v.max()),
            "mean_vs_cpu": float(v.mean() / ref - 1),
            "max_deviation_vs_cpu": float(np.abs(v / ref - 1).max()),
        }
        rows.append(row)
        print(
            f"{robot:12s} cpu {ref:.6f}  here: mean {v.mean():.6f} (std {v.std() / v.mean():6.2%}, "
            f"min {v.min():.6f}, max {v.max():.6f}; mean vs cpu {row['mean_vs_cpu']:+.2%}, "
            f"worst {row['max_deviation_vs_cpu']:.2%}); {sum(valid)}/{len(valid)} valid",
            flush=True,
        )
    if args.out:
        args.out.write_text(
            json.dumps({"device": device_description(device), "worlds": args.worlds, "rows": rows}, indent=1)
        )


if __name__ == "__main__":
    main()
