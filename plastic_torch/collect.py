"""Collecting exploration data: exactly N episodes per teammate type, on disk, resumable.

Works with any torchrl environment that follows the SMDP convention (``envs.hfo``'s env is one):
each frame has ``next/decision`` (an option ended there), and ``next/option`` holds that option's
start ``observation`` and ``teammates`` (and, where the task has one, ``ball``: its x and y
first), its ``action``, summed ``reward`` and ``cycles``; ``next``
carries the observation, ``action_mask``, ``teammates``, ``done`` and ``status`` after it. Frames
come from a torchrl :class:`~torchrl.collectors.Collector` (auto-resetting ended episodes).

Data of one teammate type lives in ``<root>/<type>/``: shards ``shard_00000/ ...``, each a
memory-mapped TensorDict of the transitions of ``shard_episodes`` whole episodes, and a
``progress.json`` listing the finished shards. A shard is written under a temporary name and
renamed when complete, and shard ``k`` is always played from seed ``seed + k`` in fresh
environments, so a run killed at any point and started again with the same command continues
with the next missing shard and ends with exactly the requested episodes, none twice.

Within a shard, the first ``shard_episodes`` episodes to *start* are kept (start order does not
depend on how an episode goes, so the kept episodes are an unbiased sample); episodes started
after the quota are played out and dropped.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from plastic_torch.configs import differences

__all__ = [
    "CollectConfig",
    "collect_type",
    "finished_shards",
    "load_transitions",
    "missing_shards",
    "num_shards",
    "play_shard",
    "shard_damage",
    "transitions_from_frames",
    "write_shard",
]

Policy = Callable[[TensorDictBase], TensorDictBase]


@dataclass(frozen=True)
class CollectConfig:
    """How much to collect and how."""

    episodes: int = 100_000  # episodes per teammate type (the paper: 100,000)
    num_envs: int = 1024  # episodes played in parallel
    shard_episodes: int = 10_000  # episodes per shard: what a restart can lose at most
    frames_per_batch: int = 32  # env steps per collector batch (times num_envs frames)
    seed: int = 0  # shard k plays from seed + k

    def __post_init__(self) -> None:
        for name in ("episodes", "num_envs", "shard_episodes", "frames_per_batch"):
            if getattr(self, name) <= 0:
                raise ValueError(f"CollectConfig.{name} = {getattr(self, name)}: must be positive")


def transitions_from_frames(frames: TensorDictBase, episode_id: torch.Tensor) -> TensorDict:
    """The SMDP transitions of ``frames`` (``[N]`` flat) whose ``episode_id`` (``[N]``) is kept
    (>= 0) and where an option ended."""
    nxt = frames.get("next")
    keep = nxt.get("decision").reshape(-1) & (episode_id >= 0)
    idx = keep.nonzero().squeeze(1)
    option = nxt.get("option")[idx]
    sub = nxt[idx]
    fields = {
        "observation": option.get("observation"),
        "action": option.get("action").reshape(-1),
        "reward": option.get("reward").reshape(-1),
        "tau": option.get("cycles").reshape(-1),
        "next_observation": sub.get("observation"),
        "done": sub.get("done").reshape(-1),
        "legal_next": sub.get("action_mask"),
        "teammates": option.get("teammates"),
        "next_teammates": sub.get("teammates"),
        "status": sub.get("status").reshape(-1),
        "teammate_type": sub.get("teammate_type").reshape(-1),
        "episode": episode_id[idx],
    }
    if "ball" in option:
        fields["ball"] = option.get("ball")
    return TensorDict(fields, batch_size=[idx.numel()])


def _play_shard(
    make_env: Callable[[int, int], EnvBase],
    policy: Policy,
    episodes: int,
    config: CollectConfig,
    seed: int,
    first_episode: int,
) -> TensorDict:
    """Play until ``episodes`` episodes (the first to start) have ended; their transitions."""
    env = make_env(seed, config.num_envs)
    B = config.num_envs
    collector = Collector(
        env, policy, frames_per_batch=B * config.frames_per_batch, total_frames=-1
    )
    slot_episode = torch.full((B,), -1, dtype=torch.long)  # the kept episode each slot plays
    started = 0
    fresh = torch.ones(B, dtype=torch.bool)  # the slot starts an episode at its next frame
    ended = 0
    chunks = []
    try:
        for batch in collector:
            batch = batch.reshape(B, -1).cpu()  # [B, T]
            T = batch.shape[1]
            ids = torch.empty(B, T, dtype=torch.long)
            done = batch.get(("next", "done")).reshape(B, T)
            for t in range(T):
                starting = fresh.nonzero().squeeze(1)
                take = starting[: max(0, episodes - started)]
                slot_episode[starting] = -1
                slot_episode[take] = first_episode + started + torch.arange(take.numel())
                started += take.numel()
                ids[:, t] = slot_episode
                ended += int((done[:, t] & (slot_episode >= 0)).sum())
                fresh = done[:, t].clone()
                slot_episode = torch.where(fresh, -1, slot_episode)
            chunks.append(transitions_from_frames(batch.reshape(-1), ids.reshape(-1)))
            if ended >= episodes:
                break
    finally:
        collector.shutdown()
    return torch.cat(chunks)


def collect_type(
    root: str | Path,
    type_name: str,
    make_env: Callable[[int, int], EnvBase],
    policy: Policy,
    config: CollectConfig,
    log: Callable[[str], None] = print,
    env_version: str | None = None,
) -> Path:
    """Collect ``config.episodes`` episodes with one teammate type into ``root/type_name``.

    Args:
        make_env: ``(seed, num_envs) -> env`` whose episodes all play with this type.
        policy: the exploration policy (``tensordict -> tensordict`` with ``action``).
        env_version: the environment's version, recorded in the folder and checked on resume
            (None: not recorded, not checked).

    Returns:
        The type's folder. Running again with the same arguments continues an interrupted run.
    """
    folder = Path(root) / type_name
    for k, episodes in missing_shards(folder, config, env_version):
        started = time.perf_counter()
        data = play_shard(make_env, policy, config, k)
        write_shard(folder, config, k, data, time.perf_counter() - started, env_version)
        log(f"{type_name}: shard {k} {episodes} episodes, {data.shape[0]} transitions")
    return folder


def shard_episodes(config: CollectConfig, k: int) -> int:
    """Episodes of shard ``k`` (the last one may be short)."""
    return min(config.shard_episodes, config.episodes - k * config.shard_episodes)


def num_shards(config: CollectConfig) -> int:
    """Shards of a full collection."""
    return -(-config.episodes // config.shard_episodes)


def missing_shards(
    folder: str | Path,
    config: CollectConfig,
    env_version: str | None = None,
    inputs: dict | None = None,
    log: Callable[[str], None] | None = None,
) -> list[tuple[int, int]]:
    """``(k, episodes)`` of the shards of ``folder`` not yet written, or written and damaged
    since (those are collected again; ``log`` says why).

    Raises:
        ValueError: the folder holds data collected with other settings, or (given
            ``env_version`` / ``inputs``) by another version of the environment or from other
            inputs (the differing fields named).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    done = _read_progress(folder, config, env_version, inputs)["shards"]
    out = []
    for k in range(num_shards(config)):
        name = _name(k)
        damage = shard_damage(folder, name, done[name]) if name in done else None
        if damage and log is not None:
            log(f"{folder / name} is damaged ({damage}): collecting it again")
        if name not in done or damage:
            out.append((k, shard_episodes(config, k)))
    return out


