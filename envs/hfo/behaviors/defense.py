"""Scripted defense: a goalie and field defenders, in two presets like the paper's.

* **Goalie** -- by ``goalie_scheme``: ``"agent2d"`` (both presets) stands and charges as
  agent2d's goalie does (:mod:`~envs.hfo.behaviors.agent2d_goalie`); ``"guard"`` stands between
  the ball and the goal centre, ``goalie_depth`` x the ball's distance out from the goal (at
  least 1 m, at most ``goalie_max_out``), and charges the ball when it can reach it no later
  than the quickest attacker (+ ``goalie_courage`` cycles) inside the penalty area. Either
  captures the ball as soon as it is within reach (the referee's rule). It catches a ball
  within ``catchable area - 0.05`` m inside its penalty area (less 1 m a side) when no catch
  ban runs (agent2d ``RoleGoalie::execute``), and otherwise tackles as the field defenders do
  with its own threshold (agent2d ``Bhv_GoalieBasicMove``: ``Bhv_BasicTackle(0.8, 90)``).
* **Field defenders** -- the defender quickest to the ball chases it (two chase with
  ``double_press`` when an attacker holds the ball); the others mark the most dangerous attackers
  (nearest the goal first), ``mark_distance`` m goal-side of them; a defender left without an
  attacker to mark guards the space between the ball and the goal. Two cycles with the ball in
  reach capture it. A defender tackles as agent2d's ``Bhv_BasicTackle(0.8, 80)`` does
  (LARG/HFO src/bhv_basic_tackle.cpp, ``execute``): when its tackle would succeed with
  probability at least ``tackle_prob`` and the tackle is needed -- an attacker has the ball in
  reach, or an attacker gets to it ``tackle_lead`` cycles before this defender and before every
  other defender, or the ball is rolling into the goal past it. It tackles the ball away from the
  goal (agent2d's ``TackleGenerator`` scores many directions; this one is the simple version).

Presets: ``press`` (limited HFO; the paper's helios defense: tight marking) and ``zonal`` (full
HFO; the paper's agent2d defense: looser marking, a second presser), both with agent2d's goalie
(HFO's; env v9, before it the ``guard`` goalie).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from envs.hfo.behaviors.agent2d_formation import defender_homes
from envs.hfo.behaviors.agent2d_goalie import goalie_plan
from envs.hfo.geometry import direction_deg, wrap_deg
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import Action, Intercept, Plan
from envs.hfo.state import Command, WorldState
from envs.hfo.tackle import tackle_fail_probability, to_frame

__all__ = ["DEFENSES", "DefenseStyle", "challenges", "scripted_defense"]


@dataclass(frozen=True)
class DefenseStyle:
    """The defense's strength settings."""

    dash_power: float = 100.0  # strongest dash the defenders use
    # strongest dash of a field defender that is not going for the ball (marking, guarding);
    # None: dash_power. agent2d's Bhv_BasicMove moves to its position at
    # Strategy::get_normal_dash_power, normally min(stamina_inc_max x recovery x 1.7, 100) =
    # 76.5, and intercepts at full power (LARG/HFO src/strategy.cpp, src/bhv_basic_move.cpp)
    position_dash_power: float | None = None
    mark_distance: float = 1.5  # m goal-side of the marked attacker
    double_press: bool = False  # a second defender presses an attacker holding the ball
    goalie_depth: float = 0.1  # fraction of the ball's distance the goalie comes out
    goalie_max_out: float = 4.0  # m, furthest the goalie stands off its line
    goalie_courage: float = 1.0  # cycles of head start it concedes and still charges
    tackle_prob: float = 0.8  # least tackle success probability a field defender tackles at
    goalie_tackle_prob: float = 0.8  # the same for the goalie (agent2d: 0.8 for both)
    tackle_lead: float = 3.0  # cycles an attacker must be quicker to the ball to call a tackle
    goalie_catches: bool = True  # the goalie catches catchable balls in its area (agent2d's)
    # how the field defenders move: "mark" (the quickest chases, the others mark attackers
    # goal-side) or "formation" (agent2d's Bhv_BasicMove: intercept by its rule, else go to the
    # formation's home position; mark_distance and double_press do nothing then)
    scheme: str = "mark"
    # how the goalie moves: "guard" (between the ball and the goal centre, goalie_depth x the
    # ball's distance out; it charges by goalie_courage) or "agent2d" (agent2d's
    # Bhv_GoalieBasicMove and Bhv_GoalieChaseBall, envs/hfo/behaviors/agent2d_goalie.py; the
    # goalie_depth, goalie_max_out and goalie_courage fields do nothing then)
    goalie_scheme: str = "guard"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"DefenseStyle.scheme = {self.scheme!r}: one of {SCHEMES}")
        if self.goalie_scheme not in GOALIE_SCHEMES:
            raise ValueError(
                f"DefenseStyle.goalie_scheme = {self.goalie_scheme!r}: one of {GOALIE_SCHEMES}"
            )


