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
    "goal_opening_angle",
    "pass_opening_angle",
    "widest_gap",
]

BLOCK_RADIUS = 0.5425  # m, half-width of the cone an opponent blocks (HFO feature extractor)
PASS_CONE = 45.0  # deg, half-width of the cone searched for a pass
_DEG = 180.0 / math.pi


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
    frac = (1.0 - decay**k) / (1.0 - decay)  # [K]
    return pos.unsqueeze(-2) + vel.unsqueeze(-2) * frac[:, None]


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
    lo_, hi_ = lo.unsqueeze(-1), hi.unsqueeze(-1)
    start = torch.minimum(torch.maximum(block_lo, lo_), hi_)
    start = torch.where(block_lo > block_hi, hi_, start)  # an empty interval must not split a gap
    end = torch.minimum(torch.maximum(block_hi, start), hi_)
    start, order = start.sort(dim=-1)
    end = end.gather(-1, order)
    covered = torch.cummax(torch.cat((lo_, end), dim=-1), dim=-1).values  # [..., M + 1]
    gaps = (start - covered[..., :-1]).clamp_min(0.0)  # before each interval
    last = (hi - covered[..., -1]).clamp_min(0.0)
    return torch.maximum(gaps.amax(dim=-1), last) if gaps.shape[-1] else last


def _blocks(origin: torch.Tensor, opponents: torch.Tensor, reference: torch.Tensor):
    """Opponents' blocked intervals seen from ``origin``, relative to ``reference`` (deg).

    origin ``[..., Q, 2]``, opponents ``[..., O, 2]`` (broadcast against Q), reference ``[..., Q]``.
    Returns ``(lo, hi, dist)``, each ``[..., Q, O]``.
    """
    rel = opponents.unsqueeze(-3) - origin.unsqueeze(-2)  # [..., Q, O, 2]
    dist = torch.hypot(rel[..., 0], rel[..., 1])
    centre = wrap_deg(direction_deg(rel) - reference.unsqueeze(-1))
    half = torch.atan(BLOCK_RADIUS / dist.clamp_min(1e-6)) * _DEG
    return centre - half, centre + half, dist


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
    server = server or ServerParams()
    post = torch.tensor([server.goal_line_x, server.goal_half_width], device=points.device)
    top = direction_deg(post - points)  # [B, Q]
    bottom = direction_deg(post * torch.tensor([1.0, -1.0], device=points.device) - points)
    centre = direction_deg(torch.tensor([server.goal_line_x, 0.0], device=points.device) - points)
    lo, hi = wrap_deg(bottom - centre), wrap_deg(top - centre)
    block_lo, block_hi, _ = _blocks(points, opponents, centre)
    return widest_gap(torch.minimum(lo, hi), torch.maximum(lo, hi), block_lo, block_hi)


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
    origin = passer.unsqueeze(-2).expand_as(receivers)  # [B, T, 2]
    to_receiver = receivers - origin
    reference = direction_deg(to_receiver)  # [B, T]
    receiver_dist = torch.hypot(to_receiver[..., 0], to_receiver[..., 1])
    block_lo, block_hi, dist = _blocks(origin, opponents, reference)  # [B, T, O]
    nearer = dist < receiver_dist.unsqueeze(-1)
    block_lo = torch.where(nearer, block_lo, math.inf)  # an empty interval
    block_hi = torch.where(nearer, block_hi, -math.inf)
    cone = torch.full_like(reference, PASS_CONE)
    return widest_gap(-cone, cone, block_lo, block_hi)
