"""A hand-made task contract for pure learning tests (no environment behind it)."""

from __future__ import annotations

from plastic_torch.contract import TaskSpec


def toy_spec(num_features: int = 8, num_actions: int = 11, num_teammates: int = 1) -> TaskSpec:
    """A task whose teammates are (x m, y m, body deg), scaled by (52.5, 34, 180); goal = 1."""
    return TaskSpec(
        preset="toy",
        feature_set="toy",
        num_features=num_features,
        num_actions=num_actions,
        num_teammates=num_teammates,
        teammate_components=("x", "y", "body"),
        teammate_scale=(52.5, 34.0, 180.0),
        teammate_is_angle=(False, False, True),
        position_components=(0, 1),
        goal_status=1,
        env_version="toy",
    )
