"""How an ad hoc agent plays with each teammate type: the options it takes, and who scores.

:func:`play_episodes` plays a policy in an env whose episodes are spread over teammate types,
``episodes`` finished episodes per type, and records per type the goals, the goals the agent
scored itself (it was the last player with the ball in reach, HFORef's holder, when the ball
crossed the line) and the agent's decisions by option, of the episodes that count: by default
a number of consecutive episodes fixed in advance for each environment slot (:data:`COUNTING`).

``plastic playstyles`` reports it for every policy of a library
(:mod:`plastic_torch.app.stages.playstyles`). :func:`compare_countings` plays the reference
agents under both countings on the same episodes, to measure what the first-finished rule does::

    python -m envs.hfo.tools.play_style --preset limited --episodes 1000 --seed 0
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from envs.hfo.behaviors import STYLES
from envs.hfo.env import HFOEnv, make_env
from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy
from envs.hfo.state import Status

__all__ = ["AGENT", "COUNTING", "PlayStyle", "compare_countings", "play_episodes", "slot_quotas"]

#: The ad hoc agent's index among the players (offense player 0).
AGENT = 0

#: ``policy(td [B]) -> td`` with ``"action"`` [B] set (read where ``"decision"`` is true).
Policy = Callable[[TensorDictBase], TensorDictBase]


@dataclass
class PlayStyle:
    """What one policy did with each of ``types``, over ``episodes`` episodes per type."""

    types: list[str]
    options: list[str]
    """The agent's option names, the on-ball ones first (``ActionSet.names``)."""
    num_on_ball: int
    episodes: int
    goals: torch.Tensor  # [T] long
    own_goals: torch.Tensor  # [T] long: goals the agent scored itself
    decisions: torch.Tensor  # [T, A] long: the agent's decisions by option

    @property
    def on_ball(self) -> torch.Tensor:
        """``[T, A_on]`` each type's on-ball options as shares of its on-ball decisions."""
        part = self.decisions[:, : self.num_on_ball].double()
        return part / part.sum(dim=1, keepdim=True).clamp(min=1)

    @property
    def off_ball(self) -> torch.Tensor:
        """``[T, A_off]`` each type's off-ball moves as shares of its off-ball decisions."""
        part = self.decisions[:, self.num_on_ball :].double()
        return part / part.sum(dim=1, keepdim=True).clamp(min=1)

    @property
    def own_share(self) -> torch.Tensor:
        """``[T]`` the share of the goals that the agent scored itself (0 without goals)."""
        return self.own_goals.double() / self.goals.double().clamp(min=1)

    def to_json(self) -> dict:
        return {
            "types": self.types,
            "options": self.options,
            "num_on_ball": self.num_on_ball,
            "episodes": self.episodes,
            "goals": self.goals.tolist(),
            "own_goals": self.own_goals.tolist(),
            "decisions": self.decisions.tolist(),
        }

    @classmethod
    def from_json(cls, data: dict) -> PlayStyle:
        tensors = {k: torch.tensor(data[k]) for k in ("goals", "own_goals", "decisions")}
        return cls(
            list(data["types"]),
            list(data["options"]),
            int(data["num_on_ball"]),
            int(data["episodes"]),
            **tensors,
        )


#: How :func:`play_episodes` picks the episodes it counts: ``per_slot`` fixes in advance how
#: many consecutive episodes each environment slot contributes (unbiased); ``first_finished``
#: counts each type's first episodes to end, in batch order, which leaves the last, longest
#: episodes of every slot out and so favours short ones (``play_policy``'s rule, which its
#: recorded tables used).
COUNTING = ("per_slot", "first_finished")


def slot_quotas(kinds: torch.Tensor, n_types: int, episodes: int) -> torch.Tensor:
    """``[B]`` long: how many consecutive episodes each slot (of type ``kinds[b]``) plays so
    that every type plays exactly ``episodes``: ``episodes // n`` each for a type's ``n`` slots,
    one more for its first ``episodes % n`` slots in batch order."""
    quota = torch.zeros(kinds.shape[0], dtype=torch.long)
    for t in range(n_types):
        slots = (kinds == t).nonzero().squeeze(1)
        n = slots.numel()
        quota[slots] = episodes // n
        quota[slots[: episodes % n]] += 1
    return quota


