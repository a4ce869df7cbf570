"""Run folders: what they hold, exact resume, and refusing folders that cannot be resumed."""

import argparse
import csv
import json
import shutil
from dataclasses import replace

import pytest
from evolving import run_to_end

from fgrn_warp import evaluators
from fgrn_warp.config import load_experiment
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo import cli
from fgrn_warp.evo.evolution import resume_evolution, start_evolution
from fgrn_warp.evo.run_folder import RunFolderError
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.fgrn.genome import load_genome

SMALL = {"runs": 2, "ga.population": 8, "ga.children": 6, "ga.generations": 6}
# Files whose whole content an interrupted-and-resumed run must share with an uninterrupted one.
EQUAL_FILES = ("config.yaml", "run-00/best.json", "run-01/best.json", "summary.md")


def small_config(**values):
    return load_experiment("crawler", values={**SMALL, **values})


def csv_without_timing(folder):
    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "evaluations_per_s"} for row in csv.DictReader(f)]


def checkpoint_without_timing(folder):
    data = json.loads((folder / "checkpoint.json").read_text())
    for row in data["history"]:
        del row["evaluations_per_s"]
    return data


def assert_same_run(a, b):
    for name in EQUAL_FILES:
        assert (a / name).read_text() == (b / name).read_text(), name
    assert csv_without_timing(a) == csv_without_timing(b)
    assert checkpoint_without_timing(a) == checkpoint_without_timing(b)


@pytest.fixture
def uninterrupted(tmp_path):
    return run_to_end(start_evolution(small_config(), tmp_path / "whole", SyntheticEvaluator())).folder


def test_run_folder_contents(uninterrupted):
    folder = uninterrupted
    assert folder.name.startswith("crawler-") and folder.name.endswith("-s1")
    for name in (
        "config.yaml",
        "manifest.json",
        "checkpoint.json",
        "generations.csv",
        "fig7.png",
        "summary.md",
        "run-00/best.json",
        "run-01/best.json",
    ):
        assert (folder / name).is_file(), name
    assert not list(folder.rglob(".*.tmp"))
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["format"] == "fgrn-run/1" and manifest["seed"] == 1
    assert manifest["runs"] == [{"run": 0, "entropy": 1, "spawn_key": [0]}, {"run": 1, "entropy": 1, "spawn_key": [1]}]
    assert manifest["packages"]["numpy"] and manifest["packages"]["python"]
    # The stack `fgrn-warp --version` names, for the folder and for the session that ran it.
    assert all(manifest["packages"][p] for p in ("fgrn_warp", "warp-lang", "newton", "mujoco", "mujoco-warp"))
    assert manifest["sessions"][0]["packages"] == manifest["packages"]
    assert manifest["sessions"][0]["device"] == SyntheticEvaluator.device_name
    assert "commit" in manifest["git"]
    rows = csv_without_timing(folder)
    assert len(rows) == 6 * 2 and rows[0].keys() >= {"generation", "run", "best", "mean", "std", "invalid"}
    best = json.loads((folder / "run-01" / "best.json").read_text())
    assert best["run"] == 1 and best["genome"]["format"] == "fgrn-genome/1"
    genome = load_genome(folder / "run-01" / "best.json")
    assert len(genome) == len(best["genome"]["genes"])
    assert max(float(r["best_ever"]) for r in rows if r["run"] == "1") == best["velocity"]
    assert checkpoint_without_timing(folder)["complete"] is True


@pytest.mark.parametrize("batches", [0, 1, 3, 5])
def test_resume_after_a_crash_equals_an_uninterrupted_run(tmp_path, uninterrupted, batches):
    evolution = start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator(fail_after=batches))
    with pytest.raises(RuntimeError, match="interrupted"):
        run_to_end(evolution)
    assert not (evolution.folder / "summary.md").exists()
    resumed = run_to_end(resume_evolution(evolution.folder, lambda config: SyntheticEvaluator()))
    assert resumed.complete
    assert_same_run(resumed.folder, uninterrupted)
    sessions = json.loads((resumed.folder / "manifest.json").read_text())["sessions"]
    assert [s["start_generation"] for s in sessions] == [0, batches]


