"""The ball holder's decision: shoot, pass, dribble or hold the ball.

A holder without an intent weighs three kinds of kick candidates, all evaluated in one
:func:`~envs.hfo.skills.kick_margins` call (how many cycles the ball beats every defender by):

* **shots** at :data:`SHOT_TARGETS` points across the goal mouth, at :data:`SHOT_SPEED`;
* **passes** to every other attacker, led by ``pass_lead`` cycles of its motion and arriving at
  ``pass_arrival`` m/cycle;
* **dribbles** ``dribble_length`` m ahead in each of :data:`DRIBBLE_TURNS` off the goal direction.

* with the ``return_pass`` convention, the **wall pass**: straight back to the player whose pass
  it has just received, aimed :data:`RETURN_LEAD` m ahead of that player towards the goal.

Then, by priority: shoot (within ``shoot_range`` and ``shoot_safety``) > a wall pass that beats
every defender > pass under pressure (an opponent within ``pass_pressure`` m) > dribble > pass >
a desperate shot near the goal > under pressure, the less risky of the best pass and the best
dribble > hold the ball. The rule knobs of :mod:`~envs.hfo.behaviors.offense.style` switch parts
of this off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from envs.hfo.behaviors.memory import Intent
from envs.hfo.behaviors.offense.formations import home_positions
from envs.hfo.behaviors.offense.style import OffenseStyle, style_param
from envs.hfo.geometry import direction_deg
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import (
    SAFE_ENOUGH,
    goal_mouth_targets,
    kick_margins,
    kick_speed_for_arrival,
    safest_shot,
)
from envs.hfo.state import WorldState

__all__ = ["DRIBBLE_TURNS", "SHOT_SPEED", "SHOT_TARGETS", "decide"]

SHOT_TARGETS = 9  # points across the goal mouth
SHOT_SPEED = 2.7  # m/cycle, the strongest one-kick shot
GOAL_SIDE_INSET = 0.7  # m, shot targets (on the goal line) stay this far inside the posts
DRIBBLE_TURNS = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0)  # deg off the goal direction
MIN_DRIBBLE_LENGTH = 2.0  # m, the shortest dribble kick (a forced dribble of a non-dribbler)
DRIBBLE_PACE = 0.9  # m/cycle: a dribble's ball should take length / pace + 1 cycles
DRIBBLER = 0.5  # m: a style with a longer dribble_length dribbles by choice
DRIBBLE_SAFETY_WEIGHT = 0.05  # score per cycle of margin, beside cos(turn) for the direction
MIN_PASS_DIST = 3.0  # m, a shorter pass is not made by choice
BEHIND_SLACK = 1.0  # m, a "forward" pass may end this far behind the holder
OPENNESS_CAP = 10.0  # cycles of margin beyond which a pass is no more open
PROGRESS_SCALE = 20.0  # m of progress towards the goal worth as much as full openness
MIN_PRESSURE = 2.5  # m, an opponent this close presses whatever pass_pressure says
DESPERATE_RANGE = 1.3  # x shoot_range: a pressed holder this near the goal may shoot anyway
LINE_MARGIN = 3.0  # m, a kick target stays this far inside the half field's lines
RETURN_LEAD = 5.0  # m, a wall pass leads its receiver this far towards the goal


def decide(
    b: torch.Tensor,
    p: torch.Tensor,
    state: WorldState,
    params: torch.Tensor,
    server: ServerParams,
    passer: torch.Tensor | None = None,
    first_role: int = 0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Decisions of the H holders (episode ``b`` ``[H]``, offense player ``p`` ``[H]``) without an
    intent, by their styles (``params`` ``[B, S]`` per episode or ``[B, n_off, S]`` per player).
    ``passer`` (``[H]``, -1: none) is who made the pass in play, for wall passes; ``first_role``
    the role offense player 0 plays (1: a team without role 0).

    Returns ``(intent [H], target [H, 2], speed [H], pass_to [H])`` (``pass_to`` is the holder
    itself unless it passes).
    """
    n_off = state.num_offense
    style = params[b] if params.dim() == 2 else params[b, p]  # [H, S]
    if n_off == 1:
        style = _lone_holder(style)
    ball = state.ball_pos[b]  # [H, 2]
    me = state.player_pos[b, p]  # [H, 2]
    opponents = state.player_pos[b, n_off:]  # [H, O, 2]
    H, dev = b.shape[0], b.device
    goal = torch.tensor([server.goal_line_x, 0.0], device=dev)
    goal_dist = vec_norm(goal - ball)  # [H]

    goal_mouth = goal_mouth_targets(SHOT_TARGETS, GOAL_SIDE_INSET, server, dev)  # [C, 2]
    shots = goal_mouth.expand(H, -1, -1)  # [H, C, 2]
    shot_speed = torch.full((H, SHOT_TARGETS), SHOT_SPEED, device=dev)
    mates, mates_vel = state.player_pos[b, :n_off], state.player_vel[b, :n_off]  # [H, n_off, 2]
    passes = _pass_candidates(style, ball, mates, mates_vel, server)
    if first_role == 0:
        passes = _to_role0_home(style, ball, passes, server)
    drib, drib_speed, length = _dribble_candidates(style, ball, goal, server)
    passer = torch.full_like(p, -1) if passer is None else passer
    back, back_speed = _wall_pass(style, ball, mates, passer, goal, server)
    margins = kick_margins(
        ball,
        torch.cat((shots, passes.lead, drib, back[:, None]), dim=1),
        torch.cat((shot_speed, passes.speed, drib_speed, back_speed[:, None]), dim=1),
        opponents,
        server,
    )
    shot_margin, pass_margin, drib_margin, back_margin = margins.split(
        [SHOT_TARGETS, n_off, len(DRIBBLE_TURNS), 1], dim=1
    )
    wall = (style_param(style, "return_pass") > 0.5) & (passer >= 0) & (passer != p)
    wall &= (back_margin[:, 0] < 0) & _inside(back, server)

    best_shot = safest_shot(shot_margin, goal_mouth[:, 1])  # [H]
    can_shoot = (goal_dist <= style_param(style, "shoot_range")) & (
        shot_margin.amin(dim=1) <= -style_param(style, "shoot_safety")
    )
    passable = _passable(style, p, me, passes.lead, server)  # [H, n_off]
    can_pass, best_pass, any_pass = _choose_pass(
        style, me, goal, goal_dist, passes, passable, pass_margin
    )
    can_dribble, best_drib, any_drib = _choose_dribble(style, drib, drib_margin, server)

    if opponents.shape[1]:
        opp_dist = vec_norm(opponents - me[:, None]).amin(dim=1)
    else:
        opp_dist = torch.full_like(goal_dist, math.inf)
    pressed = opp_dist < torch.maximum(
        style_param(style, "pass_pressure"), torch.full_like(goal_dist, MIN_PRESSURE)
    )
    desperate = (goal_dist < DESPERATE_RANGE * style_param(style, "shoot_range")) & pressed
    best_pass = torch.where(can_pass, best_pass, any_pass.indices)
    best_drib = torch.where(can_dribble, best_drib, any_drib.indices)
    rows = torch.arange(H, device=dev)
    pass_target = passes.lead[rows, best_pass]  # [H, 2]
    pressure_pass = (style_param(style, "no_pressure_pass") < 0.5) & (
        (style_param(style, "pressure_pass_forward") < 0.5)
        | (pass_target[:, 0] >= me[:, 0] - BEHIND_SLACK)
    )

    # priorities, lowest first: each rule overrides the ones above it
    least_risk = torch.where(
        any_pass.values <= any_drib.values, int(Intent.PASS), int(Intent.DRIBBLE)
    )
    intent = torch.full((H,), int(Intent.NONE), dtype=torch.long, device=dev)
    options = (any_pass.values < math.inf) | (any_drib.values < math.inf)
    intent = torch.where(pressed & options, least_risk, intent)
    intent = torch.where(desperate, int(Intent.SHOOT), intent)
    intent = torch.where(can_pass, int(Intent.PASS), intent)
    intent = torch.where(can_dribble, int(Intent.DRIBBLE), intent)
    intent = torch.where(can_pass & pressed & pressure_pass, int(Intent.PASS), intent)
    intent = torch.where(wall, int(Intent.PASS), intent)
    intent = torch.where(can_shoot, int(Intent.SHOOT), intent)
    wall &= ~can_shoot

    target = torch.where(
        (intent == Intent.PASS)[:, None],
        torch.where(wall[:, None], back, pass_target),
        torch.where(
            (intent == Intent.DRIBBLE)[:, None], drib[rows, best_drib], shots[rows, best_shot]
        ),
    )
    speed = torch.where(
        intent == Intent.PASS,
        torch.where(wall, back_speed, passes.speed[rows, best_pass]),
        torch.where(
            intent == Intent.DRIBBLE, drib_speed[:, 0], torch.full_like(length, SHOT_SPEED)
        ),
    )
    pass_to = torch.where(intent == Intent.PASS, torch.where(wall, passer, best_pass), p)
    return intent, target, speed, pass_to


