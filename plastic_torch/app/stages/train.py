"""``plastic train``: each type's FQI policy and teammate model, and the combined policy."""

from __future__ import annotations

import time
from pathlib import Path

import torch
from tensordict import TensorDict

from plastic_torch.app.config import ExperimentConfig, to_toml
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.task import data_inputs, library_meta, task_spec
from plastic_torch.collect import load_transitions
from plastic_torch.contract import TaskSpec
from plastic_torch.library import LibraryEntry, PolicyLibrary
from plastic_torch.train import fit_policy, fit_teammate_model

__all__ = ["combined_subsets", "load_datasets", "run"]


def load_datasets(exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec) -> list[TensorDict]:
    """Every type's collected transitions, in ``[env] teammates`` order: refused when a type's
    collection is unfinished (unless ``[train] allow_partial``), damaged, or made by another
    env version or from other inputs."""
    require = None if exp.train.allow_partial else exp.collect
    return [
        load_transitions(
            run_dir.data / t, spec.env_version, data_inputs(exp, spec, t), require=require
        )
        for t in exp.env.teammates
    ]


def combined_subsets(exp: ExperimentConfig, datasets: list[TensorDict]) -> list[TensorDict]:
    """Each type's share of the combined policy's data: ``[train] combined_per_type``
    transitions drawn without replacement (all when None or fewer), the same draws for the same
    seed and type order."""
    per_type = exp.train.combined_per_type
    generator = torch.Generator().manual_seed(derive_seed(exp.seed, "train.combined"))
    return [
        d
        if per_type is None or len(d) <= per_type
        else d[torch.randperm(len(d), generator=generator)[:per_type]]
        for d in datasets
    ]


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """Fits the library into ``<run>/library`` and returns that folder."""
    from torch.utils.tensorboard import SummaryWriter

    spec = task_spec(exp)
    with run_dir.stage(exp, "train", spec.env_version):
        entries, datasets = [], load_datasets(exp, run_dir, spec)  # refused before any writing
        writer = SummaryWriter(str(run_dir.tensorboard("train")))
        writer.add_text("config", "```toml\n" + to_toml(exp) + "```")
        for teammate, data in zip(exp.env.teammates, datasets):
            started = time.perf_counter()
            q, history = fit_policy(
                data, exp.q, exp.fqi, spec.num_actions, writer=writer, tag=f"fqi/{teammate}"
            )
            model = fit_teammate_model(data, exp.model, spec)
            info = {
                "transitions": data.shape[0],
                "fqi_seconds": round(time.perf_counter() - started, 1),
                "bellman_residual": history[-1]["bellman_residual"] if history else None,
            }
            entries.append(LibraryEntry(teammate, q, model, info))
            print(f"{teammate}: {data.shape[0]} transitions, fitted in {info['fqi_seconds']} s")
        combined_data = torch.cat(combined_subsets(exp, datasets))
        del datasets
        q, _ = fit_policy(
            combined_data, exp.q, exp.fqi, spec.num_actions, writer=writer, tag="fqi/combined"
        )
        combined = LibraryEntry("combined", q, None, {"transitions": combined_data.shape[0]})
        library = PolicyLibrary(library_meta(exp, spec), entries, combined=combined)
        out = library.save(run_dir.library())
        writer.close()
    print(f"library of {len(library)} entries (+ combined): {out}")
    return out
