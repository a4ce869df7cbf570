"""The coupled episode: FGRN ticks drive the servo of every module of every world."""

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import cuda_devices, tool
from handmade import rotate_where

from fgrn_warp.errors import ConfigError
from fgrn_warp.fgrn import genome as G
from fgrn_warp.fgrn.genome import save_genome
from fgrn_warp.fgrn.trace import trace_reference
from fgrn_warp.robot.morphology import module_inputs
from fgrn_warp.sim.episode import EpisodeEvaluator
from fgrn_warp.sim.trial import Trial

testing = tool("episode_hooks", "benchmarks")  # the benchmarks' hooks into an episode

SHORT = {"settle_s": 1.0, "control_period_s": 1.5, "decisions": 4, "duration_s": 6.0}
SHORT_LAST_STEPS = 300  # 6.0 - 3 x 1.5 = 1.5 s at 5 ms


@pytest.fixture(scope="module")
def crawler(warp_cpu):
    return EpisodeEvaluator("crawler", trial=SHORT, device="cpu", tilt_input=True)


@pytest.fixture(scope="module")
def quadruped(warp_cpu):
    return EpisodeEvaluator("quadruped", trial=SHORT, device="cpu")


def test_logged_commands_are_the_cells_own_ticks(crawler):
    rng = np.random.default_rng(3)
    genomes = [rotate_where(1), rotate_where(0, +1)] + [G.random_genome(rng, 10) for _ in range(4)]
    result = crawler.run(genomes)
    inputs = module_inputs(crawler.morph, True)
    for w, genome in enumerate(genomes):
        for m in range(crawler.morph.n_modules):
            ticks = trace_reference(genome, inputs[m], SHORT["decisions"])
            assert result.commands[w, :, m].tolist() == [t["command"] for t in ticks], (w, m)
            np.testing.assert_allclose(result.outputs[w, :, m], [t["output"] for t in ticks], atol=1e-9)


def test_one_module_gait_moves_only_that_module(crawler):
    # Connector 0 is mated only on fl2: input 1 reaches fl2 alone.
    result = crawler.run([rotate_where(1)])
    fl2 = crawler.morph.module_names.index("fl2")
    moving = np.abs(result.commands[0]).sum(axis=0)
    assert moving[fl2] == SHORT["decisions"] and moving.sum() == moving[fl2]
    turned = np.abs(result.hinge[0, -1] - result.hinge[0, 0])
    assert turned[fl2] > 3.0 and np.delete(turned, fl2).max() < 0.05


def test_rotating_crawler_moves_and_a_stopped_one_does_not(crawler):
    # Never binds (D > 1e9 never holds), under either setting of the behavioural gate.
    never = G.Genome([G.BEHAVIOURAL], [G.PRE_EVOLVED_WINDOWS[1]], [G.PRE_EVOLVED_WINDOWS[2]], [1e9], [300.0])
    result = crawler.run([rotate_where(0), never])  # every module rotates left / every module stops
    assert result.valid.all()
    assert (result.commands[0] == -1).all() and (result.commands[1] == 0).all()
    assert result.velocity[0] > 0.005
    assert result.velocity[1] < 1e-4
    com_path = np.linalg.norm(result.com[0, -1, :2] - result.com[0, 0, :2])
    assert result.velocity[0] == pytest.approx(com_path / SHORT["duration_s"], rel=1e-5)


def test_failed_module_holds_and_logs_no_command(warp_cpu):
    ev = EpisodeEvaluator("crawler", trial=SHORT, device="cpu", tilt_input=True, failed_modules=["fl2"])
    result = ev.run([rotate_where(1)])
    fl2 = ev.morph.module_names.index("fl2")
    assert (result.commands[0, :, fl2] == 0).all()
    assert np.abs(result.hinge[0, :, fl2] - result.hinge[0, 0, fl2]).max() < 0.05
    repaired = ev.run([rotate_where(1)], failed=np.zeros(ev.morph.n_modules, bool))
    assert (repaired.commands[0, :, fl2] == -1).all()


