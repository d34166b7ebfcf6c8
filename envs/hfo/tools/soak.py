"""A long soak of the simulator with every player scripted: many episodes, checked every cycle.

Each cycle the whole batch is checked before ended episodes restart: no NaN or Inf anywhere in
the state, and every object within the pitch plus its margin. The process's resident memory is
sampled as the soak goes, so that a leak shows as growth after the warm-up.
``plastic soak --preset limited --episodes 1000000`` runs it and writes one JSON record.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import torch

from envs.hfo.behaviors import STYLES, ScriptedTeam
from envs.hfo.behaviors.memory import TeamMemory
from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Status

__all__ = ["resident_mb", "soak"]


def resident_mb() -> float:
    """This process's resident memory now (MB), from /proc (0 where there is none)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except OSError:
        return 0.0
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak(
    config: HFOConfig,
    episodes: int,
    batch_size: int = 4096,
    seed: int = 0,
    device: str = "cpu",
    samples: int = 20,
    progress: Callable[[int], None] | None = None,
) -> dict:
    """Play at least ``episodes`` episodes (the seven styles spread over the batch).

    Returns a record: episodes, cycles, seconds, end statuses, the cycles that held a NaN/Inf or
    an object outside the margin (0 and 0 when healthy), and resident memory samples (MB).
    """
    sp = config.server
    team = ScriptedTeam(config, list(STYLES), device=device)
    types = torch.arange(batch_size, device=device) % len(STYLES)
    sim = HFOSimulator(config, batch_size, device=device, seed=seed)
    memory = TeamMemory.empty(batch_size, config.num_players, sim.device)
    x_max = sp.pitch_length / 2 + sp.pitch_margin + 1e-3
    y_max = sp.pitch_width / 2 + sp.pitch_margin + 1e-3
    statuses = torch.zeros(len(Status), dtype=torch.long, device=sim.device)
    ended = cycles = bad_number_cycles = outside_cycles = 0
    memory_mb: list[tuple[int, float]] = [(0, resident_mb())]
    next_sample = episodes // samples
    started = time.perf_counter()
    while ended < episodes:
        commands, memory, _ = team.act(sim.state, memory, types)
        state = sim.step(commands)
        cycles += batch_size
        bad_number_cycles += int(not bool(state.isfinite().all()))
        pos = state.pos
        outside = (pos[..., 0].abs() > x_max) | (pos[..., 1].abs() > y_max)
        outside_cycles += int(bool(outside.any()))
        done = state.done
        n_done = int(done.sum())
        if n_done:
            statuses += torch.bincount(state.status[done], minlength=len(Status))
            ended += n_done
            sim.reset(done)
            memory = memory.reset(done)
            if progress is not None:
                progress(n_done)
        if ended >= next_sample:
            memory_mb.append((ended, resident_mb()))
            next_sample += max(1, episodes // samples)
    seconds = time.perf_counter() - started
    warm = memory_mb[min(2, len(memory_mb) - 1)][1]
    return {
        "players": f"{config.num_offense}v{config.num_defense}",
        "batch_size": batch_size,
        "device": str(sim.device),
        "episodes": ended,
        "cycles": cycles,
        "seconds": round(seconds, 1),
        "cycles_per_s": round(cycles / seconds),
        "statuses": {s.name: int(statuses[s]) for s in Status if s != Status.IN_GAME},
        "cycles_with_nan_or_inf": bad_number_cycles,
        "cycles_with_object_outside_margin": outside_cycles,
        "resident_mb": [(e, round(m, 1)) for e, m in memory_mb],
        "resident_growth_after_warmup_mb": round(max(m for _, m in memory_mb) - warm, 1),
    }
