"""rcssserver's tackle and goalie catch, as pure batched functions (used by
:func:`envs.hfo.physics.step_physics`).

Both act at the moment the command is parsed, on the positions at the start of the cycle and the
body direction the player had then (rcssserver ``angleBodyCommitted``):

* **Tackle** (player.cpp ``Player::tackle``, protocol >= 12, the model agent2d uses): with the
  ball at ``(x, y)`` in the tackler's body frame, the failure probability is
  ``(x / tackle_dist)^6 + (|y| / tackle_width)^6`` ahead of the body and certain failure behind
  it (``tackle_back_dist`` 0). A successful tackle in direction ``a`` (deg, relative to the
  body) accelerates the ball by ``(max_back_tackle_power + (max_tackle_power -
  max_back_tackle_power) (1 - |a| / 180)) x tackle_power_rate x (1 - 0.5 |ball angle| / 180)``
  in the direction ``body + a``, plus noise of length ``U[0, kick_rand x tackle_rand_factor x
  (pos_rate + speed_rate)]``. The command takes no power (the direction sets it). Every
  attempt, failed or not, freezes the tackler for ``tackle_cycles`` cycles: its own and the 9
  after it, whose commands are ignored (``M_tackle_cycles`` / ``resetCommandFlags``). HFO calls
  no fouls, so the foul variant (exponent 10) is not modelled.
* **Catch** (player.cpp ``Player::goalieCatch``): only the goalie, only when no catch ban runs.
  Every attempt starts the ban: the next ``catch_ban_cycle - 1`` cycles' catches fail
  (``M_goalie_catch_ban``, decremented in ``updateCapacity``). The ball must lie in the
  ``catchable_area_l x catchable_area_w`` rectangle ahead of the goalie along ``body + dir``
  (``0 <= x <= 1.2``, ``|y| <= 0.5``); then, with ``catch_probability`` (1 for the default
  type), the goalie moves to ``player_size + ball_size`` (0.385 m) from the ball, faces it and
  stops. A probabilistic failure punches the ball: its velocity's component along the catch
  direction is reversed.

  In HFO mode the server does not hold a caught ball (referee.cpp ``CatchRef::ballCaught``
  returns at once when ``hfo_mode``; no free-kick play mode starts): the ball keeps its
  velocity, and the episode ends because the goalie, now 0.385 m from it, is within the
  kickable distance when ``HFORef::analyse`` looks (:mod:`envs.hfo.referee`). The penalty-area
  rule (``CatchRef`` calls a catch fault outside the area) is skipped in HFO mode too; the
  scripted goalie catches only inside its area, as agent2d's does.

Random draws: ``u`` arguments are uniform [0, 1) draws; the caller passes 0.5 (the median) when it
has no generator, which makes a tackle succeed exactly when it is more likely than not to.
"""

from __future__ import annotations

import math

import torch

from envs.hfo.params import ServerParams
from envs.hfo.state import Command, WorldState

__all__ = [
    "apply_catches",
    "apply_tackles",
    "catch_in_area",
    "goalie_catch",
    "tackle_accel",
    "tackle_fail_probability",
    "tackle_noise_max",
    "to_frame",
]

DEG = math.pi / 180.0


def to_frame(rel: torch.Tensor, angle_deg: torch.Tensor) -> torch.Tensor:
    """``[..., 2]`` vectors rotated by ``-angle_deg`` (``[...]``): into a frame whose x axis
    points along ``angle_deg`` (rcssserver ``PVector::rotate(-angle)``)."""
    rad = angle_deg * DEG
    c, s = torch.cos(rad), torch.sin(rad)
    x, y = rel[..., 0], rel[..., 1]
    return torch.stack((c * x + s * y, -s * x + c * y), dim=-1)


