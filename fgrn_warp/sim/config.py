"""Simulation settings: the physics step, solver options, contact model, servo gains.

The trial's timing (settle time, control period) is the trial's (`fgrn_warp.sim.trial.Trial`);
the physics step is `control_period_s / substeps`. `SimConfig.from_dict` / `from_yaml`
validate every field (`fgrn_warp.fields.check_fields`) and raise `ConfigError`
naming the source and the field.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fgrn_warp.errors import ConfigError
from fgrn_warp.fields import check_fields, is_finite_number, shown
from fgrn_warp.files import parse_yaml, read_text
from fgrn_warp.robot.model_config import PenaltyContact, RobotModelConfig
from fgrn_warp.sim.trial import Trial

# The trial's timing under the names the simulation section had before the trial held
# it: older configs and every champion record still state them. Each is accepted where
# it agrees with the trial (a clash is an error), and says nothing the trial does not.
TRIAL_KEYS = {"control_period": "control_period_s", "settle_time": "settle_s"}


class Backend(enum.StrEnum):
    """The physics engine (`SimConfig.backend`; the values are the config file's)."""

    AUTO = "auto"  # the device's default: MuJoCo C batch on the CPU, MuJoCo-Warp on a GPU (`on`)
    MUJOCO_WARP = "mujoco_warp"
    MUJOCO_CPU = "mujoco_cpu"
    MUJOCO_BATCH = "mujoco_batch"
    # Newton's own solvers with Newton's collision pipeline (docs/fidelity.md).
    NEWTON_FEATHERSTONE = "newton_featherstone"
    NEWTON_XPBD = "newton_xpbd"

    def on(self, device) -> Backend:
        """The engine this value runs on `device` (a Warp device or its name)."""
        if self is not Backend.AUTO:
            return self
        return Backend.MUJOCO_WARP if str(getattr(device, "alias", device)).startswith("cuda") else Backend.MUJOCO_BATCH

    def check_device(self, device, source: str = "simulation") -> None:
        """A ConfigError, naming `source` and the field, where this engine cannot run on
        `device` (MuJoCo C runs on the CPU only)."""
        name = str(getattr(device, "alias", device))
        if self.on(name) in (Backend.MUJOCO_CPU, Backend.MUJOCO_BATCH) and name.startswith("cuda"):
            raise ConfigError(
                f"{source}: field 'backend' {self.value!r} runs on the CPU only, not on {name}; "
                "on a GPU use 'mujoco_warp' or 'auto'"
            )

    @property
    def resolved(self) -> Backend:
        """The engine this value runs on the CPU (`auto`: the MuJoCo C batch)."""
        return self.on("cpu")

    @property
    def is_mujoco(self) -> bool:
        """Whether MuJoCo's constraint solver steps it (else one of Newton's own solvers)."""
        return self.resolved in (Backend.MUJOCO_WARP, Backend.MUJOCO_CPU, Backend.MUJOCO_BATCH)

    @property
    def label(self) -> str:
        """The engine in words, for logs."""
        return _LABELS[self.resolved]


_LABELS = {
    Backend.MUJOCO_WARP: "MuJoCo-Warp",
    Backend.MUJOCO_CPU: "MuJoCo C",
    Backend.MUJOCO_BATCH: "MuJoCo C batch",
    Backend.NEWTON_FEATHERSTONE: "Newton Featherstone",
    Backend.NEWTON_XPBD: "Newton XPBD",
}


# The engine a setting belongs to (a field's metadata "engine"); a field without one is
# every engine's. A config states another engine's setting only at its default, and a
# setting of one solver (metadata "solver", a backend's value) likewise.
MUJOCO = "MuJoCo"
NEWTON = "Newton"


@dataclass(frozen=True)
class SimConfig:
    """Physics and servo settings for `RobotWorlds` (docs/atron.md §3-4).

    The physics step is the trial's control period over `substeps`
    (`Trial.steps(substeps).dt`: 5 ms for the paper's 1.5 s), so a control period is
    always a whole number of steps.
    """

    # Physics steps per control period: 300 (5 ms per 1.5 s) chosen by benchmarks/physics_check.py.
    substeps: int = field(default=300, metadata={"ge": 1, "le": 30000})  # ≥ 50 µs for the paper's 1.5 s period
    # MuJoCo(-Warp) solver options. The contact values below are chosen against
    # soft-contact creep, measured with benchmarks/rolling.py (docs/robots.md,
    # "Contact model"): with a pyramidal cone and impratio 1 a driven tyre creeps 16 %
    # under the axle skid's drag; an elliptic cone with impratio 10 (MuJoCo's own
    # remedy for slip) leaves ~1 %.
    solver: str = field(default="newton", metadata={"engine": MUJOCO, "choices": ("newton", "cg")})
    integrator: str = field(
        default="implicitfast", metadata={"engine": MUJOCO, "choices": ("euler", "implicitfast", "implicit")}
    )
    cone: str = field(default="elliptic", metadata={"engine": MUJOCO, "choices": ("pyramidal", "elliptic")})
    iterations: int = field(default=10, metadata={"engine": MUJOCO, "ge": 1})
    # MuJoCo C ends the whole constraint solve when a line search runs out of
    # iterations without improvement; with an elliptic cone 5 is too few and the
    # unconverged contact force launches the robot. 20 converges on both backends.
    ls_iterations: int = field(default=20, metadata={"engine": MUJOCO, "ge": 1})
    tolerance: float = field(default=1e-6, metadata={"engine": MUJOCO, "ge": 0})
    # MuJoCo's noslip post-pass; with the elliptic cone it changes the two-wheeler by
    # < 1 % (measured), so it is off (it costs a dual solve per step).
    noslip_iterations: int = field(default=0, metadata={"engine": MUJOCO, "ge": 0})
    # Frictional-to-normal impedance ratio; > 1 makes friction stiffer (less creep).
    impratio: float = field(default=10.0, metadata={"engine": MUJOCO, "gt": 0})
    # Constraint rows and contacts per world; 0 = sized from the robot.
    njmax: int = field(default=0, metadata={"engine": MUJOCO, "ge": 0})
    nconmax: int = field(default=0, metadata={"engine": MUJOCO, "ge": 0})
    # "auto" (the default): "mujoco_batch" on the CPU, "mujoco_warp" on a GPU
    # (`Backend.on`); a run folder records the engine it resolved to (fgrn_warp.config).
    # "mujoco_batch" (CPU only): MuJoCo C, one MjData per robot at the origin, all robots
    # stepped on native threads (`evaluation.threads`) by MuJoCo's thread pool; a
    # robot's result does not depend on its batch slot, the batch size, the threads or
    # the workers; ~3x MuJoCo-Warp's speed on the CPU (docs/benchmarks.md).
    # "mujoco_warp": MuJoCo-Warp, one Newton world per robot, all at the origin, each trial stage a captured graph (CUDA
    # graph on a GPU, Warp's CPU graph on the CPU), so a robot's result does not depend
    # on its world index or the batch.
    # "mujoco_cpu" (opt-in, CPU only): MuJoCo C, all robots in one MuJoCo world at grid
    # offsets (each its own constraint island); ~3x faster on the CPU for large batches,
    # but a robot's float32 state round trip happens at its own offset, so its result
    # depends on its world index at the level of rounding (chaotic gaits: up to a few %).
    backend: Backend = Backend.AUTO
    # Newton's own solvers (the newton_* backends, docs/fidelity.md): penalty contacts
    # of normal stiffness contact_ke and damping contact_kd, friction regularised with
    # the viscous slope contact_kf below the slip limit (Featherstone);
    # XPBD solves contacts as position constraints in xpbd_iterations iterations.
    contact_ke: float = field(default=2.0e4, metadata={"engine": NEWTON, "gt": 0})  # N/m
    contact_kd: float = field(default=200.0, metadata={"engine": NEWTON, "ge": 0})  # N s/m
    contact_kf: float = field(default=200.0, metadata={"engine": NEWTON, "ge": 0})  # N s/m
    xpbd_iterations: int = field(default=4, metadata={"engine": NEWTON, "solver": "newton_xpbd", "ge": 1})
    # Solver steps per physics step: penalty contacts need a step of about 1 ms.
    solver_substeps: int = field(default=5, metadata={"engine": NEWTON, "ge": 1, "le": 100})
    # Featherstone's joint-space mass matrix (Newton's update_mass_matrix_interval) and
    # the contacts are recomputed every n-th solver step; each n divides solver_substeps,
    # so every physics step starts with both fresh (docs/fidelity.md, "Cost").
    mass_matrix_every: int = field(
        default=1, metadata={"engine": NEWTON, "solver": "newton_featherstone", "ge": 1, "le": 100}
    )
    collide_every: int = field(default=1, metadata={"engine": NEWTON, "ge": 1, "le": 100})
    # Featherstone's joint-space mass matrix H = J^T M J and its Cholesky factor by Warp's
    # Tile API, one block per articulation (Newton's use_tile_gemm), in place of one thread
    # per articulation (docs/fidelity.md, "Cost"): a different summation order, so a
    # trial moves in its last bits.
    tile_gemm: bool = field(default=False, metadata={"engine": NEWTON, "solver": "newton_featherstone"})
    # On a GPU: contacts sorted after the narrow phase and the solver's atomic sums in a
    # fixed order (Newton's `deterministic`, Warp's RUN_TO_RUN), so a trial repeats bit
    # for bit on one card, at a cost (docs/benchmarks.md). Without it a GPU's threads
    # write contacts and sum forces in any order. The CPU is deterministic either way.
    deterministic: bool = field(default=False, metadata={"engine": NEWTON})
    # Contact materials (docs/atron.md §4 lets shells and tyres differ; docs/robots.md,
    # "Contact model"). MuJoCo gives a contact the larger friction of its two geoms, so
    # the floor gets the smaller of the two values and each pair takes its module
    # material's value. Measured with benchmarks/rolling.py: with shells at 1.0 the
    # two-wheeler driven backwards pushes its skid, which sticks and slips, and the
    # tyres slip 21 % (0.037 m/s); with plastic shells at 0.5 it rolls at 99.7 %.
    friction: float = field(default=0.5, metadata={"ge": 0})  # hard plastic shell (plastic on hard surfaces: 0.3-0.5)
    tyre_friction: float = field(default=1.0, metadata={"ge": 0})  # rubber tyre ring (rubber on hard, dry surfaces: ~1)
    # Tyre of a wheel module: "ring" (a rubber band of radius tyre_scale x radius on the
    # north hemisphere's rim, a cylinder tyre_width wide; the north hull keeps the
    # module radius) or "hull" (the first version: the whole north hull scaled).
    tyre: str = field(default="ring", metadata={"choices": ("ring", "hull")})
    tyre_width: float = field(default=0.006, metadata={"gt": 0, "le": 0.05})  # m, ring width along the hinge axis
    # m, contacts reported before touching (Newton's default 0.1 m is costly).
    contact_gap: float = field(default=0.0, metadata={"ge": 0})
    # Position servo: PD gains on the hinge, torque clipped by the module's torque limit.
    servo_kp: float = field(default=30.0, metadata={"gt": 0})  # N m / rad
    servo_kd: float = field(default=0.3, metadata={"ge": 0})  # N m s / rad
    armature: float = field(default=0.002, metadata={"ge": 0})  # kg m^2, reflected motor inertia; keeps stiff PD stable
    # rad, the reference never leads the measured angle by more
    windup_limit: float = field(default=math.pi / 4, metadata={"gt": 0, "le": math.pi})
    hull_rings: int = field(default=1, metadata={"ge": 1, "le": 6})  # latitude rings between equator and pole
    hull_segments: int = field(default=32, metadata={"ge": 8, "le": 96})  # equator vertices; 32 and 1 ring: 56 vertices
    # Validity (docs/atron.md §4: a launched body makes the individual invalid).
    max_com_height: float = field(default=1.0, metadata={"gt": 0})  # m
    max_body_speed: float = field(default=5.0, metadata={"gt": 0})  # m/s
    # deg, the whole assembled robot turned about the vertical through its centre before
    # settling: a trial of a robust evaluation (`fgrn_warp.robust`); 0, the paper's pose.
    # Left out of `to_dict` at 0, so every record made before it reads and hashes the same.
    initial_yaw_deg: float = field(default=0.0, metadata={"ge": -180.0, "le": 180.0, "omitted_at_default": True})

    def __post_init__(self):
        object.__setattr__(self, "backend", Backend(self.backend))  # SimConfig(backend="mujoco_cpu") too
        _check_together(dataclasses.asdict(self), "SimConfig")

    @property
    def engine(self) -> str:
        """The engine family of the backend: MUJOCO or NEWTON (the fields' "engine")."""
        return MUJOCO if self.backend.is_mujoco else NEWTON

    def robot_model(self) -> RobotModelConfig:
        """What the robot's Newton model is built with (`fgrn_warp.robot.newton_model`):
        its materials, tyre, hull and servo gains, and how this backend's solver
        combines frictions and models contacts."""
        mujoco = self.backend.is_mujoco
        return RobotModelConfig(
            friction=self.friction,
            tyre_friction=self.tyre_friction,
            mean_friction=not mujoco,
            penalty=None if mujoco else PenaltyContact(self.contact_ke, self.contact_kd, self.contact_kf),
            contact_gap=self.contact_gap,
            tyre=self.tyre,
            tyre_width=self.tyre_width,
            hull_rings=self.hull_rings,
            hull_segments=self.hull_segments,
            servo_kp=self.servo_kp,
            servo_kd=self.servo_kd,
            armature=self.armature,
            yaw_deg=self.initial_yaw_deg,
        )

    def to_dict(self) -> dict:
        """Every field of this backend's engine and of all engines, as a config file
        spells it (the backend as its string); another engine's settings are left out,
        and so is a field that is left out at its default (`initial_yaw_deg`)."""
        values = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.metadata.get("engine", self.engine) == self.engine
            and not (f.metadata.get("omitted_at_default") and getattr(self, f.name) == f.default)
        }
        return {**values, "backend": str(self.backend)}

    def replace(self, **changes) -> SimConfig:
        """A copy with some fields changed (validated; the trial's timing is no field here)."""
        merged = {**self.to_dict(), **changes}
        return SimConfig(**check_fields(SimConfig, merged, "SimConfig.replace"))

    @classmethod
    def from_dict(cls, data: Mapping | None, source: str = "<dict>", trial: Trial | None = None) -> SimConfig:
        """A config from a `simulation:` mapping; unknown fields and bad values raise
        ConfigError naming `source` and the field.

        The mapping may also hold the trial's timing under its old names (`TRIAL_KEYS`),
        which must agree with `trial` where one is given, and `dt`, the physics step,
        which must divide the control period (the trial's, else the stated or the
        paper's) evenly and becomes `substeps`."""
        if data is not None and not isinstance(data, Mapping):
            raise ConfigError(f"{source}: a simulation config must be a mapping, got {type(data).__name__}")
        data = dict(data or {})
        stated = {}
        for key, name in TRIAL_KEYS.items():
            if key in data:
                stated[name] = _number(data.pop(key), source, key)
                if trial is not None and not math.isclose(stated[name], getattr(trial, name)):
                    raise ConfigError(
                        f"{source}: field {key!r} = {stated[name]:g} disagrees with the trial's "
                        f"{name} = {getattr(trial, name):g} (the trial holds the timing: set trial.{name})"
                    )
        if stated.get("control_period_s", 1.0) <= 0:
            raise ConfigError(f"{source}: field 'control_period' must be > 0, got {stated['control_period_s']:g}")
        if stated.get("settle_s", 0.0) < 0:
            raise ConfigError(f"{source}: field 'settle_time' must be ≥ 0, got {stated['settle_s']:g}")
        if "dt" in data:
            period = stated.get("control_period_s", Trial.control_period_s) if trial is None else trial.control_period_s
            dt = data.pop("dt")
            if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not dt > 0:
                raise ConfigError(f"{source}: field 'dt' must be a positive number, got {shown(dt)}")
            n = round(period / dt)
            if n < 1 or abs(n * dt - period) > 1e-9 * max(1.0, period):
                raise ConfigError(f"{source}: field 'dt' = {dt} does not divide the control period {period} evenly")
            if "substeps" in data and data["substeps"] != n:
                raise ConfigError(f"{source}: fields 'dt' and 'substeps' disagree")
            data["substeps"] = n
        values = check_fields(cls, data, source)
        _check_together({f.name: f.default for f in dataclasses.fields(cls)} | values, source)
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str | Path, trial: Trial | None = None) -> SimConfig:
        """A config from a YAML mapping file (see `from_dict`)."""
        return cls.from_dict(read_yaml(path), source=str(path), trial=trial)


