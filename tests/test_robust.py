"""Robust evaluation (fgrn_warp.robust, docs/experiments.md "Robust evaluation"): K
perturbed trials a genome, their mean its fitness; off by default (the paper's trial)."""

import json
from dataclasses import replace

import numpy as np
import pytest
from evolving import physics, run_to_end

from fgrn_warp.champions.making import make_champion
from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.evolution import resume_evolution
from fgrn_warp.fgrn.genome import Genome, random_genome
from fgrn_warp.reevaluation import evaluate_bests, reevaluate
from fgrn_warp.robust import ROBUST_KEY, RobustSettings, environments, trial_simulations
from fgrn_warp.sim.episode import EpisodeEvaluator
from fgrn_warp.sim.robust import RobustEvaluator

TINY = {
    "runs": 1,
    "seed": 1,
    "device": "cpu",
    "ga.population": 4,
    "ga.children": 2,
    "ga.generations": 3,
    "evaluation.workers": 1,
}


def tiny(**values):
    return with_trial_seconds(load_experiment("two_wheeler", values={**TINY, **values}), 3.0)


def genomes(n, seed=5):
    rng = np.random.default_rng(seed)
    return [random_genome(rng, 9) for _ in range(n)]


def robust_spec(config, settings, seed=1):
    spec = EvaluatorSpec.of_config(config, device="cpu")
    sims = tuple(
        {**config.simulation, **env.simulation(EpisodeEvaluator.from_spec(spec).sim)}
        for env in environments(settings, seed)
    )
    return replace(spec, trial_simulations=sims)


def test_off_by_default_and_config_yaml_unchanged():
    config = tiny()
    assert not config.robust.on
    assert "robust" not in config.to_dict()
    assert EvaluatorSpec.of_config(config).trial_simulations == ()
    on = tiny(**{"robust.trials": 3})
    assert on.to_dict()["robust"] == {"trials": 3, "yaw_deg": 10.0, "friction": 0.1, "servo_gains": 0.1}
    assert len(EvaluatorSpec.of_config(on).trial_simulations) == 3


def test_one_trial_without_perturbation_is_the_plain_evaluator_bit_for_bit(warp_cpu):
    config = tiny()
    spec = robust_spec(config, RobustSettings(trials=1, yaw_deg=0.0, friction=0.0, servo_gains=0.0))
    batch = genomes(3)
    plain = EpisodeEvaluator.from_spec(EvaluatorSpec.of_config(config, device="cpu")).evaluate(batch)
    robust = RobustEvaluator(spec).evaluate(batch)
    assert robust.velocity.tobytes() == plain.velocity.tobytes()
    assert list(robust.valid) == list(plain.valid)


def test_the_environments_are_a_pure_function_of_the_seed():
    settings = RobustSettings(trials=4)
    assert environments(settings, 1) == environments(settings, 1)
    assert environments(settings, 1) != environments(settings, 2)
    assert len({env.yaw_deg for env in environments(settings, 1)}) == 4
    for env in environments(settings, 7):
        assert abs(env.yaw_deg) <= 10.0
        for factor in (env.friction, env.tyre_friction, env.servo_kp, env.servo_kd):
            assert 0.9 <= factor <= 1.1
    # No run's seed sequence, SeedSequence(seed, spawn_key=(i,)), is a robust trial's.
    assert ROBUST_KEY > 10**6


def test_the_factors_reach_the_engine_settings(warp_cpu):
    config = tiny(**{"robust.trials": 2, "robust.friction": 0.5, "robust.servo_gains": 0.5})
    evaluator = make_evaluator(config)
    assert isinstance(evaluator, RobustEvaluator)
    plain = EpisodeEvaluator.from_spec(EvaluatorSpec.of_config(tiny(), device="cpu"))
    for e, env in zip(evaluator.evaluators, environments(config.robust, config.seed)):
        assert e.sim.friction == plain.sim.friction * env.friction
        assert e.sim.tyre_friction == plain.sim.tyre_friction * env.tyre_friction
        assert e.sim.servo_kp == plain.sim.servo_kp * env.servo_kp
        assert e.sim.servo_kd == plain.sim.servo_kd * env.servo_kd
        assert e.sim.initial_yaw_deg == env.yaw_deg
        model = e.sim.robot_model()
        assert (model.friction, model.servo_kp, model.yaw_deg) == (e.sim.friction, e.sim.servo_kp, env.yaw_deg)
    # The engine's own model: the hinge's position gain of the first trial's worlds.
    worlds = evaluator.evaluators[0].episode(1).worlds
    gains = worlds.model.joint_target_ke.numpy()
    assert np.isclose(gains[gains > 0], evaluator.evaluators[0].sim.servo_kp).all()


def test_robust_fitness_is_the_mean_of_the_trials_one_by_one_and_batch_independent(warp_cpu):
    config = tiny(**{"robust.trials": 3})
    spec = EvaluatorSpec.of_config(config, device="cpu")
    batch = genomes(3)
    robust = RobustEvaluator(spec).evaluate(batch)
    singles = [
        EpisodeEvaluator.from_spec(replace(spec, sim=sim, trial_simulations=())).evaluate(batch).velocity
        for sim in trial_simulations(config.robust, config.seed, config.simulation, config.trial)
    ]
    expected = np.stack(singles).mean(axis=0)
    assert robust.velocity.tobytes() == np.where(robust.valid, expected, 0.0).tobytes()
    alone = RobustEvaluator(spec).evaluate(batch[1:2])
    assert alone.velocity[0] == robust.velocity[1]


