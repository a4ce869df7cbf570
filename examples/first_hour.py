"""A first hour with fgrn_warp from Python (docs/api.md): a robot built from a mapping,
genomes evaluated on it, two generations evolved with a custom fitness, and the result
read back from its run folder. CI runs it (tests/test_examples.py).

    python examples/first_hour.py [OUT]     # OUT: where the run folder goes (default: a temporary folder)
"""

from __future__ import annotations

import sys
import tempfile

import numpy as np

import fgrn_warp

# The two-wheeler, written out (docs/robots.md): an axle and two wheels with tyres.
ROBOT = {
    "name": "my_two_wheeler",
    "description": "An axle and two wheels, as the packaged two_wheeler.",
    "modules": [
        {"name": "axle", "role": "axle", "lattice": [0, 0, -2], "orientation": "+x/90"},
        {"name": "wheel1", "role": "wheel", "lattice": [1, -1, -2], "orientation": "+y/270", "wheel": True},
        {"name": "wheel2", "role": "wheel", "lattice": [1, 1, -2], "orientation": "-y/90", "wheel": True},
    ],
}


@fgrn_warp.register_fitness("forward_x")
def forward_x(trajectories: fgrn_warp.Trajectories) -> np.ndarray:
    """The centre of mass's travel along +x per second: a fitness that rewards one direction."""
    travel = trajectories.com[:, -1, 0] - trajectories.com[:, 0, 0]
    return travel / trajectories.duration_s


def main(out: str) -> fgrn_warp.Result:
    robot = fgrn_warp.load_robot(ROBOT)
    genomes = fgrn_warp.random_genomes(4, seed=1)
    evaluated = fgrn_warp.evaluate(genomes, robot, seconds=3.0)
    print(f"{robot.name}: velocities of 4 random genomes: {np.round(evaluated.velocity, 4).tolist()} m/s")
    again = fgrn_warp.evaluate(genomes, robot, seconds=3.0, fitness="forward_x")
    print(f"{robot.name}: their forward_x: {np.round(again.velocity, 4).tolist()} m/s")

    # The packaged two-wheeler's experiment, small, with the custom fitness (recorded in config.yaml).
    config = fgrn_warp.load_experiment(
        "two_wheeler",
        values={"runs": 1, "ga.population": 4, "ga.children": 2, "ga.generations": 2, "device": "cpu"},
        overrides=["trial.duration_s=3", "fitness=forward_x"],
    )
    result = fgrn_warp.evolve(config, out=out, listeners=[fgrn_warp.RunReport()])
    for row in result.generations:
        print(f"generation {row['generation']}: best {row['best']:.4f}, mean {row['mean']:.4f} (forward_x, m/s)")
    print(f"best forward_x {result.best.velocity:.4f} m/s, born in generation {result.best.born}; {result.folder}")
    return result


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(sys.argv[1])
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(folder)
