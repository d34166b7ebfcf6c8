"""Skills against geometry and the noiseless physics."""

from __future__ import annotations

import math

import pytest
import torch

from envs.hfo.geometry import ball_path
from envs.hfo.params import HFOConfig
from envs.hfo.physics import ObjectTable, step_physics
from envs.hfo.skills import (
    INTERCEPT_CYCLES,
    REACTION_CYCLES,
    RUN_SPEED,
    Action,
    _first_nonnegative,
    go_to,
    intercept,
    kick_margins,
    kick_speed_for_arrival,
    kick_to,
    reach_cycles,
    safest_shot,
    turn_to,
)
from envs.hfo.state import WorldState

SERVER = HFOConfig().server


def make_state(ball, players, ball_vel=None, body=None, num_offense=1):
    ball = torch.tensor(ball, dtype=torch.float32).reshape(-1, 2)
    players = torch.tensor(players, dtype=torch.float32).reshape(ball.shape[0], -1, 2)
    kw = {}
    if ball_vel is not None:
        kw["ball_vel"] = torch.tensor(ball_vel, dtype=torch.float32).reshape(-1, 2)
    if body is not None:
        kw["body"] = torch.tensor(body, dtype=torch.float32).reshape(players.shape[:2])
    return WorldState.from_positions(ball, players, num_offense, **kw)


def step(state, action: Action):
    table = ObjectTable.build(SERVER, state.num_players)
    return step_physics(state, action.commands(), SERVER, table, None)


def idle(state):
    return Action.none(state.body.shape)


def play_kick(state, target, arrival=0.0, max_cycles=120):
    """Player 0 kicks towards target (kick_to whenever it has the ball, until it releases),
    then everything rolls to a stop. Returns (final state, kicks used)."""
    target = torch.tensor([target], dtype=torch.float32)
    kicks, released = 0, False
    for _ in range(max_cycles):
        action = idle(state)
        in_reach = (state.player_pos[0, 0] - state.ball_pos[0]).norm() <= SERVER.kickable_area
        if in_reach and not released:
            dist = (target - state.ball_pos).norm(dim=-1)
            speed = kick_speed_for_arrival(dist, arrival, SERVER)
            kick, rel = kick_to(
                state.player_pos[:, 0],
                state.player_vel[:, 0],
                state.body[:, 0],
                state.ball_pos,
                state.ball_vel,
                target,
                speed,
                SERVER,
            )
            action = action.put((torch.tensor([0]), torch.tensor([0])), kick)
            kicks += 1
            released = bool(rel[0])
        state = step(state, action)
        if released and state.ball_vel.norm() < 1e-3:
            break
    return state, kicks


@pytest.mark.parametrize(
    ("ball", "body", "target"),
    [
        ([0.6, 0.0], 0.0, [15.0, 0.0]),  # ball in front, target ahead
        ([0.6, 0.0], 0.0, [0.0, 12.0]),  # target to the side
        ([-0.6, 0.0], 0.0, [15.0, 5.0]),  # ball behind the body: must be collected round it
        ([0.3, 0.8], 90.0, [-10.0, -10.0]),  # target behind
    ],
)
def test_kick_to_target_stops_near_it_with_noise_off(ball, body, target):
    state = make_state(ball, [[0.0, 0.0]], body=[body])
    state, kicks = play_kick(state, target, arrival=0.0)
    err = (state.ball_pos[0] - torch.tensor(target)).norm().item()
    assert err < 0.5  # the stated error: 0.5 m at rest
    assert kicks <= 3


def test_kick_to_arrival_speed():
    state = make_state([0.6, 0.0], [[0.0, 0.0], [20.0, 0.0]], body=[0.0, 180.0])
    target = torch.tensor([[20.0, 0.0]])
    dist = (target - state.ball_pos).norm(dim=-1)
    speed = kick_speed_for_arrival(dist, 1.0, SERVER)
    kick, released = kick_to(
        state.player_pos[:, 0],
        state.player_vel[:, 0],
        state.body[:, 0],
        state.ball_pos,
        state.ball_vel,
        target,
        speed,
        SERVER,
    )
    assert released.item()
    # v0 = v_end + d (1 - decay): the ball leaves at 1.0 + 19.4 * 0.06
    action = idle(state).put((torch.tensor([0]), torch.tensor([0])), kick)
    after = step(state, action)
    assert (after.ball_pos - state.ball_pos).norm().item() == pytest.approx(speed.item(), rel=1e-3)