def test_stop_and_resume_twice(tmp_path, uninterrupted):
    folder = run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=1).folder
    assert checkpoint_without_timing(folder)["generation"] == 2
    run_to_end(resume_evolution(folder, lambda config: SyntheticEvaluator()), stop_after=3)
    run_to_end(resume_evolution(folder, lambda config: SyntheticEvaluator()))
    assert_same_run(folder, uninterrupted)


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def stopped(tmp_path):
    return run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=2).folder


def edit_json(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def younger(runs):
    """A survivor (age > 0) made a generation younger than its birth allows."""
    old = next(ind for run in runs for ind in run["population"] if ind["age"] > 0)
    old["age"] -= 1


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda f: (f / "checkpoint.json").write_text('{"format": "fgrn-run/1", "gen'),
            "corrupt checkpoint, not valid JSON",
        ),
        (lambda f: edit_json(f / "checkpoint.json", lambda d: d.update(format="fgrn-run/0")), "another version"),
        (lambda f: edit_json(f / "manifest.json", lambda d: d.update(format="fgrn-run/2")), "another version"),
        (lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"].pop()), "corrupt checkpoint"),
        (
            lambda f: edit_json(
                f / "checkpoint.json", lambda d: d["runs"][1]["population"][0]["genome"].update(genes=[])
            ),
            "run 1 individual 0",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0].update(rng={"bit_generator": "MT19937"})),
            "run 0",
        ),
        (
            lambda f: (f / "config.yaml").write_text(
                (f / "config.yaml").read_text().replace("lifespan: 10", "lifespan: 9")
            ),
            r"differs from .*config.yaml in field 'ga.lifespan' \(10 in the checkpoint, 9 in config.yaml\); "
            "was config.yaml edited",
        ),
        (
            lambda f: (f / "config.yaml").write_text(
                (f / "config.yaml").read_text().replace("lifespan: 10", "lifespan: 10\n  elitism: 2")
            ),
            "ga.elitism",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0]["population"][0].update(velocity=None)),
            r"run 0 individual 0: corrupt checkpoint: field 'velocity' is None, expected a finite number",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][1]["best"].update(velocity=float("nan"))),
            r"run 1 best: corrupt checkpoint: field 'velocity' is nan",
        ),
        (
            lambda f: edit_json(
                f / "checkpoint.json", lambda d: d["runs"][0].update(population=d["runs"][0]["population"][3:])
            ),
            r"run 0: corrupt checkpoint: field 'population' holds 5 individuals; after generation 2 "
            r"ga.population 8 and ga.children 6 leave 6..8",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0]["population"][2].update(age=-3)),
            r"run 0 individual 2: corrupt checkpoint: field 'age' is -3",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0]["population"][2].update(born=7)),
            r"run 0 individual 2: corrupt checkpoint: field 'born' is 7, expected an integer ≥ 0 and ≤ 2",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0]["population"][1].pop("valid")),
            r"run 0 individual 1: corrupt checkpoint: field 'valid' is missing",
        ),
        (lambda f: edit_json(f / "checkpoint.json", lambda d: d.update(bogus=1)), "unknown field 'bogus'"),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d.update(generation="one")),
            r"checkpoint.json: corrupt checkpoint: field 'generation' is 'one', expected an integer ≥ 1",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][1].update(invalid=10**6)),
            r"run 1: corrupt checkpoint: field 'invalid' is 1000000",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][1]["rng"].update(state="x")),
            r"run 1: corrupt checkpoint: field 'rng' is not a PCG64 state",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][1]["rng"]["state"].update(state=-1)),
            r"run 1: corrupt checkpoint: field 'rng' is not a PCG64 state",
        ),
        # What the GA's bookkeeping makes true: counts, ages, ranking, the best so far, the history.
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][0].update(evaluations=99)),
            r"run 0: corrupt checkpoint: field 'evaluations' is 99; generations 0..2 of ga.population 8 and "
            r"ga.children 6 make 20",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: younger(d["runs"])),
            r"run \d individual \d+: corrupt checkpoint: field 'age' is \d+; born in generation \d, after "
            r"generation 2 it is \d \(below ga.lifespan 10\)",
        ),
        (
            lambda f: edit_json(
                f / "checkpoint.json",
                lambda d: d["runs"][0]["population"][3].update(velocity=d["runs"][0]["best"]["velocity"]),
            ),
            r"run 0 individual 3: corrupt checkpoint: field 'velocity' is .*, above individual 2's .*; the "
            "population is ranked best first",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["runs"][1]["best"].update(velocity=-1.0)),
            r"run 1 best: corrupt checkpoint: field 'velocity' is -1.0, below the population's best",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["history"][0].update(bogus=1)),
            r"field 'history' row 0: corrupt checkpoint: unknown field 'bogus'",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["history"][3].update(best="fast")),
            r"field 'history' row 3: corrupt checkpoint: field 'best' is 'fast', expected a finite number",
        ),
        (
            lambda f: edit_json(f / "checkpoint.json", lambda d: d["history"][2].update(generation=5)),
            r"field 'history' row 2: corrupt checkpoint: fields 'generation', 'run' are 5, 0, expected 1, 0",
        ),
        # The manifest agrees with config.yaml on what no resume changes.
        (
            lambda f: edit_json(f / "manifest.json", lambda d: d.update(robot="quadruped")),
            r"manifest.json: field 'robot' is 'quadruped', config.yaml says 'crawler'",
        ),
        (
            lambda f: edit_json(f / "manifest.json", lambda d: d["fgrn"].update(command_threshold=0.5)),
            r"manifest.json: field 'fgrn' is .*, config.yaml says",
        ),
        (
            lambda f: edit_json(f / "manifest.json", lambda d: d.update(sessions=3)),
            r"manifest.json: field 'sessions' is 3, expected a list of mappings",
        ),
        (
            lambda f: edit_json(f / "manifest.json", lambda d: d.update(runs=2)),
            r"manifest.json: field 'runs' is 2, expected a list of the runs' seeds",
        ),
        (
            lambda f: edit_json(f / "manifest.json", lambda d: d["runs"].pop()),
            r"manifest.json: field 'runs' holds 1 runs, config.yaml says 2",
        ),
        # The checkpoint lost but generations recorded: refused, not started again from the seed.
        (lambda f: (f / "checkpoint.json").unlink(), "checkpoint.json is missing, but generations.csv records"),
        (lambda f: (f / "config.yaml").unlink(), "config.yaml is missing"),
        (lambda f: (f / "manifest.json").unlink(), "manifest.json"),
    ],
)
def test_a_damaged_folder_is_refused_and_left_alone(stopped, damage, message):
    damage(stopped)
    before = snapshot(stopped)
    with pytest.raises(RunFolderError, match=message):
        resume_evolution(stopped, lambda config: SyntheticEvaluator())
    assert snapshot(stopped) == before


