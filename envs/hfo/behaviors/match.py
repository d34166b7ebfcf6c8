"""All-scripted matches: every player scripted, no ad hoc agent.

:class:`ScriptedMatch` steps such a simulator cycle by cycle (benchmarks, soaks, replays);
:func:`play_scripted` plays a batch of episodes to their ends and returns how they ended (the
behaviour report, the sanity bounds, Down One, studies).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from envs.hfo.behaviors.defense import DefenseStyle
from envs.hfo.behaviors.memory import TeamMemory
from envs.hfo.behaviors.offense import STYLES
from envs.hfo.behaviors.team import ScriptedTeam, TeammateSpec
from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Status, WorldState

__all__ = [
    "CycleObserver",
    "PlayedEpisodes",
    "ScriptedMatch",
    "down_one_config",
    "goal_rates_with_down_one",
    "play_scripted",
]

#: ``observer(before, before_memory, after, after_memory)``, called after every cycle with the
#: state and team memory before and after it (all ``[B]``).
CycleObserver = Callable[[WorldState, TeamMemory, WorldState, TeamMemory], None]


def down_one_config(config: HFOConfig) -> HFOConfig:
    """The task of Down One, the team without role 0 (the ad hoc agent's place): one attacker
    fewer; its players play roles 1, 2, ... (``first_role=1``)."""
    if config.num_offense < 2:
        raise ValueError(f"Down One needs at least 2 attackers, the task has {config.num_offense}")
    return dataclasses.replace(config, num_offense=config.num_offense - 1)


class ScriptedMatch:
    """A simulator whose players are all scripted: benchmarks, behaviour reports, Down One.

    Args:
        config: the task.
        team: the scripted team.
        type_idx: ``[B]`` the teammate type of each episode (or one int for all).
        batch_size, device, seed: as for :class:`HFOSimulator`.
        autoreset: restart ended episodes (and forget their memory) after each cycle.
    """

    def __init__(
        self,
        config: HFOConfig,
        team: ScriptedTeam,
        type_idx: torch.Tensor | int,
        batch_size: int,
        device: torch.device | str = "cpu",
        seed: int = 0,
        autoreset: bool = True,
    ) -> None:
        self.sim = HFOSimulator(config, batch_size, device=device, seed=seed)
        self.team = team
        self.autoreset = autoreset
        if isinstance(type_idx, int):
            type_idx = torch.full((batch_size,), type_idx, dtype=torch.long)
        if type_idx.shape != (batch_size,):
            raise ValueError(f"type_idx must be [{batch_size}], got {tuple(type_idx.shape)}")
        if type_idx.min() < 0 or type_idx.max() >= len(team.types):
            raise ValueError(f"type_idx must index the team's {len(team.types)} types")
        self.type_idx = type_idx.to(self.sim.device)
        self.memory = TeamMemory.empty(batch_size, config.num_players, self.sim.device)

    @property
    def state(self) -> WorldState:
        return self.sim.state

    def step(self) -> WorldState:
        """One cycle: every scripted player acts, the world moves, ended episodes restart."""
        commands, self.memory, _ = self.team.act(self.sim.state, self.memory, self.type_idx)
        state = self.sim.step(commands)
        if self.autoreset:
            done = state.done
            self.sim.reset(done)
            self.memory = self.memory.reset(done)
        return self.sim.state


@dataclass(frozen=True)
class PlayedEpisodes:
    """How a batch of all-scripted episodes ended."""

    state: WorldState  # [B] the final states (every episode done)
    memory: TeamMemory  # [B] the team's memory at the end (its pass/shot/dribble counters)
    type_idx: torch.Tensor  # [B] long, each episode's teammate type

    @property
    def status(self) -> torch.Tensor:  # [B] long, the HFO status (``Status``)
        return self.state.status

    @property
    def scored(self) -> torch.Tensor:  # [B] bool
        return self.state.status == Status.GOAL


def play_scripted(
    config: HFOConfig,
    teammates: ScriptedTeam | Sequence[TeammateSpec] = tuple(STYLES),
    type_idx: torch.Tensor | int | None = None,
    batch_size: int | None = None,
    *,
    seed: int = 0,
    device: torch.device | str = "cpu",
    defense: str | DefenseStyle | None = None,
    observer: CycleObserver | None = None,
    first_role: int = 0,
) -> PlayedEpisodes:
    """Play all-scripted episodes, one batch, each to its end (no restarts).

    Args:
        config: the task (its ``num_offense`` attackers are all scripted).
        teammates: a :class:`ScriptedTeam`, or the teammate types to build one of.
        type_idx: ``[B]`` each episode's type (an index into the team's types), or one int for
            all; default: episode ``b`` plays type ``b % len(types)``.
        batch_size: B, needed when ``type_idx`` is an int or None.
        seed, device: the simulator's.
        defense: the defense, when ``teammates`` is not a team (default: by team size).
        first_role: when ``teammates`` is not a team, the role offense player 0 plays: 1 plays
            the team without role 0, the ad hoc agent's place (Down One; see
            :class:`ScriptedTeam`).
        observer: called after every cycle (see :data:`CycleObserver`).

    Returns:
        The final states, memory and types (:class:`PlayedEpisodes`).
    """
    if isinstance(teammates, ScriptedTeam):
        if defense is not None or first_role != 0:
            raise ValueError(
                "defense and first_role are the team's: give them to ScriptedTeam, not "
                "play_scripted"
            )
        team = teammates
    else:
        team = ScriptedTeam(config, teammates, defense, device, first_role)
    tensor = isinstance(type_idx, torch.Tensor)
    if tensor and batch_size is not None and type_idx.shape != (batch_size,):
        raise ValueError(f"type_idx must be [{batch_size}], got {tuple(type_idx.shape)}")
    if type_idx is None or isinstance(type_idx, int):
        if batch_size is None:
            raise ValueError("play_scripted needs batch_size when type_idx is not a [B] tensor")
        type_idx = (
            torch.arange(batch_size) % len(team.types)
            if type_idx is None
            else torch.full((batch_size,), type_idx, dtype=torch.long)
        )
    match = ScriptedMatch(
        config, team, type_idx, len(type_idx), device=device, seed=seed, autoreset=False
    )
    while not bool(match.state.done.all()):
        before, before_memory = match.state, match.memory
        match.step()
        if observer is not None:
            observer(before, before_memory, match.state, match.memory)
    return PlayedEpisodes(match.state, match.memory, match.type_idx)


def goal_rates_with_down_one(
    config: HFOConfig,
    teammates: Sequence[TeammateSpec],
    episodes: int,
    seed: int = 0,
    defense: str | DefenseStyle | None = None,
) -> dict[str, list[float]]:
    """Each type's all-scripted goal rate (``"scripted"``) and its Down One's (``"down_one"``,
    the team without role 0), ``episodes`` each, every type in one batch; ``defense``: as
    :func:`play_scripted` takes it (default: by team size)."""
    rates = {}
    for key, cfg, first in (("scripted", config, 0), ("down_one", down_one_config(config), 1)):
        played = play_scripted(
            cfg,
            teammates,
            None,
            episodes * len(teammates),
            seed=seed,
            defense=defense,
            first_role=first,
        )
        goal = played.scored.float()
        rates[key] = [float(goal[played.type_idx == i].mean()) for i in range(len(teammates))]
    return rates
