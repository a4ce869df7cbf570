"""The `rich` progress display of one evolution or of several side by side (one bar
each): generation, best and mean velocity, evaluations per second, ETA. A listener
(`fgrn_warp.evo.listeners`); `estimate`, if given, adds its lines (e.g. the estimated
wall time) above the bars: a function of the evolution giving its estimate."""

from __future__ import annotations

import time

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from fgrn_warp.evo.listeners import Listener


class EvolutionProgress(Listener):
    def __init__(self, evolutions, enabled: bool = True, estimate=None):
        # `estimate`: a function of an evolution giving its estimate (the same object
        # each time), whose .update(evolution) gives lines to print
        self.evolutions = list(evolutions) if isinstance(evolutions, list | tuple) else [evolutions]
        self.enabled = enabled
        self.estimate = estimate
        self.began = time.monotonic()
        self._tasks: dict[int, int] = {}
        several = len(self.evolutions) > 1
        self.progress = Progress(
            TextColumn("[bold]{task.description}" if several else "[bold]generation"),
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
        for e in self.evolutions:
            self._tasks[id(e)] = self.progress.add_task(
                e.config.name, total=e.config.ga.generations, completed=e.generation, velocity="", rate=""
            )
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def note(self, text: str) -> None:
        """A line above the progress bars (or a plain line where they are off)."""
        if self.enabled:
            self.progress.console.print(text, markup=False, highlight=False)
        else:
            print(text, flush=True)

    def generation(self, evolution, stats) -> None:
        self.update(evolution, stats)
        estimate = None if self.estimate is None else self.estimate(evolution)
        prefix = f"{evolution.config.name}: " if len(self.evolutions) > 1 else ""
        for line in estimate.update(evolution) if estimate is not None else ():
            self.note(prefix + line)

    def update(self, evolution, stats) -> None:
        best = max(s.best for s in stats)
        mean = float(np.mean([s.mean for s in stats]))
        rate = stats[0].evaluations_per_s
        total = evolution.config.ga.generations
        if self.enabled and not self.progress.console.is_terminal:
            # A log file, not a terminal: one plain line per generation.
            prefix = f"{evolution.config.name} " if len(self.evolutions) > 1 else ""
            print(
                f"{prefix}generation {evolution.generation}/{total}: best {best:.4f} m/s, mean {mean:.4f} m/s, "
                f"{rate:,.1f} eval/s, {time.monotonic() - self.began:,.0f} s",
                flush=True,
            )
        task = self._tasks.get(id(evolution))
        if task is None:
            return
        self.progress.update(
            task,
            completed=evolution.generation,
            velocity=f"best {best:.4f} m/s, mean {mean:.4f} m/s",
            rate=f"{rate:,.0f} eval/s",
        )
