"""Champion files: one evolved genome per robot, re-evaluated on the CPU, kept in
`assets/champions/<robot>.json` as the velocity-regression reference (docs/champions.md).

`make_champion(run_folders)` picks the best `run-NN/best.json` of the folders, evaluates
it once as world 0 of a batch of 1 (the reference velocity) and once in a batch of
`SPREAD_WORLDS` copies (how much the velocity and the heading move with the world
index alone: the chaos level of this genome, which sets the regression tolerances);
`write_champion` writes the record atomically. `load_champion`, `check_simulation`,
`measure_champion` and `compare_velocity` are what `tests/test_champions.py` runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from fgrn_warp.devices import cpu_model
from fgrn_warp.errors import FgrnError
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.run_folder import (
    MANIFEST,
    BestOfRun,
    atomic_write_json,
    best_paths,
    package_versions,
    read_config,
    read_json,
)
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions, FgrnOptionsError, options_of_record
from fgrn_warp.files import asset_dir
from fgrn_warp.sim.config import SimConfig, SimConfigError, simulation_record
from fgrn_warp.sim.trial import Trial

FORMAT = "fgrn-champion/1"
CHAMPIONS_DIR = asset_dir("champions")  # the packaged champions (fgrn_warp.files)
ROBOTS = ("two_wheeler", "quadruped", "crawler")

SPREAD_WORLDS = 8  # world indices 0..7 of one MuJoCo C batch
SPREAD_FACTOR = 4.0  # tolerance = max(SPREAD_FACTOR x spread, MIN_TOLERANCE)
MIN_TOLERANCE = 0.005
MIN_HEADING_DEG = 1.0  # heading tolerance = max(SPREAD_FACTOR x heading spread, MIN_HEADING_DEG)
MAX_TOLERANCE = 0.05  # a champion more chaotic than this is no use as a reference
MAX_HEADING_DEG = 30.0  # likewise for the heading

# Absolute floors (m/s) of the CPU velocity, ~80 % of the shipped champions
# (docs/champions.md): all three evolved under the default rules (gate off, θ = 0).
VELOCITY_FLOORS = {"two_wheeler": 0.048, "quadruped": 0.027, "crawler": 0.043}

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


class ChampionError(FgrnError):
    """A champion asked for from bad input, or a champion file that cannot be used."""


# ---- the simulation settings and their hash ---------------------------------------------


def simulation_hash(sim: dict) -> str:
    """sha256 of the canonical JSON of a full SimConfig dict (sorted keys, no spaces)."""
    text = json.dumps(sim, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def resolved_simulation(simulation: dict, trial: dict) -> dict:
    """The full SimConfig (every field, and the trial's timing under its old names) an
    episode of this config runs with."""
    t = Trial.from_dict(trial)
    return simulation_record(SimConfig.from_dict(simulation, source="simulation", trial=t), t)


def check_simulation(record: dict, source: str = "champion") -> dict:
    """The recorded simulation dict merged onto the current SimConfig defaults; its hash
    must equal the recorded one, else the simulation changed (a field added, removed or
    renamed) and the recorded velocity no longer applies."""
    recorded = record["simulation"]
    trial = Trial.from_dict(record["trial"], source=f"{source}: trial")
    current = simulation_record(SimConfig(), trial)
    gone = sorted(set(recorded) - set(current))
    if gone:
        raise ChampionError(
            f"{source}: the simulation changed: SimConfig no longer has field(s) {gone}; "
            "re-make the champion (python -m fgrn_warp champion …)"
        )
    merged = {**current, **recorded}
    try:
        SimConfig.from_dict(merged, source=f"{source}: simulation", trial=trial)
    except SimConfigError as exc:
        raise ChampionError(f"{source}: the simulation changed: {exc}") from None
    digest = simulation_hash(merged)
    if digest != record["simulation_sha256"]:
        new = sorted(set(current) - set(recorded))
        why = f"SimConfig has new field(s) {new}" if new else "the recorded simulation does not match its hash"
        raise ChampionError(
            f"{source}: the simulation changed ({why}): sha256 {digest[:12]}… != recorded "
            f"{record['simulation_sha256'][:12]}…; re-make the champion if the change is intended"
        )
    return merged


# ---- picking the champion -----------------------------------------------------------------


@dataclass
class Candidate:
    """The best individual of one run of a run folder."""

    folder: Path
    best: BestOfRun  # its run-NN/best.json
    config: object  # fgrn_warp.config.ExperimentConfig of the folder

    @property
    def run(self) -> int:
        return self.best.run

    @property
    def velocity(self) -> float:
        return self.best.velocity


def read_candidates(folders: list[str | Path]) -> list[Candidate]:
    """Every run's best.json of the given run folders, all checked before any evaluation:
    each must be a run folder with at least one best.json, all of one robot."""
    if not folders:
        raise ChampionError("no run folder given")
    candidates: list[Candidate] = []
    robot_of: dict[str, str] = {}
    for item in folders:
        folder = Path(item)
        if not folder.is_dir():
            what = "a file, not a directory" if folder.exists() else "no such directory"
            raise ChampionError(f"{folder}: not a run folder ({what})")
        config = read_config(folder)
        robot_of[str(folder)] = config.robot
        paths = best_paths(folder)
        if not paths:
            raise ChampionError(f"{folder}: no run-NN/best.json (the run folder has not finished generation 0)")
        for _, path in paths:
            best = BestOfRun.read(path)
            if best.robot != config.robot:
                raise ChampionError(f"{path}: robot {best.robot!r} differs from its folder's config ({config.robot!r})")
            candidates.append(Candidate(folder, best, config))
    robots = sorted(set(robot_of.values()))
    if len(robots) > 1:
        listing = "; ".join(f"{f}: {r}" for f, r in robot_of.items())
        raise ChampionError(f"the run folders evolved different robots ({listing}); give folders of one robot")
    return candidates


def pick_best(candidates: list[Candidate]) -> Candidate:
    """Highest recorded velocity; ties go to the earlier folder, then the lower run."""
    return rank_candidates(candidates)[0]


def run_session(folder: Path, born: int) -> dict:
    """The manifest session (device, card, host) that ran generation `born`: the last
    session that started at or before it."""
    manifest = read_json(folder / MANIFEST, "manifest")
    sessions = manifest.get("sessions") or []
    if not sessions:
        raise ChampionError(f"{folder / MANIFEST}: no sessions recorded")
    earlier = [s for s in sessions if int(s.get("start_generation", 0)) <= born] or sessions[:1]
    session = earlier[-1]
    return {
        "device": session.get("device"),
        "host": session.get("host"),
        "started": session.get("started"),
        "git": manifest.get("git"),
        "packages": manifest.get("packages"),
    }


# ---- evaluation ------------------------------------------------------------------------------


def champion_evaluator(
    robot: str,
    simulation: dict,
    trial: dict,
    tilt_input: bool,
    failed_modules=(),
    device="cpu",
    options: FgrnOptions | None = None,
):
    """The episode evaluator of a champion's settings, in this process."""
    spec = EvaluatorSpec(
        robot,
        sim=dict(simulation),
        trial=dict(trial),
        device=device,
        tilt_input=bool(tilt_input),
        failed_modules=tuple(failed_modules),
        options=None if options is None else options.to_dict(),
    )
    return make_evaluator(spec, workers=1)


def record_options(record: dict, source: str = "champion") -> FgrnOptions:
    """The FGRN rules the champion was evolved under (a file without them was made
    before they existed: the first rules)."""
    try:
        return options_of_record(record.get("fgrn"))
    except FgrnOptionsError as exc:
        raise ChampionError(f"{source}: {exc}") from None


def record_evaluator(record: dict, robot: str | None = None, device: str = "cpu"):
    """An evaluator with the champion's settings and FGRN rules, on the CPU unless
    `device` says otherwise (`robot` replaces its robot file, e.g. a modified YAML)."""
    return champion_evaluator(
        robot or record["robot"],
        record["simulation"],
        record["trial"],
        record["tilt_input"],
        record.get("failed_modules", ()),
        device=device,
        options=record_options(record),
    )


@dataclass(frozen=True)
class Measurement:
    """One world's trial of a champion: its velocity and where it went."""

    velocity: float  # m/s
    displacement: tuple[float, float]  # m, horizontal centre-of-mass displacement over the trial

    def heading_from(self, other: tuple[float, float]) -> float:
        """Degrees (0..180) between this displacement and `other`."""
        (x, y), (u, v) = self.displacement, other
        return abs(math.degrees(math.atan2(x * v - y * u, x * u + y * v)))


def measure_champion(record: dict, evaluator=None, n_worlds: int = 1) -> list[Measurement]:
    """The champion's trial in each of `n_worlds` worlds of one batch (world 0 of a
    batch of 1 is the regression's measurement); an invalid trial is an error."""
    evaluator = evaluator or record_evaluator(record)
    genome = Genome.from_dict(record["genome"], source=f"champion {record['robot']}: genome")
    result = evaluator.run([genome] * n_worlds)
    for w, (ok, reason) in enumerate(zip(result.valid, result.reasons)):
        if not ok:
            raise ChampionError(f"champion {record['robot']}: world {w} of {n_worlds} is invalid ({reason})")
    moved = result.com[:, -1, :2].astype(float) - result.com[:, 0, :2].astype(float)
    return [Measurement(float(v), (float(d[0]), float(d[1]))) for v, d in zip(result.velocity, moved)]


def _spread(reference: Measurement, measurements) -> tuple[float, list[float]]:
    """The largest relative velocity change of `measurements` against `reference`, and
    each one's heading change (degrees)."""
    spread = max(abs(m.velocity - reference.velocity) for m in measurements) / reference.velocity
    return spread, [m.heading_from(reference.displacement) for m in measurements]


def _tolerances(spread: float, heading_spread_deg: float) -> dict:
    """The regression tolerances a spread gives (docs/champions.md)."""
    return {
        "tolerance": max(SPREAD_FACTOR * spread, MIN_TOLERANCE),
        "heading_tolerance_deg": max(SPREAD_FACTOR * heading_spread_deg, MIN_HEADING_DEG),
    }


def world_spread(reference: Measurement, worlds: list[Measurement]) -> dict:
    """How far velocity and heading move with the world index alone, and the
    tolerances they give."""
    spread, headings = _spread(reference, worlds)
    heading = max(headings)
    return {
        "worlds": len(worlds),
        "velocities": [m.velocity for m in worlds],
        "headings_deg": headings,
        "spread": spread,
        "heading_spread_deg": heading,
        **_tolerances(spread, heading),
        "rule": f"tolerance = max({SPREAD_FACTOR:g} x spread, {MIN_TOLERANCE:g}), spread = max over world "
        f"indices 0..{len(worlds) - 1} of |v_w - cpu_velocity| / cpu_velocity; heading_tolerance_deg = "
        f"max({SPREAD_FACTOR:g} x heading_spread_deg, {MIN_HEADING_DEG:g}), heading_spread_deg = the "
        f"largest angle between a world's displacement and cpu_displacement",
    }


def host_spread(reference: Measurement, builds: dict[str, Measurement], host_cpu: str) -> dict:
    """How far velocity and heading move, against the record, with the code the CPU runs:
    `builds` are the champion measured on `host_cpu` with Warp's CPU kernels built for
    several targets (benchmarks/host_spread.py), the rounding another CPU model gives."""
    spread, headings = _spread(reference, builds.values())
    return {
        "host_cpu": host_cpu,
        "velocities": {name: m.velocity for name, m in builds.items()},
        "headings_deg": dict(zip(builds, headings)),
        "spread": spread,
        "heading_spread_deg": max(headings),
    }


def with_host_spread(regression: dict, host: dict) -> dict:
    """The regression section with `host` (host_spread) added and its tolerances set by
    the larger of the world spread and the host spread."""
    spread = max(regression["spread"], host["spread"])
    heading = max(regression["heading_spread_deg"], host["heading_spread_deg"])
    rule = regression["rule"].split("; with host:")[0]
    return {
        **regression,
        "host": host,
        **_tolerances(spread, heading),
        "rule": f"{rule}; with host: spread and heading_spread_deg are the larger of the world's and the "
        "host's (the champion on another CPU model, its Warp CPU kernels built for several targets, "
        "against cpu_velocity and cpu_displacement)",
    }


@dataclass
class VelocityCheck:
    """The regression comparison of one measurement with a champion's record."""

    robot: str
    recorded: float
    measured: float
    tolerance: float
    floor: float | None
    heading_deg: float | None = None  # angle between the measured and recorded displacements
    heading_tolerance_deg: float | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def relative_error(self) -> float:
        return (self.measured - self.recorded) / self.recorded

    def __str__(self) -> str:
        head = (
            f"{self.robot}: measured {self.measured:.6f} m/s, recorded {self.recorded:.6f} m/s "
            f"({100 * self.relative_error:+.3f} %, tolerance ±{100 * self.tolerance:.2f} %"
        )
        if self.heading_deg is not None:
            head += f"; heading off by {self.heading_deg:.2f}°, tolerance {self.heading_tolerance_deg:.2f}°"
        head += f"; floor {self.floor:.4f} m/s)" if self.floor is not None else ")"
        return head + ("" if self.ok else ": " + "; ".join(self.problems))


def compare_velocity(record: dict, measured: Measurement | float, floor: float | None = None) -> VelocityCheck:
    """Whether `measured` reproduces the champion's recorded CPU trial: the velocity
    within the recorded tolerance, above the absolute floor, and (for a Measurement)
    heading the same way within the recorded heading tolerance."""
    regression = record["regression"]
    tolerance = float(regression["tolerance"])
    velocity = measured.velocity if isinstance(measured, Measurement) else float(measured)
    check = VelocityCheck(record["robot"], float(record["cpu_velocity"]), velocity, tolerance, floor)
    if not math.isfinite(check.measured):
        check.problems.append("the velocity is not finite")
        return check
    if tolerance > MAX_TOLERANCE:
        check.problems.append(
            f"the recorded tolerance {tolerance:.3%} exceeds {MAX_TOLERANCE:.0%}: "
            "the champion is too chaotic to be a reference"
        )
    if abs(check.relative_error) > tolerance:
        check.problems.append(f"off by {check.relative_error:+.3%}, more than ±{tolerance:.3%}")
    if floor is not None and check.measured < floor:
        check.problems.append(f"below the floor of {floor} m/s")
    if isinstance(measured, Measurement):
        check.heading_deg = measured.heading_from(tuple(record["cpu_displacement"]))
        check.heading_tolerance_deg = float(regression["heading_tolerance_deg"])
        if check.heading_tolerance_deg > MAX_HEADING_DEG:
            check.problems.append(
                f"the recorded heading tolerance {check.heading_tolerance_deg:.1f}° exceeds "
                f"{MAX_HEADING_DEG:g}°: the champion is too chaotic to be a reference"
            )
        if not check.heading_deg <= check.heading_tolerance_deg:
            check.problems.append(
                f"heads {check.heading_deg:.1f}° away from the recorded direction, "
                f"more than {check.heading_tolerance_deg:.2f}°"
            )
    return check


# ---- the record -------------------------------------------------------------------------------


def rank_candidates(candidates: list[Candidate]) -> list[Candidate]:
    """The valid candidates, highest recorded velocity first (`pick_best` order)."""
    valid = [c for c in candidates if c.best.valid and math.isfinite(c.velocity)]
    if not valid:
        raise ChampionError(f"{candidates[0].folder}: no run has a valid best individual")
    return sorted(valid, key=lambda c: -c.velocity)  # stable: ties keep the folder and run order


def sound(spread: dict) -> bool:
    """Whether a genome's world spread lets it be a regression reference."""
    return spread["tolerance"] <= MAX_TOLERANCE and spread["heading_tolerance_deg"] <= MAX_HEADING_DEG


def make_champion(
    folders: list[str | Path],
    provenance: str | None = None,
    log=print,
    options: FgrnOptions | None = None,
    candidates: int = 1,
    backend: str | None = None,
) -> dict:
    """The champion record of the best genome over all runs of `folders` (see module doc),
    evaluated under the rules its run evolved under, or `options` where given, and on
    its folder's physics backend, or `backend` where given.

    With `candidates` > 1 the `candidates` best genomes (by recorded velocity) are all
    re-evaluated, and the fastest sound one (tolerances within MAX_TOLERANCE and
    MAX_HEADING_DEG) is taken: the velocity a run recorded on another backend or in a
    MuJoCo C batch need not be the one it walks here. If none is sound, it is an error
    and nothing is made. With 1, the best is taken, with a warning if it is not sound."""
    if candidates < 1:
        raise ChampionError(f"--candidates must be at least 1, got {candidates}")
    ranked = rank_candidates(read_candidates(folders))[:candidates]
    tried = [_evaluate_candidate(best, folders, provenance, log, options, backend) for best in ranked]
    if len(tried) == 1:
        record, spread = tried[0]
        if not sound(spread):
            log(
                f"  warning: tolerance above {MAX_TOLERANCE:.0%} or {MAX_HEADING_DEG:g}°: this genome is too "
                "chaotic to be a reference (the regression test will fail); pick another (--candidates N)"
            )
        return record
    fit = [record for record, spread in tried if sound(spread)]
    if not fit:
        raise ChampionError(
            f"none of the {len(ranked)} best genomes of {', '.join(str(f) for f in folders)} is sound as a "
            f"reference (world spread within {MAX_TOLERANCE:.0%} and {MAX_HEADING_DEG:g}°); try more --candidates"
        )
    chosen = max(fit, key=lambda r: r["cpu_velocity"])  # max keeps the first of equals
    log(
        f"chosen: {chosen['source']['run_folder']} run {chosen['source']['run']}, cpu velocity "
        f"{chosen['cpu_velocity']:.6f} m/s, the fastest of {len(fit)} sound of {len(tried)} candidates"
    )
    return chosen


def _evaluate_candidate(best: Candidate, folders, provenance, log, options, backend) -> tuple[dict, dict]:
    config = best.config
    options = config.fgrn if options is None else options
    trial = config.trial.to_dict()
    section = dict(config.simulation)
    if backend is not None:
        section["backend"] = backend
    try:
        simulation = resolved_simulation(section, trial)
    except SimConfigError as exc:
        raise ChampionError(f"--backend {backend}: {exc}") from None
    tilt, failed = config.sensors.tilt_input, list(config.failed_modules)
    born = best.best.born
    session = run_session(best.folder, born)
    record = {
        "format": FORMAT,
        "robot": config.robot,
        "provenance": provenance or f"best of the runs of {', '.join(Path(f).name for f in folders)}",
        "source": {
            "run_folder": best.folder.name,
            "run": best.run,
            "experiment": config.name,
            "seed": config.seed,
            "born": born,
            "generations_done": best.best.generations_done,
            "velocity": best.velocity,  # as the run recorded it, on its own device
            "device": session["device"],
            "host": session["host"],
            "git": session["git"],
            "packages": session["packages"],
            "backend": SimConfig.from_dict(dict(config.simulation), trial=config.trial).backend.resolved.value,
        },
    }
    log(
        f"champion: {best.folder.name} run {best.run}, {best.velocity:.6f} m/s on {session['device']}; "
        f"re-evaluating on the CPU ({trial['duration_s']:g} s trial; FGRN rules: {options.describe()}; "
        f"backend {simulation['backend']})"
    )
    evaluator = champion_evaluator(config.robot, simulation, trial, tilt, failed, options=options)
    probe = {"robot": config.robot, "genome": best.best.genome.to_dict()}
    start = time.perf_counter()
    reference = measure_champion(probe, evaluator, 1)[0]
    log(f"  cpu velocity {reference.velocity:.6f} m/s (world 0 of 1, {time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    spread = world_spread(reference, measure_champion(probe, evaluator, SPREAD_WORLDS))
    log(
        f"  world spread {spread['spread']:.4%} and {spread['heading_spread_deg']:.4f}° over {SPREAD_WORLDS} worlds "
        f"-> tolerance {spread['tolerance']:.3%}, {spread['heading_tolerance_deg']:.2f}° "
        f"({time.perf_counter() - start:.1f} s)"
    )
    spread["host_cpu"] = cpu_model()
    record.update(
        {
            "cpu_velocity": reference.velocity,
            "cpu_displacement": list(reference.displacement),
            "regression": spread,
            "simulation": simulation,
            "simulation_sha256": simulation_hash(simulation),
            "trial": trial,
            "tilt_input": tilt,
            "failed_modules": failed,
            "fgrn": options.to_dict(),
            "packages": package_versions(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime()),
            "genome": best.best.genome.to_dict(),
        }
    )
    return record, spread


def check_out_path(out: str | Path) -> Path:
    """Where the champion goes; its folder must exist (checked before any evaluation)."""
    out = Path(out)
    if out.is_dir():
        raise ChampionError(f"--out {out}: is a directory; give a file name, e.g. {out / 'ROBOT.json'}")
    if not out.parent.is_dir():
        raise ChampionError(f"--out {out}: the folder {out.parent} does not exist")
    return out


def write_champion(record: dict, out: str | Path) -> Path:
    out = check_out_path(out)
    atomic_write_json(out, record)
    return out


def champion_path(robot: str) -> Path:
    """The packaged champion of `robot` (assets/champions/<robot>.json)."""
    return CHAMPIONS_DIR / f"{robot}.json"


def load_champion(path: str | Path) -> dict:
    """A champion record, checked: format, every field, the genome."""
    path = Path(path)
    if not path.is_file():
        raise ChampionError(
            f"{path}: champion file missing; make it with python -m fgrn_warp champion RUN_DIR… --out {path}"
        )
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ChampionError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        found = record.get("format") if isinstance(record, dict) else type(record).__name__
        raise ChampionError(f"{path}: format {found!r}, expected {FORMAT!r}")
    missing = [k for k in RECORD_FIELDS if k not in record]
    if missing:
        raise ChampionError(f"{path}: missing field(s) {missing}")
    Genome.from_dict(record["genome"], source=f"{path}: genome")
    return record
