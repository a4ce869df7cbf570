"""Batched ATRON robot worlds: Newton model + MuJoCo solver + servo (docs/atron.md §3-4, §6).

`RobotWorlds` owns everything that changes while stepping. The trial loop
(`fgrn_warp.sim.trial.run_trial`) writes int32 commands into `commands` (W, M), then
calls `apply_commands()` and `run_steps(n)`, which launch only device work (no host
sync), so on CUDA a control period can be captured once with `wp.ScopedCapture` and
replayed with `wp.capture_launch`.

The backends behind the one interface, built by `robot_worlds` from `SimConfig.backend`
(`WORLDS`): `MujocoWarpWorlds` (MuJoCo-Warp, one Newton world per robot; the GPU's
default), `MujocoBatchWorlds` (MuJoCo C, one MjData per robot on native threads,
`fgrn_warp.sim.mujoco_batch`; the CPU's default) and `MujocoCWorlds` (MuJoCo C, all
robots in one world at grid offsets).
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod

import newton
import numpy as np
import warp as wp

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot.morphology import Morphology
from fgrn_warp.robot.newton_model import RobotLayout, build_model, robot_offsets
from fgrn_warp.sim import servo as servo_mod
from fgrn_warp.sim.config import Backend, SimConfig
from fgrn_warp.sim.trial import Trial


class InvalidReason(enum.IntEnum):
    """Why a robot is invalid: the codes of `RobotWorlds.invalid` (0 = valid). The first
    reason a robot gets sticks until `reset()`."""

    VALID = 0, "valid"
    NON_FINITE = 1, "non-finite state"
    LAUNCHED_HIGH = 2, "body launched (COM too high)"
    TOO_FAST = 3, "body launched (too fast)"
    OVERFLOW = 4, "contact/constraint buffer overflow"

    def __new__(cls, code: int, description: str):
        reason = int.__new__(cls, code)
        reason._value_ = code
        reason.description = description
        return reason


# The codes as the validity kernel writes them (a Warp kernel cannot read an enum member).
_NON_FINITE = wp.constant(int(InvalidReason.NON_FINITE))
_LAUNCHED_HIGH = wp.constant(int(InvalidReason.LAUNCHED_HIGH))
_TOO_FAST = wp.constant(int(InvalidReason.TOO_FAST))
_OVERFLOW = wp.constant(int(InvalidReason.OVERFLOW))


@wp.kernel
def _world_com(
    body_q: wp.array(dtype=wp.transform),
    body_com: wp.array(dtype=wp.vec3),
    body_mass: wp.array(dtype=wp.float32),
    offset: wp.array(dtype=wp.vec3),
    bodies_per_world: int,
    com: wp.array(dtype=wp.vec3),
):
    w = wp.tid()
    acc = wp.vec3(0.0)
    mass = float(0.0)
    for i in range(bodies_per_world):
        b = w * bodies_per_world + i
        m = body_mass[b]
        acc += m * wp.transform_point(body_q[b], body_com[b])
        mass += m
    # Robot-local: robots sharing one world (MuJoCo C backend) sit at fixed offsets.
    com[w] = acc / mass - offset[w]


@wp.kernel
def _check_validity(
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    com: wp.array(dtype=wp.vec3),
    overflow: wp.array(dtype=wp.int32),
    overflow_mask: int,
    bodies_per_world: int,
    max_com_height: float,
    max_speed: float,
    invalid: wp.array(dtype=wp.int32),
    overflow_seen: wp.array(dtype=wp.int32),
):
    w = wp.tid()
    overflow_seen[w] = overflow_seen[w] | overflow[w]
    if invalid[w] != 0:
        return
    reason = int(0)
    for i in range(bodies_per_world):
        b = w * bodies_per_world + i
        p = wp.transform_get_translation(body_q[b])
        q = wp.transform_get_rotation(body_q[b])
        v = wp.spatial_top(body_qd[b])
        omega = wp.spatial_bottom(body_qd[b])
        s = p[0] + p[1] + p[2] + q[0] + q[1] + q[2] + q[3] + v[0] + v[1] + v[2] + omega[0] + omega[1] + omega[2]
        if not wp.isfinite(s):
            reason = _NON_FINITE
        elif reason == 0 and wp.length(v) > max_speed:
            reason = _TOO_FAST
    c = com[w]
    if reason == 0 and not wp.isfinite(c[0] + c[1] + c[2]):
        reason = _NON_FINITE
    if reason == 0 and c[2] > max_com_height:
        reason = _LAUNCHED_HIGH
    if reason == 0 and (overflow[w] & overflow_mask) != 0:
        reason = _OVERFLOW
    invalid[w] = reason


@wp.kernel
def _quarantine(
    invalid: wp.array(dtype=wp.int32),
    initial_q: wp.array(dtype=wp.float32),
    coords_per_world: int,
    dofs_per_world: int,
    joint_q: wp.array(dtype=wp.float32),
    joint_qd: wp.array(dtype=wp.float32),
):
    # An invalid robot is frozen at its assembled pose so that its bad state never
    # reaches the solver again: with MuJoCo C all robots share one world, and one
    # NaN there spreads to every robot within a step.
    w, i = wp.tid()
    if invalid[w] == 0:
        return
    if i < coords_per_world:
        joint_q[w * coords_per_world + i] = initial_q[w * coords_per_world + i]
    if i < dofs_per_world:
        joint_qd[w * dofs_per_world + i] = 0.0


@wp.kernel
def _timed_failure(
    step_count: wp.array(dtype=wp.int32),
    fail_step: int,
    failing: wp.array2d(dtype=wp.int32),
    failed: wp.array2d(dtype=wp.int32),
):
    # A failure in the middle of a trial (docs/atron.md §6): the modules of `failing` join
    # `failed` at physics step `fail_step`, counted on the device so a captured graph does it.
    w, m = wp.tid()
    if step_count[0] == fail_step and failing[w, m] != 0:
        failed[w, m] = 1


@wp.kernel
def _count_step(step_count: wp.array(dtype=wp.int32)):
    step_count[0] = step_count[0] + 1


def capacity_overflow_bits() -> int:
    """The bits of the solver's overflow observable that mean a buffer was too small
    (contacts or constraint rows dropped: the step is wrong). A solver or line search
    that stopped at its iteration limit is also flagged there; that is expected with
    our few iterations (MuJoCo C stops there silently too) and leaves the step valid."""
    import mujoco_warp

    kind = mujoco_warp.OverflowType
    benign = kind.ITERATIONS | kind.LS_ITERATIONS | kind.CONTACT_MATCH | kind.TACTILE  # the last two: sensors
    bits = int(kind.ALL) & ~int(benign)
    bits |= int(newton.solvers.SolverMuJoCo.OverflowBits.CONTACT_PIPELINE)
    bits |= int(newton.solvers.SolverMuJoCo.OverflowBits.SOLVER_NCONMAX)
    return bits


class RobotWorlds(ABC):
    """`n_worlds` copies of one robot stepped together, on one backend (`robot_worlds`
    builds the one `SimConfig.backend` names).

    Device arrays for the trial loop (all on `device`):
    - `commands`: int32 (W, M), read once per control period (+1 right, -1 left, 0 stop);
    - `failed`: int32 (W, M), nonzero = module failed (holds its angle, ignores commands);
    - `failing`: int32 (W, M), modules that join `failed` at physics step `fail_step`
      (counted from `reset`, settling included; `schedule_failure`), a failure in the
      middle of a trial;
    - `invalid`: int32 (W,), 0 valid, else an `InvalidReason` (sticky until `reset()`;
      an invalid robot is frozen at its assembled pose from then on);
    - `hinge_angles`: float32 (W, M), measured hinge angles after the latest step;
    - `com()`: float32 vec3 (W,), mass-weighted centre of mass per world.

    The physics step and the phases' lengths are `trial.steps(sim.substeps)` (`steps`).
    """

    backend: Backend
    fail_step: int | None = None  # the physics step at which `failing` fails (None: never)
    captures: bool  # whether its stages can be captured as graphs and replayed
    separate_worlds: bool  # one Newton world per robot (else all in one, at grid offsets)

    def __init__(
        self,
        morph: Morphology,
        n_worlds: int,
        sim_config: SimConfig | None = None,
        trial: Trial | None = None,
        device=None,
    ):
        self.morph = morph
        self.cfg = sim_config or SimConfig()
        self.trial = trial or Trial()
        self.steps = self.trial.steps(self.cfg.substeps)
        self.n_worlds = int(n_worlds)
        self.n_modules = morph.n_modules
        self.device = wp.get_device(device)
        with wp.ScopedDevice(self.device):
            self.model, self.layout = build_model(
                morph, self.n_worlds, self.cfg.robot_model(), device=self.device, separate_worlds=self.separate_worlds
            )
            lay: RobotLayout = self.layout
            self.bodies_per_world = lay.n_bodies
            self._offset = wp.array(self._offsets().astype(np.float32), dtype=wp.vec3)
            self.solver = self._solver()
            self.state_0 = self.model.state()
            self.state_1 = self.model.state()
            self.control = self.model.control()
            self._observables = None
            self._overflow_mask = 0
            overflow = getattr(self.solver.ObservableKind, "OVERFLOW", None)  # MuJoCo's own
            if overflow is not None and overflow in self.solver.supported_observables:
                self._observables = self.solver.observables({overflow})
                self._overflow = self._observables.overflow
                self._overflow_mask = capacity_overflow_bits()
            else:
                # MuJoCo C reports no per-world overflow (it grows its own buffers), nor do
                # Newton's own solvers.
                self._overflow = wp.zeros(self.n_worlds, dtype=wp.int32)

            w, m = self.n_worlds, self.n_modules
            world_q = np.arange(w)[:, None] * lay.coords_per_world
            self._q_index = wp.array((world_q + lay.module_q[None, :]).astype(np.int32), dtype=wp.int32)
            self._sign = wp.array(lay.module_sign.astype(np.float32), dtype=wp.float32)
            self.commands = wp.zeros((w, m), dtype=wp.int32)
            self.failed = wp.zeros((w, m), dtype=wp.int32)
            self.failing = wp.zeros((w, m), dtype=wp.int32)
            self._step_count = wp.zeros(1, dtype=wp.int32)
            self.invalid = wp.zeros(w, dtype=wp.int32)
            self._overflow_seen = wp.zeros(w, dtype=wp.int32)
            self.servo = servo_mod.ServoState.zeros(w, m, self.device)
            self._com = wp.zeros(w, dtype=wp.vec3)
            self._initial_joint_q = wp.clone(self.model.joint_q)
            self._initial_joint_qd = wp.clone(self.model.joint_qd)
        self.reset()

    # --- the backend ------------------------------------------------------------------
    @abstractmethod
    def _offsets(self) -> np.ndarray:
        """(W, 3) where each robot sits in the Newton model."""

    @abstractmethod
    def _solver(self) -> newton.solvers.SolverMuJoCo:
        """The MuJoCo solver of this backend, its options set."""

    def _reset_solver(self) -> None:
        # Also clears MuJoCo's warm start, so a trial never depends on the one before
        # (a resumed run equals an uninterrupted one).
        self.solver.reset(self.state_0)

    def _step_solver(self) -> None:
        """One solver step from `state_0` into `state_1` with the current `control`."""
        self.solver.step(self.state_0, self.state_1, self.control, None, self.steps.dt, observables=self._observables)

    def _solver_options(self) -> dict:
        """The SolverMuJoCo arguments both backends share (njmax and nconmax per world)."""
        cfg = self.cfg
        return dict(
            solver=cfg.solver,
            integrator=cfg.integrator,
            cone=cfg.cone,
            iterations=cfg.iterations,
            ls_iterations=cfg.ls_iterations,
            tolerance=cfg.tolerance,
            impratio=cfg.impratio,
            njmax=cfg.njmax or self._auto_njmax(),
            nconmax=cfg.nconmax or self._auto_nconmax(),
        )

    # --- sizing ---------------------------------------------------------------------
    def _auto_nconmax(self) -> int:
        # Resting contacts: a few per hemisphere touching the ground plus
        # module-module touches; 4 per hull pair-contact is MuJoCo's upper bound.
        # A tyre ring (a cylinder) adds its own contacts.
        return 4 * (2 * self.n_modules + int(np.sum(self.morph.wheel))) + 16

    def _auto_njmax(self) -> int:
        # Pyramidal cone: 2*(condim-1) = 4 rows per contact (elliptic: condim = 3); plus joint rows.
        return 4 * self._auto_nconmax() + 2 * self.n_modules + 8

    def overflow_bits(self) -> np.ndarray:
        """(W,) every bit of the solver's overflow bitmask seen since `reset` (0 with
        MuJoCo C), including the benign iteration limits."""
        return self._overflow_seen.numpy().copy()

    @property
    def dt(self) -> float:
        """Physics step in seconds."""
        return self.steps.dt

    # --- stages -----------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the assembled pose at rest, goals = current angles, commands and validity cleared.

        The `failed` mask is kept (the caller owns it).
        """
        with wp.ScopedDevice(self.device):
            for st in (self.state_0, self.state_1):
                wp.copy(st.joint_q, self._initial_joint_q)
                wp.copy(st.joint_qd, self._initial_joint_qd)
                newton.eval_fk(self.model, st.joint_q, st.joint_qd, st)
            self._reset_solver()
            self.commands.zero_()
            self._step_count.zero_()
            self.invalid.zero_()
            self._overflow_seen.zero_()
            servo_mod.reset_servo(
                self.servo, self.state_0.joint_q, self._q_index, self._sign, self.control.joint_target_q
            )
            self._update_com()

    def substep(self) -> None:
        """One physics step: a failure due now, servo kernel, solver step, validity check."""
        cfg = self.cfg
        if self.fail_step is not None:
            wp.launch(
                _timed_failure,
                dim=(self.n_worlds, self.n_modules),
                inputs=[self._step_count, int(self.fail_step), self.failing],
                outputs=[self.failed],
                device=self.device,
            )
            wp.launch(_count_step, dim=1, inputs=[self._step_count], device=self.device)
        servo_mod.servo_step(
            self.servo,
            self.state_0.joint_q,
            self._q_index,
            self._sign,
            self.failed,
            self.morph.spec.speed,
            cfg.windup_limit,
            self.steps.dt,
            self.control.joint_target_q,
        )
        lay = self.layout
        wp.launch(
            _quarantine,
            dim=(self.n_worlds, lay.coords_per_world),
            inputs=[self.invalid, self._initial_joint_q, lay.coords_per_world, lay.dofs_per_world],
            outputs=[self.state_0.joint_q, self.state_0.joint_qd],
            device=self.device,
        )
        self.state_0.clear_forces()
        self._step_solver()
        self.state_0, self.state_1 = self.state_1, self.state_0
        self._update_com()
        wp.launch(
            _check_validity,
            dim=self.n_worlds,
            inputs=[
                self.state_0.body_q,
                self.state_0.body_qd,
                self._com,
                self._overflow,
                self._overflow_mask,
                self.bodies_per_world,
                float(cfg.max_com_height),
                float(cfg.max_body_speed),
            ],
            outputs=[self.invalid, self._overflow_seen],
            device=self.device,
        )

    def run_steps(self, n: int) -> None:
        """`n` physics steps with the current goals (no new commands)."""
        for _ in range(n):
            self.substep()
        # An odd count leaves the newest state in what was state_1 at capture time;
        # copy back so a captured graph always ends with its result in the same buffers.
        if n % 2 == 1:
            self.state_1.assign(self.state_0)
            self.state_0, self.state_1 = self.state_1, self.state_0

    def settle(self) -> None:
        """The trial's settling (1 s) with all motors holding their current goals."""
        self.run_steps(self.steps.settle)

    def apply_commands(self) -> None:
        """`commands` once as new servo goals (failed modules ignore theirs); device work,
        `commands` read at launch time."""
        servo_mod.apply_commands(self.servo, self.commands, self.failed)

    def step_control_period(self, n_steps: int | None = None) -> None:
        """Apply `commands`, then run all physics steps of one control period (`n_steps`,
        default the trial's period, shortens it). Device work only (capturable)."""
        self.apply_commands()
        self.run_steps(self.steps.period if n_steps is None else n_steps)

    def _update_com(self) -> None:
        wp.launch(
            _world_com,
            dim=self.n_worlds,
            inputs=[
                self.state_0.body_q,
                self.model.body_com,
                self.model.body_mass,
                self._offset,
                self.bodies_per_world,
            ],
            outputs=[self._com],
            device=self.device,
        )

    # --- outputs ----------------------------------------------------------------------
    def com(self) -> wp.array:
        """Mass-weighted centre of mass per world, wp.array(dtype=vec3, shape=(W,)), current state."""
        return self._com

    @property
    def hinge_angles(self) -> wp.array:
        """Measured hinge angles (north relative to south, rad), float32 (W, M)."""
        return self.servo.hinge

    @property
    def body_q(self) -> wp.array:
        """Body transforms of the current state, (W * bodies_per_world,)."""
        return self.state_0.body_q

    @property
    def body_qd(self) -> wp.array:
        """Body velocities (linear, angular) of the current state, (W * bodies_per_world,)."""
        return self.state_0.body_qd

    def set_commands(self, commands: np.ndarray) -> None:
        """Host convenience: copy an int (W, M) or (M,) array into `commands`."""
        c = np.broadcast_to(np.asarray(commands, dtype=np.int32), (self.n_worlds, self.n_modules))
        self.commands.assign(np.ascontiguousarray(c))

    def set_failed(self, failed: np.ndarray) -> None:
        """Host convenience: copy a bool/int (W, M) or (M,) mask into `failed`."""
        f = np.broadcast_to(np.asarray(failed, dtype=np.int32), (self.n_worlds, self.n_modules))
        self.failed.assign(np.ascontiguousarray(f))

    def set_failing(self, failing: np.ndarray) -> None:
        """Host convenience: copy a bool/int (W, M) or (M,) mask into `failing`, the
        modules that fail at `fail_step`."""
        f = np.broadcast_to(np.asarray(failing, dtype=np.int32), (self.n_worlds, self.n_modules))
        self.failing.assign(np.ascontiguousarray(f))

    def schedule_failure(self, step: int | None) -> None:
        """`failing` fails at physics step `step` of every trial (counted from `reset`,
        settling included; None: never). Call it before any stage is captured: a graph
        holds the failure's kernels, or not."""
        if step is not None and step < 0:
            raise ValueError(f"a failure's physics step must be >= 0, got {step}")
        self.fail_step = None if step is None else int(step)


