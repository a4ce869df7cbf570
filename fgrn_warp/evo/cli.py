"""The `evolve` and `resume` commands. `add_parser(subparsers)` registers
them on the main parser (`fgrn_warp.cli` lists this module in `COMMANDS`); each
sets `run`, a handler taking the parsed arguments and returning the exit status (bad
input rises as an `FgrnError`, which `fgrn_warp.cli.main` reports with exit status 2).

This is where an evolution is composed: the evaluator (`fgrn_warp.evaluators`) and
the listeners (`fgrn_warp.evo.listeners`: the checkpoint, the progress display, the
report and the champion's media)."""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack
from pathlib import Path

from fgrn_warp.cli_arguments import add_workers, generation_arg, positive_arg, seconds_arg, seed_arg
from fgrn_warp.config import (
    available_experiments,
    experiment_path,
    load_config,
    read_config_mapping,
    with_trial_seconds,
)
from fgrn_warp.errors import ConfigError, FgrnError, WorkerError
from fgrn_warp.evo.listeners import Checkpointer, Listener
from fgrn_warp.folders import check_out_folder, check_writable, hold
from fgrn_warp.logs import log


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "evolve",
        help="evolve controllers for a robot (or several side by side); writes a run folder each under --out",
    )
    p.add_argument(
        "experiments",
        metavar="ROBOT_OR_CONFIG",
        nargs="+",
        help=f"a packaged experiment ({', '.join(available_experiments())}; `fgrn-warp list` says what each "
        f"is), 'all' for {', '.join(ALL_EXPERIMENTS)}, or the path of a config file (relative to the current "
        "directory); several run side by side in one process (on a GPU each robot's batches on its own CUDA "
        "stream), each in its own run folder with the result it gives alone",
    )
    p.add_argument("--seed", type=seed_arg, help="base seed; run i uses SeedSequence(seed, spawn_key=(i,))")
    p.add_argument("--runs", type=positive_arg, help="independent runs, evaluated together")
    p.add_argument("--generations", type=positive_arg, help="generations including the initial population (paper: 50)")
    p.add_argument(
        "--pop", type=positive_arg, help="population size P (children scale with it unless --children is given)"
    )
    p.add_argument("--children", type=positive_arg, help="children per generation K")
    p.add_argument("--device", help="Warp device, e.g. cpu or cuda:0")
    p.add_argument(
        "--out",
        default="runs",
        help="folder that receives the run folder (default: runs/ in the current directory, made if missing)",
    )
    p.add_argument("--trial-seconds", type=seconds_arg, help="trial length in seconds (decisions follow)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field, e.g. --set ga.mutation_rate=0.02 (repeatable)",
    )
    _run_options(p)
    p.set_defaults(run=cmd_evolve)

    p = subparsers.add_parser(
        "resume", help="continue an interrupted run folder to the result an uninterrupted run gives"
    )
    p.add_argument(
        "run_dirs", metavar="RUN_DIR", nargs="+", help="run folders; several resume side by side, as evolve runs them"
    )
    p.add_argument("--device", help="Warp device for the rest of the run")
    p.add_argument(
        "--generations",
        type=generation_arg,
        metavar="N",
        help="extend the run, finished or not, to N generations in all (the result of an N-generation run)",
    )
    _run_options(p)
    p.set_defaults(run=cmd_resume)


def _run_options(p) -> None:
    add_workers(p)
    p.add_argument(
        "--stop-after", type=generation_arg, metavar="GEN", help="stop after generation GEN (resume continues)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--no-media",
        dest="media",
        action="store_false",
        help="leave out the champion's gait diagram, FGRN picture and animation at the end (a third of a quick "
        "run's time); make them later with: fgrn-warp replay RUN_DIR --gait … --fgrn … --gif …",
    )


# What `evolve all` (and `make evolve ROBOT=all`, which passes `all` on) runs: Experiment 1's
# three robots, the crawler the project's (both arms down, on Newton's Featherstone).
ALL_EXPERIMENTS = ("two_wheeler", "quadruped", "crawler")


def all_experiments() -> list[str]:
    """The experiments of `evolve all`, in the order they run."""
    return list(ALL_EXPERIMENTS)


def experiment_names(names: list[str]) -> list[str]:
    """The experiments of `evolve`'s arguments, 'all' expanded; one given twice is an error."""
    expanded = [n for name in names for n in (all_experiments() if name == "all" else (name,))]
    twice = sorted({n for n in expanded if expanded.count(n) > 1})
    if twice:
        raise ConfigError(f"evolve: experiment {twice[0]!r} given twice; each experiment runs once per command")
    return expanded


