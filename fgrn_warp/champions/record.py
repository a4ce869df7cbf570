"""The champion file (`fgrn-champion/1`, docs/champions.md) as typed records:
`ChampionRecord`, its `Source` (the run it comes from) and its `Regression` section
(the world spread, the host spread and the tolerances they set). `load_champion`
reads and checks one, `write_champion` writes it atomically, and `check_simulation`
says whether the simulation it was measured in is still today's (its hash).

`ChampionRecord.from_dict(data).to_dict() == data` for every file written so far:
the keys, their order and every value come back as they were, so a file rewritten
(e.g. with a host spread, benchmarks/host_spread.py) changes only where meant."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from fgrn_warp.config import SensorSettings
from fgrn_warp.errors import ConfigError
from fgrn_warp.evo.run_folder import atomic_write_json
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions, options_of_record
from fgrn_warp.files import asset_dir, asset_names, read_json_file
from fgrn_warp.sim.config import SimConfig, simulation_record
from fgrn_warp.sim.trial import Trial

FORMAT = "fgrn-champion/1"
CHAMPIONS_DIR = asset_dir("champions")  # the packaged champions (fgrn_warp.files)
ROBOTS = tuple(asset_names("champions"))  # the robots with a packaged champion, read from assets/


# ---- the sections -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """The run a champion comes from, as its run folder recorded it."""

    run_folder: str
    run: int
    experiment: str
    seed: int
    born: int
    generations_done: int
    velocity: float  # as the run recorded it, on its own device
    device: str | None
    host: str | None
    git: dict | None
    packages: dict | None
    backend: str | None = None  # the engine the run resolved to (a file from before it was kept has none)

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        return data if self.backend is not None else {k: v for k, v in data.items() if k != "backend"}


@dataclass(frozen=True)
class HostSpread:
    """How far the velocity and the heading move with the code the CPU runs: the
    champion on `host_cpu` with Warp's CPU kernels built for several targets
    (benchmarks/host_spread.py), each against the record's trial."""

    host_cpu: str
    velocities: dict[str, float]  # per build target
    headings_deg: dict[str, float]
    spread: float  # the largest relative velocity change
    heading_spread_deg: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Regression:
    """The regression section: how far the velocity and the heading move with the world
    index alone (`worlds` copies in one batch), and with the CPU (`host`, where
    measured), and the tolerances the larger of the two sets (`rule` in words)."""

    worlds: int
    velocities: tuple[float, ...]
    headings_deg: tuple[float, ...]
    spread: float
    heading_spread_deg: float
    tolerance: float  # relative velocity
    heading_tolerance_deg: float
    rule: str
    host_cpu: str | None = None  # the CPU the record was measured on
    host: HostSpread | None = None

    def to_dict(self) -> dict:
        data = {
            "worlds": self.worlds,
            "velocities": list(self.velocities),
            "headings_deg": list(self.headings_deg),
            "spread": self.spread,
            "heading_spread_deg": self.heading_spread_deg,
            "tolerance": self.tolerance,
            "heading_tolerance_deg": self.heading_tolerance_deg,
            "rule": self.rule,
        }
        if self.host_cpu is not None:
            data["host_cpu"] = self.host_cpu
        if self.host is not None:
            data["host"] = self.host.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict) -> Regression:
        host = data.get("host")
        return cls(
            worlds=int(data["worlds"]),
            velocities=tuple(float(v) for v in data["velocities"]),
            headings_deg=tuple(float(v) for v in data["headings_deg"]),
            spread=float(data["spread"]),
            heading_spread_deg=float(data["heading_spread_deg"]),
            tolerance=float(data["tolerance"]),
            heading_tolerance_deg=float(data["heading_tolerance_deg"]),
            rule=str(data["rule"]),
            host_cpu=data.get("host_cpu"),
            host=None if host is None else HostSpread(**host),
        )


