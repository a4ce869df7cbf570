"""One validator for every settings dataclass: a mapping read from a file, checked
against the dataclass's own fields.

Each field's annotation gives its type (bool, int, float, str, an `Enum`, or one of
them `| None`); `field(metadata={...})` gives its limits:

- `ge`, `gt`, `le`, `lt`: bounds of a number (≥, >, ≤, <);
- `choices`: the values a string may take (an `Enum` field takes its members' values).

`check_fields(cls, data, source, section)` rejects unknown keys, wrong types and
values out of bounds with one error naming the file (`source`), the field as the
file spells it (`section.field`) and what it expects. A leaf module: it imports only
`fgrn_warp.errors`.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Mapping

from fgrn_warp.errors import FgrnError


def is_finite_number(value) -> bool:
    """An int or float (not a bool) that is neither NaN nor infinite: what every
    numeric field of a file must be."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


class FieldError(FgrnError):
    """A settings mapping with an unknown field, a value of the wrong type or one out of bounds."""


def check_fields(
    cls, data: Mapping | None, source: str, section: str = "", error: type[Exception] = FieldError
) -> dict:
    """The values of `data` for `cls(**values)`: every key a field of dataclass `cls`,
    every value of its field's type (an int where a float is expected becomes a float, a
    string an `Enum` member) and inside its limits. Fields missing from `data` are left
    out (they keep their defaults). Raises `error` (a `FieldError` unless the caller
    names its own class), with `source`, and `section.field` for a field of a section."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        what = f"field '{section}' must be a mapping" if section else "expected a mapping of fields"
        raise error(f"{source}: {what}, got {type(data).__name__}")
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(map(str, data)) - set(known))
    if unknown:
        where = f" in section '{section}'" if section else ""
        raise error(
            f"{source}: unknown field(s) {[_name(section, k) for k in unknown]}{where}; "
            f"allowed: {', '.join(sorted(known))}"
        )
    hints = typing.get_type_hints(cls)
    values = {}
    for name, value in data.items():
        key = _name(section, name)
        values[name] = _checked(value, hints[name], known[name].metadata, f"{source}: field '{key}'", error)
    return values


def _name(section: str, key: str) -> str:
    return f"{section}.{key}" if section else key


def _checked(value, kind, limits: Mapping, where: str, error: type[Exception]):
    """`value` as a `kind` within `limits`, or raise `error` saying so after `where`."""

    def bad(why: str) -> Exception:
        return error(f"{where} {why}")

    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        others = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(others) != 1:
            raise TypeError(f"check_fields checks a single type or one type | None, not {kind!r}")
        if value is None:
            return None
        kind = others[0]
    if kind is bool:
        if not isinstance(value, bool):
            raise bad(f"must be true or false, got {value!r}")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad(f"must be an integer, got {value!r}")
    elif kind is float:
        if not is_finite_number(value):
            raise bad(f"must be a finite number, got {value!r}")
        value = float(value)
    elif isinstance(kind, type) and issubclass(kind, enum.Enum):
        allowed = [m.value for m in kind]
        if isinstance(value, bool) or value not in allowed:
            raise bad(f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
        return kind(value)
    elif kind is str:
        if not isinstance(value, str):
            raise bad(f"must be a string, got {value!r}")
    else:
        raise TypeError(f"check_fields cannot check a field of type {kind!r}")
    choices = limits.get("choices")
    if choices is not None and value not in choices:
        raise bad(f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
    if not _within(value, limits):
        raise bad(f"must be {_bounds(limits)}, got {value!r}")
    return value


def _within(value, limits: Mapping) -> bool:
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
