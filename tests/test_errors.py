"""The package's errors (fgrn_warp/errors.py): four classes and no other, each module's
bad input raised as one of them, and the command line's one handler for each."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pytest

import fgrn_warp
from fgrn_warp.cli import main
from fgrn_warp.errors import ConfigError, FgrnError, RunFolderError, WorkerError


def _modules():
    """Every module of the package but `__main__` (importing it runs the command line)."""
    names = [m.name for m in pkgutil.walk_packages(fgrn_warp.__path__, "fgrn_warp.") if m.name != "fgrn_warp.__main__"]
    return [importlib.import_module(name) for name in names]


def test_the_package_defines_exactly_four_error_classes():
    defined = {
        f"{obj.__module__}.{obj.__qualname__}"
        for module in _modules()
        for obj in vars(module).values()
        if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__.startswith("fgrn_warp")
    }
    assert defined == {
        f"fgrn_warp.errors.{name}" for name in ("FgrnError", "ConfigError", "RunFolderError", "WorkerError")
    }


def test_bad_input_is_a_value_error_and_a_failed_worker_is_not():
    assert issubclass(FgrnError, ValueError)  # callers' `except ValueError` keep working
    assert issubclass(ConfigError, FgrnError) and issubclass(RunFolderError, FgrnError)
    assert not issubclass(ConfigError, RunFolderError) and not issubclass(RunFolderError, ConfigError)
    assert issubclass(WorkerError, RuntimeError) and not issubclass(WorkerError, FgrnError)


@pytest.mark.parametrize(
    "error",
    [ConfigError("a.yaml: field 'seed' must be an integer, got 'x'"), RunFolderError("runs/x: no such run folder")],
)
def test_the_command_line_reports_bad_input_as_one_line_and_status_2(monkeypatch, capsys, error):
    def fail(args):
        raise error

    monkeypatch.setattr("fgrn_warp.cli.build_parser", lambda: _Parser(fail))
    assert main([]) == 2
    assert capsys.readouterr().err == f"error: {error}\n"


def test_the_command_line_reports_a_failed_worker_as_one_line_and_status_1(monkeypatch, capsys):
    def fail(args):
        raise WorkerError("an evaluation worker process died (killed)")

    monkeypatch.setattr("fgrn_warp.cli.build_parser", lambda: _Parser(fail))
    assert main([]) == 1
    assert capsys.readouterr().err == "error: an evaluation worker process died (killed)\n"


class _Parser:
    """A parser whose only command is `run`."""

    def __init__(self, run):
        self.run = run

    def parse_args(self, argv):
        return type("Args", (), {"run": staticmethod(self.run)})()
