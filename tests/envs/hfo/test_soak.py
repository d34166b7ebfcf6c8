"""The soak record: every ended episode counted once, healthy states, bounded memory."""

from __future__ import annotations

from envs.hfo.params import HFOConfig
from envs.hfo.tools.soak import soak


def test_soak_counts_every_episode_and_finds_no_bad_state():
    record = soak(HFOConfig.preset("limited"), episodes=2000, batch_size=512, seed=1, samples=5)
    assert record["episodes"] >= 2000
    assert sum(record["statuses"].values()) == record["episodes"]
    assert record["statuses"]["GOAL"] > 0 and record["statuses"]["CAPTURED_BY_DEFENSE"] > 0
    assert record["cycles_with_nan_or_inf"] == 0
    assert record["cycles_with_object_outside_margin"] == 0
    assert record["cycles"] % 512 == 0 and record["cycles"] >= 2000 * 10
    assert len(record["resident_mb"]) >= 5 and record["resident_growth_after_warmup_mb"] < 200
