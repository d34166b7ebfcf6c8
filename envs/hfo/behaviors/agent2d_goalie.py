"""agent2d's goalie: where HFO's goalie stands, when it goes for the ball, and how hard it runs.

HFO's defense goalie plays agent2d's ``RoleGoalie`` (LARG/HFO ``src/role_goalie.cpp``): catch a
catchable ball in its area, clear a kickable one, else ``Bhv_GoalieChaseBall`` when
:func:`chase_situation` holds and ``Bhv_GoalieBasicMove`` otherwise. The catch and the tackle
are the defense's :func:`~envs.hfo.behaviors.defense.challenges`; this module is the movement:

* **Where it stands** (:func:`basic_move_point`, ``Bhv_GoalieBasicMove::getTargetPoint``):
  :data:`BASE_MOVE_DEPTH` m off its goal line, on the line from the ball (where it will be) to a
  point :data:`BASE_POINT_BEHIND` m behind the goal centre, at most ``goal half width - 0.5``
  from the centre; at the near post (:data:`DANGER_MOVE_DEPTH` m out) when the ball is wide of
  it at a sharp angle, inside the post when the ball is near the goal line; and, with an
  attacker on the ball within :data:`DANGER_DEPTH` m of the goal, at the depth it has instead of
  back on its line, but at least :data:`BLOCK_DEPTH` m goal-side of that attacker
  (``doMoveForDangerousState``).
* **When it goes for the ball** (:func:`chase_situation`,
  ``Bhv_GoalieChaseBall::is_ball_chase_situation``): a ball about to be within 8 m of its goal
  unless an attacker gets there much sooner, a shot it reaches first (:func:`shot_moving`), or
  an intercept point inside its penalty area that no attacker is much nearer to. It then
  intercepts (``Body_Intercept``).
* **How hard it runs to its point** (:func:`basic_dash_power`,
  ``Bhv_GoalieBasicMove::getBasicDashPower``): full power when more than 3 m off its depth or
  the ball is in its penalty area's middle, else about the stamina it recovers per cycle.

Where this departs from agent2d (env v9 plays it so; each changes episodes, so a fix is a new env
version):

* the goalie heads for its whole point; agent2d's turns its body sideways to shuffle along its
  line, and corrects its depth only when no attacker has the ball and none reaches it within 4
  cycles, or the ball is 18 m or more away (``doCorrectX``);
* the block rule holds the goalie's depth whenever it applies; agent2d's moves to the block
  point only while the goalie is off it in y (by ``max(0.5, 0.08 x`` its distance to the ball),
  ``doGoToMovePoint``) and otherwise runs back to its line at full power, and it looks at the
  deep-cross and stop-at-point branches first (``doPrepareDeepCross``, ``doStopAtMovePoint``);
* :func:`shot_moving` leaves out the source's test that the ball moves at least about 6 deg
  off parallel to the goal line (``ball_line.getB() > 0.1``), beside its ``|vx| >= 0.1``;
* the chase's defend-line branch for balls that pass it outside its area: it intercepts
  instead;
* every power is capped at the defense's ``dash_power`` (88 in ``press``, 75 in ``zonal``), as
  the old goalie's was; agent2d's goalie runs at up to 100.

agent2d's frame has the own goal at x = -52.5; here the goalie defends the goal at x =
+``goal_line_x``, so every x of the source is a depth ``goal_line_x - x`` here.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import Intercept
from envs.hfo.state import WorldState

__all__ = ["basic_dash_power", "basic_move_point", "chase_situation", "goalie_plan", "shot_moving"]

BASE_MOVE_DEPTH = 2.7  # m off the goal line (base_move_x = -49.8)
DANGER_MOVE_DEPTH = 1.0  # m, at the near post (danger_move_x = -51.5)
BASE_POINT_BEHIND = 7.0  # m behind the goal centre the guarding line runs to (x_back)
BALL_PREDICT_CYCLES = 5  # cycles of the ball's roll it stands for (ball_pred_cycle)
Y_BUFFER = 0.5  # m inside the posts it stays (y_buf)
POLE_ANGLE = 50.0  # deg: the ball this near the goal line's direction, seen from the post
BLOCK_DEPTH = 2.5  # m goal-side of an attacker on the ball near the goal
DANGER_DEPTH = 11.0  # m: doMoveForDangerousState looks at balls this near the goal line
CHASE_DEPTH = 8.0  # m: is_ball_chase_situation's very dangerous area


class _Near(NamedTuple):
    """Who has the ball in reach, from every player's distance to it (computed once a cycle)."""

    dist: torch.Tensor  # [B, P] m, each player's distance to the ball
    attacker: torch.Tensor  # [B] bool, an attacker has the ball in kickable reach
    defender: torch.Tensor  # [B] bool, a field defender has (the goalie not counted)
    anyone: torch.Tensor  # [B] bool, any player has


