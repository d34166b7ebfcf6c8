"""Config dataclasses from plain data: one strict constructor for every table."""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

__all__ = ["check_device", "differences", "strict_from_dict"]

T = TypeVar("T")


def strict_from_dict(cls: type[T], data: dict[str, Any], where: str) -> T:
    """``cls(**data)``, refusing keys ``cls`` does not have; errors name ``[where]``.

    Raises:
        ValueError: an unknown key (named, with the allowed ones), or the class's own
            validation error, prefixed with ``[where]``.
    """
    if not isinstance(data, dict):
        raise ValueError(f"[{where}] must be a table, got {type(data).__name__} {data!r}")
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"[{where}] unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    hints = typing.get_type_hints(cls)
    for key, value in data.items():
        kinds = _scalar_kinds(hints.get(key))
        if kinds and not _is_instance(value, kinds):
            names = " or ".join("None" if k is type(None) else k.__name__ for k in kinds)
            raise ValueError(f"[{where}] {key} = {value!r} must be {names}")
    try:
        return cls(**data)
    except (TypeError, ValueError) as err:
        raise ValueError(f"[{where}] {err}") from err


def _scalar_kinds(hint: Any) -> tuple[type, ...]:
    """The plain types a field admits when they are all scalars (int, float, str, bool, None);
    empty for anything else (lists, tables, classes), which the class checks itself."""
    args = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
    scalars = (int, float, str, bool, type(None))
    return tuple(args) if args and all(a in scalars for a in args) else ()


def _is_instance(value: Any, kinds: tuple[type, ...]) -> bool:
    if isinstance(value, bool):
        return bool in kinds
    if isinstance(value, int) and float in kinds:
        return True  # TOML's 3 for a float field
    return isinstance(value, kinds)


def check_device(device: str) -> str:
    """``device`` if torch can run on it here; ValueError naming the problem otherwise."""
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"device = {device!r} is not a torch device ({err})") from None
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(
                f"device = {device!r}, but CUDA is not available here "
                "(torch.cuda.is_available() is False); use device = 'cpu'"
            )
        if parsed.index is not None and parsed.index >= torch.cuda.device_count():
            raise ValueError(
                f"device = {device!r}, but this machine has {torch.cuda.device_count()} GPU(s)"
            )
    elif parsed.type != "cpu":
        raise ValueError(f"device = {device!r}: the stages run on 'cpu' or 'cuda[:i]'")
    return device


def differences(recorded: Any, now: Any, prefix: str = "") -> list[str]:
    """The dotted keys where two plain-data records differ, each as ``key: recorded -> now``
    (nested dicts compared key by key; tuples and lists alike)."""
    if isinstance(recorded, dict) and isinstance(now, dict):
        out = []
        for key in sorted(set(recorded) | set(now), key=str):
            where = f"{prefix}.{key}" if prefix else str(key)
            if key not in recorded:
                out.append(f"{where}: (unrecorded) -> {now[key]!r}")
            elif key not in now:
                out.append(f"{where}: {recorded[key]!r} -> (absent)")
            else:
                out += differences(recorded[key], now[key], where)
        return out
    if isinstance(recorded, list | tuple) and isinstance(now, list | tuple):
        recorded, now = list(recorded), list(now)
    return [] if recorded == now else [f"{prefix or 'value'}: {recorded!r} -> {now!r}"]
