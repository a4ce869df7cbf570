"""The progress display (fgrn_warp.evo.progress): generations counted from 0, as
generations.csv counts them, and a line that fits 80 columns with its times whole."""

import io
import re
from types import SimpleNamespace

import pytest
from rich.console import Console

from fgrn_warp.evo.progress import WIDTH, EvolutionProgress, generation_words


def evolution(name: str, done: int, generations: int = 50):
    return SimpleNamespace(
        config=SimpleNamespace(name=name, ga=SimpleNamespace(generations=generations)), generation=done
    )


STATS = [SimpleNamespace(best=0.060312, mean=0.041234, evaluations_per_s=1234.5)]


def test_the_generation_shown_is_the_last_done_counted_from_0():
    assert generation_words(evolution("quadruped", 0, 2)) == "generation –/1"
    assert generation_words(evolution("quadruped", 1, 2)) == "generation 0/1"  # generations.csv's generation 0
    assert generation_words(evolution("quadruped", 50)) == "generation 49/49"


@pytest.mark.parametrize("names", [["quadruped"], ["two_wheeler", "quadruped", "crawler"]])
def test_the_progress_line_fits_80_columns_with_its_elapsed_time_and_eta(names):
    console = Console(width=WIDTH, file=io.StringIO(), force_terminal=True, color_system=None)
    evolutions = [evolution(name, 12) for name in names]
    progress = EvolutionProgress(evolutions, console=console)
    progress.add_tasks()  # the lines, drawn here without the live display
    for e in evolutions:
        progress.update(e, STATS)
    with console.capture() as captured:
        console.print(progress.progress.make_tasks_table(progress.progress.tasks))
    lines = captured.get().rstrip("\n").splitlines()
    assert len(lines) == len(names)
    for name, line in zip(names, lines):
        assert len(line.rstrip()) <= WIDTH, line
        assert "gen 11/49" in line and "best 0.0603" in line and "1,234/s" in line, line
        assert re.search(r"\d+:\d\d:\d\d ETA (\d+:\d\d:\d\d|-:--:--)", line), line  # neither time cut
        assert (name in line) == (len(names) > 1)
