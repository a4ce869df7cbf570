"""What the cells sense (docs/model.md §6): the tilt sensors measured from the physics
state before every developmental cycle, on every backend, inside the captured trial."""

import numpy as np
import pytest
from handmade import rotate_where

from fgrn_warp.errors import ConfigError
from fgrn_warp.fgrn import genome as G
from fgrn_warp.robot.morphology import TILT_AXES, Sensing, analyse, load_robot, module_inputs
from fgrn_warp.sim.config import SimConfig
from fgrn_warp.sim.episode import Episode, EpisodeEvaluator
from fgrn_warp.sim.sensors import tilt_inputs, tilt_reference
from fgrn_warp.sim.trial import Trial

EVERY_STEP = Sensing("every_step", TILT_AXES)
SHORT = {"settle_s": 1.0, "control_period_s": 1.5, "decisions": 3, "duration_s": 4.5}


def test_the_sensors_section_and_its_defaults():
    assert Sensing.from_dict({"tilt": "initial"}) == Sensing("initial", ("z",))  # the crawler's one input
    assert Sensing.from_dict({"tilt": "every_step"}) == EVERY_STEP
    assert Sensing.from_dict({"tilt": "every_step", "tilt_axes": ["x", "z"]}).inputs == 11
    assert Sensing.from_dict(None, tilt_input=True) == Sensing.of_tilt_input(True) == Sensing("initial", ("z",))
    assert Sensing.from_dict({"tilt": False}) == Sensing()  # YAML's bare off
    for sensing in (Sensing(), Sensing("initial", ("z",)), EVERY_STEP, Sensing("initial", ("x", "y"))):
        assert Sensing.from_dict(sensing.to_dict()) == sensing
    assert Sensing("initial", ("z",)).to_dict() == {"tilt": "initial"}  # what every run folder says
    assert Sensing("initial", ("z",)).legacy and not EVERY_STEP.legacy
    with pytest.raises(ConfigError, match="'sensors.tilt_axes': 'up' is not an axis; name a subset of x, y, z"):
        Sensing.from_dict({"tilt": "every_step", "tilt_axes": ["up"]})


@pytest.mark.parametrize("robot", ["crawler", "crawler_both_arms_down", "snake7"])
def test_the_initial_tilt_is_the_gravity_direction_in_the_module_frame(robot):
    morph = analyse(load_robot(robot))
    tilt = module_inputs(morph, EVERY_STEP)[:, 9:]
    rots = [np.array(G) for G in _rotations(morph)]
    gravity = np.array([r.T @ [0.0, 0.0, -1.0] for r in rots])
    np.testing.assert_allclose(tilt, (1 + gravity) / 2, atol=1e-7)
    # The crawler's one initial input, (1 - a_z)/2, is the z component, bit for bit.
    assert module_inputs(morph, True)[:, 9].tobytes() == tilt[:, 2].tobytes()


def _rotations(morph):
    from fgrn_warp.robot.morphology import quat_to_matrix

    return [quat_to_matrix(q) for q in morph.quats]


@pytest.mark.parametrize("backend", ["mujoco_batch", "mujoco_cpu", "mujoco_warp", "newton_featherstone"])
def test_the_tilt_kernel_reads_the_bodies_on_every_backend(warp_cpu, backend):
    """At the assembled pose the kernel gives the assembly's values; after a period of
    driving, what the NumPy twin computes from the same body poses."""
    morph = analyse(load_robot("snake7"))
    episode = Episode(
        morph, 2, SimConfig.from_dict({"backend": backend}), Trial.from_dict(SHORT), "cpu", sensing=EVERY_STEP
    )
    worlds, frames = episode.worlds, episode._tilt
    tilt_inputs(frames, worlds.body_q, 2, 9, episode.inputs)
    assembled = module_inputs(morph, EVERY_STEP)[:, 9:]
    np.testing.assert_allclose(episode.inputs.numpy().reshape(2, 7, 12)[:, :, 9:], [assembled] * 2, atol=1e-6)
    worlds.set_commands(np.array([1, 0, 1, 0, 1, 0, 1]))
    worlds.step_control_period(100)
    tilt_inputs(frames, worlds.body_q, 2, 9, episode.inputs)
    got = episode.inputs.numpy().reshape(2, 7, 12)[:, :, 9:]
    body_q = worlds.body_q.numpy().reshape(2, worlds.bodies_per_world, 7)
    want = tilt_reference(body_q, frames.north_body.numpy(), frames.module_in_body.numpy(), frames.axes.numpy())
    np.testing.assert_allclose(got, want, atol=2e-6)
    assert np.abs(got - assembled).max() > 0.2  # the turning modules tilted


