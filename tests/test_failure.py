"""Experiment 2 (module failure) on tiny run folders with a synthetic evaluator that
knows failure masks: the steps, exact resume, the report's Table 3 and bad input."""

import json
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from evolving import record_text, run_to_end

from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evaluation import EvaluationResult
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.listeners import Checkpointer
from fgrn_warp.evo.synthetic import SyntheticEvaluator, landscape_velocity
from fgrn_warp.experiments import record
from fgrn_warp.experiments.failure import run_failure, settings_for
from fgrn_warp.experiments.record import FORMAT
from fgrn_warp.report.run_report import RunReport, write_report
from fgrn_warp.report.tables import spread
from fgrn_warp.robot.morphology import load_robot

TINY = {"runs": 4, "ga.population": 6, "ga.children": 4, "ga.generations": 3, "evaluation.workers": 1}
LISTENERS = [Checkpointer(), RunReport()]  # what the failure command runs the child evolutions with
EQUAL_FILES = ("config.yaml", "summary.md", "run-00/best.json")


class MaskedSynthetic:
    """The synthetic landscape, scaled by the share of the modules still working. The
    shares depend on the genome: the arms carry most of it, fl1 or fl2 more."""

    device_name = "synthetic with failure masks"

    def __init__(self, config):
        self.names = [m.name for m in load_robot(config.robot).modules]
        self.default = np.array([n in config.failed_modules for n in self.names])

    def shares(self, genome):
        f = np.modf(abs(float(genome.coding.sum())) * 7.31)[0]
        return np.array([0.05, 0.1, 0.1, 0.2 + 0.5 * f, 0.7 - 0.5 * f])

    def run(self, genomes, failed=None):
        failed = np.broadcast_to(
            self.default if failed is None else np.asarray(failed, bool), (len(genomes), len(self.names))
        )
        velocity = [landscape_velocity(g) * (1 - self.shares(g)[mask].sum()) for g, mask in zip(genomes, failed)]
        return EvaluationResult(velocity, np.ones(len(genomes), bool), [None] * len(genomes))

    evaluate = run


def experiment1(out, **values):
    config = load_experiment("crawler_fl2_up", values={**TINY, **values})
    return run_to_end(start_evolution(config, out, SyntheticEvaluator())).folder


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    return [experiment1(out), experiment1(out, seed=2)]


@pytest.fixture(scope="module")
def whole(sources, tmp_path_factory):
    settings = settings_for(sources, generations=4, runs=2)
    return run_failure(
        settings,
        tmp_path_factory.mktemp("whole"),
        evaluator_for=MaskedSynthetic,
        log=lambda _: None,
        listeners=LISTENERS,
    )


def ga_state(folder):
    """A child's checkpoint less where and when it ran (sessions, timings, digest)."""
    data = rf.RunFolder(folder).checkpoint()[1]
    for row in data["history"]:
        del row["evaluations_per_s"]
    return {k: v for k, v in data.items() if k not in ("sessions", "provenance", "resolved_from", "digest")}


def normalised_state(folder):
    """experiment2.json with the child folder names (they hold the time) replaced by what they are."""
    state = json.loads((folder / record.STATE).read_text())
    del state["digest"]
    names = {c["folder"]: f"{c['kind']} {c['arm']} of {c['source']}" for c in state["children"]}
    for item in state["children"] + state["results"]["continued"] + [state["results"]["scratch"]]:
        item["folder"] = names[item["folder"]]
    return state


