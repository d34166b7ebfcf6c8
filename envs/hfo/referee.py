"""The HFO referee: start positions and end statuses, batched over episodes.

Two rule sets (``HFOConfig.referee``):

**``hfo``** -- rcssserver's ``HFORef::analyse`` (referee.cpp, HFO mode; the default). Each
cycle, after the movement, the first that holds:

1. ``GOAL`` -- the ball crossed x = 52.585 (goal line + ball radius) this cycle with |y| <= 7.07
   (half goal width + post radius) where its move crosses that line (``Referee::crossGoalLine``);
2. ``OUT_OF_BOUNDS`` -- the ball's centre *at the end of the previous cycle* was outside the half
   field 0 <= x <= 52.5, |y| <= 34 (``inHFOArea(M_prev_ball_pos)``: declared one cycle late);
3. ``CAPTURED_BY_DEFENSE`` -- ``defender_capture_cycles`` (2, ``TURNOVER_TIME``) cycles with a
   defender in reach were counted *before* this cycle (declared the cycle after the second);
4. ``OUT_OF_TIME`` -- the untouched count from before this cycle exceeds ``untouched_time``
   (declared on the 102nd untouched cycle with 100), or more than ``time_limit`` cycles elapsed;
5. otherwise the possession scan: a player is in reach when strictly closer than 1.085 m. The
   scan visits the offense, then the defense goalie first (rcssserver's player list: left team,
   then right, by uniform number) and stops at the first defender in reach: a defender in reach
   adds one to the defense count, an attacker in reach resets it (so a ball both an attacker and a
   field defender reach counts for the offense); the goalie in reach captures at once, contested
   or not; anyone in reach resets the untouched count.

**``paper_2015``** -- LARG/HFO's early-2015 ``bin/Trainer.py`` (git b8a5eef .. 3bc47bf), which the
paper ran, on the ball's current position: ``GOAL`` when x > 52.5 and |y| <= 7.01 (the June 2015
fix; ``wide_goal``: |y| < 14.02, the original test); ``OUT_OF_BOUNDS`` when x < -0.1, x > 52.5 or
|y| > 34; ``CAPTURED_BY_DEFENSE`` when a defender has been the only player within 1.6275 m
(``HOLD_FACTOR`` 1.5 x 1.085) of the ball for 2 consecutive cycles (``calcBallHolder``; the goalie
is not special); ``OUT_OF_TIME`` when nobody has held the ball so (any side) for more than
``untouched_time`` cycles, or after ``time_limit`` cycles (the paper's 50 s). Not reproduced: the
trainer's 5 set-up frames in which no trial ends, and its untouched clock that carried over from
the previous trial.

Where rcssserver's own referees and HFO's differ, this follows HFO mode (``server::hfo=1``, as
LARG/HFO runs it): no fouls are called (``FoulRef`` is off in HFO mode, and agent2d's defenders
never ask for a foul tackle); a caught ball is not held and a catch outside the penalty area is
no fault (``CatchRef::ballCaught`` returns at once in HFO mode; see :mod:`envs.hfo.tackle`); the
episode's end is HFORef's alone (no kick-ins, goal kicks or offside).
"""

from __future__ import annotations

import torch

from envs.hfo.params import HFO_OFFSETS, START_RULES, HFOConfig
from envs.hfo.physics import vec_norm2
from envs.hfo.state import Side, Status, WorldState

__all__ = ["PAPER_HOLD_FACTOR", "judge", "offense_slots", "sample_start"]

#: The early-2015 trainer's hold distance factor (Trainer.py ``HOLD_FACTOR``): a player holds the
#: ball within 1.5 x kickable area = 1.6275 m.
PAPER_HOLD_FACTOR = 1.5
#: The early-2015 trainer's out-of-bounds line behind the midline (``_allowedBallX[0]``), m.
PAPER_BACK_LINE = -0.1


def offense_slots(
    config: HFOConfig, batch_size: int, generator: torch.Generator, device="cpu"
) -> torch.Tensor:
    """``[B, n_off]`` long: the start slot of each attacker under the config's start rules.

    ``square``: a random permutation of the square's 4 vertices per episode (reused beyond 4);
    ``shuffled_offsets``: a random permutation of the 10 :data:`HFO_OFFSETS` per episode
    (``HFORef::resetField``'s ``random_shuffle``), attacker i on the i-th; ``fixed_offsets``:
    attacker i on offset i (the early trainer). Slots index :func:`_slot_offsets`.
    """
    kind = START_RULES[config.start_rules]["offense"]
    n_off = config.num_offense
    ranks = torch.arange(n_off, device=device)
    if kind == "fixed_offsets":
        return (ranks % len(HFO_OFFSETS)).expand(batch_size, n_off)
    count = 4 if kind == "square" else len(HFO_OFFSETS)
    order = torch.rand(batch_size, count, generator=generator, device=device).argsort(dim=1)
    return order[:, ranks % count]


