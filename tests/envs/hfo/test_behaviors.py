"""The teammate zoo and the defense: registry, extension, mixed batches, the behaviour report."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors import (
    BOUNDS,
    STYLES,
    STYLES_V5,
    TEAMMATES,
    OffenseBehavior,
    OffenseStyle,
    ScriptedMatch,
    ScriptedTeam,
    TeamStyle,
    play_scripted,
    register_teammate,
    resolve_teammate,
    sample_styles,
)
from envs.hfo.behaviors.offense import CONVENTIONS, KNOBS
from envs.hfo.params import HFOConfig
from envs.hfo.skills import Action
from envs.hfo.tools.behavior_report import STATS, behavior_report, distinct_pairs
from envs.hfo.tools.kick_outcomes import OUTCOMES

ZOO_KNOBS = {"no_passes"}  # the soloist never passes


def test_seven_named_types_within_bounds():
    assert len(STYLES) == 7
    for name, team in STYLES.items():
        assert name in TEAMMATES and isinstance(team, TeamStyle)
        for style in team.roles:
            for field, (low, high) in BOUNDS.items():
                assert low <= getattr(style, field) <= high, (name, field)
            for knob in set(KNOBS) - ZOO_KNOBS:  # other rule knobs stay off in the zoo
                assert getattr(style, knob) == getattr(OffenseStyle(), knob), (name, knob)


def test_sampled_styles_are_seeded_and_within_bounds():
    a = sample_styles(50, torch.Generator().manual_seed(3))
    b = sample_styles(50, torch.Generator().manual_seed(3))
    assert a == b and len(set(a)) == 50
    for style in a:
        for name, (low, high) in BOUNDS.items():
            assert low <= getattr(style, name) <= high
        assert style.forward_only in (0.0, 1.0) and style.run_behind in (0.0, 1.0)
        assert all(getattr(style, knob) == getattr(OffenseStyle(), knob) for knob in KNOBS)


def test_sampled_styles_draw_only_the_style_parameters():
    # the knobs are not sampled: the draws of a generator are those of the 17 style parameters
    u = torch.rand(4, len(BOUNDS), generator=torch.Generator().manual_seed(11))
    styles = sample_styles(4, torch.Generator().manual_seed(11))
    low, high = BOUNDS["shoot_range"]
    assert [s.shoot_range for s in styles] == [low + (high - low) * x for x in u[:, 0].tolist()]
    fields = OffenseStyle.field_names()
    assert list(BOUNDS) == fields[: len(BOUNDS)]
    assert list(CONVENTIONS) == fields[len(BOUNDS) : len(BOUNDS) + len(CONVENTIONS)]
    assert set(KNOBS) == set(fields[len(BOUNDS) + len(CONVENTIONS) :])


def test_unknown_teammate_names_the_registered_ones():
    with pytest.raises(ValueError, match="striker"):
        resolve_teammate("nobody")
    with pytest.raises(ValueError, match="cannot be imported"):
        resolve_teammate("no_such_module:Thing")
    with pytest.raises(ValueError, match="unknown defense"):
        ScriptedTeam(HFOConfig.preset("limited"), defense="catenaccio")


class Statue(OffenseBehavior):
    """A structurally different type: its attackers never move."""

    def act(self, state, memory, icpt, server):
        return Action.none((state.batch_size, state.num_offense), state.device), memory


def test_custom_class_runs_beside_styles_in_one_batch():
    config = HFOConfig.preset("limited", deterministic=True)
    team = ScriptedTeam(config, ["playmaker", Statue, "envs.hfo.behaviors.examples:KickAndRush"])
    types = torch.tensor([0, 1, 2, 0, 1, 2])
    match = ScriptedMatch(config, team, types, 6, seed=1, autoreset=False)
    start = match.state.player_pos[:, :2].clone()
    for _ in range(10):
        match.step()
    moved = (match.state.player_pos[:, :2] - start).norm(dim=-1).amax(dim=1)
    assert (moved[types == 1] == 0).all()  # statues
    assert (moved[types != 1] > 1.0).all()  # everyone else plays


def test_registered_names_and_module_paths_resolve():
    import envs.hfo.behaviors.examples as examples

    assert isinstance(resolve_teammate("kick_and_rush"), examples.KickAndRush)
    assert resolve_teammate("striker") == STYLES["striker"]
    register_teammate("test_lazy", OffenseStyle(off_ball_power=40.0))
    try:
        assert resolve_teammate("test_lazy").off_ball_power == 40.0
        with pytest.raises(ValueError, match="already registered"):
            register_teammate("test_lazy", OffenseStyle())
    finally:
        TEAMMATES.pop("test_lazy")


def test_teammates_pass_to_the_player_in_the_ad_hoc_slot():
    # offense player 0 is where the ad hoc agent plays: scripted teammates must pass to it
    config = HFOConfig.preset("limited")
    team = ScriptedTeam(config, ["dribbler"])
    passes_to_slot0 = 0

    def count(before, before_memory, after, memory):
        nonlocal passes_to_slot0
        passes_to_slot0 += int(((memory.receiver == 0) & (before_memory.receiver != 0)).sum())

    play_scripted(config, team, 0, 256, seed=2, observer=count)
    assert passes_to_slot0 > 20


def _three_v_one(ball, players, player_vel=None):
    """One 3v1 episode (the goalie last) from hand-set positions, with an empty team memory."""
    from envs.hfo.behaviors.memory import TeamMemory
    from envs.hfo.state import WorldState

    state = WorldState.from_positions(
        torch.tensor([ball]),
        torch.tensor([players]),
        num_offense=3,
        ball_vel=torch.zeros(1, 2),
        player_vel=None if player_vel is None else torch.tensor([player_vel]),
    )
    return state, TeamMemory.empty(1, 4)


def test_a_decided_pass_sends_its_receiver_to_the_aim():
    """While the holder collects and kicks, the receiver of its decided pass goes to where the
    pass is aimed (env v4). It used to keep going to its own position, so a pass without lead,
    aimed where the receiver stood when it was decided, missed it."""
    from envs.hfo.behaviors.memory import Intent
    from envs.hfo.behaviors.offense import style_offense
    from envs.hfo.skills import intercept

    config = HFOConfig(num_offense=3, num_defense=1)
    # player 1 holds the ball; player 2 runs away from the aim (32, 14) of player 1's pass
    state, memory = _three_v_one(
        [20.0, 0.0],
        [[10.0, -10.0], [19.5, 0.0], [30.0, 10.0], [52.0, 0.0]],
        player_vel=[[0.0, 0.0], [0.0, 0.0], [-0.4, -0.2], [0.0, 0.0]],
    )
    memory = memory.replace(
        intent=memory.intent.index_fill(1, torch.tensor([1]), int(Intent.PASS)),
        target=memory.target.index_put(
            (torch.tensor([0]), torch.tensor([1])), torch.tensor([32.0, 14.0])
        ),
        speed=memory.speed.index_fill(1, torch.tensor([1]), 1.5),
        pass_to=memory.pass_to.index_fill(1, torch.tensor([1]), 2),
    )
    params = STYLES_V5["possession"].as_tensor()[None]
    icpt = intercept(state, config.server)
    plan, _, _ = style_offense(state, memory, params, icpt, config.server)
    assert plan.target[0, 2].tolist() == [32.0, 14.0]
    assert plan.tolerance[0, 2].item() == pytest.approx(0.3)
    assert plan.target[0, 0].tolist() != [32.0, 14.0]  # the other attacker keeps its position
    # once the holder has no pass in mind, the receiver goes back to its own position
    memory = memory.replace(intent=torch.zeros_like(memory.intent))
    plan, _, _ = style_offense(state, memory, params, icpt, config.server)
    assert plan.target[0, 2].tolist() != [32.0, 14.0]


def test_the_agents_decided_pass_sends_its_receiver_to_the_aim():
    """The ad hoc agent's pending pass (``AgentPlan.pass_to``) sends its receiver the same way."""
    from envs.hfo.behaviors.offense import style_offense
    from envs.hfo.skills import AgentPlan, intercept

    config = HFOConfig(num_offense=3, num_defense=1)
    # the agent (offense player 0) has the ball at its feet; players 1 and 2 are off the ball
    state, memory = _three_v_one(
        [10.5, -10.0], [[10.0, -10.0], [25.0, 5.0], [30.0, 10.0], [52.0, 0.0]]
    )
    agent = AgentPlan(
        move_to=state.player_pos[:, 0],
        tolerance=torch.tensor([0.5]),
        power=torch.tensor([100.0]),
        kicks=torch.tensor([True]),
        kick_target=torch.tensor([[27.0, 3.0]]),
        kick_speed=torch.tensor([1.5]),
        pass_to=torch.tensor([1]),
    )
    params = STYLES_V5["possession"].as_tensor()[None]
    icpt = intercept(state, config.server)
    plan, _, _ = style_offense(state, memory, params, icpt, config.server, agent)
    assert plan.target[0, 1].tolist() == [27.0, 3.0]
    assert plan.target[0, 2].tolist() != [27.0, 3.0]
    # not a pass (a shot or dribble): nobody is told
    agent = dataclasses.replace(agent, pass_to=torch.tensor([-1]))
    plan, _, _ = style_offense(state, memory, params, icpt, config.server, agent)
    assert plan.target[0, 1].tolist() != [27.0, 3.0]


