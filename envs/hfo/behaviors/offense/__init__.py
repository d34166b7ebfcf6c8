"""Scripted offense: one parameterised, vectorised behaviour and the seven built-in types.

Every offense player runs the same code; how it plays comes from a row of :class:`OffenseStyle`
parameters per player (a :class:`TeamStyle` gives one per role), so teams of different types
share one batch at no extra cost.

* :mod:`~envs.hfo.behaviors.offense.style` -- :class:`OffenseStyle` (the style parameters, the
  conventions and the rule knobs), :class:`TeamStyle`, :data:`BOUNDS`, :func:`sample_styles`,
  :func:`sample_teams`;
* :mod:`~envs.hfo.behaviors.offense.zoo` -- :data:`STYLES`, the seven types (team conventions);
* :mod:`~envs.hfo.behaviors.offense.formations` -- formation tables (ball -> home positions);
* :mod:`~envs.hfo.behaviors.offense.styles_v5` -- :data:`STYLES_V5`, the zoo of env v1-v5;
* :mod:`~envs.hfo.behaviors.offense.holder` -- the ball holder's decision: shot, pass and dribble
  candidates and the priorities between them;
* :mod:`~envs.hfo.behaviors.offense.positions` -- where attackers go off the ball;
* :mod:`~envs.hfo.behaviors.offense.play` -- :func:`style_offense`, the whole offense per cycle.

The ad hoc agent is an ordinary attacker to them: they pass to it and position around it without
knowing what it is.
"""

from envs.hfo.behaviors.offense.formations import FORMATIONS, register_formation
from envs.hfo.behaviors.offense.play import style_offense
from envs.hfo.behaviors.offense.style import (
    BINARY,
    BOUNDS,
    CHASE_RULES,
    CONVENTIONS,
    KNOBS,
    MAX_ROLES,
    OffenseStyle,
    TeamStyle,
    role_table,
    sample_styles,
    sample_teams,
    style_param,
)
from envs.hfo.behaviors.offense.styles_v5 import STYLES_V5
from envs.hfo.behaviors.offense.zoo import STYLES

__all__ = [
    "BINARY",
    "BOUNDS",
    "CHASE_RULES",
    "CONVENTIONS",
    "FORMATIONS",
    "KNOBS",
    "MAX_ROLES",
    "STYLES",
    "STYLES_V5",
    "OffenseStyle",
    "TeamStyle",
    "register_formation",
    "role_table",
    "sample_styles",
    "sample_teams",
    "style_offense",
    "style_param",
]
