"""The cycle's work runs under inference mode and hands back ordinary tensors, with the same
results as plain mode."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import pytest
import torch

from envs.hfo.autograd_free import autograd_free, ordinary
from envs.hfo.behaviors import STYLES, ScriptedMatch, ScriptedTeam, TeamMemory
from envs.hfo.env import make_env
from envs.hfo.reference_agents import RandomLegalPolicy
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import BATCHED_FIELDS, Commands


def _tensors(value) -> list[torch.Tensor]:
    """Every tensor in a (nested) dataclass, tuple or tensordict."""
    if isinstance(value, torch.Tensor):
        return [value]
    if dataclasses.is_dataclass(value):
        return [t for f in dataclasses.fields(value) for t in _tensors(getattr(value, f.name))]
    if isinstance(value, tuple | list):
        return [t for v in value for t in _tensors(v)]
    if hasattr(value, "keys"):  # a tensordict
        return [value.get(k) for k in value.keys(include_nested=True, leaves_only=True)]
    return []


def test_ordinary_clones_inference_tensors_in_nested_containers():
    class Pair(NamedTuple):
        a: torch.Tensor
        b: int

    @dataclasses.dataclass(frozen=True)
    class Box:
        x: torch.Tensor
        rest: tuple

    plain = torch.ones(3)
    with torch.inference_mode():
        made = torch.arange(3.0)
        value = {"box": Box(made * 2, (Pair(made, 4), [made + 1, plain])), "n": 5}
    out = ordinary(value)
    tensors = _tensors(out["box"])
    assert len(tensors) == 4 and not any(t.is_inference() for t in tensors)
    assert isinstance(out["box"].rest[0], Pair) and out["box"].rest[0].b == 4
    assert out["box"].rest[1][1] is plain  # ordinary tensors are kept, not copied
    assert torch.equal(out["box"].x, torch.tensor([0.0, 2.0, 4.0])) and out["n"] == 5


def test_decorated_function_runs_in_inference_mode_and_returns_ordinary_tensors():
    seen = []

    @autograd_free
    def double(x):
        seen.append(torch.is_inference_mode_enabled())
        return x * 2

    y = double(torch.ones(2))
    assert seen == [True] and not y.is_inference()
    y += 1  # in place, outside inference mode
    with torch.inference_mode():  # a caller already inside gets the tensor as made
        assert double(torch.ones(2)).is_inference()


def test_simulator_and_team_return_ordinary_tensors_that_train(limited):
    sim = HFOSimulator(limited, 8, seed=0)
    gen = torch.Generator().manual_seed(1)
    state = sim.step(Commands.random(8, limited.num_players, gen))
    team = ScriptedTeam(limited, list(STYLES.values()))
    memory = TeamMemory.empty(8, limited.num_players)
    commands, memory, icpt = team.act(state, memory, torch.arange(8) % len(STYLES))
    for t in _tensors(state) + _tensors(commands) + _tensors(memory) + _tensors(icpt):
        assert not t.is_inference()
    state.pos[:, 0] += 1.0  # editable in place
    net = torch.nn.Linear(2, 1)
    net(state.player_pos).sum().backward()  # and usable as a network's input
    assert net.weight.grad is not None


def test_env_outputs_are_ordinary_tensors():
    env = make_env("limited", num_envs=6, seed=0)
    td = env.reset()
    td = env.step(RandomLegalPolicy(0)(td))
    leaves = _tensors(td)
    assert leaves and not any(t.is_inference() for t in leaves)
    net = torch.nn.Linear(td["next", "observation"].shape[-1], 1)
    net(td["next", "observation"]).sum().backward()


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_inference_mode_changes_no_result(preset):
    """Scripted matches with the decorators and with the plain functions they wrap, bit for bit."""
    from envs.hfo.params import HFOConfig

    config = HFOConfig.preset(preset)

    def play(plain: bool):
        team = ScriptedTeam(config, list(STYLES.values()))
        match = ScriptedMatch(config, team, torch.arange(32) % len(STYLES), 32, seed=3)
        if plain:
            team.act = ScriptedTeam.act.__wrapped__.__get__(team)
            match.sim.advance = HFOSimulator.advance.__wrapped__.__get__(match.sim)
        for _ in range(120):
            match.step()
        return match.state

    a, b = play(plain=False), play(plain=True)
    for name in BATCHED_FIELDS:
        assert torch.equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize("mode", ["async", "sync"])
def test_env_steps_the_same_under_the_callers_inference_mode(mode):
    """A user may step the env inside ``torch.inference_mode`` (evaluation code often does): the
    same tensordicts as outside it, resets included."""

    def play(inference: bool) -> list[torch.Tensor]:
        env = make_env("limited", num_envs=12, seed=4, mode=mode)
        policy = RandomLegalPolicy(2)
        leaves = []
        with torch.inference_mode(inference):
            td = env.reset()
            for _ in range(40):
                td = env.step(policy(td))
                leaves += _tensors(td)
                td = env.step_mdp(td)
                if bool(td.get("done").any()):
                    td = env.reset(td.set("_reset", td.get("done").clone()))
        return leaves

    outside, inside = play(False), play(True)
    assert len(outside) == len(inside)
    assert all(torch.equal(a, b) for a, b in zip(outside, inside))
