"""Does a best's output follow one sensor linearly? The sequel's finding for the snake
with three tilt sensors (docs/experiments.md, "Sensing and talking"), measured from
recorded traces: each run's best of a folder is run once more, recording what every
cell sensed before each decision and the output it gave, and each module's output is
fitted, over the decisions, to each tilt input alone and to all of them together.

- R²(axis): the squared correlation of the output with that one tilt input (0 where
  the input never changes); R²(all): the least-squares fit on every tilt input and a
  constant. A module whose output never changes has no R² (it is counted as still).
- A run *follows one sensor* when, over its moving modules, the mean of each module's
  best single-axis R² is at least `FOLLOWS_R2` *(choice: 0.8)*: one sensor then says
  most of what the cell does, and the regulatory part adds little.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.evaluators import record_trials
from fgrn_warp.experiments.record import SensorMap
from fgrn_warp.experiments.robustness import folder_bests
from fgrn_warp.robot.morphology import load_robot

FOLLOWS_R2 = 0.8


def check_folder(folder: str | Path):
    """The folder's config and its bests (`robustness.folder_bests`), checked without
    simulating, and tilt read every step; errors name the folder and the field."""
    config, bests = folder_bests(folder)
    if config.sensors.tilt != "every_step":
        raise ConfigError(
            f"{folder}: field 'sensors.tilt' is {config.sensors.tilt!r}; a sensor map needs tilt sensors read every "
            "step (sensors.tilt: every_step)"
        )
    return config, bests


def fit_module(output: np.ndarray, sensors: np.ndarray) -> tuple[list[float], float] | None:
    """(R² of `output` (D,) on each column of `sensors` (D, K) alone, R² on all of them
    with a constant), or None where the output never changes."""
    output = np.asarray(output, dtype=np.float64)
    centred = output - output.mean()
    total = float(centred @ centred)
    if total <= 0.0:
        return None
    single = []
    for column in np.asarray(sensors, dtype=np.float64).T:
        c = column - column.mean()
        spread = float(c @ c)
        single.append(0.0 if spread <= 0.0 else float((c @ centred) ** 2 / (spread * total)))
    design = np.column_stack([np.ones(len(output)), sensors])
    coef, *_ = np.linalg.lstsq(design, output, rcond=None)
    residual = output - design @ coef
    return single, float(max(0.0, 1.0 - (residual @ residual) / total))


def sensor_map_of(outputs: np.ndarray, inputs: np.ndarray, names: list[str], modules: tuple[str, ...]) -> list[dict]:
    """One entry per run from a batch's trace: `outputs` (W, D, M), `inputs` (W, D, M, n)
    named by `names` (the sensing's `input_names`)."""
    tilt = [k for k, name in enumerate(names) if name.startswith("tilt_")]
    axes = [names[k].removeprefix("tilt_") for k in tilt]
    runs = []
    for w in range(outputs.shape[0]):
        per_module = {}
        for m, module in enumerate(modules):
            fit = fit_module(outputs[w, :, m], inputs[w, :, m][:, tilt])
            if fit is None:
                per_module[module] = None
                continue
            single, together = fit
            best = int(np.argmax(single))
            per_module[module] = {
                "r2": dict(zip(axes, single)),
                "r2_all": together,
                "best_axis": axes[best],
                "best_r2": single[best],
            }
        moving = [v for v in per_module.values() if v is not None]
        mean_best = float(np.mean([v["best_r2"] for v in moving])) if moving else 0.0
        mean_all = float(np.mean([v["r2_all"] for v in moving])) if moving else 0.0
        votes = [v["best_axis"] for v in moving]
        runs.append(
            {
                "run": w,
                "moving": len(moving),
                "modules": per_module,
                "mean_best_r2": mean_best,
                "mean_r2_all": mean_all,
                "axis": max(set(votes), key=votes.count) if votes else None,
                "follows_one_sensor": bool(moving) and mean_best >= FOLLOWS_R2,
            }
        )
    return runs


def measure_sensor_map(folder: str | Path, device=None) -> SensorMap:
    """The record of one run folder (`check_folder` first, so bad input stops before
    any simulation): every run's best traced in one batch under the folder's settings."""
    config, bests = check_folder(folder)
    result, device_name = record_trials(EvaluatorSpec.of_config(config, device=device), [b.genome for b in bests])
    modules = tuple(m.name for m in load_robot(config.robot).modules)
    runs = sensor_map_of(result.outputs, result.inputs, config.sensors.input_names(), modules)
    for entry, best in zip(runs, bests):
        entry["recorded"] = best.velocity
    for entry, v in zip(runs, result.velocity.tolist()):
        entry["velocity"] = v
    return SensorMap(
        folder=Path(folder).name,
        experiment=config.name,
        robot=config.robot,
        axes=tuple(config.sensors.tilt_axes),
        modules=modules,
        threshold=FOLLOWS_R2,
        device=device_name,
        runs=tuple(runs),
    )
