"""What the `evolve` command does around an evolution, for tests: the run folder's
checkpoint after each generation and the run's report at the end (no media, no
progress display)."""

from __future__ import annotations

from fgrn_warp.evo.listeners import Checkpointer, drive
from fgrn_warp.report.run_report import RunReport


def run_to_end(evolution, stop_after: int | None = None):
    """`evolution` run through generation `stop_after` (else to its end), saved."""
    return drive(evolution, [Checkpointer(), RunReport()], stop_after)


def physics(config, out, argv=None):
    """A new evolution of `config` under `out` with the episode evaluator."""
    from fgrn_warp.evaluators import make_evaluator
    from fgrn_warp.evo.evolution import start_evolution

    return start_evolution(config, out, make_evaluator(config), argv=argv)
