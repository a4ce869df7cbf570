"""Evolution of several independent runs, batched, with a run folder and exact resume.

`start_evolution` makes a run folder and returns an `Evolution`; `resume_evolution`
rebuilds one from a folder's checkpoint. `Evolution.run()` then does generation after
generation: the children of every run go to the evaluator in one batch (runs ×
children), and after each generation the whole state, RNG streams included, is
checkpointed. Run i draws from `SeedSequence(seed, spawn_key=(i,))`, so its result
depends neither on how many runs share the batch nor on where it was interrupted.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fgrn_warp.config import ConfigError, ExperimentConfig, recorded_simulation, with_backend
from fgrn_warp.evaluation import Evaluator, check_result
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
from fgrn_warp.fgrn.genome import Genome, GenomeError
from fgrn_warp.fields import is_finite_number


def run_seed_sequence(seed: int, run: int) -> np.random.SeedSequence:
    """Run `run`'s seed: the same as `SeedSequence(seed).spawn(n)[run]` for any n > run."""
    return np.random.SeedSequence(seed, spawn_key=(run,))


@dataclass
class RunState:
    """One independent run: its RNG stream, ranked population and best so far."""

    index: int
    rng: np.random.Generator
    population: list[Individual]
    best: Individual | None = None  # the best individual ever evaluated (first of equals)
    evaluations: int = 0
    invalid: int = 0


class Evolution:
    """All runs of an experiment in one run folder; `generation` is the next to do."""

    def __init__(
        self,
        folder: Path,
        config: ExperimentConfig,
        evaluator: Evaluator | None,
        runs: list[RunState],
        generation: int,
        history: list[dict],
        initial: list[list[Genome]] | None = None,
    ):
        self.folder = Path(folder)
        self.initial = initial  # generation 0 of each run when continuing another folder
        self.config = config
        self.evaluator = evaluator
        self.runs = runs
        self.generation = generation
        self.history = history  # generations.csv rows, in order
        self.began = time.monotonic()  # this sitting's start (its wall time goes to the manifest)

    @property
    def complete(self) -> bool:
        return self.generation >= self.config.ga.generations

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
        batches = self.propose()
        genomes = [genome for batch in batches for genome in batch]
        started = time.perf_counter()
        result = check_result(self.evaluator.evaluate(genomes), len(genomes), self.evaluator)
        return self.accept(batches, result, time.perf_counter() - started)

    def propose(self) -> list[list[Genome]]:
        """This generation's genomes to evaluate, one list per run (drawn from the runs'
        own RNG streams; call `accept` with their results next)."""
        g, ga = self.generation, self.config.ga
        if g == 0 and self.initial is not None:
            return [[genome.copy() for genome in population] for population in self.initial]
        if g == 0:
            return [initial_genomes(r.rng, ga, self.config.genome.environmental_genes) for r in self.runs]
        return [make_children(r.population, r.rng, ga) for r in self.runs]

    def accept(self, batches: list[list[Genome]], result, elapsed: float) -> list[GenerationStats]:
        """Select with the results of `propose`'s genomes (in its order); next generation."""
        g, ga = self.generation, self.config.ga
        n = sum(len(batch) for batch in batches)
        rate = n / elapsed if elapsed > 0 else 0.0  # 0: too fast to time
        stats, offset = [], 0
        for run, batch in zip(self.runs, batches):
            born = [
                Individual(
                    genome,
                    float(result.velocity[offset + i]),
                    bool(result.valid[offset + i]),
                    result.reasons[offset + i],
                    born=g,
                )
                for i, genome in enumerate(batch)
            ]
            offset += len(batch)
            run.population = rank(born) if g == 0 else next_population(run.population, born, ga)
            for ind in born:
                if run.best is None or ind.velocity > run.best.velocity:
                    run.best = replace(ind)  # its own copy, whatever becomes of the population
            invalid, reasons = invalid_summary(born)
            run.evaluations += len(born)
            run.invalid += invalid
            best, mean, std = population_stats(run.population)
            stats.append(
                GenerationStats(
                    g, run.index, best, mean, std, run.best.velocity, len(born), invalid, reasons, run.evaluations, rate
                )
            )
        self.history.extend(s.to_row() for s in stats)
        self.generation += 1
        return stats

    # ---- what the run folder records ----------------------------------------------------

    def best_of_run(self, run: RunState) -> rf.BestOfRun:
        """What run-NN/best.json records of `run` (its best individual so far)."""
        best = run.best
        return rf.BestOfRun(
            experiment=self.config.name,
            robot=self.config.robot,
            run=run.index,
            seed=self.config.seed,
            velocity=best.velocity,
            valid=best.valid,
            born=best.born,
            generations_done=self.generation,
            generations=self.config.ga.generations,
            trial=self.config.trial.to_dict(),
            tilt_input=self.config.genome.tilt_input,
            failed_modules=tuple(self.config.failed_modules),
            fgrn=self.config.fgrn,
            genome=best.genome,
        )

    def checkpoint(self) -> dict:
        return {
            "format": rf.RUN_FORMAT,
            "kind": "checkpoint",
            "generation": self.generation,  # the next generation to make
            "complete": self.complete,
            "config": self.config.to_dict(),
            "runs": [
                {
                    "run": r.index,
                    "rng": r.rng.bit_generator.state,
                    "evaluations": r.evaluations,
                    "invalid": r.invalid,
                    "best": None if r.best is None else _individual_to_dict(r.best),
                    "population": [_individual_to_dict(ind) for ind in r.population],
                }
                for r in self.runs
            ],
            "history": self.history,
        }


