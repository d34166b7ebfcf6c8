"""agent2d's formation (LARG/HFO's base team file), its triangulation and interpolation, and the
defense scheme that uses it (agent2d's Bhv_BasicMove)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors import agent2d_formation as formation
from envs.hfo.behaviors.defense import DEFENSES, DefenseStyle, scripted_defense
from envs.hfo.params import ServerParams
from envs.hfo.skills import intercept
from envs.hfo.state import WorldState

BALLS, PLAYERS = formation.read_formation()
TRIANGLES = formation.delaunay(BALLS)
FIELD = [u - 1 for u in formation.DEFENSE_ORDER]  # the field defenders' columns


def test_the_file_reads_as_agent2d_writes_it():
    assert BALLS.shape == (115, 2) and PLAYERS.shape == (115, 11, 2)
    # sample 2 of the file: the ball at the centre spot, unum 2 (a centre back) at (-15.53, -5.42)
    assert BALLS[2].tolist() == [0.0, 0.0]
    assert PLAYERS[2, 1].tolist() == [-15.53, -5.42]
    assert (PLAYERS[:, 0] == torch.tensor([-50.0, 0.0], dtype=torch.float64)).all()  # the goalie


def test_the_triangulation_is_delaunay_and_covers_the_field():
    a, b, c = (BALLS[TRIANGLES[:, k]] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert float(cross.abs().sum() / 2) == pytest.approx(109.0 * 72.0)  # the samples' hull
    # no sample lies strictly inside any triangle's circumcircle
    d = a.square().sum(1) * (b[:, 1] - c[:, 1]) + b.square().sum(1) * (c[:, 1] - a[:, 1])
    d = d + c.square().sum(1) * (a[:, 1] - b[:, 1])
    e = a.square().sum(1) * (c[:, 0] - b[:, 0]) + b.square().sum(1) * (a[:, 0] - c[:, 0])
    e = e + c.square().sum(1) * (b[:, 0] - a[:, 0])
    centre = torch.stack((d, e), 1) / (2 * cross)[:, None]
    radius = (a - centre).norm(dim=1)
    dist = torch.cdist(centre, BALLS)  # [T, N]
    assert bool((dist >= radius[:, None] - 1e-6).all())


def test_interpolation_is_exact_for_a_linear_function_and_at_the_samples():
    values = 2.0 * BALLS[:, 0] - 3.0 * BALLS[:, 1] + 1.0  # [N]
    g = torch.Generator().manual_seed(0)
    queries = (torch.rand(500, 2, generator=g, dtype=torch.float64) * 2 - 1) * torch.tensor(
        [54.0, 35.5], dtype=torch.float64
    )
    got = formation.interpolate(BALLS, values, TRIANGLES, queries)
    want = 2.0 * queries[:, 0] - 3.0 * queries[:, 1] + 1.0
    assert torch.allclose(got, want, atol=1e-9)
    at_samples = formation.interpolate(BALLS, PLAYERS, TRIANGLES, BALLS)
    assert torch.equal(at_samples, PLAYERS)
    # beyond the hull: the nearest sample's values
    outside = formation.interpolate(
        BALLS, PLAYERS, TRIANGLES, torch.tensor([[60.0, 40.0]]).double()
    )
    nearest = torch.cdist(torch.tensor([[60.0, 40.0]]).double(), BALLS).argmin()
    assert torch.equal(outside[0], PLAYERS[nearest])


def test_the_homes_are_the_files_turned_half_a_turn():
    """At a sample's ball position in the simulator's frame (agent2d's turned by 180 degrees)
    the homes are the file's positions turned too, to within the grid's bilinear error."""
    inside = (-BALLS[:, 0] >= 0) & (BALLS[:, 1].abs() <= 35)
    homes = formation.defender_homes((-BALLS[inside]).float(), 4)  # [K, 4, 2]
    want = -PLAYERS[inside][:, FIELD[:4]].float()
    assert (homes - want).norm(dim=-1).max() < 0.6
    # the centre spot (sample 2): the centre backs 15.5 m towards the goal at x = +52.5
    centre = formation.defender_homes(torch.zeros(1, 2), 2)[0]
    assert torch.allclose(centre, torch.tensor([[15.53, 5.42], [15.53, -5.42]]))
    with pytest.raises(ValueError, match="places 10"):
        formation.defender_homes(torch.zeros(1, 2), 11)


def formation_plan(ball, players, power=76.5):
    server = ServerParams()
    state = WorldState.from_positions(torch.tensor([ball]), torch.tensor([players]), 1)
    style = dataclasses.replace(
        DEFENSES["zonal"], scheme="formation", dash_power=100.0, position_dash_power=power
    )
    return state, scripted_defense(state, style, intercept(state, server), server)


def test_far_from_the_ball_field_defenders_go_home_at_the_position_power():
    # an attacker holds the ball at (20, 0); the three field defenders are far from it
    players = [[19.5, 0.0], [52.0, 0.0], [40.0, 5.0], [40.0, -5.0], [45.0, 15.0]]
    state, plan = formation_plan([20.0, 0.0], players)
    homes = formation.defender_homes(state.ball_pos, 3)[0]
    assert torch.allclose(plan.target[0, 1:], homes)
    assert plan.power[0, 1:].tolist() == [76.5] * 3


def test_a_defender_within_three_cycles_of_the_ball_intercepts_even_if_not_the_quickest():
    # a loose ball at (30, 0): field defender 1 is 0.5 m from it, field defender 2 is 2.5 m
    # away (within 3 cycles), field defender 3 far; the attacker far behind
    players = [[10.0, 0.0], [52.0, 0.0], [30.5, 0.0], [32.5, 0.0], [45.0, 15.0]]
    state, plan = formation_plan([30.0, 0.0], players)
    icpt = intercept(state, ServerParams())
    # the plan's columns count from the goalie, the intercept's from the first attacker
    assert torch.allclose(plan.target[0, 1:3], icpt.point[0, 2:4])  # both go for the ball
    assert plan.power[0, 1:3].tolist() == [100.0, 100.0]
    assert plan.power[0, 3].item() == 76.5  # the third goes home


def test_an_unknown_scheme_is_named():
    with pytest.raises(ValueError, match="scheme = 'zone'"):
        DefenseStyle(scheme="zone")


def test_the_homes_mirror_with_the_ball():
    """The file is left-right symmetric (unums 2 <-> 3 and 4 <-> 5): so are the homes."""
    g = torch.Generator().manual_seed(1)
    balls = torch.rand(500, 2, generator=g) * torch.tensor([52.0, 68.0]) - torch.tensor([0.0, 34.0])
    homes = formation.defender_homes(balls, 4)
    mirrored = formation.defender_homes(balls * torch.tensor([1.0, -1.0]), 4)
    mirrored = mirrored[:, [1, 0, 3, 2]] * torch.tensor([1.0, -1.0])
    assert (homes - mirrored).norm(dim=-1).max() < 1e-3


def test_the_quickest_defender_intercepts_only_if_less_than_three_cycles_behind():
    """The second rule: the quickest defender (goalie included) more than 3 cycles from the
    ball goes for it when the quickest attacker is less than 3 cycles ahead of it."""
    server = ServerParams()

    def plan_for(attacker_x):
        # a loose ball at (30, 0); field defender 1 about 8 m away, the others far
        players = [[attacker_x, 0.0], [52.0, 0.0], [38.0, 0.0], [45.0, 20.0], [45.0, -20.0]]
        state, plan = formation_plan([30.0, 0.0], players)
        return intercept(state, server), plan

    icpt, plan = plan_for(24.0)  # the attacker a little nearer the ball than the defender
    c = icpt.cycles[0]
    assert c[2] > 3 and c[2] <= c[1:].min() and c[2] < c[0] + 3
    assert torch.allclose(plan.target[0, 1], icpt.point[0, 2]) and plan.power[0, 1] == 100.0
    icpt, plan = plan_for(28.0)  # the attacker much nearer: the defender goes home
    c = icpt.cycles[0]
    assert c[2] >= c[0] + 3
    assert plan.power[0, 1] == 76.5 and not torch.allclose(plan.target[0, 1], icpt.point[0, 2])


def test_a_quicker_goalie_keeps_the_field_defender_home():
    # a loose ball at (48, 0) beside the goalie; field defender 1 4.5 m away: it is beaten by
    # the goalie and is more than 3 cycles out, so it holds its home
    players = [[30.0, 0.0], [49.0, 0.0], [43.5, 0.0], [40.0, 20.0], [40.0, -20.0]]
    state, plan = formation_plan([48.0, 0.0], players)
    c = intercept(state, ServerParams()).cycles[0]
    assert c[1] < c[2] and c[2] > 3
    assert plan.power[0, 1] == 76.5


def test_homes_follow_the_ball_to_where_the_quickest_player_meets_it():
    """Strategy::updatePosition looks the formation up at the ball's inertia point after the
    quickest player's cycles, not at the ball."""
    players = [[10.0, 0.0], [52.0, 0.0], [45.0, 20.0], [45.0, -20.0], [50.0, 30.0]]
    server = ServerParams()
    state = WorldState.from_positions(
        torch.tensor([[20.0, 0.0]]),
        torch.tensor([players]),
        1,
        ball_vel=torch.tensor([[2.0, 0.0]]),
    )
    style = dataclasses.replace(
        DEFENSES["zonal"], scheme="formation", dash_power=100.0, position_dash_power=76.5
    )
    icpt = intercept(state, server)
    plan = scripted_defense(state, style, icpt, server)
    k = icpt.cycles[0].min()
    ahead = state.ball_pos + state.ball_vel * (1 - server.ball_decay**k) / (1 - server.ball_decay)
    home_rows = plan.power[0, 1:] == 76.5
    assert bool(home_rows.any()) and k > 0
    homes = formation.defender_homes(ahead, 3)[0]
    assert torch.allclose(plan.target[0, 1:][home_rows], homes[home_rows])
