"""``plastic reproduce``: collect -> train -> evaluate -> cross-play, each resuming or reusing
what an earlier call left in the run folder."""

from __future__ import annotations

import time
from pathlib import Path

from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.stages import collect, crossplay, evaluate, train
from plastic_torch.app.stages.methods import uses_cross_play

__all__ = ["run"]


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """The whole experiment; returns the evaluation's results folder. The cross-play is
    skipped when ``[crossplay] episodes`` is 0, and runs before the evaluation when a method
    uses its matrix (``plastic_returns``)."""
    started = time.perf_counter()
    values_first = uses_cross_play(exp.evaluate.methods)
    if values_first and exp.crossplay.episodes < 1:
        raise ValueError(
            "evaluate.methods uses the cross-play matrix but crossplay.episodes is 0: set it "
            ">= 1 or drop plastic_returns"
        )
    collect.run(exp, run_dir)
    if not (run_dir.library() / "manifest.json").exists():
        train.run(exp, run_dir)
    if values_first:
        crossplay.run(exp, run_dir)
    out = evaluate.run(exp, run_dir)
    if exp.crossplay.episodes > 0 and not values_first:
        crossplay.run(exp, run_dir)
    print(f"reproduce finished in {time.perf_counter() - started:.0f} s")
    return out
