"""Reproducibility, masked resets, devices and a soak of the whole simulator."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import BATCHED_FIELDS, Commands, Status

FIELDS = BATCHED_FIELDS  # every per-episode field of the state


def rollout(config, seed, cycles=150, batch=64, device="cpu", autoreset=True):
    sim = HFOSimulator(config, batch, device=device, seed=seed, autoreset=autoreset)
    gen = torch.Generator(device=device).manual_seed(seed + 100)
    for _ in range(cycles):
        sim.step(Commands.random(batch, config.num_players, gen, device))
    return sim.state


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_same_seed_same_rollout_bit_for_bit(preset):
    config = HFOConfig.preset(preset)
    a, b = rollout(config, seed=7), rollout(config, seed=7)
    for name in FIELDS:
        assert torch.equal(getattr(a, name), getattr(b, name)), name
    c = rollout(config, seed=8)
    assert not torch.equal(a.pos, c.pos)


def test_masked_reset_leaves_other_episodes_bit_identical(limited):
    sim = HFOSimulator(limited, 32, seed=0)
    gen = torch.Generator().manual_seed(1)
    for _ in range(20):
        sim.step(Commands.random(32, limited.num_players, gen))
    before = sim.state
    mask = torch.zeros(32, dtype=torch.bool)
    mask[[0, 5, 17]] = True
    after = sim.reset(mask)
    for name in FIELDS:
        old, new = getattr(before, name), getattr(after, name)
        assert torch.equal(old[~mask], new[~mask]), name
    assert (after.cycle[mask] == 0).all() and (before.cycle[mask] == 20).all()
    assert not torch.equal(before.pos[mask], after.pos[mask])


def test_reset_mask_is_checked(limited):
    sim = HFOSimulator(limited, 4)
    with pytest.raises(ValueError, match="bool"):
        sim.reset(torch.zeros(3, dtype=torch.bool))


def test_deterministic_switch_removes_all_noise(limited):
    config = HFOConfig.preset("limited", deterministic=True)
    a = rollout(config, seed=1, autoreset=False)
    sim = HFOSimulator(config, 64, seed=999)  # another generator state...
    sim.state = HFOSimulator(config, 64, seed=1).state  # ...same start
    gen = torch.Generator().manual_seed(101)
    for _ in range(150):
        sim.step(Commands.random(64, config.num_players, gen))
    assert torch.equal(a.pos, sim.state.pos)


def test_noise_changes_outcomes(limited):
    noisy = HFOSimulator(limited, 64, seed=1)
    quiet = HFOSimulator(HFOConfig.preset("limited", deterministic=True), 64, seed=1)
    gen_a, gen_b = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    for _ in range(5):
        noisy.step(Commands.random(64, 4, gen_a))
        quiet.step(Commands.random(64, 4, gen_b))
    assert not torch.equal(noisy.state.pos, quiet.state.pos)


def _soak(config, episodes, batch):
    sp = config.server
    sim = HFOSimulator(config, batch, seed=3, autoreset=True)
    gen = torch.Generator().manual_seed(4)
    pool = [Commands.random(batch, config.num_players, gen) for _ in range(32)]
    ended, step = 0, 0
    counts = torch.zeros(5, dtype=torch.long)
    x_max = sp.pitch_length / 2 + sp.pitch_margin
    y_max = sp.pitch_width / 2 + sp.pitch_margin
    while ended < episodes:
        before = sim.state.cycle
        state = sim.advance(sim.state, pool[step % 32])
        assert state.isfinite().all(), f"NaN/Inf at step {step}"
        assert (state.pos[..., 0].abs() <= x_max).all() and (state.pos[..., 1].abs() <= y_max).all()
        counts += torch.bincount(state.status, minlength=5)[:5]
        sim.state = state
        sim.reset(state.done)
        ended += int((sim.state.cycle <= before).sum())
        step += 1
    return counts


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_soak_10k_episodes_random_commands(preset):
    counts = _soak(HFOConfig.preset(preset), 10_000, 1024)
    assert counts[1:].sum() >= 10_000
    # random commands rarely bring a defender to the ball: time-outs and outs dominate
    assert counts[Status.OUT_OF_TIME] > 0 and counts[Status.OUT_OF_BOUNDS] > 0


@pytest.mark.slow
def test_soak_100k_episodes_full():
    counts = _soak(HFOConfig.preset("full"), 100_000, 4096)
    assert counts[1:].sum() >= 100_000


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_runs_on_cuda_and_matches_cpu_statistics():
    config = HFOConfig.preset("limited")
    state = rollout(config, seed=0, batch=2048, device="cuda")
    assert state.device.type == "cuda" and state.isfinite().all()
    cpu = rollout(config, seed=0, batch=2048)
    # the same code path: end-status rates of random play agree within noise
    assert abs(state.cycle.float().mean().item() - cpu.cycle.float().mean().item()) < 10
