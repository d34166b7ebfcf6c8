"""The offense's parameter space: :class:`OffenseStyle` (one player's way of playing), its
bounds, :class:`TeamStyle` (a team's conventions: a style per role), and random styles and teams
for held-out tests.

A style is one row of floats (:meth:`OffenseStyle.as_tensor`), a team a row per role; the
vectorised offense reads the columns by name with :func:`style_param`. Three kinds of fields:

* the **style parameters** (the first 17 fields, bounded by :data:`BOUNDS`): thresholds and
  offsets, what :func:`sample_styles` draws;
* the **conventions** (:data:`CONVENTIONS`): categorical rules -- who goes for a loose ball
  (:data:`CHASE_RULES`), the wall pass, the formation table -- that :func:`sample_teams` draws
  beside the style parameters;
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
    "CHASE_RULES",
    "CONVENTIONS",
    "KNOBS",
    "MAX_ROLES",
    "OffenseStyle",
    "TeamStyle",
    "per_player",
    "role_table",
    "sample_styles",
    "sample_teams",
    "style_param",
]

#: the "no player" value of the knobs that name an offense index
NOBODY = -1.0
MAX_ROLES = 4  # the largest offense (full HFO)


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

    # conventions (CONVENTIONS): categorical, default the agent2d-like rules of env v5
    chase: float = 0.0  # who goes for a loose ball: an index into CHASE_RULES
    return_pass: float = 0.0  # 1: a received pass goes straight back to its passer, led ahead
    formation_table: float = -1.0  # index into formations.FORMATIONS (-1: the lane formula)
    pass_reach: float = 0.0  # m, > 0: passes only to teammates this near (a lay-off); 0: any
    pass_min_dist: float = 0.0  # m: passes only to teammates at least this far (a switch)

    # rule knobs (KNOBS): off by default, not sampled
    no_passes: float = 0.0  # 1: holders never pass
    pass_gain_min: float = 0.0  # m, > 0: every pass ends at least this much nearer the goal
    no_pressure_pass: float = 0.0  # 1: a pressed holder dribbles when it can, not passes first
    pressure_pass_forward: float = 0.0  # 1: ... passes first only when the pass goes forward
    unpassed_player: float = NOBODY  # offense index no holder passes to
    unchasing_player: float = NOBODY  # offense index never sent to a loose ball as the quickest
    parked_player: float = NOBODY  # offense index that stands at PARK_SPOT off the ball
    overflow_ahead: float = 0.0  # 1: a position beyond a touchline moves ahead, not onto it
    pass_only_to: float = NOBODY  # offense index that receives every pass (-1: anyone)
    pass_to_home: float = 0.0  # 1: a pass to role 0 goes to role 0's home, not to the player
    lone_dribble: float = 0.0  # m, > 0: a lone attacker dribbles at least this far (0: off)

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

#: Who goes for a loose ball (the ``chase`` convention), by index: ``quickest`` -- the player
#: quickest to it among those whose rule lets them (agent2d); ``never`` -- only a pass to it (a
#: striker who stays high); ``always`` -- every loose ball (a presser); ``ball_side`` -- a
#: candidate like ``quickest`` only while the ball is on its side of the pitch; ``high_zone``
#: and ``deep_zone`` -- a candidate only while the ball is in the attacking zone (x at least
#: ``play.HIGH_ZONE_X``, the penalty area's front edge) or short of it: players that leave the
#: other zone's loose balls to the rest of the team.
CHASE_RULES = ("quickest", "never", "always", "ball_side", "high_zone", "deep_zone")
#: :func:`sample_teams` draws the chase rule from the first four (the zone rules came later; a
#: generator draws the teams it drew before them).
SAMPLED_CHASE_RULES = 4

#: The values :func:`sample_teams` draws ``pass_reach`` from (m; 0: no limit).
PASS_REACHES = (0.0, 10.0, 20.0)
#: ... and ``pass_min_dist`` from (m).
PASS_MIN_DISTS = (0.0, 0.0, 15.0)

#: The conventions: categorical fields and the number of values each takes (``formation_table``
#: counts the lane formula, -1, and the built-in tables).
CONVENTIONS = ("chase", "return_pass", "formation_table", "pass_reach", "pass_min_dist")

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
    "pass_only_to": (
        "offense index that every pass goes to: a holder passes to that player or not at all "
        "(role 0, the agent's place, makes the agent the team's hub; -1: anyone)"
    ),
    "pass_to_home": (
        "1: a pass to role 0 (the agent's place) is aimed at role 0's home position in the "
        "holder's formation table, into space, wherever role 0 is; a team without role 0 "
        "(Down One) passes as usual"
    ),
    "lone_dribble": (
        "m; > 0: an attacker with no teammate on the pitch (limited HFO's Down One) dribbles "
        "as a style with at least this dribble_length does, whatever its own: a convention "
        "that leaves the dribbling to a teammate has nobody to leave it to (0: off)"
    ),
}


@dataclass(frozen=True)
class TeamStyle:
    """A team's conventions: one :class:`OffenseStyle` per role (the offense index; role 0 is
    where the ad hoc agent plays in the env), the last repeating for larger offenses. The
    scripted teammates play their roles and expect the agent to play role 0's."""

    roles: tuple[OffenseStyle, ...]

    def __post_init__(self) -> None:
        if not self.roles or not all(isinstance(r, OffenseStyle) for r in self.roles):
            raise TypeError("TeamStyle.roles must be a non-empty tuple of OffenseStyles")

    def role(self, index: int) -> OffenseStyle:
        return self.roles[min(index, len(self.roles) - 1)]

    def as_tensor(self, num_roles: int = MAX_ROLES, device="cpu") -> torch.Tensor:  # [R, S]
        return torch.stack([self.role(i).as_tensor(device) for i in range(num_roles)])


