"""The seven built-in teammate types: team conventions, each a :class:`TeamStyle`.

Each type is a bundle of conventions -- who goes for a loose ball, where the roles stand (a
formation table), how the ball moves (wall passes, feeding the most advanced player, holding it
up), who finishes -- with a style for role 0, the place the ad hoc agent takes in the env, and
one for the other roles, the agent's teammates. The teammates play their part and rely on role 0
to play its own: the agent has to find out which part that is. They are designed to conflict: what
role 0 must do for one type (chase every loose ball; never chase and wait high; give and go;
support the ball at close range) fails another. They stand for agent2d-based teams of different
designs, not for the RoboCup teams of the paper.

=============  ========================================  ==========================================
type           the teammates (roles 1-3)                 what they expect of role 0 (the agent)
=============  ========================================  ==========================================
``striker``    never chase; stay high in front of goal;  win every loose ball and feed them
               shoot on sight from up to 32 m
``presser``    chase every loose ball; never shoot from  never chase; wait high on the far side
               beyond 10 m; pass only to a player 8 m    of the goal and finish
               nearer the goal
``wall_pass``  come short, 5 m ahead of the ball;        pass to them and run on for the return
               return every pass at once, led 5 m
               goalward; dribble only 3 m
``winger``     hold the touchlines; chase only on their  take the balls on its own side; be in
               side; dribble long up the wing; cross     the box for the cross
               (a pass that gains 8 m)
``target_man`` stand high and central; never dribble;    feed the target and support it within
               lay the ball off only within 9 m          9 m
``playmaker``  drop 10 m behind the ball, central; never get ahead of the ball and finish
               shoot from beyond 10 m; pass forward to
               the most advanced player
``soloist``    run ahead of the ball on its outer side;  stay wide and behind, 15 m or more away
               dribble at goal; pass only 15 m or more;
               shoot from 22 m
=============  ========================================  ==========================================

Role 0 plays :data:`ROLE0` (an agent2d-like all-rounder) with its type's complement: the chase
rule and the formation table's role-0 home position.
"""

from __future__ import annotations

import dataclasses

from envs.hfo.behaviors.offense.formations import formation_index
from envs.hfo.behaviors.offense.style import CHASE_RULES, OffenseStyle, TeamStyle

__all__ = ["STYLES"]

QUICKEST, NEVER, ALWAYS, BALL_SIDE = (float(CHASE_RULES.index(r)) for r in CHASE_RULES)


def _team(lead: OffenseStyle, mates: OffenseStyle) -> TeamStyle:
    return TeamStyle((lead, mates))


#: Role 0's way of playing in every type, before the type's complement: an agent2d-like
#: all-rounder (the quickest goes for the ball; shoot within 22 m; pass when pressed).
ROLE0 = OffenseStyle(
    shoot_range=22.0, shoot_safety=1.0, pass_pressure=6.0, prefer_open=0.8, dribble_length=4.0
)


def _role0(**complement) -> OffenseStyle:
    return dataclasses.replace(ROLE0, **complement)


#: The seven teammate types of the zoo, by name.
STYLES: dict[str, TeamStyle] = {
    "striker": _team(
        _role0(chase=ALWAYS, formation_table=formation_index("high_striker")),
        OffenseStyle(
            chase=NEVER,
            shoot_range=32.0,
            shoot_safety=0.0,
            pass_safety=3.0,
            pass_pressure=0.0,
            dribble_length=3.0,
            formation_table=formation_index("high_striker"),
            off_ball_power=80.0,
        ),
    ),
    "presser": _team(
        _role0(chase=NEVER, formation_table=formation_index("press_feed")),
        OffenseStyle(
            chase=ALWAYS,
            shoot_range=10.0,
            shoot_safety=1.0,
            pass_safety=0.5,
            pass_pressure=8.0,
            prefer_open=0.0,
            pass_lead=3.0,
            pass_gain_min=8.0,
            dribble_length=3.0,
            formation_table=formation_index("press_feed"),
            off_ball_power=100.0,
        ),
    ),
    "wall_pass": _team(
        _role0(formation_table=formation_index("come_short")),
        OffenseStyle(
            return_pass=1.0,
            shoot_range=12.0,
            shoot_safety=1.5,
            pass_pressure=7.0,
            prefer_open=0.9,
            pass_lead=0.0,
            dribble_length=3.0,
            formation_table=formation_index("come_short"),
            off_ball_power=90.0,
        ),
    ),
    "winger": _team(
        _role0(chase=BALL_SIDE, formation_table=formation_index("wide")),
        OffenseStyle(
            chase=BALL_SIDE,
            shoot_range=12.0,
            shoot_safety=1.0,
            pass_pressure=3.0,
            prefer_open=0.0,
            pass_gain_min=8.0,
            dribble_length=10.0,
            dribble_safety=0.5,
            formation_table=formation_index("wide"),
            off_ball_power=100.0,
        ),
    ),
    "target_man": _team(
        _role0(formation_table=formation_index("target_man")),
        OffenseStyle(
            shoot_range=10.0,
            shoot_safety=1.0,
            pass_safety=0.5,
            pass_pressure=8.0,
            prefer_open=1.0,
            pass_lead=0.0,
            dribble_length=0.0,
            pass_reach=9.0,
            formation_table=formation_index("target_man"),
            off_ball_power=70.0,
        ),
    ),
    "playmaker": _team(
        _role0(formation_table=formation_index("drop_deep")),
        OffenseStyle(
            shoot_range=10.0,
            shoot_safety=1.0,
            pass_safety=0.5,
            pass_pressure=8.0,
            forward_only=1.0,
            prefer_open=0.0,
            pass_lead=3.0,
            dribble_length=3.0,
            formation_table=formation_index("drop_deep"),
            off_ball_power=80.0,
        ),
    ),
    "soloist": _team(
        _role0(formation_table=formation_index("solo")),
        OffenseStyle(
            shoot_range=22.0,
            shoot_safety=0.5,
            pass_safety=1.0,
            pass_pressure=4.0,
            pass_min_dist=15.0,
            dribble_length=8.0,
            dribble_safety=0.0,
            formation_table=formation_index("solo"),
            off_ball_power=70.0,
        ),
    ),
}
