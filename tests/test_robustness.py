"""`python -m fgrn_warp robustness RUN_DIR…`: each run's best with each module failed in
the middle of the trial, against intact; a table, a heat map and the record in the run
folder's report folder, nothing written on bad input."""

import json

import numpy as np
import pytest
from evolving import physics, run_to_end

from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import Robustness
from fgrn_warp.sim.episode import EpisodeEvaluator

TINY = {"runs": 2, "ga.population": 3, "ga.children": 2, "ga.generations": 1, "device": "cpu"}


@pytest.fixture(scope="module")
def folder(tmp_path_factory, warp_cpu):
    config = with_trial_seconds(load_experiment("snake7_tilt", values=TINY), 4.5)
    evolution = physics(config, tmp_path_factory.mktemp("runs"))
    run_to_end(evolution)
    return evolution.folder


def test_robustness_writes_the_table_the_heat_map_and_the_record(folder, capsys):
    assert main(["robustness", str(folder), "--at-s", "2", "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    assert f"{folder}: engine mujoco_batch (MuJoCo C batch, as recorded)" in out  # the folder's engine, named
    report = folder / "report"
    assert {p.name for p in report.iterdir()} == {"robustness.md", "robustness.json", "robustness.png"}
    table = (report / "robustness.md").read_text()
    assert "| run | best.json | intact | m1 failed |" in table and "mean share of intact" in table and table in out
    record = Robustness.from_dict(json.loads((report / "robustness.json").read_text()))
    assert record.modules == tuple(f"m{k}" for k in range(1, 8)) and record.at_s == 2.0 and len(record.runs) == 2
    assert record.folder == folder.name  # no path in a record
    assert record.retained().shape == (7, 2)
    # One entry against the same trial run alone: the best of run 1 with m3 failing at 2 s.
    best = rf.BestOfRun.read(rf.best_path(folder, 1))
    config = rf.read_config(folder)
    alone = EpisodeEvaluator(
        "snake7",
        trial=config.trial.to_dict(),
        device="cpu",
        sensors=config.sensors.to_dict(),
        options=config.fgrn,
        failed_modules=["m3"],
        failure_at_s=2.0,
    ).run([best.genome])
    assert record.runs[1]["failed"]["m3"] == float(alone.velocity[0])
    assert record.runs[1]["intact"] == pytest.approx(best.velocity, abs=1e-12)
    assert np.isfinite(record.retained()).any()


def test_a_failure_time_outside_a_folders_trial_writes_nothing(folder, capsys):
    assert main(["robustness", str(folder), "--at-s", "4.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --at-s 4.5: outside the trial of") and len(err.strip().splitlines()) == 1


def test_a_folder_that_is_not_a_run_folder(tmp_path, capsys):
    assert main(["robustness", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert not (tmp_path / "nowhere").exists()
