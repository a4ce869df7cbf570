"""Reading the project's input files (configs, robots, genomes, simulation settings):
text that must be UTF-8, and YAML whose mappings may not repeat a key (PyYAML keeps
the last of two equal keys without a word, so `seed: 1` then `seed: 2` would run seed
2). Every file is read within limits, checked before it is parsed: its size
(`MAX_BYTES`, `MAX_YAML_CHARS`, `MAX_RECORD_BYTES`), its nesting (`MAX_DEPTH`) and, in YAML, the nodes its
aliases add (`MAX_ALIAS_NODES`). A file named `*.gz` is read through gzip, its limit on
what it holds once unpacked.
Errors name the file and the limit and rise as the caller's error class. The packaged files
(robots, experiments, champions) are found here, the one place, with
`importlib.resources`. A leaf module: it imports only `fgrn_warp.errors`."""

from __future__ import annotations

import gzip
import json
import re
import zlib
from importlib import resources
from pathlib import Path

import numpy as np
import yaml
from yaml.constructor import ConstructorError
from yaml.resolver import BaseResolver

from fgrn_warp.errors import FgrnError

# The limits of what a file may hold (issue 46): a file past one is refused, naming it.
MAX_BYTES = 16 * 2**20  # an input file: robot, config, genome, champion (a genome of MAX_GENES genes is ~8 MB)
MAX_YAML_CHARS = 2 * 2**20  # a YAML file (PyYAML's safe loader reads ~100 kB/s; a big genome is JSON)
MAX_RECORD_BYTES = 256 * 2**20  # a record fgrn_warp writes: checkpoint.json (~1.4 MB for 10 runs × 50 generations)
MAX_DEPTH = 64  # lists and mappings inside each other (a checkpoint nests 8 deep)
MAX_ALIAS_NODES = 100_000  # the nodes YAML aliases may add to a document (a "billion laughs" adds billions)


def read_text(path: str | Path, what: str, error: type[FgrnError], limit: int = MAX_BYTES) -> str:
    """The UTF-8 text of `path`, at most `limit` bytes (unpacked, for a `*.gz`); an
    unreadable, larger, damaged or non-UTF-8 file is an `error` naming it."""
    path = Path(path)
    try:
        # At most one byte past the limit: /dev/zero has no size to stat, a small .gz may unpack to gigabytes.
        with gzip.open(path, "rb") if path.suffix == ".gz" else open(path, "rb") as f:
            data = f.read(limit + 1)
        if len(data) > limit:
            size = path.stat().st_size
            known = f" ({size} bytes)" if size > limit else ""
            raise error(f"{path}: the {what} is over the limit of {limit} bytes{known}")
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as open() in text mode reads it
    except (gzip.BadGzipFile, EOFError, zlib.error) as exc:  # BadGzipFile is an OSError: caught first
        raise error(f"{path}: not a whole gzip file ({exc}); the {what} is damaged or cut short") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a text file: byte {exc.start} is not UTF-8 ({what})") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping."""