def test_a_complete_folder_is_not_resumed(uninterrupted):
    before = snapshot(uninterrupted)
    with pytest.raises(RunFolderError, match="complete"):
        resume_evolution(uninterrupted, lambda config: SyntheticEvaluator())
    assert snapshot(uninterrupted) == before


def test_resume_finishes_a_complete_folder_without_its_summary(uninterrupted, capsys):
    summary = (uninterrupted / "summary.md").read_text()
    (uninterrupted / "summary.md").unlink()
    (uninterrupted / "fig7.png").unlink()
    args = parse(["resume", str(uninterrupted), "--quiet"])
    assert args.run(args) == 0 and "already complete" in capsys.readouterr().out
    assert (uninterrupted / "summary.md").read_text() == summary and (uninterrupted / "fig7.png").is_file()


def test_resume_repairs_files_derived_from_the_checkpoint(tmp_path, stopped, uninterrupted):
    (stopped / "generations.csv").write_text("generation,run\n")  # as if killed between the two writes
    (stopped / "run-00" / "best.json").unlink()
    run_to_end(resume_evolution(stopped, lambda config: SyntheticEvaluator()))
    assert_same_run(stopped, uninterrupted)


def test_resume_repairs_a_complete_folder_killed_before_its_derived_files(tmp_path, uninterrupted):
    """Killed after the last generation's checkpoint, before generations.csv and the
    best files: `resume` rewrites them from the checkpoint before the summary is made."""
    reference = tmp_path / "reference"
    shutil.copytree(uninterrupted, reference)
    rows = (uninterrupted / "generations.csv").read_text().splitlines(keepends=True)
    (uninterrupted / "generations.csv").write_text("".join(rows[:-2]))  # the last generation's two runs missing
    (uninterrupted / "run-00" / "best.json").unlink()
    (uninterrupted / "summary.md").unlink()
    args = parse(["resume", str(uninterrupted), "--quiet"])
    assert args.run(args) == 0
    assert_same_run(uninterrupted, reference)


