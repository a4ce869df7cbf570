"""The sensor-map report of a run folder (`python -m fgrn_warp sensor-map`): a markdown
table of how well each run's best output follows each tilt input, linearly, from a
`SensorMap` record (`fgrn_warp.experiments.record`), written into the folder's report
folder beside the record itself."""

from __future__ import annotations

from pathlib import Path

from fgrn_warp.evo import run_folder as rf
from fgrn_warp.experiments.record import SensorMap
from fgrn_warp.report.robustness import REPORT_DIR
from fgrn_warp.report.tables import velocity

MARKDOWN, RECORD = "sensor_map.md", "sensor_map.json"


def sensor_map_markdown(record: SensorMap) -> str:
    axes = list(record.axes)
    follows = sum(r["follows_one_sensor"] for r in record.runs)
    lines = [
        f"# {record.experiment}: does the output follow one sensor?",
        "",
        f"Each run's best (`run-NN/best.json`) on robot `{record.robot}` run once more on {record.device}, "
        "recording each cell's tilt inputs before every decision and the output it gave. Per module, R² of the "
        "output on each tilt input alone and on all of them with a constant "
        "(fgrn_warp.experiments.sensor_map); the columns are means over the run's moving modules. A run follows "
        f"one sensor when its mean best single-axis R² is ≥ {record.threshold:g}.",
        "",
        f"**{follows} of {len(record.runs)} runs follow one sensor.**",
        "",
        "| run | velocity | moving modules | "
        + " | ".join(f"R²({a})" for a in axes)
        + " | best single axis (mean R²) | R²(all) | follows one sensor |",
        "| --- | --- | --- | " + " | ".join("---" for _ in axes) + " | --- | --- | --- |",
    ]
    for run in record.runs:
        moving = [v for v in run["modules"].values() if v is not None]
        per_axis = [sum(v["r2"][a] for v in moving) / len(moving) if moving else 0.0 for a in axes]
        lines.append(
            f"| {run['run']} | {velocity(run['velocity'])} | {run['moving']} of {len(record.modules)} | "
            + " | ".join(f"{v:.2f}" for v in per_axis)
            + f" | {run['axis'] or '–'} ({run['mean_best_r2']:.2f}) | {run['mean_r2_all']:.2f} | "
            + ("yes" if run["follows_one_sensor"] else "no")
            + " |"
        )
    lines.append("")
    return "\n".join(lines)


def write_sensor_map(record: SensorMap, folder: str | Path) -> Path:
    """sensor_map.json and sensor_map.md in `folder`/report/; returns the markdown's path."""
    out = Path(folder) / REPORT_DIR
    out.mkdir(parents=True, exist_ok=True)
    rf.atomic_write_json(out / RECORD, record.to_dict())
    path = out / MARKDOWN
    rf.atomic_write_text(path, sensor_map_markdown(record))
    return path
