"""The world state and the low-level commands, as one container of ``[B, ...]`` tensors each.

Objects are stored together so that the physics moves them in one pass: object 0 is the ball,
objects ``1 .. P`` are the players (offense first, then defense; the first defender is the goalie).
``state.ball_pos`` and ``state.player_pos`` are views of ``state.pos``.

Angles are degrees in (-180, 180], measured from +x towards +y (rcssserver's convention).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import torch

from envs.hfo.params import HFOConfig, ServerParams

__all__ = ["BATCHED_FIELDS", "Command", "Commands", "Side", "Status", "WorldState"]


class Status(IntEnum):
    """Episode status, numbered as HFO's ``hfo::status_t``."""

    IN_GAME = 0
    GOAL = 1
    CAPTURED_BY_DEFENSE = 2
    OUT_OF_BOUNDS = 3
    OUT_OF_TIME = 4


class Side(IntEnum):
    OFFENSE = 0
    DEFENSE = 1


class Command(IntEnum):
    """Low-level command kinds (one per player per cycle, as in rcssserver)."""

    NONE = 0
    DASH = 1  # power in [-100, 100], angle = dash direction relative to the body
    TURN = 2  # angle = moment in [-180, 180]
    KICK = 3  # power in [-100, 100], angle = kick direction relative to the body
    TACKLE = 4  # angle = tackle direction relative to the body; power unused (rcssserver >= 12)
    CATCH = 5  # angle = catch direction relative to the body (the goalie only)


@dataclass(frozen=True)
class Commands:
    """One cycle of commands for every player of every episode."""

    kind: torch.Tensor  # [B, P] int64, a Command
    power: torch.Tensor  # [B, P] float, dash / kick power
    angle: torch.Tensor  # [B, P] float, deg: dash / kick direction or turn moment

    @classmethod
    def none(
        cls, batch_size: int, num_players: int, device: torch.device | str = "cpu"
    ) -> Commands:
        zeros = torch.zeros(batch_size, num_players, device=device)
        kind = torch.zeros(batch_size, num_players, dtype=torch.long, device=device)
        return cls(kind=kind, power=zeros, angle=zeros.clone())

    @classmethod
    def random(
        cls,
        batch_size: int,
        num_players: int,
        generator: torch.Generator,
        device="cpu",
        num_kinds: int = 4,
    ) -> Commands:
        """Uniformly random commands: a kind, a power in [-100, 100] and an angle in [-180, 180].

        ``num_kinds``: draw the kinds ``0 .. num_kinds - 1`` (4: no tackles or catches; 6: all).
        """
        kind = torch.randint(
            0, num_kinds, (batch_size, num_players), generator=generator, device=device
        )
        u = torch.rand(2, batch_size, num_players, generator=generator, device=device)
        return cls(kind=kind, power=u[0] * 200 - 100, angle=u[1] * 360 - 180)


