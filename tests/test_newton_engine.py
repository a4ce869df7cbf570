"""The second physics engine (docs/fidelity.md): Newton's own solvers behind the same
`RobotWorlds` interface, servo and trial as the MuJoCo backends.

Short CPU runs on `newton_featherstone` (the engine docs/fidelity.md measures); XPBD (maximal
coordinates) gets one run.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import cuda_devices
from driving import drive

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot.morphology import analyse, load_robot
from fgrn_warp.robot.newton_model import build_model, tyre_mu
from fgrn_warp.sim.backends import WORLDS, robot_worlds
from fgrn_warp.sim.config import Backend, SimConfig, simulation_record
from fgrn_warp.sim.newton_solvers import FeatherstoneWorlds
from fgrn_warp.sim.trial import Trial

warnings.filterwarnings("ignore", module="newton")

ROLLING_LIMIT = 1.05 * 0.055 * 1.047  # m/s, docs/atron.md §5
FEATHERSTONE = SimConfig(backend="newton_featherstone")


def test_every_backend_has_its_worlds():
    assert set(WORLDS) == {b.resolved for b in Backend}
    assert WORLDS[Backend.NEWTON_FEATHERSTONE] is FeatherstoneWorlds


def test_featherstone_two_wheeler_drives_near_the_rolling_limit():
    rw = robot_worlds(analyse(load_robot("two_wheeler")), 1, FEATHERSTONE, device="cpu")
    assert rw.backend is Backend.NEWTON_FEATHERSTONE and rw.captures
    periods = 3
    com = drive(rw, [0, -1, 1], periods)
    v = np.linalg.norm(com[-1, 0] - com[0, 0]) / (periods * rw.trial.control_period_s)
    assert rw.invalid.numpy()[0] == 0
    # The full 30 s drive makes 0.93 of the limit (docs/fidelity.md); these 4.5 s start from rest.
    assert 0.85 * ROLLING_LIMIT < v < 1.01 * ROLLING_LIMIT


def test_featherstone_servo_turns_a_module_by_its_commands():
    # The servo and the trial are the MuJoCo backends': a command turns the hinge 90 deg
    # in one control period, and a stop holds it.
    rw = robot_worlds(analyse(load_robot("crawler")), 1, FEATHERSTONE, device="cpu")
    rw.reset()
    rw.settle()
    before = rw.hinge_angles.numpy()[0].copy()
    rw.set_commands([0, 1, -1, 0, 0])
    rw.step_control_period()
    rw.set_commands([0, 0, 0, 0, 0])
    rw.step_control_period()
    turned = np.degrees(rw.hinge_angles.numpy()[0] - before)
    np.testing.assert_allclose(turned[1:3], [-90.0, 90.0], atol=3.0)
    np.testing.assert_allclose(turned[[0, 3, 4]], 0.0, atol=3.0)


def test_featherstone_world_results_do_not_depend_on_the_batch():
    # One Newton world per robot, all at the origin: a robot's trajectory is its own,
    # bit for bit, whatever its slot and the batch size.
    morph = analyse(load_robot("crawler"))
    alone = drive(robot_worlds(morph, 1, FEATHERSTONE, device="cpu"), [1, 1, -1, 1, -1], 2)
    commands = np.array([[0, 0, 0, 1, -1], [1, 1, -1, 1, -1], [1, 0, 0, 0, 0]])
    batch = drive(robot_worlds(morph, 3, FEATHERSTONE, device="cpu"), commands, 2)
    np.testing.assert_array_equal(batch[:, 1], alone[:, 0])


@pytest.mark.parametrize(
    "backend, changes",
    [
        ("newton_featherstone", {}),
        ("newton_xpbd", {}),
        # The mass matrix's host-side step counter is baked into the graph at capture.
        ("newton_featherstone", {"mass_matrix_every": 5, "collide_every": 5}),
        ("newton_featherstone", {"mass_matrix_every": 5, "tile_gemm": True}),  # the crawler experiment's
    ],
)
def test_a_captured_period_replays_the_launched_one_bit_for_bit(backend, changes):
    # The episode captures each trial stage once and replays it (`captures`).
    import warp as wp

    rw = robot_worlds(analyse(load_robot("crawler")), 1, SimConfig(backend=backend, **changes), device="cpu")
    launched = drive(rw, [1, 1, -1, 1, -1], 2)
    with wp.ScopedCapture(device=rw.device) as capture:
        rw.step_control_period()
    replayed = drive(rw, [1, 1, -1, 1, -1], 0)  # reset, settle, commands set
    for _ in range(2):
        wp.capture_launch(capture.graph)
    np.testing.assert_array_equal(rw.com().numpy()[:, :2], launched[-1])
    np.testing.assert_array_equal(replayed[0], launched[0])


def test_featherstone_failed_module_holds_its_angle():
    rw = robot_worlds(analyse(load_robot("crawler")), 1, FEATHERSTONE, device="cpu")
    rw.set_failed([0, 1, 0, 0, 0])
    rw.reset()
    rw.settle()
    before = rw.hinge_angles.numpy()[0].copy()
    rw.set_commands([1, 1, -1, 1, -1])
    rw.step_control_period()
    turned = np.degrees(rw.hinge_angles.numpy()[0] - before)
    assert abs(turned[1]) < 3.0
    assert abs(turned[2]) > 80.0


def test_xpbd_steps_the_same_robots():
    # Maximal coordinates: joint angles come from the bodies (inverse kinematics) after every solver step.
    rw = robot_worlds(analyse(load_robot("crawler")), 1, SimConfig(backend="newton_xpbd"), device="cpu")
    rw.reset()
    rw.settle()
    before = rw.hinge_angles.numpy()[0].copy()
    rw.set_commands([0, 1, 0, 0, 0])
    rw.step_control_period()
    assert rw.invalid.numpy()[0] == 0
    assert np.degrees(before[1] - rw.hinge_angles.numpy()[0][1]) == pytest.approx(90.0, abs=5.0)


def test_the_episode_runs_fgrn_cells_on_the_newton_engine():
    from fgrn_warp.fgrn.genome import random_genome
    from fgrn_warp.sim.episode import EpisodeEvaluator

    trial = Trial.lasting(3.0).to_dict()
    rng = np.random.default_rng(3)
    genomes = [random_genome(rng, n_environmental=9) for _ in range(2)]
    evaluator = EpisodeEvaluator("two_wheeler", sim={"backend": "newton_featherstone"}, trial=trial, device="cpu")
    result = evaluator.run(genomes)
    assert result.velocity.shape == (2,) and np.all(np.isfinite(result.velocity))
    again = evaluator.run(genomes[::-1])  # another slot, the same robot
    np.testing.assert_array_equal(again.velocity, result.velocity[::-1])


def test_engine_settings_belong_to_their_engine():
    # Another engine's setting at its default is accepted (a config written for either
    # engine reads on both); changed, it is an error naming the field and the settings.
    SimConfig.from_dict({"backend": "newton_featherstone", "cone": "elliptic"}, source="x.yaml")
    with pytest.raises(ConfigError, match=r"x.yaml: field 'cone' is a MuJoCo setting.*contact_ke"):
        SimConfig.from_dict({"backend": "newton_featherstone", "cone": "pyramidal"}, source="x.yaml")
    with pytest.raises(ConfigError, match=r"x.yaml: field 'contact_ke' is a Newton setting.*impratio"):
        SimConfig.from_dict({"contact_ke": 1.0e3}, source="x.yaml")
    with pytest.raises(ConfigError, match=r"field 'backend' must be one of .*newton_featherstone"):
        SimConfig.from_dict({"backend": "ode"}, source="x.yaml")
    # A MuJoCo config's record (the champions' hash) holds no Newton setting, and back.
    record = simulation_record(SimConfig(), Trial())
    assert "contact_ke" not in record and "cone" in record
    newton = FEATHERSTONE.to_dict()
    assert "cone" not in newton and newton["contact_ke"] == FEATHERSTONE.contact_ke


def test_featherstone_mass_matrix_and_contacts_once_per_physics_step():
    # docs/fidelity.md, "Cost": 5x cheaper, the same gait to within a few per cent.
    morph = analyse(load_robot("crawler_both_arms_down"))
    fast = FEATHERSTONE.replace(mass_matrix_every=5, collide_every=5)
    commands = [0, 0, 0, 1, 1]  # both arms the same way: propels this crawler
    com = {cfg: drive(robot_worlds(morph, 1, cfg, device="cpu"), commands, 3) for cfg in (FEATHERSTONE, fast)}
    d = {cfg: np.linalg.norm(c[-1, 0] - c[0, 0]) for cfg, c in com.items()}
    assert d[fast] != d[FEATHERSTONE]
    assert d[fast] == pytest.approx(d[FEATHERSTONE], rel=0.05)
    with pytest.raises(ConfigError, match=r"x.yaml: field 'collide_every' = 2 must divide solver_substeps = 5"):
        SimConfig.from_dict({"backend": "newton_featherstone", "collide_every": 2}, source="x.yaml")


def test_newton_contacts_give_every_pair_mujocos_friction():
    # Newton's own solvers average the two shapes' friction where MuJoCo takes the larger.
    cfg = FEATHERSTONE
    tyre, shell = tyre_mu(cfg.robot_model()), cfg.friction
    floor = min(cfg.friction, cfg.tyre_friction)
    assert (tyre + floor) / 2 == pytest.approx(cfg.tyre_friction)
    assert (tyre + shell) / 2 == pytest.approx(max(cfg.tyre_friction, cfg.friction))
    model, _ = build_model(analyse(load_robot("two_wheeler")), 1, cfg.robot_model(), device="cpu")
    ke = model.shape_material_ke.numpy()
    assert np.all(ke == pytest.approx(cfg.contact_ke))
    mujoco_model, _ = build_model(analyse(load_robot("two_wheeler")), 1, SimConfig().robot_model(), device="cpu")
    assert not np.any(mujoco_model.shape_material_ke.numpy() == pytest.approx(cfg.contact_ke))


def test_the_robot_model_takes_its_settings_from_the_simulation_config():
    # robot/ never imports sim/: SimConfig hands the Newton model its settings as a robot-side dataclass.
    mujoco, newton = SimConfig(tyre_width=0.008, servo_kp=25.0).robot_model(), FEATHERSTONE.robot_model()
    assert (mujoco.tyre_width, mujoco.servo_kp, mujoco.penalty, mujoco.mean_friction) == (0.008, 25.0, None, False)
    assert newton.mean_friction and newton.penalty.ke == FEATHERSTONE.contact_ke


def test_featherstone_contacts_on_the_cpu_need_no_sort(monkeypatch):
    # A CPU launch runs its threads in order, so the contacts come in one order and Newton's
    # contact sort (`deterministic`, 10 % of a CPU step) is off there; sorted, every bit is the same.
    import newton

    morph = analyse(load_robot("crawler_both_arms_down"))
    commands = np.array([[0, 1, -1, 1, 1], [1, 0, 0, -1, 1]])
    unsorted = robot_worlds(morph, 2, FEATHERSTONE, device="cpu")
    assert unsorted.collision.deterministic is False
    # `deterministic` asks a GPU for what a CPU does anyway: on the CPU it sorts nothing.
    assert (
        robot_worlds(morph, 1, FEATHERSTONE.replace(deterministic=True), device="cpu").collision.deterministic is False
    )
    original = newton.CollisionPipeline.__init__
    monkeypatch.setattr(
        newton.CollisionPipeline,
        "__init__",
        lambda self, model, **kw: original(self, model, **kw | {"deterministic": True}),
    )
    sorted_ = robot_worlds(morph, 2, FEATHERSTONE, device="cpu")
    assert sorted_.collision.deterministic is True
    a, b = drive(unsorted, commands, 2), drive(sorted_, commands, 2)
    assert np.linalg.norm(a[-1] - a[0], axis=1).min() > 0.005  # they moved, and touched the floor doing it
    np.testing.assert_array_equal(a, b)


def test_featherstone_mass_matrix_by_the_tile_api():
    # `tile_gemm` (Newton's use_tile_gemm): another summation order, the same gait to its
    # last digits (docs/fidelity.md, "Cost"); a Featherstone setting only.
    morph = analyse(load_robot("crawler_both_arms_down"))
    base = FEATHERSTONE.replace(mass_matrix_every=5)
    tile = base.replace(tile_gemm=True)
    worlds = {cfg: robot_worlds(morph, 1, cfg, device="cpu") for cfg in (base, tile)}
    assert worlds[tile].solver.use_tile_gemm and not worlds[base].solver.use_tile_gemm
    com = {cfg: drive(rw, [0, 0, 0, 1, 1], 3) for cfg, rw in worlds.items()}
    d = {cfg: np.linalg.norm(c[-1, 0] - c[0, 0]) for cfg, c in com.items()}
    assert d[base] > 0.01 and d[tile] == pytest.approx(d[base], rel=1e-3)
    for backend, field in (
        ("newton_xpbd", "tile_gemm"),
        ("newton_xpbd", "mass_matrix_every"),
        ("newton_featherstone", "xpbd_iterations"),
    ):
        value = {"tile_gemm": True, "mass_matrix_every": 5, "xpbd_iterations": 8}[field]
        with pytest.raises(
            ConfigError, match=rf"x.yaml: field '{field}' is a setting of backend 'newton_\w+' only, which '{backend}'"
        ):
            SimConfig.from_dict({"backend": backend, field: value}, source="x.yaml")
    with pytest.raises(ConfigError, match=r"x.yaml: field 'tile_gemm' must be true or false"):
        SimConfig.from_dict({"backend": "newton_featherstone", "tile_gemm": 1}, source="x.yaml")


@pytest.mark.parametrize("device", cuda_devices())
def test_featherstone_on_a_gpu_repeats_bit_for_bit_when_deterministic(device):
    # Contacts sorted and atomic sums ordered (SimConfig.deterministic): two builds of the
    # same worlds step to the same bits on one card.
    morph = analyse(load_robot("crawler_both_arms_down"))
    cfg = FEATHERSTONE.replace(mass_matrix_every=5, tile_gemm=True, deterministic=True)
    commands = np.array([[0, 1, -1, 1, 1], [1, 0, 0, -1, 1], [0, 0, 0, 1, 1]])
    runs = []
    for _ in range(2):
        rw = robot_worlds(morph, 3, cfg, device=device)
        assert rw.collision.deterministic is True
        runs.append(drive(rw, commands, 2))
    assert np.linalg.norm(runs[0][-1] - runs[0][0], axis=1).min() > 0.005
    np.testing.assert_array_equal(runs[0], runs[1])
