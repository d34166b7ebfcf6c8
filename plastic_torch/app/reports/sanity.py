"""The sanity report: scoring rates of reference agents, Down One and scripted teams."""

from __future__ import annotations

from plastic_torch.markdown import markdown_table

__all__ = ["sanity_table"]

HEADER = [
    "who plays",
    "goal",
    "± s.e.",
    "captured",
    "out of bounds",
    "out of time",
    "decisions/ep",
]


def sanity_table(rates: dict[str, dict[str, float]], preset: str, episodes: int, seed: int) -> str:
    """Markdown: one row per player set of ``envs.hfo.tools.sanity.scoring_rates``."""
    rows = [
        [
            name,
            f"{r['goal']:.3f}",
            f"{r['goal_se']:.3f}",
            f"{r['captured']:.3f}",
            f"{r['out_of_bounds']:.3f}",
            f"{r['out_of_time']:.3f}",
            f"{r.get('decisions_per_episode', float('nan')):.1f}",
        ]
        for name, r in rates.items()
        if r
    ]
    title = f"Scoring rates, preset `{preset}`, {episodes} episodes each, seed {seed}:"
    return f"{title}\n\n{markdown_table(HEADER, rows)}"