@dataclass(frozen=True)
class WorldState:
    """Everything the simulator knows about B episodes.

    The state is immutable: the physics and the referee return new states. Build one by hand with
    :meth:`from_positions`, read it through the fields and the ``ball_*`` / ``player_*`` views.
    """

    pos: torch.Tensor  # [B, N, 2] m, N = 1 + P: ball then players
    vel: torch.Tensor  # [B, N, 2] m/cycle
    body: torch.Tensor  # [B, P] deg, players' body directions
    stamina: torch.Tensor  # [B, P]
    effort: torch.Tensor  # [B, P]
    recovery: torch.Tensor  # [B, P]
    capacity: torch.Tensor  # [B, P] stamina left to recover this episode
    cycle: torch.Tensor  # [B] int32, cycles since the episode started
    untouched: torch.Tensor  # [B] int32, cycles since a player last had the ball in reach
    defense_hold: torch.Tensor  # [B] int32, cycles a defender had the ball since offense last did
    status: torch.Tensor  # [B] int64, a Status
    # [B, P] int32: cycles to come whose commands the player ignores after a tackle
    # (rcssserver ``M_tackle_cycles``: a tackle freezes its player for tackle_cycles cycles)
    tackle_freeze: torch.Tensor
    catch_ban: torch.Tensor  # [B, P] int32, cycles to come in which a catch fails (catch_ban_cycle)
    # [B] int64: the player last found with the ball in reach (HFORef's M_holder; the
    # paper_2015 referee: the lone player within the hold distance), -1: none yet
    holder: torch.Tensor
    hold_cycles: torch.Tensor  # [B] int32, paper_2015: consecutive cycles the holder was alone
    side: torch.Tensor  # [P] int64, a Side, the same in every episode
    num_offense: int

    # --- views ---
    @property
    def ball_pos(self) -> torch.Tensor:  # [B, 2]
        return self.pos[:, 0]

    @property
    def ball_vel(self) -> torch.Tensor:  # [B, 2]
        return self.vel[:, 0]

    @property
    def player_pos(self) -> torch.Tensor:  # [B, P, 2]
        return self.pos[:, 1:]

    @property
    def player_vel(self) -> torch.Tensor:  # [B, P, 2]
        return self.vel[:, 1:]

    @property
    def batch_size(self) -> int:
        return self.pos.shape[0]

    @property
    def num_players(self) -> int:
        return self.body.shape[1]

    @property
    def num_defense(self) -> int:
        return self.num_players - self.num_offense

    @property
    def device(self) -> torch.device:
        return self.pos.device

    @property
    def done(self) -> torch.Tensor:  # [B] bool
        return self.status != Status.IN_GAME

    # --- construction ---
    @classmethod
    def from_positions(
        cls,
        ball_pos: torch.Tensor,
        player_pos: torch.Tensor,
        num_offense: int,
        *,
        ball_vel: torch.Tensor | None = None,
        player_vel: torch.Tensor | None = None,
        body: torch.Tensor | None = None,
        server: ServerParams | None = None,
    ) -> WorldState:
        """A fresh in-game state from hand-set positions (velocities 0, full stamina by default).

        Args:
            ball_pos: ``[B, 2]`` m.
            player_pos: ``[B, P, 2]`` m, offense first, then defense (goalie first).
            num_offense: how many of the P players attack.
            ball_vel, player_vel, body: optional ``[B, 2]``, ``[B, P, 2]``, ``[B, P]`` (deg).
            server: parameters for the initial stamina values.
        """
        server = server or ServerParams()
        if ball_pos.dim() != 2 or ball_pos.shape[-1] != 2:
            raise ValueError(f"ball_pos must be [B, 2], got {tuple(ball_pos.shape)}")
        if player_pos.dim() != 3 or player_pos.shape[-1] != 2:
            raise ValueError(f"player_pos must be [B, P, 2], got {tuple(player_pos.shape)}")
        batch, players = player_pos.shape[:2]
        if ball_pos.shape[0] != batch:
            raise ValueError("ball_pos and player_pos must share the batch size B")
        if not 0 < num_offense <= players:
            raise ValueError(f"num_offense = {num_offense} must lie in 1..P = 1..{players}")
        dev, dtype = player_pos.device, player_pos.dtype
        pos = torch.cat([ball_pos[:, None], player_pos], dim=1)
        vel = torch.zeros_like(pos)
        if ball_vel is not None:
            vel[:, 0] = ball_vel
        if player_vel is not None:
            vel[:, 1:] = player_vel
        ones = torch.ones(batch, players, device=dev, dtype=dtype)
        counters = torch.zeros(batch, dtype=torch.int32, device=dev)
        per_player = torch.zeros(batch, players, dtype=torch.int32, device=dev)
        side = torch.full((players,), int(Side.DEFENSE), dtype=torch.long, device=dev)
        side[:num_offense] = int(Side.OFFENSE)
        return cls(
            pos=pos,
            vel=vel,
            body=torch.zeros(batch, players, device=dev, dtype=dtype) if body is None else body,
            stamina=ones * server.stamina_max,
            effort=ones * server.effort_max,
            recovery=ones.clone(),
            capacity=ones * server.stamina_capacity,
            cycle=counters,
            untouched=counters.clone(),
            defense_hold=counters.clone(),
            status=torch.zeros(batch, dtype=torch.long, device=dev),
            tackle_freeze=per_player,
            catch_ban=per_player.clone(),
            holder=torch.full((batch,), -1, dtype=torch.long, device=dev),
            hold_cycles=counters.clone(),
            side=side,
            num_offense=num_offense,
        )

    def replace(self, **changes: torch.Tensor) -> WorldState:
        return dataclasses.replace(self, **changes)

    def where(self, mask: torch.Tensor, other: WorldState) -> WorldState:
        """Episode-wise select: ``other`` where ``mask`` ([B] bool) is set, ``self`` elsewhere."""
        idx = mask.nonzero().squeeze(1)
        return self.put(idx, other.index(idx))

    def put(self, idx: torch.Tensor, sub: WorldState) -> WorldState:
        """A copy with episodes ``idx`` ([K] long) replaced by the K episodes of ``sub``."""
        fields = {
            name: getattr(self, name).index_copy(0, idx, getattr(sub, name))
            for name in BATCHED_FIELDS
        }
        return self.replace(**fields)

    @staticmethod
    def cat(states: Sequence[WorldState]) -> WorldState:
        """The episodes of ``states`` (same team sizes) one after the other."""
        fields = {name: torch.cat([getattr(s, name) for s in states]) for name in BATCHED_FIELDS}
        return states[0].replace(**fields)

    def to(self, device: torch.device | str) -> WorldState:
        moved = {name: getattr(self, name).to(device) for name in (*BATCHED_FIELDS, "side")}
        return self.replace(**moved)

    def index(self, idx: torch.Tensor | slice | int) -> WorldState:
        """The sub-batch ``idx`` of episodes (keeps the batch dimension)."""
        if isinstance(idx, int):
            idx = slice(idx, idx + 1)
        return self.replace(**{name: getattr(self, name)[idx] for name in BATCHED_FIELDS})

    def validate(self, config: HFOConfig | None = None) -> None:
        """Check shapes and dtypes; raise ValueError naming the first bad field."""
        batch, objects = self.pos.shape[:2]
        players = objects - 1
        expected = {
            "pos": (batch, objects, 2),
            "vel": (batch, objects, 2),
            "body": (batch, players),
            "stamina": (batch, players),
            "effort": (batch, players),
            "recovery": (batch, players),
            "capacity": (batch, players),
            "cycle": (batch,),
            "untouched": (batch,),
            "defense_hold": (batch,),
            "status": (batch,),
            "tackle_freeze": (batch, players),
            "catch_ban": (batch, players),
            "holder": (batch,),
            "hold_cycles": (batch,),
            "side": (players,),
        }
        for name, shape in expected.items():
            got = tuple(getattr(self, name).shape)
            if got != shape:
                raise ValueError(f"WorldState.{name} has shape {got}, expected {shape}")
        if config is not None and players != config.num_players:
            raise ValueError(f"state has {players} players, the config {config.num_players}")

    def isfinite(self) -> torch.Tensor:  # [B] bool
        finite = torch.isfinite(self.pos).flatten(1).all(1) & torch.isfinite(self.vel).flatten(
            1
        ).all(1)
        return finite & torch.isfinite(self.body).all(1)


#: The fields of a WorldState that hold one row per episode (a leading [B] dimension).
BATCHED_FIELDS = (
    "pos",
    "vel",
    "body",
    "stamina",
    "effort",
    "recovery",
    "capacity",
    "cycle",
    "untouched",
    "defense_hold",
    "status",
    "tackle_freeze",
    "catch_ban",
    "holder",
    "hold_cycles",
)
