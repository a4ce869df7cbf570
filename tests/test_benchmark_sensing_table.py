"""benchmarks/sensing_table.py: the README's "Beyond the paper" table, read from the
committed records of the snake and its blind twin (docs/results/sensing-20261221)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SENSING = ROOT / "docs" / "results" / "sensing-20261221"
BLIND, TILT = (next(SENSING.glob(pattern)) for pattern in ("snake7-*", "snake7_tilt-*"))


@pytest.fixture(scope="module")
def sensing_table():
    spec = importlib.util.spec_from_file_location("bench_sensing_table", ROOT / "benchmarks" / "sensing_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_row_is_the_records_figures(sensing_table):
    cells = sensing_table.row(sensing_table.record(BLIND), sensing_table.record(TILT))
    blind = [r["velocity"] for r in json.loads((BLIND / "reevaluated.json").read_text())["runs"]]
    assert cells[0] == "`snake7_tilt`"
    assert cells[1] == f"{np.mean(blind):.4f} ± {np.std(blind, ddof=1):.4f}"
    assert float(cells[3]) > 1  # the sensing snake is the faster one
    # the robustness column is robustness.md's last row (after intact, 1), averaged over the modules
    last = (BLIND / "report" / "robustness.md").read_text().splitlines()
    shares = [float(x) for x in next(line for line in last if line.startswith("| mean share")).split("|")[4:-1]]
    assert cells[5].startswith(f"{np.mean(shares):.2f} (")
    assert f"{min(shares):.2f})" in cells[5]
    assert cells[7].endswith("of 10 (y)")  # the sensor map's runs that follow one sensor, all on y
    assert sensing_table.follows(BLIND) == "–"  # a blind folder has no sensor map


def test_the_table_has_a_row_per_pair(sensing_table):
    blind, tilt = sensing_table.record(BLIND), sensing_table.record(TILT)
    lines = sensing_table.table([(blind, tilt), (blind, blind)]).splitlines()
    assert len(lines) == 4 and lines[0].count("|") == len(sensing_table.COLUMNS) + 1
    assert "| 1.00 | 0.0 |" in lines[3]  # a folder against itself


@pytest.mark.parametrize("arg", ["foo", f"{BLIND}:", f"{BLIND}:{ROOT / 'docs'}"])
def test_a_bad_pair_is_one_usage_error(sensing_table, capsys, arg):
    with pytest.raises(SystemExit) as stop:
        sensing_table.main([arg])
    assert stop.value.code == 2 and "error: argument BLIND:SENSING" in capsys.readouterr().err
