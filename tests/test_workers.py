"""Evaluation over worker processes and Ray: the same numbers as one process, bit for
bit on the CPU (every robot is its own world), resumable, and clear when a worker dies."""

from __future__ import annotations

import csv
import os
import time

import pytest
import worker_faults
from evolving import physics, run_to_end

from fgrn_warp import evaluation as E
from fgrn_warp import workers as W
from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.errors import WorkerError
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.evolution import resume_evolution, start_evolution

TINY = {"runs": 2, "seed": 3, "device": "cpu", "ga.population": 4, "ga.children": 2, "ga.generations": 3}


def tiny(workers):
    config = load_experiment("two_wheeler", values={**TINY, "evaluation.workers": workers})
    return with_trial_seconds(config, 3.0)


def rows(folder):
    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "evaluations_per_s"} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory, warp_cpu):
    return run_to_end(physics(tiny(1), tmp_path_factory.mktemp("one"))).folder


def test_slices_cover_the_batch_in_order():
    assert W.slices(5, 2) == [(0, 2), (2, 5)] or W.slices(5, 2) == [(0, 3), (3, 5)]
    assert W.slices(3, 8) == [(0, 1), (1, 2), (2, 3)]
    assert sum(b - a for a, b in W.slices(160, 7)) == 160
    assert E.default_workers("cuda:0") == 1 and E.default_workers("cpu") >= 1
    for bad in ("0", "-2", "x", "1.5", True):
        with pytest.raises(ValueError, match="positive integer, 'gpus', 'ray'"):
            E.parse_workers(bad)
    assert E.parse_workers("ray://head:10001") == "ray://head:10001" and E.parse_workers(None) is None


def test_two_workers_give_the_same_run_and_resume(one_worker, tmp_path):
    evaluator = make_evaluator(tiny(2))
    assert isinstance(evaluator, W.PoolEvaluator) and "2 worker processes" in evaluator.device_name
    two = run_to_end(start_evolution(tiny(2), tmp_path / "two", evaluator)).folder
    assert rows(two) == rows(one_worker)
    assert (two / "run-01" / "best.json").read_text() == (one_worker / "run-01" / "best.json").read_text()
    cut = run_to_end(start_evolution(tiny(2), tmp_path / "cut", evaluator), stop_after=0).folder
    resumed = resume_evolution(cut, lambda config: make_evaluator(config, 2))
    run_to_end(resumed)
    resumed.evaluator.close()
    evaluator.close()
    assert rows(cut) == rows(one_worker)


@pytest.mark.parametrize(
    "fault, message",
    [(worker_faults.die, "worker process died"), (worker_faults.fail, "a worker's evaluation failed on purpose")],
)
def test_a_failing_worker_is_a_clear_error_and_the_folder_resumes(one_worker, tmp_path, monkeypatch, fault, message):
    evaluator = make_evaluator(tiny(2))
    evolution = start_evolution(tiny(2), tmp_path, evaluator)
    run_to_end(evolution, stop_after=0)
    monkeypatch.setattr(W.PoolEvaluator, "submit", lambda self, g, f, o: self._pool().submit(fault, self.spec, g, f, o))
    with pytest.raises(WorkerError, match=message) as info:
        run_to_end(evolution)
    assert "resumes from its last checkpoint" in str(info.value)
    evaluator.close()
    monkeypatch.undo()
    run_to_end(resume_evolution(evolution.folder, lambda config: make_evaluator(config, 1)))
    assert rows(evolution.folder) == rows(one_worker)


def test_closing_stops_running_slices_at_once(tmp_path):
    # Ctrl-C or SIGTERM to the main process alone: close() must not leave a slice running
    # (the pool's own shutdown would wait for it at interpreter exit, as long as it runs).
    pool = W.PoolEvaluator(E.EvaluatorSpec(robot="two_wheeler"), 2)
    for _ in range(2):
        pool._pool().submit(worker_faults.hang, None, str(tmp_path), None, None)
    processes = list(pool._executor._processes.values())
    deadline = time.monotonic() + 120
    while len(list(tmp_path.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(list(tmp_path.iterdir())) == 2, "the two slices never started"
    pool.close()
    assert len(processes) == 2 and not any(running(p.pid) for p in processes)


def running(pid: int) -> bool:
    # By the pid, not Process.is_alive(): the pool's thread may have reaped the process, and
    # is_alive() then says True for a process that is gone.
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_a_bad_workers_value_is_a_usage_error(tmp_path, capsys):
    from fgrn_warp.cli import main

    with pytest.raises(SystemExit) as info:
        main(["evolve", "two_wheeler", "--workers", "0", "--out", str(tmp_path)])
    assert info.value.code == 2
    expected = "argument --workers: must be a positive integer, 'gpus', 'ray' or 'ray://HOST:PORT', got '0'"
    assert expected in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_ray_gives_the_same_run(one_worker, tmp_path):
    ray = pytest.importorskip("ray", reason="the optional extra fgrn_warp[ray] is not installed")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        evaluator = make_evaluator(tiny("ray"))
        assert isinstance(evaluator, W.RayEvaluator) and "Ray" in evaluator.device_name
        folder = run_to_end(start_evolution(tiny("ray"), tmp_path, evaluator)).folder
        assert rows(folder) == rows(one_worker)
    finally:
        ray.shutdown()


def test_sigterm_stops_a_run_like_ctrl_c_and_it_resumes(one_worker, tmp_path):
    # A cluster scheduler, `timeout` or `kill` sends SIGTERM to the main process alone.
    import signal
    import subprocess
    import sys

    from fgrn_warp.evo.evolution import load_evolution

    argv = ["evolve", "two_wheeler", "--runs", "2", "--seed", "3", "--pop", "4", "--children", "2"]
    argv += ["--generations", "400", "--trial-seconds", "3", "--device", "cpu", "--workers", "2", "--quiet"]
    process = subprocess.Popen(
        [sys.executable, "-m", "fgrn_warp", *argv, "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while not list(tmp_path.glob("*/generations.csv")) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    (folder,) = tmp_path.iterdir()
    assert f"interrupted; continue with: python -m fgrn_warp resume {folder}" in err
    evolution = load_evolution(folder)
    assert 1 <= evolution.generation < 400
    # Its generations are the one-worker run's, as far as it went.
    n = min(3, evolution.generation) * 2  # rows: 2 runs a generation; the one-worker run has 3
    assert rows(folder)[:n] == rows(one_worker)[:n]
