"""The contract between a task and the learning side: what ``plastic_torch`` knows of a task.

Learning, teammate models, selection and evaluation work on any torchrl environment that follows
the SMDP convention (see :mod:`plastic_torch.collect`). What they must know of the task itself --
the width of its features and actions, how a teammate's state is laid out, which status is a
goal, the environment's version -- arrives as one :class:`TaskSpec`, filled by the joining layer
(:mod:`plastic_torch.app`) from the environment's own facts. No other module of
``plastic_torch`` hard-codes a fact of HFO.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

__all__ = ["MODEL_QUERIES", "TaskSpec"]

#: What a teammate model matches on (:meth:`TaskSpec.model_inputs`).
MODEL_QUERIES = ("state", "ball_relative")


@dataclass(frozen=True)
class TaskSpec:
    """A task as the learning side sees it (plain data, JSON-serialisable)."""

    preset: str
    """Name of the task's preset (e.g. "limited")."""
    feature_set: str
    """Name of the state features the Q functions read (e.g. "paper")."""
    num_features: int
    """F, width of the observation."""
    num_actions: int
    """A, number of discrete actions."""
    num_teammates: int
    """T, the ad hoc agent's teammates; ``teammates`` in the data is ``[N, T * K]``."""
    teammate_components: tuple[str, ...]
    """The K components of one teammate's state, in order (e.g. x, y, body)."""
    teammate_scale: tuple[float, ...]
    """[K] a typical range of each component, to put them beside the features in a model's
    matching state (e.g. metres of half the pitch, degrees of a half turn)."""
    teammate_is_angle: tuple[bool, ...]
    """[K] which components are orientations in degrees (differences wrapped to [-180, 180))."""
    position_components: tuple[int, int]
    """Indices of a teammate's x and y among its K components (for position errors)."""
    goal_status: int
    """The ``status`` code of an episode the offense won."""
    env_version: str
    """Version of the environment's dynamics: data and libraries of another are refused."""

    def __post_init__(self) -> None:
        k = len(self.teammate_components)
        if len(self.teammate_scale) != k or len(self.teammate_is_angle) != k:
            raise ValueError(
                f"TaskSpec: teammate_scale ({len(self.teammate_scale)}) and teammate_is_angle "
                f"({len(self.teammate_is_angle)}) must give one value per component ({k})"
            )

    @property
    def components(self) -> int:
        """K, components of one teammate's state."""
        return len(self.teammate_components)

    def scale(self, like: torch.Tensor) -> torch.Tensor:
        """``[T * K]`` the components' scales for every teammate, as ``like``'s dtype/device."""
        return torch.tensor(
            self.teammate_scale * self.num_teammates, dtype=like.dtype, device=like.device
        )

    def is_angle(self) -> torch.Tensor:
        """``[T * K]`` bool: which components of the teammates' states are orientations."""
        return torch.tensor(self.teammate_is_angle * self.num_teammates)

    def model_inputs(
        self,
        observation: torch.Tensor,
        teammates: torch.Tensor,
        ball: torch.Tensor | None = None,
        query: str = "state",
    ) -> torch.Tensor:
        """A teammate model's matching state.

        ``query = "state"``: ``[N, F]`` features and ``[N, T * K]`` teammates -> ``[N, F + T * K]``,
        the teammates' components divided by their scales (the paper's limited features alone
        do not say where the teammate is, and where it is decides where it goes).

        ``query = "ball_relative"``: the same with each teammate's position taken from the ball
        ``ball`` ``[N, >= 2]`` (its x and y first, in the teammates' frame), then the ball's
        position itself, divided by the position scales -> ``[N, F + T * K + 2]``: where the
        teammates stand to the ball, which the scripted teams' conventions key on.
        """
        if query not in MODEL_QUERIES:
            raise ValueError(f"model query {query!r}: one of {MODEL_QUERIES}")
        scale = self.scale(teammates)
        if query == "state":
            return torch.cat((observation, teammates / scale), dim=-1)
        if ball is None:
            raise ValueError(
                "model query 'ball_relative' needs the ball's position at each decision; these "
                "transitions hold none (collected before the environment recorded it in "
                "option/ball): collect again"
            )
        xy = list(self.position_components)
        ball_xy = ball[..., :2].to(teammates.dtype)  # [N, 2]
        per_mate = teammates.reshape(*teammates.shape[:-1], self.num_teammates, self.components)
        offset = torch.zeros_like(per_mate)
        offset[..., xy] = ball_xy.unsqueeze(-2)
        relative = (per_mate - offset).reshape(teammates.shape)
        ball_scale = scale[xy]  # the first teammate's x and y scales
        return torch.cat((observation, relative / scale, ball_xy / ball_scale), dim=-1)

    def matching_state(self, rows, query: str = "state") -> torch.Tensor:
        """:meth:`model_inputs` of the ``observation``, ``teammates`` and (where held) ``ball``
        entries of ``rows`` (collected transitions, or an env step's ``option``)."""
        return self.model_inputs(
            rows.get("observation").float(),
            rows.get("teammates").float(),
            rows.get("ball", None),
            query,
        )

    def to_dict(self) -> dict:
        return asdict(self)
