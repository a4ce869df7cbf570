"""Experiment configs: the paper's settings, strict validation naming file and field,
overrides from the command line."""

import pytest
import yaml

from fgrn_warp.config import (
    EXPERIMENTS_DIR,
    ExperimentConfig,
    GAParams,
    available_experiments,
    load_config,
    load_experiment,
    packaged_sensors,
    with_trial_seconds,
)
from fgrn_warp.errors import ConfigError
from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions
from fgrn_warp.sim.trial import Trial


def write(tmp_path, change=None, name="exp.yaml"):
    data = yaml.safe_load((EXPERIMENTS_DIR / "quadruped.yaml").read_text())
    if change:
        change(data)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_trials_decisions_follow_its_duration_unless_given():
    assert load_experiment("quadruped", ["trial.duration_s=10"]).trial.decisions == 7
    assert load_experiment("quadruped", values={"trial.control_period_s": 2.0}).trial.decisions == 25
    with pytest.raises(ConfigError, match="'trial.decisions' is 34.*set trial.decisions to 7"):
        load_experiment("quadruped", ["trial.duration_s=10", "trial.decisions=34"])  # given: checked, not derived
    assert Trial.from_dict({"duration_s": 10.0}).decisions == 7
    assert Trial.from_dict(None).decisions == 34


def test_the_three_experiments_have_table1_settings():
    assert {"two_wheeler", "quadruped", "crawler", "crawler_fl2_up"} <= set(available_experiments())
    robots = {"crawler": "crawler_both_arms_down", "crawler_fl2_up": "crawler"}  # the others: their own robot
    for name in ("two_wheeler", "quadruped", "crawler", "crawler_fl2_up"):
        config = load_experiment(name)
        robot = robots.get(name, name)
        assert config.robot == robot and config.name == name
        assert config.runs == 10 and config.ga == GAParams()
        assert (config.ga.population, config.ga.children, config.ga.generations) == (20, 16, 50)
        assert (config.ga.crossover_rate, config.ga.mutation_rate, config.ga.lifespan) == (0.4, 0.01, 10)
        assert (
            config.trial.settle_s,
            config.trial.decisions,
            config.trial.control_period_s,
            config.trial.duration_s,
        ) == (1.0, 34, 1.5, 50.0)
        crawler = name.startswith("crawler")
        assert config.genome.environmental_genes == (10 if crawler else 9)
        assert config.sensors.tilt == ("initial" if crawler else "off")
        assert config.genome.tilt_input is crawler
        assert config.failed_modules == ()


def test_the_tilt_input_is_the_configs_sensors_tilt(tmp_path):
    # A bare `off` is YAML's false: read as the word, as the file means it.
    path = tmp_path / "bare_off.yaml"
    path.write_text((EXPERIMENTS_DIR / "crawler.yaml").read_text().replace("tilt: initial", "tilt: off"))
    config = load_config(path)
    assert (config.sensors.tilt, config.genome.tilt_input) == ("off", False)
    assert load_experiment("crawler_fl2_up", ["sensors.tilt=off"]).sensors.tilt == "off"
    # A config (run folder) from before the sensors section says it as genome.tilt_input: resolved at load.
    for old, tilt in ((True, "initial"), (False, "off")):
        change = lambda d, old=old: (d.pop("sensors"), d["genome"].update(tilt_input=old))  # noqa: E731
        older = write(tmp_path, change, f"{old}.yaml")
        config = load_config(older)
        assert (config.sensors.tilt, config.genome.tilt_input) == (tilt, old)
        assert ExperimentConfig.from_dict(config.to_dict()) == config
    assert load_config(write(tmp_path, lambda d: d.pop("sensors"), "neither.yaml")).sensors.tilt == "off"


def test_a_genome_without_a_record_gets_its_robots_packaged_tilt():
    from fgrn_warp.config import packaged_sensors

    def tilt(robot):
        return packaged_sensors(robot).tilt

    assert tilt("crawler") == tilt("crawler_both_arms_down") == "initial"
    assert tilt("two_wheeler") == tilt("quadruped") == "off"
    assert tilt("elsewhere/crawler.yaml") == "initial"  # a robot file, by its name
    assert tilt("my_robot.yaml") == "off"  # no packaged experiment evolves it


def test_resolved_config_round_trips():
    config = load_experiment("crawler_fl2_up")
    again = ExperimentConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict())))
    assert again == config


