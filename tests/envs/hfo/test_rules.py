"""rcssserver's goal posts, the goal test, and the paper_2015 / hfo_later rule sets."""

from __future__ import annotations

import math

import pytest
import torch

from envs.hfo.params import HFO_OFFSETS, ConfigError, HFOConfig, ServerParams
from envs.hfo.referee import judge, offense_slots, sample_start
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Command, Commands, Status, WorldState

SERVER = ServerParams()
FAR_OFF = [5.0, -25.0]
FAR_DEF = [30.0, 25.0]
GOALIE_AWAY = [52.5, -20.0]  # keeps the goalie out of the way of the posts' tests


def sim_from(config, ball, players, ball_vel=(0.0, 0.0), body=None, **fields):
    config = HFOConfig(**{**config.to_dict(), "deterministic": True, "server": config.server})
    sim = HFOSimulator(config, 1)
    state = WorldState.from_positions(
        torch.tensor([ball]),
        torch.tensor([players]),
        config.num_offense,
        ball_vel=torch.tensor([ball_vel]),
        body=None if body is None else torch.tensor([body]),
    )
    sim.state = state.replace(**{k: torch.tensor([v]) for k, v in fields.items()})
    return sim


def play(sim, cycles, cmds=None):
    cmds = cmds if cmds is not None else Commands.none(1, sim.num_players)
    for _ in range(cycles):
        sim.step(cmds)
    return sim.state


def status(state) -> Status:
    return Status(int(state.status[0]))


# --- posts -----------------------------------------------------------------------------------


def test_posts_sit_outside_the_mouth():
    (x, y), (_, y2) = SERVER.post_centres
    assert (x, y, y2) == pytest.approx((52.44, 7.07, -7.07))


def test_a_ball_along_y_6_92_scores_untouched(limited):
    # 7.07 - 6.92 = 0.15 > post radius + ball radius = 0.145: it passes the post
    sim = sim_from(limited, [45.0, 6.92], [FAR_OFF, FAR_OFF, GOALIE_AWAY, FAR_DEF], (2.5, 0.0))
    state = play(sim, 6)
    assert status(state) == Status.GOAL
    assert state.ball_pos[0, 1].item() == pytest.approx(6.92)


@pytest.mark.parametrize(("y", "back"), [(6.95, False), (7.07, True)])
def test_a_ball_hitting_the_post_is_reflected_in_the_same_cycle(limited, y, back):
    sim = sim_from(limited, [45.0, y], [FAR_OFF, FAR_OFF, GOALIE_AWAY, FAR_DEF], (2.5, 0.0))
    post = torch.tensor(SERVER.post_centres[0])
    for _ in range(4):  # it reaches the post in cycle 4 (45 + 2.5 + 2.35 + 2.21 > 52.3)
        before = sim.state.ball_pos[0].clone()
        state = sim.step(Commands.none(1, 4))
        assert (state.ball_pos[0] - post).norm().item() >= 0.145 - 1e-5
    assert before[0].item() < 52.3
    if back:  # head on: straight back
        assert state.ball_vel[0, 0].item() < 0 and state.ball_pos[0, 0].item() < 52.3
    else:  # a glancing hit: deflected towards the goal's centre
        assert state.ball_vel[0, 1].item() < 0


@pytest.mark.parametrize(("y", "expected"), [(7.06, Status.GOAL), (7.08, Status.IN_GAME)])
def test_the_goal_test_alone_uses_half_width_plus_post_radius(limited, y, expected):
    # a ball placed past the posts crossing x = 52.585: goal when |y| <= 7.01 + 0.06 at the
    # crossing (Referee::crossGoalLine); 7.08 is not (out, declared the next cycle)
    for sign in (1.0, -1.0):
        state = WorldState.from_positions(
            torch.tensor([[52.7, sign * y]]),
            torch.tensor([[FAR_OFF, FAR_OFF, GOALIE_AWAY, FAR_DEF]]),
            2,
        )
        judged = judge(torch.tensor([[52.5, sign * y]]), state, limited)
        assert status(judged) == expected
        if expected == Status.IN_GAME:  # the ball is outside: OUT_OF_BOUNDS on the next cycle
            again = judge(state.ball_pos, judged, limited)
            assert status(again) == Status.OUT_OF_BOUNDS


