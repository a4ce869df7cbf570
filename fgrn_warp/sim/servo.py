"""ATRON servo (docs/atron.md §3, §6) as Warp kernels over (world, module).

Commands: +1 = rotate right (goal -= pi/2), -1 = rotate left (goal += pi/2), 0 = stop.
Goals accumulate. Each physics step the reference moves toward the goal at no more
than the motor speed and never leads the measured hinge angle by more than the
windup limit; the joint's position drive (torque-limited in MuJoCo) tracks it.
A failed module holds the angle it had when it failed and ignores commands: its
reference freezes at the measured angle of that step (at the start of a trial, where a
module fails from the first step, the reference is that angle already); when the mask
is cleared it resumes from that angle.

`ServoState` holds the per-(world, module) arrays; `apply_commands` and `servo_step`
are the two public stages. `servo_step_reference` is the NumPy twin used by tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

HALF_PI = math.pi / 2.0


@dataclass
class ServoState:
    """Per-(world, module) servo arrays, all shape (W, M) on one device."""

    goal: wp.array  # float32, accumulated command goal (hinge angle, rad)
    ref: wp.array  # float32, reference fed to the joint drive
    hold: wp.array  # float32, angle held while failed
    was_failed: wp.array  # int32, failure mask seen at the previous step
    hinge: wp.array  # float32, measured hinge angle after the latest servo step

    @classmethod
    def zeros(cls, n_worlds: int, n_modules: int, device) -> ServoState:
        shape = (n_worlds, n_modules)
        return cls(
            goal=wp.zeros(shape, dtype=wp.float32, device=device),
            ref=wp.zeros(shape, dtype=wp.float32, device=device),
            hold=wp.zeros(shape, dtype=wp.float32, device=device),
            was_failed=wp.zeros(shape, dtype=wp.int32, device=device),
            hinge=wp.zeros(shape, dtype=wp.float32, device=device),
        )


@wp.kernel
def _apply_commands(
    commands: wp.array2d(dtype=wp.int32),
    failed: wp.array2d(dtype=wp.int32),
    goal: wp.array2d(dtype=wp.float32),
):
    w, m = wp.tid()
    if failed[w, m] != 0:
        return
    c = wp.clamp(commands[w, m], -1, 1)
    # Right (+1) turns clockwise: the hinge angle decreases (docs/atron.md §3 sign choice).
    goal[w, m] = goal[w, m] - float(c) * 1.5707963267948966


@wp.kernel
def _servo_step(
    joint_q: wp.array(dtype=wp.float32),
    q_index: wp.array2d(dtype=wp.int32),
    sign: wp.array(dtype=wp.float32),
    failed: wp.array2d(dtype=wp.int32),
    max_step: float,
    windup: float,
    goal: wp.array2d(dtype=wp.float32),
    ref: wp.array2d(dtype=wp.float32),
    hold: wp.array2d(dtype=wp.float32),
    was_failed: wp.array2d(dtype=wp.int32),
    hinge: wp.array2d(dtype=wp.float32),
    joint_target_q: wp.array(dtype=wp.float32),
):
    w, m = wp.tid()
    s = sign[m]
    measured = s * joint_q[q_index[w, m]]
    hinge[w, m] = measured
    f = failed[w, m]
    r = ref[w, m]
    if f != 0 and was_failed[w, m] == 0:
        hold[w, m] = measured
        r = measured  # the reference freezes where the hinge is
    if f == 0 and was_failed[w, m] != 0:
        # Repaired: restart from the held angle instead of the stale goal.
        goal[w, m] = hold[w, m]
    was_failed[w, m] = f
    target = goal[w, m]
    if f != 0:
        target = hold[w, m]
    r = r + wp.clamp(target - r, -max_step, max_step)
    r = wp.clamp(r, measured - windup, measured + windup)
    ref[w, m] = r
    joint_target_q[q_index[w, m]] = s * r


@wp.kernel
def _reset_servo(
    joint_q: wp.array(dtype=wp.float32),
    q_index: wp.array2d(dtype=wp.int32),
    sign: wp.array(dtype=wp.float32),
    goal: wp.array2d(dtype=wp.float32),
    ref: wp.array2d(dtype=wp.float32),
    hold: wp.array2d(dtype=wp.float32),
    was_failed: wp.array2d(dtype=wp.int32),
    hinge: wp.array2d(dtype=wp.float32),
    joint_target_q: wp.array(dtype=wp.float32),
):
    w, m = wp.tid()
    a = sign[m] * joint_q[q_index[w, m]]
    goal[w, m] = a
    ref[w, m] = a
    hold[w, m] = a
    was_failed[w, m] = 0
    hinge[w, m] = a
    joint_target_q[q_index[w, m]] = sign[m] * a


def apply_commands(servo: ServoState, commands: wp.array, failed: wp.array) -> None:
    """Add one command per (world, module) to the goals; failed modules ignore theirs."""
    wp.launch(
        _apply_commands, dim=commands.shape, inputs=[commands, failed], outputs=[servo.goal], device=commands.device
    )


def servo_step(
    servo: ServoState,
    joint_q: wp.array,
    q_index: wp.array,
    sign: wp.array,
    failed: wp.array,
    max_speed: float,
    windup: float,
    dt: float,
    joint_target_q: wp.array,
) -> None:
    """Advance every reference by one physics step of `dt` and write the joint targets."""
    wp.launch(
        _servo_step,
        dim=servo.goal.shape,
        inputs=[joint_q, q_index, sign, failed, float(max_speed * dt), float(windup)],
        outputs=[servo.goal, servo.ref, servo.hold, servo.was_failed, servo.hinge, joint_target_q],
        device=joint_q.device,
    )


def reset_servo(servo: ServoState, joint_q, q_index, sign, joint_target_q) -> None:
    """Set goal = reference = hold = the current hinge angle; clear the failure history."""
    wp.launch(
        _reset_servo,
        dim=servo.goal.shape,
        inputs=[joint_q, q_index, sign],
        outputs=[servo.goal, servo.ref, servo.hold, servo.was_failed, servo.hinge, joint_target_q],
        device=joint_q.device,
    )


def servo_step_reference(goal, ref, hold, was_failed, measured, failed, max_step, windup):
    """NumPy twin of `_servo_step` on (W, M) arrays; returns new (goal, ref, hold, was_failed)."""
    goal, ref, hold, was_failed = (np.array(a, dtype=np.float64) for a in (goal, ref, hold, was_failed))
    failed = np.asarray(failed) != 0
    newly = failed & (was_failed == 0)
    hold = np.where(newly, measured, hold)
    ref = np.where(newly, measured, ref)
    repaired = ~failed & (was_failed != 0)
    goal = np.where(repaired, hold, goal)
    target = np.where(failed, hold, goal)
    r = ref + np.clip(target - ref, -max_step, max_step)
    r = np.clip(r, measured - windup, measured + windup)
    return goal, r, hold, failed.astype(np.float64)


def apply_commands_reference(goal, commands, failed):
    """NumPy twin of `_apply_commands`."""
    c = np.clip(np.asarray(commands), -1, 1)
    return np.where(np.asarray(failed) != 0, goal, goal - c * HALF_PI)
