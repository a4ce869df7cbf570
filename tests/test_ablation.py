"""Module ablation: freeze each module of a best crawler in turn (short CPU trials)."""

import json

import numpy as np
import pytest
from evolving import run_to_end
from handmade import rotate_where

from fgrn_warp.cli import main
from fgrn_warp.config import load_experiment
from fgrn_warp.evo.evolution import start_evolution
from fgrn_warp.evo.run_folder import best_path
from fgrn_warp.evo.synthetic import SyntheticEvaluator
from fgrn_warp.experiments.ablation import ablate, classify, module_roles, read_best_controllers
from fgrn_warp.experiments.record import MAINLY_ARMS, MAINLY_SHOULDERS, NEITHER

# tests/test_episode.py's SHORT trial; a one-generation GA only to make the run folder.
SHORT = {
    "trial.decisions": 4,
    "trial.duration_s": 6.0,
    "ga.population": 2,
    "ga.children": 1,
    "ga.generations": 1,
    "device": "cpu",
    "evaluation.workers": 1,
}


def run_folder_with(out, genomes, robot="crawler_fl2_up"):
    """A finished run folder whose run-NN/best.json holds genomes[NN]."""
    config = load_experiment(robot, values={**SHORT, "runs": len(genomes)})
    folder = run_to_end(start_evolution(config, out, SyntheticEvaluator())).folder
    for run, genome in enumerate(genomes):
        path = best_path(folder, run)
        path.write_text(json.dumps({**json.loads(path.read_text()), "genome": genome.to_dict()}))
    return folder


@pytest.fixture(scope="module")
def crawler_folder(tmp_path_factory, warp_cpu):
    # Input 2 reaches fa1 alone (a shoulder): its rotation alone makes the crawler move
    # (input 1 reaches fl2 alone, but an arm rotating alone barely moves it in 6 s).
    return run_folder_with(tmp_path_factory.mktemp("runs"), [rotate_where(2), rotate_where(0)])


def test_freezing_the_only_moving_module_kills_the_gait(crawler_folder):
    one, every = ablate([read_best_controllers(crawler_folder)])
    assert one.intact > 0.01 and one.frozen["fa1"] < 0.05 * one.intact
    for name in ("Spline", "fa2", "fl1", "fl2"):
        assert one.frozen[name] == pytest.approx(one.intact, rel=0.02), name
    assert one.classification.label == MAINLY_SHOULDERS
    assert one.classification.arm_loss < 0.02 * one.classification.shoulder_loss
    assert every.intact > 0.005 and not one.invalid and not every.invalid
    # The folder's own trials: the CLI gives the same numbers, as JSON and into --out.
    out = crawler_folder.parent / "ablation"
    assert (
        main(["ablate", str(crawler_folder), "--device", "cpu", "--json", "--out", str(out), "--modules", "fa1"]) == 0
    )
    record = json.loads((out / "ablation.json").read_text())
    assert record["format"] == "fgrn-ablation/1"
    first = record["runs"][0]
    assert first["intact"] == one.intact and first["frozen"]["fa1"] == one.frozen["fa1"]
    assert list(first["frozen"]) == ["fa1", "fa2", "fl1", "fl2"]  # the spine only when asked for


def test_classification_rule():
    roles = module_roles("crawler", "test")
    assert roles.shoulders == ("fa1", "fa2") and roles.arms == ("fl1", "fl2")
    arms = classify(0.03, {"Spline": 0.03, "fa1": 0.028, "fa2": 0.031, "fl1": 0.02, "fl2": 0.005}, roles)
    assert arms.label == MAINLY_ARMS and arms.important_arm == "fl2"
    assert arms.shoulder_loss == pytest.approx(0.001) and arms.arm_loss == pytest.approx(0.0175)
    shoulders = classify(0.03, {"Spline": 0.0, "fa1": 0.0, "fa2": 0.03, "fl1": 0.025, "fl2": 0.03}, roles)
    assert shoulders.label == MAINLY_SHOULDERS and shoulders.important_arm == "fl1"
    still = classify(0.0, {n: 0.0 for n in roles.names}, roles)
    assert still.label == NEITHER and still.important_arm == "fl1"  # first arm on a tie


