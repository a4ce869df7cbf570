"""Fig. 7 of the paper: velocity over generations, the best and the population
average, mean over runs with a band of ± one standard deviation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgrn_warp.report import paper
from fgrn_warp.report.records import RunFolderRecord, group_by_experiment, pooled


def plot_fig7(records: list[RunFolderRecord], path: str | Path) -> Path:
    """One panel per experiment; writes a PNG to `path`."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    groups = group_by_experiment(records)
    fig, axes = plt.subplots(1, max(1, len(groups)), figsize=(4.2 * max(1, len(groups)), 3.4), squeeze=False, sharey=False)
    for ax, (label, group) in zip(axes[0], groups.items()):
        for column, name, colour in (("best", "best", "tab:blue"), ("mean", "population average", "tab:orange")):
            values = pooled(group, column)
            generation = np.arange(values.shape[1])
            mean, std = values.mean(axis=0), values.std(axis=0)
            ax.plot(generation, mean, color=colour, label=name)
            ax.fill_between(generation, mean - std, mean + std, color=colour, alpha=0.25, linewidth=0)
        ref = paper.TABLE2.get(group[0].config.robot)
        if ref is not None and not group[0].config.failed_modules:
            ax.axhline(ref.fgrn_mean, color="grey", linestyle="--", linewidth=1, label="paper, final best")
        runs = sum(r.config.runs for r in group)
        ax.set_title(f"{label} ({runs} run{'s' if runs != 1 else ''})")
        ax.set_xlabel("generation")
        ax.set_ylabel("velocity (m/s)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="lower right", fontsize="small")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)
    return path
