"""Command line: `python -m fgrn_warp <command> …` (see `--help`).

This module only composes: each package's `cli` registers its own commands
(`add_parser(subparsers)`), imported here by name, so a command that cannot be
imported stops the command line instead of vanishing from it. What several commands
share is in `fgrn_warp.cli_arguments`."""

from __future__ import annotations

import argparse
import errno
import signal
import sys
import threading
from pathlib import Path

from fgrn_warp.catalogue import cli as catalogue_cli
from fgrn_warp.champions import cli as champions_cli
from fgrn_warp.errors import FgrnError, WorkerError
from fgrn_warp.evo import cli as evo_cli
from fgrn_warp.experiments import cli as experiments_cli
from fgrn_warp.fgrn import cli as fgrn_cli
from fgrn_warp.folders import write_failure
from fgrn_warp.replay import cli as replay_cli
from fgrn_warp.report import cli as report_cli
from fgrn_warp.robot import cli as robot_cli
from fgrn_warp.sim import cli as sim_cli

# The packages' commands, in the order `--help` lists them.
COMMANDS = (
    catalogue_cli,  # list
    fgrn_cli,  # trace, raster
    robot_cli,  # robot show, robot drive
    sim_cli,  # evaluate
    evo_cli,  # evolve, resume
    report_cli,  # report, reevaluate
    replay_cli,  # replay
    experiments_cli,  # ablate, failure
    champions_cli,  # champion
)

# The stack a result depends on, as `--version` names it: (name, distribution).
VERSION_STACK = (
    ("fgrn_warp", "fgrn_warp"),
    ("Warp", "warp-lang"),
    ("Newton", "newton"),
    ("MuJoCo", "mujoco"),
    ("MuJoCo-Warp", "mujoco-warp"),
)


def version_text() -> str:
    """`fgrn_warp 0.2.0, Warp 1.19.0, …`: the versions the manifest of a run records (one source)."""
    from fgrn_warp.provenance import package_versions

    versions = package_versions()
    return ", ".join(f"{name} {versions[dist] or 'not installed'}" for name, dist in VERSION_STACK)


class _VersionAction(argparse.Action):
    def __init__(self, option_strings, dest, help=None):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


class OneLineParser(argparse.ArgumentParser):
    """argparse's parser (each command's too: subparsers are of their parent's class) whose
    errors take the project's one-line form, `error: PROG: MESSAGE (see PROG --help)` and
    exit status 2; the usage is for `--help` only."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {one_line(message)} (see {self.prog} --help)\n")


def one_line(message: str) -> str:
    """`message` on one line: its line breaks made spaces."""
    return " ".join(message.split("\n"))


def build_parser() -> argparse.ArgumentParser:
    from fgrn_warp.config import available_experiments

    parser = OneLineParser(
        prog="python -m fgrn_warp",
        description="Fractal gene regulatory networks for ATRON modular robots.",
        epilog=f"packaged experiments: {', '.join(available_experiments())}; `fgrn-warp list` says what each "
        "packaged robot, experiment and champion is",
    )
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="print the versions of fgrn_warp, Warp, Newton, MuJoCo and MuJoCo-Warp (as a run's manifest records them)",
    )
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more of the log on the terminal: -v adds each generation's line (a run folder's log.txt has it all)",
    )
    parser.add_argument(
        "-q",
        "--quiet",
        dest="log_quiet",
        action="count",
        default=0,
        help="less of the log: warnings and errors only, no progress display (a command's results still print)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for commands in COMMANDS:
        commands.add_parser(sub)
    return parser


# What a write meets on a full disk or in a folder it may not write.
WRITE_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS)


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None) -> int:
    from fgrn_warp.logs import console_logging, level_of

    parser = build_parser()
    args = parser.parse_args(argv)
    console_logging(level_of(getattr(args, "verbose", 0), getattr(args, "log_quiet", 0)))

    # SIGTERM (a cluster scheduler's stop, `timeout`, `kill`) ends a command as Ctrl-C does:
    # a run stops with its last checkpoint whole and says how to resume.
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if in_main_thread else None
    try:
        return args.run(args)
    except FgrnError as exc:  # the one place a user error becomes exit status 2
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in WRITE_ERRORS:
            raise
        # A write no writer of the package guards (a figure, a report): one line too.
        print(f"error: {write_failure(exc, Path(exc.filename or '.'))}", file=sys.stderr)
        return 2
    except WorkerError as exc:  # a worker process died or raised: not the input's fault
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
