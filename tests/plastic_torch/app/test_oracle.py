"""The held-out oracle: the best allowed fixed policy per team, and each method's regret."""

import json

import pytest
import torch

from plastic_torch.app.reports.oracle import oracle_regret, write_oracle_report
from plastic_torch.crossplay import CrossPlayResult
from plastic_torch.evaluate import EvalResult


def _fixed() -> CrossPlayResult:
    # rates [policy, team]: a 0.5 0.1 / b 0.2 0.4 / c 0.3 0.3, 10 episodes per cell
    goals = torch.tensor([[5, 1], [2, 4], [3, 3]])
    return CrossPlayResult(["a", "b", "c"], ["t0", "t1"], goals, torch.full((3, 2), 10))


def _result() -> EvalResult:
    # 4 trials of 2 episodes: teams t0, t0, t1, t1; scored 1/2, 2/2, 0/2, 1/2
    scored = torch.tensor([[1, 0], [1, 1], [0, 0], [0, 1]], dtype=torch.bool)
    return EvalResult("plastic", scored, torch.tensor([0, 0, 1, 1]))


def test_the_oracle_is_the_best_policy_and_the_regret_its_gap():
    summary = oracle_regret(_fixed(), [_result()])
    assert [t["best_policy"] for t in summary["teams"]] == ["a", "b"]
    assert [t["oracle"] for t in summary["teams"]] == pytest.approx([0.5, 0.4])
    assert [t["mean_policy"] for t in summary["teams"]] == pytest.approx([1 / 3, 0.8 / 3])
    m = summary["methods"]["plastic"]
    assert m["rate"] == pytest.approx(0.5)  # 4 goals in 8 episodes
    assert m["oracle"] == pytest.approx(0.45)  # two trials at 0.5, two at 0.4
    assert m["regret"] == pytest.approx(-0.05)  # scored more than the oracle
    # trial means 0.5, 1, 0, 0.5: sample standard deviation sqrt(1/6), over sqrt(4)
    assert m["regret_stderr"] == pytest.approx((1 / 6) ** 0.5 / 2)
    assert m["regret_by_episode"] == pytest.approx([0.45 - 0.5, 0.45 - 0.5])


def test_a_shut_out_policy_is_not_the_oracle():
    allowed = torch.tensor([[False, True, True], [True, False, True]])  # [team, policy]
    summary = oracle_regret(_fixed(), [_result()], allowed)
    assert [t["best_policy"] for t in summary["teams"]] == ["c", "c"]
    assert [t["oracle"] for t in summary["teams"]] == pytest.approx([0.3, 0.3])
    assert [t["mean_policy"] for t in summary["teams"]] == pytest.approx([0.25, 0.2])
    with pytest.raises(ValueError, match="allowed must be"):
        oracle_regret(_fixed(), [_result()], torch.zeros(2, 3, dtype=torch.bool))


def test_the_report_writes_the_summary_and_a_table(tmp_path):
    summary = write_oracle_report(_fixed(), [_result()], tmp_path, "Sampled teams")
    saved = json.loads((tmp_path / "oracle.json").read_text())
    assert saved["methods"] == summary["methods"]
    assert saved["fixed_policies"]["rows"] == ["a", "b", "c"]
    table = (tmp_path / "oracle.md").read_text()
    assert "**0.500 ± 0.158**" in table  # a with t0, the oracle, in bold
    assert "| plastic | 0.500 | 0.450 | -0.050 ± 0.204 |" in table
