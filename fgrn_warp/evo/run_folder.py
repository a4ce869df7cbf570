"""A run folder: the self-describing record of one `evolve` invocation (docs/runs.md).

    runs/<name>-<YYYYmmdd-HHMMSS>-s<seed>/
      checkpoint.json.gz the state, the truth (fgrn_warp.evo.state): config, RNG states, populations, sessions
                         (gzip; a folder of 0.2.0 or before has it plain, checkpoint.json: `RunFolder`)
      config.yaml, manifest.json, generations.csv, run-NN/best.json   made from it (`write_derived`)
      fig7.png, summary.md   written when the last generation is done
      reevaluated.json   each run's best re-evaluated alone on the CPU (`reevaluate`)

Every file is written whole to a temporary file and moved into place with `os.replace`,
so a reader (or a crash) never sees half a file. A file named `*.gz` is written gzip'd,
with no name and a time of 0 in its header, so the same record gives the same bytes.
Paths inside the records are relative to the folder that holds them (`portable`): a
committed folder reads the same from any clone.
"""

from __future__ import annotations

import csv
import dataclasses
import gzip
import hashlib
import io
import json
import math
import os
import platform
import re
import sys
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from fgrn_warp.config import ExperimentConfig, read_config_mapping, recorded_simulation
from fgrn_warp.errors import ConfigError, RunFolderError
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions, options_of_record
from fgrn_warp.fields import check_fields
from fgrn_warp.files import MAX_RECORD_BYTES, asset_dir, read_json_file
from fgrn_warp.fitness import VELOCITY, unknown_fitness
from fgrn_warp.folders import replacing
from fgrn_warp.provenance import package_versions

RUN_FORMAT = "fgrn-run/1"  # of manifest.json and best.json (the state has its own: fgrn_warp.evo.state)
CONFIG = "config.yaml"
MANIFEST = "manifest.json"
CHECKPOINT = "checkpoint.json.gz"  # the state, gzip'd (~25× smaller: a run folder's bulk)
PLAIN_CHECKPOINT = "checkpoint.json"  # the state as fgrn_warp 0.2.0 and before wrote it; read still
GENERATIONS = "generations.csv"
FIGURE = "fig7.png"
SUMMARY = "summary.md"
REEVALUATED = "reevaluated.json"  # written by `reevaluate`, not by evolution
REEVALUATION_FORMAT = "fgrn-reevaluation/1"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """`path` replaced whole by `data`, or left as it was: a write that fails (a full disk,
    a folder made read-only) removes its temporary file and is a RunFolderError saying
    what to free or fix. Every file of a run folder is written here."""
    with replacing(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def atomic_write_text(path: Path, text: str) -> None:
    """`path` replaced whole by `text` in UTF-8, its line ends as they are (`atomic_write_bytes`)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: Path, data, indent: int | None = 1) -> None:
    """`indent=None` for big files: one line, but json's C encoder (10× faster). A `path`
    ending in .gz is written gzip'd, the same bytes for the same data (mtime 0, no name)."""
    text = json.dumps(data, indent=indent, allow_nan=False) + "\n"
    if Path(path).suffix == ".gz":
        atomic_write_bytes(path, gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0))
    else:
        atomic_write_text(path, text)


def best_path(folder: Path, run: int) -> Path:
    return folder / f"run-{run:02d}" / "best.json"


def best_paths(folder: Path) -> list[tuple[int, Path]]:
    """(run, path) of every run-NN/best.json present in `folder`, by run."""
    found = ((path.parent.name.split("-", 1)[1], path) for path in Path(folder).glob("run-*/best.json"))
    return sorted((int(run), path) for run, path in found if run.isdigit())


