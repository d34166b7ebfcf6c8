"""The ad hoc agent's high-level actions (the paper's options), batched over episodes.

The agent is offense player 0. Action indices, with T teammates (1 in limited, 3 in full HFO):

====================  =====================================================================
index                 action
====================  =====================================================================
0                     SHOOT -- the safest of 25 points across the goal mouth (on the goal line,
                      0.5 m inside the posts), at 2.7 m/cycle
1                     SHORT_DRIBBLE -- kick the ball 3 m ahead in the safest of 16 directions
                      (favouring the goal) and follow it until it is in reach again
2                     LONG_DRIBBLE -- kick it 10 m ahead the same way and chase it
3 .. 2 + T            PASS_i -- pass to teammate i (teammates ordered by distance from the
                      agent, as in HFO); the receiver is told at once (a custom
                      teammate class: at the kick), goes to where the pass is aimed, then
                      for the ball
3 + T                 STAY -- stand still
4 + T                 TO_BALL -- move towards the ball: to where the agent can first reach it
                      (its intercept point; the ball itself when the ball is still)
5 + T                 TO_GOAL -- move towards the opposing goal
6 + T                 TO_TEAMMATE / 7 + T FROM_TEAMMATE -- towards / away from the nearest
                      teammate
8 + T                 TO_OPPONENT / 9 + T FROM_OPPONENT -- towards / away from the nearest
                      opponent
====================  =====================================================================

On-ball actions (``0 .. 2 + T``) are legal when the ball is within the agent's kickable distance;
the off-ball moves otherwise. An on-ball action lasts until its kick is made and then until a
player (any) has the ball in reach again or the episode ends; an off-ball move lasts
``off_ball_cycles`` cycles, or less if the agent comes to have the ball or the episode ends.
Every option also stops after ``max_option_cycles``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import torch

from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm, vec_norm2
from envs.hfo.skills import (
    SAFE_ENOUGH,
    AgentPlan,
    Intercept,
    goal_mouth_targets,
    kick_margins,
    kick_speed_for_arrival,
    safest_shot,
)
from envs.hfo.state import WorldState

__all__ = [
    "OFF_BALL_NAMES",
    "ActionSet",
    "OptionState",
    "agent_has_ball",
    "agent_plan",
    "begin_options",
    "update_options",
]

SHOT_TARGETS = 25
SHOT_INSET = 0.5  # m, shot targets (on the goal line) stay this far inside the posts
SHOT_SPEED = 2.7  # m/cycle
DRIBBLE_DIRECTIONS = 16
SHORT_DRIBBLE = 3.0  # m
LONG_DRIBBLE = 10.0  # m
PASS_ARRIVAL = 1.2  # m/cycle at the receiver
AWAY_STEP = 5.0  # m, how far an "away from" move aims
_FAR = 1e9  # m, puts a player out of a nearest-player search
OFF_BALL_NAMES = (
    "STAY",
    "TO_BALL",
    "TO_GOAL",
    "TO_TEAMMATE",
    "FROM_TEAMMATE",
    "TO_OPPONENT",
    "FROM_OPPONENT",
)


@dataclass(frozen=True)
class ActionSet:
    """The action indices for a team of ``num_teammates`` teammates."""

    num_teammates: int

    @property
    def num_on_ball(self) -> int:
        return 3 + self.num_teammates

    @property
    def num_actions(self) -> int:
        return self.num_on_ball + len(OFF_BALL_NAMES)

    @property
    def names(self) -> list[str]:
        passes = [f"PASS{i}" for i in range(self.num_teammates)]
        return ["SHOOT", "SHORT_DRIBBLE", "LONG_DRIBBLE", *passes, *OFF_BALL_NAMES]

    def legal_mask(
        self, has_ball: torch.Tensor, deciding: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``[B]`` bool -> ``[B, A]`` bool: on-ball actions with the ball, off-ball without;
        every action for the episodes not ``deciding`` (``[B]`` bool, when given)."""
        row = has_ball.long()  # 0: off-ball moves, 1: on-ball actions, 2: anything
        if deciding is not None:
            row = torch.where(deciding, row, 2)
        return _mask_rows(self.num_on_ball, self.num_actions, has_ball.device).index_select(0, row)

    def is_legal(self, action: torch.Tensor, has_ball: torch.Tensor) -> torch.Tensor:
        """``[B]`` long, ``[B]`` bool -> ``[B]`` bool: the action is legal (as ``legal_mask``)."""
        in_range = (action >= 0) & (action < self.num_actions)
        return in_range & ((action < self.num_on_ball) == has_ball)

    def legalize(
        self, action: torch.Tensor, has_ball: torch.Tensor, deciding: torch.Tensor, raises: bool
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Check the ``[B]`` actions of the ``deciding`` episodes (``[B]`` bool; the others'
        actions are not used): raise ``ValueError`` naming the episodes of illegal ones
        (``raises``), or replace them by SHORT_DRIBBLE with the ball and STAY without.
        Returns ``(action [B], illegal [B] bool)``."""
        illegal = ~self.is_legal(action, has_ball) & deciding
        if bool(illegal.any()):
            if raises:
                bad = illegal.nonzero().squeeze(1)[:8].tolist()
                last_on_ball = self.num_on_ball - 1
                raise ValueError(
                    f"illegal actions in episodes {bad}: on-ball actions (0..{last_on_ball}) need "
                    "the ball in reach, off-ball moves need it out of reach; see 'action_mask'"
                )
            fallback = torch.where(has_ball, 1, self.num_on_ball)
            action = torch.where(illegal, fallback, action)
        return action, illegal


@functools.lru_cache(maxsize=16)
def _mask_rows(num_on_ball: int, num_actions: int, device: torch.device) -> torch.Tensor:
    """``[3, A]`` bool: the legal actions off the ball, on it, and all of them."""
    on = torch.arange(num_actions, device=device) < num_on_ball
    return torch.stack((~on, on, torch.ones_like(on)))


@dataclass(frozen=True)
class OptionState:
    """The agent's running option in each episode."""

    action: torch.Tensor  # [B] long
    target: torch.Tensor  # [B, 2] the kick's target (on-ball actions)
    speed: torch.Tensor  # [B] the kick's speed
    receiver: torch.Tensor  # [B] long, the offense index a pass is for (-1 otherwise)
    released: torch.Tensor  # [B] bool, the kick has been made
    cycles: torch.Tensor  # [B] long, cycles the option has run
    running: torch.Tensor  # [B] bool

    @classmethod
    def idle(cls, batch_size: int, device="cpu") -> OptionState:
        zeros = torch.zeros(batch_size, device=device)
        long0 = torch.zeros(batch_size, dtype=torch.long, device=device)
        false = torch.zeros(batch_size, dtype=torch.bool, device=device)
        return cls(
            long0,
            torch.zeros(batch_size, 2, device=device),
            zeros,
            long0 - 1,
            false,
            long0.clone(),
            false.clone(),
        )

    def stopped(self, mask: torch.Tensor) -> OptionState:
        """The options with those in ``mask`` (``[B]`` bool) no longer running."""
        return dataclasses.replace(self, running=self.running & ~mask)


def teammate_order(offense: torch.Tensor) -> torch.Tensor:
    """``[H, 1 + T, 2]`` offense positions (the agent first) -> ``[H, T]`` offense indices of the
    agent's teammates, nearest first (ties by index)."""
    if offense.shape[1] <= 2:  # one teammate (or none): nothing to sort
        return torch.ones(
            offense.shape[0], offense.shape[1] - 1, dtype=torch.long, device=offense.device
        )
    dist = vec_norm(offense[:, 1:] - offense[:, :1])
    return dist.argsort(dim=1, stable=True) + 1


def agent_has_ball(state: WorldState, server: ServerParams) -> torch.Tensor:
    """``[B]`` bool: the ball is within the agent's kickable distance (the physics' own test)."""
    return vec_norm2(state.pos[:, 1] - state.pos[:, 0]) <= server.kickable_area**2


def begin_options(
    state: WorldState,
    action: torch.Tensor,
    actions: ActionSet,
    server: ServerParams,
    which: torch.Tensor | None = None,
    previous: OptionState | None = None,
) -> OptionState:
    """Start the options of the episodes in ``which`` (``[B]`` bool; all when None): choose each
    kick's target and speed. Targets are searched only where that action was chosen; the other
    episodes keep their ``previous`` option (idle when None).

    Args:
        action: ``[B]`` long, legal for each episode (see :meth:`ActionSet.legal_mask`).
    """
    batch, dev = state.batch_size, state.device
    n_off = state.num_offense
    old = OptionState.idle(batch, dev) if previous is None else previous
    target, speed = old.target, old.speed
    which = torch.ones_like(action, dtype=torch.bool) if which is None else which
    receiver = torch.where(which, -1, old.receiver)

    # the kicks of the chosen on-ball actions, searched on their rows only ([H] long each)
    kicking = (which & (action <= 2)).nonzero().squeeze(1)  # shots and dribbles: one search
    if kicking.numel() > 0:
        pos = state.pos[kicking]  # [H, N, 2]: the ball, then the players
        kick_target, kick_speed = _best_kicks(
            pos[:, 0], pos[:, 1 + n_off :], action[kicking], server
        )
        target = target.index_put((kicking,), kick_target)
        speed = speed.index_put((kicking,), kick_speed)
    passing = (which & (action >= 3) & (action < actions.num_on_ball)).nonzero().squeeze(1)
    if passing.numel() > 0:
        pos = state.pos[passing]  # [H, N, 2]
        order = teammate_order(pos[:, 1 : 1 + n_off])  # [H, T]
        mate = order.gather(1, (action[passing] - 3)[:, None])  # [H, 1] offense index
        mate_pos = pos.gather(1, (mate + 1)[..., None].expand(-1, 1, 2))[:, 0]  # [H, 2]
        target = target.index_put((passing,), mate_pos)
        speed = speed.index_put(
            (passing,),
            kick_speed_for_arrival(vec_norm(mate_pos - pos[:, 0]), PASS_ARRIVAL, server),
        )
        receiver = receiver.index_put((passing,), mate[:, 0])
    return OptionState(
        action=torch.where(which, action, old.action),
        target=target,
        speed=speed,
        receiver=receiver,
        released=old.released & ~which,
        cycles=torch.where(which, 0, old.cycles),
        running=old.running | which,
    )


def _best_kicks(ball, opponents, kind, server: ServerParams):
    """``[H, 2]`` target and ``[H]`` speed of the safest kick for each row's ``kind`` (``[H]``:
    0 shoot, 1 short dribble, 2 long dribble), all rows' candidates in one margin search.

    A shot takes the safest of ``SHOT_TARGETS`` points across the goal mouth at ``SHOT_SPEED``
    (:func:`~envs.hfo.skills.safest_shot`);
    a dribble the best of ``DRIBBLE_DIRECTIONS`` directions, scored by closeness to the goal's
    direction plus a little safety, inside the half field. Dribble rows are padded to the shots'
    candidate count with candidates that are never chosen.
    """
    shot_targets, turns, turn_score, is_direction = _kick_candidates(server, ball.device)
    H, C = ball.shape[0], turns.shape[0]
    shot = kind == 0  # [H]
    length = torch.where(kind == 1, SHORT_DRIBBLE, LONG_DRIBBLE)  # [H]
    goal_dir = torch.atan2(-ball[:, 1], server.goal_line_x - ball[:, 0]) * (180.0 / math.pi)
    rad = torch.deg2rad(goal_dir[:, None] + turns)  # [H, C]
    dribble_targets = (
        ball[:, None] + torch.stack((rad.cos(), rad.sin()), -1) * length[:, None, None]
    )
    decay = server.ball_decay
    dribble_speed = length * (1 - decay) / (1 - decay ** (length / 0.9 + 1.0))  # [H]

    targets = torch.where(shot[:, None, None], shot_targets, dribble_targets)  # [H, C, 2]
    speed = torch.where(shot, SHOT_SPEED, dribble_speed)  # [H]
    margin = kick_margins(ball, targets, speed[:, None].expand(H, C), opponents, server)

    x, y = targets[..., 0], targets[..., 1]
    inside = (x > 1.0) & (x < server.goal_line_x - 1.0) & (y.abs() < server.pitch_width / 2 - 1.0)
    dribble_score = torch.where(
        inside & is_direction, turn_score + 0.1 * (-margin).clamp(max=SAFE_ENOUGH), -math.inf
    )
    best = torch.where(
        shot, safest_shot(margin, shot_targets[:, 1]), dribble_score.argmax(dim=1)
    )  # [H]
    return targets.gather(1, best[:, None, None].expand(H, 1, 2))[:, 0], speed


@functools.lru_cache(maxsize=16)
def _kick_candidates(server: ServerParams, device: torch.device):
    """The kick search's fixed candidates, ``C = SHOT_TARGETS`` of each: the shots' targets
    ``[C, 2]``; the dribbles' turns off the goal direction ``[C]`` (deg), the score of each turn
    ``[C]`` and which of the C are real directions (``[C]`` bool; the rest pad to C)."""
    C, D = SHOT_TARGETS, DRIBBLE_DIRECTIONS
    shot_targets = goal_mouth_targets(C, SHOT_INSET, server, device)
    turns = torch.linspace(-180.0, 180.0, D + 1, device=device)[:-1]  # [D] deg
    turns = torch.cat((turns, turns[:1].expand(C - D)))  # [C], padded
    return shot_targets, turns, torch.cos(torch.deg2rad(turns)), torch.arange(C, device=device) < D


def agent_plan(
    state: WorldState,
    opt: OptionState,
    actions: ActionSet,
    icpt: Intercept,
    server: ServerParams,
    has_ball: torch.Tensor,
) -> AgentPlan:
    """The agent's part of this cycle for its running option: where it goes and whether it
    kicks. The scripted team turns it into the agent's command (``act_with_agent``), in the
    same calls as its own players'.

    Args:
        has_ball: ``[B]`` bool, :func:`agent_has_ball` of ``state``.
    """
    n_off = state.num_offense
    # batch-last x and y, [N, B] each (the ball, then the players): on CPU, work over [B] rows
    # is several times faster than over the strided components of [B, 2] points
    x, y = state.pos[..., 0].t().contiguous(), state.pos[..., 1].t().contiguous()
    me_x, me_y = x[1], y[1]
    a = opt.action
    k = a - actions.num_on_ball  # off-ball move index (negative for on-ball actions)

    # the reference player of TO/FROM_TEAMMATE (k = 3, 4) and TO/FROM_OPPONENT (5, 6): the
    # nearest of that side, found in one search over the other players with the other side out
    others_x, others_y = x[2:], y[2:]  # [P - 1, B] teammates, then opponents
    if others_x.shape[0] > 0:
        dist = torch.hypot(others_x - me_x, others_y - me_y)  # [P - 1, B]
        is_mate = torch.arange(others_x.shape[0], device=x.device)[:, None] < n_off - 1
        dist = dist + (is_mate != (k <= 4)) * _FAR  # the other side out of the search
        nearest_dist, nearest = dist.min(dim=0, keepdim=True)  # [1, B] (argmin is slower)
        ref_x, ref_y = others_x.gather(0, nearest)[0], others_y.gather(0, nearest)[0]
        away_x, away_y = _away(me_x, me_y, ref_x, ref_y, server)
        if n_off == 1 or state.num_defense == 0:  # a move to or from nobody stays put
            found = nearest_dist[0] < _FAR
            ref_x, ref_y = torch.where(found, ref_x, me_x), torch.where(found, ref_y, me_y)
            away_x, away_y = torch.where(found, away_x, me_x), torch.where(found, away_y, me_y)
    else:
        ref_x = away_x = me_x
        ref_y = away_y = me_y

    # one target per episode: on-ball actions stay put; STAY drifts to a stop; TO_BALL and,
    # after a dribble's kick, the dribble go where the agent first reaches the ball
    chase = (((a == 1) | (a == 2)) & opt.released) | (k == 1)
    away = (k == 4) | (k == 6)
    picks = (
        (k < 0, me_x, me_y),
        (k == 0, me_x + state.vel[:, 1, 0], me_y + state.vel[:, 1, 1]),
        (k == 2, torch.full_like(me_x, server.goal_line_x), torch.zeros_like(me_y)),
        (chase, icpt.point[:, 0, 0], icpt.point[:, 0, 1]),
    )
    target_x, target_y = torch.where(away, away_x, ref_x), torch.where(away, away_y, ref_y)
    for chosen, px, py in picks:
        target_x, target_y = torch.where(chosen, px, target_x), torch.where(chosen, py, target_y)
    return AgentPlan(
        move_to=torch.stack((target_x, target_y), dim=-1),
        tolerance=torch.where(chase, 0.2, 0.5),
        power=torch.full_like(opt.speed, 100.0),
        kicks=(a < actions.num_on_ball) & ~opt.released & has_ball,
        kick_target=opt.target,
        kick_speed=opt.speed,
        pass_to=opt.receiver,
    )


def _away(me_x, me_y, other_x, other_y, server: ServerParams):
    """The point ``AWAY_STEP`` m from ``me`` directly away from ``other`` (``[B]`` coordinates),
    kept on the half field."""
    dx, dy = me_x - other_x, me_y - other_y
    length = torch.hypot(dx, dy).clamp_min(1e-6)
    half_width = server.pitch_width / 2 - 0.5
    return (
        (me_x + dx / length * AWAY_STEP).clamp(0.5, server.goal_line_x - 0.5),
        (me_y + dy / length * AWAY_STEP).clamp(-half_width, half_width),
    )


def update_options(
    after: WorldState,
    opt: OptionState,
    released_now: torch.Tensor,
    actions: ActionSet,
    server: ServerParams,
    off_ball_cycles: int,
    max_option_cycles: int,
) -> tuple[OptionState, torch.Tensor]:
    """Advance the options by the cycle just played and stop the ones that ended.

    Returns:
        The options, and ``[B]`` bool: :func:`agent_has_ball` of ``after`` (the next cycle's).
    """
    on_ball = opt.action < actions.num_on_ball
    released = opt.released | released_now
    cycles = opt.cycles + opt.running.long()
    anyone_has_it = after.untouched == 0  # the referee's count restarts when a player has it
    agent_has_it = agent_has_ball(after, server)
    # on-ball: after the kick, until somebody has the ball; before it, until the agent loses it
    lost = ~released & ~agent_has_it
    on_done = (released & anyone_has_it & ~released_now) | lost
    off_done = (cycles >= off_ball_cycles) | agent_has_it
    ended = torch.where(on_ball, on_done, off_done) | after.done | (cycles >= max_option_cycles)
    options = OptionState(
        action=opt.action,
        target=opt.target,
        speed=opt.speed,
        receiver=opt.receiver,
        released=released,
        cycles=cycles,
        running=opt.running & ~ended,
    )
    return options, agent_has_it
