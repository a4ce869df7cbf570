"""Run folders: what they hold, exact resume after a crash at any write, refusing folders
that cannot be resumed, extending a run, and converting folders of an older format."""

import argparse
import csv
import gzip
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import tool
from evolving import record_text, run_to_end

from fgrn_warp import evaluators
from fgrn_warp.config import load_experiment
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evo import cli
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import load_evolution, resume_evolution, start_evolution
from fgrn_warp.evo.state import state_digest
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import load_genome
from fgrn_warp.report import cli as report_cli

SMALL = {"runs": 2, "ga.population": 8, "ga.children": 6, "ga.generations": 6}
# Files whose whole content an interrupted-and-resumed run must share with an uninterrupted one.
EQUAL_FILES = ("config.yaml", "run-00/best.json", "run-01/best.json", "summary.md")
LEGACY = Path(__file__).resolve().parent / "data" / "legacy"  # folders written by fgrn_warp before the state file


def small_config(**values):
    # The fl2-up crawler under its name of 0.1.0, as the folders of LEGACY record it.
    return load_experiment("crawler_fl2_up", values={**SMALL, **values, "name": "crawler"})


def csv_without_timing(folder):
    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "evaluations_per_s"} for row in csv.DictReader(f)]


def state_without_timing(folder):
    """The checkpoint's GA state: less the folder's record (where and when it ran), timings and its digest."""
    data = rf.RunFolder(folder).checkpoint()[1]
    for row in data["history"]:
        del row["evaluations_per_s"]
    return {k: v for k, v in data.items() if k not in ("sessions", "provenance", "resolved_from", "digest")}


def assert_same_run(a, b, files=EQUAL_FILES):
    for name in files:
        assert (a / name).read_text() == (b / name).read_text(), name
    assert csv_without_timing(a) == csv_without_timing(b)
    assert state_without_timing(a) == state_without_timing(b)


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def edit_json(path, change, sign=False):
    """Change a JSON file (gzip'd where it is named .gz); `sign`: its digest made again,
    as if fgrn_warp had written it."""
    data = json.loads(gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_text())
    change(data)
    if sign:
        data["digest"] = state_digest(data)
    text = json.dumps(data)  # as it is: a NaN too, which fgrn_warp never writes
    if path.suffix == ".gz":
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)


def parse(argv):
    parser = argparse.ArgumentParser()
    subparsers = parser.add_subparsers(dest="command", required=True)
    cli.add_parser(subparsers)
    report_cli.add_parser(subparsers)
    return parser.parse_args(argv)


def synthetic(config):
    return SyntheticEvaluator()


@pytest.fixture
def uninterrupted(tmp_path):
    return run_to_end(start_evolution(small_config(), tmp_path / "whole", SyntheticEvaluator())).folder


@pytest.fixture
def stopped(tmp_path):
    return run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=2).folder


def test_run_folder_contents(uninterrupted):
    folder = uninterrupted
    assert folder.name.startswith("crawler-") and folder.name.endswith("-s1")
    for name in ("config.yaml", "manifest.json", "checkpoint.json.gz", "generations.csv", "fig7.png", "summary.md"):
        assert (folder / name).is_file(), name
    assert (folder / "run-00/best.json").is_file() and (folder / "run-01/best.json").is_file()
    assert not list(folder.rglob(".*.tmp"))
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["format"] == "fgrn-run/1" and manifest["seed"] == 1
    assert manifest["runs"] == [{"run": 0, "entropy": 1, "spawn_key": [0]}, {"run": 1, "entropy": 1, "spawn_key": [1]}]
    # The stack `fgrn-warp --version` names, for the folder and for the session that ran it.
    assert all(manifest["packages"][p] for p in ("python", "numpy", "fgrn_warp", "warp-lang", "newton", "mujoco"))
    assert manifest["sessions"][0]["packages"] == manifest["packages"]
    assert manifest["sessions"][0]["device"] == SyntheticEvaluator.device_name
    assert "commit" in manifest["git"]
    rows = csv_without_timing(folder)
    assert len(rows) == 6 * 2 and rows[0].keys() >= {"generation", "run", "best", "mean", "std", "invalid"}
    best = json.loads((folder / "run-01" / "best.json").read_text())
    assert best["run"] == 1 and best["genome"]["format"] == "fgrn-genome/1"
    assert len(load_genome(folder / "run-01" / "best.json")) == len(best["genome"]["genes"])
    assert max(float(r["best_ever"]) for r in rows if r["run"] == "1") == best["velocity"]
    state = rf.RunFolder(folder).checkpoint()[1]
    assert state["format"] == "fgrn-state/1" and state["generation"] == 6 and state["initial"] is None
    # Every derived file is what the state makes.
    before = snapshot(folder)
    load_evolution(folder).state.write_derived(folder)
    assert snapshot(folder) == before


