"""The best assignment of distinct family rules to types, on hand-made tables."""

import pytest
import torch

from envs.hfo.responses import DESIGNED_RESPONSES
from envs.hfo.tools.assign_responses import assign_rules, margins_of
from envs.hfo.tools.best_response import BestResponseTable

# rules (rows) x types (columns): three specialists and a generalist
RATE = torch.tensor(
    [
        [0.50, 0.30, 0.30],
        [0.40, 0.40, 0.20],
        [0.30, 0.20, 0.50],
        [0.45, 0.45, 0.45],
    ],
    dtype=torch.float64,
)


def test_the_specialists_win_over_an_assignment_with_the_generalist():
    # both clear all three margins; the specialists' capped sum is larger (0.10 + 0.10 + 0.12
    # against 0.05 + 0.12 + 0.05 with the generalist for the second type)
    found = assign_rules(RATE)
    assert found.rules == [0, 1, 2] and found.cleared == 3
    assert found.margins == pytest.approx([0.10, 0.10, 0.20])


def test_margins_are_the_best_response_table_s():
    names = ["striker", "presser", "target_man"]
    goals = (RATE[[0, 1, 2]] * 1000).round().long()
    table = BestResponseTable("limited", names, names, 1000, goals)
    expected = margins_of(RATE, torch.tensor([[0, 1, 2]]))[0]
    assert list(table.margins().values()) == pytest.approx(expected.tolist())


def test_a_rule_best_for_every_type_is_given_to_one_type_only():
    rate = torch.tensor([[0.9, 0.9], [0.1, 0.5], [0.2, 0.1]], dtype=torch.float64)
    found = assign_rules(rate)
    assert len(set(found.rules)) == 2
    # with rule 0 in either place the other type's margin is below 0; rules 2 and 1 give
    # margins 0.2 - 0.1 and 0.5 - 0.1: a generalist makes no margins, however good
    assert found.rules == [2, 1] and found.cleared == 2
    assert found.margins == pytest.approx([0.1, 0.4])


def test_more_cleared_margins_win_over_a_larger_sum():
    # a generalist (row 0) and three weak specialists: the specialists alone make three margins
    # of 0.04 (none cleared, capped sum 0.12); the generalist in any place clears its margin
    # (1.0) and leaves the other two at -0.96 (sum -1.8): one cleared margin is more
    rate = torch.tensor(
        [[1.0, 1.0, 1.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.04], [0.04, 0.0, 0.0]],
        dtype=torch.float64,
    )
    assert margins_of(rate, torch.tensor([[3, 1, 2]]))[0].tolist() == pytest.approx([0.04] * 3)
    found = assign_rules(rate)
    assert found.cleared == 1 and 0 in found.rules


def test_the_search_gives_the_same_answer_in_small_chunks(monkeypatch):
    import envs.hfo.tools.assign_responses as module

    rate = torch.rand(9, 4, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    whole = assign_rules(rate, top=5)
    monkeypatch.setattr(module, "CHUNK", 7)  # 625 assignments in 90 chunks
    chunked = assign_rules(rate, top=5)
    assert chunked == whole


def test_too_few_rules_are_refused():
    with pytest.raises(ValueError, match="as many rules as types"):
        assign_rules(torch.rand(2, 3))


def test_best_response_plays_an_assignment_by_rule_name(
    tmp_path, monkeypatch, capsys, keep_threads
):
    import json
    import sys

    from envs.hfo.tools import best_response

    rules = tmp_path / "a.json"
    rules.write_text(json.dumps({"striker": "nobody/stay/feed"}))
    monkeypatch.setattr(sys, "argv", ["best_response", "--rules", str(rules)])
    with pytest.raises(SystemExit, match=r"\['nobody/stay/feed'\] are neither rules"):
        best_response.main()
    rules.write_text(json.dumps({"striker": "never/stay/feed", "presser": "always/stay/feed"}))
    out = tmp_path / "t.json"
    argv = ["best_response", "--rules", str(rules), "--episodes", "2", "--json", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    best_response.main()  # sets one thread
    table = json.loads(out.read_text())
    assert best_response.named_rules(str(rules)) == {
        "striker": best_response.rule_family()["never/stay/feed"],  # the family's, by name
        "presser": best_response.rule_family()["always/stay/feed"],
    }
    rules.write_text(json.dumps({"own": "designed:soloist"}))  # a designed response by type
    assert best_response.named_rules(str(rules)) == {"own": DESIGNED_RESPONSES["soloist"]}
    assert table["responses"] == ["striker", "presser", "heuristic"]
    assert set(table["margins"]) == {"striker", "presser"}  # the assigned rules are designed


def test_the_heuristic_row_is_never_assigned(tmp_path, monkeypatch, capsys):
    import json
    import sys

    from envs.hfo.tools import assign_responses

    # the heuristic is best with both types; the two rules each suit one
    table = {
        "responses": ["heuristic", "a", "b"],
        "types": ["x", "y"],
        "episodes": 100,
        "goals": [[90, 90], [60, 10], [10, 60]],
    }
    path, out = tmp_path / "t.json", tmp_path / "a.json"
    path.write_text(json.dumps(table))
    monkeypatch.setattr(sys, "argv", ["assign_responses", str(path), "--json", str(out)])
    assign_responses.main()
    assert json.loads(out.read_text()) == {"x": "a", "y": "b"}
    assert "2 of 2 margins" in capsys.readouterr().out
