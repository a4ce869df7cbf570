"""The records of the experiments, and nothing that runs them: the ablation of a run's
best controller (`RunAblation`, its `Classification`), and Experiment 2's state
(`Experiment2`, its file `experiment2.json`, format `fgrn-experiment2/2`; Table 3's
numbers). `fgrn_warp.report` reads these without importing the orchestration
(`fgrn_warp.experiments.ablation`, `fgrn_warp.experiments.failure`)."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from fgrn_warp.errors import RunFolderError, migrate_advice
from fgrn_warp.fields import is_finite_number, shown
from fgrn_warp.files import MAX_RECORD_BYTES, read_json_file

MAINLY_SHOULDERS, MAINLY_ARMS, NEITHER = "mainly shoulders", "mainly arms", "neither"
FORMAT = "fgrn-experiment2/2"
OLD_FORMAT = "fgrn-experiment2/1"  # its paths were absolute, and it had no digest
# Which runs are continued with their arm failed (the record's settings.select; absent: the paper's rule).
SELECT_ARM_USERS, SELECT_ALL = "arm-users", "all"
STATE = "experiment2.json"
BEFORE_KEYS = ("all runs", "before failure (selected)", "after failure (selected)")
AFTER_KEYS = ("after 30 more generations, broken", "same controllers, repaired", "from scratch, broken (all runs)")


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


@dataclass(frozen=True)
class Robustness:
    """One run folder's bests, each intact and with each module failed in turn `at_s`
    seconds into the trial (docs/atron.md §6): `python -m fgrn_warp robustness`'s record,
    `report/robustness.json` of the folder (format `fgrn-robustness/1`)."""

    folder: str  # the run folder, as given
    experiment: str
    robot: str
    at_s: float
    modules: tuple[str, ...]  # the robot's, in file order
    device: str
    runs: tuple[dict, ...]  # {run, recorded, intact, failed: {module: velocity}, invalid: {"intact"|module: why}}

    FORMAT = "fgrn-robustness/1"

    def retained(self) -> np.ndarray:
        """(modules, runs): velocity with the module failed over the intact velocity (nan where intact is 0)."""
        out = np.full((len(self.modules), len(self.runs)), np.nan)
        for r, run in enumerate(self.runs):
            if run["intact"] > 0:
                out[:, r] = [run["failed"][m] / run["intact"] for m in self.modules]
        return out

    def to_dict(self) -> dict:
        data = {"format": self.FORMAT} | asdict(self)
        return data | {"modules": list(self.modules), "runs": [dict(r) for r in self.runs]}

    @classmethod
    def from_dict(cls, data: dict) -> Robustness:
        if not isinstance(data, dict) or data.get("format") != cls.FORMAT:
            raise RunFolderError(f"not a {cls.FORMAT} record")
        values = {f.name: data[f.name] for f in fields(cls)}
        return cls(**values | {"modules": tuple(values["modules"]), "runs": tuple(values["runs"])})


@dataclass(frozen=True)
class SensorMap:
    """How well each run's best output follows its tilt inputs, linearly
    (`fgrn_warp.experiments.sensor_map`): `python -m fgrn_warp sensor-map`'s record,
    `report/sensor_map.json` of the folder (format `fgrn-sensor-map/1`)."""

    folder: str  # the run folder's name: no path in a record
    experiment: str
    robot: str
    axes: tuple[str, ...]  # the tilt axes sensed, in input order
    modules: tuple[str, ...]
    threshold: float  # a run follows one sensor when its mean best single-axis R² is at least this
    device: str
    # {run, recorded, velocity, moving, mean_best_r2, mean_r2_all, axis, follows_one_sensor,
    #  modules: {module: None (still) | {r2: {axis: R²}, r2_all, best_axis, best_r2}}}
    runs: tuple[dict, ...]

    FORMAT = "fgrn-sensor-map/1"

    def to_dict(self) -> dict:
        data = {"format": self.FORMAT} | asdict(self)
        return data | {"axes": list(self.axes), "modules": list(self.modules), "runs": [dict(r) for r in self.runs]}

    @classmethod
    def from_dict(cls, data: dict) -> SensorMap:
        if not isinstance(data, dict) or data.get("format") != cls.FORMAT:
            raise RunFolderError(f"not a {cls.FORMAT} record")
        values = {f.name: data[f.name] for f in fields(cls)}
        return cls(**values | {k: tuple(values[k]) for k in ("axes", "modules", "runs")})


RULE = (
    "loss(m) = max(0, v_intact - v_frozen(m)); shoulder/arm loss = mean loss of the modules of that role; "
    "mainly arms if arm loss > shoulder loss, mainly shoulders if shoulder loss > arm loss, else neither; "
    "more important arm = the arm with the larger loss"
)


@dataclass(frozen=True)
class Experiment2:
    """Experiment 2's whole state, one value: the settings that define it, the ablation
    and the selection it made, the child run folders (each named before it is made),
    and once they are done the final results and Table 3. Its file holds the paths
    (sources, their runs' folders) relative to the experiment folder and a digest of
    the rest; in memory they are resolved against that folder."""

    settings: dict
    rule: str
    selection_rule: str
    ablation: tuple[dict, ...]
    average: float
    selected: tuple[dict, ...]
    children: tuple[dict, ...]
    results: dict | None = None
    table3: dict | None = None

    @property
    def complete(self) -> bool:
        return self.results is not None

    def to_dict(self) -> dict:
        """The record as `read_state` gives it (paths as in memory)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        return json.loads(json.dumps({"format": FORMAT, **data, "complete": self.complete}))

    def to_file(self, folder: Path) -> dict:
        """What experiment2.json holds: the paths relative to `folder`, and the digest."""
        data = moved_paths(self.to_dict(), lambda p: os.path.relpath(Path(p).resolve(), Path(folder).resolve()))
        return {**data, "digest": record_digest(data)}

    @classmethod
    def read(cls, folder: str | Path) -> Experiment2 | None:
        """The experiment folder's record, None where it has none; a corrupt, changed or
        old one is a RunFolderError naming the file and the field."""
        path = Path(folder) / STATE
        if not path.exists():
            return None
        data = read_json_file(path, "experiment record", RunFolderError, MAX_RECORD_BYTES)
        found = data.get("format") if isinstance(data, dict) else None
        if found != FORMAT:
            how = migrate_advice(folder) if found == OLD_FORMAT else "another version"
            raise RunFolderError(f"{path}: format {found!r}, this fgrn_warp reads {FORMAT!r} ({how})")
        digest = data.pop("digest", None)
        check_record(data, path)
        if digest != record_digest(data):
            raise RunFolderError(
                f"{path}: field 'digest' does not match the record it holds: the file was changed or damaged after "
                "it was written"
            )
        data = moved_paths(data, lambda p: os.path.abspath(Path(folder) / p))
        return cls(**{k: data[k] for k in (f.name for f in fields(cls))})


def record_digest(data: dict) -> str:
    """sha256 of a record's canonical JSON (the state's digest, fgrn_warp.evo.state, made alike)."""
    body = {k: v for k, v in data.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()).hexdigest()


def moved_paths(data: dict, move) -> dict:
    """A copy of the record `data` with `move` applied to each path it holds: the
    sources, the folders of the runs ablated and selected, the children's sources."""
    data = json.loads(json.dumps(data))
    data["settings"]["sources"] = [move(p) for p in data["settings"]["sources"]]
    for item in (*data["ablation"], *data["selected"]):
        item["folder"] = move(item["folder"])
    for item in (*data["children"], *(data.get("results") or {}).get("continued", [])):
        item["source"] = move(item["source"])
    return data


def read_state(folder: Path) -> dict | None:
    """An experiment folder's record as a mapping (`Experiment2.to_dict`), None where it has none."""
    record = Experiment2.read(folder)
    return None if record is None else record.to_dict()


STATE_KEYS = frozenset(
    {"format", "settings", "rule", "selection_rule", "ablation", "average", "selected", "children", "results"}
    | {"table3", "complete"}
)
ABLATION_KEYS = frozenset({"classification", "folder", "frozen", "intact", "invalid", "recorded", "run"})


def check_record(state: dict, path: Path) -> None:
    """The record's fields and the numbers it was computed from: an unknown or missing
    field, or a velocity that is not a finite number, is a RunFolderError naming it."""

    def corrupt(where: str, problem: str):
        return RunFolderError(f"{path}: corrupt experiment record: {where}{problem}")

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
    sources = settings.get("sources")
    if not isinstance(sources, list) or not all(isinstance(p, str) for p in sources):
        raise corrupt("", f"field 'settings.sources' is {shown(sources)}, expected a list of run folders")
    for name, keys in (
        ("selected", {"folder", "run", "arm"}),
        ("children", {"kind", "source", "arm", "runs", "folder"}),
    ):
        items = state[name]
        bad = next((i for i, x in enumerate(items) if not isinstance(x, dict) or not keys <= x.keys()), None)
        if not isinstance(items, list) or bad is not None:
            raise corrupt(
                "", f"field {name!r}{f' item {bad}' if bad is not None else ''}: expected mappings with {sorted(keys)}"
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


def table3_values(state: dict) -> dict[str, list[float]]:
    """The runs' velocities behind each number of Table 3, keyed as the paper's (an
    empty list where no run contributes yet)."""
    ablation = [RunAblation.from_dict(a) for a in state["ablation"]]
    chosen = {(s["folder"], s["run"]): s["arm"] for s in state["selected"]}
    selected = [a for a in ablation if (a.folder, a.run) in chosen]
    results = state.get("results") or {}
    continued = results.get("continued", [])
    return {
        "all runs": [a.intact for a in ablation],
        "before failure (selected)": [a.intact for a in selected],
        "after failure (selected)": [a.frozen[chosen[a.folder, a.run]] for a in selected],
        "after 30 more generations, broken": [c["broken"] for c in continued],
        "same controllers, repaired": [c["repaired"] for c in continued],
        "from scratch, broken (all runs)": list(results["scratch"]["best"]) if results.get("scratch") else [],
    }


def table3_numbers(state: dict) -> dict:
    """Every number of Table 3 (None where no run contributes), keyed as the paper's."""
    return {key: _mean(values) for key, values in table3_values(state).items()}


def recovery_rows(state: dict) -> list[dict]:
    """Each continued run beside the run it continues: its velocity before the failure and
    just after it (the ablation's, intact and with the arm frozen), after the continuation
    (its new best, broken) and repaired, and the recovery ratio (after ÷ just after)."""
    ablation = {(Path(a["folder"]).name, a["run"]): a for a in state["ablation"]}
    rows = []
    for c in (state.get("results") or {}).get("continued", []):
        source = ablation[Path(c["source"]).name, c["source_run"]]
        after_failure = source["frozen"][c["arm"]]
        rows.append(
            {
                "source": Path(c["source"]).name,
                "run": c["source_run"],
                "arm": c["arm"],
                "before failure": source["intact"],
                "after failure": after_failure,
                "after continuation": c["broken"],
                "repaired": c["repaired"],
                "ratio": c["broken"] / after_failure if after_failure > 0 else float("nan"),
            }
        )
    return rows
