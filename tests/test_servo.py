"""Servo kernels (docs/atron.md §3, §6) against their NumPy twins, no physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from fgrn_warp.sim import servo

W, M = 3, 4


@pytest.fixture(scope="module")
def device():
    wp.init()
    return wp.get_device("cpu")


def _servo_arrays(device, goal, ref, hold, was_failed):
    s = servo.ServoState.zeros(W, M, device)
    s.goal.assign(goal.astype(np.float32))
    s.ref.assign(ref.astype(np.float32))
    s.hold.assign(hold.astype(np.float32))
    s.was_failed.assign(was_failed.astype(np.int32))
    return s


def test_commands_accumulate_with_sign(device):
    s = servo.ServoState.zeros(W, M, device)
    cmd = wp.array(np.array([[1, -1, 0, 1]] * W, dtype=np.int32), device=device)
    failed = wp.array(np.array([[0, 0, 0, 1]] * W, dtype=np.int32), device=device)
    servo.apply_commands(s, cmd, failed)
    servo.apply_commands(s, cmd, failed)
    # right, right = -pi; left, left = +pi; stop = 0; a failed module ignores its command.
    np.testing.assert_allclose(s.goal.numpy()[0], [-math.pi, math.pi, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(
        servo.apply_commands_reference(np.zeros((W, M)), cmd.numpy(), failed.numpy()),
        s.goal.numpy() / 2,
        atol=1e-6,
    )


def test_servo_step_matches_reference(device):
    rng = np.random.default_rng(3)
    goal = rng.uniform(-6, 6, (W, M))
    ref = rng.uniform(-1, 1, (W, M))
    hold = rng.uniform(-1, 1, (W, M))
    was_failed = rng.integers(0, 2, (W, M))
    failed = rng.integers(0, 2, (W, M))
    measured = ref + rng.uniform(-1.2, 1.2, (W, M))
    sign = np.array([1.0, -1.0, 1.0, -1.0])
    coords = 5
    q_index = (np.arange(W)[:, None] * coords + np.arange(M)[None, :] + 1).astype(np.int32)
    joint_q = np.zeros(W * coords, dtype=np.float32)
    joint_q[q_index] = measured * sign  # the joint coordinate is the hinge angle times the sign
    s = _servo_arrays(device, goal, ref, hold, was_failed)
    target = wp.zeros(W * coords, dtype=wp.float32, device=device)
    dt, speed, windup = 0.01, 1.047, math.pi / 4
    servo.servo_step(
        s,
        wp.array(joint_q, device=device),
        wp.array(q_index, device=device),
        wp.array(sign.astype(np.float32), device=device),
        wp.array(failed.astype(np.int32), device=device),
        speed,
        windup,
        dt,
        target,
    )
    g, r, h, wf = servo.servo_step_reference(
        goal, ref, hold, was_failed, joint_q[q_index] * sign, failed, speed * dt, windup
    )
    np.testing.assert_allclose(s.goal.numpy(), g, atol=1e-5)
    np.testing.assert_allclose(s.ref.numpy(), r, atol=1e-5)
    np.testing.assert_allclose(s.hold.numpy(), h, atol=1e-5)
    np.testing.assert_array_equal(s.was_failed.numpy(), wf)
    np.testing.assert_allclose(target.numpy()[q_index], r * sign, atol=1e-5)
    # The reference moves at most speed*dt and never leads the measured angle by more than pi/4.
    assert np.all(np.abs(s.hinge.numpy() - s.ref.numpy()) <= windup + 1e-5)


def test_reference_speed_limit_and_windup():
    # Blocked module (measured stays 0): the reference stops at the windup limit.
    goal, ref, hold, wf = np.array([[math.pi]]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1))
    for _ in range(1000):
        goal, ref, hold, wf = servo.servo_step_reference(
            goal, ref, hold, wf, np.zeros((1, 1)), [[0]], 0.01, math.pi / 4
        )
    assert ref[0, 0] == pytest.approx(math.pi / 4)
    # Free module (measured = reference): pi/2 takes 1.5 s at 1.047 rad/s.
    goal, ref = np.array([[math.pi / 2]]), np.zeros((1, 1))
    steps = 0
    while ref[0, 0] < math.pi / 2 - 1e-9:
        goal, ref, hold, wf = servo.servo_step_reference(
            goal, ref, hold, wf, ref.copy(), [[0]], 1.047 * 0.01, math.pi / 4
        )
        steps += 1
    assert steps == math.ceil((math.pi / 2) / (1.047 * 0.01))


def test_failure_holds_then_repair_resumes():
    goal, ref, hold, wf = np.array([[2.0]]), np.array([[0.5]]), np.zeros((1, 1)), np.zeros((1, 1))
    goal, ref, hold, wf = servo.servo_step_reference(goal, ref, hold, wf, np.array([[0.5]]), [[1]], 0.01, 1.0)
    assert hold[0, 0] == 0.5 and ref[0, 0] == 0.5  # holds the angle at failure time
    goal, ref, hold, wf = servo.servo_step_reference(goal, ref, hold, wf, np.array([[0.5]]), [[0]], 0.01, 1.0)
    assert goal[0, 0] == 0.5  # repaired: resumes from the held angle, old goal dropped