def test_the_checkpoint_at_creation_holds_the_whole_state(tmp_path):
    """Before generation 0 is evaluated: the config, the seeds' RNG states and the
    initial populations are in the checkpoint, and config.yaml and the manifest are made
    from it; no path in any file is absolute."""
    evolution = start_evolution(small_config(), tmp_path, SyntheticEvaluator())
    folder = evolution.folder
    assert sorted(p.name for p in folder.iterdir()) == ["checkpoint.json.gz", "config.yaml", "manifest.json"]
    state = rf.RunFolder(folder).checkpoint()[1]
    assert state["generation"] == 0 and [len(p) for p in state["initial"]] == [8, 8]
    assert state["config"] == load_experiment(folder / "config.yaml").to_dict()
    resolved = "Resolved from assets/experiments/crawler_fl2_up.yaml (with overrides runs=2"
    assert resolved in (folder / "config.yaml").read_text()
    assert not [p for p in folder.rglob("*") if p.is_file() and re.search(r'[" ]/(tmp|work|home)/', record_text(p))]
    run_to_end(resume_evolution(folder, synthetic))
    assert csv_without_timing(folder)[0]["generation"] == "0"


@pytest.mark.parametrize("batches", [0, 1, 3, 5])
def test_resume_after_a_crash_equals_an_uninterrupted_run(tmp_path, uninterrupted, batches):
    evolution = start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator(fail_after=batches))
    with pytest.raises(RuntimeError, match="interrupted"):
        run_to_end(evolution)
    assert not (evolution.folder / "summary.md").exists()
    resumed = run_to_end(resume_evolution(evolution.folder, synthetic))
    assert resumed.complete
    assert_same_run(resumed.folder, uninterrupted)
    sessions = json.loads((resumed.folder / "manifest.json").read_text())["sessions"]
    assert [s["start_generation"] for s in sessions] == [0, batches]


def test_stop_and_resume_twice(tmp_path, uninterrupted):
    folder = run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=1).folder
    assert state_without_timing(folder)["generation"] == 2
    run_to_end(resume_evolution(folder, synthetic), stop_after=3)
    run_to_end(resume_evolution(folder, synthetic))
    assert_same_run(folder, uninterrupted)


def test_a_run_killed_at_any_write_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    """Killed at each write of a whole run in turn, half the file written to its
    temporary: `resume` ends as the uninterrupted run, file for file (the first write
    is the state's: killed there, nothing began, and the folder says so)."""
    config = small_config(**{"ga.generations": 3})
    whole = run_to_end(start_evolution(config, tmp_path / "whole", SyntheticEvaluator())).folder
    write, writes = rf.atomic_write_bytes, []

    def kill_at(k):
        def killed(path, data):
            writes.append(path.name)
            if len(writes) == k + 1:
                path.with_name(f".{path.name}.tmp").write_bytes(data[: len(data) // 2])
                raise KeyboardInterrupt
            write(path, data)

        return killed

    monkeypatch.setattr(rf, "atomic_write_bytes", kill_at(-2))
    run_to_end(start_evolution(config, tmp_path / "count", SyntheticEvaluator()))
    total = len(writes)
    assert total == 3 + 3 * 6 + 5 + 1  # creation, each generation, the end, the summary
    for k in range(total):
        writes.clear()
        monkeypatch.setattr(rf, "atomic_write_bytes", kill_at(k))
        with pytest.raises(KeyboardInterrupt):
            run_to_end(start_evolution(config, tmp_path / str(k), SyntheticEvaluator()))
        monkeypatch.setattr(rf, "atomic_write_bytes", write)
        (folder,) = (tmp_path / str(k)).iterdir()
        if k == 0:
            with pytest.raises(RunFolderError, match="checkpoint.json.gz is missing"):
                resume_evolution(folder, synthetic)
            continue
        run_to_end(resume_evolution(folder, synthetic))
        assert_same_run(folder, whole)
        assert not list(folder.rglob(".*.tmp")), k  # each file half written is written again


# Runs an evolution in a child process until it is killed; the synthetic evaluator waits a little per batch.
CHILD = """
import sys, time
sys.path.insert(0, {tests!r})
from evolving import run_to_end
from fgrn_warp.config import load_experiment
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.synthetic import SyntheticEvaluator

class Slow(SyntheticEvaluator):
    def evaluate(self, genomes):
        time.sleep(0.02)
        return super().evaluate(genomes)

config = load_experiment("crawler_fl2_up", values={values!r})
run_to_end(start_evolution(config, {out!r}, Slow()))
"""


def test_sigkill_at_random_moments_then_resume_gives_the_uninterrupted_run(tmp_path):
    import random

    values = {**SMALL, "ga.generations": 12, "name": "crawler"}  # the child's config is small_config's
    whole = run_to_end(start_evolution(small_config(**values), tmp_path / "whole", SyntheticEvaluator())).folder
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(Path(rf.__file__).parents[2]), os.environ.get("PYTHONPATH", "")]),
    }
    chance = random.Random(34)
    for k in range(3):
        out = tmp_path / f"killed{k}"
        code = CHILD.format(tests=str(Path(__file__).parent), values=values, out=str(out))
        child = subprocess.Popen([sys.executable, "-c", code], env=env)
        while not out.exists() and child.poll() is None:
            time.sleep(0.01)
        time.sleep(chance.uniform(0.0, 0.6))
        child.send_signal(signal.SIGKILL)
        child.wait()
        (folder,) = out.iterdir()
        if not rf.RunFolder(folder).begun:
            continue  # killed before its first write: nothing began
        try:
            run_to_end(resume_evolution(folder, synthetic))
        except RunFolderError as exc:
            assert "nothing to resume" in str(exc)
        assert csv_without_timing(folder) == csv_without_timing(whole)
        for name in ("run-00/best.json", "run-01/best.json"):
            assert (folder / name).read_text() == (whole / name).read_text()


