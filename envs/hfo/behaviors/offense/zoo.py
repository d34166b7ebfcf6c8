"""The seven built-in teammate types: team conventions, each a :class:`TeamStyle`.

Each type is a bundle of conventions -- who goes for a loose ball, where the players stand (a
formation table or a lane), how the ball moves (lay-offs within 9 m, switches of 15 m or more,
no passes at all), who finishes and from how far -- with a style for role 0, the place the ad hoc
agent takes in the env, and one for the other roles, the agent's teammates. The teammates play
their part and rely on role 0 to play its own: the agent has to find out which part that is.

The types were **chosen for conflict** (:mod:`envs.hfo.tools.zoo_search`): 120 candidate
teammate styles drawn from a space of conventions, each played with the 64 rules of the
designed-response family in the agent's place; the seven kept are the set whose best rules differ
most -- what role 0 must do with one type (win every ball and hold back; never chase and keep
away; go to goal and shoot) does clearly worse with the others. Each type's teammates are
candidate ``CANDIDATES[name]`` of that search, field for field. They stand for agent2d-based
teams of different designs, not for the RoboCup teams of the paper.

================  ======================================  =========================================
type              the teammates (roles 1-3)               what role 0 (the agent) does best in
                                                          limited HFO (full HFO: FULL_HFO_RESPONSES)
================  ======================================  =========================================
``striker``       never chase; stay high in front of      win every loose ball; go to goal; give
                  goal and beyond the last defender;      and go; shoot only within 10 m; dribble
                  shoot within 16 m; dribble 10 m; pass   long
                  only forward
``presser``       chase every loose ball; stand high and  never chase; move away from it; feed it
                  central as the target; shoot only       when it is nearer the goal
                  within 10 m; pass only when it beats
                  every defender by 3 cycles
``target_man``    come short to the ball; never dribble;  never chase; come to it; feed it; shoot
                  lay the ball off only within 9 m;       only within 14 m
                  shoot from 32 m when safe
``dribbler``      carry the ball in 10 m dribbles; when   take the balls it is quickest to; go to
                  pressed pass to the most advanced;      goal; feed it; dribble long
                  shoot only within 10 m; off the ball
                  15 m ahead of it, central
``playmaker``     drop 10 m behind the ball, central;     chase every ball; go to goal; give and
                  never dribble; only passes of 15 m or   go; dribble long
                  more; chase only on their side
``soloist``       never pass; never chase; drop deep;     chase every ball, hold back, feed it;
                  dribble 3 m; shoot within 16 m          shoot within 18 m
``sharpshooter``  shoot from up to 32 m; chase only on    chase every ball, hold back, shoot
                  their side; stand high and central;     first within 18 m
                  lay the ball off only within 9 m
================  ======================================  =========================================

**Roles 2 and 3** play only in full HFO (limited HFO fields role 0 and role 1). They are each
type's *support*, chosen in a second search (:func:`~envs.hfo.tools.zoo_search.play_supports`):
with role 0 and role 1 fixed, every type played with 49 supports (its own teammates' style,
each zoo type's teammates, ``ROLE0``, 40 candidates) and the designed responses, 120 episodes
each; the shortlist with the whole 64-rule family, 300 episodes; kept per type the support of
a plausible team (all-scripted goal rate in [0.15, 0.55]) in the best set of a grouped conflict
search (:func:`~envs.hfo.tools.zoo_search.conflict_set` with a group per type):

================  =========================================================================
type              roles 2 and 3 (``SUPPORTS``)
================  =========================================================================
``striker``       candidate 153: no passes; shoot from 32 m; 10 m dribbles; runs behind
``presser``       the ``dribbler``'s teammates: 10 m dribbles; pass when pressed
``target_man``    candidate 148: no passes; ball-side chaser; comes short (``come_short``)
``dribbler``      the ``sharpshooter``'s teammates: shoot from 32 m; lay-offs within 9 m
``playmaker``     candidate 125: no passes; never chases; 10 m dribbles from deep
``soloist``       its own teammates' style (unchanged)
``sharpshooter``  candidate 122: ball-side chaser; passes of 15 m or more; high (``high_striker``)
================  =========================================================================

Lane fields (``forward``, ``width``, ``support``) do nothing where a formation table sets the
home positions; they are kept as the search drew them. Role 0 plays :data:`ROLE0` (an
agent2d-like all-rounder) with the role-0 home position of its type's formation table. Where
the teammates leave loose balls to role 0 (they never chase, or always do), role 0 also takes
the chase rule of the type's designed response; where they share loose balls by the quickest
rule, role 0 keeps it, because a teammate counts role 0 in or out of that rule by role 0's own
chase rule -- the teammates play with the agent exactly as they did in the search.
"""

