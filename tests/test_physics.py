"""ATRON robots in Newton (docs/atron.md §3-4, §6): rest, servo timing, driving, batching, validity.

Short CPU runs on MuJoCo-Warp on the Warp CPU device (the GPU's backend; the CPU's
default, the MuJoCo C batch, has its own tests in tests/test_mujoco_batch.py); one test
checks that MuJoCo C (`backend: mujoco_cpu`) gives the same motion.
Built worlds are shared per module; each test resets them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from driving import drive

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot.morphology import analyse, load_robot, robot_from_dict
from fgrn_warp.sim.backends import robot_worlds
from fgrn_warp.sim.config import Backend, SimConfig, simulation_record
from fgrn_warp.sim.physics import InvalidReason, MujocoBatchWorlds, MujocoCWorlds, MujocoWarpWorlds, RobotWorlds
from fgrn_warp.sim.trial import Trial

ROLLING_LIMIT = 1.05 * 0.055 * 1.047  # m/s, docs/atron.md §5
# Scripted gaits (one command per module, re-issued every period); the fastest
# constant-direction patterns found by enumerating all sign patterns.
GAITS = {
    "two_wheeler": [0, -1, 1],
    "quadruped": [1, -1, 1, -1, 1, 1, 1, 1],
    "crawler": [1, 1, -1, 1, -1],
    "crawler_both_arms_down": [1, 1, -1, 1, -1],
}

warnings.filterwarnings("ignore", module="newton")


WARP = SimConfig(backend="mujoco_warp")


def _worlds(robot: str, n_worlds: int, **cfg) -> RobotWorlds:
    return robot_worlds(analyse(load_robot(robot)), n_worlds, WARP.replace(**cfg), device="cpu")


@pytest.fixture(scope="module")
def worlds():
    """Two worlds per robot, built once for the module."""
    return {r: _worlds(r, 2) for r in GAITS}


@pytest.mark.parametrize("robot", list(GAITS))
def test_settles_and_rests(worlds, robot):
    rw = worlds[robot]
    rw.reset()
    z0 = rw.com().numpy()[:, 2].copy()
    rw.settle()
    speeds = np.linalg.norm(rw.body_qd.numpy()[:, :3], axis=1)
    assert speeds.max() < 1e-3, f"{robot}: a body still moves at {speeds.max():.2e} m/s after settling"
    assert np.all(rw.invalid.numpy() == InvalidReason.VALID)
    # Placement is on the ground: nothing falls from height (the crawlers may tip over
    # from their assembled pose, which drops the COM by less than a module diameter).
    assert np.all(z0 - rw.com().numpy()[:, 2] < 0.11)
    assert np.all(np.abs(rw.hinge_angles.numpy()) < 0.02), "motors hold their angles"


def test_com_kernel_matches_numpy(worlds):
    rw = worlds["quadruped"]
    rw.reset()
    rw.run_steps(3)
    bq = rw.body_q.numpy().reshape(rw.n_worlds, rw.bodies_per_world, 7)
    com_local = rw.model.body_com.numpy().reshape(rw.n_worlds, rw.bodies_per_world, 3)
    mass = rw.model.body_mass.numpy().reshape(rw.n_worlds, rw.bodies_per_world)
    x, y, z, w = (bq[..., 3 + i] for i in range(4))
    # Rotate body-frame COM by the xyzw quaternion: v + 2w(q x v) + 2 q x (q x v).
    qv = np.stack([x, y, z], axis=-1)
    t = 2 * np.cross(qv, com_local)
    world = bq[..., :3] + com_local + w[..., None] * t + np.cross(qv, t)
    want = (mass[..., None] * world).sum(1) / mass.sum(1)[:, None] - rw._offset.numpy()
    np.testing.assert_allclose(rw.com().numpy(), want, atol=1e-5)
    assert abs(mass.sum(1)[0] - 8 * 0.85) < 1e-5


def test_lone_module_turn_takes_one_period():
    spec = robot_from_dict({"name": "lone", "modules": [{"name": "m", "lattice": [0, 0, 0], "orientation": "+z/0"}]})
    rw = robot_worlds(analyse(spec), 1, WARP, device="cpu")
    rw.settle()
    rw.set_commands(np.array([-1]))  # rotate left: +pi/2
    from fgrn_warp.sim import servo

    servo.apply_commands(rw.servo, rw.commands, rw.failed)
    t_reach = None
    for k in range(1, 3 * rw.steps.period):
        rw.run_steps(1)
        if abs(rw.hinge_angles.numpy()[0, 0] - math.pi / 2) < 0.01:
            t_reach = k * rw.dt
            break
    assert t_reach is not None, f"never reached +pi/2 (hinge {rw.hinge_angles.numpy()[0, 0]:.3f})"
    assert abs(t_reach - 1.5) < 0.1, f"90 deg took {t_reach:.3f} s"
    rw.run_steps(50)
    assert abs(rw.hinge_angles.numpy()[0, 0] - math.pi / 2) < 0.01  # and holds it


def test_two_wheeler_drives_near_rolling_limit(worlds):
    rw = worlds["two_wheeler"]
    coms = drive(rw, GAITS["two_wheeler"], periods=4)  # 6 s of driving
    per_period = np.linalg.norm(np.diff(coms, axis=0), axis=-1) / rw.trial.control_period_s  # (4, W)
    assert np.all(per_period.max(axis=0) <= ROLLING_LIMIT * 1.01), f"faster than the rolling limit: {per_period}"
    # Issue 14: the tyre rings roll without creep (elliptic cone, impratio 10): >= 95 % of
    # the rolling limit over the whole drive (the old contact model made 84 %).
    mean = np.linalg.norm(coms[-1] - coms[0], axis=-1) / (4 * rw.trial.control_period_s)
    assert np.all(mean >= 0.95 * ROLLING_LIMIT), f"two-wheeler too slow: {mean} m/s (limit {ROLLING_LIMIT:.4f})"
    # Driven straight: sideways drift small against the distance covered.
    d = coms[-1, 0] - coms[0, 0]
    dirn = d / np.linalg.norm(d)
    lateral = abs(dirn[0] * (coms[-1, 0, 1] - coms[0, 0, 1]) - dirn[1] * (coms[-1, 0, 0] - coms[0, 0, 0]))
    assert lateral < 0.02 * np.linalg.norm(d)


def test_contact_settings_reach_both_backends():
    """Shell and tyre frictions and the solver's contact options are in both compiled
    MuJoCo models; on MuJoCo C the elliptic cone does not launch the robot (issue 14:
    5 line-search iterations ended MuJoCo C's solve unconverged)."""
    import mujoco

    cfg = {"friction": 0.6, "tyre_friction": 1.2}
    for backend in ("mujoco_cpu", "mujoco_warp"):
        rw = _worlds("two_wheeler", 1, backend=backend, **cfg)
        m = rw.solver.mj_model
        opt = rw.solver.mj_model.opt if backend == "mujoco_cpu" else rw.solver.mjw_model.opt
        assert int(opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC)
        assert int(opt.ls_iterations) == rw.cfg.ls_iterations and int(opt.noslip_iterations) == rw.cfg.noslip_iterations
        tyres = m.geom_type == int(mujoco.mjtGeom.mjGEOM_CYLINDER)
        shells = m.geom_type == int(mujoco.mjtGeom.mjGEOM_MESH)
        assert tyres.sum() == 2 and shells.sum() == 6
        np.testing.assert_allclose(m.geom_friction[tyres, 0], 1.2)
        np.testing.assert_allclose(m.geom_friction[shells, 0], 0.6)
        ground = m.geom_type == int(mujoco.mjtGeom.mjGEOM_PLANE)
        np.testing.assert_allclose(m.geom_friction[ground, 0], 0.6)  # the smaller: pairs take the module's value
        coms = drive(rw, GAITS["two_wheeler"], periods=1)
        assert rw.invalid.numpy()[0] == InvalidReason.VALID, f"{backend}: invalid {rw.invalid.numpy()[0]}"
        assert np.linalg.norm(coms[-1, 0] - coms[0, 0]) > 0.08, f"{backend}: did not roll"


def test_tyre_ring_touches_the_ground():
    """The wheels rest on their tyre rings (radius 1.05 x 0.055 m), not on the shells."""
    import mujoco

    rw = _worlds("two_wheeler", 1, backend="mujoco_cpu")
    rw.settle()
    m, d = rw.solver.mj_model, rw.solver.mj_data
    touching = {int(g) for pair in d.contact.geom[: d.ncon] for g in pair}
    kinds = {int(m.geom_type[g]) for g in touching}
    assert int(mujoco.mjtGeom.mjGEOM_CYLINDER) in kinds
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
    wheel_shells = [g for g, n in enumerate(names) if n.startswith(("wheel1_N", "wheel2_N"))]
    assert not touching & set(wheel_shells), "a wheel's shell touches something"


@pytest.mark.parametrize("robot", ["quadruped", "crawler"])
def test_walkers_move_when_all_modules_rotate(worlds, robot):
    rw = worlds[robot]
    coms = drive(rw, GAITS[robot], periods=4)
    dist = np.linalg.norm(coms[-1] - coms[0], axis=-1)
    assert np.all(dist > 0.1), f"{robot} moved only {dist} m in 6 s"
    assert np.all(rw.invalid.numpy() == InvalidReason.VALID)


def test_world_results_do_not_depend_on_batch():
    gait = np.array(GAITS["crawler"])
    one = _worlds("crawler", 1)
    three = _worlds("crawler", 3)
    c1 = drive(one, gait[None, :], periods=2)
    # Other worlds do something else entirely (and one of them has a failed module).
    cmds = np.stack([gait, -gait, np.zeros_like(gait)])
    three.failed.assign(np.array([[0] * 5, [0, 0, 0, 1, 0], [0] * 5], dtype=np.int32))
    c3 = drive(three, cmds, periods=2)
    np.testing.assert_allclose(c3[:, 0], c1[:, 0], atol=1e-6)
    np.testing.assert_allclose(three.hinge_angles.numpy()[0], one.hinge_angles.numpy()[0], atol=1e-5)


def test_failed_module_holds_its_angle(worlds):
    rw = worlds["crawler"]
    rw.reset()
    rw.settle()
    rw.set_commands(np.array(GAITS["crawler"]))
    rw.step_control_period()
    before = rw.hinge_angles.numpy().copy()
    failed = np.zeros((rw.n_worlds, rw.n_modules), dtype=np.int32)
    failed[0, 3] = 1  # fl1 fails in world 0
    rw.failed.assign(failed)
    rw.step_control_period()
    rw.step_control_period()
    after = rw.hinge_angles.numpy()
    assert abs(after[0, 3] - before[0, 3]) < 0.05, "failed module moved"
    assert abs(after[1, 3] - before[1, 3]) > 2.5, "healthy twin in world 1 kept turning"
    rw.failed.zero_()


def test_validity_flags(worlds):
    rw = worlds["two_wheeler"]
    rw.reset()
    qd = rw.state_0.joint_qd.numpy()
    qd[0:3] = [20.0, 0.0, 0.0]  # world 0's root flies off at 20 m/s
    rw.state_0.joint_qd.assign(qd)
    rw.run_steps(20)
    assert rw.invalid.numpy()[0] == InvalidReason.TOO_FAST
    assert rw.invalid.numpy()[1] == InvalidReason.VALID
    # The invalid robot is frozen at its assembled pose, its neighbour untouched.
    assert np.abs(rw.body_qd.numpy()).max() < 0.1
    rw.reset()
    # A world flagged invalid with a NaN state: quarantined before the solver sees it.
    q = rw.state_0.joint_q.numpy()
    q[rw.layout.coords_per_world + 0] = np.nan  # world 1's root position
    rw.state_0.joint_q.assign(q)
    rw.invalid.assign(np.array([0, InvalidReason.NON_FINITE], dtype=np.int32))
    rw.run_steps(2)
    assert np.all(np.isfinite(rw.body_q.numpy())), "a NaN robot spoiled its neighbour"
    assert rw.invalid.numpy()[0] == InvalidReason.VALID
    rw.reset()
    # A NaN that nobody flagged yet is detected after the step.
    q = rw.state_0.joint_q.numpy()
    q[rw.layout.coords_per_world + 0] = np.nan
    rw.state_0.joint_q.assign(q)
    rw.run_steps(1)
    assert rw.invalid.numpy()[1] == InvalidReason.NON_FINITE
    rw.reset()
    rw.run_steps(3)
    assert np.all(rw.invalid.numpy() == InvalidReason.VALID), "reset() must recover from a NaN"
    assert np.all(np.isfinite(rw.body_q.numpy()))


def test_mujoco_warp_backend_agrees():
    """The GPU path (MuJoCo-Warp, one Newton world per robot) on the Warp CPU device."""
    cpu = _worlds("two_wheeler", 1, backend="mujoco_cpu")
    mjw = _worlds("two_wheeler", 2, backend="mujoco_warp")
    assert isinstance(mjw, MujocoWarpWorlds) and mjw.backend == "mujoco_warp" and mjw.captures
    assert isinstance(cpu, MujocoCWorlds) and cpu.backend == "mujoco_cpu" and not cpu.captures
    assert isinstance(_worlds("two_wheeler", 1, backend="auto"), MujocoBatchWorlds)  # auto on the CPU
    assert Backend.AUTO.on("cuda:0") is Backend.MUJOCO_WARP and Backend.AUTO.on("cpu") is Backend.MUJOCO_BATCH
    c_cpu = drive(cpu, GAITS["two_wheeler"], periods=1)
    c_mjw = drive(mjw, GAITS["two_wheeler"], periods=1)
    np.testing.assert_allclose(c_mjw[:, 0], c_cpu[:, 0], atol=2e-3)
    np.testing.assert_allclose(c_mjw[:, 1], c_mjw[:, 0], atol=1e-6)  # worlds identical


def test_the_trial_times_the_physics():
    spec = robot_from_dict({"name": "lone", "modules": [{"name": "m", "lattice": [0, 0, 0], "orientation": "+z/0"}]})
    trial = Trial.from_dict({"settle_s": 0.5, "control_period_s": 1.0, "decisions": 3, "duration_s": 2.25})
    rw = robot_worlds(analyse(spec), 1, SimConfig(substeps=200), trial, device="cpu")
    assert rw.dt == 0.005 and rw.steps == trial.steps(200)
    assert (rw.steps.settle, rw.steps.period, rw.steps.last, rw.steps.total) == (100, 200, 50, 550)


def test_sim_config_validation(tmp_path):
    assert Trial().steps(SimConfig().substeps).dt == pytest.approx(0.005)
    assert SimConfig.from_dict({"dt": 0.005}).substeps == 300
    with pytest.raises(ConfigError, match="unknown field"):
        SimConfig.from_dict({"dtt": 0.01})
    with pytest.raises(ConfigError, match="does not divide"):
        SimConfig.from_dict({"dt": 0.007})
    with pytest.raises(ConfigError, match="'cone' must be one of 'pyramidal', 'elliptic', got 'round'"):
        SimConfig.from_dict({"cone": "round"})
    with pytest.raises(ConfigError, match="'iterations' must be an integer"):
        SimConfig.from_dict({"iterations": 2.5})
    with pytest.raises(ConfigError, match=r"'tyre_width' must be in \(0, 0.05\], got 0.1"):
        SimConfig.from_dict({"tyre_width": 0.1})
    p = tmp_path / "sim.yaml"
    p.write_text("substeps: 75\nbackend: mujoco_warp\n")
    cfg = SimConfig.from_yaml(p)
    assert Trial().steps(cfg.substeps).dt == pytest.approx(0.02) and cfg.backend is Backend.MUJOCO_WARP
    p.write_text("backend: gpu\n")
    with pytest.raises(ConfigError, match=str(p)):
        SimConfig.from_yaml(p)
    assert SimConfig().replace(backend="mujoco_cpu").backend is Backend.MUJOCO_CPU
    assert SimConfig().to_dict()["backend"] == "auto" and type(SimConfig().to_dict()["backend"]) is str


def test_the_trial_timing_a_simulation_section_states_must_agree_with_the_trial():
    # Older configs and every champion record state it under the old field names.
    slow = Trial.lasting(6.0, control_period_s=2.0)
    stated = {"control_period": 2.0, "settle_time": 1.0, "dt": 0.01}
    assert SimConfig.from_dict(stated, trial=slow).substeps == 200
    assert SimConfig.from_dict({"dt": 0.01}, trial=slow).substeps == 200  # dt divides the trial's period
    assert SimConfig.from_dict(stated).substeps == 200  # no trial: the stated period
    with pytest.raises(ConfigError, match="'control_period' = 2 disagrees with the trial's control_period_s = 1.5"):
        SimConfig.from_dict(stated, source="simulation", trial=Trial())
    with pytest.raises(ConfigError, match="'settle_time' must be ≥ 0"):
        SimConfig.from_dict({"settle_time": -1})
    with pytest.raises(ConfigError, match="unknown field"):  # a SimConfig has no timing of its own
        SimConfig().replace(control_period=2.0)
    record = simulation_record(SimConfig(), Trial())
    assert list(record)[:3] == ["control_period", "substeps", "settle_time"]
    assert SimConfig.from_dict(record, trial=Trial()) == SimConfig()