def sign(change):
    return lambda f: edit_json(f / rf.CHECKPOINT, change, sign=True)


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda f: (f / rf.CHECKPOINT).write_bytes(gzip.compress(b'{"format": "fgrn-state/1", "gen')),
            "not valid JSON",
        ),
        (lambda f: (f / rf.CHECKPOINT).write_bytes((f / rf.CHECKPOINT).read_bytes()[:-100]), "not a whole gzip file"),
        (lambda f: (f / rf.CHECKPOINT).write_bytes(b"not gzip"), "not a whole gzip file"),
        (lambda f: edit_json(f / rf.CHECKPOINT, lambda d: d.update(format="fgrn-state/0")), "another version"),
        (
            lambda f: edit_json(f / rf.CHECKPOINT, lambda d: d.update(format="fgrn-run/1")),
            r"field 'format' is 'fgrn-run/1'.*convert it once, in a clone of fgrn_warp's repository: python tools/",
        ),
        # Any change after it was written, however plausible: the digest says so.
        (
            lambda f: edit_json(f / rf.CHECKPOINT, lambda d: d["runs"][0]["population"][2].update(velocity=0.0)),
            r"checkpoint.json.gz: field 'digest' does not match the state it holds",
        ),
        # A state that fgrn_warp would never write, its digest made again: the item and the field.
        (sign(lambda d: d.update(runs={})), r"checkpoint.json.gz: field 'runs' must be a list, got \{\}"),
        (sign(lambda d: d["runs"][1]["population"][0]["genome"].update(genes=[])), "run 1 individual 0"),
        (sign(lambda d: d["runs"][1]["rng"]["state"].update(state=-1)), r"run 1: field 'rng' is not a PCG64 state"),
        (
            sign(lambda d: d["runs"][0]["population"][0].update(velocity=None)),
            r"run 0 individual 0: field 'velocity' must be a finite number, got None",
        ),
        (sign(lambda d: d["runs"][0]["population"][1].pop("valid")), r"run 0 individual 1: missing field 'valid'"),
        (sign(lambda d: d["runs"][0].update(invalid=-1)), r"run 0: field 'invalid' must be ≥ 0, got -1"),
        (sign(lambda d: d.update(bogus=1)), r"unknown field\(s\) \['bogus'\]"),
        (sign(lambda d: d["history"][3].update(best="fast")), r"field 'history' row 3: field 'best' must be a finite"),
        (sign(lambda d: d.update(generation="one")), r"field 'generation' must be an integer, got 'one'"),
        (
            sign(lambda d: d["config"]["ga"].update(lifespan=0)),
            r"checkpoint.json.gz: field 'config': field 'ga.lifespan'",
        ),
        (lambda f: (f / rf.CHECKPOINT).unlink(), "checkpoint.json.gz is missing"),
    ],
)
def test_a_damaged_checkpoint_is_refused_and_left_alone(stopped, damage, message):
    damage(stopped)
    before = snapshot(stopped)
    with pytest.raises(RunFolderError, match=message):
        resume_evolution(stopped, synthetic)
    assert snapshot(stopped) == before


def plain_checkpoint(folder):
    """`folder` as fgrn_warp 0.2.0 wrote it: its state in a plain checkpoint.json."""
    gzipped = folder / rf.CHECKPOINT
    (folder / rf.PLAIN_CHECKPOINT).write_bytes(gzip.decompress(gzipped.read_bytes()))
    gzipped.unlink()
    return folder