def _slot_offsets(kind: str, device) -> torch.Tensor:
    """``[S, 2]`` offsets (in half square edges) of the slots of an offense start rule."""
    if kind == "square":
        return torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], device=device)
    return torch.tensor(HFO_OFFSETS, dtype=torch.float32, device=device)


def sample_start(
    config: HFOConfig, batch_size: int, generator: torch.Generator, device="cpu"
) -> WorldState:
    """B fresh episodes under the config's start rules (:data:`START_RULES`).

    Ball: x ~ U[ball_x], |y| <= 0.8 * 34. Offense: attacker i at ball + 10.5 m x (offset of its
    slot, :func:`offense_slots`) + U[0, 10.5] m on each axis, clamped to the rule's bounds.
    Goalie: at the goal centre (52.5, 0). Other defenders: x ~ U[defense_x], |y| <= 0.8 * 34.
    Bodies face uniformly random directions; every object is at rest.
    """
    sp = config.server
    rules = START_RULES[config.start_rules]
    half_len, half_wid = sp.pitch_length / 2, sp.pitch_width / 2
    y_span = config.ball_y_frac * half_wid
    n_off, n_def = config.num_offense, config.num_defense

    def uniform(shape, low, high):
        return low + (high - low) * torch.rand(shape, generator=generator, device=device)

    ball = torch.stack(
        (uniform((batch_size,), *rules["ball_x"]), uniform((batch_size,), -y_span, y_span)),
        dim=-1,
    )  # [B, 2]

    half_edge = 0.5 * config.offense_square_frac * sp.pitch_length
    slots = offense_slots(config, batch_size, generator, device)  # [B, n_off]
    shift = uniform((batch_size, n_off, 2), 0.0, config.offense_shift_frac * sp.pitch_length)
    offense = ball[:, None, :] + _slot_offsets(rules["offense"], device)[slots] * half_edge + shift
    x_lo, x_hi = rules["offense_x"]
    y_hi = rules["offense_y"]
    offense = torch.stack(
        (offense[..., 0].clamp(x_lo, x_hi), offense[..., 1].clamp(-y_hi, y_hi)), dim=-1
    )

    players = [offense]
    if n_def > 0:
        goalie = torch.tensor([[half_len, 0.0]], device=device).expand(batch_size, 1, 2)
        players.append(goalie)
    if n_def > 1:
        field = torch.stack(
            (
                uniform((batch_size, n_def - 1), *rules["defense_x"]),
                uniform((batch_size, n_def - 1), -y_span, y_span),
            ),
            dim=-1,
        )
        players.append(field)
    player_pos = torch.cat(players, dim=1)  # [B, P, 2]
    body = uniform((batch_size, config.num_players), -180.0, 180.0)
    return WorldState.from_positions(ball, player_pos, n_off, body=body, server=sp)


