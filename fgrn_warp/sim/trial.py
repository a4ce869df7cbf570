"""The trial (docs/atron.md §4): its timing, the same timing in physics steps, and the
loop that runs it.

`Trial` is the one holder of the trial's timing: the experiment configs' `trial:`
section, best.json and champion records store its `to_dict()`. The physics step is
the simulation's (`SimConfig.substeps` steps per control period), so
`Trial.steps(substeps)` is the one place where seconds become physics steps, and
`run_trial` the one loop over them: settle, then per decision the cells' tick, the
commands to the servo and the period's physics steps. A plain module: no Warp, nothing
of `evo`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from fgrn_warp.errors import ConfigError
from fgrn_warp.fields import check_fields

if TYPE_CHECKING:
    from fgrn_warp.sim.physics import RobotWorlds


def decisions_for(duration_s: float, control_period_s: float) -> int:
    """Decisions at t = 0, period, … strictly before the end of the trial."""
    return max(1, math.ceil(duration_s / control_period_s - 1e-9))


@dataclass(frozen=True)
class Trial:
    """Settle `settle_s` with the motors holding, then `decisions` decisions at t = 0,
    period, …; the velocity is the horizontal centre-of-mass distance over `duration_s`,
    divided by it."""

    settle_s: float = field(default=1.0, metadata={"ge": 0})
    control_period_s: float = field(default=1.5, metadata={"gt": 0})  # one 90° turn at full speed (docs/atron.md §4)
    decisions: int = field(default=34, metadata={"ge": 1})  # at t = 0, 1.5, …, 49.5 s
    duration_s: float = field(default=50.0, metadata={"gt": 0})  # velocity = distance / duration_s

    @property
    def last_period_s(self) -> float:
        """Seconds from the last decision to the end (0.5 s of the paper's 50 s trial)."""
        return self.duration_s - (self.decisions - 1) * self.control_period_s

    def steps(self, substeps: int) -> TrialSteps:
        """This trial in physics steps of `control_period_s / substeps` seconds."""
        dt = self.control_period_s / substeps
        return TrialSteps(
            dt=dt,
            settle=max(1, round(self.settle_s / dt)),
            period=substeps,
            decisions=self.decisions,
            last=max(1, round(self.last_period_s / dt)),
        )

    def to_dict(self) -> dict:
        """The `trial:` section of a config file, best.json or champion record."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping | None, source: str = "trial") -> Trial:
        """A `trial:` mapping (missing keys take the paper's values, but `decisions`, which
        the duration and period give where it is left out); errors name `source` and the
        field (`trial.decisions`)."""
        trial = cls(**check_fields(cls, data, source, section="trial", error=ConfigError))
        expected = decisions_for(trial.duration_s, trial.control_period_s)
        if not isinstance(data, Mapping) or "decisions" not in data:
            return dataclasses.replace(trial, decisions=expected)
        if trial.decisions != expected:
            raise ConfigError(
                f"{source}: field 'trial.decisions' is {trial.decisions}, but a {trial.duration_s:g} s trial with "
                f"control period {trial.control_period_s:g} s has {expected} decisions (t = 0, "
                f"{trial.control_period_s:g}, …); set trial.decisions to {expected}"
            )
        return trial

    @classmethod
    def lasting(cls, duration_s: float, control_period_s: float = 1.5, settle_s: float = 1.0) -> Trial:
        """The trial of `duration_s` with decisions every `control_period_s` strictly before its end."""
        return cls.from_dict(
            {
                "settle_s": settle_s,
                "control_period_s": control_period_s,
                "decisions": decisions_for(duration_s, control_period_s),
                "duration_s": duration_s,
            },
            source="trial",
        )


def lasting_section(seconds: float, period: float = 1.5, settle: float = 1.0) -> dict:
    """The `trial:` section of a trial of `seconds` (a command's `--seconds`) with
    decisions every `period` strictly before its end (`Trial.lasting`)."""
    if not seconds > 0:
        raise ConfigError(f"--seconds must be positive, got {seconds}")
    return Trial.lasting(float(seconds), period, settle).to_dict()


@dataclass(frozen=True)
class TrialSteps:
    """A trial in physics steps: `settle` steps, then `decisions` periods of `period`
    steps each, the last one `last` steps long."""

    dt: float  # s, one physics step
    settle: int
    period: int
    decisions: int
    last: int

    @property
    def total(self) -> int:
        """Physics steps of the whole trial, settling included."""
        return self.settle + (self.decisions - 1) * self.period + self.last


def run_trial(
    worlds: RobotWorlds,
    steps: TrialSteps,
    decide: Callable[[], None] | None = None,
    finish: Callable[[], None] | None = None,
    on_period: Callable[[int], None] | None = None,
    run_steps: Callable[[int], None] | None = None,
    stage: Callable[[str, Callable[[], None]], None] | None = None,
) -> None:
    """Settle, then per decision: `decide` (device work that writes `worlds.commands`,
    e.g. the FGRN tick), the commands to the servo, the period's physics steps; after
    the last period, `finish`.

    `on_period(d)` runs on the host before decision d (d = 0 right after settling);
    `run_steps(n)` runs n physics steps (default `worlds.run_steps`; a recorder steps in
    pieces and reads the state between them); `stage(name, fn)` runs each stage, named
    "settle", "period" (every one but the last, all the same work) and "last" (the last
    period and `finish`), so that an episode can capture each as a graph once and
    replay it."""
    run_steps = run_steps or worlds.run_steps
    stage = stage or (lambda name, fn: fn())

    def period(n: int) -> None:
        if decide is not None:
            decide()
        worlds.apply_commands()
        run_steps(n)

    def last() -> None:
        period(steps.last)
        if finish is not None:
            finish()

    stage("settle", lambda: run_steps(steps.settle))
    for d in range(steps.decisions):
        if on_period is not None:
            on_period(d)
        if d < steps.decisions - 1:
            stage("period", lambda: period(steps.period))
        else:
            stage("last", last)
