"""Shared fixtures: small helpers to build hand-made HFO states and step them."""

from __future__ import annotations

import pytest
import torch

from envs.hfo.params import HFOConfig, ServerParams
from envs.hfo.physics import ObjectTable, step_physics
from envs.hfo.state import Command, Commands, WorldState


@pytest.fixture
def keep_threads():
    """Restores torch's thread count after a test whose command line sets it (a tool's main)."""
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def server() -> ServerParams:
    return ServerParams()


class World:
    """A hand-built world of one or more episodes stepped by the noiseless physics alone."""

    def __init__(self, ball, players, num_offense=1, ball_vel=None, player_vel=None, body=None):
        self.server = ServerParams()
        ball = torch.as_tensor(ball, dtype=torch.float32).reshape(-1, 2)
        players = torch.as_tensor(players, dtype=torch.float32).reshape(ball.shape[0], -1, 2)
        kw = {}
        if ball_vel is not None:
            kw["ball_vel"] = torch.as_tensor(ball_vel, dtype=torch.float32).reshape(-1, 2)
        if player_vel is not None:
            kw["player_vel"] = torch.as_tensor(player_vel, dtype=torch.float32).reshape(
                players.shape
            )
        if body is not None:
            kw["body"] = torch.as_tensor(body, dtype=torch.float32).reshape(players.shape[:2])
        self.state = WorldState.from_positions(ball, players, num_offense, **kw)
        self.table = ObjectTable.build(self.server, players.shape[1])

    def commands(self, kind=Command.NONE, power=0.0, angle=0.0, player=None) -> Commands:
        cmds = Commands.none(self.state.batch_size, self.state.num_players)
        sel = slice(None) if player is None else player
        cmds.kind[:, sel] = int(kind)
        cmds.power[:, sel] = power
        cmds.angle[:, sel] = angle
        return cmds

    def step(self, cmds: Commands | None = None, generator=None) -> WorldState:
        cmds = cmds if cmds is not None else self.commands()
        self.state = step_physics(self.state, cmds, self.server, self.table, generator)
        return self.state


@pytest.fixture
def world():
    return World


@pytest.fixture
def limited() -> HFOConfig:
    return HFOConfig.preset("limited")


@pytest.fixture
def full() -> HFOConfig:
    return HFOConfig.preset("full")
