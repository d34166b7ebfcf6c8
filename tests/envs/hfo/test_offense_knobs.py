"""The offense's rule knobs: each changes only what it names (off, they are v4's rules)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors import STYLES_V5 as STYLES
from envs.hfo.behaviors import OffenseStyle, play_scripted
from envs.hfo.behaviors.memory import Intent, TeamMemory
from envs.hfo.behaviors.offense import style_offense
from envs.hfo.behaviors.offense.formations import formation_index, home_positions
from envs.hfo.behaviors.offense.holder import decide
from envs.hfo.behaviors.offense.positions import PARK_SPOT, positions
from envs.hfo.params import HFOConfig
from envs.hfo.physics import vec_norm
from envs.hfo.skills import intercept
from envs.hfo.state import WorldState

B = 2000


@pytest.fixture(scope="module")
def world():
    """2,000 full-HFO (4v5) states, players and ball uniform over the half field (the goalie on
    its line), each decided by the attacker nearest the ball."""
    config = HFOConfig.preset("full")
    g = torch.Generator().manual_seed(4)
    ball = torch.rand(B, 2, generator=g) * torch.tensor([40.0, 50.0]) + torch.tensor([5.0, -25.0])
    players = torch.rand(B, 9, 2, generator=g) * torch.tensor([45.0, 60.0])
    players = players + torch.tensor([3.0, -30.0])
    players[:, 4] = torch.tensor([51.5, 0.0])
    state = WorldState.from_positions(ball, players, num_offense=4, ball_vel=torch.zeros(B, 2))
    near = vec_norm(state.player_pos[:, :4] - state.ball_pos[:, None]).argmin(dim=1)
    return config, state, torch.arange(B), near


def _decide(world, style: OffenseStyle):
    config, state, b, p = world
    params = style.as_tensor()[None].expand(B, -1)
    return decide(b, p, state, params, config.server)


@pytest.mark.parametrize("name", ["possession", "counter"])
def test_no_passes_turns_passes_into_other_kicks_only(world, name):
    base = _decide(world, STYLES[name])
    knob = _decide(world, dataclasses.replace(STYLES[name], no_passes=1.0))
    assert int((base[0] == Intent.PASS).sum()) > 50
    assert not bool((knob[0] == Intent.PASS).any())
    same = base[0] != Intent.PASS  # where the base did not pass, nothing changes
    assert torch.equal(knob[0][same], base[0][same])


def test_unpassed_player_is_never_passed_to(world):
    style = STYLES["possession"]
    base = _decide(world, style)
    knob = _decide(world, dataclasses.replace(style, unpassed_player=3.0))
    to_3 = (base[0] == Intent.PASS) & (base[3] == 3)
    assert int(to_3.sum()) > 10
    assert not bool(((knob[0] == Intent.PASS) & (knob[3] == 3)).any())
    assert torch.equal(knob[0][~to_3], base[0][~to_3])


def test_pass_only_to_sends_every_pass_to_that_player(world):
    style = STYLES["possession"]
    base = _decide(world, style)
    knob = _decide(world, dataclasses.replace(style, pass_only_to=0.0))
    passes = knob[0] == Intent.PASS
    assert int(passes.sum()) > 10 and bool((knob[3][passes] == 0).all())
    assert int(((base[0] == Intent.PASS) & (base[3] != 0)).sum()) > 10  # the base passes about
    to_0 = (base[0] == Intent.PASS) & (base[3] == 0)  # those it made to player 0 stay
    assert int(to_0.sum()) > 10
    kept = to_0 & (knob[0] == Intent.PASS)
    assert int(kept.sum()) >= int(0.9 * int(to_0.sum()))
    assert not bool((knob[0] == Intent.PASS)[world[3] == 0].any())  # player 0 does not pass


def test_pass_to_home_aims_passes_to_player_0_at_role_0s_home(world):
    config, state, b, p = world
    table = formation_index("come_short")
    style = dataclasses.replace(STYLES["possession"], pass_only_to=0.0, formation_table=table)
    knob = dataclasses.replace(style, pass_to_home=1.0)
    params = knob.as_tensor()[None].expand(B, -1)
    intent, target, _, pass_to = decide(b, p, state, params, config.server)
    passes = (intent == Intent.PASS) & (pass_to == 0)
    assert int(passes.sum()) > 10
    home = home_positions(torch.full((B, 1), int(table)), state.ball_pos, 1)[:, 0]  # [B, 2]
    torch.testing.assert_close(target[passes], home[passes])
    # without role 0 (Down One: offense player 0 plays role 1) it passes as the style does
    down = decide(b, p, state, params, config.server, first_role=1)
    plain = decide(b, p, state, style.as_tensor()[None].expand(B, -1), config.server)
    both = passes & (plain[0] == Intent.PASS) & (plain[3] == 0)  # the style aims at the player
    assert int(both.sum()) > 10
    assert float(vec_norm(target[both] - plain[1][both]).median()) > 5.0  # into space
    assert all(torch.equal(x, y) for x, y in zip(down, plain))
    # the lane formula has no homes: the knob does nothing there
    lanes = dataclasses.replace(knob, formation_table=-1.0)
    lane_plain = dataclasses.replace(style, formation_table=-1.0)
    got = decide(b, p, state, lanes.as_tensor()[None].expand(B, -1), config.server)
    want = decide(b, p, state, lane_plain.as_tensor()[None].expand(B, -1), config.server)
    assert all(torch.equal(x, y) for x, y in zip(got, want))


def test_pass_to_home_plays_through_the_team_only_where_role_0_plays():
    # the whole match: the knob reaches the holders of a team with role 0, not of Down One
    config = HFOConfig.preset("full")
    table = formation_index("come_short")
    base = dataclasses.replace(STYLES["possession"], formation_table=table)
    knob = dataclasses.replace(base, pass_to_home=1.0)
    down = dataclasses.replace(config, num_offense=3)

    def final(cfg, style, first_role):
        played = play_scripted(cfg, [style], None, 64, seed=3, first_role=first_role)
        return played.state.ball_pos

    assert not torch.equal(final(config, knob, 0), final(config, base, 0))
    assert torch.equal(final(down, knob, 1), final(down, base, 1))


def test_pass_gain_min_keeps_only_passes_that_gain_ground(world):
    # it bars the passes a holder chooses; a pressed holder's least risky way out is any pass
    config, state, b, p = world
    style = STYLES["possession"]
    intent, target, _, _ = _decide(world, dataclasses.replace(style, pass_gain_min=1.0))
    opponent = vec_norm(state.player_pos[:, 4:] - state.player_pos[b, p][:, None]).amin(dim=1)
    passing = (intent == Intent.PASS) & (opponent >= max(style.pass_pressure, 2.5))
    assert int(passing.sum()) > 10
    goal = torch.tensor([config.server.goal_line_x, 0.0])
    gain = vec_norm(goal - state.ball_pos) - vec_norm(goal - target)
    assert bool((gain[passing] > 1.0).all())
    base = _decide(world, style)
    assert int((base[0] == Intent.PASS).sum()) > int(passing.sum())  # some passes went back


def test_pressure_pass_knobs_turn_pressed_passes_into_dribbles(world):
    _, state, b, p = world
    style = STYLES["possession"]  # passes under pressure within 7 m
    base = _decide(world, style)
    never = _decide(world, dataclasses.replace(style, no_pressure_pass=1.0))
    fwd = _decide(world, dataclasses.replace(style, pressure_pass_forward=1.0))
    changed = never[0] != base[0]
    assert int(changed.sum()) > 10
    assert bool((base[0][changed] == Intent.PASS).all())
    assert bool((never[0][changed] == Intent.DRIBBLE).all())
    # with forward-only pressure passes, only backward passes change
    changed_fwd = fwd[0] != base[0]
    assert bool((changed_fwd <= changed).all()) and int(changed_fwd.sum()) > 0
    me = state.player_pos[b, p]
    assert bool((base[1][changed_fwd, 0] < me[changed_fwd, 0] - 1.0).all())


def test_parked_player_and_overflow_ahead_move_only_positions(world):
    config, state, _, _ = world
    base = STYLES["wing_play"]  # wide: many positions beyond a touchline
    params = base.as_tensor()[None].expand(B, -1)
    spots = positions(state, params, config.server)
    parked = positions(
        state, dataclasses.replace(base, parked_player=3.0).as_tensor()[None], config.server
    )
    assert bool((parked[:, 3] == torch.tensor(PARK_SPOT)).all())
    assert torch.equal(parked[:, :3], spots[:, :3])
    ahead = positions(
        state, dataclasses.replace(base, overflow_ahead=1.0).as_tensor()[None], config.server
    )
    moved = ahead[..., 0] != spots[..., 0]
    assert int(moved.sum()) > 10
    assert bool((ahead[..., 0] >= spots[..., 0]).all())
    assert torch.equal(ahead[..., 1], spots[..., 1])


def test_unchasing_player_leaves_a_loose_ball_to_the_others(world):
    config, state, _, _ = world
    icpt = intercept(state, config.server)
    memory = TeamMemory.empty(B, config.num_players)
    style = STYLES["formation"]
    params = style.as_tensor()[None].expand(B, -1)
    nobody_near = vec_norm(state.player_pos - state.ball_pos[:, None]).amin(dim=1) > 1.5
    quickest_3 = nobody_near & (icpt.cycles[:, :4].argmin(dim=1) == 3)
    assert int(quickest_3.sum()) > 10
    base, _, _ = style_offense(state, memory, params, icpt, config.server)
    knob = dataclasses.replace(style, unchasing_player=3.0).as_tensor()[None].expand(B, -1)
    plan, _, _ = style_offense(state, memory, knob, icpt, config.server)
    assert bool((base.tolerance[quickest_3, 3] == 0.3).all())  # it chased
    assert bool((plan.tolerance[quickest_3, 3] == 1.5).all())  # now it positions
    chaser = plan.tolerance[quickest_3, :3] == 0.3
    assert bool((chaser.sum(dim=1) == 1).all())  # and the quickest of the others chases
    other = icpt.cycles[:, :4].argmin(dim=1) != 3
    assert torch.equal(plan.target[other], base.target[other])


def test_knobs_play_whole_matches():
    config = HFOConfig.preset("full", num_offense=4)
    styles = [dataclasses.replace(s, no_passes=1.0) for s in STYLES.values()]
    played = play_scripted(config, styles, None, 70, seed=3)
    assert bool(played.state.done.all())
    assert int(played.memory.passes.sum()) == 0
    base = play_scripted(config, tuple(STYLES.values()), None, 70, seed=3)
    assert int(base.memory.passes.sum()) > 0


def test_lone_dribble_lets_a_lone_holder_that_never_dribbles_dribble():
    # a lone attacker 30 m out, beyond its 10 m shooting range, the defenders far off
    state = WorldState.from_positions(
        torch.tensor([[22.0, 0.0]]),
        torch.tensor([[[21.5, 0.0], [51.5, 0.0], [35.0, 20.0]]]),
        num_offense=1,
        ball_vel=torch.zeros(1, 2),
    )
    server = HFOConfig.preset("limited").server
    b = p = torch.tensor([0])
    never = OffenseStyle(dribble_length=0.0, shoot_range=10.0)

    def intent(style):
        return int(decide(b, p, state, style.as_tensor()[None], server)[0][0])

    assert intent(never) != Intent.DRIBBLE
    lone = dataclasses.replace(never, lone_dribble=4.0)
    assert intent(lone) == Intent.DRIBBLE
    # the dribble goes as far as a 4 m dribbler's
    target = decide(b, p, state, lone.as_tensor()[None], server)[1][0]
    same = decide(
        b, p, state, dataclasses.replace(never, dribble_length=4.0).as_tensor()[None], server
    )
    assert torch.equal(target, same[1][0])


def test_lone_dribble_changes_nothing_where_the_holder_has_a_teammate(world):
    style = dataclasses.replace(STYLES["possession"], dribble_length=0.0)
    base = _decide(world, style)
    knob = _decide(world, dataclasses.replace(style, lone_dribble=4.0))
    assert all(torch.equal(x, y) for x, y in zip(base, knob))
