"""Bad input from the command line and in files is refused before anything runs, with
one line naming the file (or flag), the item and the field, exit status 2, and nothing
written: non-finite durations, negative generations, files that are not UTF-8, YAML
that gives a key twice, a module named twice, a robot file's bad field, a folder that
is no run folder."""

from __future__ import annotations

import pytest
import yaml

from fgrn_warp.cli import main
from fgrn_warp.config import EXPERIMENTS_DIR
from fgrn_warp.robot.morphology import ROBOTS_DIR

CHAMPION = "assets/champions/two_wheeler.json"


def refused(capsys, argv, *needles):
    """`main(argv)` exits 2 (argparse's SystemExit 2 or an error line) naming every needle."""
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["evolve", "two_wheeler", "--trial-seconds", "nan"], ["--trial-seconds", "positive number of seconds"]),
        (["evolve", "two_wheeler", "--trial-seconds", "inf"], ["--trial-seconds"]),
        (["evolve", "two_wheeler", "--stop-after", "-5"], ["--stop-after", "generation number ≥ 0, got '-5'"]),
        (["robot", "drive", "two_wheeler", "--seconds", "nan", "--commands", "wheel1=left"], ["--seconds"]),
        (["robot", "drive", "two_wheeler", "--seconds", "inf", "--commands", "wheel1=left"], ["--seconds"]),
        (["evaluate", CHAMPION, "--robot", "two_wheeler", "--seconds", "inf"], ["--seconds"]),
        (["replay", CHAMPION, "--seconds", "-1"], ["--seconds"]),
        (["raster", "nan", "0", "0"], ["expected a finite number, got 'nan'"]),
        (["raster", "0", "0", "inf"], ["expected a finite number, got 'inf'"]),
    ],
)
def test_non_finite_and_negative_arguments(tmp_path, capsys, argv, needles):
    refused(capsys, [*argv, *(["--out", str(tmp_path / "runs")] if argv[0] == "evolve" else [])], *needles)
    assert not (tmp_path / "runs").exists()


def test_a_module_given_twice(tmp_path, capsys):
    refused(
        capsys, ["robot", "drive", "two_wheeler", "--commands", "wheel1=left,wheel1=right"], "'wheel1' is given twice"
    )
    config = tmp_path / "failed.yaml"
    text = (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text()
    config.write_text(text.replace("failed_modules: []", "failed_modules: [wheel1, wheel1]"))
    refused(
        capsys,
        ["evolve", str(config), "--out", str(tmp_path / "runs")],
        str(config),
        "'failed_modules' names 'wheel1' twice",
    )
    refused(
        capsys,
        ["evaluate", CHAMPION, "--robot", "two_wheeler", "--failed", "wheel1", "wheel1"],
        "'wheel1' is named twice",
    )
    assert not (tmp_path / "runs").exists()


def test_a_key_given_twice_in_a_yaml_file(tmp_path, capsys):
    config = tmp_path / "twice.yaml"
    config.write_text((EXPERIMENTS_DIR / "two_wheeler.yaml").read_text() + "seed: 7\n")  # seed: 1 is there
    err = refused(
        capsys, ["evolve", str(config), "--out", str(tmp_path / "runs")], str(config), "key 'seed' is given twice"
    )
    assert err.count("\n") == 1 and "line " in err  # one line: where, then what
    robot = tmp_path / "robot.yaml"
    text = (ROBOTS_DIR / "two_wheeler.yaml").read_text()
    name = next(line for line in text.splitlines() if line.startswith("name:"))
    robot.write_text(text + "\n" + name + "\n")  # its name once more
    refused(capsys, ["robot", "show", str(robot)], str(robot), "key 'name' is given twice")
    assert not (tmp_path / "runs").exists()


def test_a_file_that_is_not_utf8(tmp_path, capsys):
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe")
    for argv, what in [
        (["robot", "show", str(binary)], "robot file"),
        (["evolve", str(binary), "--out", str(tmp_path / "runs")], "config file"),
        (["evaluate", str(binary), "--robot", "two_wheeler"], "genome file"),
        (["trace", str(binary), "--inputs", "1"], "genome file"),
    ]:
        refused(capsys, argv, str(binary), "not a text file: byte 0 is not UTF-8", what)
    assert not (tmp_path / "runs").exists()


def test_a_physics_step_too_small_to_run(tmp_path, capsys):
    refused(
        capsys,
        ["evolve", "two_wheeler", "--set", "simulation.substeps=100000000000", "--out", str(tmp_path / "runs")],
        "simulation.substeps",
    )
    assert not (tmp_path / "runs").exists()


def test_an_unknown_backend_or_another_engines_setting(tmp_path, capsys):
    # docs/fidelity.md: a backend that does not exist, or a setting the chosen engine
    # does not have, is one line naming the field and what is supported; nothing written.
    out = ["--out", str(tmp_path / "runs")]
    refused(
        capsys,
        ["evolve", "two_wheeler", "--set", "simulation.backend=ode", *out],
        "field 'backend' must be one of",
        "newton_featherstone",
    )
    refused(
        capsys,
        ["evolve", "crawler_fl2_up", "--set", "simulation.backend=newton_xpbd", "--set", "simulation.impratio=1", *out],
        "field 'impratio' is a MuJoCo setting",
        "contact_ke",
    )
    refused(
        capsys,
        ["evolve", "crawler_fl2_up", "--set", "simulation.contact_kf=1000", *out],
        "field 'contact_kf' is a Newton setting",
        "mujoco_warp",
    )
    drive = ["robot", "drive", "two_wheeler", "--commands", "wheel1=left", "--seconds", "1"]
    refused(capsys, [*drive, "--set", "simulation.backend=ode"], "field 'backend' must be one of")
    refused(capsys, [*drive, "--set", "simulation.cone=pyramidal", "--set", "simulation.backend=newton_xpbd"], "cone")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "setting, needles",
    [
        ("evaluation.threads=0", ["field 'evaluation.threads'", "≥ 1"]),
        ("evaluation.threads=-2", ["field 'evaluation.threads'"]),
        ("evaluation.threads=1.5", ["field 'evaluation.threads'", "integer"]),
        ("evaluation.threads=two", ["field 'evaluation.threads'", "integer"]),
        ("simulation.backend=mujoco_gpu", ["'backend'", "mujoco_batch"]),
    ],
)
def test_bad_threads_and_backends(tmp_path, capsys, setting, needles):
    refused(capsys, ["evolve", "two_wheeler", "--set", setting, "--out", str(tmp_path / "runs")], *needles)
    assert not (tmp_path / "runs").exists()


