"""The ad hoc agent's features on hand-built states, their order, names and normalisation."""

from __future__ import annotations

import math

import pytest
import torch

from envs.hfo.features import (
    FEATURE_SETS,
    PRESET_FEATURE_SETS,
    FeatureSet,
    compute_features,
    feature_names,
    normalize,
    num_features,
    player_features,
)
from envs.hfo.geometry import BLOCK_RADIUS
from envs.hfo.params import HFOConfig
from envs.hfo.referee import sample_start
from envs.hfo.state import WorldState

MAX_DIST = math.hypot(52.5, 68.0)
POST = 7.01


def deg(x: float) -> float:
    return math.degrees(x)


def block(dist: float) -> float:
    """Half-width (deg) of the cone an opponent at ``dist`` blocks."""
    return deg(math.atan(BLOCK_RADIUS / dist))


def state_of(players, num_offense, body=None, ball=(0.0, 0.0)) -> WorldState:
    """One episode with the given player positions (offense first, goalie first on defense)."""
    players = torch.tensor([players], dtype=torch.float32)
    kw = {} if body is None else {"body": torch.tensor([body], dtype=torch.float32)}
    return WorldState.from_positions(torch.tensor([ball]), players, num_offense, **kw)


def by_name(features, feature_set, num_teammates) -> dict[str, float]:
    names = feature_names(feature_set, num_teammates)
    return dict(zip(names, features.raw[0].tolist(), strict=True))


# -------------------------------------------------------------------------------- hand-built


def test_limited_paper_features_by_hand():
    # agent (30, 0) facing 45 deg, teammate (40, 10); goalie (52.5, 0), defender (35, 0)
    state = state_of([[30, 0], [40, 10], [52.5, 0], [35, 0]], 2, body=[45, -90, 180, 0])
    out = compute_features(state, "paper")
    assert out.raw.shape == (1, 8) and out.normalized.shape == (1, 8)
    f = by_name(out, "paper", 1)

    assert f["agent_x"] == pytest.approx(30.0)
    assert f["agent_y"] == pytest.approx(0.0)
    assert f["agent_orientation"] == pytest.approx(45.0)
    # both opponents straight ahead: the defender (5 m) blocks more than the goalie (22.5 m)
    assert f["agent_goal_angle"] == pytest.approx(
        deg(math.atan(POST / 22.5)) - block(5.0), abs=1e-4
    )
    assert f["agent_opponent_dist"] == pytest.approx(5.0)

    # teammate at (40, 10): the goalie splits the goal, the defender is behind it
    top, bottom = deg(math.atan2(POST - 10, 12.5)), deg(math.atan2(-POST - 10, 12.5))
    goalie = deg(math.atan2(-10, 12.5))
    w = block(math.hypot(12.5, 10))
    expected = max(top - (goalie + w), (goalie - w) - bottom)
    assert f["teammate0_goal_angle"] == pytest.approx(expected, abs=1e-4)
    assert f["teammate0_opponent_dist"] == pytest.approx(math.hypot(5, 10), abs=1e-5)
    # pass along 45 deg: the defender (5 m, at 0 deg = -45 relative) clips the cone's lower edge;
    # the goalie (22.5 m) is farther than the teammate (14.1 m) and does not count
    assert f["teammate0_pass_angle"] == pytest.approx(90.0 - block(5.0), abs=1e-4)
    assert out.teammate_order.tolist() == [[1]]


def test_full_hfo_teammates_ordered_by_distance():
    # teammates 1, 2, 3 at distances 20, 5, 10 from the agent at (10, 0)
    offense = [[10, 0], [30, 0], [10, 5], [0, 0]]
    defense = [[52.5, 0], [45, 20], [45, -20], [40, 30], [40, -30]]
    state = state_of(offense + defense, 4)
    out = compute_features(state, "hfo")
    assert out.raw.shape == (1, 20)
    assert out.teammate_order.tolist() == [[2, 3, 1]]
    f = by_name(out, "hfo", 3)
    assert [f[f"teammate{i}_x"] for i in range(3)] == pytest.approx([10.0, 0.0, 30.0])
    assert [f[f"teammate{i}_y"] for i in range(3)] == pytest.approx([5.0, 0.0, 0.0])
    # the nearest opponent of each teammate, in the same order
    near = [min(math.dist(p, d) for d in defense) for p in ([10, 5], [0, 0], [30, 0])]
    assert [f[f"teammate{i}_opponent_dist"] for i in range(3)] == pytest.approx(near, abs=1e-4)


