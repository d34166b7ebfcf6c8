"""Strict loading of config dataclasses from plain dicts (TOML tables).

One rule for every config of the simulator: an unknown key, or a value of the wrong scalar type,
raises :class:`ConfigError` naming the key and the table it is in (``where``), and listing the
keys allowed there.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any, TypeVar

__all__ = ["ConfigError", "strict_from_dict"]

T = TypeVar("T")

#: the scalar types a TOML value is checked against (dataclass field annotations, as strings
#: under ``from __future__ import annotations`` or as types)
_SCALARS = {"int": int, "float": float, "bool": bool, "str": str}


class ConfigError(ValueError):
    """A configuration is wrong: an unknown key, a bad type or an impossible value."""


def strict_from_dict(
    cls: type[T], data: dict[str, Any], where: str, also_allowed: Iterable[str] = ()
) -> T:
    """``cls(**data)`` for a dataclass ``cls``, after checking every key and scalar type.

    Args:
        cls: the dataclass to build.
        data: its fields (missing ones take their defaults).
        where: the table, for messages (e.g. ``"hfo.server"`` or ``"file.toml:[hfo]"``).
        also_allowed: keys the caller has already taken out of ``data`` and handled (listed
            among the allowed keys in the message).

    Raises:
        ConfigError: a key is not a field of ``cls``, or an ``int``/``float``/``bool``/``str``
            field has a value of another type (a bool is no number, an int is a float).
    """
    fields = {f.name: f.type for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        allowed = sorted({*fields, *also_allowed})
        raise ConfigError(f"[{where}] unknown key(s) {unknown}; allowed: {allowed}")
    for key, value in data.items():
        expected = fields[key]
        expected = _SCALARS.get(expected, expected)
        if expected is int:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif expected is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        elif expected in (bool, str):
            ok = isinstance(value, expected)
        else:
            continue
        if not ok:
            raise ConfigError(f"[{where}] {key} = {value!r}: expected {expected.__name__}")
    return cls(**data)
