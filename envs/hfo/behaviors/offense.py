"""Scripted offense: one parameterised, vectorised behaviour and seven named styles of play.

Every offense player runs the same code; how it plays comes from a row of :class:`OffenseStyle`
parameters per episode, so teams of different types share one batch at no extra cost. Each cycle:

* a player with the ball in reach and no intent decides: **shoot** at the best of 9 goal-mouth
  targets (within ``shoot_range`` m of the goal, if no defender reaches the shot's path
  ``shoot_safety`` cycles before the ball), **pass** to a teammate (early when an opponent is within
  ``pass_pressure`` m, to the most open one or the furthest forward, forward only or not), or
  **dribble** ``dribble_length`` m in the safest goalward direction (0: never); else it holds the
  ball in front of it and decides again next cycle. It then kicks with :func:`skills.kick_to`
  (collecting first when needed) and the team remembers who the pass is for;
* the receiver of a pass goes to where the pass is aimed as soon as the pass is decided (the
  passer may take a few cycles to collect and kick); once the ball is on its way, the receiver of
  a pass or dribble goes for it (to the earliest interception point, or waits where the pass
  goes); without one, the attacker quickest to the ball goes for it;
* the others take up positions relative to the ball: ``forward`` m ahead of it, ``support`` m to
  the side, pulled towards the wings by ``width``, behind the last defender with ``run_behind``,
  or towards fixed formation slots with ``formation``.

The ad hoc agent is an ordinary attacker to them: they pass to it and position around it without
knowing what it is.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from envs.hfo.behaviors.memory import Intent, TeamMemory
from envs.hfo.geometry import direction_deg
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import (
    SAFE_ENOUGH,
    AgentPlan,
    Intercept,
    Plan,
    goal_mouth_targets,
    kick_margins,
    kick_speed_for_arrival,
    kick_to,
    safest_shot,
)
from envs.hfo.state import WorldState

__all__ = ["STYLES", "OffenseStyle", "sample_styles", "style_offense"]

SHOT_TARGETS = 9  # points across the goal mouth
SHOT_SPEED = 2.7  # m/cycle, the strongest one-kick shot
DRIBBLE_TURNS = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0)  # deg off the goal direction
GOAL_SIDE_INSET = 0.7  # m, shot targets (on the goal line) stay this far inside the posts


@dataclass(frozen=True)
class OffenseStyle:
    """One point of the offense's parameter space (bounds in :data:`BOUNDS`)."""

    shoot_range: float = 20.0  # m from the goal centre within which it shoots
    shoot_safety: float = 1.0  # cycles the ball must beat every defender by to shoot
    pass_safety: float = 1.0  # cycles a pass must beat every defender by
    pass_pressure: float = 4.0  # m: an opponent this close makes it pass rather than dribble
    forward_only: float = 0.0  # 1: passes only to teammates level or ahead
    prefer_open: float = 0.5  # 0: pass to the furthest forward, 1: to the most open
    pass_lead: float = 2.0  # cycles of the receiver's motion a pass leads it by
    pass_arrival: float = 1.2  # m/cycle, speed at which a pass reaches the receiver
    dribble_length: float = 4.0  # m a dribble kick sends the ball ahead (0: never dribble)
    dribble_safety: float = 1.0  # cycles a dribble must beat every defender by
    forward: float = 5.0  # m off-ball attackers stay ahead of the ball
    width: float = 0.4  # 0..1 pull of off-ball attackers towards the wings
    support: float = 8.0  # m off-ball attackers stay to the side of the ball
    run_behind: float = 0.0  # 1: off-ball attackers run beyond the last field defender
    formation: float = 0.0  # 0..1 pull towards fixed formation slots
    off_ball_power: float = 80.0  # dash power off the ball
    come_to_ball: float = 1.0  # 1: a receiver meets the ball, 0: waits where the pass goes

    def as_tensor(self, device="cpu") -> torch.Tensor:  # [S]
        return torch.tensor(dataclasses.astuple(self), dtype=torch.float32, device=device)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]


