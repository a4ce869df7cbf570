"""The package's four error classes; no module defines another.

- `FgrnError`: the base of every error a user's input can cause (a `ValueError`, so a
  caller's `except ValueError` keeps working).
- `ConfigError`: bad input, named in the message by its file (or flag), item and field:
  an experiment or simulation config, a robot, genome or champion file, FGRN options,
  a command-line argument, a device, what a replay or trace is asked for.
- `RunFolderError`: a run folder or an Experiment 2 folder that cannot be read,
  resumed or converted (missing, incomplete, corrupt, changed or from another version;
  `migrate_advice` says how to convert the oldest format).
- `WorkerError`: a worker process or Ray task that died or raised while evaluating a
  batch. Not an `FgrnError`, since the input is not at fault: a caller's
  `except FgrnError` (or `except ValueError`) never takes a crashed worker for bad input.

The command line (`fgrn_warp.cli.main`) is the one place that turns an `FgrnError`
into `error: …` and exit status 2, and a `WorkerError` into `error: …` and exit status
1 (`evolve` and `resume` add how to resume); everything else lets them rise.
"""

from __future__ import annotations


class FgrnError(ValueError):
    """Bad user input (or a missing resource the user asked for), reported as
    `error: <message>` with exit status 2."""


class ConfigError(FgrnError):
    """A file, value or argument that cannot be used; the message names the file (or
    flag), the item and the field."""


class RunFolderError(FgrnError):
    """A run folder or Experiment 2 folder that is missing, incomplete, corrupt, changed
    since it was written or from another version."""


class WorkerError(RuntimeError):
    """A worker process or Ray task died or raised while evaluating a batch."""


def migrate_advice(folder) -> str:
    """The fix a RunFolderError gives for `folder`, of a format from before a run
    folder's state was one file (`fgrn-run/1`): a one-off script of fgrn_warp's
    repository, tools/migrate.py, not a command of the package."""
    return f"convert it once, in a clone of fgrn_warp's repository: python tools/migrate.py {folder}"


__all__ = ["ConfigError", "FgrnError", "RunFolderError", "WorkerError", "migrate_advice"]
