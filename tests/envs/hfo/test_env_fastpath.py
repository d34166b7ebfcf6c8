"""HFOEnv's fast paths (envs/hfo/env_fastpath.py) change no rollout.

``fast_paths=False`` computes every observation afresh; both draw the same random numbers (the
restarts come from the same pool in both, see :class:`~envs.hfo.env_fastpath.StartPool`). Same
means, in a rollout with partial resets (torchrl's ``step_and_maybe_reset``) and with resets of
other masks: every entry of every step's and every reset's tensordict is bit-identical, except
the features (``observation``, ``observation_raw`` and the option's ``observation``), which are
equal to float rounding: the fast paths compute a row's features in a batch of another size (the
pool's block, the deciding rows of async mode), and a vectorised kernel can round the last bit
of a row differently from the scalar tail of another batch (seen: 3e-5 m or deg, 7e-7
normalised; the test allows 1e-4 plus 1e-5 relative). The random legal policy reads only
the masks, so the states, actions and rewards are bit-identical throughout.
"""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from envs.hfo.env import make_env
from envs.hfo.reference_agents import RandomLegalPolicy

FEATURES = ("observation", "observation_raw")


def _assert_same(a, b) -> None:
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        name = key[-1] if isinstance(key, tuple) else key
        if name in FEATURES:
            torch.testing.assert_close(a.get(key), b.get(key), rtol=1e-5, atol=1e-4, msg=str(key))
        else:
            assert torch.equal(a.get(key), b.get(key)), key


@pytest.mark.parametrize("mode", ["sync", "async"])
@pytest.mark.parametrize("preset", ["limited", "full"])
def test_rollouts_are_the_same_without_fast_paths(preset, mode):
    rollouts = []
    for fast in (True, False):
        env = make_env(preset, num_envs=24, seed=5, mode=mode, fast_paths=fast)
        rollouts.append(env.rollout(100, RandomLegalPolicy(2), break_when_any_done=False).cpu())
    assert bool(rollouts[0]["next", "done"].any())  # partial resets happened
    _assert_same(*rollouts)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_resets_of_other_masks_are_the_same_without_fast_paths(mode):
    """A reset of more than the ended episodes draws its starts afresh, in both settings."""
    envs = [
        make_env("limited", num_envs=16, seed=1, mode=mode, fast_paths=f) for f in (True, False)
    ]
    policies = [RandomLegalPolicy(3), RandomLegalPolicy(3)]
    tds = [env.reset() for env in envs]
    for i in range(80):
        outs = [env.step(p(td))["next"] for env, p, td in zip(envs, policies, tds)]
        _assert_same(*outs)
        done = outs[0]["done"].clone()
        if i % 7 == 0:
            done[i % 16] = True  # one more than the ended ones
        tds = [
            env.reset(out.set("_reset", done)) if done.any() else out
            for env, out in zip(envs, outs)
        ]
        _assert_same(*tds)


def test_specs_hold_without_fast_paths():
    check_env_specs(make_env("full", num_envs=8, seed=0, mode="async", fast_paths=False))


@pytest.mark.parametrize("fast", [True, False])
def test_a_partial_reset_right_after_a_step_reuses_the_steps_tensors(fast):
    """The fast paths build a partial reset's observation from the step's (row copies) and take
    whole the entries the caller still holds unmodified; without them all is computed anew."""
    env = make_env("limited", num_envs=32, seed=2, mode="async", fast_paths=fast)
    td, policy = env.reset(), RandomLegalPolicy(4)
    for _ in range(200):
        out = env.step(policy(td))["next"]
        if out["done"].any():
            break
        td = out
    kept = out.get("teammate_type")
    td = env.reset(out.set("_reset", out["done"].clone()))
    assert (td.get("teammate_type") is kept) == fast
