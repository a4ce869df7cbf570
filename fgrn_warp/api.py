"""The Python front door, `fgrn_warp.<name>` (the package's `__init__` finds these here
on first use): load a robot or an experiment, evaluate genomes on a robot, evolve an
experiment into a run folder and read its result. What the command line does, from a
script; the command line itself composes the same parts (`fgrn_warp.cli`)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgrn_warp.config import ExperimentConfig
from fgrn_warp.config import load_experiment as _load_experiment
from fgrn_warp.evaluation import EvaluationResult, Evaluator
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.listeners import Checkpointer, Listener, drive
from fgrn_warp.fgrn.genome import Genome, load_genome, random_genome
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fitness import VELOCITY
from fgrn_warp.robot.morphology import RobotSpec, robot_from_dict
from fgrn_warp.robot.morphology import load_robot as _load_robot


def load_robot(robot: str | Path | dict | RobotSpec) -> RobotSpec:
    """A robot: a packaged robot's name (`fgrn-warp list robots`), a robot file's path,
    or the mapping such a file holds (docs/robots.md); checked as a file is."""
    if isinstance(robot, RobotSpec):
        return robot
    if isinstance(robot, dict):
        return robot_from_dict(robot, source=f"robot {robot.get('name', '<dict>')!r}")
    return _load_robot(robot)


def load_experiment(
    experiment: str | Path, overrides: Sequence[str] = (), values: dict | None = None
) -> ExperimentConfig:
    """An experiment config: a packaged experiment's name or a config file's path, with
    `values` ({"ga.generations": 2}) and then `overrides` (["ga.mutation_rate=0.02"]) set."""
    return _load_experiment(experiment, list(overrides), values)


def random_genomes(count: int, seed: int = 0, environmental_genes: int = 9) -> list[Genome]:
    """`count` genomes at birth (Table 1's composition), from `seed`."""
    rng = np.random.default_rng(seed)
    return [random_genome(rng, environmental_genes) for _ in range(count)]


def evaluate(
    genomes: Genome | str | Path | Sequence[Genome | str | Path],
    robot: str | Path | dict | RobotSpec,
    *,
    seconds: float = 50.0,
    device: str | None = "cpu",
    backend: str | None = None,
    fitness: str = VELOCITY,
    tilt: bool = False,
    failed: Sequence[str] = (),
    options: FgrnOptions | None = None,
) -> EvaluationResult:
    """One trial of `seconds` per genome (a Genome, or a genome, champion or best.json
    file) on `robot`, all in one batch: the fitness (velocity, m/s, by default) and
    validity of each. `backend` names the engine (default: the device's); `tilt` gives
    the cells the tilt input at assembly; `failed` modules fail from the start."""
    from fgrn_warp.sim.episode import EpisodeEvaluator
    from fgrn_warp.sim.trial import lasting_section

    batch = [genomes] if isinstance(genomes, Genome | str | Path) else list(genomes)
    batch = [g if isinstance(g, Genome) else load_genome(g) for g in batch]
    evaluator = EpisodeEvaluator(
        load_robot(robot),
        sim=None if backend is None else {"backend": backend},
        trial=lasting_section(seconds),
        device=device,
        tilt_input=tilt,
        failed_modules=list(failed),
        options=options,
        fitness=fitness,
    )
    return evaluator.evaluate(batch)


@dataclass(frozen=True)
class Result:
    """A run folder as `evolve` left it: its config, each generation's stats
    (generations.csv's rows) and each run's best (run-NN/best.json)."""

    folder: Path
    config: ExperimentConfig
    generations: tuple[dict, ...]
    bests: tuple[rf.BestOfRun, ...]

    @property
    def best(self) -> rf.BestOfRun:
        """The best of all runs (its `velocity` is the experiment's fitness)."""
        return max(self.bests, key=lambda b: b.velocity)

    @classmethod
    def read(cls, folder: str | Path) -> Result:
        """The result of a run folder on disk (finished or not)."""
        from fgrn_warp.evo.evolution import load_evolution

        evolution = load_evolution(folder)
        bests = tuple(best for _, best in rf.read_bests(evolution.folder))
        return cls(evolution.folder, evolution.config, tuple(evolution.history), bests)


def evolve(
    config: ExperimentConfig | str | Path,
    out: str | Path = "runs",
    *,
    listeners: Iterable[Listener] = (),
    evaluator: Evaluator | None = None,
    workers: int | str | None = 1,
    stop_after: int | None = None,
) -> Result:
    """Evolve `config` (a config, or an experiment's name or path) into a new run folder
    under `out`, with its checkpoint after each generation and `listeners` told of each
    generation and of the end (e.g. `fgrn_warp.RunReport()` for summary.md and
    fig7.png: evolution itself writes no report). `evaluator` replaces the episode
    evaluator the config builds (over `workers` processes)."""
    from fgrn_warp.evaluators import close_evaluators, make_evaluator
    from fgrn_warp.evo.evolution import start_evolution

    if not isinstance(config, ExperimentConfig):
        config = load_experiment(config)
    built = evaluator is None
    evaluator = make_evaluator(config, workers) if built else evaluator
    try:
        evolution = start_evolution(config, out, evaluator, argv=["fgrn_warp.evolve", config.name])
        drive(evolution, [Checkpointer(), *listeners], stop_after)
    finally:
        if built:
            close_evaluators([evaluator])
    return Result.read(evolution.folder)
