"""play_scripted: all-scripted episodes played to their ends, as ScriptedMatch steps them."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.behaviors import STYLES, DefenseStyle, ScriptedMatch, ScriptedTeam, play_scripted
from envs.hfo.params import HFOConfig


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
    with pytest.raises(ValueError, match="defense is the team's"):
        play_scripted(config, ScriptedTeam(config), 0, 4, defense="zonal")
