"""Velocity regression: each robot's champion (assets/champions/<robot>.json) walks as
fast on the CPU today as when its file was made, within a tolerance measured from the
champion's own world-index spread and its spread on another CPU model (docs/champions.md); and three deliberate bugs of
the kind this must catch (slower servo, swapped command sign, broken FGRN merge rule)
each make the comparison fail."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import regression_faults as faults
import yaml

from fgrn_warp import champions as C
from fgrn_warp.champions import making
from fgrn_warp.errors import ConfigError
from fgrn_warp.sim.episode import Trial

FAULT_ROBOT = "two_wheeler"  # the cheapest trial; the servo faults below move it by >= 4x the tolerance
# A broken merge changes a trial only where two proteins tie; of the genomes at hand only
# the first-rules two-wheeler champion (0.01225 m/s, replaced by the θ = 0 one) has ties.
MERGE_PROBE = Path(__file__).parent / "data" / "merge_probe_two_wheeler.json"
# Swapping every command's sign: the crawler's champion then heads 90° away and loses
# 22 % (the quadruped's, under the contact model of issue 14, walks within 1.2° of its
# own heading at the same speed: too close to the tolerance to be a fair test).
SIGN_ROBOT = "crawler"


@pytest.fixture(scope="module")
def evaluators(warp_cpu):
    """One CPU evaluator per champion, shared by the regression and the fault tests."""
    cache = {}

    def get(record):
        if record.robot not in cache:
            cache[record.robot] = C.record_evaluator(record)
        return cache[record.robot]

    return get


def champion(robot: str) -> C.ChampionRecord:
    record = C.load_champion(C.champion_path(robot))  # a missing file fails here (never a skip)
    assert record.robot == robot
    return record


@pytest.mark.parametrize("robot", C.ROBOTS)
def test_champion_velocity_is_unchanged(robot, evaluators):
    record = champion(robot)
    C.check_simulation(record, source=str(C.champion_path(robot)))  # raises: "the simulation changed"
    assert record.trial == Trial(), "the regression runs the paper's full 50 s trial"
    measured = C.measure_champion(record, evaluators(record))[0]
    check = C.compare_velocity(record, measured, C.VELOCITY_FLOORS[robot])
    print(check)
    assert check.ok, str(check)


def _assert_caught(record, measured, fault: str):
    check = C.compare_velocity(record, measured, C.VELOCITY_FLOORS[record.robot])
    print(f"{fault}: {check}")
    assert not check.ok, f"{fault} was not caught: {check}"


def test_a_servo_ten_percent_slower_is_caught(tmp_path, evaluators):
    record = champion(FAULT_ROBOT)
    slow = C.record_evaluator(record, robot=str(faults.slower_servo_robot(FAULT_ROBOT, tmp_path, 0.9)))
    _assert_caught(record, C.measure_champion(record, slow)[0], "servo speed x 0.9")


# The hooked faults need an evaluator built after the hook: the trial's stages are
# captured as graphs on first use, and a graph replays the kernels it captured.


def test_swapped_command_sign_is_caught(monkeypatch, warp_cpu):
    record = champion(SIGN_ROBOT)
    faults.sign_swapped_apply_commands(monkeypatch)
    _assert_caught(record, C.measure_champion(record, C.record_evaluator(record))[0], "every command's sign swapped")


def test_broken_merge_rule_is_caught(monkeypatch, warp_cpu):
    # The probe is slower than the two-wheeler's floor: it is compared by its own
    # tolerances alone, so that what catches the fault is the change, not the floor.
    record = C.load_champion(MERGE_PROBE)
    unbroken = C.compare_velocity(record, C.measure_champion(record)[0])
    assert unbroken.ok, f"unbroken, it must reproduce: {unbroken}"
    faults.broken_merge_rule(monkeypatch)
    broken = C.compare_velocity(record, C.measure_champion(record, C.record_evaluator(record))[0])
    print(f"merge ties to the later protein: {broken}")
    assert not broken.ok, f"merge ties to the later protein was not caught: {broken}"


# ---- the champion file and command (no physics) ------------------------------------------


def test_simulation_change_is_reported():
    record = champion(FAULT_ROBOT)
    # A champion made before SimConfig had servo_kd: today's config has a field it lacks.
    older = {k: v for k, v in record.simulation.items() if k != "servo_kd"}
    with pytest.raises(ConfigError, match=r"simulation changed \(SimConfig has new field\(s\) \['servo_kd'\]"):
        C.check_simulation(dataclasses.replace(record, simulation=older, simulation_sha256=C.simulation_hash(older)))
    edited = dataclasses.replace(record, simulation={**record.simulation, "servo_kp": 31.0})
    with pytest.raises(ConfigError, match="does not match its hash"):
        C.check_simulation(edited)
    extra = dataclasses.replace(record, simulation={**record.simulation, "retired_option": 1})
    with pytest.raises(ConfigError, match="simulation changed.*retired_option"):
        C.check_simulation(extra)


def test_a_champion_file_reads_back_as_it_was_written():
    # The typed record keeps every key, its order and every value: a file rewritten from it is the same file.
    for path in [*map(C.champion_path, C.ROBOTS), MERGE_PROBE]:
        text = Path(path).read_text()
        assert json.dumps(C.load_champion(path).to_dict(), indent=1) + "\n" == text, path
    data = C.load_champion(MERGE_PROBE).to_dict()
    for broken, message in (
        ({**data, "format": "fgrn-champion/0"}, "format 'fgrn-champion/0'"),
        ({k: v for k, v in data.items() if k != "regression"}, r"missing field\(s\) \['regression'\]"),
        ({**data, "fgrn": {"command_threshold": 3}}, "'fgrn.command_threshold' must be in"),
        ({**data, "regression": {"tolerance": 0.01}}, "a section is malformed"),
    ):
        with pytest.raises(ConfigError, match=message):
            C.ChampionRecord.from_dict(broken, source="probe.json")


def with_regression(velocity, displacement, **regression):
    """A champion record whose trial and tolerances are the given ones."""
    record = champion(FAULT_ROBOT)
    return dataclasses.replace(
        record,
        robot="r",
        cpu_velocity=velocity,
        cpu_displacement=displacement,
        regression=dataclasses.replace(record.regression, **regression),
    )


def test_comparison_tolerance_heading_and_floor():
    record = with_regression(0.010, (0.3, 0.4), tolerance=0.005, heading_tolerance_deg=2.0)
    assert C.compare_velocity(record, 0.01004, 0.008).ok
    assert not C.compare_velocity(record, 0.01006, 0.008).ok
    assert not C.compare_velocity(record, 0.010, 0.011).ok
    assert not C.compare_velocity(record, float("nan")).ok
    assert not C.compare_velocity(with_regression(0.010, (0.3, 0.4), tolerance=0.2), 0.010).ok
    assert C.compare_velocity(record, C.Measurement(0.010, (0.3, 0.4))).ok
    assert not C.compare_velocity(record, C.Measurement(0.010, (-0.3, -0.4))).ok  # same speed, backwards
    assert not C.compare_velocity(record, C.Measurement(0.010, (0.4, 0.3))).ok  # 16° off


def test_world_spread_sets_the_tolerances():
    ref = C.Measurement(1.0, (1.0, 0.0))
    quiet = C.world_spread(ref, [ref, C.Measurement(1.0001, (1.0, 1e-4))])
    assert quiet.tolerance == C.MIN_TOLERANCE and quiet.heading_tolerance_deg == C.MIN_HEADING_DEG
    loud = C.world_spread(ref, [ref, C.Measurement(0.99, (0.99, 0.0)), C.Measurement(1.0, (1.0, 0.0349))])
    assert loud.tolerance == pytest.approx(0.04) and loud.heading_tolerance_deg == pytest.approx(8.0, rel=1e-3)


def test_host_spread_widens_the_tolerances_and_keeps_the_world_rule():
    ref = C.Measurement(1.0, (1.0, 0.0))
    world = C.world_spread(ref, [ref, C.Measurement(1.001, (1.0, 0.0))])  # 0.1 %: the 0.5 % floor
    host = C.host_spread(ref, {"native": C.Measurement(0.997, (1.0, 0.0349)), "generic": ref}, "a CPU")
    assert host.spread == pytest.approx(0.003) and host.heading_spread_deg == pytest.approx(2.0, rel=1e-3)
    wider = C.with_host_spread(world, host)
    assert wider.tolerance == pytest.approx(0.012) and wider.heading_tolerance_deg == pytest.approx(8.0, rel=1e-3)
    assert wider.host == host and wider.spread == world.spread  # the world's own spread is kept
    assert C.with_host_spread(wider, host) == wider  # applying it again changes nothing
    quiet = C.with_host_spread(world, C.host_spread(ref, {"native": ref}, "a CPU"))
    assert quiet.tolerance == C.MIN_TOLERANCE and quiet.heading_tolerance_deg == C.MIN_HEADING_DEG
    ok = dataclasses.replace(with_regression(1.0, (1.0, 0.0)), regression=wider)
    assert C.compare_velocity(ok, C.Measurement(0.99, (1.0, 0.10))).ok  # 1 %, 5.7°: inside
    assert not C.compare_velocity(ok, C.Measurement(0.985, (1.0, 0.0))).ok  # 1.5 %: outside
    assert not C.compare_velocity(ok, C.Measurement(1.0, (1.0, 0.16))).ok  # 9.1°: outside


def _champion_cli(capsys, *args):
    from fgrn_warp.cli import main

    code = main(["champion", *map(str, args)])
    return code, capsys.readouterr().err


def _fake_run_folder(path, robot: str):
    path.mkdir()
    (path / "config.yaml").write_text(yaml.safe_dump({"format": "fgrn-experiment/1", "name": robot, "robot": robot}))
    (path / "run-00").mkdir()
    best = {
        "run": 0,
        "robot": robot,
        "velocity": 0.01,
        "valid": True,
        "born": 0,
        "seed": 1,
        "genome": champion(FAULT_ROBOT).genome.to_dict(),
    }
    (path / "run-00" / "best.json").write_text(json.dumps(best))
    return path


def test_cli_bad_input_is_exit_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "champ.json"
    plain = tmp_path / "plain"
    plain.mkdir()
    code, err = _champion_cli(capsys, plain, "--out", out)
    assert code == 2 and str(plain) in err and "not a run folder" in err, err
    code, err = _champion_cli(capsys, tmp_path / "nowhere", "--out", out)
    assert code == 2 and "nowhere" in err, err
    wheeler, crawler = _fake_run_folder(tmp_path / "a", "two_wheeler"), _fake_run_folder(tmp_path / "b", "crawler")
    code, err = _champion_cli(capsys, wheeler, crawler, "--out", out)
    assert code == 2 and "different robots" in err and "crawler" in err, err
    code, err = _champion_cli(capsys, wheeler, "--out", tmp_path / "missing" / "champ.json")
    assert code == 2 and "missing" in err and "does not exist" in err, err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "plain"]


def test_a_champion_is_evaluated_under_its_recorded_rules(warp_cpu):
    from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions

    record = champion(FAULT_ROBOT)
    record = dataclasses.replace(record, fgrn=FgrnOptions(False, 0.2))
    assert C.record_evaluator(record).options == FgrnOptions(False, 0.2)
    data = {k: v for k, v in record.to_dict().items() if k != "fgrn"}  # a file from before the options
    assert C.record_evaluator(C.ChampionRecord.from_dict(data)).options == FIRST_RULES


def test_candidates_take_the_fastest_sound_genome_and_refuse_if_none(tmp_path, monkeypatch):
    """--candidates N re-evaluates the N best and takes the fastest sound one: here the
    best recorded run walks slower here, the second is chaotic, the third is taken."""
    folder = _fake_run_folder(tmp_path / "runs", FAULT_ROBOT)
    genome = champion(FAULT_ROBOT).genome.to_dict()
    for run, recorded in ((1, 0.009), (2, 0.008)):
        (folder / f"run-0{run}").mkdir()
        best = {"run": run, "robot": FAULT_ROBOT, "velocity": recorded, "valid": True, "born": 0, "seed": 1}
        (folder / f"run-0{run}" / "best.json").write_text(json.dumps({**best, "genome": genome}))
    # What each candidate walks here, in recorded order (0.01, 0.009, 0.008): world 0 alone, then 8 worlds.
    walks = iter([[0.02], [0.02] * 8, [0.05], [0.05, 0.09] * 4, [0.03], [0.03] * 8])
    monkeypatch.setattr(making, "champion_evaluator", lambda *a, **k: None)
    monkeypatch.setattr(
        making, "run_session", lambda f, born: {"device": "cpu", "host": "h", "git": None, "packages": {}}
    )
    monkeypatch.setattr(
        making, "measure", lambda genome, robot, evaluator, n: [C.Measurement(v, (v * 50, 0.0)) for v in next(walks)]
    )
    record = C.make_champion([folder], log=lambda *a: None, candidates=3)
    assert (record.source.run, record.cpu_velocity) == (2, 0.03)
    assert record.source.backend == "mujoco_warp" == record.simulation["backend"]
    walks = iter([[0.05], [0.05, 0.09] * 4] * 2)
    with pytest.raises(ConfigError, match="none of the 2 best genomes"):
        C.make_champion([folder], log=lambda *a: None, candidates=2)
    walks = iter([[0.05], [0.05] * 8])
    record = C.make_champion([folder], log=lambda *a: None, backend="mujoco_cpu")
    assert record.simulation["backend"] == "mujoco_cpu" and record.source.run == 0
    with pytest.raises(ConfigError, match="at least 1"):
        C.make_champion([folder], candidates=0)


def test_a_champion_of_a_sensing_run_keeps_its_sensors(tmp_path, warp_cpu):
    """A champion made from a run with tilt every step records the `sensors` section and
    is evaluated with it; its velocity is the best's own under those settings."""
    from evolving import physics, run_to_end

    from fgrn_warp.config import load_experiment, with_trial_seconds
    from fgrn_warp.evo import run_folder as rf
    from fgrn_warp.sim.episode import EpisodeEvaluator

    tiny = {"runs": 1, "ga.population": 3, "ga.children": 2, "ga.generations": 1, "device": "cpu"}
    config = with_trial_seconds(load_experiment("snake7_tilt", values=tiny), 3.0)
    evolution = physics(config, tmp_path)
    run_to_end(evolution)
    record = C.make_champion([evolution.folder], log=lambda *a: None)
    assert record.sensors == config.sensors.to_dict() == {"tilt": "every_step"}
    again = C.ChampionRecord.from_dict(json.loads(json.dumps(record.to_dict())))
    assert again.sensors == record.sensors
    assert C.record_evaluator(again).sensing == config.sensors
    best = rf.BestOfRun.read(rf.best_path(evolution.folder, 0))
    alone = EpisodeEvaluator(
        "snake7", trial=config.trial.to_dict(), device="cpu", sensors=config.sensors.to_dict(), options=config.fgrn
    ).run([best.genome])
    assert record.cpu_velocity == float(alone.velocity[0])
    blind = C.record_evaluator(dataclasses.replace(again, sensors=None))
    assert blind.sensing != config.sensors  # without the section: the old switch alone (no tilt)
    with pytest.raises(ConfigError, match="sensors.tilt"):
        C.ChampionRecord.from_dict({**record.to_dict(), "sensors": {"tilt": "sometimes"}}, source="probe.json")
