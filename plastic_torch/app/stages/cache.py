"""Finished pieces of a stage (chunks of trials, rows of the cross-play), kept on disk so that
an interrupted evaluation or cross-play resumes where it stopped.

A piece is stored with the key of everything it depends on (the method, the chunk, its trials,
the seed, the library's inputs, ...); a later run reuses it only when its key is the same, and
plays it again otherwise.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

__all__ = ["PieceCache"]


class PieceCache:
    """Pieces under ``folder`` (``<results>/.pieces/<stage>/``)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def _path(self, name: str) -> Path:
        return self.folder / f"{name}.pt"

    def get(self, name: str, key: dict[str, Any]) -> Any | None:
        """The piece ``name`` stored with this ``key``; None when absent, from another key, or
        unreadable (then it is played again)."""
        path = self._path(name)
        if not path.exists():
            return None
        try:
            stored = torch.load(path, weights_only=False)
        except Exception:  # a piece cut short by a crash: play it again
            return None
        return stored["value"] if stored.get("key") == json.dumps(key, sort_keys=True) else None

    def put(self, name: str, key: dict[str, Any], value: Any) -> None:
        """Store a finished piece, all or nothing."""
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self._path(name)
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save({"key": json.dumps(key, sort_keys=True), "value": value}, tmp)
        os.replace(tmp, path)
