"""The physics against rcssserver's known answers (noiseless unless a test says otherwise)."""

from __future__ import annotations

import math

import pytest
import torch

from envs.hfo.physics import (
    dash_dir_rate,
    kick_effective_power,
    normalize_deg,
    pair_differences,
    segment_entry,
    turn_amount,
)
from envs.hfo.state import Command

FAR = [[-40.0, 30.0]]  # a player far from everything


def ball_speed_per_cycle(prev, state):
    return (state.ball_pos - prev).norm(dim=-1)


# --- ball ----------------------------------------------------------------------------------------


def test_ball_at_3_travels_50m_and_decays_geometrically(world):
    w = world(ball=[0.0, 0.0], players=FAR, ball_vel=[3.0, 0.0])
    start = w.state.ball_pos.clone()
    for k in range(1, 301):
        w.step()
        if k in (1, 5, 20):
            # the velocity after k cycles is 3.0 * 0.94^k
            assert w.state.ball_vel[0, 0].item() == pytest.approx(3.0 * 0.94**k, rel=1e-5)
    travelled = (w.state.ball_pos - start).norm().item()
    assert travelled == pytest.approx(3.0 / (1 - 0.94), rel=1e-3)  # 50 m
    assert w.state.ball_pos[0, 1].item() == 0.0  # straight line, no noise


def test_full_power_kick_from_best_spot_gives_2_7(world, server):
    # ball straight ahead, touching the player: dir_diff = 0, dist_ball = 0
    gap = server.player_size + server.ball_size
    w = world(ball=[gap, 0.0], players=[[0.0, 0.0]], body=[0.0])
    prev = w.state.ball_pos.clone()
    w.step(w.commands(Command.KICK, power=100.0, angle=0.0))
    assert ball_speed_per_cycle(prev, w.state).item() == pytest.approx(2.7, rel=1e-5)
    assert w.state.ball_vel[0, 0].item() == pytest.approx(2.7 * 0.94, rel=1e-5)


@pytest.mark.parametrize(
    ("ball_angle", "dist_ball"),
    [(0.0, 0.0), (90.0, 0.35), (180.0, 0.69), (45.0, 0.2), (-120.0, 0.5)],
)
def test_kick_power_matches_rcssserver_formula(world, server, ball_angle, dist_ball):
    centre = server.player_size + server.ball_size + dist_ball
    a = math.radians(ball_angle)
    w = world(ball=[centre * math.cos(a), centre * math.sin(a)], players=[[0.0, 0.0]], body=[0.0])
    prev = w.state.ball_pos.clone()
    w.step(w.commands(Command.KICK, power=100.0, angle=30.0))
    expected = 100 * 0.027 * (1 - 0.25 * abs(ball_angle) / 180 - 0.25 * dist_ball / 0.7)
    moved = w.state.ball_pos - prev
    assert moved.norm().item() == pytest.approx(expected, rel=1e-4)
    # the kick direction is relative to the body
    assert math.degrees(math.atan2(moved[0, 1], moved[0, 0])) == pytest.approx(30.0, abs=1e-3)
    formula = kick_effective_power(
        torch.tensor(100.0), torch.tensor(abs(ball_angle)), torch.tensor(dist_ball), server
    )
    assert formula.item() == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize(("dist", "moves"), [(1.080, True), (1.090, False), (3.0, False)])
def test_no_kick_outside_kickable_distance(world, server, dist, moves):
    assert server.kickable_area == pytest.approx(1.085)
    w = world(ball=[dist, 0.0], players=[[0.0, 0.0]], body=[0.0])
    prev = w.state.ball_pos.clone()
    w.step(w.commands(Command.KICK, power=100.0))
    assert (ball_speed_per_cycle(prev, w.state).item() > 0) == moves


def test_second_kick_on_moving_ball_is_capped_at_3(world, server):
    gap = server.player_size + server.ball_size
    w = world(ball=[gap, 0.0], players=[[0.0, 0.0]], body=[0.0], ball_vel=[2.0, 0.0])
    prev = w.state.ball_pos.clone()
    w.step(w.commands(Command.KICK, power=100.0))  # 2.0 + 2.7 would be 4.7
    assert ball_speed_per_cycle(prev, w.state).item() == pytest.approx(3.0, rel=1e-5)