def tackle_fail_probability(ball_body: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """``[..., 2]`` ball positions in the tackler's body frame -> ``[...]`` failure probability
    (>= 1: the tackle cannot succeed). Behind the body (``x <= 0``) the reach is
    ``tackle_back_dist``; a reach of 0 always fails."""
    x, y = ball_body[..., 0], ball_body[..., 1]
    ahead = x > 0.0
    reach = torch.where(ahead, server.tackle_dist, server.tackle_back_dist)
    u, v = x.abs() / reach.clamp_min(1e-5), y.abs() / server.tackle_width
    if server.tackle_exponent == 6.0:  # the default: products are much faster than pow
        u, v = u * u, v * v
        prob = u * u * u + v * v * v
    else:
        prob = u**server.tackle_exponent + v**server.tackle_exponent
    return torch.where(reach.abs() <= 1e-5, math.inf, prob)


def tackle_accel(
    direction: torch.Tensor, ball_angle: torch.Tensor, server: ServerParams
) -> torch.Tensor:
    """Length (m/cycle^2) of the ball acceleration of a successful tackle (protocol >= 12).

    Args:
        direction: ``[...]`` deg, the tackle direction relative to the body, in [-180, 180].
        ball_angle: ``[...]`` deg, the ball's direction in the body frame.
    """
    back, front = server.max_back_tackle_power, server.max_tackle_power
    power = back + (front - back) * (1.0 - direction.abs() / 180.0)
    return power * server.tackle_power_rate * (1.0 - 0.5 * ball_angle.abs() / 180.0)


def tackle_noise_max(
    fail_prob: torch.Tensor, ball_speed: torch.Tensor, server: ServerParams
) -> torch.Tensor:
    """Bound of the tackle noise vector's length: ``kick_rand x tackle_rand_factor x
    (pos_rate + speed_rate)``, ``pos_rate = 0.5 + 0.5 (1 - fail_prob)``, ``speed_rate = 0.5 +
    0.5 |v_ball| / (ball_speed_max x ball_decay)`` (the protocol >= 12 power rate is 1)."""
    pos_rate = 0.5 + 0.5 * (1.0 - fail_prob)
    speed_rate = 0.5 + 0.5 * ball_speed / (server.ball_speed_max * server.ball_decay)
    return server.kick_rand * server.tackle_rand_factor * (pos_rate + speed_rate)


def catch_in_area(ball_catch: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """``[..., 2]`` ball positions in the catch frame (x along the catch direction) -> ``[...]``
    bool: inside the catchable rectangle ``0 <= x <= catchable_area_l``, ``|y| <=
    catchable_area_w / 2`` (rcssserver ``RArea`` centred at ``(l / 2, 0)``)."""
    x, y = ball_catch[..., 0], ball_catch[..., 1]
    return (x >= 0.0) & (x <= server.catchable_area_l) & (y.abs() <= server.catchable_area_w / 2)


def _polar(length: torch.Tensor, angle_deg: torch.Tensor) -> torch.Tensor:
    rad = angle_deg * DEG
    return torch.stack((torch.cos(rad), torch.sin(rad)), dim=-1) * length.unsqueeze(-1)


def _draw(count: int, like: torch.Tensor, generator: torch.Generator | None, rows: int = 1):
    """``[rows, count]`` uniform draws, or 0.5 everywhere without a generator."""
    if generator is None:
        return torch.full((rows, count), 0.5, device=like.device, dtype=like.dtype)
    return torch.rand(rows, count, generator=generator, device=like.device, dtype=like.dtype)


def apply_tackles(
    to_ball: torch.Tensor,
    body: torch.Tensor,
    tackling: torch.Tensor,
    direction: torch.Tensor,
    ball_vel: torch.Tensor,
    server: ServerParams,
    generator: torch.Generator | None,
    noisy: bool,
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The ball accelerations of this cycle's successful tackles.

    Args:
        to_ball: ``[B, P, 2]`` from each player to the ball, at the start of the cycle.
        body: ``[B, P]`` deg, the bodies at the start of the cycle.
        tackling: ``[B, P]`` bool, the players whose TACKLE command is carried out.
        direction: ``[B, P]`` deg, the commands' directions relative to the body.
        ball_vel: ``[B, 2]``.
        noisy: add the tackle noise (off under HFO's --deterministic: kick_rand 0).

    Returns:
        ``(episode [H], accel [H, 2])`` of the successful tackles, or None when nobody tackles.
        The success draws use ``generator`` (noise or not, as rcssserver's tackle draws do).
    """
    idx = tackling.nonzero()  # [H, 2] (episode, player)
    if idx.shape[0] == 0:
        return None
    b, p = idx[:, 0], idx[:, 1]
    ball_body = to_frame(to_ball[b, p], body[b, p])  # [H, 2]
    fail = tackle_fail_probability(ball_body, server)  # [H]
    u = _draw(idx.shape[0], ball_body, generator, rows=3 if noisy else 1)
    ok = (fail < 1.0) & (u[0] < 1.0 - fail)  # bernoulli(1 - fail)
    ball_angle = torch.atan2(ball_body[:, 1], ball_body[:, 0]) / DEG
    dirs = direction[b, p].clamp(server.min_moment, server.max_moment)
    accel = _polar(tackle_accel(dirs, ball_angle, server), body[b, p] + dirs)  # [H, 2]
    if noisy:
        speed = torch.hypot(ball_vel[b, 0], ball_vel[b, 1])
        bound = tackle_noise_max(fail.clamp(max=1.0), speed, server)
        accel = accel + _polar(u[1] * bound, u[2] * 360.0)
    return b, accel * ok.unsqueeze(-1)


def apply_catches(
    pos: torch.Tensor,
    vel: torch.Tensor,
    body: torch.Tensor,
    catching: torch.Tensor,
    direction: torch.Tensor,
    server: ServerParams,
    generator: torch.Generator | None,
):
    """Carry out the goalies' catch attempts (``catching``: ``[B]`` bool, the goalie's CATCH
    command is carried out and no ban runs) for goalie column ``g`` of the players.

    Args:
        pos, vel: ``[B, 2]`` the goalie's; body ``[B]`` deg; direction ``[B]`` deg.

    Returns:
        ``(idx [H], caught [H] bool, goalie_pos [H, 2], goalie_body [H], punch [H, 2])`` for
        the episodes ``idx`` that attempted; ``punch`` is the ball acceleration of a
        probabilistic failure (0 otherwise); or None when no goalie attempts a catch.
    """
    idx = catching.nonzero().squeeze(1)  # [H]
    if idx.shape[0] == 0:
        return None
    ball_pos, ball_vel, goalie = pos[idx, 0], vel[idx, 0], pos[idx, 1]  # [H, 2] each
    angle = body[idx] + direction[idx].clamp(server.min_moment, server.max_moment)  # [H] deg
    rel = ball_pos - goalie
    in_area = catch_in_area(to_frame(rel, angle), server)
    if server.catch_probability >= 1.0:
        caught = in_area
    else:
        u = _draw(idx.shape[0], rel, generator)[0]
        caught = in_area & (u < server.catch_probability)
    dist = torch.hypot(rel[:, 0], rel[:, 1]).clamp_min(1e-9)
    unit = rel / dist.unsqueeze(-1)
    gap = server.player_size + server.ball_size  # 0.385 m: edge to edge
    goalie_pos = goalie + unit * (dist - gap).unsqueeze(-1)
    goalie_body = torch.atan2(rel[:, 1], rel[:, 0]) / DEG
    # a probabilistic failure reverses the ball velocity's component along the catch axis
    axis = _polar(torch.ones_like(angle), angle)  # [H, 2]
    along = (ball_vel * axis).sum(-1, keepdim=True)
    punch = (-2.0 * along * axis) * (in_area & ~caught).unsqueeze(-1)
    return idx, caught, goalie_pos, goalie_body, punch


def goalie_catch(
    state: WorldState,
    kind: torch.Tensor,
    angle: torch.Tensor,
    body: torch.Tensor,
    player_accel: torch.Tensor,
    ball_accel: torch.Tensor,
    server: ServerParams,
    generator: torch.Generator | None,
):
    """This cycle's catches by the goalie (the first defender, player column ``num_offense``).

    Args:
        kind, angle: ``[B, P]`` the commands carried out (frozen players' are NONE).
        body: ``[B, P]`` the bodies after this cycle's turns; player_accel ``[B, P, 2]``;
            ball_accel ``[B, 1, 2]``.

    Returns:
        ``pos, vel`` (``[B, N, 2]``), ``body``, ``player_accel``, ``ball_accel`` and the catch
        bans ``[B, P]`` at the end of the cycle (a ban counts down once per cycle).
    """
    pos, vel, catch_ban = state.pos, state.vel, state.catch_ban
    g = state.num_offense
    if state.num_defense > 0:
        attempt = (kind[:, g] == Command.CATCH) & (catch_ban[:, g] == 0)  # [B]
        rows = attempt.nonzero().squeeze(1)  # [H]: few goalies try a catch in a cycle
        if rows.shape[0] > 0:
            cols = torch.tensor([0, 1 + g], device=pos.device)
            idx, caught, goalie_pos, goalie_body, punch = apply_catches(
                pos[rows][:, cols],
                vel[rows][:, cols],
                state.body[rows, g],
                torch.ones_like(rows, dtype=torch.bool),
                angle[rows, g],
                server,
                generator,
            )
            idx = rows[idx]
            pos, vel, body, catch_ban = pos.clone(), vel.clone(), body.clone(), catch_ban.clone()
            player_accel = player_accel.clone()
            ok = caught.unsqueeze(-1)
            pos[idx, 1 + g] = torch.where(ok, goalie_pos, pos[idx, 1 + g])
            vel[idx, 1 + g] = torch.where(ok, 0.0, vel[idx, 1 + g])
            body[idx, g] = torch.where(caught, goalie_body, body[idx, g])
            player_accel[idx, g] = torch.where(ok, 0.0, player_accel[idx, g])
            catch_ban[idx, g] = server.catch_ban_cycle
            ball_accel = ball_accel.index_add(0, idx, punch[:, None, :])
    # rcssserver ``updateCapacity`` counts the ban down at the end of every cycle
    return pos, vel, body, player_accel, ball_accel, (catch_ban - 1).clamp_min(0)
