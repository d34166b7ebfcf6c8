"""The cross-play matrix: cell bookkeeping on a real env, its statistics on hand-made counts."""

from __future__ import annotations

import json

import pytest
import torch

from envs.hfo.env import make_env
from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy
from plastic_torch.app.config import load_experiment
from plastic_torch.app.task import task_spec
from plastic_torch.crossplay import CrossPlayResult, cross_play, write_cross_play

TYPES = ["presser", "target_man"]
SPEC = task_spec(load_experiment(None))


def factory(seed, num_envs, types):
    return make_env("limited", num_envs=num_envs, seed=seed, teammates=TYPES, teammate_types=types)


def test_every_cell_plays_its_episodes_with_its_actor_and_type():
    seen: dict[str, set[int]] = {"random": set(), "heuristic": set()}
    random, heuristic = RandomLegalPolicy(0), HeuristicPolicy("paper", 1)

    def recording(name, policy):
        def actor(td):
            seen[name].update(td.get("teammate_type").reshape(-1).tolist())
            return policy(td).get("action")

        return actor

    actors = {
        name: recording(name, p) for name, p in (("random", random), ("heuristic", heuristic))
    }
    result = cross_play(factory, actors, TYPES, episodes=60, slots=60, seed=0, spec=SPEC)
    assert result.rows == ["random", "heuristic"] and result.columns == TYPES
    assert torch.equal(result.episodes, torch.full((2, 2), 60))  # exactly the episodes asked
    assert ((result.goals >= 0) & (result.goals <= 60)).all()
    assert seen == {"random": {0, 1}, "heuristic": {0, 1}}  # each actor met each type
    # presser teammates win every loose ball and finish what they are fed; a target man never
    # dribbles and lays the ball off only within 9 m, which these agents (random and heuristic)
    # rarely offer (env v7: 0.24 and 0.34 against 0.01 and 0.03 at 1,000 episodes)
    assert result.goals[:, 0].sum() > result.goals[:, 1].sum()


def test_episode_counts_round_up_only_without_a_near_divisor():
    policy = RandomLegalPolicy(1)
    actors = {"random": lambda td: policy(td).get("action")}
    result = cross_play(factory, actors, TYPES, episodes=7, slots=20, seed=1, spec=SPEC)
    assert torch.equal(result.episodes, torch.full((1, 2), 7))  # 7 slots of one episode
    with pytest.raises(ValueError, match="episodes"):
        cross_play(factory, actors, TYPES, episodes=0, spec=SPEC)


def hand_made() -> CrossPlayResult:
    goals = torch.tensor([[50, 10, 30], [20, 40, 35], [10, 10, 10], [30, 30, 60]])
    return CrossPlayResult(
        ["a", "b", "random", "c"], ["a", "b", "c"], goals, torch.full((4, 3), 100)
    )


def test_statistics_by_hand():
    r = hand_made()
    assert r.fraction[0, 0].item() == pytest.approx(0.5)
    assert r.stderr[0, 0].item() == pytest.approx((0.25 / 100) ** 0.5)
    assert r.diagonal_wins() == {"a": True, "b": True, "c": True}
    # own vs random: a 0.5 vs 0.1 (gap 0.4 > 2 se); b 0.4 vs 0.1; c 0.6 vs 0.1
    assert r.beats("own", "random") == {"a": True, "b": True, "c": True}
    # b vs a in each column: 0.2 vs 0.5, 0.4 vs 0.1, 0.35 vs 0.3 (se of the gap ~0.066)
    assert r.beats("b", "a") == {"a": False, "b": True, "c": False}
    r.goals[1, 0] = 60  # b now beats a with a's own type
    assert r.diagonal_wins()["a"] is False


def test_the_decomposition_recovers_a_hand_made_additive_matrix():
    # M[i, j] = 0.3 + quality[i] + strength[j] + 0.3 on the diagonal (T = 3): the fit finds
    # quality and strength, and the diagonal's interaction is 0.3 (1 - 1/3) = 0.2
    quality, strength = torch.tensor([0.05, -0.1, 0.05]), torch.tensor([0.1, 0.0, -0.1])
    block = 0.3 + quality[:, None] + strength[None, :] + 0.3 * torch.eye(3)
    goals = torch.cat((block, torch.full((1, 3), 0.1))) * 1000  # + a "random" row
    r = CrossPlayResult(
        ["a", "b", "c", "random"], ["a", "b", "c"], goals.round().long(), torch.full((4, 3), 1000)
    )
    parts = r.decomposition()
    assert list(parts["policy_quality"].values()) == pytest.approx(quality.tolist(), abs=1e-6)
    assert list(parts["teammate_strength"].values()) == pytest.approx(strength.tolist(), abs=1e-6)
    assert parts["type_specific"] == pytest.approx(0.2, abs=1e-6)
    assert parts["correct"] == pytest.approx(parts["mean"] + parts["type_specific"])
    assert parts["mean"] == pytest.approx(0.4) and parts["correct"] == pytest.approx(0.6)
    no_row = CrossPlayResult(
        ["a", "random"], ["a", "b"], goals[:2, :2].long(), goals[:2, :2].long()
    )
    assert no_row.decomposition() is None


def test_written_files_agree_with_the_result(tmp_path):
    r = hand_made()
    paths = write_cross_play(r, tmp_path, {"seed": 3})
    data = json.loads(paths["json"].read_text())
    assert data["fraction"] == r.fraction.tolist() and data["meta"] == {"seed": 3}
    table = paths["table"].read_text()
    assert "| a | **0.500 ± 0.050** | 0.100 ± 0.030 |" in table
    assert "best per-type policy in its column for 3 of 3 types" in table
    assert data["decomposition"]["correct"] == pytest.approx(0.5)  # (0.5 + 0.4 + 0.6) / 3
    assert "Correct (its diagonal) 0.500 = mean + the type-specific part" in table
    assert paths["heatmap"].stat().st_size > 1000


def test_the_values_of_a_library_are_its_per_type_block_in_the_librarys_order(tmp_path):
    r = hand_made()
    values = r.values(["c", "a"])  # rows: the policies of c and a; columns: types c and a
    assert torch.allclose(values, torch.tensor([[0.6, 0.3], [0.3, 0.5]]))
    with pytest.raises(KeyError, match="'d'"):
        r.values(["a", "d"])
    paths = write_cross_play(r, tmp_path, {"seed": 3})
    back = CrossPlayResult.from_dict(json.loads(paths["json"].read_text()))
    assert back.rows == r.rows and back.columns == r.columns
    assert torch.equal(back.goals, r.goals) and torch.equal(back.episodes, r.episodes)
