"""Module ablation: which modules an evolved crawler gait needs (docs/experiments.md,
Experiment 2, step 1).

For each run's best controller (`run-NN/best.json`), the velocity intact and with each
module frozen in turn (docs/atron.md §6: it holds its hinge, its cell has no influence).
All (controller × frozen module) trials of a group of run folders with the same
simulator settings go to the evaluator as one batch with a per-world failure mask.

Classification rule. The loss of module m is max(0, v_intact − v_frozen(m)); the
shoulder loss and the arm loss are the mean losses of the modules whose role (robot
file, first word) is `shoulder`, resp. `arm`. A gait is "mainly arms" when the arm
loss is larger, "mainly shoulders" when the shoulder loss is larger, "neither" when
they are equal (e.g. a gait that does not move). The more important arm is the arm
with the larger loss (the first in the robot file on a tie).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fgrn_warp.config import ExperimentConfig
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import MAINLY_ARMS, MAINLY_SHOULDERS, NEITHER, RULE, Classification, RunAblation
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.robot.morphology import load_robot

FORMAT = "fgrn-ablation/1"


@dataclass(frozen=True)
class ModuleRoles:
    """The robot's modules in file order, and which of them are shoulders and arms."""

    robot: str
    names: tuple[str, ...]
    shoulders: tuple[str, ...]
    arms: tuple[str, ...]

    def check_module(self, name: str, where: str) -> None:
        if name not in self.names:
            raise ConfigError(
                f"{where}: robot {self.robot!r} has no module {name!r}; its modules: {', '.join(self.names)}"
            )

    def check_arm(self, name: str, where: str) -> None:
        self.check_module(name, where)
        if name not in self.arms:
            raise ConfigError(
                f"{where}: module {name!r} of robot {self.robot!r} is not an arm; its arms: {', '.join(self.arms)}"
            )


def module_roles(robot: str, where: str) -> ModuleRoles:
    """Shoulders and arms by the first word of each module's role in the robot file;
    a robot without both is an error naming `where` (a run folder)."""
    try:
        spec = load_robot(robot)
    except ConfigError as exc:
        raise ConfigError(f"{where}: robot {robot!r}: {exc}") from exc
    first = {m.name: (m.role.split() or [""])[0].lower() for m in spec.modules}
    shoulders = tuple(n for n, r in first.items() if r == "shoulder")
    arms = tuple(n for n, r in first.items() if r == "arm")
    if not shoulders or not arms:
        roles = ", ".join(f"{m.name}: {m.role or '-'}" for m in spec.modules)
        raise ConfigError(
            f"{where}: robot {robot!r} has no modules with role 'shoulder' and 'arm' ({roles}); "
            f"the ablation classifies crawler gaits, give crawler run folders"
        )
    return ModuleRoles(spec.name, tuple(first), shoulders, arms)


@dataclass
class BestControllers:
    """A run folder's config and the best genome of each of its runs."""

    folder: Path
    config: ExperimentConfig
    roles: ModuleRoles
    recorded: list[float]  # velocity in best.json
    genomes: list[Genome]


