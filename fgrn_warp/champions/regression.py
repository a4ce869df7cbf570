"""The velocity regression (docs/champions.md): a champion's trial on the CPU
(`measure_champion`), the spreads that set its tolerances (`world_spread`,
`host_spread`, `with_host_spread`) and the comparison with its record
(`compare_velocity`). `tests/test_champions.py` runs these."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from fgrn_warp.champions.record import ChampionRecord, HostSpread, Regression
from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions

SPREAD_WORLDS = 8  # world indices 0..7 of one MuJoCo C batch
SPREAD_FACTOR = 4.0  # tolerance = max(SPREAD_FACTOR x spread, MIN_TOLERANCE)
MIN_TOLERANCE = 0.005
MIN_HEADING_DEG = 1.0  # heading tolerance = max(SPREAD_FACTOR x heading spread, MIN_HEADING_DEG)
MAX_TOLERANCE = 0.05  # a champion more chaotic than this is no use as a reference
MAX_HEADING_DEG = 30.0  # likewise for the heading

# Absolute floors (m/s) of the CPU velocity, ~80 % of the shipped champions
# (docs/champions.md): all evolved under the default rules (gate off, θ = 0).
VELOCITY_FLOORS = {"two_wheeler": 0.048, "quadruped": 0.027, "crawler": 0.043, "crawler_both_arms_down": 0.042}


# ---- a champion's trial ----------------------------------------------------------------------


def champion_evaluator(
    robot: str,
    simulation: dict,
    trial: dict,
    tilt_input: bool,
    failed_modules=(),
    device="cpu",
    options: FgrnOptions | None = None,
    sensors: dict | None = None,
):
    """The episode evaluator of a champion's settings, in this process (`sensors`: the
    section where `tilt_input` does not say it all)."""
    from fgrn_warp.evaluators import make_evaluator  # the simulator, imported only when a trial runs

    spec = EvaluatorSpec(
        robot,
        sim=dict(simulation),
        trial=dict(trial),
        device=device,
        tilt_input=bool(tilt_input),
        failed_modules=tuple(failed_modules),
        options=None if options is None else options.to_dict(),
        sensors=None if sensors is None else dict(sensors),
    )
    return make_evaluator(spec, workers=1)


def record_evaluator(record: ChampionRecord, robot: str | None = None, device: str = "cpu"):
    """An evaluator with the champion's settings and FGRN rules, on the CPU unless
    `device` says otherwise (`robot` replaces its robot file, e.g. a modified YAML)."""
    return champion_evaluator(
        robot or record.robot,
        record.simulation,
        record.trial.to_dict(),
        record.tilt_input,
        record.failed_modules,
        device=device,
        options=record.options,
        sensors=record.sensors,
    )


@dataclass(frozen=True)
class Measurement:
    """One world's trial of a champion: its velocity and where it went."""

    velocity: float  # m/s
    displacement: tuple[float, float]  # m, horizontal centre-of-mass displacement over the trial

    def heading_from(self, other: tuple[float, float]) -> float:
        """Degrees (0..180) between this displacement and `other`."""
        (x, y), (u, v) = self.displacement, other
        return abs(math.degrees(math.atan2(x * v - y * u, x * u + y * v)))


def measure(genome: Genome, robot: str, evaluator, n_worlds: int = 1) -> list[Measurement]:
    """The genome's trial in each of `n_worlds` worlds of one batch of `evaluator`; an
    invalid trial is an error naming `robot`."""
    result = evaluator.run([genome] * n_worlds)
    for w, (ok, reason) in enumerate(zip(result.valid, result.reasons)):
        if not ok:
            raise ConfigError(f"champion {robot}: world {w} of {n_worlds} is invalid ({reason})")
    moved = result.com[:, -1, :2].astype(float) - result.com[:, 0, :2].astype(float)
    return [Measurement(float(v), (float(d[0]), float(d[1]))) for v, d in zip(result.velocity, moved)]


def measure_champion(record: ChampionRecord, evaluator=None, n_worlds: int = 1) -> list[Measurement]:
    """The champion's trial in each of `n_worlds` worlds of one batch (world 0 of a
    batch of 1 is the regression's measurement); an invalid trial is an error."""
    return measure(record.genome, record.robot, evaluator or record_evaluator(record), n_worlds)


# ---- the spreads and the tolerances they set -------------------------------------------------


def _spread(reference: Measurement, measurements) -> tuple[float, list[float]]:
    """The largest relative velocity change of `measurements` against `reference`, and
    each one's heading change (degrees)."""
    spread = max(abs(m.velocity - reference.velocity) for m in measurements) / reference.velocity
    return spread, [m.heading_from(reference.displacement) for m in measurements]


def _tolerances(spread: float, heading_spread_deg: float) -> dict:
    """The regression tolerances a spread gives (docs/champions.md)."""
    return {
        "tolerance": max(SPREAD_FACTOR * spread, MIN_TOLERANCE),
        "heading_tolerance_deg": max(SPREAD_FACTOR * heading_spread_deg, MIN_HEADING_DEG),
    }


