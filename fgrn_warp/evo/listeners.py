"""What happens around an evolution, composed by whoever runs it (as neat-python
composes its reporters).

`Evolution.run()` only evolves: it yields each generation's stats and writes nothing.
`drive(evolution, listeners)` runs it and tells each listener of every generation
(`generation`) and of the end (`finished`, once the last generation is done). The
command line composes the listeners: `Checkpointer` (the run folder: the state and
the files derived from it), a progress display (`fgrn_warp.evo.progress`),
the run's report (`fgrn_warp.report.run_report.RunReport`) and the champion's media
(`fgrn_warp.replay.champion.ChampionMedia`). Without a `Checkpointer` nothing is saved.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import replace

from fgrn_warp.evo.evolution import Evolution
from fgrn_warp.evo.ga import GenerationStats


class Listener:
    """A listener's hooks; each does nothing unless overridden."""

    def generation(self, evolution: Evolution, stats: list[GenerationStats]) -> None:
        """After each generation (every run's stats, in run order)."""

    def finished(self, evolution: Evolution) -> None:
        """Once the evolution's last generation is done."""


class Checkpointer(Listener):
    """The run folder after each generation: the state (checkpoint.json, with this
    sitting's progress in its session) first, then the files made from it; at the end
    those again, for the report that reads them (a folder resumed complete may have lost
    them to a crash after its last checkpoint)."""

    def generation(self, evolution: Evolution, stats: list[GenerationStats]) -> None:
        state = evolution.state
        if state.sessions:
            wall = round(time.monotonic() - evolution.began, 3)
            last = {**state.sessions[-1], "end_generation": state.generation, "wall_s": wall}
            state = replace(state, sessions=(*state.sessions[:-1], last))
        evolution.state = state
        state.write(evolution.folder)

    def finished(self, evolution: Evolution) -> None:
        evolution.state.write_derived(evolution.folder)


def notify_generation(listeners: Iterable[Listener], evolution: Evolution, stats: list[GenerationStats]) -> None:
    for listener in listeners:
        listener.generation(evolution, stats)


def notify_finished(listeners: Iterable[Listener], evolution: Evolution) -> None:
    for listener in listeners:
        listener.finished(evolution)


def drive(evolution: Evolution, listeners: Iterable[Listener], stop_after: int | None = None) -> Evolution:
    """Run `evolution` (through generation `stop_after`, else to the end), telling the
    listeners of each generation, and of the end if it is reached here or was reached
    before (a folder resumed after its last generation, without its report)."""
    listeners = list(listeners)
    if not evolution.complete:
        for stats in evolution.run(stop_after):
            notify_generation(listeners, evolution, stats)
    if evolution.complete:
        notify_finished(listeners, evolution)
    return evolution
