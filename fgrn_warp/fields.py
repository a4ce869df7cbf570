"""One validator for every mapping read from a file: its fields checked against a
dataclass that describes them (a settings dataclass, or a private one that says what a
file's item holds).

Each field's annotation gives its type:

- bool, int, float, str, an `Enum`, or one of them `| None`;
- `dict` (a mapping, read further by the caller), `typing.Any` (anything: the caller
  reads it);
- `list[X]` or `tuple[X, ...]` (a list whose items are each an X; a tuple field gets a
  tuple), `tuple[X, Y, Z]` (a list of exactly those).

A field without a default must be given. `field(metadata={...})` gives its limits:

- `ge`, `gt`, `le`, `lt`: bounds of a number (≥, >, ≤, <);
- `choices`: the values a string may take (an `Enum` field takes its members' values);
- `check`: a function of the (typed) value that returns what is wrong with it, a phrase
  such as "must not be empty", or None where it is fine;
- `parse`: a function that reads the value itself (in place of its type), raising a
  `ValueError` that says what it expects and what it got (`evaluation.workers`).

`check_fields(cls, data, source, section)` rejects unknown keys, missing ones, wrong
types and values out of bounds with one error naming the file or item (`source`), the
field as the file spells it (`section.field`, `field[2]` for an item of a list) and
what it expects. A leaf module: it imports only `fgrn_warp.errors`.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import reprlib
import types
import typing
from collections.abc import Mapping

from fgrn_warp.errors import ConfigError


def is_finite_number(value) -> bool:
    """An int or float (not a bool) that is neither NaN nor infinite: what every
    numeric field of a file must be."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


# What an error shows of a bad value: at most SHOWN characters, read as a bounded repr
# (`reprlib`: a few items of each list and mapping, a few levels), so that a value of
# millions of items, or a YAML anchor bomb, costs no time or memory to name.
SHOWN = 80
_REPR = reprlib.Repr()  # Python 3.11's takes no arguments
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict, _REPR.maxset = 3, 4, 4, 4, 4
_REPR.maxstring = _REPR.maxother = SHOWN


def shown(value) -> str:
    """`repr(value)`, cut to at most `SHOWN` characters (an ellipsis says so): what an error
    message shows of a value read from a file."""
    text = _REPR.repr(value)
    return text if len(text) <= SHOWN else text[: SHOWN - 1] + "…"