def test_the_checkpoint_is_gzipd_the_same_bytes_for_the_same_state(stopped, tmp_path):
    state = load_evolution(stopped).state
    copy = tmp_path / "copy"
    copy.mkdir()
    state.write(copy)
    assert (copy / rf.CHECKPOINT).read_bytes() == (stopped / rf.CHECKPOINT).read_bytes()
    assert (stopped / rf.CHECKPOINT).read_bytes()[:2] == b"\x1f\x8b"


def test_a_folder_with_a_plain_checkpoint_reads_and_resumes_to_the_uninterrupted_run(stopped, uninterrupted):
    """A folder of 0.2.0 or before: read as it is (the same state, the same digest);
    its first save writes checkpoint.json.gz and removes checkpoint.json, so the folder
    never holds two states."""
    digest = rf.RunFolder(stopped).checkpoint()[1]["digest"]
    before = load_evolution(stopped).state
    plain_checkpoint(stopped)
    path, data = rf.RunFolder(stopped).checkpoint()
    assert path.name == "checkpoint.json" and data["digest"] == digest
    assert load_evolution(stopped).state == before
    run_to_end(resume_evolution(stopped, synthetic))
    assert not (stopped / rf.PLAIN_CHECKPOINT).exists() and (stopped / rf.CHECKPOINT).is_file()
    assert_same_run(stopped, uninterrupted)


def test_where_both_checkpoints_are_there_the_gzipd_one_is_read(stopped):
    """A crash between writing checkpoint.json.gz and removing checkpoint.json: the
    gzip'd one is the newer, and it is the one read."""
    newer = load_evolution(stopped).state
    (stopped / rf.PLAIN_CHECKPOINT).write_text('{"format": "fgrn-state/1", "older": true}')
    assert rf.RunFolder(stopped).checkpoint_path == stopped / rf.CHECKPOINT
    assert load_evolution(stopped).state == newer


def test_the_state_is_the_truth_derived_files_are_made_again(tmp_path, stopped, uninterrupted):
    """Derived files damaged, deleted or edited by hand (config.yaml too): `resume`
    continues from the state and writes them all again."""
    (stopped / "generations.csv").write_text("generation,run\n")  # as if killed between two writes
    (stopped / "run-00" / "best.json").unlink()
    (stopped / "manifest.json").unlink()
    config = stopped / "config.yaml"
    config.write_text(config.read_text().replace("lifespan: 10", "lifespan: 9"))
    run_to_end(resume_evolution(stopped, synthetic))
    assert_same_run(stopped, uninterrupted)


def test_a_complete_folder_is_not_resumed(uninterrupted):
    before = snapshot(uninterrupted)
    with pytest.raises(RunFolderError, match=r"the run is complete \(6 of 6 generations\); nothing to resume"):
        resume_evolution(uninterrupted, synthetic)
    assert snapshot(uninterrupted) == before


def test_resume_repairs_a_complete_folder_killed_before_its_derived_files(tmp_path, uninterrupted, capsys):
    """Killed after the last generation's checkpoint, before generations.csv, the best
    files and the report: `resume` writes them from the state, then the report."""
    reference = tmp_path / "reference"
    shutil.copytree(uninterrupted, reference)
    rows = (uninterrupted / "generations.csv").read_text().splitlines(keepends=True)
    (uninterrupted / "generations.csv").write_text("".join(rows[:-2]))  # the last generation's two runs missing
    (uninterrupted / "run-00" / "best.json").unlink()
    (uninterrupted / "summary.md").unlink()
    (uninterrupted / "fig7.png").unlink()
    args = parse(["resume", str(uninterrupted), "--quiet"])
    assert args.run(args) == 0 and "already complete" in capsys.readouterr().out
    assert_same_run(uninterrupted, reference)
    assert (uninterrupted / "fig7.png").is_file()