def parse(argv):
    parser = argparse.ArgumentParser()
    cli.add_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_cli_evolve_stop_resume_report(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluators, "make_evaluator", lambda config, workers=None: SyntheticEvaluator())
    out = tmp_path / "runs"
    args = parse(
        [
            "evolve",
            "two_wheeler",
            "--seed",
            "7",
            "--runs",
            "2",
            "--pop",
            "10",
            "--generations",
            "4",
            "--trial-seconds",
            "6",
            "--set",
            "ga.mutation_rate=0.05",
            "--out",
            str(out),
            "--stop-after",
            "1",
            "--quiet",
        ]
    )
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

    if "fgrn_warp.evo.cli" not in main_cli._EXTENSIONS:
        monkeypatch.setattr(main_cli, "_EXTENSIONS", (*main_cli._EXTENSIONS, "fgrn_warp.evo.cli"))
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
        "crawler",
        [f"continue_from.run_folder={source}"],
        {**SMALL, "runs": 1, "failed_modules": ["fl1"], "continue_from.runs": [1], **values},
    )


def test_continue_from_another_run_folder(tmp_path, uninterrupted):
    import shutil

    source = tmp_path / "source"
    shutil.copytree(uninterrupted, source)
    final = json.loads((source / "checkpoint.json").read_text())["runs"][1]["population"]
    evaluator = RecordingEvaluator()
    whole = run_to_end(start_evolution(continuing(source, tmp_path), tmp_path / "whole2", evaluator)).folder
    assert [g.to_dict() for g in evaluator.batches_seen[0]] == [ind["genome"] for ind in final]
    assert (whole / "initial_population.json").is_file()
    cut = start_evolution(continuing(source, tmp_path), tmp_path / "cut", SyntheticEvaluator(fail_after=2))
    with pytest.raises(RuntimeError):
        run_to_end(cut)
    shutil.rmtree(source)  # resuming needs only the folder itself
    run_to_end(resume_evolution(cut.folder, lambda config: SyntheticEvaluator()))
    for name in ("config.yaml", "run-00/best.json", "summary.md", "initial_population.json"):
        assert (cut.folder / name).read_text() == (whole / name).read_text(), name
    assert csv_without_timing(cut.folder) == csv_without_timing(whole)


