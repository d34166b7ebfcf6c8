"""The zoo's measures: the best-response table and the identifiability classifier."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.responses import DESIGNED_RESPONSES, DesignedResponse
from envs.hfo.tools.best_response import BestResponseTable, best_response_table, play_policy
from envs.hfo.tools.identify import Decisions, classify, identifiability, record_decisions


def test_a_table_reads_margins_and_the_value_of_knowing_the_type():
    goals = torch.tensor([[60, 20], [30, 50], [40, 40]])  # striker, presser responses, heuristic
    table = BestResponseTable(
        "limited", ["striker", "presser", "heuristic"], ["striker", "presser"], 100, goals
    )
    assert table.margins() == pytest.approx({"striker": 0.30, "presser": 0.30})
    per_type, single = table.value_of_knowing()
    assert per_type == pytest.approx(0.55) and single == pytest.approx(0.40)
    assert "**0.600 ± 0.049**" in table.to_markdown()
    # one designed response and the heuristic: no other response to hold a margin against
    alone = BestResponseTable("limited", ["striker", "heuristic"], ["striker"], 100, goals[1:, :1])
    assert alone.margins() == {} and "knowing the type" in alone.to_markdown()


def test_play_policy_plays_exactly_the_episodes_asked_per_type():
    rule = DESIGNED_RESPONSES["striker"]
    goals = play_policy(
        "limited",
        lambda f, t: DesignedResponse(rule, f, t),
        ["striker", "presser"],
        9,
        seed=2,
        num_envs=6,
    )
    assert goals.shape == (2,) and bool(((goals >= 0) & (goals <= 9)).all())


def test_unknown_responses_are_named():
    with pytest.raises(ValueError, match="unknown responses"):
        best_response_table("limited", 1, responses=["nobody"])


def test_the_classifier_separates_separable_types():
    g = torch.Generator().manual_seed(0)
    centres = torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    types = torch.arange(300) % 3
    train = Decisions(centres[types] + torch.randn(300, 2, generator=g), types, torch.arange(300))
    test = Decisions(centres[types] + torch.randn(300, 2, generator=g), types, torch.arange(300))
    votes, predicted = classify(train, test, 3)
    assert votes.shape == (300, 3) and float((predicted == types).double().mean()) > 0.98


def test_identifiability_trains_and_tests_on_the_episodes_asked_for():
    result = identifiability("limited", 2, ("striker", "presser"), train_episodes=3)
    assert (result.episodes, result.train_episodes) == (4, 3)
    assert int(result.confusion.sum()) == 4
    with pytest.raises(ValueError, match="train_episodes 0 must be >= 1"):
        identifiability("limited", 2, ("striker",), train_episodes=0)


def test_recorded_decisions_belong_to_finished_episodes_of_each_type():
    d = record_decisions("limited", ["striker", "soloist"], 3, seed=1, num_envs=4)
    assert d.features.shape[1] == 2 + 6  # ball x, y; one teammate's two offsets and velocity
    assert set(d.types.tolist()) == {0, 1}
    per_type = [len(d.episode[d.types == t].unique()) for t in (0, 1)]
    assert per_type == [3, 3]


def test_the_role_swap_table_puts_each_types_role_0_beside_each_types_teammates():
    from envs.hfo.tools.best_response import role_swap_table

    table = role_swap_table("limited", 30, types=["striker", "presser"], seed=1)
    assert table.responses == ["role 0 of striker", "role 0 of presser"]
    assert table.goals.shape == (2, 2) and bool((table.goals <= 30).all())
    # a presser's role 0 never chases, and a striker's teammate neither: nobody fetches the ball
    assert int(table.goals[1, 0]) < int(table.goals[0, 0])
    assert set(table.margins()) == {"striker", "presser"}
    with pytest.raises(ValueError, match="TeamStyle"):
        role_swap_table("limited", 1, types=["envs.hfo.behaviors.examples:KickAndRush"])


def test_each_preset_plays_its_own_designed_responses(monkeypatch):
    from envs.hfo.responses import FULL_HFO_RESPONSES
    from envs.hfo.tools import best_response

    played = []

    def record(preset, make_policy, teammates, episodes, seed=0, device="cpu"):
        played.append((preset, make_policy("paper", 1)))
        return torch.zeros(len(teammates), dtype=torch.long)

    monkeypatch.setattr(best_response, "play_policy", record)
    for preset, responses in (("limited", DESIGNED_RESPONSES), ("full", FULL_HFO_RESPONSES)):
        table = best_response_table(preset, 1, types=["soloist"], responses=["soloist"])
        assert table.responses == ["soloist"]
        assert played[-1][0] == preset and played[-1][1].rule == responses["soloist"]
    assert DESIGNED_RESPONSES["soloist"] != FULL_HFO_RESPONSES["soloist"]
