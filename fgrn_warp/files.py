"""Reading the project's input files (configs, robots, genomes, simulation settings):
text that must be UTF-8, and YAML whose mappings may not repeat a key (PyYAML keeps
the last of two equal keys without a word, so `seed: 1` then `seed: 2` would run seed
2). Errors name the file and rise as the caller's error class. The packaged files
(robots, experiments, champions) are found here, the one place, with
`importlib.resources`. A leaf module: it imports only `fgrn_warp.errors`."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import yaml
from yaml.constructor import ConstructorError
from yaml.resolver import BaseResolver

from fgrn_warp.errors import FgrnError


def read_text(path: str | Path, what: str, error: type[FgrnError]) -> str:
    """The UTF-8 text of `path`; an unreadable or non-UTF-8 file is an `error` naming it."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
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
    """The YAML document in `text` (safe types only, no repeated keys); an `error`
    naming `source` otherwise."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass: safe types only
    except yaml.MarkedYAMLError as exc:  # one line: where, then what
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        what = "; ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise error(f"{source}: not valid YAML: {where}{what}") from None
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {exc}") from None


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


__all__ = ["ASSET_KINDS", "asset_dir", "asset_names", "packaged_file", "parse_yaml", "read_text"]