def _wall_pass(
    style: torch.Tensor,
    ball: torch.Tensor,
    mates: torch.Tensor,
    passer: torch.Tensor,
    goal: torch.Tensor,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The wall pass back to ``passer`` (``[H]``; -1: none, then a dummy at the ball):
    ``(target [H, 2], speed [H])``, :data:`RETURN_LEAD` m from the passer towards the goal."""
    rows = torch.arange(ball.shape[0], device=ball.device)
    at = mates[rows, passer.clamp_min(0)]  # [H, 2]
    to_goal = goal - at
    target = at + RETURN_LEAD * to_goal / vec_norm(to_goal).clamp_min(1e-6)[:, None]
    target = torch.where((passer >= 0)[:, None], target, ball)
    dist = vec_norm(target - ball)
    speed = kick_speed_for_arrival(dist, style_param(style, "pass_arrival"), server)
    return target, speed


@dataclass(frozen=True)
class _Passes:
    """A pass to every attacker of H holders' teams (the holder's own column included)."""

    lead: torch.Tensor  # [H, n_off, 2] m, where each pass is aimed
    dist: torch.Tensor  # [H, n_off] m from the ball
    speed: torch.Tensor  # [H, n_off] m/cycle, the kick that arrives at the style's pass_arrival


def _pass_candidates(
    style: torch.Tensor,
    ball: torch.Tensor,
    mates: torch.Tensor,
    mates_vel: torch.Tensor,
    server: ServerParams,
) -> _Passes:
    """Passes to ``mates`` (``[H, n_off, 2]``, moving at ``mates_vel``), led by their motion."""
    lead = mates + mates_vel * style_param(style, "pass_lead")[:, None, None] / server.player_decay
    dist = vec_norm(lead - ball[:, None])
    speed = kick_speed_for_arrival(dist, style_param(style, "pass_arrival")[:, None], server)
    return _Passes(lead, dist, speed)


def _to_role0_home(
    style: torch.Tensor, ball: torch.Tensor, passes: _Passes, server: ServerParams
) -> _Passes:
    """``passes`` with the pass to role 0 (offense player 0) aimed at role 0's home position in
    the holder's formation table where its style has the ``pass_to_home`` knob on (and a table:
    the lane formula has no homes)."""
    table = style_param(style, "formation_table")  # [H]
    home = (style_param(style, "pass_to_home") > 0.5) & (table >= 0)  # [H]
    if not bool(home.any()):
        return passes
    spot = home_positions(table.long()[:, None], ball, 1)[:, 0]  # [H, 2]
    lead = passes.lead.clone()
    lead[:, 0] = torch.where(home[:, None], spot, lead[:, 0])
    dist = vec_norm(lead - ball[:, None])
    speed = kick_speed_for_arrival(dist, style_param(style, "pass_arrival")[:, None], server)
    return _Passes(lead, dist, speed)


def _dribble_candidates(
    style: torch.Tensor, ball: torch.Tensor, goal: torch.Tensor, server: ServerParams
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Dribble kicks ``dribble_length`` (at least :data:`MIN_DRIBBLE_LENGTH`) ahead in each of
    :data:`DRIBBLE_TURNS` off the goal direction: ``(target [H, D, 2], speed [H, D],
    length [H])``."""
    length = style_param(style, "dribble_length").clamp_min(MIN_DRIBBLE_LENGTH)  # [H]
    goal_dir = direction_deg(goal - ball)
    turns = torch.tensor(DRIBBLE_TURNS, device=ball.device)
    dirs = torch.deg2rad(goal_dir[:, None] + turns)  # [H, D]
    drib = ball[:, None] + torch.stack((dirs.cos(), dirs.sin()), -1) * length[:, None, None]
    drib_cycles = length / DRIBBLE_PACE + 1.0
    drib_speed = length * (1 - server.ball_decay) / (1 - server.ball_decay**drib_cycles)
    return drib, drib_speed[:, None].expand(-1, len(DRIBBLE_TURNS)), length


