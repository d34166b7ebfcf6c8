"""The HFO referee: start positions and end statuses, batched over episodes.

End statuses are checked every cycle in HFO's order (``HFORef::analyse``):

1. ``GOAL`` -- the ball crossed x = 52.585 (goal line + ball radius) with |y| <= 7.07 (half goal
   width + post radius) at the crossing point, found by interpolating its last move;
2. ``OUT_OF_BOUNDS`` -- the ball is wholly past a line of the half field (x < -0.085,
   x > 52.585 outside the goal, |y| > 34.085);
3. ``CAPTURED_BY_DEFENSE`` -- the goalie is within the kickable distance (1.085 m) of the ball
   (at once: it catches), or field defenders had it within reach on ``defender_capture_cycles``
   cycles since an offense player last did (a contested ball, with an offense player in reach
   too, counts for the offense);
4. ``OUT_OF_TIME`` -- no player within reach for ``untouched_time`` cycles, or ``time_limit``
   cycles elapsed.

A cycle that satisfies several takes the first: a ball crossing the goal line between the posts is
a GOAL even if a defender reached it in the same cycle (HFO decides so, the paper is silent).
"""

from __future__ import annotations

import torch

from envs.hfo.params import START_RULES, HFOConfig
from envs.hfo.physics import vec_norm2
from envs.hfo.state import Side, Status, WorldState

__all__ = ["judge", "sample_start"]


def sample_start(
    config: HFOConfig, batch_size: int, generator: torch.Generator, device="cpu"
) -> WorldState:
    """B fresh episodes under the config's start rules (the paper's by default).

    Ball: x ~ U[min, max] * 52.5 (the paper: [0, 13.125]), |y| <= 0.8 * 34. Offense: on distinct
    random vertices of a square of edge 0.2 * 105 m centred on the ball (vertices reused beyond
    four players), each shifted by U[0, 0.1 * 105] on each axis, clamped to the half field.
    Goalie: at the goal centre (52.5, 0). Other defenders: x ~ U[0.5, 1] * 52.5 (the paper),
    |y| <= 0.8 * 34. Bodies face uniformly random directions; every object is at rest.
    """
    sp = config.server
    rules = START_RULES[config.start_rules]
    half_len, half_wid = sp.pitch_length / 2, sp.pitch_width / 2
    y_span = config.ball_y_frac * half_wid
    n_off, n_def = config.num_offense, config.num_defense

    def uniform(shape, low, high):
        return low + (high - low) * torch.rand(shape, generator=generator, device=device)

    ball = torch.stack(
        (
            uniform(
                (batch_size,),
                rules["ball_x_min_frac"] * half_len,
                rules["ball_x_max_frac"] * half_len,
            ),
            uniform((batch_size,), -y_span, y_span),
        ),
        dim=-1,
    )  # [B, 2]

    # offense: a random permutation of the square's 4 vertices per episode
    half_edge = 0.5 * config.offense_square_frac * sp.pitch_length
    corners = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], device=device)
    order = torch.rand(batch_size, 4, generator=generator, device=device).argsort(dim=1)  # [B, 4]
    slot = order[:, torch.arange(n_off, device=device) % 4]  # [B, n_off]
    shift = uniform((batch_size, n_off, 2), 0.0, config.offense_shift_frac * sp.pitch_length)
    offense = ball[:, None, :] + corners[slot] * half_edge + shift
    offense = torch.stack(
        (offense[..., 0].clamp(0.0, half_len), offense[..., 1].clamp(-half_wid, half_wid)), dim=-1
    )

    players = [offense]
    if n_def > 0:
        goalie = torch.tensor([[half_len, 0.0]], device=device).expand(batch_size, 1, 2)
        players.append(goalie)
    if n_def > 1:
        field = torch.stack(
            (
                uniform(
                    (batch_size, n_def - 1),
                    rules["defense_x_min_frac"] * half_len,
                    rules["defense_x_max_frac"] * half_len,
                ),
                uniform((batch_size, n_def - 1), -y_span, y_span),
            ),
            dim=-1,
        )
        players.append(field)
    player_pos = torch.cat(players, dim=1)  # [B, P, 2]
    body = uniform((batch_size, config.num_players), -180.0, 180.0)
    return WorldState.from_positions(ball, player_pos, n_off, body=body, server=sp)


def judge(prev_ball: torch.Tensor, state: WorldState, config: HFOConfig) -> WorldState:
    """Advance the counters by one cycle and set the status of episodes still in game.

    Args:
        prev_ball: ``[B, 2]`` the ball's position before this cycle's movement.
        state: the state after this cycle's physics.

    Returns:
        ``state`` with ``cycle``, ``untouched``, ``defense_hold`` and ``status`` updated.
        Episodes that had already ended keep their status.
    """
    sp = config.server
    ball = state.ball_pos  # [B, 2]
    goal_x = sp.goal_line_x + sp.ball_size

    # 1. goal: interpolate the crossing point of x = goal_x along the last move
    dx = ball[:, 0] - prev_ball[:, 0]
    crossed = (ball[:, 0] > goal_x) & (prev_ball[:, 0] <= goal_x)
    t = (goal_x - prev_ball[:, 0]) / torch.where(crossed, dx, 1.0)
    y_cross = prev_ball[:, 1] + t * (ball[:, 1] - prev_ball[:, 1])
    goal = crossed & (y_cross.abs() <= sp.goal_half_width + sp.goal_post_radius)

    # 2. out of bounds: wholly past a line of the half field
    out = (
        (ball[:, 0] < -sp.ball_size)
        | (ball[:, 0] > goal_x)
        | (ball[:, 1].abs() > sp.pitch_width / 2 + sp.ball_size)
    )

    # 3. captured
    near = vec_norm2(state.player_pos - ball[:, None, :]) <= sp.kickable_area**2  # [B, P]
    offense_near = (near & (state.side == Side.OFFENSE)).any(dim=1)
    n_off = state.num_offense
    if state.num_defense > 0:
        goalie_near = near[:, n_off]
        field_near = near[:, n_off + 1 :].any(dim=1)
    else:
        goalie_near = field_near = torch.zeros_like(offense_near)
    # a ball both sides have in reach counts for the defense (HFO scans the offense first and
    # stops at the first defender in reach)
    defense_hold = torch.where(
        field_near, state.defense_hold + 1, torch.where(offense_near, 0, state.defense_hold)
    )
    captured = goalie_near | (defense_hold >= config.defender_capture_cycles)

    # 4. out of time
    untouched = torch.where(near.any(dim=1), 0, state.untouched + 1)
    cycle = state.cycle + 1
    timeout = (untouched >= config.untouched_time) | (cycle >= config.time_limit)

    status = torch.full_like(state.status, int(Status.IN_GAME))
    status = torch.where(timeout, int(Status.OUT_OF_TIME), status)
    status = torch.where(captured, int(Status.CAPTURED_BY_DEFENSE), status)
    status = torch.where(out, int(Status.OUT_OF_BOUNDS), status)
    status = torch.where(goal, int(Status.GOAL), status)
    status = torch.where(state.status == Status.IN_GAME, status, state.status)
    return state.replace(
        cycle=cycle.int(), untouched=untouched.int(), defense_hold=defense_hold.int(), status=status
    )
