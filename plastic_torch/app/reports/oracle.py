"""Held-out evaluations against an oracle: the best fixed library policy for each held-out team.

With a type the library was not trained with, no selector can do better than always playing
the library policy that works best with that type (short of learning a new one). Given each
fixed library policy's rate with each held-out team (a cross-play matrix ``[P, K]``) and which
policies a trial may use, the oracle of team k is the best allowed policy's rate; a method's
*regret* is the oracle's rate, averaged over its trials' teams, minus the rate it scored.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from plastic_torch.crossplay import CrossPlayResult
from plastic_torch.evaluate import EvalResult
from plastic_torch.files import atomic_write_text
from plastic_torch.markdown import markdown_table

__all__ = ["oracle_regret", "write_oracle_report"]


def oracle_regret(
    fixed: CrossPlayResult, results: list[EvalResult], allowed: torch.Tensor | None = None
) -> dict:
    """The oracle per held-out team and each method's regret to it.

    Args:
        fixed: each fixed library policy (rows, P) with each held-out team (columns, K).
        results: the methods' evaluations; ``true_types`` index ``fixed``'s columns.
        allowed: ``[K, P]`` bool, the policies open to a trial with team k (default: all;
            leaving one type out: all but its own).

    Returns:
        A JSON-ready dict: ``oracle`` (per team: the best allowed policy and its rate, the
        mean allowed policy's rate), and per method ``rate`` (over all episodes), ``oracle``
        (the oracle's rate over the method's trials), ``regret``, its standard error (of the
        method's trial means), and ``regret_by_episode``.
    """
    rates = fixed.fraction  # [P, K]
    p, k = rates.shape
    allowed = torch.ones(k, p, dtype=torch.bool) if allowed is None else allowed
    if allowed.shape != (k, p) or not allowed.any(dim=1).all():
        raise ValueError(f"allowed must be [K={k}, P={p}] with a policy open to every team")
    masked = rates.T.masked_fill(~allowed, -math.inf)  # [K, P]
    best_rate, best = masked.max(dim=1)  # [K]
    mean_rate = (rates.T * allowed).sum(dim=1) / allowed.sum(dim=1)  # [K]
    teams = [
        {
            "team": fixed.columns[j],
            "best_policy": fixed.rows[int(best[j])],
            "oracle": float(best_rate[j]),
            "mean_policy": float(mean_rate[j]),
        }
        for j in range(k)
    ]
    methods = {}
    for r in results:
        scored = r.scored.float()  # [N, E]
        oracle = best_rate[r.true_types]  # [N]
        trial_means = scored.mean(dim=1)  # [N]
        n = scored.shape[0]
        se = float(trial_means.std(unbiased=True) / math.sqrt(n)) if n > 1 else math.nan
        methods[r.method] = {
            "rate": float(trial_means.mean()),
            "oracle": float(oracle.mean()),
            "mean_policy": float(mean_rate[r.true_types].mean()),
            "regret": float(oracle.mean() - trial_means.mean()),
            "regret_stderr": se,
            "regret_by_episode": (oracle.mean() - scored.mean(dim=0)).tolist(),
        }
    return {"teams": teams, "methods": methods}


def _table(fixed: CrossPlayResult, summary: dict, title: str) -> str:
    rates, se = fixed.fraction, fixed.stderr
    best = {t["team"]: t["best_policy"] for t in summary["teams"]}
    header = ["policy", *fixed.columns]
    rows = []
    for i, policy in enumerate(fixed.rows):
        cells = []
        for j, team in enumerate(fixed.columns):
            cell = f"{rates[i, j]:.3f} ± {se[i, j]:.3f}"
            cells.append(f"**{cell}**" if best[team] == policy else cell)
        rows.append([policy, *cells])
    rows.append(["oracle (best allowed)", *(f"{t['oracle']:.3f}" for t in summary["teams"])])
    rows.append(["mean allowed policy", *(f"{t['mean_policy']:.3f}" for t in summary["teams"])])
    regret_rows = []
    for method, m in summary["methods"].items():
        by_episode = m["regret_by_episode"]
        regret_rows.append(
            [
                method,
                f"{m['rate']:.3f}",
                f"{m['oracle']:.3f}",
                f"{m['regret']:+.3f} ± {m['regret_stderr']:.3f}",
                f"{by_episode[0]:+.3f}",
                f"{by_episode[-1]:+.3f}",
                f"{m['oracle'] - m['mean_policy']:+.3f}",
            ]
        )
    episodes = fixed.episodes.min().item()
    return (
        f"# {title}: regret to the best fixed library policy\n\n"
        f"Each fixed library policy with each held-out team ({episodes} episodes per cell; bold:"
        " the team's best allowed policy, its oracle):\n\n"
        + markdown_table(header, rows)
        + "\n\nEach method against the oracle of its trials' teams (rate over all episodes; "
        "regret = oracle - rate, ± the standard error of the method's trial means; the last "
        "column is a uniformly random allowed policy's regret):\n\n"
        + markdown_table(
            [
                "method",
                "rate",
                "oracle",
                "regret",
                "regret, episode 1",
                "regret, last episode",
                "random policy's regret",
            ],
            regret_rows,
        )
        + "\n"
    )


def write_oracle_report(
    fixed: CrossPlayResult,
    results: list[EvalResult],
    out: str | Path,
    title: str,
    allowed: torch.Tensor | None = None,
) -> dict:
    """``oracle.json`` and ``oracle.md`` into ``out`` (each whole or not at all); returns the
    summary of :func:`oracle_regret` with the fixed policies' matrix."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = oracle_regret(fixed, results, allowed)
    summary["fixed_policies"] = fixed.to_dict()
    atomic_write_text(out / "oracle.json", json.dumps(summary, indent=1))
    atomic_write_text(out / "oracle.md", _table(fixed, summary, title))
    return summary
