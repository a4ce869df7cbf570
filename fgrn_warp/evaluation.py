"""The protocol the GA and the simulator meet at: give it genomes, get velocities back.

A leaf module: it imports nothing of `evo`, `sim` or `robot`. The GA
(`fgrn_warp.evo`) sees only an `Evaluator` and the `EvaluationResult` it returns; the
simulator side (`fgrn_warp.sim.episode.EpisodeEvaluator`, and its process and Ray
pools in `fgrn_warp.workers`) implements it. `EvaluatorSpec` is the plain data an
evaluator is built from; `fgrn_warp.evaluators.make_evaluator` is the one function
that builds one (from a spec, an experiment config or a champion record).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from fgrn_warp.fields import shown

if TYPE_CHECKING:
    from fgrn_warp.fgrn.genome import Genome
    from fgrn_warp.fgrn.options import FgrnOptions


@dataclass
class EvaluationResult:
    """Velocities of one batch of genomes, in the order they were given.

    `velocity[i]` is the fitness in m/s; an invalid individual (non-finite simulation,
    contact overflow, launched body: docs/atron.md §4) has `valid[i] = False`, velocity 0
    and a one-line `reasons[i]`; valid individuals have `reasons[i] = None`.
    """

    velocity: np.ndarray  # float64 (N,)
    valid: np.ndarray  # bool (N,)
    reasons: list[str | None]

    def __post_init__(self):
        self.velocity = np.asarray(self.velocity, dtype=np.float64).reshape(-1)
        self.valid = np.asarray(self.valid, dtype=bool).reshape(-1)
        self.reasons = list(self.reasons)
        n = self.velocity.shape[0]
        if self.valid.shape[0] != n or len(self.reasons) != n:
            raise ValueError(
                f"EvaluationResult: velocity has {n} entries, valid {self.valid.shape[0]}, "
                f"reasons {len(self.reasons)}; all three must have one entry per genome"
            )
        # A non-finite velocity is no fitness either; an invalid individual scores 0 (docs/atron.md §4).
        finite = np.isfinite(self.velocity)
        self.reasons = [
            r if ok or not v else "non-finite velocity" for r, ok, v in zip(self.reasons, finite, self.valid)
        ]
        self.valid = self.valid & finite
        self.velocity = np.where(self.valid, self.velocity, 0.0)


@runtime_checkable
class Evaluator(Protocol):
    """Anything that turns a batch of genomes into velocities.

    `failed` (M,) or (N, M) booleans override the evaluator's failed modules; `options`
    gives the FGRN rules, one for all or one per genome (default: the evaluator's).

    Promise the GA relies on: the result for a genome does not depend on the other
    genomes in the batch, nor on the batch size (so a run's result does not depend
    on which runs share its batch, and a resumed run equals an uninterrupted one).
    """

    device_name: str  # e.g. "cuda:0 (NVIDIA H100 80GB HBM3)" or "cpu"; goes to manifest.json

    def evaluate(
        self,
        genomes: list[Genome],
        failed: np.ndarray | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> EvaluationResult: ...


class PendingEvaluation(Protocol):
    """A batch given to an evaluator whose result is read later (`start_evaluation`)."""

    def result(self) -> EvaluationResult: ...


@dataclass
class Evaluated:
    """A pending evaluation that is already done: what `start_evaluation` gives for an
    evaluator that cannot overlap its batches with the caller's other work."""

    value: EvaluationResult

    def result(self) -> EvaluationResult:
        return self.value


def start_evaluation(
    evaluator, genomes: list[Genome], failed: np.ndarray | None = None, options=None
) -> PendingEvaluation:
    """Give `evaluator` a batch and return at once where it can run in the background,
    so that several evaluators' batches can overlap (the robots of Experiment 1 side by
    side, `fgrn_warp.evo.cohort.run_side_by_side`): an episode evaluator on a GPU
    launches its trial on its own CUDA stream, a worker pool sends out its slices. An
    evaluator without `start` evaluates here. `.result()` gives what `evaluate` gives."""
    start = getattr(evaluator, "start", None)
    if start is None:
        return Evaluated(evaluator.evaluate(genomes, failed, options))
    return start(genomes, failed, options)


def check_result(result: EvaluationResult, n: int, evaluator) -> EvaluationResult:
    """The result of a batch of `n` genomes, or an error naming the evaluator."""
    if not isinstance(result, EvaluationResult):
        raise TypeError(
            f"{type(evaluator).__name__}.evaluate returned {type(result).__name__}, expected EvaluationResult"
        )
    if result.velocity.shape[0] != n:
        raise ValueError(
            f"{type(evaluator).__name__}.evaluate returned {result.velocity.shape[0]} velocities for {n} genomes"
        )
    return result


@dataclass(frozen=True)
class EvaluatorSpec:
    """What an episode evaluator is built from (plain data, picklable: it also travels
    to worker processes and Ray tasks). `options` is `FgrnOptions.to_dict()`; None
    means the project's default rules."""

    robot: str
    sim: dict = field(default_factory=dict)
    trial: dict = field(default_factory=dict)
    device: str | None = "cpu"
    tilt_input: bool = False
    failed_modules: tuple[str, ...] = ()
    options: dict | None = None
    threads: int | None = None  # native threads of a threaded backend; None: this machine's cores
    sensors: dict | None = None  # the `sensors` section (docs/model.md §6); None: `tilt_input` says it
    failure_at_s: float | None = None  # the failed modules fail then, s after the first decision (None: from the start)
    fitness: str = "velocity"  # fgrn_warp.fitness: what `velocity` of the result holds
    # A robust evaluation (fgrn_warp.robust): the simulation section of each of its K
    # perturbed trials, used in place of `sim`; () the paper's single trial of `sim`.
    trial_simulations: tuple[dict, ...] = ()

    @classmethod
    def of_config(cls, config, device: str | None = None) -> EvaluatorSpec:
        """The spec of an experiment config (`fgrn_warp.config.ExperimentConfig`)."""
        return cls(
            robot=config.robot,
            sim=dict(config.simulation),
            trial=config.trial.to_dict(),
            device=config.device if device is None else device,
            tilt_input=config.sensors.tilt_input,
            failed_modules=tuple(config.failed_modules),
            options=config.fgrn.to_dict(),
            threads=config.evaluation.threads,
            sensors=config.sensors.to_dict(),
            failure_at_s=config.failure.at_s,
            fitness=config.fitness,
            trial_simulations=config.trial_simulations(),
        )

    def key(self) -> str:
        import json

        return json.dumps(asdict(self), sort_keys=True)


MAX_WORKERS = 100_000  # the most --workers takes (fewer start: `fgrn_warp.evaluators.useful_workers`)


def parse_workers(value) -> int | str | None:
    """`--workers`/`evaluation.workers`: None (automatic), a positive integer, 'gpus' (one
    worker per visible card), 'ray' or 'ray://HOST:PORT'; anything else is a ValueError
    naming what is expected."""
    if value is None or value == "auto":
        return None
    if isinstance(value, str) and (value in ("ray", "gpus") or value.startswith("ray://")):
        return value
    try:
        number = int(value)
    except (TypeError, ValueError):
        number = 0
    if isinstance(value, bool) or number < 1 or (isinstance(value, float) and value != number):
        raise ValueError(f"must be a positive integer, 'gpus', 'ray' or 'ray://HOST:PORT', got {shown(value)}")
    if number > MAX_WORKERS:
        raise ValueError(f"must be at most {MAX_WORKERS} worker processes, got {shown(value)}")
    return number


def default_workers(device: str | None) -> int:
    """The number of cores on a CPU device, 1 on a GPU."""
    if device is not None and str(device).startswith("cuda"):
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)