def test_ball_never_faster_than_3_under_random_kicks(world):
    gen = torch.Generator().manual_seed(0)
    batch = 4096
    angle = torch.rand(batch, generator=gen) * 2 * math.pi
    radius = 0.3 + torch.rand(batch, generator=gen) * 0.8
    ball = torch.stack((radius * angle.cos(), radius * angle.sin()), -1)
    ball_vel = (torch.rand(batch, 2, generator=gen) * 2 - 1) * 2.1
    w = world(ball=ball, players=torch.zeros(batch, 1, 2), ball_vel=ball_vel)
    for _ in range(3):
        cmds = w.commands(Command.KICK)
        cmds.power[:] = torch.rand(batch, 1, generator=gen) * 200 - 100
        cmds.angle[:] = torch.rand(batch, 1, generator=gen) * 360 - 180
        prev = w.state.ball_pos.clone()
        w.step(cmds)
        assert ball_speed_per_cycle(prev, w.state).max().item() <= 3.0 + 1e-5


# --- dash and turn -------------------------------------------------------------------------------


def test_forward_dash_approaches_1_m_per_cycle(world):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]], body=[0.0])
    steps = []
    for _ in range(40):
        prev = w.state.player_pos.clone()
        w.step(w.commands(Command.DASH, power=100.0))
        steps.append((w.state.player_pos - prev).norm().item())
    assert steps[0] == pytest.approx(0.6, rel=1e-5)  # 100 * 0.006
    assert steps[-1] == pytest.approx(0.6 / (1 - 0.4), rel=1e-3)  # 1.0 m/cycle
    assert max(steps) <= 1.05


@pytest.mark.parametrize(
    ("direction", "rate", "moved_dir"),
    [
        (0.0, 1.0, 0.0),
        (90.0, 0.4, 90.0),
        (-90.0, 0.4, -90.0),
        (180.0, 0.6, 180.0),
        (45.0, 0.7, 45.0),
        # rcssserver 14+ rounds the direction to dash_angle_step = 45 deg (rint)
        (20.0, 1.0, 0.0),
        (30.0, 0.7, 45.0),
        (-118.0, 0.5, -135.0),
        (157.6, 0.6, 180.0),
    ],
)
def test_dash_direction_rates(world, direction, rate, moved_dir):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]], body=[0.0])
    w.step(w.commands(Command.DASH, power=100.0, angle=direction))
    moved = w.state.player_pos[0, 0]
    assert moved.norm().item() == pytest.approx(0.6 * rate, rel=1e-5)
    heading = math.degrees(math.atan2(moved[1], moved[0]))
    assert normalize_deg(torch.tensor(heading - moved_dir)).abs().item() < 1e-3
    assert w.state.stamina[0, 0].item() == pytest.approx(8000 - 100 + 45)


def test_negative_power_dash_moves_backwards_and_costs_double(world, server):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]], body=[0.0])
    w.step(w.commands(Command.DASH, power=-100.0))
    assert w.state.player_pos[0, 0, 0].item() == pytest.approx(-0.6, rel=1e-5)
    assert w.state.stamina[0, 0].item() == pytest.approx(8000 - 200 + 45)
    assert dash_dir_rate(torch.tensor([0.0, 90.0, 135.0, 180.0]), server).tolist() == pytest.approx(
        [1.0, 0.4, 0.5, 0.6]
    )


def test_turn_at_rest_is_full_moment_and_a_sixth_at_1_m_per_cycle(world, server):
    w = world(
        ball=[30.0, 30.0],
        players=[[0.0, 0.0], [5.0, 0.0]],
        body=[0.0, 0.0],
        player_vel=[[0.0, 0.0], [1.0, 0.0]],
    )
    w.step(w.commands(Command.TURN, angle=120.0))
    assert w.state.body[0, 0].item() == pytest.approx(120.0)
    assert w.state.body[0, 1].item() == pytest.approx(120.0 / 6.0, rel=1e-5)
    # moments beyond 180 are clipped, and the body angle wraps into [-180, 180)
    assert turn_amount(torch.tensor(400.0), torch.tensor(0.0), server, None).item() == 180.0
    w.step(w.commands(Command.TURN, angle=120.0, player=0))
    assert w.state.body[0, 0].item() == pytest.approx(-120.0)


