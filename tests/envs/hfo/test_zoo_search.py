"""The zoo's search: candidates are reproducible points of the convention space, and the
conflict set is the set whose best rules clash most, on hand-made columns."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors import STYLES
from envs.hfo.behaviors.offense import BOUNDS, OffenseStyle
from envs.hfo.behaviors.offense.zoo import CANDIDATES, SUPPORTS
from envs.hfo.tools.best_response import rule_family
from envs.hfo.tools.zoo_search import (
    PASS_CONVENTIONS,
    candidate,
    choose_team,
    conflict_set,
    plausible,
    play_candidates,
    play_supports,
    support_pool,
)


def test_candidates_are_reproducible_and_within_bounds():
    assert candidate(7) == candidate(7) and candidate(7) != candidate(8)
    default = OffenseStyle()
    for i in range(40):
        style, convention = candidate(i)
        for name, (low, high) in BOUNDS.items():
            assert low <= getattr(style, name) <= high, (i, name)
        for field, value in PASS_CONVENTIONS[convention].items():
            assert getattr(style, field) == value
        others = {f for c in PASS_CONVENTIONS.values() for f in c} - set(
            PASS_CONVENTIONS[convention]
        )
        for field in others:  # one pass convention at a time
            assert getattr(style, field) == getattr(default, field), (i, field)


def test_the_conflict_set_is_the_one_whose_best_rules_clash():
    # candidates 0-2 each need their own rule (0.5 with it, 0.1 with the others' rules);
    # candidate 3 is best with rule 0 as well, but only a little, so it cannot join candidate
    # 0; candidate 4 is good with every rule (no margin)
    cols = torch.tensor(
        [
            [0.5, 0.1, 0.1, 0.0],
            [0.1, 0.5, 0.1, 0.0],
            [0.1, 0.1, 0.5, 0.0],
            [0.30, 0.28, 0.28, 0.0],
            [0.40, 0.40, 0.39, 0.39],
        ]
    )
    score, chosen = conflict_set(cols, k=3, restarts=50)[0]
    assert sorted(chosen) == [0, 1, 2]
    assert score == pytest.approx(3 * 0.12 + 0.5 * 0.05)  # margins 0.4, capped at 0.12


def test_a_set_with_a_shared_best_rule_is_never_chosen():
    cols = torch.tensor([[0.5, 0.1], [0.6, 0.1], [0.1, 0.4]])  # 0 and 1 share rule 0
    score, chosen = conflict_set(cols, k=2, restarts=20)[0]
    assert sorted(chosen) in ([0, 2], [1, 2]) and score > 0


def test_candidates_play_every_rule_given():
    rules = dict(list(rule_family().items())[:2])
    (record,) = play_candidates([3], episodes=2, seed=1, rules=rules)
    assert record["name"] == "candidate3" and len(record["col"]) == 2
    assert all(0.0 <= x <= 1.0 for x in record["col"])
    assert record["style"] == dataclasses.asdict(candidate(3)[0])
    assert record["scripted"] in (0.0, 0.5, 1.0) and record["down_one"] in (0.0, 0.5, 1.0)


def test_only_candidates_of_plausible_all_scripted_rates_are_kept():
    records = [{"name": "a", "scripted": 0.10}, {"name": "b", "scripted": 0.30}, {"name": "c"}]
    assert [r["name"] for r in plausible(records)] == ["b", "c"]
    assert [r["name"] for r in plausible(records, (0.05, 0.2))] == ["a", "c"]


def test_each_built_in_type_is_its_candidate_field_for_field():
    assert set(CANDIDATES) == set(STYLES)
    for name, index in CANDIDATES.items():
        assert STYLES[name].role(1) == candidate(index)[0], name


def test_roles_2_and_3_play_each_types_support_field_for_field():
    assert set(SUPPORTS) == set(STYLES)
    pool = support_pool(range(120, 160))
    for name, support in SUPPORTS.items():
        team = STYLES[name]
        want = team.role(1) if support == "same" else pool[support]
        assert team.role(2) == want and team.role(3) == want, name
    assert pool["mates_presser"] == STYLES["presser"].role(1) and pool["same"] is None


def test_a_grouped_conflict_set_takes_one_member_of_each_group():
    # types A (rows 0-1) and B (rows 2-3): A's row 1 and B's row 2 need rules of their own;
    # A's row 0 needs rule 1 like B's row 2 would, so the pair (0, 2) shares a rule
    cols = torch.tensor(
        [
            [0.1, 0.5, 0.1],
            [0.5, 0.1, 0.1],
            [0.1, 0.5, 0.2],
            [0.3, 0.3, 0.35],
        ]
    )
    score, chosen = conflict_set(cols, restarts=30, groups=[0, 0, 1, 1])[0]
    assert sorted(chosen) == [1, 2]
    assert score == pytest.approx(2 * 0.12 + 0.5 * 0.05)


def test_a_team_is_chosen_among_plausible_supports_only():
    def rec(t, s, col, scripted):
        return {"type": t, "support": s, "col": col, "scripted": scripted, "down_one": 0.1}

    records = [
        rec("a", "x", [0.6, 0.1], 0.60),  # the largest margin, but scores too much alone
        rec("a", "y", [0.4, 0.2], 0.30),
        rec("b", "x", [0.1, 0.3], 0.20),
    ]
    _, team = choose_team(records)
    assert [(r["type"], r["support"]) for r in team] == [("a", "y"), ("b", "x")]


def test_supports_play_every_response_and_the_all_scripted_teams():
    pool = {"same": None, "candidate121": candidate(121)[0]}
    records = play_supports(["soloist"], pool, episodes=2, seed=1, batch=1)
    assert [r["support"] for r in records] == ["same", "candidate121"]
    for r in records:
        assert len(r["col"]) == len(STYLES) and all(0.0 <= x <= 1.0 for x in r["col"])
        assert r["scripted"] in (0.0, 0.5, 1.0) and r["down_one"] in (0.0, 0.5, 1.0)


def test_candidates_play_with_knobs_set_and_without_rules_give_their_rates_alone():
    (record,) = play_candidates([3], episodes=2, seed=1, rules={}, knobs={"lone_dribble": 4.0})
    assert record["name"] == "candidate3" and record["col"] == []
    assert record["style"]["lone_dribble"] == 4.0
    assert record["down_one"] in (0.0, 0.5, 1.0)


def test_a_knob_that_is_not_a_style_field_is_refused_by_name():
    from envs.hfo.tools.zoo_search import _knobs

    assert _knobs(["lone_dribble=4"]) == {"lone_dribble": 4.0}
    for bad in ("lone_dribbles=4", "lone_dribble", "lone_dribble=far"):
        with pytest.raises(SystemExit, match=bad):
            _knobs([bad])


def test_a_rule_variant_changes_only_the_fields_it_names():
    from envs.hfo.responses import DESIGNED_RESPONSES
    from envs.hfo.tools.best_response import rule_variant

    base = rule_family()["nearest/to_goal/feed"]
    assert rule_variant("nearest/to_goal/feed") == base
    varied = rule_variant("nearest/to_goal/feed+shoot_distance=32+dribble=long")
    assert varied == dataclasses.replace(base, shoot_distance=32.0, dribble="long")
    assert isinstance(varied.shoot_distance, float)
    designed = rule_variant("designed:striker+hold_x=30")
    assert designed == dataclasses.replace(DESIGNED_RESPONSES["striker"], hold_x=30.0)
    for bad, says in (
        ("nobody/stay/feed+hold_x=30", "unknown rule 'nobody/stay/feed'"),
        ("nearest/to_goal/feed+reach=3", "'reach' is not a field"),
        ("nearest/to_goal/feed+hold_x=far", "hold_x='far': expected a number"),
        ("nearest/to_goal/feed+dribble=3", "dribble=3: expected a name"),
        ("nearest/to_goal/feed+dribble=longest", "dribble = 'longest'; allowed"),
    ):
        with pytest.raises(ValueError, match=says):
            rule_variant(bad)


def test_rule_variants_follow_each_rule_and_skip_changes_that_change_nothing():
    from envs.hfo.tools.best_response import rule_variants

    base = {"mine": "nearest/to_goal/feed", "theirs": "always/stay/shoot_first"}
    names = rule_variants(base, ["shoot_distance=24", "dribble=long"])  # 24 m is the default
    assert names == {
        "mine": "nearest/to_goal/feed",
        "mine+dribble=long": "nearest/to_goal/feed+dribble=long",
        "theirs": "always/stay/shoot_first",
        "theirs+dribble=long": "always/stay/shoot_first+dribble=long",
    }


def test_named_rules_read_variants_and_name_a_bad_one(tmp_path):
    import json

    from envs.hfo.tools.best_response import named_rules

    rules = tmp_path / "r.json"
    rules.write_text(json.dumps({"a": "nearest/to_goal/feed+pass_to=open"}))
    assert named_rules(str(rules))["a"].pass_to == "open"
    rules.write_text(json.dumps({"a": "nearest/to_goal/feed+pass_to=nobody"}))
    with pytest.raises(SystemExit, match=r"r.json: .*pass_to=nobody \(ResponseRule.pass_to"):
        named_rules(str(rules))


def test_the_search_refuses_a_variation_without_rules_or_of_an_unknown_field(tmp_path, monkeypatch):
    import json
    import sys

    from envs.hfo.tools import zoo_search

    argv = ["zoo_search", "--candidates", "3", "--vary", "hold_x=30"]
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit, match="--vary changes the rules --rules names"):
        zoo_search.main()
    rules = tmp_path / "r.json"
    rules.write_text(json.dumps({"a": "nearest/to_goal/feed"}))
    monkeypatch.setattr(sys, "argv", [*argv, "reach=3", "--rules", str(rules)])
    with pytest.raises(SystemExit, match="--vary: 'reach' is not a field of ResponseRule"):
        zoo_search.main()


def test_the_best_response_table_refuses_a_variation_without_rules_to_vary(
    monkeypatch, keep_threads
):
    import sys

    from envs.hfo.tools import best_response

    monkeypatch.setattr(sys, "argv", ["best_response", "--vary", "hold_x=30"])
    with pytest.raises(SystemExit, match="--vary changes the rules --family or --rules plays"):
        best_response.main()
    monkeypatch.setattr(sys, "argv", ["best_response", "--family", "--vary", "reach=3"])
    with pytest.raises(SystemExit, match="--vary: 'reach' is not a field of ResponseRule"):
        best_response.main()