@pytest.mark.parametrize("backend", ["auto", "mujoco_warp"])
def test_same_velocity_run_after_run_at_any_world_index_and_batch_size(quadruped, backend):
    # The CPU's default backend (the MuJoCo C batch, one MjData per robot at the origin)
    # and MuJoCo-Warp (one world per robot at the origin, the stages replayed as Warp
    # CPU graphs): bit-identical run after run, whatever the world index, the batch size
    # and the genomes in the other worlds.
    if backend != "auto":
        quadruped = EpisodeEvaluator("quadruped", sim={"backend": backend}, trial=SHORT, device="cpu")
    rng = np.random.default_rng(11)
    genomes = [rotate_where(0), rotate_where(2, +1)] + [G.random_genome(rng) for _ in range(2)]
    first = quadruped.run(genomes)
    assert quadruped.episode(len(genomes)).captures == (backend == "mujoco_warp")
    assert first.velocity[:2].min() > 1e-4
    assert np.array_equal(quadruped.run(genomes).velocity, first.velocity)
    assert np.array_equal(quadruped.run(genomes[::-1]).velocity[::-1], first.velocity)
    assert quadruped.run(genomes[1:2]).velocity[0] == first.velocity[1]
    others = quadruped.run([rotate_where(1), genomes[2], rotate_where(3, +1), genomes[0], genomes[1]]).velocity
    assert others[1] == first.velocity[2] and others[3] == first.velocity[0] and others[4] == first.velocity[1]


def test_mujoco_c_backend_is_independent_of_the_batch(warp_cpu):
    # The opt-in MuJoCo C backend (all robots in one MuJoCo world at grid offsets):
    # bit-identical run after run, and a world's result depends neither on the batch
    # size nor on the other worlds' genomes (but on its index: see SimConfig.backend).
    ev = EpisodeEvaluator("two_wheeler", sim={"backend": "mujoco_cpu"}, trial=SHORT, device="cpu")
    genomes = [rotate_where(0), rotate_where(2, +1), rotate_where(1)]
    first = ev.run(genomes)
    # Some genomes leave the robot standing exactly still (0.0) since issue 14's contacts.
    assert not ev.episode(3).captures and first.velocity.max() > 0 and first.velocity.min() >= 0
    assert np.array_equal(ev.run(genomes).velocity, first.velocity)
    assert ev.run(genomes[:1]).velocity[0] == first.velocity[0]
    assert np.array_equal(ev.run(genomes[:2] + [rotate_where(3, +1)]).velocity[:2], first.velocity[:2])
    # A neighbour that drives (world 2, where one stood still) leaves worlds 0 and 1 as they were.
    driven = ev.run(genomes[:2] + [rotate_where(0)]).velocity
    assert first.velocity[2] < 1e-4 < 1e-3 < driven[2] and np.array_equal(driven[:2], first.velocity[:2])


def test_solver_iteration_limit_is_not_an_overflow(warp_cpu):
    # MuJoCo-Warp flags a solver that stops at its iteration limit in the same
    # bitmask as a dropped contact; only the capacity bits make a robot invalid.
    ev = EpisodeEvaluator(
        "crawler",
        sim={"backend": "mujoco_warp", "iterations": 1, "ls_iterations": 1},
        trial=SHORT,
        device="cpu",
        tilt_input=True,
    )
    result = ev.run([rotate_where(1)])
    import mujoco_warp

    overflow = int(ev.episode(1).worlds.overflow_bits()[0])
    assert overflow & int(mujoco_warp.OverflowType.ITERATIONS)  # the limit was hit
    assert result.valid.all() and result.velocity[0] > 0


def test_launched_robot_is_invalid_with_a_reason(warp_cpu):
    ev = EpisodeEvaluator("quadruped", sim={"max_com_height": 0.01}, trial=SHORT, device="cpu")
    result = ev.run([rotate_where(0)])
    assert not result.valid[0] and result.velocity[0] == 0.0
    assert "COM too high" in result.reasons[0]
    evaluation = ev.evaluate([rotate_where(0)])
    assert not evaluation.valid[0] and evaluation.reasons[0] == result.reasons[0]


