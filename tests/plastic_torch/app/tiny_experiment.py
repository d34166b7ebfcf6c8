"""A tiny experiment config (limited HFO, two teammate types) for end-to-end tests."""

from __future__ import annotations


def tiny_config(name: str, episodes: int, shard_episodes: int, capacity: int) -> str:
    """TOML text of an experiment named ``name`` collecting ``episodes`` per type."""
    return f"""
name = "{name}"
[hfo]
preset = "limited"
[env]
teammates = ["playmaker", "soloist"]
[collect]
episodes = {episodes}
num_envs = 32
shard_episodes = {shard_episodes}
frames_per_batch = 8
[q.tile_coding]
table_size = 16384
num_tilings = 4
[fqi]
iterations = 3
progress = false
[model]
capacity = {capacity}
"""
