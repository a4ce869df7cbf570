"""fgrn_warp: fractal gene regulatory network controllers for ATRON modular robots.

The Python front door (docs/api.md), each name imported on first use so that
`import fgrn_warp` stays light:

    robot = fgrn_warp.load_robot("two_wheeler")            # or a path, or a mapping
    result = fgrn_warp.evaluate(fgrn_warp.random_genomes(4), robot, seconds=6)
    config = fgrn_warp.load_experiment("quadruped", values={"ga.generations": 2})
    run = fgrn_warp.evolve(config, out="runs", listeners=[fgrn_warp.RunReport()])
    run.best.velocity, run.folder

`register_fitness(name, function)` adds a fitness an experiment names (`fitness:`).
"""

from __future__ import annotations

import importlib

__version__ = "0.3.0"

# Each public name and the module that defines it.
_PUBLIC = {
    "load_robot": "fgrn_warp.api",
    "load_experiment": "fgrn_warp.api",
    "random_genomes": "fgrn_warp.api",
    "evaluate": "fgrn_warp.api",
    "evolve": "fgrn_warp.api",
    "Result": "fgrn_warp.api",
    "register_fitness": "fgrn_warp.fitness",
    "Trajectories": "fgrn_warp.fitness",
    "Listener": "fgrn_warp.evo.listeners",
    "RunReport": "fgrn_warp.report.run_report",
    "Genome": "fgrn_warp.fgrn.genome",
    "load_genome": "fgrn_warp.fgrn.genome",
    "ExperimentConfig": "fgrn_warp.config",
    "EvaluationResult": "fgrn_warp.evaluation",
    "FgrnError": "fgrn_warp.errors",
    "ConfigError": "fgrn_warp.errors",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'fgrn_warp' has no attribute {name!r}")
    value = getattr(importlib.import_module(_PUBLIC[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
