"""Every config field, given a wrong-typed value on the command line, is refused with
one line that names the key and what it expects, exit status 2, nothing written."""

from __future__ import annotations

import dataclasses

import pytest

from fgrn_warp.cli import main
from fgrn_warp.config import GAParams, GenomeSettings
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.sim.config import SimConfig
from fgrn_warp.sim.trial import Trial


def _wrong(value) -> str:
    """A value of the wrong type for a field whose default is `value`."""
    if isinstance(value, bool):
        return "maybe"
    if isinstance(value, (int, float)):
        return "abc"
    return "[1, 2]"  # a list where a string is expected


def _fields():
    cases = [
        ("seed", "abc"),
        ("runs", "abc"),
        ("device", "[1]"),
        ("failed_modules", "abc"),
        ("name", "[1]"),
        ("robot", "[1]"),
        ("continue_from", "abc"),
        ("evaluation.workers", "abc"),
    ]
    for section, cls in (
        ("ga", GAParams),
        ("genome", GenomeSettings),
        ("trial", Trial),
        ("fgrn", FgrnOptions),
        ("simulation", SimConfig),
    ):
        for f in dataclasses.fields(cls):
            cases.append((f"{section}.{f.name}", _wrong(getattr(cls(), f.name))))
    return cases


@pytest.mark.parametrize("key, value", _fields(), ids=[k for k, _ in _fields()])
def test_a_wrong_typed_value_is_one_line_naming_the_key(tmp_path, capsys, key, value):
    out = tmp_path / "runs"
    code = main(["evolve", "two_wheeler", "--out", str(out), "--quiet", "--set", f"{key}={value}"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    leaf = key.rsplit(".", 1)[-1]
    assert f"'{key}'" in err or f"'{leaf}'" in err, err
    assert any(word in err for word in ("must be", "expected", "must hold", "may hold", "not a", "unknown")), err
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("simulation.tolerance", "1e-6", 1e-6),
        ("ga.mutation_rate", "2e-2", 0.02),
        ("fgrn.command_threshold", "5E-2", 0.05),
    ],
)
def test_scientific_notation_is_a_number(key, value, expected):
    from fgrn_warp.config import load_experiment

    config = load_experiment("two_wheeler", [f"{key}={value}"])
    section, leaf = key.split(".")
    got = config.simulation[leaf] if section == "simulation" else getattr(getattr(config, section), leaf)
    assert got == expected and isinstance(got, float)
