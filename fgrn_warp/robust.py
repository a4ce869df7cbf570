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
worker process builds the same K trials from the spec alone;
`fgrn_warp.sim.robust.RobustEvaluator` holds an episode evaluator for each and averages them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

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


__all__ = ["ROBUST_KEY", "RobustSettings", "TrialEnvironment", "environments", "trial_simulations"]
