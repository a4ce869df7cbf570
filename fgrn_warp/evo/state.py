"""The whole state of an evolution as one value, and the GA's ask/tell over it.

A run folder's checkpoint.json.gz is this state written whole (atomically, gzip'd) with
its digest (of the state, not of the file's bytes): the config, each run's RNG state and
ranked population, generation 0's genomes until they are evaluated (drawn from the
seeds, or another folder's final populations with `continue_from`), the history of
generations.csv, and the folder's record (where the config came from, the package
versions and git commit, one session per `evolve` or `resume`). Every other file of the
folder is made from it (`EvolutionState.write_derived`), so a crash between two writes
loses nothing: the next save writes them all again.

`new_state` is a run before generation 0; `propose(state)` gives a generation's genomes
(one list per run, drawn from the runs' own streams) and `accept(state, proposal,
result, elapsed)` the next state and the generation's stats. Run i draws from
`SeedSequence(seed, spawn_key=(i,))`, so its result depends neither on how many runs
share the batch nor on where it was interrupted.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from fgrn_warp.config import ExperimentConfig, recorded_simulation
from fgrn_warp.errors import ConfigError, RunFolderError, migrate_advice
from fgrn_warp.evaluation import EvaluationResult
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.ga import (
    GenerationStats,
    Individual,
    initial_genomes,
    invalid_summary,
    make_children,
    next_population,
    population_stats,
    rank,
)
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fields import check_fields

STATE_FORMAT = "fgrn-state/1"


def run_seed_sequence(seed: int, run: int) -> np.random.SeedSequence:
    """Run `run`'s seed: the same as `SeedSequence(seed).spawn(n)[run]` for any n > run."""
    return np.random.SeedSequence(seed, spawn_key=(run,))


@dataclass(frozen=True)
class RunState:
    """One independent run: its RNG state, ranked population and best so far."""

    index: int
    rng: dict  # its PCG64's bit_generator.state after its last draw
    population: tuple[Individual, ...] = ()
    best: Individual | None = None  # the best individual ever evaluated (first of equals)
    evaluations: int = 0
    invalid: int = 0


