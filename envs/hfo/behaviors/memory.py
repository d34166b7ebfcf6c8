"""What scripted players remember between cycles, and the per-episode play counters.

A scripted ball holder commits to an intent (shoot, pass, dribble) with a target and a speed and
keeps it over the collecting kicks until the ball leaves; the team remembers who a pass is for, so
that the receiver (and only it) goes for the ball. The counters feed the behaviour report.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import IntEnum

import torch

__all__ = ["Intent", "TeamMemory"]


class Intent(IntEnum):
    NONE = 0
    SHOOT = 1
    PASS = 2
    DRIBBLE = 3


@dataclass(frozen=True)
class TeamMemory:
    """Scripted players' memory for B episodes of P players."""

    intent: torch.Tensor  # [B, P] long, an Intent
    target: torch.Tensor  # [B, P, 2] m, where the intended kick goes
    speed: torch.Tensor  # [B, P] m/cycle, the intended kick's initial speed
    pass_to: torch.Tensor  # [B, P] long, receiver of an intended pass (player index)
    receiver: torch.Tensor  # [B] long, player a released pass or dribble is for (-1: nobody)
    receive_at: torch.Tensor  # [B, 2] m, where that pass or dribble was aimed
    passer: torch.Tensor  # [B] long, who made the pass now in play (-1: none; for wall passes)
    passes: torch.Tensor  # [B] int32, released passes this episode
    shots: torch.Tensor  # [B] int32
    dribbles: torch.Tensor  # [B] int32
    shot_distance: torch.Tensor  # [B] float, summed distance to the goal at the shots
    spread: torch.Tensor  # [B] float, summed mean distance of off-ball attackers to the ball
    spread_cycles: torch.Tensor  # [B] int32, cycles summed into ``spread``

    @classmethod
    def empty(cls, batch_size: int, num_players: int, device="cpu") -> TeamMemory:
        zeros_bp = torch.zeros(batch_size, num_players, device=device)
        count = torch.zeros(batch_size, dtype=torch.int32, device=device)
        return cls(
            intent=torch.zeros(batch_size, num_players, dtype=torch.long, device=device),
            target=torch.zeros(batch_size, num_players, 2, device=device),
            speed=zeros_bp,
            pass_to=torch.zeros(batch_size, num_players, dtype=torch.long, device=device),
            receiver=torch.full((batch_size,), -1, dtype=torch.long, device=device),
            receive_at=torch.zeros(batch_size, 2, device=device),
            passer=torch.full((batch_size,), -1, dtype=torch.long, device=device),
            passes=count,
            shots=count.clone(),
            dribbles=count.clone(),
            shot_distance=torch.zeros(batch_size, device=device),
            spread=torch.zeros(batch_size, device=device),
            spread_cycles=count.clone(),
        )

    def replace(self, **changes) -> TeamMemory:
        return dataclasses.replace(self, **changes)

    def index(self, idx: torch.Tensor) -> TeamMemory:
        """The sub-batch of episodes ``idx`` ([K] long)."""
        return self.replace(
            **{f.name: getattr(self, f.name)[idx] for f in dataclasses.fields(self)}
        )

    def put(self, idx: torch.Tensor, sub: TeamMemory) -> TeamMemory:
        """A copy with episodes ``idx`` ([K] long) replaced by the K episodes of ``sub``."""
        return self.replace(
            **{
                f.name: getattr(self, f.name).index_copy(0, idx, getattr(sub, f.name))
                for f in dataclasses.fields(self)
            }
        )

    def where(self, mask: torch.Tensor, other: TeamMemory) -> TeamMemory:
        """Episode-wise select: ``other`` where ``mask`` ([B] bool) is set, ``self`` elsewhere."""
        idx = mask.nonzero().squeeze(1)
        return self.put(idx, other.index(idx))

    def reset(self, mask: torch.Tensor) -> TeamMemory:
        """Forget the episodes where ``mask`` ([B] bool) is set."""
        idx = mask.nonzero().squeeze(1)
        if idx.numel() == 0:
            return self
        return self.put(
            idx, TeamMemory.empty(idx.numel(), self.intent.shape[1], self.intent.device)
        )
