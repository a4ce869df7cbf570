"""`fgrn-warp list` and `--help`: every packaged robot, experiment and champion named,
one line each, so that a name means one thing to a reader of the command line."""

import pytest

from fgrn_warp.cli import build_parser, main
from fgrn_warp.config import available_experiments, load_experiment
from fgrn_warp.files import asset_names
from fgrn_warp.robot.morphology import available_robots


def listed(capsys, *kinds) -> dict[str, dict[str, str]]:
    assert main(["list", *kinds]) == 0
    out, kind = {}, None
    for line in capsys.readouterr().out.splitlines():
        if not line.startswith("  "):
            kind = line.rstrip(":")
            out[kind] = {}
        else:
            name, _, what = line.strip().partition(": ")
            out[kind][name] = what
    return out


def test_list_names_every_packaged_robot_experiment_and_champion_once(capsys):
    out = listed(capsys)
    assert list(out) == ["robots", "experiments", "champions"]
    assert list(out["robots"]) == available_robots()
    assert list(out["experiments"]) == available_experiments()
    assert list(out["champions"]) == asset_names("champions")
    for name, what in out["experiments"].items():
        config = load_experiment(name)
        assert what.startswith(f"robot {config.robot} on "), what
    assert out["experiments"]["crawler"].startswith("robot crawler_both_arms_down on newton_featherstone")
    assert "before 0.2.0: crawler_both_arms_down" in out["experiments"]["crawler"]
    for name in ("quadruped_robust", "crawler_robust"):  # beyond the paper: robust evaluation
        assert "fitness the mean of 4 perturbed trials" in out["experiments"][name]
    assert "perturbed" not in out["experiments"]["quadruped"]
    assert listed(capsys, "robots") == {"robots": out["robots"]}


def test_list_of_an_unknown_kind_is_one_error_line(capsys):
    assert main(["list", "hexapods"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: list hexapods: no such kind of packaged file; kinds: robots, experiments, champions"]


@pytest.mark.parametrize("argv", [["--help"], ["evolve", "--help"]])
def test_help_names_every_packaged_experiment(capsys, argv):
    with pytest.raises(SystemExit):
        build_parser().parse_args(argv)
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    for name in available_experiments():
        assert f"{name}," in text or f"{name};" in text or f"{name})" in text, name
    assert "fgrn-warp list" in text
