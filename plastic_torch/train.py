"""Fitting a library entry from collected transitions: the policy (FQI) and the teammate model.

The teammate model matches states on the agent's features plus its teammates' scaled states
(``x / 52.5, y / 34, body / 180``): the paper's limited feature set alone does not say where the
teammate is, and where it is decides where it goes. It predicts each teammate's x, y (m) and body
direction (deg) after a decision.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch.utils.tensorboard import SummaryWriter

from plastic_torch.fqi import FQIConfig, Transitions, fitted_q_iteration
from plastic_torch.q_function import QConfig, QFunction
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig

__all__ = ["fit_policy", "fit_teammate_model", "model_inputs", "teammate_is_angle"]

TEAMMATE_SCALE = (52.5, 34.0, 180.0)  # x, y, body: scales of the matching features


def teammate_is_angle(num_teammates: int) -> torch.Tensor:
    """``[3T]`` bool: which teammate components are orientations (every third: the body)."""
    return torch.tensor([False, False, True] * num_teammates)


def model_inputs(observation: torch.Tensor, teammates: torch.Tensor) -> torch.Tensor:
    """``[N, F]`` features and ``[N, 3T]`` teammates -> ``[N, F + 3T]`` matching states."""
    T = teammates.shape[-1] // 3
    scale = torch.tensor(TEAMMATE_SCALE * T, dtype=teammates.dtype, device=teammates.device)
    return torch.cat((observation, teammates / scale), dim=-1)


def fit_policy(
    data: TensorDict,
    q_config: QConfig,
    fqi_config: FQIConfig,
    num_actions: int,
    writer: SummaryWriter | None = None,
) -> tuple[QFunction, list[dict]]:
    """FQI on one type's (or all types') transitions."""
    transitions = Transitions(
        state=data["observation"].float(),
        action=data["action"].long(),
        reward=data["reward"].float(),
        next_state=data["next_observation"].float(),
        tau=data["tau"].long(),
        done=data["done"].bool(),
        legal_next=data["legal_next"].bool(),
    )
    q = q_config.build(transitions.state.shape[1], num_actions)
    return fitted_q_iteration(transitions, q, fqi_config, writer=writer)


def fit_teammate_model(data: TensorDict, config: TeammateModelConfig) -> NearestNeighborModel:
    """The nearest-neighbour model of the teammates' next states."""
    teammates = data["teammates"].float()
    states = model_inputs(data["observation"].float(), teammates)
    model = NearestNeighborModel(
        states.shape[1], teammate_is_angle(teammates.shape[1] // 3), config
    )
    return model.fit(states, teammates, data["next_teammates"].float())