def _near(state: WorldState, server: ServerParams) -> _Near:
    n_off = state.num_offense
    dist = vec_norm(state.player_pos - state.ball_pos[:, None])
    kick = dist <= server.kickable_area
    attacker, defender = kick[:, :n_off].any(dim=1), kick[:, n_off + 1 :].any(dim=1)
    return _Near(dist, attacker, defender, attacker | defender | kick[:, n_off])


def _roll(pos: torch.Tensor, vel: torch.Tensor, steps: torch.Tensor, decay: float):
    """The ball's noiseless position ``steps`` ``[B]`` cycles on from ``pos`` with ``vel``."""
    return pos + vel * ((1.0 - decay**steps) / (1.0 - decay))[:, None]


def basic_move_point(
    state: WorldState, icpt: Intercept, server: ServerParams, near: _Near | None = None
) -> torch.Tensor:
    """``[B, 2]``: where ``Bhv_GoalieBasicMove`` stands (``getTargetPoint``, then the block point
    of ``doMoveForDangerousState``)."""
    n_off, line = state.num_offense, server.goal_line_x
    half = server.goal_half_width
    ball, vel = state.ball_pos, state.ball_vel
    near = _near(state, server) if near is None else near
    attacker_kick, defender_kick = near.attacker, near.defender
    opp_min = icpt.cycles[:, :n_off].amin(dim=1)  # [B]
    mate_min = icpt.cycles[:, n_off + 1 :].amin(dim=1) if state.num_defense > 1 else opp_min
    reach = torch.where(attacker_kick | defender_kick, 0.0, torch.minimum(opp_min, mate_min))
    base = _roll(ball, vel, reach, server.ball_decay)  # [B, 2]
    depth = line - base[:, 0]
    side = torch.where(base[:, 1] >= 0, 1.0, -1.0)

    # the ball wide of a post at a sharp angle: stand at that post
    wide = base[:, 1].abs() - half
    pole = (wide > 3.0) & (depth > 0) & (depth < math.tan(math.radians(POLE_ANGLE)) * wide)
    # the ball near the goal line, wide of the goal: inside the near post
    by_line = (depth < 8.0) & (base[:, 1].abs() > half + 2.0)

    # otherwise on the line from where the ball will be to a point behind the goal centre
    steps = torch.where(attacker_kick, 0.0, opp_min.clamp(max=BALL_PREDICT_CYCLES))
    point = _roll(base, vel, steps, server.ball_decay)
    point_depth = (line - point[:, 0]).clamp_min(-BASE_POINT_BEHIND + 0.1)
    guard_y = (
        point[:, 1] * (BASE_MOVE_DEPTH + BASE_POINT_BEHIND) / (point_depth + BASE_POINT_BEHIND)
    )
    guard_y = guard_y.clamp(-(half - Y_BUFFER), half - Y_BUFFER)

    x = torch.full_like(guard_y, line - BASE_MOVE_DEPTH)
    y = torch.where(by_line, side * (half - 0.1), guard_y)
    x = torch.where(pole, line - DANGER_MOVE_DEPTH, x)
    y = torch.where(pole, side * (half + 0.001), y)
    target = torch.stack((x, y), dim=1)

    # an attacker on the ball right in front of the goal: hold the depth it has (no further out
    # than 2.5 m goal-side of the attacker) rather than go back to the line
    goalie = state.player_pos[:, n_off]
    ahead = ball + vel
    attackers = state.player_pos[:, :n_off]
    gap, nearest = near.dist[:, :n_off].min(dim=1)  # [B]
    danger = (
        ((target[:, 0] - goalie[:, 0]).abs() > 0.5)
        & (line - ahead[:, 0] < DANGER_DEPTH)
        & (ahead[:, 1].abs() < half + 1.0)
        & (gap < 2.0)
    )
    attacker_x = attackers.gather(1, nearest[:, None, None].expand(-1, 1, 2))[:, 0, 0]
    block_x = torch.maximum(attacker_x + BLOCK_DEPTH, goalie[:, 0])  # no further out than it is
    block = torch.stack((block_x, target[:, 1]), dim=1)
    return torch.where(danger[:, None], block, target)


def shot_moving(
    state: WorldState, server: ServerParams, near: _Near | None = None
) -> torch.Tensor:  # [B] bool
    """``Bhv_GoalieChaseBall::is_ball_shoot_moving``: a free ball rolling into the goal from
    near it (or lying just in front of it)."""
    n_off, line, half = state.num_offense, server.goal_line_x, server.goal_half_width
    ball, vel = state.ball_pos, state.ball_vel
    depth = line - ball[:, 0]
    near = _near(state, server) if near is None else near
    close = (near.dist[:, n_off] <= 30.0) & (depth <= 18.0) & ~near.anyone
    still = vel[:, 0].abs() < 0.1
    resting = (depth < 6.5) & (ball[:, 1].abs() < half + 2.0)
    at_line = ball[:, 1] + vel[:, 1] * (line - ball[:, 0]) / torch.where(still, 1.0, vel[:, 0])
    end_depth = line - (ball[:, 0] + vel[:, 0] / (1.0 - server.ball_decay))
    rolling_in = (
        (at_line.abs() < half + 2.0)
        & (depth < 12.5)
        & (ball[:, 1].abs() < 15.0)
        & (vec_norm(vel) > 0.5)
        & (end_depth < 2.0)
    )
    return close & torch.where(still, resting, rolling_in)


