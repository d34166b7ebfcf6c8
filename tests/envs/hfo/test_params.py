"""Config presets, TOML loading and clear errors for bad input."""

from __future__ import annotations

import pytest

from envs.hfo.params import ConfigError, HFOConfig, ServerParams


def test_server_defaults_are_rcssserver_15():
    sp = ServerParams()
    assert sp.kickable_area == pytest.approx(1.085)
    assert (sp.ball_decay, sp.ball_speed_max, sp.ball_accel_max) == (0.94, 3.0, 2.7)
    assert (sp.player_decay, sp.player_speed_max, sp.inertia_moment) == (0.4, 1.05, 5.0)
    assert sp.kick_power_rate * sp.max_power == pytest.approx(2.7)
    assert sp.goal_width / 2 == pytest.approx(7.01)


@pytest.mark.parametrize(("name", "off", "dfn"), [("limited", 2, 2), ("full", 4, 5)])
def test_presets_are_the_papers(name, off, dfn):
    cfg = HFOConfig.preset(name)
    assert (cfg.num_offense, cfg.num_defense, cfg.start_rules) == (off, dfn, "paper")
    assert (cfg.time_limit, cfg.untouched_time, cfg.deterministic) == (500, 100, False)


def test_any_team_sizes():
    cfg = HFOConfig(num_offense=3, num_defense=1)
    assert cfg.num_players == 4


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"preset": "limited", "time_limt": 3}, "time_limt"),
        ({"time_limit": -5}, "time_limit"),
        ({"num_offense": 12}, "num_offense"),
        ({"num_defense": -1}, "num_defense"),
        ({"preset": "huge"}, "huge"),
        ({"start_rules": "fifa"}, "start_rules"),
        ({"time_limit": "long"}, "time_limit"),
        ({"deterministic": 1}, "deterministic"),
        ({"server": {"ball_decay2": 0.9}}, "ball_decay2"),
        ({"ball_y_frac": 1.5}, "ball_y_frac"),
    ],
)
def test_bad_config_names_the_key(data, needle):
    with pytest.raises(ConfigError, match=needle):
        HFOConfig.from_dict(data)


def test_unknown_preset_lists_the_allowed_ones():
    with pytest.raises(ConfigError, match="limited"):
        HFOConfig.preset("nope")


def test_toml_round_trip(tmp_path):
    path = tmp_path / "exp.toml"
    path.write_text('[hfo]\npreset = "full"\ntime_limit = 300\n[hfo.server]\nball_decay = 0.9\n')
    cfg = HFOConfig.from_toml(path)
    assert (cfg.num_offense, cfg.time_limit, cfg.server.ball_decay) == (4, 300, 0.9)


def test_toml_errors_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        HFOConfig.from_toml(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[hfo\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        HFOConfig.from_toml(bad)


def test_shipped_configs_load():
    from pathlib import Path

    configs = sorted(Path(__file__).parents[3].joinpath("configs").glob("*.toml"))
    assert len(configs) >= 3
    for path in configs:
        HFOConfig.from_toml(path)
