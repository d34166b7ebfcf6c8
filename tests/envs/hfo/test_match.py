"""play_scripted: all-scripted episodes played to their ends, as ScriptedMatch steps them."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.behaviors import STYLES, DefenseStyle, ScriptedMatch, ScriptedTeam, play_scripted
from envs.hfo.behaviors.offense import role_table
from envs.hfo.behaviors.offense.positions import positions
from envs.hfo.params import HFOConfig
from envs.hfo.state import WorldState


def test_it_plays_every_episode_to_its_end_as_the_match_would():
    config = HFOConfig.preset("limited")
    cycles = []
    played = play_scripted(
        config, tuple(STYLES), None, 21, seed=4, observer=lambda *_: cycles.append(1)
    )
    assert bool(played.state.done.all())
    assert torch.equal(played.type_idx, torch.arange(21) % 7)
    assert len(cycles) == int(played.state.cycle.max())  # one call per cycle played
    match = ScriptedMatch(
        config, ScriptedTeam(config), torch.arange(21) % 7, 21, seed=4, autoreset=False
    )
    while not bool(match.state.done.all()):
        match.step()
    assert torch.equal(match.state.status, played.status)
    assert torch.equal(match.memory.passes, played.memory.passes)


def test_the_defense_can_be_chosen_and_one_type_given_as_an_int():
    config = HFOConfig.preset("limited")
    weak = DefenseStyle(dash_power=20.0)
    strong = play_scripted(config, ["soloist"], 0, 200, seed=1)
    slow = play_scripted(config, ["soloist"], 0, 200, seed=1, defense=weak)
    assert slow.scored.float().mean() > strong.scored.float().mean()


def test_bad_arguments_are_named():
    config = HFOConfig.preset("limited")
    with pytest.raises(ValueError, match="batch_size"):
        play_scripted(config, tuple(STYLES), 0)
    with pytest.raises(ValueError, match=r"type_idx must be \[5\]"):
        play_scripted(config, tuple(STYLES), torch.zeros(4, dtype=torch.long), 5)
    with pytest.raises(ValueError, match="defense and first_role are the team's"):
        play_scripted(config, ScriptedTeam(config), 0, 4, defense="zonal")
    with pytest.raises(ValueError, match="first_role must be 0 or 1"):
        ScriptedTeam(config, first_role=2)
    with pytest.raises(ValueError, match="the styles hold 4 roles"):
        ScriptedTeam(HFOConfig.preset("full"), first_role=1)


def test_down_one_plays_the_teammates_roles_not_role_0():
    """Without the ad hoc agent the team's players play roles 1, 2, ...: each type's teammates
    (role 0, the agent's place, differs from them in every built-in type)."""
    for preset in ("limited", "full"):
        base = HFOConfig.preset(preset)
        config = HFOConfig.preset(preset, num_offense=base.num_offense - 1)
        team = ScriptedTeam(config, tuple(STYLES), first_role=1)
        for i, style in enumerate(STYLES.values()):
            rows = role_table(style)  # [4, S]
            assert torch.equal(
                team.style_table[i, : config.num_offense], rows[1 : base.num_offense]
            )
            assert not torch.equal(rows[0], rows[1])
    with pytest.raises(ValueError, match="the ad hoc agent plays role 0"):
        ScriptedTeam(config, first_role=1).act_with_agent(None, None, None, None, None)


def test_down_one_players_stand_where_those_roles_stand():
    """A 3v5 team from role 1 stands where roles 1-3 of the 4v5 team stand (lanes and formation
    homes), the ball and the defense the same."""
    ball = torch.tensor([[30.0, -6.0]])
    defense = [[51.5, 0.0], [40.0, 5.0], [38.0, -5.0], [44.0, 0.0], [35.0, 10.0]]
    mates = [[20.0, 10.0], [25.0, -15.0], [28.0, 3.0]]
    four = WorldState.from_positions(ball, torch.tensor([[[10.0, 0.0], *mates, *defense]]), 4)
    three = WorldState.from_positions(ball, torch.tensor([[*mates, *defense]]), 3)
    server = HFOConfig.preset("full").server
    for name in ("striker", "dribbler"):  # a formation table, and the lane formula
        rows = role_table(STYLES[name])[None]  # [1, 4, S]
        whole = positions(four, rows, server)[0, 1:]
        without = positions(three, rows[:, 1:], server, first_role=1)[0]
        assert torch.allclose(whole, without)
        assert not torch.allclose(whole, positions(three, rows[:, 1:], server)[0])
