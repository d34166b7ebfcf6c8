"""How well the teammates' movement tells their type, without PLASTIC: a nearest-neighbour
classifier on ball-relative movement.

At every decision of the ad hoc agent (the heuristic agent by default) it records, per
teammate in offense-index order, its position relative to the ball and to the agent and its
velocity over the decision just ended (m/cycle), beside the ball's position. Episodes of one
seed train a k-nearest-neighbour classifier (``torch.cdist`` on standardised features);
episodes of another seed are classified per decision (the majority of the k neighbours) and per
episode (the type with the largest summed log-frequency over the episode's decisions).

The classifier's accuracy is a lower bound on how identifiable the types are, and it grows with
its training episodes (``--train-episodes``; the test set stays ``--episodes`` per type).

``python -m envs.hfo.tools.identify --preset limited --episodes 500 --train-episodes 2000``
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from envs.hfo.behaviors import STYLES
from envs.hfo.env import make_env
from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy

__all__ = ["Identifiability", "decision_features", "identifiability"]

NEIGHBOURS = 15
SMOOTHING = 0.5  # pseudo-count per type in an episode's log-frequencies


@dataclass(frozen=True)
class Decisions:
    """Per decision: features ``[N, D]``, the true type ``[N]`` and the episode's id ``[N]``."""

    features: torch.Tensor
    types: torch.Tensor
    episode: torch.Tensor


def decision_features(out) -> torch.Tensor:
    """``[B, 2 + 6T]`` from an env step's ``"next"`` tensordict: the ball's x, y, then each
    teammate's position relative to the ball and to the agent, and its velocity over the
    decision just ended."""
    ball = out.get("ball")[:, :2]  # [B, 2]
    B = ball.shape[0]
    agent = out.get("observation_raw")[:, :2]  # agent_x, agent_y lead both feature sets
    now = out.get("teammates").reshape(B, -1, 3)[..., :2]  # [B, T, 2]
    before = out.get(("option", "teammates")).reshape(B, -1, 3)[..., :2]
    cycles = out.get(("option", "cycles")).reshape(B, 1, 1).clamp_min(1).to(now.dtype)
    to_ball = (now - ball[:, None]).reshape(B, -1)
    to_agent = (now - agent[:, None]).reshape(B, -1)
    vel = ((now - before) / cycles).reshape(B, -1)
    return torch.cat((ball, to_ball, to_agent, vel), dim=1)


def record_decisions(
    preset: str,
    teammates: Sequence[str],
    episodes: int,
    seed: int,
    agent: str = "heuristic",
    num_envs: int | None = None,
    device: str = "cpu",
) -> Decisions:
    """The decisions of the first ``episodes`` finished episodes per type (async env, the types
    spread over the batch)."""
    n_types = len(teammates)
    num_envs = num_envs or min(episodes * n_types, 64 * n_types)
    env = make_env(
        preset, num_envs, device=device, seed=seed, teammates=list(teammates), mode="async"
    )
    types = torch.arange(num_envs) % n_types
    env.set_teammate_types(types.to(env.device))
    T = env.actions.num_teammates
    policy = (
        HeuristicPolicy(env.feature_set, T)
        if agent == "heuristic"
        else RandomLegalPolicy(seed, env.device)
    )
    episode_id = torch.arange(num_envs)  # each slot's running episode
    next_id = num_envs
    kept: list[int] = []  # finished episodes kept, by id
    per_type = torch.zeros(n_types, dtype=torch.long)
    feats, labels, ids = [], [], []
    td = env.reset()
    while bool((per_type < episodes).any()):
        out = env.step(policy(td))["next"]
        rows = out.get("decision").reshape(-1).cpu().nonzero().squeeze(1)
        if rows.numel():
            feats.append(decision_features(out).cpu()[rows])
            labels.append(types[rows])
            ids.append(episode_id[rows])
        done = out.get("done").reshape(-1).cpu()
        if bool(done.any()):
            for b in done.nonzero().squeeze(1).tolist():
                if per_type[types[b]] < episodes:
                    per_type[types[b]] += 1
                    kept.append(int(episode_id[b]))
                episode_id[b] = next_id
                next_id += 1
            td = env.reset(out.set("_reset", out.get("done").clone()))
        else:
            td = out
    episode = torch.cat(ids)
    keep = torch.isin(episode, torch.tensor(kept))
    return Decisions(torch.cat(feats)[keep], torch.cat(labels)[keep], episode[keep])