def shard_damage(folder: Path, name: str, record: dict) -> str | None:
    """What is wrong with a finished shard's files (None: intact): its folder, ``meta.json``
    or a tensor file missing, a file whose size is not its tensor's, or a row count other than
    the one recorded when it was written. Checked without opening the memory maps (which would
    grow a truncated file back)."""
    shard = folder / name
    try:
        meta = json.loads((shard / "meta.json").read_text())
    except (OSError, ValueError) as err:
        return f"no readable meta.json ({type(err).__name__})"
    for key, info in meta.items():
        if not isinstance(info, dict) or "shape" not in info:
            continue
        path = shard / f"{key}.memmap"
        itemsize = torch.empty((), dtype=getattr(torch, info["dtype"].split(".")[-1])).itemsize
        expected = math.prod(info["shape"]) * itemsize
        if not path.exists():
            return f"{path.name} is missing"
        if path.stat().st_size != expected:
            return f"{path.name} has {path.stat().st_size} bytes, its tensor {expected}"
        if info["shape"] and info["shape"][0] != record.get("transitions", info["shape"][0]):
            return f"{key} has {info['shape'][0]} rows, {record['transitions']} were written"
    return None


def play_shard(
    make_env: Callable[[int, int], EnvBase], policy: Policy, config: CollectConfig, k: int
) -> TensorDict:
    """Shard ``k``'s transitions: its episodes played from seed ``config.seed + k`` in fresh
    environments (the same data wherever and whenever it is played)."""
    return _play_shard(
        make_env,
        policy,
        shard_episodes(config, k),
        config,
        config.seed + k,
        k * config.shard_episodes,
    )