@dataclass(frozen=True)
class EvolutionState:
    """All runs of an experiment: `generation` is the next to make."""

    config: ExperimentConfig
    runs: tuple[RunState, ...]
    generation: int = 0
    initial: tuple[tuple[Genome, ...], ...] | None = None  # generation 0's genomes, until evaluated
    history: tuple[dict, ...] = ()  # generations.csv's rows, in order
    resolved_from: str = ""  # where the config was read (config.yaml's first line), paths relative to the folder
    provenance: dict = field(default_factory=dict)  # package versions, git commit, platform: the manifest's
    sessions: tuple[dict, ...] = ()  # one per `evolve` or `resume` (the manifest's)
    # Whether each best.json records the simulation (from 0.2.0): a folder begun before
    # keeps its best.json files as they were, and its config.yaml says their simulation.
    best_records_simulation: bool = False

    @property
    def complete(self) -> bool:
        return self.generation >= self.config.ga.generations

    def to_dict(self) -> dict:
        return {
            "format": STATE_FORMAT,
            "generation": self.generation,
            "config": self.config.to_dict(),
            "resolved_from": self.resolved_from,
            "provenance": self.provenance,
            "sessions": list(self.sessions),
            "runs": [
                {
                    "run": r.index,
                    "rng": r.rng,
                    "evaluations": r.evaluations,
                    "invalid": r.invalid,
                    "best": None if r.best is None else _individual_to_dict(r.best),
                    "population": [_individual_to_dict(ind) for ind in r.population],
                }
                for r in self.runs
            ],
            "initial": None if self.initial is None else [[g.to_dict() for g in p] for p in self.initial],
            "history": list(self.history),
            **({"best_records_simulation": True} if self.best_records_simulation else {}),
        }

    @classmethod
    def from_dict(cls, data, where: str) -> EvolutionState:
        """The state `to_dict` gave; a missing, unknown or mistyped field of any item is a
        RunFolderError naming `where`, the item and the field. What holds between the
        items (counts, ages, ranking) is the GA's doing, kept by the digest (`read`)."""
        top = _read(_Top, data, where)
        try:
            config = ExperimentConfig.from_dict(recorded_simulation(top.config), source=f"{where}: field 'config'")
        except ConfigError as exc:  # a config the state cannot hold is a state that cannot be read
            raise RunFolderError(str(exc)) from exc
        return cls(
            config=config,
            runs=tuple(_run(entry, f"{where}: run {i}") for i, entry in enumerate(top.runs)),
            generation=top.generation,
            initial=None
            if top.initial is None
            else tuple(
                tuple(
                    Genome.from_dict(g, f"{where}: field 'initial' run {i} genome {k}", RunFolderError)
                    for k, g in enumerate(p)
                )
                for i, p in enumerate(top.initial)
            ),
            history=tuple(
                check_fields(GenerationStats, row, f"{where}: field 'history' row {j}", error=RunFolderError)
                for j, row in enumerate(top.history)
            ),
            resolved_from=top.resolved_from,
            provenance=top.provenance,
            sessions=top.sessions,
            best_records_simulation=top.best_records_simulation,
        )

    def write(self, folder: Path) -> None:
        """checkpoint.json.gz, the state and its digest, written whole; then every file made
        from it. A folder of 0.2.0 or before (a plain checkpoint.json) is written gzip'd from
        its first save on: the plain file goes once the gzip'd one is in place, and a crash
        between the two leaves the newer state where the reader looks first. Ctrl-C or
        SIGTERM once the state is written lets its files follow it before it goes on, so
        that the folder says what its state says (`resume` would, but a user reads the
        folder first)."""
        data = self.to_dict()
        rf.atomic_write_json(Path(folder) / rf.CHECKPOINT, {**data, "digest": state_digest(data)}, indent=None)
        try:
            (Path(folder) / rf.PLAIN_CHECKPOINT).unlink(missing_ok=True)
            self.write_derived(Path(folder))
        except KeyboardInterrupt:
            self.write_derived(Path(folder))
            raise

    def write_derived(self, folder: Path) -> None:
        """config.yaml, manifest.json and, once a generation is done, generations.csv and
        each run's best.json; a summary.md that a shorter run left (the run was extended)
        goes, as the end writes the new one."""
        extended = [
            f" Extended from {a} to {b} generations by resume."
            for a, b in (s["generations"] for s in self.sessions if "generations" in s)
        ]
        header = f"# Resolved from {self.resolved_from}; this file is what the run used.{''.join(extended)}"
        rf.write_config(folder, self.config, header)
        rf.atomic_write_json(folder / rf.MANIFEST, self.manifest())
        if self.history:
            rf.atomic_write_text(folder / rf.GENERATIONS, rf.generations_csv(self.history, GenerationStats.COLUMNS))
        for run in (r for r in self.runs if r.best is not None):
            self.best_of_run(run).write(rf.best_path(folder, run.index))
        if not self.complete:
            (folder / rf.SUMMARY).unlink(missing_ok=True)

    def manifest(self) -> dict:
        """manifest.json: what the run is, the package versions, git commit and platform
        of its first `evolve`, and every session."""
        config = self.config
        return {
            "format": rf.RUN_FORMAT,
            "experiment": config.name,
            "robot": config.robot,
            "seed": config.seed,
            "runs": [{"run": i, "entropy": config.seed, "spawn_key": [i]} for i in range(config.runs)],
            "evaluations_per_run": config.ga.evaluations,
            "fgrn": config.fgrn.to_dict(),  # the FGRN rules that are options, as in config.yaml
            **self.provenance,  # packages, git, platform
            "sessions": list(self.sessions),  # the first `evolve`, then one per `resume`
        }

    def best_of_run(self, run: RunState) -> rf.BestOfRun:
        """What run-NN/best.json records of `run` (its best individual so far)."""
        config, best = self.config, run.best
        return rf.BestOfRun(
            experiment=config.name,
            robot=config.robot,
            run=run.index,
            seed=config.seed,
            velocity=best.velocity,
            valid=best.valid,
            born=best.born,
            generations_done=self.generation,
            generations=config.ga.generations,
            trial=config.trial.to_dict(),
            tilt_input=config.genome.tilt_input,
            failed_modules=tuple(config.failed_modules),
            fgrn=config.fgrn,
            genome=best.genome,
            sensors=None if config.sensors.legacy else config.sensors.to_dict(),
            failure_at_s=config.failure.at_s,
            simulation=dict(config.simulation) if self.best_records_simulation else None,
            robust={**config.robust.to_dict(), "seed": config.seed} if config.robust.on else None,
        )

    @classmethod
    def read(cls, folder: str | Path) -> EvolutionState:
        """A run folder's state; anything missing, damaged, changed since it was written
        or of another format is a RunFolderError naming the file and the field."""
        folder = Path(folder)
        if not folder.is_dir():
            raise RunFolderError(f"{folder}: no such run folder")
        path, data = rf.RunFolder(folder).checkpoint()
        if data.get("format") != STATE_FORMAT:
            older = data.get("format") == rf.RUN_FORMAT  # the checkpoint before the state was one file
            raise RunFolderError(
                f"{path}: field 'format' is {data.get('format')!r}; this fgrn_warp reads {STATE_FORMAT!r}"
                + (f" ({migrate_advice(folder)})" if older else " (another version)")
            )
        try:
            digest = state_digest(data)
        except ValueError:  # a NaN or an infinity, which fgrn_warp never writes: the field's check names it
            cls.from_dict({k: v for k, v in data.items() if k != "digest"}, str(path))
            raise RunFolderError(
                f"{path}: holds a number that is not finite (NaN or an infinity), which fgrn_warp never writes; "
                "restore it from a copy"
            ) from None
        if data.get("digest") != digest:
            raise RunFolderError(
                f"{path}: field 'digest' does not match the state it holds: the file was changed or damaged after "
                "it was written (fgrn_warp alone writes it; restore it from a copy)"
            )
        state = cls.from_dict({k: v for k, v in data.items() if k != "digest"}, str(path))
        check_state(state, str(path))
        return state


