"""Robust evaluation, beyond the paper (docs/experiments.md, "Robust evaluation"): a
genome's fitness is the mean of K trials, each in its own perturbed environment.

A trial's environment turns the whole robot by a yaw drawn in [-yaw_deg, yaw_deg]
(`SimConfig.initial_yaw_deg`), scales the shell and the tyre friction each by a factor
drawn in [1 - friction, 1 + friction] and the servo's gains `servo_kp` and `servo_kd`
each by one in [1 - servo_gains, 1 + servo_gains], all uniform. The K environments are
drawn from the experiment's seed, `SeedSequence(seed, spawn_key=(ROBUST_KEY, k))`, not
from a run's or a batch's: every genome of every run of an experiment meets the same K
environments (common random numbers), so a genome's fitness depends neither on its
batch nor on the runs beside it (the `Evaluator` promise, fgrn_warp.evaluation), and a
resumed run equals an uninterrupted one.

`RobustSettings` is the config's `robust:` section; `trial_simulations` turns it into
the K simulation sections that an `EvaluatorSpec` carries (`trial_simulations`), so a
worker process builds the same K trials from the spec alone; `RobustEvaluator` holds an
episode evaluator for each and averages them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from fgrn_warp.errors import ConfigError

# The first word of a robust trial's spawn key: (ROBUST_KEY, k) has two words where a
# run's has one, (i,), and no run index comes near it, so no run's seed sequence is one.
ROBUST_KEY = 0x524F42  # "ROB"


@dataclass(frozen=True)
class RobustSettings:
    """The `robust:` section; `trials: 1` (the default) is the paper's one unperturbed trial."""

    trials: int = field(default=1, metadata={"ge": 1, "le": 1000})  # K
    yaw_deg: float = field(default=10.0, metadata={"ge": 0.0, "le": 180.0})  # initial yaw in [-yaw_deg, yaw_deg]
    friction: float = field(default=0.10, metadata={"ge": 0.0, "lt": 1.0})  # frictions scaled in [1 - f, 1 + f]
    servo_gains: float = field(default=0.10, metadata={"ge": 0.0, "lt": 1.0})  # gains scaled in [1 - g, 1 + g]

    @property
    def on(self) -> bool:
        """Whether a genome is evaluated on perturbed trials (K > 1)."""
        return self.trials > 1

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TrialEnvironment:
    """One perturbed trial: the yaw in degrees and the factor of each scaled setting."""

    yaw_deg: float
    friction: float
    tyre_friction: float
    servo_kp: float
    servo_kd: float

    SCALED = ("friction", "tyre_friction", "servo_kp", "servo_kd")  # SimConfig's fields

    def simulation(self, sim) -> dict:
        """The fields of a `SimConfig` `sim` that this trial changes, as its section spells them."""
        yaw = sim.initial_yaw_deg + self.yaw_deg
        if not -180.0 <= yaw <= 180.0:  # a stated initial yaw plus the drawn one, turned back into range
            yaw = (yaw + 180.0) % 360.0 - 180.0
        return {"initial_yaw_deg": yaw, **{name: getattr(sim, name) * getattr(self, name) for name in self.SCALED}}


def environments(settings: RobustSettings, seed: int) -> list[TrialEnvironment]:
    """The K environments of an experiment of `seed`: a pure function of the two."""
    drawn = []
    for k in range(settings.trials):
        u = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(ROBUST_KEY, k))).uniform(-1.0, 1.0, 5)
        drawn.append(
            TrialEnvironment(
                yaw_deg=float(settings.yaw_deg * u[0]),
                friction=float(1.0 + settings.friction * u[1]),
                tyre_friction=float(1.0 + settings.friction * u[2]),
                servo_kp=float(1.0 + settings.servo_gains * u[3]),
                servo_kd=float(1.0 + settings.servo_gains * u[4]),
            )
        )
    return drawn


def trial_simulations(settings: RobustSettings, seed: int, simulation: dict, trial) -> tuple[dict, ...]:
    """The simulation section of each of the K trials (`simulation` with its trial's
    changes); () where the settings are off (the paper's single trial)."""
    if not settings.on:
        return ()
    from fgrn_warp.sim.config import SimConfig

    sim = SimConfig.from_dict(simulation, source="simulation", trial=trial)
    return tuple({**simulation, **env.simulation(sim)} for env in environments(settings, seed))


# ---- the evaluator -----------------------------------------------------------------------


class RobustEvaluator:
    """The `Evaluator` (fgrn_warp.evaluation) of a spec with `trial_simulations`: one
    episode evaluator per trial, each built from the spec with that trial's simulation;
    a genome's fitness is the mean of its K trials' fitnesses, and it is invalid where
    any trial is (its reason names the first such trial). The episode evaluator's other
    settings (morph, trial, failed, sensing, …) are the first trial's, which all share;
    `sim` is the spec's own, unperturbed."""

    def __init__(self, spec):
        from fgrn_warp.sim.episode import EpisodeEvaluator, sim_config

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
        from fgrn_warp.evaluation import EvaluationResult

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