def _check_together(values: Mapping, source: str) -> None:
    """What a simulation's fields (all of them, by name) cannot say alone, a ConfigError
    naming `source` and the field: a setting of another engine than the backend's that
    differs from its default, a solver step count that another does not divide."""
    backend = Backend(values["backend"])
    engine = MUJOCO if backend.is_mujoco else NEWTON
    for f in dataclasses.fields(SimConfig):
        other = f.metadata.get("engine")
        if other is None or other == engine or values[f.name] == f.default:
            continue
        supported = sorted(g.name for g in dataclasses.fields(SimConfig) if g.metadata.get("engine") == engine)
        raise ConfigError(
            f"{source}: field {f.name!r} is a {other} setting, which backend {str(backend)!r} does not "
            f"support; its own settings: {', '.join(supported)} (backends: {', '.join(b.value for b in Backend)})"
        )
    for f in dataclasses.fields(SimConfig):
        solver = f.metadata.get("solver")
        if solver is None or solver == backend.resolved or values[f.name] == f.default:
            continue
        raise ConfigError(
            f"{source}: field {f.name!r} is a setting of backend {solver!r} only, which {str(backend)!r} does "
            f"not honour (leave it at its default, {f.default!r})"
        )
    for name in ("mass_matrix_every", "collide_every"):
        if values["solver_substeps"] % values[name]:
            raise ConfigError(
                f"{source}: field {name!r} = {values[name]} must divide solver_substeps = {values['solver_substeps']}"
            )


def read_yaml(path: str | Path) -> dict:
    """The mapping of a simulation config file."""
    path = Path(path)
    data = parse_yaml(read_text(path, "simulation config", ConfigError), path, ConfigError) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a simulation config must be a mapping")
    return data


def stated_timing(data: Mapping) -> dict[str, float]:
    """The trial fields a simulation mapping states under their old names (`TRIAL_KEYS`),
    for a command that has no trial of its own (`robot drive --sim-config`)."""
    return {name: float(data[key]) for key, name in TRIAL_KEYS.items() if key in data}


def simulation_record(sim: SimConfig, trial: Trial) -> dict:
    """The simulation as champion records store it (`fgrn-champion/1`): every field of
    `sim` and the trial's timing under its old names, in the records' order, so a record
    made now has the keys, values and hash of one made before the trial held the timing."""
    record = {"control_period": trial.control_period_s, "substeps": sim.substeps, "settle_time": trial.settle_s}
    record.update(sim.to_dict())
    return record


def _number(value, source: str, key: str) -> float:
    if not is_finite_number(value):
        raise ConfigError(f"{source}: field {key!r} must be a finite number, got {shown(value)}")
    return float(value)
