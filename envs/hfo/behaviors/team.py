"""Teammate types, their registry, and the controller that plays every scripted player.

A teammate type is either

* an :class:`~envs.hfo.behaviors.offense.OffenseStyle` -- a point of the parameterised offense
  that every player of the team plays, or a :class:`~envs.hfo.behaviors.offense.TeamStyle` -- a
  style per role (the seven built-in types are such teams); all such types share one vectorised
  pass; or
* an :class:`OffenseBehavior` subclass -- structurally different code, run on the sub-batch of
  episodes that use it.

Users add types without touching the simulator::

    from envs.hfo.behaviors import OffenseBehavior, register_teammate

    @register_teammate("statue")
    class Statue(OffenseBehavior):
        def act(self, state, memory, icpt, server):
            return Action.none((state.batch_size, state.num_offense), state.device), memory

or name ``"my_package.my_module:MyBehavior"`` (or a registered name) in a config.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Sequence

import torch

from envs.hfo.autograd_free import autograd_free
from envs.hfo.behaviors.defense import DEFENSES, DefenseStyle, scripted_defense
from envs.hfo.behaviors.memory import TeamMemory
from envs.hfo.behaviors.offense import (
    MAX_ROLES,
    STYLES,
    OffenseStyle,
    TeamStyle,
    role_table,
    style_offense,
)
from envs.hfo.config_util import strict_from_dict
from envs.hfo.params import HFOConfig, ServerParams
from envs.hfo.skills import Action, AgentPlan, Intercept, Plan, intercept
from envs.hfo.state import Commands, WorldState

__all__ = [
    "TEAMMATES",
    "OffenseBehavior",
    "ScriptedPolicy",
    "ScriptedTeam",
    "default_defense",
    "preset_defense",
    "register_teammate",
    "resolve_teammate",
]


class OffenseBehavior:
    """Base class of structurally different teammate types.

    ``act`` gets the sub-batch of episodes that use this type and returns ``[b, n_off]`` actions
    for their offense players (the column of an ad hoc agent is overridden afterwards).
    """

    name: str = "custom"

    def act(
        self, state: WorldState, memory: TeamMemory, icpt: Intercept, server: ServerParams
    ) -> tuple[Action, TeamMemory]:
        raise NotImplementedError


Style = OffenseStyle | TeamStyle
TeammateSpec = str | Style | OffenseBehavior | type
TEAMMATES: dict[str, Style | type[OffenseBehavior]] = dict(STYLES)


def register_teammate(name: str, style: Style | None = None):
    """Register a teammate type: ``register_teammate("x", OffenseStyle(...))`` for a style (or a
    :class:`TeamStyle`), or ``@register_teammate("x")`` on an :class:`OffenseBehavior`
    subclass."""
    if name in TEAMMATES:
        raise ValueError(f"teammate type {name!r} is already registered")
    if style is not None:
        TEAMMATES[name] = style
        return style

    def wrap(cls):
        if not (isinstance(cls, type) and issubclass(cls, OffenseBehavior)):
            raise TypeError(f"{cls!r} must be an OffenseBehavior subclass")
        TEAMMATES[name] = cls
        cls.name = name
        return cls

    return wrap


def resolve_teammate(spec: TeammateSpec) -> Style | OffenseBehavior:
    """A registered name, a ``module:Class`` path, a style or a behaviour -> a usable type."""
    if isinstance(spec, (OffenseStyle, TeamStyle, OffenseBehavior)):
        return spec
    if isinstance(spec, type) and issubclass(spec, OffenseBehavior):
        return spec()
    if not isinstance(spec, str):
        raise TypeError(
            "a teammate type is a name, 'module:Class', OffenseStyle, TeamStyle or behaviour, "
            f"got {spec!r}"
        )
    if spec in TEAMMATES:
        found = TEAMMATES[spec]
        return found if isinstance(found, (OffenseStyle, TeamStyle)) else found()
    if ":" in spec:
        module_name, _, attr = spec.partition(":")
        try:
            found = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as err:
            raise ValueError(f"teammate type {spec!r} cannot be imported: {err}") from err
        return resolve_teammate(found)
    raise ValueError(
        f"unknown teammate type {spec!r}; registered: {sorted(TEAMMATES)} (or 'module:Class')"
    )


def default_defense(config: HFOConfig) -> str:
    """The paper used a helios defense in limited HFO and agent2d's in full HFO."""
    return "press" if config.num_defense <= 2 else "zonal"


def preset_defense(config: HFOConfig, fields: dict) -> DefenseStyle:
    """The task's default defense with ``fields`` (:class:`DefenseStyle` fields) set; an unknown
    field or a bad value is named (a ConfigError)."""
    base = dataclasses.asdict(DEFENSES[default_defense(config)])
    return strict_from_dict(DefenseStyle, {**base, **fields}, "defense")


