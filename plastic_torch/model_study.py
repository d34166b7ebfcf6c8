"""How a teammate model's capacity (stored transitions) trades speed for accuracy.

For every capacity, each type's model is fitted on that type's training episodes (a seeded
uniform subset of ``capacity`` transitions), then tested on held-out episodes of every type:

* ``query_ms``: one nearest-neighbour likelihood query of ``queries`` states against one model;
* ``position_error_m``: mean distance between a teammate's predicted and actual position after
  a decision, own type's model on its own held-out decisions;
* ``top1``: fraction of held-out decisions whose own type's model gives the highest likelihood;
* ``episode_top1``: fraction of held-out episodes whose own type's model has the highest summed
  log-likelihood over the episode;
* ``belief_true``: PLASTIC's belief (Algorithm 1, eta, uniform prior) in the true type after
  one held-out episode, averaged over episodes (chance: 1 / types);
* ``belief_top1``: fraction of held-out episodes after which that belief is highest in the true
  type (PLASTIC's top pick after one episode).
"""

from __future__ import annotations

import time
from dataclasses import replace

import torch
from tensordict import TensorDict

from plastic_torch.contract import TaskSpec
from plastic_torch.selectors import belief_update
from plastic_torch.teammate_model import TeammateModelConfig
from plastic_torch.train import fit_teammate_model

__all__ = ["capacity_study", "split_episodes"]

#: held-out decisions queried at once (the k-nearest search holds [block, chunk_size] distances)
QUERY_BLOCK = 2048


def split_episodes(data: TensorDict, test_episodes: int) -> tuple[TensorDict, TensorDict]:
    """(train, test): the test part holds the last ``test_episodes`` episode ids."""
    cut = int(data["episode"].max()) + 1 - test_episodes
    if cut <= 0:
        raise ValueError(f"only {cut + test_episodes} episodes; cannot hold out {test_episodes}")
    test = data["episode"] >= cut
    return data[~test], data[test]


def _blocked(query, *rows: torch.Tensor) -> torch.Tensor:
    """``query(*rows)`` over blocks of :data:`QUERY_BLOCK` rows, concatenated: the same result,
    with the search's memory bounded by the block rather than by all held-out decisions."""
    parts = zip(*(r.split(QUERY_BLOCK) for r in rows), strict=True)
    return torch.cat([query(*block) for block in parts])


def _per_episode_beliefs(log_p: torch.Tensor, episode: torch.Tensor, eta: float) -> torch.Tensor:
    """``log_p`` [E, n] decisions in time order, ``episode`` [n] -> beliefs [G, E] after each of
    the G episodes (Algorithm 1 from a uniform prior, one update per decision)."""
    ids, inverse = episode.unique(return_inverse=True)
    order = torch.sort(inverse, stable=True).indices  # rows grouped by episode, time kept
    inverse = inverse[order]
    p = log_p[:, order].exp().T  # [n, E]
    first = torch.searchsorted(inverse, torch.arange(len(ids)))  # [G] first row of each
    step = torch.arange(len(inverse)) - first[inverse]  # [n] decision index within episode
    belief = torch.full((len(ids), log_p.shape[0]), 1.0 / log_p.shape[0])
    for t in range(int(step.max()) + 1):
        rows = (step == t).nonzero().squeeze(1)
        g = inverse[rows]
        belief[g] = belief_update(belief[g], p[rows], eta)
    return belief


@torch.no_grad()
def capacity_study(
    datasets: dict[str, TensorDict],
    capacities: list[int],
    config: TeammateModelConfig,
    spec: TaskSpec,
    test_episodes: int = 500,
    queries: int = 1000,
    eta: float = 0.1,
) -> list[dict]:
    """One record per capacity (see the module's docstring); ``datasets`` maps type -> its
    collected transitions (with ``episode`` ids)."""
    names = list(datasets)
    splits = {name: split_episodes(d, test_episodes) for name, d in datasets.items()}
    records = []
    for capacity in capacities:
        cfg = replace(config, capacity=capacity)
        started = time.perf_counter()
        models = [fit_teammate_model(splits[n][0], cfg, spec) for n in names]
        fit_s = time.perf_counter() - started
        top1 = episode_top1 = belief_true = belief_top1 = error = 0.0
        for j, name in enumerate(names):
            test = splits[name][1]
            x, x_next = test["teammates"].float(), test["next_teammates"].float()
            s = spec.matching_state(test, cfg.query)
            log_p = torch.stack([_blocked(m.log_likelihood, s, x, x_next) for m in models])
            top1 += float((log_p.argmax(dim=0) == j).float().mean())
            episode, inverse = test["episode"].unique(return_inverse=True)
            summed = torch.zeros(len(names), len(episode)).index_add_(1, inverse, log_p)
            episode_top1 += float((summed.argmax(dim=0) == j).float().mean())
            belief = _per_episode_beliefs(log_p, test["episode"], eta)  # [G, E]
            belief_true += float(belief[:, j].mean())
            belief_top1 += float((belief.argmax(dim=1) == j).float().mean())
            xy = list(spec.position_components)
            moved = _blocked(models[j].predict, s, x).reshape(len(s), -1, spec.components)[..., xy]
            actual = x_next.reshape(len(s), -1, spec.components)[..., xy]
            error += float((moved - actual).norm(dim=-1).mean())
        probe = splits[names[0]][1][:queries]
        x = probe["teammates"].float()
        s = spec.matching_state(probe, cfg.query)
        times = []
        for _ in range(5):
            t = time.perf_counter()
            models[0].likelihood(s, x, probe["next_teammates"].float())
            times.append(time.perf_counter() - t)
        e = len(names)
        records.append(
            {
                "capacity": capacity,
                "stored": len(models[0]),
                "fit_s": round(fit_s, 2),
                "query_ms": round(1000 * sorted(times)[2], 1),
                "queries": len(s),
                "position_error_m": round(error / e, 3),
                "top1": round(top1 / e, 3),
                "episode_top1": round(episode_top1 / e, 3),
                "belief_true": round(belief_true / e, 3),
                "belief_top1": round(belief_top1 / e, 3),
                "chance": round(1 / e, 3),
            }
        )
        print(records[-1], flush=True)
    return records
