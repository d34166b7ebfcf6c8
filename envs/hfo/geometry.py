"""Batched geometry every player needs: angles, the ball's decaying path, reach times, open angles.

Pure functions over ``[..., 2]`` points; angles in degrees.

Open angles follow HFO's feature extractor: each opponent at distance d blocks the directions
within ``atan(0.5425 / d)`` of its own (0.5425 m: a player's body plus the ball, as HFO uses);
the goal opening angle is the widest free gap between the two posts seen from a point; the pass
opening angle is the widest free gap in a +-45 deg cone around the direction of a teammate,
blocked only by opponents nearer than that teammate.
"""

from __future__ import annotations

import math

import torch

from envs.hfo.params import ServerParams

__all__ = [
    "BLOCK_RADIUS",
    "PASS_CONE",
    "ball_path",
    "ball_travel",
    "cycles_to_travel",
    "direction_deg",
    "goal_and_pass_angles",
    "goal_opening_angle",
    "open_angles",
    "pass_opening_angle",
    "widest_gap",
]

BLOCK_RADIUS = 0.5425  # m, half-width of the cone an opponent blocks (HFO feature extractor)
PASS_CONE = 45.0  # deg, half-width of the cone searched for a pass
_DEG = 180.0 / math.pi
_FAR = 1e6  # deg, beyond any range: what the open-angle arithmetic uses for "out of the way"


def direction_deg(v: torch.Tensor) -> torch.Tensor:
    """``[..., 2]`` -> ``[...]`` direction in degrees."""
    # contiguous components: atan2 over strided views is several times slower on CPU
    return torch.atan2(v[..., 1].contiguous(), v[..., 0].contiguous()) * _DEG


def wrap_deg(angle: torch.Tensor) -> torch.Tensor:
    return torch.remainder(angle + 180.0, 360.0) - 180.0


def ball_travel(speed: torch.Tensor, cycles: torch.Tensor | float, decay: float) -> torch.Tensor:
    """Distance a ball at ``speed`` covers in ``cycles`` (noiseless): v (1 - d^k) / (1 - d)."""
    return speed * (1.0 - decay**cycles) / (1.0 - decay)


def cycles_to_travel(speed: torch.Tensor, distance: torch.Tensor, decay: float) -> torch.Tensor:
    """Cycles a ball at ``speed`` needs to cover ``distance``; ``inf`` if it stops short."""
    frac = 1.0 - distance * (1.0 - decay) / speed.clamp_min(1e-9)
    k = torch.log(frac.clamp_min(1e-12)) / math.log(decay)
    return torch.where(frac > 0, k, math.inf)


def ball_path(
    pos: torch.Tensor, vel: torch.Tensor, horizon: int | torch.Tensor, decay: float
) -> torch.Tensor:
    """The ball's noiseless positions after 0..horizon-1 cycles (or after the cycles listed in a
    ``[K]`` tensor).

    Args:
        pos, vel: ``[..., 2]``.

    Returns:
        ``[..., K, 2]``.
    """
    if isinstance(horizon, int):
        k = torch.arange(horizon, device=pos.device, dtype=pos.dtype)
    else:
        k = horizon.to(device=pos.device, dtype=pos.dtype)
    return pos.unsqueeze(-2) + vel.unsqueeze(-2) * path_fractions(k, decay)[:, None]


def path_fractions(cycles: torch.Tensor, decay: float) -> torch.Tensor:
    """``[K]`` how far a ball has gone after each of ``cycles``, as a multiple of its velocity:
    ``(1 - decay^k) / (1 - decay)``."""
    return (1.0 - decay**cycles) / (1.0 - decay)


def widest_gap(
    lo: torch.Tensor, hi: torch.Tensor, block_lo: torch.Tensor, block_hi: torch.Tensor
) -> torch.Tensor:
    """The widest part of ``[lo, hi]`` not covered by the intervals ``[block_lo, block_hi]``.

    Args:
        lo, hi: ``[...]`` the range.
        block_lo, block_hi: ``[..., M]`` blocked intervals (an empty one has ``lo > hi``).

    Returns:
        ``[...]`` width of the widest free gap (0 when everything is blocked).
    """
    return _widest_gap(lo, hi, block_lo.movedim(-1, 0), block_hi.movedim(-1, 0))


