"""Short evolutions with the real episode evaluator on the CPU (the default backend,
MuJoCo-Warp): reproducible bit for bit from the seed, better than their first
generation, run 0 the same whether or not another run shares its batch, and an
interrupted run resumed to the uninterrupted result, also with the MuJoCo C backend
(whose results depend on a robot's slot in the batch, the same on resume)."""

import json

import pytest
from evolving import physics, run_to_end

from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.evolution import resume_evolution

TINY = {
    "runs": 1,
    "seed": 1,
    "device": "cpu",
    "ga.population": 6,
    "ga.children": 4,
    "ga.generations": 5,
    "evaluation.workers": 1,
}  # one process: tests/test_workers.py covers the workers


def tiny(**values):
    return with_trial_seconds(load_experiment("two_wheeler", values={**TINY, **values}), 3.0)


def history(evolution, run=0):
    return [
        {k: v for k, v in row.items() if k != "evaluations_per_s"} for row in evolution.history if row["run"] == run
    ]


def best(evolution, run=0):
    return json.loads((evolution.folder / f"run-{run:02d}" / "best.json").read_text())


@pytest.fixture(scope="module")
def whole(tmp_path_factory, warp_cpu):
    return run_to_end(physics(tiny(), tmp_path_factory.mktemp("whole")))


def test_reproducible_from_its_seed_and_better_than_generation_0(whole, tmp_path):
    again = run_to_end(physics(tiny(), tmp_path))
    assert history(again) == history(whole)
    assert best(again) == best(whole)
    rows = history(whole)
    # Under the default rules a generation-0 two-wheeler often drives straight already,
    # at the most a 3 s trial allows: selection shows in the population's mean.
    assert rows[-1]["mean"] > 2 * rows[0]["mean"]
    # The best ever is the best any generation's population held, and best.json records it.
    assert rows[-1]["best_ever"] == max(r["best"] for r in rows) == best(whole)["velocity"]


def test_run_0_does_not_depend_on_a_second_run_in_its_batch(whole, tmp_path):
    two = run_to_end(physics(tiny(runs=2), tmp_path))
    assert history(two, 0) == history(whole)
    assert best(two, 0) == best(whole)


def test_interrupted_and_resumed_equals_uninterrupted(whole, tmp_path):
    stopped = run_to_end(physics(tiny(), tmp_path), stop_after=2)
    assert not stopped.complete
    resumed = run_to_end(resume_evolution(stopped.folder, make_evaluator))
    assert history(resumed) == history(whole)
    assert best(resumed) == best(whole)


def test_mujoco_c_interrupted_and_resumed_equals_uninterrupted(tmp_path, warp_cpu):
    config = tiny(**{"simulation.backend": "mujoco_cpu", "runs": 2})
    uninterrupted = run_to_end(physics(config, tmp_path / "whole"))
    stopped = run_to_end(physics(config, tmp_path / "cut"), stop_after=1)
    resumed = run_to_end(resume_evolution(stopped.folder, make_evaluator))
    for run in (0, 1):
        assert history(resumed, run) == history(uninterrupted, run)
        assert best(resumed, run) == best(uninterrupted, run)
    assert max(r["best_ever"] for r in uninterrupted.history) > 0
