"""The fitness is a named, recorded part of an experiment (fgrn_warp.fitness): velocity by
default, another registered or named module:function; a run folder is reported and
re-evaluated with its own, or refused with one clear line where this process lacks it."""

import json

import numpy as np
import pytest
import yaml

import fgrn_warp
from fgrn_warp.cli import main
from fgrn_warp.errors import ConfigError
from fgrn_warp.fitness import Trajectories, fitness_function, fitness_of, register_fitness, unknown_fitness
from fgrn_warp.reevaluation import reevaluate

TINY = {"runs": 1, "ga.population": 3, "ga.children": 2, "ga.generations": 2, "device": "cpu"}


def trajectories(com):
    com = np.asarray(com, dtype=float)
    return Trajectories(np.ones(len(com)), np.ones(len(com), bool), com, np.zeros((len(com), 2, 1)), None, 2.0)


def test_velocity_is_the_default_and_another_is_found_by_name_or_import():
    t = trajectories([[[0, 0, 0], [1, 0, 0]], [[0, 0, 0], [-3, 0, 0]]])
    assert fgrn_warp.load_experiment("quadruped").fitness == "velocity"
    assert fitness_of("velocity", t).tolist() == [1.0, 1.0]  # the episode's own measure, untouched
    assert fitness_of("fitnesses:backward_x", t).tolist() == [-0.5, 1.5]
    register_fitness("test_twice_x", lambda t: 2 * t.com[:, -1, 0])
    assert fitness_of("test_twice_x", t).tolist() == [2.0, -6.0]
    assert unknown_fitness("test_twice_x") is None and "registered" in unknown_fitness("nope")
    assert "cannot be imported" in unknown_fitness("no_such_module:f")
    assert "no function 'g'" in unknown_fitness("fitnesses:g")
    with pytest.raises(ConfigError, match="field 'fitness' is not registered here"):
        fgrn_warp.load_experiment("quadruped", ["fitness=nope"])
    with pytest.raises(ConfigError, match="default fitness"):
        register_fitness("velocity", lambda t: t.velocity)
    with pytest.raises(ConfigError, match="fitness 'nope'"):
        fitness_function("nope")


def test_a_folder_of_an_importable_fitness_is_reported_and_reevaluated_with_it(tmp_path, warp_cpu):
    config = fgrn_warp.load_experiment("two_wheeler", ["trial.duration_s=3", "fitness=fitnesses:backward_x"], TINY)
    result = fgrn_warp.evolve(config, out=tmp_path, listeners=[fgrn_warp.RunReport()])
    assert yaml.safe_load((result.folder / "config.yaml").read_text())["fitness"] == "fitnesses:backward_x"
    assert "fitness: `fitnesses:backward_x`" in (result.folder / "summary.md").read_text()
    best = result.best
    alone = fgrn_warp.evaluate(best.genome, "two_wheeler", seconds=3, fitness="fitnesses:backward_x")
    plain = fgrn_warp.evaluate(best.genome, "two_wheeler", seconds=3)
    assert alone.velocity[0] == best.velocity and plain.velocity[0] != best.velocity
    record = reevaluate(result.folder, device="cpu", workers=1)
    assert [r["velocity"] for r in record.runs] == [b.velocity for b in result.bests]


def test_a_folder_of_a_fitness_this_process_lacks_is_refused_in_one_line(tmp_path, capsys, warp_cpu):
    register_fitness("test_forward_x", lambda t: t.com[:, -1, 0] - t.com[:, 0, 0])
    config = fgrn_warp.load_experiment("two_wheeler", ["trial.duration_s=1.5", "fitness=test_forward_x"], TINY)
    folder = fgrn_warp.evolve(config, out=tmp_path).folder
    config_yaml = folder / "config.yaml"
    text = config_yaml.read_text()
    config_yaml.write_text(
        text.replace("fitness: test_forward_x", "fitness: test_lost_x")
    )  # as another process sees it
    assert main(["reevaluate", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {config_yaml}: field 'fitness' is 'test_lost_x', which is")
    assert "register_fitness" in err[0] and not (folder / "reevaluated.json").exists()
    assert json.loads((folder / "run-00" / "best.json").read_text())["velocity"] is not None
