"""Several evolutions of one robot that differ only in their FGRN rules (a sweep of
`fgrn:` options), stepped together: each generation, every evolution's genomes go to
the simulator in one batch, each genome under its own evolution's rules.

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

from fgrn_warp.errors import FgrnError
from fgrn_warp.evaluation import EvaluationResult, check_result
from fgrn_warp.evo.evolution import Evolution
from fgrn_warp.evo.listeners import Listener, notify_finished, notify_generation

# What must agree for evolutions to share one episode (the robot and its trial).
SHARED_FIELDS = ("robot", "device", "failed_modules", "trial", "simulation", "genome")


class CohortError(FgrnError):
    """Evolutions that cannot share a batch (named in the message)."""


def check_cohort(evolutions: list[Evolution]) -> None:
    """All evolutions simulate the same robot in the same trial; only their GA, seeds
    and FGRN rules may differ."""
    if not evolutions:
        raise CohortError("a cohort needs at least one evolution")
    first = evolutions[0].config.to_dict()
    for e in evolutions[1:]:
        other = e.config.to_dict()
        differ = [k for k in SHARED_FIELDS if other[k] != first[k]]
        if differ:
            raise CohortError(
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
        proposals = [e.propose() for e in active]
        genomes, options = [], []
        for e, batches in zip(active, proposals):
            flat = [g for batch in batches for g in batch]
            genomes += flat
            options += [e.config.fgrn] * len(flat)
        started = time.perf_counter()
        result = check_result(evaluator.evaluate(genomes, options=options), len(genomes), evaluator)
        elapsed = time.perf_counter() - started
        offset = 0
        for e, batches in zip(active, proposals):
            n = sum(len(b) for b in batches)
            part = _slice(result, offset, offset + n)
            offset += n
            notify_generation(listeners, e, e.accept(batches, part, elapsed * n / len(genomes)))
            if e.complete:
                notify_finished(listeners, e)
    return evolutions


def _slice(result: EvaluationResult, start: int, stop: int) -> EvaluationResult:
    return replace(
        result, velocity=result.velocity[start:stop], valid=result.valid[start:stop], reasons=result.reasons[start:stop]
    )


__all__ = ["CohortError", "check_cohort", "run_cohort"]