@pytest.mark.parametrize(
    "change, field",
    [
        (lambda d: d.update(sed=3), "'sed'"),
        (lambda d: d["ga"].update(popsize=3), "'ga.popsize'"),
        (lambda d: d["trial"].update(seconds=3), "'trial.seconds'"),
        (lambda d: d["genome"].update(regulatory_genes=3), "'genome.regulatory_genes'"),
        (lambda d: d["ga"].update(population="twenty"), "'ga.population' must be an integer"),
        (lambda d: d["ga"].update(mutation_rate=1.5), r"'ga.mutation_rate' must be in \[0, 1\]"),
        (lambda d: d["ga"].update(children=21), "'ga.children'"),
        (lambda d: d["genome"].update(tilt_input="yes"), "'genome.tilt_input' must be true or false"),
        (lambda d: d["sensors"].update(tilt="always"), "'sensors.tilt' must be one of 'off', 'initial', 'every_step'"),
        (
            lambda d: d["sensors"].update(tilt=True),
            "'sensors.tilt' must be one of 'off', 'initial', 'every_step', got True",
        ),
        (
            lambda d: d["sensors"].update(tilt_axes=["z"]),
            "'sensors.tilt_axes' is given but field 'sensors.tilt' is 'off'",
        ),
        (lambda d: d["sensors"].update(tilt="initial", tilt_axes=[0]), "'sensors.tilt_axes': 0 is not an axis"),
        (lambda d: d["sensors"].update(tilt="every_step", tilt_axes=["w"]), "'sensors.tilt_axes': 'w' is not an axis"),
        (lambda d: d["sensors"].update(tilt="every_step", tilt_axes=["z", "x"]), "in the order x, y, z"),
        (lambda d: d["sensors"].update(tilt="every_step", tilt_axes=[]), "'sensors.tilt_axes' must be a list"),
        (lambda d: d["sensors"].update(range=3), "'sensors.range'"),
        (lambda d: d.update(sensors=["tilt"]), "'sensors' must be a mapping"),
        (
            lambda d: d["genome"].update(tilt_input=True),
            "'genome.tilt_input' \\(true\\) disagrees with field 'sensors.tilt' \\('off'\\)",
        ),
        (lambda d: d.update(runs=0), "'runs' must be ≥ 1"),
        (lambda d: d.update(seed=True), "'seed' must be an integer"),
        (lambda d: d.update(format="fgrn-experiment/0"), "'format'"),
        (lambda d: d.pop("robot"), "missing field 'robot'"),
        (lambda d: d.update(name="my run"), "'name'"),
        (lambda d: d.update(simulation=[1]), "'simulation' must be a mapping"),
        (lambda d: d.update(failed_modules="fl1"), "'failed_modules'"),
        (lambda d: d["trial"].update(duration_s=10.0), "'trial.decisions' is 34.*set trial.decisions to 7"),
        (lambda d: d.update(ga=[1]), "'ga' must be a mapping"),
        (lambda d: d.update(continue_from="runs/x"), "'continue_from' must be a mapping"),
        (lambda d: d.update(continue_from={"folder": "runs/x"}), "'continue_from.folder'"),
        (
            lambda d: d.update(continue_from={"run_folder": "runs/x", "runs": [0, 1]}),
            "'continue_from.runs' lists 2 source runs but field 'runs' is 10",
        ),
        (
            lambda d: d.update(continue_from={"run_folder": "runs/x", "runs": "all"}),
            "'continue_from.runs' must be a list",
        ),
        (lambda d: d["fgrn"].update(command_threshold=1.0), "'fgrn.command_threshold' must be in \\[0, 1\\)"),
        (lambda d: d["fgrn"].update(command_threshold=-0.1), "'fgrn.command_threshold' must be in"),
        (lambda d: d["fgrn"].update(command_threshold="low"), "'fgrn.command_threshold' must be a finite number"),
        (lambda d: d["fgrn"].update(behavioural_ct_check="no"), "'fgrn.behavioural_ct_check' must be true or false"),
        (lambda d: d["fgrn"].update(theta=0.1), "'fgrn.theta'"),
        (lambda d: d.update(fgrn=[0.1]), "'fgrn' must be a mapping"),
    ],
)
def test_errors_name_the_file_and_the_field(tmp_path, change, field):
    path = write(tmp_path, change)
    with pytest.raises(ConfigError, match=str(path)) as info:
        load_config(path)
    assert pytest.importorskip("re").search(field, str(info.value)), str(info.value)


def test_robot_and_failed_modules_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="field 'robot': hexapod: no such robot"):
        load_config(write(tmp_path, lambda d: d.update(robot="hexapod")))
    with pytest.raises(ConfigError, match=r"field 'failed_modules' names \['fl1'\].*its modules: x1"):
        load_config(write(tmp_path, lambda d: d.update(failed_modules=["x1", "fl1"])))
    assert load_experiment("crawler_fl2_up", ["failed_modules=[fl1]"]).failed_modules == ("fl1",)