def judge(prev_ball: torch.Tensor, state: WorldState, config: HFOConfig) -> WorldState:
    """Advance the counters by one cycle and set the status of episodes still in game.

    Args:
        prev_ball: ``[B, 2]`` the ball's position before this cycle's movement (HFORef's
            ``M_prev_ball_pos``).
        state: the state after this cycle's physics.

    Returns:
        ``state`` with ``cycle``, ``untouched``, ``defense_hold``, ``holder``, ``hold_cycles``
        and ``status`` updated. Episodes that had already ended keep their status.
    """
    if config.referee == "paper_2015":
        return _judge_paper_2015(state, config)
    sp = config.server
    ball = state.ball_pos  # [B, 2]
    goal_x = sp.goal_line_x + sp.ball_size
    half = (sp.goal_width if config.wide_goal else sp.goal_half_width) + sp.goal_post_radius

    # 1. goal: interpolate the crossing point of x = goal_x along the last move
    dx = ball[:, 0] - prev_ball[:, 0]
    crossed = (ball[:, 0] > goal_x) & (prev_ball[:, 0] <= goal_x)
    t = (goal_x - prev_ball[:, 0]) / torch.where(crossed, dx, 1.0)
    y_cross = prev_ball[:, 1] + t * (ball[:, 1] - prev_ball[:, 1])
    behind = (prev_ball[:, 1].abs() > half) & (prev_ball[:, 0] > sp.goal_line_x)
    goal = crossed & ~behind & (y_cross.abs() <= half)

    # 2. out of bounds: the previous ball position outside the half field (inHFOArea)
    out = (
        (prev_ball[:, 0] < 0.0)
        | (prev_ball[:, 0] > sp.goal_line_x)
        | (prev_ball[:, 1].abs() > sp.pitch_width / 2)
    )

    # 3. / 4. captured and out of time, on the counts from before this cycle
    captured = state.defense_hold >= config.defender_capture_cycles
    cycle = state.cycle + 1
    timeout = (state.untouched > config.untouched_time) | (cycle > config.time_limit)

    # 5. the possession scan: offense first, then the defense from the goalie on
    near = vec_norm2(state.player_pos - ball[:, None, :]) < sp.kickable_area**2  # [B, P]
    n_off = state.num_offense
    offense_near = near[:, :n_off]
    defense_near = near[:, n_off:]
    any_offense = offense_near.any(dim=1)
    any_defense = defense_near.any(dim=1)
    goalie_has = defense_near[:, 0] if state.num_defense > 0 else torch.zeros_like(any_offense)
    defense_hold = torch.where(
        any_offense, 0, state.defense_hold + any_defense.to(state.defense_hold.dtype)
    )
    untouched = torch.where(any_offense | any_defense, 0, state.untouched + 1)
    last_attacker = n_off - 1 - offense_near.flip(1).to(torch.uint8).argmax(dim=1)
    holder = torch.where(any_offense, last_attacker, state.holder)
    if state.num_defense > 0:
        first_defender = n_off + defense_near.to(torch.uint8).argmax(dim=1)  # goalie first
        holder = torch.where(any_defense, first_defender, holder)

    status = torch.where(goalie_has, int(Status.CAPTURED_BY_DEFENSE), int(Status.IN_GAME))
    status = torch.where(timeout, int(Status.OUT_OF_TIME), status)
    status = torch.where(captured, int(Status.CAPTURED_BY_DEFENSE), status)
    status = torch.where(out, int(Status.OUT_OF_BOUNDS), status)
    status = torch.where(goal, int(Status.GOAL), status)
    status = torch.where(state.status == Status.IN_GAME, status, state.status)
    return state.replace(
        cycle=cycle.int(),
        untouched=untouched.int(),
        defense_hold=defense_hold.int(),
        holder=holder,
        status=status,
    )


def _judge_paper_2015(state: WorldState, config: HFOConfig) -> WorldState:
    """The early-2015 trainer's rules (see the module docstring), on the current ball."""
    sp = config.server
    ball = state.ball_pos  # [B, 2]
    half = sp.goal_width if config.wide_goal else sp.goal_half_width
    past_line = ball[:, 0] > sp.goal_line_x
    wide = ball[:, 1].abs() < half if config.wide_goal else ball[:, 1].abs() <= half
    goal = past_line & wide
    out = past_line | (ball[:, 0] < PAPER_BACK_LINE) | (ball[:, 1].abs() > sp.pitch_width / 2)

    # calcBallHolder: a player holds the ball after 2 consecutive cycles alone within reach
    reach = PAPER_HOLD_FACTOR * sp.kickable_area
    within = vec_norm2(state.player_pos - ball[:, None, :]) < reach**2  # [B, P]
    lone = within.sum(dim=1) == 1
    lone_player = within.to(torch.uint8).argmax(dim=1)
    same = lone & (lone_player == state.holder)
    hold_cycles = torch.where(same, state.hold_cycles + 1, lone.to(state.hold_cycles.dtype))
    holder = torch.where(lone, lone_player, -1)
    held = hold_cycles >= config.defender_capture_cycles  # NUM_FRAMES_TO_HOLD = 2
    captured = held & (state.side[holder.clamp_min(0)] == Side.DEFENSE)
    untouched = torch.where(held, 0, state.untouched + 1)
    cycle = state.cycle + 1
    timeout = (untouched > config.untouched_time) | (cycle > config.time_limit)

    status = torch.where(timeout, int(Status.OUT_OF_TIME), int(Status.IN_GAME))
    status = torch.where(captured, int(Status.CAPTURED_BY_DEFENSE), status)
    status = torch.where(out, int(Status.OUT_OF_BOUNDS), status)
    status = torch.where(goal, int(Status.GOAL), status)
    status = torch.where(state.status == Status.IN_GAME, status, state.status)
    return state.replace(
        cycle=cycle.int(),
        untouched=untouched.int(),
        holder=holder,
        hold_cycles=hold_cycles.int(),
        status=status,
    )
