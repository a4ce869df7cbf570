"""Fig. 7 of the paper: velocity over generations, the best and the population
average, mean over runs with a band of ± one standard deviation. With Experiment 2
folders, the crawler panel goes on after its last generation with the continuation
runs (an arm failed), as the paper's Fig. 7 does, and shows the best of the runs evolved
from scratch with the arm failed (dashed) over the same generations as Experiment 1."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgrn_warp.errors import RunFolderError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.folders import replacing
from fgrn_warp.report import paper
from fgrn_warp.report.records import FailureRecord, RunFolderRecord, group_by_experiment, load_run_folder, pooled

CURVES = (("best", "best", "tab:blue"), ("mean", "population average", "tab:orange"))
FAILED_CURVES = (("best", "best, arm failed", "tab:red"), ("mean", "average, arm failed", "tab:purple"))
SCRATCH_CURVE = ("best", "best, from scratch, arm failed", "tab:green")


def plot_fig7(records: list[RunFolderRecord], path: str | Path, failures: list[FailureRecord] = ()) -> Path:
    """One panel per experiment; writes a PNG to `path`."""
    import matplotlib.pyplot as plt

    fig = figure_fig7(records, failures)
    path = Path(path)
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, format="png", dpi=120, metadata={"Software": None})
    finally:
        plt.close(fig)
    return path


def figure_fig7(records: list[RunFolderRecord], failures: list[FailureRecord] = ()):
    """The matplotlib figure of `plot_fig7` (the caller closes it)."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    records = list(records) + _missing_sources(records, failures)
    groups = group_by_experiment(records)
    drawn = [f for f in failures if f.continuations or f.scratch is not None]
    attached = {label: [f for f in drawn if _holds_sources(group, f)] for label, group in groups.items()}
    alone = [f for f in drawn if not any(f in fs for fs in attached.values())]
    panels = len(groups) + len(alone)
    fig, axes = plt.subplots(1, max(1, panels), figsize=(4.2 * max(1, panels), 3.4), squeeze=False, sharey=False)
    axes = list(axes[0])
    for ax, (label, group) in zip(axes, groups.items()):
        done = 0
        for column, name, colour in CURVES:
            values = pooled(group, column)
            done = values.shape[1]
            _band(ax, np.arange(done), values, colour, name)
        ref = paper.TABLE2.get(group[0].config.robot)
        if ref is not None and not group[0].config.failed_modules:
            ax.axhline(ref.fgrn_mean, color="grey", linestyle="--", linewidth=1, label="paper, final best")
        for failure in attached[label]:
            _failure_curves(ax, failure, done)
        runs = sum(r.config.runs for r in group)
        _labels(ax, f"{label} ({runs} run{'s' if runs != 1 else ''})")
    for ax, failure in zip(axes[len(groups) :], alone):
        _failure_curves(ax, failure, _source_generations(failure))
        _labels(ax, f"{failure.folder.name} (arm failed)")
    axes[0].legend(loc="lower right" if not failures else "best", fontsize="small")
    fig.tight_layout()
    return fig


def _band(ax, generation, values, colour, name, linestyle="-") -> None:
    mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
    ax.plot(generation, mean, color=colour, label=name, linestyle=linestyle)
    ax.fill_between(generation, mean - std, mean + std, color=colour, alpha=0.25, linewidth=0)


def _failure_curves(ax, failure: FailureRecord, offset: int) -> None:
    """The continuation runs' best and average, their generation 0 at `offset`, and
    the from-scratch runs' best from generation 0."""
    if failure.continuations:
        for column, name, colour in FAILED_CURVES:
            values = pooled(failure.continuations, column)
            _band(ax, offset + np.arange(values.shape[1]), values, colour, name)
        ax.axvline(offset, color="black", linestyle=":", linewidth=1)
    if failure.scratch is not None and failure.scratch.generations_done:
        column, name, colour = SCRATCH_CURVE
        values = pooled([failure.scratch], column)
        _band(ax, np.arange(values.shape[1]), values, colour, name, linestyle="--")


def _labels(ax, title: str) -> None:
    from matplotlib.ticker import MaxNLocator

    ax.set_title(title)
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # generations are 0, 1, 2 …, never 0.5
    ax.set_ylabel("velocity (m/s)")
    ax.grid(alpha=0.3)


def _holds_sources(group: list[RunFolderRecord], failure: FailureRecord) -> bool:
    folders = {r.folder.resolve() for r in group}
    return any(Path(s).resolve() in folders for s in failure.sources)


def _missing_sources(records: list[RunFolderRecord], failures: list[FailureRecord]) -> list[RunFolderRecord]:
    """Experiment 1 folders of the failures, for the figure, when not given (skipped if unreadable)."""
    given = {r.folder.resolve() for r in records}
    extra = []
    for failure in failures:
        for source in failure.sources:
            if source.resolve() in given:
                continue
            try:
                extra.append(load_run_folder(source))
                given.add(source.resolve())
            except RunFolderError:
                pass
    return extra


def _source_generations(failure: FailureRecord) -> int:
    try:
        return rf.read_config(failure.sources[0]).ga.generations
    except (RunFolderError, IndexError):
        return 0
