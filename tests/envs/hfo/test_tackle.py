"""rcssserver's tackle and goalie catch against known facts (player.cpp ``Player::tackle``,
``Player::goalieCatch``; serverparam.cpp defaults)."""

from __future__ import annotations

import math

import pytest
import torch

from envs.hfo.params import HFOConfig, ServerParams
from envs.hfo.physics import ObjectTable, step_physics
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Command, Commands, Status, WorldState
from envs.hfo.tackle import tackle_accel, tackle_fail_probability

SERVER = ServerParams()
FAR = [10.0, -30.0]


def state_of(ball, players, num_offense=1, body=None, ball_vel=None, batch=1):
    ball = torch.tensor([ball], dtype=torch.float32).expand(batch, 2).contiguous()
    players = torch.tensor([players], dtype=torch.float32).expand(batch, -1, 2).contiguous()
    kw = {}
    if body is not None:
        kw["body"] = torch.tensor([body], dtype=torch.float32).expand(batch, -1).contiguous()
    if ball_vel is not None:
        kw["ball_vel"] = torch.tensor([ball_vel], dtype=torch.float32).expand(batch, 2)
    return WorldState.from_positions(ball, players, num_offense, **kw)


def command(state, player, kind, angle=0.0, power=0.0):
    cmds = Commands.none(state.batch_size, state.num_players)
    cmds.kind[:, player] = int(kind)
    cmds.angle[:, player] = angle
    cmds.power[:, player] = power
    return cmds


def step(state, cmds, generator=None, noisy=False):
    table = ObjectTable.build(SERVER, state.num_players)
    return step_physics(state, cmds, SERVER, table, generator, noisy=noisy)


# --- tackle --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("ball_body", "expected"),
    [((1.0, 0.0), 1 - 0.5**6), ((0.1, 1.0), 1 - 0.05**6 - 0.8**6), ((0.0, 0.5), 0.0)],
)
def test_tackle_success_frequency_matches_the_failure_formula(ball_body, expected):
    """Noise off (HFO --deterministic), 20,000 seeded tries: within 4 standard errors."""
    n = 20_000
    tackler = [20.0, 0.0]
    ball = [tackler[0] + ball_body[0], tackler[1] + ball_body[1]]
    state = state_of(ball, [tackler, FAR], body=[0.0, 0.0], batch=n)
    after = step(state, command(state, 0, Command.TACKLE), torch.Generator().manual_seed(7))
    success = (after.ball_vel.norm(dim=-1) > 0).float().mean().item()
    se = math.sqrt(max(expected * (1 - expected), 1e-12) / n)
    assert abs(success - expected) <= 4 * se + 1e-9, (success, expected)


@pytest.mark.parametrize("ball_body", [(0.0, 0.5), (-0.5, 0.0), (-1.0, 0.8)])
def test_a_ball_behind_the_tackler_is_never_won(ball_body):
    prob = tackle_fail_probability(torch.tensor([ball_body]), SERVER)
    assert prob.item() >= 1.0  # tackle_back_dist = 0: the tackle always fails
    state = state_of([20.0 + ball_body[0], ball_body[1]], [[20.0, 0.0], FAR], body=[0.0, 0.0])
    after = step(state, command(state, 0, Command.TACKLE), torch.Generator().manual_seed(1))
    assert after.ball_vel.abs().max().item() == 0.0


@pytest.mark.parametrize(("direction", "accel"), [(0.0, 2.7), (90.0, 1.35), (-90.0, 1.35)])
def test_full_power_tackle_gives_2_7_ahead_and_1_35_at_90_degrees(direction, accel):
    # the ball dead ahead (ball angle 0), no noise: the ball moves by the acceleration
    state = state_of([20.5, 0.0], [[20.0, 0.0], FAR], body=[0.0, 0.0])
    after = step(state, command(state, 0, Command.TACKLE, angle=direction))
    moved = after.ball_pos[0] - state.ball_pos[0]
    rad = math.radians(direction)
    assert moved.tolist() == pytest.approx([accel * math.cos(rad), accel * math.sin(rad)], abs=1e-5)


