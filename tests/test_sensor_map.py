"""`python -m fgrn_warp sensor-map RUN_DIR…`: how well each run's best output follows
each tilt input, linearly, from a recorded trace (the sequel's finding); the fit, the
verdict, the record and the table, nothing written on bad input."""

import json

import numpy as np
import pytest
from evolving import physics, run_to_end

from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import SensorMap
from fgrn_warp.experiments.sensor_map import FOLLOWS_R2, fit_module, sensor_map_of
from fgrn_warp.sim.episode import EpisodeEvaluator

TINY = {"runs": 2, "ga.population": 3, "ga.children": 2, "ga.generations": 1, "device": "cpu"}


def test_the_fit_finds_the_one_sensor_an_output_follows():
    rng = np.random.default_rng(3)
    sensors = rng.uniform(0, 1, size=(40, 3))
    single, together = fit_module(-120 * sensors[:, 1] + 40, sensors)
    assert single[1] == pytest.approx(1.0) and together == pytest.approx(1.0)
    assert max(single[0], single[2]) < 0.3
    mixed = sensors[:, 0] + sensors[:, 2]
    single, together = fit_module(mixed, sensors)
    assert max(single) < 0.8 and together == pytest.approx(1.0)  # two sensors: no single axis says it
    assert fit_module(np.full(40, 7.0), sensors) is None  # a still output has no R²
    single, _ = fit_module(sensors[:, 0], np.column_stack([sensors[:, 0], np.full(40, 0.5)]))
    assert single == [pytest.approx(1.0), 0.0]  # an input that never changes explains nothing


def test_the_verdict_is_the_mean_best_single_axis_r2_over_the_moving_modules():
    rng = np.random.default_rng(5)
    d, m = 30, 3
    names = ["const", *(f"conn{k}" for k in range(8)), "tilt_x", "tilt_y", "tilt_z"]
    inputs = np.zeros((2, d, m, len(names)))
    inputs[..., 9:] = rng.uniform(0, 1, size=(2, d, m, 3))
    outputs = np.zeros((2, d, m))
    outputs[0, :, 0] = 200 * inputs[0, :, 0, 11]  # run 0: m0 follows z, m1 follows z, m2 still
    outputs[0, :, 1] = -50 * inputs[0, :, 1, 11]
    outputs[1] = rng.normal(size=(d, m))  # run 1: noise
    runs = sensor_map_of(outputs, inputs, names, ("a", "b", "c"))
    assert runs[0]["moving"] == 2 and runs[0]["modules"]["c"] is None
    assert runs[0]["axis"] == "z" and runs[0]["mean_best_r2"] == pytest.approx(1.0)
    assert runs[0]["follows_one_sensor"] and not runs[1]["follows_one_sensor"]
    assert runs[1]["mean_best_r2"] < FOLLOWS_R2 and runs[1]["moving"] == 3


@pytest.fixture(scope="module")
def folder(tmp_path_factory, warp_cpu):
    config = with_trial_seconds(load_experiment("snake7_tilt", values=TINY), 7.5)
    evolution = physics(config, tmp_path_factory.mktemp("runs"))
    run_to_end(evolution)
    return evolution.folder


def test_sensor_map_writes_the_table_and_the_record_of_the_traced_bests(folder, capsys):
    assert main(["sensor-map", str(folder), "--device", "cpu"]) == 0
    out = capsys.readouterr().out
    report = folder / "report"
    assert {"sensor_map.md", "sensor_map.json"} <= {p.name for p in report.iterdir()}
    table = (report / "sensor_map.md").read_text()
    assert "| run | velocity | moving modules | R²(x) | R²(y) | R²(z) |" in table and table in out
    record = SensorMap.from_dict(json.loads((report / "sensor_map.json").read_text()))
    assert record.folder == folder.name and record.axes == ("x", "y", "z") and len(record.runs) == 2
    # Run 1 against its best traced alone, with the folder's own settings.
    best = rf.BestOfRun.read(rf.best_path(folder, 1))
    config = rf.read_config(folder)
    alone = EpisodeEvaluator(
        "snake7", trial=config.trial.to_dict(), device="cpu", sensors=config.sensors.to_dict(), options=config.fgrn
    ).run([best.genome])
    assert record.runs[1]["velocity"] == float(alone.velocity[0])
    assert record.runs[1]["velocity"] == pytest.approx(best.velocity, abs=1e-12)
    expected = sensor_map_of(alone.outputs, alone.inputs, alone_names(config), record.modules)[0]
    assert record.runs[1]["modules"] == expected["modules"]


def alone_names(config):
    return ["const", *(f"conn{k}" for k in range(8)), *(f"tilt_{a}" for a in config.sensors.tilt_axes)]


def test_a_folder_without_tilt_every_step_writes_nothing(tmp_path, capsys, warp_cpu):
    config = with_trial_seconds(load_experiment("snake7", values=TINY | {"runs": 1}), 3.0)
    evolution = physics(config, tmp_path)
    run_to_end(evolution)
    before = sorted(p.name for p in evolution.folder.iterdir())
    assert main(["sensor-map", str(evolution.folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "field 'sensors.tilt' is 'off'" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in evolution.folder.iterdir()) == before
    assert main(["sensor-map", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err
