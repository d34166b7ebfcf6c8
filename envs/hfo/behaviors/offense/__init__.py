"""Scripted offense: one parameterised, vectorised behaviour and seven named styles of play.

Every offense player runs the same code; how it plays comes from a row of :class:`OffenseStyle`
parameters per episode, so teams of different types share one batch at no extra cost.

* :mod:`~envs.hfo.behaviors.offense.style` -- :class:`OffenseStyle` (the style parameters and
  the rule knobs), :data:`BOUNDS`, :data:`STYLES`, :func:`sample_styles`;
* :mod:`~envs.hfo.behaviors.offense.holder` -- the ball holder's decision: shot, pass and dribble
  candidates and the priorities between them;
* :mod:`~envs.hfo.behaviors.offense.positions` -- where attackers go off the ball;
* :mod:`~envs.hfo.behaviors.offense.play` -- :func:`style_offense`, the whole offense per cycle.

The ad hoc agent is an ordinary attacker to them: they pass to it and position around it without
knowing what it is.
"""

from envs.hfo.behaviors.offense.play import style_offense
from envs.hfo.behaviors.offense.style import (
    BINARY,
    BOUNDS,
    KNOBS,
    STYLES,
    OffenseStyle,
    sample_styles,
    style_param,
)

__all__ = [
    "BINARY",
    "BOUNDS",
    "KNOBS",
    "STYLES",
    "OffenseStyle",
    "sample_styles",
    "style_offense",
    "style_param",
]