# ---- the record ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChampionRecord:
    """One champion file: the genome, where it comes from, its CPU trial (velocity and
    displacement, world 0 of a batch of 1) under the recorded simulation, trial, tilt
    input, failed modules and FGRN rules, and the regression's tolerances."""

    robot: str
    provenance: str
    source: Source
    cpu_velocity: float  # m/s
    cpu_displacement: tuple[float, float]  # m, the centre of mass's horizontal displacement over the trial
    regression: Regression
    simulation: dict  # every SimConfig field (`simulation_record`), the trial's timing under its old names
    simulation_sha256: str  # `simulation_hash(simulation)`
    trial: Trial
    tilt_input: bool
    failed_modules: tuple[str, ...]
    fgrn: FgrnOptions | None  # None: a file made before the options existed (the first rules)
    packages: dict
    created: str
    genome: Genome
    # The `sensors` section where `tilt_input` does not say it all (docs/model.md §6);
    # None: `tilt_input` does (every champion made before the section grew).
    sensors: dict | None = None

    @property
    def options(self) -> FgrnOptions:
        """The FGRN rules the champion was evolved under."""
        return FIRST_RULES if self.fgrn is None else self.fgrn

    def to_dict(self) -> dict:
        data = {
            "format": FORMAT,
            "robot": self.robot,
            "provenance": self.provenance,
            "source": self.source.to_dict(),
            "cpu_velocity": self.cpu_velocity,
            "cpu_displacement": list(self.cpu_displacement),
            "regression": self.regression.to_dict(),
            "simulation": dict(self.simulation),
            "simulation_sha256": self.simulation_sha256,
            "trial": self.trial.to_dict(),
            "tilt_input": self.tilt_input,
            "failed_modules": list(self.failed_modules),
        }
        if self.fgrn is not None:
            data["fgrn"] = self.fgrn.to_dict()
        if self.sensors is not None:
            data["sensors"] = dict(self.sensors)
        return {**data, "packages": self.packages, "created": self.created, "genome": self.genome.to_dict()}

    @classmethod
    def from_dict(cls, data, source: str = "champion") -> ChampionRecord:
        """A champion record, checked: format, every field, the trial, the FGRN rules, the
        genome; a ConfigError naming `source` and the field otherwise."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise ConfigError(f"{source}: format {found!r}, expected {FORMAT!r}")
        missing = [k for k in RECORD_FIELDS if k not in data]
        if missing:
            raise ConfigError(f"{source}: missing field(s) {missing}")
        trial = Trial.from_dict(data["trial"], source=source)
        fgrn = None if data.get("fgrn") is None else options_of_record(data["fgrn"], source)
        genome = Genome.from_dict(data["genome"], source=f"{source}: genome")
        sensors = data.get("sensors")
        if sensors is not None:  # checked as a config's section is; kept as written
            SensorSettings.from_dict(sensors, source)
        try:
            return cls(
                robot=data["robot"],
                provenance=data["provenance"],
                source=Source(**data["source"]),
                cpu_velocity=float(data["cpu_velocity"]),
                cpu_displacement=tuple(float(v) for v in data["cpu_displacement"]),
                regression=Regression.from_dict(data["regression"]),
                simulation=dict(data["simulation"]),
                simulation_sha256=data["simulation_sha256"],
                trial=trial,
                tilt_input=bool(data["tilt_input"]),
                failed_modules=tuple(data["failed_modules"]),
                fgrn=fgrn,
                packages=data["packages"],
                created=data["created"],
                genome=genome,
                sensors=None if sensors is None else dict(sensors),
            )
        except (KeyError, TypeError, ValueError) as exc:  # the cause says which value of which section
            raise ConfigError(f"{source}: a section is malformed ({type(exc).__name__}: {exc})") from exc


RECORD_FIELDS = (
    "format",
    "robot",
    "provenance",
    "source",
    "cpu_velocity",
    "cpu_displacement",
    "regression",
    "simulation",
    "simulation_sha256",
    "trial",
    "tilt_input",
    "failed_modules",
    "packages",
    "created",
    "genome",
)


def champion_path(robot: str) -> Path:
    """The packaged champion of `robot` (assets/champions/<robot>.json)."""
    return CHAMPIONS_DIR / f"{robot}.json"


def load_champion(path: str | Path) -> ChampionRecord:
    """The champion record of `path`, checked (`ChampionRecord.from_dict`)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"{path}: champion file missing; make it with python -m fgrn_warp champion RUN_DIR… --out {path}"
        )
    data = read_json_file(path, "champion file", ConfigError)
    return ChampionRecord.from_dict(data, source=str(path))


def check_out_path(out: str | Path) -> Path:
    """Where the champion goes; its folder must exist (checked before any evaluation)."""
    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"--out {out}: is a directory; give a file name, e.g. {out / 'ROBOT.json'}")
    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: the folder {out.parent} does not exist")
    return out


def write_champion(record: ChampionRecord, out: str | Path) -> Path:
    out = check_out_path(out)
    atomic_write_json(out, record.to_dict())
    return out


# ---- the simulation settings and their hash ---------------------------------------------


def simulation_hash(sim: dict) -> str:
    """sha256 of the canonical JSON of a full SimConfig dict (sorted keys, no spaces)."""
    text = json.dumps(sim, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def resolved_simulation(simulation: dict, trial: dict, source: str = "simulation") -> dict:
    """The full SimConfig (every field, and the trial's timing under its old names) an
    episode of this config runs with; a bad setting is a ConfigError naming `source`."""
    t = Trial.from_dict(trial)
    return simulation_record(SimConfig.from_dict(simulation, source=source, trial=t), t)


def check_simulation(record: ChampionRecord, source: str = "champion") -> dict:
    """The recorded simulation dict merged onto the current SimConfig defaults; its hash
    must equal the recorded one, else the simulation changed (a field added, removed or
    renamed) and the recorded velocity no longer applies."""
    recorded = record.simulation
    # The defaults of the recorded engine: each engine has settings of its own (SimConfig.to_dict).
    engine = SimConfig.from_dict({"backend": recorded.get("backend", "auto")}, source=f"{source}: simulation")
    current = simulation_record(engine, record.trial)
    gone = sorted(set(recorded) - set(current))
    if gone:
        raise ConfigError(
            f"{source}: the simulation changed: SimConfig no longer has field(s) {gone}; "
            "re-make the champion (python -m fgrn_warp champion …)"
        )
    merged = {**current, **recorded}
    SimConfig.from_dict(merged, source=f"{source}: the simulation changed: simulation", trial=record.trial)
    digest = simulation_hash(merged)
    if digest != record.simulation_sha256:
        new = sorted(set(current) - set(recorded))
        why = f"SimConfig has new field(s) {new}" if new else "the recorded simulation does not match its hash"
        raise ConfigError(
            f"{source}: the simulation changed ({why}): sha256 {digest[:12]}… != recorded "
            f"{record.simulation_sha256[:12]}…; re-make the champion if the change is intended"
        )
    return merged