def test_kick_to_stops_a_fast_incoming_ball_first():
    state = make_state([0.7, 0.0], [[0.0, 0.0]], ball_vel=[-1.8, 0.0], body=[0.0])
    target = torch.tensor([[30.0, 0.0]])
    _, released = kick_to(
        state.player_pos[:, 0],
        state.player_vel[:, 0],
        state.body[:, 0],
        state.ball_pos,
        state.ball_vel,
        target,
        torch.tensor([2.9]),
        SERVER,
    )
    assert not released.item()  # 1.8 + 2.9 m/cycle of change is beyond one kick: collect


def test_go_to_reaches_the_point():
    state = make_state([30.0, 30.0], [[0.0, 0.0]], body=[90.0])
    goal = torch.tensor([[[10.0, 5.0]]])
    for cycle in range(40):  # noqa: B007 (read after the loop)
        state = step(state, go_to(state.player_pos, state.player_vel, state.body, goal, SERVER))
        if (state.player_pos[0, 0] - goal[0, 0]).norm() < 0.5:
            break
    # 11.2 m at ~1 m/cycle plus a turn and the acceleration
    assert cycle < 16
    assert (state.player_pos[0, 0] - goal[0, 0]).norm().item() < 0.5


def test_turn_to_at_rest_faces_the_direction():
    state = make_state([30.0, 30.0], [[0.0, 0.0]], body=[10.0])
    action = turn_to(state.body, state.player_vel.norm(dim=-1), torch.tensor([[-120.0]]), SERVER)
    assert step(state, action).body[0, 0].item() == pytest.approx(-120.0)


@pytest.mark.parametrize("seed", range(12))
def test_intercept_prediction_matches_simulated_first_contact(seed):
    gen = torch.Generator().manual_seed(seed)
    ball = (torch.rand(2, generator=gen) * 10).tolist()
    ang = torch.rand(1, generator=gen).item() * 2 * math.pi
    speed = 1.0 + 1.5 * torch.rand(1, generator=gen).item()
    vel = [speed * math.cos(ang), speed * math.sin(ang)]
    player = (torch.rand(2, generator=gen) * 20 - 5).tolist()
    body = math.degrees(math.atan2(ball[1] - player[1], ball[0] - player[0]))
    state = make_state(ball, [player], ball_vel=vel, body=[body])
    predicted = intercept(state, SERVER)
    k_pred = predicted.cycles[0, 0].item()
    point = predicted.point[0, 0]
    # the player runs to the predicted point; the ball rolls on
    for cycle in range(60):  # noqa: B007 (read after the loop)
        if (state.player_pos[0, 0] - state.ball_pos[0]).norm() <= SERVER.kickable_area:
            break
        action = go_to(
            state.player_pos, state.player_vel, state.body, point[None, None], SERVER, tolerance=0.2
        )
        state = step(state, action)
    # within 3 cycles, or within the coarse tail step the prediction was made on
    grid = [k for k in INTERCEPT_CYCLES if k <= k_pred]
    below = grid[-2] if len(grid) > 1 else 0
    assert below - 3 <= cycle <= k_pred + 3, (cycle, k_pred)
    assert (state.ball_pos[0] - point).norm().item() < 3.0


def test_intercept_of_a_ball_in_reach_is_now():
    state = make_state([0.5, 0.0], [[0.0, 0.0], [10.0, 0.0]])
    icpt = intercept(state, SERVER)
    assert icpt.cycles[0, 0].item() == 0
    assert icpt.cycles[0, 1].item() > 5