def test_an_evolve_continuing_another_folder_stopped_before_its_copy_restarts(tmp_path, uninterrupted, monkeypatch):
    """Killed between config.yaml and initial_population.json: `resume` reads the source
    populations again, writes the copy and the manifest, and the run is the uninterrupted
    one; with the source gone, it says so and writes nothing."""
    import shutil

    from fgrn_warp.evo import run_folder as rf

    source = tmp_path / "source"
    shutil.copytree(uninterrupted, source)
    whole = run_to_end(start_evolution(continuing(source, tmp_path), tmp_path / "whole", SyntheticEvaluator())).folder
    write = rf.atomic_write_json

    def killed(path, *args, **kwargs):
        if path.name == "initial_population.json":
            raise KeyboardInterrupt
        write(path, *args, **kwargs)

    monkeypatch.setattr(rf, "atomic_write_json", killed)
    for name in ("cut", "gone"):
        with pytest.raises(KeyboardInterrupt):
            start_evolution(continuing(source, tmp_path), tmp_path / name, SyntheticEvaluator())
    monkeypatch.undo()
    (cut,) = (tmp_path / "cut").iterdir()
    assert [p.name for p in cut.iterdir()] == ["config.yaml"]
    run_to_end(resume_evolution(cut, lambda config: SyntheticEvaluator()))
    for name in ("config.yaml", "initial_population.json", "run-00/best.json", "summary.md"):
        assert (cut / name).read_text() == (whole / name).read_text(), name
    assert csv_without_timing(cut) == csv_without_timing(whole)

    shutil.rmtree(source)
    (gone,) = (tmp_path / "gone").iterdir()
    before = snapshot(gone)
    with pytest.raises(RunFolderError, match=r"stopped before copying .*continue_from.run_folder.*no such run folder"):
        resume_evolution(gone, lambda config: SyntheticEvaluator())
    assert snapshot(gone) == before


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


def _as_before_the_options(folder):
    """Strip the `fgrn` section from a run folder, as a folder made before it existed."""
    import yaml

    path = folder / "config.yaml"
    data = yaml.safe_load(path.read_text())
    del data["fgrn"]
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    for name in ("checkpoint.json", "manifest.json"):
        record = json.loads((folder / name).read_text())
        record.get("config", {}).pop("fgrn", None)
        record.pop("fgrn", None)
        (folder / name).write_text(json.dumps(record))


def test_a_folder_from_before_the_fgrn_options_resumes_under_the_first_rules(tmp_path):
    from fgrn_warp.fgrn.options import FIRST_RULES

    first = small_config(**{"fgrn.behavioural_ct_check": True, "fgrn.command_threshold": 1 / 3})
    whole = run_to_end(start_evolution(first, tmp_path / "whole", SyntheticEvaluator())).folder
    old = run_to_end(start_evolution(first, tmp_path / "old", SyntheticEvaluator()), stop_after=2).folder
    _as_before_the_options(old)
    resumed = resume_evolution(old, lambda config: SyntheticEvaluator())
    assert resumed.config.fgrn == FIRST_RULES
    assert make_evaluator(resumed.config).options == FIRST_RULES  # the rules reach the episode
    run_to_end(resumed)
    assert csv_without_timing(resumed.folder) == csv_without_timing(whole)
    assert "gate on, command threshold 0.333333" in (resumed.folder / "summary.md").read_text()
    assert "\nfgrn:" not in (old / "config.yaml").read_text()  # what was written stays as it was


def test_a_cohort_equals_its_evolutions_run_alone(tmp_path):
    # Several experiments in one batch per generation (an options sweep): each run
    # folder ends as it would alone, and the batches hold every experiment's children.
    from fgrn_warp.evo.cohort import CohortError, run_cohort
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
    with pytest.raises(CohortError, match="robot"):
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
    from fgrn_warp.evo import run_folder as rf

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
    with pytest.raises(cli.EvolveError, match=r"--stop-after 1, but generations 0..2 are done already"):
        cli.cmd_resume(args, evaluator=SyntheticEvaluator())
    assert snapshot(stopped) == before


def test_a_best_file_with_a_non_finite_velocity_is_corrupt(stopped):
    from fgrn_warp.evo import run_folder as rf

    path = rf.best_path(stopped, 0)
    edit_json(path, lambda d: d.update(velocity=float("nan")))
    with pytest.raises(RunFolderError, match=r"best.json: corrupt best-of-run file: field 'velocity' is nan"):
        rf.BestOfRun.read(path)