#: (low, high) of every parameter: sampled types and user styles must stay within them.
BOUNDS: dict[str, tuple[float, float]] = {
    "shoot_range": (10.0, 35.0),
    "shoot_safety": (-1.0, 4.0),
    "pass_safety": (0.0, 4.0),
    "pass_pressure": (0.0, 8.0),
    "forward_only": (0.0, 1.0),
    "prefer_open": (0.0, 1.0),
    "pass_lead": (0.0, 6.0),
    "pass_arrival": (0.5, 2.0),
    "dribble_length": (0.0, 12.0),
    "dribble_safety": (0.0, 4.0),
    "forward": (-5.0, 15.0),
    "width": (0.0, 1.0),
    "support": (3.0, 15.0),
    "run_behind": (0.0, 1.0),
    "formation": (0.0, 1.0),
    "off_ball_power": (40.0, 100.0),
    "come_to_ball": (0.0, 1.0),
}
BINARY = ("forward_only", "run_behind", "come_to_ball")

#: The seven teammate types of the zoo (styles of play, not the RoboCup teams of the paper).
STYLES: dict[str, OffenseStyle] = {
    "sharpshooter": OffenseStyle(
        shoot_range=28.0,
        shoot_safety=0.0,
        pass_safety=2.0,
        pass_pressure=2.0,
        prefer_open=0.5,
        dribble_length=3.0,
        forward=5.0,
        width=0.3,
        support=8.0,
        off_ball_power=70.0,
    ),
    "possession": OffenseStyle(
        shoot_range=17.0,
        shoot_safety=1.5,
        pass_safety=1.0,
        pass_pressure=7.0,
        prefer_open=0.9,
        pass_lead=0.0,
        pass_arrival=1.5,
        dribble_length=3.0,
        forward=0.0,
        width=0.2,
        support=6.0,
    ),
    "wing_play": OffenseStyle(
        shoot_range=20.0,
        shoot_safety=1.0,
        pass_pressure=4.0,
        forward_only=1.0,
        prefer_open=0.3,
        dribble_length=10.0,
        dribble_safety=0.5,
        forward=6.0,
        width=0.7,
        support=12.0,
        off_ball_power=100.0,
    ),
    "long_ball": OffenseStyle(
        shoot_range=22.0,
        shoot_safety=1.0,
        pass_safety=0.5,
        pass_pressure=5.0,
        forward_only=1.0,
        prefer_open=0.0,
        pass_lead=4.0,
        pass_arrival=1.8,
        dribble_length=0.0,
        forward=12.0,
        width=0.5,
        run_behind=1.0,
        off_ball_power=100.0,
        come_to_ball=0.0,
    ),
    "soloist": OffenseStyle(
        shoot_range=18.0,
        shoot_safety=1.0,
        pass_safety=3.0,
        pass_pressure=0.0,
        prefer_open=0.5,
        dribble_length=8.0,
        dribble_safety=0.0,
        forward=3.0,
        width=0.2,
        support=10.0,
        off_ball_power=60.0,
    ),
    "formation": OffenseStyle(
        shoot_range=20.0,
        shoot_safety=1.5,
        pass_pressure=4.0,
        prefer_open=0.7,
        dribble_length=4.0,
        formation=1.0,
        off_ball_power=90.0,
    ),
    "counter": OffenseStyle(
        shoot_range=24.0,
        shoot_safety=0.5,
        pass_safety=0.5,
        pass_pressure=1.5,
        prefer_open=0.4,
        dribble_length=5.0,
        forward=10.0,
        width=0.6,
        run_behind=1.0,
        off_ball_power=100.0,
    ),
}


def sample_styles(count: int, generator: torch.Generator) -> list[OffenseStyle]:
    """``count`` random points of the parameter space (uniform within :data:`BOUNDS`; the binary
    switches fair coins): teammate types no policy was trained with, for held-out tests."""
    names = OffenseStyle.field_names()
    u = torch.rand(count, len(names), generator=generator)
    styles = []
    for row in u:
        values = {}
        for name, x in zip(names, row.tolist()):
            low, high = BOUNDS[name]
            values[name] = float(x > 0.5) if name in BINARY else low + (high - low) * x
        styles.append(OffenseStyle(**values))
    return styles


_P = {name: i for i, name in enumerate(OffenseStyle.field_names())}


def _param(params: torch.Tensor, name: str) -> torch.Tensor:
    """``[..., S]`` style rows -> ``[...]`` one parameter."""
    return params[..., _P[name]]


