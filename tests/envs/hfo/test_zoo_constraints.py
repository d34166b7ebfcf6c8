"""envs/hfo/tools/zoo_constraints.py: every set scored, the constraints added in turn."""

from __future__ import annotations

import json
import sys

import pytest
import torch

from envs.hfo.tools import zoo_constraints
from envs.hfo.tools.zoo_constraints import assigned_margins, constrained_sets, score_sets

# three candidates, three rules: 0 wants rule 0, 1 wants rule 1, 2 wants rule 1 too
COLS = torch.tensor([[0.40, 0.20, 0.10], [0.10, 0.50, 0.30], [0.25, 0.45, 0.40]])


def test_sets_sharing_a_best_rule_are_left_out_and_margins_are_against_the_others_rules():
    sets = score_sets(COLS, scripted=[0.3, 0.3, 0.3], down_one=[0.1, 0.1, 0.1], k=2)
    assert [s.members for s in sets] == [(0, 1), (0, 2)]  # 1 and 2 share rule 1
    a = sets[0]
    assert a.margins == pytest.approx((0.40 - 0.20, 0.50 - 0.10))
    assert a.clear == 2
    # per-type best (0.40, 0.50) against the best single rule of the two (rule 1: 0.35)
    assert a.worth == pytest.approx(0.45 - 0.35)


def test_each_constraint_removes_the_sets_that_fail_it():
    scripted = [0.30, 0.60, 0.30]  # candidate 1 scores too much all-scripted
    down_one = [0.20, 0.10, 0.50]  # candidate 2's Down One beats its team's best (0.45)
    rows = {
        name: (n, best)
        for name, n, best in constrained_sets(score_sets(COLS, scripted, down_one, k=2))
    }
    assert rows["none"][0] == 2
    assert rows["+ each type plausible"][1].members == (0, 2)
    assert rows["+ each Down One below its team"][0] == 0
    assert rows["each Down One below its team, alone"][1].members == (0, 1)
    assert rows["each type plausible, alone"][0] == 1


def test_the_command_line_reads_records_and_refuses_unknown_overrides(
    tmp_path, monkeypatch, capsys
):
    records = [
        {"name": f"candidate{i}", "col": COLS[i].tolist(), "scripted": 0.3, "down_one": 0.15}
        for i in range(3)
    ]
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"rules": ["a", "b", "c"], "results": records}))
    monkeypatch.setattr(sys, "argv", ["zoo_constraints", str(path), "--k", "2"])
    zoo_constraints.main()
    out = capsys.readouterr().out
    assert "3 candidates, 3 rules, 2 sets of distinct rules" in out and "| none | 2 | 2 |" in out
    monkeypatch.setattr(sys, "argv", ["zoo_constraints", str(path), "--scripted", "candidate9=0.2"])
    with pytest.raises(SystemExit, match="candidate9"):
        zoo_constraints.main()


def test_assigned_rules_give_the_margins_of_a_set_chosen_elsewhere():
    # candidates 0 and 2 with rules fixed beforehand: 0 plays rule 2, 2 plays rule 0
    margins, worth = assigned_margins(COLS[[0, 2]], [2, 0])
    assert margins == pytest.approx((0.10 - 0.40, 0.25 - 0.40))  # both chose badly
    # the best single rule of the two is rule 0 (0.40 and 0.25 with them)
    assert worth == pytest.approx((0.10 + 0.25) / 2 - (0.40 + 0.25) / 2)


def test_down_one_rates_of_another_run_replace_the_files(tmp_path, monkeypatch, capsys):
    records = [
        {"name": f"candidate{i}", "col": COLS[i].tolist(), "scripted": 0.3, "down_one": 0.9}
        for i in range(3)
    ]
    path, rates = tmp_path / "c.json", tmp_path / "r.json"
    path.write_text(json.dumps({"rules": ["a", "b", "c"], "results": records}))
    lone = [{"name": f"candidate{i}", "down_one": 0.15} for i in range(3)]
    rates.write_text(json.dumps({"results": lone}))
    argv = ["zoo_constraints", str(path), "--k", "2"]
    monkeypatch.setattr(sys, "argv", argv)
    zoo_constraints.main()
    assert "| + each Down One below its team | 0 |" in capsys.readouterr().out  # 0.9: too high
    monkeypatch.setattr(sys, "argv", [*argv, "--down-one", str(rates)])
    zoo_constraints.main()
    assert "| + each Down One below its team | 2 | 2 |" in capsys.readouterr().out
    rates.write_text(json.dumps({"results": lone[:2]}))
    with pytest.raises(SystemExit, match="candidate2"):
        zoo_constraints.main()
    more = tmp_path / "r2.json"  # two files that together hold every candidate
    more.write_text(json.dumps({"results": lone[2:]}))
    monkeypatch.setattr(sys, "argv", [*argv, "--down-one", str(rates), str(more)])
    zoo_constraints.main()
    assert "| + each Down One below its team | 2 | 2 |" in capsys.readouterr().out
