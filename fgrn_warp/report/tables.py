"""Tables in the paper's layout, this project's numbers beside the paper's.

Each table is a `Table` built from run-folder records and Experiment 2 records
(`FailureRecord`); `REPORT_TABLES` lists the builders the report runs, in order. A
builder returns None when the records hold nothing for it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from fgrn_warp.experiments.record import AFTER_KEYS, BEFORE_KEYS, RunAblation, recovery_rows, table3_values
from fgrn_warp.report import paper
from fgrn_warp.report.records import FailureRecord, RunFolderRecord, group_by_experiment
from fgrn_warp.report.stats import TIE, paired_test


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str]

    def to_markdown(self) -> str:
        lines = [
            f"### {self.title}",
            "",
            "| " + " | ".join(self.columns) + " |",
            "| " + " | ".join("---" for _ in self.columns) + " |",
        ]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        lines += [""] + [f"- {note}" for note in self.notes]
        return "\n".join(lines).rstrip() + "\n"


def velocity(value: float | None) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value:.4f}"


def final_best(group: list[RunFolderRecord]) -> np.ndarray:
    """The best velocity of each run of an experiment (all folders pooled)."""
    return np.concatenate([r.best_velocity for r in group])


def reevaluated(group: list[RunFolderRecord]) -> np.ndarray | None:
    """Each run's best re-evaluated alone on the CPU (all folders pooled), or None
    unless every folder of the group has a current reevaluated.json."""
    if any(r.reevaluation is None for r in group):
        return None
    return np.concatenate([np.array(r.reevaluation.velocities(), dtype=np.float64) for r in group])


def mean_std(values: np.ndarray) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof = 1; NaN for one run)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if values.size > 1 else float("nan")


def table2(records: list[RunFolderRecord], failures: list[FailureRecord] = ()) -> Table | None:
    """Table 2: per robot, mean and std over runs of the final best velocity."""
    groups = group_by_experiment(records)
    if not groups:
        return None
    columns = [
        "robot",
        "learning, mean (paper)",
        "FGRN, mean (paper)",
        "FGRN, std (paper)",
        "FGRN, mean (ours)",
        "FGRN, std (ours)",
        "re-evaluated, mean (ours)",
        "re-evaluated, std (ours)",
        "runs",
        "generations",
        "FGRN rules (ours)",
    ]
    rows, notes, missing = [], [], []
    order = {robot: i for i, robot in enumerate(paper.TABLE2)}
    # The paper's row order; otherwise the order the folders were given in (a stable sort).
    for label, group in sorted(groups.items(), key=lambda item: order.get(item[1][0].config.robot, len(order))):
        config = group[0].config
        ref = paper.TABLE2.get(config.robot) if not config.failed_modules else None
        mean, std = mean_std(final_best(group))
        again = reevaluated(group)
        again_mean, again_std = mean_std(again) if again is not None else (None, None)
        missing += [str(r.folder) for r in group if r.reevaluation is None]
        done = min(r.generations_done for r in group)
        generations = f"{done}" if done >= config.ga.generations else f"{done} of {config.ga.generations} (incomplete)"
        rows.append(
            [
                ref.label if ref and label == config.robot else label,
                velocity(ref.learning_mean if ref else None),
                velocity(ref.fgrn_mean if ref else None),
                velocity(ref.fgrn_std if ref else None),
                velocity(mean),
                velocity(std),
                velocity(again_mean),
                velocity(again_std),
                str(final_best(group).size),
                generations,
                config.fgrn.short(),
            ]
        )
    notes.append(
        "Velocities in m/s. Ours: the best velocity each run ever evaluated, mean and sample std (ddof 1) over runs."
    )
    notes.append(
        "Re-evaluated: each run's best genome run once more, alone, on the CPU (`reevaluated.json`); on a GPU or with "
        "MuJoCo C a recorded best is the luckiest of noisy samples: this is the figure to cite (docs/experiments.md)."
    )
    if missing:
        notes.append(
            "Not re-evaluated yet (–): " + ", ".join(f"`{m}`" for m in missing) + "; `python -m fgrn_warp report "
            "--reevaluate …` or `python -m fgrn_warp reevaluate RUN_DIR…` fills it."
        )
    notes.append("FGRN rules: the behavioural C̄ ≥ CT gate and the command threshold θ (docs/model.md, Options).")
    notes.append("Paper: Zahadat et al. 2010, Table 2; learning = Christensen et al. (DARS 2008).")
    return Table("Table 2: final best velocity", columns, rows, notes)


def _table3(
    failures: list[FailureRecord], keys: tuple[str, ...], ref: dict, title: str, notes: list[str]
) -> Table | None:
    """One of Table 3's two small tables: the paper's row, then one row per Experiment 2 folder."""
    if not failures:
        return None
    rows = [["paper", *(velocity(ref[k]) for k in keys)]]
    for f in failures:
        label = "ours" if len(failures) == 1 else f"ours [{f.folder.name}]"
        values = table3_values(f.state)
        rows.append(
            [label + ("" if f.complete else " (incomplete)"), *(spread(f.table3.get(k), values[k]) for k in keys)]
        )
    return Table(title, ["velocity (m/s)", *keys], rows, notes)


def spread(number: float | None, values: list[float]) -> str:
    """A Table 3 number, with the sample std and n of the runs behind it where there are several."""
    if len(values) < 2 or number is None or not np.isclose(number, np.mean(values)):
        return velocity(number)  # one run, or a number known so far (a run still going)
    return f"{velocity(number)} ± {np.std(values, ddof=1):.4f} ({len(values)})"


def table3_recovery(records: list[RunFolderRecord], failures: list[FailureRecord] = ()) -> Table | None:
    """Each continued run's recovery (after the continuation ÷ just after the failure,
    both broken), one row a run, and the paired test of the two over the runs."""
    done = [(f, recovery_rows(f.state)) for f in failures if f.complete]
    done = [(f, rows) for f, rows in done if rows]
    if not done:
        return None
    keys = ("before failure", "after failure", "after continuation", "repaired")
    ref = paper.TABLE3_BEFORE | paper.TABLE3_AFTER
    paper_row = [ref["before failure (selected)"], ref["after failure (selected)"]]
    paper_row += [ref["after 30 more generations, broken"], ref["same controllers, repaired"]]
    rows = [["paper (means)", "", *(velocity(v) for v in paper_row), f"{paper_row[2] / paper_row[1]:.2f}"]]
    notes = []
    for f, runs in done:
        prefix = "" if len(done) == 1 else f"[{f.folder.name}] "
        for r in runs:
            rows.append([f"{prefix}{r['source']} run {r['run']}", r["arm"], *(velocity(r[k]) for k in keys)])
            rows[-1].append(f"{r['ratio']:.3f}")
        ratios = np.array([r["ratio"] for r in runs])
        if len(runs) > 1:
            summary = [f"{prefix}mean ± sd ({len(runs)})", ""]
            for k in keys:
                column = np.array([r[k] for r in runs])
                summary.append(f"{column.mean():.4f} ± {column.std(ddof=1):.4f}")
            rows.append([*summary, f"{ratios.mean():.3f} ± {ratios.std(ddof=1):.3f}"])
        test = paired_test([r["after failure"] for r in runs], [r["after continuation"] for r in runs])
        notes.append(f"`{f.folder.name}`, after the continuation against just after the failure: {test.sentence()}.")
    notes.append(
        "Velocities in m/s, broken unless repaired. Before and just after the failure: the ablation's (each "
        "selected run's best, intact and with its arm frozen); after the continuation: its new best, evaluated "
        f"broken; recovery = after the continuation ÷ just after the failure. A pair within {TIE:.1%} counts as "
        "unchanged and is left out of the signed-rank test."
    )
    notes.append(
        f"Paper: Zahadat et al. 2010, Table 3, whose means give a recovery of {paper_row[2] / paper_row[1]:.2f} "
        "(it gives no per-run figures)."
    )
    columns = ["selected run", "arm", *keys, "recovery"]
    return Table("Table 3 (c): recovery of each selected run", columns, rows, notes)


def table3_before(records: list[RunFolderRecord], failures: list[FailureRecord] = ()) -> Table | None:
    notes = []
    for f in failures:
        state = f.state
        arms = sorted({s["arm"] for s in state["selected"]})
        rule = (
            "every run, `--select all`: not the paper's rule, which selects the mainly-arms runs above the average"
            if f.selects_all
            else f"mainly arms, intact velocity above the average {velocity(state['average'])} m/s"
        )
        notes.append(
            f"`{f.folder.name}`: {len(state['selected'])} of {len(state['ablation'])} runs selected ({rule}); "
            f"arm disabled: {', '.join(arms) or '–'}."
        )
        if not state["selected"]:
            notes.append(no_arm_users(state))
    notes.append(
        "Velocities in m/s, mean over runs of each run's best controller re-evaluated intact / with its more "
        "important arm frozen."
    )
    notes.append("Paper: Zahadat et al. 2010, Table 3.")
    return _table3(
        failures,
        paper_keys(paper.TABLE3_BEFORE),
        paper.TABLE3_BEFORE,
        "Table 3 (a): crawler, before and after an arm fails",
        notes,
    )


def no_arm_users(state: dict) -> str:
    """What the ablation says when no run is selected: how the runs divide, and what
    freezing each run's more important arm costs them all (not a Table 3 figure)."""
    ablation = [RunAblation.from_dict(a) for a in state["ablation"]]
    labels = Counter(a.classification.label for a in ablation)
    frozen = [a.frozen[a.classification.important_arm] for a in ablation]
    return (
        "No run is mainly an arm user ("
        + ", ".join(f"{n} {label}" for label, n in sorted(labels.items()))
        + "), so the columns of the selected runs and of the continuation stay empty. For all runs, the more "
        f"important arm frozen: {velocity(float(np.mean(frozen)))} m/s (intact "
        f"{velocity(float(np.mean([a.intact for a in ablation])))} m/s)."
    )


