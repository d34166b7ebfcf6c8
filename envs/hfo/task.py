"""The task's facts as plain data, for learning code that must not import the simulator.

``task_facts(config, feature_set)`` says what a learner, a teammate model and an evaluation need
to know of HFO: the widths of the observation and the actions, how a teammate's state is laid out
in the env's ``teammates`` entry, which status is a goal, the built-in teammate types and the
environment's version. ``plastic_torch.app`` turns it into a ``plastic_torch.contract.TaskSpec``.
"""

from __future__ import annotations

from typing import Any

from envs.hfo.actions import ActionSet
from envs.hfo.behaviors import STYLES
from envs.hfo.env import ENV_VERSION
from envs.hfo.features import PRESET_FEATURE_SETS, num_features
from envs.hfo.params import HFOConfig
from envs.hfo.state import Status

__all__ = ["task_facts"]


def task_facts(config: HFOConfig, feature_set: str | None = None, preset: str = "") -> dict:
    """The facts of the ad hoc agent's task in ``config`` with ``feature_set`` (None: the
    preset's). Plain, JSON-serialisable data."""
    feature_set = feature_set or PRESET_FEATURE_SETS.get(preset, "paper")
    actions = ActionSet(config.num_offense - 1)
    facts: dict[str, Any] = {
        "preset": preset,
        "feature_set": feature_set,
        "num_features": num_features(feature_set, actions.num_teammates),
        "num_actions": actions.num_actions,
        "num_teammates": actions.num_teammates,
        # the env's ``teammates`` [B, 3T]: each teammate's x, y (m) and body direction (deg)
        "teammate_components": ("x", "y", "body"),
        "teammate_scale": (config.server.pitch_length / 2, config.server.pitch_width / 2, 180.0),
        "teammate_is_angle": (False, False, True),
        "position_components": (0, 1),
        "goal_status": int(Status.GOAL),
        "env_version": ENV_VERSION,
        "builtin_teammates": tuple(STYLES),
    }
    return facts