def _passable(
    style: torch.Tensor,
    p: torch.Tensor,
    me: torch.Tensor,
    lead: torch.Tensor,
    server: ServerParams,
) -> torch.Tensor:
    """``[H, n_off]`` bool: the passes the rules allow at all, safe or not (to another attacker,
    forward for ``forward_only`` styles, within ``pass_reach`` and beyond ``pass_min_dist``,
    inside the field, and not barred by a knob: ``unpassed_player``, ``pass_only_to``)."""
    lanes = torch.arange(lead.shape[1], device=lead.device)[None]  # [1, n_off]
    barred = (lanes == p[:, None]) | (lanes == style_param(style, "unpassed_player")[:, None])
    only = style_param(style, "pass_only_to")[:, None]  # [H, 1]
    barred |= (only >= 0) & (lanes != only)
    forward_ok = (lead[..., 0] >= me[:, None, 0] - BEHIND_SLACK) | (
        style_param(style, "forward_only")[:, None] < 0.5
    )
    allowed = (style_param(style, "no_passes") < 0.5)[:, None]
    reach = style_param(style, "pass_reach")[:, None]  # [H, 1]
    dist = vec_norm(lead - me[:, None])
    in_reach = ((reach <= 0) | (dist <= reach)) & (
        dist >= style_param(style, "pass_min_dist")[:, None]
    )
    return ~barred & forward_ok & _inside(lead, server) & allowed & in_reach