def test_a_player_running_into_a_post_is_pushed_off(limited):
    (px, py), _ = SERVER.post_centres
    sim = sim_from(limited, FAR_OFF, [[px - 3.0, py], FAR_OFF, GOALIE_AWAY, FAR_DEF])
    cmds = Commands.none(1, 4)
    cmds.kind[0, 0], cmds.power[0, 0] = int(Command.DASH), 100.0
    for _ in range(8):
        state = sim.step(cmds)
        d = (state.player_pos[0, 0] - torch.tensor([px, py])).norm().item()
        assert d >= SERVER.goal_post_radius + SERVER.player_size - 1e-4
    assert state.player_pos[0, 0, 0].item() < px  # it stays in front of the post


def test_a_player_placed_inside_a_post_is_pushed_out(limited):
    (px, py), _ = SERVER.post_centres
    sim = sim_from(limited, FAR_OFF, [[px - 0.1, py + 0.05], FAR_OFF, GOALIE_AWAY, FAR_DEF])
    state = play(sim, 1)
    d = (state.player_pos[0, 0] - torch.tensor([px, py])).norm().item()
    assert d == pytest.approx(SERVER.goal_post_radius + SERVER.player_size, abs=1e-4)


# --- the paper_2015 referee ------------------------------------------------------------------


@pytest.fixture
def paper():
    return HFOConfig.preset("paper_2015")


@pytest.mark.parametrize("defender", [[30.0, 1.5], [30.0, -1.6]])
def test_paper_capture_is_two_cycles_alone_within_1_6275(paper, limited, defender):
    players = [FAR_OFF, FAR_OFF, [52.5, 0.0], defender]
    assert status(play(sim_from(paper, [30.0, 0.0], players), 1)) == Status.IN_GAME
    state = play(sim_from(paper, [30.0, 0.0], players), 2)
    assert status(state) == Status.CAPTURED_BY_DEFENSE and int(state.cycle[0]) == 2
    # HFORef's reach is 1.085 m: the same defender never captures there
    assert status(play(sim_from(limited, [30.0, 0.0], players), 5)) == Status.IN_GAME


def test_paper_nobody_holds_a_ball_two_players_are_near(paper):
    players = [[29.0, 0.0], FAR_OFF, [52.5, 0.0], [30.0, 1.5]]
    state = play(sim_from(paper, [30.0, 0.0], players), 10)
    assert status(state) == Status.IN_GAME and int(state.hold_cycles[0]) == 0


def test_paper_goalie_is_not_special(paper):
    players = [FAR_OFF, FAR_OFF, [51.6, 0.0], FAR_DEF]  # goalie 0.9 m from the ball
    assert status(play(sim_from(paper, [52.5 - 0.1, 0.0], players), 1)) == Status.IN_GAME
    assert status(play(sim_from(paper, [52.5 - 0.1, 0.0], players), 2)) == (
        Status.CAPTURED_BY_DEFENSE
    )


@pytest.mark.parametrize(
    ("y", "wide", "expected"),
    [
        (6.5, False, Status.GOAL),
        (9.0, False, Status.OUT_OF_BOUNDS),
        (9.0, True, Status.GOAL),
        (14.1, True, Status.OUT_OF_BOUNDS),
    ],
)
def test_paper_goal_test_and_the_wide_goal_flag(y, wide, expected):
    config = HFOConfig.preset("paper_2015", wide_goal=wide)
    state = WorldState.from_positions(
        torch.tensor([[52.6, y]]), torch.tensor([[FAR_OFF, FAR_OFF, GOALIE_AWAY, FAR_DEF]]), 2
    )
    assert status(judge(torch.tensor([[52.4, y]]), state, config)) == expected


def test_wide_goal_is_off_by_default_in_every_preset():
    from envs.hfo.params import PRESETS

    assert not any(HFOConfig.preset(name).wide_goal for name in PRESETS)
    assert HFOConfig.preset("limited").referee == "hfo"


def test_paper_out_of_bounds_lines(paper):
    players = [FAR_OFF, FAR_OFF, GOALIE_AWAY, FAR_DEF]
    for ball, expected in (([-0.05, 0.0], Status.IN_GAME), ([-0.15, 0.0], Status.OUT_OF_BOUNDS)):
        state = WorldState.from_positions(torch.tensor([ball]), torch.tensor([players]), 2)
        assert status(judge(torch.tensor([ball]), state, paper)) == expected


def test_paper_untouched_clock_restarts_only_on_a_hold(paper):
    # two attackers share the ball: nobody holds it, so the untouched clock runs
    players = [[29.5, 0.0], [30.5, 0.0], GOALIE_AWAY, FAR_DEF]
    sim = sim_from(paper, [30.0, 0.0], players)
    assert status(play(sim, 100)) == Status.IN_GAME
    state = play(sim, 1)
    assert status(state) == Status.OUT_OF_TIME and int(state.cycle[0]) == 101