def test_a_cpu_only_backend_on_a_gpu_is_refused(tmp_path, capsys):
    config = tmp_path / "gpu.yaml"
    text = (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text()
    config.write_text(
        text.replace("device: null", "device: cuda:0").replace("simulation: {}", "simulation: {backend: mujoco_batch}")
    )
    refused(capsys, ["evolve", str(config), "--out", str(tmp_path / "runs")], str(config), "runs on the CPU only")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "settings, needles",
    [
        (["sensors.tilt=every_step", "sensors.tilt_axes=[x, w]"], ["field 'sensors.tilt_axes'", "'w' is not an axis"]),
        (["sensors.tilt=sometimes"], ["field 'sensors.tilt'", "'every_step'"]),
        (["sensors.tilt_axes=[z]"], ["field 'sensors.tilt_axes' is given but field 'sensors.tilt' is 'off'"]),
    ],
)
def test_bad_sensor_settings(tmp_path, capsys, settings, needles):
    argv = ["evolve", "snake7", "--out", str(tmp_path / "runs")]
    for setting in settings:
        argv += ["--set", setting]
    err = refused(capsys, argv, *needles)
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ")
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "change, needles",
    [
        (lambda d: d["modules"][0].update(wheel="yes"), ["module 'axle'", "field 'wheel' must be true or false"]),
        (lambda d: d["modules"][1].update(lattice=[1, -1]), ["module 'wheel1'", "field 'lattice' must be a list of 3"]),
        (lambda d: d["modules"][2].pop("orientation"), ["module 'wheel2'", "missing field 'orientation'"]),
        (lambda d: d.update(overrides={"torque": 0}), ["overrides", "field 'torque' must be > 0"]),
        (lambda d: d.update(colour="red"), ["robot", "unknown field(s) ['colour']"]),
        (lambda d: d.update(modules=[]), ["robot", "field 'modules' must not be empty"]),
    ],
)
def test_a_bad_field_of_a_robot_file(tmp_path, capsys, change, needles):
    data = yaml.safe_load((ROBOTS_DIR / "two_wheeler.yaml").read_text())
    change(data)
    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump(data))
    err = refused(capsys, ["robot", "show", str(robot)], str(robot), *needles)
    assert err.count("\n") == 1 and err.startswith("error: ")


def test_a_folder_that_is_no_run_folder(tmp_path, capsys):
    refused(capsys, ["resume", str(tmp_path / "nowhere")], "no such run folder")
    refused(capsys, ["resume", str(tmp_path)], "checkpoint.json.gz is missing")
    refused(capsys, ["report", str(tmp_path), "--out", str(tmp_path / "report")], "config.yaml is missing")
    assert sorted(tmp_path.iterdir()) == []