def config_from_args(args, experiment: str):
    """The experiment config with the command line's overrides applied."""
    path = experiment_path(experiment)
    flags = {
        "seed": args.seed,
        "runs": args.runs,
        "device": args.device,
        "ga.generations": args.generations,
        "ga.population": args.pop,
        "ga.children": args.children,
    }
    values = {k: v for k, v in flags.items() if v is not None}
    if getattr(args, "workers", None) is not None:
        values["evaluation.workers"] = args.workers
    if args.pop is not None and args.children is None:
        # Keep the file's K/P ratio (16/20), so `make evolve POP=10` is a valid GA.
        ga = read_config_mapping(path).get("ga")
        ga = ga if isinstance(ga, dict) else {}  # not a section: the config's check says so
        population, children = ga.get("population", 20), ga.get("children", 16)
        if isinstance(population, int) and isinstance(children, int) and population > 0:
            values["ga.children"] = max(1, min(args.pop, round(args.pop * children / population)))
    config = load_config(path, args.set, values)
    if args.trial_seconds is not None:
        config = with_trial_seconds(config, args.trial_seconds)
    return config


def cmd_evolve(args, evaluator=None) -> int:
    """`evaluator` replaces the episode evaluator (tests: a synthetic landscape; a
    function of the config where several experiments run)."""
    from fgrn_warp.evo.evolution import start_evolution

    names = experiment_names(args.experiments)
    # Every config and evaluator is checked and built, and --out found writable, before any
    # run folder is written; each folder is held (fgrn_warp.folders) while the run writes it.
    configs = [config_from_args(args, name) for name in names]
    check_out_folder(args.out)
    if evaluator is None:
        from fgrn_warp.evaluators import make_evaluator

        evaluators = [make_evaluator(config) for config in configs]
    else:
        evaluators = [evaluator(config) if callable(evaluator) else evaluator for config in configs]
    with ExitStack() as held:
        evolutions = []
        for config, ev in zip(configs, evaluators):
            evolutions.append(start_evolution(config, args.out, ev, argv=sys.argv))
            held.enter_context(hold(evolutions[-1].folder))
        if len(evolutions) == 1:
            args.experiment = names[0]  # for the quick-look hint
        return _run(evolutions, args)


def cmd_resume(args, evaluator=None) -> int:
    if evaluator is None:
        from fgrn_warp.evaluators import make_evaluator

        def build(config):
            return make_evaluator(config, args.workers)
    else:

        def build(config):
            return evaluator

    # Every folder is held (and an Experiment 2 folder around one), read, checked and found
    # writable before any evaluator is built; nothing is written before the first
    # generation is done.
    with hold(*args.run_dirs, *experiment_folders(args.run_dirs)):
        return _resume(args, build)


def experiment_folders(run_dirs) -> list[Path]:
    """The Experiment 2 folders that hold any of `run_dirs` (its child runs)."""
    return [Path(d).parent for d in run_dirs if (Path(d).parent / "experiment2.json").is_file()]


def _resume(args, build) -> int:
    from fgrn_warp.evaluators import close_evaluators
    from fgrn_warp.evo.evolution import resume_evolution

    generations = getattr(args, "generations", None)
    read = [resume_evolution(folder, generations=generations) for folder in args.run_dirs]
    if len({e.folder.resolve() for e in read}) != len(read):
        raise ConfigError("resume: a run folder was given twice")
    for evolution in read:
        check_writable(evolution.folder)
    stop = getattr(args, "stop_after", None)
    for evolution in read:
        last = evolution.config.ga.generations
        if stop is not None and evolution.generation < last and stop < evolution.generation:
            raise ConfigError(
                f"{evolution.folder}: --stop-after {stop}, but generations 0..{evolution.generation - 1} are done "
                f"already; give a generation of {evolution.generation}..{last - 1}"
            )
    evolutions = []
    try:
        for folder in args.run_dirs:
            evolutions.append(resume_evolution(folder, build, args.device, sys.argv, generations))
    except BaseException:
        close_evaluators(e.evaluator for e in evolutions)
        raise
    return _run(evolutions, args)


def run_listeners(progress=None, media: bool = True) -> list[Listener]:
    """What an `evolve` or `resume` does around the evolution: the checkpoint after each
    generation, the progress display (if any), and at the end the run's report and,
    unless `media` is off (`--no-media`), the champion's media."""
    from fgrn_warp.replay.champion import ChampionMedia
    from fgrn_warp.report.run_report import RunReport

    listeners = [Checkpointer(), *([progress] if progress is not None else []), RunReport()]
    return listeners + ([ChampionMedia()] if media else [])


def _run(evolutions: list, args) -> int:
    """Run one evolution, or several side by side (`fgrn_warp.evo.cohort.run_side_by_side`),
    with the command's listeners; a folder resumed after its last generation only gets
    its report."""
    from fgrn_warp.evo.cohort import run_side_by_side
    from fgrn_warp.evo.progress import EvolutionProgress
    from fgrn_warp.logs import close_folder_log, ensure_console, folder_log

    ensure_console()
    from fgrn_warp.evo.run_folder import portable

    # Each run folder's log.txt for this sitting, its paths relative to the folder as in every record.
    logs = [folder_log(e.folder, lambda text, folder=e.folder: portable(text, folder)) for e in evolutions]
    try:
        return _run_logged(evolutions, args, EvolutionProgress, run_side_by_side)
    finally:
        for handler in logs:
            close_folder_log(handler)


