"""The MuJoCo C batch backend (`backend: mujoco_batch`): one MjData per robot at the
origin on native threads. A robot's result does not depend on its batch slot, the
batch size, the thread count or the worker count, bit for bit; it rests, drives the
two-wheeler within the rolling limit, walks, holds a failed module and flags the
invalid robots as the other backends do. Short trials, to keep CI cheap."""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from driving import drive

from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.fgrn import genome as G
from fgrn_warp.robot.morphology import analyse, load_robot
from fgrn_warp.sim.backends import robot_worlds
from fgrn_warp.sim.config import SimConfig
from fgrn_warp.sim.episode import EpisodeEvaluator
from fgrn_warp.sim.physics import InvalidReason, MujocoBatchWorlds

warnings.filterwarnings("ignore", module="newton")

BATCH = {"backend": "mujoco_batch"}
SHORT = {"settle_s": 1.0, "control_period_s": 1.5, "decisions": 3, "duration_s": 4.0}
ROLLING_LIMIT = 1.05 * 0.055 * 1.047  # m/s, docs/atron.md §5 (as tests/test_physics.py)


def _worlds(robot: str, n_worlds: int, threads: int | None = None) -> MujocoBatchWorlds:
    rw = robot_worlds(analyse(load_robot(robot)), n_worlds, SimConfig(**BATCH), device="cpu", threads=threads)
    assert isinstance(rw, MujocoBatchWorlds) and not rw.captures
    return rw


@pytest.fixture(scope="module")
def quadrupeds(warp_cpu):
    """One evaluator; its genomes: random ones of the quadruped's experiment."""
    rng = np.random.default_rng(7)
    evaluator = EpisodeEvaluator("quadruped", sim=BATCH, trial=SHORT, device="cpu", threads=2)
    return evaluator, [G.random_genome(rng, 9) for _ in range(6)]


def test_rests_drives_within_the_rolling_limit_and_walks(warp_cpu):
    rw = _worlds("two_wheeler", 1)
    rw.reset()
    rw.settle()
    assert np.abs(rw.hinge_angles.numpy()).max() < 0.02 and rw.invalid.numpy()[0] == InvalidReason.VALID
    coms = drive(rw, [0, -1, 1], periods=3)
    per_period = np.linalg.norm(np.diff(coms, axis=0), axis=-1) / rw.trial.control_period_s
    assert per_period.max() <= ROLLING_LIMIT * 1.01, per_period
    mean = np.linalg.norm(coms[-1] - coms[0], axis=-1) / (3 * rw.trial.control_period_s)
    assert mean[0] >= 0.95 * ROLLING_LIMIT, f"{mean} m/s (limit {ROLLING_LIMIT:.4f})"
    walker = _worlds("quadruped", 1)
    coms = drive(walker, [1, -1, 1, -1, 1, 1, 1, 1], periods=3)
    assert np.linalg.norm(coms[-1] - coms[0]) > 0.05 and walker.invalid.numpy()[0] == InvalidReason.VALID


def test_a_lone_turn_takes_one_period_and_a_failed_module_holds(warp_cpu):
    rw = _worlds("crawler", 2)
    rw.reset()
    rw.settle()
    failed = np.zeros((2, rw.n_modules), dtype=np.int32)
    failed[0, 3] = 1  # fl1 fails in world 0
    rw.set_failed(failed)
    rw.set_commands(np.array([0, 0, 0, -1, 0]))  # fl1 rotates left: +pi/2
    before = rw.hinge_angles.numpy().copy()
    rw.step_control_period()
    after = rw.hinge_angles.numpy()
    assert abs(after[0, 3] - before[0, 3]) < 0.05, "the failed module moved"
    assert abs(after[1, 3] - before[1, 3] - math.pi / 2) < 0.05, "its healthy twin did not turn 90 degrees"


def test_validity_flags_and_the_frozen_robot(warp_cpu):
    rw = _worlds("two_wheeler", 2)
    rw.reset()
    rw.batch._qvel[0, 0] = 20.0  # world 0's root flies off at 20 m/s
    rw.run_steps(5)
    assert rw.invalid.numpy().tolist() == [InvalidReason.TOO_FAST, InvalidReason.VALID]
    np.testing.assert_allclose(rw.com().numpy()[0], rw.batch._initial_com, atol=1e-6)  # at its assembled pose
    rw.reset()
    rw.batch._qpos[1, 0] = np.nan
    rw.run_steps(1)
    assert rw.invalid.numpy().tolist() == [InvalidReason.VALID, InvalidReason.NON_FINITE]
    rw.batch._qpos[0, 2] = 1.5  # lifted above max_com_height
    rw.run_steps(1)
    assert rw.invalid.numpy()[0] == InvalidReason.LAUNCHED_HIGH
    rw.reset()
    rw.run_steps(3)
    assert np.all(rw.invalid.numpy() == InvalidReason.VALID), "reset() recovers every robot"


def test_a_robot_does_not_depend_on_its_slot_or_the_batch_size(quadrupeds):
    evaluator, genomes = quadrupeds
    alone = [evaluator.run([g]) for g in genomes[:2]]
    batch = evaluator.run(genomes)  # the first two in slots 0 and 1 of 6
    moved = evaluator.run(genomes[::-1])  # ... and in slots 5 and 4 of 6
    for i, one in enumerate(alone):
        assert one.velocity[0] == batch.velocity[i] == moved.velocity[5 - i] > 0
        assert np.array_equal(one.com[0], batch.com[i]) and np.array_equal(one.hinge[0], moved.hinge[5 - i])
    assert len(set(batch.velocity.tolist())) >= 4, "the genomes move differently"


