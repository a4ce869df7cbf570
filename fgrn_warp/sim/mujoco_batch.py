"""The stepping of the MuJoCo C batch backend (`fgrn_warp.sim.physics.MujocoBatchWorlds`):
one MjData per robot, all at the origin, stepped on native threads by MuJoCo's own
thread pool (`mujoco.batch.Batch`, MuJoCo ≥ 3.17).

The MuJoCo model is the one Newton builds for a single robot (`build_model`, one
world; `SolverMuJoCo` compiles it for MuJoCo C). Each robot of the batch is one
simulation of that model: its own state row (`mjSTATE_INTEGRATION`: qpos, qvel,
ctrl, the warm start, …), loaded into an MjData, stepped and saved back by the
batch's threads. A robot's arithmetic is then the same whatever its batch slot, the
batch size or the number of threads (MuJoCo promises results bit-identical to one
MjData per simulation at any thread count), and the worker processes only cut the
batch into slices of robots.

The servo is the rule of `fgrn_warp.sim.servo` (its Warp kernel's, in float64 NumPy
over (world, module)): each physics step the reference moves toward the goal at the
motor speed and never leads the measured angle by more than the windup limit. The
host computes the references of a chunk of `CHUNK_STEPS` steps ahead, and one call
into C (`Batch.rollout`, the threads taking the robots) steps every robot through the
chunk with them as the position actuators' controls, recording each step's state.
Only the windup limit needs the measured angle; where it would have clipped a
reference (a blocked module: ~0.2 % of a random generation's chunks), that robot goes
back to the chunk's start and takes it step by step, servo in between. So a robot's
result is the per-step servo's, bit for bit (`tests/test_mujoco_batch.py`). Validity
(`InvalidReason`) is checked on every state from the recorded steps; a robot that
becomes invalid is put back at its assembled pose and is not stepped again until
`reset`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mj_batch

from fgrn_warp.sim.servo import HALF_PI

_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
# MuJoCo C's arena ran out: contacts or constraint rows were dropped, the step is wrong.
# What a chunk records after each of its steps: the state, and the derived fields (of
# the state before the step) that the validity check reads.
_RECORD = ("qpos", "qvel", "subtree_com", "cvel", "xipos")
CHUNK_STEPS = 25  # physics steps a chunk (125 ms at 5 ms): one call into the threads each

_OVERFLOW_WARNINGS = [int(mujoco.mjtWarning.mjWARN_CONTACTFULL), int(mujoco.mjtWarning.mjWARN_CNSTRFULL)]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class BatchLimits:
    """What the servo and the validity check of `MujocoBatch` need of the robot and the
    simulation settings, and the codes it writes (`fgrn_warp.sim.physics.InvalidReason`)."""

    speed_step: float  # rad, the most the reference moves in one physics step
    windup: float  # rad, the most the reference leads the measured angle
    max_com_height: float  # m
    max_body_speed: float  # m/s
    non_finite: int
    too_fast: int
    launched_high: int
    overflow: int


class MujocoBatch:
    """W robots, each one simulation (one state row, one MjData) of one robot's MuJoCo
    model, on `threads` native threads.

    The caller's arrays (NumPy, (W, M) and (W,)) are read and written in place:
    `commands`, `failed` (read), `invalid` (an `InvalidReason` code per robot, sticky
    until `reset`), `hinge` and `com` (written at the end of every `run_steps`)."""

    def __init__(
        self,
        mj_model,
        n_worlds: int,
        module_names: list[str],
        module_sign: np.ndarray,
        limits: BatchLimits,
        threads: int,
        arrays: dict[str, np.ndarray],
        chunk: int = CHUNK_STEPS,
    ):
        self.model, self.n_worlds, self.limits = mj_model, int(n_worlds), limits
        self.threads, self.chunk = int(threads), int(chunk)
        self.windup_redos = 0  # chunks a robot took again step by step (the windup limit clipped)
        self._commands, self._failed, self._invalid = arrays["commands"], arrays["failed"], arrays["invalid"]
        self._hinge, self._com = arrays["hinge"], arrays["com"]
        self._qadr, self._actuator = _module_indices(mj_model, module_names)
        self._sign = np.asarray(module_sign, dtype=np.float64)
        self.n_modules = len(module_names)
        # MuJoCo body b + 1 is the robot's body b (body 0 is the world).
        self.robot_bodies = np.arange(1, mj_model.nbody)
        # persistent: one MjData per robot, so the stages a step computes at its new
        # state (mjSTAGE_VEL: the validity check's positions and velocities) are where
        # the next step begins, at no extra cost.
        self._batch = mj_batch.Batch(mj_model, nsim=self.n_worlds, nthread=self.threads, persistent=True)
        self._state = self._batch.state
        self._qpos, self._qvel, self._ctrl = (self._batch.bind(n) for n in ("qpos", "qvel", "ctrl"))
        self._xipos, self._cvel, self._subtree_com = (self._batch.bind(n) for n in ("xipos", "cvel", "subtree_com"))
        self._xpos, self._xquat = self._batch.bind("xpos"), self._batch.bind("xquat")

        data = mujoco.MjData(mj_model)  # the assembled pose at rest: the model's qpos0
        self._initial_angles = self._sign * data.qpos[self._qadr]
        data.ctrl[self._actuator] = self._sign * self._initial_angles
        self._initial_row = np.empty(self._batch.nstate)
        mujoco.mj_getState(mj_model, data, self._initial_row, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(mj_model, data)
        self._initial_com = data.subtree_com[1].copy()
        self.reset()

    def reset(self) -> None:
        """Every robot at the assembled pose at rest, its warm start cleared (a trial
        never depends on the one before), goals = current angles, validity cleared."""
        self._state[:] = self._initial_row
        self._batch.forward(stage=_STAGE_VEL)
        angles = np.broadcast_to(self._initial_angles, (self.n_worlds, self.n_modules))
        self._goal, self._ref, self._hold = angles.copy(), angles.copy(), angles.copy()
        self._was_failed = np.zeros((self.n_worlds, self.n_modules), dtype=bool)
        self._target = self._goal  # the goal, or the held angle of a failed module
        self._invalid[:] = 0
        self._active = None  # every robot is stepped (else the ids of the valid ones)
        self._warnings = self._overflow_count()
        self._record()

    def _overflow_count(self) -> np.ndarray:
        return self._batch.warning[:, _OVERFLOW_WARNINGS, 1].sum(axis=1)

    def apply_commands(self) -> None:
        """`commands` once as new servo goals (failed modules ignore theirs)."""
        free = self._failed == 0
        self._goal = np.where(free, self._goal - np.clip(self._commands, -1, 1) * HALF_PI, self._goal)
        self._target = np.where(self._was_failed, self._hold, self._goal)

    def _measured(self, ids) -> np.ndarray:
        return self._sign * self._qpos[ids][:, self._qadr]

    def _servo(self, ids: np.ndarray) -> None:
        """The servo rule of `fgrn_warp.sim.servo._servo_step` for robots `ids`, its
        references written as the position actuators' controls."""
        measured = self._measured(ids)
        failed = self._failed[ids] != 0
        was = self._was_failed[ids]
        if (failed != was).any():  # a module failed or was repaired since the last step
            self._hold[ids] = np.where(failed & ~was, measured, self._hold[ids])
            self._ref[ids] = np.where(failed & ~was, measured, self._ref[ids])  # frozen where the hinge is
            self._goal[ids] = np.where(~failed & was, self._hold[ids], self._goal[ids])
            self._was_failed[ids] = failed
            self._target[ids] = np.where(failed, self._hold[ids], self._goal[ids])
        step, windup = self.limits.speed_step, self.limits.windup
        ref = self._ref[ids]
        ref = ref + np.clip(self._target[ids] - ref, -step, step)
        np.clip(ref, measured - windup, measured + windup, out=ref)
        self._ref[ids] = ref
        ctrl = self._ctrl[ids]
        ctrl[:, self._actuator] = self._sign * ref
        self._ctrl[ids] = ctrl

    def _reasons(self, finite, com, cvel, xipos) -> tuple[np.ndarray, np.ndarray]:
        """(bad, reason) of the rules of `fgrn_warp.sim.physics._check_validity` for
        states given by their finiteness, the robot's centre of mass, and each body's
        cvel and xipos (leading axes alike)."""
        lim = self.limits
        # Each body's centre-of-mass velocity; cvel is (angular, linear) at the robot's centre of mass.
        arm = xipos[..., 1:, :] - com[..., None, :]
        w, v = cvel[..., 1:, :3], cvel[..., 1:, 3:]
        vx = v[..., 0] + w[..., 1] * arm[..., 2] - w[..., 2] * arm[..., 1]
        vy = v[..., 1] + w[..., 2] * arm[..., 0] - w[..., 0] * arm[..., 2]
        vz = v[..., 2] + w[..., 0] * arm[..., 1] - w[..., 1] * arm[..., 0]
        too_fast = (vx * vx + vy * vy + vz * vz > lim.max_body_speed**2).any(axis=-1)
        high = com[..., 2] > lim.max_com_height
        bad = ~finite | too_fast | high
        reason = np.where(~finite, lim.non_finite, np.where(too_fast, lim.too_fast, lim.launched_high))
        return bad, reason

    def _finite(self, qpos, qvel) -> np.ndarray:
        return np.isfinite(qpos).all(axis=-1) & np.isfinite(qvel).all(axis=-1)

    def _check(self) -> None:
        """The validity rules on every robot's current state (its derived fields current)."""
        finite = self._finite(self._qpos, self._qvel)
        bad, reason = self._reasons(finite, self._subtree_com[:, 1], self._cvel, self._xipos)
        if bad.any():
            self._invalidate(bad, reason)

    def _invalidate(self, bad: np.ndarray, reason) -> None:
        """`reason` for the robots newly `bad`; each is put back at its assembled pose and
        not stepped again until `reset`."""
        newly = bad & (self._invalid == 0)
        if newly.any():
            self._invalid[newly] = np.broadcast_to(reason, newly.shape)[newly]
            self._state[newly] = self._initial_row
            self._active = np.flatnonzero(self._invalid == 0).astype(np.int32)

    def _ids(self) -> np.ndarray:
        return np.arange(self.n_worlds, dtype=np.int32) if self._active is None else self._active

    def _steps_one_by_one(self, ids: np.ndarray, n: int) -> None:
        """`n` physics steps of robots `ids`, one call each: servo, MuJoCo step, validity."""
        for _ in range(n):
            ids = ids[self._invalid[ids] == 0]
            if not ids.size:
                return
            self._servo(ids)
            self._batch.step(ids=ids, nstep=1, stage=_STAGE_VEL)
            self._check()

    def _chunk(self, k: int) -> None:
        """`k` physics steps of every valid robot in one call (`Batch.rollout`), the
        references of the k steps computed first. They are the servo's own exactly
        unless the windup limit would have clipped one (a blocked module): such a robot
        goes back to the chunk's start and takes its k steps one by one, so every
        robot's result is that of the servo stepped each physics step."""
        ids = self._ids()
        if not ids.size:
            return
        step, windup = self.limits.speed_step, self.limits.windup
        start = self._state[ids]
        finite0 = self._finite(self._qpos[ids], self._qvel[ids])
        measured0 = self._measured(ids)
        target = self._target[ids]
        refs = np.empty((ids.size, k, self.n_modules))
        ref = self._ref[ids]
        for j in range(k):
            ref = ref + np.clip(target - ref, -step, step)
            refs[:, j] = ref
        control = np.repeat(self._ctrl[ids][:, None, :], k, axis=1)
        control[..., self._actuator] = self._sign * refs
        out = self._batch.rollout(k, control=control, record=_RECORD, ids=ids)
        qpos, qvel = out["qpos"], out["qvel"]
        measured = self._sign * qpos[..., self._qadr]  # (n, k, M) after each step
        before = np.concatenate([measured0[:, None], measured[:, :-1]], axis=1)  # what each step's servo measured
        exact = ((refs >= before - windup) & (refs <= before + windup)).all(axis=(1, 2))
        # Validity of the state before each step: its derived fields are the step's record.
        finite = np.concatenate([finite0[:, None], self._finite(qpos[:, :-1], qvel[:, :-1])], axis=1)
        bad, reason = self._reasons(finite, out["subtree_com"][:, :, 1], out["cvel"], out["xipos"])
        ok = ids[exact]
        self._ref[ok] = refs[exact, -1]
        first = np.argmax(bad, axis=1)
        flagged = bad.any(axis=1) & exact
        if flagged.any():
            mask = np.zeros(self.n_worlds, dtype=bool)
            mask[ids[flagged]] = True
            codes = np.zeros(self.n_worlds, dtype=np.int64)
            codes[ids[flagged]] = reason[flagged, first[flagged]]
            self._invalidate(mask, codes)
        redo = ids[~exact]
        if redo.size:
            self._state[redo] = start[~exact]
            self.windup_redos += int(redo.size)
            self._steps_one_by_one(redo, k)

    def run_steps(self, n: int) -> None:
        """`n` physics steps: the servo, one MuJoCo step of every valid robot, validity,
        in chunks of `chunk` steps (`_chunk`)."""
        if ((self._failed != 0) != self._was_failed).any():
            self._steps_one_by_one(self._ids(), 1)  # a module failed since the last step: its held angle
            n -= 1
        while n > 0:
            k = min(self.chunk, n)
            self._chunk(k)
            n -= k
        self._batch.forward(stage=_STAGE_VEL)  # the end state's derived fields, for its check and the logs
        self._check()
        overflow = self._overflow_count() > self._warnings
        if overflow.any():
            self._invalidate(overflow, self.limits.overflow)
        self._record()

    def _record(self) -> None:
        """The measured hinge angles and the centre of mass for the trial's logs (an
        invalid robot: those of its assembled pose)."""
        valid = (self._invalid == 0)[:, None]
        self._hinge[:] = np.where(valid, self._sign * self._qpos[:, self._qadr], self._initial_angles)
        self._com[:] = np.where(valid, self._subtree_com[:, 1], self._initial_com)

    def body_poses(self) -> np.ndarray:
        """(W, B, 7) every robot body's position and quaternion (x, y, z, w), current state."""
        quat = self._xquat[:, self.robot_bodies]
        return np.concatenate([self._xpos[:, self.robot_bodies], quat[..., 1:], quat[..., :1]], axis=-1)


def _module_indices(mj_model, module_names) -> tuple[np.ndarray, np.ndarray]:
    """Each module's hinge: its qpos address and its position actuator (by the joint's name)."""
    qadr, actuator = [], []
    joint_of_actuator = mj_model.actuator_trnid[:, 0]
    for name in module_names:
        joint = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
        (act,) = np.flatnonzero(joint_of_actuator == joint)
        qadr.append(mj_model.jnt_qposadr[joint])
        actuator.append(act)
    return np.asarray(qadr), np.asarray(actuator)
