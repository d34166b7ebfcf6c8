"""Two reference policies for the ad hoc agent, as sanity bounds for learning.

* :class:`RandomLegalPolicy` -- a uniformly random legal high-level action;
* :class:`HeuristicPolicy` -- a hand-written rule on the paper's raw features (and the ball's
  position): shoot when close with an open goal, pass when the teammate is better placed and the
  pass is open, dribble otherwise; off the ball, go for it when nearest to it, else keep away
  from opponents and move up towards the goal.

Both are callables ``tensordict -> tensordict`` with ``"action"`` set, usable as torchrl
collector policies.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from envs.hfo.actions import ActionSet
from envs.hfo.features import feature_names

__all__ = ["HeuristicPolicy", "RandomLegalPolicy"]


class RandomLegalPolicy:
    """A uniformly random action among those ``action_mask`` allows, drawn only where a
    ``decision`` is asked for (when the observation says; elsewhere the env ignores the action
    and it is 0)."""

    def __init__(self, seed: int = 0, device: torch.device | str = "cpu") -> None:
        self.generator = torch.Generator(device=device).manual_seed(seed)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        mask = td.get("action_mask")  # [B, A]
        decision = td.get("decision", None)  # [B, 1]
        if decision is None or bool(decision.all()):
            td.set("action", self._draw(mask))
            return td
        rows = decision.reshape(-1).nonzero().squeeze(1)  # [K]
        action = torch.zeros(mask.shape[0], dtype=torch.long, device=mask.device)
        td.set("action", action.index_put((rows,), self._draw(mask[rows])))
        return td

    def _draw(self, mask: torch.Tensor) -> torch.Tensor:
        """``[K, A]`` bool -> ``[K]`` long."""
        u = torch.rand(mask.shape, generator=self.generator, device=mask.device)
        # legal actions score in [1, 2), the others in [0, 1): the largest is a uniformly random
        # legal one (adding the mask is cheaper than a masked where; max than argmax, on CPU)
        return (u + mask).max(dim=-1).indices


class HeuristicPolicy:
    """A simple hand-written ad hoc agent over the raw ``paper``/``hfo`` features.

    Args:
        feature_set: the env's feature set.
        num_teammates: T.
        shoot_distance: shoot within this many metres of the goal centre ...
        shoot_angle: ... when the goal opening angle is at least this wide (deg).
    """

    def __init__(
        self,
        feature_set: str,
        num_teammates: int,
        shoot_distance: float = 22.0,
        shoot_angle: float = 8.0,
    ) -> None:
        names = feature_names(feature_set, num_teammates)
        self.col = {name: i for i, name in enumerate(names)}
        self.actions = ActionSet(num_teammates)
        self.num_teammates = num_teammates
        self.shoot_distance = shoot_distance
        self.shoot_angle = shoot_angle

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        raw = td.get("observation_raw")  # [B, F]
        has_ball = td.get("has_ball").reshape(-1)
        c = self.col
        x, y = raw[:, c["agent_x"]], raw[:, c["agent_y"]]
        goal_dist = torch.hypot(52.5 - x, y)
        goal_angle = raw[:, c["agent_goal_angle"]]
        pressed = raw[:, c["agent_opponent_dist"]] < 4.0

        # on the ball
        action = torch.full_like(x, 1, dtype=torch.long)  # SHORT_DRIBBLE
        if self.num_teammates > 0:
            mate_goal = raw[:, c["teammate0_goal_angle"]]
            mate_open = raw[:, c["teammate0_pass_angle"]] > 20.0
            better = mate_goal > goal_angle + 5.0
            action = torch.where(mate_open & (better | pressed), 3, action)  # PASS0
        shoot = (goal_dist < self.shoot_distance) & (goal_angle > self.shoot_angle)
        action = torch.where(shoot, 0, action)

        # off the ball: go for the ball when nearer to it than every teammate; else away from a
        # close opponent, else up towards the goal (spreading from the teammate near it)
        ball = td.get("ball")[:, :2]  # [B, 2]
        me = torch.stack((x, y), dim=-1)
        my_dist = (ball - me).norm(dim=-1)
        mates = td.get("teammates").reshape(x.shape[0], -1, 3)[..., :2]  # [B, T, 2]
        nearest = (
            my_dist <= (mates - ball[:, None]).norm(dim=-1).amin(dim=1)
            if self.num_teammates
            else my_dist >= 0
        )
        first = self.actions.num_on_ball
        off = torch.where(pressed, first + 6, first + 2)  # FROM_OPPONENT / TO_GOAL
        off = torch.where(x > 44.0, first + 4, off)  # near the goal: spread from the teammate
        off = torch.where(nearest, first + 1, off)  # TO_BALL
        td.set("action", torch.where(has_ball, action, off))
        return td
