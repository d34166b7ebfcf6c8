"""Low-level skills every player uses, batched over episodes and players.

* :func:`go_to` / :func:`turn_to` -- turn then dash towards a point, within a tolerance;
* :func:`kick_to` -- kick the ball towards a target at a chosen speed with the core's kick model;
  when one kick cannot give the ball that velocity, collect it first (a kick that stops it at the
  best spot in front of the body), then kick: up to three kicks in all;
* :func:`intercept` -- for every player, the first cycle and point at which it can reach the ball
  along the ball's decaying path;
* :func:`reach_cycles` -- a player's time to get within kicking reach of a point;
* :func:`kick_margins` -- for candidate kicks (shots, passes, dribbles), how many cycles before
  the ball the quickest opponent could reach its path (negative: the kick is safe by that much);
* :func:`goal_mouth_targets` / :func:`safest_shot` -- shot targets across the goal mouth, and
  which of them to take.

Skills return :class:`Action` triples ``(kind, power, angle)`` of ``[B, P]`` tensors that can be
mixed per player with :meth:`Action.select` and turned into :class:`~envs.hfo.state.Commands`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from envs.hfo.geometry import cycles_to_travel, direction_deg, path_fractions, wrap_deg
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.state import Command, Commands, WorldState

__all__ = [
    "Action",
    "AgentPlan",
    "Intercept",
    "Plan",
    "go_to",
    "goal_mouth_targets",
    "intercept",
    "kick_margins",
    "kick_speed_for_arrival",
    "kick_to",
    "reach_cycles",
    "safest_shot",
    "turn_to",
]

TURN_TOLERANCE = 12.0  # deg: a go-to dashes when the target lies within this angle of the body
SIDE_DASH_ANGLE = 50.0  # deg: a running player dashes sideways towards targets this far off
SIDE_DASH_SPEED = 0.4  # m/cycle: ... when it runs at least this fast
REACTION_CYCLES = 1.0  # cycles a player loses to turn and accelerate before it runs at top speed
RUN_SPEED = 1.0  # m/cycle, a player's top running speed (0.6 / (1 - 0.4))
FRONT_SPOT = 0.7  # m, centre distance at which a collecting kick leaves the ball
COLLECT_TURN = 60.0  # deg, the furthest a collecting kick moves the ball round the kicker
SAFE_ENOUGH = 5.0  # cycles: a kick this far ahead of every opponent is not made safer by more


@dataclass(frozen=True)
class Action:
    """A command per player: ``kind`` (a :class:`Command`), ``power``, ``angle``; ``[...]`` each."""

    kind: torch.Tensor
    power: torch.Tensor
    angle: torch.Tensor

    def select(self, mask: torch.Tensor, other: Action) -> Action:
        """``other`` where ``mask`` is set, ``self`` elsewhere."""
        return Action(
            torch.where(mask, other.kind, self.kind),
            torch.where(mask, other.power, self.power),
            torch.where(mask, other.angle, self.angle),
        )

    def put(self, index: tuple[torch.Tensor, ...], other: Action) -> Action:
        """A copy with the entries at ``index`` (an advanced index) taken from ``other``."""
        kind, power, angle = self.kind.clone(), self.power.clone(), self.angle.clone()
        kind[index], power[index], angle[index] = other.kind, other.power, other.angle
        return Action(kind, power, angle)

    def commands(self) -> Commands:
        return Commands(kind=self.kind, power=self.power, angle=self.angle)

    @classmethod
    def none(cls, shape, device="cpu") -> Action:
        zeros = torch.zeros(shape, device=device)
        return cls(torch.zeros(shape, dtype=torch.long, device=device), zeros, zeros)


@dataclass(frozen=True)
class Plan:
    """What a group of players does this cycle: each goes to a point (:func:`go_to`), except the
    entries ``kick_index`` of ``[B, P]``, which carry out ``kick`` instead (a kick, or a tackle
    or catch for the defense). Plans of several groups are
    joined with :meth:`cat` and turned into actions with one :meth:`act` call."""

    target: torch.Tensor  # [B, P, 2] m
    tolerance: torch.Tensor  # [B, P] m
    power: torch.Tensor  # [B, P] strongest dash
    kick_index: tuple[torch.Tensor, torch.Tensor] | None = None  # (episode [H], player [H])
    kick: Action | None = None  # [H]

    @staticmethod
    def cat(first: Plan, second: Plan) -> Plan:
        """``second``'s players after ``first``'s; the overriding commands of both (``second``'s
        players renumbered after ``first``'s)."""
        kick_index, kick = first.kick_index, first.kick
        if second.kick_index is not None:
            b, p = second.kick_index
            p = p + first.target.shape[1]
            if kick_index is None:
                kick_index, kick = (b, p), second.kick
            else:
                kick_index = (torch.cat((kick_index[0], b)), torch.cat((kick_index[1], p)))
                kick = Action(
                    torch.cat((kick.kind, second.kick.kind)),
                    torch.cat((kick.power, second.kick.power)),
                    torch.cat((kick.angle, second.kick.angle)),
                )
        return Plan(
            torch.cat((first.target, second.target), dim=1),
            torch.cat((first.tolerance, second.tolerance), dim=1),
            torch.cat((first.power, second.power), dim=1),
            kick_index,
            kick,
        )

    def act(self, pos, vel, body, server: ServerParams) -> Action:
        action = go_to(pos, vel, body, self.target, server, self.tolerance, self.power)
        if self.kick_index is not None:
            action = action.put(self.kick_index, self.kick)
        return action


@dataclass(frozen=True)
class AgentPlan:
    """What offense player 0 does this cycle when an outside agent (the ad hoc agent) controls
    it: the scripted team then plans its teammates around it, and its move and kick go through
    the team's one :func:`go_to` and one :func:`kick_to` call.

    ``kicks`` rows kick the ball (in reach) towards ``kick_target`` at ``kick_speed``; the others
    go to ``move_to`` (``pos + vel`` stands still). A kick that is a pass names its receiver in
    ``pass_to``: a style teammate (:class:`~envs.hfo.behaviors.OffenseStyle`) is told at once and
    goes to ``kick_target`` while the kick is made; a custom
    :class:`~envs.hfo.behaviors.OffenseBehavior` learns of the pass only once it is released
    (``TeamMemory.receiver``).
    """

    move_to: torch.Tensor  # [B, 2] m
    tolerance: torch.Tensor  # [B] m
    power: torch.Tensor  # [B] strongest dash
    kicks: torch.Tensor  # [B] bool
    kick_target: torch.Tensor  # [B, 2] m
    kick_speed: torch.Tensor  # [B] m/cycle
    pass_to: torch.Tensor  # [B] long, the offense index a kick passes to (-1: not a pass)


# ---------------------------------------------------------------------------------------------
# Moving
# ---------------------------------------------------------------------------------------------


def turn_to(
    body: torch.Tensor, speed: torch.Tensor, direction: torch.Tensor, server: ServerParams
) -> Action:
    """Turn towards ``direction`` (deg, absolute), compensating the turn inertia.

    ``body``, ``speed``, ``direction``: ``[...]``.
    """
    error = wrap_deg(direction - body)
    moment = (error * (1.0 + server.inertia_moment * speed)).clamp(-180.0, 180.0)
    kind = torch.full_like(body, int(Command.TURN), dtype=torch.long)
    return Action(kind, torch.zeros_like(body), moment)


def go_to(
    pos: torch.Tensor,
    vel: torch.Tensor,
    body: torch.Tensor,
    target: torch.Tensor,
    server: ServerParams,
    tolerance: float | torch.Tensor = 0.5,
    max_power: float | torch.Tensor = 100.0,
) -> Action:
    """Turn to the target, then dash at it; do nothing once within ``tolerance``.

    A player already running (faster than ``SIDE_DASH_SPEED``) towards a target up to
    ``SIDE_DASH_ANGLE`` off its body dashes towards the target (rcssserver 15's omnidirectional
    dash) instead of stopping to turn, so that a moving target (the ball) does not make it
    alternate turns and dashes. The server rounds the direction to ``dash_angle_step`` (45 deg):
    a target less than 22.5 deg off gets a forward dash, one further off a 45 deg dash at its
    lower rate. The dash power falls near the target so that the player does not run past it.

    Args:
        pos, vel, target: ``[..., 2]``; body: ``[...]`` deg.
        tolerance: metres; max_power: the strongest dash to use (a defense strength knob).
    """
    rel = target - (pos + vel)  # where the player drifts to without a command
    dist = vec_norm(rel)
    speed = vec_norm(vel)
    error = wrap_deg(direction_deg(rel) - body)
    # turn when the target is off the body direction (more leeway when it is close)
    leeway = torch.maximum(
        torch.full_like(dist, TURN_TOLERANCE),
        torch.rad2deg(torch.atan(torch.as_tensor(tolerance) / dist.clamp_min(1e-3))),
    )
    off_axis = error.abs() > leeway
    side_dash = off_axis & (speed > SIDE_DASH_SPEED) & (error.abs() <= SIDE_DASH_ANGLE)
    turning = off_axis & ~side_dash
    moment = (error * (1.0 + server.inertia_moment * speed)).clamp(-180.0, 180.0)
    power = torch.minimum(
        torch.as_tensor(max_power, dtype=dist.dtype), (dist * 100.0).clamp_min(20.0)
    )
    arrived = dist < tolerance
    kind = torch.where(turning, int(Command.TURN), int(Command.DASH))
    kind = torch.where(arrived, int(Command.NONE), kind)
    angle = torch.where(turning, moment, torch.where(side_dash, error, 0.0))
    return Action(kind, torch.where(turning, 0.0, power), angle)


def reach_cycles(distance: torch.Tensor, server: ServerParams, speed: float = RUN_SPEED):
    """Cycles a player needs to get within kicking reach of a point ``distance`` away."""
    return (distance - server.kickable_area).clamp_min(0.0) / speed + REACTION_CYCLES


# ---------------------------------------------------------------------------------------------
# The ball
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Intercept:
    """Where and when each player can first reach the ball."""

    cycles: torch.Tensor  # [B, P] float, cycles from now
    point: torch.Tensor  # [B, P, 2] m


#: Cycles at which interception is tested: every cycle for 2 s, then a coarser tail (a slow
#: ball is reached late, at the end of its path).
INTERCEPT_CYCLES = (*range(20), 23, 27, 33, 40, 50, 65, 90)


def intercept(state: WorldState, server: ServerParams) -> Intercept:
    """For each player, the first cycle k at which it can reach the ball's noiseless path point k
    (:func:`reach_cycles` <= k), over :data:`INTERCEPT_CYCLES`; a player that cannot reach it even
    by the last goes for the ball's resting point.

    Reaching point k within k cycles means being within ``R_k = kickable + (k - reaction) *
    speed`` of it, so the test compares squared distances with ``R_k^2`` (no square roots). The
    test runs on ``[K, P, B]`` planes with the batch innermost and contiguous, in place where it
    can, and finds the first k with integer ops (see :func:`_first_nonnegative`): on CPU, at
    B = 4096, a ``[B, P, K]`` layout and bool comparisons cost about 1.7 times as much.
    """
    dev, dtype = state.pos.device, state.pos.dtype
    k = torch.tensor(INTERCEPT_CYCLES, device=dev, dtype=dtype)  # [K]
    frac = path_fractions(k, server.ball_decay)[:, None]  # [K, 1]
    ball_x, ball_y = state.ball_pos.t().contiguous()  # [B] each
    vel_x, vel_y = state.ball_vel.t().contiguous()
    path_x = ball_x + vel_x * frac  # [K, B]
    path_y = ball_y + vel_y * frac
    reach = server.kickable_area + (k - REACTION_CYCLES).clamp_min(0.0) * RUN_SPEED  # [K]
    reach[0] = server.kickable_area  # in reach right now counts as cycle 0
    player_x, player_y = state.player_pos.permute(2, 1, 0).contiguous()  # [P, B] each
    dist2 = path_x[:, None] - player_x  # [K, P, B]
    dist2.mul_(dist2)
    dy = path_y[:, None] - player_y
    dist2.add_(dy.mul_(dy))
    slack = torch.sub((reach * reach)[:, None, None], dist2, out=dy)  # >= 0: in reach
    first, found = _first_nonnegative(slack)  # [P, B] each
    first, found = first.t(), found.t()  # [B, P]
    point = torch.stack(
        (path_x.t().gather(1, first), path_y.t().gather(1, first)), dim=-1
    )  # [B, P, 2]
    rest = state.ball_pos + state.ball_vel / (1.0 - server.ball_decay)  # [B, 2]
    rest = rest[:, None].expand_as(point)
    late = reach_cycles(vec_norm(rest - state.player_pos), server).clamp_min(k[-1])
    cycles = torch.where(found, k[first], late)
    return Intercept(cycles=cycles, point=torch.where(found[..., None], point, rest))


def _first_nonnegative(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``[K, ...]`` float32 or float64 -> the first index k with ``values[k] >= 0`` (0 where
    there is none) and whether there is one, each ``[...]``.

    The test reads the sign bit (``x >= 0`` for every float but -0.0 and NaN, which a
    difference of squares with a positive term cannot be) and the first index is the largest
    ``K - k`` among the hits: integer ops that run several times faster than bool
    comparisons and a reduction over a short axis on CPU.
    """
    size, bits = values.shape[0], 8 * values.element_size()
    as_int = {torch.float32: torch.int32, torch.float64: torch.int64}[values.dtype]
    weight = torch.arange(size, 0, -1, dtype=as_int, device=values.device)  # K - k
    weight = weight.view(size, *[1] * (values.dim() - 1))
    hits = (values.view(as_int) >> (bits - 1)).bitwise_not_()  # all bits set where >= 0, else 0
    best = hits.bitwise_and_(weight).amax(dim=0)  # K - first, 0 where none
    found = best > 0
    return (size - best).masked_fill_(~found, 0).long(), found


def kick_speed_for_arrival(
    distance: torch.Tensor, arrival_speed: torch.Tensor | float, server: ServerParams
) -> torch.Tensor:
    """The initial ball speed that arrives ``distance`` away at ``arrival_speed`` (capped at the
    ball's top speed): ``v0 = v_end + d (1 - decay)``."""
    v0 = arrival_speed + distance * (1.0 - server.ball_decay)
    return v0.clamp(max=server.ball_speed_max)


def kick_to(
    player_pos: torch.Tensor,
    player_vel: torch.Tensor,
    body: torch.Tensor,
    ball_pos: torch.Tensor,
    ball_vel: torch.Tensor,
    target: torch.Tensor,
    speed: torch.Tensor,
    server: ServerParams,
) -> tuple[Action, torch.Tensor]:
    """Kick the ball towards ``target`` so that it leaves at ``speed``, for players with the
    ball in reach.

    The kick is released when one kick can give the ball that velocity (the acceleration needed
    is within ``100 * kick_power_rate * rate`` for the ball's place relative to the body) and the
    ball's way does not run through the kicker. Otherwise the player collects: it kicks the ball
    to the spot ``FRONT_SPOT`` m from itself on the target's side, and releases from there (at
    full power if the speed is still out of reach). A kick sequence has up to three kicks.

    Args:
        player_pos, player_vel, ball_pos, ball_vel, target: ``[H, 2]``; body, speed: ``[H]``.

    Returns:
        The kick actions and ``[H]`` bool: True where this kick sends the ball on its way (False
        for a collecting kick).
    """
    to_ball = ball_pos - player_pos
    dist = vec_norm(to_ball)
    dir_diff = wrap_deg(direction_deg(to_ball) - body).abs()
    edge_gap = dist - server.player_size - server.ball_size
    rate = 1.0 - 0.25 * dir_diff / 180.0 - 0.25 * edge_gap / server.kickable_margin
    max_accel = (server.max_power * server.kick_power_rate * rate).clamp(max=server.ball_accel_max)

    me_next = player_pos + player_vel  # where the kicker is at the end of this cycle
    aim = target - ball_pos
    wanted = aim / vec_norm(aim).clamp_min(1e-6).unsqueeze(-1) * speed.unsqueeze(-1)  # [H, 2]
    accel = wanted - ball_vel
    # does the ball's move this cycle (ball -> ball + wanted) come near the kicker?
    rel0, move = ball_pos - me_next, wanted
    t = (-(rel0 * move).sum(-1) / vec_norm(move).square().clamp_min(1e-9)).clamp(0.0, 1.0)
    clear = vec_norm(rel0 + t.unsqueeze(-1) * move) > server.player_size + server.ball_size + 0.05

    # the collecting spot: FRONT_SPOT m from the kicker, turned from the ball's side towards the
    # target's by at most COLLECT_TURN degrees, so that the ball goes round the kicker's body
    ball_dir = direction_deg(ball_pos - me_next)
    turn = wrap_deg(direction_deg(target - me_next) - ball_dir).clamp(-COLLECT_TURN, COLLECT_TURN)
    spot = me_next + _unit(ball_dir + turn) * FRONT_SPOT
    at_spot = (vec_norm(ball_pos - spot) < 0.25) & (vec_norm(ball_vel) < 0.3)
    release = clear & ((vec_norm(accel) <= max_accel) | at_spot)
    # collecting: the ball's next position is ball + vel + accel: put it on the spot
    collect = spot - ball_pos - ball_vel
    accel = torch.where(release.unsqueeze(-1), accel, collect)
    power = (vec_norm(accel) / (server.kick_power_rate * rate.clamp_min(0.05))).clamp(
        max=server.max_power
    )
    angle = wrap_deg(direction_deg(accel) - body)
    kind = torch.full_like(body, int(Command.KICK), dtype=torch.long)
    return Action(kind, power, angle), release


def _unit(angle_deg: torch.Tensor) -> torch.Tensor:
    rad = torch.deg2rad(angle_deg)
    return torch.stack((torch.cos(rad), torch.sin(rad)), dim=-1)


def kick_margins(
    ball: torch.Tensor,
    targets: torch.Tensor,
    speed: torch.Tensor,
    opponents: torch.Tensor,
    server: ServerParams,
    samples: int = 6,
    opponent_radius: torch.Tensor | float = 0.0,
) -> torch.Tensor:
    """How safe candidate kicks are: the largest, over opponents and points along the ball's way
    to the target, of (ball arrival cycle - the opponent's reach cycle). Negative: no opponent
    gets anywhere on the way before the ball; the more negative, the safer.

    Args:
        ball: ``[H, 2]``; targets: ``[H, C, 2]``; speed: ``[H, C]`` initial ball speeds.
        opponents: ``[H, O, 2]``.
        samples: points evaluated along each path (at fractions 1/S .. 1 of the distance).
        opponent_radius: ``[H, O]`` or float, extra reach of an opponent (the goalie's catch).

    Returns:
        ``[H, C]`` margins in cycles (``-inf`` with no opponents).
    """
    if opponents.shape[1] == 0:
        return torch.full(targets.shape[:2], -math.inf, device=targets.device)
    frac = torch.arange(1, samples + 1, device=ball.device, dtype=ball.dtype) / samples  # [S]
    rel = targets - ball[:, None]  # [H, C, 2]
    length = vec_norm(rel)[..., None] * frac  # [H, C, S]
    arrive = cycles_to_travel(speed[..., None], length, server.ball_decay)  # [H, C, S]
    # x and y apart and contiguous ([H, C, S, O] broadcasts over strided views are slow)
    gaps2 = 0.0
    for axis in range(2):
        along = ball[:, axis, None, None] + rel[..., axis, None] * frac  # [H, C, S]
        d = along.unsqueeze(-1) - opponents[:, None, None, :, axis]  # [H, C, S, O]
        gaps2 = gaps2 + d * d
    gap = gaps2.sqrt()
    if not isinstance(opponent_radius, float):
        opponent_radius = opponent_radius[:, None, None]
    reach = reach_cycles(gap - opponent_radius, server)  # [H, C, S, O]
    return (arrive[..., None] - reach).amax(dim=(2, 3))


def goal_mouth_targets(
    count: int, inset: float, server: ServerParams, device: torch.device | str = "cpu"
) -> torch.Tensor:
    """``[count, 2]`` shot targets spread across the goal mouth, ``inset`` m inside the posts,
    on the goal line itself (a point behind it would put an oblique shot's crossing outside the
    near post)."""
    half = server.goal_half_width - inset
    ys = torch.linspace(-half, half, count, device=device)
    return torch.stack((torch.full_like(ys, server.goal_line_x), ys), -1)


def safest_shot(margin: torch.Tensor, target_y: torch.Tensor) -> torch.Tensor:
    """``[H, C]`` :func:`kick_margins` of shots at targets ``target_y`` (``[C]``, m across the
    goal mouth) -> ``[H]`` the index of the one to take: the safest, where a margin beyond
    ``SAFE_ENOUGH`` cycles counts no more, and of the equally safe ones the nearest the goal's
    centre (the ball's noise sends a shot at a post wide more often)."""
    safety = (-margin).clamp(max=SAFE_ENOUGH)  # [H, C]
    safest = safety >= safety.amax(dim=1, keepdim=True) - 1e-6
    centred = -target_y.abs().expand_as(safety)
    return torch.where(safest, centred, -math.inf).argmax(dim=1)