def table3_after(records: list[RunFolderRecord], failures: list[FailureRecord] = ()) -> Table | None:
    notes = []
    for f in failures:
        scratch = [c for c in f.state["children"] if c["kind"] == "scratch"]
        generations = f.state["settings"]["generations"]
        continued = (
            f"{generations - 1} more generations from each selected run's final population with its arm failed"
            if f.state["selected"]
            else "no continuation (no run selected)"
        )
        if f.continuations and not f.complete:
            done = min(r.generations_done for r in f.continuations)
            continued += f" (best velocity so far, recorded broken: {done} of {generations} generations)"
        done = (
            ""
            if f.complete or f.scratch is None
            else f"; so far {f.scratch.generations_done} of {f.scratch.config.ga.generations} generations"
        )
        from_scratch = (
            f"{scratch[0]['runs']} runs with {scratch[0]['arm']} failed (best velocity ever, evaluated broken{done})"
            if scratch
            else "none (`--runs 0`)"
        )
        notes.append(f"`{f.folder.name}`: {continued}; from scratch: {from_scratch}.")
        if f.scratch is not None and f.scratch.reevaluation is not None:
            again = np.array(f.scratch.reevaluation.velocities())
            notes.append(
                f"`{f.folder.name}`: the from-scratch bests re-evaluated alone on the CPU, broken: "
                f"{velocity(float(again.mean()))} m/s."
            )
    return _table3(
        failures,
        paper_keys(paper.TABLE3_AFTER),
        paper.TABLE3_AFTER,
        "Table 3 (b): after evolution with the arm failed",
        notes,
    )


def paper_keys(table: dict) -> tuple[str, ...]:
    return tuple(table)


REPORT_TABLES = (table2, table3_before, table3_after, table3_recovery)


def format_table3(numbers: dict) -> str:
    lines = []
    for keys, ref in ((BEFORE_KEYS, paper.TABLE3_BEFORE), (AFTER_KEYS, paper.TABLE3_AFTER)):
        lines += ["| velocity (m/s) | " + " | ".join(keys) + " |", "| --- |" + " --- |" * len(keys)]
        lines.append("| paper | " + " | ".join(f"{ref[k]:.4f}" for k in keys) + " |")
        lines.append(
            "| ours | " + " | ".join("–" if numbers.get(k) is None else f"{numbers[k]:.4f}" for k in keys) + " |"
        )
        lines.append("")
    return "\n".join(lines)