def _individual_to_dict(ind: Individual) -> dict:
    return {
        "velocity": ind.velocity,
        "valid": ind.valid,
        "reason": ind.reason,
        "born": ind.born,
        "age": ind.age,
        "genome": ind.genome.to_dict(),
    }


CHECKPOINT_KEYS = frozenset({"format", "kind", "generation", "complete", "config", "runs", "history"})
RUN_KEYS = frozenset({"run", "rng", "evaluations", "invalid", "best", "population"})
INDIVIDUAL_KEYS = frozenset({"velocity", "valid", "reason", "born", "age", "genome"})


def _fields(data, keys: frozenset, where: str) -> dict:
    """`data` as a mapping with exactly `keys`; else a RunFolderError naming the field."""
    if not isinstance(data, dict):
        raise rf.RunFolderError(f"{where}: corrupt checkpoint: expected a mapping, got {type(data).__name__}")
    missing, unknown = sorted(keys - data.keys()), sorted(data.keys() - keys)
    if missing or unknown:
        problem = f"field {missing[0]!r} is missing" if missing else f"unknown field {unknown[0]!r}"
        raise rf.RunFolderError(f"{where}: corrupt checkpoint: {problem}")
    return data


def _integer(data: dict, key: str, where: str, low: int = 0, high: int | None = None) -> int:
    """An int field within [low, high]; else a RunFolderError naming it."""
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bounds = f"an integer ≥ {low}" + ("" if high is None else f" and ≤ {high}")
        raise rf.RunFolderError(f"{where}: corrupt checkpoint: field {key!r} is {value!r}, expected {bounds}")
    return value


