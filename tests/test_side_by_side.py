"""Several experiments in one process (`evolve two_wheeler crawler`, `evolve all`): every
robot's batch is started before any result is read, each run folder gets the result
its experiment gives alone, and bad input stops everything before a folder is written."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import cuda_devices
from evolving import physics, run_to_end

from fgrn_warp import evaluation as E
from fgrn_warp.cli import build_parser, main
from fgrn_warp.config import EXPERIMENTS_DIR, load_experiment
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evo.cli import all_experiments, config_from_args, experiment_names
from fgrn_warp.evo.cohort import run_side_by_side
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.listeners import Checkpointer
from fgrn_warp.sim.episode import EpisodeEvaluator

TINY = ["--runs", "2", "--pop", "3", "--children", "2", "--generations", "2", "--seed", "5", "--trial-seconds", "2"]


def rows(folder):
    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "evaluations_per_s"} for r in csv.DictReader(f)]


def folders(parent):
    return {p.name.split("-")[0]: p for p in sorted(parent.iterdir()) if p.is_dir()}


def test_experiment_names_expand_all_and_refuse_repeats():
    # Experiment 1's robots, the crawler the project's (as `make evolve ROBOT=all` runs them).
    assert experiment_names(["all"]) == all_experiments() == ["two_wheeler", "quadruped", "crawler"]
    assert experiment_names(["crawler", "two_wheeler"]) == ["crawler", "two_wheeler"]
    with pytest.raises(ConfigError, match="'crawler' given twice"):
        experiment_names(["crawler", "all"])


class Recording:
    """A synthetic evaluator that logs when its batches start and are read."""

    device_name = "synthetic"

    def __init__(self, name, log):
        self.name, self.log = name, log

    def start(self, genomes, failed=None, options=None):
        self.log.append(("start", self.name))
        velocity = np.array([float(np.abs(g.promoter).sum()) for g in genomes])
        log, name = self.log, self.name

        class Pending:
            def result(self):
                log.append(("result", name))
                return E.EvaluationResult(velocity, np.ones(len(genomes), bool), [None] * len(genomes))

        return Pending()

    def evaluate(self, genomes, failed=None, options=None):
        return self.start(genomes, failed, options).result()


def test_every_batch_starts_before_any_result_is_read_and_each_run_equals_its_own(tmp_path):
    values = {"runs": 2, "seed": 4, "ga.population": 4, "ga.children": 2, "ga.generations": 3}
    configs = [load_experiment(name, values=values) for name in ("two_wheeler", "crawler_fl2_up")]
    log: list = []
    together = [start_evolution(c, tmp_path / "together", Recording(c.name, log)) for c in configs]
    run_side_by_side(together, [Checkpointer()])
    assert log[:4] == [
        ("start", "two_wheeler"),
        ("start", "crawler_fl2_up"),
        ("result", "two_wheeler"),
        ("result", "crawler_fl2_up"),
    ]
    assert len(log) == 4 * 3  # 3 generations, 2 evaluators, a start and a result each
    for config, evolution in zip(configs, together):
        alone = run_to_end(start_evolution(config, tmp_path / "alone", Recording(config.name, []))).folder
        assert evolution.complete and rows(evolution.folder) == rows(alone)
    with pytest.raises(ConfigError, match="given twice"):
        run_side_by_side([together[0], together[0]])


def test_an_evaluator_without_start_is_evaluated_at_once():
    class Plain:
        device_name = "plain"

        def evaluate(self, genomes, failed=None, options=None):
            return E.EvaluationResult(np.ones(len(genomes)), np.ones(len(genomes), bool), [None] * len(genomes))

    pending = E.start_evaluation(Plain(), [object(), object()])
    assert isinstance(pending, E.Evaluated) and pending.result().velocity.tolist() == [1.0, 1.0]


def test_a_trial_read_after_the_next_one_started_is_an_error(warp_cpu):
    evaluator = EpisodeEvaluator(
        "two_wheeler",
        sim={"backend": "mujoco_warp"},  # the GPU's backend, on the CPU device
        trial={"settle_s": 0.2, "control_period_s": 0.5, "decisions": 2, "duration_s": 1.0},
    )
    champion = load_experiment("two_wheeler")  # only for a genome of the right kind
    from fgrn_warp.evo.ga import initial_genomes

    genomes = initial_genomes(np.random.default_rng(0), champion.ga, champion.genome.environmental_genes)[:2]
    first = evaluator.episode(2).start(genomes)
    second = evaluator.episode(2).start(genomes)
    with pytest.raises(RuntimeError, match="overwritten by a later trial"):
        first.result()
    assert np.array_equal(second.result().velocity, evaluator.run(genomes).velocity)


def test_a_started_trial_allocates_no_device_memory_and_reads_nothing_back(warp_cpu, monkeypatch):
    """Warp frees device memory, and `.numpy()` copies back, on CUDA's legacy default
    stream, which waits for every other stream of the device: one such call while
    another robot's trial is in flight queues this trial behind it (side by side runs
    one after another). So after its first trial an episode's `start` allocates nothing
    on its device and reads nothing back; checked on the CPU device, whose allocator the
    same code calls."""
    import warp as wp

    from fgrn_warp.evo.ga import initial_genomes

    evaluator = EpisodeEvaluator(
        "two_wheeler",
        sim={"backend": "mujoco_warp"},  # the GPU's backend, on the CPU device
        trial={"settle_s": 0.2, "control_period_s": 0.5, "decisions": 2, "duration_s": 1.0},
    )
    config = load_experiment("two_wheeler")  # only for genomes of the right kind
    genomes = initial_genomes(np.random.default_rng(1), config.ga, config.genome.environmental_genes)
    first, later = genomes[:3], genomes[3:6]
    episode = evaluator.episode(3)
    episode.run(later)  # the first trials size the arrays (to the longer genomes) and capture the graphs
    episode.run(first)
    allocator = wp.get_device(episode.device).get_allocator()
    calls = []
    allocate, numpy = allocator.allocate, wp.array.numpy
    monkeypatch.setattr(allocator, "allocate", lambda size: calls.append(("allocate", size)) or allocate(size))
    monkeypatch.setattr(wp.array, "numpy", lambda self, **kw: calls.append(("numpy", self.shape)) or numpy(self, **kw))
    trial = episode.start(later)
    assert calls == []
    monkeypatch.undo()
    assert np.array_equal(trial.result().velocity, EpisodeEvaluator.run(evaluator, later).velocity)
    fresh = EpisodeEvaluator(
        "two_wheeler",
        sim={"backend": "mujoco_warp"},
        trial={"settle_s": 0.2, "control_period_s": 0.5, "decisions": 2, "duration_s": 1.0},
    )
    assert np.array_equal(fresh.run(later).commands, evaluator.run(later).commands)


def test_evolve_several_robots_gives_each_the_run_it_gives_alone(tmp_path, warp_cpu):
    """The command with two worker pools, their slices in flight at once, against each
    experiment's config run alone in one process (no media: the same numbers)."""
    together = tmp_path / "together"
    argv = ["evolve", "two_wheeler", "crawler_fl2_up", "--out", str(together), "--quiet", *TINY]
    assert main([*argv, "--workers", "2"]) == 0
    args = build_parser().parse_args(argv)
    got = folders(together)
    assert sorted(got) == ["crawler_fl2_up", "two_wheeler"]
    for name in ("two_wheeler", "crawler_fl2_up"):
        alone = run_to_end(physics(config_from_args(args, name), tmp_path / "alone")).folder
        assert (got[name] / "summary.md").is_file()
        assert rows(got[name]) == rows(alone)
        assert (got[name] / "run-01" / "best.json").read_text() == (alone / "run-01" / "best.json").read_text()


