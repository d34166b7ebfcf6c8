"""The paper's state features for the ad hoc agent (offense player 0), batched over episodes.

Barrett & Stone (AAAI 2015), section "State": the agent's X, Y, orientation, goal opening angle
and distance to its closest opponent; then, for each teammate i (the other offense players,
ordered by distance from the agent, nearest first, ties by index), teammate i's goal opening
angle, the distance from teammate i to its closest opponent and the pass opening angle from the
agent to teammate i. Open angles come from :mod:`envs.hfo.geometry` (HFO's feature extractor).

Two named feature sets (:data:`FEATURE_SETS`):

============= ========== =========================================================== =========
name          count      per teammate block                                          preset
============= ========== =========================================================== =========
"paper"       5 + 3T     goal angle, distance to opponent, pass angle                limited
"hfo"         5 + 5T     x, y, goal angle, distance to opponent, pass angle          full
"paper_ball"  7 + 3T     as "paper"; the agent's block adds the ball's x and y
"hfo_ball"    7 + 5T     as "hfo"; the agent's block adds the ball's x and y
============= ========== =========================================================== =========

"paper" gives the paper's 8 features in limited HFO (T = 1). The paper's 20 features for full HFO
(T = 3) are not 5 + 3T; adding each teammate's x and y, as HFO's high-level feature set does,
gives 5 + 5T = 20 ("hfo"). :data:`PRESET_FEATURE_SETS` maps the HFO presets to these. The
``_ball`` variants are not the paper's: neither of its lists says where the ball is, so off the
ball the agent cannot tell a loose ball from one its teammate holds. (Whether the agent can kick
is not a feature: the action masks already split on-ball from off-ball decisions, so the Q
function of an on-ball action is only ever read, and fitted, where the agent can kick.)

Values are noiseless full state (HFO ``--fullstate``), kept raw (metres, degrees) and normalised
like HFO to [-1, 1] (clamped) over fixed ranges: x over the half field [0, 52.5], y over
[-34, 34], orientation over [-180, 180], goal angles over [0, 180], pass angles over [0, 90],
distances over [0, hypot(52.5, 68)] (the longest distance on the half field). With no defenders
the distance to the closest opponent is that maximum and the open angles are wholly free.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch

from envs.hfo.geometry import PASS_CONE, goal_and_pass_angles
from envs.hfo.params import ServerParams
from envs.hfo.state import WorldState

__all__ = [
    "AGENT_FIELDS",
    "FEATURE_SETS",
    "PRESET_FEATURE_SETS",
    "TEAMMATE_FIELDS",
    "FeatureSet",
    "Features",
    "compute_features",
    "feature_bounds",
    "feature_names",
    "get_feature_set",
    "normalize",
    "num_features",
    "player_features",
]

PAPER_AGENT_FIELDS = ("x", "y", "orientation", "goal_angle", "opponent_dist")
"""The agent's own fields in the paper's lists."""
AGENT_FIELDS = (*PAPER_AGENT_FIELDS, "ball_x", "ball_y")
"""Fields available for the agent itself (``ball_x``, ``ball_y``: where the ball is)."""
TEAMMATE_FIELDS = ("x", "y", "orientation", "goal_angle", "opponent_dist", "pass_angle")
"""Fields available per teammate (``pass_angle``: from the agent to that teammate)."""


@dataclass(frozen=True)
class FeatureSet:
    """Which fields make up a feature vector: the agent's, then one block per teammate."""

    name: str
    """Name used in configs and checkpoints."""
    agent_fields: tuple[str, ...]
    """The agent's own fields, in order (a subset of :data:`AGENT_FIELDS`)."""
    teammate_fields: tuple[str, ...]
    """Each teammate's block, in order (a subset of :data:`TEAMMATE_FIELDS`)."""
    description: str = ""
    """One line for the README and the config docs."""

    def __post_init__(self) -> None:
        for fields, allowed, what in (
            (self.agent_fields, AGENT_FIELDS, "agent"),
            (self.teammate_fields, TEAMMATE_FIELDS, "teammate"),
        ):
            unknown = [f for f in fields if f not in allowed]
            if unknown:
                raise ValueError(
                    f"feature set {self.name!r}: unknown {what} field(s) {unknown}; "
                    f"allowed: {list(allowed)}"
                )

    @property
    def reads_ball(self) -> bool:
        """Whether the agent's block holds the ball's position."""
        return "ball_x" in self.agent_fields or "ball_y" in self.agent_fields

    def num_features(self, num_teammates: int) -> int:
        return len(self.agent_fields) + num_teammates * len(self.teammate_fields)