def check_state(state: EvolutionState, where: str) -> None:
    """What the GA keeps true of a state it wrote, checked again where a state is read:
    a state whose digest was recomputed over a hand-made change is refused here, with a
    RunFolderError naming `where` and the field, not halfway through a generation."""
    config, ga, g = state.config, state.config.ga, state.generation

    def bad(field_name: str, why: str) -> RunFolderError:
        return RunFolderError(f"{where}: field {field_name!r} {why} (a state the GA does not make; restore the file)")

    if g > ga.generations:
        raise bad("generation", f"is {g}, past the {ga.generations} generations configured")
    if len(state.runs) != config.runs or any(r.index != i for i, r in enumerate(state.runs)):
        raise bad("runs", f"must hold runs 0..{config.runs - 1} in order, as field 'config.runs' says")
    if len(state.history) != g * config.runs:
        raise bad(
            "history", f"holds {len(state.history)} rows; {g} generations of {config.runs} runs make {g * config.runs}"
        )
    order = [(row["generation"], row["run"]) for row in state.history]
    if order != [(k, r) for k in range(g) for r in range(config.runs)]:
        raise bad("history", "must hold one row per generation and run, in order")
    if g == 0:
        _check_initial(state, bad)
    for run in state.runs:
        _check_run(run, g, ga, bad)


def _check_initial(state: EvolutionState, bad) -> None:
    """Before generation 0: the P genomes of each run to evaluate."""
    population, runs = state.config.ga.population, state.config.runs
    if state.initial is None or len(state.initial) != runs or any(len(p) != population for p in state.initial):
        raise bad("initial", f"must hold {population} genomes for each of the {runs} runs before generation 0")


def _check_run(run: RunState, g: int, ga, bad) -> None:
    """One run after `g` generations: a population of K..P (P after generation 0), none
    born later or older than the lifespan, its best."""
    where = f"runs[{run.index}]"
    size = len(run.population)
    if g == 0 and (size or run.best is not None or run.evaluations):
        raise bad(where, "has a population, a best or evaluations before generation 0")
    if g > 0 and not (ga.children <= size <= ga.population and (g > 1 or size == ga.population)):
        raise bad(f"{where}.population", f"holds {size} individuals; ga.population is {ga.population}")
    if g > 0 and run.best is None:
        raise bad(f"{where}.best", "is missing after a generation")
    if run.invalid > run.evaluations:
        raise bad(f"{where}.invalid", f"is {run.invalid}, more than its {run.evaluations} evaluations")
    for k, ind in enumerate(run.population):
        if not 0 <= ind.born < g:
            raise bad(f"{where}.population[{k}].born", f"is {ind.born}; generations 0..{g - 1} are done")
        if not 0 <= ind.age < ga.lifespan:
            raise bad(f"{where}.population[{k}].age", f"is {ind.age}, outside the lifespan 0..{ga.lifespan - 1}")


def state_digest(data: dict) -> str:
    """sha256 of the state's canonical JSON (all but its `digest`): what the GA wrote is
    what is read, so nothing it keeps true (ages, ranking, counts) is checked again."""
    body = {k: v for k, v in data.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()).hexdigest()


def new_state(
    config: ExperimentConfig,
    initial: list[list[Genome]] | None = None,
    resolved_from: str = "",
    provenance: dict | None = None,
    sessions: tuple[dict, ...] = (),
) -> EvolutionState:
    """A run before generation 0: each run's stream from its seed and its initial
    genomes, `initial` (another folder's populations) or drawn from that stream."""
    rngs = [np.random.default_rng(run_seed_sequence(config.seed, i)) for i in range(config.runs)]
    if initial is None:
        initial = [initial_genomes(rng, config.ga, config.genome.environmental_genes) for rng in rngs]
    return EvolutionState(
        config=config,
        runs=tuple(RunState(i, rng.bit_generator.state) for i, rng in enumerate(rngs)),
        initial=tuple(tuple(g.copy() for g in population) for population in initial),
        resolved_from=resolved_from,
        provenance=dict(provenance or {}),
        sessions=tuple(sessions),
        best_records_simulation=True,
    )


