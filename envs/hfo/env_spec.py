"""What ``HFOEnv`` emits: its specs, and the observation entries computed from a state.

The keys and shapes are the table in :mod:`envs.hfo.env`'s docstring (B episodes, F features,
A actions, T teammates).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded

from envs.hfo.state import Status, WorldState

__all__ = ["OptionStart", "done_flags", "make_specs", "moving_entries"]


def make_specs(
    B: int, F: int, A: int, T: int, num_types: int, done_keys: tuple[str, ...], device: torch.device
) -> dict[str, Composite | Categorical | Unbounded]:
    """The observation, action, reward and done specs, by the names of the env's attributes."""
    flag = {"n": 1, "shape": (B, 1), "dtype": torch.bool, "device": device}
    count = {"shape": (B, 1), "dtype": torch.int64, "device": device}
    return {
        "observation_spec": Composite(
            observation=Bounded(-1.0, 1.0, shape=(B, F), device=device),
            observation_raw=Unbounded(shape=(B, F), device=device),
            action_mask=Binary(n=A, shape=(B, A), dtype=torch.bool, device=device),
            has_ball=Binary(**flag),
            teammates=Unbounded(shape=(B, 3 * T), device=device),
            ball=Unbounded(shape=(B, 4), device=device),
            teammate_type=Categorical(num_types, shape=(B,), device=device),
            status=Categorical(5, shape=(B,), device=device),
            cycles=Unbounded(**count),
            episode_cycle=Unbounded(**count),
            illegal_action=Binary(**flag),
            decision=Binary(**flag),
            option=Composite(
                observation=Bounded(-1.0, 1.0, shape=(B, F), device=device),
                teammates=Unbounded(shape=(B, 3 * T), device=device),
                ball=Unbounded(shape=(B, 4), device=device),
                action=Categorical(A, shape=(B,), device=device),
                reward=Unbounded(shape=(B, 1), device=device),
                cycles=Unbounded(**count),
                shape=(B,),
                device=device,
            ),
            shape=(B,),
            device=device,
        ),
        "action_spec": Categorical(A, shape=(B,), device=device),
        "reward_spec": Unbounded(shape=(B, 1), device=device),
        "done_spec": Composite(
            **{key: Binary(**flag) for key in done_keys}, shape=(B,), device=device
        ),
    }


def moving_entries(state: WorldState) -> dict[str, torch.Tensor]:
    """The ``teammates`` ``[K, 3T]`` and ``ball`` ``[K, 4]`` entries of the K episodes of
    ``state``."""
    n_off = state.num_offense
    mates = torch.cat((state.player_pos[:, 1:n_off], state.body[:, 1:n_off, None]), dim=-1)
    return {
        "teammates": mates.reshape(state.batch_size, 3 * (n_off - 1)),  # K may be 0
        "ball": torch.cat((state.ball_pos, state.ball_vel), dim=-1),
    }


def done_flags(state: WorldState, time_limit: int) -> dict[str, torch.Tensor]:
    """``done``, ``terminated`` and ``truncated`` (each ``[B, 1]`` bool): truncated is the
    time limit's OUT_OF_TIME, terminated any other end."""
    done = state.done
    truncated = done & (state.status == Status.OUT_OF_TIME) & (state.cycle >= time_limit)
    return {
        "done": done[:, None],
        "terminated": (done & ~truncated)[:, None],
        "truncated": truncated[:, None],
    }


@dataclass(frozen=True)
class OptionStart:
    """Per episode, the option running (async mode) or just played: what it began with, and
    the reward and cycles it has summed so far."""

    observation: torch.Tensor  # [B, F] the features at its decision
    teammates: torch.Tensor  # [B, 3T] the teammates then
    ball: torch.Tensor  # [B, 4] the ball then: x, y (m), velocity (m/cycle)
    action: torch.Tensor  # [B] long
    reward: torch.Tensor  # [B, 1]
    cycles: torch.Tensor  # [B, 1] int64

    @classmethod
    def zeros(cls, B: int, F: int, T: int, device: torch.device) -> OptionStart:
        return cls(
            observation=torch.zeros(B, F, device=device),
            teammates=torch.zeros(B, 3 * T, device=device),
            ball=torch.zeros(B, 4, device=device),
            action=torch.zeros(B, dtype=torch.long, device=device),
            reward=torch.zeros(B, 1, device=device),
            cycles=torch.zeros(B, 1, dtype=torch.int64, device=device),
        )

    def to_tensordict(self, batch_size: torch.Size, device: torch.device) -> TensorDict:
        """A copy as the ``option`` entry of an observation."""
        fields = {f.name: getattr(self, f.name).clone() for f in dataclasses.fields(self)}
        return TensorDict(fields, batch_size=batch_size, device=device)
