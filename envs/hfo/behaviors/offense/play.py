"""The whole offense, one cycle: holders decide and kick, receivers and the quickest attacker go
for the ball, the others take up their positions.

* a holder with no intent decides (:func:`~envs.hfo.behaviors.offense.holder.decide`), then
  kicks with :func:`skills.kick_to` (collecting first when needed; with no intent it holds the
  ball in front of it and decides again next cycle); the team remembers who a pass is for;
* the receiver of a pass goes to where the pass is aimed as soon as the pass is decided (the
  passer may take a few cycles to collect and kick); once the ball is on its way, the receiver
  of a pass or dribble goes for it (to the earliest interception point, or waits where the pass
  goes); without one, the attacker quickest to the ball goes for it;
* the others go to their :func:`~envs.hfo.behaviors.offense.positions.positions`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from envs.hfo.behaviors.memory import Intent, TeamMemory
from envs.hfo.behaviors.offense.holder import decide
from envs.hfo.behaviors.offense.positions import positions
from envs.hfo.behaviors.offense.style import CHASE_RULES, per_player, style_param
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import AgentPlan, Intercept, Plan, kick_to
from envs.hfo.state import WorldState

__all__ = ["HIGH_ZONE_X", "loose_ball_chasers", "style_offense"]


CHASE_TOLERANCE = 0.3  # m, how near a chaser (or an awaiting receiver) goes to its point
POSITION_TOLERANCE = 1.5  # m, ... and an attacker to its position
CHASE_POWER = 100.0  # dash power of a chaser
WAIT_CYCLES = 3  # a receiver that waits (come_to_ball 0) still meets a ball this near
CENTRE_BAND = 3.0  # m: a ball this near the centre line is on both sides (``ball_side``)
HIGH_ZONE_X = 36.0  # m: from here to the goal line is the attacking zone (the penalty area's
# front edge, 16.5 m out), of the ``high_zone`` and ``deep_zone`` chase rules
CHASE_QUICKEST, CHASE_NEVER, CHASE_ALWAYS, CHASE_BALL_SIDE, CHASE_HIGH, CHASE_DEEP = range(
    len(CHASE_RULES)
)


def style_offense(
    state: WorldState,
    memory: TeamMemory,
    params: torch.Tensor,
    icpt: Intercept,
    server: ServerParams,
    agent: AgentPlan | None = None,
    first_role: int = 0,
) -> tuple[Plan, TeamMemory, torch.Tensor | None]:
    """What every offense player of every episode does this cycle.

    Args:
        params: ``[B, S]`` the style of each episode's offense (rows of :class:`OffenseStyle`),
            or ``[B, R, S]`` one per player's role (R at least ``n_off``).
        icpt: :func:`skills.intercept` of the state.
        agent: player 0's plan when an outside agent controls it: the scripted players neither
            decide nor kick for it, and its kicks join theirs in one :func:`kick_to` call.
        first_role: the role offense player 0 plays (player ``i`` plays role ``first_role +
            i``: its lane and its home in a formation table); 1 for a team without role 0,
            the ad hoc agent's place (Down One).

    Returns:
        The ``[B, n_off]`` plan, the updated memory (the defense's columns untouched) and, with
        ``agent``, ``[B]`` bool: player 0's kick sends the ball on its way this cycle.
    """
    n_off = state.num_offense
    params = per_player(params, n_off)  # [B, n_off, S]
    in_reach = vec_norm(state.player_pos - state.ball_pos[:, None]) <= server.kickable_area
    kickable = in_reach[:, :n_off]  # [B, n_off]
    lanes = torch.arange(n_off, device=state.pos.device)[None]  # [1, n_off]
    scripted = kickable if agent is None else kickable & (lanes > 0)  # holders the script plays
    receiver = torch.where(in_reach.any(dim=1), -1, memory.receiver)  # [B]
    # a defender with the ball in reach ends the passing move: nobody returns a pass after it
    passer = torch.where(in_reach[:, n_off:].any(dim=1), -1, memory.passer)  # [B]

    # 1. holders without an intent decide
    intents = _Intents(
        torch.where(kickable, memory.intent[:, :n_off], int(Intent.NONE)),
        memory.target[:, :n_off],
        memory.speed[:, :n_off],
        memory.pass_to[:, :n_off],
    ).decided(scripted, state, params, passer, server, first_role)
    # 2. off the ball: receivers and the quickest attacker go for the ball, the others position
    plan, chasing = _off_ball(state, memory, params, icpt, server, kickable, receiver, first_role)
    # 2b. a pass decided but not yet kicked: its receiver goes to where it is aimed, at its
    # style's off-ball power (a holder stops the chase, so no awaiting receiver is chasing)
    passing = scripted & (intents.intent == Intent.PASS)
    awaits, aim = _awaited_passes(passing, intents.pass_to, intents.target, agent)
    goal_to = torch.where(awaits[..., None], aim, plan.target)
    tolerance = torch.where(awaits, CHASE_TOLERANCE, plan.tolerance)
    power = plan.power
    if agent is not None:  # player 0 goes where its agent says
        goal_to = _with_agent_column(agent.move_to, goal_to)
        tolerance = _with_agent_column(agent.tolerance, tolerance)
        power = _with_agent_column(agent.power, power)
    plan = Plan(goal_to, tolerance, power)

    # 3. holders kick (or collect, or hold the ball in front of them); the agent's kicks last
    plan, released, agent_released = _kicks(state, plan, scripted, intents, agent, server)
    memory = memory.replace(passer=passer)
    memory, intents = _count_kicks(state, memory, scripted, intents, released, receiver, server)
    memory = _add_spread(state, memory, ~(kickable | chasing))
    memory = memory.replace(
        intent=_merge(memory.intent, intents.intent),
        target=_merge(memory.target, intents.target),
        speed=_merge(memory.speed, intents.speed),
        pass_to=_merge(memory.pass_to, intents.pass_to),
    )
    return plan, memory, agent_released


@dataclass(frozen=True)
class _Intents:
    """What each attacker of each episode means to do with the ball (``[B, n_off]``)."""

    intent: torch.Tensor  # long, an Intent
    target: torch.Tensor  # [B, n_off, 2] m, where its kick goes
    speed: torch.Tensor  # m/cycle, at what speed
    pass_to: torch.Tensor  # long, the receiver of its pass (itself otherwise)

    def decided(
        self,
        scripted: torch.Tensor,
        state: WorldState,
        params: torch.Tensor,
        passer: torch.Tensor,
        server: ServerParams,
        first_role: int = 0,
    ) -> _Intents:
        """These intents with the scripted holders' (``[B, n_off]`` bool) that had none decided
        (``params`` ``[B, n_off, S]``; ``passer`` ``[B]``, who made the pass now in play;
        ``first_role``: the role offense player 0 plays)."""
        deciding = (scripted & (self.intent == Intent.NONE)).nonzero()
        if deciding.shape[0] == 0:
            return self
        b, p = deciding[:, 0], deciding[:, 1]
        new = decide(b, p, state, params, server, passer[b], first_role)
        fields = [t.clone() for t in (self.intent, self.target, self.speed, self.pass_to)]
        for full, value in zip(fields, new):
            full[b, p] = value
        return _Intents(*fields)


def _off_ball(
    state: WorldState,
    memory: TeamMemory,
    params: torch.Tensor,
    icpt: Intercept,
    server: ServerParams,
    kickable: torch.Tensor,
    receiver: torch.Tensor,
    first_role: int,
) -> tuple[Plan, torch.Tensor]:
    """The plan of the attackers off the ball, and ``[B, n_off]`` bool: who chases it. The
    receiver of a kick goes for it; without one, the chasers of their ``chase`` rules (nobody
    while a teammate has it); the others go to their positions."""
    n_off = state.num_offense
    goal_to = positions(state, params, server, first_role)  # [B, n_off, 2]
    cycles = icpt.cycles[:, :n_off]
    chasing = loose_ball_chasers(state, params, cycles)
    chasing = torch.where((receiver >= 0)[:, None], _lanes(state) == receiver[:, None], chasing)
    chasing &= ~kickable.any(dim=1, keepdim=True)  # a teammate has it: nobody chases
    waits = (receiver[:, None] == _lanes(state)) & (style_param(params, "come_to_ball") < 0.5)
    waits &= cycles > WAIT_CYCLES
    meet = torch.where(waits[..., None], memory.receive_at[:, None], icpt.point[:, :n_off])
    goal_to = torch.where(chasing[..., None], meet, goal_to)
    tolerance = torch.where(chasing, CHASE_TOLERANCE, POSITION_TOLERANCE)
    power = torch.where(chasing, CHASE_POWER, style_param(params, "off_ball_power"))
    return Plan(goal_to, tolerance, power), chasing


def loose_ball_chasers(
    state: WorldState, params: torch.Tensor, cycles: torch.Tensor
) -> torch.Tensor:
    """``[B, n_off]`` bool: who goes for a loose ball by the ``chase`` conventions (``params``
    ``[B, n_off, S]``; ``cycles`` ``[B, n_off]`` each attacker's cycles to reach it).

    ``always`` players go; of the ``quickest`` players, the ``ball_side`` players on the
    ball's side (its y's sign, or within :data:`CENTRE_BAND` of the centre line) and the
    ``high_zone`` (``deep_zone``) players while the ball is at least (less than)
    :data:`HIGH_ZONE_X` up the pitch, the quickest goes; ``never`` players wait for a pass. A
    lone attacker chases whatever its rule (the rules share out work among teammates; alone
    there is none to share).
    """
    lanes = _lanes(state)
    rule = style_param(params, "chase").round().long()  # [B, n_off]
    if state.num_offense == 1:
        return torch.ones_like(rule, dtype=torch.bool)
    ball_y = state.ball_pos[:, 1:2]
    mine = (state.player_pos[:, : state.num_offense, 1] * ball_y > 0) | (ball_y.abs() < CENTRE_BAND)
    candidate = (rule == CHASE_QUICKEST) | ((rule == CHASE_BALL_SIDE) & mine)
    zone = torch.where(state.ball_pos[:, :1] >= HIGH_ZONE_X, CHASE_HIGH, CHASE_DEEP)  # [B, 1]
    candidate |= rule == zone  # the zone rule of where the ball is
    candidate &= lanes != style_param(params, "unchasing_player")  # a knob
    quick = torch.where(candidate, cycles, math.inf)
    quickest = quick.argmin(dim=1, keepdim=True)  # [B, 1]
    first = (lanes == quickest) & candidate.any(dim=1, keepdim=True)
    return first | (rule == CHASE_ALWAYS)


def _lanes(state: WorldState) -> torch.Tensor:
    return torch.arange(state.num_offense, device=state.pos.device)[None]  # [1, n_off]


def _kicks(
    state: WorldState,
    plan: Plan,
    scripted: torch.Tensor,
    intents: _Intents,
    agent: AgentPlan | None,
    server: ServerParams,
) -> tuple[Plan, torch.Tensor, torch.Tensor | None]:
    """``plan`` with the kicks of the H scripted holders (a holder without an intent keeps the
    ball at its feet) and the agent's. Returns the plan, ``[H]`` bool: each holder's kick sends
    the ball on its way, and with ``agent`` ``[B]`` bool: the agent's does."""
    n_off = state.num_offense
    pos, vel, body = state.player_pos[:, :n_off], state.player_vel[:, :n_off], state.body[:, :n_off]
    ball = state.ball_pos
    kicking = scripted.nonzero()
    b, p = kicking[:, 0], kicking[:, 1]
    holding = intents.intent[b, p] == Intent.NONE
    k_target = torch.where(holding[:, None], pos[b, p], intents.target[b, p])
    k_speed = torch.where(holding, 0.0, intents.speed[b, p])
    agent_released = None if agent is None else torch.zeros_like(agent.kicks)  # [B]
    if agent is not None:
        a = agent.kicks.nonzero().squeeze(1)  # [K]
        b_all, p_all = torch.cat((b, a)), torch.cat((p, torch.zeros_like(a)))
        k_target = torch.cat((k_target, agent.kick_target[a]))
        k_speed = torch.cat((k_speed, agent.kick_speed[a]))
    else:
        a, b_all, p_all = None, b, p
    released = torch.zeros(0, dtype=torch.bool, device=ball.device)
    if b_all.shape[0] > 0:
        kick, released_all = kick_to(
            pos[b_all, p_all],
            vel[b_all, p_all],
            body[b_all, p_all],
            ball[b_all],
            state.ball_vel[b_all],
            k_target,
            k_speed,
            server,
        )
        plan = Plan(plan.target, plan.tolerance, plan.power, (b_all, p_all), kick)
        if a is not None:
            agent_released = agent_released.index_put((a,), released_all[b.shape[0] :])
        released = released_all[: b.shape[0]] & ~holding
    return plan, released, agent_released


def _count_kicks(
    state: WorldState,
    memory: TeamMemory,
    scripted: torch.Tensor,
    intents: _Intents,
    released: torch.Tensor,
    receiver: torch.Tensor,
    server: ServerParams,
) -> tuple[TeamMemory, _Intents]:
    """Count the kicks the H scripted holders made (``released`` ``[H]`` bool), tell their
    receivers (a shot has none), and clear those holders' intents (they decide afresh at the
    next touch)."""
    kicking = scripted.nonzero()
    b, p = kicking[:, 0], kicking[:, 1]
    counts = {"passes": memory.passes, "shots": memory.shots, "dribbles": memory.dribbles}
    shot_distance, receive_at, passer = memory.shot_distance, memory.receive_at, memory.passer
    if kicking.shape[0] > 0:
        released = released & ~state.done[b]  # ended (frozen) episodes count nothing more
        done_kind = torch.where(released, intents.intent[b, p], int(Intent.NONE))
        for name, kind in (
            ("passes", Intent.PASS),
            ("shots", Intent.SHOOT),
            ("dribbles", Intent.DRIBBLE),
        ):
            counts[name] = counts[name].index_add(0, b, (done_kind == kind).int())
        goal = torch.tensor([server.goal_line_x, 0.0], device=b.device)
        goal_dist = vec_norm(goal - state.ball_pos[b])
        shot_distance = shot_distance.index_add(
            0, b, torch.where(done_kind == Intent.SHOOT, goal_dist, 0.0)
        )
        gone = released.nonzero()[:, 0]
        if gone.numel() > 0:
            receiver, receive_at, passer = receiver.clone(), receive_at.clone(), passer.clone()
            bg, pg = b[gone], p[gone]
            shot = done_kind[gone] == Intent.SHOOT
            receiver[bg] = torch.where(shot, -1, intents.pass_to[bg, pg])
            receive_at[bg] = intents.target[bg, pg]
            passer[bg] = torch.where(done_kind[gone] == Intent.PASS, pg, -1)
            intent = intents.intent.clone()
            intent[bg, pg] = int(Intent.NONE)
            intents = _Intents(intent, intents.target, intents.speed, intents.pass_to)
    memory = memory.replace(
        receiver=receiver,
        receive_at=receive_at,
        passer=passer,
        shot_distance=shot_distance,
        **counts,
    )
    return memory, intents


def _add_spread(state: WorldState, memory: TeamMemory, off_ball: torch.Tensor) -> TeamMemory:
    """Add this cycle's spread of the off-ball attackers (``[B, n_off]`` bool; their mean
    distance from the ball, for the behaviour report) over the episodes in game."""
    n_off = state.num_offense
    live = ~state.done
    dist = vec_norm(state.player_pos[:, :n_off] - state.ball_pos[:, None])
    n_free = off_ball.sum(dim=1)
    spread = torch.where(n_free > 0, (dist * off_ball).sum(dim=1) / n_free.clamp_min(1), 0.0)
    return memory.replace(
        spread=memory.spread + spread * live,
        spread_cycles=memory.spread_cycles + ((n_free > 0) & live).int(),
    )


def _awaited_passes(
    passing: torch.Tensor,
    pass_to: torch.Tensor,
    target: torch.Tensor,
    agent: AgentPlan | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Who is about to receive a pass, and where the pass is aimed.

    A holder with the intent to pass (``passing`` ``[B, n_off]`` bool, to ``pass_to`` ``[B,
    n_off]``, aimed at ``target`` ``[B, n_off, 2]``) tells its receiver at once, as agent2d's
    pass message does, not when the ball is on its way: a pass without lead is aimed where the
    receiver stood when it was decided, and a receiver that keeps running to its own position
    while the passer collects and kicks is no longer there. The agent's pending pass (``agent``)
    counts the same way.

    Returns ``[B, n_off]`` bool, the awaiting receivers, and ``[B, n_off, 2]`` their aims (the
    mean aim if two holders pass to one player; elsewhere zero).
    """
    n_off = passing.shape[1]
    if agent is not None:
        passing = _with_agent_column(agent.kicks & (agent.pass_to >= 0), passing)
        pass_to = _with_agent_column(agent.pass_to.clamp_min(0), pass_to)
        target = _with_agent_column(agent.kick_target, target)
    lanes = torch.arange(n_off, device=passing.device)
    # [B, passer, receiver]: this holder passes to that player
    passes_to = (passing[..., None] & (pass_to[..., None] == lanes)).to(target.dtype)
    count = passes_to.sum(dim=1)  # [B, n_off]
    aim = (passes_to[..., None] * target[:, :, None]).sum(dim=1) / count.clamp_min(1)[..., None]
    return count > 0, aim


def _with_agent_column(agent: torch.Tensor, offense: torch.Tensor) -> torch.Tensor:
    """``offense`` (``[B, n_off, ...]``) with column 0, the agent's player, replaced by ``agent``
    (``[B, ...]``)."""
    return torch.cat((agent[:, None], offense[:, 1:]), dim=1)


def _merge(full: torch.Tensor, offense: torch.Tensor) -> torch.Tensor:
    """Write the offense columns back into a ``[B, P, ...]`` memory tensor."""
    n_off = offense.shape[1]
    if full.shape[1] == n_off:
        return offense
    return torch.cat((offense, full[:, n_off:]), dim=1)