def role_table(style: OffenseStyle | TeamStyle, num_roles: int = MAX_ROLES) -> torch.Tensor:
    """``[R, S]``: a style's row for each role (one style plays every role)."""
    if isinstance(style, TeamStyle):
        return style.as_tensor(num_roles)
    return style.as_tensor()[None].expand(num_roles, -1)


def sample_teams(count: int, generator: torch.Generator) -> list[TeamStyle]:
    """``count`` random teams of the whole space: role 0 and the other roles each a style drawn
    as :func:`sample_styles` draws them, with conventions drawn uniformly from their choices
    (the chase rule, the wall pass, the lane formula or a built-in formation table, the pass
    reach and least distance)."""
    from envs.hfo.behaviors.offense.formations import FORMATION_NAMES

    choices = {
        "chase": SAMPLED_CHASE_RULES,
        "return_pass": 2,
        "formation_table": len(FORMATION_NAMES) + 1,
        "pass_reach": len(PASS_REACHES),
        "pass_min_dist": len(PASS_MIN_DISTS),
    }
    teams = []
    for _ in range(count):
        roles = []
        for style in sample_styles(2, generator):
            u = torch.rand(len(choices), generator=generator)
            values = {name: float(int(x * n)) for (name, n), x in zip(choices.items(), u.tolist())}
            values["formation_table"] -= 1.0  # -1: the lane formula
            values["pass_reach"] = PASS_REACHES[int(values["pass_reach"])]
            values["pass_min_dist"] = PASS_MIN_DISTS[int(values["pass_min_dist"])]
            roles.append(dataclasses.replace(style, **values))
        teams.append(TeamStyle(tuple(roles)))
    return teams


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


def per_player(params: torch.Tensor, n_off: int) -> torch.Tensor:
    """Style rows ``[B, S]`` (one per team) or ``[B, R, S]`` (one per role, R >= ``n_off``) ->
    ``[B, n_off, S]``, one per offense player."""
    if params.dim() == 2:
        return params[:, None].expand(-1, n_off, -1)
    if params.shape[1] < n_off:
        raise ValueError(f"{params.shape[1]} role styles for {n_off} attackers")
    return params[:, :n_off]


_COLUMN = {name: i for i, name in enumerate(OffenseStyle.field_names())}


def style_param(params: torch.Tensor, name: str) -> torch.Tensor:
    """``[..., S]`` style rows -> ``[...]`` the column of one field of :class:`OffenseStyle`."""
    return params[..., _COLUMN[name]]
