"""Making a champion (`python -m fgrn_warp champion`, docs/champions.md).

`make_champion(run_folders)` reads every run's best of the folders (the candidates),
re-evaluates the best once as world 0 of a batch of 1 (the reference velocity) and
once in a batch of `SPREAD_WORLDS` copies (how much the velocity and the heading move
with the world index alone: the chaos level of this genome, which sets the
regression's tolerances), and returns its `ChampionRecord`; `write_champion` writes
it."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

from fgrn_warp.champions.record import ChampionRecord, Regression, Source, resolved_simulation, simulation_hash
from fgrn_warp.champions.regression import (
    MAX_HEADING_DEG,
    MAX_TOLERANCE,
    SPREAD_WORLDS,
    champion_evaluator,
    measure,
    sound,
    world_spread,
)
from fgrn_warp.engines import on_backend
from fgrn_warp.errors import ConfigError
from fgrn_warp.evo.run_folder import MANIFEST, BestOfRun, best_paths, read_config, read_json
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.provenance import package_versions
from fgrn_warp.sim.config import SimConfig

# ---- the candidates -------------------------------------------------------------------------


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
        raise ConfigError("no run folder given")
    candidates: list[Candidate] = []
    robot_of: dict[str, str] = {}
    for item in folders:
        folder = Path(item)
        if not folder.is_dir():
            what = "a file, not a directory" if folder.exists() else "no such directory"
            raise ConfigError(f"{folder}: not a run folder ({what})")
        config = read_config(folder)
        robot_of[str(folder)] = config.robot
        paths = best_paths(folder)
        if not paths:
            raise ConfigError(f"{folder}: no run-NN/best.json (the run folder has not finished generation 0)")
        for _, path in paths:
            best = BestOfRun.read(path)
            if best.robot != config.robot:
                raise ConfigError(f"{path}: robot {best.robot!r} differs from its folder's config ({config.robot!r})")
            candidates.append(Candidate(folder, best, config))
    robots = sorted(set(robot_of.values()))
    if len(robots) > 1:
        listing = "; ".join(f"{f}: {r}" for f, r in robot_of.items())
        raise ConfigError(f"the run folders evolved different robots ({listing}); give folders of one robot")
    return candidates


def rank_candidates(candidates: list[Candidate]) -> list[Candidate]:
    """The valid candidates, highest recorded velocity first (`pick_best` order)."""
    valid = [c for c in candidates if c.best.valid and math.isfinite(c.velocity)]
    if not valid:
        raise ConfigError(f"{candidates[0].folder}: no run has a valid best individual")
    return sorted(valid, key=lambda c: -c.velocity)  # stable: ties keep the folder and run order


def pick_best(candidates: list[Candidate]) -> Candidate:
    """Highest recorded velocity; ties go to the earlier folder, then the lower run."""
    return rank_candidates(candidates)[0]


def run_session(folder: Path, born: int) -> dict:
    """The manifest session (device, card, host) that ran generation `born`: the last
    session that started at or before it."""
    manifest = read_json(folder / MANIFEST, "manifest")
    sessions = manifest.get("sessions") or []
    if not sessions:
        raise ConfigError(f"{folder / MANIFEST}: no sessions recorded")
    earlier = [s for s in sessions if int(s.get("start_generation", 0)) <= born] or sessions[:1]
    session = earlier[-1]
    return {
        "device": session.get("device"),
        "host": session.get("host"),
        "started": session.get("started"),
        "git": manifest.get("git"),
        "packages": manifest.get("packages"),
    }


# ---- the champion ---------------------------------------------------------------------------


def make_champion(
    folders: list[str | Path],
    provenance: str | None = None,
    log=print,
    options: FgrnOptions | None = None,
    candidates: int = 1,
    backend: str | None = None,
) -> ChampionRecord:
    """The champion record of the best genome over all runs of `folders` (see module doc),
    evaluated under the rules its run evolved under, or `options` where given, and on
    its folder's physics backend, or `backend` where given.

    With `candidates` > 1 the `candidates` best genomes (by recorded velocity) are all
    re-evaluated, and the fastest sound one (tolerances within MAX_TOLERANCE and
    MAX_HEADING_DEG) is taken: the velocity a run recorded on another backend or in a
    MuJoCo C batch need not be the one it walks here. If none is sound, it is an error
    and nothing is made. With 1, the best is taken, with a warning if it is not sound."""
    if candidates < 1:
        raise ConfigError(f"--candidates must be at least 1, got {candidates}")
    ranked = rank_candidates(read_candidates(folders))[:candidates]
    tried = [_evaluate_candidate(best, folders, provenance, log, options, backend) for best in ranked]
    if len(tried) == 1:
        (record,) = tried
        if not sound(record.regression):
            log(
                f"  warning: tolerance above {MAX_TOLERANCE:.0%} or {MAX_HEADING_DEG:g}°: this genome is too "
                "chaotic to be a reference (the regression test will fail); pick another (--candidates N)"
            )
        return record
    fit = [record for record in tried if sound(record.regression)]
    if not fit:
        raise ConfigError(
            f"none of the {len(ranked)} best genomes of {', '.join(str(f) for f in folders)} is sound as a "
            f"reference (world spread within {MAX_TOLERANCE:.0%} and {MAX_HEADING_DEG:g}°); try more --candidates"
        )
    chosen = max(fit, key=lambda r: r.cpu_velocity)  # max keeps the first of equals
    log(
        f"chosen: {chosen.source.run_folder} run {chosen.source.run}, cpu velocity "
        f"{chosen.cpu_velocity:.6f} m/s, the fastest of {len(fit)} sound of {len(tried)} candidates"
    )
    return chosen


def _evaluate_candidate(best: Candidate, folders, provenance, log, options, backend) -> ChampionRecord:
    from fgrn_warp.devices import cpu_model  # Warp, imported only when a champion is made

    config = best.config
    options = config.fgrn if options is None else options
    trial = config.trial.to_dict()
    section = on_backend(config.simulation, backend)
    simulation = resolved_simulation(section, trial, source=f"--backend {backend}: simulation")
    tilt, failed = config.sensors.tilt_input, tuple(config.failed_modules)
    sensors = None if config.sensors.legacy else config.sensors.to_dict()
    born = best.best.born
    session = run_session(best.folder, born)
    source = Source(
        run_folder=best.folder.name,
        run=best.run,
        experiment=config.name,
        seed=config.seed,
        born=born,
        generations_done=best.best.generations_done,
        velocity=best.velocity,
        device=session["device"],
        host=session["host"],
        git=session["git"],
        packages=session["packages"],
        backend=SimConfig.from_dict(dict(config.simulation), trial=config.trial).backend.resolved.value,
    )
    log(
        f"champion: {best.folder.name} run {best.run}, {best.velocity:.6f} m/s on {session['device']}; "
        f"re-evaluating on the CPU ({trial['duration_s']:g} s trial; FGRN rules: {options.describe()}; "
        f"backend {simulation['backend']})"
    )
    if config.robust.on:  # a champion is a reference of one trial; this folder's velocities are means
        log(
            f"  note: {best.folder.name} evolved for the mean of {config.robust.trials} perturbed trials (robust, "
            "docs/experiments.md); the champion is measured, as every champion, on one unperturbed trial"
        )
    evaluator = champion_evaluator(config.robot, simulation, trial, tilt, failed, options=options, sensors=sensors)
    genome = best.best.genome
    start = time.perf_counter()
    reference = measure(genome, config.robot, evaluator, 1)[0]
    log(f"  cpu velocity {reference.velocity:.6f} m/s (world 0 of 1, {time.perf_counter() - start:.1f} s)")
    start = time.perf_counter()
    spread: Regression = world_spread(reference, measure(genome, config.robot, evaluator, SPREAD_WORLDS))
    log(
        f"  world spread {spread.spread:.4%} and {spread.heading_spread_deg:.4f}° over {SPREAD_WORLDS} worlds "
        f"-> tolerance {spread.tolerance:.3%}, {spread.heading_tolerance_deg:.2f}° "
        f"({time.perf_counter() - start:.1f} s)"
    )
    return ChampionRecord(
        robot=config.robot,
        provenance=provenance or f"best of the runs of {', '.join(Path(f).name for f in folders)}",
        source=source,
        cpu_velocity=reference.velocity,
        cpu_displacement=reference.displacement,
        regression=dataclasses.replace(spread, host_cpu=cpu_model()),
        simulation=simulation,
        simulation_sha256=simulation_hash(simulation),
        trial=config.trial,
        tilt_input=tilt,
        failed_modules=failed,
        fgrn=options,
        packages=package_versions(),
        created=time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime()),
        genome=genome,
        sensors=sensors,
    )
