"""``plastic collect``: exploration data, ``[collect] episodes`` per teammate type, resumable."""

from __future__ import annotations

import time
from pathlib import Path

from envs.hfo.reference_agents import RandomLegalPolicy
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.task import data_inputs, env_factory, task_spec
from plastic_torch.collect import missing_shards, play_shard, write_shard
from plastic_torch.workers import make_pool

__all__ = ["run"]


def _shard(job: tuple) -> tuple:
    """One shard of exploration data (runs on a worker): ``(exp, type, type index, k)`` ->
    ``(transitions, seconds)``, the same on any worker, in any order, after any restart."""
    exp, teammate, i, k = job
    started = time.perf_counter()
    policy = RandomLegalPolicy(derive_seed(exp.seed, "collect.policy", i, k), exp.device)
    data = play_shard(env_factory(exp, teammate), policy, exp.collect, k)
    return data, time.perf_counter() - started


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """The missing shards of every type (or of ``[collect] types``), on the configured
    workers, each written as it finishes; returns the data folder."""
    spec = task_spec(exp)
    version = spec.env_version
    teammates = list(exp.env.teammates)
    wanted = exp.collect.types or teammates
    c = exp.collect
    print(
        f"collecting {c.episodes:,} episodes per type ({len(wanted)} types, shards of "
        f"{c.shard_episodes:,}) into {run_dir.data}"
    )
    with run_dir.stage(exp, "collect", version):
        inputs = {t: data_inputs(exp, spec, t) for t in wanted}
        jobs = [
            (exp, teammate, teammates.index(teammate), k)
            for teammate in wanted
            for k, _ in missing_shards(
                run_dir.data / teammate, c, version, inputs[teammate], log=print
            )
        ]
        started = time.perf_counter()
        with make_pool(exp.workers) as pool:
            for (_, teammate, _, k), (data, seconds) in pool.run(_shard, jobs):
                folder = run_dir.data / teammate
                write_shard(folder, c, k, data, seconds, version, inputs[teammate])
                print(f"{teammate}: shard {k}, {data.shape[0]} transitions in {seconds:.1f} s")
        print(f"collected {len(jobs)} shards in {time.perf_counter() - started:.1f} s")
    print(f"data:    {run_dir.data}")
    return run_dir.data