def check_fields(
    cls, data: Mapping | None, source: str, section: str = "", error: type[Exception] = ConfigError
) -> dict:
    """The values of `data` for `cls(**values)`: every key a field of dataclass `cls`,
    every field without a default given, every value of its field's type (an int where a
    float is expected becomes a float, a string an `Enum` member, a list a tuple where the
    field is one) and inside its limits. Fields missing from `data` that have a default
    are left out (they keep it). Raises `error` (a `ConfigError` unless the caller names
    its own class, e.g. `RunFolderError`), after `source` (where not empty), naming
    `section.field` for a field of a section."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        what = f"field '{section}' must be a mapping" if section else "expected a mapping of fields"
        raise error(_at(source, f"{what}, got {type(data).__name__}"))
    known, hints = _fields(cls)
    unknown = sorted(set(map(str, data)) - known.keys())
    if unknown:
        where = f" in section '{section}'" if section else ""
        raise error(
            _at(
                source,
                f"unknown field(s) {[_name(section, k) for k in unknown]}{where}; allowed: {', '.join(sorted(known))}",
            )
        )
    missing = [name for name, f in known.items() if name not in data and _required(f)]
    if missing:
        raise error(_at(source, f"missing field {_name(section, missing[0])!r}"))
    return {
        name: _checked(value, hints[name], known[name].metadata, source, _name(section, name), error)
        for name, value in data.items()
    }


def _at(source: str, text: str) -> str:
    return f"{source}: {text}" if source else text


def _name(section: str, key: str) -> str:
    return f"{section}.{key}" if section else key


def _required(f: dataclasses.Field) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


@functools.cache
def _fields(cls) -> tuple[dict, dict]:
    """The fields of dataclass `cls` by name, and their types."""
    return {f.name: f for f in dataclasses.fields(cls)}, typing.get_type_hints(cls)


def _checked(value, kind, limits: Mapping, source: str, name: str, error: type[Exception]):
    """`value` as a `kind` within `limits`, or raise `error` saying so of field `name` after `source`."""

    def bad(why: str) -> Exception:
        return error(_at(source, f"field '{name}' {why}, got {shown(value)}"))

    parse = limits.get("parse")
    if parse is not None:
        try:
            return parse(value)
        except ValueError as exc:  # its message says what is expected and what was given
            raise error(_at(source, f"field '{name}' {exc}")) from None
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        others = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(others) != 1:
            raise TypeError(f"check_fields checks a single type or one type | None, not {kind!r}")
        if value is None:
            return None
        kind = others[0]
    origin, args = typing.get_origin(kind) or kind, typing.get_args(kind)
    if kind is typing.Any:
        return value
    if kind is bool:
        if not isinstance(value, bool):
            raise bad("must be true or false")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("must be an integer")
    elif kind is float:
        if not is_finite_number(value):
            raise bad("must be a finite number")
        value = float(value)
    elif isinstance(kind, type) and issubclass(kind, enum.Enum):
        allowed = [m.value for m in kind]
        if isinstance(value, bool) or value not in allowed:
            raise bad(f"must be one of {', '.join(map(repr, allowed))}")
        value = kind(value)
    elif kind is str:
        if not isinstance(value, str):
            raise bad("must be a string")
    elif kind is dict:
        if not isinstance(value, Mapping):
            raise bad("must be a mapping")
        value = dict(value)
    elif origin in (list, tuple):
        value = _items(value, origin, args, source, name, bad, error)
    else:
        raise TypeError(f"check_fields cannot check a field of type {kind!r}")
    choices = limits.get("choices")
    if choices is not None and value not in choices:
        raise bad(f"must be one of {', '.join(map(repr, choices))}")
    if not _within(value, limits):
        raise bad(f"must be {_bounds(limits)}")
    check = limits.get("check")
    why = None if check is None else check(value)
    if why:
        raise bad(why)
    return value


def _items(value, origin, args: tuple, source: str, name: str, bad, error):
    """A list field's value: `list[X]`, `tuple[X, ...]` or `tuple[X, Y, Z]`, each item checked."""
    if not isinstance(value, (list, tuple)):
        raise bad("must be a list")
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(value) != len(args):
            raise bad(f"must be a list of {len(args)}")
        kinds = args
    else:
        kinds = [args[0] if args else typing.Any] * len(value)
    items = [_checked(v, k, {}, source, f"{name}[{i}]", error) for i, (v, k) in enumerate(zip(value, kinds))]
    return tuple(items) if origin is tuple else items


def _within(value, limits: Mapping) -> bool:
    if not any(k in limits for k in ("ge", "gt", "le", "lt")):
        return True
    return (
        ("ge" not in limits or value >= limits["ge"])
        and ("gt" not in limits or value > limits["gt"])
        and ("le" not in limits or value <= limits["le"])
        and ("lt" not in limits or value < limits["lt"])
    )


def _bounds(limits: Mapping) -> str:
    """'≥ 1', '> 0', 'in (0, 0.05]', … as the limits say."""
    low = ("[", limits["ge"]) if "ge" in limits else ("(", limits["gt"]) if "gt" in limits else None
    high = ("]", limits["le"]) if "le" in limits else (")", limits["lt"]) if "lt" in limits else None
    if low and high:
        return f"in {low[0]}{low[1]:g}, {high[1]:g}{high[0]}"
    if low:
        return f"{'≥' if low[0] == '[' else '>'} {low[1]:g}"
    return f"{'≤' if high[0] == ']' else '<'} {high[1]:g}"
