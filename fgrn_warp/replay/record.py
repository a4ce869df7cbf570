"""One recorded replay: a genome's trial on its robot with every body's pose over time.

`replay_source` turns what the user named (a run folder or a genome file) into the
genome and the settings of its evaluation; `record` runs that one trial once with pose
frames, and every picture, animation and USD file is drawn from the `Replay` it
returns, so all of them show the same trial.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fgrn_warp.config import packaged_sensors
from fgrn_warp.engines import engine_words, on_backend, record_simulation
from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluatorSpec
from fgrn_warp.evaluators import make_evaluator
from fgrn_warp.evo.run_folder import BestOfRun, best_path, best_paths, read_bests, read_config
from fgrn_warp.fgrn.genome import Genome, load_genome
from fgrn_warp.fgrn.options import FgrnOptions, options_of_record
from fgrn_warp.files import asset_names, packaged_file
from fgrn_warp.sim.trial import lasting_section

# Connector 0 of a north hemisphere in its own frame (docs/atron.md §1); the
# south hemisphere's shape frame is flipped, so the same point is its connector 4.
CONNECTOR_0 = np.array([0.0283, 0.0283, -0.04])
MAX_FRAMES = 200  # animation frames at most (GIFs stay small)
FPS = 10  # animation frames per second of playback


@dataclass
class ReplaySource:
    """A genome and the settings it was (or is to be) evaluated under."""

    genome: Genome
    robot: str
    label: str  # where the genome came from, for titles and messages
    trial: dict  # fgrn_warp.sim.trial.Trial fields
    sim: dict = field(default_factory=dict)  # the simulation section of a config
    tilt_input: bool = False
    failed_modules: tuple[str, ...] = ()
    recorded_velocity: float | None = None  # the velocity the run folder recorded, if any
    options: FgrnOptions = field(default_factory=FgrnOptions)  # the FGRN rules the cells run under
    sensors: dict | None = None  # the `sensors` section (docs/model.md §6); None: `tilt_input` says it
    failure_at_s: float | None = None  # the failed modules fail then, s after the first decision (None: from the start)
    backend: str | None = None  # the engine asked for (`--backend`); None: `sim`'s, as recorded
    recorded_sim: bool = True  # whether `sim` is what the run folder or file records (else the default engine's)


def run_folder_best(folder: Path, run: int | None = None) -> BestOfRun:
    """run-NN/best.json of `run`, or of the run with the best recorded velocity."""
    if run is not None:
        path = best_path(folder, run)
        if not path.is_file():
            raise ConfigError(
                f"{folder}: run {run} has no best.json ({path} is missing); runs with one: "
                f"{', '.join(str(n) for n, _ in best_paths(folder)) or 'none'}"
            )
        return BestOfRun.read(path)
    bests = read_bests(folder)
    if not bests:
        raise ConfigError(f"{folder}: no run-NN/best.json yet (the run folder has not finished generation 0)")
    return max((best for _, best in bests), key=lambda best: best.velocity)


def replay_source(
    path: str | Path,
    robot: str | None = None,
    run: int | None = None,
    seconds: float | None = None,
    failed: list[str] | None = None,
    tilt: bool | None = None,
    options: Callable[[FgrnOptions], FgrnOptions] | None = None,
    failure_at_s: float | None = None,
    backend: str | None = None,
) -> ReplaySource:
    """The genome and settings named by `path`: a run folder (its best run's best.json,
    or run `run`'s, under the folder's config), a champion file or a packaged champion's
    name (its robot, simulation,
    trial and FGRN rules) or a genome file (then `robot` is needed; the project's rules).

    `seconds`, `failed`, `failure_at_s`, `tilt` and `backend` (an engine, fgrn_warp.engines)
    override what the folder or file says; `options` maps the recorded FGRN rules to the ones
    to run (the command line's `--set fgrn.…`)."""
    options = options or (lambda recorded: recorded)
    path = Path(path)
    if path.is_dir():
        config = read_config(path)
        if robot is not None and Path(robot).stem != Path(config.robot).stem:
            raise ConfigError(
                f"--robot {robot}: the run folder {path} evolved robot {config.robot!r}; "
                "leave --robot out for a run folder"
            )
        best = run_folder_best(path, run)
        return ReplaySource(
            genome=best.genome,
            robot=config.robot,
            label=f"{path.name} run {best.run}",
            trial=(
                config.trial.to_dict()
                if seconds is None
                else lasting_section(seconds, config.trial.control_period_s, config.trial.settle_s)
            ),
            sim=on_backend(config.simulation, backend),
            backend=backend,
            tilt_input=config.sensors.tilt_input if tilt is None else tilt,
            sensors=config.sensors.to_dict() if tilt is None else None,
            failed_modules=tuple(config.failed_modules if failed is None else failed),
            failure_at_s=config.failure.at_s if failure_at_s is None else failure_at_s,
            recorded_velocity=None
            if seconds is not None
            or failed is not None
            or failure_at_s is not None
            or backend is not None
            or options(config.fgrn) != config.fgrn
            else best.velocity,
            options=options(config.fgrn),
        )
    if not path.exists():
        packaged = packaged_file("champions", str(path))
        if packaged is None:
            raise ConfigError(
                f"{path}: no such genome file or run folder, and no packaged champion of that name; packaged "
                f"champions: {', '.join(asset_names('champions')) or 'none'} (or give a path to a genome file)"
            )
        path = packaged
    if run is not None:
        raise ConfigError(f"--run {run}: {path} is a genome file, not a run folder")
    genome = load_genome(path)
    meta = _metadata(path)
    # A champion file (fgrn-champion/1) names its robot, simulation and trial: replayed as recorded.
    champion = meta.get("format") == "fgrn-champion/1" and (robot is None or Path(robot).stem == meta.get("robot"))
    # A champion's or a best.json's simulation, on its own robot (fgrn_warp.engines).
    own_robot = robot is None or Path(robot).stem == Path(str(meta.get("robot"))).stem
    recorded_sim = record_simulation(meta, path) if own_robot else None
    if robot is None:
        robot = meta.get("robot") if isinstance(meta.get("robot"), str) else None
    if robot is None:
        raise ConfigError(
            f"{path}: a genome file needs --robot ROBOT (a packaged robot or the path of a robot .yaml file)"
        )
    sensors = None
    if tilt is None:
        sensors = meta.get("sensors") if isinstance(meta.get("sensors"), dict) else None
        if "tilt_input" not in meta:
            sensors = packaged_sensors(robot).to_dict()
        tilt = bool(meta["tilt_input"]) if "tilt_input" in meta else packaged_sensors(robot).tilt_input
    if failed is None and champion:
        failed = list(meta.get("failed_modules") or ())
    same = (
        champion
        and seconds is None
        and tilt == bool(meta.get("tilt_input", tilt))
        and list(failed or ()) == list(meta.get("failed_modules") or ())
        and failure_at_s is None
        and backend is None
    )
    trial = meta.get("trial") if champion and seconds is None and isinstance(meta.get("trial"), dict) else None
    # a champion or best-of-run file carries the rules it evolved under (none: the first rules)
    recorded = options_of_record(meta.get("fgrn"), str(path)) if meta else FgrnOptions()
    same = same and options(recorded) == recorded
    return ReplaySource(
        genome=genome,
        robot=robot,
        label=path.name,
        trial=trial or lasting_section(50.0 if seconds is None else seconds),
        sim=on_backend(recorded_sim, backend),
        backend=backend,
        recorded_sim=recorded_sim is not None,
        tilt_input=tilt,
        sensors=sensors,
        failed_modules=tuple(failed or ()),
        failure_at_s=meta.get("failure_at_s") if failure_at_s is None else failure_at_s,
        recorded_velocity=meta.get("cpu_velocity") if same else None,
        options=options(recorded),
    )


def _metadata(path: Path) -> dict:
    """The metadata beside the genome of a best.json / champion file ({} otherwise)."""
    try:
        data = json.loads(path.read_text()) if path.suffix == ".json" else None
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) and "genome" in data else {}


# ---- the recording -----------------------------------------------------------------------


@dataclass
class Hemispheres:
    """Where each hemisphere of one robot sits on its body, for drawing.

    A hemisphere is drawn as a ball of `radius` around `local` (its dome's centroid
    region, 3R/8 from the flat face), which keeps north and south apart on screen; a
    dot at its first connector (`marker`) shows it turning about the hinge axis."""

    body: np.ndarray  # int (H,), body index within the world
    local: np.ndarray  # float (H, 3), point in the body frame
    marker: np.ndarray  # float (H, 3), the hemisphere's first connector in the body frame
    module: np.ndarray  # int (H,), module index
    north: np.ndarray  # bool (H,)
    radius: float


@dataclass
class Replay:
    """One recorded trial of one genome (world 0 of the episode, host arrays)."""

    source: ReplaySource
    morph: object  # fgrn_warp.robot.morphology.Morphology
    trial: object  # fgrn_warp.sim.trial.Trial
    failed: np.ndarray  # bool (M,)
    inputs: np.ndarray  # float (M, n_inputs): each module's FGRN inputs at assembly (docs/model.md §6)
    tick_inputs: np.ndarray  # float (D, M, n_inputs): what each cell sensed at each decision (sensors included)
    input_names: list[str]  # one per input: const, conn0..7, tilt_x…, heard0…
    velocity: float
    valid: bool
    reason: str | None
    commands: np.ndarray  # int (D, M)
    outputs: np.ndarray  # float (D, M)
    com: np.ndarray  # (D + 1, 3) at each decision and at the end
    hinge: np.ndarray  # (D + 1, M)
    frame_dt: float  # s between animation frames
    settle_frames: int  # frames of the settling phase; the last of them is the first decision's
    body_q: np.ndarray  # (F, B, 7): position, quaternion xyzw
    frame_hinge: np.ndarray  # (F, M)
    frame_com: np.ndarray  # (F, 3)
    hemispheres: Hemispheres
    model: object = None  # the Newton model (for USD and the GL viewer)
    device: str = "cpu"
    engine: str = ""  # the engine it ran on, and why that one (fgrn_warp.engines.engine_words)

    @property
    def module_names(self) -> list[str]:
        return list(self.morph.module_names)

    @property
    def frame_times(self) -> np.ndarray:
        """Seconds since the first decision (negative while settling)."""
        return (np.arange(len(self.body_q)) - (self.settle_frames - 1)) * self.frame_dt


def frame_every(total_s: float, dt: float, max_frames: int = MAX_FRAMES, fps: float = FPS, phases=()) -> int:
    """Physics steps between frames: real time at `fps` when it fits in `max_frames`,
    else sped up so the whole trial does. Where possible a divisor of every phase's
    length (`phases`: settle, period and last-period steps), so frames stay evenly spaced
    (the recorder starts counting afresh in each phase)."""
    frame_s = max(1.0 / fps, total_s / (max_frames - 1))
    need = max(1, math.ceil(frame_s / dt - 1e-9))
    common = math.gcd(*[int(p) for p in phases]) if phases else 0
    fitting = [k for k in range(need, common + 1) if common % k == 0]
    return fitting[0] if fitting else need


def record(
    source: ReplaySource, device: str | None = "cpu", max_frames: int = MAX_FRAMES, fps: float = FPS, evaluator=None
) -> Replay:
    """Run the source's trial once with pose frames (at most `max_frames`).

    Bad settings (robot, trial, failed module names) raise ConfigError before any
    simulation; `evaluator` reuses an EpisodeEvaluator built for the same settings."""
    import warnings

    from fgrn_warp.robot.morphology import module_inputs

    warnings.filterwarnings("ignore", module="newton")  # solver set-up notes, not errors
    if evaluator is None:
        evaluator = make_evaluator(
            EvaluatorSpec(
                source.robot,
                sim=dict(source.sim),
                trial=dict(source.trial),
                device=device,
                tilt_input=source.tilt_input,
                failed_modules=tuple(source.failed_modules),
                options=source.options.to_dict(),
                sensors=None if source.sensors is None else dict(source.sensors),
                failure_at_s=source.failure_at_s,
            ),
            workers=1,
        )
    morph, trial = evaluator.morph, evaluator.trial
    steps = trial.steps(evaluator.sim.substeps)
    total_s = trial.settle_s + trial.duration_s
    every = frame_every(total_s, steps.dt, max_frames, fps, (steps.settle, steps.period, steps.last))
    result = evaluator.run([source.genome], frame_every=every, options=source.options)
    frames = result.frames
    keep = _thin(len(frames.body_q[0]), max_frames)
    settle_frames = int(np.searchsorted(keep, frames.settle_frames - 1)) + 1
    worlds = evaluator.episode(1).worlds
    return Replay(
        source=source,
        morph=morph,
        trial=trial,
        failed=np.asarray(evaluator.failed, bool).copy(),
        inputs=module_inputs(morph, evaluator.sensing).astype(np.float64),
        tick_inputs=result.inputs[0],
        input_names=evaluator.sensing.input_names(),
        velocity=float(result.velocity[0]),
        valid=bool(result.valid[0]),
        reason=result.reasons[0],
        commands=result.commands[0],
        outputs=result.outputs[0],
        com=result.com[0],
        hinge=result.hinge[0],
        frame_dt=frames.dt * (keep[1] - keep[0] if len(keep) > 1 else 1),
        settle_frames=settle_frames,
        body_q=frames.body_q[0][keep],
        frame_hinge=frames.hinge[0][keep],
        frame_com=frames.com[0][keep],
        hemispheres=hemispheres(worlds.model, morph),
        model=worlds.model,
        device=evaluator.device_name,
        engine=engine_words(
            evaluator.backend, evaluator.backend_name, source.backend, source.sim if source.recorded_sim else None
        ),
    )


def _thin(n: int, max_frames: int) -> np.ndarray:
    """Every k-th frame index, k the smallest stride that keeps at most `max_frames`."""
    stride = max(1, math.ceil(n / max_frames))
    return np.arange(0, n, stride)


def hemispheres(model, morph) -> Hemispheres:
    """The hemisphere shapes of world 0 of a Newton model of `morph` (labelled
    `<module>_N` / `<module>_S` by fgrn_warp.robot.newton_model)."""
    labels = list(model.shape_label)
    bodies = model.shape_body.numpy()
    xforms = model.shape_transform.numpy()
    scales = model.shape_scale.numpy()
    names = {name: i for i, name in enumerate(morph.module_names)}
    radius = float(morph.spec.radius)
    body, local, marker, module, north = [], [], [], [], []
    seen = set()
    for s, label in enumerate(labels):
        name, _, side = str(label).rsplit("/", 1)[-1].rpartition("_")
        if bodies[s] < 0 or side not in ("N", "S") or name not in names or (name, side) in seen:
            continue  # the ground, or a copy in another world
        seen.add((name, side))
        pos, quat = xforms[s, :3], xforms[s, 3:7]
        dome = quat_rotate(quat, np.array([0.0, 0.0, -3.0 * radius / 8.0 * float(scales[s][2])]))
        body.append(int(bodies[s]))
        local.append(pos + dome)
        marker.append(pos + quat_rotate(quat, CONNECTOR_0 * float(scales[s][2])))
        module.append(names[name])
        north.append(side == "N")
    return Hemispheres(np.array(body), np.array(local), np.array(marker), np.array(module), np.array(north), radius)


def quat_rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors `v` (..., 3) by unit quaternions (x, y, z, w) (broadcast)."""
    q = np.asarray(q_xyzw, np.float64)
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def hemisphere_positions(replay: Replay, markers: bool = False) -> np.ndarray:
    """(F, H, 3) world position of every hemisphere's drawing point (or of its connector
    marker) in every frame."""
    h = replay.hemispheres
    q = replay.body_q[:, h.body]  # (F, H, 7)
    return q[..., :3] + quat_rotate(q[..., 3:7], (h.marker if markers else h.local)[None])


# ---- output files -----------------------------------------------------------------------


def check_output(path: str | Path | None, option: str, suffixes: tuple[str, ...]) -> Path | None:
    """`path` as an output file: its folder exists and is writable, the name ends in one
    of `suffixes`; raises ConfigError naming the option otherwise (before anything runs)."""
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise ConfigError(f"{option} {path}: the file name must end in {' or '.join(suffixes)}")
    folder = path.parent
    if not folder.is_dir():
        raise ConfigError(f"{option} {path}: folder {folder} does not exist; create it first")
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a folder; give a file name")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: folder {folder} is not writable")
    return path


def temporary_beside(path: Path) -> Path:
    """A temporary name in the same folder (written, then moved into place whole)."""
    return path.with_name(f".{path.stem}.tmp{path.suffix}")