def _intercept_by_definition(state, server):
    """The first listed cycle k at which each player is within R_k of the ball's path point k,
    written out plainly over ``[B, P, K]``, else the ball's resting point."""
    k = torch.tensor(INTERCEPT_CYCLES, dtype=torch.float32)
    path = ball_path(state.ball_pos, state.ball_vel, k, server.ball_decay)  # [B, K, 2]
    reach = server.kickable_area + (k - REACTION_CYCLES).clamp_min(0) * RUN_SPEED
    reach[0] = server.kickable_area
    dist2 = ((path[:, None] - state.player_pos[:, :, None]) ** 2).sum(-1)  # [B, P, K]
    can = dist2 <= reach * reach
    found = can.any(-1)
    first = can.to(torch.uint8).argmax(-1)
    point = path[torch.arange(path.shape[0])[:, None], first]  # [B, P, 2]
    rest = (state.ball_pos + state.ball_vel / (1 - server.ball_decay))[:, None].expand_as(point)
    late = reach_cycles((rest - state.player_pos).norm(dim=-1), server).clamp_min(k[-1])
    return torch.where(found, k[first], late), torch.where(found[..., None], point, rest), found


def test_intercept_matches_its_definition_on_random_states():
    gen = torch.Generator().manual_seed(3)
    B, P = 500, 4
    ball = torch.rand(B, 2, generator=gen) * torch.tensor([50.0, 60.0]) - torch.tensor([0, 30.0])
    angle = torch.rand(B, generator=gen) * 2 * math.pi
    speed = torch.rand(B, generator=gen) * SERVER.ball_speed_max * (torch.rand(B) > 0.2)
    vel = torch.stack((angle.cos(), angle.sin()), -1) * speed[:, None]
    players = ball[:, None] + torch.randn(B, P, 2, generator=gen) * 40
    state = WorldState.from_positions(ball, players, 2, ball_vel=vel)
    cycles, point, found = _intercept_by_definition(state, SERVER)
    got = intercept(state, SERVER)
    assert 0.1 < found.float().mean() < 0.9  # both kinds of case occur
    # on the path: the same grid cycle and the same path point, exactly
    assert torch.equal(got.cycles[found], cycles[found])
    assert torch.equal(got.point[found], point[found])
    # the resting point: a distance, computed here another way
    torch.testing.assert_close(got.cycles, cycles)
    torch.testing.assert_close(got.point, point)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_first_nonnegative_is_the_first_index_at_or_above_zero(dtype):
    values = torch.randn(27, 3, 200, dtype=dtype, generator=torch.Generator().manual_seed(0))
    values[:, 0, :5] = -1.0  # no hit
    values[:4, 1, 7] = -1.0
    values[4, 1, 7] = 0.0  # an exact zero is a hit
    first, found = _first_nonnegative(values)
    hits = values >= 0
    assert torch.equal(found, hits.any(0))
    assert torch.equal(first, torch.where(hits.any(0), hits.to(torch.uint8).argmax(0), 0))
    assert first[1, 7].item() == 4 and not found[0, :5].any()


def test_kick_margins_see_an_opponent_on_the_path():
    ball = torch.tensor([[0.0, 0.0]])
    targets = torch.tensor([[[20.0, 0.0], [0.0, 20.0]]])
    speed = kick_speed_for_arrival(torch.full((1, 2), 20.0), 1.0, SERVER)
    blocker = torch.tensor([[[10.0, 0.5]]])  # on the first path, far from the second
    margins = kick_margins(ball, targets, speed, blocker, SERVER)
    assert margins[0, 0].item() > 0  # it gets to the first path before the ball
    assert margins[0, 1].item() < -3  # the second is safe by several cycles
    assert kick_margins(ball, targets, speed, torch.zeros(1, 0, 2), SERVER).isinf().all()


def test_safest_shot_takes_the_safest_then_the_most_central():
    ys = torch.tensor([-6.0, -3.0, 0.0, 3.0, 6.0])
    margins = torch.tensor(
        [
            [-4.0, -2.0, -1.0, -3.0, -4.5],  # all short of SAFE_ENOUGH (5): the safest, at 6
            [-9.0, -7.0, -6.0, -8.0, -2.0],  # four safe enough: the most central of them
            [-9.0, -5.0, 1.0, -8.0, -2.0],  # the centre is blocked: -3 and 3 tie, the first
            [-math.inf] * 5,  # nobody can reach any: the centre
        ]
    )
    assert safest_shot(margins, ys).tolist() == [4, 2, 1, 2]