def test_turn_noise_is_bounded_by_player_rand(world):
    gen = torch.Generator().manual_seed(3)
    w = world(ball=torch.full((2000, 2), 30.0), players=torch.zeros(2000, 1, 2))
    w.step(w.commands(Command.TURN, angle=100.0), generator=gen)
    turned = w.state.body[:, 0]
    assert turned.min().item() >= 90.0 - 1e-4 and turned.max().item() <= 110.0 + 1e-4
    assert turned.std().item() > 3.0  # U(-10, 10) has sd 5.8


def test_movement_noise_is_bounded_by_rand_times_speed(world):
    gen = torch.Generator().manual_seed(4)
    w = world(
        ball=torch.zeros(2000, 2),
        players=torch.full((2000, 1, 2), 30.0),
        ball_vel=torch.tensor([[2.0, 0.0]]).repeat(2000, 1),
    )
    w.step(generator=gen)
    err = (w.state.ball_pos - torch.tensor([2.0, 0.0])).norm(dim=-1)
    assert err.max().item() <= 0.05 * 2.0 + 1e-5
    assert err.mean().item() == pytest.approx(0.05, rel=0.1)  # E[U(0, 0.1)]


# --- stamina -------------------------------------------------------------------------------------


def test_stamina_recovers_45_per_cycle(world):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]])
    w.state = w.state.replace(stamina=torch.tensor([[5000.0]]))
    w.step()
    assert w.state.stamina.item() == pytest.approx(5045.0)


@pytest.mark.parametrize(("stamina", "drops"), [(2401.0, False), (2399.0, True), (6000.0, False)])
def test_effort_and_recovery_drop_only_below_2400(world, stamina, drops):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]])
    w.state = w.state.replace(stamina=torch.tensor([[stamina]]))
    w.step()
    assert (w.state.effort.item() < 1.0) == drops
    assert (w.state.recovery.item() < 1.0) == drops
    if drops:
        assert w.state.effort.item() == pytest.approx(0.995)
        assert w.state.recovery.item() == pytest.approx(0.998)


def test_dash_limited_by_stamina_and_extra_stamina(world):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0]], body=[0.0])
    w.state = w.state.replace(stamina=torch.tensor([[0.0]]))
    w.step(w.commands(Command.DASH, power=100.0))
    # with no stamina only extra_stamina (50) of the power is available
    assert w.state.player_pos[0, 0, 0].item() == pytest.approx(50 * 0.006, rel=1e-5)


# --- collisions ----------------------------------------------------------------------------------


def test_overlapping_players_are_pushed_apart(world):
    w = world(ball=[30.0, 30.0], players=[[0.0, 0.0], [0.3, 0.0]], player_vel=[[0.1, 0], [-0.1, 0]])
    w.step()  # they end at 0.1 and 0.2, 0.1 m apart
    gap = (w.state.player_pos[0, 0] - w.state.player_pos[0, 1]).norm().item()
    assert gap == pytest.approx(0.6, abs=1e-5)
    # pushed about the midpoint, and their velocities (0.1 * decay 0.4) reversed to a tenth
    mid = w.state.player_pos[0].mean(0)
    assert mid[0].item() == pytest.approx(0.15, abs=1e-5)
    assert w.state.player_vel[0, 0, 0].item() == pytest.approx(-0.1 * 0.1 * 0.4, rel=1e-4)


def test_coincident_players_are_separated(world):
    w = world(ball=[30.0, 30.0], players=[[1.0, 1.0], [1.0, 1.0]])
    w.step()
    assert (w.state.player_pos[0, 0] - w.state.player_pos[0, 1]).norm().item() >= 0.6 - 1e-5


