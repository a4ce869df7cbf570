"""Several evolutions stepped together, one generation at a time.

`run_cohort`: evolutions of one robot that differ only in their FGRN rules (a sweep of
`fgrn:` options); each generation, every evolution's genomes go to the simulator in one
batch, each genome under its own evolution's rules.

`run_side_by_side`: evolutions of any robots (Experiment 1's three), each with its own
evaluator; each generation every evaluator is given its batch before any result is
read (`fgrn_warp.evaluation.start_evaluation`), so on a GPU the robots' trials are queued
at once, each on its evaluator's CUDA stream (whether they overlap there is measured
by benchmarks/bench_side_by_side.py), and over worker pools their slices share the
cores. Each evolution asks its evaluator exactly what it asks alone, so its
result is the one it gives alone.

On a GPU one batch of N experiments costs little more than one (the batch of 160
quadrupeds leaves most of the card idle), so a sweep takes about the time of a run.
Each evolution keeps its own run folder, RNG streams and checkpoint, and its result
equals an evolution run alone wherever the evaluator keeps its promise (a genome's
result does not depend on the rest of the batch: bit for bit on the CPU).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import replace

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluationResult, check_result, start_evaluation
from fgrn_warp.evo.evolution import Evolution
from fgrn_warp.evo.listeners import Listener, notify_finished, notify_generation
from fgrn_warp.evo.state import accept, propose

# What must agree for evolutions to share one episode (the robot and its trial).
SHARED_FIELDS = ("robot", "device", "failed_modules", "trial", "simulation", "genome", "sensors")


def check_cohort(evolutions: list[Evolution]) -> None:
    """All evolutions simulate the same robot in the same trial; only their GA, seeds
    and FGRN rules may differ."""
    if not evolutions:
        raise ConfigError("a cohort needs at least one evolution")
    first = evolutions[0].config.to_dict()
    for e in evolutions[1:]:
        other = e.config.to_dict()
        differ = [k for k in SHARED_FIELDS if other[k] != first[k]]
        if differ:
            raise ConfigError(
                f"{e.folder}: differs from {evolutions[0].folder} in {', '.join(differ)}; "
                "a cohort's evolutions share one robot, trial and simulation"
            )


def run_cohort(
    evolutions: list[Evolution],
    evaluator,
    listeners: Iterable[Listener] = (),
    stop_after: int | None = None,
) -> list[Evolution]:
    """Step every unfinished evolution one generation at a time, all of a generation's
    genomes in one `evaluator.evaluate(genomes, options=…)` call, telling the
    listeners (`fgrn_warp.evo.listeners`; a `Checkpointer` saves each folder) of each
    evolution's generation, and of its end when its last generation is done."""
    check_cohort(evolutions)
    listeners = list(listeners)
    while True:
        active = [e for e in evolutions if not e.complete and (stop_after is None or e.generation <= stop_after)]
        if not active:
            break
        proposals = [propose(e.state) for e in active]
        genomes, options = [], []
        for e, proposal in zip(active, proposals):
            genomes += proposal.genomes
            options += [e.config.fgrn] * len(proposal.genomes)
        started = time.perf_counter()
        result = check_result(evaluator.evaluate(genomes, options=options), len(genomes), evaluator)
        elapsed = time.perf_counter() - started
        offset = 0
        for e, proposal in zip(active, proposals):
            n = len(proposal.genomes)
            part = _slice(result, offset, offset + n)
            offset += n
            e.state, stats = accept(e.state, proposal, part, elapsed * n / len(genomes))
            notify_generation(listeners, e, stats)
            if e.complete:
                notify_finished(listeners, e)
    return evolutions


def run_side_by_side(
    evolutions: list[Evolution],
    listeners: Iterable[Listener] = (),
    stop_after: int | None = None,
) -> list[Evolution]:
    """Step every unfinished evolution one generation at a time, each with its own
    `evolution.evaluator`: all batches started, then each result read and accepted in
    order, the listeners told of each evolution's generation and of its end. An
    evolution's `evaluations_per_s` is its batch over the whole generation's wall time
    (the batches share the device)."""
    if not evolutions:
        raise ConfigError("side by side needs at least one evolution")
    folders = [e.folder for e in evolutions]
    if len(set(folders)) != len(folders):
        raise ConfigError("an evolution was given twice; each needs its own run folder")
    listeners = list(listeners)
    for e in evolutions:
        if e.complete:  # resumed after its last generation, without its report
            notify_finished(listeners, e)
    while True:
        active = [e for e in evolutions if not e.complete and (stop_after is None or e.generation <= stop_after)]
        if not active:
            break
        started = time.perf_counter()
        pending = []
        for e in active:
            proposal = propose(e.state)
            pending.append((e, proposal, start_evaluation(e.evaluator, proposal.genomes)))
        for e, proposal, job in pending:
            result = check_result(job.result(), len(proposal.genomes), e.evaluator)
            e.state, stats = accept(e.state, proposal, result, time.perf_counter() - started)
            notify_generation(listeners, e, stats)
            if e.complete:
                notify_finished(listeners, e)
    return evolutions


def _slice(result: EvaluationResult, start: int, stop: int) -> EvaluationResult:
    return replace(
        result, velocity=result.velocity[start:stop], valid=result.valid[start:stop], reasons=result.reasons[start:stop]
    )


__all__ = ["check_cohort", "run_cohort", "run_side_by_side"]