def play_episodes(
    env: HFOEnv, policy: Policy, types: list[str], episodes: int, counting: str = "per_slot"
) -> PlayStyle:
    """``episodes`` episodes of ``policy`` with each type (``types`` names the env's teammate
    list, which ``env.teammate_types`` indexes), from a fresh reset of ``env``; ``counting``
    (of :data:`COUNTING`) picks which episodes count. ``decisions`` are the options the policy
    asked for (the env's default ``illegal_action = "raise"`` plays those or fails)."""
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: must be >= 1")
    if counting not in COUNTING:
        raise ValueError(f"counting = {counting!r}: one of {COUNTING}")
    if env.config.referee != "hfo":
        # the early trainer's rules keep no holder once nobody is alone with the ball
        raise ValueError(
            f"referee = {env.config.referee!r}: who scored is read from HFORef's holder, so "
            "play_episodes needs the 'hfo' referee"
        )
    kinds = env.teammate_types.cpu()  # [B]
    n_types = len(types)
    if int(kinds.max()) >= n_types:
        raise ValueError(
            f"types names {n_types} teammate types, but the env draws from {int(kinds.max()) + 1}"
        )
    missing = [types[t] for t in range(n_types) if not bool((kinds == t).any())]
    if missing:
        raise ValueError(f"no episode of the env plays with {missing}")
    n_options = env.actions.num_actions
    quota = slot_quotas(kinds, n_types, episodes)  # [B] (per_slot)
    slot_played = torch.zeros(kinds.shape[0], dtype=torch.long)  # [B]
    played = torch.zeros(n_types, dtype=torch.long)
    goals = torch.zeros(n_types, dtype=torch.long)
    own_goals = torch.zeros(n_types, dtype=torch.long)
    decisions = torch.zeros(n_types, n_options, dtype=torch.long)
    pending = torch.zeros(kinds.shape[0], n_options, dtype=torch.long)  # [B, A] this episode's
    td = env.reset()
    while bool((played < episodes).any()):
        td = policy(td)
        deciding = td.get("decision").reshape(-1).cpu().nonzero().squeeze(1)
        pending[deciding, td.get("action").reshape(-1).cpu()[deciding]] += 1
        out = env.step(td)["next"]
        done = out.get("done").reshape(-1).cpu()
        if bool(done.any()):
            goal = out.get("status").reshape(-1).cpu() == Status.GOAL
            own = goal & (env.sim.state.holder.cpu() == AGENT)
            if counting == "per_slot":
                counts = done & (slot_played < quota)  # [B]
            else:
                counts = torch.zeros_like(done)
                for t in range(n_types):
                    room = max(int(episodes - played[t]), 0)
                    counts[(done & (kinds == t)).nonzero().squeeze(1)[:room]] = True
            slot_played += done.long()
            ended = counts.nonzero().squeeze(1)  # [K] the episodes that count
            played += torch.bincount(kinds[ended], minlength=n_types)
            goals.index_add_(0, kinds[ended], goal[ended].long())
            own_goals.index_add_(0, kinds[ended], own[ended].long())
            decisions.index_add_(0, kinds[ended], pending[ended])
            pending[done] = 0
            td = env.reset(out.set("_reset", out.get("done").clone()))
        else:
            td = out
    return PlayStyle(
        list(types),
        env.actions.names,
        env.actions.num_on_ball,
        episodes,
        goals,
        own_goals,
        decisions,
    )


#: Episodes of one type stepped together by :func:`compare_countings`.
COMPARE_SLOTS = 125


def compare_countings(preset: str, episodes: int, seed: int = 0) -> dict[str, dict[str, list]]:
    """The random and heuristic reference agents with each built-in type, ``episodes`` per type,
    counted both ways on the same episodes (the same env seed; the random agent's stream
    restarted): ``{agent: {counting: [goal rate per type]}}``."""
    types = list(STYLES)
    kinds = torch.arange(len(types)).repeat_interleave(min(episodes, COMPARE_SLOTS))
    rates: dict[str, dict[str, list]] = {}
    for agent in ("random", "heuristic"):
        rates[agent] = {}
        for counting in COUNTING:
            env = make_env(
                preset,
                kinds.numel(),
                seed=seed,
                teammates=types,
                teammate_types=kinds,
                mode="async",
            )
            if agent == "random":
                policy = RandomLegalPolicy(seed)
            else:
                policy = HeuristicPolicy(env.feature_set, env.actions.num_teammates)
            goals = play_episodes(env, policy, types, episodes, counting=counting).goals
            rates[agent][counting] = (goals.double() / episodes).tolist()
    return rates


def main(argv: list[str] | None = None) -> None:
    import argparse
    import json

    parser = argparse.ArgumentParser(description="play_episodes' two countings side by side")
    parser.add_argument("--preset", default="limited")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rates = compare_countings(args.preset, args.episodes, args.seed)
    for agent, by in rates.items():
        gap = [a - b for a, b in zip(by["per_slot"], by["first_finished"])]
        print(
            f"{agent}: per_slot {sum(by['per_slot']) / len(gap):.4f}, first_finished "
            f"{sum(by['first_finished']) / len(gap):.4f}, per-type gaps "
            + " ".join(f"{g:+.3f}" for g in gap)
        )
    print(
        json.dumps(
            {"preset": args.preset, "episodes": args.episodes, "seed": args.seed, "rates": rates}
        )
    )


if __name__ == "__main__":
    main()