def test_every_step_tilt_changes_the_trial_and_runs_captured_as_eager(warp_cpu):
    """On MuJoCo-Warp the trial is captured graphs; the tilt kernel inside them gives what
    the eager trial (frames recorded, no graphs) gives, and the cells see it: a genome
    whose behaviour hangs on the tilt inputs turns differently from the initial tilt's."""
    rng = np.random.default_rng(5)
    genomes = [rotate_where(1)] + [G.random_genome(rng, 12) for _ in range(5)]
    sim = {"backend": "mujoco_warp"}
    every = EpisodeEvaluator("snake7", sim=sim, trial=SHORT, device="cpu", sensors={"tilt": "every_step"})
    captured = every.run(genomes)
    eager = every.run(genomes, frame_every=50)
    np.testing.assert_array_equal(captured.commands, eager.commands)
    np.testing.assert_array_equal(captured.velocity, eager.velocity)
    initial = EpisodeEvaluator(
        "snake7", sim=sim, trial=SHORT, device="cpu", sensors={"tilt": "initial", "tilt_axes": list(TILT_AXES)}
    )
    assert not np.array_equal(initial.run(genomes).outputs, captured.outputs)


def test_the_snakes_cells_hear_their_neighbours_in_the_trial(warp_cpu):
    """With `sensors.neighbours: output` and no tilt the cells' inputs do not depend on the
    physics: the trial's commands are the reference robot's (fgrn.reference.robot_ticks),
    a failed module's cell silent (it sends 0) and stopped."""
    from fgrn_warp.fgrn.reference import robot_ticks
    from fgrn_warp.robot.morphology import neighbour_table

    rng = np.random.default_rng(17)
    genomes = [G.random_genome(rng, 17) for _ in range(3)]
    talk = EpisodeEvaluator("snake7", trial=SHORT, device="cpu", sensors={"tilt": "off", "neighbours": "output"})
    assert talk.sensing.inputs == 17 and talk.sensing.to_dict() == {"tilt": "off", "neighbours": "output"}
    morph, failed = talk.morph, np.array([False, False, True, False, False, False, False])
    result = talk.run(genomes, failed=failed)
    static = module_inputs(morph, Sensing())
    for w, genome in enumerate(genomes):
        reference = robot_ticks(genome, static, neighbour_table(morph), SHORT["decisions"], silent=failed)
        commands = np.array([c for _, c in reference])
        commands[:, failed] = 0  # its cell has no influence
        np.testing.assert_array_equal(result.commands[w], commands)


def test_neighbours_on_a_robot_without_connections_is_refused(tmp_path):
    from fgrn_warp.config import EXPERIMENTS_DIR, ConfigError, load_config

    robot = tmp_path / "lone.yaml"
    robot.write_text("modules:\n  - {name: solo, lattice: [0, 0, 0], orientation: '+z/0'}\n")
    config = tmp_path / "lone_exp.yaml"
    config.write_text((EXPERIMENTS_DIR / "snake7.yaml").read_text().replace("robot: snake7 ", f"robot: {robot} "))
    load_config(config)  # fine without neighbours
    with pytest.raises(ConfigError, match="'sensors.neighbours' is 'output' but robot 'lone' has no connections"):
        load_config(config, ["sensors.neighbours=output"])


def _tilt_record(tmp_path, genome):
    import json

    path = tmp_path / "tilted.json"
    record = {"kind": "best-of-run", "robot": "snake7", "tilt_input": True, "sensors": {"tilt": "every_step"}}
    path.write_text(json.dumps(record | {"genome": genome.to_dict()}))
    return path


def test_evaluate_trace_records_what_the_cells_sensed(tmp_path, capsys, warp_cpu):
    from fgrn_warp.cli import main

    genome = rotate_where(0, +1)  # every module turns: the modules tilt
    trace = tmp_path / "t.npz"
    assert (
        main(
            ["evaluate", str(_tilt_record(tmp_path, genome)), "--robot", "snake7", "--seconds", "3"]
            + ["--trace", str(trace)]
        )
        == 0
    )
    capsys.readouterr()
    data = np.load(trace)
    assert data["inputs"].shape == (2, 7, 12)
    assert list(data["input_names"]) == ["const", *[f"conn{k}" for k in range(8)], "tilt_x", "tilt_y", "tilt_z"]
    morph = analyse(load_robot("snake7"))
    np.testing.assert_array_equal(data["inputs"][:, :, :9], [module_inputs(morph, False)] * 2)
    assert np.abs(data["inputs"][1, :, 9:] - data["inputs"][0, :, 9:]).max() > 1e-3  # measured every step
    assert ((data["inputs"][..., 9:] >= 0) & (data["inputs"][..., 9:] <= 1)).all()


def test_replay_fgrn_runs_the_reference_on_the_recorded_sensor_inputs(tmp_path, warp_cpu):
    from fgrn_warp.replay.fgrn_picture import trace_cell, write_fgrn_picture
    from fgrn_warp.replay.record import record, replay_source

    genome = G.random_genome(np.random.default_rng(4), 12)
    source = replay_source(_tilt_record(tmp_path, genome), seconds=4.5)
    assert source.sensors == {"tilt": "every_step"}
    replay = record(source, device="cpu", max_frames=20)
    assert replay.tick_inputs.shape == (3, 7, 12) and replay.input_names[-1] == "tilt_z"
    for m in range(7):  # the episode's cells saw these inputs: the reference given them agrees
        traced = trace_cell(genome, replay.tick_inputs[:, m], 3, options=source.options)
        np.testing.assert_array_equal(traced.command, replay.commands[:, m])
    assert write_fgrn_picture(replay, tmp_path / "fgrn.png").stat().st_size > 10_000
