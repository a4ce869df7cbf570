"""The `rich` progress display of an evolution: generation, best and mean velocity,
evaluations per second, ETA. A listener (`fgrn_warp.evo.listeners`); `estimate`, if
given, adds its lines (e.g. the estimated wall time) above the bar."""

from __future__ import annotations

import time

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from fgrn_warp.evo.listeners import Listener


class EvolutionProgress(Listener):
    def __init__(self, evolution, enabled: bool = True, estimate=None):
        self.enabled = enabled
        self.estimate = estimate  # .update(evolution) -> lines to print, or None
        self.total = evolution.config.ga.generations
        self.start = evolution.generation
        self.began = time.monotonic()
        self.progress = Progress(
            TextColumn("[bold]generation"),
            MofNCompleteColumn(),
            BarColumn(),
            TextColumn("{task.fields[velocity]}"),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            disable=not enabled,
            redirect_stdout=False,
        )

    def __enter__(self):
        self.progress.__enter__()
        self.task = self.progress.add_task("evolve", total=self.total, completed=self.start, velocity="", rate="")
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def note(self, text: str) -> None:
        """A line above the progress bar (or a plain line where it is off)."""
        if self.enabled:
            self.progress.console.print(text, markup=False, highlight=False)
        else:
            print(text, flush=True)

    def generation(self, evolution, stats) -> None:
        self.update(evolution, stats)
        for line in self.estimate.update(evolution) if self.estimate is not None else ():
            self.note(line)

    def update(self, evolution, stats) -> None:
        best = max(s.best for s in stats)
        mean = float(np.mean([s.mean for s in stats]))
        rate = stats[0].evaluations_per_s
        if self.enabled and not self.progress.console.is_terminal:
            # A log file, not a terminal: one plain line per generation.
            print(
                f"generation {evolution.generation}/{self.total}: best {best:.4f} m/s, mean {mean:.4f} m/s, "
                f"{rate:,.1f} eval/s, {time.monotonic() - self.began:,.0f} s",
                flush=True,
            )
        self.progress.update(
            self.task,
            completed=evolution.generation,
            velocity=f"best {best:.4f} m/s, mean {mean:.4f} m/s",
            rate=f"{rate:,.0f} eval/s",
        )