def test_tackle_power_falls_with_the_balls_angle():
    # rcssserver: eff_power *= 1 - 0.5 |ball angle| / 180; a ball at 90 deg: 0.75 x 2.7
    got = tackle_accel(torch.tensor([0.0]), torch.tensor([90.0]), SERVER).item()
    assert got == pytest.approx(2.025)
    assert tackle_accel(torch.tensor([180.0]), torch.tensor([0.0]), SERVER).item() == 0.0


@pytest.mark.parametrize("wins", [True, False])
def test_a_dash_in_the_cycles_after_a_tackle_does_nothing(wins):
    # the tackle's own cycle and the 9 after it (tackle_cycles = 10) ignore commands, won or lost
    ball = [20.5, 0.0] if wins else [19.5, 0.0]
    state = state_of(ball, [[20.0, 0.0], FAR], body=[0.0, 0.0])
    state = step(state, command(state, 0, Command.TACKLE))
    assert (state.ball_vel.norm().item() > 0) == wins
    start = state.player_pos[0, 0].clone()
    for cycle in range(1, 10):
        kind = Command.DASH if cycle % 2 else Command.TURN
        state = step(state, command(state, 0, kind, angle=90.0 * (kind == Command.TURN), power=100))
        assert torch.equal(state.player_pos[0, 0], start), cycle
        assert state.body[0, 0].item() == 0.0 and state.player_vel.abs().max().item() == 0.0
    assert int(state.tackle_freeze[0, 0]) == 0
    state = step(state, command(state, 0, Command.DASH, power=100.0))  # the 10th cycle after
    assert state.player_pos[0, 0, 0].item() == pytest.approx(start[0].item() + 0.6, abs=1e-5)


def test_fouls_are_not_called_a_tackle_takes_the_ball_from_an_attacker():
    # an attacker has the ball in reach; a defender wins it by a tackle: play goes on
    config = HFOConfig(num_offense=1, num_defense=2, deterministic=True)
    sim = HFOSimulator(config, 1)
    sim.state = state_of([30.0, 0.0], [[29.4, 0.0], [52.5, 0.0], [31.0, 0.0]], body=[0, 0, 180])
    cmds = command(sim.state, 2, Command.TACKLE, angle=90.0)  # knock it sideways
    after = sim.step(cmds)
    assert after.ball_vel.norm().item() > 1.0
    assert Status(int(after.status[0])) == Status.IN_GAME


# --- catch ---------------------------------------------------------------------------------

GOALIE = [50.0, 0.0]


def catch_state(ball, ball_vel=None, body=0.0):
    return state_of(ball, [FAR, GOALIE], body=[0.0, body], ball_vel=ball_vel)


@pytest.mark.parametrize(
    ("ball", "caught"),
    [([51.15, 0.0], True), ([51.15, 0.45], True), ([51.25, 0.0], False), ([49.5, 0.0], False)],
)
def test_catch_area_is_the_1_2_by_1_0_rectangle_ahead(ball, caught):
    state = catch_state(ball)
    after = step(state, command(state, 1, Command.CATCH))
    moved = not torch.equal(after.player_pos[0, 1], state.player_pos[0, 1])
    assert moved == caught
    gap = (after.ball_pos[0] - after.player_pos[0, 1]).norm().item()
    if caught:  # rcssserver: the goalie moves to player_size + ball_size from the ball, stops
        assert gap == pytest.approx(0.385, abs=1e-5)
        assert after.player_vel[0, 1].abs().max().item() == 0.0
        assert after.ball_vel.abs().max().item() == 0.0  # the ball was at rest and stays so


def test_catch_direction_turns_the_rectangle():
    state = catch_state([50.0, 1.0])  # straight to the goalie's left
    assert torch.equal(step(state, command(state, 1, Command.CATCH)).player_pos, state.player_pos)
    after = step(state, command(state, 1, Command.CATCH, angle=90.0))
    assert after.player_pos[0, 1].tolist() == pytest.approx([50.0, 0.615], abs=1e-5)
    assert after.body[0, 1].item() == pytest.approx(90.0)


