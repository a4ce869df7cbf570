"""The package works where pip puts it: its robots, experiments and champions are found
with importlib.resources, the wheel carries every one of them, a name that is neither
packaged nor a path is one `error:` line, and `--version` names the stack
(`make wheel-check` runs the installed wheel itself)."""

from __future__ import annotations

import fnmatch
import tomllib
from importlib import metadata, resources
from pathlib import Path

import pytest

from fgrn_warp import files
from fgrn_warp.champions import ROBOTS, champion_path
from fgrn_warp.cli import main
from fgrn_warp.config import available_experiments, experiment_path, read_config_mapping, robot_experiment
from fgrn_warp.fgrn.genome import load_genome_record
from fgrn_warp.provenance import package_versions
from fgrn_warp.robot.morphology import available_robots, resolve_robot_path

ROOT = Path(__file__).resolve().parents[1]  # the checkout (the tests run from a clone)


def test_packaged_files_are_the_top_level_assets_found_through_importlib_resources():
    for kind, suffix in files.ASSET_KINDS.items():
        folder = files.asset_dir(kind)
        assert folder == Path(str(resources.files("fgrn_warp") / "assets" / kind)).resolve()
        assert folder == (ROOT / "assets" / kind).resolve()  # in a clone: the top-level assets/ itself
        assert files.asset_names(kind) == sorted(p.stem for p in (ROOT / "assets" / kind).glob(f"*{suffix}"))
    assert available_robots() == ["crawler", "crawler_both_arms_down", "quadruped", "snake7", "two_wheeler"]
    assert available_experiments() == [
        "crawler",
        "crawler_fl2_up",
        "crawler_fl2_up_neighbours",
        "crawler_robust",
        "quadruped",
        "quadruped_robust",
        "quadruped_tilt",
        "snake7",
        "snake7_tilt",
        "snake7_tilt_z",
        "two_wheeler",
    ]
    champions = ("crawler", "crawler_both_arms_down", "quadruped", "two_wheeler")
    assert ROBOTS == tuple(files.asset_names("champions")) == champions
    for robot in available_robots():
        assert resolve_robot_path(robot) == files.asset_dir("robots") / f"{robot}.yaml"
    for robot in ROBOTS:  # a champion's robot has its packaged experiment (crawler_both_arms_down: crawler)
        experiment = robot_experiment(robot)
        assert experiment_path(experiment) == files.asset_dir("experiments") / f"{experiment}.yaml"
        assert read_config_mapping(experiment_path(experiment))["robot"] == robot
        assert champion_path(robot).is_file()


def test_an_experiments_name_before_the_renaming_finds_the_experiment_it_is_now():
    """Run folders and notes made before 0.2.0 name the both-arms-down crawler
    crawler_both_arms_down; the name still finds it (and `crawler` is that experiment now)."""
    folder = files.asset_dir("experiments")
    assert experiment_path("crawler_both_arms_down") == experiment_path("crawler") == folder / "crawler.yaml"
    assert experiment_path("crawler_neighbours") == folder / "crawler_fl2_up_neighbours.yaml"


def test_the_wheel_carries_every_file_of_assets():
    """pyproject's package-data patterns match every file under assets/ (a new kind or
    suffix that they miss would be left out of the wheel without a word)."""
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["fgrn_warp"]
    shipped = [p for p in (ROOT / "assets").rglob("*") if p.is_file()]
    assert shipped
    for path in shipped:
        inside = f"assets/{path.relative_to(ROOT / 'assets').as_posix()}"
        assert any(fnmatch.fnmatch(inside, pattern) for pattern in patterns), f"{inside} is not package data"
    assert set(files.ASSET_KINDS) == {p.name for p in (ROOT / "assets").iterdir() if p.is_dir()}


def test_a_packaged_name_is_no_path_and_a_path_beats_a_name(tmp_path, monkeypatch):
    assert files.packaged_file("robots", "../robots/quadruped") is None
    assert files.packaged_file("robots", "") is None
    monkeypatch.chdir(tmp_path)
    (tmp_path / "quadruped.yaml").write_text("x")
    assert resolve_robot_path("quadruped.yaml") == Path("quadruped.yaml")  # the user's file, from the cwd
    assert resolve_robot_path("quadruped") == files.asset_dir("robots") / "quadruped.yaml"


@pytest.mark.parametrize(
    "argv, names",
    [
        (
            ["robot", "show", "hexapod"],
            "packaged robots: crawler, crawler_both_arms_down, quadruped, snake7, two_wheeler",
        ),
        (
            ["evolve", "hexapod", "--quiet"],
            "packaged experiments: crawler, crawler_fl2_up, crawler_fl2_up_neighbours, crawler_robust, quadruped, "
            "quadruped_robust, quadruped_tilt, "
            "snake7, snake7_tilt, snake7_tilt_z, two_wheeler",
        ),
        (
            ["evaluate", "hexapod", "--robot", "two_wheeler"],
            "packaged champions: crawler, crawler_both_arms_down, quadruped, two_wheeler",
        ),
        (["replay", "hexapod"], "packaged champions: crawler, crawler_both_arms_down, quadruped, two_wheeler"),
    ],
)
def test_an_unknown_name_is_one_error_line_listing_the_packaged_names(tmp_path, monkeypatch, capsys, argv, names):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: hexapod: "), captured.err
    assert names in lines[0] and "give a path" in lines[0]
    assert list(tmp_path.iterdir()) == []  # nothing written (no runs/)


def test_a_packaged_champion_is_read_by_name():
    for robot in ROBOTS:
        by_name, record = load_genome_record(robot)
        by_path, _ = load_genome_record(champion_path(robot))
        assert by_name == by_path and record["robot"] == robot


def test_version_names_the_stack_as_the_manifest_records_it(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    out = capsys.readouterr().out.strip()
    recorded = package_versions()  # what new_manifest writes under "packages"
    expected = [
        ("fgrn_warp", "fgrn_warp"),
        ("Warp", "warp-lang"),
        ("Newton", "newton"),
        ("MuJoCo", "mujoco"),
        ("MuJoCo-Warp", "mujoco-warp"),
    ]
    assert out == ", ".join(f"{name} {recorded[dist]}" for name, dist in expected)
    for _, dist in expected[1:]:
        assert recorded[dist] and recorded[dist] == metadata.version(dist)
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert recorded["fgrn_warp"] == pyproject["project"]["version"]  # __version__ follows pyproject


def test_the_citation_and_the_changelog_name_this_version_and_the_paper():
    """CITATION.cff cites this version and the paper it reproduces; the changelog has a
    section for this version; the wheel marks the package typed (py.typed)."""
    import yaml

    import fgrn_warp

    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["version"] == version == fgrn_warp.__version__
    paper = citation["preferred-citation"]
    assert paper["year"] == 2010 and paper["authors"][0]["family-names"] == "Zahadat" and "SAB 2010" in str(paper)
    assert f"## {version} (" in (ROOT / "CHANGELOG.md").read_text()
    assert (ROOT / "fgrn_warp" / "py.typed").is_file()
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["fgrn_warp"]
    assert "py.typed" in patterns
