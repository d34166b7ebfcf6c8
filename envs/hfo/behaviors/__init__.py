"""Scripted players: the teammate zoo (team conventions) and the defense.

* :mod:`~envs.hfo.behaviors.offense` -- the parameterised offense and its seven named styles;
* :mod:`~envs.hfo.behaviors.defense` -- goalie and field defenders, presets ``press`` / ``zonal``;
* :mod:`~envs.hfo.behaviors.team` -- the registry of teammate types and the team controller;
* :mod:`~envs.hfo.behaviors.match` -- all-scripted matches and :func:`play_scripted`;
* :mod:`~envs.hfo.behaviors.memory` -- what scripted players remember between cycles.
"""

from envs.hfo.behaviors.defense import DEFENSES, DefenseStyle
from envs.hfo.behaviors.match import PlayedEpisodes, ScriptedMatch, play_scripted
from envs.hfo.behaviors.memory import Intent, TeamMemory
from envs.hfo.behaviors.offense import (
    BOUNDS,
    STYLES,
    STYLES_V5,
    OffenseStyle,
    TeamStyle,
    sample_styles,
    sample_teams,
)
from envs.hfo.behaviors.team import (
    TEAMMATES,
    OffenseBehavior,
    ScriptedTeam,
    register_teammate,
    resolve_teammate,
)

__all__ = [
    "BOUNDS",
    "DEFENSES",
    "STYLES",
    "STYLES_V5",
    "TEAMMATES",
    "DefenseStyle",
    "Intent",
    "OffenseBehavior",
    "OffenseStyle",
    "PlayedEpisodes",
    "ScriptedMatch",
    "ScriptedTeam",
    "TeamMemory",
    "TeamStyle",
    "play_scripted",
    "register_teammate",
    "resolve_teammate",
    "sample_styles",
    "sample_teams",
]