def test_yaw_turns_the_initial_pose_and_the_heading(warp_cpu):
    config = tiny()
    spec = EvaluatorSpec.of_config(config, device="cpu")
    poses, paths = [], []
    genome = genomes(1, seed=8)  # a two-wheeler that drives 9 cm in 3 s
    for yaw in (0.0, 90.0):
        evaluator = EpisodeEvaluator.from_spec(replace(spec, sim={**spec.sim, "initial_yaw_deg": yaw}))
        worlds = evaluator.episode(1).worlds
        worlds.reset()
        poses.append(worlds.body_q.numpy().reshape(-1, 7).copy())
        result = evaluator.run(genome)
        paths.append(result.com[0, -1, :2] - result.com[0, 0, :2])
    zero, turned = poses
    assert not np.allclose(zero[:, :3], turned[:, :3])
    np.testing.assert_allclose(turned[0, 3:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-6)
    centre = zero[:, :2].mean(axis=0)
    quarter = np.array([[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_allclose((zero[:, :2] - centre) @ quarter.T + centre, turned[:, :2], atol=1e-6)
    np.testing.assert_allclose(zero[:, 2], turned[:, 2], atol=1e-6)
    # The path turns with the robot, so the distance, the velocity, does not change.
    assert np.linalg.norm(paths[0]) > 0.05
    np.testing.assert_allclose(quarter @ paths[0], paths[1], atol=1e-4)


def test_worker_processes_build_the_same_perturbed_trials(warp_cpu):
    config = tiny(**{"robust.trials": 2})
    batch = genomes(4)
    local = make_evaluator(config, workers=1).evaluate(batch)
    pool = make_evaluator(config, workers=2)
    try:
        assert pool.evaluate(batch).velocity.tobytes() == local.velocity.tobytes()
    finally:
        pool.close()


@pytest.mark.parametrize(
    "item, field, allowed",
    [
        ("robust.trials=0", "robust.trials", "[1, 1000]"),
        ("robust.friction=-0.1", "robust.friction", "[0, 1)"),
        ("robust.friction=1", "robust.friction", "[0, 1)"),
        ("robust.servo_gains=1.5", "robust.servo_gains", "[0, 1)"),
        ("robust.servo_gains=-1", "robust.servo_gains", "[0, 1)"),
        ("robust.yaw_deg=181", "robust.yaw_deg", "[0, 180]"),
        ("robust.yaw_deg=-5", "robust.yaw_deg", "[0, 180]"),
    ],
)
def test_a_bad_robust_setting_is_one_error_line_and_writes_nothing(tmp_path, capsys, item, field, allowed):
    out = tmp_path / "runs"
    code = main(["evolve", "two_wheeler", "--set", item, "--out", str(out), "--device", "cpu", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error:")
    assert f"'{field}'" in err[0] and allowed in err[0]
    assert not out.exists() or not any(out.iterdir())


def test_a_robust_evolution_resumes_exactly_and_its_records_say_so(tmp_path, warp_cpu):
    config = tiny(**{"robust.trials": 2})
    whole = run_to_end(physics(config, tmp_path / "whole"))
    stopped = run_to_end(physics(config, tmp_path / "cut"), stop_after=1)
    resumed = run_to_end(resume_evolution(stopped.folder, make_evaluator))

    def rows(evolution):
        return [{k: v for k, v in r.items() if k != "evaluations_per_s"} for r in evolution.history]

    assert rows(resumed) == rows(whole)
    best = json.loads((whole.folder / "run-00" / "best.json").read_text())
    assert best == json.loads((resumed.folder / "run-00" / "best.json").read_text())
    assert best["robust"] == {"trials": 2, "yaw_deg": 10.0, "friction": 0.1, "servo_gains": 0.1, "seed": 1}
    assert "robust:" in (whole.folder / "config.yaml").read_text()
    # reevaluate measures the bests on the same trials; a champion, one unperturbed trial, says so.
    assert reevaluate(whole.folder).runs[0]["velocity"] == best["velocity"]
    # The transfer table's single trial: the best on the paper's one unperturbed trial.
    plain = make_evaluator(tiny()).evaluate([Genome.from_dict(best["genome"])])
    assert evaluate_bests(whole.folder, single_trial=True).runs[0]["velocity"] == plain.velocity[0]
    assert plain.velocity[0] != best["velocity"]
    logs = []
    make_champion([whole.folder], log=logs.append)
    assert any("mean of 2 perturbed trials" in line and "one unperturbed trial" in line for line in logs)


def test_a_turned_robot_senses_the_same_tilt(warp_cpu):
    # Gravity is vertical: a robot turned about the vertical feels what it feels unturned,
    # at every step of the trial, so its tilt sensors' frames turn with it.
    trial = {"settle_s": 0.5, "control_period_s": 1.5, "decisions": 2, "duration_s": 3.0}
    genome = genomes(1, seed=8)
    inputs = []
    for yaw in (0.0, 90.0):
        evaluator = EpisodeEvaluator(
            "snake7", sim={"initial_yaw_deg": yaw}, trial=trial, device="cpu", sensors={"tilt": "every_step"}
        )
        inputs.append(evaluator.run(genome).inputs[0])
    np.testing.assert_allclose(inputs[1], inputs[0], atol=2e-3)


def test_the_initial_yaw_is_left_out_of_records_at_zero():
    from fgrn_warp.sim.config import SimConfig, simulation_record
    from fgrn_warp.sim.trial import Trial

    assert "initial_yaw_deg" not in simulation_record(SimConfig(), Trial())
    turned = SimConfig(initial_yaw_deg=-30.0)
    assert turned.to_dict()["initial_yaw_deg"] == -30.0
    assert SimConfig.from_dict(simulation_record(turned, Trial()), trial=Trial()) == turned
    with pytest.raises(Exception, match=r"'initial_yaw_deg' must be in \[-180, 180\]"):
        SimConfig.from_dict({"initial_yaw_deg": 200})
