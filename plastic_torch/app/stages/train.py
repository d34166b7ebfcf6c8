"""``plastic train``: each type's FQI policy and teammate model, and the combined policy."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import Tensor

from plastic_torch.app.config import ExperimentConfig, to_toml
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.cache import PieceCache
from plastic_torch.app.task import data_inputs, library_inputs, library_meta, task_spec
from plastic_torch.collect import finished_shards, load_transitions
from plastic_torch.contract import TaskSpec
from plastic_torch.fqi import log_history
from plastic_torch.library import LibraryEntry, PolicyLibrary
from plastic_torch.train import fit_policy, fit_teammate_model
from plastic_torch.workers import make_pool

__all__ = [
    "combined_subsets",
    "dataset_sizes",
    "fit_entry",
    "load_datasets",
    "load_parts",
    "run",
    "with_data",
]


def _collection(exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec, teammate: str) -> dict:
    """The arguments of :func:`load_transitions` / :func:`finished_shards` for one type."""
    require = None if exp.train.allow_partial else exp.collect
    return {
        "folder": run_dir.data / teammate,
        "env_version": spec.env_version,
        "inputs": data_inputs(exp, spec, teammate),
        "require": require,
    }


def load_datasets(exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec) -> list[TensorDict]:
    """Every type's collected transitions, in ``[env] teammates`` order: refused when a type's
    collection is unfinished (unless ``[train] allow_partial``), damaged, or made by another
    env version or from other inputs."""
    return [load_transitions(**_collection(exp, run_dir, spec, t)) for t in exp.env.teammates]


def dataset_sizes(exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec) -> list[int]:
    """Every type's number of transitions, from the same checks as :func:`load_datasets`
    without loading the data."""
    shards = [finished_shards(**_collection(exp, run_dir, spec, t)) for t in exp.env.teammates]
    return [sum(record["transitions"] for record in s.values()) for s in shards]


def combined_subsets(exp: ExperimentConfig, sizes: list[int]) -> list[Tensor | None]:
    """Which rows of each type's data the combined policy gets, from the types' sizes: ``[train]
    combined_per_type`` transitions drawn without replacement (None: all, when the setting is
    None or the type has fewer), the same draws for the same seed and type order."""
    per_type = exp.train.combined_per_type
    generator = torch.Generator().manual_seed(derive_seed(exp.seed, "train.combined"))
    return [
        None
        if per_type is None or size <= per_type
        else torch.randperm(size, generator=generator)[:per_type]
        for size in sizes
    ]


def load_parts(job: dict) -> TensorDict:
    """A fit's data: the rows ``job["parts"]`` names of each type's collection, ``[(teammate,
    rows or None for all), ...]``, one type in memory at a time, concatenated in that order.

    On one machine the worker that fits it reads them from the run folder, so the driver
    holds no data; a Ray job carries its data (:func:`with_data`), as Ray's workers may not
    share the driver's disk."""
    if "data" in job:
        return job["data"]
    exp, spec, run_dir = job["exp"], job["spec"], job["run_dir"]
    pieces = []
    for teammate, rows in job["parts"]:
        data = load_transitions(**_collection(exp, run_dir, spec, teammate))
        pieces.append(data if rows is None else data[rows])
        del data
    return pieces[0] if len(pieces) == 1 else torch.cat(pieces)


def with_data(jobs: list[dict], backend: str) -> list[dict]:
    """The jobs, each with its data loaded in when the workers are Ray's (see
    :func:`load_parts`)."""
    return [job | {"data": load_parts(job)} for job in jobs] if backend == "ray" else jobs


def fit_entry(job: dict) -> tuple[LibraryEntry, list[dict]]:
    """One library entry (runs on a worker): ``{"exp", "spec", "run_dir", "name", "parts",
    "model"}`` -> the entry (FQI policy, and its teammate model when ``model``) fitted on
    :func:`load_parts` and FQI's history; the same on any worker."""
    exp, spec, name = job["exp"], job["spec"], job["name"]
    data = load_parts(job)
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
        sizes = dataset_sizes(exp, run_dir, spec)  # refused before any writing
        types = exp.env.teammates
        combined = list(zip(types, combined_subsets(exp, sizes), strict=True))
        jobs = [{"name": "combined", "parts": combined, "model": False}]
        jobs += [{"name": t, "parts": [(t, None)], "model": True} for t in types]
        for job in jobs:
            job |= {"exp": exp, "spec": spec, "run_dir": run_dir}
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
            for job, (entry, history) in pool.run(fit_entry, with_data(todo, exp.workers.backend)):
                job.pop("data", None)  # free a type's data once its fit is back
                cache.put(entry.name, key, (entry, history))
                entries[entry.name] = entry
                log_history(writer, history, f"fqi/{entry.name}")
                seconds = entry.info["fqi_seconds"]
                print(f"{entry.name}: {entry.info['transitions']} transitions, {seconds} s")
        ordered = [entries[t] for t in types]
        library = PolicyLibrary(library_meta(exp, spec), ordered, combined=entries["combined"])
        out = library.save(run_dir.library())
        writer.close()
        shutil.rmtree(cache.folder, ignore_errors=True)  # the library holds them now
    print(f"library of {len(library)} entries (+ combined): {out}")
    return out
