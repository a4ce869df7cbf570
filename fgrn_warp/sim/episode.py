"""The coupled episode (docs/atron.md §3–§6, docs/model.md §6): FGRN cells and Newton physics in
one loop, W worlds, one robot and one genome each.

Per trial (`fgrn_warp.sim.trial.run_trial`): settle 1 s with motors holding, then
`decisions` control decisions one control period apart. At each decision every cell of
every world runs one FGRN tick, its command goes to the servo, then the physics
substeps of the period run. All of it is device work: no host sync and no Python loop
over worlds or modules. With MuJoCo-Warp each stage of the trial is captured once per
batch as a graph and replayed.

`Episode` owns the coupling and nothing else; `EpisodeEvaluator` adapts it to the GA's
`Evaluator` interface (robot name, config dicts in, velocities out).

On a GPU an episode can run on its own CUDA stream (`stream=`; an `EpisodeEvaluator`
makes one per evaluator): `start` launches a whole trial there and returns at once,
`PendingTrial.result()` waits for that stream alone and reads the results. Several
robots' trials so queue at once on one card (`fgrn_warp.evaluation.start_evaluation`), each
computed exactly as it is alone.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import warp as wp

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluationResult, EvaluatorSpec
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.kernels import load_genomes, neighbour_inputs, put_genomes, tick
from fgrn_warp.fgrn.options import FgrnOptions
from fgrn_warp.fgrn.types import CellState, GenomeBatch
from fgrn_warp.fitness import VELOCITY, Trajectories, fitness_function, fitness_of
from fgrn_warp.robot.morphology import (
    CONNECTOR_INPUTS,
    Morphology,
    RobotSpec,
    Sensing,
    analyse,
    load_robot,
    module_inputs,
    neighbour_table,
)
from fgrn_warp.sim.backends import WORLDS, robot_worlds
from fgrn_warp.sim.config import SimConfig
from fgrn_warp.sim.physics import InvalidReason, RobotWorlds
from fgrn_warp.sim.sensors import TiltFrames, tilt_inputs
from fgrn_warp.sim.trial import Trial, TrialSteps, run_trial


@dataclass
class EpisodeResult:
    """One trial of W worlds, host arrays."""

    velocity: np.ndarray  # float64 (W,), 0 where invalid
    valid: np.ndarray  # bool (W,)
    reasons: list[str | None]  # None where valid
    commands: np.ndarray  # int32 (W, D, M): each module's command at each decision (0 if failed)
    outputs: np.ndarray  # float64 (W, D, M): the cells' outputs
    com: np.ndarray  # float32 (W, D + 1, 3): centre of mass at each decision and at the end
    hinge: np.ndarray  # float32 (W, D + 1, M): hinge angles at the same instants
    frames: Frames | None = None  # poses over time, when asked for (Episode.run(frame_every=…))
    inputs: np.ndarray | None = None  # float64 (W, D, M, n_inputs): what each cell sensed at each decision


# ---- kernels -----------------------------------------------------------------------------


@wp.kernel
def _issue_commands(
    cell_command: wp.array(dtype=wp.int32),
    cell_output: wp.array(dtype=wp.float64),
    cell_inputs: wp.array2d(dtype=wp.float64),
    failed: wp.array2d(dtype=wp.int32),
    com: wp.array(dtype=wp.vec3),
    hinge: wp.array2d(dtype=wp.float32),
    decision: wp.array(dtype=wp.int32),
    commands: wp.array2d(dtype=wp.int32),
    command_log: wp.array3d(dtype=wp.int32),
    output_log: wp.array3d(dtype=wp.float64),
    input_log: wp.array4d(dtype=wp.float64),
    com_log: wp.array2d(dtype=wp.vec3),
    hinge_log: wp.array3d(dtype=wp.float32),
):
    # Cell c = w * M + m drives module m of world w; a failed module's cell has no
    # influence (docs/atron.md §6), so its command is 0 and the servo holds it anyway.
    w, m = wp.tid()
    n_modules = commands.shape[1]
    c = w * n_modules + m
    d = decision[0]
    cmd = cell_command[c]
    if failed[w, m] != 0:
        cmd = 0
    commands[w, m] = cmd
    command_log[w, d, m] = cmd
    output_log[w, d, m] = cell_output[c]
    for k in range(cell_inputs.shape[1]):  # what the cell sensed for this tick (docs/model.md §6)
        input_log[w, d, m, k] = cell_inputs[c, k]
    hinge_log[w, d, m] = hinge[w, m]
    if m == 0:
        com_log[w, d] = com[w]


@wp.kernel
def _next_decision(decision: wp.array(dtype=wp.int32)):
    decision[0] = decision[0] + 1


@wp.kernel
def _record_end(
    com: wp.array(dtype=wp.vec3),
    hinge: wp.array2d(dtype=wp.float32),
    decision: wp.array(dtype=wp.int32),
    com_log: wp.array2d(dtype=wp.vec3),
    hinge_log: wp.array3d(dtype=wp.float32),
):
    w, m = wp.tid()
    d = decision[0]
    hinge_log[w, d, m] = hinge[w, m]
    if m == 0:
        com_log[w, d] = com[w]


@wp.kernel
def _velocity(
    com_log: wp.array2d(dtype=wp.vec3),
    invalid: wp.array(dtype=wp.int32),
    duration: float,
    velocity: wp.array(dtype=wp.float64),
):
    w = wp.tid()
    start = com_log[w, 0]
    end = com_log[w, com_log.shape[1] - 1]
    dx = wp.float64(end[0]) - wp.float64(start[0])
    dy = wp.float64(end[1]) - wp.float64(start[1])
    v = wp.sqrt(dx * dx + dy * dy) / wp.float64(duration)
    if invalid[w] != 0 or not wp.isfinite(v):
        v = wp.float64(0.0)
    velocity[w] = v


# ---- the episode -------------------------------------------------------------------------


class Episode:
    """W worlds of one robot, each evaluating one genome per trial.

    The physics (`RobotWorlds`) is built once; `run` takes a new set of genomes and a
    failure mask each time, so a GA generation costs no model rebuild."""

    def __init__(
        self,
        morph: Morphology,
        n_worlds: int,
        sim: SimConfig | None = None,
        trial: Trial | None = None,
        device=None,
        tilt_input: bool = False,
        options: FgrnOptions | None = None,
        stream=None,
        threads: int | None = None,
        sensing: Sensing | None = None,
        failure_at_s: float | None = None,
    ):
        self.morph = morph
        # What the cells sense (docs/model.md §6); `tilt_input` is the old switch.
        self.sensing = Sensing.of_tilt_input(tilt_input) if sensing is None else sensing
        self.options = FgrnOptions() if options is None else options  # the default rules of `run`
        self.stream = stream  # a wp.Stream of a CUDA device, or None: the device's current stream
        self.trial = trial or Trial()
        self.sim = sim or SimConfig()
        self.n_worlds = int(n_worlds)
        self.n_modules = morph.n_modules
        self.device = wp.get_device(device)
        self.worlds = robot_worlds(morph, self.n_worlds, self.sim, self.trial, device=self.device, threads=threads)
        self.steps: TrialSteps = self.worlds.steps
        # The failed modules fail `failure_at_s` into the trial (None: from the start), docs/atron.md §6.
        self.failure_at_s = None if failure_at_s is None else check_failure_time(failure_at_s, self.trial)
        if self.failure_at_s is not None:
            self.worlds.schedule_failure(self.steps.settle + round(self.failure_at_s / self.steps.dt))
        w, m, d = self.n_worlds, self.n_modules, self.trial.decisions
        inputs = np.tile(module_inputs(morph, self.sensing).astype(np.float64), (w, 1))
        self._tilt = None  # the tilt sensors measured before every tick (sensors.tilt: every_step)
        if self.sensing.every_step:
            assembled = self.worlds.body_q.numpy().reshape(w, self.worlds.bodies_per_world, 7)[0]
            self._tilt = TiltFrames.of(
                morph, self.worlds.layout, assembled, self.sensing, self.device, yaw_deg=self.sim.initial_yaw_deg
            )
        # Who each connector hears (sensors.neighbours), -1 where nothing is mated.
        self._neighbour = wp.array(neighbour_table(morph), dtype=wp.int32, device=self.device)
        with wp.ScopedDevice(self.device):
            self.inputs = wp.array(inputs, dtype=wp.float64)
            self.decision = wp.zeros(1, dtype=wp.int32)
            self.command_log = wp.zeros((w, d, m), dtype=wp.int32)
            self.output_log = wp.zeros((w, d, m), dtype=wp.float64)
            self.input_log = wp.zeros((w, d, m, self.sensing.inputs), dtype=wp.float64)
            self.com_log = wp.zeros((w, d + 1), dtype=wp.vec3)
            self.hinge_log = wp.zeros((w, d + 1, m), dtype=wp.float32)
            self.velocity = wp.zeros(w, dtype=wp.float64)
        self._cell_genome = np.repeat(np.arange(w), m)
        self._batch: GenomeBatch | None = None
        self._cells: CellState | None = None
        self._graphs: dict[str, object] = {}
        self._started = 0  # trials started; a PendingTrial reads only the latest
        self._loaded: tuple[GenomeBatch, CellState] | None = None  # the batch and cells of the trial

    def _on_stream(self):
        """The episode's own stream as the device's current one (graphs are captured
        and replayed there), or no change."""
        return contextlib.nullcontext() if self.stream is None else wp.ScopedStream(self.stream)

    def _tick(self, genomes: GenomeBatch, cells: CellState) -> None:
        """The cells' step of a decision: one FGRN tick (benchmarks/episode_hooks.py swaps it
        for a replay of logged commands to time the physics alone)."""
        tick(genomes, cells, self.inputs)

    def _decide(self, genomes: GenomeBatch, cells: CellState):
        """One decision: the sensors, FGRN tick of every cell, commands for the servo, log."""
        worlds = self.worlds
        if self._tilt is not None:
            tilt_inputs(self._tilt, worlds.body_q, self.n_worlds, CONNECTOR_INPUTS, self.inputs)
        if self.sensing.neighbours:  # the outputs of the last tick; a failed module sends nothing
            neighbour_inputs(cells, self._neighbour, worlds.failed, self.sensing.neighbour_column, self.inputs)
        self._tick(genomes, cells)
        wp.launch(
            _issue_commands,
            dim=(self.n_worlds, self.n_modules),
            inputs=[
                cells.command,
                cells.output,
                self.inputs,
                worlds.failed,
                worlds.com(),
                worlds.hinge_angles,
                self.decision,
            ],
            outputs=[worlds.commands, self.command_log, self.output_log, self.input_log, self.com_log, self.hinge_log],
            device=self.device,
        )
        wp.launch(_next_decision, dim=1, inputs=[self.decision], device=self.device)

    def _finish(self):
        """Log the end state and compute every world's velocity."""
        worlds = self.worlds
        wp.launch(
            _record_end,
            dim=(self.n_worlds, self.n_modules),
            inputs=[worlds.com(), worlds.hinge_angles, self.decision],
            outputs=[self.com_log, self.hinge_log],
            device=self.device,
        )
        wp.launch(
            _velocity,
            dim=self.n_worlds,
            inputs=[self.com_log, worlds.invalid, float(self.trial.duration_s)],
            outputs=[self.velocity],
            device=self.device,
        )

    @property
    def captures(self) -> bool:
        """Whether the trial's stages run as captured graphs: with MuJoCo-Warp, a CUDA
        graph on a GPU, Warp's CPU graph (its launches replayed in C++) on the CPU. The
        MuJoCo C backend steps in Python and is not captured."""
        return self.worlds.captures

    def _stage(self, name: str, fn) -> None:
        """Run one stage of the trial; where the backend captures, capture it once and
        replay the graph.

        The graphs hold the addresses of this episode's arrays, so `run` copies each
        new batch of genomes into the same arrays instead of allocating new ones."""
        if not self.captures:
            fn()
            return
        graph = self._graphs.get(name)
        if graph is None:
            with wp.ScopedCapture(device=self.device) as capture:
                fn()
            graph = self._graphs[name] = capture.graph
        wp.capture_launch(graph)

    def _load(self, genomes: list[Genome], options: list[FgrnOptions]) -> tuple[GenomeBatch, CellState]:
        """The genomes (each with its rules) in this episode's persistent batch (grown,
        and graphs dropped, only when a genome is longer than any before)."""
        longest = max(len(g) for g in genomes)
        if self._batch is None or longest > self._batch.max_genes:
            capacity = -(-longest // 8) * 8  # padding is inert; round up to reuse the shape
            self._batch = put_genomes(genomes, device=self.device, max_genes=capacity, options=options)
            self._cells = CellState.create(self._batch, self._cell_genome)
            self._graphs.clear()
        else:
            load_genomes(self._batch, genomes, options)  # in place: no device memory freed (see GenomeBatch.assign)
            self._cells.reset()
        return self._batch, self._cells

    def run(
        self,
        genomes: list[Genome],
        failed: np.ndarray | None = None,
        frame_every: int | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> EpisodeResult:
        """One trial: world w runs `genomes[w]` (fewer genomes than worlds: the rest idle
        on copies of the first, and are dropped from the result).

        `frame_every` (physics steps) also records every body's pose, the hinge angles
        and the centre of mass that often (host copies, for replays; no graphs).
        `options` are the FGRN rules: one for all genomes or one per genome (default:
        the episode's)."""
        if frame_every is None:
            return self.start(genomes, failed, options).result()
        recorder = _FrameRecorder(self.worlds, int(frame_every))
        if self.stream is not None:
            wp.synchronize_stream(self.stream)  # eager, on the device's current stream
        n = self._prepare(genomes, failed, options)
        self._started += 1  # a trial started before is overwritten by this one
        recorder.record(self.steps, self._decide_loaded, self._finish)
        return self._read(n, recorder.result(n))

    def start(
        self,
        genomes: list[Genome],
        failed: np.ndarray | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> PendingTrial:
        """Launch one trial (as `run`, without frames) and return before it is done; on
        a CUDA device the work queues on the episode's stream. A later `start` reuses
        the episode's arrays, so read each result before the next trial starts."""
        with self._on_stream():
            n = self._prepare(genomes, failed, options)
            run_trial(self.worlds, self.steps, self._decide_loaded, self._finish, stage=self._stage)
        self._started += 1
        return PendingTrial(self, n, self._started)

    def _prepare(self, genomes, failed, options) -> int:
        """Checks, then the genomes, rules and failure mask into the episode's arrays and
        the worlds back to the start; returns the number of genomes."""
        n = len(genomes)
        if not 1 <= n <= self.n_worlds:
            raise ConfigError(f"an episode of {self.n_worlds} worlds takes 1..{self.n_worlds} genomes, got {n}")
        if options is None or isinstance(options, FgrnOptions):
            options = [options or self.options] * n
        if len(options) != n:
            raise ConfigError(f"{n} genomes need as many FGRN options, got {len(options)}")
        padded = list(genomes) + [genomes[0]] * (self.n_worlds - n)
        padded_options = list(options) + [options[0]] * (self.n_worlds - n)
        mask = np.zeros((self.n_worlds, self.n_modules), np.int32)
        if failed is not None:
            mask[:n] = np.broadcast_to(np.asarray(failed, dtype=bool), (n, self.n_modules))
        self._loaded = self._load(padded, padded_options)
        if self.failure_at_s is None:
            self.worlds.set_failed(mask)
        else:  # they fail in the middle of the trial (the worlds' timed failure)
            self.worlds.set_failed(np.zeros_like(mask))
            self.worlds.set_failing(mask)
        self.worlds.reset()
        self.decision.zero_()
        return n

    def _decide_loaded(self) -> None:
        self._decide(*self._loaded)

    def _read(self, n: int, frames: Frames | None = None) -> EpisodeResult:
        """The host copy of the last trial's first `n` worlds."""
        invalid = self.worlds.invalid.numpy()[:n]
        return EpisodeResult(
            velocity=self.velocity.numpy()[:n].copy(),
            valid=invalid == 0,
            reasons=[None if code == 0 else InvalidReason(int(code)).description for code in invalid],
            commands=self.command_log.numpy()[:n].copy(),
            outputs=self.output_log.numpy()[:n].copy(),
            com=self.com_log.numpy()[:n].copy(),
            hinge=self.hinge_log.numpy()[:n].copy(),
            frames=frames,
            inputs=self.input_log.numpy()[:n].copy(),
        )


class PendingTrial:
    """A trial `Episode.start` launched; `result()` waits for it and reads it (once the
    episode has started another trial, this one's arrays are gone: an error)."""

    def __init__(self, episode: Episode, n: int, number: int):
        self.episode, self.n, self.number = episode, n, number

    def result(self) -> EpisodeResult:
        episode = self.episode
        if episode._started != self.number:
            raise RuntimeError("this trial's results were overwritten by a later trial of the same episode")
        if episode.stream is not None:
            wp.synchronize_stream(episode.stream)
        return episode._read(self.n)


@dataclass
class Frames:
    """Poses recorded every `every` physics steps from the start of settling."""

    dt: float  # s between frames
    settle_frames: int  # frames of the settling phase (the trial starts after them)
    body_q: np.ndarray  # float32 (W, F, B, 7): position and quaternion (x, y, z, w) of every body
    hinge: np.ndarray  # float32 (W, F, M)
    com: np.ndarray  # float32 (W, F, 3)


class _FrameRecorder:
    """Steps one trial eagerly, `every` physics steps at a time (afresh in each phase),
    copying poses to the host after each piece."""

    def __init__(self, worlds: RobotWorlds, every: int):
        if every < 1:
            raise ConfigError(f"frame_every must be at least 1 physics step, got {every}")
        self.worlds, self.every = worlds, every
        self.body_q, self.hinge, self.com = [], [], []
        self.settle_frames = 0

    def _grab(self):
        worlds = self.worlds
        # .numpy() of a CPU array is a view of the live state: copy each frame.
        self.body_q.append(worlds.body_q.numpy().reshape(worlds.n_worlds, worlds.bodies_per_world, 7).copy())
        self.hinge.append(worlds.hinge_angles.numpy().copy())
        self.com.append(worlds.com().numpy().copy())

    def _run_steps(self, n: int):
        while n > 0:
            k = min(self.every, n)
            self.worlds.run_steps(k)
            n -= k
            self._grab()

    def _on_period(self, d: int):
        if d == 0:
            self.settle_frames = len(self.body_q)

    def record(self, steps: TrialSteps, decide, finish):
        """The trial (`run_trial`) with frames: the start, then every piece of steps."""
        self._grab()
        run_trial(self.worlds, steps, decide, finish, on_period=self._on_period, run_steps=self._run_steps)

    def result(self, n: int) -> Frames:
        return Frames(
            dt=self.every * self.worlds.dt,
            settle_frames=self.settle_frames,
            body_q=np.stack(self.body_q, axis=1)[:n],
            hinge=np.stack(self.hinge, axis=1)[:n],
            com=np.stack(self.com, axis=1)[:n],
        )


def failure_mask(morph: Morphology, failed_modules, source: str = "failed modules") -> np.ndarray:
    """Bool (M,) mask of the named modules; an unknown name is an error listing the robot's."""
    mask = np.zeros(morph.n_modules, bool)
    for name in failed_modules or ():
        if name not in morph.module_names:
            raise ConfigError(
                f"{source}: robot {morph.spec.name!r} has no module {name!r}; its modules are "
                f"{', '.join(morph.module_names)}"
            )
        if mask[morph.module_names.index(name)]:
            raise ConfigError(f"{source}: module {name!r} is named twice")
        mask[morph.module_names.index(name)] = True
    return mask


def check_failure_time(at_s: float, trial: Trial, source: str = "failure") -> float:
    """A failure time in seconds after the first decision: inside the trial, [0, duration)."""
    if isinstance(at_s, bool) or not isinstance(at_s, (int, float)) or not 0 <= at_s < trial.duration_s:
        raise ConfigError(
            f"{source}: field 'failure.at_s' must be a time inside the trial, 0 ≤ at_s < {trial.duration_s:g} s "
            f"(trial.duration_s), got {at_s!r}"
        )
    return float(at_s)


def sim_config(sim: dict | None, trial: Trial, source: str = "simulation") -> SimConfig:
    """The simulation section of a config read against its trial: the timing it may
    state under its old names must agree with the trial's (`SimConfig.from_dict`)."""
    return SimConfig.from_dict(sim, source=source, trial=trial)


class EpisodeEvaluator:
    """The `Evaluator` (fgrn_warp.evaluation) backed by `Episode`.

    Episodes are built lazily per batch size and kept (a GA uses two sizes: the
    initial population and the children of a generation)."""

    def __init__(
        self,
        robot: str,
        sim: dict | None = None,
        trial: dict | None = None,
        device: str | None = None,
        tilt_input: bool = False,
        failed_modules=(),
        options: FgrnOptions | None = None,
        threads: int | None = None,
        sensors: dict | Sensing | None = None,
        failure_at_s: float | None = None,
        fitness: str = VELOCITY,
    ):
        """`sensors`: the `sensors` section (docs/model.md §6), a mapping or a `Sensing`;
        None: the old switch `tilt_input`. `failure_at_s`: the failed modules (the
        default mask and any given to `evaluate`) fail that many seconds after the first
        decision instead of from the start (docs/atron.md §6)."""
        from fgrn_warp.devices import device_description, init_warp

        self.options = FgrnOptions() if options is None else options
        fitness_function(fitness, "EpisodeEvaluator")  # an unknown fitness stops before anything is built
        self.fitness = fitness
        self.morph = analyse(robot if isinstance(robot, RobotSpec) else load_robot(robot))
        self.trial = Trial.from_dict(trial)
        self.sim = sim_config(sim, self.trial)
        if not isinstance(sensors, Sensing):
            sensors = Sensing.from_dict(sensors, tilt_input=tilt_input)
        sensors.check(self.morph)
        self.sensing = sensors
        self.tilt_input = sensors.tilt_input
        self.failed = failure_mask(self.morph, failed_modules)
        self.failure_at_s = None if failure_at_s is None else check_failure_time(failure_at_s, self.trial)
        self.device = init_warp(device)
        self.sim.backend.check_device(self.device)
        self.threads = threads  # of a threaded backend (None: this machine's cores)
        self.device_name = device_description(self.device)
        # Its own CUDA stream, so that evaluators of other robots can overlap with it (`start`).
        cuda = wp.get_device(self.device)
        self.stream = wp.Stream(cuda) if cuda.is_cuda else None
        self._episodes: dict[int, Episode] = {}

    def fitness_of(self, result: EpisodeResult) -> np.ndarray:
        """The experiment's fitness of each trial of `result` (`velocity` as the episode measured it)."""
        trajectories = Trajectories(
            result.velocity, result.valid, result.com, result.hinge, result.commands, self.trial.duration_s
        )
        return fitness_of(self.fitness, trajectories)

    @property
    def backend(self) -> str:
        """The engine this evaluator runs, as a config names it (`auto` resolved for its device)."""
        return self.sim.backend.on(self.device).value

    @property
    def threaded(self) -> bool:
        """Whether the backend steps on native threads of its own (`threads`)."""
        return bool(getattr(WORLDS[self.sim.backend.on(self.device)], "threaded", False))

    @property
    def backend_name(self) -> str:
        """The physics engine in words, for logs: MuJoCo-Warp, MuJoCo C or MuJoCo C batch."""
        return self.sim.backend.on(self.device).label

    def episode(self, n_worlds: int) -> Episode:
        if n_worlds not in self._episodes:
            self._episodes[n_worlds] = Episode(
                self.morph,
                n_worlds,
                self.sim,
                self.trial,
                self.device,
                options=self.options,
                stream=self.stream,
                threads=self.threads,
                sensing=self.sensing,
                failure_at_s=self.failure_at_s,
            )
        return self._episodes[n_worlds]

    def run(
        self,
        genomes: list[Genome],
        failed: np.ndarray | None = None,
        frame_every: int | None = None,
        options: FgrnOptions | list[FgrnOptions] | None = None,
    ) -> EpisodeResult:
        """The whole record of one batch; `failed` (M,) or (N, M) overrides the default
        mask; `frame_every` records poses and `options` sets the FGRN rules, one for all
        or one per genome (see `Episode.run`)."""
        mask = self.failed if failed is None else failed
        return self.episode(len(genomes)).run(genomes, mask, frame_every=frame_every, options=options)

    @classmethod
    def from_spec(cls, spec: EvaluatorSpec) -> EpisodeEvaluator:
        return cls(
            spec.robot,
            sim=dict(spec.sim),
            trial=dict(spec.trial),
            device=spec.device,
            tilt_input=spec.tilt_input,
            failed_modules=list(spec.failed_modules),
            options=None if spec.options is None else FgrnOptions(**spec.options),
            threads=spec.threads,
            sensors=None if spec.sensors is None else dict(spec.sensors),
            failure_at_s=spec.failure_at_s,
            fitness=spec.fitness,
        )

    def evaluate(self, genomes: list[Genome], failed=None, options=None) -> EvaluationResult:
        """The `Evaluator` protocol (fgrn_warp.evaluation)."""
        return self.start(genomes, failed, options).result()

    def start(self, genomes: list[Genome], failed=None, options=None) -> _PendingEvaluation:
        """`evaluate`, launched on this evaluator's stream and read later
        (`fgrn_warp.evaluation.start_evaluation`)."""
        mask = self.failed if failed is None else failed
        return _PendingEvaluation(self.episode(len(genomes)).start(genomes, mask, options), self)


class _PendingEvaluation:
    def __init__(self, trial: PendingTrial, evaluator: EpisodeEvaluator):
        self.trial, self.evaluator = trial, evaluator

    def result(self) -> EvaluationResult:
        result = self.trial.result()
        return EvaluationResult(self.evaluator.fitness_of(result), result.valid, result.reasons)
