"""The capacity study's pieces against hand computations."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from plastic_torch import model_study
from plastic_torch.model_study import _per_episode_beliefs, capacity_study, split_episodes
from plastic_torch.selectors import belief_update
from plastic_torch.teammate_model import TeammateModelConfig
from tests.plastic_torch.specs import toy_spec


def test_beliefs_follow_algorithm_1_decision_by_decision_within_each_episode():
    gen = torch.Generator().manual_seed(0)
    episode = torch.tensor([4, 9, 4, 4, 9, 7])  # interleaved, as collected
    log_p = torch.rand(3, 6, generator=gen).log()  # [E, n]
    expected = {}
    for g in (4, 7, 9):
        b = torch.full((1, 3), 1 / 3)
        for row in (episode == g).nonzero().squeeze(1).tolist():  # in time order
            b = belief_update(b, log_p[:, row].exp()[None], 0.1)
        expected[g] = b[0]
    got = _per_episode_beliefs(log_p, episode, 0.1)  # episodes in sorted id order: 4, 7, 9
    assert torch.allclose(got, torch.stack([expected[4], expected[7], expected[9]]), atol=1e-6)


def _fake_type(shift: float, episodes: int, gen: torch.Generator) -> TensorDict:
    """Transitions whose single teammate always moves by ``shift`` m along x."""
    n = episodes * 4
    x = torch.rand(n, 3, generator=gen) * 10
    nxt = x.clone()
    nxt[:, 0] += shift
    return TensorDict(
        {
            "observation": torch.rand(n, 8, generator=gen),
            "teammates": x,
            "next_teammates": nxt,
            "episode": torch.arange(episodes).repeat_interleave(4),
        },
        batch_size=[n],
    )


def test_models_that_move_differently_are_told_apart():
    gen = torch.Generator().manual_seed(1)
    data = {"left": _fake_type(-6.0, 100, gen), "right": _fake_type(6.0, 100, gen)}
    train, test = split_episodes(data["left"], 20)
    assert int(test["episode"].min()) == 80 and int(train["episode"].max()) == 79
    # the teammates start anywhere and move the same way: the displacement form's case
    config = TeammateModelConfig(prediction="displacement")
    (record,) = capacity_study(data, [200], config, toy_spec(), test_episodes=20, queries=50)
    assert record["stored"] == 200 and record["position_error_m"] == pytest.approx(0, abs=1e-4)
    assert record["top1"] == 1.0 and record["episode_top1"] == 1.0
    # 4 decisions per episode, the wrong model's P = exp(-0.5 (12/4)^2) ~ 0.011: loss ~1
    assert record["belief_true"] == pytest.approx(1 / (1 + 0.9**4), abs=1e-3)
    assert record["belief_top1"] == 1.0  # 0.6 against 0.4: the top pick is right
    with pytest.raises(ValueError, match="hold out"):
        split_episodes(data["left"], 100)


def test_querying_in_blocks_gives_the_same_records(monkeypatch):
    gen = torch.Generator().manual_seed(2)
    data = {"left": _fake_type(-6.0, 60, gen), "right": _fake_type(6.0, 60, gen)}
    config = TeammateModelConfig(neighbors=3)
    timing = ("fit_s", "query_ms")

    def study():
        (record,) = capacity_study(data, [100], config, toy_spec(), test_episodes=20, queries=50)
        return {k: v for k, v in record.items() if k not in timing}

    whole = study()
    monkeypatch.setattr(model_study, "QUERY_BLOCK", 7)  # 80 held-out decisions in 12 blocks
    assert study() == whole