def test_teammates_at_equal_distance_keep_index_order():
    state = state_of([[10, 0], [10, 5], [10, -5], [5, 0], [52.5, 0]], 4)
    assert compute_features(state, "hfo").teammate_order.tolist() == [[1, 2, 3]]


def test_order_is_per_episode():
    players = torch.tensor(
        [
            [[10, 0], [30, 0], [10, 5], [0, 0], [52.5, 0]],
            [[10, 0], [11, 0], [30, 0], [20, 0], [52.5, 0]],
        ],
        dtype=torch.float32,
    )
    state = WorldState.from_positions(torch.zeros(2, 2), players, 4)
    out = compute_features(state, "hfo")
    assert out.teammate_order.tolist() == [[2, 3, 1], [1, 3, 2]]
    # each episode's features are those it has on its own
    for b in range(2):
        alone = compute_features(state.index(b), "hfo")
        assert torch.allclose(out.raw[b], alone.raw[0])


def test_no_defenders_gives_max_distance_and_free_angles():
    state = state_of([[42.5, 0], [30, 0]], 2)
    f = by_name(compute_features(state, "paper"), "paper", 1)
    assert f["agent_opponent_dist"] == pytest.approx(MAX_DIST)
    assert f["teammate0_opponent_dist"] == pytest.approx(MAX_DIST)
    assert f["agent_goal_angle"] == pytest.approx(2 * deg(math.atan(POST / 10)), abs=1e-4)
    assert f["teammate0_goal_angle"] == pytest.approx(2 * deg(math.atan(POST / 22.5)), abs=1e-4)
    assert f["teammate0_pass_angle"] == pytest.approx(90.0)


def test_normalisation_by_hand():
    # agent at (52.5, 34) facing 90 deg, teammate at (0, -34); goalie 10 m from the teammate
    state = state_of([[52.5, 34], [0, -34], [10, -34]], 2, body=[90, 0, 0])
    out = compute_features(state, "hfo")
    f = dict(zip(feature_names("hfo", 1), out.normalized[0].tolist(), strict=True))
    assert f["agent_x"] == pytest.approx(1.0)
    assert f["agent_y"] == pytest.approx(1.0)
    assert f["agent_orientation"] == pytest.approx(0.5)
    assert f["teammate0_x"] == pytest.approx(-1.0)
    assert f["teammate0_y"] == pytest.approx(-1.0)
    assert f["teammate0_opponent_dist"] == pytest.approx(2 * 10 / MAX_DIST - 1, abs=1e-5)
    raw = dict(zip(feature_names("hfo", 1), out.raw[0].tolist(), strict=True))
    assert f["agent_goal_angle"] == pytest.approx(raw["agent_goal_angle"] / 90 - 1, abs=1e-5)
    assert f["teammate0_pass_angle"] == pytest.approx(raw["teammate0_pass_angle"] / 45 - 1)
    assert torch.equal(out.normalized, normalize(out.raw, "hfo", 1))


def test_normalisation_clamps_outside_the_half_field():
    # a player in the margin beyond the midline and the touchline
    state = state_of([[-3, 36], [20, 0], [52.5, 0]], 2)
    out = compute_features(state, "paper")
    assert out.raw[0, 0] == pytest.approx(-3.0)
    assert out.normalized[0, :2].tolist() == pytest.approx([-1.0, 1.0])


# -------------------------------------------------------------------------- random states


@pytest.mark.parametrize(
    ("preset", "feature_set", "count"), [("limited", "paper", 8), ("full", "hfo", 20)]
)
def test_random_starts_stay_in_range(preset, feature_set, count):
    config = HFOConfig.preset(preset)
    state = sample_start(config, 10_000, torch.Generator().manual_seed(0))
    out = compute_features(state, feature_set)
    assert out.raw.shape == out.normalized.shape == (10_000, count)
    assert out.teammate_order.shape == (10_000, config.num_offense - 1)
    assert torch.isfinite(out.raw).all()
    assert (out.normalized >= -1).all() and (out.normalized <= 1).all()
    # the teammate order is a permutation of 1 .. T, by ascending distance
    assert (out.teammate_order.sort(dim=1).values == torch.arange(1, config.num_offense)).all()
    mates = state.player_pos.gather(1, out.teammate_order[..., None].expand(-1, -1, 2))
    dist = (mates - state.player_pos[:, :1]).norm(dim=-1)
    assert (dist[:, 1:] >= dist[:, :-1]).all()
    assert PRESET_FEATURE_SETS[preset] == feature_set


