"""Tables in the paper's layout, this project's numbers beside the paper's.

Each table is a `Table` built from run-folder records; `REPORT_TABLES` lists the
builders the report runs, in order. Table 3 (the crawler failure experiment) will
be one more builder reading the failure experiment's records; it returns None when
the records hold nothing for it, as `table2` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgrn_warp.report import paper
from fgrn_warp.report.records import RunFolderRecord, group_by_experiment


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str]

    def to_markdown(self) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |", "| " + " | ".join("---" for _ in self.columns) + " |"]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        lines += [""] + [f"- {note}" for note in self.notes]
        return "\n".join(lines).rstrip() + "\n"


def velocity(value: float | None) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.4f}"


def final_best(group: list[RunFolderRecord]) -> np.ndarray:
    """The best velocity of each run of an experiment (all folders pooled)."""
    return np.concatenate([r.best_velocity for r in group])


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1; NaN for one run)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if values.size > 1 else float("nan")


def table2(records: list[RunFolderRecord]) -> Table | None:
    """Table 2: per robot, mean and std over runs of the final best velocity."""
    groups = group_by_experiment(records)
    if not groups:
        return None
    columns = ["robot", "learning, mean (paper)", "FGRN, mean (paper)", "FGRN, std (paper)", "FGRN, mean (ours)", "FGRN, std (ours)", "runs", "generations"]
    rows, notes = [], []
    order = {robot: i for i, robot in enumerate(paper.TABLE2)}
    # The paper's row order; otherwise the order the folders were given in (a stable sort).
    for label, group in sorted(groups.items(), key=lambda item: order.get(item[1][0].config.robot, len(order))):
        config = group[0].config
        ref = paper.TABLE2.get(config.robot) if not config.failed_modules else None
        mean, std = mean_std(final_best(group))
        done = min(r.generations_done for r in group)
        generations = f"{done}" if done >= config.ga.generations else f"{done} of {config.ga.generations} (incomplete)"
        rows.append([
            ref.label if ref and label == config.robot else label,
            velocity(ref.learning_mean if ref else None), velocity(ref.fgrn_mean if ref else None), velocity(ref.fgrn_std if ref else None),
            velocity(mean), velocity(std), str(final_best(group).size), generations,
        ])  # fmt: skip
    notes.append("Velocities in m/s. Ours: the best velocity each run ever evaluated, mean and sample std (ddof 1) over runs.")
    notes.append("Paper: Zahadat et al. 2010, Table 2; learning = Christensen et al. (DARS 2008).")
    return Table("Table 2: final best velocity", columns, rows, notes)


REPORT_TABLES = (table2,)
