"""``plastic evaluate``: the paper's protocol, ``[evaluate]`` trials x episodes per method."""

from __future__ import annotations

from pathlib import Path

from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.reports.evaluation import log_evaluation, write_report
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.stages.cache import PieceCache
from plastic_torch.app.stages.crossplay import library_values
from plastic_torch.app.stages.methods import (
    check_methods,
    run_methods,
    trial_types,
    uses_cross_play,
)
from plastic_torch.app.task import library_inputs, load_library, task_spec
from plastic_torch.files import check_writable

__all__ = ["eval_meta", "run"]


def eval_meta(exp: ExperimentConfig, run_dir: RunDir, record: dict, **extra) -> dict:
    """What a results file says of its evaluation (the stage's provenance included)."""
    return {
        "trials": exp.evaluate.trials,
        "episodes": exp.evaluate.episodes,
        "seed": exp.seed,
        "library": str(run_dir.library()),
        "experiment": exp.name,
        **extra,
        "provenance": record,
    }


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """Every ``[evaluate] methods`` over the same trials -> ``results.{json,csv}``,
    ``table.md``, ``fraction_scored.png``, ``beliefs.png`` in the results folder. A method that
    uses the cross-play matrix (``plastic_returns``) reads the folder's ``crossplay.json``."""
    spec = task_spec(exp)
    settings = exp.evaluate
    check_methods(settings.methods)
    out = check_writable(run_dir.results(settings.results))  # before the work, not after
    with run_dir.stage(exp, "evaluate", spec.env_version, settings.results) as record:
        library = load_library(exp, run_dir.library(), spec)
        types = trial_types(exp, settings.trials, len(library))
        cache = PieceCache(out / ".pieces" / "evaluate")
        key = {"experiment": exp.name, "library": library_inputs(exp, spec)}
        values = None
        if uses_cross_play(settings.methods):
            values = library_values(exp, run_dir, spec, library)
        results = run_methods(
            exp,
            spec,
            library,
            library.names,
            settings.methods,
            types,
            settings.episodes,
            cache=cache,
            key=key,
            values=values,
        )
        log_evaluation(run_dir.tensorboard("evaluate"), results)
    # written once the stage's record is complete (wall time, peak memory)
    meta = eval_meta(exp, run_dir, record, types=library.names)
    write_report(results, out, exp.preset, meta)
    print(
        f"table:   {out / 'table.md'}\nfigure:  {out / 'fraction_scored.png'}\n"
        f"results: {out / 'results.json'}, {out / 'results.csv'}"
    )
    return out
