"""The Python front door (fgrn_warp.api through the package's `__init__`): a small named
surface, light to import, and the same records the command line writes."""

import subprocess
import sys

import pytest
import yaml

import fgrn_warp
from fgrn_warp.evo.synthetic import SyntheticEvaluator


def test_the_package_names_its_front_door_and_imports_light():
    assert {"load_robot", "load_experiment", "evaluate", "evolve", "Result", "register_fitness"} <= set(dir(fgrn_warp))
    code = "import sys, fgrn_warp; print('warp' in sys.modules, callable(fgrn_warp.load_robot))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]  # Warp comes with the first evaluation, not with the import
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        fgrn_warp.nothing  # noqa: B018


def test_load_robot_takes_a_name_a_path_or_a_mapping_checked_as_a_file():
    from fgrn_warp.files import asset_dir

    mapping = yaml.safe_load((asset_dir("robots") / "two_wheeler.yaml").read_text()) | {"name": "mine"}
    robot, packaged = fgrn_warp.load_robot(mapping), fgrn_warp.load_robot("two_wheeler")
    assert robot.name == "mine" and [m.lattice for m in robot.modules] == [m.lattice for m in packaged.modules]
    assert [m.name for m in fgrn_warp.load_robot(mapping).modules] == ["axle", "wheel1", "wheel2"]
    with pytest.raises(fgrn_warp.ConfigError, match="robot 'mine'.*modul"):
        fgrn_warp.load_robot({"name": "mine", "modules": "none"})


class Counting(fgrn_warp.Listener):
    def __init__(self):
        self.generations, self.finished_runs = [], 0

    def generation(self, evolution, stats):
        self.generations.append(evolution.generation - 1)

    def finished(self, evolution):
        self.finished_runs += 1


def test_evolve_writes_the_run_folder_tells_the_listeners_and_returns_the_result(tmp_path):
    config = fgrn_warp.load_experiment(
        "quadruped", values={"runs": 2, "ga.population": 4, "ga.children": 2, "ga.generations": 3}
    )
    listener = Counting()
    result = fgrn_warp.evolve(config, out=tmp_path, listeners=[listener], evaluator=SyntheticEvaluator())
    assert listener.generations == [0, 1, 2] and listener.finished_runs == 1
    assert [row["generation"] for row in result.generations] == [0, 0, 1, 1, 2, 2]  # two runs each
    assert len(result.bests) == 2 and result.best.velocity == max(b.velocity for b in result.bests)
    assert result == fgrn_warp.Result.read(result.folder)
    assert not (result.folder / "summary.md").exists()  # evolution writes no report: a listener does