def read_best_controllers(folder: str | Path) -> BestControllers:
    """Config, robot roles and every `run-NN/best.json` of a run folder, checked, without
    simulating; errors name the folder or the file."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such run folder")
    config = rf.read_config(folder)
    roles = module_roles(config.robot, f"{folder} (robot {config.robot!r})")
    recorded, genomes = [], []
    for run in range(config.runs):
        path = rf.best_path(folder, run)
        if not path.exists():
            raise RunFolderError(
                f"{path}: missing; the run folder has {config.runs} runs but run {run} has no best controller yet "
                "(resume it)"
            )
        best = rf.BestOfRun.read(path)
        genomes.append(best.genome)
        recorded.append(best.velocity)
    return BestControllers(folder, config, roles, recorded, genomes)


def classify(intact: float, frozen: dict[str, float], roles: ModuleRoles) -> Classification:
    """The rule of the module docstring; `frozen` holds every shoulder and arm."""
    loss = {name: max(0.0, intact - v) for name, v in frozen.items()}
    shoulder = float(np.mean([loss[n] for n in roles.shoulders]))
    arm = float(np.mean([loss[n] for n in roles.arms]))
    label = MAINLY_ARMS if arm > shoulder else MAINLY_SHOULDERS if shoulder > arm else NEITHER
    important = max(roles.arms, key=lambda n: (loss[n], -roles.arms.index(n)))
    return Classification(label, shoulder, arm, important)


def _settings_key(config: ExperimentConfig) -> str:
    """Folders whose trials one evaluator can run (failed modules go in the mask)."""
    return json.dumps(
        [
            config.robot,
            config.simulation,
            config.trial.to_dict(),
            config.sensors.to_dict(),
            config.device,
            config.fgrn.to_dict(),
        ],
        sort_keys=True,
    )


def masked_batch(items: list[tuple[BestControllers, int, tuple[str, ...]]], evaluator) -> list:
    """Evaluate (controllers, run, frozen modules) items as one batch; the folder's own
    failed modules stay failed. Returns (velocity, reason) per item."""
    genomes, masks = [], []
    for controllers, run, frozen in items:
        names = controllers.roles.names
        failed = set(controllers.config.failed_modules) | set(frozen)
        genomes.append(controllers.genomes[run])
        masks.append([name in failed for name in names])
    result = evaluator.evaluate(genomes, failed=np.array(masks, dtype=bool))
    velocity = np.where(np.asarray(result.valid, bool), np.asarray(result.velocity, np.float64), 0.0)
    return [
        (float(v), None if ok else (reason or "invalid"))
        for v, ok, reason in zip(velocity, result.valid, result.reasons)
    ]


def ablate(
    sources: list[BestControllers],
    modules: list[str] | None = None,
    device: str | None = None,
    evaluator_for: Callable[[ExperimentConfig], object] | None = None,
) -> list[RunAblation]:
    """Every run of every source, intact and with each of `modules` (default: all, and
    always every shoulder and arm, which the classification needs) frozen in turn.
    One batch per group of folders with the same simulator settings."""
    evaluator_for = evaluator_for or make_evaluator
    chosen = {}
    for s in sources:
        for name in modules or ():
            s.roles.check_module(name, f"{s.folder} (--modules)")
        wanted = set(modules or s.roles.names) | set(s.roles.shoulders) | set(s.roles.arms)
        chosen[id(s)] = tuple(n for n in s.roles.names if n in wanted)
    groups: dict[str, list[BestControllers]] = {}
    for s in sources:
        config = s.config if device is None else replace(s.config, device=device)
        groups.setdefault(_settings_key(config), []).append(s)
    results: dict[tuple[int, int], RunAblation] = {}
    for group in groups.values():
        config = group[0].config if device is None else replace(group[0].config, device=device)
        evaluator = evaluator_for(replace(config, failed_modules=()))
        items = [
            (s, run, frozen)
            for s in group
            for run in range(s.config.runs)
            for frozen in [()] + [(n,) for n in chosen[id(s)]]
        ]
        outcomes = iter(masked_batch(items, evaluator))
        for s in group:
            for run in range(s.config.runs):
                intact, why = next(outcomes)
                invalid = {"intact": why} if why else {}
                frozen = {}
                for name in chosen[id(s)]:
                    frozen[name], why = next(outcomes)
                    if why:
                        invalid[name] = why
                results[id(s), run] = RunAblation(
                    str(s.folder), run, s.recorded[run], intact, frozen, invalid, classify(intact, frozen, s.roles)
                )
    return [results[id(s), run] for s in sources for run in range(s.config.runs)]


def ablation_record(ablations: list[RunAblation], device: str | None) -> dict:
    return {"format": FORMAT, "device": device, "rule": RULE, "runs": [a.to_dict() for a in ablations]}
