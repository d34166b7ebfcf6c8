"""The seven teammate styles of env v1-v5: one :class:`OffenseStyle` for every player of a team,
differing in thresholds and offsets. Since env v6 the zoo's types are team conventions
(:mod:`~envs.hfo.behaviors.offense.zoo`); these styles stay as points of the parameter space,
for the studies recorded with them (``studies/fourth_attacker``) and as examples of styles.
"""

from __future__ import annotations

from envs.hfo.behaviors.offense.style import OffenseStyle

__all__ = ["STYLES_V5"]

#: The seven styles of the v5 zoo (styles of play, not the RoboCup teams of the paper).
STYLES_V5: dict[str, OffenseStyle] = {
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
