"""A tiny experiment config (limited HFO, two teammate types) for end-to-end tests."""

from __future__ import annotations


def tiny_config(
    name: str, episodes: int, shard_episodes: int, capacity: int, workers: str = ""
) -> str:
    """TOML text of an experiment named ``name`` collecting ``episodes`` per type. Its stages
    run in the test's process (``[workers] backend = "local"``: no workers to start, and
    functions a test patches stay patched) unless ``workers`` (the table's lines) says
    otherwise; the tests of the default ``processes`` backend set it."""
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
[workers]
{workers or 'backend = "local"'}
"""
