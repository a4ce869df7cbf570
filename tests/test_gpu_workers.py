"""GPU workers (issue 37), on the CPU: the card of each worker, whole runs dealt to the
cards, the bad inputs, and the same numbers from stubbed "cards" (all `cpu` here) as
from one process, bit for bit. The card count comes from `devices.visible_cards`, which
these tests stub to pretend 0, 1, 2 or 8 cards."""

from __future__ import annotations

import csv
import sys
from dataclasses import replace

import numpy as np
import pytest
from evolving import physics, run_to_end

from fgrn_warp import devices as D
from fgrn_warp import evaluators
from fgrn_warp import workers as W
from fgrn_warp.config import load_experiment, with_trial_seconds
from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluatorSpec, parse_workers
from fgrn_warp.evaluators import card_workers, close_evaluators, make_evaluator
from fgrn_warp.evo.cohort import run_side_by_side
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.listeners import Checkpointer
from fgrn_warp.report.run_report import RunReport

TINY = {"runs": 2, "device": "cpu", "ga.population": 3, "ga.children": 2, "ga.generations": 2}
GIB = 2**30


def tiny(seed: int, workers=1):
    config = load_experiment("two_wheeler", values={**TINY, "seed": seed, "evaluation.workers": workers})
    return with_trial_seconds(config, 3.0)


def rows(folder):
    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "evaluations_per_s"} for r in csv.DictReader(f)]


def cards(monkeypatch, n: int, free_gib: float = 80.0) -> None:
    """Pretend `n` visible cards, each with `free_gib` GiB free."""
    monkeypatch.setattr(D, "visible_cards", lambda: n)
    monkeypatch.setattr(D, "card_free_bytes", lambda card: int(free_gib * GIB))


# ---- which worker runs where -------------------------------------------------------------


def test_worker_i_is_on_card_i_mod_the_cards():
    assert [D.card_of_worker(i, 3) for i in range(7)] == [f"cuda:{i % 3}" for i in range(7)]
    assert D.card_of_worker(5, 1) == "cuda:0" and D.card_of_worker(9, 8) == "cuda:1"
    with pytest.raises(ValueError, match="at least one card"):
        D.card_of_worker(0, 0)
    assert parse_workers("gpus") == "gpus"


@pytest.mark.parametrize("n", [1, 2, 8])
def test_gpu_workers_of_stubbed_cards(monkeypatch, n):
    cards(monkeypatch, n)
    every = [f"cuda:{i}" for i in range(n)]
    assert card_workers("gpus", "cuda") == (None if n == 1 else every)  # one card: this process
    assert card_workers(3, "cuda") == [f"cuda:{i % n}" for i in range(3)]
    assert card_workers(2, "cuda:0") == ["cuda:0", "cuda:0"]  # a card named: every worker on it
    assert card_workers("gpus", None) == (None if n == 1 else every)  # no device: cuda where a card is
    assert card_workers(1, "cuda") is None and card_workers(None, "cuda") is None
    assert card_workers(4, "cpu") is None  # CPU workers: unchanged


