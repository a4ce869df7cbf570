"""Evolution of several independent runs, batched, in a run folder, with exact resume.

`start_evolution` makes a run folder whose checkpoint holds the whole state at once
(`fgrn_warp.evo.state`: config, seeds, RNG states, generation 0's genomes);
`resume_evolution` takes a folder's state back, to its end or (`generations`) further.
`Evolution.run()` then does generation after generation: the children of every run go
to the evaluator in one batch (runs × children) and the state moves on by `accept`;
its listeners save it (`fgrn_warp.evo.listeners.Checkpointer`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

from fgrn_warp.config import ExperimentConfig, with_backend
from fgrn_warp.evaluation import Evaluator, check_result
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.ga import GenerationStats
from fgrn_warp.evo.state import EvolutionState, Proposal, accept, new_state, propose, run_seed_sequence
from fgrn_warp.fgrn.genome import Genome

__all__ = ["Evolution", "load_evolution", "resume_evolution", "run_seed_sequence", "start_evolution"]


class Evolution:
    """One sitting of a run folder's evolution: its state, its evaluator and when the
    sitting began (its wall time goes to the session's record)."""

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
        """Evolve up to the configured number of generations (or through generation
        `stop_after`), yielding each generation's stats as it is done. It writes
        nothing: whoever drives it decides what to do after each generation (the
        listeners of `fgrn_warp.evo.listeners`: checkpoint, progress, report, media)."""
        last = self.config.ga.generations - 1 if stop_after is None else min(stop_after, self.config.ga.generations - 1)
        while self.generation <= last:
            yield self.step()

    def step(self) -> list[GenerationStats]:
        """Make, evaluate (one batch for all runs) and select one generation."""
        proposal = self.propose()
        started = time.perf_counter()
        result = check_result(self.evaluator.evaluate(proposal.genomes), len(proposal.genomes), self.evaluator)
        return self.accept(proposal, result, time.perf_counter() - started)

    def propose(self) -> Proposal:
        """This generation's genomes, one tuple per run (`accept` takes their results)."""
        return propose(self.state)

    def accept(self, proposal: Proposal, result, elapsed: float) -> list[GenerationStats]:
        """The next generation, selected with the results of `proposal`'s genomes."""
        self.state, stats = accept(self.state, proposal, result, elapsed)
        return stats

    def save(self) -> None:
        """The checkpoint (this sitting's progress in its session), then the files derived from it."""
        sessions = self.state.sessions
        if sessions:
            wall = round(time.monotonic() - self.began, 3)
            sessions = (*sessions[:-1], {**sessions[-1], "end_generation": self.generation, "wall_s": wall})
        self.state = replace(self.state, sessions=sessions)
        write_folder(self.folder, self.state)


def write_folder(folder: Path, state: EvolutionState) -> None:
    """The state first (the truth), then every file derived from it."""
    state.write(folder)
    rf.write_derived(folder, state)


def start_evolution(
    config: ExperimentConfig,
    out: str | Path,
    evaluator: Evaluator,
    argv: list[str] | None = None,
    name: str | None = None,
) -> Evolution:
    """A new run folder under `out` (named `name`, else by the config and the time) for
    `config`, ready to `run()` with `evaluator` (built by the caller, so that its errors
    come before anything is written; a `continue_from` folder is read here, also
    before). Its checkpoint holds the state before generation 0."""
    initial = None if config.continue_from is None else source_populations(config)
    config = with_backend(config, getattr(evaluator, "backend", None))  # the folder records its engine
    if name is None:
        folder = rf.new_run_folder(out, config)
    else:
        folder = Path(out) / name
        folder.mkdir(parents=True, exist_ok=True)
    if config.continue_from is not None:  # the source, relative to this folder (not needed again)
        source = os.path.relpath(Path(config.continue_from.run_folder).resolve(), folder.resolve())
        config = replace(config, continue_from=replace(config.continue_from, run_folder=source))
    session = rf.session_record(evaluator.device_name, 0, argv, folder)
    state = new_state(config, initial, rf.portable(config.source, folder), rf.provenance(), (session,))
    write_folder(folder, state)
    return Evolution(folder, state, evaluator)


def source_populations(config: ExperimentConfig) -> list[list[Genome]]:
    """The final populations of the runs `config.continue_from` names, in order."""
    source = config.continue_from
    where = f"{config.source}: field 'continue_from.run_folder'"
    try:
        done = load_evolution(source.run_folder)
    except rf.RunFolderError as exc:
        raise rf.RunFolderError(f"{where}: {exc}") from None
    if not done.complete:
        raise rf.RunFolderError(
            f"{where}: {source.run_folder} stopped at generation {done.generation} of {done.config.ga.generations}; "
            "resume it first"
        )
    chosen = list(range(done.config.runs)) if source.runs is None else list(source.runs)
    missing = [r for r in chosen if r >= done.config.runs]
    if missing:
        raise rf.RunFolderError(
            f"{config.source}: field 'continue_from.runs' names run(s) {missing}, but {source.run_folder} has runs "
            f"0..{done.config.runs - 1}"
        )
    if len(chosen) != config.runs:
        raise rf.RunFolderError(
            f"{config.source}: field 'runs' is {config.runs} but {source.run_folder} has {len(chosen)} runs to "
            "continue; set runs or continue_from.runs"
        )
    populations = [[ind.genome for ind in done.runs[r].population] for r in chosen]
    if any(len(p) != config.ga.population for p in populations):
        raise rf.RunFolderError(
            f"{config.source}: field 'ga.population' is {config.ga.population}, but the populations of "
            f"{source.run_folder} hold {len(populations[0])}"
        )
    return populations


def load_evolution(folder: str | Path) -> Evolution:
    """A run folder's Evolution where its checkpoint left it, without an evaluator;
    it writes nothing (`EvolutionState.read` says what it refuses)."""
    return Evolution(folder, EvolutionState.read(folder))


def resume_evolution(
    folder: str | Path,
    make_evaluator: Callable[[ExperimentConfig], Evaluator] | None = None,
    device: str | None = None,
    argv: list[str] | None = None,
    generations: int | None = None,
) -> Evolution:
    """The Evolution of a run folder, exactly where its state left it, with the
    evaluator `make_evaluator` builds for its config (`device` overrides the config's
    for the rest of the run) and this sitting's session; without `make_evaluator`, the
    folder only read and checked. `generations` extends the run, finished or not, to
    that many: a new state, the result of a run of that many generations
    uninterrupted. A complete folder comes back complete and without an evaluator
    (its listeners' `finished` writes its report); one with its report written is
    refused. Nothing is written here: the state goes to disk after the next generation."""
    evolution = load_evolution(folder)
    state, extended = evolution.state, None
    if generations is not None:
        state, extended = extend(evolution, generations)
    if state.complete and (evolution.folder / rf.SUMMARY).exists():
        raise rf.RunFolderError(
            f"{evolution.folder}: the run is complete ({state.generation} of {state.config.ga.generations} "
            "generations); nothing to resume"
        )
    if make_evaluator is not None and not state.complete:
        config = state.config if device is None else replace(state.config, device=device)
        evolution.evaluator = make_evaluator(config)
        session = rf.session_record(evolution.evaluator.device_name, state.generation, argv, evolution.folder)
        state = replace(
            state, sessions=(*state.sessions, {**session, **({"generations": extended} if extended else {})})
        )
    evolution.state = state
    return evolution


def extend(evolution: Evolution, generations: int) -> tuple[EvolutionState, list[int] | None]:
    """`resume --generations N`: the state with N generations configured and [G, N]
    (None where N is G: a plain resume). A run is extended, never cut; a child run of
    an Experiment 2 folder has the generations the experiment gave it."""
    configured = evolution.config.ga.generations
    if (evolution.folder.parent / "experiment2.json").is_file():
        raise rf.RunFolderError(
            f"{evolution.folder}: a child run of the Experiment 2 folder {evolution.folder.parent}; its generations "
            "are the experiment's (failure --generations), not extended here"
        )
    if generations < configured:
        raise rf.RunFolderError(
            f"{evolution.folder}: --generations {generations} is below the {configured} generations configured; "
            "a run is extended, never cut"
        )
    if generations == configured:
        return evolution.state, None
    config = replace(evolution.config, ga=replace(evolution.config.ga, generations=generations))
    return replace(evolution.state, config=config), [configured, generations]