@dataclass(frozen=True)
class BestOfRun:
    """run-NN/best.json: the best individual one run has evaluated so far, and what it
    was evolved and evaluated under. The one reader and writer of that file.

    A file written before the FGRN options existed has no `fgrn`: the first rules."""

    experiment: str
    robot: str
    run: int
    seed: int
    velocity: float
    valid: bool
    born: int
    generations_done: int
    generations: int
    trial: dict
    tilt_input: bool
    failed_modules: tuple[str, ...]
    fgrn: FgrnOptions
    genome: Genome
    # The `sensors` section where `tilt_input` does not say it all (docs/model.md §6);
    # None: `tilt_input` does (every file written before the section grew).
    sensors: dict | None = None
    failure_at_s: float | None = None  # the failed modules failed then (None: from the start)
    # The simulation section the velocity was measured with (the config's, its backend
    # resolved); None in a file from before 0.2.0: its run folder's config.yaml says it.
    simulation: dict | None = None
    # A robust experiment's `robust` section and its `seed` (fgrn_warp.robust): `velocity`
    # is the mean of those perturbed trials; None: one unperturbed trial, the paper's.
    robust: dict | None = None

    KIND = "best-of-run"

    def to_dict(self) -> dict:
        """Metadata first, then the genome (`fgrn_warp.fgrn.genome.load_genome` reads it)."""
        data = {"kind": self.KIND, "run_format": RUN_FORMAT}
        data |= {k: getattr(self, k) for k in ("experiment", "robot", "run", "seed")} | {"spawn_key": [self.run]}
        data |= {k: getattr(self, k) for k in ("velocity", "valid", "born", "generations_done", "generations")}
        data |= {"trial": dict(self.trial), "tilt_input": self.tilt_input, "failed_modules": list(self.failed_modules)}
        if self.sensors is not None:
            data["sensors"] = dict(self.sensors)
        if self.failure_at_s is not None:
            data["failure_at_s"] = self.failure_at_s
        if self.simulation is not None:
            data["simulation"] = dict(self.simulation)
        if self.robust is not None:
            data["robust"] = dict(self.robust)
        return data | {"fgrn": self.fgrn.to_dict(), "genome": self.genome.to_dict()}

    def write(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, self.to_dict())

    @classmethod
    def read(cls, path: str | Path) -> BestOfRun:
        """The record of `path`; a missing, unreadable or corrupt file is a RunFolderError
        naming it and the field."""
        path = Path(path)
        if not path.is_file():
            raise RunFolderError(f"{path}: missing best-of-run file")
        data = json_object(path, "best-of-run file")
        item = _BestFile(**check_fields(_BestFile, data, f"{path}: corrupt best-of-run file", error=RunFolderError))
        genome = Genome.from_dict(item.genome, source=f"{path}: genome")
        fgrn = options_of_record(item.fgrn, str(path), RunFolderError)
        values = {f.name: getattr(item, f.name) for f in dataclasses.fields(cls) if f.name not in ("fgrn", "genome")}
        return cls(**values, fgrn=fgrn, genome=genome)


@dataclass(frozen=True, kw_only=True)
class _BestFile:
    """What a best.json holds; a default is what a file written before its field existed means."""

    kind: str = BestOfRun.KIND
    run_format: str = RUN_FORMAT
    experiment: str = ""
    robot: str
    run: int
    seed: int
    spawn_key: list = dataclasses.field(default_factory=list)
    velocity: float
    valid: bool = True
    born: int
    generations_done: int = 0
    generations: int = 0
    trial: dict = dataclasses.field(default_factory=dict)
    tilt_input: bool = False
    failed_modules: tuple[str, ...] = ()
    sensors: dict | None = None  # none: `tilt_input` says it all (docs/model.md §6)
    failure_at_s: float | None = None  # none: the failed modules failed from the start
    simulation: dict | None = None  # none: the run folder's config.yaml says it (before 0.2.0)
    robust: dict | None = None  # none: one unperturbed trial (fgrn_warp.robust)
    fgrn: dict | None = None  # none: the first rules (`options_of_record`)
    genome: Any  # read by Genome.from_dict


def read_bests(folder: Path) -> list[tuple[int, BestOfRun]]:
    """(run, record) of every run-NN/best.json present in `folder`, by run."""
    return [(run, BestOfRun.read(path)) for run, path in best_paths(folder)]