from __future__ import annotations

import dataclasses

from envs.hfo.behaviors.offense.formations import formation_index
from envs.hfo.behaviors.offense.style import CHASE_RULES, OffenseStyle, TeamStyle

__all__ = ["CANDIDATES", "STYLES", "SUPPORTS"]

QUICKEST, NEVER, ALWAYS, BALL_SIDE = (
    float(CHASE_RULES.index(r)) for r in ("quickest", "never", "always", "ball_side")
)


def _team(lead: OffenseStyle, mates: OffenseStyle, support: OffenseStyle | None = None):
    """Role 0, role 1 and (when given) the support playing roles 2 and 3."""
    return TeamStyle((lead, mates) if support is None else (lead, mates, support))


#: Role 0's way of playing in every type, before the type's complement: an agent2d-like
#: all-rounder (the quickest goes for the ball; shoot within 22 m; pass when pressed).
ROLE0 = OffenseStyle(
    shoot_range=22.0, shoot_safety=1.0, pass_pressure=6.0, prefer_open=0.8, dribble_length=4.0
)


def _role0(**complement) -> OffenseStyle:
    return dataclasses.replace(ROLE0, **complement)


#: Each type's teammates are this candidate of :func:`envs.hfo.tools.zoo_search.candidate`.
CANDIDATES: dict[str, int] = {
    "striker": 60,
    "presser": 70,
    "target_man": 30,
    "dribbler": 59,
    "playmaker": 0,
    "soloist": 63,
    "sharpshooter": 23,
}

#: Each type's support, roles 2 and 3 (full HFO): an entry of
#: :func:`envs.hfo.tools.zoo_search.support_pool` ("same": role 1's style).
SUPPORTS: dict[str, str] = {
    "striker": "candidate153",
    "presser": "mates_dribbler",
    "target_man": "candidate148",
    "dribbler": "mates_sharpshooter",
    "playmaker": "candidate125",
    "soloist": "same",
    "sharpshooter": "candidate122",
}

#: The teammates of the ``dribbler`` and of the ``sharpshooter``, which two other types' supports
#: play.
DRIBBLER_MATES = OffenseStyle(
    shoot_range=10.0,
    shoot_safety=2.0,
    pass_safety=0.0,
    pass_pressure=8.0,
    prefer_open=0.0,
    pass_lead=3.0,
    dribble_length=10.0,
    forward=15.0,
    width=0.1,
    off_ball_power=70.0,
)
SHARPSHOOTER_MATES = OffenseStyle(
    chase=BALL_SIDE,
    shoot_range=32.0,
    forward_only=1.0,
    prefer_open=0.0,
    pass_lead=3.0,
    dribble_length=3.0,
    width=0.9,
    off_ball_power=100.0,
    formation_table=formation_index("target_man"),
    pass_reach=9.0,
)

