"""Scripted defense: a goalie and field defenders, in two presets like the paper's.

* **Goalie** -- stands between the ball and the goal centre, ``goalie_depth`` x the ball's
  distance out from the goal (at least 1 m, at most ``goalie_max_out``); charges the ball when it
  can reach it no later than the quickest attacker (+ ``goalie_courage`` cycles) inside the
  penalty area. It captures the ball as soon as it is within reach (the referee's rule).
* **Field defenders** -- the defender quickest to the ball chases it (two chase with
  ``double_press`` when an attacker holds the ball); the others mark the most dangerous attackers
  (nearest the goal first), ``mark_distance`` m goal-side of them; a defender left without an
  attacker to mark guards the space between the ball and the goal. Two cycles with the ball in
  reach capture it.

Presets: ``press`` (limited HFO; the paper's helios defense: tight marking, a courageous goalie)
and ``zonal`` (full HFO; the paper's agent2d defense: looser marking, a second presser).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import Intercept, Plan
from envs.hfo.state import WorldState

__all__ = ["DEFENSES", "DefenseStyle", "scripted_defense"]


@dataclass(frozen=True)
class DefenseStyle:
    """The defense's strength settings."""

    dash_power: float = 100.0  # strongest dash the defenders use
    mark_distance: float = 1.5  # m goal-side of the marked attacker
    double_press: bool = False  # a second defender presses an attacker holding the ball
    goalie_depth: float = 0.1  # fraction of the ball's distance the goalie comes out
    goalie_max_out: float = 4.0  # m, furthest the goalie stands off its line
    goalie_courage: float = 1.0  # cycles of head start it concedes and still charges


DEFENSES: dict[str, DefenseStyle] = {
    # dash power 92: with v2's contested-ball rule (a ball both sides reach counts for the
    # defense) an all-scripted 2v2 team scored 0.30 (0.19 at full power); after v3's shot fix
    # it scores 0.36 (``plastic sanity``, 2,000 episodes)
    "press": DefenseStyle(dash_power=92.0, mark_distance=1.5, goalie_courage=1.0),
    "zonal": DefenseStyle(
        dash_power=75.0, mark_distance=2.5, double_press=True, goalie_courage=0.0
    ),
}


def scripted_defense(
    state: WorldState, style: DefenseStyle, icpt: Intercept, server: ServerParams
) -> Plan:
    """The ``[B, n_def]`` plan of the goalie (column 0) and the field defenders."""
    n_off, n_def = state.num_offense, state.num_defense
    if n_def == 0:
        empty = state.pos.new_zeros(state.batch_size, 0)
        return Plan(state.pos.new_zeros(state.batch_size, 0, 2), empty, empty)
    ball = state.ball_pos  # [B, 2]
    dev = ball.device
    goal = torch.tensor([server.goal_line_x, 0.0], device=dev)
    cycles = icpt.cycles[:, n_off:]  # [B, n_def]
    attacker_cycles = icpt.cycles[:, :n_off].amin(dim=1)  # [B]

    # goalie: between ball and goal, charging balls it gets to first
    to_ball = ball - goal
    out = (style.goalie_depth * vec_norm(to_ball)).clamp(1.0, style.goalie_max_out)
    guard = goal + to_ball / vec_norm(to_ball).clamp_min(1e-6)[:, None] * out[:, None]
    point = icpt.point[:, n_off]
    in_box = (point[:, 0] > server.goal_line_x - server.penalty_area_length) & (
        point[:, 1].abs() < server.penalty_area_width / 2
    )
    charge = in_box & (cycles[:, 0] <= attacker_cycles + style.goalie_courage)
    targets = [torch.where(charge[:, None], point, guard)]
    tolerance = [torch.where(charge, 0.2, 0.5)]

    if n_def > 1:
        field_targets, field_chase = _field_defenders(state, style, icpt, cycles[:, 1:], server)
        targets.append(field_targets)
        tolerance.append(torch.where(field_chase, 0.2, 0.7))
    target = torch.cat([targets[0][:, None], *targets[1:]], dim=1)  # [B, n_def, 2]
    tol = torch.cat([tolerance[0][:, None], *tolerance[1:]], dim=1)
    return Plan(target, tol, torch.full_like(tol, style.dash_power))


def _field_defenders(
    state: WorldState,
    style: DefenseStyle,
    icpt: Intercept,
    cycles: torch.Tensor,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Targets ``[B, F, 2]`` and chase flags ``[B, F]`` of the F field defenders."""
    n_off = state.num_offense
    ball = state.ball_pos
    dev = ball.device
    goal = torch.tensor([server.goal_line_x, 0.0], device=dev)
    n_field = cycles.shape[1]
    attackers = state.player_pos[:, :n_off]  # [B, n_off, 2]

    order = cycles.argsort(dim=1)  # defenders by how fast they reach the ball
    rank = order.argsort(dim=1)  # [B, F] each defender's place in that order
    held = (vec_norm(attackers - ball[:, None]) <= server.kickable_area).any(dim=1)  # [B]
    pressers = 1 + (held & style.double_press).long()  # [B]
    chase = rank < pressers[:, None]

    # markers: the m-th non-chasing defender marks the m-th most dangerous attacker that does not
    # hold the ball
    holder = vec_norm(attackers - ball[:, None]) <= server.kickable_area  # [B, n_off]
    danger = vec_norm(attackers - goal) + holder * 1e3  # holders last
    threat = danger.argsort(dim=1)  # [B, n_off] attackers, most dangerous first
    marker_rank = (rank - pressers[:, None]).clamp_min(0)  # [B, F]
    has_mate = marker_rank < (n_off - holder.sum(dim=1, keepdim=True))
    which = threat.gather(1, marker_rank.clamp(max=n_off - 1))  # [B, F]
    marked = attackers.gather(1, which[..., None].expand(-1, -1, 2))  # [B, F, 2]
    goal_side = goal - marked
    mark = marked + goal_side / vec_norm(goal_side).clamp_min(1e-6)[..., None] * style.mark_distance
    # spare defenders guard the way from the ball to the goal, further back the later they come
    spare = torch.arange(n_field, device=dev)[None].float()
    line = goal - ball
    guard = ball[:, None] + line[:, None] * (0.45 + 0.1 * spare)[..., None]
    target = torch.where(has_mate[..., None], mark, guard)
    target = torch.where(chase[..., None], icpt.point[:, n_off + 1 :], target)
    return target, chase


def defense_from_name(name: str) -> DefenseStyle:
    if name not in DEFENSES:
        raise ValueError(f"unknown defense {name!r}; allowed: {sorted(DEFENSES)}")
    return DEFENSES[name]


def style_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(DefenseStyle)]