def test_full_hfo_passes_reach_their_receivers():
    # Before env v4 the receiver kept running to its own position while the passer collected
    # and kicked: 75 % of possession's passes in full HFO reached a teammate and 23 % rolled out
    # of bounds untouched (now about 97 % and 0.3 %)
    report = behavior_report("full", episodes=300, teammates=(STYLES_V5["possession"],), seed=1)
    (t,) = report.types
    assert t.kick_fraction[("pass", "teammate")][0] > 0.9
    # env v5: a defender's tackle reaches ~1.5 m, beyond the 1.085 m kickable distance that
    # makes a touch in the kick table, so a pass tackled out of play counts as out untouched
    # (3.1 % with 300 episodes, seed 1)
    assert t.kick_fraction[("pass", "out_of_bounds")][0] < 0.05


@pytest.mark.parametrize(
    ("preset", "per_type", "gap"), [("limited", 200, 0.05), ("full", 400, 0.03)]
)
def test_down_one_scores_below_the_whole_team(preset, per_type, gap):
    """Down One (the teammates without role 0, the agent's place) against the whole team of
    the same types: the paper's Down One is below every team with the agent (issue 19's
    target: 3v5 at least 0.03 below 4v5). Env v9, seed 0, 2,000 episodes per type, means over
    the types: limited 1v2 0.141 against 2v2 0.406; full 3v5 0.266 against 4v5 0.337."""
    base = HFOConfig.preset(preset)
    down = HFOConfig.preset(preset, num_offense=base.num_offense - 1)
    types = torch.arange(7 * per_type) % 7
    whole = play_scripted(base, ScriptedTeam(base), types, seed=0)
    without = play_scripted(down, ScriptedTeam(down, first_role=1), types, seed=0)
    assert bool(without.state.done.all())
    rate, down_rate = whole.scored.float().mean().item(), without.scored.float().mean().item()
    assert 0.05 < down_rate < rate - gap  # the difference's standard error: 0.017 / 0.012


