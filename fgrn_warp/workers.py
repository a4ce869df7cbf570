"""Evaluation spread over worker processes (`--workers N`) or a Ray cluster
(`--workers ray`, `ray://HOST:PORT`; the optional extra `fgrn_warp[ray]`).

A batch is cut into contiguous slices, one per worker; each worker holds its own
episode evaluator (built once from an `EvaluatorSpec`, kept for the process's life)
and evaluates its slice; the slices' results are joined in order. With the default
backend every robot is its own world, so a genome's result does not depend on the
slice it lands in: a run gives the same numbers with any number of workers, bit for
bit on the CPU (tests/test_workers.py). The process pool is the standard library's
`concurrent.futures.ProcessPoolExecutor` with the `spawn` start method.

On a GPU (`--device cuda --workers N|gpus`, `fgrn_warp.evaluators.make_evaluator`) the
workers are pinned to cards: worker i is one process on card i mod the visible cards
(`fgrn_warp.devices.card_of_worker`), with its own Warp context, shared by every
evaluator of the command (`card_pool`). A `CardEvaluator` deals its batch out in whole
runs (`deal`), each evaluator starting at another worker so that the runs of several
experiments spread over every card; a worker is sent all its slices of a generation at
once and starts them side by side on its evaluators' CUDA streams (`evaluate_slices`).
With Ray (`--workers ray --device cuda`) each card is a Ray actor that asks for
`num_gpus=1` and runs on the card Ray gives it (`RayCards`).

A worker that dies or raises ends the batch with a `WorkerError`; nothing of that
generation has been written, so the run folder resumes from its last checkpoint.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from multiprocessing import get_context

import numpy as np

from fgrn_warp.errors import ConfigError, WorkerError
from fgrn_warp.evaluation import EvaluationResult, EvaluatorSpec
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions


def slices(n: int, parts: int) -> list[tuple[int, int]]:
    """`parts` contiguous, nearly equal [start, stop) slices of range(n) (no empty one)."""
    bounds = np.linspace(0, n, min(parts, n) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


# ---- the worker side ---------------------------------------------------------------------

_EVALUATORS: dict[str, object] = {}  # per worker process: spec key -> its evaluator


def _evaluator(spec: EvaluatorSpec):
    """This worker process's evaluator of `spec`, built at its first slice and kept."""
    evaluator = _EVALUATORS.get(spec.key())
    if evaluator is None:
        from fgrn_warp.devices import init_warp

        init_warp(spec.device)
        from fgrn_warp.sim.robust import evaluator_of_spec

        evaluator = _EVALUATORS[spec.key()] = evaluator_of_spec(spec)
    return evaluator


def _arrays(result) -> tuple:
    return result.velocity, result.valid, list(result.reasons), result.commands, result.com


def evaluate_slice(spec: EvaluatorSpec, genomes: list[dict], failed, options: list[dict] | None):
    """Run in a worker: one slice of a batch. Returns plain arrays (velocity, valid,
    reasons, commands, com) so that nothing but data crosses the process boundary."""
    rules = None if options is None else [FgrnOptions(**o) for o in options]
    return _arrays(_evaluator(spec).run([Genome.from_dict(g) for g in genomes], failed, options=rules))


def evaluate_slices(items: list[tuple]) -> list[tuple]:
    """Run in a GPU worker: several slices `(spec, genomes, failed, options)`, of one or
    several evaluators' batches, every one started (each evaluator's trial on its own
    CUDA stream) before any is read, as robots side by side in one process. Returns each
    slice's arrays as `evaluate_slice` does, in order; the same numbers as one by one."""
    results: list[tuple | None] = [None] * len(items)
    in_flight: dict[tuple[str, int], tuple[int, object]] = {}  # (spec, worlds) -> its trial
    for i, (spec, genomes, failed, options) in enumerate(items):
        evaluator = _evaluator(spec)
        batch = [Genome.from_dict(g) for g in genomes]
        rules = None if options is None else [FgrnOptions(**o) for o in options]
        key = (spec.key(), len(batch))
        if key in in_flight:  # the same episode: its trial must be read before the next starts
            j, trial = in_flight.pop(key)
            results[j] = _arrays(trial.result())
        mask = evaluator.failed if failed is None else failed
        in_flight[key] = (i, evaluator.episode(len(batch)).start(batch, mask, rules))
    for j, trial in in_flight.values():
        results[j] = _arrays(trial.result())
    return results