def test_cli_evolve_stop_resume_report(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    out = tmp_path / "runs"
    argv = ["evolve", "two_wheeler", "--seed", "7", "--runs", "2", "--pop", "10", "--generations", "4"]
    argv += ["--trial-seconds", "6", "--set", "ga.mutation_rate=0.05", "--out", str(out), "--stop-after", "1"]
    args = parse([*argv, "--quiet"])
    assert args.run(args) == 0
    (folder,) = out.iterdir()
    assert folder.name.endswith("-s7")
    config = (folder / "config.yaml").read_text()
    assert "population: 10" in config and "children: 8" in config and "mutation_rate: 0.05" in config
    assert "duration_s: 6.0" in config and "decisions: 4" in config
    assert "resume" in capsys.readouterr().out
    args = parse(["resume", str(folder), "--quiet"])
    assert args.run(args) == 0
    assert (folder / "summary.md").is_file()
    args = parse(["report", str(folder), "--out", str(tmp_path / "report")])
    assert args.run(args) == 0
    assert "two-wheeler" in (tmp_path / "report" / "report.md").read_text()
    args = parse(["resume", str(folder)])
    with pytest.raises(RunFolderError, match="complete"):
        args.run(args)


def test_an_interrupt_between_the_checkpoint_and_its_files_leaves_them_the_checkpoints(tmp_path, monkeypatch, capsys):
    """Ctrl-C (or SIGTERM) after a generation's checkpoint is written and before
    generations.csv and the bests are: the state's write finishes them before the
    interrupt ends the command."""
    from fgrn_warp.evo.state import EvolutionState

    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    derived, calls = EvolutionState.write_derived, []

    def interrupted(self, folder):
        calls.append(self.generation)
        if self.generation == 2 and calls.count(2) == 1:  # generation 1's checkpoint is whole, its files not
            raise KeyboardInterrupt
        derived(self, folder)

    monkeypatch.setattr(EvolutionState, "write_derived", interrupted)
    argv = ["evolve", "two_wheeler", "--runs", "2", "--pop", "6", "--generations", "5", "--out", str(tmp_path)]
    args = parse([*argv, "--quiet"])
    assert args.run(args) == 130
    (folder,) = tmp_path.iterdir()
    state = EvolutionState.read(folder)
    assert state.generation == 2 and calls.count(2) == 2  # written again before the interrupt went on
    assert [int(r["generation"]) for r in csv_without_timing(folder)] == [0, 0, 1, 1]
    assert "interrupted; continue with" in capsys.readouterr().err


def test_non_finite_velocities_are_invalid():
    import numpy as np

    from fgrn_warp.evaluation import EvaluationResult

    result = EvaluationResult(
        [0.01, float("nan"), float("inf"), 0.02],
        [True, True, False, False],
        [None, None, "launched", "contact overflow"],
    )
    assert result.velocity.tolist() == [0.01, 0.0, 0.0, 0.0]
    assert result.valid.tolist() == [True, False, False, False]
    assert result.reasons == [None, "non-finite velocity", "launched", "contact overflow"]
    with pytest.raises(ValueError, match="one entry per genome"):
        EvaluationResult(np.zeros(2), np.ones(3, bool), [None, None])


def test_the_main_command_line_runs_these_commands(tmp_path, monkeypatch):
    import fgrn_warp.cli as main_cli

    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    argv = ["evolve", "quadruped", "--runs", "1", "--pop", "5", "--generations", "2", "--out", str(tmp_path), "--quiet"]
    assert main_cli.main(argv) == 0
    (folder,) = tmp_path.iterdir()
    assert (folder / "summary.md").is_file()


class RecordingEvaluator(SyntheticEvaluator):
    def __init__(self, fail_after=None):
        super().__init__(fail_after)
        self.batches_seen = []

    def evaluate(self, genomes):
        result = super().evaluate(genomes)
        self.batches_seen.append([g.copy() for g in genomes])
        return result


def continuing(source, tmp_path, **values):
    return load_experiment(
        "crawler_fl2_up",
        [f"continue_from.run_folder={source}"],
        {**SMALL, "runs": 1, "failed_modules": ["fl1"], "continue_from.runs": [1], **values},
    )


def test_continue_from_another_run_folder(tmp_path, uninterrupted):
    """Generation 0 is the source's final population, copied into the state at once:
    the source is not needed to resume, and the record names it relative to the folder."""
    source = tmp_path / "source"
    shutil.copytree(uninterrupted, source)
    final = rf.RunFolder(source).checkpoint()[1]["runs"][1]["population"]
    evaluator = RecordingEvaluator()
    whole = run_to_end(start_evolution(continuing(source, tmp_path), tmp_path / "whole2", evaluator)).folder
    assert [g.to_dict() for g in evaluator.batches_seen[0]] == [ind["genome"] for ind in final]
    assert "run_folder: ../../source\n" in (whole / "config.yaml").read_text()
    cut = start_evolution(continuing(source, tmp_path), tmp_path / "cut", SyntheticEvaluator(fail_after=0))
    with pytest.raises(RuntimeError):
        run_to_end(cut)
    shutil.rmtree(source)  # resuming needs only the folder itself
    run_to_end(resume_evolution(cut.folder, synthetic))
    for name in ("config.yaml", "run-00/best.json", "summary.md"):
        assert (cut.folder / name).read_text() == (whole / name).read_text(), name
    assert csv_without_timing(cut.folder) == csv_without_timing(whole)


def test_continue_from_errors(tmp_path, uninterrupted, stopped):
    with pytest.raises(RunFolderError, match="resume it first"):
        start_evolution(continuing(stopped, tmp_path), tmp_path / "x", SyntheticEvaluator())
    with pytest.raises(RunFolderError, match=r"names run\(s\) \[5\]"):
        start_evolution(
            continuing(uninterrupted, tmp_path, **{"continue_from.runs": [5]}), tmp_path / "x", SyntheticEvaluator()
        )
    with pytest.raises(RunFolderError, match="'ga.population' is 9"):
        start_evolution(
            continuing(uninterrupted, tmp_path, **{"ga.population": 9}), tmp_path / "x", SyntheticEvaluator()
        )
    with pytest.raises(RunFolderError, match="'continue_from.run_folder'.*no such run folder"):
        start_evolution(continuing(tmp_path / "nowhere", tmp_path), tmp_path / "x", SyntheticEvaluator())
    assert not (tmp_path / "x").exists()


def test_a_cohort_equals_its_evolutions_run_alone(tmp_path):
    # Several experiments in one batch per generation (an options sweep): each run
    # folder ends as it would alone, and the batches hold every experiment's children.
    from fgrn_warp.evo.cohort import run_cohort
    from fgrn_warp.evo.listeners import Checkpointer
    from fgrn_warp.report.run_report import RunReport

    rules = [{"fgrn.command_threshold": 0.1}, {"fgrn.behavioural_ct_check": True, "seed": 3}]
    alone = [
        run_to_end(start_evolution(small_config(**r), tmp_path / "alone", SyntheticEvaluator())).folder for r in rules
    ]
    evaluator = SyntheticEvaluator()
    together = [start_evolution(small_config(**r), tmp_path / "together", evaluator) for r in rules]
    listeners = [Checkpointer(), RunReport()]
    run_cohort(together, evaluator, listeners, stop_after=2)
    assert evaluator.batch_sizes[:2] == [2 * 2 * 8, 2 * 2 * 6]
    run_cohort([resume_evolution(e.folder, lambda config: evaluator) for e in together], evaluator, listeners)
    for a, t in zip(alone, together):
        assert_same_run(t.folder, a)
    other = start_evolution(load_experiment("quadruped", values=SMALL), tmp_path / "other", evaluator)
    with pytest.raises(ConfigError, match="robot"):
        run_cohort([together[0], other], evaluator)


def test_the_wall_time_estimate_and_the_quick_look(tmp_path, monkeypatch):
    # After the first generation: the rest estimated from its timing (generation 0 has
    # P genomes per run, later ones K); past 30 min on a CPU, the quick-look command.
    from fgrn_warp.evo.cli import WallTimeEstimate, _quick_look

    evolution = start_evolution(small_config(), tmp_path, SyntheticEvaluator())
    look = _quick_look(argparse.Namespace(experiment="crawler"), evolution.evaluator)
    estimate = WallTimeEstimate(evolution, quick_look=look)
    run_to_end(evolution, stop_after=0)
    monkeypatch.setattr(cli.time, "monotonic", lambda: estimate.began + 240.0)
    lines = estimate.update(evolution)
    # 240 s for generation 0 (8 genomes a run), so 240 * 6/8 = 180 s for each of the 5 left.
    assert lines[0].startswith("estimated wall time: 19 min in all, 15 min left (generation 0 took 240 s")
    assert estimate.update(evolution) == []  # once
    long = WallTimeEstimate(evolution, quick_look="make evolve ROBOT=crawler RUNS=2 GENERATIONS=10")
    long.began, long.first = estimate.began, 1  # generation 1 took 240 s: 5 more of them, 24 min in all
    long.QUICK_LOOK_S = 10 * 60
    lines = long.update(evolution)
    assert "for a quick look" in lines[-1] and "RUNS=2 GENERATIONS=10" in lines[-1]
    assert _quick_look(argparse.Namespace(experiment="x"), type("E", (), {"device_name": "cuda:0 (H100)"})()) is None


def test_a_non_finite_number_in_generations_csv_is_refused_naming_row_and_column(uninterrupted):
    path = uninterrupted / "generations.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[3].split(",")
    row[header.index("best")] = "nan"
    path.write_text("\n".join([*lines[:3], ",".join(row), *lines[4:]]) + "\n")
    with pytest.raises(RunFolderError, match=r"generations.csv: corrupt row 4: column 'best' is nan"):
        rf.read_generations(uninterrupted)


def test_resume_refuses_a_stop_before_the_generations_done_and_writes_nothing(stopped):
    before = snapshot(stopped)
    args = parse(["resume", str(stopped), "--stop-after", "1", "--quiet"])
    with pytest.raises(ConfigError, match=r"--stop-after 1, but generations 0..2 are done already"):
        cli.cmd_resume(args, evaluator=SyntheticEvaluator())
    assert snapshot(stopped) == before


def test_a_best_file_with_a_non_finite_velocity_is_corrupt(stopped):
    path = rf.best_path(stopped, 0)
    edit_json(path, lambda d: d.update(velocity=float("nan")))
    with pytest.raises(
        RunFolderError, match=r"best.json: corrupt best-of-run file: field 'velocity' must be a finite number, got nan"
    ):
        rf.BestOfRun.read(path)


def test_a_population_thinned_by_the_lifespan_resumes(tmp_path):
    # P = 8, K = 2, lifespan 1: every parent dies each generation, leaving the K children.
    config = small_config(**{"ga.children": 2, "ga.lifespan": 1})
    whole = run_to_end(start_evolution(config, tmp_path / "whole", SyntheticEvaluator())).folder
    cut = run_to_end(start_evolution(config, tmp_path / "cut", SyntheticEvaluator()), stop_after=2).folder
    assert len(rf.RunFolder(cut).checkpoint()[1]["runs"][0]["population"]) == 2
    run_to_end(resume_evolution(cut, synthetic))
    assert_same_run(cut, whole)


def test_resume_generations_extends_a_run_to_the_longer_run(tmp_path, uninterrupted):
    """`resume --generations N` on a finished 6-generation folder, one stopped early and
    one stopped inside generation 0, gives what an uninterrupted N-generation run gives:
    the GA's state is the checkpoint's, only the last generation moves."""
    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    early = run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=3).folder
    unbegun = start_evolution(small_config(), tmp_path / "unbegun", SyntheticEvaluator()).folder
    for folder in (uninterrupted, early, unbegun):
        args = parse(["resume", str(folder), "--generations", "9", "--quiet"])
        assert cli.cmd_resume(args, evaluator=SyntheticEvaluator()) == 0
        assert csv_without_timing(folder) == csv_without_timing(longer.folder)
        assert state_without_timing(folder) == state_without_timing(longer.folder)
        for name in EQUAL_FILES[1:]:
            assert (folder / name).read_text() == (longer.folder / name).read_text(), name
        config = (folder / "config.yaml").read_text().splitlines()
        assert config[1:] == (longer.folder / "config.yaml").read_text().splitlines()[1:]
        assert config[0].endswith("this file is what the run used. Extended from 6 to 9 generations by resume.")
        manifest = json.loads((folder / "manifest.json").read_text())
        assert manifest["sessions"][-1]["generations"] == [6, 9]
        assert (
            manifest["evaluations_per_run"]
            == json.loads((longer.folder / "manifest.json").read_text())["evaluations_per_run"]
        )