def _individual_from_dict(data, where: str, generation: int) -> Individual:
    """One individual of a checkpoint made after `generation` generations."""
    data = _fields(data, INDIVIDUAL_KEYS, where)
    velocity, valid, reason = data["velocity"], data["valid"], data["reason"]
    if not is_finite_number(velocity):
        raise rf.RunFolderError(
            f"{where}: corrupt checkpoint: field 'velocity' is {velocity!r}, expected a finite number"
        )
    if not isinstance(valid, bool):
        raise rf.RunFolderError(f"{where}: corrupt checkpoint: field 'valid' is {valid!r}, expected true or false")
    if not (reason is None or isinstance(reason, str)):
        raise rf.RunFolderError(f"{where}: corrupt checkpoint: field 'reason' is {reason!r}, expected a string or null")
    born = _integer(data, "born", where, 0, generation - 1)
    age = _integer(data, "age", where, 0, generation - 1 - born)
    try:
        genome = Genome.from_dict(data["genome"], source=f"{where}: corrupt checkpoint: field 'genome'")
    except GenomeError as exc:
        raise rf.RunFolderError(str(exc)) from None
    return Individual(genome, float(velocity), valid, reason, born, age)


def fresh_runs(config: ExperimentConfig) -> list[RunState]:
    return [RunState(i, np.random.default_rng(run_seed_sequence(config.seed, i)), []) for i in range(config.runs)]


def seed_records(config: ExperimentConfig) -> list[dict]:
    return [{"run": i, "entropy": config.seed, "spawn_key": [i]} for i in range(config.runs)]


def start_evolution(
    config: ExperimentConfig,
    out: str | Path,
    evaluator: Evaluator,
    argv: list[str] | None = None,
) -> Evolution:
    """A new run folder under `out` for `config`, ready to `run()` with `evaluator`
    (built by the caller, so that its errors come before anything is written; a
    `continue_from` folder is read here, also before)."""
    initial = None if config.continue_from is None else source_populations(config)
    config = with_backend(config, getattr(evaluator, "backend", None))  # the folder records its engine
    folder = rf.new_run_folder(out, config)
    rf.write_config(folder, config)
    if initial is not None:
        _write_initial_populations(folder, config, initial)
    session = rf.session_record(evaluator.device_name, 0, argv)
    rf.atomic_write_json(folder / rf.MANIFEST, rf.new_manifest(config, seed_records(config), [session]))
    return Evolution(folder, config, evaluator, fresh_runs(config), 0, [], initial)


def _write_initial_populations(folder: Path, config: ExperimentConfig, initial: list[list[Genome]]) -> None:
    # A copy, so that resuming never depends on the source folder again.
    record = {
        "format": rf.RUN_FORMAT,
        "kind": "initial-population",
        "source": str(Path(config.continue_from.run_folder).resolve()),
        "runs": [[g.to_dict() for g in population] for population in initial],
    }
    rf.atomic_write_json(folder / rf.INITIAL_POPULATION, record, indent=None)


def source_populations(config: ExperimentConfig) -> list[list[Genome]]:
    """The final populations of the runs `config.continue_from` names, in order."""
    source = config.continue_from
    where = f"{config.source}: field 'continue_from.run_folder'"
    try:
        done, _ = load_evolution(source.run_folder)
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


def load_evolution(folder: str | Path) -> tuple[Evolution, dict]:
    """Read and check everything in a run folder, writing nothing. Returns the
    Evolution (without an evaluator) where its checkpoint left it, and the manifest."""
    evolution, manifest, _ = _load_evolution(Path(folder))
    return evolution, manifest


