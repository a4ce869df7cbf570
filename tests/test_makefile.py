"""The Makefile's robot names: what `make evolve ROBOT=…` and `make failure` run (dry runs)."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")


def dry_run(*args: str) -> list[str]:
    """The words of the last command `make -n` would run (the install steps, if any, come before it)."""
    out = subprocess.run(
        ["make", "-n", "--no-print-directory", "-C", str(ROOT), *args], capture_output=True, text=True, check=True
    )
    return out.stdout.strip().splitlines()[-1].split()


@pytest.mark.parametrize(
    "args, experiments",
    [
        ((), ["quadruped"]),
        (("ROBOT=crawler",), ["crawler_both_arms_down"]),
        (("ROBOT=all",), ["two_wheeler", "quadruped", "crawler_both_arms_down"]),
        (("ROBOT=two_wheeler crawler", "CRAWLER=crawler"), ["two_wheeler", "crawler"]),
        (("ROBOT=snake7_tilt",), ["snake7_tilt"]),
    ],
)
def test_evolve_runs_the_adopted_crawler(args, experiments):
    command = dry_run("evolve", *args)
    at = command.index("evolve") + 1
    assert command[at:] == experiments


def test_failure_starts_from_the_adopted_crawlers_runs():
    out = subprocess.run(
        ["make", "--no-print-directory", "-C", str(ROOT), "failure", "FAILURE_FROM="],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "none match runs/crawler_both_arms_down-*" in out.stderr
