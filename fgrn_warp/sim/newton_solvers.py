"""A second physics engine: Newton's own solvers with Newton's collision pipeline
(docs/fidelity.md).

`NewtonWorlds` steps the same Newton model, servo and trial as the MuJoCo backends
with `SolverFeatherstone` (reduced coordinates) or `SolverXPBD` (maximal
coordinates). (`SolverSemiImplicit`, joints as stiff springs, launches the crawler at
the 1 ms step: docs/fidelity.md.) Contacts come from `newton.CollisionPipeline`: penalty
springs (normal stiffness `contact_ke`, damping `contact_kd`) with a regularised
Coulomb cone (viscous slope `contact_kf` below the slip limit) on Featherstone,
position-level constraints on XPBD.

None of these solvers has a torque-limited position drive, so the servo's drive is
one kernel here: each step it writes the hinge torque
clip(kp (reference - q) - kd q', ±torque limit) into `control.joint_f`, the law
MuJoCo's position actuator applies with its force range.
"""

from __future__ import annotations

from abc import abstractmethod

import newton
import numpy as np
import warp as wp

from fgrn_warp.sim.config import Backend
from fgrn_warp.sim.physics import RobotWorlds


@wp.kernel
def _drive_torque(
    joint_q: wp.array(dtype=wp.float32),
    joint_qd: wp.array(dtype=wp.float32),
    joint_target_q: wp.array(dtype=wp.float32),
    q_index: wp.array2d(dtype=wp.int32),
    qd_index: wp.array2d(dtype=wp.int32),
    torque_limit: wp.array(dtype=wp.float32),
    kp: float,
    kd: float,
    joint_f: wp.array(dtype=wp.float32),
):
    w, m = wp.tid()
    qi = q_index[w, m]
    di = qd_index[w, m]
    tau = kp * (joint_target_q[qi] - joint_q[qi]) - kd * joint_qd[di]
    limit = torque_limit[m]
    joint_f[di] = wp.clamp(tau, -limit, limit)


@wp.kernel
def _quarantine_bodies(
    invalid: wp.array(dtype=wp.int32),
    initial_body_q: wp.array(dtype=wp.transform),
    bodies_per_world: int,
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
):
    # Maximal coordinates: an invalid robot's bodies are frozen at the assembled pose.
    w, i = wp.tid()
    if invalid[w] == 0:
        return
    b = w * bodies_per_world + i
    body_q[b] = initial_body_q[b]
    body_qd[b] = wp.spatial_vector()


@wp.kernel
def _unwrap_hinges(
    q_index: wp.array2d(dtype=wp.int32),
    previous_q: wp.array(dtype=wp.float32),
    joint_q: wp.array(dtype=wp.float32),
):
    # A hinge turns far less than half a turn in one solver step: the angle nearest the
    # previous one, of those equal to the inverse kinematics' modulo 2 pi.
    w, m = wp.tid()
    qi = q_index[w, m]
    d = joint_q[qi] - previous_q[qi]
    joint_q[qi] = previous_q[qi] + d - 6.283185307179586 * wp.floor(d / 6.283185307179586 + 0.5)