def _widest_gap(
    lo: torch.Tensor, hi: torch.Tensor, block_lo: torch.Tensor, block_hi: torch.Tensor
) -> torch.Tensor:
    """:func:`widest_gap` with the intervals first, ``[M, ...]`` (the batch innermost: on CPU,
    broadcasting over small trailing dimensions is several times slower).

    A point is free when as many intervals have ended before it as have started at or before
    it, so with the starts and the ends each sorted on their own (values only: no order to
    carry), the free gaps are the spans from the k-th smallest end (``lo`` for k = 0) to the
    (k + 1)-th smallest start (``hi`` after the last).
    """
    start = torch.clamp(block_lo, lo, hi)  # [M, ...]
    start = torch.where(block_lo > block_hi, hi, start)  # an empty interval must not split a gap
    end = torch.maximum(torch.clamp(block_hi, lo, hi), start)
    starts = torch.cat((_sorted_rows(start), hi.unsqueeze(0)))  # [M + 1, ...]
    ends = torch.cat((lo.unsqueeze(0), _sorted_rows(end)))
    return (starts - ends).amax(dim=0).clamp_min(0.0)


#: Optimal sorting networks (compare-exchange pairs) for up to 6 values: sorting a handful of
#: interval ends with min and max is several times faster than ``torch.sort`` on CPU.
_SORTING_NETWORKS = {
    1: (),
    2: ((0, 1),),
    3: ((0, 2), (0, 1), (1, 2)),
    4: ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2)),
    5: ((0, 1), (3, 4), (2, 4), (2, 3), (0, 3), (0, 2), (1, 4), (1, 3), (1, 2)),
    6: (
        (1, 2),
        (4, 5),
        (0, 2),
        (3, 5),
        (0, 1),
        (3, 4),
        (2, 5),
        (0, 3),
        (1, 4),
        (2, 4),
        (1, 3),
        (2, 3),
    ),
}


def _sorted_rows(x: torch.Tensor) -> torch.Tensor:
    """``[M, ...]`` -> the same values sorted along the first dimension."""
    pairs = _SORTING_NETWORKS.get(x.shape[0])
    if pairs is None:
        return x.sort(dim=0).values
    rows = list(x.unbind(0))
    for i, j in pairs:
        rows[i], rows[j] = torch.minimum(rows[i], rows[j]), torch.maximum(rows[i], rows[j])
    return torch.stack(rows) if rows else x


