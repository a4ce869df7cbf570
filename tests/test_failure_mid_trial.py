"""A module that fails in the middle of a trial (docs/atron.md §6, `failure.at_s`): its
hinge holds where it is from that physics step, its cell's command is 0 from the next
decision on, on the device's own step counter inside the captured trial, on every
backend."""

import math

import numpy as np
import pytest
from handmade import rotate_where

from fgrn_warp.cli import main
from fgrn_warp.errors import ConfigError
from fgrn_warp.sim import servo
from fgrn_warp.sim.episode import EpisodeEvaluator

TRIAL = {"settle_s": 1.0, "control_period_s": 1.5, "decisions": 4, "duration_s": 6.0}
AT_S = 2.25  # between the decisions at 1.5 and 3 s


def test_a_module_failing_freezes_its_reference_at_the_measured_angle():
    goal, ref, hold, was = np.array([[3.0]]), np.array([[0.7]]), np.zeros((1, 1)), np.zeros((1, 1))
    goal, ref, hold, was = servo.servo_step_reference(goal, ref, hold, was, np.array([[0.5]]), [[1]], 0.01, 1.0)
    assert ref[0, 0] == hold[0, 0] == 0.5  # not 0.7 - 0.01: no ramp back to where it is


@pytest.fixture(scope="module")
def runs(warp_cpu):
    """The snake turning every module (input 0 is every cell's), intact and with m3
    failing at AT_S, on the MuJoCo C batch and on MuJoCo-Warp (captured and eager)."""
    genome = rotate_where(0, +1)
    out = {}
    for backend in ("mujoco_batch", "mujoco_warp"):
        sim = {"backend": backend}
        intact = EpisodeEvaluator("snake7", sim=sim, trial=TRIAL, device="cpu")
        failing = EpisodeEvaluator(
            "snake7", sim=sim, trial=TRIAL, device="cpu", failed_modules=["m3"], failure_at_s=AT_S
        )
        out[backend] = (intact.run([genome]), failing.run([genome]), failing.run([genome], frame_every=25))
    return out


@pytest.mark.parametrize("backend", ["mujoco_batch", "mujoco_warp"])
def test_the_failed_module_holds_and_its_cell_stops(runs, backend):
    intact, failing, eager = runs[backend]
    m3 = 2
    decided = [d for d in range(TRIAL["decisions"]) if d * 1.5 < AT_S]  # decisions 0 and 1
    np.testing.assert_array_equal(failing.commands[0, decided], intact.commands[0, decided])
    assert (failing.commands[0, len(decided) :, m3] == 0).all() and (intact.commands[0, :, m3] != 0).all()
    # Everyone else keeps turning; m3 turned 2.25 s at full speed, then held.
    assert (failing.commands[0, :, [0, 1, 3, 4, 5, 6]] != 0).all()
    turned = failing.hinge[0, :, m3] - failing.hinge[0, 0, m3]
    assert abs(abs(turned[-1]) - 1.047 * AT_S) < 0.1, turned
    assert np.ptp(failing.hinge[0, len(decided) :, m3]) < 0.06  # the drive holds it against the others (3 N·m)
    assert abs(intact.hinge[0, -1, m3] - intact.hinge[0, 0, m3]) > 4.0  # intact, it kept turning
    assert failing.velocity[0] != intact.velocity[0]
    # The eager trial (frames, no graphs) is the captured one.
    np.testing.assert_array_equal(eager.commands, failing.commands)
    np.testing.assert_array_equal(eager.velocity, failing.velocity)


def test_the_frame_recorder_sees_the_hinge_stop_at_the_failure(runs):
    _, _, eager = runs["mujoco_warp"]
    frames = eager.frames
    times = (np.arange(frames.hinge.shape[1]) - (frames.settle_frames - 1)) * frames.dt
    hinge = frames.hinge[0, :, 2]
    after = times >= AT_S + 0.05
    assert np.ptp(hinge[after]) < 0.15  # it would turn 3.9 rad in the 3.75 s left; the drive holds it under load
    moving = (times > 0.3) & (times < AT_S - 0.05)
    assert np.ptp(hinge[moving]) > 1.0


def test_a_failure_time_outside_the_trial_is_refused(warp_cpu):
    for at_s in (-1.0, 6.0, 7.5, math.nan):
        with pytest.raises(ConfigError, match="'failure.at_s' must be a time inside the trial"):
            EpisodeEvaluator("snake7", trial=TRIAL, device="cpu", failed_modules=["m3"], failure_at_s=at_s)


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["evolve", "snake7", "--set", "failed_modules=[m3]", "--set", "failure.at_s=50"], ["'failure.at_s' is 50 s"]),
        (["evolve", "snake7", "--set", "failure.at_s=20"], ["'failure.at_s' is set but field 'failed_modules'"]),
        (
            ["evolve", "snake7", "--set", "failed_modules=[m3]", "--set", "failure.at_s=20", "--trial-seconds", "6"],
            ["'failure.at_s' is 20 s, outside the trial"],
        ),
        (["evaluate", "two_wheeler", "--robot", "two_wheeler", "--failed-at-s", "3"], ["--failed-at-s needs --failed"]),
        (
            ["evaluate", "two_wheeler", "--robot", "two_wheeler", "--failed", "wheel1", "--failed-at-s", "60"],
            ["'failure.at_s' must be a time inside the trial"],
        ),
        (["robot", "drive", "snake7", "--commands", "m1=right", "--failed", "m3", "--failed-at-s", "11"], ["outside"]),
    ],
)
def test_bad_failure_times_are_one_error_line(tmp_path, capsys, argv, needles):
    status = main([*argv, *(["--out", str(tmp_path / "runs")] if argv[0] == "evolve" else [])])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1 and err.startswith("error: "), err
    for needle in needles:
        assert needle in err, err
    assert not (tmp_path / "runs").exists()
