"""The simulator's per-cycle work, run without autograd's bookkeeping.

Nothing in a cycle needs gradients, yet in plain (or ``no_grad``) mode every one of its ~2,000
small torch ops also bumps version counters and passes the autograd dispatch keys. Under
``torch.inference_mode`` it does neither; at B = 4096 a scripted cycle is about 7 % faster in
limited HFO and 3 % in full HFO, with the same results bit for bit
([docs/performance.md](../../docs/performance.md)).

Tensors made in inference mode cannot be edited in place, nor saved for backward, outside it. So
:func:`autograd_free` hands ordinary tensors back to a caller outside inference mode (those made
inside are cloned; a clone is one cheap op per field against thousands saved), and a caller
already inside gets them as they are. A user may keep, edit and train on whatever the simulator,
the scripted team and the env return.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import TypeVar

import torch

__all__ = ["autograd_free", "ordinary"]

F = TypeVar("F", bound=Callable)


def autograd_free(fn: F) -> F:
    """Decorate ``fn`` to run under ``torch.inference_mode`` and return :func:`ordinary` values
    to a caller outside it (inside one, it runs as it is)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if torch.is_inference_mode_enabled():
            return fn(*args, **kwargs)
        with torch.inference_mode():
            result = fn(*args, **kwargs)
        return ordinary(result)

    return wrapper  # type: ignore[return-value]


def ordinary(value):
    """``value`` with every inference tensor in it replaced by an ordinary clone: tensors,
    tuples, lists, dicts and dataclasses (frozen ones too) are walked; anything else is kept."""
    if isinstance(value, torch.Tensor):
        return value.clone() if value.is_inference() else value
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        changes = {
            field.name: ordinary(getattr(value, field.name))
            for field in dataclasses.fields(value)
            if field.init
        }
        return dataclasses.replace(value, **changes)
    if isinstance(value, tuple):
        items = [ordinary(v) for v in value]
        return type(value)(*items) if hasattr(value, "_fields") else tuple(items)
    if isinstance(value, list):
        return [ordinary(v) for v in value]
    if isinstance(value, dict):
        return {k: ordinary(v) for k, v in value.items()}
    return value