# ---------------------------------------------------------------------------------------------
# The ball holder's decision
# ---------------------------------------------------------------------------------------------


def _decide(
    b: torch.Tensor,
    p: torch.Tensor,
    state: WorldState,
    params: torch.Tensor,
    server: ServerParams,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Decisions of the H holders (episode ``b``, offense player ``p``) without an intent.

    Returns ``(intent [H], target [H, 2], speed [H], pass_to [H])``.
    """
    n_off = state.num_offense
    style = params[b]  # [H, S]
    ball = state.ball_pos[b]  # [H, 2]
    me = state.player_pos[b, p]  # [H, 2]
    mates = state.player_pos[b, :n_off]  # [H, n_off, 2]
    mates_vel = state.player_vel[b, :n_off]
    opponents = state.player_pos[b, n_off:]  # [H, O, 2]
    H, dev = b.shape[0], b.device

    # shots: the safest of the targets across the goal mouth
    goal_mouth = goal_mouth_targets(SHOT_TARGETS, GOAL_SIDE_INSET, server, dev)  # [C, 2]
    shots = goal_mouth.expand(H, -1, -1)
    shot_speed = torch.full((H, SHOT_TARGETS), SHOT_SPEED, device=dev)
    goal_dist = vec_norm(torch.tensor([server.goal_line_x, 0.0], device=dev) - ball)

    # passes: to every other attacker, led by its motion
    lead = mates + mates_vel * _param(style, "pass_lead")[:, None, None] / server.player_decay
    pass_dist = vec_norm(lead - ball[:, None])  # [H, n_off]
    pass_speed = kick_speed_for_arrival(pass_dist, _param(style, "pass_arrival")[:, None], server)
    # dribbles: kick the ball dribble_length ahead in the safest goalward direction
    length = _param(style, "dribble_length").clamp_min(2.0)  # [H] (forced dribbles: >= 2 m)
    goal_dir = direction_deg(torch.tensor([server.goal_line_x, 0.0], device=dev) - ball)
    turns = torch.tensor(DRIBBLE_TURNS, device=dev)
    dirs = torch.deg2rad(goal_dir[:, None] + turns)  # [H, D]
    drib = ball[:, None] + torch.stack((dirs.cos(), dirs.sin()), -1) * length[:, None, None]
    drib_cycles = length / 0.9 + 1.0
    drib_speed = length * (1 - server.ball_decay) / (1 - server.ball_decay**drib_cycles)
    drib_speed = drib_speed[:, None].expand(-1, len(DRIBBLE_TURNS))

    # one evaluation of every candidate: 9 shots, n_off passes, D dribbles
    margins = kick_margins(
        ball,
        torch.cat((shots, lead, drib), dim=1),
        torch.cat((shot_speed, pass_speed, drib_speed), dim=1),
        opponents,
        server,
    )
    shot_margin, pass_margin, drib_margin = margins.split(
        [SHOT_TARGETS, n_off, len(DRIBBLE_TURNS)], dim=1
    )
    best_shot = safest_shot(shot_margin, goal_mouth[:, 1])  # [H]
    can_shoot = (goal_dist <= _param(style, "shoot_range")) & (
        shot_margin.amin(dim=1) <= -_param(style, "shoot_safety")
    )
    is_me = torch.arange(n_off, device=dev)[None] == p[:, None]
    forward_ok = (lead[..., 0] >= me[:, None, 0] - 1.0) | (
        _param(style, "forward_only")[:, None] < 0.5
    )
    pass_inside = _inside(lead, server)
    can_pass_to = (~is_me) & forward_ok & pass_inside
    can_pass_to &= (pass_margin <= -_param(style, "pass_safety")[:, None]) & (pass_dist > 3.0)
    openness = (-pass_margin).clamp(max=10.0) / 10.0
    progress = (lead[..., 0] - me[:, None, 0]) / 20.0
    w = _param(style, "prefer_open")[:, None]
    pass_score = torch.where(can_pass_to, w * openness + (1 - w) * progress, -math.inf)
    best_pass_score, best_pass = pass_score.max(dim=1)
    can_pass = best_pass_score > -math.inf
    inside = _inside(drib, server)
    drib_ok = inside & (drib_margin <= -_param(style, "dribble_safety")[:, None])
    safety = (-drib_margin).clamp(max=SAFE_ENOUGH)  # beyond it, safer is no better
    drib_score = torch.where(drib_ok, torch.cos(torch.deg2rad(turns)) + 0.05 * safety, -math.inf)
    best_drib_score, best_drib = drib_score.max(dim=1)
    can_dribble = (best_drib_score > -math.inf) & (_param(style, "dribble_length") > 0.5)

    # priorities: shoot > pass under pressure > dribble > pass > a desperate shot near the goal >
    # under pressure, the less risky of the best pass and the best dribble > hold the ball
    if opponents.shape[1]:
        opp_dist = vec_norm(opponents - me[:, None]).amin(dim=1)
    else:
        opp_dist = torch.full_like(goal_dist, math.inf)
    pressed = opp_dist < torch.maximum(
        _param(style, "pass_pressure"), torch.full_like(goal_dist, 2.5)
    )
    desperate = (goal_dist < 1.3 * _param(style, "shoot_range")) & pressed
    any_pass = torch.where(is_me | ~forward_ok | ~pass_inside, math.inf, pass_margin).min(dim=1)
    any_drib = torch.where(inside, drib_margin, math.inf).min(dim=1)
    best_pass = torch.where(can_pass, best_pass, any_pass.indices)
    best_drib = torch.where(can_dribble, best_drib, any_drib.indices)
    least_risk = torch.where(
        any_pass.values <= any_drib.values, int(Intent.PASS), int(Intent.DRIBBLE)
    )
    intent = torch.full((H,), int(Intent.NONE), dtype=torch.long, device=dev)
    options = (any_pass.values < math.inf) | (any_drib.values < math.inf)
    intent = torch.where(pressed & options, least_risk, intent)
    intent = torch.where(desperate, int(Intent.SHOOT), intent)
    intent = torch.where(can_pass, int(Intent.PASS), intent)
    intent = torch.where(can_dribble, int(Intent.DRIBBLE), intent)
    intent = torch.where(can_pass & pressed, int(Intent.PASS), intent)
    intent = torch.where(can_shoot, int(Intent.SHOOT), intent)

    rows = torch.arange(H, device=dev)
    target = torch.where(
        (intent == Intent.PASS)[:, None],
        lead[rows, best_pass],
        torch.where(
            (intent == Intent.DRIBBLE)[:, None], drib[rows, best_drib], shots[rows, best_shot]
        ),
    )
    speed = torch.where(
        intent == Intent.PASS,
        pass_speed[rows, best_pass],
        torch.where(
            intent == Intent.DRIBBLE, drib_speed[:, 0], torch.full_like(length, SHOT_SPEED)
        ),
    )
    pass_to = torch.where(intent == Intent.PASS, best_pass, p)
    return intent, target, speed, pass_to


def _inside(points: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """``[..., 2]`` -> ``[...]``: a kick target safely inside the half field (clear of the
    midline, the touchlines and the goal line, where a ball that rolls on goes out)."""
    x, y = points[..., 0], points[..., 1]
    return (x > 3.0) & (x < server.goal_line_x - 3.0) & (y.abs() < server.pitch_width / 2 - 3.0)


# ---------------------------------------------------------------------------------------------
# Off the ball
# ---------------------------------------------------------------------------------------------


def _positions(state: WorldState, params: torch.Tensor, server: ServerParams) -> torch.Tensor:
    """``[B, n_off, 2]`` where each attacker goes when it neither has nor chases the ball."""
    n_off = state.num_offense
    ball = state.ball_pos  # [B, 2]
    half_wid = server.pitch_width / 2
    lane = torch.arange(n_off, device=ball.device)  # attackers spread over lanes by index
    side = torch.where(lane % 2 == 0, 1.0, -1.0)[None] * torch.where(ball[:, 1:2] > 0, -1.0, 1.0)
    rank = (1 + lane // 2).float()[None]  # [1, n_off]

    forward = _param(params, "forward")[:, None]
    x = ball[:, :1] + forward
    if state.num_defense > 1:
        last_defender = state.player_pos[:, n_off + 1 :, 0].amax(dim=1, keepdim=True)
        behind = torch.minimum(last_defender + 1.5, torch.full_like(last_defender, 48.0))
        x = torch.where(_param(params, "run_behind")[:, None] > 0.5, torch.maximum(x, behind), x)
    near_y = ball[:, 1:2] + side * _param(params, "support")[:, None] * rank
    wide_y = side * 0.85 * half_wid
    w = _param(params, "width")[:, None]
    y = (1 - w) * near_y + w * wide_y
    slot_x = torch.tensor([36.0, 42.0, 30.0, 44.0], device=ball.device).repeat(3)[:n_off][None]
    slot_y = (
        side * torch.tensor([10.0, 14.0, 4.0, 20.0], device=ball.device).repeat(3)[:n_off][None]
    )
    f = _param(params, "formation")[:, None]
    x = (1 - f) * x + f * slot_x
    y = (1 - f) * y + f * slot_y
    x = x.clamp(1.0, server.goal_line_x - 3.0)
    y = y.clamp(-half_wid + 1.0, half_wid - 1.0)
    return torch.stack((x, y), dim=-1)


# ---------------------------------------------------------------------------------------------
# The whole offense
# ---------------------------------------------------------------------------------------------


def style_offense(
    state: WorldState,
    memory: TeamMemory,
    params: torch.Tensor,
    icpt: Intercept,
    server: ServerParams,
    agent: AgentPlan | None = None,
) -> tuple[Plan, TeamMemory, torch.Tensor | None]:
    """What every offense player of every episode does this cycle.

    Args:
        params: ``[B, S]`` the style of each episode's offense (rows of :class:`OffenseStyle`).
        icpt: :func:`skills.intercept` of the state.
        agent: player 0's plan when an outside agent controls it: the scripted players neither
            decide nor kick for it, and its kicks join theirs in one :func:`kick_to` call.

    Returns:
        The ``[B, n_off]`` plan, the updated memory (the defense's columns untouched) and, with
        ``agent``, ``[B]`` bool: player 0's kick sends the ball on its way this cycle.
    """
    n_off = state.num_offense
    dev = state.pos.device
    pos, vel, body = state.player_pos[:, :n_off], state.player_vel[:, :n_off], state.body[:, :n_off]
    ball = state.ball_pos
    in_reach = vec_norm(state.player_pos - ball[:, None]) <= server.kickable_area  # [B, P]
    kickable = in_reach[:, :n_off]
    anyone = in_reach.any(dim=1)  # [B]
    lanes = torch.arange(n_off, device=dev)[None]  # [1, n_off]
    scripted = kickable if agent is None else kickable & (lanes > 0)  # holders the script plays

    intent = torch.where(kickable, memory.intent[:, :n_off], int(Intent.NONE))
    target, speed, pass_to = (
        memory.target[:, :n_off],
        memory.speed[:, :n_off],
        memory.pass_to[:, :n_off],
    )
    receiver = torch.where(anyone, -1, memory.receiver)
    receive_at = memory.receive_at
    counts = {"passes": memory.passes, "shots": memory.shots, "dribbles": memory.dribbles}
    shot_distance = memory.shot_distance

    # 1. holders without an intent decide
    deciding = (scripted & (intent == Intent.NONE)).nonzero()
    if deciding.shape[0] > 0:
        b, p = deciding[:, 0], deciding[:, 1]
        new_intent, new_target, new_speed, new_to = _decide(b, p, state, params, server)
        intent, target, speed, pass_to = (
            intent.clone(),
            target.clone(),
            speed.clone(),
            pass_to.clone(),
        )
        intent[b, p], target[b, p], speed[b, p], pass_to[b, p] = (
            new_intent,
            new_target,
            new_speed,
            new_to,
        )

    # 2. off the ball: receivers and the quickest attacker go for the ball, the others position
    goal_to = _positions(state, params, server)  # [B, n_off, 2]
    cycles = icpt.cycles[:, :n_off]
    quickest = cycles.argmin(dim=1)  # [B]
    chaser = torch.where(receiver >= 0, receiver, quickest)
    chaser = torch.where(kickable.any(dim=1), -1, chaser)  # a teammate has it: nobody chases
    chasing = lanes == chaser[:, None]  # [B, n_off]
    waits = (receiver[:, None] == lanes) & (_param(params, "come_to_ball")[:, None] < 0.5)
    waits &= cycles > 3
    meet = torch.where(waits[..., None], memory.receive_at[:, None], icpt.point[:, :n_off])
    goal_to = torch.where(chasing[..., None], meet, goal_to)
    tolerance = torch.where(chasing, 0.3, 1.5)
    power = torch.where(chasing, 100.0, _param(params, "off_ball_power")[:, None])
    # 2b. a pass decided but not yet kicked: its receiver goes to where it is aimed, at its
    # style's off-ball power (a holder stops the chase, so no awaiting receiver is chasing)
    awaits, aim = _awaited_passes(scripted & (intent == Intent.PASS), pass_to, target, agent)
    goal_to = torch.where(awaits[..., None], aim, goal_to)
    tolerance = torch.where(awaits, 0.3, tolerance)
    if agent is not None:  # player 0 goes where its agent says
        goal_to = _with_agent_column(agent.move_to, goal_to)
        tolerance = _with_agent_column(agent.tolerance, tolerance)
        power = _with_agent_column(agent.power, power)
    plan = Plan(goal_to, tolerance, power)

    # 3. holders kick (or collect, or hold the ball in front of them); the agent's kicks last
    kicking = scripted.nonzero()
    b, p = kicking[:, 0], kicking[:, 1]
    holding = intent[b, p] == Intent.NONE
    k_target = torch.where(holding[:, None], pos[b, p], target[b, p])
    k_speed = torch.where(holding, 0.0, speed[b, p])
    agent_released = None if agent is None else torch.zeros_like(agent.kicks)  # [B]
    if agent is not None:
        a = agent.kicks.nonzero().squeeze(1)  # [K]
        b_all, p_all = torch.cat((b, a)), torch.cat((p, torch.zeros_like(a)))
        k_target = torch.cat((k_target, agent.kick_target[a]))
        k_speed = torch.cat((k_speed, agent.kick_speed[a]))
    else:
        a, b_all, p_all = None, b, p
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
        plan = Plan(goal_to, tolerance, power, (b_all, p_all), kick)
        if a is not None:
            agent_released = agent_released.index_put((a,), released_all[b.shape[0] :])
    if kicking.shape[0] > 0:
        released = released_all[: b.shape[0]]
        released &= ~holding & ~state.done[b]  # ended (frozen) episodes count nothing more
        done_kind = torch.where(released, intent[b, p], int(Intent.NONE))
        for name, kind in (
            ("passes", Intent.PASS),
            ("shots", Intent.SHOOT),
            ("dribbles", Intent.DRIBBLE),
        ):
            counts[name] = counts[name].index_add(0, b, (done_kind == kind).int())
        goal_dist = vec_norm(torch.tensor([server.goal_line_x, 0.0], device=dev) - ball[b])
        shot_distance = shot_distance.index_add(
            0, b, torch.where(done_kind == Intent.SHOOT, goal_dist, 0.0)
        )
        gone = released.nonzero()[:, 0]
        if gone.numel() > 0:
            receiver, receive_at = receiver.clone(), receive_at.clone()
            bg, pg = b[gone], p[gone]
            receiver[bg] = torch.where(done_kind[gone] == Intent.SHOOT, -1, pass_to[bg, pg])
            receive_at[bg] = target[bg, pg]
            intent = intent.clone()
            intent[b[gone], p[gone]] = int(Intent.NONE)  # decide afresh at the next touch

    # spread of the off-ball attackers (for the behaviour report), over the cycles in game
    live = ~state.done
    off_ball = ~(kickable | chasing)
    dist = vec_norm(pos - ball[:, None])
    n_free = off_ball.sum(dim=1)
    spread = torch.where(n_free > 0, (dist * off_ball).sum(dim=1) / n_free.clamp_min(1), 0.0)

    memory = memory.replace(
        intent=_merge(memory.intent, intent),
        target=_merge(memory.target, target),
        speed=_merge(memory.speed, speed),
        pass_to=_merge(memory.pass_to, pass_to),
        receiver=receiver,
        receive_at=receive_at,
        passes=counts["passes"],
        shots=counts["shots"],
        dribbles=counts["dribbles"],
        shot_distance=shot_distance,
        spread=memory.spread + spread * live,
        spread_cycles=memory.spread_cycles + ((n_free > 0) & live).int(),
    )
    return plan, memory, agent_released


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
