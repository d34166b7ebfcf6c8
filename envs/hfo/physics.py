"""rcssserver's physics as pure, batched functions: commands + state -> next state.

One cycle (rcssserver ``Stadium::step`` order, see ``shared/DESIGN.md`` §1):

1. commands (ignored for a player a tackle froze): a turn changes the body angle at once; a dash
   pushes the player and costs stamina; a kick pushes the ball if it is within the kickable
   area; a tackle may push the ball and freezes its player; the goalie's catch moves it next to
   the ball (:mod:`envs.hfo.tackle`);
2. movement of every object: cap the acceleration, ``v += a``, cap the speed, add noise
   (random direction, length ``U[0, rand |v|]``), bounce off the goal posts (the rest of the
   move reflected, :func:`bounce_off_posts`), ``x += v``, ``v *= decay``;
3. collisions: overlapping ball-player (< 0.385 m) and player-player (< 0.6 m) pairs are pushed
   apart about their midpoint and their velocities multiplied by -0.1;
4. (the referee, in :mod:`envs.hfo.referee`);
5. stamina, effort and recovery.

No behaviour and no torchrl here. Every function takes ``[B, ...]`` tensors and returns new ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from envs.hfo.params import ServerParams
from envs.hfo.state import Command, Commands, WorldState
from envs.hfo.tackle import apply_tackles, goalie_catch

__all__ = [
    "ObjectTable",
    "bounce_off_posts",
    "dash_dir_rate",
    "kick_effective_power",
    "move_objects",
    "normalize_deg",
    "step_physics",
    "turn_amount",
    "update_stamina",
]

DEG = math.pi / 180.0


def normalize_deg(angle: torch.Tensor) -> torch.Tensor:
    """Wrap degrees into [-180, 180)."""
    return torch.remainder(angle + 180.0, 360.0) - 180.0


def vec_norm(v: torch.Tensor) -> torch.Tensor:
    """``[..., 2]`` -> ``[...]`` Euclidean length (``hypot`` is faster than ``norm`` on CPU)."""
    return torch.hypot(v[..., 0], v[..., 1])


def vec_norm2(v: torch.Tensor) -> torch.Tensor:
    """``[..., 2]`` -> ``[...]`` squared length."""
    x, y = v[..., 0], v[..., 1]
    return x * x + y * y


def pair_differences(pos: torch.Tensor) -> torch.Tensor:
    """``[B, N, 2]`` -> ``[B, K, 2]``: ``pos[i] - pos[j]`` for the pairs ``i < j`` in
    ``torch.triu_indices`` order (N - 1 slices beat one gather on CPU)."""
    n = pos.shape[1]
    if n < 2:
        return pos.new_zeros(pos.shape[0], 0, 2)
    return torch.cat([pos[:, i : i + 1] - pos[:, i + 1 :] for i in range(n - 1)], dim=1)


def polar(length: torch.Tensor, angle_deg: torch.Tensor) -> torch.Tensor:
    """``[...]`` lengths and angles (deg) -> ``[..., 2]`` vectors."""
    rad = angle_deg * DEG
    return torch.stack((torch.cos(rad), torch.sin(rad)), dim=-1) * length.unsqueeze(-1)


@dataclass(frozen=True)
class ObjectTable:
    """Per-object constants for the ball (object 0) and P players, on one device."""

    decay: torch.Tensor  # [N, 1]
    rand: torch.Tensor  # [N, 1]
    speed_max: torch.Tensor  # [N, 1]
    accel_max: torch.Tensor  # [N, 1]
    pair_i: torch.Tensor  # [K] first player (object index) of each pair, K = P (P - 1) / 2
    pair_j: torch.Tensor  # [K] second player (object index), pair_i < pair_j
    pair_contact: torch.Tensor  # [K] centre distance below which the pair collides
    pair_contact2: torch.Tensor  # [K] its square
    tie_break: torch.Tensor  # [2] push direction for exactly coincident objects
    posts: torch.Tensor  # [2, 2] goal post centres of the attacked goal, (52.44, +-7.07)
    post_contact: torch.Tensor  # [N] post radius + object radius
    post_reach: torch.Tensor  # [N] m, objects farther than this (per axis) from a post miss it
    limit: torch.Tensor  # [N, 2] |x|, |y| bounds (players: pitch + margin; ball: none)

    @classmethod
    def build(cls, server: ServerParams, num_players: int, device="cpu") -> ObjectTable:
        n = 1 + num_players

        def column(ball: float, player: float) -> torch.Tensor:
            values = torch.full((n, 1), player, device=device)
            values[0] = ball
            return values

        pair_i, pair_j = torch.triu_indices(num_players, num_players, offset=1, device=device) + 1
        contact = torch.full(pair_i.shape, 2 * server.player_size, device=device)
        posts = torch.tensor(server.post_centres, device=device)
        size = column(server.ball_size, server.player_size)[:, 0]
        speed = column(server.ball_speed_max, server.player_speed_max)[:, 0]
        post_contact = server.goal_post_radius + size
        limit = torch.tensor(
            [
                server.pitch_length / 2 + server.pitch_margin,
                server.pitch_width / 2 + server.pitch_margin,
            ],
            device=device,
        ).repeat(n, 1)
        limit[0] = math.inf
        return cls(
            decay=column(server.ball_decay, server.player_decay),
            rand=column(server.ball_rand, server.player_rand),
            speed_max=column(server.ball_speed_max, server.player_speed_max),
            accel_max=column(server.ball_accel_max, server.player_accel_max),
            pair_i=pair_i,
            pair_j=pair_j,
            pair_contact=contact,
            pair_contact2=contact.square(),
            tie_break=torch.tensor([1.0, 0.0], device=device),
            posts=posts,
            post_contact=post_contact,
            post_reach=post_contact + speed * 1.2 + 0.1,  # speed x (1 + rand) plus a margin
            limit=limit,
        )


# ---------------------------------------------------------------------------------------------
# The rcssserver formulas, as small named functions (tests call them directly).
# ---------------------------------------------------------------------------------------------


def turn_amount(
    moment: torch.Tensor, speed: torch.Tensor, server: ServerParams, noise: torch.Tensor | None
) -> torch.Tensor:
    """Body rotation (deg) of a turn: ``(1 + U(-rand, rand)) * moment / (1 + inertia * |v|)``.

    Args:
        moment: ``[B, P]`` deg, clipped to [-180, 180].
        speed: ``[B, P]`` m/cycle, the player's current speed.
        noise: ``[B, P]`` uniform [0, 1) draws, or None for a noiseless turn.
    """
    moment = moment.clamp(server.min_moment, server.max_moment)
    if noise is not None:
        moment = moment * (1.0 + (2.0 * noise - 1.0) * server.player_rand)
    return moment / (1.0 + server.inertia_moment * speed)


def dash_dir_rate(direction: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """The dash rate for a dash ``direction`` (deg, relative to the body): 1 ahead, side rate at
    +-90 deg, back rate at 180 deg, linear in between (rcssserver ``Player::dash``)."""
    a = direction.abs()
    ahead = (1.0 - a / 90.0).clamp_min(0.0)  # 1 -> 0 over [0, 90] deg, 0 beyond
    behind = (a / 90.0 - 1.0).clamp_min(0.0)  # 0 up to 90 deg, 0 -> 1 over [90, 180]
    side = server.side_dash_rate
    rate = side + (1.0 - side) * ahead + (server.back_dash_rate - side) * behind
    return rate.clamp(0.0, 1.0)


def kick_effective_power(
    power: torch.Tensor, dir_diff: torch.Tensor, dist_ball: torch.Tensor, server: ServerParams
) -> torch.Tensor:
    """Acceleration given to the ball by a kick (rcssserver ``Player::kick``).

    ``power * kick_power_rate * (1 - 0.25 dir_diff / 180 - 0.25 dist_ball / kickable_margin)``
    with ``dir_diff`` the |angle| (deg) between the body and the ball and ``dist_ball`` the gap
    between the player's and the ball's edges (centre distance - 0.385 m).
    """
    rate = 1.0 - 0.25 * dir_diff / 180.0 - 0.25 * dist_ball / server.kickable_margin
    return power * server.kick_power_rate * rate


def kick_noise_max(
    power: torch.Tensor,
    dir_diff: torch.Tensor,
    dist_ball: torch.Tensor,
    ball_speed: torch.Tensor,
    server: ServerParams,
) -> torch.Tensor:
    """Bound of the kick noise vector's length (rcssserver 12+ ``kick_rand`` model)."""
    pos_rate = 0.5 + 0.25 * (dir_diff / 180.0 + dist_ball / server.kickable_margin)
    speed_rate = 0.5 + 0.5 * ball_speed / (server.ball_speed_max * server.ball_decay)
    return server.kick_rand * power.abs() / server.max_power * (pos_rate + speed_rate)


