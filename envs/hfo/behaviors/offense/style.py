"""The offense's parameter space: :class:`OffenseStyle`, its bounds, the seven named styles of
the zoo, and random styles for held-out tests.

A style is one row of floats per episode (:meth:`OffenseStyle.as_tensor`); the vectorised
offense reads its columns by name with :func:`style_param`. Two kinds of fields:

* the **style parameters** (the first 17 fields, bounded by :data:`BOUNDS`): what sets the seven
  types apart and what :func:`sample_styles` draws;
* the **rule knobs** (:data:`KNOBS`), switches of the holder's rules and of the positions that
  studies turn on (``studies/fourth_attacker``). Each is off by default, and off means the v4
  behaviour exactly; they are not sampled (drawing them too would change the draws of
  :func:`sample_styles` for a given generator, which held-out experiments depend on).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch

__all__ = [
    "BINARY",
    "BOUNDS",
    "KNOBS",
    "STYLES",
    "OffenseStyle",
    "sample_styles",
    "style_param",
]

#: the "no player" value of the knobs that name an offense index
NOBODY = -1.0


@dataclass(frozen=True)
class OffenseStyle:
    """One point of the offense's parameter space (bounds in :data:`BOUNDS`), and the rule knobs
    (:data:`KNOBS`, all off by default)."""

    shoot_range: float = 20.0  # m from the goal centre within which it shoots
    shoot_safety: float = 1.0  # cycles the ball must beat every defender by to shoot
    pass_safety: float = 1.0  # cycles a pass must beat every defender by
    pass_pressure: float = 4.0  # m: an opponent this close makes it pass rather than dribble
    forward_only: float = 0.0  # 1: passes only to teammates level or ahead
    prefer_open: float = 0.5  # 0: pass to the furthest forward, 1: to the most open
    pass_lead: float = 2.0  # cycles of the receiver's motion a pass leads it by
    pass_arrival: float = 1.2  # m/cycle, speed at which a pass reaches the receiver
    dribble_length: float = 4.0  # m a dribble kick sends the ball ahead (0: never dribble)
    dribble_safety: float = 1.0  # cycles a dribble must beat every defender by
    forward: float = 5.0  # m off-ball attackers stay ahead of the ball
    width: float = 0.4  # 0..1 pull of off-ball attackers towards the wings
    support: float = 8.0  # m off-ball attackers stay to the side of the ball
    run_behind: float = 0.0  # 1: off-ball attackers run beyond the last field defender
    formation: float = 0.0  # 0..1 pull towards fixed formation slots
    off_ball_power: float = 80.0  # dash power off the ball
    come_to_ball: float = 1.0  # 1: a receiver meets the ball, 0: waits where the pass goes

    # rule knobs (KNOBS): off by default, not sampled
    no_passes: float = 0.0  # 1: holders never pass
    pass_gain_min: float = 0.0  # m, > 0: every pass ends at least this much nearer the goal
    no_pressure_pass: float = 0.0  # 1: a pressed holder dribbles when it can, not passes first
    pressure_pass_forward: float = 0.0  # 1: ... passes first only when the pass goes forward
    unpassed_player: float = NOBODY  # offense index no holder passes to
    unchasing_player: float = NOBODY  # offense index never sent to a loose ball as the quickest
    parked_player: float = NOBODY  # offense index that stands at PARK_SPOT off the ball
    overflow_ahead: float = 0.0  # 1: a position beyond a touchline moves ahead, not onto it

    def as_tensor(self, device="cpu") -> torch.Tensor:  # [S]
        return torch.tensor(dataclasses.astuple(self), dtype=torch.float32, device=device)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]


#: (low, high) of every style parameter (not the knobs): sampled types and user styles must
#: stay within them.
BOUNDS: dict[str, tuple[float, float]] = {
    "shoot_range": (10.0, 35.0),
    "shoot_safety": (-1.0, 4.0),
    "pass_safety": (0.0, 4.0),
    "pass_pressure": (0.0, 8.0),
    "forward_only": (0.0, 1.0),
    "prefer_open": (0.0, 1.0),
    "pass_lead": (0.0, 6.0),
    "pass_arrival": (0.5, 2.0),
    "dribble_length": (0.0, 12.0),
    "dribble_safety": (0.0, 4.0),
    "forward": (-5.0, 15.0),
    "width": (0.0, 1.0),
    "support": (3.0, 15.0),
    "run_behind": (0.0, 1.0),
    "formation": (0.0, 1.0),
    "off_ball_power": (40.0, 100.0),
    "come_to_ball": (0.0, 1.0),
}
BINARY = ("forward_only", "run_behind", "come_to_ball")

#: The rule knobs and what each does when on; their defaults (off) are v4's rules.
KNOBS: dict[str, str] = {
    "no_passes": "1: holders never pass (a pressed holder dribbles or holds the ball)",
    "pass_gain_min": (
        "m; > 0: a holder chooses a pass only if it ends at least this much nearer the goal "
        "centre than the ball is (a pressed holder without a safe option may still take the "
        "least risky pass; 0: off)"
    ),
    "no_pressure_pass": (
        "1: drop the pass-under-pressure priority: a pressed holder that can dribble dribbles"
    ),
    "pressure_pass_forward": (
        "1: the pass-under-pressure priority holds only for a pass that goes forward "
        "(ends no more than 1 m behind the holder)"
    ),
    "unpassed_player": "offense index that no holder passes to (-1: nobody)",
    "unchasing_player": (
        "offense index never sent to a loose ball as the attacker quickest to it "
        "(it still goes for a pass to it; -1: nobody)"
    ),
    "parked_player": (
        "offense index that, off the ball, stands at PARK_SPOT in a far corner "
        "instead of taking up a position (-1: nobody)"
    ),
    "overflow_ahead": (
        "1: a position beyond a touchline moves ahead by as much as it overflows, "
        "instead of being clamped onto the line"
    ),
}

#: The seven teammate types of the zoo (styles of play, not the RoboCup teams of the paper).
STYLES: dict[str, OffenseStyle] = {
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


def sample_styles(count: int, generator: torch.Generator) -> list[OffenseStyle]:
    """``count`` random points of the parameter space (uniform within :data:`BOUNDS`; the binary
    switches fair coins): teammate types no policy was trained with, for held-out tests."""
    names = list(BOUNDS)  # the style parameters only (the knobs stay off)
    u = torch.rand(count, len(names), generator=generator)
    styles = []
    for row in u:
        values = {}
        for name, x in zip(names, row.tolist()):
            low, high = BOUNDS[name]
            values[name] = float(x > 0.5) if name in BINARY else low + (high - low) * x
        styles.append(OffenseStyle(**values))
    return styles


_COLUMN = {name: i for i, name in enumerate(OffenseStyle.field_names())}


def style_param(params: torch.Tensor, name: str) -> torch.Tensor:
    """``[..., S]`` style rows -> ``[...]`` the column of one field of :class:`OffenseStyle`."""
    return params[..., _COLUMN[name]]
