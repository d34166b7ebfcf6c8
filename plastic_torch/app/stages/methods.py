"""The methods of an evaluation over the same trials: selectors on workers, and Down One."""

from __future__ import annotations

import time

import torch
from tqdm import tqdm

from envs.hfo.behaviors.match import down_one_config, play_scripted
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.cache import PieceCache
from plastic_torch.app.task import env_factory
from plastic_torch.contract import TaskSpec
from plastic_torch.evaluate import EvalResult, run_trials
from plastic_torch.library import PolicyLibrary
from plastic_torch.selectors import SELECTORS, make_selector
from plastic_torch.workers import chunk_slices, make_pool

__all__ = ["check_methods", "down_one", "run_methods", "trial_types"]


def trial_types(exp: ExperimentConfig, trials: int, num_types: int) -> torch.Tensor:
    """``[trials]`` the trials' true types, uniform over ``num_types``."""
    generator = torch.Generator().manual_seed(derive_seed(exp.seed, "eval.trial_types"))
    return torch.randint(0, num_types, (trials,), generator=generator)


def check_methods(methods) -> None:
    """ValueError naming the methods that are neither registered selectors nor down_one."""
    unknown = [m for m in methods if m != "down_one" and m not in SELECTORS]
    if unknown:
        raise ValueError(f"unknown method(s) {unknown}; registered: {sorted(SELECTORS)}, down_one")


def down_one(exp: ExperimentConfig, spec: TaskSpec, trials: int, episodes: int) -> EvalResult:
    """The team without the ad hoc agent, all scripted: its players play roles 1, 2, ... (the
    agent's teammates; role 0 is the agent's place). ``[trials, episodes]`` scored."""
    config = down_one_config(exp.hfo_config())
    seed = derive_seed(exp.seed, "eval.down_one")
    generator = torch.Generator().manual_seed(seed)
    types = torch.randint(0, len(exp.env.teammates), (trials,), generator=generator)
    batch = types.repeat_interleave(episodes).to(exp.device)
    played = play_scripted(
        config, list(exp.env.teammates), batch, seed=seed, device=exp.device, first_role=1
    )
    scored = (played.status == spec.goal_status).reshape(trials, episodes)
    return EvalResult("down_one", scored.cpu(), types)


def _trials_chunk(job: dict) -> EvalResult:
    """One method over a chunk of trials (runs on a worker)."""
    exp, library, chunk = job["exp"], job["library"], job["chunk"]
    progress = job.get("progress")
    selector = make_selector(
        job["method"],
        len(library),
        job["episodes"],
        seed=derive_seed(exp.seed, "eval.selector", chunk),
    )
    return run_trials(
        env_factory(exp, job["teammates"]),
        library,
        selector,
        job["types"],
        job["episodes"],
        seed=derive_seed(exp.seed, "eval.env", chunk),
        allowed=job["allowed"],
        spec=job["spec"],
        progress=progress,
    )


def run_methods(
    exp: ExperimentConfig,
    spec: TaskSpec,
    library: PolicyLibrary,
    teammates: list,
    methods,
    types: torch.Tensor,
    episodes: int,
    allowed: torch.Tensor | None = None,
    cache: PieceCache | None = None,
    key: dict | None = None,
) -> list[EvalResult]:
    """Each of ``methods`` (``down_one`` included) over the same trials ``types`` [N]; each
    method's trials run as ``[workers] chunks`` chunks (default: one per worker; chunk c from
    seeds of its own; one chunk reproduces the single-process run). Given a ``cache``, each
    finished chunk is kept with ``key`` (what else the results depend on) and a later call
    reuses it."""
    check_methods(methods)
    slices = chunk_slices(len(types), exp.workers.chunk_count)
    jobs = [
        {
            "exp": exp,
            "spec": spec,
            "library": library,
            "teammates": teammates,
            "method": method,
            "chunk": c,
            "types": types[part],
            "allowed": None if allowed is None else allowed[part],
            "episodes": episodes,
        }
        for method in methods
        if method != "down_one"
        for c, part in enumerate(slices)
    ]
    started = time.perf_counter()
    parts: dict[tuple[str, int], EvalResult] = {}
    piece_keys = {}
    for job in jobs:
        piece_keys[job["method"], job["chunk"]] = {
            **(key or {}),
            "method": job["method"],
            "chunk": job["chunk"],
            "chunks": len(slices),
            "types": job["types"].tolist(),
            "allowed": None if job["allowed"] is None else job["allowed"].tolist(),
            "episodes": episodes,
            "seed": exp.seed,
            "teammates": [repr(t) for t in teammates],
        }
        found = (
            cache.get(f"{job['method']}__{job['chunk']}", piece_keys[job["method"], job["chunk"]])
            if cache
            else None
        )
        if found is not None:
            parts[job["method"], job["chunk"]] = found
    todo = [job for job in jobs if (job["method"], job["chunk"]) not in parts]
    if parts:
        print(f"{len(parts)} of {len(jobs)} chunks reused from an earlier run ({cache.folder})")
    local = exp.workers.backend == "local"
    total = sum(len(job["types"]) for job in todo) * episodes if local else len(todo)
    with (
        make_pool(exp.workers) as pool,
        tqdm(
            total=total,
            unit="ep" if local else "chunk",
            disable=None,
            mininterval=5,
            desc="evaluate",
        ) as bar,
    ):
        for job in todo:
            job["progress"] = bar.update if local else None
        for job, result in pool.run(_trials_chunk, todo):
            parts[job["method"], job["chunk"]] = result
            if cache is not None:
                cache.put(
                    f"{job['method']}__{job['chunk']}",
                    piece_keys[job["method"], job["chunk"]],
                    result,
                )
            if not local:
                bar.update(1)
    results = []
    for method in methods:
        if method == "down_one":
            result = down_one(exp, spec, len(types), episodes)
        else:
            pieces = [parts[method, c] for c in range(len(slices))]
            beliefs = [p.beliefs for p in pieces]
            result = EvalResult(
                method,
                torch.cat([p.scored for p in pieces]),
                torch.cat([p.true_types for p in pieces]),
                None if beliefs[0] is None else torch.cat(beliefs),
            )
        results.append(result)
        print(f"{method:9s} mean fraction scored {result.fraction.mean():.3f}")
    print(f"{len(methods)} methods in {time.perf_counter() - started:.0f} s")
    return results
