"""What several commands of the command line share: argument types, `--set fgrn.…`
and `--workers` (a bad value is a `fgrn_warp.errors.ConfigError`). The root
`fgrn_warp.cli` and each package's `cli` import these from here; no command module
imports `fgrn_warp.cli`, which only composes them."""

from __future__ import annotations

import argparse
import math

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import parse_workers
from fgrn_warp.fgrn.options import FgrnOptions, options_of_record
from fgrn_warp.fields import shown


def argument_type(name: str, parse, accept, expected: str):
    """An argparse type: `parse` the text (int or float), refused unless `accept`s it,
    with "expected <expected>, got '<text>'"."""

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            value = None
        if value is None or not accept(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {shown(text)}")
        return value

    convert.__name__ = name
    return convert


# The largest values a command takes: past them a run would not end, or not fit in memory.
MAX_SECONDS = 3600.0  # a trial, a drive, a replay (the paper's trials are 50 s)
MAX_COUNT = 1_000_000  # ticks, generations, runs, a population

positive_arg = argument_type("positive_arg", int, lambda v: 0 < v <= MAX_COUNT, f"a positive integer ≤ {MAX_COUNT}")
seed_arg = argument_type("seed_arg", int, lambda v: v >= 0, "an integer ≥ 0")
finite_arg = argument_type("finite_arg", float, math.isfinite, "a finite number")
seconds_arg = argument_type(
    "seconds_arg",
    float,
    lambda v: math.isfinite(v) and 0 < v <= MAX_SECONDS,
    f"a positive number of seconds ≤ {MAX_SECONDS:g}",
)
generation_arg = argument_type("generation_arg", int, lambda v: v >= 0, "a generation number ≥ 0")
failure_time_arg = argument_type(
    "failure_time_arg",
    float,
    lambda v: math.isfinite(v) and 0 <= v <= MAX_SECONDS,
    f"a time in [0, {MAX_SECONDS:g}] seconds after the first decision",
)


def add_failure_time(p) -> None:
    """`--failed-at-s T`: the failed modules fail T seconds into the trial (docs/atron.md §6)."""
    p.add_argument(
        "--failed-at-s",
        type=failure_time_arg,
        metavar="T",
        help="the failed modules fail T s after the first decision, in the middle of the trial (their hinges hold "
        "where they are, their cells stop); default: from the start",
    )


def optional_bool():
    """`--flag/--no-flag`, None where neither is given (the default then comes from a record)."""
    return argparse.BooleanOptionalAction


def add_fgrn_set(p, what: str = "the cells") -> None:
    """`--set fgrn.KEY=VALUE` on a command that runs FGRN cells (docs/model.md, Options)."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="fgrn.KEY=VALUE",
        dest="fgrn_set",
        help=f"an FGRN rule for {what}: fgrn.behavioural_ct_check=true|false, fgrn.command_threshold=θ "
        "(repeatable; default: the rules the genome file was evolved under, else the project's)",
    )


def fgrn_options(sets, base: FgrnOptions | None = None) -> FgrnOptions:
    """`base` (default: the project's rules) with `--set fgrn.KEY=VALUE` applied; a key
    outside `fgrn.` or a bad value is a ConfigError naming it."""
    from fgrn_warp.config import apply_override

    data = {"fgrn": (base or FgrnOptions()).to_dict()}
    for item in sets:
        if not item.startswith("fgrn."):
            raise ConfigError(
                f"--set {item}: this command takes only FGRN rules, fgrn.KEY=VALUE "
                "(fgrn.behavioural_ct_check, fgrn.command_threshold)"
            )
        apply_override(data, item, "--set")
    return FgrnOptions.from_dict(data["fgrn"], source=f"--set {' '.join(sets)}" if sets else "fgrn")


def recorded_options(record: dict | None, source: str = "the genome file's record") -> FgrnOptions | None:
    """The rules a champion or best-of-run record (read from `source`) was evolved under
    (the first rules for one written before the options existed); None for a bare genome."""
    if record is None:
        return None
    return options_of_record(record.get("fgrn"), source)


def engines() -> list[str]:
    """The physics engines `--backend` names (fgrn_warp.sim.config.Backend, `auto` aside)."""
    from fgrn_warp.sim.config import Backend

    return [b.value for b in Backend if b is not Backend.AUTO]


def add_backend(p, default: str = "the engine the genome's record was measured on") -> None:
    """`--backend ENGINE`: the one flag, the same on every command that runs a recorded
    genome again, for an engine other than the record's (fgrn_warp.engines)."""
    p.add_argument(
        "--backend",
        choices=engines(),
        metavar="ENGINE",
        help=f"the physics engine, one of {', '.join(engines())} (default: {default}); the output names the "
        "engine used",
    )


def workers_arg(text: str):
    """--workers: N, 'gpus', 'ray' or 'ray://HOST:PORT' (fgrn_warp.workers)."""
    try:
        return parse_workers(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_workers(p) -> None:
    p.add_argument(
        "--workers",
        type=workers_arg,
        metavar="N|gpus|ray|ray://HOST:PORT",
        help="evaluate each batch over N worker processes or a Ray cluster (default: the config's "
        "evaluation.workers, else 1: on a CPU the default backend steps on evaluation.threads threads, the "
        "cores // workers by default; one per core with the other CPU backends). With --device cuda, N > 1 "
        "puts worker i on card i mod the visible cards, 'gpus' one worker on each card, 'ray' one Ray actor "
        "per GPU of the cluster; the runs are dealt to the cards whole. Results do not depend on it",
    )
