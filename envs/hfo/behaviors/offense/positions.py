"""Off the ball: where each attacker goes when it neither has nor chases the ball.

Attackers spread over lanes by their index (alternating sides of the ball, further out by
rank): ``forward`` m ahead of the ball, ``support`` m to its side, pulled towards the wings by
``width``; or, with a ``formation_table``, at their role's home position in that table
(:mod:`~envs.hfo.behaviors.offense.formations`); then beyond the last field defender with
``run_behind``, and towards fixed formation slots by ``formation``; the result is kept inside
the half field.
"""

from __future__ import annotations

import torch

from envs.hfo.behaviors.offense.formations import home_positions
from envs.hfo.behaviors.offense.style import per_player, style_param
from envs.hfo.params import ServerParams
from envs.hfo.state import WorldState

__all__ = ["PARK_SPOT", "positions"]

FORMATION_X = (36.0, 42.0, 30.0, 44.0)  # m, the formation slots' x by lane (repeating)
FORMATION_Y = (10.0, 14.0, 4.0, 20.0)  # m off the centre line, on the lane's side
WING_Y = 0.85  # fraction of the half width where the wings are
RUN_BEHIND_GAP = 1.5  # m beyond the last field defender a run behind ends
RUN_BEHIND_MAX_X = 48.0  # m, no run behind goes further
MIN_X = 1.0  # m, positions stay this far inside the midline
GOAL_LINE_GAP = 3.0  # m, ... this far from the goal line
TOUCHLINE_GAP = 1.0  # m, ... and this far from the touchlines
PARK_SPOT = (2.0, -32.0)  # m, a far corner, where the ``parked_player`` knob sends its player


def positions(
    state: WorldState, params: torch.Tensor, server: ServerParams, first_role: int = 0
) -> torch.Tensor:
    """``[B, n_off, 2]`` where each attacker goes off the ball, by its own style (``params``
    ``[B, n_off, S]``, a row per player, or ``[B, S]``, one per team); offense player ``i``
    plays role ``first_role + i`` (its lane and its home in a formation table)."""
    n_off = state.num_offense
    params = per_player(params, n_off)
    ball = state.ball_pos  # [B, 2]
    dev = ball.device
    half_wid = server.pitch_width / 2
    lane = torch.arange(n_off, device=dev)  # attackers spread over lanes by role
    role = lane + first_role
    side = torch.where(role % 2 == 0, 1.0, -1.0)[None] * torch.where(ball[:, 1:2] > 0, -1.0, 1.0)
    rank = (1 + role // 2).float()[None]  # [1, n_off]

    x = ball[:, :1] + style_param(params, "forward")  # [B, n_off]
    near_y = ball[:, 1:2] + side * style_param(params, "support") * rank
    wide_y = side * WING_Y * half_wid
    w = style_param(params, "width")
    y = (1 - w) * near_y + w * wide_y
    table = style_param(params, "formation_table")  # [B, n_off]
    tabled = table >= 0
    if bool(tabled.any()):
        home = home_positions(table.long(), ball, n_off, first_role)  # [B, n_off, 2]
        x = torch.where(tabled, home[..., 0], x)
        y = torch.where(tabled, home[..., 1], y)
    if state.num_defense > 1:
        last_defender = state.player_pos[:, n_off + 1 :, 0].amax(dim=1, keepdim=True)
        behind = torch.minimum(
            last_defender + RUN_BEHIND_GAP, torch.full_like(last_defender, RUN_BEHIND_MAX_X)
        )
        runs = style_param(params, "run_behind") > 0.5
        x = torch.where(runs, torch.maximum(x, behind), x)
    slot_x = torch.tensor(FORMATION_X, device=dev).repeat(3)[role][None]
    slot_y = side * torch.tensor(FORMATION_Y, device=dev).repeat(3)[role][None]
    f = style_param(params, "formation")
    x = (1 - f) * x + f * slot_x
    y = (1 - f) * y + f * slot_y
    # the overflow_ahead knob: what lies beyond a touchline goes ahead instead
    over = (y.abs() - (half_wid - TOUCHLINE_GAP)).clamp_min(0.0)
    x = torch.where(style_param(params, "overflow_ahead") > 0.5, x + over, x)
    x = x.clamp(MIN_X, server.goal_line_x - GOAL_LINE_GAP)
    y = y.clamp(-half_wid + TOUCHLINE_GAP, half_wid - TOUCHLINE_GAP)
    spots = torch.stack((x, y), dim=-1)
    parked = lane[None] == style_param(params, "parked_player")  # [B, n_off]
    return torch.where(parked[..., None], torch.tensor(PARK_SPOT, device=dev), spots)
