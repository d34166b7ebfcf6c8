"""End statuses on hand-built positions, their order, and the start distribution."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.params import HFOConfig
from envs.hfo.referee import sample_start
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Commands, Status, WorldState

GOALIE_HOME = [52.5, 0.0]
FIELD_FAR = [30.0, 25.0]
OFFENSE_FAR = [5.0, -25.0]


def run(config, ball, players, ball_vel=(0.0, 0.0), cycles=1, **fields):
    """Step a deterministic simulator from a hand-built state; return the state after it."""
    config = HFOConfig(**{**config.to_dict(), "deterministic": True, "server": config.server})
    sim = HFOSimulator(config, batch_size=1)
    state = WorldState.from_positions(
        torch.tensor([ball]),
        torch.tensor([players]),
        config.num_offense,
        ball_vel=torch.tensor([ball_vel]),
    )
    sim.state = state.replace(
        **{k: torch.tensor([v], dtype=torch.int32) for k, v in fields.items()}
    )
    for _ in range(cycles):
        sim.step(Commands.none(1, config.num_players))
    return sim.state


def status(state) -> Status:
    return Status(int(state.status[0]))


def test_goal_between_the_posts(limited):
    s = run(limited, [51.0, 3.0], [OFFENSE_FAR, OFFENSE_FAR, [52.5, -20.0], FIELD_FAR], (2.5, 0.5))
    assert status(s) == Status.GOAL


def test_ball_past_goal_line_outside_the_posts_is_out(limited):
    # HFORef tests the previous cycle's ball position (inHFOArea(M_prev_ball_pos)): one cycle late
    players = [OFFENSE_FAR, OFFENSE_FAR, [52.5, -20.0], FIELD_FAR]
    assert status(run(limited, [51.5, 9.0], players, (2.0, 0.0), cycles=1)) == Status.IN_GAME
    s = run(limited, [51.5, 9.0], players, (2.0, 0.0), cycles=2)
    assert status(s) == Status.OUT_OF_BOUNDS and int(s.cycle[0]) == 2


@pytest.mark.parametrize(
    ("ball", "vel"),
    [([30.0, 33.5], (0.0, 1.0)), ([0.5, 0.0], (-1.0, 0.0)), ([20.0, -33.9], (0, -1))],
)
def test_ball_leaving_the_half_field_is_out(limited, ball, vel):
    # the centre leaves in cycle 1; HFORef declares it on the next cycle
    players = [OFFENSE_FAR, OFFENSE_FAR, GOALIE_HOME, FIELD_FAR]
    assert status(run(limited, ball, players, vel, cycles=1)) == Status.IN_GAME
    assert status(run(limited, ball, players, vel, cycles=2)) == Status.OUT_OF_BOUNDS


def test_goalie_captures_at_once(limited):
    s = run(limited, [51.5, 0.0], [OFFENSE_FAR, OFFENSE_FAR, [52.2, 0.5], FIELD_FAR])
    assert status(s) == Status.CAPTURED_BY_DEFENSE
    assert int(s.cycle[0]) == 1


def test_field_defender_captures_a_cycle_after_its_second_hold(limited):
    # HFORef: M_take_time reaches TURNOVER_TIME = 2 in the scan of cycle 2; the test that ends
    # the episode comes first in analyse(), so cycle 3 declares it
    players = [OFFENSE_FAR, OFFENSE_FAR, GOALIE_HOME, [30.8, 0.0]]
    s = run(limited, [30.0, 0.0], players, cycles=2)
    assert status(s) == Status.IN_GAME and int(s.defense_hold[0]) == 2
    s = run(limited, [30.0, 0.0], players, cycles=3)
    assert status(s) == Status.CAPTURED_BY_DEFENSE and int(s.cycle[0]) == 3


def test_contested_ball_counts_for_the_offense(limited):
    # HFORef scans the offense (left team) first: an attacker in reach sets offense_poss, which
    # resets M_take_time after the first defender in reach added one
    players = [[29.2, 0.0], OFFENSE_FAR, GOALIE_HOME, [30.8, 0.0]]
    s = run(limited, [30.0, 0.0], players, cycles=5)
    assert status(s) == Status.IN_GAME and int(s.defense_hold[0]) == 0
    assert int(s.holder[0]) == 3  # the last player the scan found: the defender


def test_contested_ball_with_the_goalie_is_captured(limited):
    players = [[51.2, 0.0], OFFENSE_FAR, [52.8, 0.0], FIELD_FAR]
    s = run(limited, [52.0, 0.0], players, cycles=1)
    assert status(s) == Status.CAPTURED_BY_DEFENSE and int(s.cycle[0]) == 1


def test_the_offense_alone_in_reach_restarts_the_defenders_count(limited):
    offense_only = [[29.2, 0.0], OFFENSE_FAR, GOALIE_HOME, FIELD_FAR]
    s = run(limited, [30.0, 0.0], offense_only, cycles=1, defense_hold=1)
    assert status(s) == Status.IN_GAME and int(s.defense_hold[0]) == 0


def test_untouched_ball_times_out_on_the_102nd_untouched_cycle(limited):
    # HFORef: "M_untouched_time > hfo_max_untouched_time" is tested before the cycle's count
    players = [OFFENSE_FAR, OFFENSE_FAR, GOALIE_HOME, FIELD_FAR]
    s = run(limited, [20.0, 0.0], players, cycles=101)
    assert status(s) == Status.IN_GAME and int(s.untouched[0]) == 101
    s = run(limited, [20.0, 0.0], players, cycles=102)
    assert status(s) == Status.OUT_OF_TIME and int(s.cycle[0]) == 102


def test_time_limit_ends_a_touched_episode_on_cycle_501(limited):
    # HFORef: "time - M_time > hfo_max_trial_time"
    players = [[19.5, 0.0], OFFENSE_FAR, GOALIE_HOME, FIELD_FAR]  # ball in reach: never untouched
    s = run(limited, [20.0, 0.0], players, cycles=2, cycle=498)
    assert status(s) == Status.IN_GAME and int(s.cycle[0]) == 500
    s = run(limited, [20.0, 0.0], players, cycles=3, cycle=498)
    assert status(s) == Status.OUT_OF_TIME and int(s.cycle[0]) == 501


def test_goal_wins_over_a_defender_touch_in_the_same_cycle(limited):
    # the ball crosses the line (52.4 -> 52.7) while a defender that held it once is within reach
    players = [OFFENSE_FAR, OFFENSE_FAR, [52.5, -20.0], [53.3, 0.9]]
    s = run(limited, [52.4, 0.0], players, (0.3, 0.0), defense_hold=1)
    assert status(s) == Status.GOAL


def test_goal_wins_over_the_goalie_in_reach(limited):
    s = run(limited, [52.4, 0.0], [OFFENSE_FAR, OFFENSE_FAR, [53.3, 0.9], FIELD_FAR], (0.3, 0.0))
    assert status(s) == Status.GOAL


def test_out_wins_over_capture(limited):
    s = run(
        limited,
        [30.0, 33.9],
        [OFFENSE_FAR, OFFENSE_FAR, GOALIE_HOME, [30.5, 34.5]],
        (0.0, 0.5),
        defense_hold=1,
        cycles=2,
    )
    assert status(s) == Status.OUT_OF_BOUNDS  # the defense's count reached 2 in cycle 1


def test_ended_episode_keeps_its_status_and_state(limited):
    players = [OFFENSE_FAR, OFFENSE_FAR, [52.2, 0.5], FIELD_FAR]
    once = run(limited, [51.5, 0.0], players, (1.0, 0.0), cycles=1)
    later = run(limited, [51.5, 0.0], players, (1.0, 0.0), cycles=5)
    assert status(later) == Status.CAPTURED_BY_DEFENSE
    assert torch.equal(once.pos, later.pos) and int(later.cycle[0]) == 1


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_start_positions_stay_in_range_and_fill_it(preset):
    config = HFOConfig.preset(preset)
    state = sample_start(config, 10_000, torch.Generator().manual_seed(0))
    ball = state.ball_pos
    assert ball[:, 0].min() >= 0.0 and ball[:, 0].max() <= 13.125
    assert ball[:, 0].min() < 0.1 and ball[:, 0].max() > 13.0  # fills [0, 13.125]
    assert ball[:, 1].abs().max() <= 27.2 and ball[:, 1].abs().max() > 27.0

    n_off = config.num_offense
    offense = state.player_pos[:, :n_off]
    assert offense[..., 0].min() >= 0 and offense[..., 0].max() <= 52.5
    assert offense[..., 1].abs().max() <= 34.0
    # unclamped offense players sit at a vertex of the 21 m square, shifted by U[0, 10.5]
    offset = offense - ball[:, None]
    inside = (offense[..., 0] > 0) & (offense[..., 0] < 52.5) & (offense[..., 1].abs() < 34)
    for axis in range(2):
        o = offset[..., axis][inside]
        assert ((o >= -10.5 - 1e-4) & (o <= 21.0 + 1e-4)).all()
        assert not ((o > 1e-4) & (o < 10.5 - 1e-4)).any()  # the gap between the two vertex ranges
        assert o.min() < -10.3 and o.max() > 20.8
    # distinct vertices: offense players of one episode never share both corner signs
    corner = (offset > 5.25).int()
    same = (corner[:, 0] == corner[:, 1]).all(-1) & inside[:, 0] & inside[:, 1]
    assert not same.any()

    goalie = state.player_pos[:, n_off]
    assert torch.equal(goalie, torch.tensor([52.5, 0.0]).expand_as(goalie))
    field = state.player_pos[:, n_off + 1 :]
    assert field[..., 0].min() >= 26.25 and field[..., 0].max() <= 52.5
    assert field[..., 0].min() < 26.4 and field[..., 0].max() > 52.3
    assert field[..., 1].abs().max() <= 27.2
    assert (state.body.abs() <= 180).all() and state.body.std() > 90
    assert (state.status == Status.IN_GAME).all() and (state.vel == 0).all()


def test_hfo_later_start_rules():
    state = sample_start(HFOConfig.preset("hfo_later"), 5000, torch.Generator().manual_seed(1))
    assert state.ball_pos[:, 0].max() <= 10.5 and state.ball_pos[:, 0].max() > 10.3
    field = state.player_pos[:, 3]
    assert field[:, 0].min() >= 42.0 and field[:, 0].min() < 42.2