def _run_logged(evolutions: list, args, progress_display, run_side_by_side) -> int:
    for e in evolutions:
        if e.complete:
            log.info(f"{e.config.name}: already complete; writing its report ({e.folder})", extra={"folder": e.folder})
        else:
            log.info(_describe(e), extra={"folder": e.folder})
    running = [e for e in evolutions if not e.complete]
    shown = not args.quiet and not getattr(args, "log_quiet", 0) and bool(running)
    try:
        with progress_display(running, enabled=shown) as progress:
            look = _quick_look(args, running[0].evaluator) if len(running) == 1 else None
            estimates = {e.folder: WallTimeEstimate(e, quick_look=look) for e in running}
            progress.estimate = lambda e: estimates[e.folder]
            listeners = [*run_listeners(progress, getattr(args, "media", True)), GenerationLog()]
            run_side_by_side(evolutions, listeners, stop_after=args.stop_after)
    except KeyboardInterrupt:
        # The checkpoint of each evolution's last finished generation is on disk, whole.
        print(f"interrupted; continue with: python -m fgrn_warp resume {_open_folders(evolutions)}", file=sys.stderr)
        log.debug(f"interrupted; continue with: python -m fgrn_warp resume {_open_folders(evolutions)}")
        return 130
    except WorkerError as exc:
        print(f"error: {exc}; continue with: python -m fgrn_warp resume {_open_folders(evolutions)}", file=sys.stderr)
        log.debug(f"error: {exc}")
        return 1
    except FgrnError as exc:  # a write that failed (a full disk, …): each last checkpoint is whole
        folders = _open_folders(evolutions)
        hint = f"; continue with: python -m fgrn_warp resume {folders}" if folders else ""
        print(f"error: {exc}{hint}", file=sys.stderr)
        return 2
    finally:
        from fgrn_warp.evaluators import close_evaluators

        close_evaluators(e.evaluator for e in evolutions)
    for e in evolutions:
        if e.complete:
            log.info(f"done: {e.folder / 'summary.md'}", extra={"folder": e.folder})
        else:
            log.info(
                f"{e.config.name}: stopped after generation {e.generation - 1}; continue with: python -m fgrn_warp "
                f"resume {e.folder}",
                extra={"folder": e.folder},
            )
    return 0


class GenerationLog(Listener):
    """Each generation's line into the log (a run folder's log.txt; the terminal with -v)."""

    def generation(self, evolution, stats) -> None:
        from fgrn_warp.evo.progress import generation_words

        best = max(s.best for s in stats)
        mean = sum(s.mean for s in stats) / len(stats)
        log.debug(
            f"{evolution.config.name} {generation_words(evolution)}: best {best:.4f}, mean {mean:.4f}, "
            f"{stats[0].evaluations_per_s:,.1f} eval/s",
            extra={"folder": evolution.folder},
        )

    def finished(self, evolution) -> None:
        log.debug(f"{evolution.config.name}: finished; report and media next", extra={"folder": evolution.folder})


def _open_folders(evolutions) -> str:
    return " ".join(str(e.folder) for e in evolutions if not e.complete)


def _describe(evolution) -> str:
    config, evaluator = evolution.config, evolution.evaluator
    backend = getattr(evaluator, "backend_name", None)
    return (
        f"{config.name}: {config.runs} runs × {config.ga.generations} generations ({config.ga.evaluations} "
        f"evaluations each) on {evaluator.device_name}"
        + (f" with {backend}" if backend else "")
        + f"; FGRN rules: {config.fgrn.describe()}\nrun folder: {evolution.folder}"
    )


class WallTimeEstimate:
    """After the first generation of a sitting: the estimated wall time of the rest,
    from that generation's timing (generation 0 evaluates P genomes per run, later
    ones K); on a CPU, past `QUICK_LOOK_S`, also the command for a quick look."""

    QUICK_LOOK_S = 30 * 60

    def __init__(self, evolution, quick_look: str | None):
        self.began, self.first = time.monotonic(), evolution.generation
        self.quick_look = quick_look
        self.done = False

    def update(self, evolution) -> list[str]:
        if self.done:
            return []
        self.done = True
        ga = evolution.config.ga
        took = time.monotonic() - self.began
        per_generation = took * (ga.children / ga.population if self.first == 0 else 1.0)
        left = per_generation * (ga.generations - evolution.generation)
        lines = [
            f"estimated wall time: {_duration(took + left)} in all, {_duration(left)} left "
            f"(generation {self.first} took {took:.0f} s, compiling included)"
        ]
        if self.quick_look and took + left > self.QUICK_LOOK_S:
            lines.append(
                f"that is long for a CPU: for a quick look, stop (Ctrl-C; resume later) and run {self.quick_look}"
            )
        return lines


def _duration(seconds: float) -> str:
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 90 else f"{minutes // 60} h {minutes % 60:02d} min"


def _quick_look(args, evaluator) -> str | None:
    """The quick-look command on a CPU device (None on a GPU)."""
    if "cuda" in str(getattr(evaluator, "device_name", "")):
        return None
    experiment = getattr(args, "experiment", None)
    if experiment is None:
        return "make evolve RUNS=2 GENERATIONS=10"
    return f"make evolve ROBOT={experiment} RUNS=2 GENERATIONS=10"
