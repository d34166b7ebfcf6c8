"""Policies over library Q functions, as torchrl-style callables ``tensordict -> tensordict``."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from plastic_torch.q_function import QFunction, masked_max

__all__ = ["QPolicy"]


class QPolicy:
    """Greedy (or epsilon-greedy) in a Q function over the legal actions.

    Reads ``observation`` [B, F] and ``action_mask`` [B, A]; writes ``action`` [B].
    """

    def __init__(self, q: QFunction, epsilon: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError(f"epsilon = {epsilon}: must lie in [0, 1]")
        self.q = q
        self.epsilon = epsilon
        self.generator = torch.Generator().manual_seed(seed)

    @torch.no_grad()
    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        mask = td.get("action_mask")
        _, greedy = masked_max(self.q.q_values(td.get("observation")), mask)
        if self.epsilon > 0:
            u = torch.rand(mask.shape, generator=self.generator).to(mask.device)
            random = torch.where(mask, u, -1.0).argmax(dim=-1)
            explore = torch.rand(mask.shape[0], generator=self.generator).to(mask.device)
            greedy = torch.where(explore < self.epsilon, random, greedy)
        td.set("action", greedy)
        return td