def _load_evolution(folder: Path) -> tuple[Evolution, dict, int]:
    """`load_evolution`'s Evolution and manifest, and config.yaml's generations (fewer
    than the Evolution's where an extension was cut short after its checkpoint)."""
    if not folder.is_dir():
        raise rf.RunFolderError(f"{folder}: no such run folder")
    config = rf.read_config(folder)
    on_disk = config.ga.generations
    started = (folder / rf.CHECKPOINT).exists()
    derived = [
        p.relative_to(folder) for p in (folder / rf.GENERATIONS, *sorted(folder.glob("run-*/best.json"))) if p.exists()
    ]
    # No manifest, checkpoint or derived file: `evolve` stopped before its manifest.json,
    # nothing was computed, and the manifest is the one it would have written, less its session.
    unwritten = not ((folder / rf.MANIFEST).exists() or started or derived)
    if unwritten:
        manifest = rf.new_manifest(config, seed_records(config), [])
    else:
        manifest = rf.read_json(folder / rf.MANIFEST, "manifest")
        _check_manifest(manifest, config, folder)
    initial = None if config.continue_from is None else _initial_populations(folder, config, unwritten)
    if not started:
        # The checkpoint is written before the files derived from it: with none of those
        # either, the run was interrupted before generation 0 was done and the seed alone
        # determines the state; with them, the checkpoint was lost and so is the state.
        if derived:
            raise rf.RunFolderError(
                f"{folder}: incomplete run folder: {rf.CHECKPOINT} is missing, but {derived[0]} records generations "
                "done; restore the checkpoint (starting again would overwrite them)"
            )
        return Evolution(folder, config, None, fresh_runs(config), 0, [], initial), manifest, on_disk
    path = folder / rf.CHECKPOINT
    data = rf.read_json(path, "checkpoint")
    # Compared as configs, not as mappings: a folder from before a config section existed
    # (e.g. `fgrn:`) reads the same from both files, whatever either spells out.
    try:
        saved = ExperimentConfig.from_dict(recorded_simulation(data.get("config")), source=f"{path}: config")
    except ConfigError as exc:
        raise rf.RunFolderError(f"{path}: corrupt checkpoint: {exc}") from None
    # `extends`: only in the checkpoint `begin_resume` writes before config.yaml, the
    # generations it extends; the next checkpoint, written after config.yaml, drops it.
    extends = data.pop("extends", None)
    if saved != config:
        if not _extends(saved, config):
            field, ours, theirs = _first_difference(saved.to_dict(), config.to_dict())
            raise rf.RunFolderError(
                f"{path}: the checkpoint's config differs from {folder / rf.CONFIG} in field {field!r} ({ours!r} in "
                f"the checkpoint, {theirs!r} in {rf.CONFIG}); was config.yaml edited after the run started?"
            )
        # An extension cut short: marked, and config.yaml never written with the longer
        # run's generations (the manifest's session records that it was).
        written = any(x.get("generations") == [on_disk, saved.ga.generations] for x in manifest.get("sessions", []))
        if extends != on_disk or written:  # config.yaml's generations lowered by hand
            raise rf.RunFolderError(
                f"{folder / rf.CONFIG}: field 'ga.generations' is {on_disk}, but {path} says "
                f"{saved.ga.generations}; was config.yaml edited after the run started? A run is extended "
                f"(resume --generations N), never cut: set it back to {saved.ga.generations}"
            )
        config = saved  # an extension cut short after its checkpoint: resume writes config.yaml anew
    data = _fields(data, CHECKPOINT_KEYS, str(path))
    generation = _integer(data, "generation", str(path), 1, config.ga.generations)
    history, entries = data["history"], data["runs"]
    if not isinstance(entries, list) or len(entries) != config.runs:
        count = len(entries) if isinstance(entries, list) else type(entries).__name__
        raise rf.RunFolderError(
            f"{path}: corrupt checkpoint: field 'runs' holds {count} runs, config says {config.runs}"
        )
    if not isinstance(history, list) or len(history) != generation * config.runs:
        count = len(history) if isinstance(history, list) else type(history).__name__
        raise rf.RunFolderError(
            f"{path}: corrupt checkpoint: field 'history' holds {count} rows, {generation} generations of "
            f"{config.runs} runs make {generation * config.runs}"
        )
    for j, row in enumerate(history):
        _check_history_row(row, j, config.runs, f"{path}: field 'history' row {j}")
    runs = []
    for i, entry in enumerate(entries):
        where = f"{path}: run {i}"
        entry = _fields(entry, RUN_KEYS, where)
        if entry["run"] != i:
            raise rf.RunFolderError(f"{where}: corrupt checkpoint: field 'run' is {entry['run']!r}, expected {i}")
        evaluations = _integer(entry, "evaluations", where, 1)
        made = config.ga.population + (generation - 1) * config.ga.children  # P, then K a generation
        if evaluations != made:
            raise rf.RunFolderError(
                f"{where}: corrupt checkpoint: field 'evaluations' is {evaluations}; generations 0..{generation - 1} "
                f"of ga.population {config.ga.population} and ga.children {config.ga.children} make {made}"
            )
        invalid = _integer(entry, "invalid", where, 0, evaluations)
        rng = np.random.default_rng(run_seed_sequence(config.seed, i))
        try:
            rng.bit_generator.state = entry["rng"]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise rf.RunFolderError(
                f"{where}: corrupt checkpoint: field 'rng' is not a {type(rng.bit_generator).__name__} state ({exc})"
            ) from None
        population = entry["population"]
        # Generation 0 leaves P; later ones the K children and up to P − K survivors
        # (fewer where the lifespan kills more parents).
        low = config.ga.population if generation == 1 else config.ga.children
        if not isinstance(population, list) or not low <= len(population) <= config.ga.population:
            count = len(population) if isinstance(population, list) else type(population).__name__
            expected = f"{low}" if low == config.ga.population else f"{low}..{config.ga.population}"
            raise rf.RunFolderError(
                f"{where}: corrupt checkpoint: field 'population' holds {count} individuals; after generation "
                f"{generation - 1} ga.population {config.ga.population} and ga.children {config.ga.children} "
                f"leave {expected}"
            )
        population = [_individual_from_dict(d, f"{where} individual {k}", generation) for k, d in enumerate(population)]
        best = _individual_from_dict(entry["best"], f"{where} best", generation)
        _check_population(population, best, generation, config, where)
        runs.append(RunState(i, rng, population, best, evaluations, invalid))
    return Evolution(folder, config, None, runs, generation, history, initial), manifest, on_disk