def test_bad_settings_are_errors_before_any_simulation(warp_cpu):
    with pytest.raises(ConfigError, match="no module 'arm9'.*fl1"):
        EpisodeEvaluator("crawler", trial=SHORT, device="cpu", failed_modules=["arm9"])
    with pytest.raises(ConfigError, match="'control_period' = 2 disagrees with the trial's control_period_s"):
        EpisodeEvaluator("crawler", sim={"control_period": 2.0}, trial=SHORT, device="cpu")
    with pytest.raises(ConfigError, match=r"unknown field\(s\) \['trial.length'\]"):
        Trial.from_dict({"decisions": 3, "length": 4})
    with pytest.raises(ConfigError, match="'trial.decisions' is 3, but a 50 s trial .* set trial.decisions to 34"):
        Trial.from_dict({"decisions": 3, "duration_s": 50.0})
    with pytest.raises(ConfigError, match="'trial.control_period_s' must be > 0, got 0"):
        Trial.from_dict({"control_period_s": 0})


RUN = [sys.executable, "-m", "fgrn_warp"]


def _evaluate(path, *extra, check=True):
    command = [*RUN, "evaluate", str(path), "--robot", "crawler", "--device", "cpu", *extra]
    return subprocess.run(command, capture_output=True, text=True, check=check)


def test_evaluate_cli_json_and_table(tmp_path):
    path = tmp_path / "g.json"
    save_genome(rotate_where(1), path)
    out = _evaluate(path, "--seconds", "3", "--json", "--trace", str(tmp_path / "t.npz"))
    data = json.loads(out.stdout)
    assert set(data) == {"velocity", "valid", "commands", "fgrn", "backend"} and data["valid"]
    assert data["backend"] == "mujoco_batch"  # a bare genome: the CPU's default engine, named
    assert data["commands"]["fl2"] == [-1, -1] and data["commands"]["fa1"] == [0, 0]
    # The rules reach the episode: with CT = 1 the cell's output is -199 (u = -0.995), a stop at θ = 0.999.
    save_genome(rotate_where(1, ct=1.0), path)
    out = _evaluate(path, "--seconds", "3", "--json", "--set", "fgrn.command_threshold=0.999")
    stopped = json.loads(out.stdout)
    assert stopped["commands"]["fl2"] == [0, 0] and stopped["fgrn"]["command_threshold"] == 0.999
    trace = np.load(tmp_path / "t.npz")
    assert trace["commands"].shape == (2, 5) and trace["hinge"].shape == (3, 5)
    save_genome(rotate_where(1), path)
    out = _evaluate(path, "--seconds", "1.5")
    assert "fl2  L" in out.stdout and "velocity:" in out.stdout