def update_stamina(
    stamina: torch.Tensor,
    effort: torch.Tensor,
    recovery: torch.Tensor,
    capacity: torch.Tensor,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """End-of-cycle stamina model (rcssserver ``Player::updateStamina``), all ``[B, P]``."""
    smax = server.stamina_max
    low_rec = stamina <= server.recover_dec_thr * smax
    recovery = torch.where(
        low_rec, (recovery - server.recover_dec).clamp_min(server.recover_min), recovery
    )
    low_eff = stamina <= server.effort_dec_thr * smax
    high_eff = stamina >= server.effort_inc_thr * smax
    effort = torch.where(low_eff, (effort - server.effort_dec).clamp_min(server.effort_min), effort)
    effort = torch.where(
        high_eff, (effort + server.effort_inc).clamp_max(server.effort_max), effort
    )
    inc = torch.minimum(recovery * server.stamina_inc_max, smax - stamina)
    inc = torch.minimum(inc, capacity)
    return stamina + inc, effort, recovery, capacity - inc


def move_objects(
    pos: torch.Tensor,
    vel: torch.Tensor,
    accel: torch.Tensor,
    table: ObjectTable,
    noise: torch.Tensor | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """rcssserver ``MPObject::_inc`` for every object: accelerate, cap, add noise, bounce off the
    goal posts (:func:`bounce_off_posts`), move, decay.

    Args:
        pos, vel, accel: ``[B, N, 2]``.
        noise: ``[2, B, N]`` uniform [0, 1) draws (length fraction, direction), or None.

    Returns:
        The new positions and the decayed velocities, ``[B, N, 2]`` each.
    """
    a_norm = vec_norm(accel).unsqueeze(-1)
    accel = accel * (table.accel_max / a_norm).clamp(max=1.0)
    vel = vel + accel
    speed = vec_norm(vel).unsqueeze(-1)
    vel = vel * (table.speed_max / speed).clamp(max=1.0)
    if noise is not None:
        length = noise[0] * table.rand[:, 0] * speed.squeeze(-1).clamp(max=table.speed_max[:, 0])
        vel = vel + polar(length, noise[1] * 360.0)
    pos, vel = bounce_off_posts(pos, vel, table)
    vel = vel * table.decay
    # snap velocities that decayed below 1e-12 m/cycle to 0: left alone they become float32
    # denormals within ~100 cycles at rest, and denormal arithmetic is ~10x slower on CPUs
    return pos, vel * (vel.abs() > 1e-12)


def bounce_off_posts(
    pos: torch.Tensor, vel: torch.Tensor, table: ObjectTable
) -> tuple[torch.Tensor, torch.Tensor]:
    """Move every object by its velocity, bouncing off the attacked goal's posts as rcssserver's
    ``MPObject::_inc`` does (object.cpp): the post nearest an object (by the sign of its y) is
    a circle of radius post radius + object radius; an object that starts inside it is put on
    its edge with its velocity's radial part pointing out; an object whose move enters it stops
    there and the rest of the move, and the velocity, are reflected off it in the same cycle.

    Only objects near a post are worked on (few are).

    Args:
        pos: ``[B, N, 2]`` before the move; vel: ``[B, N, 2]`` this cycle's velocity.

    Returns:
        The moved positions and the velocities (before the decay), ``[B, N, 2]`` each.
    """
    moved = pos + vel
    post_x, post_y = table.posts[0, 0], table.posts[0, 1]
    near = ((pos[..., 0] - post_x).abs() < table.post_reach) & (
        (pos[..., 1].abs() - post_y).abs() < table.post_reach
    )  # [B, N]
    hit = near.nonzero()  # [H, 2] (episode, object)
    if hit.shape[0] == 0:
        return moved, vel
    b, n = hit[:, 0], hit[:, 1]
    p, v = pos[b, n], vel[b, n]  # [H, 2]
    radius = table.post_contact[n].unsqueeze(-1)  # [H, 1]
    centre = torch.where((p[:, 1] >= 0).unsqueeze(-1), table.posts[0], table.posts[1])  # [H, 2]
    # 1. inside the post: onto its edge, the velocity's radial part outwards
    d = p - centre
    dist = vec_norm(d).unsqueeze(-1)
    out = torch.where(dist > 1e-9, d / dist.clamp_min(1e-9), table.tie_break)
    inside = dist < radius
    p = torch.where(inside, centre + out * radius, p)
    radial = (v * out).sum(-1, keepdim=True)
    v = torch.where(inside & (radial < 0), v - 2.0 * radial * out, v)
    # 2. the move enters the post: stop on it, reflect the rest of the move and the velocity
    enters, t = segment_entry(p - centre, v, radius.squeeze(-1))
    at = p + t.unsqueeze(-1) * v
    normal = (at - centre) / radius
    v_ref = v - 2.0 * (v * normal).sum(-1, keepdim=True) * normal
    bounced = at + normal * 1e-4 + (1.0 - t).unsqueeze(-1) * v_ref
    enters = enters.unsqueeze(-1)
    moved, vel = moved.clone(), vel.clone()
    moved[b, n] = torch.where(enters, bounced, p + v)
    vel[b, n] = torch.where(enters, v_ref, v)
    return moved, vel


def segment_entry(rel0: torch.Tensor, move: torch.Tensor, radius: float | torch.Tensor):
    """When a point moving from ``rel0`` by ``move`` (``[..., 2]``, relative to a circle's centre)
    enters the circle of ``radius``: ``(hit [...] bool, t [...] in [0, 1])``.

    A point that starts inside (or on the edge) does not enter: ``hit`` is False for it.
    """
    a = vec_norm2(move).clamp_min(1e-12)
    b = 2.0 * (rel0 * move).sum(dim=-1)
    c = vec_norm2(rel0) - radius**2
    disc = b * b - 4.0 * a * c
    t = (-b - disc.clamp_min(0.0).sqrt()) / (2.0 * a)
    hit = (c > 0) & (disc >= 0) & (t >= 0) & (t <= 1)
    return hit, t.clamp(0.0, 1.0)


def _push_apart(pos, factor, b, i, j, d, contact, table: ObjectTable, server: ServerParams):
    """Push objects ``i`` and ``j`` of episodes ``b`` (``[H]`` each, or an int) apart about
    their midpoint to ``contact`` m, ``d`` (``[H, 2]``) being ``pos_i - pos_j``
    (rcssserver ``calcCollisionPos``), and mark both for ``v *= collision_vel_factor``.

    Returns the new ``pos`` ``[B, N, 2]`` and ``factor`` ``[B, N]`` (made when None).
    """
    n = pos.shape[1]
    dist = vec_norm(d).unsqueeze(-1)  # [H, 1]
    unit = torch.where(dist > 1e-9, d / dist.clamp_min(1e-9), table.tie_break)
    push = unit * (0.5 * (contact - dist))  # [H, 2]: i's; j gets -push
    flat = pos.reshape(-1, 2).index_add(0, b * n + i, push).index_add(0, b * n + j, -push)
    if factor is None:
        factor = torch.ones(pos.shape[:2], dtype=pos.dtype, device=pos.device)
    factor[b, i] = server.collision_vel_factor
    factor[b, j] = server.collision_vel_factor
    return flat.view_as(pos), factor


def resolve_collisions(
    pos: torch.Tensor,
    vel: torch.Tensor,
    table: ObjectTable,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Separate objects that met during the cycle's movement; objects that collided get
    ``v *= -0.1`` (rcssserver ``Stadium::collisions``).

    * Ball and player: closer than 0.385 m after the move (rcssserver tests the end positions
      only: a fast ball can pass through a player it does not end near); both are pushed apart
      about their midpoint, as in play-on ``Stadium::calcCollisionPos``.
    * Player and player: pairs closer than 0.6 m are pushed apart about their midpoint (one pass;
      rcssserver iterates up to 10 times, one pass separates every pair that overlaps no third).

    Collisions are rare, so the work after the first test is done on the colliding entries only.

    Args:
        pos, vel: ``[B, N, 2]`` after the movement (and the posts, :func:`bounce_off_posts`).
    """
    factor = None  # [B, N] velocity factor, built on the first collision

    # ball vs players: overlaps at the end of the move, as rcssserver tests (a fast ball can
    # pass a player it does not end near)
    contact = server.player_size + server.ball_size
    rel = pos[:, :1] - pos[:, 1:]  # [B, P, 2] player -> ball
    met = (vec_norm2(rel) < contact**2).nonzero()  # [H, 2] (episode, player)
    if met.shape[0] > 0:
        b, p = met[:, 0], met[:, 1]
        pos, factor = _push_apart(pos, factor, b, 0, 1 + p, rel[b, p], contact, table, server)

    # player vs player: overlaps after the move
    i, j = table.pair_i, table.pair_j  # [K] player-player pairs, object indices, i < j
    diff = pair_differences(pos[:, 1:])  # [B, K, 2] from j to i
    hits = (vec_norm2(diff) < table.pair_contact2).nonzero()  # [H, 2] (episode, pair)
    if hits.shape[0] > 0:
        b, k = hits[:, 0], hits[:, 1]
        contact_k = table.pair_contact[k, None]
        pos, factor = _push_apart(pos, factor, b, i[k], j[k], diff[b, k], contact_k, table, server)
    if factor is not None:
        vel = vel * factor[..., None]

    return pos, vel


# ---------------------------------------------------------------------------------------------
# One cycle
# ---------------------------------------------------------------------------------------------


def step_physics(
    state: WorldState,
    commands: Commands,
    server: ServerParams,
    table: ObjectTable,
    generator: torch.Generator | None,
    noisy: bool | None = None,
) -> WorldState:
    """Advance every episode by one cycle of physics (no referee).

    Args:
        generator: the source of every random draw; None: no noise, and the tackle's success
            draw is replaced by its median (see :mod:`envs.hfo.tackle`).
        noisy: add the movement, turn, kick and tackle noise (default: when a generator is
            given). HFO's --deterministic zeroes these (player_rand, ball_rand, kick_rand) but
            keeps the tackle's and the catch's success draws, so the simulator passes its
            generator with ``noisy=False`` then.

    The counters and the status are left as they are; :func:`envs.hfo.referee.judge` updates them.
    """
    batch, n = state.pos.shape[:2]
    players = n - 1
    dev = state.pos.device
    noisy = (generator is not None) if noisy is None else (noisy and generator is not None)
    if noisy:
        u_turn = torch.rand(batch, players, generator=generator, device=dev)
        u_move = torch.rand(2, batch, n, generator=generator, device=dev)  # length, direction

    # a player frozen by a tackle ignores its command (rcssserver M_command_done)
    frozen = state.tackle_freeze > 0  # [B, P]
    kind = torch.where(frozen, int(Command.NONE), commands.kind)
    is_dash = (kind == Command.DASH).to(state.pos.dtype)  # [B, P] 0/1 (cheaper than torch.where)
    is_turn = (kind == Command.TURN).to(state.pos.dtype)
    is_kick = kind == Command.KICK
    player_pos = state.pos[:, 1:]  # [B, P, 2]
    player_speed = vec_norm(state.vel[:, 1:])  # [B, P]
    power = commands.power.clamp(server.min_power, server.max_power)  # [B, P]
    angle = commands.angle.clamp(server.min_moment, server.max_moment)  # [B, P] deg
    rel = state.pos[:, :1] - player_pos  # [B, P, 2] player -> ball, at the start of the cycle

    # 1a. turn: the body angle changes at once
    turned = turn_amount(angle, player_speed, server, u_turn if noisy else None)
    body = normalize_deg(state.body + is_turn * turned)

    # 1b. dash: stamina first (a back dash, power < 0, costs twice), then the push, in the
    # direction rounded to dash_angle_step (rcssserver 14+: 45 deg)
    step = server.dash_angle_step
    dash_angle = torch.round(angle / step) * step if step > 0 else angle  # (rint, as rcssserver)
    dash_power = is_dash * power
    back = (dash_power < 0).to(power.dtype)  # [B, P] 0/1
    need = dash_power.abs() * (1.0 + back)
    need = torch.minimum(need, state.stamina + server.extra_stamina)
    stamina = (state.stamina - need).clamp_min(0.0)
    dash_mag = need / (1.0 + back)  # |power| the stamina allowed
    dash_rate = dash_dir_rate(dash_angle, server)
    dash_accel = state.effort * dash_mag * dash_rate * server.dash_power_rate
    dash_dir = body + dash_angle + 180.0 * back
    player_accel = polar(dash_accel, dash_dir)  # [B, P, 2]

    # 1c. kick: only a ball within the kickable area moves (few players can kick: work on those)
    kicking = (is_kick & (vec_norm2(rel) <= server.kickable_area**2)).nonzero()  # [H, 2]
    ball_accel = torch.zeros(batch, 1, 2, device=dev, dtype=state.pos.dtype)
    if kicking.shape[0] > 0:
        b, p = kicking[:, 0], kicking[:, 1]
        to_ball = rel[b, p]  # [H, 2]
        dist = to_ball.norm(dim=-1)  # [H]
        kicker_body = body[b, p]  # [H]
        ball_dir = torch.atan2(to_ball[:, 1], to_ball[:, 0]) / DEG
        dir_diff = normalize_deg(ball_dir - kicker_body).abs()
        dist_ball = dist - server.player_size - server.ball_size
        kick_power = power[b, p]
        kick = polar(
            kick_effective_power(kick_power, dir_diff, dist_ball, server), kicker_body + angle[b, p]
        )
        if noisy:
            u_kick = torch.rand(2, kicking.shape[0], generator=generator, device=dev)
            ball_speed = state.vel[b, 0].norm(dim=-1)  # [H]
            bound = kick_noise_max(kick_power, dir_diff, dist_ball, ball_speed, server)
            kick = kick + polar(u_kick[0] * bound, u_kick[1] * 360.0)
        ball_accel = ball_accel.index_add(0, b, kick[:, None, :])  # kicks on one ball add up

    # 1d. tackle: every attempt freezes its player; a success pushes the ball
    tackling = kind == Command.TACKLE  # [B, P]
    freeze = torch.where(tackling, server.tackle_cycles - 1, (state.tackle_freeze - 1).clamp_min(0))
    tackles = apply_tackles(
        rel, state.body, tackling, angle, state.vel[:, 0], server, generator, noisy
    )
    if tackles is not None:
        ball_accel = ball_accel.index_add(0, tackles[0], tackles[1][:, None, :])

    # 1e. catch: the goalie (first defender) only, outside a catch ban; a catch moves it
    pos, vel, body, player_accel, ball_accel, catch_ban = goalie_catch(
        state, kind, angle, body, player_accel, ball_accel, server, generator
    )

    # 2. movement (and the posts), 3. collisions
    accel = torch.cat((ball_accel, player_accel), dim=1)  # [B, N, 2]
    pos, vel = move_objects(pos, vel, accel, table, u_move if noisy else None)
    pos, vel = resolve_collisions(pos, vel, table, server)
    pos = torch.maximum(torch.minimum(pos, table.limit), -table.limit)

    # 5. stamina (the referee between 3 and 5 does not read it)
    stamina, effort, recovery, capacity = update_stamina(
        stamina, state.effort, state.recovery, state.capacity, server
    )
    return state.replace(
        pos=pos,
        vel=vel,
        body=body,
        stamina=stamina,
        effort=effort,
        recovery=recovery,
        capacity=capacity,
        tackle_freeze=freeze.to(state.tackle_freeze.dtype),
        catch_ban=catch_ban,
    )