def _choose_pass(
    style: torch.Tensor,
    me: torch.Tensor,
    goal: torch.Tensor,
    goal_dist: torch.Tensor,
    passes: _Passes,
    passable: torch.Tensor,
    margin: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.return_types.min]:
    """The best safe pass: ``(can_pass [H], best [H], least risky passable pass (values,
    indices))``; passes are scored by openness and progress, weighted by ``prefer_open``."""
    ok = passable & (margin <= -style_param(style, "pass_safety")[:, None])
    ok &= passes.dist > MIN_PASS_DIST
    gain = style_param(style, "pass_gain_min")[:, None]  # [H, 1]
    ok &= (gain <= 0.0) | (vec_norm(goal - passes.lead) < goal_dist[:, None] - gain)
    openness = (-margin).clamp(max=OPENNESS_CAP) / OPENNESS_CAP
    progress = (passes.lead[..., 0] - me[:, None, 0]) / PROGRESS_SCALE
    w = style_param(style, "prefer_open")[:, None]
    score = torch.where(ok, w * openness + (1 - w) * progress, -math.inf)
    best_score, best = score.max(dim=1)
    any_pass = torch.where(passable, margin, math.inf).min(dim=1)
    return best_score > -math.inf, best, any_pass


_DRIBBLE_LENGTH = OffenseStyle.field_names().index("dribble_length")


def _lone_holder(style: torch.Tensor) -> torch.Tensor:
    """``[H, S]`` style rows of holders without a teammate -> the same with ``dribble_length``
    raised to the ``lone_dribble`` knob (off, 0, leaves it: a dribble length is never
    negative)."""
    style = style.clone()
    lone = style_param(style, "lone_dribble")  # [H]
    style[:, _DRIBBLE_LENGTH] = torch.maximum(style[:, _DRIBBLE_LENGTH], lone)
    return style


def _choose_dribble(
    style: torch.Tensor, drib: torch.Tensor, margin: torch.Tensor, server: ServerParams
) -> tuple[torch.Tensor, torch.Tensor, torch.return_types.min]:
    """The best safe dribble: ``(can_dribble [H], best [H], least risky dribble inside the field
    (values, indices))``; dribbles are scored by how goalward they go, then how safe."""
    ok = _inside(drib, server)
    safe = ok & (margin <= -style_param(style, "dribble_safety")[:, None])
    safety = (-margin).clamp(max=SAFE_ENOUGH)  # beyond it, safer is no better
    turns = torch.tensor(DRIBBLE_TURNS, device=drib.device)
    score = torch.where(
        safe, torch.cos(torch.deg2rad(turns)) + DRIBBLE_SAFETY_WEIGHT * safety, -math.inf
    )
    best_score, best = score.max(dim=1)
    can_dribble = (best_score > -math.inf) & (style_param(style, "dribble_length") > DRIBBLER)
    return can_dribble, best, torch.where(ok, margin, math.inf).min(dim=1)


def _inside(points: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """``[..., 2]`` -> ``[...]``: a kick target safely inside the half field (clear of the
    midline, the touchlines and the goal line, where a ball that rolls on goes out)."""
    x, y = points[..., 0], points[..., 1]
    return (
        (x > LINE_MARGIN)
        & (x < server.goal_line_x - LINE_MARGIN)
        & (y.abs() < server.pitch_width / 2 - LINE_MARGIN)
    )
