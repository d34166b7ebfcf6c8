"""studies/type_levers/study.py: a variant's free rule and margin, its two modes, its errors."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from envs.hfo.responses import CHASES, FULL_HFO_RESPONSES
from envs.hfo.tools.best_response import rule_family

ROOT = Path(__file__).parents[2]
STUDY = ROOT / "studies" / "type_levers" / "study.py"


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("type_levers_study", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_the_free_rule_is_the_best_rule_no_other_type_plays(study):
    col = dict.fromkeys(rule_family(), 0.10)
    col["always/stay/shoot_first"] = 0.50  # the striker's designed response: not free
    col["own_side/stay/pass_first"] = 0.40  # nobody's designed response
    col["never/to_teammate/feed"] = 0.20  # the target_man's own
    free, margin, own = study.free_rule(col, "target_man")
    assert free == "own_side/stay/pass_first"
    assert margin == pytest.approx(0.40 - 0.50) and own == pytest.approx(0.20 - 0.50)
    # for the striker its own response is free; the others' best is the target_man's 0.20
    free, margin, own = study.free_rule(col, "striker")
    assert free == "always/stay/shoot_first"
    assert margin == pytest.approx(0.50 - 0.20) and own == pytest.approx(0.50 - 0.20)


def test_every_designed_response_is_a_family_rule(study):
    names = study._family_names()
    assert set(names) == set(FULL_HFO_RESPONSES)
    family = rule_family()
    assert all(family[names[t]] == rule for t, rule in FULL_HFO_RESPONSES.items())


def test_a_variant_sets_its_fields_in_its_roles_only(study):
    team = study.Variant.load("tm_layoff_to_agent").team()
    from envs.hfo.behaviors import STYLES

    base = STYLES["target_man"]
    assert team.role(1).pass_only_to == 0.0 and base.role(1).pass_only_to == -1.0
    assert [team.role(r) for r in (0, 2, 3)] == [base.role(r) for r in (0, 2, 3)]


def test_screen_then_validate_write_their_records(tmp_path, run_study):
    args = ("tm_layoff_to_agent", "--episodes", "2", "--seed", "5", "--out", str(tmp_path))
    done = run_study("type_levers", "screen", *args)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "screen" / "tm_layoff_to_agent.json").read_text())
    assert record["mode"] == "screen" and len(record["col"]) == len(rule_family())
    assert record["free_rule"] in rule_family() and "free rule" in done.stdout
    assert record["batch"] == ["tm_layoff_to_agent"]
    done = run_study("type_levers", "validate", *args)
    assert done.returncode == 0, done.stderr
    checked = json.loads((tmp_path / "validate" / "tm_layoff_to_agent.json").read_text())
    assert set(checked["rates"]) == {"free", *FULL_HFO_RESPONSES}
    assert checked["free_rule"] == record["free_rule"]  # the rule its screen found
    assert checked["screened"] == {"seed": 5, "episodes": 2, "chases": record["chases"]}


def test_the_zone_rules_screen_the_96_rule_family(tmp_path, run_study):
    args = ("tm_support_high_zone", "--zone-rules", "--episodes", "1", "--out", str(tmp_path))
    done = run_study("type_levers", "screen", *args)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "screen" / "tm_support_high_zone.json").read_text())
    assert len(record["col"]) == len(rule_family(CHASES)) == 96
    assert record["chases"] == list(CHASES)


def test_bad_requests_say_what_is_wrong_before_anything_is_played(tmp_path, run_study):
    out = ("--out", str(tmp_path))
    for args, message in (
        (("validate", "tm_base", "--episodes", "2"), "run `screen tm_base` first"),
        (("validate", "tm_base", "--zone-rules"), "--zone-rules is screen's"),
        (("screen", "tm_base", "--episodes", "0"), "--episodes must be at least 1"),
        (("screen", "tm_base", "--all"), "not both"),
        (("screen", "no_such_variant"), "no variant 'no_such_variant'"),
    ):
        done = run_study("type_levers", *args, *out)
        assert done.returncode != 0 and message in done.stderr, (args, done.stderr)
    assert not any(tmp_path.iterdir())  # nothing written


def test_role_fields_name_a_bad_role_or_field():
    from envs.hfo.behaviors import STYLES
    from envs.hfo.config_util import ConfigError
    from studies.variant_runner import with_role_fields

    team = with_role_fields(STYLES["striker"], {"2": {"chase": 1.0}}, 4, "v.toml")
    assert team.role(2).chase == 1.0 and team.role(3) == STYLES["striker"].role(3)
    with pytest.raises(ConfigError, match=r"v.toml.*roles \['4'\]"):
        with_role_fields(STYLES["striker"], {"4": {"chase": 1.0}}, 4, "v.toml")
    with pytest.raises(ConfigError, match="no_such_field"):
        with_role_fields(STYLES["striker"], {"1": {"no_such_field": 1.0}}, 4, "v.toml")


def test_the_recorded_lines_cover_every_variant():
    recorded = [
        json.loads(line) for line in (STUDY.parent / "results.jsonl").read_text().splitlines()
    ]
    variants = {p.stem for p in (STUDY.parent / "variants").glob("*.toml")}
    screens = [r for r in recorded if r["mode"] == "screen"]
    assert {r["variant"] for r in screens} == variants
    assert all(r["variant"] in r["batch"] and set(r["batch"]) <= variants for r in screens)
    for checked in (r for r in recorded if r["mode"] == "validate"):  # each from its screen
        (screen,) = [
            r
            for r in screens
            if r["variant"] == checked["variant"] and r["chases"] == checked["screened"]["chases"]
        ]
        assert screen["free_rule"] == checked["free_rule"]