#: The seven teammate types of the zoo, by name.
STYLES: dict[str, TeamStyle] = {
    "striker": _team(
        _role0(chase=ALWAYS, formation_table=formation_index("high_striker")),
        OffenseStyle(
            chase=NEVER,
            shoot_range=16.0,
            shoot_safety=0.0,
            pass_safety=3.0,
            pass_pressure=0.0,
            forward_only=1.0,
            prefer_open=0.0,
            pass_lead=0.0,
            dribble_length=10.0,
            dribble_safety=0.0,
            width=0.1,
            run_behind=1.0,
            off_ball_power=70.0,
            formation_table=formation_index("high_striker"),
        ),
        OffenseStyle(  # candidate 153
            shoot_range=32.0,
            shoot_safety=2.0,
            pass_pressure=8.0,
            prefer_open=0.0,
            pass_lead=3.0,
            dribble_length=10.0,
            dribble_safety=0.0,
            width=0.1,
            run_behind=1.0,
            off_ball_power=100.0,
            come_to_ball=0.0,
            no_passes=1.0,
        ),
    ),
    "presser": _team(
        _role0(chase=NEVER, formation_table=formation_index("target_man")),
        OffenseStyle(
            chase=ALWAYS,
            shoot_range=10.0,
            pass_safety=3.0,
            prefer_open=0.0,
            pass_lead=0.0,
            dribble_length=3.0,
            dribble_safety=0.0,
            width=0.9,
            off_ball_power=70.0,
            formation_table=formation_index("target_man"),
        ),
        DRIBBLER_MATES,
    ),
    "target_man": _team(
        _role0(formation_table=formation_index("come_short")),
        OffenseStyle(
            shoot_range=32.0,
            shoot_safety=2.0,
            pass_safety=3.0,
            pass_pressure=0.0,
            prefer_open=1.0,
            pass_lead=3.0,
            dribble_length=0.0,
            forward=-5.0,
            width=0.1,
            off_ball_power=70.0,
            formation_table=formation_index("come_short"),
            pass_reach=9.0,
        ),
        OffenseStyle(  # candidate 148
            chase=BALL_SIDE,
            shoot_range=22.0,
            shoot_safety=2.0,
            pass_safety=0.0,
            prefer_open=0.0,
            pass_lead=3.0,
            dribble_length=3.0,
            width=0.1,
            off_ball_power=70.0,
            formation_table=formation_index("come_short"),
            no_passes=1.0,
        ),
    ),
    "dribbler": _team(ROLE0, DRIBBLER_MATES, SHARPSHOOTER_MATES),
    "playmaker": _team(
        _role0(formation_table=formation_index("drop_deep")),
        OffenseStyle(
            chase=BALL_SIDE,
            shoot_range=10.0,
            pass_safety=0.0,
            prefer_open=0.0,
            pass_lead=3.0,
            dribble_length=0.0,
            dribble_safety=0.0,
            forward=15.0,
            width=0.9,
            off_ball_power=100.0,
            come_to_ball=0.0,
            formation_table=formation_index("drop_deep"),
            pass_min_dist=15.0,
        ),
        OffenseStyle(  # candidate 125
            chase=NEVER,
            shoot_range=22.0,
            pass_safety=0.0,
            pass_pressure=8.0,
            forward_only=1.0,
            prefer_open=1.0,
            pass_lead=0.0,
            dribble_length=10.0,
            dribble_safety=0.0,
            forward=-5.0,
            width=0.1,
            run_behind=1.0,
            off_ball_power=100.0,
            formation_table=formation_index("drop_deep"),
            no_passes=1.0,
        ),
    ),
    "soloist": _team(
        _role0(chase=ALWAYS, formation_table=formation_index("drop_deep")),
        OffenseStyle(
            chase=NEVER,
            shoot_range=16.0,
            shoot_safety=2.0,
            pass_pressure=8.0,
            forward_only=1.0,
            prefer_open=0.0,
            pass_lead=3.0,
            dribble_length=3.0,
            forward=-5.0,
            width=0.1,
            off_ball_power=70.0,
            formation_table=formation_index("drop_deep"),
            no_passes=1.0,
        ),
    ),
    "sharpshooter": _team(
        _role0(formation_table=formation_index("target_man")),
        SHARPSHOOTER_MATES,
        OffenseStyle(  # candidate 122
            chase=BALL_SIDE,
            shoot_range=10.0,
            shoot_safety=2.0,
            pass_pressure=8.0,
            prefer_open=0.0,
            pass_lead=0.0,
            dribble_length=3.0,
            dribble_safety=0.0,
            forward=15.0,
            width=0.1,
            run_behind=1.0,
            off_ball_power=70.0,
            formation_table=formation_index("high_striker"),
            pass_min_dist=15.0,
        ),
    ),
}
