"""Robustness to a module failing in the middle of a trial (docs/experiments.md,
"Robustness"): each run's best controller (`run-NN/best.json`) intact and with each
module failed in turn `at_s` seconds into the trial (docs/atron.md §6: its hinge holds
where it is, its cell stops), all trials of a folder in one batch with a per-world
failure mask. The record is `fgrn_warp.experiments.record.Robustness`; the table and
the heat map are `fgrn_warp.report.robustness`'s, written by the command line.

"Intact" is every module working: a folder's own `failed_modules` (Experiment 2's
children) are repaired here, so that every run is measured against the same robot.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from fgrn_warp.engines import on_backend
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.evaluators import close_evaluators, make_evaluator
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import Robustness
from fgrn_warp.robot.morphology import load_robot

DEFAULT_AT_S = 25.0  # half of the paper's 50 s trial


def folder_bests(folder: str | Path):
    """A run folder's config and the best of every one of its runs (`run-NN/best.json`),
    read without simulating; a missing folder or best is a RunFolderError naming it."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such run folder")
    config = rf.read_config(folder)
    bests = dict(rf.read_bests(folder))
    missing = [run for run in range(config.runs) if run not in bests]
    if missing:
        raise RunFolderError(
            f"{folder}: run {missing[0]} has no best.json yet ({rf.best_path(folder, missing[0])} is missing); "
            "measure a folder once every run has finished generation 0"
        )
    return config, [bests[run] for run in range(config.runs)]


def check_folder(folder: str | Path, at_s: float):
    """The folder's config and its bests (`folder_bests`), and `at_s` inside its trial;
    errors name the folder and the field."""
    config, bests = folder_bests(folder)
    if not 0 <= at_s < config.trial.duration_s:
        raise ConfigError(
            f"--at-s {at_s:g}: outside the trial of {folder} (field 'failure.at_s' must be ≥ 0 and less than its "
            f"trial.duration_s, {config.trial.duration_s:g} s)"
        )
    return config, bests


def measure_robustness(
    folder: str | Path, at_s: float = DEFAULT_AT_S, device=None, workers=None, backend: str | None = None
) -> Robustness:
    """The record of one run folder (`check_folder` first, so bad input stops before
    any simulation), on the folder's engine or `backend`."""
    config, bests = check_folder(folder, at_s)
    config = replace(config, simulation=on_backend(config.simulation, backend))
    modules = tuple(m.name for m in load_robot(config.robot).modules)
    spec = replace(EvaluatorSpec.of_config(config, device=device), failed_modules=(), failure_at_s=float(at_s))
    evaluator = make_evaluator(spec, workers)
    try:
        genomes, masks = [], []
        for best in bests:
            for failed in [None, *modules]:
                genomes.append(best.genome)
                masks.append([name == failed for name in modules])
        result = evaluator.evaluate(genomes, failed=np.array(masks, dtype=bool))
    finally:
        close_evaluators([evaluator])
    outcomes = iter(zip(result.velocity.tolist(), result.valid.tolist(), result.reasons))
    runs = []
    for run, best in enumerate(bests):
        velocity, ok, why = next(outcomes)
        entry = {"run": run, "recorded": best.velocity, "intact": velocity, "failed": {}, "invalid": {}}
        if not ok:
            entry["invalid"]["intact"] = why or "invalid"
        for name in modules:
            velocity, ok, why = next(outcomes)
            entry["failed"][name] = velocity
            if not ok:
                entry["invalid"][name] = why or "invalid"
        runs.append(entry)
    return Robustness(
        folder=Path(folder).name,  # the record lives in the folder: no path in it
        experiment=config.name,
        robot=config.robot,
        at_s=float(at_s),
        modules=modules,
        device=str(evaluator.device_name),
        runs=tuple(runs),
    )
