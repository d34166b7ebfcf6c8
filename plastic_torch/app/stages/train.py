"""``plastic train``: each type's FQI policy and teammate model, and the combined policy."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from plastic_torch.app.config import ExperimentConfig, to_toml
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.cache import PieceCache
from plastic_torch.app.task import data_inputs, library_inputs, library_meta, task_spec
from plastic_torch.collect import load_transitions
from plastic_torch.contract import TaskSpec
from plastic_torch.fqi import log_history
from plastic_torch.library import LibraryEntry, PolicyLibrary
from plastic_torch.train import fit_policy, fit_teammate_model
from plastic_torch.workers import make_pool

__all__ = ["combined_subsets", "fit_entry", "load_datasets", "run"]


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


def fit_entry(job: dict) -> tuple[LibraryEntry, list[dict]]:
    """One library entry (runs on a worker): ``{"exp", "spec", "name", "data", "model"}`` ->
    the entry (FQI policy, and its teammate model when ``model``) and FQI's history; the same
    on any worker."""
    exp, spec, name, data = job["exp"], job["spec"], job["name"], job["data"]
    started = time.perf_counter()
    q, history = fit_policy(data, exp.q, exp.fqi, spec.num_actions)
    model = fit_teammate_model(data, exp.model, spec) if job["model"] else None
    info = {"transitions": data.shape[0], "fqi_seconds": round(time.perf_counter() - started, 1)}
    if model is not None:
        info["bellman_residual"] = history[-1]["bellman_residual"] if history else None
    return LibraryEntry(name, q, model, info), history


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """Fits the library into ``<run>/library`` and returns that folder: each type's entry and
    the combined policy are independent fits, run on the configured workers (the largest, the
    combined, first). Each finished fit is kept in ``<run>/.pieces/train/`` with the inputs it
    was made from, so an interrupted training fits only what it had not finished."""
    from torch.utils.tensorboard import SummaryWriter

    spec = task_spec(exp)
    with run_dir.stage(exp, "train", spec.env_version):
        datasets = load_datasets(exp, run_dir, spec)  # refused before any writing
        combined_data = torch.cat(combined_subsets(exp, datasets))
        jobs = [{"name": "combined", "data": combined_data, "model": False}]
        jobs += [{"name": t, "data": d, "model": True} for t, d in zip(exp.env.teammates, datasets)]
        del combined_data
        del datasets
        for job in jobs:
            job |= {"exp": exp, "spec": spec}
        cache = PieceCache(run_dir.root / ".pieces" / "train")
        key = {"library": library_inputs(exp, spec), "env_version": spec.env_version}
        writer = SummaryWriter(str(run_dir.tensorboard("train")))
        writer.add_text("config", "```toml\n" + to_toml(exp) + "```")
        entries: dict[str, LibraryEntry] = {}
        for job in jobs:
            if (found := cache.get(job["name"], key)) is not None:
                entries[job["name"]] = found[0]
                print(f"{job['name']}: fitted before, kept ({cache.folder})")
        todo = [job for job in jobs if job["name"] not in entries]
        with make_pool(exp.workers) as pool:
            for job, (entry, history) in pool.run(fit_entry, todo):
                job.pop("data")  # free each type's data once its fit is back
                cache.put(entry.name, key, (entry, history))
                entries[entry.name] = entry
                log_history(writer, history, f"fqi/{entry.name}")
                seconds = entry.info["fqi_seconds"]
                print(f"{entry.name}: {entry.info['transitions']} transitions, {seconds} s")
        combined = entries.pop("combined")
        ordered = [entries[t] for t in exp.env.teammates]
        library = PolicyLibrary(library_meta(exp, spec), ordered, combined=combined)
        out = library.save(run_dir.library())
        writer.close()
        shutil.rmtree(cache.folder, ignore_errors=True)  # the library holds them now
    print(f"library of {len(library)} entries (+ combined): {out}")
    return out
