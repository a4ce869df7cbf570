"""Reports: `write_run_report` for one finished run folder (fig7.png, summary.md),
`write_report` for any number of run folders (report.md with the paper's tables,
fig7.png)."""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from fgrn_warp.errors import FgrnError, RunFolderError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.listeners import Listener
from fgrn_warp.fitness import VELOCITY
from fgrn_warp.report import paper
from fgrn_warp.report.figures import plot_fig7
from fgrn_warp.report.records import (
    FailureRecord,
    RunFolderRecord,
    failure_folder_of,
    load_failure_record,
    load_run_folder,
)
from fgrn_warp.report.tables import REPORT_TABLES, mean_std, velocity


def summary_markdown(record: RunFolderRecord) -> str:
    config = record.config
    invalid = sum(r["invalid"] for r in record.rows)
    reasons = Counter()
    for row in record.rows:
        for item in filter(None, row.get("invalid_reasons", "").split("; ")):
            reason, _, n = item.rpartition(": ")
            reasons[reason] += int(n)
    why = f" ({'; '.join(f'{r}: {n}' for r, n in reasons.items())})" if reasons else ""
    evaluations = sum(r["evaluated"] for r in record.rows)
    mean, std = mean_std(record.best_velocity)
    lines = [
        f"# {config.name}: {config.runs} run{'s' if config.runs != 1 else ''}, seed {config.seed}",
        "",
        f"- robot `{config.robot}`, {record.generations_done} of {config.ga.generations} generations"
        f" (P = {config.ga.population}, K = {config.ga.children}), {evaluations} evaluations, {invalid} invalid{why}",
        f"- trial: {config.trial.duration_s:g} s, {config.trial.decisions} decisions every "
        f"{config.trial.control_period_s:g} s"
        f" after {config.trial.settle_s:g} s settling; {_sensing(config.sensors)}"
        + (f"; failed modules: {', '.join(config.failed_modules)}" if config.failed_modules else "")
        + (f" at {config.failure.at_s:g} s" if config.failure.at_s is not None else ""),
        f"- FGRN rules: {config.fgrn.describe()} (`fgrn.behavioural_ct_check: "
        f"{str(config.fgrn.behavioural_ct_check).lower()}`, `fgrn.command_threshold: "
        f"{config.fgrn.command_threshold:g}`)",
        f"- final best velocity: mean {velocity(mean)} m/s, std {velocity(std)} m/s over runs" + _paper_note(config),
        *_fitness_note(config),
        "",
        "| run | best velocity (m/s) | born in generation | best file |",
        "| --- | --- | --- | --- |",
    ]
    for run in range(config.runs):
        path = rf.best_path(record.folder, run).relative_to(record.folder)
        lines.append(f"| {run} | {velocity(record.best[run].velocity)} | {record.best[run].born} | `{path}` |")
    lines += ["", f"Per generation: `{rf.GENERATIONS}`; figure: `{rf.FIGURE}`."]
    return "\n".join(lines) + "\n"


def _fitness_note(config) -> list[str]:
    """A line where the experiment's fitness is not the velocity: the columns then hold it."""
    if config.fitness == VELOCITY:
        return []
    return [
        f"- fitness: `{config.fitness}` (`fitness:` in config.yaml): the velocity columns here and in best.json hold "
        "its values, which are not m/s and have no paper figure"
    ]


def _paper_note(config) -> str:
    ref = paper.TABLE2.get(config.robot)
    if ref is None or config.failed_modules or config.fitness != VELOCITY:
        return ""
    return f" (paper, Table 2: {velocity(ref.fgrn_mean)} ± {velocity(ref.fgrn_std)} m/s)"


class RunReport(Listener):
    """Listener (fgrn_warp.evo.listeners): fig7.png and summary.md once the run is done."""

    def finished(self, evolution) -> None:
        write_run_report(evolution.folder)


def write_run_report(folder: str | Path) -> None:
    """fig7.png and summary.md of one run folder. Without matplotlib (the GPU box) the
    summary is still written; `python -m fgrn_warp report RUN_DIR` draws the figure elsewhere."""
    record = load_run_folder(folder)
    try:
        plot_fig7([record], record.folder / rf.FIGURE)
    except ModuleNotFoundError as exc:
        if not (exc.name or "").startswith("matplotlib"):
            raise
        warnings.warn(f"{record.folder}: matplotlib is not installed; no {rf.FIGURE}", stacklevel=2)
    rf.atomic_write_text(record.folder / rf.SUMMARY, summary_markdown(record))


def report_markdown(records: list[RunFolderRecord], figure_name: str, failures: list[FailureRecord] = ()) -> str:
    parts = ["# Reproduction of Zahadat et al. (SAB 2010)", ""]
    for build in REPORT_TABLES:
        table = build(records, failures)
        if table is not None:
            parts.append(table.to_markdown())
    parts.append(f"![Fig. 7: velocity over generations]({figure_name})\n")
    caption = "Fig. 7: best and population-average velocity per generation, mean over runs, band ± 1 std."
    if any(f.continuations for f in failures):
        caption += (
            " After the last generation of Experiment 1 an arm fails: the continuation runs' curves follow "
            "(dotted line)."
        )
    if any(f.scratch is not None for f in failures):
        caption += " Dashed: the best of the runs evolved from scratch with the arm failed."
    parts.append(caption + "\n")
    parts.append("Run folders:\n")
    parts += [f"- `{r.folder}` ({r.config.name}, seed {r.config.seed}, {r.config.runs} runs)" for r in records]
    for f in failures:
        children = ", ".join(
            f"`{c['folder']}` ({c['kind']}, {c['arm']} failed)" for c in f.state["children"] if c.get("folder")
        )
        parts.append(
            f"- `{f.folder}` (Experiment 2{'' if f.complete else ', incomplete'}): "
            f"{children or 'no child run folder yet'}"
        )
    return "\n".join(parts) + "\n"


def write_report(
    run_dirs: list[str | Path], out: str | Path = "reports", skip_unreadable: Callable[[Exception], None] | None = None
) -> Path:
    """report.md and fig7.png under `out` for the given run folders; returns report.md.
    A folder that cannot be read is an error, or, with `skip_unreadable`, is passed
    over after calling it with the error (`make report` on a runs/ with a stray folder)."""
    records, failures, seen = [], [], set()
    for folder in run_dirs:
        try:
            # An Experiment 2 folder, or one of its child run folders, stands for the experiment.
            experiment = failure_folder_of(folder)
            if experiment is None:
                records.append(load_run_folder(folder))
            elif experiment.resolve() not in seen:
                seen.add(experiment.resolve())
                failures.append(load_failure_record(experiment))
        except FgrnError as exc:  # a run folder or an experiment record that cannot be read
            if skip_unreadable is None:
                raise
            skip_unreadable(exc)
    if not records and not failures:
        raise RunFolderError(f"report: no readable run folder among {len(run_dirs)} given")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plot_fig7(records, out / rf.FIGURE, failures)
    path = out / "report.md"
    rf.atomic_write_text(path, report_markdown(records, rf.FIGURE, failures))
    return path


__all__ = ["write_run_report", "write_report", "summary_markdown", "report_markdown"]


def _sensing(sensors) -> str:
    """What the cells sense, in words; the old switch's words where it says all of it."""
    if sensors.legacy:
        return f"tilt input {'on' if sensors.tilt_input else 'off'}"
    return f"sensors: {sensors.describe()}"