def test_a_second_catch_within_5_cycles_fails():
    # every attempt, here a miss, starts catch_ban_cycle = 5: the next 4 cycles' catches fail
    state = catch_state([51.25, 0.0])
    state = step(state, command(state, 1, Command.CATCH))
    state = state.replace(pos=catch_state([51.15, 0.0]).pos)
    for cycle in range(1, 5):
        state = step(state, command(state, 1, Command.CATCH))
        assert state.player_pos[0, 1].tolist() == GOALIE, cycle
    state = step(state, command(state, 1, Command.CATCH))  # 5 cycles after
    assert state.player_pos[0, 1, 0].item() == pytest.approx(51.15 - 0.385, abs=1e-5)


def test_only_the_goalie_catches():
    state = state_of([31.0, 0.0], [[30.0, 0.0], GOALIE, [40.0, 0.0]], num_offense=1, body=[0] * 3)
    for player in (0, 2):
        cmds = command(state, player, Command.CATCH)
        assert torch.equal(step(state, cmds).player_pos, state.player_pos)


@pytest.mark.parametrize("ball_vel", [(0.0, 0.0), (-0.5, 0.05)])
def test_a_catch_ends_the_episode_captured_by_defense(ball_vel):
    config = HFOConfig(num_offense=1, num_defense=1, deterministic=True)
    sim = HFOSimulator(config, 1)
    start = catch_state([51.15, 0.3], ball_vel=ball_vel)
    sim.state = start
    if ball_vel == (0.0, 0.0):
        idle = sim.step(Commands.none(1, 2))  # out of reach (1.19 m): the game goes on
        assert Status(int(idle.status[0])) == Status.IN_GAME
    sim.state = start
    after = sim.step(command(start, 1, Command.CATCH))
    assert Status(int(after.status[0])) == Status.CAPTURED_BY_DEFENSE
    assert int(after.cycle[0]) == 1


def test_hfo_mode_does_not_hold_a_caught_ball():
    # CatchRef::ballCaught returns at once in hfo_mode: the goalie moves next to the ball, but a
    # fast ball keeps its velocity and ends this cycle out of the goalie's reach
    config = HFOConfig(num_offense=1, num_defense=1, deterministic=True)
    sim = HFOSimulator(config, 1)
    sim.state = catch_state([51.15, 0.3], ball_vel=(-2.5, 0.0))
    after = sim.step(command(sim.state, 1, Command.CATCH))
    assert after.ball_vel[0, 0].item() == pytest.approx(-2.5 * 0.94)
    assert Status(int(after.status[0])) == Status.IN_GAME


def _random_rollout(seed: int, cycles: int = 200, batch: int = 128) -> WorldState:
    config = HFOConfig.preset("full")
    sim = HFOSimulator(config, batch, seed=seed, autoreset=True)
    gen = torch.Generator().manual_seed(seed + 1)
    sp = config.server
    for _ in range(cycles):
        cmds = Commands.random(batch, config.num_players, gen, num_kinds=6)  # tackles, catches
        state = sim.step(cmds)
        assert state.isfinite().all()
        assert (state.pos[:, 1:, 0].abs() <= sp.pitch_length / 2 + sp.pitch_margin).all()
        assert (state.tackle_freeze >= 0).all() and (state.tackle_freeze < sp.tackle_cycles).all()
        assert (state.catch_ban >= 0).all() and (state.catch_ban < sp.catch_ban_cycle).all()
    return sim.state


def test_random_tackles_and_catches_stay_finite_and_repeat_bit_for_bit():
    a, b = _random_rollout(3), _random_rollout(3)
    assert torch.equal(a.pos, b.pos) and torch.equal(a.tackle_freeze, b.tackle_freeze)
    assert not torch.equal(a.pos, _random_rollout(4).pos)
