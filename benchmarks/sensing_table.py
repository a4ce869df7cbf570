"""The sensing experiments against their blind twins (docs/experiments.md, "Sensing and
talking"), from the committed records only, nothing simulated: for each pair of run
folders BLIND:SENSING, the re-evaluated final bests (`reevaluated.json`, mean ± sample
std over runs), their ratio and Welch's t; the robustness of each (`report/robustness.json`:
the mean over modules of the share of the intact velocity kept with that module failed,
and the module that costs most); and, where the sensing folder has one
(`report/sensor_map.json`), how many runs' bests follow one sensor.

    python benchmarks/sensing_table.py BLIND:SENSING [BLIND:SENSING ...]

Prints a Markdown table (the README's "Beyond the paper")."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from fgrn_warp.errors import FgrnError
from fgrn_warp.experiments.record import Robustness, SensorMap
from fgrn_warp.report.records import RunFolderRecord, load_run_folder

COLUMNS = (
    "experiment",
    "blind, re-evaluated (m/s)",
    "sensing, re-evaluated (m/s)",
    "ratio",
    "Welch t",
    "kept with a module failed at 25 s, blind: mean (weakest)",
    "sensing: mean (weakest)",
    "bests that follow one sensor",
)


def robustness(folder: Path) -> str:
    path = folder / "report" / "robustness.json"
    if not path.exists():
        return "–"
    robust = Robustness.from_dict(json.loads(path.read_text()))
    kept = np.nanmean(robust.retained(), axis=1)  # per module, over runs (robustness.md's last row)
    weakest = int(np.argmin(kept))
    return f"{kept.mean():.2f} ({robust.modules[weakest]} {kept[weakest]:.2f})"


def follows(folder: Path) -> str:
    path = folder / "report" / "sensor_map.json"
    if not path.exists():
        return "–"
    smap = SensorMap.from_dict(json.loads(path.read_text()))
    axes = sorted({r["axis"] for r in smap.runs if r["follows_one_sensor"]})
    n = sum(r["follows_one_sensor"] for r in smap.runs)
    return f"{n} of {len(smap.runs)}" + (f" ({', '.join(axes)})" if axes else "")


def row(blind: RunFolderRecord, sensing: RunFolderRecord) -> list[str]:
    a, b = (np.array(r.reevaluation.velocities()) for r in (blind, sensing))
    t = (b.mean() - a.mean()) / np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    return [
        f"`{sensing.config.name}`",
        f"{a.mean():.4f} ± {a.std(ddof=1):.4f}",
        f"{b.mean():.4f} ± {b.std(ddof=1):.4f}",
        f"{b.mean() / a.mean():.2f}",
        f"{t:.1f}",
        robustness(blind.folder),
        robustness(sensing.folder),
        follows(sensing.folder),
    ]


def table(pairs: list[tuple[RunFolderRecord, RunFolderRecord]]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(row(blind, sensing)) + " |" for blind, sensing in pairs]
    return "\n".join(lines)


def record(folder: str) -> RunFolderRecord:
    """The run folder with a re-evaluation of its current bests (the report's reader)."""
    try:
        found = load_run_folder(folder)
    except FgrnError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if found.reevaluation is None:
        raise argparse.ArgumentTypeError(
            f"{folder}: no current reevaluated.json (python -m fgrn_warp report --reevaluate {folder} makes it)"
        )
    return found


def pair(text: str) -> tuple[RunFolderRecord, RunFolderRecord]:
    blind, sep, sensing = text.partition(":")
    if not sep or not blind or not sensing:
        raise argparse.ArgumentTypeError(f"{text!r}: expected BLIND:SENSING, two run folders")
    return record(blind), record(sensing)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pairs", nargs="+", type=pair, metavar="BLIND:SENSING")
    print(table(parser.parse_args(argv).pairs))


if __name__ == "__main__":
    main()