def test_runs_are_dealt_whole():
    # Experiment 1's children: 10 runs of 16 on 8 cards.
    dealt = W.deal(160, 10, 8, first=0)
    assert sorted(np.concatenate([i for _, i in dealt]).tolist()) == list(range(160))
    assert [w for w, _ in dealt] == list(range(8))
    for worker, indices in dealt:
        runs = sorted({int(i) // 16 for i in indices})
        assert len(indices) == 16 * len(runs) and runs == [r for r in range(10) if r % 8 == worker]
    # The next evaluator starts where this one stopped, so three experiments fill every card evenly.
    pool = W.CardPool([f"cuda:{i}" for i in range(8)])
    firsts = [pool.first_worker(10) for _ in range(3)]
    assert firsts == [0, 2, 4]
    load = np.zeros(8, int)
    for first in firsts:
        for worker, indices in W.deal(160, 10, 8, first):
            load[worker] += len(indices) // 16
    assert load.max() - load.min() <= 1 and load.sum() == 30
    # Fewer runs than cards: even slices over every card instead.
    assert [len(i) for _, i in W.deal(32, 2, 8)] == [4] * 8
    assert [w for w, _ in W.deal(6, 2, 4, first=3)] == [0, 1, 2, 3]


# ---- bad input: one line, exit status 2, nothing written -------------------------------------


@pytest.mark.parametrize(
    "n, free, flags, message",
    [
        (0, 80, ["--device", "cuda", "--workers", "gpus"], "error: --device cuda: no CUDA card is visible"),
        (0, 80, ["--device", "cuda"], "error: --device cuda: no CUDA card is visible"),
        (0, 80, ["--device", "cuda", "--workers", "4"], "error: --device cuda: no CUDA card is visible"),
        (2, 80, ["--device", "cpu", "--workers", "gpus"], "error: --workers gpus: the device is cpu"),
        (0, 80, ["--workers", "gpus"], "error: --workers gpus: the device is cpu"),
        (2, 80, ["--device", "cuda:2", "--workers", "2"], "error: --device cuda:2: 2 cards are visible"),
        (1, 8, ["--device", "cuda", "--workers", "16"], "error: --workers 16: 16 workers on cuda:0 need about"),
        (2, 0.5, ["--device", "cuda", "--workers", "gpus"], "error: --workers gpus: 1 worker on cuda:0 need"),
    ],
)
def test_bad_gpu_input_is_one_error_line_and_writes_nothing(tmp_path, monkeypatch, capsys, n, free, flags, message):
    from fgrn_warp.cli import main

    cards(monkeypatch, n, free)
    out = tmp_path / "runs"
    assert main(["evolve", "two_wheeler", *flags, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not out.exists() and not any(tmp_path.iterdir())


def test_the_memory_check_says_how_many_fit(monkeypatch):
    cards(monkeypatch, 2, free_gib=3.5)
    with pytest.raises(ConfigError, match=r"give at most 3 workers a card \(--workers 6\)"):
        card_workers(8, "cuda", runs=10, worlds_per_run=36)
    assert len(card_workers(6, "cuda", runs=10, worlds_per_run=36)) == 6
    assert D.worker_bytes(100) == D.GPU_WORKER_BYTES + 100 * D.GPU_WORLD_BYTES


# ---- the same numbers on any card, bit for bit on the CPU -------------------------------------


class _InProcess:
    """A card pool whose "workers" evaluate here, one `evaluate_slices` task each."""

    def __init__(self, workers: int):
        self.workers, self.devices, self._next = workers, tuple(["cpu"] * workers), 0

    first_worker = W.CardPool.first_worker

    def submit(self, worker, spec, genomes, failed, options):
        result = W.evaluate_slices([(spec, genomes, failed, options)])[0]
        return type("Done", (), {"result": lambda self: result, "cancel": lambda self: None})()

    def close(self):
        pass


def test_runs_dealt_out_of_order_come_back_in_order(warp_cpu):
    from fgrn_warp.evo.ga import initial_genomes

    config = tiny(5)
    spec = EvaluatorSpec.of_config(config)
    local = make_evaluator(config)
    rng = np.random.default_rng(1)
    genomes = [g for _ in range(2) for g in initial_genomes(rng, config.ga, config.genome.environmental_genes)]
    assert len(genomes) == 6  # 3 runs of 2
    dealt = W.CardEvaluator(spec, _InProcess(2), runs=3, local=local)  # runs 0, 2 on one worker, 1 on the other
    alone, spread = local.run(genomes), dealt.run(genomes)
    assert np.array_equal(spread.velocity, alone.velocity) and spread.reasons == list(alone.reasons)
    assert np.array_equal(spread.commands, alone.commands) and np.array_equal(spread.com, alone.com)
    # Two slices of one evaluator's episode in one task: the first is read before the second starts.
    items = [(spec, [g.to_dict() for g in genomes[a : a + 2]], None, None) for a in (0, 2)]
    both = W.evaluate_slices(items)
    assert np.array_equal(np.concatenate([both[0][0], both[1][0]]), alone.velocity[:4])


@pytest.fixture(scope="module")
def alone(tmp_path_factory, warp_cpu):
    """Each seed's run in this process, one device."""
    return {seed: run_to_end(physics(tiny(seed), tmp_path_factory.mktemp(f"alone{seed}"))).folder for seed in (3, 4)}


def test_experiments_spread_over_cards_give_the_one_device_folders(alone, tmp_path, monkeypatch):
    # Two experiments side by side on two stubbed cards (both `cpu` here): one process a card
    # shared by both, each card given whole runs of each experiment in one task.
    monkeypatch.setattr(evaluators, "card_workers", lambda *args, **kwargs: ["cpu", "cpu"])
    configs = [tiny(3, "gpus"), tiny(4, "gpus")]
    built = [make_evaluator(config) for config in configs]
    assert all(isinstance(e, W.CardEvaluator) for e in built) and built[0].cards is built[1].cards
    assert "2 GPU workers on 1 cards" in built[0].device_name
    evolutions = [start_evolution(c, tmp_path / str(k), e) for k, (c, e) in enumerate(zip(configs, built))]
    try:
        run_side_by_side(evolutions, [Checkpointer(), RunReport()])
    finally:
        close_evaluators(built)
    for evolution, seed in zip(evolutions, (3, 4)):
        assert rows(evolution.folder) == rows(alone[seed])
        for run in ("run-00", "run-01"):
            best = (evolution.folder / run / "best.json").read_text()
            assert best == (alone[seed] / run / "best.json").read_text()


class _FakeRay:
    """Just what RayCards calls of Ray: a cluster of `gpus` GPUs whose actors run here."""

    class exceptions:
        class RayTaskError(Exception):
            pass

        class WorkerCrashedError(Exception):
            pass

    def __init__(self, gpus: int):
        self.gpus, self.asked = gpus, []

    def is_initialized(self):
        return True

    def cluster_resources(self):
        return {"CPU": 4.0, **({"GPU": float(self.gpus)} if self.gpus else {})}

    def remote(self, **resources):
        self.asked.append(resources)

        def actor_class(cls):
            class Method:
                def remote(self, items):
                    assert all(item[0].device == "cuda:0" for item in items)  # the card Ray gives the actor
                    return W.evaluate_slices([(replace(item[0], device="cpu"), *item[1:]) for item in items])

            class Handle:
                evaluate_slices = Method()

            return type("ActorClass", (), {"remote": staticmethod(Handle)})

        return actor_class

    def get(self, ref):
        return ref


def test_ray_on_gpus_is_one_actor_a_gpu(monkeypatch, warp_cpu):
    from fgrn_warp.evo.ga import initial_genomes

    monkeypatch.setitem(sys.modules, "ray", _FakeRay(0))
    with pytest.raises(ConfigError, match="--workers ray with --device cuda: the Ray cluster has no GPUs"):
        W.RayCards()
    fake = _FakeRay(2)
    monkeypatch.setitem(sys.modules, "ray", fake)
    cards = W.RayCards()
    assert cards.workers == 2 and fake.asked == [{"num_gpus": 1, "num_cpus": 1}]
    config = tiny(6)
    local = make_evaluator(config)
    genomes = initial_genomes(np.random.default_rng(2), config.ga, config.genome.environmental_genes)[:2] * 2
    spread = W.CardEvaluator(EvaluatorSpec.of_config(config), cards, runs=2, local=local).evaluate(genomes)
    assert np.array_equal(spread.velocity, local.evaluate(genomes).velocity)


def test_cpu_workers_are_unchanged(monkeypatch):
    # `--device cpu --workers 2` is the process pool of before, whatever cards there are.
    cards(monkeypatch, 8)
    evaluator = make_evaluator(tiny(3, 2))
    try:
        assert type(evaluator) is W.PoolEvaluator and evaluator.workers == 2
    finally:
        evaluator.close()
