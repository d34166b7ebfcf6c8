"""``HFOSimulator``: B episodes of Half Field Offense advanced together, one cycle at a time.

The low-level API a user can script::

    from envs.hfo import HFOConfig, HFOSimulator, Commands, Command

    sim = HFOSimulator(HFOConfig.preset("limited"), batch_size=8, seed=0)
    state = sim.reset()                       # the paper's start positions
    cmds = Commands.none(8, sim.num_players)
    cmds.kind[:, 0] = Command.DASH; cmds.power[:, 0] = 100.0
    state = sim.step(cmds)                    # one 100 ms cycle: physics then referee
    sim.state = my_state                      # or set any state by hand and step it

Episodes that ended keep their final state (frozen) and status until :meth:`reset` restarts them;
``autoreset=True`` restarts them right after the cycle in which they ended, as benchmarks want.
"""

from __future__ import annotations

import torch

from envs.hfo.allocator import tune_allocator
from envs.hfo.autograd_free import autograd_free
from envs.hfo.params import HFOConfig
from envs.hfo.physics import ObjectTable, step_physics
from envs.hfo.referee import judge, sample_start
from envs.hfo.state import Commands, WorldState

__all__ = ["HFOSimulator"]


class HFOSimulator:
    """Batched HFO world: holds the state, the config, the device and one ``torch.Generator``.

    Args:
        config: the task (team sizes, rules, noise).
        batch_size: B, the number of episodes advanced together.
        device: where every tensor lives.
        seed: seeds the simulator's only generator (start positions and all noise).
        autoreset: restart episodes right after they end.
    """

    def __init__(
        self,
        config: HFOConfig,
        batch_size: int,
        device: torch.device | str = "cpu",
        seed: int = 0,
        autoreset: bool = False,
    ) -> None:
        if batch_size <= 0:
            raise ValueError(f"batch_size = {batch_size}: must be a positive number of episodes")
        tune_allocator()  # see envs.hfo.allocator: 20-30 % faster cycles at large B
        self.config = config
        self.batch_size = batch_size
        self.device = torch.device(device)
        self.autoreset = autoreset
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(seed)
        self.table = ObjectTable.build(config.server, config.num_players, self.device)
        self.state: WorldState = sample_start(config, batch_size, self.generator, self.device)

    @property
    def num_players(self) -> int:
        return self.config.num_players

    def seed(self, seed: int) -> None:
        self.generator.manual_seed(seed)

    def reset(
        self, mask: torch.Tensor | None = None, fresh: WorldState | None = None
    ) -> WorldState:
        """Restart the episodes where ``mask`` ([B] bool) is set (all when None).

        ``fresh``: start states drawn beforehand by :meth:`draw_starts`, one per set entry of
        ``mask`` in index order (drawn now when None). The other episodes' states are left
        bit-identical.
        """
        if mask is None:
            self.state = sample_start(self.config, self.batch_size, self.generator, self.device)
            return self.state
        if mask.shape != (self.batch_size,) or mask.dtype != torch.bool:
            raise ValueError(
                f"reset mask must be a [{self.batch_size}] bool tensor, "
                f"got {mask.dtype} {tuple(mask.shape)}"
            )
        idx = mask.to(self.device).nonzero().squeeze(1)  # [K]
        if fresh is not None and fresh.batch_size != idx.numel():
            raise ValueError(
                f"{fresh.batch_size} fresh start states for {idx.numel()} episodes to reset"
            )
        if idx.numel() > 0:
            fresh = self.draw_starts(idx.numel()) if fresh is None else fresh
            self.state = self.state.put(idx, fresh)
        return self.state

    def draw_starts(self, num_episodes: int) -> WorldState:
        """``num_episodes`` start states from the simulator's generator (the paper's start)."""
        return sample_start(self.config, num_episodes, self.generator, self.device)

    def step(self, commands: Commands) -> WorldState:
        """One cycle for every episode: physics, referee, then freeze or restart ended ones."""
        self.state = self.advance(self.state, commands)
        if self.autoreset:
            self.reset(self.state.done)
        return self.state

    @autograd_free
    def advance(self, state: WorldState, commands: Commands) -> WorldState:
        """The pure cycle function behind :meth:`step`: ``state`` is not modified."""
        # HFO's --deterministic zeroes the noise but not the tackle's success draws
        noisy = not self.config.deterministic
        moved = step_physics(
            state, commands, self.config.server, self.table, self.generator, noisy=noisy
        )
        judged = judge(state.ball_pos, moved, self.config)
        ended = state.done
        if bool(ended.any()):
            judged = judged.where(ended, state)  # ended episodes stay as they ended
        return judged