# ---- the caller's side -------------------------------------------------------------------


@dataclass
class SliceResult:
    """The joined results of a batch (the fields ablation and the GA read)."""

    velocity: np.ndarray
    valid: np.ndarray
    reasons: list[str | None]
    commands: np.ndarray
    com: np.ndarray


class PoolEvaluator:
    """The episode evaluator's interface (`evaluate`, `run`), each batch split over
    `workers` processes of the standard library's process pool (spawn)."""

    def __init__(
        self, spec: EvaluatorSpec, workers: int, device_name: str = "cpu", backend_name: str | None = None, local=None
    ):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.spec, self.workers = spec, int(workers)
        self.local = local  # an evaluator of the same spec in this process (morph, trial, …; media)
        self.device_name = f"{device_name}, {self.workers} worker processes"
        self.backend_name = backend_name
        self.note: str | None = None  # where fewer processes run than were asked for (the session records it)
        self._executor: ProcessPoolExecutor | None = None

    def __getattr__(self, name):
        # Read-only settings (morph, trial, sim, options, failed, tilt_input) of the local twin.
        local = self.__dict__.get("local")
        if local is None or name.startswith("_"):
            raise AttributeError(name)
        return getattr(local, name)

    def _pool(self) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"))
        return self._executor

    def submit(self, genomes, failed, options):
        return self._pool().submit(evaluate_slice, self.spec, genomes, failed, options)

    def run(self, genomes: list[Genome], failed=None, options=None) -> SliceResult:
        return self.start_run(genomes, failed, options).result()

    def start_run(self, genomes: list[Genome], failed=None, options=None, joined: bool = True) -> _PendingSlices:
        """Send the batch's slices to the workers; `.result()` joins them in order (a
        SliceResult, or with `joined=False` an EvaluationResult)."""
        n = len(genomes)
        if options is not None and not isinstance(options, FgrnOptions) and len(options) != n:
            raise ValueError(f"{n} genomes need as many FGRN options, got {len(options)}")
        dicts = [g.to_dict() for g in genomes]
        mask = None if failed is None else np.asarray(failed)
        futures = []
        for start, stop in slices(n, self.workers):
            part = None
            if mask is not None:
                part = mask[start:stop] if mask.ndim == 2 else mask
            rules = None
            if options is not None:
                rules = [
                    (options if isinstance(options, FgrnOptions) else options[i]).to_dict() for i in range(start, stop)
                ]
            futures.append(self.submit(dicts[start:stop], part, rules))
        return _PendingSlices(self, futures, joined)

    def evaluate(self, genomes: list[Genome], failed=None, options=None) -> EvaluationResult:
        return self.start(genomes, failed, options).result()

    def start(self, genomes: list[Genome], failed=None, options=None) -> _PendingSlices:
        """`evaluate` whose slices run while the caller goes on
        (`fgrn_warp.evaluation.start_evaluation`); `.result()` is an EvaluationResult."""
        return self.start_run(genomes, failed, options, joined=False)

    def close(self) -> None:
        """Stop the workers now: queued slices are cancelled and a slice still running is
        not waited for (an interrupted run exits at once; its last checkpoint is whole)."""
        if self._executor is not None:
            executor, self._executor = self._executor, None
            _stop(executor)

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def _stop(executor: ProcessPoolExecutor) -> None:
    """Shut `executor` down without waiting for a running slice, its processes ended."""
    workers = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in workers:  # the pool's own shutdown would wait for a running slice
        if process.is_alive():
            process.terminate()
    # The pool's thread sees its workers die and reaps them; wait for it rather than
    # racing it to waitpid, then kill what a SIGTERM did not stop.
    manager = getattr(executor, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=10)
    for process in workers:
        if _running(process):
            process.kill()
            process.join(timeout=10)


