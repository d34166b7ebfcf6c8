"""Config dataclasses from plain data: one strict constructor for every table."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

__all__ = ["check_device", "strict_from_dict"]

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
    try:
        return cls(**data)
    except (TypeError, ValueError) as err:
        raise ValueError(f"[{where}] {err}") from err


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
