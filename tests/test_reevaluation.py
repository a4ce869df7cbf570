"""Each run's best re-evaluated alone on the CPU (`reevaluate`, `report --reevaluate`):
on the CPU the default backend reproduces what the run recorded; the report cites it
and drops it once a run has found a better genome."""

from __future__ import annotations

import json
import math

import pytest
from evolving import physics, run_to_end

from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment
from fgrn_warp.errors import RunFolderError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.reevaluation import reevaluate
from fgrn_warp.report.records import load_run_folder
from fgrn_warp.report.run_report import write_report
from fgrn_warp.sim.episode import EpisodeEvaluator

VALUES = {"runs": 2, "seed": 3, "ga.population": 3, "ga.children": 2, "ga.generations": 2}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, warp_cpu):
    from fgrn_warp.config import with_trial_seconds

    config = with_trial_seconds(load_experiment("two_wheeler", values=VALUES), 3.0)
    return run_to_end(physics(config, tmp_path_factory.mktemp("runs"))).folder


def test_reevaluated_on_the_cpu_gives_what_the_run_recorded_there(run_dir):
    record = reevaluate(run_dir, workers=1)
    bests = [b for _, b in rf.read_bests(run_dir)]
    assert [r["run"] for r in record.runs] == [0, 1]
    # The run evaluated on the CPU's default backend: each genome's velocity is the same
    # alone as in its batch, so the re-evaluation is the recorded best bit for bit.
    assert [r["velocity"] for r in record.runs] == [b.velocity for b in bests]
    assert record.backend == "MuJoCo C batch" and rf.read_config(run_dir).simulation["backend"] == "mujoco_batch"
    again = rf.Reevaluation.read(run_dir)
    assert again == record and again.matches(bests)
    assert again.velocities() == [b.velocity for b in bests]


def test_report_cites_the_reevaluation_and_drops_a_stale_one(run_dir, tmp_path):
    reevaluate(run_dir, workers=1)
    bests = [b for _, b in rf.read_bests(run_dir)]
    text = write_report([run_dir], tmp_path / "report").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| two-wheeler"))
    mean = sum(b.velocity for b in bests) / 2
    assert row.count(f"| {mean:.4f} |") == 2  # recorded and re-evaluated agree on the CPU
    assert "Not re-evaluated yet" not in text
    assert load_run_folder(run_dir).reevaluation is not None

    # A run that has found another best since: the record no longer applies.
    path = rf.best_path(run_dir, 1)
    saved = path.read_text()
    try:
        data = json.loads(saved)
        data["genome"]["genes"][0]["affinity"] += 1.0
        path.write_text(json.dumps(data))
        assert load_run_folder(run_dir).reevaluation is None
        text = write_report([run_dir], tmp_path / "stale").read_text()
        row = next(line for line in text.splitlines() if line.startswith("| two-wheeler"))
        assert "| – | – |" in row and f"Not re-evaluated yet (–): `{run_dir}`" in text
    finally:
        path.write_text(saved)


def test_the_command_skips_a_current_record_and_refuses_a_non_run_folder(run_dir, tmp_path, capsys):
    reevaluate(run_dir, workers=1)
    assert main(["reevaluate", str(run_dir), "--workers", "1"]) == 0
    assert "re-evaluated already" in capsys.readouterr().out
    with pytest.raises(RunFolderError, match="not a run folder"):
        reevaluate(tmp_path)
    assert main(["reevaluate", str(tmp_path)]) == 2
    assert "config.yaml is missing" in capsys.readouterr().err
    # The report's --reevaluate passes over a stray folder as the report does.
    stray = tmp_path / "stray"
    stray.mkdir()
    assert main(["report", "--reevaluate", "--workers", "1", str(run_dir), str(stray), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr()
    assert "re-evaluated already" in out.out and f"skipped: {stray}" in out.err
    assert "Not re-evaluated yet" not in (tmp_path / "report.md").read_text()


def test_a_corrupt_record_is_an_error_naming_the_file(run_dir, tmp_path):
    folder = tmp_path / "copy"
    folder.mkdir()
    (folder / rf.REEVALUATED).write_text('{"format": "fgrn-reevaluation/1", "runs": [{"run": 0}]}')
    with pytest.raises(RunFolderError, match=r"reevaluated.json: corrupt re-evaluation record"):
        rf.Reevaluation.read(folder)
    (folder / rf.REEVALUATED).write_text("[1, 2")
    with pytest.raises(RunFolderError, match=r"reevaluated.json: unreadable"):
        rf.Reevaluation.read(folder)
    (folder / rf.REEVALUATED).write_text('{"format": "other/1"}')
    with pytest.raises(RunFolderError, match=r"format 'other/1'"):
        rf.Reevaluation.read(folder)


def test_another_backend_is_re_evaluated_and_named_in_the_record(run_dir, capsys):
    try:
        assert main(["reevaluate", str(run_dir), "--workers", "1", "--backend", "mujoco_cpu"]) == 0
        record = rf.Reevaluation.read(run_dir)
        assert record.backend == "MuJoCo C" and record.matches([b for _, b in rf.read_bests(run_dir)])
        # Each best alone on MuJoCo C, as an evaluator of that backend gives it.
        config = rf.read_config(run_dir)
        alone = EpisodeEvaluator(
            config.robot, sim={**config.simulation, "backend": "mujoco_cpu"}, trial=config.trial.to_dict(), device="cpu"
        )
        for r, (_, best) in zip(record.runs, rf.read_bests(run_dir)):
            expected = alone.run([best.genome], options=best.fgrn).velocity[0]
            assert math.isfinite(r["velocity"]) and r["velocity"] == expected
        assert "bests re-evaluated on cpu (MuJoCo C)" in capsys.readouterr().out
        # The same backend again: current. The folder's own (no --backend): any current record is.
        assert main(["reevaluate", str(run_dir), "--workers", "1", "--backend", "mujoco_cpu"]) == 0
        assert main(["reevaluate", str(run_dir), "--workers", "1"]) == 0
        assert capsys.readouterr().out.count("re-evaluated already (cpu, MuJoCo C)") == 2
        # On MuJoCo-Warp (the default before the MuJoCo C batch): a MuJoCo C record is not current there.
        assert main(["reevaluate", str(run_dir), "--workers", "1", "--backend", "mujoco_warp"]) == 0
        assert "bests re-evaluated on cpu (MuJoCo-Warp)" in capsys.readouterr().out
        assert rf.Reevaluation.read(run_dir).backend == "MuJoCo-Warp"
    finally:
        reevaluate(run_dir, workers=1)  # the fixture's folder as the other tests expect it
    with pytest.raises(SystemExit):
        main(["reevaluate", str(run_dir), "--backend", "bullet"])
