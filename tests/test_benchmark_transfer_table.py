"""benchmarks/transfer_table.py: the transfer table of docs/experiments.md, each Experiment 1
best on every engine as the share of its own engine's speed. The committed records' own
column is the folders' committed re-evaluation (the CPU is deterministic), and the table
is their shares."""

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import tool

ROOT = Path(__file__).resolve().parents[1]
RECORDS = sorted((ROOT / "benchmarks" / "results" / "transfer-table").glob("*.json"))


@pytest.fixture(scope="module")
def transfer_table():
    return tool("transfer_table", "benchmarks")


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: p.stem)
def test_a_records_own_engine_is_its_folders_reevaluation(path, transfer_table):
    record = json.loads(path.read_text())
    folder = ROOT / record["folder"]
    assert record["own"] == transfer_table.own_engine(folder)
    assert set(record["velocities"]) == {record["own"], *transfer_table.ENGINES}
    reevaluated = folder / "reevaluated.json"
    if reevaluated.is_file():  # made on the folder's engine on the CPU: the same trial, the same bits
        runs = json.loads(reevaluated.read_text())["runs"]
        assert record["velocities"][record["own"]] == [r["velocity"] for r in runs]


def test_the_table_is_the_shares_of_the_own_speed(transfer_table, tmp_path, monkeypatch):
    record = {
        "folder": "x",
        "robot": "quadruped",
        "runs": 3,
        "own": "mujoco_batch",
        "velocities": {
            "mujoco_batch": [0.02, 0.01, 0.04],
            "mujoco_warp": [0.01, 0.01, None],  # an invalid trial keeps nothing
            "newton_featherstone": [0.02, 0.02, 0.02],
        },
    }
    kept = transfer_table.shares(record)
    assert kept["mujoco_warp"].tolist() == [0.5, 1.0, 0.0] and kept["newton_featherstone"].tolist() == [1.0, 2.0, 0.5]
    monkeypatch.setattr(transfer_table, "RESULTS", tmp_path)
    (tmp_path / "quadruped-plain.json").write_text(json.dumps(record))
    row = transfer_table.markdown().splitlines()[-1]
    s = kept["mujoco_warp"]
    assert row.startswith("| quadruped-plain (3) | mujoco_batch | 0.0233 ± 0.0153 | 1 (own) | ")
    assert f"{s.mean():.2f} ± {s.std(ddof=1):.2f} (0.00–1.00)" in row and "1.17 ± 0.76 (0.50–2.00)" in row
    assert np.isclose(np.mean([0.02, 0.01, 0.04]), 0.0233, atol=1e-4)
