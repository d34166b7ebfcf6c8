"""The teammate types' conventions on hand-built states: who chases, where roles stand, wall
passes, formation tables; and the designed responses' rules."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.behaviors import STYLES, TeamStyle
from envs.hfo.behaviors.memory import Intent, TeamMemory
from envs.hfo.behaviors.offense import OffenseStyle, role_table, sample_teams, style_offense
from envs.hfo.behaviors.offense.formations import (
    FORMATIONS,
    GRID_X,
    GRID_Y,
    formation_index,
    home_positions,
    register_formation,
)
from envs.hfo.behaviors.offense.holder import RETURN_LEAD, decide
from envs.hfo.behaviors.offense.play import HIGH_ZONE_X, loose_ball_chasers
from envs.hfo.behaviors.offense.positions import positions
from envs.hfo.behaviors.offense.style import CHASE_RULES
from envs.hfo.params import HFOConfig
from envs.hfo.physics import vec_norm
from envs.hfo.responses import (
    DESIGNED_RESPONSES,
    FULL_HFO_RESPONSES,
    DesignedResponse,
    ResponseRule,
    designed_responses,
)
from envs.hfo.skills import intercept
from envs.hfo.state import WorldState

SERVER = HFOConfig.preset("limited").server


def _limited(ball, agent, mate, defender=(40.0, 0.0), goalie=(51.5, 0.0), ball_vel=(0.0, 0.0)):
    """A 2v2 state: player 0 (the agent's place), player 1 (its teammate), goalie, defender."""
    players = torch.tensor([[agent, mate, goalie, defender]])
    return WorldState.from_positions(
        torch.tensor([ball]), players, num_offense=2, ball_vel=torch.tensor([ball_vel])
    )


def _params(name: str | OffenseStyle | TeamStyle, n_off: int = 2) -> torch.Tensor:
    style = STYLES[name] if isinstance(name, str) else name
    return role_table(style)[None, :n_off]  # [1, n_off, S]


#: a wall passer (env v6's ``wall_pass`` teammates): comes short, returns every pass
WALL = OffenseStyle(
    return_pass=1.0,
    shoot_range=12.0,
    shoot_safety=1.5,
    pass_pressure=7.0,
    prefer_open=0.9,
    pass_lead=0.0,
    dribble_length=3.0,
    formation_table=formation_index("come_short"),
)


def _chasers(state, name):
    cycles = intercept(state, SERVER).cycles[:, : state.num_offense]
    return loose_ball_chasers(state, _params(name, state.num_offense), cycles)[0].tolist()


def test_a_striker_does_not_chase_a_loose_ball_nearer_to_it_than_anyone():
    # the ball lies 1.5 m from the striker (player 1) and 20 m from player 0
    state = _limited(ball=(40.0, 5.0), agent=(22.0, -5.0), mate=(41.0, 6.0), defender=(30.0, 20.0))
    assert _chasers(state, "striker") == [True, False]  # role 0 goes, the striker waits


def test_a_presser_chases_even_when_another_attacker_is_nearer():
    state = _limited(ball=(30.0, 0.0), agent=(29.0, 1.0), mate=(20.0, -10.0))
    assert _chasers(state, "presser") == [False, True]  # role 0 (the finisher) never chases
    # the agent2d rule (v5 styles, the quickest goes) sends player 0 alone
    cycles = intercept(state, SERVER).cycles[:, :2]
    params = OffenseStyle().as_tensor()[None, None].expand(1, 2, -1)
    assert loose_ball_chasers(state, params, cycles)[0].tolist() == [True, False]


def test_a_ball_side_chaser_chases_only_on_its_own_side():
    # the ball on the right (y < 0): the sharpshooter on the left does not go, though it is
    # quickest; role 0 (the quickest rule) goes instead
    right = _limited(ball=(30.0, -12.0), agent=(20.0, -25.0), mate=(31.0, 10.0))
    assert _chasers(right, "sharpshooter") == [True, False]
    left = _limited(ball=(30.0, 12.0), agent=(20.0, -25.0), mate=(31.0, 10.0))
    assert _chasers(left, "sharpshooter") == [False, True]


def test_a_zone_chaser_chases_only_in_its_zone():
    # the teammate is quickest to both balls; role 0 plays the quickest rule
    high_mate = OffenseStyle(chase=float(CHASE_RULES.index("high_zone")))
    deep_mate = OffenseStyle(chase=float(CHASE_RULES.index("deep_zone")))
    high = _limited(ball=(HIGH_ZONE_X + 4.0, 5.0), agent=(20.0, -20.0), mate=(HIGH_ZONE_X, 6.0))
    deep = _limited(ball=(HIGH_ZONE_X - 10.0, 5.0), agent=(10.0, -20.0), mate=(25.0, 6.0))
    for state, goes_high in ((high, True), (deep, False)):
        assert _chasers(state, TeamStyle((OffenseStyle(), high_mate))) == [
            not goes_high,
            goes_high,
        ]
        assert _chasers(state, TeamStyle((OffenseStyle(), deep_mate))) == [goes_high, not goes_high]


def test_sampled_teams_draw_only_the_first_four_chase_rules():
    teams = sample_teams(200, torch.Generator().manual_seed(9))
    assert {r.chase for t in teams for r in t.roles} == {0.0, 1.0, 2.0, 3.0}


def test_a_lone_attacker_chases_whatever_its_rule():
    state = WorldState.from_positions(
        torch.tensor([[30.0, 0.0]]),
        torch.tensor([[[20.0, 0.0], [51.5, 0.0], [40.0, 0.0]]]),
        num_offense=1,
        ball_vel=torch.zeros(1, 2),
    )
    assert _chasers(state, "presser") == [True]  # role 0 of a presser team never chases in a pair


def test_a_teammate_who_comes_short_goes_to_the_balls_side_and_a_wide_one_to_the_far_line():
    winger = OffenseStyle(formation_table=formation_index("wide"))
    for ball_y in (-20.0, 20.0):
        state = _limited(ball=(25.0, ball_y), agent=(20.0, 0.0), mate=(20.0, 0.0))
        short = positions(state, _params("target_man"), SERVER)[0, 1]
        assert vec_norm(short - state.ball_pos[0]) < 8.0  # 5-7 m from the ball
        assert short[1] * ball_y > 0  # on the ball's side of the pitch
        wide = positions(state, _params(winger), SERVER)[0, 1]
        assert wide[1] * ball_y < 0 and abs(float(wide[1])) > 25.0  # the far touchline


def test_a_soloist_never_passes_and_a_target_man_lays_off_only_within_9_m():
    # 37.5 m out (beyond every shot), an open teammate 7 m ahead, the defender 11 m off
    b, p = torch.tensor([0]), torch.tensor([1])
    near = _limited(ball=(15.0, 0.0), agent=(21.0, -3.0), mate=(15.4, 0.0), defender=(10.0, 10.0))
    intent, *_ = decide(b, p, near, _params("soloist"), SERVER)
    assert int(intent[0]) != Intent.PASS
    intent, _, _, pass_to = decide(b, p, near, _params("target_man"), SERVER)
    assert int(intent[0]) == Intent.PASS and int(pass_to[0]) == 0
    # the same teammate 14 m away is beyond the target man's reach
    far = _limited(ball=(15.0, 0.0), agent=(27.0, -7.0), mate=(15.4, 0.0), defender=(10.0, 10.0))
    intent, _, _, pass_to = decide(b, p, far, _params("target_man"), SERVER)
    assert not (int(intent[0]) == Intent.PASS and int(pass_to[0]) == 0)


def test_a_wall_passer_returns_the_ball_led_towards_the_goal():
    state = _limited(ball=(30.0, 5.0), agent=(25.0, 0.0), mate=(30.5, 5.0), defender=(20.0, 25.0))
    b, p = torch.tensor([0]), torch.tensor([1])
    intent, target, speed, pass_to = decide(b, p, state, _params(WALL), SERVER, torch.tensor([0]))
    assert int(intent[0]) == Intent.PASS and int(pass_to[0]) == 0
    agent = state.player_pos[0, 0]
    goal = torch.tensor([SERVER.goal_line_x, 0.0])
    expected = agent + RETURN_LEAD * (goal - agent) / vec_norm(goal - agent)
    assert torch.allclose(target[0], expected) and float(speed[0]) > 0
    # without a pass in play it decides by its style (no pass back to player 0 by rule)
    alone = decide(b, p, state, _params(WALL), SERVER, torch.tensor([-1]))
    assert not (int(alone[0][0]) == Intent.PASS and torch.allclose(alone[1][0], expected))


def test_the_passer_is_remembered_and_forgotten_when_a_defender_has_the_ball():
    state = _limited(ball=(30.0, 5.0), agent=(25.0, 0.0), mate=(40.0, 15.0), defender=(30.5, 5.0))
    memory = TeamMemory.empty(1, 4).replace(passer=torch.tensor([0]))
    _, after, _ = style_offense(state, memory, _params(WALL), intercept(state, SERVER), SERVER)
    assert int(after.passer[0]) == -1


def test_a_formation_table_gives_its_home_positions():
    table = FORMATIONS["target_man"]
    i, j = 3, 6
    ball = torch.tensor([[GRID_X[i], GRID_Y[j]]])
    idx = torch.full((1, 4), list(FORMATIONS).index("target_man"))
    assert torch.allclose(home_positions(idx, ball, 4)[0], table[i, j])
    # halfway between two grid points: the mean of their home positions
    mid = torch.tensor([[(GRID_X[i] + GRID_X[i + 1]) / 2, GRID_Y[j]]])
    assert torch.allclose(home_positions(idx, mid, 4)[0], (table[i, j] + table[i + 1, j]) / 2)
    with pytest.raises(ValueError, match="a formation table is"):
        register_formation("broken", torch.zeros(3, 3, 4, 2))


def test_team_styles_give_a_row_per_role_and_the_last_role_repeats():
    rows = STYLES["soloist"].as_tensor(4)  # role 0 and the teammates
    assert rows.shape == (4, len(OffenseStyle.field_names()))
    assert torch.equal(rows[2], rows[1]) and torch.equal(rows[3], rows[1])
    assert not torch.equal(rows[0], rows[1])
    rows = STYLES["presser"].as_tensor(4)  # role 0, role 1 and the support of roles 2-3
    assert torch.equal(rows[3], rows[2]) and not torch.equal(rows[2], rows[1])
    with pytest.raises(TypeError):
        TeamStyle(())


def test_sampled_teams_are_seeded_and_draw_conventions():
    a = sample_teams(40, torch.Generator().manual_seed(2))
    assert a == sample_teams(40, torch.Generator().manual_seed(2))
    chases = {r.chase for t in a for r in t.roles}
    assert chases == {0.0, 1.0, 2.0, 3.0}
    assert {r.formation_table for t in a for r in t.roles} >= {-1.0, 0.0}


def test_every_built_in_type_has_a_designed_response_of_its_own():
    for responses in (DESIGNED_RESPONSES, FULL_HFO_RESPONSES):
        assert set(responses) == set(STYLES)
        assert len(set(responses.values())) == len(responses)
    # limited HFO's with two attackers, full HFO's with the supports on the pitch
    assert designed_responses(2) is DESIGNED_RESPONSES
    assert designed_responses(4) is FULL_HFO_RESPONSES
    with pytest.raises(ValueError, match="num_offense = 0"):
        designed_responses(0)
    with pytest.raises(ValueError, match="chase"):
        ResponseRule(chase="sometimes")


def _td(raw, has_ball, ball, mates):
    from tensordict import TensorDict

    return TensorDict(
        {
            "observation_raw": torch.tensor([raw]),
            "has_ball": torch.tensor([[has_ball]]),
            "ball": torch.tensor([ball]),
            "teammates": torch.tensor([mates]),
        },
        batch_size=[1],
    )


def test_designed_responses_chase_by_their_rule():
    # raw paper features: x, y, orientation, goal angle, opponent dist, mate goal/opp/pass angle
    raw = [20.0, 0.0, 0.0, 10.0, 10.0, 10.0, 10.0, 30.0]
    td = _td(raw, False, [30.0, 0.0, 0.0, 0.0], [28.0, 2.0, 0.0])  # the mate is nearer the ball
    to_ball, stay = 4 + 1, 4 + 0  # T = 1: off-ball moves start at 4
    always = DesignedResponse(ResponseRule(chase="always", support="stay"), "paper", 1)
    nearest = DesignedResponse(ResponseRule(chase="nearest", support="stay"), "paper", 1)
    assert int(always(td.clone())["action"][0]) == to_ball
    assert int(nearest(td.clone())["action"][0]) == stay
    # a ball the teammate holds is nobody's to chase
    held = _td(raw, False, [28.5, 2.0, 0.0, 0.0], [28.0, 2.0, 0.0])
    assert int(always(held)["action"][0]) == stay
    # the zone rules: the ball is short of the attacking zone, and the teammate nearer it
    high = DesignedResponse(ResponseRule(chase="high_zone", support="stay"), "paper", 1)
    deep = DesignedResponse(ResponseRule(chase="deep_zone", support="stay"), "paper", 1)
    assert int(high(td.clone())["action"][0]) == stay
    assert int(deep(td.clone())["action"][0]) == to_ball
    up = _td(raw, False, [HIGH_ZONE_X + 2.0, 0.0, 0.0, 0.0], [HIGH_ZONE_X, 2.0, 0.0])
    assert int(high(up.clone())["action"][0]) == to_ball
    assert int(deep(up.clone())["action"][0]) == stay
