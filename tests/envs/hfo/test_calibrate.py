"""The calibration sweep: a defense field swept, the all-scripted and Down One rates read."""

from __future__ import annotations

import pytest

from envs.hfo.behaviors.team import preset_defense
from envs.hfo.config_util import ConfigError
from envs.hfo.params import HFOConfig
from envs.hfo.tools.calibrate import parse_fields, sweep


def test_a_slower_defense_concedes_more_and_every_rate_is_a_rate():
    rows = sweep("limited", "dash_power", [100.0, 60.0], episodes=40, seed=3)
    assert [r["dash_power"] for r in rows] == [100.0, 60.0]
    for row in rows:
        for key in ("scripted", "down_one"):
            assert len(row[key]) == 7 and all(0.0 <= r <= 1.0 for r in row[key].values())
        assert row["down_one_mean"] < row["scripted_mean"]  # the team with role 0 scores more
    fast, slow = rows
    assert slow["scripted_mean"] > fast["scripted_mean"] + 0.05  # defenders at 60 are slow


def test_the_preset_defense_takes_fields_and_names_an_unknown_one():
    config = HFOConfig.preset("full")
    defense = preset_defense(config, {"dash_power": 70.0, "goalie_scheme": "guard"})
    assert (defense.dash_power, defense.goalie_scheme) == (70.0, "guard")
    assert defense.double_press  # the rest stay the preset's (zonal)
    with pytest.raises(ConfigError, match="dash_pwr"):
        preset_defense(config, {"dash_pwr": 70.0})


def test_fields_parse_as_toml_values_or_bare_words():
    assert parse_fields(["dash_power=88", "goalie_scheme=guard", "double_press=true"]) == {
        "dash_power": 88,
        "goalie_scheme": "guard",
        "double_press": True,
    }
    with pytest.raises(ValueError, match="FIELD=VALUE"):
        parse_fields(["dash_power"])
