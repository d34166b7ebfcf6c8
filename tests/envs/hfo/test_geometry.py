"""Open angles, the ball's decaying path and reach times against hand-computed values."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from envs.hfo.geometry import (
    BLOCK_RADIUS,
    ball_path,
    ball_travel,
    cycles_to_travel,
    goal_and_pass_angles,
    goal_opening_angle,
    pass_opening_angle,
    widest_gap,
)

DEG = 180.0 / math.pi
DECAY = 0.94


def deg_atan(x: float) -> float:
    return math.degrees(math.atan(x))


def gap(lo: float, hi: float, intervals: list[tuple[float, float]]) -> float:
    """widest_gap of one range and a list of (lo, hi) intervals, as a float."""
    block = torch.tensor(intervals, dtype=torch.float32).reshape(1, -1, 2)
    return float(widest_gap(torch.tensor([lo]), torch.tensor([hi]), block[..., 0], block[..., 1]))


# ------------------------------------------------------------------------------- widest_gap


@pytest.mark.parametrize(
    ("intervals", "expected"),
    [
        ([], 90.0),  # nothing blocks
        ([(-10.0, 0.0)], 45.0),  # [-45, -10] 35, [0, 45] 45
        ([(-10.0, 0.0), (-5.0, 20.0)], 35.0),  # overlapping: blocked [-10, 20]
        ([(-30.0, 30.0), (-10.0, 10.0)], 15.0),  # nested: blocked [-30, 30]
        ([(20.0, 30.0), (-30.0, -20.0)], 40.0),  # unsorted: middle [-20, 20]
        ([(-50.0, 50.0)], 0.0),  # fully blocked
        ([(-45.0, 0.0), (0.0, 45.0)], 0.0),  # fully blocked by two touching intervals
        ([(-90.0, -50.0), (50.0, 60.0)], 90.0),  # wholly outside the range
        ([(-60.0, -35.0)], 80.0),  # partly outside: blocked [-45, -35]
        ([(10.0, 5.0)], 90.0),  # empty (lo > hi) inside the range: blocks nothing
        ([(10.0, 5.0), (-10.0, 0.0)], 45.0),  # empty beside a real one
        ([(math.inf, -math.inf)], 90.0),  # the empty interval pass_opening_angle uses
    ],
)
def test_widest_gap_hand_made_intervals(intervals, expected):
    assert gap(-45.0, 45.0, intervals) == pytest.approx(expected, abs=1e-5)


def brute_force_gap(lo: float, hi: float, intervals: list[tuple[float, float]]) -> float:
    """The widest gap by walking a fine grid of the range: a point is free if no non-empty
    interval holds it (intervals are closed; a free run's width is its extent)."""
    steps = 4000
    points = [lo + (hi - lo) * i / steps for i in range(steps + 1)]
    free = [not any(a <= p <= b for a, b in intervals if a <= b) for p in points]
    widest = run = 0.0
    for i in range(1, len(points)):
        run = run + (points[i] - points[i - 1]) if free[i] and free[i - 1] else 0.0
        widest = max(widest, run)
    return widest


def test_widest_gap_matches_a_brute_force_walk():
    gen = torch.Generator().manual_seed(0)
    for _ in range(60):
        m = int(torch.randint(0, 6, (1,), generator=gen))
        ends = torch.rand(m, 2, generator=gen) * 120.0 - 60.0  # some empty (lo > hi)
        intervals = [(float(a), float(b)) for a, b in ends]
        expected = brute_force_gap(-45.0, 45.0, intervals)
        assert gap(-45.0, 45.0, intervals) == pytest.approx(expected, abs=0.1), intervals


def test_widest_gap_is_batched():
    lo, hi = torch.tensor([0.0, -1.0]), torch.tensor([10.0, 1.0])
    block_lo = torch.tensor([[2.0, 6.0], [-2.0, 3.0]])
    block_hi = torch.tensor([[3.0, 7.0], [2.0, 4.0]])
    out = widest_gap(lo, hi, block_lo, block_hi)
    assert out.shape == (2,)
    assert out.tolist() == pytest.approx([3.0, 0.0])


# ----------------------------------------------------------------------- goal_opening_angle


def goal_angle(point, opponents) -> float:
    points = torch.tensor([[point]], dtype=torch.float32)  # [1, 1, 2]
    opp = torch.tensor([opponents], dtype=torch.float32).reshape(1, -1, 2)
    return float(goal_opening_angle(points, opp))


def test_goal_angle_unblocked():
    assert goal_angle((42.5, 0.0), []) == pytest.approx(2 * deg_atan(7.01 / 10), abs=1e-4)


def test_goal_angle_goalie_in_the_middle_leaves_the_larger_half():
    half = deg_atan(7.01 / 10)
    blocked = deg_atan(BLOCK_RADIUS / 10)
    assert goal_angle((42.5, 0.0), [(52.5, 0.0)]) == pytest.approx(half - blocked, abs=1e-4)


def test_goal_angle_goalie_off_centre_leaves_the_larger_side():
    # goalie at (52.5, 3): centre atan(0.3) above the goal's centre direction
    half, centre = deg_atan(7.01 / 10), deg_atan(0.3)
    blocked = deg_atan(BLOCK_RADIUS / math.hypot(10, 3))
    expected = (centre - blocked) + half  # from the bottom post up to the goalie's cone
    assert goal_angle((42.5, 0.0), [(52.5, 3.0)]) == pytest.approx(expected, abs=1e-4)


def test_goal_angle_opponent_off_to_the_side_does_not_block():
    free = 2 * deg_atan(7.01 / 10)
    assert goal_angle((42.5, 0.0), [(45.0, 15.0), (30.0, -5.0)]) == pytest.approx(free, abs=1e-4)


def test_goal_angle_from_an_off_centre_point():
    # from (32.5, 20): posts at (52.5, +-7.01)
    expected = math.degrees(math.atan2(-12.99, 20.0) - math.atan2(-27.01, 20.0))
    assert goal_angle((32.5, 20.0), []) == pytest.approx(expected, abs=1e-4)
    # a goalie at (52.5, 0) splits it, seen from where it stands
    goalie = math.degrees(math.atan2(-20.0, 20.0))
    blocked = deg_atan(BLOCK_RADIUS / math.hypot(20.0, 20.0))
    top, bottom = math.degrees(math.atan2(-12.99, 20.0)), math.degrees(math.atan2(-27.01, 20.0))
    split = max(top - (goalie + blocked), (goalie - blocked) - bottom)
    assert goal_angle((32.5, 20.0), [(52.5, 0.0)]) == pytest.approx(split, abs=1e-4)


def test_goal_angle_batched_points():
    points = torch.tensor([[[42.5, 0.0], [32.5, 0.0]], [[42.5, 0.0], [42.5, 0.0]]])  # [2, 2, 2]
    opponents = torch.tensor([[[52.5, 0.0]], [[0.0, 30.0]]])  # [2, 1, 2]
    out = goal_opening_angle(points, opponents)
    assert out.shape == (2, 2)
    expected = [
        [
            deg_atan(7.01 / 10) - deg_atan(BLOCK_RADIUS / 10),
            deg_atan(7.01 / 20) - deg_atan(0.5425 / 20),
        ],
        [2 * deg_atan(7.01 / 10)] * 2,
    ]
    assert out.tolist()[0] == pytest.approx(expected[0], abs=1e-4)
    assert out.tolist()[1] == pytest.approx(expected[1], abs=1e-4)


# ----------------------------------------------------------------------- pass_opening_angle


def pass_angle(passer, receivers, opponents) -> list[float]:
    p = torch.tensor([passer], dtype=torch.float32)  # [1, 2]
    r = torch.tensor([receivers], dtype=torch.float32).reshape(1, -1, 2)
    o = torch.tensor([opponents], dtype=torch.float32).reshape(1, -1, 2)
    return pass_opening_angle(p, r, o)[0].tolist()


def test_pass_angle_free_cone():
    assert pass_angle((10.0, 0.0), [(30.0, 0.0)], []) == pytest.approx([90.0])
    # an opponent farther than the receiver, even right behind it, does not count
    assert pass_angle((10.0, 0.0), [(30.0, 0.0)], [(35.0, 0.0)]) == pytest.approx([90.0])


def test_pass_angle_opponent_halfway_on_the_line():
    d = 10.0
    expected = 45.0 - deg_atan(BLOCK_RADIUS / d)
    assert pass_angle((10.0, 0.0), [(30.0, 0.0)], [(20.0, 0.0)]) == pytest.approx(
        [expected], abs=1e-4
    )


def test_pass_angle_per_receiver():
    # the opponent at (20, 0) is nearer than the receiver along +x, off the cone of the one along
    # +y, and farther than the short receiver along -x
    out = pass_angle((10.0, 0.0), [(30.0, 0.0), (10.0, 20.0), (5.0, 0.0)], [(20.0, 0.0)])
    assert out == pytest.approx([45.0 - deg_atan(BLOCK_RADIUS / 10), 90.0, 90.0], abs=1e-4)


def test_pass_angle_opponent_at_the_edge_of_the_cone():
    # an opponent 30 deg off the line at distance 10 blocks [30 - w, 30 + w] of [-45, 45]
    w = deg_atan(BLOCK_RADIUS / 10)
    opp = (10.0 + 10 * math.cos(math.radians(30)), 10 * math.sin(math.radians(30)))
    assert pass_angle((10.0, 0.0), [(30.0, 0.0)], [opp]) == pytest.approx([75.0 - w], abs=1e-3)


# ------------------------------------------------------------------------- ball path, reach


def test_ball_path_matches_noiseless_physics(world):
    # players far away so that nothing collides; speed below the 3.0 cap
    w = world(
        ball=[[10.0, 0.0], [20.0, 10.0]],
        players=[[[0.0, -30.0]], [[0.0, -30.0]]],
        ball_vel=[[2.5, 0.0], [1.2, -1.6]],
    )
    path = ball_path(w.state.ball_pos, w.state.ball_vel, 15, w.server.ball_decay)  # [2, 15, 2]
    assert path.shape == (2, 15, 2)
    for k in range(15):
        assert torch.allclose(path[:, k], w.state.ball_pos, atol=1e-4), k
        w.step()


def test_ball_travel_matches_path():
    speed = torch.tensor([2.0])
    path = ball_path(torch.zeros(1, 2), torch.tensor([[2.0, 0.0]]), 10, DECAY)
    travel = ball_travel(speed, torch.arange(10.0), DECAY)
    assert torch.allclose(path[0, :, 0], travel, atol=1e-5)


def test_cycles_to_travel_inverts_ball_travel():
    speed = torch.tensor([2.7, 1.0, 0.5])
    for k in (1.0, 3.0, 10.0, 25.0):
        dist = ball_travel(speed, k, DECAY)
        assert torch.allclose(cycles_to_travel(speed, dist, DECAY), torch.full((3,), k), atol=1e-3)


def test_cycles_to_travel_is_inf_beyond_reach():
    speed = torch.tensor([2.0, 2.0, 2.0])
    reach = 2.0 / (1.0 - DECAY)  # 33.3 m: where the ball stops
    out = cycles_to_travel(speed, torch.tensor([reach * 0.99, reach * 1.01, 100.0]), DECAY)
    assert math.isfinite(out[0])
    assert math.isinf(out[1]) and math.isinf(out[2])
    assert cycles_to_travel(torch.tensor([0.0]), torch.tensor([1.0]), DECAY).isinf().all()
    assert cycles_to_travel(torch.tensor([1.0]), torch.tensor([0.0]), DECAY).tolist() == [0.0]


def test_fused_goal_and_pass_angles_equal_the_separate_ones():
    gen = torch.Generator().manual_seed(1)
    players = torch.rand(500, 4, 2, generator=gen) * torch.tensor([60.0, 76.0]) - torch.tensor(
        [5.0, 38.0]
    )  # [B, 4, 2]: a passer and three receivers, anywhere near the half field
    opponents = torch.rand(500, 5, 2, generator=gen) * torch.tensor([60.0, 76.0]) - torch.tensor(
        [5.0, 38.0]
    )
    x, y = players[..., 0].t().contiguous(), players[..., 1].t().contiguous()  # [Q, B]
    ox, oy = opponents[..., 0].t().contiguous(), opponents[..., 1].t().contiguous()
    goal, passes, dist = goal_and_pass_angles(x, y, ox, oy)
    assert torch.allclose(goal.t(), goal_opening_angle(players, opponents), atol=1e-4)
    assert torch.allclose(
        passes.t(), pass_opening_angle(players[:, 0], players[:, 1:], opponents), atol=1e-4
    )
    expected = (players[:, :, None] - opponents[:, None]).norm(dim=-1)  # [B, Q, O]
    assert torch.allclose(dist.permute(2, 1, 0), expected, atol=1e-4)


@pytest.mark.parametrize("m", range(1, 9))
def test_sorted_rows_sorts_every_zero_one_column(m):
    """The sorting networks (and the fallback beyond them) sort: by the zero-one principle a
    network that sorts every 0/1 input sorts every input."""
    from envs.hfo.geometry import _sorted_rows

    columns = torch.tensor(list(itertools.product((0.0, 1.0), repeat=m))).reshape(-1, m).t()
    assert torch.equal(_sorted_rows(columns.contiguous()), columns.sort(dim=0).values)