def test_the_steps_of_experiment2(whole, sources):
    state = json.loads((whole / record.STATE).read_text())
    assert state["format"] == FORMAT and state["complete"]
    ablation = state["ablation"]
    assert len(ablation) == 8 and all(a["classification"]["label"] == "mainly arms" for a in ablation)
    average = np.mean([a["intact"] for a in ablation])
    assert state["average"] == pytest.approx(average)
    selected = {(s["folder"], s["run"]): s["arm"] for s in state["selected"]}
    assert selected == {
        (a["folder"], a["run"]): a["classification"]["important_arm"] for a in ablation if a["intact"] > average
    }
    continuations = [c for c in state["children"] if c["kind"] == "continuation"]
    # One child run folder per (source folder, arm), continuing exactly the selected runs.
    assert sorted((c["source"], r, c["arm"]) for c in continuations for r in c["runs"]) == sorted(
        (f, r, arm) for (f, r), arm in selected.items()
    )
    for child in state["children"]:
        config = load_experiment(whole / child["folder"] / "config.yaml")
        assert config.failed_modules == (child["arm"],)
        assert config.ga.generations == (4 if child["kind"] == "continuation" else 3)
    scratch = [c for c in state["children"] if c["kind"] == "scratch"][0]
    counts = {arm: list(selected.values()).count(arm) for arm in ("fl1", "fl2")}
    assert counts[scratch["arm"]] == max(counts.values()) and scratch["runs"] == 2 and scratch["seed"] == 2
    table = state["table3"]
    assert table["before failure (selected)"] > table["all runs"] > 0
    assert table["after failure (selected)"] < table["before failure (selected)"]
    continued = state["results"]["continued"]
    assert len(continued) == len(selected) and all(c["repaired"] >= c["broken"] == c["recorded"] for c in continued)
    # Each cell from the records it stands for: the ablation, the child run folders' bests.
    chosen = [a for a in ablation if (a["folder"], a["run"]) in selected]
    child_best = {
        (c["folder"], c["run"]): json.loads((whole / c["folder"] / f"run-{c['run']:02d}" / "best.json").read_text())
        for c in continued
    }
    scratch_best = [
        json.loads((whole / scratch["folder"] / f"run-{r:02d}" / "best.json").read_text())["velocity"] for r in (0, 1)
    ]
    assert all(c["recorded"] == child_best[c["folder"], c["run"]]["velocity"] for c in continued)
    assert all(child_best[key]["failed_modules"] == [c["arm"]] for key, c in zip(child_best, continued))
    assert table == pytest.approx(
        {
            "all runs": np.mean([a["intact"] for a in ablation]),
            "before failure (selected)": np.mean([a["intact"] for a in chosen]),
            "after failure (selected)": np.mean([a["frozen"][selected[a["folder"], a["run"]]] for a in chosen]),
            "after 30 more generations, broken": np.mean([c["broken"] for c in continued]),
            "same controllers, repaired": np.mean([c["repaired"] for c in continued]),
            "from scratch, broken (all runs)": np.mean(scratch_best),
        },
        rel=1e-12,
    )
    # Running the finished experiment again changes nothing and starts no new folder.
    before = sorted(p.name for p in whole.iterdir())
    text = (whole / record.STATE).read_text()
    run_failure(
        settings_for(sources, generations=4, runs=2),
        whole.parent,
        evaluator_for=MaskedSynthetic,
        log=lambda _: None,
        listeners=LISTENERS,
    )
    assert sorted(p.name for p in whole.iterdir()) == before and (whole / record.STATE).read_text() == text


@pytest.mark.parametrize("stop_after", [0, 2])
def test_an_interrupted_experiment_resumes_to_the_same_result(whole, sources, tmp_path, stop_after):
    settings = settings_for(sources, generations=4, runs=2)
    cut = run_failure(
        settings,
        tmp_path,
        stop_after=stop_after,
        evaluator_for=MaskedSynthetic,
        log=lambda _: None,
        listeners=LISTENERS,
    )
    state = json.loads((cut / record.STATE).read_text())
    assert not state["complete"] and state["table3"] is None and all(c["folder"] for c in state["children"])
    # While it runs, the report gives the from-scratch runs' best so far.
    from fgrn_warp.report.records import load_failure_record

    running = load_failure_record(cut)
    so_far = running.table3["from scratch, broken (all runs)"]
    assert so_far == pytest.approx(float(np.mean(running.scratch.best_velocity))) and so_far > 0
    assert (
        f"so far {stop_after + 1} of {running.scratch.config.ga.generations} generations"
        in write_report([cut], tmp_path / "part").read_text()
    )
    run_failure(settings, tmp_path, evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS)
    assert normalised_state(cut) == normalised_state(whole)
    ours = json.loads((cut / record.STATE).read_text())["children"]
    theirs = json.loads((whole / record.STATE).read_text())["children"]
    assert len(list(cut.iterdir())) == len(ours) + 1  # the children recorded, reused: no new folders
    for a, b in zip(ours, theirs):
        for name in EQUAL_FILES:
            if (whole / b["folder"] / name).exists():
                assert (cut / a["folder"] / name).read_text() == (whole / b["folder"] / name).read_text(), (
                    b["folder"],
                    name,
                )
        assert ga_state(cut / a["folder"]) == ga_state(whole / b["folder"])