def test_a_population_thinned_by_the_lifespan_resumes(tmp_path):
    # P = 8, K = 2, lifespan 1: every parent dies each generation, leaving the K children.
    config = small_config(**{"ga.children": 2, "ga.lifespan": 1})
    whole = run_to_end(start_evolution(config, tmp_path / "whole", SyntheticEvaluator())).folder
    cut = run_to_end(start_evolution(config, tmp_path / "cut", SyntheticEvaluator()), stop_after=2).folder
    assert len(json.loads((cut / "checkpoint.json").read_text())["runs"][0]["population"]) == 2
    run_to_end(resume_evolution(cut, lambda config: SyntheticEvaluator()))
    assert_same_run(cut, whole)


def test_resume_generations_extends_a_finished_run_to_the_longer_run(tmp_path, uninterrupted):
    """`resume --generations N` on a finished 6-generation folder (and on one stopped
    early) gives what an uninterrupted N-generation run gives: the GA's state is the
    checkpoint's, only the last generation moves."""
    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    stopped = run_to_end(start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator()), stop_after=3).folder
    for folder in (uninterrupted, stopped):
        args = parse(["resume", str(folder), "--generations", "9", "--quiet"])
        assert cli.cmd_resume(args, evaluator=SyntheticEvaluator()) == 0
        assert csv_without_timing(folder) == csv_without_timing(longer.folder)
        assert checkpoint_without_timing(folder) == checkpoint_without_timing(longer.folder)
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


def test_resume_generations_writes_nothing_when_the_evaluator_cannot_be_built(uninterrupted):
    before = snapshot(uninterrupted)

    def broken(config):
        raise RunFolderError("no such device")

    with pytest.raises(RunFolderError, match="no such device"):
        resume_evolution(uninterrupted, broken, generations=9)
    assert snapshot(uninterrupted) == before


def test_an_extension_stopped_after_its_checkpoint_resumes_to_the_longer_run(tmp_path, uninterrupted, monkeypatch):
    """Killed between the checkpoint (extended) and config.yaml (not yet): the plain
    `resume` goes on to the checkpoint's generations and writes config.yaml anew (the
    checkpoint is the truth). Raising config.yaml's generations by hand is still refused."""
    from fgrn_warp.evo import run_folder as rf

    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    config = rf.read_config(uninterrupted)
    rf.write_config(uninterrupted, replace(config, ga=replace(config.ga, generations=9)))
    with pytest.raises(RunFolderError, match="the checkpoint's config differs"):
        resume_evolution(uninterrupted, lambda config: SyntheticEvaluator())
    rf.write_config(uninterrupted, config)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(rf, "write_config", killed)
        with pytest.raises(KeyboardInterrupt):
            resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(), generations=9)
    assert json.loads((uninterrupted / "checkpoint.json").read_text())["config"]["ga"]["generations"] == 9
    assert rf.read_config(uninterrupted).ga.generations == 6
    before = snapshot(uninterrupted)
    with pytest.raises(
        RunFolderError,
        match=r"--generations 8 is below the 9 generations of the extension its "
        r"checkpoint began \(config.yaml still says 6: stopped before it was written\)",
    ):
        resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(), generations=8)
    assert snapshot(uninterrupted) == before
    run_to_end(resume_evolution(uninterrupted, lambda config: SyntheticEvaluator()))
    assert "extends" not in json.loads((uninterrupted / "checkpoint.json").read_text())
    assert csv_without_timing(uninterrupted) == csv_without_timing(longer.folder)
    assert checkpoint_without_timing(uninterrupted) == checkpoint_without_timing(longer.folder)
    assert rf.read_config(uninterrupted).ga.generations == 9
    assert (uninterrupted / "summary.md").read_text() == (longer.folder / "summary.md").read_text()


