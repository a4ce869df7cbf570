"""What a report reads from run folders: config, generations.csv and the best files."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgrn_warp.config import ExperimentConfig
from fgrn_warp.errors import RunFolderError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import AFTER_KEYS, SELECT_ALL, STATE, read_state, table3_numbers

CONTINUED_KEY, SCRATCH_KEY = AFTER_KEYS[0], AFTER_KEYS[2]  # after 30 more generations, broken; from scratch


@dataclass
class RunFolderRecord:
    folder: Path
    config: ExperimentConfig
    rows: list[dict]  # generations.csv
    best: list[rf.BestOfRun]  # run-NN/best.json, per run
    generations_done: int
    # reevaluated.json where it re-evaluated exactly these bests (None: absent or stale)
    reevaluation: rf.Reevaluation | None = None

    @property
    def best_velocity(self) -> np.ndarray:
        """(runs,) the best velocity each run ever evaluated."""
        return np.array([b.velocity for b in self.best], dtype=np.float64)

    @property
    def complete(self) -> bool:
        return self.generations_done >= self.config.ga.generations

    def per_generation(self, column: str) -> np.ndarray:
        """`column` of generations.csv as (runs, generations_done)."""
        table = np.full((self.config.runs, self.generations_done), np.nan)
        for row in self.rows:
            if row["generation"] < self.generations_done:
                table[row["run"], row["generation"]] = row[column]
        return table


def load_run_folder(folder: str | Path) -> RunFolderRecord:
    """A run folder, complete or not; errors name the folder and the file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such run folder")
    run_folder = rf.RunFolder(folder)
    config = run_folder.config()
    run_folder.manifest()
    rows = run_folder.generations()
    done = 1 + max((r["generation"] for r in rows), default=-1)
    if len(rows) != done * config.runs:
        raise RunFolderError(
            f"{folder / rf.GENERATIONS}: {len(rows)} rows for {done} generations of {config.runs} runs"
        )
    best = [run_folder.best(run) for run in range(config.runs)]
    return RunFolderRecord(folder, config, rows, best, done, run_folder.reevaluation(best))


def group_by_experiment(records: list[RunFolderRecord]) -> dict[str, list[RunFolderRecord]]:
    """Folders of the same experiment (same config apart from seed, runs and device) pool
    their runs, labelled by the experiment name; a name used with different settings
    gets the first folder's name added to its label."""
    groups: dict[str, list[RunFolderRecord]] = {}
    for record in records:
        groups.setdefault(_settings_key(record.config), []).append(record)
    names = [group[0].config.name for group in groups.values()]
    labelled = {}
    for group in groups.values():
        name = group[0].config.name
        labelled[name if names.count(name) == 1 else f"{name} [{group[0].folder.name}]"] = group
    return labelled


def _settings_key(config: ExperimentConfig) -> str:
    settings = {k: v for k, v in config.to_dict().items() if k not in ("seed", "runs", "device", "evaluation")}
    return json.dumps(settings, sort_keys=True)


def pooled(group: list[RunFolderRecord], column: str) -> np.ndarray:
    """`column` per generation, the runs of all folders stacked: (runs, generations),
    cut to the generations every folder has done."""
    done = min(r.generations_done for r in group)
    return np.concatenate([r.per_generation(column)[:, :done] for r in group], axis=0)


# ---- Experiment 2 (module failure): an experiment2-<digest>/ folder -------------------------


@dataclass
class FailureRecord:
    """An Experiment 2 folder (`fgrn_warp.experiments.failure`): its experiment2.json,
    the child run folders started so far, and the Experiment 1 folders it came from."""

    folder: Path
    state: dict
    continuations: list[RunFolderRecord]
    scratch: RunFolderRecord | None
    sources: list[Path]

    @property
    def complete(self) -> bool:
        return bool(self.state.get("complete"))

    @property
    def selects_all(self) -> bool:
        """Made with `failure --select all`: every run continued, not the paper's arm users."""
        return self.state["settings"].get("select") == SELECT_ALL

    @property
    def table3(self) -> dict:
        """Table 3's numbers: the final ones, or those known so far (the ablation's, and
        the continuation and from-scratch runs' best so far while they run)."""
        if self.state.get("table3"):
            return self.state["table3"]
        numbers = table3_numbers(self.state)
        if self.continuations:
            numbers[CONTINUED_KEY] = float(np.mean(np.concatenate([r.best_velocity for r in self.continuations])))
        if self.scratch is not None:
            numbers[SCRATCH_KEY] = float(np.mean(self.scratch.best_velocity))
        return numbers


def failure_folder_of(folder: str | Path) -> Path | None:
    """The Experiment 2 folder that `folder` is, or is a child run folder of; else None."""
    folder = Path(folder)
    for candidate in (folder, folder.parent):
        if (candidate / STATE).is_file():
            return candidate
    return None


def load_failure_record(folder: str | Path) -> FailureRecord:
    folder = Path(folder)
    state = read_state(folder)
    if state is None:
        raise RunFolderError(f"{folder}: not an Experiment 2 folder (no experiment2.json)")
    continuations, scratch = [], None
    try:
        for child in state["children"]:
            if child.get("folder") is None:
                continue  # not started yet
            if not (folder / child["folder"] / rf.GENERATIONS).is_file():
                continue  # started, no generation done yet
            record = load_run_folder(folder / child["folder"])
            if child["kind"] == "continuation":
                continuations.append(record)
            else:
                scratch = record
        sources = [Path(p) for p in state["settings"]["sources"]]
    except (KeyError, TypeError) as exc:
        raise RunFolderError(f"{folder / 'experiment2.json'}: corrupt experiment record: {exc}") from None
    return FailureRecord(folder, state, continuations, scratch, sources)