def genome_digest(genome: Genome) -> str:
    """sha256 of a genome's canonical JSON: which genome a derived record was made of."""
    text = json.dumps(genome.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Reevaluation:
    """reevaluated.json: each run's best genome evaluated once more, alone, on a device
    whose physics is deterministic (the CPU), so that the figure cited is what the
    genome walks, not the luckiest of the noisy samples a GPU or MuJoCo C gave the GA
    (docs/experiments.md, "Recorded and re-evaluated"). The one reader and writer of
    that file; `fgrn_warp.reevaluation` makes it.

    `runs`: one dict per run: run, genome_sha256 (of the best.json it re-evaluated),
    recorded (the run's best velocity), velocity, valid, reason."""

    device: str
    backend: str
    created: str
    runs: tuple[dict, ...]

    RUN_KEYS = ("run", "genome_sha256", "recorded", "velocity", "valid", "reason")

    def to_dict(self) -> dict:
        fields = {k: getattr(self, k) for k in ("device", "backend", "created")}
        return {"format": REEVALUATION_FORMAT, **fields, "runs": [dict(r) for r in self.runs]}

    def write(self, folder: Path) -> None:
        atomic_write_json(Path(folder) / REEVALUATED, self.to_dict())

    @classmethod
    def read(cls, folder: str | Path) -> Reevaluation | None:
        """The folder's record, or None where it has none; a corrupt one is a RunFolderError."""
        path = Path(folder) / REEVALUATED
        if not path.is_file():
            return None
        data = json_object(path, "re-evaluation record")
        if data.get("format") != REEVALUATION_FORMAT:
            raise RunFolderError(f"{path}: format {data.get('format')!r}, expected {REEVALUATION_FORMAT!r}")
        where = f"{path}: corrupt re-evaluation record"
        values = check_fields(_ReevaluationFile, data, where, error=RunFolderError)
        runs = tuple(
            check_fields(_ReevaluatedRun, r, f"{where}: run {i}", error=RunFolderError)
            for i, r in enumerate(values["runs"])
        )
        return cls(values["device"], values["backend"], values["created"], runs)

    @classmethod
    def current(cls, folder: str | Path, bests: list[BestOfRun]) -> Reevaluation | None:
        """The folder's record where it re-evaluated exactly `bests`; None where it has
        none or a run has found a better genome since."""
        record = cls.read(folder)
        return record if record is not None and record.matches(bests) else None

    def matches(self, bests: list[BestOfRun]) -> bool:
        """Whether it re-evaluated exactly these best genomes (a run that found a better
        one since makes it stale)."""
        recorded = {r["run"]: r["genome_sha256"] for r in self.runs}
        return len(recorded) == len(bests) and all(recorded.get(b.run) == genome_digest(b.genome) for b in bests)

    def velocities(self) -> list[float]:
        """Each run's re-evaluated velocity (0 for an invalid trial), by run."""
        return [float(r["velocity"]) if r["valid"] else 0.0 for r in sorted(self.runs, key=lambda r: r["run"])]


@dataclass(frozen=True)
class _ReevaluationFile:
    format: str
    device: str
    backend: str
    created: str
    runs: list


@dataclass(frozen=True)
class _ReevaluatedRun:
    run: int
    genome_sha256: str
    recorded: float
    velocity: float
    valid: bool
    reason: str | None


def new_run_folder(parent: str | Path, config: ExperimentConfig) -> Path:
    """Create `parent/<name>-<YYYYmmdd-HHMMSS>-s<seed>/` (a suffix if that exists)."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime())
    base = Path(parent) / f"{config.name}-{stamp}-s{config.seed}"
    for k in range(100):
        path = base if k == 0 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
    raise RunFolderError(f"{base}: cannot find a free run folder name")


def write_config(folder: Path, config: ExperimentConfig, header: str | None = None) -> None:
    """config.yaml; `header` (default: where the config was resolved from) is its first line."""
    header = header or f"# Resolved from {config.source}; this file is what the run used."
    atomic_write_text(folder / CONFIG, header + "\n" + yaml.safe_dump(config.to_dict(), sort_keys=False))


def read_config(folder: Path) -> ExperimentConfig:
    path = folder / CONFIG
    if not path.is_file():
        raise RunFolderError(f"{folder}: not a run folder, or an incomplete one: {CONFIG} is missing")
    data = recorded_simulation(read_config_mapping(path))
    fitness = data.get("fitness", VELOCITY)
    why = unknown_fitness(fitness) if isinstance(fitness, str) else None
    if why is not None:  # a run folder of a fitness this process lacks: not a corrupt one
        raise RunFolderError(f"{path}: field 'fitness' is {fitness!r}, which {why}")
    try:
        return ExperimentConfig.from_dict(data, source=str(path))
    except ConfigError as exc:  # a config that cannot be read is a run folder that cannot
        raise RunFolderError(f"{exc} (a corrupt run folder, or one written by another version)") from exc


# ---- what the records say of the machine, relative to the folder --------------------------

# An absolute path inside a text (not a ratio such as 1/3 or a unit such as m/s).
ABSOLUTE_PATH = re.compile(r"(?<![\w./~-])/[\w.@+~-]+(?:/[\w.@+~-]+)*")


def portable(text: str, folder: Path) -> str:
    """`text` with every absolute path in it made relative: a file of the package (its
    code or its assets) by its place there, `assets/experiments/crawler.yaml`, any other
    path relative to `folder`."""
    roots = (
        (asset_dir("experiments").parent, "assets"),
        (Path(str(resources.files("fgrn_warp"))).resolve(), "fgrn_warp"),
    )

    def relative(match) -> str:
        path = Path(match.group(0)).resolve()
        inside = next((f"{name}/{path.relative_to(root)}" for root, name in roots if path.is_relative_to(root)), None)
        return inside or os.path.relpath(path, Path(folder).resolve())

    return ABSOLUTE_PATH.sub(relative, text)


def session_record(
    device_name: str, start_generation: int, argv: list[str] | None, folder: Path, note: str | None = None
) -> dict:
    """One `evolve` or `resume`: its command line (paths relative to `folder`), package
    versions (a resume may run on another stack than the first evolve), device, host, and
    the evaluator's `note` where it has one (fewer workers ran than were asked for)."""
    return {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime()),
        "command": [portable(arg, folder) for arg in (sys.argv if argv is None else argv)],
        "packages": package_versions(),
        "device": device_name,
        "start_generation": start_generation,
        "host": platform.node(),
    } | ({"note": note} if note else {})