SCHEMES = ("mark", "formation")
GOALIE_SCHEMES = ("guard", "agent2d")
#: agent2d's Bhv_BasicMove intercepts when it reaches the ball within this many cycles, or is
#: the quickest defender and less than this many cycles slower than the quickest attacker.
INTERCEPT_CYCLES = 3


DEFENSES: dict[str, DefenseStyle] = {
    # env v9: agent2d's goalie (HFO's goalie is agent2d's RoleGoalie), calibrated by dash power
    # alone against the paper's limited rates, all-scripted 2v2 in [0.30, 0.45] and Down One
    # (1v2) in [0.12, 0.25]: at 88, 0.408 and 0.150 (600 episodes per type, 7 types); 86 gave
    # 0.444 / 0.154, 90 0.371 / 0.126, 92 0.354 / 0.102, 94 (v5-v8's value, with their goalie)
    # 0.332 / 0.092
    "press": DefenseStyle(
        dash_power=88.0, mark_distance=1.5, goalie_courage=1.0, goalie_scheme="agent2d"
    ),
    # env v9: the full preset's all-scripted 4v5 in [0.28, 0.42] and 3v5 below it: at 75, 0.348
    # (3v5 0.255); 72 gave 0.388 (0.313), 78 0.283 (0.206); v5-v8 used 82 with their goalie
    "zonal": DefenseStyle(
        dash_power=75.0,
        mark_distance=2.5,
        double_press=True,
        goalie_courage=0.0,
        goalie_scheme="agent2d",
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

    if style.goalie_scheme == "agent2d":
        goalie_target, goalie_tol, goalie_power = goalie_plan(state, icpt, server, style.dash_power)
    else:  # between ball and goal, charging balls it gets to first
        to_ball = ball - goal
        out = (style.goalie_depth * vec_norm(to_ball)).clamp(1.0, style.goalie_max_out)
        guard = goal + to_ball / vec_norm(to_ball).clamp_min(1e-6)[:, None] * out[:, None]
        point = icpt.point[:, n_off]
        in_box = (point[:, 0] > server.goal_line_x - server.penalty_area_length) & (
            point[:, 1].abs() < server.penalty_area_width / 2
        )
        charge = in_box & (cycles[:, 0] <= attacker_cycles + style.goalie_courage)
        goalie_target = torch.where(charge[:, None], point, guard)
        goalie_tol, goalie_power = torch.where(charge, 0.2, 0.5), None
    targets, tolerance = [goalie_target], [goalie_tol]

    if n_def > 1:
        field_targets, field_chase = _field_defenders(state, style, icpt, cycles[:, 1:], server)
        targets.append(field_targets)
        # agent2d stops within max(1, 0.1 x its distance to the ball) of its formation home
        if style.scheme == "formation":
            near = vec_norm(state.player_pos[:, n_off + 1 :] - ball[:, None])  # [B, F]
            home_tol = (0.1 * near).clamp_min(1.0)
        else:
            home_tol = torch.full_like(field_targets[..., 0], 0.7)
        tolerance.append(torch.where(field_chase, 0.2, home_tol))
    target = torch.cat([targets[0][:, None], *targets[1:]], dim=1)  # [B, n_def, 2]
    tol = torch.cat([tolerance[0][:, None], *tolerance[1:]], dim=1)
    power = torch.full_like(tol, style.dash_power)
    if goalie_power is not None:
        power[:, 0] = goalie_power
    if n_def > 1 and style.position_dash_power is not None:
        power[:, 1:] = torch.where(field_chase, style.dash_power, style.position_dash_power)
    index, action = challenges(state, style, icpt, server)
    return Plan(target, tol, power, index, action)


#: agent2d's goalie catches a ball in its penalty area shrunk by 1 m on each side (RoleGoalie's
#: ``our_penalty``: length - 1, width - 2), closer than the catchable reach less this margin, m.
CATCH_MARGIN = 0.05


def challenges(
    state: WorldState, style: DefenseStyle, icpt: Intercept, server: ServerParams
) -> tuple[tuple[torch.Tensor, torch.Tensor] | None, Action | None]:
    """The defenders' tackles and the goalie's catches this cycle: ``((episode [H], defender
    [H]), Action [H])`` with defender columns counted from the goalie (0), or ``(None, None)``.

    Only defenders within tackle or catch reach of the ball are looked at (few are)."""
    n_off = state.num_offense
    ball, ball_vel = state.ball_pos, state.ball_vel  # [B, 2]
    rel_all = ball[:, None] - state.player_pos[:, n_off:]  # [B, D, 2]
    catch_reach = math.hypot(server.catchable_area_l, server.catchable_area_w / 2) - CATCH_MARGIN
    reach = max(server.tackle_dist, server.tackle_back_dist, catch_reach)
    near = (rel_all.square().sum(-1) < reach * reach) & (state.tackle_freeze[:, n_off:] == 0)
    idx = near.nonzero()  # [H, 2] (episode, defender)
    if idx.shape[0] == 0:
        return None, None
    b, d = idx[:, 0], idx[:, 1]
    rel, body, ball, ball_vel = rel_all[b, d], state.body[b, n_off + d], ball[b], ball_vel[b]
    success = (1.0 - tackle_fail_probability(to_frame(rel, body), server)).clamp_min(0.0)
    threshold = torch.where(d == 0, style.goalie_tackle_prob, style.tackle_prob)

    # is a tackle needed (Bhv_BasicTackle::execute)?
    attackers = state.player_pos[b, :n_off]  # [H, n_off, 2]
    kickable = (vec_norm(attackers - ball[:, None]) <= server.kickable_area).any(dim=1)  # [H]
    own_all = icpt.cycles[b, n_off:]  # [H, D]
    own = own_all.gather(1, d[:, None]).squeeze(1)  # [H]
    others = own_all.scatter(1, d[:, None], math.inf)  # every other defender
    mate_min = others.amin(dim=1)
    opp_min = icpt.cycles[b, :n_off].amin(dim=1)
    lead = style.tackle_lead
    beaten = (opp_min < own - lead) & (opp_min < mate_min - lead)
    # the ball rolls into the goal before this defender can reach it
    goal_x = server.goal_line_x
    vx = ball_vel[:, 0]
    rest_x = ball[:, 0] + vx / (1.0 - server.ball_decay)
    y_at_line = ball[:, 1] + ball_vel[:, 1] * (goal_x - ball[:, 0]) / vx.clamp_min(1e-6)
    into_goal = (vx > 0) & (rest_x > goal_x) & (y_at_line.abs() < server.goal_half_width + 1)
    late = icpt.point[b, n_off + d, 0] >= goal_x
    needed = kickable | beaten | (into_goal & late)
    tackle = (success >= threshold) & needed  # [H]

    # the goalie's catch (RoleGoalie::execute): before any tackle
    dist = vec_norm(rel)  # [H]
    area_x = goal_x - (server.penalty_area_length - 1.0)
    area_y = server.penalty_area_width / 2 - 1.0
    catch = (
        (d == 0)
        & (state.catch_ban[b, n_off] == 0)
        & (dist < catch_reach)
        & (ball[:, 0] >= area_x)
        & (ball[:, 1].abs() <= area_y)
    )
    if not style.goalie_catches:
        catch = torch.zeros_like(catch)
    acting = (tackle | catch).nonzero().squeeze(1)  # [H']
    if acting.shape[0] == 0:
        return None, None
    is_catch, rel, dist, body = catch[acting], rel[acting], dist[acting], body[acting]
    # tackle the ball away from the goal; catch towards the ball, along the rectangle's
    # diagonal when it lies beyond the rectangle's length (librcsc doCatch's reach)
    away = direction_deg(ball[acting] - torch.tensor([goal_x, 0.0], device=ball.device))
    diagonal = math.degrees(math.atan2(server.catchable_area_w / 2, server.catchable_area_l))
    beyond = dist > server.catchable_area_l - 0.01
    catch_dir = direction_deg(rel) - torch.where(beyond, diagonal, 0.0)
    angle = wrap_deg(torch.where(is_catch, catch_dir, away) - body)
    kind = torch.where(is_catch, int(Command.CATCH), int(Command.TACKLE))
    return (b[acting], d[acting]), Action(kind, torch.zeros_like(angle), angle)


def _field_defenders(
    state: WorldState,
    style: DefenseStyle,
    icpt: Intercept,
    cycles: torch.Tensor,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Targets ``[B, F, 2]`` and chase flags ``[B, F]`` of the F field defenders."""
    if style.scheme == "formation":
        return _formation_defenders(state, icpt, cycles, server)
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


def _formation_defenders(
    state: WorldState, icpt: Intercept, cycles: torch.Tensor, server: ServerParams
) -> tuple[torch.Tensor, torch.Tensor]:
    """agent2d's ``Bhv_BasicMove`` (LARG/HFO src/bhv_basic_move.cpp): a field defender
    intercepts when it reaches the ball within :data:`INTERCEPT_CYCLES` cycles, or no later
    than every other defender (the goalie included) and less than :data:`INTERCEPT_CYCLES`
    cycles after the quickest attacker; otherwise it goes to its home in agent2d's formation
    (:mod:`~envs.hfo.behaviors.agent2d_formation`) for the ball where it will be when the
    quickest player reaches it (its inertia point: ``Strategy::updatePosition``). Targets
    ``[B, F, 2]``, chase ``[B, F]``."""
    n_off, n_field = state.num_offense, cycles.shape[1]
    defender_cycles = icpt.cycles[:, n_off:]  # [B, D] the goalie first
    opp_min = icpt.cycles[:, :n_off].amin(dim=1, keepdim=True)  # [B, 1]
    others = _quickest_other(defender_cycles)[:, 1:]  # [B, F]
    chase = (cycles <= INTERCEPT_CYCLES) | (
        (cycles <= others) & (cycles < opp_min + INTERCEPT_CYCLES)
    )
    step = icpt.cycles.amin(dim=1, keepdim=True)  # [B, 1] the quickest player's cycles
    ahead = (1.0 - server.ball_decay**step) / (1.0 - server.ball_decay)  # [B, 1]
    homes = defender_homes(state.ball_pos + state.ball_vel * ahead, n_field)  # [B, F, 2]
    target = torch.where(chase[..., None], icpt.point[:, n_off + 1 :], homes)
    return target, chase


def _quickest_other(cycles: torch.Tensor) -> torch.Tensor:
    """``[B, D]`` -> ``[B, D]``: for each column the least of the other columns (inf if none)."""
    eye = torch.eye(cycles.shape[1], dtype=torch.bool, device=cycles.device)
    return cycles[:, None, :].masked_fill(eye, math.inf).amin(dim=2)


def defense_from_name(name: str) -> DefenseStyle:
    if name not in DEFENSES:
        raise ValueError(f"unknown defense {name!r}; allowed: {sorted(DEFENSES)}")
    return DEFENSES[name]


def style_fields() -> list[str]:
    return [f.name for f in dataclasses.fields(DefenseStyle)]