def test_an_extension_stopped_after_its_config_resumes_to_the_longer_run(tmp_path, uninterrupted, monkeypatch):
    """Killed right after config.yaml (extended), before the summary went and the
    manifest was written: the plain `resume` goes on to the longer run; the shorter
    run's summary goes and the manifest's evaluation count is the longer run's."""
    from fgrn_warp.evo import run_folder as rf

    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    write = rf.write_config

    def killed_after_writing(*args, **kwargs):
        write(*args, **kwargs)
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(rf, "write_config", killed_after_writing)
        with pytest.raises(KeyboardInterrupt):
            resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(), generations=9)
    assert (uninterrupted / "summary.md").exists()
    assert rf.read_config(uninterrupted).ga.generations == 9
    extended = resume_evolution(uninterrupted, lambda config: SyntheticEvaluator())
    assert not (uninterrupted / "summary.md").exists()  # the shorter run's, gone before the run goes on
    run_to_end(extended)
    assert (uninterrupted / "summary.md").read_text() == (longer.folder / "summary.md").read_text()
    assert csv_without_timing(uninterrupted) == csv_without_timing(longer.folder)
    assert checkpoint_without_timing(uninterrupted) == checkpoint_without_timing(longer.folder)
    manifests = [json.loads((f / "manifest.json").read_text()) for f in (uninterrupted, longer.folder)]
    assert manifests[0]["evaluations_per_run"] == manifests[1]["evaluations_per_run"]


@pytest.mark.parametrize("stop_after", [2, None])
def test_lowering_config_generations_by_hand_is_refused_and_writes_nothing(tmp_path, stop_after):
    """config.yaml's generations lowered by hand (a run stopped early, or finished) is
    not taken for an extension cut short: the error names the file and the field."""
    from fgrn_warp.evo import run_folder as rf

    folder = run_to_end(start_evolution(small_config(), tmp_path / "run", SyntheticEvaluator()), stop_after).folder
    config = rf.read_config(folder)
    rf.write_config(folder, replace(config, ga=replace(config.ga, generations=4)))
    before = snapshot(folder)
    message = r"config\.yaml: field 'ga\.generations' is 4, but .*checkpoint\.json says 6; .* set it back to 6"
    with pytest.raises(RunFolderError, match=message):
        resume_evolution(folder, lambda config: SyntheticEvaluator())
    with pytest.raises(RunFolderError, match=message):
        cli.cmd_resume(parse(["resume", str(folder), "--generations", "9", "--quiet"]), evaluator=SyntheticEvaluator())
    assert snapshot(folder) == before


def test_lowering_generations_back_during_an_extension_is_refused(uninterrupted):
    """Stopped inside an extension's first generation (its checkpoint still carries the
    mark), config.yaml set back by hand to the shorter run's generations: refused, not
    taken for an extension cut short before config.yaml."""
    from fgrn_warp.evo import run_folder as rf

    with pytest.raises(RuntimeError, match="interrupted"):
        run_to_end(resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(fail_after=0), generations=9))
    assert json.loads((uninterrupted / "checkpoint.json").read_text())["extends"] == 6
    config = rf.read_config(uninterrupted)
    rf.write_config(uninterrupted, replace(config, ga=replace(config.ga, generations=6)))
    before = snapshot(uninterrupted)
    with pytest.raises(RunFolderError, match=r"field 'ga\.generations' is 6, but .* says 9; .* set it back to 9"):
        resume_evolution(uninterrupted, lambda config: SyntheticEvaluator())
    assert snapshot(uninterrupted) == before


