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

__all__ = ["check_methods", "down_one", "run_methods", "trial_types", "uses_cross_play"]


def trial_types(exp: ExperimentConfig, trials: int, num_types: int) -> torch.Tensor:
    """``[trials]`` the trials' true types, uniform over ``num_types``."""
    generator = torch.Generator().manual_seed(derive_seed(exp.seed, "eval.trial_types"))
    return torch.randint(0, num_types, (trials,), generator=generator)


def check_methods(methods) -> None:
    """ValueError naming the methods that are neither registered selectors nor down_one."""
    unknown = [m for m in methods if m != "down_one" and m not in SELECTORS]
    if unknown:
        raise ValueError(f"unknown method(s) {unknown}; registered: {sorted(SELECTORS)}, down_one")


def uses_cross_play(methods) -> bool:
    """Does any of ``methods`` need the library's cross-play matrix (``values``)?"""
    return any(getattr(SELECTORS.get(m), "uses_cross_play", False) for m in methods)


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
    """One method over a chunk of trials, or the whole of Down One (runs on a worker)."""
    exp, library, chunk = job["exp"], job["library"], job["chunk"]
    if job["method"] == "down_one":
        return down_one(exp, job["spec"], job["trials"], job["episodes"])
    values = {"values": job["values"]} if SELECTORS[job["method"]].uses_cross_play else {}
    selector = make_selector(
        job["method"],
        len(library),
        job["episodes"],
        seed=derive_seed(exp.seed, "eval.selector", chunk),
        **values,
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
        progress=job.get("progress"),
    )


def _episodes(job: dict) -> int:
    """The episodes a job plays."""
    trials = job["trials"] if job["method"] == "down_one" else len(job["types"])
    return trials * job["episodes"]


def _piece_name(job: dict) -> str:
    """A job's name in the piece cache."""
    return f"{job['method']}__{job['chunk']}"


def _piece_key(exp: ExperimentConfig, job: dict, key: dict | None) -> dict:
    """What a job's result depends on, beyond ``key``: the cache refuses a piece whose key
    differs."""
    piece = {**(key or {}), "method": job["method"], "chunk": job["chunk"], "seed": exp.seed}
    piece |= {"episodes": job["episodes"]}
    if job["method"] == "down_one":  # its own trial types, from its own seed stream
        return {**piece, "trials": job["trials"], "teammates": [repr(t) for t in exp.env.teammates]}
    if SELECTORS[job["method"]].uses_cross_play:
        piece |= {"values": job["values"].tolist()}
    return {
        **piece,
        "chunks": job["chunks"],
        "types": job["types"].tolist(),
        "allowed": None if job["allowed"] is None else job["allowed"].tolist(),
        "teammates": [repr(t) for t in job["teammates"]],
    }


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
    values: torch.Tensor | None = None,
) -> list[EvalResult]:
    """Each of ``methods`` (``down_one`` included) over the same trials ``types`` [N]; each
    selector's trials run as ``[workers] chunks`` chunks (chunk c from seeds of its own; one
    chunk reproduces the single-process run), Down One as one job of its own, all on the
    ``[workers]`` pool. Given a ``cache``, each finished job is kept with ``key`` (what else the
    results depend on) and a later call reuses it. ``values`` [E, E]: the library's cross-play
    fractions, for the selectors that use them (``uses_cross_play``)."""
    check_methods(methods)
    if uses_cross_play(methods) and values is None:
        needing = [m for m in methods if uses_cross_play([m])]
        raise ValueError(f"{needing} need the library's cross-play matrix: run `plastic crossplay`")
    slices = chunk_slices(len(types), exp.workers.chunks)
    common = {"exp": exp, "spec": spec, "library": library, "teammates": teammates}
    common |= {"values": values}
    # Down One first: the largest single job (every trial's episodes in one batch)
    jobs = [
        {**common, "method": "down_one", "chunk": 0, "trials": len(types), "episodes": episodes}
        for method in methods
        if method == "down_one"
    ] + [
        {
            **common,
            "method": method,
            "chunk": c,
            "chunks": len(slices),
            "types": types[part],
            "allowed": None if allowed is None else allowed[part],
            "episodes": episodes,
        }
        for method in methods
        if method != "down_one"
        for c, part in enumerate(slices)
    ]
    started = time.perf_counter()
    parts: dict[str, EvalResult] = {}  # by _piece_name
    piece_keys = {_piece_name(job): _piece_key(exp, job, key) for job in jobs}
    for name, piece_key in piece_keys.items():
        found = cache.get(name, piece_key) if cache else None
        if found is not None:
            parts[name] = found
    todo = [job for job in jobs if _piece_name(job) not in parts]
    if parts:
        print(f"{len(parts)} of {len(jobs)} jobs reused from an earlier run ({cache.folder})")
    local = exp.workers.backend == "local"
    total = sum(_episodes(job) for job in todo) if local else len(todo)
    with (
        make_pool(exp.workers) as pool,
        tqdm(
            total=total,
            unit="ep" if local else "job",
            disable=None,
            mininterval=5,
            desc="evaluate",
        ) as bar,
    ):
        for job in todo:
            job["progress"] = bar.update if local else None
        for job, result in pool.run(_trials_chunk, todo):
            name = _piece_name(job)
            parts[name] = result
            if cache is not None:
                cache.put(name, piece_keys[name], result)
            if not local:
                bar.update(1)
            elif job["method"] == "down_one":  # played in one batch: no progress of its own
                bar.update(_episodes(job))
    results = []
    for method in methods:
        if method == "down_one":
            result = parts["down_one__0"]
        else:
            pieces = [parts[f"{method}__{c}"] for c in range(len(slices))]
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
