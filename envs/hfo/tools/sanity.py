"""Sanity bounds for learning: how often teams score with reference agents and without one.

``scoring_rates(preset, episodes)`` plays ``episodes`` episodes (the seven teammate types spread
evenly) for

* ``random`` -- the ad hoc agent takes uniformly random legal high-level actions;
* ``heuristic`` -- the hand-written :class:`~envs.hfo.reference_agents.HeuristicPolicy`;
* ``down_one`` -- the team without the ad hoc agent (1v2 / 3v5), all scripted: its players
  play roles 1, 2, ..., the agent's teammates;
* ``scripted_team`` -- a full team of scripted players of one type (2v2 / 4v5), no ad hoc agent;

and returns the scoring rate (with its standard error), the end-status mix and the decisions per
episode. ``plastic sanity --preset limited`` prints them.
"""

from __future__ import annotations

import math

import torch

from envs.hfo.behaviors import STYLES, play_scripted
from envs.hfo.behaviors.match import down_one_config
from envs.hfo.env import make_env
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy
from envs.hfo.state import Status

__all__ = ["scoring_rates"]


def _summary(status: torch.Tensor, decisions: float | None = None) -> dict[str, float]:
    goal = (status == Status.GOAL).float()
    out = {
        "goal": goal.mean().item(),
        "goal_se": math.sqrt(max(goal.mean().item() * (1 - goal.mean().item()), 1e-12) / len(goal)),
        "captured": (status == Status.CAPTURED_BY_DEFENSE).float().mean().item(),
        "out_of_bounds": (status == Status.OUT_OF_BOUNDS).float().mean().item(),
        "out_of_time": (status == Status.OUT_OF_TIME).float().mean().item(),
        "episodes": len(status),
    }
    if decisions is not None:
        out["decisions_per_episode"] = decisions
    return out


def _play_agent(preset: str, policy_name: str, episodes: int, seed: int, device: str):
    env = make_env(preset, num_envs=episodes, seed=seed, device=device)
    if policy_name == "random":
        policy = RandomLegalPolicy(seed, device)
    else:
        policy = HeuristicPolicy(env.feature_set, env.actions.num_teammates)
    td = env.reset()
    done = torch.zeros(episodes, dtype=torch.bool, device=env.device)
    status = torch.zeros(episodes, dtype=torch.long, device=env.device)
    decisions = 0
    while not bool(done.all()):
        out = env.step(policy(td))["next"]
        decisions += int((~done).sum())
        now = out["done"].reshape(-1)
        status = torch.where(now & ~done, out["status"], status)
        done |= now
        td = out
    return _summary(status.cpu(), decisions / episodes)


def _play_scripted(config: HFOConfig, episodes: int, seed: int, device: str, first_role: int = 0):
    played = play_scripted(
        config, tuple(STYLES), None, episodes, seed=seed, device=device, first_role=first_role
    )
    return _summary(played.status.cpu())


def scoring_rates(
    preset: str = "limited", episodes: int = 2000, seed: int = 0, device: str = "cpu"
) -> dict[str, dict[str, float]]:
    """Scoring rates of the reference agents and of the all-scripted teams (see module doc)."""
    config = HFOConfig.preset(preset)
    return {
        "random": _play_agent(preset, "random", episodes, seed, device),
        "heuristic": _play_agent(preset, "heuristic", episodes, seed, device),
        "down_one": _play_scripted(
            down_one_config(config),
            episodes,
            seed,
            device,
            first_role=1,
        )
        if config.num_offense > 1
        else {},
        "scripted_team": _play_scripted(config, episodes, seed, device),
    }
