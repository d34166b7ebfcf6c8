"""What became of each pass and shot a scripted team released, for the behaviour report.

A kick is followed from the cycle it leaves the kicker until the first of, at the end of a cycle:
the episode ends with a goal (``goal``) or out of bounds (``out_of_bounds``), whoever is near
the ball; another player has the ball in reach (an attacker: ``teammate``; a defender:
``opponent``, which wins when both are, as the referee counts a contested ball for the
defense); the kicker kicks it again (a pass, shot or dribble) before anyone else touched it
(``kicker``); the episode ends otherwise (``other_end``: a capture or the time running out). A
kick can end in the cycle it is released (a shot from close in, a pass into a defender next to
the kicker). The kicker merely touching the ball again does not end it.

Only positions at the end of each cycle count: a defender who had the ball in reach when it was
kicked (and whose kick may have added to it) does not count unless it still has it in reach
afterwards. The kicker is taken to be the attacker nearest the ball when it was kicked (two
attackers are in reach at about 1 % of kicks). Two attackers kicking in the same cycle send one
ball: it is followed as one kick (a shot, if one of them shot). Episodes must not restart
(``ScriptedMatch(autoreset=False)``): an ended episode's kicks are closed at its end.

This answers questions the end-status mix cannot: how many passes reach a teammate, how many roll
out of play untouched, how many shots go wide.
"""

from __future__ import annotations

import torch

from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm2
from envs.hfo.state import Status, WorldState

__all__ = ["KINDS", "OUTCOMES", "KickOutcomes"]

KINDS = ("pass", "shot")
OUTCOMES = ("teammate", "opponent", "kicker", "goal", "out_of_bounds", "other_end")
_NONE = -1  # no kick in flight


class KickOutcomes:
    """Per episode, how many passes and shots ended each way (``counts[(kind, outcome)]``, ``[B]``
    int64), fed one cycle at a time by :meth:`observe`.

    Args:
        batch_size: B episodes.
        num_offense: attackers come first among the players.
        server: the kickable distance that makes a touch.
        device: where the counts live.
    """

    def __init__(
        self,
        batch_size: int,
        num_offense: int,
        server: ServerParams | None = None,
        device: torch.device | str = "cpu",
    ) -> None:
        self.num_offense = num_offense
        self.reach2 = (server or ServerParams()).kickable_area ** 2
        self.kind = torch.full((batch_size,), _NONE, dtype=torch.long, device=device)
        self.kicker = torch.zeros(batch_size, dtype=torch.long, device=device)
        self.counts = {
            (kind, outcome): torch.zeros(batch_size, dtype=torch.long, device=device)
            for kind in KINDS
            for outcome in OUTCOMES
        }

    def observe(
        self,
        before: WorldState,
        after: WorldState,
        new_passes: torch.Tensor,
        new_shots: torch.Tensor,
        new_dribbles: torch.Tensor | None = None,
    ) -> None:
        """One cycle from ``before`` to ``after``, in which the episodes in ``new_passes`` /
        ``new_shots`` / ``new_dribbles`` (``[B]`` bool) released a pass / a shot / a dribble
        (dribbles are not followed; one ends the kick in flight)."""
        live = ~before.done
        released = new_passes | new_shots
        if new_dribbles is not None:
            released = released | new_dribbles
        released &= live
        # a kick still in flight that its own kicker sends on again ends there
        self._count("kicker", released & (self.kind != _NONE))
        self.kind = torch.where(released, _NONE, self.kind)
        # the kicker: the attacker nearest the ball when it kicked
        n_off = self.num_offense
        dist2 = vec_norm2(before.player_pos[:, :n_off] - before.ball_pos[:, None])  # [B, n_off]
        self.kicker = torch.where(released, dist2.argmin(dim=1), self.kicker)
        self.kind = torch.where(new_passes & live, KINDS.index("pass"), self.kind)
        self.kind = torch.where(new_shots & live, KINDS.index("shot"), self.kind)

        flying = (self.kind != _NONE) & live
        goal = flying & (after.status == Status.GOAL)
        out = flying & (after.status == Status.OUT_OF_BOUNDS)
        touchable = flying & ~goal & ~out
        in_reach = vec_norm2(after.player_pos - after.ball_pos[:, None]) <= self.reach2  # [B, P]
        players = torch.arange(in_reach.shape[1], device=in_reach.device)
        in_reach &= players[None] != self.kicker[:, None]  # the kicker's own touches go on
        opponent = touchable & in_reach[:, n_off:].any(dim=1)
        teammate = touchable & ~opponent & in_reach[:, :n_off].any(dim=1)
        other_end = touchable & ~opponent & ~teammate & after.done
        for outcome, now in (
            ("goal", goal),
            ("out_of_bounds", out),
            ("opponent", opponent),
            ("teammate", teammate),
            ("other_end", other_end),
        ):
            self._count(outcome, now)
        self.kind = torch.where(goal | out | opponent | teammate | other_end, _NONE, self.kind)

    def _count(self, outcome: str, now: torch.Tensor) -> None:
        """Add the kicks in flight in the episodes ``now`` (``[B]`` bool) to ``outcome``."""
        for i, kind in enumerate(KINDS):
            self.counts[(kind, outcome)] += (now & (self.kind == i)).long()

    def total(self, kind: str) -> torch.Tensor:
        """``[B]`` the kicks of ``kind`` followed to their end."""
        return sum(self.counts[(kind, outcome)] for outcome in OUTCOMES)