def write_shard(
    folder: str | Path,
    config: CollectConfig,
    k: int,
    data: TensorDict,
    seconds: float = 0.0,
    env_version: str | None = None,
    inputs: dict | None = None,
) -> None:
    """Shard ``k`` into ``folder`` atomically (a temporary folder renamed), then progress.json."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    progress = _read_progress(folder, config, env_version, inputs)  # refuses other settings
    name = _name(k)
    tmp = folder / f".{name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    data.memmap_(prefix=str(tmp))
    # a shard renamed by a run killed before it updated progress.json is not counted: replace it
    shutil.rmtree(folder / name, ignore_errors=True)
    os.replace(tmp, folder / name)
    progress["shards"][name] = {
        "episodes": shard_episodes(config, k),
        "transitions": data.shape[0],
        "seconds": round(seconds, 2),
    }
    _write_json(folder / "progress.json", progress)


def _name(k: int) -> str:
    return f"shard_{k:05d}"


def _read_progress(
    folder: Path,
    config: CollectConfig,
    env_version: str | None = None,
    inputs: dict | None = None,
) -> dict:
    path = folder / "progress.json"
    wanted = asdict(config)
    if not path.exists():
        progress = {"config": wanted, "env_version": env_version, "inputs": inputs, "shards": {}}
        _write_json(path, progress)
        return progress
    progress = json.loads(path.read_text())
    check_env_version(folder, progress, env_version)
    check_inputs(folder, progress.get("inputs"), inputs)
    fixed = ("episodes", "shard_episodes", "seed")
    changed = [k for k in fixed if progress["config"].get(k) != wanted[k]]
    if changed:
        raise ValueError(
            f"{folder} holds data collected with other settings ({', '.join(changed)}: "
            f"{[progress['config'].get(k) for k in changed]}, now {[wanted[k] for k in changed]}); "
            "use another folder or the same settings"
        )
    return progress


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def check_env_version(folder: Path, progress: dict, env_version: str | None) -> None:
    """Refuse data that another version of the environment collected (``env_version`` None:
    no check). Folders from before versions were recorded count as another version."""
    found = progress.get("env_version")
    if env_version is not None and found != env_version:
        by = f"env {found}" if found else "an unrecorded env version"
        raise ValueError(
            f"{folder} holds data collected by {by}; "
            f"this code is env {env_version}, whose dynamics differ. Collect again under another "
            "experiment name (--set name=...) or remove the folder"
        )


def check_inputs(folder: Path, recorded: dict | None, inputs: dict | None) -> None:
    """Refuse data made from other inputs (``inputs`` None: no check), naming what differs."""
    if inputs is None:
        return
    if recorded is None:
        raise ValueError(
            f"{folder} records no inputs (its data predates their recording); collect again "
            "under another experiment name (--set name=...) or remove the folder"
        )
    changed = differences(recorded, inputs)
    if changed:
        raise ValueError(
            f"{folder} holds data made from other settings ({'; '.join(changed)}); use another "
            "experiment name (--set name=...) or the same settings"
        )


def load_transitions(
    folder: str | Path,
    env_version: str | None = None,
    inputs: dict | None = None,
    require: CollectConfig | None = None,
) -> TensorDict:
    """All finished shards of one type's folder, concatenated (in memory), after the checks of
    :func:`finished_shards` (the same arguments)."""
    folder = Path(folder)
    shards = finished_shards(folder, env_version, inputs, require)
    parts = [TensorDict.load_memmap(str(folder / name)) for name in shards]
    names, keys = list(shards), [set(p.keys()) for p in parts]
    odd = [name for name, k in zip(names, keys, strict=True) if k != keys[0]]
    if odd:
        raise ValueError(
            f"{folder}: shards {odd} hold other entries than {names[0]} (collected by another "
            "version of the code); delete the folder and collect again"
        )
    return torch.cat([p.to_tensordict() for p in parts])


def finished_shards(
    folder: str | Path,
    env_version: str | None = None,
    inputs: dict | None = None,
    require: CollectConfig | None = None,
) -> dict[str, dict]:
    """The finished shards of one type's folder, checked without loading them: their records
    (``episodes``, ``transitions``, ``seconds``) by name, in order.

    Args:
        env_version, inputs: refuse data collected by another version of the environment, or
            from other inputs (None: not checked).
        require: refuse a collection that has not finished all of this config's shards.

    Raises:
        ValueError: the above, or a damaged shard (named, with what is wrong; ``collect``
            collects it again).
    """
    folder = Path(folder)
    path = folder / "progress.json"
    if not path.exists():
        raise FileNotFoundError(f"no collected data in {folder} (no progress.json)")
    progress = json.loads(path.read_text())
    check_env_version(folder, progress, env_version)
    check_inputs(folder, progress.get("inputs"), inputs)
    shards = progress["shards"]
    if not shards:
        raise ValueError(f"{folder} has no finished shard yet")
    damaged = {n: d for n in sorted(shards) if (d := shard_damage(folder, n, shards[n]))}
    if damaged:
        what = "; ".join(f"{n}: {d}" for n, d in damaged.items())
        raise ValueError(f"{folder} has damaged shards ({what}); run collect again to redo them")
    if require is not None:
        missing = [k for k in range(num_shards(require)) if _name(k) not in shards]
        if missing:
            raise ValueError(
                f"{folder} is an unfinished collection: {len(shards)} of "
                f"{num_shards(require)} shards (missing {missing}); finish it with collect, or "
                "set train.allow_partial = true to train on what is there"
            )
    return {name: shards[name] for name in sorted(shards)}
