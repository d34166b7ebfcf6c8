"""An experiment's configuration: one TOML file with a table per stage.

```toml
[hfo]        # the task (read by envs.hfo.HFOConfig: preset, time_limit, ...)
[env]        # the ad hoc agent's environment: teammates, feature_set, off_ball_cycles, num_envs
[collect]    # plastic_torch.collect.CollectConfig
[q]          # plastic_torch.q_function.QConfig (with a [q.tile_coding] table)
[fqi]        # plastic_torch.fqi.FQIConfig
[model]      # plastic_torch.teammate_model.TeammateModelConfig
[train]      # TrainSettings: the combined policy's data
[workers]    # plastic_torch.workers.WorkerSettings: local or Ray workers for collect / evaluate
```

Top-level keys: ``name``, ``seed`` and ``device`` (``"cpu"``, ``"cuda"``, ``"cuda:1"``, ...: where
every stage simulates, fits and evaluates; ``plastic <stage> --device`` overrides it). Every table
is optional (defaults apply); an unknown table or key is an error naming it and the allowed ones.
``apply_overrides`` (``--set fqi.iterations=10``) edits the document before loading.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from plastic_torch.collect import CollectConfig
from plastic_torch.config_overrides import apply_overrides
from plastic_torch.fqi import FQIConfig
from plastic_torch.q_function import QConfig
from plastic_torch.teammate_model import TeammateModelConfig
from plastic_torch.workers import WorkerSettings

__all__ = ["EnvSettings", "ExperimentConfig", "TrainSettings", "check_device", "load_experiment"]

SEVEN_STYLES = (
    "sharpshooter",
    "possession",
    "wing_play",
    "long_ball",
    "soloist",
    "formation",
    "counter",
)


@dataclass(frozen=True)
class EnvSettings:
    """The ad hoc agent's environment."""

    teammates: tuple[str, ...] = SEVEN_STYLES  # the teammate types (the library's entries)
    feature_set: str | None = None  # None: the preset's ("paper" limited, "hfo" full)
    off_ball_cycles: int = 5  # cycles an off-ball move lasts
    num_envs: int = 1024  # episodes in parallel while collecting / evaluating


@dataclass(frozen=True)
class TrainSettings:
    """What ``plastic train`` fits beyond each type's FQI and model."""

    combined_per_type: int | None = 200_000  # transitions per type in the combined policy's data
    # (None: all; the paper used all, which at 100,000 episodes x 7 types exceeds 8 GB here)


@dataclass(frozen=True)
class ExperimentConfig:
    name: str = "limited"
    seed: int = 0
    device: str = "cpu"  # where the stages run: the env, FQI, the library in evaluation
    hfo: dict[str, Any] = field(default_factory=lambda: {"preset": "limited"})
    env: EnvSettings = field(default_factory=EnvSettings)
    collect: CollectConfig = field(default_factory=CollectConfig)
    q: QConfig = field(default_factory=QConfig)
    fqi: FQIConfig = field(default_factory=FQIConfig)
    model: TeammateModelConfig = field(default_factory=TeammateModelConfig)
    train: TrainSettings = field(default_factory=TrainSettings)
    workers: WorkerSettings = field(default_factory=WorkerSettings)

    @property
    def preset(self) -> str:
        return str(self.hfo.get("preset", "limited"))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_TABLES = {"hfo", "env", "collect", "q", "fqi", "model", "train", "workers"}
_TOP = {"name", "seed", "device"}


def check_device(device: str) -> str:
    """``device`` if torch can run on it here; ValueError naming the problem otherwise."""
    import torch

    try:
        parsed = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"device = {device!r} is not a torch device ({err})") from None
    if parsed.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(
                f"device = {device!r}, but CUDA is not available here "
                "(torch.cuda.is_available() is False); use device = 'cpu'"
            )
        if parsed.index is not None and parsed.index >= torch.cuda.device_count():
            raise ValueError(
                f"device = {device!r}, but this machine has {torch.cuda.device_count()} GPU(s)"
            )
    elif parsed.type != "cpu":
        raise ValueError(f"device = {device!r}: the stages run on 'cpu' or 'cuda[:i]'")
    return device


def _strict(cls: type, data: dict[str, Any], table: str):
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"[{table}] unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    try:
        return cls(**data)
    except (TypeError, ValueError) as err:
        raise ValueError(f"[{table}] {err}") from err


def load_experiment(
    path: str | Path | None = None, overrides: list[str] | None = None
) -> ExperimentConfig:
    """Read a TOML experiment file (defaults when None) and apply ``--set`` overrides."""
    doc: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"config file {path} does not exist")
        try:
            doc = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"config file {path} is not valid TOML: {err}") from err
    doc = apply_overrides(doc, overrides or [])
    unknown = sorted(set(doc) - _TABLES - _TOP)
    if unknown:
        raise ValueError(f"unknown table(s) or key(s) {unknown}; allowed: {sorted(_TABLES | _TOP)}")
    env = dict(doc.get("env", {}))
    if "teammates" in env:
        env["teammates"] = tuple(env["teammates"])
    q = dict(doc.get("q", {}))
    try:
        q_config = QConfig.from_dict(q) if q else QConfig()
    except (TypeError, ValueError, KeyError) as err:
        raise ValueError(f"[q] {err}") from err
    device = check_device(str(doc.get("device", "cpu")))
    fqi = dict(doc.get("fqi", {}))
    if "device" in fqi and fqi["device"] != device:
        raise ValueError(
            f"[fqi] device = {fqi['device']!r} differs from the experiment's device = {device!r}: "
            "set the top-level device (or --device), which every stage uses"
        )
    fqi["device"] = device
    workers = _strict(WorkerSettings, dict(doc.get("workers", {})), "workers")
    if workers.backend == "ray" and device != "cpu":
        raise ValueError(
            f"workers.backend = 'ray' with device = {device!r}: Ray tasks are given no GPU here; "
            "run GPU stages with the local backend"
        )
    return ExperimentConfig(
        name=str(doc.get("name", Path(path).stem if path else "limited")),
        seed=int(doc.get("seed", 0)),
        device=device,
        hfo=dict(doc.get("hfo", {"preset": "limited"})),
        env=_strict(EnvSettings, env, "env"),
        collect=_strict(CollectConfig, dict(doc.get("collect", {})), "collect"),
        q=q_config,
        fqi=_strict(FQIConfig, fqi, "fqi"),
        model=_strict(TeammateModelConfig, dict(doc.get("model", {})), "model"),
        train=_strict(TrainSettings, dict(doc.get("train", {})), "train"),
        workers=workers,
    )
