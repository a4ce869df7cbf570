"""The fidelity table of docs/fidelity.md: scripted gaits and evolved bests, measured on
both physics engines under the settings that matter.

A column is an engine with its settings (contact softness, friction model, motor
semantics, the crawler's morphology); a cell is one velocity. Each column is one command
that writes its cells as JSON, and `table` assembles the Markdown table from them:

    .venv/bin/python benchmarks/fidelity_table.py gaits COLUMN        # every robot's scripted gaits
    .venv/bin/python benchmarks/fidelity_table.py bests COLUMN RUN_DIR...  # each run's best re-evaluated
    .venv/bin/python benchmarks/fidelity_table.py table               # the Markdown of the results so far
    .venv/bin/python benchmarks/fidelity_table.py columns             # the columns and their settings

Results go to benchmarks/results/fidelity-table/ (one JSON per command). Every run is
on the CPU and deterministic: each robot is its own world on MuJoCo-Warp and on Newton,
so a cell does not depend on the other gaits of its batch.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from gaits import GAITS, PHASE_GAITS, run_gaits  # noqa: E402

RESULTS = HERE / "results" / "fidelity-table"
ROBOT_FILES = {
    "crawler_both_arms_down": "crawler_both_arms_down",
    "crawler_arms_forward": str(HERE / "robots" / "crawler_arms_forward.yaml"),
}
ARM_PROPELS = 0.02  # m/s: an arm gait that propels (the bar, docs/fidelity.md)


@dataclass(frozen=True)
class Column:
    name: str
    backend: str
    changes: dict = field(default_factory=dict)
    decide: str = "period"  # or "turn_end": USSR's motor semantics (benchmarks/gaits.py)
    morphology: str | None = None  # the crawler rows on another robot file (ROBOT_FILES)
    note: str = ""

    @property
    def robots(self) -> tuple[str, ...]:
        return ("crawler",) if self.morphology else ("two_wheeler", "quadruped", "crawler")


MJ, FS, XP = "mujoco_warp", "newton_featherstone", "newton_xpbd"
COLUMNS = [
    Column("mj", MJ, note="MuJoCo-Warp, the project's default: elliptic cone, impratio 10, shell mu 0.5"),
    Column("mj_pyramid", MJ, {"cone": "pyramidal", "impratio": 1.0}, note="friction pyramid, impratio 1 (ODE's model)"),
    Column("mj_mu1", MJ, {"friction": 1.0}, note="shell friction 1.0 (USSR's mu)"),
    Column("mj_ussr", MJ, decide="turn_end", note="USSR's motor semantics: decide when the turn ends"),
    Column("fs", FS, note="Newton Featherstone, penalty contacts: ke 2e4 N/m, kd 200 N s/m, kf 200 N s/m"),
    Column("fs_soft", FS, {"contact_ke": 5.0e3, "contact_kd": 100.0}, note="softer contacts: ke 5e3 N/m, kd 100"),
    Column(
        "fs_grip",
        FS,
        {"contact_kf": 1000.0, "solver_substeps": 10},
        note="stiffer friction regularisation: kf 1000 N s/m (0.5 ms solver step)",
    ),
    Column("fs_mu1", FS, {"friction": 1.0}, note="shell friction 1.0 (USSR's mu)"),
    Column("fs_ussr", FS, decide="turn_end", note="USSR's motor semantics: decide when the turn ends"),
    Column("xpbd", XP, note="Newton XPBD: contacts and joints as position constraints"),
    Column(
        "fs_mm5",
        FS,
        {"mass_matrix_every": 5},
        note="Featherstone, mass matrix once per 5 ms physics step (the crawler experiment's; 2.6x cheaper)",
    ),
    Column(
        "fs_fast",
        FS,
        {"mass_matrix_every": 5, "collide_every": 5},
        note="Featherstone, mass matrix and contacts once per 5 ms physics step (5x cheaper)",
    ),
    Column(
        "fs_tile",
        FS,
        {"mass_matrix_every": 5, "tile_gemm": True},
        note="fs_mm5 with the mass matrix and its Cholesky factor by Warp's Tile API (Newton's use_tile_gemm)",
    ),
    Column("mj_both_down", MJ, morphology="crawler_both_arms_down", note="crawler_both_arms_down (USSR's other)"),
    Column("fs_both_down", FS, morphology="crawler_both_arms_down", note="crawler_both_arms_down on Featherstone"),
    Column(
        "mj_both_down_mu1",
        MJ,
        {"friction": 1.0},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, shell friction 1.0",
    ),
    Column(
        "mj_both_down_pyramid",
        MJ,
        {"cone": "pyramidal", "impratio": 1.0},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, friction pyramid and impratio 1",
    ),
    Column(
        "fs_both_down_grip",
        FS,
        {"contact_kf": 1000.0, "solver_substeps": 10},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, kf 1000 N s/m (0.5 ms solver step)",
    ),
    Column(
        "fs_both_down_mu1",
        FS,
        {"friction": 1.0},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, shell friction 1.0",
    ),
    Column(
        "fs_both_down_soft",
        FS,
        {"contact_ke": 5.0e3, "contact_kd": 100.0},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, softer contacts",
    ),
    Column(
        "fs_both_down_mm5",
        FS,
        {"mass_matrix_every": 5},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, mass matrix once per physics step (the crawler experiment's)",
    ),
    Column(
        "fs_both_down_fast",
        FS,
        {"mass_matrix_every": 5, "collide_every": 5},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, mass matrix and contacts once per physics step",
    ),
    Column(
        "fs_both_down_tile",
        FS,
        {"mass_matrix_every": 5, "tile_gemm": True},
        morphology="crawler_both_arms_down",
        note="crawler_both_arms_down, the crawler experiment's settings with the mass matrix by Warp's Tile API",
    ),
    Column("xpbd_both_down", XP, morphology="crawler_both_arms_down", note="crawler_both_arms_down on XPBD"),
    Column("mj_forward", MJ, morphology="crawler_arms_forward", note="arms ahead, axes along y (a Fig. 6 reading)"),
    Column("fs_forward", FS, morphology="crawler_arms_forward", note="arms ahead, axes along y, on Featherstone"),
]
BY_NAME = {c.name: c for c in COLUMNS}


def measure_gaits(column: Column, seconds: float, device: str = "cpu") -> dict:
    cells = {}
    for robot in column.robots:
        robot_file = ROBOT_FILES[column.morphology] if column.morphology else None
        gaits = GAITS[robot]
        for r in run_gaits(robot, gaits, seconds, column.backend, column.changes, robot_file, column.decide, device):
            cells[f"{robot}/{r['gait']}"] = r["velocity"]
    return cells


def measure_bests(column: Column, run_dirs: list[Path], device: str = "cpu") -> dict:
    from fgrn_warp.devices import init_warp
    from fgrn_warp.evo.run_folder import read_bests, read_config
    from fgrn_warp.sim.episode import EpisodeEvaluator

    init_warp(device)
    cells = {}
    for run_dir in run_dirs:
        config = read_config(run_dir)
        bests = read_bests(run_dir)
        sim = {**config.simulation, "backend": column.backend, **column.changes}
        evaluator = EpisodeEvaluator(
            config.robot,
            sim=sim,
            trial=config.trial.to_dict(),
            device=device,
            tilt_input=config.sensors.tilt_input,
            failed_modules=list(config.failed_modules),
        )
        result = evaluator.run([b.genome for _, b in bests], options=[b.fgrn for _, b in bests])
        for (run, best), v, ok in zip(bests, result.velocity, result.valid):
            cells[f"{config.robot}/best-{run:02d}"] = float(v) if ok else None
            cells[f"{config.robot}/best-{run:02d}/recorded"] = best.velocity
    return cells


def write(kind: str, column: Column, cells: dict, command: str, device: str = "cpu") -> Path:
    """The cells as RESULTS/KIND-COLUMN.json; measured on another device than the CPU,
    KIND-COLUMN@DEVICE.json (beside the table, which is the CPU's)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    where = "" if device == "cpu" else "@" + device.replace(":", "")
    out = RESULTS / f"{kind}-{column.name}{where}.json"
    record = {
        "column": column.name,
        "backend": column.backend,
        "changes": column.changes,
        "decide": column.decide,
        "morphology": column.morphology,
        "note": column.note,
        "command": command,
        "device": device,
        "cells": cells,
    }
    out.write_text(json.dumps(record, indent=1) + "\n")
    return out


def load_results() -> dict[str, dict[str, dict]]:
    """{kind: {column: record}} of every result file written so far."""
    found: dict[str, dict[str, dict]] = {"gaits": {}, "bests": {}}
    for path in sorted(RESULTS.glob("*.json")):
        kind, _, name = path.stem.partition("-")
        found.setdefault(kind, {})[name] = json.loads(path.read_text())
    return found


def _cell(v) -> str:
    return "invalid" if v is None else f"{v:.4f}"


def _gait_table(gaits: dict, cols: list[Column], robots: tuple[str, ...]) -> list[str]:
    lines = ["| gait | " + " | ".join(c.name for c in cols) + " |", "|---|" + "---:|" * len(cols)]
    for robot in robots:
        for g in GAITS[robot]:
            row = f"{robot}/{g.name}"
            values = [gaits[c.name]["cells"].get(row, "") for c in cols]
            lines.append(f"| {row} | " + " | ".join("" if v == "" else _cell(v) for v in values) + " |")
    return lines


def markdown() -> str:
    """The tables of docs/fidelity.md from the result files: the three robots' gaits
    under each engine and setting, the crawler's gaits on each morphology, then the
    bests' mean ± sd per robot."""
    found = load_results()
    gaits = found["gaits"]
    settings = [c for c in COLUMNS if c.name in gaits and not c.morphology]
    shapes = [c for c in COLUMNS if c.name in gaits and c.morphology]
    lines = _gait_table(gaits, settings, ("two_wheeler", "quadruped", "crawler"))
    if shapes:
        lines += ["", *_gait_table(gaits, shapes, ("crawler",))]
    bests = found["bests"]
    if bests:
        bcols = [c for c in COLUMNS if c.name in bests]
        lines += ["", "| bests of Experiment 1 (mean ± sd, n) | " + " | ".join(c.name for c in bcols) + " |"]
        lines.append("|---|" + "---:|" * len(bcols))
        for robot in ("two_wheeler", "quadruped", "crawler"):
            row = []
            for c in bcols:
                v = [x for k, x in bests[c.name]["cells"].items() if k.startswith(f"{robot}/best-") and "/rec" not in k]
                ok = [x for x in v if x is not None]
                row.append(f"{np.mean(ok):.4f} ± {np.std(ok, ddof=1):.4f} ({len(ok)})" if len(ok) > 1 else "")
            lines.append(f"| {robot} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("gaits")
    p.add_argument("column", choices=list(BY_NAME))
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--device", default="cpu", help="Warp device (default cpu; cuda:0 writes KIND-COLUMN@cuda0.json)")
    p = sub.add_parser("bests")
    p.add_argument("column", choices=list(BY_NAME))
    p.add_argument("run_dirs", nargs="+", type=Path)
    p.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    sub.add_parser("table")
    sub.add_parser("columns")
    p = sub.add_parser("phase", help="the crawler shoulder-phase gaits (PHASE_GAITS) per column, printed")
    p.add_argument("columns", nargs="+", choices=list(BY_NAME))
    p.add_argument("--seconds", type=float, default=50.0)
    args = parser.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    warnings.filterwarnings("ignore", module="newton")
    command = "benchmarks/fidelity_table.py " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.what == "columns":
        for c in COLUMNS:
            print(f"{c.name:<14} {c.backend:<20} {json.dumps(c.changes):<48} {c.decide:<9} {c.note}")
    elif args.what == "table":
        print(markdown())
    elif args.what == "phase":
        for name in args.columns:
            c = BY_NAME[name]
            rows = run_gaits("crawler", PHASE_GAITS["crawler"], args.seconds, c.backend, c.changes,
                             ROBOT_FILES.get(c.morphology), c.decide)  # fmt: skip
            if name == args.columns[0]:
                print("| column | " + " | ".join(r["gait"] for r in rows) + " |")
                print("|---|" + "---:|" * len(rows))
            print(f"| {name} | " + " | ".join(_cell(r["velocity"]) for r in rows) + " |", flush=True)
    elif args.what == "gaits":
        column = BY_NAME[args.column]
        cells = measure_gaits(column, args.seconds, args.device)
        print(f"wrote {write('gaits', column, cells, command, args.device)}")
    else:
        column = BY_NAME[args.column]
        cells = measure_bests(column, args.run_dirs, args.device)
        print(f"wrote {write('bests', column, cells, command, args.device)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
