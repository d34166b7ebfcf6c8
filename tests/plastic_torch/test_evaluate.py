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


def test_down_one_is_a_pool_job_kept_for_a_resumed_run(tmp_path, monkeypatch):
    """``run_methods`` plays Down One on the workers (2 processes) with the result it has in
    this process, keeps it with the other finished jobs, and a rerun with the same key reuses it
    without playing again; another trial count plays it again."""
    from plastic_torch.app.config import load_experiment
    from plastic_torch.app.stages import methods
    from plastic_torch.app.stages.cache import PieceCache
    from plastic_torch.app.task import task_spec

    values = {"hfo.preset": "limited", "env.teammates": ["striker", "soloist"]}
    exp = load_experiment(None, ["workers.backend='processes'", "workers.num_workers=2"], values)
    spec, types, cache = task_spec(exp), torch.zeros(6, dtype=torch.long), PieceCache(tmp_path)
    (on_workers,) = methods.run_methods(exp, spec, None, [], ["down_one"], types, 5, cache=cache)
    here = methods.down_one(exp, spec, trials=6, episodes=5)
    assert torch.equal(on_workers.scored, here.scored)
    assert torch.equal(on_workers.true_types, here.true_types)
    assert (tmp_path / "down_one__0.pt").exists()

    def played(*args, **kwargs):
        raise AssertionError("Down One was played again")

    local = load_experiment(None, ["workers.backend='local'", "workers.num_workers=2"], values)
    monkeypatch.setattr(methods, "down_one", played)
    (again,) = methods.run_methods(local, spec, None, [], ["down_one"], types, 5, cache=cache)
    assert torch.equal(again.scored, here.scored)
    with pytest.raises(AssertionError, match="played again"):
        methods.run_methods(local, spec, None, [], ["down_one"], types[:4], 5, cache=cache)
