"""The play-style record: who scores, and the agent's decisions of the episodes that count."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.env import make_env
from envs.hfo.tools.play_style import PlayStyle, play_episodes, slot_quotas

TYPES = ["striker", "presser"]
NAMES = make_env("limited", num_envs=1).actions.names  # the agent's options in limited HFO


def fixed_options(on_ball: str, off_ball: str):
    """A policy that takes one option on the ball and one move off it."""
    names = NAMES

    def policy(td):
        has_ball = td.get("has_ball").reshape(-1)
        on, off = names.index(on_ball), names.index(off_ball)
        return td.set("action", torch.where(has_ball, on, off))

    return policy


def solo(td):
    """Chase every loose ball, dribble it to 12 m from the goal line, then shoot."""
    names = NAMES
    has_ball = td.get("has_ball").reshape(-1)
    near = td.get("observation_raw")[:, 0] > 40.0  # the agent's x, m (the goal line at 52.5)
    on = torch.where(near, names.index("SHOOT"), names.index("LONG_DRIBBLE"))
    return td.set("action", torch.where(has_ball, on, names.index("TO_BALL")))


def play(policy, episodes: int, seed: int = 0) -> PlayStyle:
    env = make_env("limited", num_envs=12, seed=seed, teammates=TYPES)  # types b % 2
    return play_episodes(env, policy, TYPES, episodes)


def test_quotas_give_each_type_exactly_its_episodes_in_batch_order():
    kinds = torch.tensor([0, 1, 0, 1, 0, 1, 1])
    assert slot_quotas(kinds, 2, 5).tolist() == [2, 2, 2, 1, 1, 1, 1]
    assert slot_quotas(kinds, 2, 2).tolist() == [1, 1, 1, 1, 0, 0, 0]


def test_the_decisions_counted_are_those_of_each_slots_first_episodes():
    """An independent tally: a wrapper counts each slot's episodes by their first decision
    (cycle 0) and the decisions of the episodes within the slot's quota."""
    env = make_env("limited", num_envs=6, seed=3, teammates=TYPES)  # types b % 2
    kinds = env.teammate_types.cpu()
    quota = slot_quotas(kinds, 2, 5)  # [2, 2, 2, 2, 1, 1]
    inner = fixed_options("SHORT_DRIBBLE", "TO_BALL")
    episode = torch.full((6,), -1)
    tally = torch.zeros(2, len(NAMES), dtype=torch.long)

    def counting(td):
        td = inner(td)
        deciding = td.get("decision").reshape(-1)
        episode.add_((deciding & (td.get("episode_cycle").reshape(-1) == 0)).long())
        for b in (deciding & (episode < quota)).nonzero().squeeze(1).tolist():
            tally[kinds[b], td.get("action")[b]] += 1
        return td

    style = play_episodes(env, counting, TYPES, 5)
    assert torch.equal(style.decisions, tally) and int(tally.sum()) > 0
    # the first-finished rule counts other episodes, the same number of them
    first = play_episodes(env, inner, TYPES, 5, counting="first_finished")
    assert ((first.goals >= 0) & (first.goals <= 5)).all()


def test_each_type_plays_exactly_its_episodes_and_only_their_decisions_count():
    style = play(fixed_options("PASS0", "STAY"), episodes=10)
    assert style.types == TYPES and style.episodes == 10
    assert ((style.goals >= 0) & (style.goals <= 10)).all()
    assert (style.own_goals <= style.goals).all()
    on, off = style.on_ball, style.off_ball
    assert torch.all(style.decisions.sum(dim=1) > 0)
    # the one option and the one move are every decision taken
    names = style.options
    touched = on.sum(dim=1) > 0  # (striker teammates never give a staying agent the ball)
    assert touched.any() and torch.all(on[touched, names.index("PASS0")] == 1)
    assert torch.all(off[:, names.index("STAY") - style.num_on_ball] == 1)


def test_a_shooter_scores_its_own_goals_and_a_passer_its_teammates():
    # striker teammates never chase a loose ball and presser teammates always do; an agent that
    # chases, dribbles and shoots scores most of its team's goals itself, one that stays and
    # passes every ball it is given scores few of them
    shooter = play(solo, episodes=30, seed=1)
    passer = play(fixed_options("PASS0", "STAY"), episodes=30, seed=1)
    assert shooter.goals.sum() > 0 and passer.goals.sum() > 0
    own_shooter = float(shooter.own_goals.sum() / shooter.goals.sum())
    own_passer = float(passer.own_goals.sum() / passer.goals.sum())
    assert own_shooter > 0.5 > 0.2 > own_passer


def test_the_record_reads_back_and_bad_requests_are_named():
    style = PlayStyle(
        ["a"], ["SHOOT", "STAY"], 1, 4, torch.tensor([2]), torch.tensor([1]), torch.tensor([[3, 5]])
    )
    back = PlayStyle.from_json(style.to_json())
    assert torch.equal(back.decisions, style.decisions) and back.types == ["a"]
    assert float(back.own_share[0]) == 0.5
    env = make_env("limited", num_envs=4, teammates=TYPES)
    with pytest.raises(ValueError, match="episodes"):
        play_episodes(env, fixed_options("SHOOT", "STAY"), TYPES, 0)
    with pytest.raises(ValueError, match="but the env draws from 2"):
        play_episodes(env, fixed_options("SHOOT", "STAY"), ["x"], 1)
    with pytest.raises(ValueError, match="counting"):
        play_episodes(env, fixed_options("SHOOT", "STAY"), TYPES, 1, counting="last")
    paper = make_env("paper_2015", num_envs=4, teammates=TYPES)
    with pytest.raises(ValueError, match="referee"):
        play_episodes(paper, fixed_options("SHOOT", "STAY"), TYPES, 1)
    one_type = make_env("limited", num_envs=4, teammates=TYPES, teammate_types=torch.zeros(4))
    with pytest.raises(ValueError, match="presser"):
        play_episodes(one_type, fixed_options("SHOOT", "STAY"), TYPES, 1)


def test_compare_countings_plays_the_same_episodes_both_ways():
    """Each counting's rates are those of play_episodes on an env of the same seed: the two
    columns differ only in which of the same episodes count."""
    from envs.hfo.behaviors import STYLES
    from envs.hfo.reference_agents import HeuristicPolicy
    from envs.hfo.tools.play_style import compare_countings

    rates = compare_countings("limited", episodes=2, seed=4)
    assert set(rates) == {"random", "heuristic"}
    types = list(STYLES)
    kinds = torch.arange(len(types)).repeat_interleave(2)
    for counting in ("per_slot", "first_finished"):
        env = make_env("limited", 14, seed=4, teammates=types, teammate_types=kinds, mode="async")
        policy = HeuristicPolicy(env.feature_set, env.actions.num_teammates)
        goals = play_episodes(env, policy, types, 2, counting=counting).goals
        assert rates["heuristic"][counting] == (goals.double() / 2).tolist()