def test_paper_start_rules(paper):
    state = sample_start(paper, 20_000, torch.Generator().manual_seed(3))
    ball = state.ball_pos
    assert ball[:, 0].min() >= 5.23 and ball[:, 0].max() <= 15.75
    assert ball[:, 0].min() < 5.3 and ball[:, 0].max() > 15.7
    field = state.player_pos[:, 3]
    assert field[:, 0].min() >= 26.25 and field[:, 0].max() <= 39.375
    # 2v2: both attackers on the back corners of the square, (-1, -1) and (-1, +1)
    offset = state.player_pos[:, :2] - ball[:, None]
    free = state.player_pos[:, :2, 1].abs() < 34.0
    x_ok = (offset[..., 0] >= -10.5 - 1e-4) & (offset[..., 0] <= 1e-4)
    assert x_ok.all()
    assert ((offset[:, 0, 1] >= -10.5 - 1e-4) & (offset[:, 0, 1] <= 1e-4))[free[:, 0]].all()
    assert ((offset[:, 1, 1] >= 10.5 - 1e-4) & (offset[:, 1, 1] <= 21.0 + 1e-4))[free[:, 1]].all()


# --- hfo_later -------------------------------------------------------------------------------


def test_hfo_later_offsets_are_shuffled_uniformly_and_never_shared():
    config = HFOConfig.preset("full_hfo_later")
    n = 20_000
    slots = offense_slots(config, n, torch.Generator().manual_seed(11))  # [n, 4]
    assert slots.shape == (n, 4)
    for attacker in range(4):
        freq = torch.bincount(slots[:, attacker], minlength=10).float() / n
        se = math.sqrt(0.1 * 0.9 / n)
        assert (freq - 0.1).abs().max().item() <= 4 * se, (attacker, freq)
    assert (slots.sort(dim=1).values.diff(dim=1) > 0).all()  # four distinct offsets per episode


def test_hfo_later_start_positions_and_trial_length():
    config = HFOConfig.preset("full_hfo_later")
    assert config.time_limit == 1000
    state = sample_start(config, 20_000, torch.Generator().manual_seed(5))
    offense = state.player_pos[:, :4]
    assert offense[..., 1].abs().max().item() <= 27.2 + 1e-5
    assert offense[..., 0].min().item() >= -0.1 - 1e-6
    offset = (offense - state.ball_pos[:, None]) / 10.5  # in units of 0.1 pitch lengths
    inside = (offense[..., 1].abs() < 27.2) & (offense[..., 0] > -0.1) & (offense[..., 0] < 52.5)
    # unclamped attackers sit within [o, o + 1) of one of HFO's offsets on each axis
    base = offset.floor()
    known = torch.tensor(HFO_OFFSETS)
    match = (base[..., None, :] == known).all(-1).any(-1)
    assert match[inside].all()
    field = state.player_pos[:, 5:]
    assert field[..., 0].min() >= 42.0 and field[..., 0].max() <= 52.5


def test_bad_referee_names_the_key():
    with pytest.raises(ConfigError, match="referee"):
        HFOConfig(referee="fifa")
    with pytest.raises(ConfigError, match="catch_probability"):
        HFOConfig.from_dict({"server": {"catch_probability": 1.5}})


def test_the_env_refuses_libraries_of_an_older_version_naming_both():
    from envs.hfo.env import ENV_VERSION
    from plastic_torch.library import LibraryError, LibraryMeta, PolicyLibrary

    assert ENV_VERSION == "v9"
    lib = PolicyLibrary(LibraryMeta("paper", 8, 11, 1, "limited", {"env_version": "v8"}))
    with pytest.raises(LibraryError, match=r"env v8; this code is env v9"):
        lib.check_env_version(ENV_VERSION)


def test_the_env_refuses_data_of_an_older_version_naming_both(tmp_path):
    from tensordict import TensorDict

    from envs.hfo.env import ENV_VERSION
    from plastic_torch.collect import CollectConfig, load_transitions, write_shard

    config = CollectConfig(episodes=10, num_envs=4, shard_episodes=10, frames_per_batch=4)
    write_shard(tmp_path, config, 0, TensorDict({"x": torch.arange(3.0)}, [3]), env_version="v8")
    with pytest.raises(ValueError, match=r"collected by env v8; this code is env v9"):
        load_transitions(tmp_path, ENV_VERSION)
