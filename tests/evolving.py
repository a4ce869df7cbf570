"""What the `evolve` command does around an evolution, for tests: the run folder's
checkpoint after each generation and the run's report at the end (no media, no
progress display)."""

from __future__ import annotations

import gzip
from pathlib import Path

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


def record_text(path: Path) -> str:
    """The text a run folder's file holds, unpacked where it is gzip'd (checkpoint.json.gz)."""
    path = Path(path)
    return gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz" else path.read_text(errors="replace")
