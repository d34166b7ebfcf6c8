"""studies/type_levers/study.py: a variant's free rule and margin, its two modes, its errors."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from envs.hfo.responses import DESIGNED_RESPONSES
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
    assert set(names) == set(DESIGNED_RESPONSES)
    family = rule_family()
    assert all(family[names[t]] == rule for t, rule in DESIGNED_RESPONSES.items())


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
    done = run_study("type_levers", "validate", *args)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "validate" / "tm_layoff_to_agent.json").read_text())
    assert set(record["rates"]) == {"free", *DESIGNED_RESPONSES}


def test_validate_without_a_screen_record_and_an_unknown_variant_say_so(tmp_path, run_study):
    done = run_study(
        "type_levers", "validate", "tm_base", "--episodes", "2", "--out", str(tmp_path)
    )
    assert done.returncode != 0 and "run `screen tm_base` first" in done.stderr
    done = run_study("type_levers", "screen", "no_such_variant", "--out", str(tmp_path))
    assert done.returncode != 0 and "no variant 'no_such_variant'" in done.stderr


def test_the_recorded_lines_cover_every_variant():
    recorded = [
        json.loads(line) for line in (STUDY.parent / "results.jsonl").read_text().splitlines()
    ]
    variants = {p.stem for p in (STUDY.parent / "variants").glob("*.toml")}
    assert {r["variant"] for r in recorded if r["mode"] == "screen"} == variants