class NewtonWorlds(RobotWorlds):
    """Newton's own solver and collision pipeline, one Newton world per robot, all at
    the origin (docs/fidelity.md). Its stages are captured as graphs, as MuJoCo-Warp's
    (on the CPU a captured period replays bit for bit, ~20x faster than its launches)."""

    captures = True
    separate_worlds = True
    reduced = True  # the solver integrates joint coordinates (else body poses)

    def _offsets(self) -> np.ndarray:
        return np.zeros((self.n_worlds, 3))

    def _solver(self):
        model = self.model
        # The drive is `_drive_torque`: the solver's own PD target term stays off.
        model.joint_target_ke.zero_()
        model.joint_target_kd.zero_()
        # A CPU launch runs its threads one after another, so its contacts come in one
        # order and its atomic sums add in one order: Newton's contact sort (a radix sort
        # and a gather each collision, 10 % of a CPU step) changes no bit there
        # (tests/test_newton_engine.py). A GPU's threads run in any order, so there the
        # sort and ordered atomics are what `deterministic` asks for.
        self.collision = newton.CollisionPipeline(model, broad_phase="explicit", deterministic=self._deterministic)
        self.contacts = self.collision.contacts()
        lay = self.layout
        w = self.n_worlds
        world_qd = np.arange(w)[:, None] * lay.dofs_per_world
        self._qd_index = wp.array((world_qd + lay.module_qd[None, :]).astype(np.int32), dtype=wp.int32)
        self._torque_limit = wp.array(np.full(self.n_modules, self.morph.spec.torque, np.float32), dtype=wp.float32)
        self._initial_body_q = wp.clone(self.model.body_q)
        self._scratch = model.state()
        return self._make_solver(model)

    @property
    def _deterministic(self) -> bool:
        """Whether contacts are sorted and atomic sums ordered (`SimConfig.deterministic`, a GPU's)."""
        return self.cfg.deterministic and self.device.is_cuda

    @property
    def _atomics(self) -> wp.DeterministicMode | None:
        """The solver's atomic mode: Warp's RUN_TO_RUN where `_deterministic`, else Warp's default."""
        return wp.DeterministicMode.RUN_TO_RUN if self._deterministic else None

    @abstractmethod
    def _make_solver(self, model: newton.Model) -> newton.solvers.SolverBase:
        """The Newton solver of this backend, its options set."""

    def _reset_solver(self) -> None:
        pass  # no warm start: each step depends only on the state

    def _step_solver(self) -> None:
        # `solver_substeps` solver steps per physics step: the servo's reference moves
        # once per physics step, the drive torque and the contacts every solver step.
        n = self.cfg.solver_substeps
        h = self.steps.dt / n
        src = self.state_0
        if not self.reduced:
            wp.launch(
                _quarantine_bodies,
                dim=(self.n_worlds, self.bodies_per_world),
                inputs=[self.invalid, self._initial_body_q, self.bodies_per_world],
                outputs=[src.body_q, src.body_qd],
                device=self.device,
            )
        for i in range(n):
            # Ping-pong through a scratch state so that the last step lands in state_1.
            dst = self.state_1 if (n - i) % 2 == 1 else self._scratch
            if i > 0:
                src.clear_forces()
            self._drive(src)
            if i % self.cfg.collide_every == 0:
                self.collision.collide(src, self.contacts)
            self.solver.step(src, dst, self.control, self.contacts, h)
            if not self.reduced:
                self._joint_coordinates(src, dst)
            src = dst

    def _drive(self, st) -> None:
        wp.launch(
            _drive_torque,
            dim=(self.n_worlds, self.n_modules),
            inputs=[
                st.joint_q,
                st.joint_qd,
                self.control.joint_target_q,
                self._q_index,
                self._qd_index,
                self._torque_limit,
                float(self.cfg.servo_kp),
                float(self.cfg.servo_kd),
            ],
            outputs=[self.control.joint_f],
            device=self.device,
        )


class FeatherstoneWorlds(NewtonWorlds):
    """`SolverFeatherstone`: articulated-body dynamics in joint coordinates, penalty contacts."""

    backend = Backend.NEWTON_FEATHERSTONE

    def _make_solver(self, model):
        return newton.solvers.SolverFeatherstone(
            model,
            angular_damping=0.0,
            update_mass_matrix_interval=self.cfg.mass_matrix_every,
            use_tile_gemm=self.cfg.tile_gemm,
            deterministic=self._atomics,
        )


class XpbdWorlds(NewtonWorlds):
    """`SolverXPBD`: maximal coordinates, joints and contacts as position constraints."""

    backend = Backend.NEWTON_XPBD
    reduced = False

    def _joint_coordinates(self, src, dst) -> None:
        """`dst`'s joint coordinates from its bodies (inverse kinematics), each hinge
        angle continued from `src`'s.

        `newton.eval_ik` gives a hinge angle as twice the twist angle of the relative
        rotation's quaternion, in (-2 pi, 2 pi]; the servo and the drive need the
        continuous angle that the reduced-coordinate engines integrate (a wheel turns
        many times). Left so, a wheel passing 2 pi read a jump of 4 pi: the drive
        saturated, the servo set its reference the windup limit ahead of the hinge, and
        the goal stood 4 pi ahead of the angle read (docs/fidelity.md, "XPBD and the
        rolling limit")."""
        newton.eval_ik(self.model, dst, dst.joint_q, dst.joint_qd)
        wp.launch(
            _unwrap_hinges,
            dim=(self.n_worlds, self.n_modules),
            inputs=[self._q_index, src.joint_q],
            outputs=[dst.joint_q],
            device=self.device,
        )

    def _make_solver(self, model):
        return newton.solvers.SolverXPBD(model, iterations=self.cfg.xpbd_iterations, deterministic=self._atomics)
