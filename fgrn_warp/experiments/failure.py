"""Experiment 2 of docs/experiments.md (Fig. 7, Table 3): the crawler with a failed arm.

From the crawler run folders of Experiment 1:
1. ablate every run's best controller (`ablation`) and classify it;
2. select the "mainly arms" runs whose intact velocity is above the average of all
   runs (`select="all"`: every run, a variant for runs that use no arm); each
   selected run's more important arm is disabled (`--arm` forces one arm for all) and
   its velocity measured broken (that number comes from the ablation);
3. continue evolution with that arm failed (`failed_modules: [arm]`, `continue_from`
   the selected runs, `ga.generations: 31` = 30 more), one child run folder per
   (source folder, arm); evaluate the new best controllers broken and repaired;
4. evolve `runs` runs from scratch with one arm failed (none with `runs=0`): the arm
   chosen most often in step 2 (ties and no selection: the arm with the larger summed
   loss over all runs, then the first in the robot file).

Everything lives in `OUT/experiment2-<digest>/` (digest of the arguments that define
the experiment, the sources by name, so the same command finds the same folder in any
clone): `experiment2.json` (the state, `fgrn_warp.experiments.record.Experiment2`,
written whole after each step: the ablation, the selection, the child folders, each
named before it is made, Table 3) and the child run folders. Re-running the same
command reuses the recorded ablation and resumes the recorded child folders.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import Counter
from collections.abc import Callable, Sequence
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fgrn_warp.config import ExperimentConfig, check_robot
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import Evolution, load_evolution, resume_evolution, start_evolution
from fgrn_warp.evo.listeners import Checkpointer, Listener, drive
from fgrn_warp.experiments.ablation import BestControllers, ablate, masked_batch, read_best_controllers
from fgrn_warp.experiments.record import (
    MAINLY_ARMS,
    RULE,
    SELECT_ALL,
    SELECT_ARM_USERS,
    STATE,
    Experiment2,
    RunAblation,
    table3_numbers,
)
from fgrn_warp.folders import check_writable, hold

SELECTIONS = {
    SELECT_ARM_USERS: "selected = mainly-arms runs whose intact velocity is above the average of all runs",
    SELECT_ALL: "selected = every run (--select all; the paper selects the mainly-arms runs above the average)",
}


@dataclass(frozen=True)
class FailureSettings:
    """What defines an experiment 2: the same settings find the same folder."""

    sources: tuple[str, ...]  # resolved Experiment 1 run folders, sorted
    generations: int = 31  # of each continuation, its generation 0 included: 30 more
    runs: int = 10  # from scratch
    seed: int | None = None  # from scratch; None: the first source's seed + 1
    arm: str | None = None  # None: each selected run's more important arm
    select: str = SELECT_ARM_USERS  # SELECTIONS: the paper's rule, or every run

    def to_dict(self) -> dict:
        data = {"sources": list(self.sources), **{k: getattr(self, k) for k in ("generations", "runs", "seed", "arm")}}
        if self.select != SELECT_ARM_USERS:  # the paper's rule keeps the records (and digests) made before it
            data["select"] = self.select
        return data

    def identity(self) -> dict:
        """The settings without where the sources are: their folder names, not their paths."""
        return {**self.to_dict(), "sources": sorted(Path(f).name for f in self.sources)}

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:10]


def settings_for(
    folders: list[str | Path],
    generations: int = 31,
    runs: int = 10,
    seed: int | None = None,
    arm: str | None = None,
    select: str = SELECT_ARM_USERS,
) -> FailureSettings:
    if not folders:
        raise ConfigError("failure: give the crawler run folders of Experiment 1 (e.g. runs/crawler-*)")
    for name, value, least in (("--generations", generations, 1), ("--runs", runs, 0), ("--seed", seed, 0)):
        if value is not None and value < least:
            raise ConfigError(f"failure: {name} must be ≥ {least}, got {value}")
    if select not in SELECTIONS:
        raise ConfigError(f"failure: --select must be one of {', '.join(SELECTIONS)}, got {select!r}")
    sources = sorted(dict.fromkeys(str(Path(f).resolve()) for f in folders))
    seed = None if runs == 0 else seed  # no run from scratch: its seed defines nothing
    return FailureSettings(tuple(sources), generations, runs, seed, arm, select)


def experiment_folder(out: str | Path, settings: FailureSettings) -> Path:
    return Path(out) / f"experiment2-{settings.digest()}"


# ---- checking the sources (nothing written) ------------------------------------------------


def check_sources(settings: FailureSettings) -> list[BestControllers]:
    """Experiment 1 folders: finished crawler runs without failed modules, one robot."""
    sources = []
    for folder in settings.sources:
        controllers = read_best_controllers(folder)
        if controllers.config.failed_modules:
            raise ConfigError(
                f"{folder}: its runs had modules {list(controllers.config.failed_modules)} failed; experiment 2 "
                "starts from Experiment 1 folders (no failed modules)"
            )
        done = load_evolution(folder)
        if not done.complete:
            raise RunFolderError(
                f"{folder}: stopped at generation {done.generation} of {done.config.ga.generations}; finish it first "
                f"(python -m fgrn_warp resume {folder})"
            )
        sources.append(controllers)
    robots = {s.config.robot for s in sources}
    if len(robots) > 1:
        raise ConfigError(
            f"failure: the run folders are of different robots ({', '.join(sorted(robots))}); give the folders of "
            "one crawler experiment"
        )
    if settings.arm is not None:
        sources[0].roles.check_arm(settings.arm, "failure --arm")
    return sources


# ---- step 2: selection ---------------------------------------------------------------------


def select_runs(
    ablations: list[RunAblation], arm: str | None = None, select: str = SELECT_ARM_USERS
) -> tuple[float, list[RunAblation], dict[str, str]]:
    """The average intact velocity of all runs, the "mainly arms" runs above it (every
    run with `select="all"`), and each one's arm to disable (keyed by (folder, run))."""
    average = float(np.mean([a.intact for a in ablations]))
    if select == SELECT_ALL:
        selected = list(ablations)
    else:
        selected = [a for a in ablations if a.classification.label == MAINLY_ARMS and a.intact > average]
    arms = {(a.folder, a.run): arm or a.classification.important_arm for a in selected}
    return average, selected, arms