def test_the_simulation_section_is_passed_through_and_checked_at_load(tmp_path):
    path = write(tmp_path, lambda d: d.update(simulation={"substeps": 300, "solver": "cg"}))
    assert load_config(path).simulation == {"substeps": 300, "solver": "cg"}
    path = write(tmp_path, lambda d: d.update(simulation={"substeps": 300, "anything": [1, 2]}))
    with pytest.raises(ConfigError, match=r"simulation: unknown field\(s\) \['anything'\]"):
        load_config(path)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="packaged experiments: .*quadruped"):
        load_experiment("hexapod")
    bad = tmp_path / "bad.yaml"
    bad.write_text("ga: [unclosed")
    with pytest.raises(ConfigError, match="bad.yaml: not valid YAML"):
        load_config(bad)
    bad.write_text("- a list")
    with pytest.raises(ConfigError, match="bad.yaml: expected a mapping"):
        load_config(bad)


def test_overrides():
    config = load_experiment(
        "quadruped",
        ["ga.mutation_rate=0.02", "simulation.substeps=300", "failed_modules=[y1]", "device=cuda:0"],
        {"seed": 5, "ga.population": 30},
    )
    assert config.ga.mutation_rate == 0.02 and config.simulation == {"substeps": 300}
    assert config.failed_modules == ("y1",) and config.device == "cuda:0"
    assert config.seed == 5 and config.ga.population == 30
    assert "with overrides" in config.source
    with pytest.raises(ConfigError, match="quadruped.yaml .*'ga.mutaton_rate'"):
        load_experiment("quadruped", ["ga.mutaton_rate=0.02"])
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        load_experiment("quadruped", ["ga.mutation_rate"])
    with pytest.raises(ConfigError, match="'seed' is not a section"):
        load_experiment("quadruped", ["seed.x=1"])


def test_trial_seconds():
    config = with_trial_seconds(load_experiment("crawler_fl2_up"), 6)
    assert (config.trial.duration_s, config.trial.decisions) == (6.0, 4)
    assert with_trial_seconds(config, 49.5).trial.decisions == 33
    assert with_trial_seconds(config, 50).trial.decisions == 34


def test_the_experiments_state_their_fgrn_rules():
    for robot in ("two_wheeler", "quadruped", "crawler"):
        data = yaml.safe_load((EXPERIMENTS_DIR / f"{robot}.yaml").read_text())
        assert set(data["fgrn"]) == {"behavioural_ct_check", "command_threshold"}
        assert load_experiment(robot).fgrn == FgrnOptions(**data["fgrn"]) == FgrnOptions()


def test_a_config_without_an_fgrn_section_means_the_first_rules(tmp_path):
    # A config (or run folder) from before the options existed evolved under the first
    # rules; it must never silently take today's defaults.
    config = load_config(write(tmp_path, lambda d: d.pop("fgrn")))
    assert config.fgrn == FIRST_RULES == FgrnOptions(True, 1 / 3)
    assert load_config(write(tmp_path, lambda d: d.update(fgrn=None))).fgrn == FIRST_RULES
    # Present but partial: the missing key takes the project default.
    partial = load_config(write(tmp_path, lambda d: d.update(fgrn={"command_threshold": 0.2})))
    assert partial.fgrn == FgrnOptions(behavioural_ct_check=FgrnOptions().behavioural_ct_check, command_threshold=0.2)
    assert config.to_dict()["fgrn"] == {"behavioural_ct_check": True, "command_threshold": 1 / 3}


def test_fgrn_options_from_the_command_line():
    config = load_experiment("two_wheeler", ["fgrn.command_threshold=0.1", "fgrn.behavioural_ct_check=true"])
    assert config.fgrn == FgrnOptions(True, 0.1)
    with pytest.raises(ConfigError, match="'fgrn.command_threshold' must be in"):
        load_experiment("two_wheeler", ["fgrn.command_threshold=2"])


def test_the_snake_experiment_is_table1_on_the_default_backend():
    config = load_experiment("snake7")
    assert (config.robot, config.name, config.runs, config.ga) == ("snake7", "snake7", 10, GAParams())
    assert config.sensors.tilt == "off" and config.simulation == {}
    # No environmental_genes stated: one per input.
    assert config.genome.environmental_genes == 9
    assert load_experiment("snake7", ["sensors.tilt=initial"]).genome.environmental_genes == 10


