"""The GA's only view of a simulator: give it genomes, get velocities back.

The evolutionary loop (`fgrn_warp.evo.evolution`) knows nothing of Newton or Warp; it
calls `Evaluator.evaluate` once per batch (every child of every run of a generation)
and reads an `EvaluationResult`. `make_evaluator` builds the episode evaluator of
`fgrn_warp.sim.episode` from an experiment config, importing it only when asked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from fgrn_warp.fgrn.genome import Genome

if TYPE_CHECKING:
    from fgrn_warp.evo.config import ExperimentConfig


class EvaluatorNotBuiltError(RuntimeError):
    """The simulator-side evaluator this experiment needs does not exist (yet)."""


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

    Promise the GA relies on: the result for a genome does not depend on the other
    genomes in the batch, nor on the batch size (so a run's result does not depend
    on which runs share its batch, and a resumed run equals an uninterrupted one).
    """

    device_name: str  # e.g. "cuda:0 (NVIDIA H100 80GB HBM3)" or "cpu"; goes to manifest.json

    def evaluate(self, genomes: list[Genome]) -> EvaluationResult: ...


def make_evaluator(config: ExperimentConfig, workers=None) -> Evaluator:
    """The episode evaluator of `fgrn_warp.sim.episode` for this experiment, over
    `workers` processes (default: the config's `evaluation.workers`, else one per core
    on a CPU and 1 on a GPU) or a Ray cluster (fgrn_warp.evo.workers). Its settings are
    checked here, in this process, before any worker starts."""
    try:
        from fgrn_warp.sim.episode import EpisodeEvaluator
    except ImportError as exc:
        raise EvaluatorNotBuiltError(
            f"{config.source}: robot {config.robot!r} needs fgrn_warp.sim.episode.EpisodeEvaluator, "
            f"which could not be imported ({exc}); is the project installed (make install)?"
        ) from None
    from fgrn_warp.evo import workers as W

    local = EpisodeEvaluator(
        robot=config.robot,
        sim=dict(config.simulation),
        trial=config.trial.to_dict(),
        device=config.device,
        tilt_input=config.genome.tilt_input,
        failed_modules=list(config.failed_modules),
        options=config.fgrn,
    )
    chosen = W.parse_workers(config.evaluation.workers if workers is None else workers)
    if chosen is None:
        chosen = W.default_workers(local.device)
    if chosen == 1:
        return local
    spec = W.EvaluatorSpec(
        config.robot,
        dict(config.simulation),
        config.trial.to_dict(),
        local.device,
        config.genome.tilt_input,
        tuple(config.failed_modules),
        config.fgrn.to_dict(),
    )
    if isinstance(chosen, str):
        address = None if chosen == "ray" else chosen
        return W.RayEvaluator(
            spec, address, device_name=local.device_name, backend_name=local.backend_name, local=local
        )
    return W.PoolEvaluator(spec, chosen, device_name=local.device_name, backend_name=local.backend_name, local=local)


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