def _check_manifest(manifest: dict, config: ExperimentConfig, folder: Path) -> None:
    """The manifest agrees with config.yaml on what no resume changes; its lists are lists."""
    path = folder / rf.MANIFEST
    runs, sessions = manifest.get("runs"), manifest.get("sessions", [])
    if not isinstance(runs, list):
        raise rf.RunFolderError(f"{path}: field 'runs' is {runs!r}, expected a list of the runs' seeds")
    if len(runs) != config.runs:
        raise rf.RunFolderError(f"{path}: field 'runs' holds {len(runs)} runs, {rf.CONFIG} says {config.runs}")
    if not isinstance(sessions, list) or not all(isinstance(x, dict) for x in sessions):
        raise rf.RunFolderError(f"{path}: field 'sessions' is {sessions!r}, expected a list of mappings")
    expected = {"seed": config.seed, "experiment": config.name, "robot": config.robot, "fgrn": config.fgrn.to_dict()}
    for key, value in expected.items():
        if (key in manifest or key != "fgrn") and manifest.get(key) != value:  # folders before `fgrn:` lack it
            raise rf.RunFolderError(f"{path}: field {key!r} is {manifest.get(key)!r}, {rf.CONFIG} says {value!r}")


def _first_difference(a, b, prefix: str = ""):
    """(dotted field, a's value, b's value) of the first field where the mappings differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in [*a, *(k for k in b if k not in a)]:
            if a.get(key) != b.get(key):
                return _first_difference(a.get(key), b.get(key), f"{prefix}{key}.")
    return prefix.rstrip("."), a, b


HISTORY_INTEGERS = ("generation", "run", "evaluated", "invalid", "evaluations")
HISTORY_VELOCITIES = ("best", "mean", "std", "best_ever")


def _check_history_row(row, j: int, runs: int, where: str) -> None:
    """Row `j` of the checkpoint's history: a generations.csv row (GenerationStats),
    generation-major, `runs` rows a generation."""
    row = _fields(row, frozenset(GenerationStats.COLUMNS), where)
    for key in HISTORY_INTEGERS:
        _integer(row, key, where)
    if (row["generation"], row["run"]) != (j // runs, j % runs):
        raise rf.RunFolderError(
            f"{where}: corrupt checkpoint: fields 'generation', 'run' are {row['generation']}, {row['run']}, "
            f"expected {j // runs}, {j % runs}"
        )
    for key in HISTORY_VELOCITIES:
        if not is_finite_number(row[key]):
            raise rf.RunFolderError(
                f"{where}: corrupt checkpoint: field {key!r} is {row[key]!r}, expected a finite number"
            )
    rate = row["evaluations_per_s"]
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate >= 0:
        raise rf.RunFolderError(
            f"{where}: corrupt checkpoint: field 'evaluations_per_s' is {rate!r}, expected a number ≥ 0"
        )
    if not isinstance(row["invalid_reasons"], str):
        raise rf.RunFolderError(
            f"{where}: corrupt checkpoint: field 'invalid_reasons' is {row['invalid_reasons']!r}, expected a string"
        )


def _check_population(
    population: list[Individual], best: Individual, generation: int, config: ExperimentConfig, where: str
) -> None:
    """What the GA's own bookkeeping makes true of a run's checkpointed population: each
    individual aged once a generation since its birth and below the lifespan, the
    population ranked best first, the best so far at least its best."""
    for k, ind in enumerate(population):
        if ind.age != generation - 1 - ind.born or ind.age >= config.ga.lifespan:
            raise rf.RunFolderError(
                f"{where} individual {k}: corrupt checkpoint: field 'age' is {ind.age}; born in generation "
                f"{ind.born}, after generation {generation - 1} it is {generation - 1 - ind.born} "
                f"(below ga.lifespan {config.ga.lifespan})"
            )
        if k and ind.velocity > population[k - 1].velocity:
            raise rf.RunFolderError(
                f"{where} individual {k}: corrupt checkpoint: field 'velocity' is {ind.velocity!r}, above individual "
                f"{k - 1}'s {population[k - 1].velocity!r}; the population is ranked best first"
            )
    if best.velocity < population[0].velocity:
        raise rf.RunFolderError(
            f"{where} best: corrupt checkpoint: field 'velocity' is {best.velocity!r}, below the population's best "
            f"{population[0].velocity!r}"
        )


def _initial_populations(folder: Path, config: ExperimentConfig, unwritten: bool) -> list[list[Genome]]:
    """Generation 0 of a folder that continues another: its copy, or, where `evolve`
    stopped before its manifest and before that copy too, the source populations read
    again, as `evolve` does (`begin_resume` writes the copy)."""
    path = folder / rf.INITIAL_POPULATION
    if not unwritten or path.exists():
        return _read_initial_populations(path, config)
    try:
        return source_populations(config)
    except rf.RunFolderError as exc:
        raise rf.RunFolderError(
            f"{folder}: evolve stopped before copying the populations it continues ({rf.INITIAL_POPULATION}), "
            f"and they cannot be read again: {exc}"
        ) from None


def _read_initial_populations(path: Path, config: ExperimentConfig) -> list[list[Genome]]:
    data = rf.read_json(path, "initial population")
    try:
        populations = [
            [Genome.from_dict(g, source=f"{path}: run {i} genome {k}") for k, g in enumerate(run)]
            for i, run in enumerate(data["runs"])
        ]
    except (KeyError, TypeError, GenomeError) as exc:
        raise rf.RunFolderError(f"{path}: corrupt initial population: {exc}") from None
    if len(populations) != config.runs or any(len(p) != config.ga.population for p in populations):
        raise rf.RunFolderError(
            f"{path}: corrupt initial population: expected {config.runs} runs of {config.ga.population} genomes"
        )
    return populations


def resume_evolution(
    folder: str | Path,
    make_evaluator: Callable[[ExperimentConfig], Evaluator],
    device: str | None = None,
    argv: list[str] | None = None,
    generations: int | None = None,
) -> Evolution:
    """The Evolution of an interrupted run folder, exactly where its checkpoint left it,
    with the evaluator `make_evaluator` builds for its config (`device` overrides the
    config's for the rest of the run; recorded in the manifest, the config stays as it
    was). A complete folder whose summary is missing (interrupted while writing its
    report) comes back complete and without an evaluator, its generations.csv and best
    files rewritten from the checkpoint: its listeners' `finished` writes the rest
    (`fgrn_warp.evo.listeners.drive`). `generations` extends the run
    (`check_extension`), finished or not, to that many generations: config.yaml says so
    and the manifest's new session records it; the result is a run of that many
    generations uninterrupted. `prepare_resume` then `begin_resume`: nothing is written
    before the evaluator is built."""
    return begin_resume(prepare_resume(folder, make_evaluator, device, argv, generations))


@dataclass
class Resumption:
    """A run folder read and checked for `resume` (`read_resume`), then given its
    evaluator (`build_resume`); nothing written yet."""

    evolution: Evolution
    manifest: dict
    on_disk: int  # config.yaml's generations (the checkpoint's may be more: an extension cut short)
    session: dict | None = None  # the manifest's new session, made with the evaluator


def read_resume(folder: str | Path, generations: int | None = None) -> Resumption:
    """A run folder read and checked as `resume` (with `--generations N`: extended to N)
    takes it; it writes nothing and builds no evaluator."""
    evolution, manifest, on_disk = _load_evolution(Path(folder))
    check_resume(evolution, generations, on_disk)
    if generations is not None and generations != evolution.config.ga.generations:
        evolution.config = replace(evolution.config, ga=replace(evolution.config.ga, generations=generations))
    return Resumption(evolution, manifest, on_disk)


def build_resume(
    resumption: Resumption,
    make_evaluator: Callable[[ExperimentConfig], Evaluator],
    device: str | None = None,
    argv: list[str] | None = None,
) -> Resumption:
    """The resumption given its evaluator and its session record (a complete folder
    needs neither)."""
    evolution = resumption.evolution
    if not evolution.complete:
        config = evolution.config
        evolution.evaluator = make_evaluator(config if device is None else replace(config, device=device))
        resumption.session = rf.session_record(evolution.evaluator.device_name, evolution.generation, argv)
    return resumption


def prepare_resume(
    folder: str | Path,
    make_evaluator: Callable[[ExperimentConfig], Evaluator],
    device: str | None = None,
    argv: list[str] | None = None,
    generations: int | None = None,
) -> Resumption:
    return build_resume(read_resume(folder, generations), make_evaluator, device, argv)


def begin_resume(resumption: Resumption) -> Evolution:
    """Write what the resumption changes (an extension: the checkpoint, then config.yaml,
    then the manifest) and the files derived from the checkpoint; remove the summary
    a shorter run left."""
    evolution, manifest, session = resumption.evolution, resumption.manifest, resumption.session
    if evolution.complete:
        write_derived(evolution)  # killed after the last checkpoint, before these (the summary reads them)
        return evolution
    if session is None:
        raise ValueError(f"{evolution.folder}: begin_resume before build_resume")
    config, before = evolution.config, resumption.on_disk
    if evolution.initial is not None and not (evolution.folder / rf.INITIAL_POPULATION).exists():
        _write_initial_populations(evolution.folder, config, evolution.initial)  # `evolve` stopped before it
    if config.ga.generations != before:
        # The checkpoint first, saying what it extends: one with more generations than
        # config.yaml and that mark is an extension cut short (`load_evolution` takes it;
        # a hand edit of config.yaml's generations is refused).
        if evolution.generation > 0:
            checkpoint = dict(evolution.checkpoint(), extends=before)
            rf.atomic_write_json(evolution.folder / rf.CHECKPOINT, checkpoint, indent=None)
        first = (evolution.folder / rf.CONFIG).read_text(encoding="utf-8").splitlines()[0]
        header = first if first.startswith("#") else f"# Resolved from {config.source}."
        extended = f" Extended from {before} to {config.ga.generations} generations by resume."
        rf.write_config(evolution.folder, config, header + extended)
        session["generations"] = [before, config.ga.generations]  # extended from, to
    # Both from what is being resumed, always: a resume stopped after config.yaml left
    # the shorter run's summary (the end writes the new one) and count.
    (evolution.folder / rf.SUMMARY).unlink(missing_ok=True)
    manifest["evaluations_per_run"] = config.ga.evaluations
    manifest.setdefault("sessions", []).append(session)
    rf.atomic_write_json(evolution.folder / rf.MANIFEST, manifest)
    if evolution.generation > 0:
        write_derived(evolution)  # repairs a crash between the checkpoint and the CSV
    return evolution


def _extends(saved: ExperimentConfig, config: ExperimentConfig) -> bool:
    """The checkpoint's config `saved` is config.yaml's with more generations:
    `resume --generations` stopped between writing the checkpoint and config.yaml."""
    return saved.ga.generations > config.ga.generations and saved == replace(
        config, ga=replace(config.ga, generations=saved.ga.generations)
    )


def check_resume(evolution: Evolution, generations: int | None, on_disk: int) -> None:
    """What `resume` (with `--generations N`: `check_extension`) refuses; `on_disk` is
    config.yaml's generations."""
    if generations is None:
        check_resumable(evolution)
    else:
        check_extension(evolution, generations, on_disk)