def chase_situation(
    state: WorldState, icpt: Intercept, server: ServerParams, near: _Near | None = None
) -> torch.Tensor:
    """``[B]`` bool: ``Bhv_GoalieChaseBall::is_ball_chase_situation`` (play on)."""
    n_off, line, half = state.num_offense, server.goal_line_x, server.goal_half_width
    ball = state.ball_pos
    goalie = state.player_pos[:, n_off]
    self_min = icpt.cycles[:, n_off]
    opp_min = icpt.cycles[:, :n_off].amin(dim=1)
    near = _near(state, server) if near is None else near
    attacker_kick, defender_kick, ball_dist = near.attacker, near.defender, near.dist[:, n_off]

    ahead = ball + state.ball_vel
    very_dangerous = (line - ahead[:, 0] < CHASE_DEPTH) & (ahead[:, 1].abs() < half + 3.0)
    close = (ball_dist < 3.0) & (self_min <= 3)
    outrun = (self_min > opp_min + 3) & (opp_min < 7)
    in_danger = ~defender_kick & (close | ~outrun)

    point = icpt.point[:, n_off]  # where the goalie meets the ball
    pen_thr = 0.1 * ball_dist + 1.0
    in_area = (point[:, 1].abs() <= server.penalty_area_width / 2 - pen_thr) & (
        line - point[:, 0] <= server.penalty_area_length - pen_thr
    )
    ours = defender_kick & ~attacker_kick
    mine = vec_norm(goalie - point)
    theirs = vec_norm(state.player_pos[:, :n_off] - point[:, None]).amin(dim=1)
    catchable = in_area & ~ours & (opp_min > self_min - 2) & (theirs >= mine - 2.0)

    shot = shot_moving(state, server, near) & (self_min < opp_min)
    return torch.where(very_dangerous, in_danger, shot | catchable)


def basic_dash_power(
    state: WorldState, icpt: Intercept, target: torch.Tensor, server: ServerParams
) -> torch.Tensor:
    """``[B]``: the dash power ``Bhv_GoalieBasicMove::getBasicDashPower`` goes to ``target``
    ``[B, 2]`` with."""
    n_off, line = state.num_offense, server.goal_line_x
    ball, vel = state.ball_pos, state.ball_vel
    goalie = state.player_pos[:, n_off]
    stamina = state.stamina[:, n_off]
    inc = server.stamina_inc_max * state.recovery[:, n_off]
    full = torch.full_like(inc, server.max_power)
    depth = line - ball[:, 0]
    opp_min = icpt.cycles[:, :n_off].amin(dim=1)

    far = torch.where(stamina < 0.9 * server.stamina_max, 0.5 * inc, inc)  # ball beyond 30 m
    # the ball 30-36 m out (short of the penalty area's line)
    middle = torch.where(stamina < 0.7 * server.stamina_max, 0.7 * inc, 0.6 * full)
    middle = torch.where(opp_min <= 3, full, middle)
    middle = torch.where(vel[:, 0] < -1.0, 0.5 * inc, middle)  # rolling away from the goal
    middle = torch.where(ball[:, 1].abs() > 20.0, inc, middle)
    # the ball level with the penalty area
    opposite = ball[:, 1] * goalie[:, 1] < 0.0
    box = torch.where((ball[:, 1].abs() < 15.0) | opposite, full, inc)

    # agent2d's bands: the ball beyond x = -30, beyond the penalty area's line (-36), inside it
    power = torch.where(
        depth > server.goal_line_x - 30.0,
        far,
        torch.where(depth > server.penalty_area_length, middle, box),
    )
    return torch.where((goalie[:, 0] - target[:, 0]).abs() > 3.0, full, power)


def goalie_plan(
    state: WorldState, icpt: Intercept, server: ServerParams, max_power: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The goalie's ``(target [B, 2], tolerance [B], dash power [B])``: intercept at full power in
    a chase situation, else go to the basic move point, stopping within ``max(0.5, 0.1 x`` its
    distance to the ball) (``doStopAtMovePoint``). Powers are capped at ``max_power``."""
    n_off = state.num_offense
    near = _near(state, server)
    chase = chase_situation(state, icpt, server, near)
    stand = basic_move_point(state, icpt, server, near)
    target = torch.where(chase[:, None], icpt.point[:, n_off], stand)
    tolerance = torch.where(chase, 0.2, (0.1 * near.dist[:, n_off]).clamp_min(0.5))
    power = torch.where(chase, server.max_power, basic_dash_power(state, icpt, stand, server))
    return target, tolerance, power.clamp(max=max_power)
