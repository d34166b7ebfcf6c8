"""The environment as the stages use it: its facts, env factories, the library's metadata."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import torch
from torchrl.envs import EnvBase

from envs.hfo.env import make_env
from envs.hfo.task import task_facts
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.contract import TaskSpec
from plastic_torch.library import LibraryMeta, PolicyLibrary

__all__ = ["env_factory", "library_meta", "load_library", "task_spec"]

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


def library_meta(exp: ExperimentConfig, spec: TaskSpec) -> LibraryMeta:
    """What a library trained in this experiment is for."""
    return LibraryMeta(
        feature_set=spec.feature_set,
        num_features=spec.num_features,
        num_actions=spec.num_actions,
        num_teammates=spec.num_teammates,
        preset=exp.preset,
        extra={"hfo": exp.hfo, "experiment": exp.name, "env_version": spec.env_version},
    )


def load_library(exp: ExperimentConfig, folder, spec: TaskSpec) -> PolicyLibrary:
    """The library in ``folder``, refused (LibraryError) when it does not fit the task."""
    library = PolicyLibrary.load(folder, device=exp.device)
    library.check_compatible(
        spec.feature_set, spec.num_features, spec.num_actions, spec.num_teammates
    )
    library.check_env_version(spec.env_version)
    return library