def _running(process) -> bool:
    """Whether a worker process still runs. `is_alive()` alone says yes for a process that
    another thread (the pool's own) has just reaped: its waitpid then fails."""
    if not process.is_alive():
        return False
    try:
        os.kill(process.pid, 0)
    except ProcessLookupError:
        return False
    return True


class _PendingSlices:
    """A batch's slices in flight; `result()` joins them (a SliceResult, or with
    `joined=False` an EvaluationResult), or ends the batch with a WorkerError."""

    def __init__(self, pool: PoolEvaluator, futures: list, joined: bool = True, order: np.ndarray | None = None):
        # `order`: the batch index of each row of the slices joined (None: in order already).
        self.pool, self.futures, self.joined, self.order = pool, futures, joined, order

    def result(self):
        try:
            parts = [f.result() for f in self.futures]
        except BrokenProcessPool as exc:
            self.pool.close()
            raise WorkerError(
                f"an evaluation worker process died ({exc or 'killed'}); nothing of this generation "
                "was written, so the run folder resumes from its last checkpoint"
            ) from None
        except Exception as exc:  # noqa: BLE001 - any failure inside a worker ends the batch clearly
            for f in self.futures:
                f.cancel()
            raise WorkerError(
                f"an evaluation worker raised {type(exc).__name__}: {exc}; nothing of this "
                "generation was written, so the run folder resumes from its last checkpoint"
            ) from exc
        velocity = self._in_order(np.concatenate([p[0] for p in parts]))
        valid = self._in_order(np.concatenate([p[1] for p in parts]))
        reasons = [r for p in parts for r in p[2]]
        if self.order is not None:
            reasons = [reasons[i] for i in np.argsort(self.order, kind="stable")]
        if not self.joined:
            return EvaluationResult(velocity, valid, reasons)
        return SliceResult(
            velocity,
            valid,
            reasons,
            self._in_order(np.concatenate([p[3] for p in parts])),
            self._in_order(np.concatenate([p[4] for p in parts])),
        )

    def _in_order(self, rows: np.ndarray) -> np.ndarray:
        if self.order is None:
            return rows
        out = np.empty_like(rows)
        out[self.order] = rows
        return out


