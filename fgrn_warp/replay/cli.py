"""`python -m fgrn_warp replay GENOME_OR_RUN_DIR …`: replay one evaluation and show it
(GIF / MP4 animation, USD, gait diagram, FGRN picture, Newton's GL viewer).

Everything the command line names is checked before the trial runs, so a bad path or
module name writes nothing."""

from __future__ import annotations

import time
from pathlib import Path

from fgrn_warp.errors import ConfigError

OUTPUT_SUFFIXES = {
    "gif": (".gif",),
    "mp4": (".mp4",),
    "usd": (".usd", ".usda", ".usdc"),
    "gait": (".png",),
    "fgrn": (".png",),
}


def add_parser(subparsers) -> None:
    from fgrn_warp.cli_arguments import add_backend, add_failure_time, add_fgrn_set, optional_bool, seconds_arg

    p = subparsers.add_parser("replay", help="replay one evaluation: animation, USD, gait diagram, FGRN picture")
    p.add_argument(
        "source",
        metavar="GENOME_OR_RUN_DIR",
        help="a run folder (its best run's best.json under its config), a champion file or a packaged champion's "
        "name (e.g. quadruped), or a genome file (needs --robot)",
    )
    p.add_argument(
        "--robot", help="a packaged robot (e.g. quadruped) or the path of a robot .yaml file (genome files only)"
    )
    p.add_argument(
        "--run",
        dest="run_number",
        type=int,
        metavar="N",
        help="replay run N's best.json of a run folder (default: the best run)",
    )
    p.add_argument("--failed", nargs="+", metavar="MODULE", help="modules that fail (default: the run folder's)")
    add_failure_time(p)
    p.add_argument("--seconds", type=seconds_arg, help="trial length (default: the run folder's trial, else 50)")
    p.add_argument(
        "--tilt",
        action=optional_bool(),
        default=None,
        help="give the cells the tilt input (default: the run folder's / best.json's setting, on for crawlers)",
    )
    p.add_argument("--device", default="cpu", help="Warp device (default cpu: MuJoCo C, fastest for one robot)")
    p.add_argument(
        "--gif",
        metavar="FILE.gif",
        nargs="?",
        const="",
        help="write the 3-D animation (default name: the source's, .gif) and a PNG of its last frame",
    )
    p.add_argument(
        "--mp4",
        metavar="FILE.mp4",
        nargs="?",
        const="",
        help="write the animation as MP4 (needs ffmpeg on PATH; default name: the source's, .mp4)",
    )
    p.add_argument(
        "--flat",
        action="store_true",
        help="animate the flat top and side views instead of 3-D (the fallback where no OpenGL works)",
    )
    p.add_argument("--usd", metavar="FILE.usd", help="write a USD stage through Newton's ViewerUSD (needs usd-core)")
    p.add_argument("--gait", metavar="FILE.png", help="write the gait diagram: commands, hinge angles, COM path")
    p.add_argument("--fgrn", metavar="FILE.png", help="write the FGRN picture: proteins, gene activity, concentrations")
    p.add_argument(
        "--viewer", choices=("gl",), help="play the replay in Newton's interactive GL viewer (needs a display)"
    )
    add_fgrn_set(p, "the replay (default: the rules the run folder or champion evolved under)")
    add_backend(p, "the simulation the run folder, champion or best.json records, else the device's default")
    p.set_defaults(run=cmd_replay)


def _default_names(args) -> None:
    """`--gif` / `--mp4` without a name: the source's name in the current folder."""
    stem = Path(args.source).resolve().name if Path(args.source).is_dir() else Path(args.source).stem
    for key in ("gif", "mp4"):
        if getattr(args, key) == "":
            setattr(args, key, f"{stem}.{key}")


def cmd_replay(args) -> int:
    from fgrn_warp.replay import animation, viewers
    from fgrn_warp.replay.record import check_output, record, replay_source

    _default_names(args)
    outputs = {key: check_output(getattr(args, key), f"--{key}", suffixes) for key, suffixes in OUTPUT_SUFFIXES.items()}
    movie = outputs["gif"] or outputs["mp4"]
    # The still of the last frame sits beside the animation: FILE.gif -> FILE.png.
    outputs["still"] = check_output(movie.with_suffix(".png"), "--gif/--mp4", (".png",)) if movie else None
    paths = [p for p in outputs.values() if p is not None]
    if len(set(paths)) != len(paths):
        raise ConfigError(
            "two outputs name the same file (the animation's still is FILE.png beside FILE.gif/.mp4); give each its own"
        )
    if outputs["mp4"]:
        animation.check_mp4_support()
    if outputs["usd"]:
        viewers.check_usd_support()
    if args.viewer == "gl":
        viewers.check_gl_support()
    from fgrn_warp.cli_arguments import fgrn_options

    source = replay_source(
        args.source,
        robot=args.robot,
        run=args.run_number,
        seconds=args.seconds,
        failed=args.failed,
        tilt=args.tilt,
        options=lambda recorded: fgrn_options(args.fgrn_set, recorded),
        failure_at_s=args.failed_at_s,
        backend=args.backend,
    )
    start = time.perf_counter()
    replay = record(source, device=args.device)
    _print_summary(replay, time.perf_counter() - start)

    if outputs["gif"] or outputs["mp4"]:
        start = time.perf_counter()
        n, shown = animation.write_animation(
            replay, gif=outputs["gif"], mp4=outputs["mp4"], still=outputs["still"], view="flat" if args.flat else "3d"
        )
        for key in ("gif", "mp4"):
            if outputs[key]:
                print(
                    f"wrote {outputs[key]} ({n} frames, {shown}, {replay.frame_dt:g} s of the trial each, "
                    f"{time.perf_counter() - start:.1f} s)"
                )
        print(f"wrote {outputs['still']} (the last frame)")
    if outputs["usd"]:
        viewers.write_usd(replay, outputs["usd"])
        print(f"wrote {outputs['usd']} ({len(replay.body_q)} time samples)")
    if outputs["gait"]:
        from fgrn_warp.replay.gait import write_gait

        print(f"wrote {write_gait(replay, outputs['gait'])}")
    if outputs["fgrn"]:
        from fgrn_warp.replay.fgrn_picture import write_fgrn_picture

        print(f"wrote {write_fgrn_picture(replay, outputs['fgrn'])}")
    if args.viewer == "gl":
        viewers.open_gl(replay)
    if not paths and not args.viewer:
        print("(nothing written: add --gif, --mp4, --usd, --gait, --fgrn or --viewer gl)")
    return 0


def _print_summary(replay, seconds: float) -> None:
    from fgrn_warp.sim.cli import COMMAND_NAMES

    src = replay.source
    failed = [n for n, f in zip(replay.module_names, replay.failed) if f]
    print(
        f"{src.label}: robot {replay.morph.spec.name}, {len(src.genome)} genes, {replay.trial.decisions} decisions, "
        f"device {replay.device}, {replay.engine}"
        + (f", failed: {', '.join(failed)}" if failed else "")
        + f" ({seconds:.1f} s)"
    )
    width = max(len(n) for n in replay.module_names)
    for m, name in enumerate(replay.module_names):
        print(f"{name:>{width}}  " + "".join(COMMAND_NAMES[int(c)] for c in replay.commands[:, m]))
    if not replay.valid:
        print(f"invalid: {replay.reason}")
    recorded = "" if src.recorded_velocity is None else f" (run folder: {src.recorded_velocity:.6f})"
    print(f"velocity: {replay.velocity:.6f} m/s{recorded}")