def test_a_bad_experiment_among_several_stops_all_before_any_folder(tmp_path, capsys):
    out = tmp_path / "runs"
    bad = tmp_path / "bad.yaml"
    text = (EXPERIMENTS_DIR / "two_wheeler.yaml").read_text()
    bad.write_text(text.replace("population: 20", "population: 0"))
    assert main(["evolve", "crawler", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "population" in err
    assert not out.exists() or not any(out.iterdir())
    assert main(["evolve", "crawler", "crawler", "--out", str(out), "--quiet"]) == 2
    assert "given twice" in capsys.readouterr().err


def test_evolve_several_stop_and_resume_them_side_by_side(tmp_path, monkeypatch):
    """`evolve all --stop-after 0`, then `resume` of the three folders at once: each ends
    as its uninterrupted run; a complete folder among them stops the resume before any
    manifest is touched."""
    from fgrn_warp import evaluators
    from fgrn_warp.evo.synthetic import SyntheticEvaluator

    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    argv = ["--runs", "2", "--pop", "4", "--generations", "3", "--seed", "9", "--quiet"]
    assert main(["evolve", "all", "--out", str(tmp_path / "cut"), "--stop-after", "0", *argv]) == 0
    assert main(["evolve", "all", "--out", str(tmp_path / "whole"), *argv]) == 0
    cut, whole = folders(tmp_path / "cut"), folders(tmp_path / "whole")
    assert sorted(cut) == sorted(all_experiments()) and not any((f / "summary.md").exists() for f in cut.values())
    assert main(["resume", *map(str, cut.values()), "--quiet"]) == 0
    for name in all_experiments():
        assert rows(cut[name]) == rows(whole[name]) and (cut[name] / "summary.md").is_file()
    partial = tmp_path / "partial"
    assert main(["evolve", "crawler", "--out", str(partial), "--stop-after", "0", *argv]) == 0
    (open_folder,) = partial.iterdir()
    manifest = (open_folder / "manifest.json").read_text()
    args = build_parser().parse_args(["resume", str(open_folder), str(whole["crawler"])])
    with pytest.raises(RunFolderError, match="complete"):
        args.run(args)
    assert (open_folder / "manifest.json").read_text() == manifest


@pytest.mark.parametrize("device", cuda_devices())
def test_cuda_robots_side_by_side_on_their_streams(device):
    """On a GPU each evaluator has its own stream; two robots' trials started together
    give the commands each gives alone and the CPU gives (the FGRN side is exact on
    CUDA; the physics is not bit for bit run to run there, so velocities are checked for
    validity and motion only)."""
    from fgrn_warp.fgrn import genome as G

    trial = {"settle_s": 0.5, "control_period_s": 1.5, "decisions": 3, "duration_s": 4.5}
    rng = np.random.default_rng(7)
    robots = {"quadruped": False, "crawler": True}
    evaluators = {r: EpisodeEvaluator(r, trial=trial, device=device, tilt_input=t) for r, t in robots.items()}
    genomes = {r: [G.random_genome(rng, 10 if t else 9) for _ in range(6)] for r, t in robots.items()}
    assert all(ev.stream is not None for ev in evaluators.values())
    alone = {r: ev.run(genomes[r]) for r, ev in evaluators.items()}
    trials = {r: ev.episode(6).start(genomes[r]) for r, ev in evaluators.items()}
    together = {r: t.result() for r, t in trials.items()}
    for robot, tilt in robots.items():
        assert together[robot].valid.all()
        assert np.array_equal(together[robot].commands, alone[robot].commands)
        still = ~alone[robot].commands.any(axis=(1, 2))
        assert (together[robot].velocity[~still] > 1e-5).all()
        cpu = EpisodeEvaluator(robot, trial=trial, device="cpu", tilt_input=tilt).run(genomes[robot])
        assert np.array_equal(cpu.commands, together[robot].commands)