class ScriptedTeam:
    """Plays every scripted player: the offense by its episode's teammate type, and the defense.

    Args:
        config: the task.
        teammates: the teammate types (episodes choose among them by index).
        defense: a :data:`DEFENSES` name or a :class:`DefenseStyle` (default: by team size).
        device: where the style table lives.
        first_role: the role offense player 0 plays: 0 (the whole team, or the teammates with
            the ad hoc agent in role 0), or 1 for the team without role 0, the ad hoc agent's
            place (Down One: its players play roles 1, 2, ...). A custom
            :class:`OffenseBehavior` plays its players as it chooses.
    """

    def __init__(
        self,
        config: HFOConfig,
        teammates: Sequence[TeammateSpec] = tuple(STYLES),
        defense: str | DefenseStyle | None = None,
        device: torch.device | str = "cpu",
        first_role: int = 0,
    ) -> None:
        if len(teammates) == 0:
            raise ValueError("ScriptedTeam needs at least one teammate type")
        if first_role not in (0, 1):
            raise ValueError(f"first_role must be 0 or 1, got {first_role!r}")
        if config.num_offense + first_role > MAX_ROLES:
            raise ValueError(
                f"{config.num_offense} attackers from role {first_role}: the styles hold "
                f"{MAX_ROLES} roles"
            )
        self.first_role = first_role
        self.config = config
        self.server = config.server
        self.types = [resolve_teammate(t) for t in teammates]
        self.names = [
            t if isinstance(t, str) else getattr(r, "name", f"type{i}")
            for i, (t, r) in enumerate(zip(teammates, self.types))
        ]
        if isinstance(defense, str) or defense is None:
            name = defense or default_defense(config)
            if name not in DEFENSES:
                raise ValueError(f"unknown defense {name!r}; allowed: {sorted(DEFENSES)}")
            defense = DEFENSES[name]
        self.defense = defense
        self.device = torch.device(device)
        rows = [
            role_table(t if isinstance(t, (OffenseStyle, TeamStyle)) else OffenseStyle())
            for t in self.types
        ]
        # [T, R - first_role, S]: each type's row for each player's role
        self.style_table = torch.stack(rows)[:, first_role:].to(self.device)
        self.custom = {i: t for i, t in enumerate(self.types) if isinstance(t, OffenseBehavior)}

    @autograd_free
    def act(
        self, state: WorldState, memory: TeamMemory, type_idx: torch.Tensor
    ) -> tuple[Commands, TeamMemory, Intercept]:
        """Commands for all players of all episodes (``type_idx``: ``[B]`` long, into the types)."""
        icpt = intercept(state, self.server)
        commands, memory, _ = self._act(state, memory, type_idx, icpt, None)
        return commands, memory, icpt

    @autograd_free
    def act_with_agent(
        self,
        state: WorldState,
        memory: TeamMemory,
        type_idx: torch.Tensor,
        icpt: Intercept,
        agent: AgentPlan,
    ) -> tuple[Commands, TeamMemory, torch.Tensor]:
        """Commands for all players when an outside agent plays offense player 0 by ``agent``
        (its plan, made from ``icpt``, this state's :func:`intercept`); also returns ``[B]``
        bool: the agent's kick sends the ball on its way this cycle."""
        if self.first_role != 0:
            raise ValueError("the ad hoc agent plays role 0: this team was built without it")
        return self._act(state, memory, type_idx, icpt, agent)

    def _params(self, type_idx: torch.Tensor) -> torch.Tensor:
        """``[B, R, S]`` each episode's style rows, kept while ``type_idx`` is unchanged (the
        same tensor, not written to since): most callers step one type assignment for many
        cycles. An inference tensor has no version counter: its rows are looked up afresh."""
        if type_idx.is_inference():
            return self.style_table[type_idx]
        key = (id(type_idx), type_idx._version, type_idx.shape)
        if getattr(self, "_params_key", None) != key:
            self._params_key, self._params_rows = key, self.style_table[type_idx]
            self._params_ref = type_idx  # keeps the id from being reused while cached
        return self._params_rows

    def _act(self, state, memory, type_idx, icpt, agent):
        offense, memory, agent_released = style_offense(
            state, memory, self._params(type_idx), icpt, self.server, agent, self.first_role
        )
        defense = scripted_defense(state, self.defense, icpt, self.server)
        plan = Plan.cat(offense, defense)
        action = plan.act(state.player_pos, state.player_vel, state.body, self.server)
        agent_action = (
            None
            if agent is None
            else Action(action.kind[:, 0], action.power[:, 0], action.angle[:, 0])
        )
        for i, behavior in self.custom.items():
            idx = (type_idx == i).nonzero().squeeze(1)
            if idx.numel() == 0:
                continue
            sub_icpt = Intercept(icpt.cycles[idx], icpt.point[idx])
            sub_action, sub_memory = behavior.act(
                state.index(idx), memory.index(idx), sub_icpt, self.server
            )
            n_off = state.num_offense
            rows = idx[:, None].expand(-1, n_off)
            cols = torch.arange(n_off, device=idx.device)[None].expand_as(rows)
            action = action.put((rows, cols), sub_action)
            memory = memory.put(idx, sub_memory)
        if agent_action is not None and self.custom:  # a custom behaviour does not play the agent
            every = torch.arange(state.batch_size, device=state.device)
            action = action.put((every, torch.zeros_like(every)), agent_action)
        return action.commands(), memory, agent_released


class ScriptedPolicy:
    """``policy(state) -> Commands`` playing every player by a :class:`ScriptedTeam` (it keeps the
    team's memory between calls): for scripting a simulator by hand or recording a replay."""

    def __init__(self, team: ScriptedTeam, type_idx: torch.Tensor | int, batch_size: int = 1):
        if isinstance(type_idx, int):
            type_idx = torch.full((batch_size,), type_idx, dtype=torch.long)
        self.team = team
        self.type_idx = type_idx.to(team.device)
        self.memory = TeamMemory.empty(len(type_idx), team.config.num_players, team.device)

    def __call__(self, state: WorldState) -> Commands:
        commands, self.memory, _ = self.team.act(state, self.memory, self.type_idx)
        return commands
