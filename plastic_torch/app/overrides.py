"""``--set section.key=value`` overrides for TOML configs, validated by the config classes."""

from __future__ import annotations

import copy
from typing import Any

import tomllib

__all__ = ["apply_overrides", "set_path"]


def apply_overrides(doc: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Return a copy of ``doc`` with each ``a.b.c=value`` set (value parsed as a TOML value).

    Raises:
        ValueError: an override without ``=`` or whose value is not a TOML value.
    """
    out = copy.deepcopy(doc)
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override {item!r} must look like section.key=value")
        path, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word is taken as a string
        try:
            set_path(out, path.strip(), value)
        except ValueError as err:
            raise ValueError(f"override {item!r}: {err}") from None
    return out


def set_path(doc: dict[str, Any], path: str, value: Any) -> None:
    """Set ``doc[a][b][c] = value`` for ``path`` ``a.b.c`` in place (tables made as needed)."""
    *tables, key = path.split(".")
    node = doc
    for table in tables:
        node = node.setdefault(table, {})
        if not isinstance(node, dict):
            raise ValueError(f"{path}: {table!r} is not a table")
    node[key] = value
