"""Fitting a library entry from collected transitions: the policy (FQI) and the teammate model.

The teammate model matches states on the agent's features plus its teammates' scaled states
(:meth:`~plastic_torch.contract.TaskSpec.model_inputs`): the paper's limited feature set alone does
not say where the teammate is, and where it is decides where it goes. It predicts each teammate's
state (in HFO: x, y in m and body direction in deg) after a decision.
"""

from __future__ import annotations

from tensordict import TensorDict

from plastic_torch.contract import TaskSpec
from plastic_torch.fqi import FQIConfig, Transitions, fitted_q_iteration
from plastic_torch.q_function import QConfig, QFunction
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig

__all__ = ["fit_policy", "fit_teammate_model"]


def fit_policy(
    data: TensorDict,
    q_config: QConfig,
    fqi_config: FQIConfig,
    num_actions: int,
) -> tuple[QFunction, list[dict]]:
    """FQI on one type's (or all types') transitions; returns Q and FQI's history."""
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
    return fitted_q_iteration(transitions, q, fqi_config)


def fit_teammate_model(
    data: TensorDict, config: TeammateModelConfig, spec: TaskSpec
) -> NearestNeighborModel:
    """The nearest-neighbour model of the teammates' next states."""
    states = spec.matching_state(data, config.query)
    model = NearestNeighborModel(states.shape[1], spec.is_angle(), config)
    return model.fit(states, data["teammates"].float(), data["next_teammates"].float())
