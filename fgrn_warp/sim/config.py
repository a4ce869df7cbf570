"""Simulation settings: physics step, solver options, servo gains, trial timing.

`SimConfig.from_dict` / `SimConfig.from_yaml` validate every field and raise
`SimConfigError` naming the source and the field.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from pathlib import Path

import yaml

from fgrn_warp.errors import FgrnError


class SimConfigError(FgrnError):
    """A simulation config with an unknown field or a value out of range."""


@dataclass(frozen=True)
class SimConfig:
    """Physics and servo settings for `RobotWorlds` (docs/atron.md §3-4).

    `dt` is the physics step; one control period (1.5 s) is `substeps` steps, so
    `substeps * dt == control_period` always holds (dt is derived from substeps).
    """

    control_period: float = 1.5  # s, one 90 deg turn at full speed (docs/atron.md §4)
    substeps: int = 300  # physics steps per control period -> dt = 5 ms (chosen by benchmarks/physics_check.py)
    settle_time: float = 1.0  # s, motors holding before the trial (docs/atron.md §4)
    # MuJoCo(-Warp) solver options. The contact values below are chosen against
    # soft-contact creep, measured with benchmarks/rolling.py (docs/robots.md,
    # "Contact model"): with a pyramidal cone and impratio 1 a driven tyre creeps 16 %
    # under the axle skid's drag; an elliptic cone with impratio 10 (MuJoCo's own
    # remedy for slip) leaves ~1 %.
    solver: str = "newton"  # "newton" or "cg"
    integrator: str = "implicitfast"  # "euler", "implicitfast", "implicit"
    cone: str = "elliptic"  # "pyramidal" or "elliptic"
    iterations: int = 10
    # MuJoCo C ends the whole constraint solve when a line search runs out of
    # iterations without improvement; with an elliptic cone 5 is too few and the
    # unconverged contact force launches the robot. 20 converges on both backends.
    ls_iterations: int = 20
    tolerance: float = 1e-6
    # MuJoCo's noslip post-pass; with the elliptic cone it changes the two-wheeler by
    # < 1 % (measured), so it is off (it costs a dual solve per step).
    noslip_iterations: int = 0
    impratio: float = 10.0  # frictional-to-normal impedance ratio; > 1 makes friction stiffer (less creep)
    njmax: int = 0  # constraint rows per world; 0 = sized from the robot
    nconmax: int = 0  # contacts per world; 0 = sized from the robot
    # "mujoco_warp" (the default on every device; "auto" means it too): MuJoCo-Warp, one
    # Newton world per robot, all at the origin, each trial stage a captured graph (CUDA
    # graph on a GPU, Warp's CPU graph on the CPU), so a robot's result does not depend
    # on its world index or the batch.
    # "mujoco_cpu" (opt-in, CPU only): MuJoCo C, all robots in one MuJoCo world at grid
    # offsets (each its own constraint island); ~3x faster on the CPU for large batches,
    # but a robot's float32 state round trip happens at its own offset, so its result
    # depends on its world index at the level of rounding (chaotic gaits: up to a few %).
    backend: str = "mujoco_warp"
    # Contact materials (docs/atron.md §4 lets shells and tyres differ; docs/robots.md,
    # "Contact model"). MuJoCo gives a contact the larger friction of its two geoms, so
    # the floor gets the smaller of the two values and each pair takes its module
    # material's value. Measured with benchmarks/rolling.py: with shells at 1.0 the
    # two-wheeler driven backwards pushes its skid, which sticks and slips, and the
    # tyres slip 21 % (0.037 m/s); with plastic shells at 0.5 it rolls at 99.7 %.
    friction: float = 0.5  # hard plastic shell, on the floor and on a module (plastic on hard surfaces: 0.3-0.5)
    tyre_friction: float = 1.0  # rubber tyre ring (rubber on hard, dry surfaces: ~1; the first version's value)
    # Tyre of a wheel module: "ring" (a rubber band of radius tyre_scale x radius on the
    # north hemisphere's rim, a cylinder tyre_width wide; the north hull keeps the
    # module radius) or "hull" (the first version: the whole north hull scaled).
    tyre: str = "ring"
    tyre_width: float = 0.006  # m, ring width along the hinge axis (choice)
    contact_gap: float = 0.0  # m, contacts reported before touching (Newton's default 0.1 m is costly)
    # Position servo: PD gains on the hinge, torque clipped by the module's torque limit.
    servo_kp: float = 30.0  # N m / rad
    servo_kd: float = 0.3  # N m s / rad
    armature: float = 0.002  # kg m^2, reflected motor inertia; keeps stiff PD stable
    windup_limit: float = math.pi / 4  # rad, reference never leads the measured angle by more
    hull_rings: int = 1  # latitude rings between equator and pole of the faceted hemisphere
    hull_segments: int = 32  # equator vertices; 32 and 1 ring give a 56-vertex hull (smooth rolling)
    # Validity (docs/atron.md §4: a launched body makes the individual invalid).
    max_com_height: float = 1.0  # m
    max_body_speed: float = 5.0  # m/s

    @property
    def dt(self) -> float:
        """Physics step in seconds."""
        return self.control_period / self.substeps

    @property
    def settle_steps(self) -> int:
        """Physics steps of the settling phase."""
        return max(1, round(self.settle_time / self.dt))

    def replace(self, **changes) -> SimConfig:
        """A copy with some fields changed (validated)."""
        return SimConfig.from_dict({**dataclasses.asdict(self), **changes}, source="SimConfig.replace")

    @classmethod
    def from_dict(cls, data: dict | None, source: str = "<dict>") -> SimConfig:
        """Build a config from a mapping; unknown fields and bad values raise SimConfigError."""
        data = dict(data or {})
        if "dt" in data:
            # Accept dt for convenience; it must divide the control period evenly.
            dt = data.pop("dt")
            period = float(data.get("control_period", cls.control_period))
            if not isinstance(dt, (int, float)) or dt <= 0:
                raise SimConfigError(f"{source}: field 'dt' must be a positive number, got {dt!r}")
            n = round(period / dt)
            if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
                raise SimConfigError(f"{source}: field 'dt' = {dt} does not divide control_period {period} evenly")
            if "substeps" in data and data["substeps"] != n:
                raise SimConfigError(f"{source}: fields 'dt' and 'substeps' disagree")
            data["substeps"] = n
        known = {f.name: f for f in fields(cls)}
        unknown = set(data) - set(known)
        if unknown:
            raise SimConfigError(f"{source}: unknown field(s) {sorted(unknown)}; allowed: {sorted(known)} and 'dt'")
        values = {}
        for name, value in data.items():
            f = known[name]
            kind = type(getattr(cls, name)) if hasattr(cls, name) else type(f.default)
            if kind is bool:
                if not isinstance(value, bool):
                    raise SimConfigError(f"{source}: field '{name}' must be true/false, got {value!r}")
            elif kind is int:
                if isinstance(value, bool) or not isinstance(value, int):
                    raise SimConfigError(f"{source}: field '{name}' must be an integer, got {value!r}")
            elif kind is float:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise SimConfigError(f"{source}: field '{name}' must be a number, got {value!r}")
                value = float(value)
            elif kind is str and not isinstance(value, str):
                raise SimConfigError(f"{source}: field '{name}' must be a string, got {value!r}")
            values[name] = value
        cfg = cls(**values)
        cfg._validate(source)
        return cfg

    @classmethod
    def from_yaml(cls, path: str | Path) -> SimConfig:
        """Load a config from a YAML mapping file."""
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as e:
            raise SimConfigError(f"{path}: cannot read simulation config: {e}") from None
        if not isinstance(data, dict):
            raise SimConfigError(f"{path}: a simulation config must be a mapping")
        return cls.from_dict(data, source=str(path))

    def _validate(self, source: str) -> None:
        def need(cond: bool, fieldname: str, what: str):
            if not cond:
                raise SimConfigError(f"{source}: field '{fieldname}' {what}, got {getattr(self, fieldname)!r}")

        need(self.control_period > 0, "control_period", "must be positive")
        need(self.substeps >= 1, "substeps", "must be at least 1")
        need(self.settle_time >= 0, "settle_time", "must be non-negative")
        need(self.solver in ("newton", "cg"), "solver", "must be 'newton' or 'cg'")
        need(self.backend in ("auto", "mujoco_warp", "mujoco_cpu"), "backend", "must be auto/mujoco_warp/mujoco_cpu")
        need(
            self.integrator in ("euler", "implicitfast", "implicit"),
            "integrator",
            "must be euler/implicitfast/implicit",
        )
        need(self.cone in ("pyramidal", "elliptic"), "cone", "must be 'pyramidal' or 'elliptic'")
        need(self.iterations >= 1, "iterations", "must be at least 1")
        need(self.ls_iterations >= 1, "ls_iterations", "must be at least 1")
        need(self.tolerance >= 0, "tolerance", "must be non-negative")
        need(self.impratio > 0, "impratio", "must be positive")
        need(self.noslip_iterations >= 0, "noslip_iterations", "must be non-negative")
        need(self.njmax >= 0, "njmax", "must be non-negative (0 = automatic)")
        need(self.nconmax >= 0, "nconmax", "must be non-negative (0 = automatic)")
        need(self.friction >= 0, "friction", "must be non-negative")
        need(self.tyre_friction >= 0, "tyre_friction", "must be non-negative")
        need(self.tyre in ("ring", "hull"), "tyre", "must be 'ring' or 'hull'")
        need(0 < self.tyre_width <= 0.05, "tyre_width", "must be in (0, 0.05] m")
        need(self.contact_gap >= 0, "contact_gap", "must be non-negative")
        need(self.servo_kp > 0, "servo_kp", "must be positive")
        need(self.servo_kd >= 0, "servo_kd", "must be non-negative")
        need(self.armature >= 0, "armature", "must be non-negative")
        need(0 < self.windup_limit <= math.pi, "windup_limit", "must be in (0, pi]")
        need(1 <= self.hull_rings <= 6, "hull_rings", "must be 1..6")
        need(8 <= self.hull_segments <= 96, "hull_segments", "must be 8..96")
        need(self.max_com_height > 0, "max_com_height", "must be positive")
        need(self.max_body_speed > 0, "max_body_speed", "must be positive")
