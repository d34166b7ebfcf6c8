"""The benchmark harness: records and the alternating comparison, on scenarios of known speed."""

from __future__ import annotations

import time

import pytest

from envs.hfo.tools import bench


@pytest.fixture
def sleepy_scenarios(monkeypatch):
    """Two scenarios of known rates: 10 cycles per 2 ms step and per 4 ms step."""

    def sleeper(step_seconds: float):
        def build(batch_size: int, device: str, seed: int):
            def step():
                time.sleep(step_seconds)
                return 10, 1, 2

            return step

        return build

    monkeypatch.setitem(bench.SCENARIOS, "test/fast", sleeper(0.002))
    monkeypatch.setitem(bench.SCENARIOS, "test/slow", sleeper(0.004))


def test_record_counts_cycles_episodes_and_decisions(sleepy_scenarios):
    record = bench.run_record("test/fast", 8, seconds=0.2)
    assert 2_000 < record.cycles_per_s <= 5_000  # at most 10 cycles per 2 ms
    assert record.episodes_per_s == pytest.approx(record.cycles_per_s / 10, rel=1e-3)
    assert record.decisions_per_s == pytest.approx(record.cycles_per_s / 5, rel=1e-3)


def test_comparison_gives_the_ratio_of_the_rates(sleepy_scenarios):
    out = bench.compare_records("test/slow", "test/fast", 8, rounds=3, seconds=0.1)
    assert out.rounds == 3 and out.name == "test/slow" and out.baseline == "test/fast"
    assert 0.4 < out.ratio < 0.65  # 4 ms against 2 ms a step, plus the sleeps' overhead
    low, high = out.ratio_quartiles
    assert out.ratio_min <= low <= out.ratio <= high <= out.ratio_max
    assert out.cycles_per_s < out.baseline_cycles_per_s


def test_one_round_is_its_own_quartiles(sleepy_scenarios):
    out = bench.compare_records("test/slow", "test/fast", 8, rounds=1, seconds=0.05)
    assert out.ratio_quartiles == (out.ratio, out.ratio) == (out.ratio_min, out.ratio_max)


def test_unknown_names_and_no_rounds_are_refused(sleepy_scenarios):
    with pytest.raises(KeyError, match="unknown benchmark 'nope'"):
        bench.compare_records("nope", "test/fast", 8, rounds=1, seconds=0.01)
    with pytest.raises(ValueError, match="rounds = 0"):
        bench.compare_records("test/slow", "test/fast", 8, rounds=0)


def test_env_steps_count_the_cycles_of_the_episodes_they_end():
    """The env scenario counts what each step played, the ended episodes' last cycles too (the
    reset that follows writes 0 cycles into their rows of the same tensordict)."""
    from envs.hfo.env import make_env
    from envs.hfo.reference_agents import RandomLegalPolicy

    env = make_env("limited", num_envs=16, seed=3, mode="async")
    played = []  # per step: (cycles summed over the batch, of them in ended episodes, decisions)
    env_step = env.step

    def recording_step(td):
        nxt = env_step(td)["next"]
        cycles, done = nxt["cycles"].squeeze(1), nxt["done"].squeeze(1)
        played.append((int(cycles.sum()), int(cycles[done].sum()), int(nxt["decision"].sum())))
        return td.set("next", nxt)

    env.step = recording_step
    step = bench._env_stepper(env, RandomLegalPolicy(3, "cpu"))
    counts = [step() for _ in range(150)]
    assert [(c, d) for c, _, d in counts] == [(c, d) for c, _, d in played]
    assert sum(ended for _, ended, _ in played) > 0  # some steps ended episodes mid-count
    assert sum(ended for _, ended, _ in counts) > 0