@dataclass(frozen=True)
class Proposal:
    """A generation's genomes, one tuple per run, and each run's RNG state after drawing them."""

    batches: tuple[tuple[Genome, ...], ...]
    rngs: tuple[dict, ...]

    @property
    def genomes(self) -> list[Genome]:
        return [genome for batch in self.batches for genome in batch]


def propose(state: EvolutionState) -> Proposal:
    """Generation 0's genomes, or the K children of every run (`accept` takes their results)."""
    if state.generation == 0:
        batches = tuple(tuple(g.copy() for g in population) for population in state.initial)
        return Proposal(batches, tuple(r.rng for r in state.runs))
    batches, rngs = [], []
    for run in state.runs:
        rng = _generator(run.rng)
        batches.append(tuple(make_children(list(run.population), rng, state.config.ga)))
        rngs.append(rng.bit_generator.state)
    return Proposal(tuple(batches), tuple(rngs))


def accept(
    state: EvolutionState, proposal: Proposal, result: EvaluationResult, elapsed: float
) -> tuple[EvolutionState, list[GenerationStats]]:
    """The next state, selected with the results of `proposal`'s genomes (in its order),
    and the generation's stats (one per run)."""
    g, ga = state.generation, state.config.ga
    n = len(proposal.genomes)
    rate = n / elapsed if elapsed > 0 else 0.0  # 0: too fast to time
    runs, stats, offset = [], [], 0
    for run, batch, rng in zip(state.runs, proposal.batches, proposal.rngs):
        picks = range(offset, offset + len(batch))
        born = [
            Individual(x, float(result.velocity[k]), bool(result.valid[k]), result.reasons[k], g)
            for x, k in zip(batch, picks)
        ]
        offset += len(batch)
        population = rank(born) if g == 0 else next_population(list(run.population), born, ga)
        best = run.best
        for ind in born:
            if best is None or ind.velocity > best.velocity:
                best = replace(ind)  # its own copy, whatever becomes of the population
        invalid, reasons = invalid_summary(born)
        run = RunState(run.index, rng, tuple(population), best, run.evaluations + len(born), run.invalid + invalid)
        runs.append(run)
        top, mean, std = population_stats(population)
        stats.append(
            GenerationStats(
                g, run.index, top, mean, std, best.velocity, len(born), invalid, reasons, run.evaluations, rate
            )
        )
    history = state.history + tuple(s.to_row() for s in stats)
    return replace(state, runs=tuple(runs), generation=g + 1, initial=None, history=history), stats


# ---- reading the parts of a state ---------------------------------------------------------


# What each item of checkpoint.json holds (`check_fields` checks an item against them).


@dataclass(frozen=True)
class _Top:
    format: str
    generation: int = field(metadata={"ge": 0})
    config: dict
    provenance: dict
    sessions: tuple[dict, ...]
    runs: list
    initial: list[list] | None
    history: list
    resolved_from: str = ""
    best_records_simulation: bool = False  # absent: a state begun before 0.2.0


@dataclass(frozen=True)
class _Run:
    run: int
    rng: dict
    evaluations: int = field(metadata={"ge": 0})
    invalid: int = field(metadata={"ge": 0})
    best: dict | None
    population: list


@dataclass(frozen=True)
class _Individual:  # an Individual (fgrn_warp.evo.ga) as the state holds it
    genome: dict
    velocity: float
    valid: bool
    reason: str | None
    born: int
    age: int

    KEYS = ("velocity", "valid", "reason", "born", "age")  # and the genome, last


def _read(cls, data, where: str):
    """Item `data` as a `cls`, its fields checked (`check_fields`): a RunFolderError naming `where` otherwise."""
    return cls(**check_fields(cls, data, where, error=RunFolderError))


def _individual_to_dict(ind: Individual) -> dict:
    return {**{k: getattr(ind, k) for k in _Individual.KEYS}, "genome": ind.genome.to_dict()}


def _individual(data, where: str) -> Individual:
    item = _read(_Individual, data, where)
    values = {k: getattr(item, k) for k in _Individual.KEYS}
    return Individual(**values, genome=Genome.from_dict(item.genome, f"{where}: field 'genome'", RunFolderError))


def _generator(state: dict, where: str = "") -> np.random.Generator:
    rng = np.random.Generator(np.random.PCG64())
    try:
        rng.bit_generator.state = state
    except (KeyError, TypeError, ValueError, OverflowError) as exc:  # numpy's words: what it found wrong
        raise RunFolderError(f"{where}: field 'rng' is not a PCG64 state ({exc})") from exc
    return rng


def _run(data, where: str) -> RunState:
    run = _read(_Run, data, where)
    _generator(run.rng, where)
    population = tuple(_individual(d, f"{where} individual {k}") for k, d in enumerate(run.population))
    best = None if run.best is None else _individual(run.best, f"{where} best")
    return RunState(run.run, run.rng, population, best, run.evaluations, run.invalid)