FEATURE_SETS: dict[str, FeatureSet] = {
    "paper": FeatureSet(
        "paper",
        PAPER_AGENT_FIELDS,
        ("goal_angle", "opponent_dist", "pass_angle"),
        "the paper's list, 5 + 3T (8 in limited HFO)",
    ),
    "hfo": FeatureSet(
        "hfo",
        PAPER_AGENT_FIELDS,
        ("x", "y", "goal_angle", "opponent_dist", "pass_angle"),
        "the paper's list plus each teammate's x, y (HFO high-level), 5 + 5T (20 in full HFO)",
    ),
}


def _with_ball(base: FeatureSet) -> FeatureSet:
    """``base`` with the ball's x, y after the agent's own fields (not the paper's)."""
    return FeatureSet(
        f"{base.name}_ball",
        AGENT_FIELDS,
        base.teammate_fields,
        f"not the paper's: {base.name!r} plus the ball's x, y "
        f"({len(AGENT_FIELDS)} + {len(base.teammate_fields)}T)",
    )


FEATURE_SETS.update({f"{n}_ball": _with_ball(FEATURE_SETS[n]) for n in ("paper", "hfo")})

PRESET_FEATURE_SETS: dict[str, str] = {
    "limited": "paper",
    "full": "hfo",
    "hfo_later": "paper",
    "full_hfo_later": "hfo",
    "paper_2015": "paper",
    "full_paper_2015": "hfo",
}
"""The feature set each HFO preset (:data:`envs.hfo.params.PRESETS`) uses by default."""


@dataclass(frozen=True)
class Features:
    """The features of B episodes."""

    raw: torch.Tensor  # [B, F] metres and degrees
    normalized: torch.Tensor  # [B, F] in [-1, 1]
    teammate_order: torch.Tensor  # [B, T] int64 offense indices (1 .. T) of the teammates in order


def get_feature_set(feature_set: str | FeatureSet) -> FeatureSet:
    """The :class:`FeatureSet` named ``feature_set`` (a FeatureSet is returned as it is).

    Raises:
        ValueError: the name is not in :data:`FEATURE_SETS`.
    """
    if isinstance(feature_set, FeatureSet):
        return feature_set
    if feature_set not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {feature_set!r}; allowed: {sorted(FEATURE_SETS)}")
    return FEATURE_SETS[feature_set]


def feature_names(feature_set: str | FeatureSet, num_teammates: int) -> list[str]:
    """Names of the features in order: ``agent_<field>``, then ``teammate<i>_<field>``."""
    spec = get_feature_set(feature_set)
    names = [f"agent_{f}" for f in spec.agent_fields]
    for i in range(num_teammates):
        names += [f"teammate{i}_{f}" for f in spec.teammate_fields]
    return names


def num_features(feature_set: str | FeatureSet, num_teammates: int) -> int:
    """How many features ``feature_set`` gives with ``num_teammates`` teammates."""
    return get_feature_set(feature_set).num_features(num_teammates)


def _field_ranges(server: ServerParams) -> dict[str, tuple[float, float]]:
    """(low, high) of each field's normalisation range (raw units)."""
    half_len, half_wid = server.pitch_length / 2, server.pitch_width / 2
    return {
        "x": (0.0, half_len),
        "y": (-half_wid, half_wid),
        "ball_x": (0.0, half_len),
        "ball_y": (-half_wid, half_wid),
        "orientation": (-180.0, 180.0),
        "goal_angle": (0.0, 180.0),
        "opponent_dist": (0.0, math.hypot(half_len, server.pitch_width)),
        "pass_angle": (0.0, 2.0 * PASS_CONE),
    }


