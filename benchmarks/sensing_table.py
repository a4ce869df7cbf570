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

from fgrn_warp.experiments.record import Robustness, SensorMap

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


def reevaluated(folder: Path) -> np.ndarray:
    runs = json.loads((folder / "reevaluated.json").read_text())["runs"]
    return np.array([r["velocity"] for r in runs])


def robustness(folder: Path) -> str:
    path = folder / "report" / "robustness.json"
    if not path.exists():
        return "–"
    record = Robustness.from_dict(json.loads(path.read_text()))
    kept = np.nanmean(record.retained(), axis=1)  # per module, over runs (robustness.md's last row)
    weakest = int(np.argmin(kept))
    return f"{kept.mean():.2f} ({record.modules[weakest]} {kept[weakest]:.2f})"


def follows(folder: Path) -> str:
    path = folder / "report" / "sensor_map.json"
    if not path.exists():
        return "–"
    record = SensorMap.from_dict(json.loads(path.read_text()))
    axes = sorted({r["axis"] for r in record.runs if r["follows_one_sensor"]})
    n = sum(r["follows_one_sensor"] for r in record.runs)
    return f"{n} of {len(record.runs)}" + (f" ({', '.join(axes)})" if axes else "")


def row(blind: Path, sensing: Path) -> list[str]:
    a, b = reevaluated(blind), reevaluated(sensing)
    t = (b.mean() - a.mean()) / np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    name = json.loads((sensing / "manifest.json").read_text())["experiment"]
    return [
        f"`{name}`",
        f"{a.mean():.4f} ± {a.std(ddof=1):.4f}",
        f"{b.mean():.4f} ± {b.std(ddof=1):.4f}",
        f"{b.mean() / a.mean():.2f}",
        f"{t:.1f}",
        robustness(blind),
        robustness(sensing),
        follows(sensing),
    ]


def table(pairs: list[tuple[Path, Path]]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    lines += ["| " + " | ".join(row(blind, sensing)) + " |" for blind, sensing in pairs]
    return "\n".join(lines)


def pair(text: str) -> tuple[Path, Path]:
    blind, sep, sensing = text.partition(":")
    if not sep or not blind or not sensing:
        raise argparse.ArgumentTypeError(f"{text!r}: expected BLIND:SENSING, two run folders")
    for folder in (blind, sensing):
        if not (Path(folder) / "reevaluated.json").exists():
            raise argparse.ArgumentTypeError(
                f"{folder}: no reevaluated.json (python -m fgrn_warp report --reevaluate {folder} makes it)"
            )
    return Path(blind), Path(sensing)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pairs", nargs="+", type=pair, metavar="BLIND:SENSING")
    print(table(parser.parse_args(argv).pairs))


if __name__ == "__main__":
    main()