def scratch_arm(
    ablations: list[RunAblation], arms: dict[str, str], robot_arms: tuple[str, ...], forced: str | None
) -> str:
    """The arm chosen most often; ties (or none chosen): larger summed loss over all runs, then file order."""
    if forced is not None:
        return forced
    count = Counter(arms.values())
    loss = {n: sum(max(0.0, a.intact - a.frozen[n]) for a in ablations) for n in robot_arms}
    return max(robot_arms, key=lambda n: (count[n], loss[n], -robot_arms.index(n)))


# ---- the child run folders -----------------------------------------------------------------


def plan_children(
    sources: list[BestControllers],
    selected: list[RunAblation],
    arms: dict[str, str],
    scratch: str,
    settings: FailureSettings,
    device: str | None,
) -> list[dict]:
    """One continuation per (source folder, arm), in folder then robot order, then the
    scratch runs (if any); each named its run folder (its config checked on the way)."""
    children = [
        {"kind": "continuation", "source": str(s.folder), "arm": arm, "runs": runs}
        for s in sources
        for arm in s.roles.arms
        if (runs := [a.run for a in selected if a.folder == str(s.folder) and arms[(a.folder, a.run)] == arm])
    ]
    if settings.runs:
        seed = settings.seed if settings.seed is not None else sources[0].config.seed + 1
        children.append({"kind": "scratch", "source": str(sources[0].folder), "arm": scratch, "runs": settings.runs})
        children[-1]["seed"] = seed
    stamp, names = time.strftime("%Y%m%d-%H%M%S", time.localtime()), []
    for child in children:
        config = child_config(child, {s.folder.name: s for s in sources}, settings, device)
        name = f"{config.name}-{stamp}-s{config.seed}"
        names.append(name if name not in names else f"{name}-{len(names)}")
        child["folder"] = names[-1]
    return children


