"""Every random stream of an experiment, seeded from its one top-level ``seed``.

``derive_seed(seed, stream, *keys)`` is the only place a stream's seed is made. Each stream is
named for what it seeds; its keys say which copy (a shard, a chunk of trials, a type's index in
``[env] teammates``). A stream's seed depends on the experiment's seed and its own keys only, so
a shard or a chunk gives the same numbers on any worker, in any order, after any restart, and
collecting a subset of the types (``--types``) gives each type the data of a full collection.

| stream | keys | seeds |
|---|---|---|
| ``collect.env`` | shard k | the environments of shard k (``CollectConfig.seed + k``) |
| ``collect.policy`` | type index i, shard k | the exploration policy of type i's shard k |
| ``train.q_init`` | | the Q functions' initial weights (``QConfig.seed``) |
| ``train.fqi`` | | FQI's draws: minibatches, the probe set (``FQIConfig.seed``) |
| ``train.model`` | | the teammate models' subset past capacity (``TeammateModelConfig.seed``) |
| ``train.combined`` | | the per-type subsets of the combined policy's data |
| ``eval.trial_types`` | | the trials' true types |
| ``eval.selector`` | chunk c | the selector of chunk c of a method's trials (random, bandit) |
| ``eval.env`` | chunk c | the environments of chunk c of a method's trials |
| ``eval.down_one`` | | the all-scripted Down One matches |
| ``crossplay.env`` | chunk c | the environments of chunk c of the cross-play rows |
| ``crossplay.random_agent`` | | the random-legal reference row |
| ``playstyles.env`` | row r | the environments of the play-style report's row r |
| ``heldout.styles`` | | the sampled held-out styles |
| ``heldout.fixed`` | chunk c | the environments of chunk c of the fixed library policies' rows |
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["STREAMS", "derive_seed"]

STREAMS: dict[str, Callable[..., int]] = {
    "collect.env": lambda seed, shard: seed + shard,
    "collect.policy": lambda seed, type_index, shard: (
        seed * 1_000_003 + 7919 * type_index + shard + 1
    ),
    "train.q_init": lambda seed: seed,
    "train.fqi": lambda seed: seed,
    "train.model": lambda seed: seed,
    "train.combined": lambda seed: seed,
    "eval.trial_types": lambda seed: seed + 7_000_001,
    "eval.selector": lambda seed, chunk: seed + 1_000_033 * chunk,
    "eval.env": lambda seed, chunk: seed + 1 + 7919 * chunk,
    "eval.down_one": lambda seed: seed,
    "crossplay.env": lambda seed, chunk: seed + 3 + 7919 * chunk,
    "crossplay.random_agent": lambda seed: seed + 11,
    "playstyles.env": lambda seed, row: seed + 17 + 7919 * row,
    "heldout.styles": lambda seed: seed + 5,
    "heldout.fixed": lambda seed, chunk: seed + 13 + 7919 * chunk,
}


def derive_seed(seed: int, stream: str, *keys: int) -> int:
    """The seed of ``stream`` (a name of :data:`STREAMS`) for ``keys`` in the experiment of
    ``seed``. Raises ValueError for an unknown stream or the wrong number of keys."""
    if stream not in STREAMS:
        raise ValueError(f"unknown seed stream {stream!r}; known: {sorted(STREAMS)}")
    formula = STREAMS[stream]
    wanted = formula.__code__.co_argcount - 1
    if len(keys) != wanted:
        raise ValueError(f"seed stream {stream!r} takes {wanted} key(s), got {len(keys)}")
    return int(formula(int(seed), *(int(k) for k in keys)))
