"""The package's log: the `fgrn_warp` logger, shown on the terminal through rich's handler
(plain lines where the output is no terminal: a log file, a pipe, a test), at the level
`-v`/`-q` choose, and written whole into each run folder's `log.txt`. A command's result
(a table, a velocity, JSON) is its output, printed; what it does on the way is logged.
A leaf module: the standard library and rich."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

LOGGER = "fgrn_warp"
LOG_FILE = "log.txt"  # in each run folder, appended to by every evolve and resume
log = logging.getLogger(LOGGER)

_console: list[logging.Handler] = []  # the handler `console_logging` installed, replaced on each call


class _Plain(logging.Formatter):
    """`message`, or `warning: message` from WARNING up (the project's error lines' form)."""

    def format(self, record: logging.LogRecord) -> str:
        message = super().format(record)
        return message if record.levelno < logging.WARNING else f"{record.levelname.lower()}: {message}"


class _Stdout(logging.StreamHandler):
    """Plain lines on whatever `sys.stdout` is when a record comes (a test's capture, a pipe)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stdout
        super().emit(record)


def level_of(verbose: int = 0, quiet: int = 0) -> int:
    """INFO by default; each -v one level down (DEBUG), each -q one up (WARNING, ERROR)."""
    return min(logging.CRITICAL, max(logging.DEBUG, logging.INFO + 10 * (quiet - verbose)))


def console_logging(level: int = logging.INFO) -> logging.Handler:
    """Show the log on this process's standard output from `level` up: rich's handler on
    a terminal, plain lines elsewhere. Replaces the handler of an earlier call."""
    for handler in _console:
        log.removeHandler(handler)
    _console.clear()
    stream = sys.stdout
    if stream.isatty():
        from rich.console import Console
        from rich.logging import RichHandler

        handler: logging.Handler = RichHandler(
            console=Console(file=stream), show_time=False, show_path=False, markup=False, rich_tracebacks=False
        )
    else:
        handler = _Stdout(stream)
        handler.setFormatter(_Plain("%(message)s"))
    handler.setLevel(level)
    handler.addFilter(lambda record: not getattr(record, "file_only", False))  # shown on the terminal already
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)  # the handlers choose; a run folder's log.txt takes everything
    _console.append(handler)
    return handler


def ensure_console() -> None:
    """`console_logging` at INFO unless a command line set its level already (a command
    run without `fgrn_warp.cli.main`, as the tests run some)."""
    if not _console:
        console_logging()


class _OfFolder(logging.Filter):
    """Records about one run folder (`extra={"folder": …}`), and those about none."""

    def __init__(self, folder: Path):
        super().__init__()
        self.folder = Path(folder).resolve()

    def filter(self, record: logging.LogRecord) -> bool:
        folder = getattr(record, "folder", None)
        return folder is None or Path(folder).resolve() == self.folder


class _Rewritten(logging.Formatter):
    def __init__(self, rewrite):
        super().__init__("%(asctime)s %(levelname)s %(message)s")
        self.rewrite = rewrite

    def format(self, record: logging.LogRecord) -> str:
        return self.rewrite(super().format(record))


def folder_log(folder: str | Path, rewrite=lambda text: text) -> logging.Handler:
    """Append every record about `folder` (or about no folder) to its log.txt, with the
    time and level, each line through `rewrite` (e.g. its paths made relative to the
    folder); the caller removes it (`close_folder_log`) when the sitting ends."""
    handler = logging.FileHandler(Path(folder) / LOG_FILE, mode="a", encoding="utf-8")
    handler.setFormatter(_Rewritten(rewrite))
    handler.setLevel(logging.DEBUG)
    handler.addFilter(_OfFolder(folder))
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    return handler


def close_folder_log(handler: logging.Handler) -> None:
    log.removeHandler(handler)
    handler.close()
