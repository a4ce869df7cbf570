"""Every figure on the engine that made it (fgrn_warp.engines): a record holding a genome
says the simulation it was measured with, the commands that run it again use it unless
`--backend` names another engine, and their output names the engine used."""

import json
from pathlib import Path

import pytest
import yaml

from fgrn_warp import evaluators
from fgrn_warp.cli import main
from fgrn_warp.engines import on_backend, record_simulation
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import load_genome, save_genome
from fgrn_warp.sim.config import SimConfig

ROOT = Path(__file__).resolve().parents[1]
CRAWLER = ROOT / "docs/results/crawler-newton-20261221/crawler_both_arms_down-20261221-114054-s1"


def test_a_best_json_from_before_0_2_0_is_measured_on_its_run_folders_engine():
    path = CRAWLER / "run-04" / "best.json"
    record = json.loads(path.read_text())
    assert "simulation" not in record  # written before best.json recorded it
    assert record_simulation(record, path) == {"backend": "newton_featherstone", "mass_matrix_every": 5}
    assert record_simulation({"format": "fgrn-genome/1"}, path) is None  # a bare genome says nothing
    assert record_simulation(None, path) is None


def test_a_new_best_json_records_its_simulation(tmp_path, monkeypatch):
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    argv = ["evolve", "crawler", "--runs", "1", "--pop", "3", "--generations", "1", "--out", str(tmp_path)]
    assert main([*argv, "--quiet"]) == 0
    (folder,) = tmp_path.iterdir()
    config = yaml.safe_load((folder / "config.yaml").read_text())
    best = json.loads((folder / "run-00" / "best.json").read_text())
    crawler = {"backend": "newton_featherstone", "mass_matrix_every": 5, "tile_gemm": True}
    assert best["simulation"] == config["simulation"] == crawler
    assert record_simulation(best, folder / "run-00" / "best.json") == config["simulation"]


def test_another_engine_keeps_the_common_settings_and_drops_the_other_engines():
    recorded = {"backend": "newton_featherstone", "mass_matrix_every": 5, "friction": 0.7}
    assert on_backend(recorded, None) == recorded
    # mass_matrix_every is Featherstone's own: XPBD does not honour it (SimConfig refuses it there).
    xpbd = {"backend": "newton_xpbd", "friction": 0.7}
    assert on_backend(recorded, "newton_xpbd") == xpbd
    SimConfig.from_dict(xpbd, source="x")
    mujoco = on_backend(recorded, "mujoco_batch")
    assert mujoco == {"friction": 0.7, "backend": "mujoco_batch"}
    assert SimConfig.from_dict(mujoco).friction == 0.7
    assert on_backend({"impratio": 1.0}, "newton_xpbd") == {"backend": "newton_xpbd"}
    assert on_backend(None, None) == {}


def _evaluate(capsys, *argv):
    assert main(["evaluate", *argv, "--device", "cpu", "--seconds", "3"]) == 0, capsys.readouterr().err
    return capsys.readouterr().out


def test_evaluate_takes_the_champions_robot_and_engine_and_names_it(capsys, warp_cpu):
    out = _evaluate(capsys, "two_wheeler")  # no --robot: the champion names its robot
    assert "robot two_wheeler" in out and "engine mujoco_warp (MuJoCo-Warp, as recorded)" in out
    out = _evaluate(capsys, "two_wheeler", "--backend", "mujoco_batch")
    assert "engine mujoco_batch (MuJoCo C batch, --backend)" in out
    assert main(["evaluate", "two_wheeler", "--device", "cpu", "--seconds", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["backend"] == "mujoco_warp"


def test_evaluate_of_a_bare_genome_says_its_engine_is_the_default(tmp_path, capsys, warp_cpu):
    path = tmp_path / "genome.json"
    save_genome(load_genome("two_wheeler"), path)
    out = _evaluate(capsys, str(path), "--robot", "two_wheeler")
    assert "engine mujoco_batch (MuJoCo C batch, the default: the genome file records no simulation)" in out


def test_evaluate_needs_a_robot_only_for_a_bare_genome(tmp_path, capsys):
    from fgrn_warp.sim.cli import genome_robot, own_robot

    path = tmp_path / "genome.json"
    save_genome(load_genome("two_wheeler"), path)
    assert main(["evaluate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: a bare genome file names no robot; give --robot")
    record = {"robot": "two_wheeler", "simulation": {"backend": "mujoco_warp"}}
    assert genome_robot(None, record, path) == "two_wheeler" and genome_robot("quadruped", record, path) == "quadruped"
    # On another robot than its own (as replay allows), the record's simulation does not apply.
    assert own_robot("two_wheeler", record) and not own_robot("quadruped", record) and not own_robot("x", None)


@pytest.mark.slow
def test_evaluate_reproduces_the_committed_default_crawlers_best_on_its_engine(capsys, warp_cpu):
    """The check of issue 47: the committed crawler's best, evaluated as its file says, gives
    the velocity its run recorded, on Newton's Featherstone (MuJoCo gave another figure)."""
    path = CRAWLER / "run-04" / "best.json"
    recorded = json.loads(path.read_text())["velocity"]
    assert main(["evaluate", str(path), "--device", "cpu", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["backend"] == "newton_featherstone"
    assert result["velocity"] == pytest.approx(recorded, rel=1e-9)


def test_replay_runs_the_recorded_engine_unless_told_and_names_it(capsys, warp_cpu):
    assert main(["replay", "two_wheeler", "--seconds", "3"]) == 0
    assert "engine mujoco_warp (MuJoCo-Warp, as recorded)" in capsys.readouterr().out
    assert main(["replay", "two_wheeler", "--seconds", "3", "--backend", "mujoco_batch"]) == 0
    assert "engine mujoco_batch (MuJoCo C batch, --backend)" in capsys.readouterr().out