def json_object(path: Path, what: str) -> dict:
    """A JSON file's object; a file that is none is a RunFolderError naming it and `what` it is."""
    data = read_json_file(path, what, RunFolderError, MAX_RECORD_BYTES)
    if not isinstance(data, dict):
        raise RunFolderError(f"{path}: corrupt {what}: expected a JSON object")
    return data


def read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise RunFolderError(f"{path.parent}: incomplete run folder: {path.name} ({what}) is missing")
    data = json_object(path, what)
    if data.get("format") != RUN_FORMAT:
        raise RunFolderError(
            f"{path}: {what} has format {data.get('format')!r}; this fgrn_warp reads {RUN_FORMAT!r} "
            f"(the folder comes from another version)"
        )
    return data


# ---- generations.csv ---------------------------------------------------------------------


def generations_csv(rows: list[dict], columns: tuple[str, ...]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return out.getvalue()


def read_generations(folder: Path) -> list[dict]:
    """generations.csv as a list of rows with numbers parsed."""
    path = folder / GENERATIONS
    if not path.is_file():
        raise RunFolderError(f"{folder}: incomplete run folder: {GENERATIONS} is missing")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    integers, texts = ("generation", "run", "evaluated", "invalid", "evaluations"), ("invalid_reasons",)
    parsed = []
    for i, row in enumerate(rows):
        try:
            values = {k: (v if k in texts else int(v) if k in integers else float(v)) for k, v in row.items()}
        except (TypeError, ValueError) as exc:
            raise RunFolderError(f"{path}: corrupt row {i + 2}: {exc}") from None
        odd = next((k for k, v in values.items() if isinstance(v, float) and not math.isfinite(v)), None)
        if odd is not None:
            raise RunFolderError(f"{path}: corrupt row {i + 2}: column {odd!r} is {values[odd]}, not a finite number")
        parsed.append(values)
    return parsed


# ---- the one reader ------------------------------------------------------------------------


@dataclass(frozen=True)
class RunFolder:
    """A run folder as its consumers read it (issue 48): each method reads one of its
    files, and a missing, corrupt or foreign file is a RunFolderError naming it. The
    state is `checkpoint()` (checked by `fgrn_warp.evo.state.EvolutionState.read`);
    the rest is made from it (`EvolutionState.write_derived`) or by `reevaluate`.

    Every reader of the checkpoint goes through here, so that a folder of 0.2.0 or
    before (a plain checkpoint.json) reads as one of today's (checkpoint.json.gz).
    Readers of the derived files still call the functions below it (`read_config`,
    `read_bests`, `read_generations`, `Reevaluation.current`), which these methods are."""

    path: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))

    @property
    def checkpoint_path(self) -> Path | None:
        """The state file: checkpoint.json.gz, else the plain checkpoint.json of a folder
        of 0.2.0 or before; None where it has neither (nothing began). Where both are
        there (killed between writing the first and removing the second) the gzip'd one
        is the newer: `EvolutionState.write` writes it before it removes the plain one."""
        for name in (CHECKPOINT, PLAIN_CHECKPOINT):
            if (self.path / name).is_file():
                return self.path / name
        return None

    @property
    def begun(self) -> bool:
        """Whether the folder holds a state (its first write was done)."""
        return self.checkpoint_path is not None

    @property
    def summarised(self) -> bool:
        """Whether summary.md is there: the run's end was written."""
        return (self.path / SUMMARY).is_file()

    def checkpoint(self) -> tuple[Path, dict]:
        """The state file and the JSON object it holds, unchecked."""
        path = self.checkpoint_path
        if path is None:
            raise RunFolderError(
                f"{self.path}: not a run folder, or one made before its first write: {CHECKPOINT} is missing"
            )
        return path, json_object(path, "checkpoint")

    def config(self) -> ExperimentConfig:
        """config.yaml (`read_config`)."""
        return read_config(self.path)

    def manifest(self) -> dict:
        """manifest.json, of format `RUN_FORMAT`."""
        return read_json(self.path / MANIFEST, "manifest")

    def generations(self) -> list[dict]:
        """generations.csv, its numbers parsed (`read_generations`)."""
        return read_generations(self.path)

    def best(self, run: int) -> BestOfRun:
        """run-NN/best.json of `run`."""
        return BestOfRun.read(best_path(self.path, run))

    def bests(self) -> list[tuple[int, BestOfRun]]:
        """(run, record) of every run-NN/best.json present, by run (`read_bests`)."""
        return read_bests(self.path)

    def reevaluation(self, bests: list[BestOfRun]) -> Reevaluation | None:
        """reevaluated.json where it re-evaluated exactly `bests` (`Reevaluation.current`)."""
        return Reevaluation.current(self.path, bests)
