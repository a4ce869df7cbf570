"""The rolling limit on every engine offered (docs/fidelity.md, issue 44).

No wheel rolls faster than its servo turns it: the scripted two-wheeler (axle stopped,
wheel1 left, wheel2 right) makes at most 1.05 x 0.055 m x 1.047 rad/s (tyre radius
factor x module radius x servo speed, docs/atron.md §5). An engine whose contacts or
joints drive it faster creates motion; one that drives it much slower loses it to creep.
One robot per engine, on the CPU, 10 s of driving after the trial's settling, as
`python -m fgrn_warp robot drive two_wheeler --commands wheel1=left,wheel2=right
--seconds 10 --set simulation.backend=BACKEND` drives it.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from fgrn_warp.robot.morphology import analyse, load_robot
from fgrn_warp.sim.backends import robot_worlds
from fgrn_warp.sim.config import Backend, SimConfig
from fgrn_warp.sim.physics import InvalidReason

warnings.filterwarnings("ignore", module="newton")

SERVO_SPEED = 1.047  # rad/s, docs/atron.md §3
ROLLING_LIMIT = 1.05 * 0.055 * SERVO_SPEED  # m/s, docs/atron.md §5
SECONDS = 10.0
CHUNK = 100  # physics steps (0.5 s): divides the settling, the control period and the drive
# The engines a config may name (Backend.AUTO resolves to one of them; mujoco_cpu is the
# MuJoCo C batch's engine in one shared world, tested against it in tests/test_physics.py).
OFFERED = ["mujoco_batch", "mujoco_warp", "newton_featherstone", "newton_xpbd"]


def test_every_engine_but_mujoco_cpu_is_here():
    assert set(OFFERED) == {b.value for b in Backend} - {"auto", "mujoco_cpu"}


def drive(backend: str, seconds: float = SECONDS, **changes) -> tuple[float, np.ndarray]:
    """The scripted two-wheeler's horizontal COM speed over `seconds` after settling (m/s)
    and the angle each hinge turned (rad, (M,)), on `backend` with the SimConfig `changes`.

    The steps run in chunks of `CHUNK`, each a captured graph where the engine captures
    (on the CPU a replay is the launched steps bit for bit, tests/test_newton_engine.py,
    and ~20x faster); new commands at every control period, as the trial gives them."""
    import warp as wp

    rw = robot_worlds(analyse(load_robot("two_wheeler")), 1, SimConfig(backend=backend, **changes), device="cpu")
    steps, total = rw.steps, round(seconds / rw.dt)
    assert steps.settle % CHUNK == 0 and steps.period % CHUNK == 0 and total % CHUNK == 0

    def chunk():
        rw.run_steps(CHUNK)

    if rw.captures:
        with wp.ScopedCapture(device=rw.device) as capture:
            rw.run_steps(CHUNK)  # an even count: the states end in the buffers they started in

        def chunk():
            wp.capture_launch(capture.graph)

    rw.reset()
    for _ in range(steps.settle // CHUNK):
        chunk()
    start = rw.com().numpy()[0, :2].copy()
    hinge = rw.hinge_angles.numpy()[0].copy()
    rw.set_commands(np.array([0, -1, 1]))
    for k in range(total // CHUNK):
        if k * CHUNK % steps.period == 0:
            rw.apply_commands()
        chunk()
    assert rw.invalid.numpy()[0] == InvalidReason.VALID
    v = float(np.linalg.norm(rw.com().numpy()[0, :2] - start) / seconds)
    return v, rw.hinge_angles.numpy()[0] - hinge


@pytest.mark.parametrize("backend", OFFERED)
def test_the_two_wheeler_keeps_within_the_rolling_limit(warp_cpu, backend):
    v, turned = drive(backend)
    # The wheels turn at the servo's speed, their angles continuous over many turns (in
    # maximal coordinates, XPBD's, the hinge angle comes from the bodies; issue 44).
    np.testing.assert_allclose(turned / SECONDS, [0.0, SERVO_SPEED, -SERVO_SPEED], atol=0.01 * SERVO_SPEED)
    assert 0.90 * ROLLING_LIMIT < v < 1.01 * ROLLING_LIMIT, (
        f"{backend}: {v:.5f} m/s, {v / ROLLING_LIMIT:.1%} of the rolling limit {ROLLING_LIMIT:.4f}"
    )