def test_an_extension_stopped_before_its_first_generation_changed_nothing(uninterrupted):
    """The longer run is on disk once its first generation is: stopped before that,
    the folder is the finished shorter run, and the same command starts it again."""
    before = snapshot(uninterrupted)
    with pytest.raises(RuntimeError, match="interrupted"):
        run_to_end(resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(fail_after=0), generations=9))
    assert snapshot(uninterrupted) == before
    with pytest.raises(RunFolderError, match="nothing to resume"):
        resume_evolution(uninterrupted, synthetic)
    extended = resume_evolution(uninterrupted, synthetic, generations=9)
    from fgrn_warp.evo.listeners import Checkpointer, drive

    drive(extended, [Checkpointer()], stop_after=6)  # one generation, no report
    assert not (uninterrupted / "summary.md").exists()  # the shorter run's, gone with its state
    assert load_evolution(uninterrupted).config.ga.generations == 9


@pytest.mark.parametrize(
    "generations, message",
    [
        ("5", r"--generations 5 is below the 6 generations configured; a run is extended, never cut"),
        ("6", r"the run is complete \(6 of 6 generations\); nothing to resume"),
    ],
)
def test_resume_generations_refuses_to_cut_a_run_and_writes_nothing(uninterrupted, generations, message):
    before = snapshot(uninterrupted)
    args = parse(["resume", str(uninterrupted), "--generations", generations, "--quiet"])
    with pytest.raises(RunFolderError, match=message):
        cli.cmd_resume(args, evaluator=SyntheticEvaluator())
    assert snapshot(uninterrupted) == before


