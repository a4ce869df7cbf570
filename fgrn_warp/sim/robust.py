"""The evaluator of a robust evaluation (fgrn_warp.robust, docs/experiments.md "Robust
evaluation"): one episode evaluator per perturbed trial of a spec's `trial_simulations`,
a genome's fitness the mean of its K trials; and `evaluator_of_spec`, the one function
that builds the evaluator of a spec in this process (a worker process's too)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluationResult, EvaluatorSpec
from fgrn_warp.sim.episode import EpisodeEvaluator, sim_config


def evaluator_of_spec(spec: EvaluatorSpec):
    """The evaluator of `spec` in this process: an episode evaluator, or where the spec
    has perturbed trials (`trial_simulations`) a `RobustEvaluator` of one episode
    evaluator each. Worker processes build theirs with it too."""
    if spec.trial_simulations:
        return RobustEvaluator(spec)
    return EpisodeEvaluator.from_spec(spec)


class RobustEvaluator:
    """The `Evaluator` (fgrn_warp.evaluation) of a spec with `trial_simulations`: one
    episode evaluator per trial, each built from the spec with that trial's simulation;
    a genome's fitness is the mean of its K trials' fitnesses, and it is invalid where
    any trial is (its reason names the first such trial). The episode evaluator's other
    settings (morph, trial, failed, sensing, …) are the first trial's, which all share;
    `sim` is the spec's own, unperturbed."""

    def __init__(self, spec):
        if not spec.trial_simulations:
            raise ConfigError("a robust evaluator needs the spec's trial_simulations (one per trial)")
        self.spec = spec
        self.evaluators = [
            EpisodeEvaluator.from_spec(replace(spec, sim=dict(sim), trial_simulations=()))
            for sim in spec.trial_simulations
        ]
        self.sim = sim_config(spec.sim, self.evaluators[0].trial)

    def __getattr__(self, name):
        evaluators = self.__dict__.get("evaluators")
        if not evaluators or name.startswith("_"):
            raise AttributeError(name)
        return getattr(evaluators[0], name)

    @property
    def trials(self) -> int:
        return len(self.evaluators)

    @property
    def threads(self) -> int | None:
        return self.evaluators[0].threads

    @threads.setter
    def threads(self, value: int | None) -> None:
        for evaluator in self.evaluators:
            evaluator.threads = value

    def fitness_of(self, result):
        """A robust result's `velocity` is already the mean fitness of its trials."""
        return result.velocity

    def episode(self, n_worlds: int) -> _RobustEpisode:
        return _RobustEpisode(self, n_worlds)

    def run(self, genomes, failed=None, frame_every=None, options=None):
        """The joined record of one batch (`combined`); frames only of a single trial."""
        if frame_every is not None:
            raise ConfigError(
                f"a robust evaluation ({self.trials} trials) records no frames; replay one trial (robust.trials: 1)"
            )
        mask = self.failed if failed is None else failed
        return self.episode(len(genomes)).start(genomes, mask, options).result()

    def evaluate(self, genomes, failed=None, options=None):
        return self.start(genomes, failed, options).result()

    def start(self, genomes, failed=None, options=None) -> _PendingEvaluation:
        mask = self.failed if failed is None else failed
        return _PendingEvaluation(self.episode(len(genomes)).start(genomes, mask, options))


class _RobustEpisode:
    """The K episodes of one batch size, started together (on a GPU each on its own
    evaluator's stream, side by side)."""

    def __init__(self, robust: RobustEvaluator, n_worlds: int):
        self.robust, self.n_worlds = robust, n_worlds

    def start(self, genomes, failed, options=None) -> _PendingTrials:
        pending = [e.episode(self.n_worlds).start(genomes, failed, options) for e in self.robust.evaluators]
        return _PendingTrials(self.robust, pending)


class _PendingTrials:
    def __init__(self, robust: RobustEvaluator, pending: list):
        self.robust, self.pending = robust, pending

    def result(self):
        results = [p.result() for p in self.pending]
        return combined(results, [e.fitness_of(r) for e, r in zip(self.robust.evaluators, results)])


class _PendingEvaluation:
    def __init__(self, trials: _PendingTrials):
        self.trials = trials

    def result(self):
        result = self.trials.result()
        return EvaluationResult(result.velocity, result.valid, result.reasons)


def combined(results: list, fitnesses: list[np.ndarray]):
    """One `EpisodeResult` of K trials of a batch: `velocity` the mean of the trials'
    fitnesses (0 where invalid), valid where every trial is, the first invalid trial's
    reason; the traces (commands, outputs, com, hinge, inputs) are the first trial's."""
    k = len(results)
    valid = np.logical_and.reduce([r.valid for r in results])
    mean = np.stack([np.asarray(f, dtype=np.float64) for f in fitnesses]).mean(axis=0)
    reasons = []
    for i in range(len(valid)):
        bad = next(((t, r.reasons[i]) for t, r in enumerate(results) if not r.valid[i]), None)
        reasons.append(None if bad is None else f"trial {bad[0] + 1} of {k}: {bad[1]}")
    return replace(results[0], velocity=np.where(valid, mean, 0.0), valid=valid, reasons=reasons, frames=None)


__all__ = ["RobustEvaluator", "combined", "evaluator_of_spec"]