def child_config(child: dict, by_name: dict, settings: FailureSettings, device: str | None) -> ExperimentConfig:
    """A child's config: its source's, with its arm failed, continuing the source's runs
    `child["runs"]` for `settings.generations` or evolving `child["runs"]` from scratch."""
    source, arm = by_name[Path(child["source"]).name], child["arm"]
    continued, data = child["kind"] == "continuation", source.config.to_dict()
    data.update(
        name=f"{source.config.name}_{arm}_{'continued' if continued else 'scratch'}",
        failed_modules=[arm],
        runs=len(child["runs"]) if continued else child["runs"],
        seed=data["seed"] if continued else child["seed"],
        device=device if device is not None else data["device"],
        continue_from={"run_folder": str(source.folder), "runs": list(child["runs"])} if continued else None,
    )
    if continued:
        data["ga"]["generations"] = settings.generations
    what = f"{source.folder} runs {child['runs']} continued" if continued else f"{child['runs']} runs from scratch"
    config = ExperimentConfig.from_dict(data, source=f"experiment 2: {what} with {arm} failed")
    check_robot(config)
    return config


# ---- the whole experiment ------------------------------------------------------------------


def run_failure(
    settings: FailureSettings,
    out: str | Path = "runs",
    device: str | None = None,
    stop_after: int | None = None,
    evaluator_for: Callable[[ExperimentConfig], object] | None = None,
    log: Callable[[str], None] = print,
    progress: Callable | None = None,
    argv: list[str] | None = None,
    listeners: Sequence[Listener] = (Checkpointer(),),
) -> Path:
    """Do (or continue) the whole experiment; returns its folder. Every check comes before
    the first write; `stop_after` stops each child run after that generation (the same
    call continues). `evaluator_for(config)` builds an evaluator (default: the episode's);
    each child evolution runs with `listeners` and, where given, `progress(evolution)`,
    a context manager that is a listener too (the `evolve` command's display)."""
    evaluator_for = evaluator_for or make_evaluator
    sources = check_sources(settings)
    by_name = {s.folder.name: s for s in sources}
    folder = experiment_folder(out, settings)
    path = folder / STATE
    with ExitStack() as held:  # the experiment's folder, held while it is written (from its making on)
        held.enter_context(hold(folder))
        if folder.is_dir():
            check_writable(folder)
        record = Experiment2.read(folder)
        if record is None:
            record = _begin(folder, settings, sources, device, evaluator_for, log)
            held.enter_context(hold(folder))
        else:
            check_recorded(record, by_name, path)
            log(f"experiment 2 folder: {folder} (continuing)")

        complete = True
        for child in record.children:
            label = f"{child['kind']} with {child['arm']} failed"
            evolution = child_evolution(folder, child, by_name, settings, device, evaluator_for, argv)
            if evolution is None:
                log(f"{label}: {folder / child['folder']} complete")
                continue
            if not evolution.complete:
                log(
                    f"{label}: {evolution.folder}, generation {evolution.generation} of "
                    f"{evolution.config.ga.generations}"
                )
            with nullcontext() if progress is None or evolution.complete else progress(evolution) as display:
                drive(evolution, [*listeners, *([display] if display is not None else [])], stop_after)
            complete = complete and evolution.complete

        if not complete:
            log(f"stopped; run the same command again to continue ({path})")
        elif record.results is None:
            record = replace(record, results=final_results(record, folder, device, evaluator_for))
            record = replace(record, table3=table3_numbers(record.to_dict()))
            rf.atomic_write_json(path, record.to_file(folder))
    return folder


def _begin(folder: Path, settings: FailureSettings, sources, device, evaluator_for, log) -> Experiment2:
    """A new experiment: the sources' ablation, the runs selected and the children planned,
    recorded in a new `folder`."""
    ablations = ablate(sources, device=device, evaluator_for=evaluator_for)
    average, selected, arms = select_runs(ablations, settings.arm, settings.select)
    scratch = scratch_arm(ablations, arms, sources[0].roles.arms, settings.arm)
    record = Experiment2(
        settings=settings.to_dict(),
        rule=RULE,
        selection_rule=SELECTIONS[settings.select],
        ablation=tuple(a.to_dict() for a in ablations),
        average=average,
        selected=tuple({"folder": a.folder, "run": a.run, "arm": arms[(a.folder, a.run)]} for a in selected),
        children=tuple(plan_children(sources, selected, arms, scratch, settings, device)),
    )
    folder.mkdir(parents=True, exist_ok=True)
    rf.atomic_write_json(folder / STATE, record.to_file(folder))
    log(f"experiment 2 folder: {folder}")
    rule = "every run" if settings.select == SELECT_ALL else f"mainly arms, above the average {average:.4f} m/s"
    log(
        f"{len(selected)} of {len(ablations)} runs selected ({rule}); "
        + (f"from scratch with {scratch} failed" if settings.runs else "none from scratch (--runs 0)")
    )
    return record


