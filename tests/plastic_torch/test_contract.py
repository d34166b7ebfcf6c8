"""The task contract: a teammate model's matching state, by hand."""

import pytest
import torch

from tests.plastic_torch.specs import toy_spec


def test_the_state_query_is_the_features_and_the_scaled_teammates():
    spec = toy_spec(num_features=2, num_teammates=1)
    s = spec.model_inputs(torch.tensor([[0.5, -1.0]]), torch.tensor([[10.5, 17.0, 90.0]]))
    expected = torch.tensor([[0.5, -1.0, 10.5 / 52.5, 17.0 / 34.0, 0.5]])
    assert torch.allclose(s, expected)


def test_the_ball_relative_query_takes_each_teammate_from_the_ball_and_adds_the_ball():
    spec = toy_spec(num_features=1, num_teammates=2)
    observation = torch.tensor([[0.25]])
    teammates = torch.tensor([[10.0, 5.0, 90.0, -2.0, 0.0, -45.0]])  # two (x, y, body)
    ball = torch.tensor([[4.0, -3.0, 0.5, 0.0]])  # x, y, vx, vy
    s = spec.model_inputs(observation, teammates, ball, "ball_relative")
    expected = [
        0.25,
        (10.0 - 4.0) / 52.5,
        (5.0 + 3.0) / 34.0,
        90.0 / 180.0,  # the body angle is not moved by the ball
        (-2.0 - 4.0) / 52.5,
        (0.0 + 3.0) / 34.0,
        -45.0 / 180.0,
        4.0 / 52.5,
        -3.0 / 34.0,
    ]
    assert torch.allclose(s, torch.tensor([expected]))
    # the same teammates around the ball anywhere else match in all but the ball's columns
    moved = spec.model_inputs(
        observation,
        teammates + torch.tensor([[7.0, 2.0, 0.0, 7.0, 2.0, 0.0]]),
        ball + torch.tensor([[7.0, 2.0, 0.0, 0.0]]),
        "ball_relative",
    )
    assert torch.allclose(moved[:, :-2], s[:, :-2])


def test_model_inputs_errors_name_the_problem():
    spec = toy_spec(num_features=1)
    obs, mates = torch.zeros(3, 1), torch.zeros(3, 3)
    with pytest.raises(ValueError, match="needs the ball's position"):
        spec.model_inputs(obs, mates, None, "ball_relative")
    with pytest.raises(ValueError, match=r"model query 'ball'.*'ball_relative'"):
        spec.model_inputs(obs, mates, torch.zeros(3, 4), "ball")