def feature_bounds(
    feature_set: str | FeatureSet, num_teammates: int, server: ServerParams | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """The raw values that map to -1 and +1, each ``[F]`` (float32, CPU)."""
    spec = get_feature_set(feature_set)
    ranges = _field_ranges(server or ServerParams())
    fields = list(spec.agent_fields) + list(spec.teammate_fields) * num_teammates
    bounds = torch.tensor([ranges[f] for f in fields], dtype=torch.float32).reshape(-1, 2)
    return bounds[:, 0], bounds[:, 1]


def normalize(
    raw: torch.Tensor,
    feature_set: str | FeatureSet,
    num_teammates: int,
    server: ServerParams | None = None,
) -> torch.Tensor:
    """Raw features ``[..., F]`` -> ``[..., F]`` in [-1, 1], clamped (HFO's normalisation)."""
    spec = get_feature_set(feature_set)
    _, scale, offset = _layout(spec, num_teammates, server or ServerParams(), raw.device)
    return torch.addcmul(offset.to(raw.dtype), raw, scale.to(raw.dtype)).clamp(-1.0, 1.0)


#: The per-player quantities :func:`player_features` computes, in the order it stacks them
#: (the ball's x and y, the same in every player's slot, only for the sets that read it).
_QUANTITIES = (
    "x",
    "y",
    "orientation",
    "goal_angle",
    "opponent_dist",
    "pass_angle",
    "ball_x",
    "ball_y",
)


@functools.lru_cache(maxsize=64)
def _layout(
    spec: FeatureSet, num_teammates: int, server: ServerParams, device: torch.device
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Where each feature comes from in the stacked ``[B, quantities x (1 + T)]`` values
    (``[F]`` long), and the scale and offset that normalise it (each ``[F]``)."""
    slots = 1 + num_teammates  # the agent, then the teammates nearest first
    columns = [_QUANTITIES.index(f) * slots for f in spec.agent_fields]
    for i in range(num_teammates):
        columns += [_QUANTITIES.index(f) * slots + 1 + i for f in spec.teammate_fields]
    low, high = feature_bounds(spec, num_teammates, server)
    scale = 2.0 / (high - low)
    return (
        torch.tensor(columns, dtype=torch.long, device=device),
        scale.to(device),
        (-1.0 - low * scale).to(device),
    )


def compute_features(
    state: WorldState, feature_set: str | FeatureSet = "paper", server: ServerParams | None = None
) -> Features:
    """The ad hoc agent's (offense player 0) features in every episode.

    Args:
        state: B episodes; the teammates are offense players 1 .. num_offense - 1.
        feature_set: a name in :data:`FEATURE_SETS` or a :class:`FeatureSet`.
        server: field dimensions (rcssserver defaults when None).

    Returns:
        :class:`Features` with ``F = num_features(feature_set, num_offense - 1)`` columns.
    """
    return player_features(
        state.player_pos, state.body, state.num_offense, feature_set, server, state.ball_pos
    )


def player_features(
    player_pos: torch.Tensor,
    body: torch.Tensor,
    num_offense: int,
    feature_set: str | FeatureSet = "paper",
    server: ServerParams | None = None,
    ball_pos: torch.Tensor | None = None,
) -> Features:
    """:func:`compute_features` from the players' positions ``[B, P, 2]`` and body directions
    ``[B, P]`` (offense first), and the ball's position ``[B, 2]`` for the feature sets that
    read it (the only parts of the state the features read)."""
    spec = get_feature_set(feature_set)
    if spec.reads_ball and ball_pos is None:
        raise ValueError(f"feature set {spec.name!r} reads the ball: pass ball_pos")
    server = server or ServerParams()
    num_teammates = num_offense - 1
    # batch-last, [P, B] each (see geometry.open_angles: several times faster on CPU)
    x, y = player_pos[..., 0].t().contiguous(), player_pos[..., 1].t().contiguous()
    body = body.t()
    opp_x, opp_y = x[num_offense:], y[num_offense:]  # [O, B]

    # the agent, then its teammates by distance from it (a stable sort keeps ties in index order)
    if num_teammates > 1:
        mate_dist = torch.hypot(x[1:num_offense] - x[:1], y[1:num_offense] - y[:1])  # [T, B]
        # (sorting along the last dimension of a contiguous [B, T] is the faster way here)
        order = mate_dist.t().contiguous().sort(dim=1, stable=True)[1].t() + 1  # [T, B]
        order = torch.cat((torch.zeros_like(order[:1]), order))  # [1 + T, B]
        x, y, body = x.gather(0, order), y.gather(0, order), body.gather(0, order)
        teammate_order = order[1:].t()
    else:
        batch = x.shape[1]
        teammate_order = torch.ones(batch, num_teammates, dtype=torch.long, device=x.device)
        x, y, body = x[:num_offense], y[:num_offense], body[:num_offense]  # [1 + T, B]

    goal, pass_angle, dist = goal_and_pass_angles(x, y, opp_x, opp_y, server)
    if opp_x.shape[0] > 0:
        opp_dist = dist.amin(dim=0)  # [1 + T, B]
    else:
        opp_dist = torch.full_like(x, _field_ranges(server)["opponent_dist"][1])
    pass_angle = torch.cat((torch.zeros_like(goal[:1]), pass_angle))  # [1 + T, B]
    quantities = [x, y, body.to(x.dtype), goal, opp_dist, pass_angle]  # _QUANTITIES
    if spec.reads_ball:  # the ball's rows, the same in every player's slot
        quantities += list(ball_pos.t().to(x.dtype)[:, None].expand(-1, x.shape[0], -1))
    values = torch.stack(quantities)
    columns = _layout(spec, num_teammates, server, x.device)[0]
    # [F, B] -> [B, F]: the agent's fields, then teammate-major
    raw = values.flatten(0, 1).index_select(0, columns).t().contiguous()
    return Features(
        raw=raw,
        normalized=normalize(raw, spec, num_teammates, server),
        teammate_order=teammate_order,
    )
