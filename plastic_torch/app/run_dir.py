"""A run folder and what it records of how its files were made.

``runs/<name>__<seed>/`` holds one experiment: ``data/<type>/`` (exploration shards),
``library/`` (the policy library), ``<results>/`` (evaluations), ``tb/<stage>__<time>/``
(tensorboard), ``config.toml`` (the resolved config of the latest stage; a stage into another
results folder writes its own there) and ``provenance.json`` (per stage: the env version, ``git
describe`` and whether the tree was dirty, the command line, package versions, device, threads,
machine, date, wall time and peak memory). Every results file a stage writes carries its
stage's provenance record.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plastic_torch.app.config import ExperimentConfig, config_document, to_toml
from plastic_torch.files import atomic_write_text

__all__ = ["RUNS", "RunDir", "provenance"]

#: the results folder of a run (``[evaluate] results``'s default); a stage into another one
#: records itself beside it
DEFAULT_RESULTS = "results"

RUNS = Path("runs")
_PACKAGES = ("torch", "numpy", "torchrl", "tensordict", "tensorboard")


def _git(*args: str) -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, timeout=10, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def _versions() -> dict[str, str | None]:
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def _cpu() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def _peak_memory_mb() -> float:
    """Peak resident memory of this process and its finished children, MB (Linux: ru_maxrss
    is in KB)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return round(max(own, children) / 1024, 1)


def provenance(exp: ExperimentConfig, stage: str, env_version: str) -> dict[str, Any]:
    """What a stage's outputs were made by, at its start (wall time and memory come at the
    end: :meth:`RunDir.stage`)."""
    import torch

    status = _git("status", "--porcelain", "--untracked-files=no")
    return {
        "stage": stage,
        "experiment": exp.name,
        "seed": exp.seed,
        "config": json.loads(json.dumps(config_document(exp))),  # as run, as JSON holds it
        "env_version": env_version,
        "git_describe": _git("describe", "--always", "--dirty", "--tags"),
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": None if status is None else bool(status),
        "command": sys.argv,
        "packages": _versions(),
        "device": exp.device,
        "torch_threads": torch.get_num_threads(),
        "machine": {
            "cpu": _cpu(),
            "cores": os.cpu_count(),
            "platform": platform.platform(),
            # the vector instructions torch's CPU kernels use: float sums, and so seeded runs,
            # can differ between capabilities
            "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        },
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


@dataclass
class RunDir:
    """The folder of one experiment (``runs/<name>__<seed>/``) and its records."""

    root: Path
    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    """The provenance of the stages run in this process, by stage."""

    @classmethod
    def for_experiment(cls, exp: ExperimentConfig, runs: str | Path = RUNS) -> RunDir:
        return cls(Path(runs) / f"{exp.name}__{exp.seed}")

    @property
    def data(self) -> Path:
        return self.root / "data"

    def library(self, name: str = "library") -> Path:
        return self.root / name

    def results(self, name: str = DEFAULT_RESULTS) -> Path:
        return self.root / name

    def tensorboard(self, stage: str) -> Path:
        """A fresh tensorboard folder for one call of a stage."""
        return self.root / "tb" / f"{stage}__{time.strftime('%Y%m%d-%H%M%S')}"

    @contextlib.contextmanager
    def stage(
        self, exp: ExperimentConfig, stage: str, env_version: str, results: str = DEFAULT_RESULTS
    ) -> Iterator[dict]:
        """Run a stage in this folder, alone: a lock that a second process asking for the folder
        is refused (naming the holder), ``config.toml`` and the stage's ``provenance.json``
        entry at the start, then its wall time, peak memory and whether it finished at the end
        (also on an error). Yields the record, which results files embed.

        ``results``: the results folder a stage writes into; a stage into another folder than
        the default is recorded as ``"<stage>:<folder>"``, beside the default's record, not over
        it, and writes its config into that folder, not over the run's ``config.toml``."""
        variant = results != DEFAULT_RESULTS
        key = f"{stage}:{results}" if variant else stage
        config_path = (self.results(results) if variant else self.root) / "config.toml"
        with self._lock():
            yield from self._recorded(exp, stage, env_version, key, config_path)

    @contextlib.contextmanager
    def _lock(self) -> Iterator[None]:
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.root / ".lock", "a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.seek(0)
                holder = handle.read().strip() or "another process"
                raise ValueError(
                    f"{self.root} is in use by {holder}; wait for it, or use another experiment "
                    "name (--set name=...)"
                ) from None
            handle.seek(0)
            handle.truncate()
            handle.write(f"plastic (pid {os.getpid()})\n")
            handle.flush()
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def _recorded(
        self, exp: ExperimentConfig, stage: str, env_version: str, key: str, config_path: Path
    ) -> Iterator[dict]:
        config_path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(config_path, to_toml(exp))
        record = provenance(exp, stage, env_version)
        self.records[key] = record
        started = time.perf_counter()
        record["finished"] = False
        self._save(key, record)
        try:
            yield record
            record["finished"] = True
        finally:
            record["wall_s"] = round(time.perf_counter() - started, 1)
            record["peak_memory_mb"] = _peak_memory_mb()
            self._save(key, record)

    def _save(self, stage: str, record: dict[str, Any]) -> None:
        path = self.root / "provenance.json"
        stages: dict[str, Any] = {}
        if path.exists():
            with contextlib.suppress(ValueError):
                stages = json.loads(path.read_text()).get("stages", {})
        stages[stage] = record
        atomic_write_text(path, json.dumps({"stages": stages}, indent=1) + "\n")