def test_ball_ending_inside_a_player_is_pushed_out_about_the_midpoint(world, server):
    # rcssserver (play-on): the ball at 1.0 ends 0.2 m from the player, 0.185 m inside contact;
    # both move half of that apart, and both velocities (after decay) are reversed to a tenth
    w = world(ball=[0.0, 0.0], players=[[1.2, 0.0]], ball_vel=[1.0, 0.0])
    w.step()
    contact = server.player_size + server.ball_size
    assert w.state.ball_pos[0, 0].item() == pytest.approx(1.0 - (contact - 0.2) / 2, abs=1e-5)
    assert w.state.player_pos[0, 0, 0].item() == pytest.approx(1.2 + (contact - 0.2) / 2, abs=1e-5)
    assert w.state.ball_vel[0, 0].item() == pytest.approx(-0.1 * 1.0 * 0.94, rel=1e-5)
    assert w.state.player_vel[0, 0].abs().max().item() == 0.0


def test_a_fast_ball_passes_a_player_it_does_not_end_near(world):
    # rcssserver tests overlaps at the end of the move only: a ball at 2.5 m/cycle passing 0.1 m
    # from a player ends 1.25 m beyond it and rolls on
    w = world(ball=[0.0, 0.0], players=[[1.25, 0.1]], ball_vel=[2.5, 0.0])
    w.step()
    assert w.state.ball_pos[0, 0].item() == pytest.approx(2.5, abs=1e-5)
    assert w.state.ball_vel[0, 0].item() == pytest.approx(2.5 * 0.94, rel=1e-5)
    assert w.state.player_pos[0, 0].tolist() == pytest.approx([1.25, 0.1], abs=1e-6)


@pytest.mark.parametrize("speed", [0.5, 1.5])
def test_a_ball_rolling_into_a_player_bounces_and_never_ends_inside(world, server, speed):
    w = world(ball=[0.0, 0.0], players=[[4.0, 0.05]], ball_vel=[speed, 0.0])
    contact = server.player_size + server.ball_size
    bounced = False
    for _ in range(10):
        w.step()
        gap = (w.state.ball_pos[0] - w.state.player_pos[0, 0]).norm().item()
        assert gap >= contact - 1e-5
        bounced |= w.state.ball_vel[0, 0].item() < 0  # the collision reversed it
    assert bounced


@pytest.mark.parametrize("speed", [0.3, 1.0, 2.9])
def test_ball_bounces_off_goal_post(world, server, speed):
    post_x, post_y = server.post_centres[0]
    w = world(ball=[49.0, post_y], players=FAR, ball_vel=[speed, 0.0])
    for _ in range(30):
        w.step()
        d = (w.state.ball_pos[0] - torch.tensor([post_x, post_y])).norm().item()
        assert d >= server.goal_post_radius + server.ball_size - 1e-5
    assert w.state.ball_pos[0, 0].item() < 52.5  # it came back off the post
    assert w.state.ball_vel[0, 0].item() < 0


def test_segment_entry_on_hand_made_paths():
    # from (-2, 0) moving by (4, 0) towards a circle of radius 1 at the origin: enters at t = 1/4
    hit, t = segment_entry(torch.tensor([[-2.0, 0.0]]), torch.tensor([[4.0, 0.0]]), 1.0)
    assert hit.item() and t.item() == pytest.approx(0.25)
    hit, _ = segment_entry(torch.tensor([[-2.0, 1.5]]), torch.tensor([[4.0, 0.0]]), 1.0)
    assert not hit.item()
    hit, _ = segment_entry(torch.tensor([[0.5, 0.0]]), torch.tensor([[4.0, 0.0]]), 1.0)
    assert not hit.item()  # starts inside: it does not enter


def test_ball_kicked_away_from_touching_player_is_not_stopped(world, server):
    contact = server.player_size + server.ball_size
    w = world(ball=[contact, 0.0], players=[[0.0, 0.0]], body=[0.0])
    w.step(w.commands(Command.KICK, power=50.0, angle=60.0))  # a chord away from the body
    assert w.state.ball_vel.norm().item() > 1.0


def test_pair_differences_follow_triu_order():
    pos = torch.randn(3, 5, 2)
    i, j = torch.triu_indices(5, 5, offset=1)
    assert torch.equal(pair_differences(pos), pos[:, i] - pos[:, j])


def test_players_stay_within_pitch_margin(world):
    w = world(ball=[0.0, 0.0], players=[[57.0, 0.0]], body=[0.0])
    for _ in range(10):
        w.step(w.commands(Command.DASH, power=100.0))
    assert w.state.player_pos[0, 0, 0].item() == pytest.approx(52.5 + 5.0)
