"""Evaluation spread over worker processes (`--workers N`) or a Ray cluster
(`--workers ray`, `ray://HOST:PORT`; the optional extra `fgrn_warp[ray]`).

A batch is cut into contiguous slices, one per worker; each worker holds its own
episode evaluator (built once from an `EvaluatorSpec`, kept for the process's life)
and evaluates its slice; the slices' results are joined in order. With the default
backend every robot is its own world, so a genome's result does not depend on the
slice it lands in: a run gives the same numbers with any number of workers, bit for
bit on the CPU (tests/test_workers.py). The process pool is the standard library's
`concurrent.futures.ProcessPoolExecutor` with the `spawn` start method.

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

from fgrn_warp.errors import WorkerError
from fgrn_warp.evaluation import EvaluationResult, EvaluatorSpec
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fgrn.options import FgrnOptions


def slices(n: int, parts: int) -> list[tuple[int, int]]:
    """`parts` contiguous, nearly equal [start, stop) slices of range(n) (no empty one)."""
    bounds = np.linspace(0, n, min(parts, n) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


# ---- the worker side ---------------------------------------------------------------------

_EVALUATORS: dict[str, object] = {}  # per worker process: spec key -> its evaluator


def evaluate_slice(spec: EvaluatorSpec, genomes: list[dict], failed, options: list[dict] | None):
    """Run in a worker: one slice of a batch. Returns plain arrays (velocity, valid,
    reasons, commands, com) so that nothing but data crosses the process boundary."""
    evaluator = _EVALUATORS.get(spec.key())
    if evaluator is None:
        from fgrn_warp.devices import init_warp

        init_warp(spec.device)
        from fgrn_warp.sim.episode import EpisodeEvaluator

        evaluator = _EVALUATORS[spec.key()] = EpisodeEvaluator.from_spec(spec)
    rules = None if options is None else [FgrnOptions(**o) for o in options]
    result = evaluator.run([Genome.from_dict(g) for g in genomes], failed, options=rules)
    return result.velocity, result.valid, list(result.reasons), result.commands, result.com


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

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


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

    def __init__(self, pool: PoolEvaluator, futures: list, joined: bool = True):
        self.pool, self.futures, self.joined = pool, futures, joined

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
        velocity = np.concatenate([p[0] for p in parts])
        valid = np.concatenate([p[1] for p in parts])
        reasons = [r for p in parts for r in p[2]]
        if not self.joined:
            return EvaluationResult(velocity, valid, reasons)
        return SliceResult(
            velocity, valid, reasons, np.concatenate([p[3] for p in parts]), np.concatenate([p[4] for p in parts])
        )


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
        try:
            import ray
        except ImportError:
            raise WorkerError("--workers ray needs the optional extra: pip install 'fgrn_warp[ray]'") from None
        if not ray.is_initialized():
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
        self._ray = ray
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
    def __init__(self, ray, ref):
        self._ray, self._ref = ray, ref

    def result(self):
        try:
            return self._ray.get(self._ref)
        except self._ray.exceptions.RayTaskError as exc:
            raise RuntimeError(str(exc).splitlines()[-1] if str(exc) else type(exc).__name__) from None
        except self._ray.exceptions.WorkerCrashedError as exc:
            raise BrokenProcessPool(str(exc)) from None

    def cancel(self):
        self._ray.cancel(self._ref)
