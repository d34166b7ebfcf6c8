"""``plastic crossplay``: each library policy (and references) with each library type."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tqdm import tqdm

from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.cache import PieceCache
from plastic_torch.app.task import env_factory, library_inputs, load_library, task_spec
from plastic_torch.contract import TaskSpec
from plastic_torch.crossplay import CrossPlayResult, cross_play, write_cross_play
from plastic_torch.files import check_writable
from plastic_torch.library import MANIFEST, PolicyLibrary
from plastic_torch.q_function import masked_max
from plastic_torch.workers import chunk_slices, make_pool

__all__ = ["actors", "library_values", "play_rows", "run"]


def actors(exp: ExperimentConfig, spec: TaskSpec, library: PolicyLibrary) -> dict[str, Callable]:
    """Cross-play rows: each library policy, the combined policy, random legal actions and the
    hand-written heuristic (``envs.hfo.reference_agents``)."""

    def greedy(q):
        return lambda td: masked_max(q.q_values(td.get("observation")), td.get("action_mask"))[1]

    rows = {name: greedy(library[name].q) for name in library.names}
    if library.combined is not None:
        rows["combined"] = greedy(library.combined.q)
    random = RandomLegalPolicy(derive_seed(exp.seed, "crossplay.random_agent"), exp.device)
    heuristic = HeuristicPolicy(spec.feature_set, spec.num_teammates)
    rows["random"] = lambda td: random(td).get("action")  # td: a fresh sub-batch
    rows["heuristic"] = lambda td: heuristic(td).get("action")
    return rows


def play_rows(job: dict) -> CrossPlayResult:
    """Some rows of a cross-play matrix (runs on a worker): ``job["rows"]`` (names of
    :func:`actors`) with the library's types, or with ``job["teammates"]`` (any teams the env
    takes) named ``job["columns"]``; seeded by stream ``job["stream"]`` (default
    ``crossplay.env``) and the chunk."""
    exp, spec, library = job["exp"], job["spec"], job["library"]
    every = actors(exp, spec, library)
    teammates = job.get("teammates", library.names)
    return cross_play(
        env_factory(exp, teammates),
        {row: every[row] for row in job["rows"]},
        job.get("columns", library.names),
        episodes=job["episodes"],
        seed=derive_seed(exp.seed, job.get("stream", "crossplay.env"), job["chunk"]),
        spec=spec,
        progress=job.get("progress"),
    )


def library_values(
    exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec, library: PolicyLibrary
) -> torch.Tensor:
    """``[E, E]`` the library's cross-play fractions from ``crossplay.json`` in the results
    folder, or else in the run's default one (for the selectors that use them); ValueError,
    naming the file and what to run, when it is missing or was played with another library
    (another ``manifest.json``: retrained, or written before the files named their library)."""
    folders = list(dict.fromkeys([run_dir.results(exp.evaluate.results), run_dir.results()]))
    path = next((f / "crossplay.json" for f in folders if (f / "crossplay.json").exists()), None)
    if path is None:
        where = " or ".join(str(f) for f in folders)
        raise ValueError(f"no crossplay.json in {where}: run `plastic crossplay` first")
    data = json.loads(path.read_text())
    if data.get("meta", {}).get("library_manifest") != library_fingerprint(run_dir.library()):
        raise ValueError(
            f"{path} was played with another library than {run_dir.library()}: rerun "
            "`plastic crossplay` with this config"
        )
    try:
        return CrossPlayResult.from_dict(data).values(library.names)
    except KeyError as error:
        raise ValueError(f"{path}: {error.args[0]}") from None


def library_fingerprint(folder: Path) -> str:
    """The SHA-1 of a library's ``manifest.json`` (its time, entries and files' records)."""
    return hashlib.sha1((folder / MANIFEST).read_bytes()).hexdigest()


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """``[crossplay] episodes`` per cell -> ``crossplay.{json,md,png}`` in the results folder;
    the rows run as ``[workers] chunks`` chunks (default: one per worker)."""
    spec = task_spec(exp)
    episodes = exp.crossplay.episodes
    if episodes < 1:
        raise ValueError(f"crossplay.episodes = {episodes}: must be >= 1 to play a cross-play")
    out = check_writable(run_dir.results(exp.evaluate.results))
    with run_dir.stage(exp, "crossplay", spec.env_version, exp.evaluate.results) as record:
        library = load_library(exp, run_dir.library(), spec)
        started = time.perf_counter()
        rows = list(actors(exp, spec, library))
        slices = chunk_slices(len(rows), exp.workers.chunks)
        jobs = [
            {"exp": exp, "spec": spec, "library": library, "rows": rows[part], "chunk": c}
            | {"episodes": episodes}
            for c, part in enumerate(slices)
        ]
        cache = PieceCache(out / ".pieces" / "crossplay")
        key = {"experiment": exp.name, "library": library_inputs(exp, spec), "seed": exp.seed}
        keys = {j["chunk"]: {**key, "rows": j["rows"], "episodes": episodes} for j in jobs}
        parts = {c: found for c in keys if (found := cache.get(f"rows__{c}", keys[c])) is not None}
        todo = [job for job in jobs if job["chunk"] not in parts]
        if parts:
            print(f"{len(parts)} of {len(jobs)} chunks of rows reused ({cache.folder})")
        local = exp.workers.backend == "local"
        total = sum(len(j["rows"]) for j in todo) * len(library) * episodes if local else len(todo)
        with (
            make_pool(exp.workers) as pool,
            tqdm(total=total, unit="ep" if local else "chunk", disable=None, mininterval=5) as bar,
        ):
            for job in todo:
                job["progress"] = bar.update if local else None
            for job, part in pool.run(play_rows, todo):
                parts[job["chunk"]] = part
                cache.put(f"rows__{job['chunk']}", keys[job["chunk"]], part)
                if not local:
                    bar.update(1)
        parts = [parts[c] for c in range(len(slices))]
        result = CrossPlayResult.stack(parts)  # rows in order, library.names columns
    meta = {"seed": exp.seed, "experiment": exp.name, "episodes": episodes}
    meta |= {"library": key["library"], "library_manifest": library_fingerprint(run_dir.library())}
    meta |= {"provenance": record}
    paths = write_cross_play(result, out, meta)
    wins = result.diagonal_wins()
    print(
        f"cross-play in {time.perf_counter() - started:.0f} s: own policy best in "
        f"{sum(wins.values())} of {len(wins)} columns\n"
        f"table:   {paths['table']}\nheatmap: {paths['heatmap']}"
    )
    return paths["table"]