def test_a_robot_does_not_depend_on_the_thread_count(quadrupeds):
    evaluator, genomes = quadrupeds
    two = evaluator.run(genomes)
    for threads in (1, 3):
        other = EpisodeEvaluator("quadruped", sim=BATCH, trial=SHORT, device="cpu", threads=threads).run(genomes)
        assert np.array_equal(other.velocity, two.velocity) and np.array_equal(other.com, two.com), threads


def _tiny(workers):
    values = {"runs": 2, "seed": 5, "device": "cpu", "ga.population": 3, "ga.children": 2, "ga.generations": 2}
    config = load_experiment("two_wheeler", values={**values, "evaluation.workers": workers})
    return with_trial_seconds(config, 2.0)


def test_a_robot_does_not_depend_on_the_worker_count(tmp_path, warp_cpu):
    from evolving import run_to_end

    from fgrn_warp.evo.evolution import start_evolution

    folders = []
    for workers in (1, 2):
        config = _tiny(workers)
        config = replace(config, simulation=dict(BATCH))
        evaluator = make_evaluator(config)
        assert evaluator.backend == "mujoco_batch"
        folders.append(run_to_end(start_evolution(config, tmp_path / str(workers), evaluator)).folder)
        getattr(evaluator, "close", lambda: None)()

    def rows(folder):
        with open(folder / "generations.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k != "evaluations_per_s"} for r in csv.DictReader(f)]

    one, two = folders
    assert rows(one) == rows(two)
    for run in ("run-00", "run-01"):
        assert (one / run / "best.json").read_text() == (two / run / "best.json").read_text()


def test_threads_are_shared_out_over_the_workers(warp_cpu):
    config = _tiny(None)
    config = replace(config, simulation=dict(BATCH))
    one = make_evaluator(config)  # threaded: one process by default, the machine's cores
    assert isinstance(one, EpisodeEvaluator) and one.threaded
    pool = make_evaluator(config, workers=2)
    assert pool.spec.threads >= 1 and pool.spec.threads * 2 <= max(2, _cores())
    pool.close()


def _cores() -> int:
    from fgrn_warp.sim.mujoco_batch import available_cores

    return available_cores()


@pytest.mark.parametrize("threads", [0, -1, 1.5, "two", True])
def test_bad_threads_are_refused_naming_the_field(threads):
    with pytest.raises(ConfigError, match=r"field 'evaluation\.threads'"):
        load_experiment("two_wheeler", values={"evaluation.threads": threads})


def test_the_backend_runs_on_the_cpu_only(warp_cpu):
    with pytest.raises(ConfigError, match="runs on the CPU only"):
        SimConfig(**BATCH).backend.check_device("cuda:0")


def test_chunks_step_as_the_servo_does_each_step(warp_cpu):
    """A chunk's references are computed before its steps; where the windup limit would
    clip one, the robot takes the chunk again step by step: the result is bit for bit
    that of the servo stepped every physics step (chunks of 1)."""
    runs = []
    for chunk in (1, 25):
        rw = _worlds("quadruped", 3, threads=1)
        rw.batch.chunk = chunk
        failed = np.zeros((3, rw.n_modules), dtype=np.int32)
        failed[2, 1] = 1
        rw.set_failed(failed)
        gait = np.array([1, -1, 1, -1, 1, 1, 1, 1])
        coms = drive(rw, np.stack([gait, -gait, gait]), periods=2)
        rw.batch._qpos[0, rw.batch._qadr[0]] += 1.0  # world 0's x1 knocked 1 rad off: the windup limit clips
        rw.step_control_period()
        runs.append((coms, rw.com().numpy().copy(), rw.hinge_angles.numpy().copy(), rw.batch.windup_redos))
    (c1, e1, h1, _), (c25, e25, h25, redos) = runs
    assert np.array_equal(c1, c25) and np.array_equal(e1, e25) and np.array_equal(h1, h25)
    assert redos > 0, "no chunk was taken again: the windup path is untested"


def test_a_run_folder_records_its_backend_and_old_ones_resume_on_theirs(tmp_path):
    from fgrn_warp.config import recorded_simulation, with_backend
    from fgrn_warp.evo import run_folder as rf

    config = _tiny(1)
    assert "backend" not in config.simulation
    made = with_backend(config, "mujoco_batch")  # what start_evolution writes into config.yaml
    assert made.simulation["backend"] == "mujoco_batch" and with_backend(made, "mujoco_warp") == made
    assert with_backend(config, None).simulation["backend"] == "mujoco_warp"  # an evaluator that simulates nothing
    # A folder from before: no backend (or auto) in its config.yaml ran, and resumes, on MuJoCo-Warp.
    for old in ({}, {"backend": "auto"}):
        rf.write_config(tmp_path, replace(config, simulation=old))
        assert rf.read_config(tmp_path).simulation["backend"] == "mujoco_warp"
    assert recorded_simulation({"simulation": {"backend": "mujoco_batch"}})["simulation"]["backend"] == "mujoco_batch"