def _connect_ray(address: str | None):
    """The `ray` module, connected to the cluster at `address` (None: a local one) unless
    this process already is."""
    try:
        import ray
    except ImportError:
        raise WorkerError("--workers ray needs the optional extra: pip install 'fgrn_warp[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    return ray


class RayEvaluator(PoolEvaluator):
    """The same slices as Ray tasks on a cluster (`address`: "auto"/None for a local
    instance, or ray://HOST:PORT); `workers` slices per batch (default: the cluster's CPUs)."""

    def __init__(
        self,
        spec: EvaluatorSpec,
        address: str | None = None,
        workers: int | None = None,
        device_name: str = "cpu",
        backend_name: str | None = None,
        local=None,
    ):
        self._ray = ray = _connect_ray(address)
        threads = 1
        if local is not None and local.threaded:
            # Each task steps its slice on `threads` native threads and reserves as many
            # CPUs of its node, so Ray never runs more threads on a node than it has cores;
            # by default the smallest node's cores (one task per node at a time).
            nodes = [n["Resources"].get("CPU", 1) for n in ray.nodes() if n.get("Alive")]
            threads = spec.threads or max(1, int(min(nodes, default=1)))
            spec = replace(spec, threads=threads)
        self._task = ray.remote(num_cpus=threads)(evaluate_slice)
        n = workers or max(1, int(ray.cluster_resources().get("CPU", 1)) // threads)
        super().__init__(spec, n, device_name=device_name, backend_name=backend_name, local=local)
        self.device_name = f"{device_name}, Ray, {n} tasks a batch"

    def submit(self, genomes, failed, options):
        return _RayFuture(self._ray, self._task.remote(self.spec, genomes, failed, options))

    def close(self) -> None:
        pass


class _RayFuture:
    def __init__(self, ray, ref, index: int | None = None):
        self._ray, self._ref, self._index = ray, ref, index  # index: the part of a list result

    def result(self):
        try:
            value = self._ray.get(self._ref)
            return value if self._index is None else value[self._index]
        except self._ray.exceptions.RayTaskError as exc:
            raise RuntimeError(str(exc).splitlines()[-1] if str(exc) else type(exc).__name__) from None
        except self._ray.exceptions.WorkerCrashedError as exc:
            raise BrokenProcessPool(str(exc)) from None

    def cancel(self):
        self._ray.cancel(self._ref)


# ---- GPU workers: one process per card's worker, shared by a command's evaluators -------


def deal(n: int, runs: int, workers: int, first: int = 0) -> list[tuple[int, np.ndarray]]:
    """A batch of `n` genomes (`runs` runs of n // runs each, in order) dealt to `workers`
    workers, as (worker, genome indices) pairs, one a worker at most: whole runs in turn
    from worker `first` when there are at least as many runs as workers (no run is split
    over cards), else `workers` contiguous slices from worker `first`. Every index once."""
    if runs >= workers and runs > 0 and n % runs == 0:
        size = n // runs
        groups = [np.arange(r * size, (r + 1) * size) for r in range(runs)]
    else:
        groups = [np.arange(a, b) for a, b in slices(n, workers)]
    dealt: dict[int, list[np.ndarray]] = {}
    for g, indices in enumerate(groups):
        dealt.setdefault((first + g) % workers, []).append(indices)
    return [(w, np.concatenate(parts)) for w, parts in sorted(dealt.items())]


class CardPool:
    """The GPU workers of a command: worker i is one process (a one-process executor of
    the standard library's pool, spawn) on `devices[i]`, kept for the pool's life.
    Slices given to a worker are held until the first result of the generation is asked
    for, then sent to it in one task (`evaluate_slices`), so its robots run side by side."""

    def __init__(self, devices):
        self.devices = tuple(devices)
        self.workers = len(self.devices)
        self._executors: list[ProcessPoolExecutor | None] = [None] * self.workers
        self._queued: list[list] = [[] for _ in self.devices]
        self._next = 0  # the worker the next evaluator starts dealing at

    def first_worker(self, runs: int) -> int:
        """Where an evaluator of `runs` runs starts dealing; the next one starts after them."""
        first, self._next = self._next, (self._next + max(1, runs)) % self.workers
        return first

    def submit(self, worker: int, spec, genomes, failed, options) -> _QueuedSlice:
        slot = _QueuedSlice(self, worker, len(self._queued[worker]))
        self._queued[worker].append((replace(spec, device=self.devices[worker]), genomes, failed, options, slot))
        return slot

    def flush(self) -> None:
        """Send every worker its held slices, one task each."""
        for worker, queued in enumerate(self._queued):
            if not queued:
                continue
            self._queued[worker] = []
            executor = self._executors[worker]
            if executor is None:
                executor = self._executors[worker] = ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn"))
            future = executor.submit(evaluate_slices, [item[:4] for item in queued])
            for index, item in enumerate(queued):
                item[4].future, item[4].index = future, index

    def close(self) -> None:
        """Stop every worker now (as `PoolEvaluator.close`); a later slice starts them anew."""
        self._queued = [[] for _ in self.devices]
        executors, self._executors = self._executors, [None] * self.workers
        for executor in executors:
            if executor is not None:
                _stop(executor)


class _QueuedSlice:
    """A slice held by a CardPool until it is flushed; then its worker's task's part."""

    def __init__(self, pool: CardPool, worker: int, index: int):
        self.pool, self.worker, self.index, self.future = pool, worker, index, None

    def result(self):
        if self.future is None:
            self.pool.flush()
        if self.future is None:  # the pool was closed before the slice was sent
            raise BrokenProcessPool("the GPU workers were stopped")
        return self.future.result()[self.index]

    def cancel(self):
        if self.future is not None:
            self.future.cancel()


_CARD_POOLS: dict[tuple[str, ...], CardPool] = {}


def card_pool(devices) -> CardPool:
    """The command's GPU workers on `devices` (one per entry), shared by every evaluator
    that asks for the same cards: `--workers gpus` is one process a card in all."""
    key = tuple(devices)
    if key not in _CARD_POOLS:
        _CARD_POOLS[key] = CardPool(key)
    return _CARD_POOLS[key]


class CardEvaluator(PoolEvaluator):
    """The episode evaluator's interface over GPU workers (a `CardPool`, or `RayCards`):
    each batch of `runs` runs dealt out in whole runs (`deal`) from this evaluator's first
    worker, so the runs of several experiments spread over every card. A genome's result
    does not depend on the worker that ran it, so the run folders are a one-device run's."""

    def __init__(self, spec: EvaluatorSpec, pool, runs: int = 1, device_name="cuda", backend_name=None, local=None):
        super().__init__(spec, pool.workers, device_name=device_name, backend_name=backend_name, local=local)
        self.cards, self.runs = pool, int(runs)
        self.first = pool.first_worker(self.runs)
        cards = sorted(set(pool.devices))
        self.device_name = f"{device_name}, {pool.workers} GPU workers on {len(cards)} cards ({', '.join(cards)})"

    def start_run(self, genomes: list[Genome], failed=None, options=None, joined: bool = True) -> _PendingSlices:
        n = len(genomes)
        if options is not None and not isinstance(options, FgrnOptions) and len(options) != n:
            raise ValueError(f"{n} genomes need as many FGRN options, got {len(options)}")
        dicts = [g.to_dict() for g in genomes]
        mask = None if failed is None else np.asarray(failed)
        futures, order = [], []
        for worker, indices in deal(n, self.runs, self.cards.workers, self.first):
            part = None if mask is None else (mask[indices] if mask.ndim == 2 else mask)
            rules = None
            if options is not None:
                rules = [(options if isinstance(options, FgrnOptions) else options[i]).to_dict() for i in indices]
            futures.append(self.cards.submit(worker, self.spec, [dicts[i] for i in indices], part, rules))
            order.append(indices)
        return _PendingSlices(self, futures, joined, order=np.concatenate(order) if order else None)

    def close(self) -> None:
        self.cards.close()


class RayCards:
    """The GPUs of a Ray cluster as GPU workers: one Ray actor per GPU, each asking for
    `num_gpus=1` (Ray sets its CUDA_VISIBLE_DEVICES, so its card is its `cuda:0`) and
    kept for the command's life with its Warp context; `workers` actors (default: the
    cluster's GPUs)."""

    def __init__(self, address: str | None = None, workers: int | None = None):
        self._ray = ray = _connect_ray(address)
        n = workers or int(ray.cluster_resources().get("GPU", 0))
        if n < 1:
            raise ConfigError(
                "--workers ray with --device cuda: the Ray cluster has no GPUs (start its nodes with "
                "`ray start … --num-gpus=N`); use --device cpu for CPU tasks"
            )
        actor = ray.remote(num_gpus=1, num_cpus=1)(_CardActor)
        self._actors = [actor.remote() for _ in range(n)]
        self.workers = n
        self.devices = tuple(f"Ray GPU {i}" for i in range(n))

        self._next = 0

    first_worker = CardPool.first_worker

    def submit(self, worker: int, spec, genomes, failed, options):
        item = (replace(spec, device="cuda:0"), genomes, failed, options)
        return _RayFuture(self._ray, self._actors[worker].evaluate_slices.remote([item]), index=0)

    def close(self) -> None:
        pass


_RAY_CARDS: dict[str | None, RayCards] = {}


def ray_cards(address: str | None = None) -> RayCards:
    """The cluster's GPU actors, made once and shared by every evaluator of the command
    (each actor holds a GPU for its life: a second set would wait for cards forever)."""
    if address not in _RAY_CARDS:
        _RAY_CARDS[address] = RayCards(address)
    return _RAY_CARDS[address]


class _CardActor:
    """A Ray actor on one GPU: `evaluate_slices` in its own process, evaluators kept."""

    def evaluate_slices(self, items):
        return evaluate_slices(items)