def open_angles(
    origin_x: torch.Tensor,
    origin_y: torch.Tensor,
    reference: torch.Tensor,
    lo: torch.Tensor,
    hi: torch.Tensor,
    opponents_x: torch.Tensor,
    opponents_y: torch.Tensor,
    reach: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The widest free angle (deg) in ``[lo, hi]`` (relative to ``reference``) seen from each
    origin, blocked by the opponents (each within ``atan(BLOCK_RADIUS / d)`` of its own
    direction), and only by those nearer than ``reach`` where it is given.

    Batch-last layout: coordinates come as separate x and y tensors with the B episodes
    innermost (on CPU, broadcasting over the strided components of ``[..., 2]`` points, or over
    small trailing dimensions, is several times slower).

    Args:
        origin_x, origin_y, reference, lo, hi: ``[Q, B]`` (m, m, deg, deg, deg).
        opponents_x, opponents_y: ``[O, B]`` m.
        reach: ``[Q, B]`` m, or None (every opponent blocks).

    Returns:
        ``(angle [Q, B], distance [O, Q, B])``: the free angle, and each opponent's distance
        from each origin.
    """
    dx = opponents_x.unsqueeze(1) - origin_x  # [O, Q, B]
    dy = opponents_y.unsqueeze(1) - origin_y
    dist = torch.hypot(dx, dy)
    centre = wrap_deg(torch.atan2(dy, dx) * _DEG - reference)
    if reach is not None:  # an opponent at or beyond the reach moves far out of the range
        centre = centre + (dist >= reach) * _FAR
    half = torch.atan(BLOCK_RADIUS / dist.clamp_min(1e-6)) * _DEG
    return _widest_gap(lo, hi, centre - half, centre + half), dist


def _goal_range(
    x: torch.Tensor, y: torch.Tensor, server: ServerParams
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Seen from points ``(x, y)`` (each ``[...]``): the direction of the attacked goal's centre
    and the posts' directions relative to it, lower one first: ``(centre, lo, hi)`` in deg."""
    gx = server.goal_line_x - x
    half = server.goal_half_width
    top = torch.atan2(half - y, gx) * _DEG
    bottom = torch.atan2(-half - y, gx) * _DEG
    centre = torch.atan2(-y, gx) * _DEG
    lo, hi = wrap_deg(bottom - centre), wrap_deg(top - centre)
    return centre, torch.minimum(lo, hi), torch.maximum(lo, hi)


def _xy_last(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``[B, Q, 2]`` -> the x and y components batch-last, each ``[Q, B]`` and contiguous."""
    return points[..., 0].t().contiguous(), points[..., 1].t().contiguous()


def goal_opening_angle(
    points: torch.Tensor, opponents: torch.Tensor, server: ServerParams | None = None
) -> torch.Tensor:
    """Widest free angle (deg) between the attacked goal's posts seen from each point.

    Args:
        points: ``[B, Q, 2]`` where the angle is seen from (a player, the ball).
        opponents: ``[B, O, 2]`` the defenders (goalie included).

    Returns:
        ``[B, Q]`` in [0, 180).
    """
    x, y = _xy_last(points)
    centre, lo, hi = _goal_range(x, y, server or ServerParams())
    return open_angles(x, y, centre, lo, hi, *_xy_last(opponents))[0].t()


def pass_opening_angle(
    passer: torch.Tensor, receivers: torch.Tensor, opponents: torch.Tensor
) -> torch.Tensor:
    """Widest free angle (deg) in the +-45 deg cone from ``passer`` towards each receiver, blocked
    by the opponents nearer to the passer than that receiver.

    Args:
        passer: ``[B, 2]``; receivers: ``[B, T, 2]``; opponents: ``[B, O, 2]``.

    Returns:
        ``[B, T]`` in [0, 90].
    """
    origin_x, origin_y = _xy_last(passer.unsqueeze(-2).expand_as(receivers))
    rx, ry = _xy_last(receivers)
    reference, lo, hi, reach = _pass_range(rx - origin_x, ry - origin_y)
    opp_x, opp_y = _xy_last(opponents)
    return open_angles(origin_x, origin_y, reference, lo, hi, opp_x, opp_y, reach)[0].t()


def _pass_range(
    to_x: torch.Tensor, to_y: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """For passes along ``(to_x, to_y)`` (each ``[...]``): the direction to the receiver, the
    cone's bounds relative to it (deg) and the receiver's distance, ``(reference, lo, hi,
    reach)``."""
    cone = torch.full_like(to_x, PASS_CONE)
    return torch.atan2(to_y, to_x) * _DEG, -cone, cone, torch.hypot(to_x, to_y)


def goal_and_pass_angles(
    x: torch.Tensor,
    y: torch.Tensor,
    opponents_x: torch.Tensor,
    opponents_y: torch.Tensor,
    server: ServerParams | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`goal_opening_angle` of Q players and :func:`pass_opening_angle` from the first to
    each of the others, in one :func:`open_angles` pass (what the agent's features need).
    Batch-last, as :func:`open_angles`.

    Args:
        x, y: ``[Q, B]`` the passer first, then the receivers.
        opponents_x, opponents_y: ``[O, B]``.

    Returns:
        ``(goal [Q, B], pass [Q - 1, B], distance [O, Q, B])``: the goal opening angles, the
        pass opening angles and each opponent's distance from each player.
    """
    q = x.shape[0]
    centre, goal_lo, goal_hi = _goal_range(x, y, server or ServerParams())
    to_x, to_y = x[1:] - x[:1], y[1:] - y[:1]  # [Q - 1, B] passer to receivers
    reference, pass_lo, pass_hi, reach = _pass_range(to_x, to_y)
    everyone = torch.full_like(x, math.inf)  # goal angles: every opponent blocks
    angle, dist = open_angles(
        torch.cat((x, x[:1].expand_as(to_x))),  # [2Q - 1, B]: goal rows, then pass rows
        torch.cat((y, y[:1].expand_as(to_y))),
        torch.cat((centre, reference)),
        torch.cat((goal_lo, pass_lo)),
        torch.cat((goal_hi, pass_hi)),
        opponents_x,
        opponents_y,
        torch.cat((everyone, reach)),
    )
    return angle[:q], angle[q:], dist[:, :q]