def test_resume_of_several_folders_writes_nothing_until_every_evaluator_is_built(tmp_path, uninterrupted, monkeypatch):
    other = run_to_end(start_evolution(small_config(seed=2), tmp_path / "other", SyntheticEvaluator())).folder
    before = [snapshot(uninterrupted), snapshot(other)]
    built, closed = [], []

    class Pool(SyntheticEvaluator):
        def close(self):
            closed.append(self)

    def build(config, workers=None):
        if built:
            raise RunFolderError("no such device")
        built.append(Pool())
        return built[-1]

    monkeypatch.setattr(evaluators, "make_evaluator", build)
    args = parse(["resume", str(uninterrupted), str(other), "--generations", "9", "--quiet"])
    with pytest.raises(RunFolderError, match="no such device"):
        cli.cmd_resume(args)
    assert closed == built and [snapshot(uninterrupted), snapshot(other)] == before


def test_resume_generations_refuses_an_experiment2_child_run(tmp_path):
    folder = run_to_end(start_evolution(small_config(), tmp_path / "exp2", SyntheticEvaluator())).folder
    (folder.parent / "experiment2.json").write_text("{}")
    before = snapshot(folder)
    with pytest.raises(RunFolderError, match="a child run of the Experiment 2 folder"):
        resume_evolution(folder, synthetic, generations=9)
    assert snapshot(folder) == before


