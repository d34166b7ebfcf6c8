"""The option loop of ``HFOEnv``: cycles of the whole world while the agent's options run.

Each cycle the agent's running option makes its plan (:func:`~envs.hfo.actions.agent_plan`), the
scripted team acts around it, the simulator advances, and the options that ended stop
(:func:`~envs.hfo.actions.update_options`). Episodes whose option has ended wait, frozen. A pure
function of its inputs (the simulator's generator aside, which draws the noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from envs.hfo.actions import ActionSet, OptionState, agent_plan, update_options
from envs.hfo.autograd_free import autograd_free
from envs.hfo.behaviors import ScriptedTeam, TeamMemory
from envs.hfo.simulator import HFOSimulator
from envs.hfo.skills import intercept
from envs.hfo.state import WorldState

__all__ = ["OptionLimits", "Played", "play_options"]


@dataclass(frozen=True)
class OptionLimits:
    """How long options last (see :mod:`envs.hfo.actions`)."""

    off_ball_cycles: int  # cycles an off-ball move lasts
    max_option_cycles: int  # cycles after which any option is cut short

    def __post_init__(self) -> None:
        if self.off_ball_cycles < 1 or self.max_option_cycles < self.off_ball_cycles:
            raise ValueError(
                f"off_ball_cycles = {self.off_ball_cycles}, max_option_cycles = "
                f"{self.max_option_cycles}: need 1 <= off_ball_cycles <= max_option_cycles"
            )


@dataclass(frozen=True)
class Played:
    """Where the option loop stopped."""

    state: WorldState  # [B]
    memory: TeamMemory  # [B]
    opt: OptionState  # [B] the options, the ended ones stopped
    has_ball: torch.Tensor  # [B] bool, agent_has_ball of ``state``
    cycles: torch.Tensor  # [B] int64, cycles each episode's option ran in this call
    ended: torch.Tensor  # [B] bool, the options that ended in this call


@autograd_free
def play_options(
    sim: HFOSimulator,
    team: ScriptedTeam,
    teammate_types: torch.Tensor,
    actions: ActionSet,
    limits: OptionLimits,
    state: WorldState,
    memory: TeamMemory,
    opt: OptionState,
    has_ball: torch.Tensor,
    stop_at_first: bool,
) -> Played:
    """Run cycles from ``state`` until every option has ended, or (``stop_at_first``) until at
    least one has. ``has_ball``: ``[B]`` bool, :func:`agent_has_ball` of ``state``."""
    server = sim.config.server
    opt = opt.stopped(state.done)
    cycles = torch.zeros(state.batch_size, dtype=torch.int64, device=state.device)
    ended = torch.zeros(state.batch_size, dtype=torch.bool, device=state.device)
    first = True  # every episode in game has a running option in the first cycle
    while bool(opt.running.any()):
        icpt = intercept(state, server)
        agent = agent_plan(state, opt, actions, icpt, server, has_ball)
        commands, new_memory, released = team.act_with_agent(
            state, memory, teammate_types, icpt, agent
        )
        new_state = sim.advance(state, commands)
        new_memory = tell_receiver(new_memory, opt, released)
        if not first:  # (the simulator itself freezes ended episodes)
            frozen = ~opt.running & ~state.done
            if bool(frozen.any()):
                new_state = new_state.where(frozen, state)
                new_memory = new_memory.where(frozen, memory)
        first = False
        cycles += opt.running.long()
        was_running = opt.running
        opt, has_ball = update_options(
            new_state,
            opt,
            released,
            actions,
            server,
            limits.off_ball_cycles,
            limits.max_option_cycles,
        )
        ended |= was_running & ~opt.running
        state, memory = new_state, new_memory
        if stop_at_first and bool(ended.any()):
            break
    return Played(state, memory, opt, has_ball, cycles, ended)


def tell_receiver(memory: TeamMemory, opt: OptionState, released: torch.Tensor) -> TeamMemory:
    """A pass the agent has just made (``released`` ``[B]`` bool) is for ``opt.receiver``: the
    team goes by it, and remembers the agent (player 0) as its passer; any other kick of the
    agent's ends the passing move."""
    if not bool(released.any()):
        return memory
    passed = released & (opt.receiver >= 0)
    return memory.replace(
        receiver=torch.where(passed, opt.receiver, memory.receiver),
        receive_at=torch.where(passed[:, None], opt.target, memory.receive_at),
        passer=torch.where(released, torch.where(passed, 0, -1), memory.passer),
    )