def check_extension(evolution: Evolution, generations: int, on_disk: int) -> None:
    """`resume --generations N`: N at least the configured generations (a run is
    extended, never cut; more is more than the generations done; after an extension cut
    short before config.yaml, whose `on_disk` generations are fewer, the extension's
    count); N equal to them is a plain resume. A child run of an Experiment 2 folder has
    the generations the experiment gave it."""
    configured = evolution.config.ga.generations
    if (evolution.folder.parent / "experiment2.json").is_file():
        raise rf.RunFolderError(
            f"{evolution.folder}: a child run of the Experiment 2 folder {evolution.folder.parent}; its generations "
            "are the experiment's (failure --generations), not extended here"
        )
    if generations < configured:
        if on_disk != configured:
            raise rf.RunFolderError(
                f"{evolution.folder}: --generations {generations} is below the {configured} generations of the "
                f"extension its checkpoint began ({rf.CONFIG} still says {on_disk}: stopped before it was written); "
                f"a run is extended, never cut: give {configured} or more, or none"
            )
        raise rf.RunFolderError(
            f"{evolution.folder}: --generations {generations} is below the {configured} generations configured; "
            "a run is extended, never cut"
        )
    if generations == configured:
        check_resumable(evolution)


def check_resumable(evolution: Evolution) -> None:
    """A folder is resumable unless it is complete with its report written."""
    if evolution.complete and (evolution.folder / rf.SUMMARY).exists():
        raise rf.RunFolderError(
            f"{evolution.folder}: the run is complete ({evolution.generation} of {evolution.config.ga.generations} "
            "generations); nothing to resume"
        )


def save(evolution: Evolution) -> None:
    """Checkpoint first (the truth), then the files derived from it, then this
    sitting's wall time in the manifest."""
    rf.atomic_write_json(evolution.folder / rf.CHECKPOINT, evolution.checkpoint(), indent=None)
    write_derived(evolution)
    rf.record_session_progress(evolution.folder, evolution.generation, time.monotonic() - evolution.began)


def write_derived(evolution: Evolution) -> None:
    """generations.csv and every run's best.json, from the state in memory."""
    rf.atomic_write_text(
        evolution.folder / rf.GENERATIONS, rf.generations_csv(evolution.history, GenerationStats.COLUMNS)
    )
    for run in evolution.runs:
        if run.best is not None:
            evolution.best_of_run(run).write(rf.best_path(evolution.folder, run.index))
