"""strict_from_dict: unknown keys and wrong scalar types are named, with the table they are in."""

from __future__ import annotations

import pytest

from envs.hfo.behaviors import OffenseStyle
from envs.hfo.config_util import ConfigError, strict_from_dict


def test_builds_the_dataclass_with_defaults_for_missing_fields():
    style = strict_from_dict(OffenseStyle, {"shoot_range": 25, "no_passes": 1.0}, "style")
    assert style == OffenseStyle(shoot_range=25.0, no_passes=1.0)


def test_unknown_keys_are_named_with_the_table_and_the_allowed_keys():
    with pytest.raises(ConfigError, match=r"\[study:\[style\]\] unknown key\(s\) \['shot_range'\]"):
        strict_from_dict(OffenseStyle, {"shot_range": 25.0}, "study:[style]")
    with pytest.raises(ConfigError, match=r"'extra'.*'shoot_range'"):
        strict_from_dict(OffenseStyle, {"nope": 1.0}, "style", also_allowed=["extra"])


@pytest.mark.parametrize("value", [True, "far", None])
def test_a_float_field_takes_numbers_only(value):
    with pytest.raises(ConfigError, match=r"shoot_range = .*: expected float"):
        strict_from_dict(OffenseStyle, {"shoot_range": value}, "style")