@dataclass
class Identifiability:
    """Accuracy of the nearest-neighbour classifier per decision and per episode."""

    preset: str
    types: list[str]
    per_decision: float
    per_episode: float
    confusion: torch.Tensor  # [T, T] episodes: true type (row) classified as (column)
    decisions: int
    episodes: int
    train_episodes: int  # per type

    def to_markdown(self) -> str:
        lines = [
            f"Per decision {self.per_decision:.3f} ({self.decisions} decisions), per episode "
            f"{self.per_episode:.3f} ({self.episodes} episodes), {self.preset} HFO; trained on "
            f"{self.train_episodes} episodes per type.",
            "",
            "| true \\ classified | " + " | ".join(self.types) + " |",
            "|---" * (len(self.types) + 1) + "|",
        ]
        for i, name in enumerate(self.types):
            row = " | ".join(str(int(v)) for v in self.confusion[i])
            lines.append(f"| {name} | {row} |")
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict:
        return {
            "preset": self.preset,
            "types": self.types,
            "per_decision": self.per_decision,
            "per_episode": self.per_episode,
            "confusion": self.confusion.tolist(),
            "decisions": self.decisions,
            "episodes": self.episodes,
            "train_episodes": self.train_episodes,
        }


def classify(train: Decisions, test: Decisions, n_types: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``[N, n_types]`` neighbour counts of each test decision, and the predicted type ``[N]``."""
    mean, std = train.features.mean(0), train.features.std(0).clamp_min(1e-6)
    x_train = (train.features - mean) / std
    counts = []
    for chunk in ((test.features - mean) / std).split(2048):
        idx = torch.cdist(chunk, x_train).topk(NEIGHBOURS, largest=False).indices  # [n, k]
        votes = torch.nn.functional.one_hot(train.types[idx], n_types).sum(dim=1)
        counts.append(votes)
    votes = torch.cat(counts).double()
    return votes, votes.argmax(dim=1)


def identifiability(
    preset: str,
    episodes: int,
    teammates: Sequence[str] = tuple(STYLES),
    seed: int = 0,
    agent: str = "heuristic",
    device: str = "cpu",
    train_episodes: int | None = None,
) -> Identifiability:
    """Train on ``train_episodes`` (None: ``episodes``) episodes per type of seed ``seed``, test
    on ``episodes`` of ``seed + 1`` (the env on ``device``; the classifier on the CPU)."""
    n = len(teammates)
    train_episodes = episodes if train_episodes is None else train_episodes
    if min(episodes, train_episodes) < 1:
        raise ValueError(
            f"identify: episodes {episodes} and train_episodes {train_episodes} must be >= 1"
        )
    train = record_decisions(preset, teammates, train_episodes, seed, agent, device=device)
    test = record_decisions(preset, teammates, episodes, seed + 1, agent, device=device)
    votes, predicted = classify(train, test, n)
    per_decision = float((predicted == test.types).double().mean())
    log_freq = torch.log((votes + SMOOTHING) / (NEIGHBOURS + n * SMOOTHING))
    ids, inverse = test.episode.unique(return_inverse=True)
    summed = torch.zeros(len(ids), n, dtype=torch.double).index_add_(0, inverse, log_freq)
    truth = torch.zeros(len(ids), dtype=torch.long).index_put_((inverse,), test.types)
    guess = summed.argmax(dim=1)
    confusion = torch.zeros(n, n, dtype=torch.long)
    confusion.index_put_((truth, guess), torch.ones_like(truth), accumulate=True)
    return Identifiability(
        preset,
        list(teammates),
        per_decision,
        float((guess == truth).double().mean()),
        confusion,
        len(test.types),
        len(ids),
        train_episodes,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="limited")
    parser.add_argument("--episodes", type=int, default=300, help="test episodes per type")
    parser.add_argument("--train-episodes", type=int, help="per type (default: --episodes)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agent", choices=("heuristic", "random"), default="heuristic")
    parser.add_argument("--json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    result = identifiability(
        args.preset,
        args.episodes,
        seed=args.seed,
        agent=args.agent,
        train_episodes=args.train_episodes,
    )
    print(result.to_markdown())
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result.to_json(), f, indent=1)


if __name__ == "__main__":
    main()