def test_an_experiment_moved_with_its_sources_continues_where_it_stopped(whole, tmp_path):
    """A clone or copy of the tree elsewhere (a new machine, another checkout): the
    record holds its paths relative to itself, so the same command there finds the same
    experiment folder and continues it."""
    first = tmp_path / "first"
    sources = [experiment1(first), experiment1(first, seed=2)]
    cut = run_failure(
        settings_for(sources, generations=4, runs=2),
        first,
        stop_after=0,
        evaluator_for=MaskedSynthetic,
        log=lambda _: None,
        listeners=LISTENERS,
    )
    assert str(tmp_path) not in (cut / record.STATE).read_text()
    moved = tmp_path / "elsewhere"
    first.rename(moved)
    again = run_failure(
        settings_for([moved / s.name for s in sources], generations=4, runs=2),
        moved,
        evaluator_for=MaskedSynthetic,
        log=lambda _: None,
        listeners=LISTENERS,
    )
    assert again == moved / cut.name and sorted(p.name for p in moved.iterdir()) == sorted(
        [cut.name, *(s.name for s in sources)]
    )
    state = record.read_state(again)
    paths = state["settings"]["sources"] + [a["folder"] for a in state["ablation"]]
    paths += [c["source"] for c in state["children"] + state["results"]["continued"]]
    assert all(p.startswith(str(moved)) for p in paths), paths
    assert state["complete"] and state["table3"] == pytest.approx(
        json.loads((whole / record.STATE).read_text())["table3"]
    )


def test_migrate_converts_an_old_experiment2_folder_and_it_continues_to_the_same_result(tmp_path):
    """An Experiment 2 folder written before the state file (absolute paths, children
    with initial_population.json), stopped after generation 1, and its source: converted,
    the same command finishes it as it finishes one begun today."""
    from conftest import tool

    shutil.copytree(Path(__file__).parent / "data" / "legacy" / "exp2", tmp_path / "exp2")
    (source,) = (tmp_path / "exp2" / "runs").iterdir()
    (old,) = (tmp_path / "exp2" / "out").iterdir()
    with pytest.raises(RunFolderError, match="in a clone of fgrn_warp's repository: python tools/migrate.py"):
        record.read_state(old)
    tool("migrate").migrate([source, old])
    texts = [record_text(p) for p in tmp_path.rglob("*") if p.is_file()]
    assert not [t for t in texts if re.search(r'"/(tmp|work|home)/', t)]
    assert not list(tmp_path.rglob("initial_population.json"))
    settings = settings_for([source], generations=4, runs=2)
    run_failure(settings, old.parent, evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS)
    today = run_failure(
        settings, tmp_path / "exp2" / "today", evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS
    )
    assert normalised_state(old) == normalised_state(today)
    for a, b in zip(record.read_state(old)["children"], record.read_state(today)["children"]):
        assert csv_rows(old / a["folder"]) == csv_rows(today / b["folder"])
        for name in ("summary.md", "run-00/best.json"):
            assert (old / a["folder"] / name).read_text() == (today / b["folder"] / name).read_text()


