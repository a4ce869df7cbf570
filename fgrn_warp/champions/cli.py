"""`python -m fgrn_warp champion RUN_DIR [RUN_DIR…] --out assets/champions/ROBOT.json`:
the best genome of the run folders, re-evaluated on the CPU, as a champion file
(fgrn_warp.champions.making, docs/champions.md). Bad input is exit 2 and writes nothing."""

from __future__ import annotations

from fgrn_warp.cli_arguments import add_backend, add_fgrn_set, fgrn_options
from fgrn_warp.errors import ConfigError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "champion", help="the best genome of run folders, re-evaluated on the CPU, as a regression champion file"
    )
    p.add_argument("run_dirs", metavar="RUN_DIR", nargs="+", help="run folders of one robot (all their runs compete)")
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.json",
        help="the path of the champion file to write (the packaged ones are in the checkout's assets/champions/, "
        "e.g. assets/champions/quadruped.json; the regression reads those)",
    )
    p.add_argument(
        "--provenance", metavar="TEXT", help="where the champion comes from, in words (default: the folders)"
    )
    add_fgrn_set(p, "the re-evaluation (default: the rules the run folder evolved under)")
    p.add_argument(
        "--candidates",
        type=int,
        default=1,
        metavar="N",
        help="try the N best genomes in order and take the first sound as a reference (world spread within 5 %% "
        "and 30°); none sound is an error (default 1: the best, with a warning if it is not sound)",
    )
    add_backend(p, "the run folder's")
    p.set_defaults(run=cmd_champion)


def cmd_champion(args) -> int:
    from fgrn_warp.champions.making import make_champion, pick_best, read_candidates
    from fgrn_warp.champions.record import check_out_path, write_champion
    from fgrn_warp.devices import init_warp

    check_out_path(args.out)
    if args.candidates < 1:
        raise ConfigError(f"--candidates must be at least 1, got {args.candidates}")
    options = None
    if args.fgrn_set:  # on the rules of the run folder the champion comes from
        options = fgrn_options(args.fgrn_set, pick_best(read_candidates(args.run_dirs)).config.fgrn)
    init_warp("cpu")
    record = make_champion(
        args.run_dirs, provenance=args.provenance, options=options, candidates=args.candidates, backend=args.backend
    )
    path = write_champion(record, args.out)
    print(
        f"wrote {path}: {record.robot}, cpu velocity {record.cpu_velocity:.6f} m/s "
        f"(run recorded {record.source.velocity:.6f} m/s on {record.source.device}), "
        f"tolerance ±{100 * record.regression.tolerance:.2f} %"
    )
    return 0
