"""The transfer table of docs/experiments.md: each Experiment 1 best re-evaluated on every
engine that can run its robot, as the share of its own engine's speed that it keeps.

    .venv/bin/python benchmarks/transfer_table.py measure LABEL RUN_DIR [--workers N]
    .venv/bin/python benchmarks/transfer_table.py table

`measure` re-evaluates every run's best of RUN_DIR on the CPU on each engine of ENGINES
(the folder's own included: its re-evaluation, the speed the shares are of), with the
rules and trial it was evolved under, one unperturbed trial each (a robust best too:
the table asks how a gait holds on another engine, not on another perturbation), and
writes results/transfer-table/LABEL.json; `table` prints the Markdown from those files.
On the CPU every engine here is deterministic and gives each robot its own world, so a
cell does not depend on the other bests of its batch.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

RESULTS = HERE / "results" / "transfer-table"
ENGINES = ("mujoco_batch", "mujoco_warp", "newton_featherstone")


def own_engine(run_dir: Path) -> str:
    """The engine the folder's runs evolved on, as the CPU runs it (`auto`: MuJoCo C batch)."""
    from fgrn_warp.evo.run_folder import read_config
    from fgrn_warp.sim.config import SimConfig

    config = read_config(run_dir)
    return SimConfig.from_dict(config.simulation, source=str(run_dir), trial=config.trial).backend.resolved.value


def measure(run_dir: Path, workers=None, engines=ENGINES) -> dict:
    """{engine: [velocity of each run's best, None where invalid]} on the CPU, the own engine first."""
    from fgrn_warp.evo.run_folder import read_config
    from fgrn_warp.reevaluation import evaluate_bests

    own = own_engine(run_dir)
    config = read_config(run_dir)
    cells = {}
    for engine in dict.fromkeys((own, *engines)):
        record = evaluate_bests(run_dir, "cpu", workers, engine, single_trial=True)
        cells[engine] = [r["velocity"] if r["valid"] else None for r in record.runs]
        print(f"{engine:<20} " + " ".join("invalid" if v is None else f"{v:.4f}" for v in cells[engine]), flush=True)
    return {"folder": str(run_dir), "robot": config.robot, "runs": config.runs, "own": own, "velocities": cells}


def shares(record: dict) -> dict[str, np.ndarray]:
    """{engine: each best's velocity there ÷ on its own engine} (an invalid trial keeps 0)."""
    own = np.array([np.nan if v is None else v for v in record["velocities"][record["own"]]])
    return {
        engine: np.array([0.0 if v is None else v for v in values]) / own
        for engine, values in record["velocities"].items()
    }


def markdown() -> str:
    lines = [
        "| bests (n) | evolved on | own speed (m/s) | " + " | ".join(ENGINES) + " |",
        "|---|---|---:|" + "---:|" * len(ENGINES),
    ]
    for path in sorted(RESULTS.glob("*.json")):
        record = json.loads(path.read_text())
        own = np.array([v for v in record["velocities"][record["own"]] if v is not None])
        kept = shares(record)
        cells = []
        for engine in ENGINES:
            s = kept.get(engine)
            s = None if s is None else s[np.isfinite(s)]
            if s is None or not len(s):
                cells.append("")
            elif engine == record["own"]:
                cells.append("1 (own)")
            else:
                cells.append(f"{s.mean():.2f} ± {s.std(ddof=1):.2f} ({s.min():.2f}–{s.max():.2f})")
        lines.append(
            f"| {path.stem} ({record['runs']}) | {record['own']} | {own.mean():.4f} ± {own.std(ddof=1):.4f} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("measure")
    p.add_argument("label", help="the row's name, e.g. quadruped-plain (results/transfer-table/LABEL.json)")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--workers", default=None)
    sub.add_parser("table")
    args = parser.parse_args(argv)
    if args.what == "table":
        print(markdown())
        return 0
    import warp as wp

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    record = measure(args.run_dir, args.workers)
    record["command"] = "benchmarks/transfer_table.py " + " ".join(argv if argv is not None else sys.argv[1:])
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"{args.label}.json"
    out.write_text(json.dumps(record, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