def test_masks_are_per_world(tmp_path):
    # A stand-in evaluator records the batch: one world per (run, frozen module) plus the intact one.
    class Recorder:
        def evaluate(self, genomes, failed=None, options=None):
            self.failed = np.asarray(failed)
            n = len(genomes)
            return type(
                "R", (), {"velocity": np.linspace(0.01, 0.02, n), "valid": np.ones(n, bool), "reasons": [None] * n}
            )()

    recorder = Recorder()
    config = load_experiment("crawler_fl2_up", values={**SHORT, "runs": 2})
    folders = [run_to_end(start_evolution(config, tmp_path / str(k), SyntheticEvaluator())).folder for k in range(2)]
    sources = [read_best_controllers(f) for f in folders]
    ablations = ablate(sources, evaluator_for=lambda config: recorder)
    assert recorder.failed.shape == (2 * 2 * 6, 5)  # one batch: 2 folders × 2 runs × (intact + 5 modules)
    assert recorder.failed[0].sum() == 0 and np.array_equal(recorder.failed[1:6], np.eye(5, dtype=bool))
    assert [a.run for a in ablations] == [0, 1, 0, 1]
    # Each velocity comes back to its run and module: world 6k is run k intact, 6k + 1 + m
    # run k with module m frozen.
    v = np.linspace(0.01, 0.02, 24)
    names = list(ablations[0].frozen)
    assert names == ["Spline", "fa1", "fa2", "fl1", "fl2"]
    for k, a in enumerate(ablations):
        assert a.intact == v[6 * k] and a.frozen == dict(zip(names, v[6 * k + 1 : 6 * k + 6]))


def test_each_folder_is_ablated_under_its_own_fgrn_rules(tmp_path, monkeypatch):
    # Folders of other rules get other evaluators; --set fgrn.KEY=VALUE changes every folder's.
    from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions

    seen = []

    class Recorder:
        def __init__(self, config):
            seen.append(config.fgrn)

        def evaluate(self, genomes, failed=None, options=None):
            n = len(genomes)
            return type("R", (), {"velocity": np.full(n, 0.01), "valid": np.ones(n, bool), "reasons": [None] * n})()

    folders = [
        run_to_end(
            start_evolution(
                load_experiment("crawler_fl2_up", [f"fgrn.command_threshold={t}"], {**SHORT, "runs": 1}),
                tmp_path / str(t),
                SyntheticEvaluator(),
            )
        ).folder
        for t in (0.1, 0.2)
    ]
    ablate([read_best_controllers(f) for f in folders], evaluator_for=Recorder)
    assert seen == [FgrnOptions(command_threshold=0.1), FgrnOptions(command_threshold=0.2)]
    seen.clear()
    monkeypatch.setattr("fgrn_warp.experiments.ablation.make_evaluator", Recorder)
    argv = [
        "ablate",
        *map(str, folders),
        "--json",
        "--set",
        "fgrn.behavioural_ct_check=true",
        "--set",
        "fgrn.command_threshold=0.3333333333333333",
    ]
    assert main(argv) == 0
    assert seen == [FIRST_RULES]  # one rule set now: one evaluator


@pytest.mark.parametrize("case", ["quadruped", "module", "missing", "incomplete-best"])
def test_bad_input_is_a_clear_error_and_writes_nothing(tmp_path, capsys, case):
    folder = run_folder_with(
        tmp_path / "runs", [rotate_where(0)], robot="quadruped" if case == "quadruped" else "crawler"
    )
    args = ["ablate", str(folder), "--out", str(tmp_path / "out"), "--device", "cpu"]
    expected = {
        "quadruped": [str(folder), "no modules with role 'shoulder' and 'arm'"],
        "module": [str(folder), "no module 'arm9'", "fl1"],
        "missing": ["nothing-here", "no such run folder"],
        "incomplete-best": ["run-00/best.json", "missing"],
    }[case]
    if case == "module":
        args += ["--modules", "arm9"]
    if case == "missing":
        args[1] = str(tmp_path / "nothing-here")
    if case == "incomplete-best":
        best_path(folder, 0).unlink()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    for text in expected:
        assert text in err, (text, err)
    assert not (tmp_path / "out").exists()
