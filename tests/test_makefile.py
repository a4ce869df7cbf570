"""The Makefile's robot names: what `make evolve ROBOT=…` and `make failure` run (dry runs)."""

import shutil
import subprocess
from pathlib import Path

import pytest

from fgrn_warp.cli import build_parser
from fgrn_warp.evo.cli import config_from_args, experiment_names

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


def dry_run(*args: str) -> list[str]:
    """The words of the last command `make -n` would run (the install steps, if any, come before it)."""
    out = subprocess.run(
        ["make", "-n", "--no-print-directory", "-C", str(ROOT), *args], capture_output=True, text=True, check=True
    )
    return out.stdout.strip().splitlines()[-1].split()


@pytest.mark.parametrize(
    "args, words, experiments",
    [
        ((), ["quadruped"], ["quadruped"]),
        (("ROBOT=crawler",), ["crawler"], ["crawler"]),
        (("ROBOT=all",), ["all"], ["two_wheeler", "quadruped", "crawler"]),
        (("ROBOT=two_wheeler crawler_fl2_up",), ["two_wheeler", "crawler_fl2_up"], ["two_wheeler", "crawler_fl2_up"]),
        (("ROBOT=snake7_tilt",), ["snake7_tilt"], ["snake7_tilt"]),
    ],
)
def test_make_evolve_passes_its_names_to_the_command_line_unchanged(args, words, experiments):
    """A name means in make what it means to `fgrn-warp evolve`: make passes ROBOT on as it
    is, and the command line alone expands `all`."""
    command = dry_run("evolve", *args)
    at = command.index("evolve") + 1
    assert command[at:] == words
    assert experiment_names(words) == experiments


def test_make_and_the_command_line_give_the_crawler_the_same_config():
    """`make evolve ROBOT=crawler` and `fgrn-warp evolve crawler` run one experiment: the
    both-arms-down crawler on Newton's Featherstone, under one name."""
    command = dry_run("evolve", "ROBOT=crawler")
    from_make = build_parser().parse_args(command[command.index("evolve") :])
    from_cli = build_parser().parse_args(["evolve", "crawler"])
    configs = [config_from_args(args, "crawler") for args in (from_make, from_cli)]
    assert configs[0].to_dict() == configs[1].to_dict()
    assert configs[0].name == "crawler" and configs[0].robot == "crawler_both_arms_down"
    assert configs[0].simulation["backend"] == "newton_featherstone"


def test_failure_starts_from_the_crawlers_runs():
    out = subprocess.run(
        ["make", "--no-print-directory", "-C", str(ROOT), "failure", "FAILURE_FROM="],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "none match runs/crawler-*" in out.stderr
