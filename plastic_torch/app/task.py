"""The environment as the stages use it: its facts, env factories, the library's metadata."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from typing import Any

import torch
from torchrl.envs import EnvBase

from envs.hfo.env import make_env
from envs.hfo.task import task_facts
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.configs import differences
from plastic_torch.contract import TaskSpec
from plastic_torch.library import LibraryError, LibraryMeta, PolicyLibrary

__all__ = [
    "data_inputs",
    "env_factory",
    "library_inputs",
    "library_meta",
    "load_library",
    "task_spec",
]

EnvFactory = Callable[..., EnvBase]


def task_spec(exp: ExperimentConfig) -> TaskSpec:
    """The experiment's task as the learning side sees it."""
    facts = task_facts(exp.hfo_config(), exp.env.feature_set, exp.preset)
    facts.pop("builtin_teammates")
    return TaskSpec(**facts)


def env_factory(
    exp: ExperimentConfig, teammates: str | Sequence[Any], mode: str = "async"
) -> EnvFactory:
    """``make(seed, num_envs, types=None)`` of the experiment's env with ``teammates`` (one
    type, or a list that ``types`` [num_envs] indexes)."""
    config = exp.hfo_config()
    teammates = teammates if isinstance(teammates, str) else list(teammates)

    def make(seed: int, num_envs: int, types: torch.Tensor | None = None) -> EnvBase:
        return make_env(
            exp.preset,
            num_envs=num_envs,
            seed=seed,
            teammates=teammates,
            teammate_types=types,
            feature_set=exp.env.feature_set,
            config=config,
            off_ball_cycles=exp.env.off_ball_cycles,
            mode=mode,
            device=exp.device,
        )

    return make


def _plain(value: Any) -> Any:
    """JSON's view of a record (tuples as lists), so recorded and current compare equal."""
    return json.loads(json.dumps(value))


def data_inputs(exp: ExperimentConfig, spec: TaskSpec, teammate: str) -> dict:
    """What one type's exploration data depends on besides ``[collect]`` (recorded in its
    ``progress.json``; a later collect or train with other inputs is refused)."""
    return _plain(
        {
            "hfo": dataclasses.asdict(exp.hfo_config()),
            "feature_set": spec.feature_set,
            "off_ball_cycles": exp.env.off_ball_cycles,
            "teammate": teammate,
            "type_index": list(exp.env.teammates).index(teammate),
        }
    )


def library_inputs(exp: ExperimentConfig, spec: TaskSpec) -> dict:
    """What a library depends on (recorded in its metadata; a library trained from other
    inputs is refused, naming the fields)."""
    fqi = {k: v for k, v in dataclasses.asdict(exp.fqi).items() if k not in ("device", "progress")}
    collect = dataclasses.asdict(exp.collect)
    return _plain(
        {
            "hfo": dataclasses.asdict(exp.hfo_config()),
            "env": {**dataclasses.asdict(exp.env), "feature_set": spec.feature_set},
            "collect": {k: collect[k] for k in ("episodes", "shard_episodes", "seed")},
            "q": exp.q.to_dict(),
            "fqi": fqi,
            "model": dataclasses.asdict(exp.model),
            "train": {"combined_per_type": exp.train.combined_per_type},
        }
    )


def library_meta(exp: ExperimentConfig, spec: TaskSpec) -> LibraryMeta:
    """What a library trained in this experiment is for, and what it was trained from."""
    return LibraryMeta(
        feature_set=spec.feature_set,
        num_features=spec.num_features,
        num_actions=spec.num_actions,
        num_teammates=spec.num_teammates,
        preset=exp.preset,
        extra={
            "hfo": exp.hfo,
            "experiment": exp.name,
            "env_version": spec.env_version,
            "inputs": library_inputs(exp, spec),
        },
    )


def load_library(exp: ExperimentConfig, folder, spec: TaskSpec) -> PolicyLibrary:
    """The library in ``folder``, refused (LibraryError) when it does not fit the task or was
    trained from other inputs than the experiment's (the fields named)."""
    library = PolicyLibrary.load(folder, device=exp.device)
    library.check_compatible(
        spec.feature_set, spec.num_features, spec.num_actions, spec.num_teammates
    )
    library.check_env_version(spec.env_version)
    changed = differences(library.meta.extra.get("inputs", {}), library_inputs(exp, spec))
    if changed:
        raise LibraryError(
            f"{folder} was trained from other settings ({'; '.join(changed)}); train again "
            "(remove the folder) or use another experiment name (--set name=...)"
        )
    return library