def world_spread(reference: Measurement, worlds: list[Measurement]) -> Regression:
    """How far velocity and heading move with the world index alone, and the
    tolerances they give."""
    spread, headings = _spread(reference, worlds)
    heading = max(headings)
    return Regression(
        worlds=len(worlds),
        velocities=tuple(m.velocity for m in worlds),
        headings_deg=tuple(headings),
        spread=spread,
        heading_spread_deg=heading,
        **_tolerances(spread, heading),
        rule=f"tolerance = max({SPREAD_FACTOR:g} x spread, {MIN_TOLERANCE:g}), spread = max over world "
        f"indices 0..{len(worlds) - 1} of |v_w - cpu_velocity| / cpu_velocity; heading_tolerance_deg = "
        f"max({SPREAD_FACTOR:g} x heading_spread_deg, {MIN_HEADING_DEG:g}), heading_spread_deg = the "
        f"largest angle between a world's displacement and cpu_displacement",
    )


def sound(regression: Regression) -> bool:
    """Whether a genome's tolerances let it be a regression reference."""
    return regression.tolerance <= MAX_TOLERANCE and regression.heading_tolerance_deg <= MAX_HEADING_DEG


def host_spread(reference: Measurement, builds: dict[str, Measurement], host_cpu: str) -> HostSpread:
    """How far velocity and heading move, against the record, with the code the CPU runs:
    `builds` are the champion measured on `host_cpu` with Warp's CPU kernels built for
    several targets (benchmarks/host_spread.py), the rounding another CPU model gives."""
    spread, headings = _spread(reference, builds.values())
    return HostSpread(
        host_cpu=host_cpu,
        velocities={name: m.velocity for name, m in builds.items()},
        headings_deg=dict(zip(builds, headings)),
        spread=spread,
        heading_spread_deg=max(headings),
    )


def with_host_spread(regression: Regression, host: HostSpread) -> Regression:
    """The regression section with `host` added and its tolerances set by the larger of
    the world spread and the host spread."""
    spread = max(regression.spread, host.spread)
    heading = max(regression.heading_spread_deg, host.heading_spread_deg)
    rule = regression.rule.split("; with host:")[0]
    return dataclasses.replace(
        regression,
        host=host,
        **_tolerances(spread, heading),
        rule=f"{rule}; with host: spread and heading_spread_deg are the larger of the world's and the "
        "host's (the champion on another CPU model, its Warp CPU kernels built for several targets, "
        "against cpu_velocity and cpu_displacement)",
    )


# ---- the comparison ----------------------------------------------------------------------------


@dataclass
class VelocityCheck:
    """The regression comparison of one measurement with a champion's record."""

    robot: str
    recorded: float
    measured: float
    tolerance: float
    floor: float | None
    heading_deg: float | None = None  # angle between the measured and recorded displacements
    heading_tolerance_deg: float | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def relative_error(self) -> float:
        return (self.measured - self.recorded) / self.recorded

    def __str__(self) -> str:
        head = (
            f"{self.robot}: measured {self.measured:.6f} m/s, recorded {self.recorded:.6f} m/s "
            f"({100 * self.relative_error:+.3f} %, tolerance ±{100 * self.tolerance:.2f} %"
        )
        if self.heading_deg is not None:
            head += f"; heading off by {self.heading_deg:.2f}°, tolerance {self.heading_tolerance_deg:.2f}°"
        head += f"; floor {self.floor:.4f} m/s)" if self.floor is not None else ")"
        return head + ("" if self.ok else ": " + "; ".join(self.problems))


def compare_velocity(
    record: ChampionRecord, measured: Measurement | float, floor: float | None = None
) -> VelocityCheck:
    """Whether `measured` reproduces the champion's recorded CPU trial: the velocity
    within the recorded tolerance, above the absolute floor, and (for a Measurement)
    heading the same way within the recorded heading tolerance."""
    regression = record.regression
    tolerance = regression.tolerance
    velocity = measured.velocity if isinstance(measured, Measurement) else float(measured)
    check = VelocityCheck(record.robot, record.cpu_velocity, velocity, tolerance, floor)
    if not math.isfinite(check.measured):
        check.problems.append("the velocity is not finite")
        return check
    if tolerance > MAX_TOLERANCE:
        check.problems.append(
            f"the recorded tolerance {tolerance:.3%} exceeds {MAX_TOLERANCE:.0%}: "
            "the champion is too chaotic to be a reference"
        )
    if abs(check.relative_error) > tolerance:
        check.problems.append(f"off by {check.relative_error:+.3%}, more than ±{tolerance:.3%}")
    if floor is not None and check.measured < floor:
        check.problems.append(f"below the floor of {floor} m/s")
    if isinstance(measured, Measurement):
        check.heading_deg = measured.heading_from(record.cpu_displacement)
        check.heading_tolerance_deg = regression.heading_tolerance_deg
        if check.heading_tolerance_deg > MAX_HEADING_DEG:
            check.problems.append(
                f"the recorded heading tolerance {check.heading_tolerance_deg:.1f}° exceeds "
                f"{MAX_HEADING_DEG:g}°: the champion is too chaotic to be a reference"
            )
        if not check.heading_deg <= check.heading_tolerance_deg:
            check.problems.append(
                f"heads {check.heading_deg:.1f}° away from the recorded direction, "
                f"more than {check.heading_tolerance_deg:.2f}°"
            )
    return check
