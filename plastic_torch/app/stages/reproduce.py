"""``plastic reproduce``: collect -> train -> evaluate -> cross-play, each resuming or reusing
what an earlier call left in the run folder."""

from __future__ import annotations

import time
from pathlib import Path

from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.stages import collect, crossplay, evaluate, train

__all__ = ["run"]


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """The whole experiment; returns the evaluation's results folder. The cross-play is
    skipped when ``[crossplay] episodes`` is 0."""
    started = time.perf_counter()
    collect.run(exp, run_dir)
    if not (run_dir.library() / "manifest.json").exists():
        train.run(exp, run_dir)
    out = evaluate.run(exp, run_dir)
    if exp.crossplay.episodes > 0:
        crossplay.run(exp, run_dir)
    print(f"reproduce finished in {time.perf_counter() - started:.0f} s")
    return out
