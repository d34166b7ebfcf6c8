"""Writing result files so that a crash or Ctrl-C never leaves one half-written: each is
written beside its final name and renamed into place (an earlier file stays until then)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["atomic_save_figure", "atomic_write_text", "check_writable"]


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.stem}.tmp{path.suffix}")


def atomic_write_text(path: str | Path, text: str) -> Path:
    """``text`` into ``path``, all or nothing."""
    path = Path(path)
    tmp = _temporary(path)
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def atomic_save_figure(figure: Any, path: str | Path) -> Path:
    """A matplotlib figure into ``path`` (format from the suffix), all or nothing."""
    path = Path(path)
    tmp = _temporary(path)
    figure.savefig(tmp, format=path.suffix.lstrip("."))
    os.replace(tmp, path)
    return path


def check_writable(folder: str | Path) -> Path:
    """Make ``folder`` and check a file can be written there, before any work that would write
    into it; ValueError naming the folder otherwise."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write_probe"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"cannot write into {folder} ({err.strerror or err})") from None
    return folder