# ---- folders of the format before the state file (tests/data/legacy) ------------------------


def legacy(name, tmp_path):
    """A copy of a folder that fgrn_warp wrote before the state was one file (fgrn-run/1)."""
    (source,) = (LEGACY / name).iterdir()
    shutil.copytree(source, tmp_path / name / source.name)
    return tmp_path / name / source.name


def absolute_paths(folder):
    return [
        p for p in folder.rglob("*") if p.is_file() and re.search(r'(^|["\s=])/(tmp|work|home|root)/', record_text(p))
    ]


@pytest.mark.parametrize("name", ["stopped", "unstarted"])
def test_migrate_converts_an_old_folder_and_resume_gives_the_uninterrupted_run(tmp_path, uninterrupted, name, capsys):
    """A folder stopped after generation 2, and one stopped inside generation 0 (config
    and manifest alone), converted: the result of `resume` is the uninterrupted run's."""
    folder = legacy(name, tmp_path)
    assert absolute_paths(folder)
    with pytest.raises(
        RunFolderError,
        match="python tools/migrate.py" if name == "stopped" else "checkpoint.json.gz is missing",
    ):
        resume_evolution(folder, synthetic)
    assert tool("migrate").main([str(folder)]) == 0
    assert "converted" in capsys.readouterr().out
    assert not absolute_paths(folder) and not (folder / "initial_population.json").exists()
    before = snapshot(folder)
    assert tool("migrate").migrate([folder]) == [f"{folder}: in today's format already; its derived files made again"]
    assert snapshot(folder) == before
    run_to_end(resume_evolution(folder, synthetic))
    assert_same_run(folder, uninterrupted, EQUAL_FILES[1:])
    config = (folder / "config.yaml").read_text().splitlines()
    assert config[1:] == (uninterrupted / "config.yaml").read_text().splitlines()[1:]
    assert json.loads((folder / "manifest.json").read_text())["sessions"][0]["start_generation"] == 0


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0]["population"][3].update(born="x")),
            r"checkpoint.json: run 0 individual 3: field 'born' must be an integer, got 'x'",
        ),
        (
            lambda f: (f / "config.yaml").write_text(
                (f / "config.yaml").read_text().replace("lifespan: 10", "lifespan: 9")
            ),
            r"differs from .*config.yaml in field 'ga.lifespan' \(10 in the checkpoint, 9 in config.yaml\)",
        ),
        (lambda f: edit_json(f / "manifest.json", lambda d: d.update(sessions=3)), r"field 'sessions' is 3"),
        (lambda f: (f / "config.yaml").unlink(), "config.yaml is missing"),
    ],
)
def test_migrate_refuses_a_bad_folder_and_changes_nothing(tmp_path, damage, message):
    good, bad = legacy("unstarted", tmp_path), legacy("stopped", tmp_path)
    damage(bad)
    before = [snapshot(good), snapshot(bad)]
    with pytest.raises(RunFolderError, match=message):
        tool("migrate").migrate([good, bad])
    assert [snapshot(good), snapshot(bad)] == before


def test_a_migrated_folder_from_before_the_fgrn_options_resumes_under_the_first_rules(tmp_path):
    """An old folder without `fgrn:` (made before the options existed) keeps the rules
    it evolved under: the first ones, written out in its state."""
    import yaml

    from fgrn_warp.fgrn.options import FIRST_RULES

    folder = legacy("stopped", tmp_path)
    data = yaml.safe_load((folder / "config.yaml").read_text())
    del data["fgrn"]
    (folder / "config.yaml").write_text(yaml.safe_dump(data, sort_keys=False))
    for name in ("checkpoint.json", "manifest.json"):
        edit_json(folder / name, lambda d: (d.get("config", {}).pop("fgrn", None), d.pop("fgrn", None)))
    tool("migrate").migrate([folder])
    first = small_config(**{"fgrn.behavioural_ct_check": True, "fgrn.command_threshold": 1 / 3})
    whole = run_to_end(start_evolution(first, tmp_path / "whole", SyntheticEvaluator())).folder
    resumed = resume_evolution(folder, synthetic)
    assert resumed.config.fgrn == FIRST_RULES
    run_to_end(resumed)
    assert csv_without_timing(folder) == csv_without_timing(whole)
    assert "gate on, command threshold 0.333333" in (folder / "summary.md").read_text()
