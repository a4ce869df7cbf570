"""The `report` and `reevaluate` commands: Table 2 and Fig. 7 from run folders, and each
run's best re-evaluated alone on the CPU (`fgrn_warp.reevaluation`), the velocity a
report cites. `add_parser(subparsers)` registers them on the main command line
(`fgrn_warp.cli`)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from fgrn_warp.cli_arguments import add_backend, workers_arg
from fgrn_warp.errors import FgrnError
from fgrn_warp.evo.cli import experiment_folders
from fgrn_warp.folders import check_out_folder, check_writable, hold


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("report", help="Table 2 and Fig. 7 from run folders")
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+")
    p.add_argument(
        "--out",
        default="reports",
        help="folder for report.md and fig7.png (default: reports/ in the current directory)",
    )
    p.add_argument(
        "--reevaluate",
        action="store_true",
        help="first re-evaluate each run's best alone on the CPU where a folder has no current reevaluated.json "
        "(Table 2's re-evaluated columns; the folders of an Experiment 2 folder too)",
    )
    p.add_argument("--workers", type=workers_arg, help="worker processes for --reevaluate (default: as evolve's)")
    p.set_defaults(run=cmd_report)

    p = subparsers.add_parser(
        "reevaluate",
        help="each run's best genome re-evaluated alone on the CPU (reevaluated.json): the velocity a report cites",
    )
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders (those of an Experiment 2 folder too)")
    p.add_argument("--device", default="cpu", help="Warp device (default: cpu, where the physics is deterministic)")
    p.add_argument("--workers", type=workers_arg, help="worker processes (default: as evolve's)")
    p.add_argument("--force", action="store_true", help="re-evaluate even where a current record exists")
    add_backend(p, "the run folder's; a record made on another engine is not current")
    p.set_defaults(run=cmd_reevaluate)


def run_folders(paths, skip_unreadable=None) -> list[Path]:
    """The run folders among `paths`, an Experiment 2 folder (or one of its children)
    standing for its child run folders that have a generation done. A path that is
    neither is an error naming it, or, with `skip_unreadable`, passed to it and left out."""
    from fgrn_warp.evo import run_folder as rf
    from fgrn_warp.report.records import failure_folder_of, load_failure_record

    out = []
    for path in paths:
        try:
            experiment = failure_folder_of(path)
            if experiment is None:
                rf.read_config(Path(path))  # not a run folder: an error naming it
                out.append(Path(path))
                continue
            record = load_failure_record(experiment)
        except FgrnError as exc:
            if skip_unreadable is None:
                raise
            skip_unreadable(exc)
            continue
        out += [r.folder for r in [*record.continuations, *([record.scratch] if record.scratch else [])]]
    unique = {}  # each folder once, in the order given
    for folder in out:
        unique.setdefault(folder.resolve(), folder)
    return list(unique.values())


def reevaluate_folders(folders, device: str, workers, force: bool, backend: str | None = None) -> None:
    """Re-evaluate the bests of each folder that has no current reevaluated.json (all with
    `force`), printing each folder's mean against what its runs recorded."""
    from fgrn_warp.evo import run_folder as rf
    from fgrn_warp.reevaluation import backend_label, reevaluate

    # With --backend a record counts only if made there; without, any current one does.
    wanted = {folder: backend_label(folder, backend) for folder in folders} if backend else {}
    for folder in folders:
        record = None if force else rf.Reevaluation.current(folder, [b for _, b in rf.read_bests(folder)])
        if record is not None and wanted.get(folder, record.backend) == record.backend:
            print(f"{folder}: re-evaluated already ({record.device}, {record.backend})")
            continue
        t = time.perf_counter()
        record = reevaluate(folder, device=device, workers=workers, backend=backend)
        again = record.velocities()
        recorded = [r["recorded"] for r in record.runs]
        print(
            f"{folder}: {len(again)} bests re-evaluated on {record.device} ({record.backend}) in "
            f"{time.perf_counter() - t:.0f} s: mean {sum(again) / len(again):.4f} m/s, recorded "
            f"{sum(recorded) / len(recorded):.4f} m/s"
        )


def cmd_reevaluate(args) -> int:
    folders = run_folders(args.run_dirs)
    # Each folder it writes (and an Experiment 2 folder around one), held and found writable before any simulation.
    with hold(*folders, *experiment_folders(folders)):
        for folder in folders:
            check_writable(folder)
        reevaluate_folders(folders, args.device, args.workers, args.force, args.backend)
    return 0


def cmd_report(args) -> int:
    from fgrn_warp.report.run_report import write_report

    def skip(exc):
        print(f"warning: skipped: {exc}", file=sys.stderr)

    # Every folder it writes (the run folders re-evaluated, --out) is held and found
    # writable before any simulation.
    check_out_folder(args.out)
    folders = run_folders(args.run_dirs, skip_unreadable=lambda exc: None) if args.reevaluate else []
    with hold(*folders, *experiment_folders(folders), args.out):
        for folder in folders:
            check_writable(folder)
        if args.reevaluate:
            reevaluate_folders(folders, "cpu", args.workers, False)
        path = write_report(args.run_dirs, args.out, skip_unreadable=skip)
    print(path.read_text())
    print(f"wrote {path} and {path.with_name('fig7.png')}")
    return 0