class MujocoWarpWorlds(RobotWorlds):
    """MuJoCo-Warp: one Newton world per robot, all at the origin, so a robot's result
    does not depend on its world index or the batch; its stages can be captured."""

    backend = Backend.MUJOCO_WARP
    captures = True
    separate_worlds = True

    def _offsets(self) -> np.ndarray:
        return np.zeros((self.n_worlds, 3))

    def _solver(self) -> newton.solvers.SolverMuJoCo:
        import mujoco_warp

        solver = newton.solvers.SolverMuJoCo(
            self.model, separate_worlds=True, use_mujoco_cpu=False, **self._solver_options()
        )
        # A solver or line search that stops at its iteration limit is expected with our
        # few iterations (MuJoCo C stops there silently too); keep the buffer overflow
        # warnings, drop these, which would flood every log.
        opt = solver.mjw_model.opt
        benign = mujoco_warp.OverflowType.ITERATIONS | mujoco_warp.OverflowType.LS_ITERATIONS
        opt.warn_overflow = int(opt.warn_overflow) & ~int(benign)
        if self.cfg.noslip_iterations:  # not a SolverMuJoCo argument: set on the compiled model
            opt.noslip_iterations = self.cfg.noslip_iterations
        return solver


class MujocoCWorlds(RobotWorlds):
    """MuJoCo C: all robots in one MuJoCo world at grid offsets, each its own constraint
    island; stepped from Python, so its stages are not captured."""

    backend = Backend.MUJOCO_CPU
    captures = False
    separate_worlds = False

    def _offsets(self) -> np.ndarray:
        return robot_offsets(self.n_worlds)

    def _solver(self) -> newton.solvers.SolverMuJoCo:
        import mujoco

        options = self._solver_options()
        options["njmax"] *= self.n_worlds  # one world holds every robot's rows and contacts
        options["nconmax"] *= self.n_worlds
        solver = newton.solvers.SolverMuJoCo(self.model, separate_worlds=False, use_mujoco_cpu=True, **options)
        # MuJoCo C resets the whole (shared) world on a NaN; keep the NaN so the validity
        # kernel flags only the robot that blew up.
        solver.mj_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        if self.cfg.noslip_iterations:  # not a SolverMuJoCo argument: set on the compiled model
            solver.mj_model.opt.noslip_iterations = self.cfg.noslip_iterations
        return solver


