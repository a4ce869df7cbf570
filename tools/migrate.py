"""Run folders and Experiment 2 folders written before a folder's state was one file
(checkpoint format `fgrn-run/1`), converted in place, once (docs/runs.md):

    python tools/migrate.py FOLDER…

Not part of the package (the package's `migrate` command up to 0.2.0): a one-off
conversion of an old format, which the package's readers refuse with a line saying to
run this.

A run folder then kept its state in four files (config.yaml, manifest.json, a
checkpoint of format `fgrn-run/1`, initial_population.json) and Experiment 2 its record
with absolute paths (`fgrn-experiment2/1`). Here the state (`fgrn_warp.evo.state`) is
made from them, checked as `resume` checks it, and written whole; the other files are
then made from it and initial_population.json goes. Every absolute path is found again
in the tree the folder is in now and written relative (`relocated`). Every folder given
is read and converted in memory before the first write, so a bad one changes nothing;
each write replaces one file whole, and a folder converted already is left as it is,
its derived files made again.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from dataclasses import fields
from pathlib import Path

from fgrn_warp.config import ExperimentConfig, recorded_simulation
from fgrn_warp.errors import ConfigError, FgrnError, RunFolderError
from fgrn_warp.evo import run_folder as rf
from fgrn_warp.evo.evolution import source_populations
from fgrn_warp.evo.state import STATE_FORMAT, EvolutionState, new_state
from fgrn_warp.experiments.record import FORMAT, OLD_FORMAT, STATE, Experiment2, check_record, moved_paths
from fgrn_warp.fgrn.genome import Genome
from fgrn_warp.fields import shown
from fgrn_warp.folders import hold
from fgrn_warp.provenance import provenance as current_provenance

INITIAL_POPULATION = "initial_population.json"  # generation 0 of a continuation, before the state held it
HEADER = re.compile(r"# Resolved from (.*?); this file is what the run used\.")


def migrate(folders: list[str | Path]) -> list[str]:
    """Convert `folders` (run folders, Experiment 2 folders); one line each of what was done."""
    plans = [_plan(Path(folder)) for folder in folders]  # everything read and checked first
    lines = []
    for commit in plans:
        lines += commit()
    return lines


def _plan(folder: Path):
    if (folder / STATE).is_file():
        return _plan_experiment2(folder)
    run = _plan_run_folder(folder)
    return lambda: [run()]


def relocated(text: str, folder: Path) -> str:
    """`text` with each absolute path in it found again in the tree `folder` is in now
    (under the nearest folder above it that holds the path's last parts), then written
    relative to `folder` (`fgrn_warp.evo.run_folder.portable`)."""
    here = Path(folder).resolve()

    def found(match) -> str:
        parts = Path(match.group(0)).parts[1:]
        for above in (here, *here.parents):
            for k in range(1, len(parts) + 1):
                if above.joinpath(*parts[-k:]).exists():
                    return str(above.joinpath(*parts[-k:]))
        return match.group(0)

    return rf.portable(rf.ABSOLUTE_PATH.sub(found, text), folder)


def _plan_run_folder(folder: Path):
    """What converting `folder` writes, as a function; nothing is written here."""
    path = rf.RunFolder(folder).checkpoint_path or folder / rf.PLAIN_CHECKPOINT  # an old format's is plain
    old = rf.json_object(path, path.name) if path.is_file() else None
    if old is not None and old.get("format") == STATE_FORMAT:
        state = EvolutionState.read(folder)
        return lambda: _write(folder, state, f"{folder}: in today's format already; its derived files made again")
    if old is not None and (old.get("format"), old.get("kind")) != (rf.RUN_FORMAT, "checkpoint"):
        raise RunFolderError(
            f"{path}: fields 'format', 'kind' are {old.get('format')!r}, {old.get('kind')!r}; migrate converts "
            f"{rf.RUN_FORMAT!r} checkpoints"
        )
    config = rf.read_config(folder)
    lines = (folder / rf.CONFIG).read_text(encoding="utf-8").splitlines()
    manifest = rf.read_json(folder / rf.MANIFEST, "manifest") if (folder / rf.MANIFEST).is_file() else {}
    sessions = manifest.get("sessions", [])
    if not isinstance(sessions, list) or not all(isinstance(s, dict) for s in sessions):
        raise RunFolderError(
            f"{folder / rf.MANIFEST}: field 'sessions' is {shown(sessions)}, expected a list of mappings"
        )
    sessions = [{**s, "command": [relocated(str(a), folder) for a in s.get("command", [])]} for s in sessions]
    done = (folder / rf.GENERATIONS).is_file() or rf.best_paths(folder)
    if old is None and done:
        # A record kept without its state (as some are committed): its paths made relative, nothing else.
        header = relocated(lines[0], folder) if lines and lines[0].startswith("#") else lines[0]
        data = {**manifest, "sessions": sessions}

        def paths_only() -> str:
            rf.atomic_write_text(folder / rf.CONFIG, "\n".join([header, *lines[1:]]) + "\n")
            if manifest:
                rf.atomic_write_json(folder / rf.MANIFEST, data)
            return f"{folder}: no {rf.PLAIN_CHECKPOINT} (a record of its generations alone): its paths made relative"

        return paths_only
    if old is not None:
        missing = [k for k in ("generation", "runs", "history") if k not in old]
        if missing:
            raise RunFolderError(f"{path}: field {missing[0]!r} is missing")
        config = _checkpoint_config(old, config, path)
    match = HEADER.match(lines[0]) if lines else None
    resolved_from = relocated(match.group(1) if match else config.source, folder)
    if config.continue_from is not None:
        source = relocated(config.continue_from.run_folder, folder)
        config = ExperimentConfig.from_dict(
            {**config.to_dict(), "continue_from": {**config.continue_from.to_dict(), "run_folder": source}},
            source=config.source,
        )
    provenance = {k: manifest[k] for k in ("packages", "git", "platform") if k in manifest} or current_provenance()
    if old is None:  # stopped before generation 0 was done: the state it began with
        initial = None if config.continue_from is None else _initial_populations(folder, config)
        state = new_state(config, initial, resolved_from, provenance, tuple(sessions))
    else:
        data = {k: old[k] for k in ("generation", "runs", "history")}
        data |= {"format": STATE_FORMAT, "config": config.to_dict(), "resolved_from": resolved_from}
        data |= {"provenance": provenance, "sessions": sessions, "initial": None}
        data |= {"best_records_simulation": True}  # today's format: each best.json says its simulation
        state = EvolutionState.from_dict(data, str(path))
    return lambda: _write(
        folder, state, f"{folder}: converted (generation {state.generation} of {state.config.ga.generations} done)"
    )


def _write(folder: Path, state: EvolutionState, line: str) -> str:
    state.write(folder)
    (folder / INITIAL_POPULATION).unlink(missing_ok=True)
    return line


def _checkpoint_config(old: dict, config: ExperimentConfig, path: Path) -> ExperimentConfig:
    """The old checkpoint's config: config.yaml's, or one with more generations where
    `resume --generations` stopped between the two (the checkpoint says `extends`)."""
    try:
        saved = ExperimentConfig.from_dict(recorded_simulation(old.get("config")), source=f"{path}: field 'config'")
    except ConfigError as exc:  # a checkpoint's config that cannot be read is a folder that cannot be migrated
        raise RunFolderError(str(exc)) from exc
    shorter = ExperimentConfig.from_dict(
        {**saved.to_dict(), "ga": {**saved.to_dict()["ga"], "generations": config.ga.generations}}, source=str(path)
    )
    if saved != config and not (old.get("extends") == config.ga.generations and shorter == config):
        field, ours, theirs = _first_difference(saved.to_dict(), config.to_dict())
        raise RunFolderError(
            f"{path}: the checkpoint's config differs from {path.parent / rf.CONFIG} in field {field!r} ({ours!r} "
            f"in the checkpoint, {theirs!r} in {rf.CONFIG}); set {rf.CONFIG} back to what the run used"
        )
    return saved


def _first_difference(a, b, prefix: str = ""):
    """(dotted field, a's value, b's value) of the first field where the mappings differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in [*a, *(k for k in b if k not in a)]:
            if a.get(key) != b.get(key):
                return _first_difference(a.get(key), b.get(key), f"{prefix}{key}.")
    return prefix.rstrip("."), a, b


def _initial_populations(folder: Path, config: ExperimentConfig):
    """Generation 0 of a continuation stopped before it was done: its copy, else the
    source's populations read again (as `evolve` does)."""
    path = folder / INITIAL_POPULATION
    if not path.is_file():
        return source_populations(config)
    runs = rf.json_object(path, path.name).get("runs")
    if not isinstance(runs, list) or not all(isinstance(p, list) for p in runs):
        raise RunFolderError(f"{path}: field 'runs' must be a list of populations (lists of genomes), got {runs!r}")
    return [
        [Genome.from_dict(g, f"{path}: field 'runs': run {i} genome {k}", RunFolderError) for k, g in enumerate(p)]
        for i, p in enumerate(runs)
    ]


def _plan_experiment2(folder: Path):
    """Experiment 2's record with its paths relative, and each child run folder there."""
    path = folder / STATE
    data = rf.json_object(path, path.name)
    if data.get("format") == FORMAT:
        record = Experiment2.read(folder)
    elif data.get("format") != OLD_FORMAT:
        raise RunFolderError(f"{path}: field 'format' is {data.get('format')!r}; migrate converts {OLD_FORMAT!r}")
    else:
        check_record(data, path)
        data = moved_paths(data, lambda p: os.path.abspath(folder / relocated(p, folder)))
        record = Experiment2(**{f.name: data[f.name] for f in fields(Experiment2)})
        if any(c.get("folder") is None for c in record.children):
            raise RunFolderError(
                f"{path}: field 'children': a child not begun yet (its 'folder' is null); finish the experiment with "
                "the fgrn_warp that began it, or begin it again"
            )
    children = [folder / c["folder"] for c in record.children if (folder / c["folder"]).is_dir()]
    runs = [_plan_run_folder(child) for child in children]

    def commit() -> list[str]:
        lines = [run() for run in runs]
        rf.atomic_write_json(path, record.to_file(folder))
        return [*lines, f"{folder}: Experiment 2 record in format {FORMAT}, its paths relative"]

    return commit


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", metavar="FOLDER", nargs="+", help="run folders and Experiment 2 folders")
    args = parser.parse_args(argv)
    try:
        with hold(*args.folders):
            for line in migrate(args.folders):
                print(line)
    except FgrnError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