def _mapping(loader: _UniqueKeyLoader, node, deep: bool = False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            twice = key in seen
        except TypeError:  # an unhashable key: the constructor below says so
            continue
        if twice:
            raise ConstructorError(None, None, f"key {key!r} is given twice in one mapping", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def parse_yaml(text: str, source: str | Path, error: type[FgrnError]):
    """The YAML document in `text` (safe types only, no repeated keys, within `MAX_DEPTH`
    and `MAX_ALIAS_NODES`); an `error` naming `source` otherwise."""
    if len(text) > MAX_YAML_CHARS:
        raise error(
            f"{source}: {len(text)} characters of YAML, over the limit of {MAX_YAML_CHARS} (a genome that long: "
            "write it as JSON)"
        )
    try:
        _check_yaml_shape(text, source, error)
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass: safe types only
    except yaml.MarkedYAMLError as exc:  # one line: where, then what
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = "; ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise error(f"{source}: not valid YAML: {where}{what}") from None
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {exc}") from None
    except FgrnError:
        raise
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise error(f"{source}: not valid YAML: {exc}") from None


def _check_yaml_shape(text: str, source, error: type[FgrnError]) -> None:
    """Refuse a document nested deeper than `MAX_DEPTH` or whose aliases add more than
    `MAX_ALIAS_NODES` nodes, from the event stream of libyaml's parser where PyYAML has it
    (25× faster than its own), which keeps a stack: a deep document cannot exhaust Python's
    recursion here, as composing it would. A document libyaml cannot parse (it refuses
    some deep ones itself) is checked again by PyYAML's parser; one neither parses is left
    to the loader, whose error says where."""
    for loader in dict.fromkeys((getattr(yaml, "CSafeLoader", yaml.SafeLoader), yaml.SafeLoader)):
        try:
            _check_yaml_events(yaml.parse(text, Loader=loader), source, error)
            return
        except yaml.YAMLError:
            continue


def _check_yaml_events(events, source, error: type[FgrnError]) -> None:
    depth, count, added = 0, 0, 0
    sizes: dict[str, int] = {}  # each anchor's node count, aliases expanded
    opened: list[tuple[str | None, int]] = []  # the open collections: their anchor and the count before them
    for event in events:
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth, count = depth + 1, count + 1
            if depth > MAX_DEPTH:
                raise error(
                    f"{source}: nested more than {MAX_DEPTH} deep (the limit of lists and mappings in each other)"
                )
            opened.append((event.anchor, count - 1))
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
            anchor, before = opened.pop()
            if anchor is not None:
                sizes[anchor] = count - before
        elif isinstance(event, yaml.ScalarEvent):
            count += 1
            if event.anchor is not None:
                sizes[event.anchor] = 1
        elif isinstance(event, yaml.AliasEvent):
            size = sizes.get(event.anchor, 1)  # an undefined alias: loading says so
            count, added = count + size, added + size
            if added > MAX_ALIAS_NODES:
                raise error(f"{source}: its aliases expand to more than {MAX_ALIAS_NODES} nodes (the limit)")


# A JSON string (its escapes included), and the brackets that nest.
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_OPENING, _CLOSING = b"[{", b"]}"


def parse_json(text: str, source: str | Path, error: type[FgrnError], what: str = ""):
    """The JSON document in `text`, nested at most `MAX_DEPTH` deep; an `error` naming
    `source` otherwise. NaN and infinities are read as Python reads them, for the reader's
    field checks to name the field (`fgrn_warp.fields`: a number of a file is finite)."""
    _check_json_depth(text, source, error)
    try:
        return json.loads(text)
    except ValueError as exc:  # json.JSONDecodeError, or an integer of more digits than Python converts
        raise error(f"{source}: {f'unreadable {what}, ' if what else ''}not valid JSON: {exc}") from None


def _check_json_depth(text: str, source, error: type[FgrnError]) -> None:
    """Refuse JSON nested deeper than `MAX_DEPTH` (json's decoder recurses: 100 000 deep
    is a RecursionError), counting the brackets outside strings."""
    brackets = np.frombuffer(_JSON_STRING.sub("", text).encode("utf-8", "replace"), dtype=np.uint8)
    opening = np.isin(brackets, np.frombuffer(_OPENING, np.uint8))
    closing = np.isin(brackets, np.frombuffer(_CLOSING, np.uint8))
    depth = np.cumsum(opening.astype(np.int64) - closing)
    if depth.size and depth.max() > MAX_DEPTH:
        raise error(f"{source}: nested more than {MAX_DEPTH} deep (the limit of lists and objects in each other)")


def read_json_file(path: str | Path, what: str, error: type[FgrnError], limit: int = MAX_BYTES):
    """The JSON document of file `path` (`read_text`, then `parse_json`)."""
    return parse_json(read_text(path, what, error, limit), path, error, what)


# ---- the packaged files ------------------------------------------------------------------

# What assets/ holds: each kind of packaged file and its suffix.
ASSET_KINDS = {"robots": ".yaml", "experiments": ".yaml", "champions": ".json"}


def asset_dir(kind: str) -> Path:
    """The folder of the packaged `kind` ("robots", "experiments", "champions"): the
    package's `assets/` (in a checkout a link to the top-level assets/, in a wheel a copy),
    so it is found wherever pip put the package and from any working directory."""
    if kind not in ASSET_KINDS:
        raise ValueError(f"no packaged files of kind {kind!r}; kinds: {', '.join(ASSET_KINDS)}")
    # pip installs a package as files, so the resource is a real folder (never a zip member).
    return Path(str(resources.files("fgrn_warp").joinpath("assets", kind))).resolve()


def asset_names(kind: str) -> list[str]:
    """The names of the packaged files of `kind` (file names without the suffix), sorted."""
    suffix = ASSET_KINDS[kind]
    return sorted(p.name.removesuffix(suffix) for p in asset_dir(kind).glob(f"*{suffix}"))


def packaged_file(kind: str, name: str) -> Path | None:
    """The packaged file of `kind` called `name` (e.g. the robot 'quadruped'), or None."""
    if not name or Path(name).name != name:  # a path is not a packaged name
        return None
    path = asset_dir(kind) / f"{name}{ASSET_KINDS[kind]}"
    return path if path.is_file() else None


__all__ = [
    "ASSET_KINDS",
    "MAX_ALIAS_NODES",
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_RECORD_BYTES",
    "MAX_YAML_CHARS",
    "asset_dir",
    "asset_names",
    "packaged_file",
    "parse_json",
    "parse_yaml",
    "read_json_file",
    "read_text",
]
