"""Statistics of the protocol against hand computations."""

from __future__ import annotations

import math

import pytest
import torch

from plastic_torch.evaluate import EvalResult, two_proportion_test


def test_two_proportion_test_by_hand():
    # 40/100 vs 25/100: pooled 0.325, se = sqrt(0.325 * 0.675 * 0.02) = 0.066239, z = 2.2646
    z, p = two_proportion_test(40, 100, 25, 100)
    assert z == pytest.approx(0.15 / math.sqrt(0.325 * 0.675 * 0.02), rel=1e-9)
    assert p == pytest.approx(0.02354, abs=2e-4)
    assert two_proportion_test(5, 10, 5, 10) == (0.0, 1.0)
    assert two_proportion_test(0, 10, 0, 10) == (0.0, 1.0)


def test_fraction_and_standard_error():
    scored = torch.tensor([[1, 0], [1, 1], [0, 0], [1, 0]], dtype=torch.bool)
    r = EvalResult("x", scored, torch.zeros(4, dtype=torch.long))
    assert r.fraction.tolist() == [0.75, 0.25]
    assert r.stderr[0].item() == pytest.approx(math.sqrt(0.75 * 0.25 / 4))


def test_down_one_is_the_teammates_without_the_agents_role():
    """The evaluation's Down One plays the configured types from role 1 (the agent's
    teammates), as ``ScriptedTeam(first_role=1)`` does, episode for episode."""
    from envs.hfo.behaviors import ScriptedTeam, play_scripted
    from envs.hfo.params import HFOConfig
    from envs.hfo.state import Status
    from plastic_torch.app.config import load_experiment
    from plastic_torch.app.seeds import derive_seed
    from plastic_torch.app.stages.methods import down_one
    from plastic_torch.app.task import task_spec

    exp = load_experiment(values={"hfo.preset": "limited", "env.teammates": ["striker", "soloist"]})
    result = down_one(exp, task_spec(exp), trials=6, episodes=5)
    config = HFOConfig.preset("limited", num_offense=1)
    team = ScriptedTeam(config, ["striker", "soloist"], first_role=1)
    batch = result.true_types.repeat_interleave(5)
    played = play_scripted(config, team, batch, seed=derive_seed(exp.seed, "eval.down_one"))
    assert torch.equal(result.scored, (played.status == Status.GOAL).reshape(6, 5))