@pytest.mark.parametrize(
    "genome, robot, extra, tilt",
    [
        ("crawler", "crawler", [], True),  # the champion's record says it
        ("two_wheeler", "crawler", [], False),  # the record, not the robot's name
        ("bare", "crawler", [], True),  # no record: the robot's packaged experiment (sensors.tilt: initial)
        ("bare", "two_wheeler", [], False),
        ("crawler", "crawler", ["--no-tilt"], False),
    ],
)
def test_evaluate_takes_the_tilt_input_from_the_record_else_the_robots_experiment(
    tmp_path, monkeypatch, genome, robot, extra, tilt
):
    from fgrn_warp.cli import main
    from fgrn_warp.sim import episode

    if genome == "bare":
        genome = tmp_path / "g.json"
        save_genome(rotate_where(1), genome)

    class Seen(Exception):
        pass

    def evaluator(robot, **settings):
        raise Seen(settings["tilt_input"])

    monkeypatch.setattr(episode, "EpisodeEvaluator", evaluator)
    with pytest.raises(Seen) as seen:
        main(["evaluate", str(genome), "--robot", robot, *extra])
    assert seen.value.args == (tilt,)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--robot", "crawler", "--failed", "arm9"], "no module 'arm9'"),
        (["--robot", "hexapod"], "hexapod"),
        (["--robot", "crawler", "--seconds", "0"], "--seconds"),
        (["--robot", "crawler", "--set", "fgrn.command_threshold=-1"], "'fgrn.command_threshold' must be in [0, 1)"),
    ],
)
def test_evaluate_cli_errors(tmp_path, extra, message):
    path = tmp_path / "g.json"
    save_genome(rotate_where(1), path)
    out = subprocess.run(RUN + ["evaluate", str(path), "--device", "cpu"] + extra, capture_output=True, text=True)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_recorded_frames_follow_the_same_trial(crawler):
    genome = rotate_where(1)
    plain = crawler.run([genome])
    recorded = crawler.run([genome], frame_every=30)
    assert recorded.velocity[0] == plain.velocity[0]
    frames = recorded.frames
    steps = crawler.episode(1).steps
    assert (steps.settle, steps.period, steps.last) == (200, 300, SHORT_LAST_STEPS)
    assert frames.body_q.shape[:2] == (1, 1 + -(-steps.total // 30)) and frames.body_q.shape[3] == 7
    assert frames.settle_frames == 1 + -(-steps.settle // 30)
    assert frames.hinge.shape == (1, frames.body_q.shape[1], crawler.morph.n_modules)
    np.testing.assert_allclose(frames.com[0, -1], recorded.com[0, -1], atol=1e-6)
    assert frames.dt == pytest.approx(30 * steps.dt)


def test_fgrn_off_replays_the_logged_commands(crawler):
    # The benchmark's "FGRN off" mode: same commands, same physics, no ticks.
    genomes = [rotate_where(1), rotate_where(0, +1)]
    coupled = crawler.run(genomes)
    episode = crawler.episode(2)
    with testing.fgrn_off(episode):
        replayed = crawler.run(genomes)
        testing.fgrn_tick(episode)  # the cells of the batch still tick on their own
    assert np.array_equal(replayed.commands, coupled.commands)
    assert np.array_equal(replayed.velocity, coupled.velocity)
    assert np.array_equal(crawler.run(genomes).velocity, coupled.velocity)  # and the FGRN is back


@pytest.mark.parametrize("device", cuda_devices())
def test_cuda_graphs_replay_new_genomes_with_the_same_commands(device):
    # MuJoCo-Warp with the trial's stages captured as CUDA graphs, replayed for new
    # genomes. The FGRN side is deterministic on CUDA: every module's commands are the
    # same run after run, at any world index, and the CPU's. The physics is not bit for
    # bit run to run on CUDA (MuJoCo-Warp 3.17 fills its contacts through atomic
    # counters, and its deterministic contact and constraint orderings are stubs), so
    # the velocities are checked for validity and motion only (docs/champions.md gives
    # the spread this leaves).
    ev = EpisodeEvaluator("quadruped", trial=SHORT, device=device)
    rng = np.random.default_rng(5)
    genomes = [rotate_where(0), rotate_where(2, +1), rotate_where(1)] + [G.random_genome(rng) for _ in range(3)]
    first = ev.run(genomes)
    assert ev.episode(len(genomes)).captures
    runs = [first, ev.run(genomes), ev.run(genomes[::-1]), ev.run(genomes[:1])]
    orders = [slice(None), slice(None), slice(None, None, -1), slice(0, 1)]
    for run, order in zip(runs, orders):
        n = len(run.commands)
        assert run.valid.all()
        assert np.array_equal(run.commands[order], first.commands[:n])
        still = ~first.commands[:n].any(axis=(1, 2))
        assert (run.velocity[order][still] < 1e-6).all() and (run.velocity[order][~still] > 1e-5).all()
    assert (~first.commands.any(axis=(1, 2))).sum() < len(genomes) - 1  # most genomes move
    cpu = EpisodeEvaluator("quadruped", trial=SHORT, device="cpu").run(genomes)
    assert np.array_equal(cpu.commands, first.commands)