def child_evolution(
    folder: Path, child: dict, by_name: dict, settings: FailureSettings, device, evaluator_for, argv
) -> Evolution | None:
    """A child's Evolution: begun where it has no state yet, else resumed; None once reported."""
    child_folder = folder / child["folder"]
    if not rf.RunFolder(child_folder).begun:  # named in the record, never begun
        config = child_config(child, by_name, settings, device)
        return start_evolution(config, folder, evaluator_for(config), argv=argv, name=child["folder"])
    try:
        if load_evolution(child_folder).complete and rf.RunFolder(child_folder).summarised:
            return None
        return resume_evolution(child_folder, evaluator_for, device=device, argv=argv)
    except RunFolderError as exc:
        raise RunFolderError(f"{folder / STATE}: child run folder {child['folder']}: {exc}") from exc


def check_recorded(record: Experiment2, by_name: dict[str, BestControllers], path: Path) -> None:
    """The source folders' best controllers are those the record's ablation measured (a
    source resumed or extended since has other bests: the record is stale)."""
    for entry in record.ablation:
        source = by_name.get(Path(entry["folder"]).name)
        now = None if source is None or entry["run"] >= len(source.recorded) else source.recorded[entry["run"]]
        if now != entry["recorded"]:
            raise RunFolderError(
                f"{path}: recorded for {entry['folder']} run {entry['run']} with best velocity {entry['recorded']}, "
                f"but its best.json now holds {now}; the source changed since (extended?): use another --out"
            )


def final_results(record: Experiment2, folder: Path, device: str | None, evaluator_for) -> dict:
    """Each continuation run's new best controller broken and repaired (one batch per
    simulator settings), and the scratch runs' best velocities (evaluated broken)."""
    groups: dict[str, list] = {}
    for child in (c for c in record.children if c["kind"] == "continuation"):
        best = read_best_controllers(folder / child["folder"])
        config = best.config if device is None else replace(best.config, device=device)
        key = [config.robot, config.simulation, config.trial.to_dict(), config.sensors.to_dict(), config.device]
        groups.setdefault(json.dumps(key, sort_keys=True), []).append((child, best, config))
    continued = []
    for group in groups.values():
        evaluator = evaluator_for(replace(group[0][2], failed_modules=()))
        bests = [best for _, best, _ in group]
        repaired = [replace(best, config=replace(best.config, failed_modules=())) for best in bests]
        outcomes = masked_batch([(b, run, ()) for b in bests + repaired for run in range(b.config.runs)], evaluator)
        runs = [(child, best, run) for child, best, _ in group for run in range(best.config.runs)]
        for (child, best, run), broken, fixed in zip(runs, outcomes, outcomes[len(runs) :]):
            continued.append(
                {"folder": child["folder"], "source": child["source"], "source_run": child["runs"][run], "run": run}
                | {"arm": child["arm"], "recorded": best.recorded[run], "broken": broken[0], "repaired": fixed[0]}
                | {"invalid": {n: why for n, (_, why) in (("broken", broken), ("repaired", fixed)) if why}}
            )
    scratch = next((c for c in record.children if c["kind"] == "scratch"), None)
    if scratch is not None:
        best = read_best_controllers(folder / scratch["folder"])
        scratch = {"folder": scratch["folder"], "arm": scratch["arm"], "best": best.recorded}
    return {"continued": continued, "scratch": scratch}


__all__ = ["FailureSettings", "settings_for", "run_failure", "experiment_folder"]
