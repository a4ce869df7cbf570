"""The records of the experiments, and nothing that runs them: the ablation of a run's
best controller (`RunAblation`, its `Classification`), and Experiment 2's
`experiment2.json` (format `fgrn-experiment2/1`: reading it, Table 3's numbers).
`fgrn_warp.report` reads these without importing the orchestration
(`fgrn_warp.experiments.ablation`, `fgrn_warp.experiments.failure`)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fgrn_warp.errors import FgrnError
from fgrn_warp.fields import is_finite_number

MAINLY_SHOULDERS, MAINLY_ARMS, NEITHER = "mainly shoulders", "mainly arms", "neither"
FORMAT = "fgrn-experiment2/1"
# Which runs are continued with their arm failed (the record's settings.select; absent: the paper's rule).
SELECT_ARM_USERS, SELECT_ALL = "arm-users", "all"
STATE = "experiment2.json"
BEFORE_KEYS = ("all runs", "before failure (selected)", "after failure (selected)")
AFTER_KEYS = ("after 30 more generations, broken", "same controllers, repaired", "from scratch, broken (all runs)")


class ExperimentError(FgrnError):
    """Bad input for an experiment (folder, robot, module); the message names it."""


@dataclass(frozen=True)
class Classification:
    label: str  # MAINLY_SHOULDERS, MAINLY_ARMS or NEITHER
    shoulder_loss: float  # mean velocity lost freezing one shoulder (m/s)
    arm_loss: float  # the same for the arms
    important_arm: str  # the arm whose freezing loses more


@dataclass
class RunAblation:
    """One run's best controller, intact and with each module frozen in turn."""

    folder: str
    run: int
    recorded: float  # best.json
    intact: float  # re-evaluated here, with the folder's own failed modules (if any)
    frozen: dict[str, float]  # module -> velocity with it frozen
    invalid: dict[str, str]  # "intact" or module -> why that trial was invalid (velocity 0)
    classification: Classification

    def to_dict(self) -> dict:
        data = asdict(self)
        data["classification"] = asdict(self.classification)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> RunAblation:
        return cls(**{**data, "classification": Classification(**data["classification"])})


RULE = (
    "loss(m) = max(0, v_intact - v_frozen(m)); shoulder/arm loss = mean loss of the modules of that role; "
    "mainly arms if arm loss > shoulder loss, mainly shoulders if shoulder loss > arm loss, else neither; "
    "more important arm = the arm with the larger loss"
)


def read_state(folder: Path) -> dict | None:
    path = folder / STATE
    if not path.exists():
        return None
    try:
        state = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ExperimentError(f"{path}: corrupt experiment record: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ExperimentError(
            f"{path}: format {state.get('format') if isinstance(state, dict) else None!r}, this fgrn_warp reads "
            f"{FORMAT!r}"
        )
    _check_state(state, path)
    return state


STATE_KEYS = frozenset(
    {"format", "settings", "rule", "selection_rule", "ablation", "average", "selected", "children", "results"}
    | {"table3", "complete"}
)
ABLATION_KEYS = frozenset({"classification", "folder", "frozen", "intact", "invalid", "recorded", "run"})


def _check_state(state: dict, path: Path) -> None:
    """The record's fields and the numbers it was computed from: an unknown or missing
    field, or a velocity that is not a finite number, is an ExperimentError naming it."""

    def corrupt(where: str, problem: str):
        return ExperimentError(f"{path}: corrupt experiment record: {where}{problem}")

    unknown, missing = sorted(state.keys() - STATE_KEYS), sorted(STATE_KEYS - state.keys())
    if unknown or missing:
        raise corrupt("", f"unknown field {unknown[0]!r}" if unknown else f"field {missing[0]!r} is missing")
    settings = state["settings"]
    if not isinstance(settings, dict) or settings.get("select", SELECT_ARM_USERS) not in (SELECT_ARM_USERS, SELECT_ALL):
        select = settings.get("select") if isinstance(settings, dict) else None
        raise corrupt(
            "",
            f"field 'settings' is not a mapping with select {SELECT_ARM_USERS!r} or {SELECT_ALL!r} (select {select!r})",
        )
    if not is_finite_number(state["average"]):
        raise corrupt("", f"field 'average' is {state['average']!r}, expected a finite number")
    if not isinstance(state["ablation"], list):
        raise corrupt("", "field 'ablation' is not a list")
    for i, entry in enumerate(state["ablation"]):
        where = f"ablation {i}: "
        if not isinstance(entry, dict) or entry.keys() != ABLATION_KEYS:
            keys = sorted(entry) if isinstance(entry, dict) else type(entry).__name__
            raise corrupt(where, f"fields {keys}, expected {sorted(ABLATION_KEYS)}")
        frozen = entry["frozen"]
        values = {"intact": entry["intact"], "recorded": entry["recorded"]}
        if not isinstance(frozen, dict):
            raise corrupt(where, "field 'frozen' is not a mapping of module to velocity")
        values.update({f"frozen.{m}": v for m, v in frozen.items()})
        bad = next((k for k, v in values.items() if not is_finite_number(v)), None)
        if bad is not None:
            raise corrupt(where, f"field {bad!r} is {values[bad]!r}, expected a finite number")


def _mean(values) -> float | None:
    values = list(values)
    return float(np.mean(values)) if values else None


def table3_numbers(state: dict) -> dict:
    """Every number of Table 3 (None where no run contributes), keyed as the paper's."""
    ablation = [RunAblation.from_dict(a) for a in state["ablation"]]
    chosen = {(s["folder"], s["run"]): s["arm"] for s in state["selected"]}
    selected = [a for a in ablation if (a.folder, a.run) in chosen]
    results = state.get("results") or {}
    continued = results.get("continued", [])
    return {
        "all runs": _mean(a.intact for a in ablation),
        "before failure (selected)": _mean(a.intact for a in selected),
        "after failure (selected)": _mean(a.frozen[chosen[a.folder, a.run]] for a in selected),
        "after 30 more generations, broken": _mean(c["broken"] for c in continued),
        "same controllers, repaired": _mean(c["repaired"] for c in continued),
        "from scratch, broken (all runs)": _mean(results["scratch"]["best"]) if results.get("scratch") else None,
    }
