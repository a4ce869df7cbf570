"""The `rich` progress display of one evolution or of several side by side (one bar
each): the last generation done (0-based, as generations.csv counts), best and mean
velocity, evaluations per second, elapsed time and ETA, in 80 columns. A listener
(`fgrn_warp.evo.listeners`); `estimate`, if given, adds its lines (e.g. the estimated
wall time) above the bars: a function of the evolution giving its estimate."""

from __future__ import annotations

import time

import numpy as np
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from fgrn_warp.evo.listeners import Listener
from fgrn_warp.logs import log

WIDTH = 80  # the columns the line fits (a terminal's default)
BAR = 8  # the bar's width: the numbers beside it matter more


def generation_words(evolution, word: str = "generation") -> str:
    """`generation 3/49`: the last generation done of 0 … the last, '–' before any."""
    done, last = evolution.generation - 1, evolution.config.ga.generations - 1
    return f"{word} {done if done >= 0 else '–'}/{last}"


class EvolutionProgress(Listener):
    def __init__(self, evolutions, enabled: bool = True, estimate=None, console=None):
        # `estimate`: a function of an evolution giving its estimate (the same object
        # each time), whose .update(evolution) gives lines to print
        self.evolutions = list(evolutions) if isinstance(evolutions, list | tuple) else [evolutions]
        self.enabled = enabled
        self.estimate = estimate
        self.began = time.monotonic()
        self._tasks: dict[int, int] = {}
        several = len(self.evolutions) > 1
        # Side by side, each line names its experiment and leaves the mean out, to fit.
        self.progress = Progress(
            *([TextColumn("[bold]{task.description}")] if several else []),
            TextColumn("{task.fields[generation]}"),
            BarColumn(bar_width=BAR),
            TextColumn("{task.fields[velocity]}"),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            disable=not enabled,
            redirect_stdout=False,
            console=console,
        )
        self.mean = not several

    def __enter__(self):
        self.progress.__enter__()
        self.add_tasks()
        return self

    def add_tasks(self) -> None:
        """One line per evolution (`__enter__` adds them, once the display is live)."""
        for e in self.evolutions:
            self._tasks[id(e)] = self.progress.add_task(
                e.config.name,
                total=e.config.ga.generations,
                completed=e.generation,
                generation=generation_words(e, "gen"),
                velocity="",
                rate="",
            )

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def note(self, text: str) -> None:
        """A line above the progress bars (or a log line where they are off); the run
        folders' log.txt has it either way."""
        if self.enabled:
            self.progress.console.print(text, markup=False, highlight=False)
            log.info(text, extra={"file_only": True})
        else:
            log.info(text)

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
        if self.enabled and not self.progress.console.is_terminal:
            # A log file, not a terminal: one plain line per generation.
            prefix = f"{evolution.config.name} " if len(self.evolutions) > 1 else ""
            print(
                f"{prefix}{generation_words(evolution)}: best {best:.4f} m/s, mean {mean:.4f} m/s, "
                f"{rate:,.1f} eval/s, {time.monotonic() - self.began:,.0f} s",
                flush=True,
            )
        task = self._tasks.get(id(evolution))
        if task is None:
            return
        self.progress.update(
            task,
            completed=evolution.generation,
            generation=generation_words(evolution, "gen"),
            velocity=f"best {best:.4f}" + (f" mean {mean:.4f}" if self.mean else "") + " m/s",
            rate=f"{rate:,.0f}/s",
        )
