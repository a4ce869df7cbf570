"""The `rich` progress display of an evolution: generation, best and mean velocity,
evaluations per second, ETA."""

from __future__ import annotations

import time

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


class EvolutionProgress:
    def __init__(self, evolution, enabled: bool = True):
        self.enabled = enabled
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