# ------------------------------------------------------------------------------ names, errors


@pytest.mark.parametrize("feature_set", sorted(FEATURE_SETS))
@pytest.mark.parametrize("num_teammates", [0, 1, 3])
def test_names_match_counts(feature_set, num_teammates):
    names = feature_names(feature_set, num_teammates)
    per_mate = {"paper": 3, "hfo": 5, "paper_ball": 3, "hfo_ball": 5}[feature_set]
    own = 7 if feature_set.endswith("_ball") else 5
    assert len(names) == num_features(feature_set, num_teammates) == own + per_mate * num_teammates
    assert len(set(names)) == len(names)
    offense = [[10.0 + 5 * i, 0.0] for i in range(num_teammates + 1)]
    state = state_of([*offense, [52.5, 0.0]], num_teammates + 1)
    assert compute_features(state, feature_set).raw.shape == (1, len(names))


def test_paper_counts():
    assert num_features("paper", 1) == 8
    assert num_features("hfo", 3) == 20
    assert feature_names("hfo", 1)[5:] == [
        "teammate0_x",
        "teammate0_y",
        "teammate0_goal_angle",
        "teammate0_opponent_dist",
        "teammate0_pass_angle",
    ]


@pytest.mark.parametrize("base", ["paper", "hfo"])
def test_ball_variants_add_the_ball_after_the_agents_own_fields(base):
    # agent (30, 0), teammates (40, 10) and (20, -5); goalie, defender; the ball at (41, 9.5)
    players = [[30, 0], [40, 10], [20, -5], [52.5, 0], [35, 0]]
    state = state_of(players, 3, body=[45, -90, 0, 180, 0], ball=(41.0, 9.5))
    plain, with_ball = compute_features(state, base), compute_features(state, f"{base}_ball")
    names = feature_names(f"{base}_ball", 2)
    assert names[5:7] == ["agent_ball_x", "agent_ball_y"]
    assert with_ball.raw[0, 5:7].tolist() == pytest.approx([41.0, 9.5])
    assert with_ball.normalized[0, 5:7].tolist() == pytest.approx([41.0 / 26.25 - 1, 9.5 / 34])
    keep = [i for i in range(len(names)) if i not in (5, 6)]
    assert torch.equal(with_ball.raw[:, keep], plain.raw)
    with pytest.raises(ValueError, match="reads the ball: pass ball_pos"):
        player_features(state.player_pos, state.body, 3, f"{base}_ball")


def test_unknown_feature_set_names_the_allowed_ones():
    state = state_of([[10, 0], [20, 0], [52.5, 0]], 2)
    for call in (
        lambda: compute_features(state, "paperz"),
        lambda: feature_names("paperz", 1),
        lambda: num_features("paperz", 1),
    ):
        with pytest.raises(ValueError, match="paperz") as err:
            call()
        assert "'hfo'" in str(err.value) and "'paper'" in str(err.value)


def test_custom_feature_set():
    spec = FeatureSet("mine", ("x", "y"), ("pass_angle",))
    state = state_of([[10, 0], [20, 0], [52.5, 0]], 2)
    assert compute_features(state, spec).raw[0].tolist() == pytest.approx([10.0, 0.0, 90.0])
    with pytest.raises(ValueError, match="speed"):
        FeatureSet("bad", ("x", "speed"), ())


def test_every_preset_has_its_feature_set():
    from envs.hfo.features import PRESET_FEATURE_SETS
    from envs.hfo.params import PRESETS, HFOConfig

    assert set(PRESET_FEATURE_SETS) == set(PRESETS)
    for name, feature_set in PRESET_FEATURE_SETS.items():
        limited = HFOConfig.preset(name).num_offense == 2
        assert feature_set == ("paper" if limited else "hfo"), name