class MujocoBatchWorlds(RobotWorlds):
    """MuJoCo C, one MjData per robot at the origin, stepped on `threads` native threads
    (`fgrn_warp.sim.mujoco_batch`; default: this process's cores), so a robot's result
    does not depend on its batch slot, the batch size or the thread count; not
    captured (the host runs the servo between steps). CPU only."""

    backend = Backend.MUJOCO_BATCH
    captures = False
    separate_worlds = True
    threaded = True  # robot_worlds passes it `threads`

    def __init__(self, morph, n_worlds, sim_config=None, trial=None, device=None, threads: int | None = None):
        # Not RobotWorlds.__init__: the Newton model holds one robot, MuJoCo the W states.
        from fgrn_warp.sim import mujoco_batch

        self.morph, self.cfg, self.trial = morph, sim_config or SimConfig(), trial or Trial()
        self.steps = self.trial.steps(self.cfg.substeps)
        self.n_worlds, self.n_modules = int(n_worlds), morph.n_modules
        self.device = wp.get_device(device)
        if not self.device.is_cpu:
            raise ConfigError(
                f"simulation: field 'backend' {self.backend.value!r} runs on the CPU, not on {self.device.alias}; "
                "on a GPU use mujoco_warp (or auto)"
            )
        threads = mujoco_batch.available_cores() if threads is None else threads
        w, m = self.n_worlds, self.n_modules
        with wp.ScopedDevice(self.device):
            self.model, self.layout = build_model(morph, 1, self.cfg.robot_model(), device=self.device)
            self.bodies_per_world = self.layout.n_bodies
            self.solver = self._solver()
            self.commands = wp.zeros((w, m), dtype=wp.int32)
            self.failed = wp.zeros((w, m), dtype=wp.int32)
            self.failing = wp.zeros((w, m), dtype=wp.int32)
            self.invalid = wp.zeros(w, dtype=wp.int32)
            self._hinge = wp.zeros((w, m), dtype=wp.float32)
            self._com = wp.zeros(w, dtype=wp.vec3)
            self._body_q = wp.zeros(w * self.bodies_per_world, dtype=wp.transform)
        limits = mujoco_batch.BatchLimits(
            speed_step=morph.spec.speed * self.steps.dt,
            windup=self.cfg.windup_limit,
            max_com_height=self.cfg.max_com_height,
            max_body_speed=self.cfg.max_body_speed,
            non_finite=int(InvalidReason.NON_FINITE),
            too_fast=int(InvalidReason.TOO_FAST),
            launched_high=int(InvalidReason.LAUNCHED_HIGH),
            overflow=int(InvalidReason.OVERFLOW),
        )
        # On the CPU a Warp array's .numpy() is a view: the trial's kernels and the batch
        # share the memory, and a CPU launch is done when it returns.
        arrays = dict(
            commands=self.commands, failed=self.failed, invalid=self.invalid, hinge=self._hinge, com=self._com
        )
        self.batch = mujoco_batch.MujocoBatch(
            self.solver.mj_model,
            w,
            list(morph.module_names),
            self.layout.module_sign,
            limits,
            threads,
            {name: a.numpy() for name, a in arrays.items()},
        )
        self._steps_done = 0  # physics steps since `reset` (the host counts them: the state is the host's)

    @property
    def threads(self) -> int:
        return self.batch.threads

    def _offsets(self) -> np.ndarray:
        return np.zeros((self.n_worlds, 3))

    def _solver(self) -> newton.solvers.SolverMuJoCo:
        import mujoco

        solver = newton.solvers.SolverMuJoCo(
            self.model, separate_worlds=False, use_mujoco_cpu=True, **self._solver_options()
        )
        opt = solver.mj_model.opt
        opt.timestep = self.steps.dt  # Newton sets it at its own steps; the batch steps without Newton
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)  # a NaN is flagged, not reset silently
        if self.cfg.noslip_iterations:
            opt.noslip_iterations = self.cfg.noslip_iterations
        return solver

    def overflow_bits(self) -> np.ndarray:
        """(W,) zeros: MuJoCo C has no overflow bitmask (its arena warnings mark OVERFLOW)."""
        return np.zeros(self.n_worlds, dtype=np.int32)

    def reset(self) -> None:
        self.commands.zero_()
        self._steps_done = 0
        self.batch.reset()

    def substep(self) -> None:
        self.run_steps(1)

    def run_steps(self, n: int) -> None:
        # A failure due within these steps: the steps before it, then `failing` joins
        # `failed`, which the batch's servo sees at its next step (the failure's step).
        due = self.fail_step is not None and self._steps_done <= self.fail_step < self._steps_done + n
        if due:
            before = self.fail_step - self._steps_done
            if before:
                self.batch.run_steps(before)
            failed = self.failed.numpy()
            failed[:] = np.where(self.failing.numpy() != 0, 1, failed)
            self.batch.run_steps(n - before)
        else:
            self.batch.run_steps(n)
        self._steps_done += n

    def apply_commands(self) -> None:
        self.batch.apply_commands()

    def com(self) -> wp.array:
        return self._com

    @property
    def hinge_angles(self) -> wp.array:
        return self._hinge

    @property
    def body_q(self) -> wp.array:
        self._body_q.numpy()[:] = self.batch.body_poses().reshape(-1, 7)
        return self._body_q

    @property
    def body_qd(self) -> wp.array:
        raise NotImplementedError("the MuJoCo C batch backend does not export body velocities")
