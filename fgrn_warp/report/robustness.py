"""The robustness report of a run folder (`python -m fgrn_warp robustness`): a markdown
table and a heat map (modules × runs) of each run's best with each module failed in
the middle of the trial, against intact, from a `Robustness` record
(`fgrn_warp.experiments.record`), written into the folder's report folder beside the
record itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import Robustness
from fgrn_warp.folders import replacing
from fgrn_warp.report.tables import velocity

REPORT_DIR = "report"  # a run folder's report folder: what listener-side commands write into it
MARKDOWN, FIGURE, RECORD = "robustness.md", "robustness.png", "robustness.json"


def robustness_markdown(record: Robustness, figure_name: str = FIGURE) -> str:
    """The table: one row per run, intact and with each module failed; the last row the
    mean share of the intact velocity each module's failure leaves."""
    modules = list(record.modules)
    lines = [
        f"# {record.experiment}: robustness to a module failing at {record.at_s:g} s",
        "",
        f"Each run's best (`run-NN/best.json`) on robot `{record.robot}`, intact and with each module failed "
        f"{record.at_s:g} s after the first decision: its hinge holds where it is and its cell stops "
        f"(docs/atron.md §6). Velocities in m/s, on {record.device}; * = invalid trial (velocity 0).",
        "",
        "| run | best.json | intact | " + " | ".join(f"{m} failed" for m in modules) + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in modules) + " |",
    ]
    for run in record.runs:
        mark = {k: "*" for k in run["invalid"]}
        cells = [f"{velocity(run['failed'][m])}{mark.get(m, '')}" for m in modules]
        lines.append(
            f"| {run['run']} | {velocity(run['recorded'])} | {velocity(run['intact'])}{mark.get('intact', '')} | "
            + " | ".join(cells)
            + " |"
        )
    retained = record.retained()
    means = [np.nanmean(row) if np.isfinite(row).any() else np.nan for row in retained]
    lines.append(
        "| mean share of intact | | 1 | " + " | ".join("–" if np.isnan(v) else f"{v:.2f}" for v in means) + " |"
    )
    lines += ["", f"![velocity with each module failed over intact, per run]({figure_name})", ""]
    return "\n".join(lines)


def plot_robustness(record: Robustness, path: str | Path) -> Path:
    """The heat map: modules × runs, the velocity with the module failed over intact."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    retained = record.retained()
    modules, runs = list(record.modules), [str(r["run"]) for r in record.runs]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.6 + 0.55 * len(runs)), 1.4 + 0.45 * len(modules)), layout="constrained")
    image = ax.imshow(
        np.ma.masked_invalid(retained), cmap="viridis", vmin=0.0, vmax=max(1.0, np.nanmax(retained, initial=1.0))
    )
    for (m, r), value in np.ndenumerate(retained):
        if np.isfinite(value):
            ax.text(r, m, f"{value:.2f}", ha="center", va="center", fontsize=7, color="w" if value < 0.6 else "k")
    ax.set_xticks(range(len(runs)), runs)
    ax.set_yticks(range(len(modules)), modules)
    ax.set_xlabel("run")
    ax.set_ylabel("module failed")
    ax.set_title(f"{record.experiment}: velocity with the module\nfailed at {record.at_s:g} s / intact", fontsize=9)
    fig.colorbar(image, ax=ax, shrink=0.8)
    path = Path(path)
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, format="png", dpi=120, metadata={"Software": None})
    finally:
        plt.close(fig)
    return path


def write_robustness(record: Robustness, folder: str | Path) -> Path:
    """robustness.json, robustness.png and robustness.md in `folder`/report/; returns the markdown's path."""
    out = Path(folder) / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    rf.atomic_write_json(out / RECORD, record.to_dict())
    plot_robustness(record, out / FIGURE)
    path = out / MARKDOWN
    rf.atomic_write_text(path, robustness_markdown(record))
    return path
