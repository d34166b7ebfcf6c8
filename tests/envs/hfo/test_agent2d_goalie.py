"""agent2d's goalie (LARG/HFO src/bhv_goalie_basic_move.cpp, src/bhv_goalie_chase_ball.cpp) on
hand-built states: where it stands, when it goes for the ball, how hard it runs."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors import agent2d_goalie as goalie
from envs.hfo.behaviors.defense import DEFENSES, DefenseStyle, scripted_defense
from envs.hfo.params import ServerParams
from envs.hfo.skills import intercept
from envs.hfo.state import WorldState

SERVER = ServerParams()
HALF = SERVER.goal_half_width  # 7.01


def state_of(ball, players, ball_vel=(0.0, 0.0), num_offense=1):
    """One episode: ``players`` offense first, then the goalie (and field defenders)."""
    return WorldState.from_positions(
        torch.tensor([ball]),
        torch.tensor([players]),
        num_offense,
        ball_vel=torch.tensor([ball_vel]),
    )


def move_point(ball, players, **kw):
    state = state_of(ball, players, **kw)
    return goalie.basic_move_point(state, intercept(state, SERVER), SERVER)[0].tolist()


def test_it_stands_2_7_m_out_on_the_line_from_the_ball_to_7_m_behind_the_goal_centre():
    # an attacker holds the ball 12.5 m out, 10 m off the centre line
    point = move_point([40.0, 10.0], [[39.5, 10.0], [51.0, 0.0]])
    assert point[0] == pytest.approx(49.8)
    assert point[1] == pytest.approx(10.0 * 9.7 / 19.5, abs=1e-4)  # 4.97 m, not the 8 m a
    # goal-centre line would give at 2.7 m out
    assert move_point([30.0, 0.0], [[29.5, 0.0], [51.0, 3.0]]) == pytest.approx([49.8, 0.0])


def test_it_stays_half_a_metre_inside_the_posts():
    point = move_point([20.0, 30.0], [[19.5, 30.0], [51.0, 0.0]])
    assert point == pytest.approx([49.8, HALF - 0.5])
    point = move_point([20.0, -30.0], [[19.5, -30.0], [51.0, 0.0]])
    assert point == pytest.approx([49.8, -(HALF - 0.5)])


def test_a_ball_wide_of_the_post_at_a_sharp_angle_sends_it_to_the_near_post():
    # 2.5 m from the goal line and 8 m wide of the post: within 50 degrees of the line
    point = move_point([50.0, 15.0], [[49.5, 15.0], [51.0, 0.0]])
    assert point == pytest.approx([51.5, HALF + 0.001])
    # 20 m out and 8 m wide: not sharp, back on the guarding line
    assert move_point([32.5, 15.0], [[32.0, 15.0], [51.0, 0.0]])[0] == pytest.approx(49.8)


def test_a_ball_near_the_goal_line_wide_of_the_goal_puts_it_inside_the_near_post():
    # 5.5 m from the line, 2.5 m wide of the post (not wide enough for the sharp-angle rule)
    point = move_point([47.0, -9.5], [[46.5, -9.5], [51.0, 0.0]])
    assert point == pytest.approx([49.8, -(HALF - 0.1)])


def test_a_free_ball_is_looked_at_where_it_rolls_to():
    # a free ball rolling across: the goalie guards where the ball will be, not where it is
    still = move_point([35.0, 0.0], [[10.0, 0.0], [50.0, 0.0]])
    rolling = move_point([35.0, 0.0], [[10.0, 0.0], [50.0, 0.0]], ball_vel=(0.0, 1.0))
    assert still[1] == pytest.approx(0.0) and rolling[1] > 1.0


def test_with_an_attacker_on_the_ball_in_front_of_the_goal_it_holds_its_depth():
    # the attacker holds the ball 8 m out: the goalie does not go back to its 2.7 m line but
    # holds its depth (4.5 m out, or 1 m), and no nearer the attacker than 2.5 m goal-side
    # (agent2d's goes back to its line when, as here, it is level with the block point in y:
    # a departure the module's docstring lists)
    assert move_point([44.5, 0.0], [[44.0, 0.0], [48.0, 0.0]]) == pytest.approx([48.0, 0.0])
    assert move_point([44.5, 0.0], [[44.0, 0.0], [51.5, 0.0]]) == pytest.approx([51.5, 0.0])
    assert move_point([44.5, 0.0], [[44.0, 0.0], [45.5, 0.0]]) == pytest.approx([46.5, 0.0])
    # with the attacker 3 m from the ball the goalie goes back to its line
    assert move_point([44.5, 0.0], [[41.5, 0.0], [48.0, 0.0]]) == pytest.approx([49.8, 0.0])


def chase(ball, players, **kw):
    state = state_of(ball, players, **kw)
    return bool(goalie.chase_situation(state, intercept(state, SERVER), SERVER)[0])


def test_it_goes_for_a_loose_ball_in_its_area_that_it_reaches_first():
    assert chase([44.0, 3.0], [[30.0, 0.0], [50.0, 0.0]])
    # an attacker much nearer the ball: it stays on its line
    assert not chase([44.0, 3.0], [[43.0, 3.0], [50.0, 0.0]])
    # outside the penalty area it never charges
    assert not chase([30.0, 0.0], [[10.0, 0.0], [35.0, 0.0]])


def test_a_ball_about_to_be_within_8_m_of_the_goal_is_chased_unless_an_attacker_is_far_sooner():
    # the ball 6 m out, the goalie 2 m from it: it goes, though the attacker stands 1.5 m off
    assert chase([46.5, 0.0], [[45.0, 0.0], [48.5, 0.0]])
    # the attacker on the ball 6 m out and the goalie 6 m away: more than 3 cycles slower
    assert not chase([46.5, 0.0], [[46.0, 0.0], [51.0, 5.0]])


def test_a_shot_rolling_into_the_goal_is_a_shot_moving():
    # from 10 m out, 1.5 m/cycle at the goal centre: it rests beyond the line
    state = state_of([42.5, 0.0], [[30.0, 0.0], [51.0, 0.0]], ball_vel=(1.5, 0.0))
    assert bool(goalie.shot_moving(state, SERVER)[0])
    # one crossing the line 10 m off the centre (3 m wide of the post) is not
    state = state_of([42.5, 0.0], [[30.0, 0.0], [51.0, 0.0]], ball_vel=(1.5, 1.5))
    assert not bool(goalie.shot_moving(state, SERVER)[0])
    # from 10 m off the centre, aimed back across the mouth: it crosses the line at y = 1
    state = state_of([42.5, 10.0], [[30.0, 0.0], [51.0, 0.0]], ball_vel=(1.5, -1.35))
    assert bool(goalie.shot_moving(state, SERVER)[0])
    state = state_of([42.5, -10.0], [[30.0, 0.0], [51.0, 0.0]], ball_vel=(1.5, -1.35))
    assert not bool(goalie.shot_moving(state, SERVER)[0])
    # a ball at rest 5 m in front of the goal counts; at rest 8 m out it does not
    state = state_of([47.5, 2.0], [[30.0, 0.0], [51.0, 0.0]])
    assert bool(goalie.shot_moving(state, SERVER)[0])
    state = state_of([44.5, 2.0], [[30.0, 0.0], [51.0, 0.0]])
    assert not bool(goalie.shot_moving(state, SERVER)[0])


def power(ball, players, ball_vel=(0.0, 0.0)):
    state = state_of(ball, players, ball_vel=ball_vel)
    icpt = intercept(state, SERVER)
    target = goalie.basic_move_point(state, icpt, SERVER)
    return goalie.basic_dash_power(state, icpt, target, SERVER)[0].item()


def test_it_saves_stamina_when_the_ball_is_far_and_runs_when_it_is_in_the_box():
    inc = SERVER.stamina_inc_max  # recovery 1 at the start
    assert power([10.0, 0.0], [[9.5, 0.0], [49.8, 0.5]]) == pytest.approx(inc)
    assert power([10.0, 0.0], [[9.5, 0.0], [45.0, 0.0]]) == SERVER.max_power  # > 3 m off
    assert power([40.0, 5.0], [[39.5, 5.0], [49.8, 1.0]]) == SERVER.max_power  # central box
    # level with the penalty area, 18 m wide on the goalie's side: the recovered stamina
    assert power([42.0, 18.0], [[41.5, 18.0], [49.8, 3.0]]) == pytest.approx(inc)
    # 33 m out: the recovered stamina; 19.5 m out with the attacker on the ball (within 3
    # cycles of it): full power
    assert power([19.5, 0.0], [[19.0, 0.0], [49.8, 0.5]]) == pytest.approx(inc)
    assert power([33.0, 0.0], [[32.5, 0.0], [49.8, 0.5]]) == SERVER.max_power


def test_between_the_penalty_line_and_x_30_it_runs_by_the_balls_side_and_roll():
    inc = SERVER.stamina_inc_max
    # 20 m out, 10 m off the centre, no attacker near: 60 % of full power
    assert power([32.5, 10.0], [[10.0, 0.0], [49.8, 2.5]]) == pytest.approx(60.0)
    # the same ball rolling away from the goal (agent2d: towards the opponent side)
    assert power([32.5, 10.0], [[10.0, 0.0], [49.8, 2.5]], (-1.5, 0.0)) == pytest.approx(inc / 2)
    # ... rolling towards the goal: still 60 %
    assert power([32.5, 10.0], [[10.0, 0.0], [49.8, 2.5]], (1.5, 0.0)) == pytest.approx(60.0)
    # more than 20 m wide: the recovered stamina
    assert power([32.5, 22.0], [[10.0, 0.0], [49.8, 6.0]]) == pytest.approx(inc)
    # 23 m out (beyond agent2d's x = -30): the recovered stamina, not 60 %
    assert power([29.5, 10.0], [[10.0, 0.0], [49.8, 2.5]]) == pytest.approx(inc)


def test_level_with_the_penalty_area_it_runs_for_a_ball_on_the_other_side():
    inc = SERVER.stamina_inc_max
    # 18 m wide on the goalie's side: the recovered stamina; on the other side: full power
    assert power([42.0, 18.0], [[41.5, 18.0], [49.8, 3.0]]) == pytest.approx(inc)
    assert power([42.0, 18.0], [[41.5, 18.0], [49.8, -3.0]]) == SERVER.max_power


def test_the_defense_scheme_plays_it_in_the_goalie_column():
    assert all(d.goalie_scheme == "agent2d" for d in DEFENSES.values())  # HFO's goalie
    style = DEFENSES["press"]
    players = [[39.5, 10.0], [20.0, 0.0], [51.0, 0.0], [45.0, 5.0]]
    state = state_of([40.0, 10.0], players, num_offense=2)
    icpt = intercept(state, SERVER)
    plan = scripted_defense(state, style, icpt, SERVER)
    expected = goalie.basic_move_point(state, icpt, SERVER)[0]
    assert torch.allclose(plan.target[0, 0], expected)
    assert plan.power[0, 0].item() <= style.dash_power  # capped at the defense's power
    guard = scripted_defense(state, dataclasses.replace(style, goalie_scheme="guard"), icpt, SERVER)
    assert not torch.allclose(guard.target[0, 0], expected)  # the default goalie stands elsewhere
    assert torch.equal(guard.target[0, 1:], plan.target[0, 1:])  # the field defenders as before


def test_an_unknown_goalie_scheme_is_named():
    with pytest.raises(ValueError, match="goalie_scheme = 'keeper'"):
        DefenseStyle(goalie_scheme="keeper")
