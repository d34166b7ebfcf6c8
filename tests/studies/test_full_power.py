"""studies/full_power/study.py runs from its variant files, through the public API only."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from envs.hfo.behaviors import STYLES
from envs.hfo.behaviors.offense.style import MAX_ROLES
from envs.hfo.config_util import ConfigError

ROOT = Path(__file__).parents[2]
STUDY = ROOT / "studies" / "full_power" / "study.py"


def study_module():
    spec = importlib.util.spec_from_file_location("full_power_study", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # the dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_a_variant_writes_its_record_and_the_recorded_lines_cover_every_variant(
    tmp_path, run_study
):
    done = run_study(
        "full_power", "full_dash100_no_tackle", "--episodes", "3", "--out", str(tmp_path)
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "full_dash100_no_tackle.json").read_text())
    ends = ("goal", "captured", "out_of_bounds", "out_of_time")
    assert sum(record["skills"][e] for e in ends) == pytest.approx(1.0, abs=0.005)
    assert 0 <= record["out_of_bounds_by_defense"] <= 1 and "space" not in record
    for key in ("scripted", "down_one"):
        assert list(record[key]) == list(STYLES) and all(0 <= r <= 1 for r in record[key].values())
    recorded = [
        json.loads(line) for line in (STUDY.parent / "results.jsonl").read_text().splitlines()
    ]
    variants = {p.stem for p in (STUDY.parent / "variants").glob("*.toml")}
    assert {r["variant"] for r in recorded} == variants


def test_the_offense_fields_go_into_every_role_of_every_type_and_bad_ones_are_named():
    module = study_module()
    variant = module.Variant("no passes", offense={"no_passes": 1.0, "shoot_range": 25.0})
    teams = variant.teams()
    assert len(teams) == len(STYLES)
    for team, original in zip(teams, STYLES.values()):
        for r in range(MAX_ROLES):
            assert team.role(r).no_passes == 1.0 and team.role(r).shoot_range == 25.0
            assert team.role(r).chase == original.role(r).chase  # the rest kept
    plain = module.Variant("as built").teams()  # no fields: the built-in types, role for role
    assert all(
        t.role(r) == o.role(r) for t, o in zip(plain, STYLES.values()) for r in range(MAX_ROLES)
    )
    with pytest.raises(ConfigError, match="shoot_rnage"):
        module.Variant("typo", offense={"shoot_rnage": 25.0}).teams()


def test_a_team_that_never_passes_passes_nowhere():
    module = study_module()
    variant = module.Variant("no passes", preset="limited", offense={"no_passes": 1.0})
    record = module.play(variant, episodes=4, seed=3)
    assert record["skills"]["passes"] == 0.0 and record["kicks"]["pass:teammate"] is None


def test_an_unknown_variant_is_named(tmp_path, run_study):
    done = run_study("full_power", "no_such_variant", "--episodes", "1", "--out", str(tmp_path))
    assert done.returncode != 0 and "no_such_variant" in done.stderr


def test_the_study_patches_no_source():
    text = STUDY.read_text()
    assert all(word not in text for word in ("inspect", "exec(", "getsource", "setattr"))


def test_space_fields_finds_the_field_that_sets_the_rate(tmp_path):
    """A made-up screen whose rates fall with role 1's dribble length: that field comes first,
    with r = -1."""
    import torch

    from envs.hfo.behaviors.offense.style import sample_teams

    spec = importlib.util.spec_from_file_location("space_fields", STUDY.parent / "space_fields.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    teams = sample_teams(40, torch.Generator().manual_seed(5 + module.SPACE_SEED))
    rates = [0.5 - 0.03 * t.role(1).dribble_length for t in teams]
    record = {"variant": "made_up", "seed": 5, "space": {"screen_rates": rates}}
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(record) + "\n")
    lines = module.report("made_up", path)
    assert lines[1] == "role 1 dribble_length: r = -1.00"
    assert any(line.startswith("role 0 chase: ") for line in lines)
    with pytest.raises(SystemExit, match="no screen rates"):
        module.report("other", path)
