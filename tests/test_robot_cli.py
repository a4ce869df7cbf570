"""`robot show` / `robot drive` (fgrn_warp/robot/cli.py) through argparse, in-process."""

from __future__ import annotations

import importlib.util
import re

import pytest

from fgrn_warp.errors import ConfigError
from fgrn_warp.robot import cli


def _run(argv: list[str]) -> int:
    from fgrn_warp.cli import main

    return main(argv)


def test_show_lists_modules_groups_and_features(capsys):
    assert _run(["robot", "show", "crawler", "--tilt"]) == 0
    out = capsys.readouterr().out
    for name in ("Spline", "fa1", "fa2", "fl1", "fl2"):
        assert name in out
    assert "fa2:3 - fl2:0" in out
    assert "body 3: fa2_N, fl2_N" in out
    assert "inputs=[1 1 0 0 0 0 0 0 0 0]" in out  # fl2: connector 0 mated, tilt 0


def test_show_bad_robot(capsys, tmp_path):
    assert _run(["robot", "show", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert "packaged robots: crawler, crawler_both_arms_down, quadruped, snake7, two_wheeler" in err and "path" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("modules:\n  - {name: a, lattice: [0, 0, 0], orientation: '+z/0', colour: red}\n")
    assert _run(["robot", "show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "'a'" in err and "colour" in err


def test_parse_commands():
    names = ["axle", "wheel1", "wheel2"]
    assert cli.parse_commands("wheel1=left,wheel2=right", names) == [0, -1, 1]
    assert cli.parse_commands("axle=stop, wheel2=-1", names) == [0, 0, -1]
    with pytest.raises(ConfigError, match="no module named 'wheel3'"):
        cli.parse_commands("wheel3=left", names)
    with pytest.raises(ConfigError, match="unknown command"):
        cli.parse_commands("wheel1=forward", names)
    with pytest.raises(ConfigError, match="MODULE="):
        cli.parse_commands("wheel1", names)


@pytest.mark.parametrize("commands", ["wheel1=left,wheel2=right", "wheel1=right,wheel2=left"])
def test_drive_prints_velocity(capsys, commands):
    assert _run(["robot", "drive", "two_wheeler", "--commands", commands, "--seconds", "3", "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"^velocity: ([0-9.]+) m/s$", out, re.M)
    assert m, out
    # Issue 14: forwards and backwards the tyres roll at >= 95 % of the rolling limit.
    assert 0.0575 <= float(m.group(1)) < 0.0605


def test_drive_on_another_engine(capsys):
    # docs/fidelity.md: `--set simulation.KEY=VALUE` picks the engine (and its settings).
    argv = ["robot", "drive", "two_wheeler", "--commands", "wheel1=left,wheel2=right", "--seconds", "3"]
    assert _run([*argv, "--device", "cpu", "--set", "simulation.backend=newton_featherstone"]) == 0
    out = capsys.readouterr().out
    assert "(newton_featherstone)" in out
    m = re.search(r"^velocity: ([0-9.]+) m/s$", out, re.M)
    assert m and 0.85 * 0.0605 < float(m.group(1)) < 0.0605, out


@pytest.mark.skipif(importlib.util.find_spec("pxr") is not None, reason="usd-core installed")
def test_drive_usd_without_usd_core(capsys, tmp_path):
    assert _run(["robot", "drive", "two_wheeler", "--commands", "wheel1=left", "--usd", str(tmp_path / "x.usd")]) == 2
    assert "pip install usd-core" in capsys.readouterr().err