def csv_rows(folder):
    import csv

    with open(folder / "generations.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k != "evaluations_per_s"} for row in csv.DictReader(f)]


def test_report_prints_table3_beside_the_paper_and_extends_fig7(whole, sources, tmp_path):
    children = json.loads((whole / record.STATE).read_text())["children"]
    for given in ([whole, *sources], [whole / children[0]["folder"]]):
        text = write_report(given, tmp_path / "report").read_text()
        assert "| velocity (m/s) | all runs | before failure (selected) | after failure (selected) |" in text
        assert "| paper | 0.0248 | 0.0262 | 0.0145 |" in text
        assert (
            "| velocity (m/s) | after 30 more generations, broken | same controllers, repaired | from scratch, "
            "broken (all runs) |" in text
        )
        assert "| paper | 0.0245 | 0.0235 | 0.0244 |" in text
        state = json.loads((whole / record.STATE).read_text())
        table, values = state["table3"], record.table3_values(state)
        for keys in (record.BEFORE_KEYS, record.AFTER_KEYS):  # mean ± sd (n) where several runs give a number
            assert "| ours | " + " | ".join(spread(table[k], values[k]) for k in keys) + " |" in text
        assert any(table[k] is not None and len(values[k]) > 1 and " ± " in spread(table[k], values[k]) for k in table)
        assert "### Table 3 (c): recovery of each selected run" in text and "Wilcoxon signed-rank" in text
        assert (tmp_path / "report" / "fig7.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "the continuation runs' curves follow" in text
        assert "Dashed: the best of the runs evolved from scratch with the arm failed." in text
    assert "| crawler | 0.0210 | 0.0248 | 0.0038 |" not in text  # Table 2 only for the folders given


def test_select_all_continues_every_run_and_runs_0_evolves_none_from_scratch(whole, sources, tmp_path):
    """`failure --select all --runs 0`: every run continued with its more important arm
    failed (the variant for runs that use no arm), no run from scratch; the paper's rule
    keeps its records and folder."""
    default = settings_for(sources, generations=4, runs=2)
    assert "select" not in default.to_dict()  # records made before the option still match
    assert whole.name == f"experiment2-{default.digest()}"
    settings = settings_for(sources, generations=4, runs=0, select="all")
    assert settings.to_dict()["select"] == "all" and settings.digest() != default.digest()
    folder = run_failure(settings, tmp_path, evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS)
    state = json.loads((folder / record.STATE).read_text())
    paper = json.loads((whole / record.STATE).read_text())
    assert state["ablation"] == paper["ablation"] and state["complete"]
    every = {(a["folder"], a["run"]): a["classification"]["important_arm"] for a in state["ablation"]}
    assert {(s["folder"], s["run"]): s["arm"] for s in state["selected"]} == every
    assert len(every) > len(paper["selected"])  # the paper's rule leaves runs out here
    assert "every run" in state["selection_rule"] and all(c["kind"] == "continuation" for c in state["children"])
    continued = state["results"]["continued"]
    assert sorted((c["source"], c["source_run"], c["arm"]) for c in continued) == sorted(
        (f, r, arm) for (f, r), arm in every.items()
    )
    assert state["results"]["scratch"] is None
    table = state["table3"]
    ablation = state["ablation"]
    assert table.pop("from scratch, broken (all runs)") is None
    assert table == pytest.approx(
        {
            "all runs": np.mean([a["intact"] for a in ablation]),
            "before failure (selected)": np.mean([a["intact"] for a in ablation]),
            "after failure (selected)": np.mean([a["frozen"][a["classification"]["important_arm"]] for a in ablation]),
            "after 30 more generations, broken": np.mean([c["broken"] for c in continued]),
            "same controllers, repaired": np.mean([c["repaired"] for c in continued]),
        },
        rel=1e-12,
    )
    text = write_report([whole, folder], tmp_path / "report").read_text()
    assert f"`{folder.name}`: 8 of 8 runs selected (every run, `--select all`: not the paper's rule" in text
    assert f"`{folder.name}`: 3 more generations from each selected run's final population" in text
    assert "from scratch: none (`--runs 0`)." in text
    values = record.table3_values(state)
    after = " | ".join(spread(table[k], values[k]) for k in record.AFTER_KEYS[:2])  # from scratch: –
    assert f"| ours [{folder.name}] | {after} | – |" in text
    assert f"| ours [{whole.name}] | " in text  # the paper's rule beside it, its own row


def test_a_running_continuation_reports_its_best_so_far(sources, tmp_path):
    settings = settings_for(sources, generations=4, runs=0, select="all")
    cut = run_failure(
        settings, tmp_path, stop_after=1, evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS
    )
    from fgrn_warp.report.records import load_failure_record

    running = load_failure_record(cut)
    assert not running.complete and running.continuations
    so_far = np.concatenate([r.best_velocity for r in running.continuations])
    assert running.table3["after 30 more generations, broken"] == pytest.approx(float(so_far.mean()))
    assert running.table3["same controllers, repaired"] is None
    assert (
        "(best velocity so far, recorded broken: 2 of 4 generations)"
        in write_report([cut], tmp_path / "part").read_text()
    )


@pytest.mark.parametrize("continued", [True, False])
def test_fig7_draws_the_failure_curves_in_the_crawler_panel(whole, sources, continued):
    """The continuation after Experiment 1's last generation, and the from-scratch best
    from generation 0; with no run selected (no continuation) the from-scratch best alone."""
    import matplotlib.pyplot as plt

    from fgrn_warp.report.figures import figure_fig7
    from fgrn_warp.report.records import load_failure_record, load_run_folder

    failure = load_failure_record(whole)
    assert failure.continuations and failure.scratch is not None
    if not continued:
        failure = replace(failure, continuations=[])
    fig = figure_fig7([load_run_folder(s) for s in sources], [failure])
    try:
        (panel,) = fig.axes
        lines = {line.get_label(): line for line in panel.lines}
        scratch = lines["best, from scratch, arm failed"]
        assert list(scratch.get_xdata()) == list(range(failure.scratch.generations_done))
        best = failure.scratch.per_generation("best")
        assert np.allclose(scratch.get_ydata(), np.nanmean(best, axis=0))
        assert ("best, arm failed" in lines) == continued and ("average, arm failed" in lines) == continued
        if continued:
            assert lines["best, arm failed"].get_xdata()[0] == len(lines["best"].get_xdata())
    finally:
        plt.close(fig)


@pytest.mark.parametrize("case", ["quadruped", "no-such-arm", "shoulder", "incomplete", "failed-source", "runs"])
def test_bad_input_names_the_folder_or_module_and_writes_nothing(sources, tmp_path, capsys, case):
    given = [str(sources[0])]
    extra = []
    if case == "quadruped":
        given.append(str(_quadruped(tmp_path)))
        expected = ["quadruped", "no modules with role 'shoulder' and 'arm'"]
    elif case == "no-such-arm":
        extra, expected = ["--arm", "arm9"], ["--arm", "no module 'arm9'", "fl1"]
    elif case == "shoulder":
        extra, expected = ["--arm", "fa1"], ["'fa1'", "not an arm", "fl1, fl2"]
    elif case == "runs":
        extra, expected = ["--runs", "-1"], ["--runs must be ≥ 0, got -1"]
    elif case == "incomplete":
        config = load_experiment("crawler_fl2_up", values=TINY)
        folder = run_to_end(start_evolution(config, tmp_path / "cut", SyntheticEvaluator()), stop_after=0).folder
        given.append(str(folder))
        expected = [str(folder), "stopped at generation 1 of 3", "resume"]
    else:
        folder = experiment1(tmp_path / "failed", failed_modules=["fl1"])
        given.append(str(folder))
        expected = [str(folder), "failed"]
    out = tmp_path / "out"
    assert main(["failure", *given, "--out", str(out), "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    for text in expected:
        assert text in err, (text, err)
    assert not out.exists()


def test_an_unknown_selection_is_refused_by_the_parser_and_writes_nothing(sources, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as stop:
        main(["failure", str(sources[0]), "--out", str(out), "--select", "arms"])
    assert stop.value.code == 2
    assert "argument --select: invalid choice: 'arms' (choose from 'arm-users', 'all')" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="--select must be one of arm-users, all, got 'arms'"):
        settings_for(sources, select="arms")
    assert not out.exists()


def test_a_source_extended_after_the_experiment_was_recorded_is_refused(tmp_path):
    """The record's ablation measured the sources' bests; a source extended since
    (`resume --generations`) has others: the same command refuses, naming the run."""
    from fgrn_warp.evo.evolution import resume_evolution

    source = experiment1(tmp_path / "runs")
    settings = settings_for([source], generations=2, runs=0, select="all")
    out = tmp_path / "out"
    folder = run_failure(settings, out, stop_after=0, evaluator_for=MaskedSynthetic, log=lambda _: None)
    run_to_end(resume_evolution(source, lambda config: SyntheticEvaluator(), generations=12))
    changed = [
        r
        for r in range(4)
        if json.loads((source / f"run-{r:02d}" / "best.json").read_text())["velocity"]
        != json.loads((folder / record.STATE).read_text())["ablation"][r]["recorded"]
    ]
    assert changed  # the longer run found better bests
    text = (folder / record.STATE).read_text()
    with pytest.raises(RunFolderError, match=rf"run {changed[0]} with best velocity .* but its best.json now"):
        run_failure(settings, out, evaluator_for=MaskedSynthetic, log=lambda _: None)
    assert (folder / record.STATE).read_text() == text


def test_runs_0_drops_the_seed_of_the_runs_from_scratch(sources):
    assert settings_for(sources, runs=0, seed=7) == settings_for(sources, runs=0)


def _quadruped(tmp_path):
    config = load_experiment("quadruped", values=TINY)
    return run_to_end(start_evolution(config, tmp_path / "q", SyntheticEvaluator())).folder


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda s: s.update(bogus=1), "corrupt experiment record: unknown field 'bogus'"),
        (lambda s: s.pop("average"), "field 'average' is missing"),
        (lambda s: s["ablation"][0].update(intact=float("nan")), "ablation 0: field 'intact' is nan"),
        (lambda s: s["ablation"][1]["frozen"].update(fl1=None), "ablation 1: field 'frozen.fl1' is None"),
        (lambda s: s["ablation"][2].pop("recorded"), "ablation 2: fields"),
        (lambda s: s["settings"].update(select="some"), "field 'settings' is not a mapping with select"),
    ],
)
def test_a_corrupt_experiment_record_is_refused_and_left_alone(whole, tmp_path, damage, message):
    copy = tmp_path / whole.name
    shutil.copytree(whole, copy)
    path = copy / record.STATE
    state = json.loads(path.read_text())
    damage(state)
    path.write_text(json.dumps(state))
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    with pytest.raises(RunFolderError, match=re.escape(message)):
        record.read_state(copy)
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("command", ["failure", "ablate"])
def test_failure_and_ablate_close_their_worker_pools_when_interrupted(sources, tmp_path, monkeypatch, command):
    # A PoolEvaluator left open would make the interpreter wait for its running slices at exit.
    from fgrn_warp import evaluators
    from fgrn_warp.experiments import ablation, failure

    made, closed = [], []

    class Pool(MaskedSynthetic):
        def close(self):
            closed.append(self)

    def make(config, workers=None, device=None):
        made.append(Pool(config))
        return made[-1]

    def interrupted(settings, out, device, stop_after, evaluator_for, **_):
        evaluator_for(load_experiment("crawler_fl2_up"))
        raise KeyboardInterrupt

    def interrupted_ablation(sources, modules, device, evaluator_for):
        evaluator_for(sources[0].config)
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluators, "make_evaluator", make)
    monkeypatch.setattr(failure, "run_failure", interrupted)
    monkeypatch.setattr(ablation, "ablate", interrupted_ablation)
    argv = [command, str(sources[0]), "--workers", "2"] + (["--out", str(tmp_path), "--quiet"] * (command == "failure"))
    if command == "failure":
        assert main(argv) == 130
    else:
        with pytest.raises(KeyboardInterrupt):
            main(argv)
    assert made and closed == made


