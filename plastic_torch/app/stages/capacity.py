"""``plastic capacity``: teammate-model capacity against query time and accuracy."""

from __future__ import annotations

import json
from pathlib import Path

from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.stages.train import load_datasets
from plastic_torch.app.task import task_spec
from plastic_torch.files import atomic_write_text, check_writable
from plastic_torch.markdown import markdown_table
from plastic_torch.model_study import capacity_study

__all__ = ["run"]


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """One record per ``[capacity] capacities`` -> ``capacity.{json,md}`` in the results
    folder; returns the table's path."""
    spec = task_spec(exp)
    settings = exp.capacity
    out = check_writable(run_dir.results(exp.evaluate.results))
    with run_dir.stage(exp, "capacity", spec.env_version, exp.evaluate.results) as record:
        datasets = dict(zip(exp.env.teammates, load_datasets(exp, run_dir, spec), strict=True))
        records = capacity_study(
            datasets, list(settings.capacities), exp.model, spec, settings.test_episodes
        )
    meta = {
        "experiment": exp.name,
        "test_episodes_per_type": settings.test_episodes,
        "model": exp.model.to_dict(),
        "provenance": record,
    }
    atomic_write_text(
        out / "capacity.json", json.dumps({"meta": meta, "records": records}, indent=1)
    )
    header = [
        "capacity",
        f"query ms ({records[0]['queries']} states)",
        "position error (m)",
        "top-1 per decision",
        "top-1 per episode",
        "PLASTIC belief in the true type after 1 episode",
        "... highest in the true type",
    ]
    keys = (
        "stored",
        "query_ms",
        "position_error_m",
        "top1",
        "episode_top1",
        "belief_true",
        "belief_top1",
    )
    table = markdown_table(header, [[r[k] for k in keys] for r in records])
    title = f"# Teammate-model capacity ({exp.name}; {settings.test_episodes} held-out episodes"
    text = (
        f"{title} per type)\n\n{table}\n"
        f"Chance: {records[0]['chance']} (uniform over {len(datasets)} types).\n"
    )
    atomic_write_text(out / "capacity.md", text)
    print(f"table: {out / 'capacity.md'}")
    return out / "capacity.md"
