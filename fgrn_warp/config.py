"""Experiment configs (`assets/experiments/*.yaml`, format `fgrn-experiment/1`).

A config says everything a run needs: robot, seeds, the GA of docs/experiments.md, the
genome composition, what the cells sense (`sensors:`, docs/model.md §6), the FGRN
rules that are options (`fgrn:`, docs/model.md), the trial and a `simulation` mapping
handed unchanged to the simulator (whose own config, `fgrn_warp.sim.config`, validates
it). A config without an `fgrn:` section was written before the options existed and
means the first rules (`FIRST_RULES`), never today's defaults, so an old run folder
resumes and reports with the rules it evolved under; one without `sensors:` says the
tilt input as `genome.tilt_input`, its old spelling (`_sensors`). Every section the
GA owns is validated strictly at load time; errors name the file and the field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import yaml

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import parse_workers
from fgrn_warp.fgrn.options import FgrnOptions, options_of_record
from fgrn_warp.fields import check_fields, shown
from fgrn_warp.files import asset_dir, asset_names, packaged_file, parse_yaml, read_text
from fgrn_warp.fitness import VELOCITY, unknown_fitness
from fgrn_warp.robot.morphology import TILT_MODES, Sensing, analyse, load_robot
from fgrn_warp.robust import RobustSettings, trial_simulations
from fgrn_warp.sim.config import SimConfig
from fgrn_warp.sim.trial import Trial, decisions_for

FORMAT = "fgrn-experiment/1"
EXPERIMENTS_DIR = asset_dir("experiments")  # the packaged experiments (fgrn_warp.files)


PROBABILITY = {"ge": 0.0, "le": 1.0}


@dataclass(frozen=True)
class GAParams:
    """The steady-state GA with lifespan limits (docs/experiments.md, Table 1)."""

    population: int = field(default=20, metadata={"ge": 2})  # P
    children: int = field(default=16, metadata={"ge": 1})  # K ≤ P, made and evaluated each generation
    generations: int = field(default=50, metadata={"ge": 1})  # the initial population counts as generation 0
    crossover_rate: float = field(default=0.4, metadata=PROBABILITY)
    mutation_rate: float = field(default=0.01, metadata=PROBABILITY)
    # parents come from this best fraction of the population ...
    parent_fraction: float = field(default=0.4, metadata={"gt": 0.0, "le": 1.0})
    parent_from_all_rate: float = field(default=0.01, metadata=PROBABILITY)  # ... except with this probability
    lifespan: int = field(default=10, metadata={"ge": 1})  # a parent of this age dies

    @property
    def evaluations(self) -> int:
        """Evaluations of one run: P + (generations − 1)·K (804 for Table 1)."""
        return self.population + (self.generations - 1) * self.children


@dataclass(frozen=True)
class GenomeSettings:
    # At birth; left out (None), one per input of the cells: 9, and one more per sensor
    # input (`sensors`, docs/model.md §6). Table 1 states 9, and 10 for the crawler.
    environmental_genes: int | None = field(default=None, metadata={"ge": 0})
    # Whether the cells get input 9: `sensors.tilt` says it (`ExperimentConfig.from_dict`
    # sets this from it). Configs from before the sensors section, every run folder
    # made so far among them, say it here; the readers of those keep reading it here.
    tilt_input: bool = False


# What the cells sense besides their connectors (docs/model.md §6): the `sensors`
# section, `tilt: off | initial | every_step` and `tilt_axes`, the robot's `Sensing`.
SensorSettings = Sensing


@dataclass(frozen=True)
class FailureSettings:
    """When the failed modules fail (docs/atron.md §6): `at_s` seconds after the first
    decision, in the middle of the trial; None (the default), from the start."""

    at_s: float | None = field(default=None, metadata={"ge": 0})


@dataclass(frozen=True)
class EvaluationSettings:
    """How batches are evaluated; never what they give (results do not depend on it)."""

    # None: 1 with the CPU's default backend (threads do the work) and on a GPU, one per
    # core with the other CPU backends; N; 'gpus' (one a card); 'ray' or 'ray://HOST:PORT'
    workers: int | str | None = field(default=None, metadata={"parse": parse_workers})
    # Native threads of each evaluator (the MuJoCo C batch backend; the others ignore it).
    # None: the cores of the machine over the workers on it (docs/runs.md, "Threads and workers").
    threads: int | None = field(default=None, metadata={"ge": 1})


def _not_empty(text: str) -> str | None:
    return None if text else "must not be empty"


def _run_indices(runs: tuple[int, ...]) -> str | None:
    return None if all(r >= 0 for r in runs) else "must be a list of run indices (0, 1, …) or null"


@dataclass(frozen=True)
class ContinueFrom:
    """Generation 0 is another run folder's final populations, re-evaluated here
    (e.g. with a module failed: docs/experiments.md, experiment 2, step 3)."""

    run_folder: str = field(metadata={"check": _not_empty})  # the path of a run folder
    # the source runs to continue, one new run each; None = all
    runs: tuple[int, ...] | None = field(default=None, metadata={"check": _run_indices})

    def to_dict(self) -> dict:
        return {"run_folder": self.run_folder, "runs": None if self.runs is None else list(self.runs)}


def _fitness(name: str) -> str | None:
    return unknown_fitness(name)


def _run_name(name: str) -> str | None:
    if not name:
        return "must not be empty"
    if not all(c.isalnum() or c in "_-" for c in name):
        return "may hold only letters, digits, '_' and '-' (it names run folders)"
    return None


def _module_names(names: tuple[str, ...]) -> str | None:
    if not all(names):
        return "must be a list of module names"
    twice = sorted({m for m in names if names.count(m) > 1})
    return f"names {shown(twice[0])} twice" if twice else None


@dataclass(frozen=True)
class _ConfigFile:
    """The top level of a config file: its fields and their types (each section a
    mapping, read by its own dataclass)."""

    format: str = field(metadata={"choices": (FORMAT,)})
    name: str = field(metadata={"check": _run_name})
    robot: str = field(metadata={"check": _not_empty})
    seed: int = field(default=1, metadata={"ge": 0})
    runs: int = field(default=10, metadata={"ge": 1})
    device: str | None = None
    failed_modules: tuple[str, ...] = field(default=(), metadata={"check": _module_names})
    failure: dict | None = None
    ga: dict | None = None
    genome: dict | None = None
    sensors: dict | None = None
    fgrn: dict | None = None  # none (or null): the first rules, as in a config from before the options existed
    trial: dict | None = None
    simulation: dict | None = None  # passed to fgrn_warp.sim.config
    evaluation: dict | None = None
    continue_from: dict | None = None
    fitness: str = field(default=VELOCITY, metadata={"check": _fitness})  # fgrn_warp.fitness
    robust: dict | None = None  # none: the paper's single unperturbed trial (fgrn_warp.robust)


@dataclass(frozen=True)
class ExperimentConfig:
    name: str  # names the run folders: runs/<name>-<time>-s<seed>/
    robot: str  # a robot of data/atron/robots.json
    seed: int = 1
    runs: int = 10  # independent runs, evaluated together
    device: str | None = None  # Warp device; None = the default device
    failed_modules: tuple[str, ...] = ()  # modules disabled in every trial (docs/atron.md §6)
    failure: FailureSettings = field(default_factory=FailureSettings)  # when they fail: from the start, or at_s
    ga: GAParams = field(default_factory=GAParams)
    genome: GenomeSettings = field(default_factory=GenomeSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    fgrn: FgrnOptions = field(default_factory=FgrnOptions)  # the FGRN rules that are options
    trial: Trial = field(default_factory=Trial)
    simulation: dict = field(default_factory=dict)  # passed through to fgrn_warp.sim.config
    evaluation: EvaluationSettings = field(default_factory=EvaluationSettings)
    continue_from: ContinueFrom | None = None  # None: generation 0 is random genomes
    fitness: str = VELOCITY  # what the GA maximises, by name (fgrn_warp.fitness); best.json's `velocity` holds it
    # Beyond the paper: the fitness is the mean of K perturbed trials (fgrn_warp.robust); K = 1 by default.
    robust: RobustSettings = field(default_factory=RobustSettings)
    source: str = field(default="<config>", compare=False)  # where it was read, for errors

    def trial_simulations(self) -> tuple[dict, ...]:
        """The simulation section of each perturbed trial of the `robust` section
        (`fgrn_warp.robust.trial_simulations`); () where it is off (the paper's one trial)."""
        return trial_simulations(self.robust, self.seed, dict(self.simulation), self.trial)

    def to_dict(self) -> dict:
        """The resolved config, as written to a run folder's config.yaml."""
        return {
            "format": FORMAT,
            "name": self.name,
            "robot": self.robot,
            "seed": self.seed,
            "runs": self.runs,
            "device": self.device,
            "failed_modules": list(self.failed_modules),
            **({} if self.failure.at_s is None else {"failure": asdict(self.failure)}),
            "ga": asdict(self.ga),
            "genome": asdict(self.genome),
            "sensors": self.sensors.to_dict(),
            "fgrn": self.fgrn.to_dict(),
            "trial": self.trial.to_dict(),
            "simulation": dict(self.simulation),
            "evaluation": asdict(self.evaluation),
            "continue_from": None if self.continue_from is None else self.continue_from.to_dict(),
            "fitness": self.fitness,
            # Only where it is on, so that every other config (every folder made before it) reads the same.
            **({"robust": self.robust.to_dict()} if self.robust.on else {}),
        }

    @classmethod
    def from_dict(cls, data, source: str = "<config>") -> ExperimentConfig:
        """Validate a `fgrn-experiment/1` mapping; errors name `source` and the field."""
        top = _ConfigFile(**check_fields(_ConfigFile, data, source))
        simulation = top.simulation or {}
        trial = Trial.from_dict(top.trial, source)
        _check_simulation(simulation, trial, source, top.device)
        failure = _failure(top.failure, trial, top.failed_modules, source)
        ga = _section(GAParams, top.ga, source, "ga")
        genome = _section(GenomeSettings, top.genome, source, "genome")
        sensors = _sensors(top.sensors, top.genome, genome, source)
        genome = replace(genome, tilt_input=sensors.tilt_input)
        if genome.environmental_genes is None:
            genome = replace(genome, environmental_genes=sensors.inputs)
        _check_ga(ga, source)
        fgrn = options_of_record(top.fgrn, source)
        continue_from = _continue_from(top.continue_from, source, top.runs)
        evaluation = _section(EvaluationSettings, top.evaluation, source, "evaluation")
        robust = _section(RobustSettings, top.robust, source, "robust")
        return cls(
            name=top.name,
            robot=top.robot,
            seed=top.seed,
            runs=top.runs,
            device=top.device,
            failed_modules=top.failed_modules,
            failure=failure,
            ga=ga,
            genome=genome,
            sensors=sensors,
            fgrn=fgrn,
            trial=trial,
            simulation=dict(simulation),
            evaluation=evaluation,
            continue_from=continue_from,
            fitness=top.fitness,
            robust=robust,
            source=source,
        )


def _section(cls, data, source: str, name: str):
    """A frozen dataclass from a mapping, checked by its fields (fgrn_warp.fields)."""
    return cls(**check_fields(cls, data, source, section=name, error=ConfigError))


def _failure(data, trial: Trial, failed: list, source: str) -> FailureSettings:
    """The `failure` section: a time inside the trial, for the modules `failed_modules` names."""
    failure = _section(FailureSettings, data, source, "failure")
    if failure.at_s is None:
        return failure
    if not failure.at_s < trial.duration_s:
        raise ConfigError(
            f"{source}: field 'failure.at_s' is {failure.at_s:g} s, outside the trial: it must be ≥ 0 and less than "
            f"trial.duration_s ({trial.duration_s:g} s)"
        )
    if not failed:
        raise ConfigError(
            f"{source}: field 'failure.at_s' is set but field 'failed_modules' is empty; name the modules that fail "
            "at that time (failed_modules: [...])"
        )
    return failure


def _sensors(data, genome_data, genome: GenomeSettings, source: str) -> SensorSettings:
    """The `sensors` section. A config from before it (every run folder made so far)
    says the tilt input as `genome.tilt_input`, resolved here once: true is `initial`,
    false or absent `off`, what those runs evolved with; a config that states both
    must have them agree."""
    sensors = Sensing.from_dict({} if data is None else data, source)
    old = isinstance(genome_data, dict) and "tilt_input" in genome_data
    if not old:
        return sensors
    if isinstance(data, dict) and "tilt" in data:
        if sensors.tilt_input != genome.tilt_input:
            raise ConfigError(
                f"{source}: field 'genome.tilt_input' ({str(genome.tilt_input).lower()}) disagrees with field "
                f"'sensors.tilt' ({shown(sensors.tilt)}); genome.tilt_input is the old spelling of sensors.tilt: "
                f"give sensors.tilt alone ({', '.join(repr(t) for t in TILT_MODES)})"
            )
        return sensors
    return Sensing.of_tilt_input(genome.tilt_input)


def robot_experiment(robot: str) -> str:
    """The packaged experiment that evolves the packaged robot `robot` as Experiment 1
    does: the one named as the robot, else the stem of the others of that robot
    (crawler_fl2_up beside crawler_fl2_up_neighbours for the robot crawler); the robot's
    name where none does. For benchmarks that measure a robot under its experiment's settings."""
    found = [e for e in available_experiments() if read_config_mapping(experiment_path(e)).get("robot") == robot]
    if robot in found:
        return robot
    own = [e for e in found if all(other.startswith(e) for other in found)]
    return own[0] if own else robot


def packaged_sensors(robot: str | Path) -> SensorSettings:
    """What the packaged experiments give `robot` to sense (a packaged robot's name, or a
    robot file, by its file name): what a genome without a record of its own gets on it
    (`evaluate` and `replay` of a bare genome file); the defaults (tilt off) where no
    packaged experiment evolves it."""
    name = Path(robot).stem
    found = {}
    for experiment in available_experiments():
        path = experiment_path(experiment)
        data = read_config_mapping(path)
        if isinstance(data.get("robot"), str) and Path(data["robot"]).stem == name:
            found[experiment] = ExperimentConfig.from_dict(data, source=str(path)).sensors
    own = [e for e in found if all(other.startswith(e) for other in found)]
    if own:  # the robot's own experiment, the others' stem (snake7 beside snake7_tilt)
        return found[own[0]]
    if len(set(found.values())) > 1:
        listing = ", ".join(f"{e}: sensors.tilt {s.tilt}" for e, s in found.items())
        raise ConfigError(f"the packaged experiments of robot {name!r} sense differently ({listing}); say --tilt")
    return next(iter(found.values()), SensorSettings())


# What a run folder's simulation section without a backend (or with `auto`) ran on: it
# was written when `auto`, the default, meant MuJoCo-Warp on every device.
FOLDER_DEFAULT_BACKEND = "mujoco_warp"


def with_backend(config: ExperimentConfig, backend: str | None) -> ExperimentConfig:
    """`config` with the engine its evaluator resolved (`backend`, e.g. "mujoco_batch")
    written into its simulation section where that states none or `auto`, so that the
    run folder records what it ran on and resumes there. An evaluator that names no
    engine (one that simulates nothing) gets what a reader of the folder would assume,
    `FOLDER_DEFAULT_BACKEND`, so that its config reads back the same."""
    if config.simulation.get("backend", "auto") != "auto":
        return config
    return replace(config, simulation={**config.simulation, "backend": backend or FOLDER_DEFAULT_BACKEND})


def recorded_simulation(data):
    """A run folder's config mapping with its simulation's backend made explicit: a
    folder that states none (or `auto`) ran on `FOLDER_DEFAULT_BACKEND`."""
    if not isinstance(data, dict) or not isinstance(data.get("simulation", {}), dict):
        return data  # from_dict says what is wrong
    simulation = dict(data.get("simulation") or {})
    if simulation.get("backend", "auto") == "auto":
        simulation["backend"] = FOLDER_DEFAULT_BACKEND
    return {**data, "simulation": simulation}


def _check_simulation(simulation: dict, trial: Trial, source: str, device=None) -> None:
    """The `simulation` section is the simulator's (fgrn_warp.sim.config, a plain
    dataclass module): checked here too, so a bad value stops before anything is
    written or built, a backend that cannot run on the stated device included."""
    sim = SimConfig.from_dict(simulation, source=f"{source}: simulation", trial=trial)
    if device is not None:
        sim.backend.check_device(device, source=f"{source}: simulation")


def _continue_from(data, source: str, runs: int) -> ContinueFrom | None:
    if data is None:
        return None
    values = check_fields(ContinueFrom, data, source, "continue_from")
    if values.get("runs") is not None and len(values["runs"]) != runs:
        raise ConfigError(
            f"{source}: field 'continue_from.runs' lists {len(values['runs'])} source runs but field 'runs' is "
            f"{runs}; one new run continues each"
        )
    return ContinueFrom(**values)


def _check_ga(ga: GAParams, source: str) -> None:
    def bad(key, why, value):
        raise ConfigError(f"{source}: field 'ga.{key}' {why}, got {value}")

    """What the fields alone cannot say (each field's bounds are in its metadata)."""
    if ga.children > ga.population:
        bad("children", f"must be between 1 and ga.population ({ga.population})", ga.children)


# ---- finding, loading and overriding -----------------------------------------------------


# The names of packaged experiments before 0.2.0 (CHANGELOG.md), each the packaged experiment
# it is now: run folders made then record them. `crawler` itself then meant what is now
# crawler_fl2_up; a folder's config.yaml says its robot and engine, so it reads the same.
RENAMED_EXPERIMENTS = {"crawler_both_arms_down": "crawler", "crawler_neighbours": "crawler_fl2_up_neighbours"}


def available_experiments() -> list[str]:
    return asset_names("experiments")


def experiment_path(robot_or_config: str | Path) -> Path:
    """A config file path (relative to the current directory), or the name of a packaged
    experiment (assets/experiments/), its name before 0.2.0 included."""
    path = Path(robot_or_config)
    if path.is_file():
        return path
    name = str(robot_or_config)
    named = packaged_file("experiments", RENAMED_EXPERIMENTS.get(name, name))
    if named is not None:
        return named
    raise ConfigError(
        f"{robot_or_config}: no such config file, and no packaged experiment of that name; "
        f"packaged experiments: {', '.join(available_experiments()) or 'none'} (or give a path to a config .yaml file)"
    )


def read_config_mapping(path: str | Path) -> dict:
    path = Path(path)
    data = parse_yaml(read_text(path, "config file", ConfigError), path, ConfigError)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of config fields, got {type(data).__name__}")
    return data


def load_config(path: str | Path, overrides: list[str] = (), values: dict | None = None) -> ExperimentConfig:
    """Read and validate a config file, after setting `values` ({"ga.population": 10})
    and then applying `key.sub=value` overrides (command-line `--set`)."""
    data = read_config_mapping(path)
    changes = [f"{k}={v}" for k, v in (values or {}).items()]
    for key, value in (values or {}).items():
        set_field(data, key, value, str(path))
    for item in overrides:
        apply_override(data, item, str(path))
    changes += list(overrides)
    _derive_decisions(data, [change.partition("=")[0] for change in changes])
    source = str(path) if not changes else f"{path} (with overrides {', '.join(changes)})"
    config = ExperimentConfig.from_dict(data, source=source)
    check_robot(config)
    return config


# The fields of `trial` that the number of decisions follows (fgrn_warp.sim.trial.decisions_for).
DECISIONS_FOLLOW = ("trial.duration_s", "trial.control_period_s")


def _derive_decisions(data: dict, changed: list[str]) -> None:
    """Where the overrides change the trial's duration or period but not its decisions,
    the file's `trial.decisions` is dropped, so the trial derives them (`Trial.from_dict`)."""
    trial = data.get("trial")
    if isinstance(trial, dict) and "trial.decisions" not in changed and set(changed) & set(DECISIONS_FOLLOW):
        trial.pop("decisions", None)


def check_robot(config: ExperimentConfig) -> None:
    """The robot exists and every failed module is one of its modules."""
    try:
        robot = load_robot(config.robot)
    except ConfigError as exc:  # the robot's own error, after the config that names it
        raise ConfigError(f"{config.source}: field 'robot': {exc}") from exc
    config.sensors.check(analyse(robot), config.source)
    names = [m.name for m in robot.modules]
    unknown = [m for m in config.failed_modules if m not in names]
    if unknown:
        raise ConfigError(
            f"{config.source}: field 'failed_modules' names {unknown}, not modules of {config.robot!r}; its modules: "
            f"{', '.join(names)}"
        )


def load_experiment(
    robot_or_config: str | Path, overrides: list[str] = (), values: dict | None = None
) -> ExperimentConfig:
    return load_config(experiment_path(robot_or_config), overrides, values)


def apply_override(data: dict, item: str, source: str) -> None:
    """Apply `key.sub=value` to a config mapping; the value is read as YAML (1, 0.5, true, [a])."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(f"override {item!r}: expected KEY=VALUE, e.g. ga.population=10")
    set_field(data, key, parse_value(text, item), source)


def parse_value(text: str, item: str = "") -> object:
    """A command-line value read as YAML (1, 0.5, true, [a]), except that every number
    is a number: YAML 1.1 reads `1e-6` (no dot) as a string, a user means 1e-6."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {item or text!r}: value is not valid YAML: {exc}") from None
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return value
        if math.isfinite(number) and value.strip().lower() not in ("inf", "nan", "infinity"):
            return int(value) if value.strip().lstrip("+-").isdigit() else number
    return value


def set_field(data: dict, key: str, value, source: str) -> None:
    """Set the dotted field `key` of a config mapping (validation comes after)."""
    parts = key.split(".")
    node = data
    for depth, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"override {key!r}: {source} field '{'.'.join(parts[: depth + 1])}' is not a section")
        node = child
    node[parts[-1]] = value


def with_trial_seconds(config: ExperimentConfig, seconds: float) -> ExperimentConfig:
    """The same experiment with a shorter or longer trial (decisions follow)."""
    trial = replace(
        config.trial, duration_s=float(seconds), decisions=decisions_for(seconds, config.trial.control_period_s)
    )
    return ExperimentConfig.from_dict({**config.to_dict(), "trial": trial.to_dict()}, source=config.source)