def test_an_extension_before_generation_0_was_done_starts_from_the_seed(tmp_path):
    """A folder stopped inside generation 0 (no checkpoint) extended: config.yaml alone
    changes, no checkpoint of generation 0 is made, and the run is the longer one."""
    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    cut = start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator(fail_after=0))
    with pytest.raises(RuntimeError, match="interrupted"):
        run_to_end(cut)
    assert not (cut.folder / "checkpoint.json").exists()

    def broken(config):
        raise RunFolderError("no such device")

    with pytest.raises(RunFolderError, match="no such device"):
        resume_evolution(cut.folder, broken, generations=9)
    assert not (cut.folder / "checkpoint.json").exists()
    assert "generations: 6" in (cut.folder / "config.yaml").read_text()
    run_to_end(resume_evolution(cut.folder, lambda config: SyntheticEvaluator(), generations=9))
    assert csv_without_timing(cut.folder) == csv_without_timing(longer.folder)
    assert checkpoint_without_timing(cut.folder) == checkpoint_without_timing(longer.folder)


def test_an_evolve_stopped_before_its_manifest_restarts_from_the_seed(tmp_path, uninterrupted, monkeypatch):
    """Killed between config.yaml and manifest.json, nothing computed: `resume` writes
    the manifest `evolve` would have written and the run is the uninterrupted one."""
    from fgrn_warp.evo import run_folder as rf

    def killed(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(rf, "new_manifest", killed)
    with pytest.raises(KeyboardInterrupt):
        start_evolution(small_config(), tmp_path / "cut", SyntheticEvaluator())
    monkeypatch.undo()
    (folder,) = (tmp_path / "cut").iterdir()
    assert [p.name for p in folder.iterdir()] == ["config.yaml"]
    run_to_end(resume_evolution(folder, lambda config: SyntheticEvaluator()))
    assert_same_run(folder, uninterrupted)
    manifest, whole = (json.loads((f / "manifest.json").read_text()) for f in (folder, uninterrupted))
    assert [s["start_generation"] for s in manifest.pop("sessions")] == [0]
    whole.pop("sessions")
    assert manifest == whole


def test_an_extension_stopped_at_its_end_writes_the_longer_runs_summary(tmp_path, uninterrupted):
    """The shorter run's summary goes with the extension: killed after the last
    generation's checkpoint but before the report, `resume` writes the new one."""
    longer = run_to_end(start_evolution(small_config(**{"ga.generations": 9}), tmp_path / "long", SyntheticEvaluator()))
    extended = resume_evolution(uninterrupted, lambda config: SyntheticEvaluator(), generations=9)
    assert not (uninterrupted / "summary.md").exists()
    from fgrn_warp.evo.listeners import Checkpointer, drive

    drive(extended, [Checkpointer()])  # the checkpoint, no report: as if killed before it
    args = parse(["resume", str(uninterrupted), "--quiet"])
    assert cli.cmd_resume(args, evaluator=SyntheticEvaluator()) == 0
    assert (uninterrupted / "summary.md").read_text() == (longer.folder / "summary.md").read_text()


def test_resume_of_several_folders_writes_nothing_until_every_evaluator_is_built(tmp_path, uninterrupted, monkeypatch):
    other = run_to_end(start_evolution(small_config(seed=2), tmp_path / "other", SyntheticEvaluator())).folder
    before = [snapshot(uninterrupted), snapshot(other)]
    built = []

    def build(config, workers=None):
        if built:
            raise RunFolderError("no such device")
        built.append(config)
        return SyntheticEvaluator()

    monkeypatch.setattr(evaluators, "make_evaluator", build)
    args = parse(["resume", str(uninterrupted), str(other), "--generations", "9", "--quiet"])
    with pytest.raises(RunFolderError, match="no such device"):
        cli.cmd_resume(args)
    assert len(built) == 1 and [snapshot(uninterrupted), snapshot(other)] == before


def test_resume_generations_refuses_an_experiment2_child_run(tmp_path):
    folder = run_to_end(start_evolution(small_config(), tmp_path / "exp2", SyntheticEvaluator())).folder
    (folder.parent / "experiment2.json").write_text("{}")
    before = snapshot(folder)
    with pytest.raises(RunFolderError, match="a child run of the Experiment 2 folder"):
        resume_evolution(folder, lambda config: SyntheticEvaluator(), generations=9)
    assert snapshot(folder) == before
