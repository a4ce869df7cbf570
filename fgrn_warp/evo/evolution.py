"""Evolution of several independent runs, batched, in a run folder, with exact resume.

`start_evolution` makes a run folder whose checkpoint holds the whole state at once
(`fgrn_warp.evo.state`: config, seeds' RNG states, generation 0's genomes);
`resume_evolution` takes a folder's state back, to its end or further. `Evolution.run()`
does generation after generation: every run's children go to the evaluator in one batch
(runs × children), the state moves on by `accept`, and a listener saves it
(`fgrn_warp.evo.listeners.Checkpointer`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

from fgrn_warp.config import ExperimentConfig, with_backend
from fgrn_warp.errors import RunFolderError
from fgrn_warp.evaluation import Evaluator, check_result
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.ga import GenerationStats
from fgrn_warp.evo.state import EvolutionState, accept, new_state, propose, run_seed_sequence
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.provenance import provenance

__all__ = ["Evolution", "load_evolution", "resume_evolution", "run_seed_sequence", "start_evolution"]


class Evolution:
    """One sitting of a run folder's evolution: its state, its evaluator, when it began."""

    def __init__(self, folder: str | Path, state: EvolutionState, evaluator: Evaluator | None = None):
        self.folder = Path(folder)
        self.state = state
        self.evaluator = evaluator
        self.began = time.monotonic()

    config = property(lambda self: self.state.config)
    generation = property(lambda self: self.state.generation)  # the next to make
    complete = property(lambda self: self.state.complete)
    runs = property(lambda self: self.state.runs)  # tuple[RunState, ...]
    history = property(lambda self: self.state.history)  # generations.csv's rows

    def run(self, stop_after: int | None = None) -> Iterator[list[GenerationStats]]:
        """Evolve to the configured generations (or through `stop_after`), yielding each
        generation's stats; it writes nothing (its listeners do: `fgrn_warp.evo.listeners`)."""
        last = self.config.ga.generations - 1 if stop_after is None else min(stop_after, self.config.ga.generations - 1)
        while self.generation <= last:
            yield self.step()

    def step(self) -> list[GenerationStats]:
        """Make, evaluate (one batch for all runs) and select one generation: ask, then tell."""
        proposal = propose(self.state)
        started = time.perf_counter()
        result = check_result(self.evaluator.evaluate(proposal.genomes), len(proposal.genomes), self.evaluator)
        self.state, stats = accept(self.state, proposal, result, time.perf_counter() - started)
        return stats


def start_evolution(
    config: ExperimentConfig,
    out: str | Path,
    evaluator: Evaluator,
    argv: list[str] | None = None,
    name: str | None = None,
) -> Evolution:
    """A new run folder under `out` (named `name`, else by the config and the time), its
    checkpoint the state before generation 0, ready to `run()` with `evaluator` (built by
    the caller: its errors, and a `continue_from` folder's, come before any write)."""
    initial = None if config.continue_from is None else source_populations(config)
    config = with_backend(config, getattr(evaluator, "backend", None))  # the folder records its engine
    folder = rf.new_run_folder(out, config) if name is None else Path(out) / name
    folder.mkdir(parents=True, exist_ok=True)
    if config.continue_from is not None:  # the source, relative to this folder (not needed again)
        source = os.path.relpath(Path(config.continue_from.run_folder).resolve(), folder.resolve())
        config = replace(config, continue_from=replace(config.continue_from, run_folder=source))
    session = rf.session_record(evaluator.device_name, 0, argv, folder, getattr(evaluator, "note", None))
    state = new_state(config, initial, rf.portable(config.source, folder), provenance(), (session,))
    state.write(folder)
    return Evolution(folder, state, evaluator)


def source_populations(config: ExperimentConfig) -> list[list[Genome]]:
    """The final populations of the runs `config.continue_from` names, in order."""
    source = config.continue_from
    where = f"{config.source}: field 'continue_from.run_folder'"
    try:
        done = load_evolution(source.run_folder)
    except RunFolderError as exc:  # the source folder's own error, after the field that names it
        raise RunFolderError(f"{where}: {exc}") from exc
    if not done.complete:
        raise RunFolderError(
            f"{where}: {source.run_folder} stopped at generation {done.generation} of {done.config.ga.generations}; "
            "resume it first"
        )
    chosen = list(range(done.config.runs)) if source.runs is None else list(source.runs)
    missing = [r for r in chosen if r >= done.config.runs]
    if missing:
        raise RunFolderError(
            f"{config.source}: field 'continue_from.runs' names run(s) {missing}, but {source.run_folder} has runs "
            f"0..{done.config.runs - 1}"
        )
    if len(chosen) != config.runs:
        raise RunFolderError(
            f"{config.source}: field 'runs' is {config.runs} but {source.run_folder} has {len(chosen)} runs to "
            "continue; set runs or continue_from.runs"
        )
    populations = [[ind.genome for ind in done.runs[r].population] for r in chosen]
    if any(len(p) != config.ga.population for p in populations):
        raise RunFolderError(
            f"{config.source}: field 'ga.population' is {config.ga.population}, but the populations of "
            f"{source.run_folder} hold {len(populations[0])}"
        )
    return populations


def load_evolution(folder: str | Path) -> Evolution:
    """A run folder's Evolution, without an evaluator (`EvolutionState.read` says what it refuses)."""
    return Evolution(folder, EvolutionState.read(folder))


def resume_evolution(
    folder: str | Path,
    make_evaluator: Callable[[ExperimentConfig], Evaluator] | None = None,
    device: str | None = None,
    argv: list[str] | None = None,
    generations: int | None = None,
) -> Evolution:
    """A run folder's Evolution where its state left it, with the evaluator
    `make_evaluator` builds (`device` overrides the config's) and this sitting's session;
    without `make_evaluator`, only read and checked. `generations` extends the run to that
    many (never cut): a new state, whose end is that long a run's. A complete folder comes
    back without an evaluator (`finished` writes its report), unless its report is there.
    It writes nothing: the state goes to disk after the next generation."""
    evolution = load_evolution(folder)
    state, configured, extended = evolution.state, evolution.config.ga.generations, {}
    if generations is not None and (evolution.folder.parent / "experiment2.json").is_file():
        raise RunFolderError(
            f"{evolution.folder}: a child run of the Experiment 2 folder {evolution.folder.parent}; its generations "
            "are the experiment's (failure --generations), not extended here"
        )
    if generations is not None and generations < configured:
        raise RunFolderError(
            f"{evolution.folder}: --generations {generations} is below the {configured} generations configured; "
            "a run is extended, never cut"
        )
    if generations is not None and generations > configured:
        state = replace(state, config=replace(state.config, ga=replace(state.config.ga, generations=generations)))
        extended = {"generations": [configured, generations]}
    if state.complete and (evolution.folder / rf.SUMMARY).exists():
        raise RunFolderError(
            f"{evolution.folder}: the run is complete ({state.generation} of {configured} generations); "
            "nothing to resume"
        )
    if make_evaluator is not None and not state.complete:
        evolution.evaluator = make_evaluator(state.config if device is None else replace(state.config, device=device))
        evaluator = evolution.evaluator
        note = getattr(evaluator, "note", None)
        session = rf.session_record(evaluator.device_name, state.generation, argv, evolution.folder, note)
        state = replace(state, sessions=(*state.sessions, session | extended))
    evolution.state = state
    return evolution