@pytest.fixture(scope="module")
def limited_report():
    return behavior_report("limited", episodes=600, seed=0)


def test_behavior_report_types_differ_pairwise(limited_report):
    pairs = distinct_pairs(limited_report)
    assert len(pairs) == 21
    for (a, b), (stat, ratio) in pairs.items():
        assert ratio > 1.0, f"{a} and {b} are indistinguishable (best: {stat})"
    text = limited_report.to_markdown()
    assert all(name in text for name in STYLES) and all(stat in text for stat in STATS)
    assert f"| mean of {len(STYLES)} types |" in text  # the by-end-status calibration row


def test_behavior_report_scoring_is_plausible(limited_report):
    goals = [t.mean["goal"] for t in limited_report.types]
    mean = sum(goals) / len(goals)
    assert 0.15 < mean < 0.5  # the paper's teams scored roughly 0.2-0.45
    assert min(goals) > 0.02 and max(goals) < 0.85  # no type always or never scores
    for t in limited_report.types:
        total = sum(t.mean[s] for s in ("goal", "captured", "out_of_bounds", "out_of_time"))
        assert total == pytest.approx(1.0)


def test_behavior_report_follows_every_kick_to_its_end(limited_report):
    # the released passes and shots (the team's own counters) are in the kick table, once;
    # two attackers kicking in one cycle send one ball, followed once: up to 2 % of a type's
    # passes (soloist: 377 passes, 371 followed under env v4; counted directly, 600 soloist
    # episodes have 5 cycles with two releases under v3 and v4 alike)
    for t in limited_report.types:
        for kind, stat in (("pass", "passes"), ("shot", "shots")):
            released = round(t.mean[stat] * t.episodes)
            assert 0.98 * released <= t.kicks[kind] <= released
        for kind in ("pass", "shot"):
            if t.kicks[kind]:
                total = sum(t.kick_fraction[(kind, o)][0] for o in OUTCOMES)
                assert total == pytest.approx(1.0)
        # most passes reach a teammate (limited 2v2: 0.8-1.0 by type)
        assert t.kick_fraction[("pass", "teammate")][0] > 0.5 or t.kicks["pass"] < 30
    assert "| type | passes | teammate | opponent |" in limited_report.to_markdown()


@pytest.mark.slow
def test_behavior_report_full_2000_episodes():
    report = behavior_report("full", episodes=2000, seed=0)
    assert all(ratio > 1.0 for _, ratio in distinct_pairs(report).values())
    goals = [t.mean["goal"] for t in report.types]
    assert 0.15 < sum(goals) / len(goals) < 0.5