def test_the_snakes_tilt_experiment_senses_gravity_before_every_step():
    config = load_experiment("snake7_tilt")
    assert (config.robot, config.name, config.sensors.tilt, config.sensors.tilt_axes) == (
        "snake7",
        "snake7_tilt",
        "every_step",
        ("x", "y", "z"),
    )
    assert config.genome.environmental_genes == 12  # 9 + 3 tilt inputs
    assert load_experiment("snake7", ["sensors.tilt=every_step"]).sensors == config.sensors
    two = load_experiment("snake7", ["sensors.tilt=every_step", "sensors.tilt_axes=[x, z]"])
    assert two.genome.environmental_genes == 11 and two.to_dict()["sensors"] == {
        "tilt": "every_step",
        "tilt_axes": ["x", "z"],
    }
    assert ExperimentConfig.from_dict(yaml.safe_load(yaml.safe_dump(two.to_dict()))) == two
    # The crawler's config still says it as it always did.
    assert load_experiment("crawler_fl2_up").to_dict()["sensors"] == {"tilt": "initial"}
    # A robot whose own experiment exists gets it for a bare genome file, beside the others.
    assert packaged_sensors("snake7").tilt == "off"


def test_a_failure_in_the_middle_of_the_trial():
    from fgrn_warp.evaluation import EvaluatorSpec

    config = load_experiment("snake7", ["failed_modules=[m3]", "failure.at_s=25"])
    assert config.failure.at_s == 25.0 and config.to_dict()["failure"] == {"at_s": 25.0}
    assert ExperimentConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config
    assert EvaluatorSpec.of_config(config).failure_at_s == 25.0
    # None (the default) is from the start, and a config without it says nothing of it.
    assert (
        load_experiment("crawler_fl2_up").failure.at_s is None
        and "failure" not in load_experiment("crawler_fl2_up").to_dict()
    )


def test_cells_that_hear_their_neighbours_get_one_input_per_connector():
    config = load_experiment("snake7_tilt", ["sensors.neighbours=output"])
    assert config.sensors.neighbours and config.sensors.inputs == 20 and config.genome.environmental_genes == 20
    assert config.to_dict()["sensors"] == {"tilt": "every_step", "neighbours": "output"}
    assert ExperimentConfig.from_dict(yaml.safe_load(yaml.safe_dump(config.to_dict()))) == config
    assert not load_experiment("snake7", ["sensors.neighbours=off"]).sensors.neighbours
    with pytest.raises(ConfigError, match="'sensors.neighbours' must be one of 'off', 'output', got 'all'"):
        load_experiment("snake7", ["sensors.neighbours=all"])


@pytest.mark.parametrize(
    "name, blind, robot, sensing, genes",
    [
        ("snake7_tilt", "snake7", "snake7", ("every_step", ("x", "y", "z"), False), 12),
        ("snake7_tilt_z", "snake7", "snake7", ("every_step", ("z",), False), 10),
        ("quadruped_tilt", "quadruped", "quadruped", ("every_step", ("x", "y", "z"), False), 12),
        ("crawler_fl2_up_neighbours", "crawler_fl2_up", "crawler", ("initial", ("z",), True), 18),
    ],
)
def test_each_sensing_experiment_is_its_blind_robot_but_for_the_sensors(name, blind, robot, sensing, genes):
    """Issue 36's experiments are compared with the same robot blind: the same GA, trial,
    rules and physics; only the inputs (and so the environmental genes) differ."""
    config, blind = load_experiment(name), load_experiment(blind)
    assert config.name == name and config.robot == robot
    assert (config.sensors.tilt, config.sensors.tilt_axes, config.sensors.neighbours) == sensing
    assert config.genome.environmental_genes == genes == config.sensors.inputs
    assert (config.ga, config.trial, config.fgrn, config.simulation) == (
        blind.ga,
        blind.trial,
        blind.fgrn,
        blind.simulation,
    )
    assert (config.seed, config.runs, config.failed_modules) == (blind.seed, blind.runs, blind.failed_modules)


def test_each_packaged_robot_has_its_experiment_for_the_benchmarks():
    from fgrn_warp.config import robot_experiment

    assert robot_experiment("crawler") == "crawler_fl2_up"  # the robot crawler is the fl2-up one
    assert robot_experiment("crawler_both_arms_down") == "crawler"
    assert [robot_experiment(r) for r in ("two_wheeler", "quadruped", "snake7")] == [
        "two_wheeler",
        "quadruped",
        "snake7",
    ]
    assert load_experiment(robot_experiment("crawler")).robot == "crawler"