HOLDER = """import sys
from fgrn_warp.folders import hold
with hold(sys.argv[1]):
    print("held", flush=True)
    sys.stdin.read()
"""


def test_one_writer_per_experiment_folder(sources, whole, tmp_path, capsys):
    """A second `failure` on the same experiment, or a `resume` or `reevaluate` of one of
    its child runs, is refused while another command holds the experiment's folder (issue 46)."""
    import subprocess
    import sys

    from fgrn_warp.experiments.failure import experiment_folder

    settings = settings_for(sources, generations=4, runs=2)
    folder = experiment_folder(tmp_path, settings)
    folder.mkdir(parents=True)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(RunFolderError, match=rf"in use by another fgrn_warp command \(pid {holder.pid}\)"):
            run_failure(settings, tmp_path, evaluator_for=MaskedSynthetic, log=lambda _: None, listeners=LISTENERS)
        assert list(folder.iterdir()) == [folder / ".fgrn-warp.lock"]
    finally:
        holder.kill()
        holder.wait()
    child = next(p for p in whole.iterdir() if rf.RunFolder(p).begun)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(whole)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline() == "held\n"
        for command in ("resume", "reevaluate"):
            assert main([command, str(child)]) == 2
            err = capsys.readouterr().err
            assert f"{whole.resolve()}: in use by another fgrn_warp command (pid {holder.pid})" in err
    finally:
        holder.kill()
        holder.wait()
