"""Each run's best genome re-evaluated alone on the CPU: the figure a report cites
(`python -m fgrn_warp reevaluate RUN_DIR…`, `report --reevaluate`).

A run records as its best the highest velocity it ever evaluated. Where the physics
gives a genome a different velocity from one trial to the next (CUDA, where MuJoCo-Warp
is not deterministic run to run, and MuJoCo C, where a robot's result moves with its
slot in the batch) that is the luckiest of noisy samples, above what the genome walks.
On the CPU the default backend gives each robot its own world at the origin: one
trial is the genome's velocity, the same at any slot and on any run.
`reevaluate(folder)` runs each best once more there (with the rules it was evolved
under and the run's failed modules) and writes `reevaluated.json`
(`fgrn_warp.evo.run_folder.Reevaluation`) beside the bests; the report reads it.
`backend` re-evaluates on another physics engine than the folder's, e.g. the default
backend for bests that a MuJoCo C run recorded (the record names the engine).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from fgrn_warp.engines import on_backend
from fgrn_warp.errors import RunFolderError
from fgrn_warp.evaluators import close_evaluators, make_evaluator
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.robust import RobustSettings
from fgrn_warp.sim.config import Backend, SimConfig


def _config(folder: Path, backend: str | None):
    """The folder's experiment config, its simulation section with `backend` where given,
    and the resolved SimConfig (a bad backend is a ConfigError naming the folder)."""
    config = rf.read_config(folder)
    if backend is not None:
        config = replace(config, simulation=on_backend(config.simulation, backend))
    source = f"{folder / rf.CONFIG}: simulation" + (f" with backend {backend!r}" if backend is not None else "")
    return config, SimConfig.from_dict(config.simulation, source=source, trial=config.trial)


def backend_label(folder: str | Path, backend: str | None = None) -> str:
    """The engine a re-evaluation of `folder` runs, in the words its record keeps
    (`Reevaluation.backend`): `backend`, else the folder's."""
    return _config(Path(folder), backend)[1].backend.label


def reevaluate(folder: str | Path, device: str = "cpu", workers=None, backend: str | None = None) -> rf.Reevaluation:
    """Evaluate every run's best of `folder` once more on `device` (and `backend`, default
    the folder's) and write reevaluated.json; returns the record. A folder without a
    best for every run is a RunFolderError naming it."""
    record = evaluate_bests(folder, device, workers, backend)
    record.write(Path(folder))
    return record


def evaluate_bests(
    folder: str | Path, device: str = "cpu", workers=None, backend: str | None = None, single_trial: bool = False
) -> rf.Reevaluation:
    """What `reevaluate` records, without writing it (e.g. the bests on another engine:
    benchmarks/transfer_table.py); `single_trial`: the paper's one unperturbed trial
    even where the folder's fitness is the mean of perturbed ones (its `robust` section)."""
    folder = Path(folder)
    config, sim = _config(folder, backend)
    if single_trial:
        config = replace(config, robust=RobustSettings())
    bests = [b for _, b in rf.read_bests(folder)]
    missing = sorted(set(range(config.runs)) - {b.run for b in bests})
    if missing:
        raise RunFolderError(f"{folder}: no best.json for run(s) {missing} yet; nothing to re-evaluate")
    config = replace(config, device=device)
    evaluator = make_evaluator(config, workers=workers)
    try:
        genomes, options = [b.genome for b in bests], [b.fgrn for b in bests]
        if sim.backend is Backend.MUJOCO_CPU:  # one MuJoCo world holds the batch: each robot in a batch of one
            results = [evaluator.evaluate([g], options=[o]) for g, o in zip(genomes, options)]
            outcomes = [(r.velocity[0], r.valid[0], r.reasons[0]) for r in results]
        else:  # each robot its own world: the batch gives each what it gives alone
            result = evaluator.evaluate(genomes, options=options)
            outcomes = list(zip(result.velocity, result.valid, result.reasons))
    finally:
        close_evaluators([evaluator])
    return rf.Reevaluation(
        device=str(getattr(evaluator, "device_name", device)),
        backend=str(getattr(evaluator, "backend_name", sim.backend.value)),
        created=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        runs=tuple(
            {
                "run": b.run,
                "genome_sha256": rf.genome_digest(b.genome),
                "recorded": b.velocity,
                "velocity": float(v),
                "valid": bool(ok),
                "reason": why,
            }
            for b, (v, ok, why) in zip(bests, outcomes)
        ),
    )


__all__ = ["backend_label", "evaluate_bests", "reevaluate"]
