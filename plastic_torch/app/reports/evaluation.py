"""Writing an evaluation: results.json / results.csv, table.md beside the paper, a figure."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import torch

from plastic_torch.evaluate import EvalResult, two_proportion_test
from plastic_torch.files import atomic_save_figure, atomic_write_text
from plastic_torch.markdown import markdown_table

__all__ = ["PAPER", "log_evaluation", "top_pick_accuracy", "write_report"]

TOP_PICK_EPISODES = (1, 5, 25)  # after which episodes PLASTIC's top pick is reported

#: The paper's numbers (Barrett & Stone 2015, §6), to set beside ours.
PAPER = {
    "limited": {
        "bandit_at_100": 0.377,
        "down_one": 0.190,
        "fig3_y_axis": "0.34-0.44",
        "claim": "PLASTIC beats Combined, Bandit, Random and Down One at p < 0.01 at every "
        "episode and converges to Correct",
    },
    "full": {
        "bandit_at_100": 0.341,
        "down_one": 0.290,
        "claim": "PLASTIC beats Combined after episode 3 (p < 0.05) and Bandit, Random, "
        "Down One at p < 0.01 at every episode",
    },
}


def write_report(
    results: list[EvalResult], out: str | Path, preset: str | None, meta: dict
) -> Path:
    """All outputs of an evaluation into ``out``; returns the folder. ``preset`` names the
    paper's numbers and figure to set beside ours (None: none, e.g. held-out evaluations)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    by_name = {r.method: r for r in results}
    episodes = results[0].scored.shape[1]
    rows = []
    for r in results:
        for e in range(episodes):
            rows.append(
                {
                    "method": r.method,
                    "episode": e + 1,
                    "fraction": float(r.fraction[e]),
                    "stderr": float(r.stderr[e]),
                    "trials": r.scored.shape[0],
                }
            )
    csv_text = io.StringIO(newline="")
    writer = csv.DictWriter(csv_text, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    tests = {}
    if "plastic" in by_name:
        p = by_name["plastic"]
        for r in results:
            if r.method == "plastic":
                continue
            tests[r.method] = [
                two_proportion_test(
                    int(p.scored[:, e].sum()),
                    p.scored.shape[0],
                    int(r.scored[:, e].sum()),
                    r.scored.shape[0],
                )[1]
                for e in range(episodes)
            ]
    entries = meta.get("types")  # the library's entries; the trials' types when they differ
    # held-out evaluations (sampled teams, or each trial's own entry left out): no top pick
    own_types = "true_types" not in meta and "held_out" not in meta
    # every method that keeps beliefs over the entries (plastic, bayes, registered variants)
    top_picks = {r.method: p for r in results if own_types and (p := top_pick_accuracy(r))}
    top_pick = top_picks.get("plastic", {})
    summary = {
        "meta": meta,
        "paper": PAPER.get(preset),
        "p_values_plastic_vs": tests,
        "plastic_top_pick": {str(e): v for e, v in top_pick.items()},
        "top_pick": {m: {str(e): v for e, v in picks.items()} for m, picks in top_picks.items()},
        "fraction": {r.method: r.fraction.tolist() for r in results},
        "stderr": {r.method: r.stderr.tolist() for r in results},
    }
    # every file whole or not at all (earlier results stay until replaced)
    atomic_write_text(out / "results.csv", csv_text.getvalue())
    atomic_write_text(out / "results.json", json.dumps(summary, indent=1))
    atomic_write_text(out / "table.md", _table(results, tests, preset, meta, top_picks))
    _figure(results, out / "fraction_scored.png", preset, meta)
    if "plastic" in by_name and by_name["plastic"].beliefs is not None:
        _beliefs(by_name["plastic"], out / "beliefs.png", entries, meta.get("true_types", entries))
    return out


def top_pick_accuracy(
    result: EvalResult, episodes: tuple[int, ...] = TOP_PICK_EPISODES
) -> dict[int, float]:
    """The fraction of trials whose most believed library entry is the true type at the end of
    each of ``episodes`` (those the trials reach); ties count for the first entry. Only
    meaningful when the trials' types are the library's entries (not for held-out types)."""
    if result.beliefs is None:
        return {}
    top = result.beliefs.argmax(dim=-1)  # [N, episodes]
    hits = top == result.true_types[:, None]
    return {e: float(hits[:, e - 1].float().mean()) for e in episodes if e <= hits.shape[1]}


def log_evaluation(folder: str | Path, results: list[EvalResult]) -> None:
    """Tensorboard curves in ``folder``: ``eval/<method>`` (the fraction of trials that scored)
    and, for PLASTIC, ``plastic/belief_true`` (its mean belief in the true type), by episode."""
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(folder))
    for r in results:
        for e, value in enumerate(r.fraction.tolist()):
            writer.add_scalar(f"eval/{r.method}", value, e + 1)
        if r.method == "plastic" and r.beliefs is not None:
            true = r.beliefs[torch.arange(len(r.true_types)), :, r.true_types]  # [N, episodes]
            for e, value in enumerate(true.mean(dim=0).tolist()):
                writer.add_scalar("plastic/belief_true", value, e + 1)
    writer.close()


def _title(preset: str | None, meta: dict) -> str:
    if preset is None:
        return f"held out ({meta.get('held_out', 'other types')})"
    return f"preset `{preset}`"


def _table(results, tests, preset, meta, top_picks) -> str:
    episodes = results[0].scored.shape[1]
    marks = [e for e in (1, 2, 5, 10, 25, 100) if e <= episodes]
    head = ["method", *(f"episode {e}" for e in marks), "mean", "PLASTIC better at p<0.01"]
    lines = [
        f"# Evaluation: {_title(preset, meta)}",
        "",
        f"{meta.get('trials')} trials x {episodes} episodes, seed {meta.get('seed')}; "
        "fraction of trials that scored (± standard error).",
        "",
    ]
    rows = []
    for r in results:
        cells = [f"{r.fraction[e - 1]:.3f} ± {r.stderr[e - 1]:.3f}" for e in marks]
        better = ""
        if r.method in tests:
            plastic = results_by(results, "plastic").fraction
            wins = sum(
                1
                for e, pv in enumerate(tests[r.method])
                if pv < 0.01 and plastic[e] > r.fraction[e]
            )
            better = f"{wins} of {episodes} episodes"
        rows.append([r.method, *cells, f"{r.fraction.mean():.3f}", better])
    lines.append(markdown_table(head, rows).rstrip("\n"))
    for method, top_pick in top_picks.items():
        picks = ", ".join(f"{v:.3f} after episode {e}" for e, v in top_pick.items())
        who = "PLASTIC" if method == "plastic" else f"`{method}`"
        lines += ["", f"{who}'s top pick is the true type in a fraction of trials: {picks}."]
    paper = PAPER.get(preset)
    if paper:
        lines += ["", "The paper (its simulator and RoboCup teams, not ours):", ""]
        lines += [f"- {k}: {v}" for k, v in paper.items()]
    return "\n".join(lines) + "\n"


def results_by(results, name):
    return next(r for r in results if r.method == name)


def _figure(results, path: Path, preset: str | None, meta: dict) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.add_subplot()
    styles = ("-", "--", "-.", ":")
    markers = ("o", "s", "^", "D", "v", "P", "X")
    for k, r in enumerate(results):
        x = range(1, r.scored.shape[1] + 1)
        ax.errorbar(  # each method its own line style and marker: none hides another
            list(x),
            r.fraction.tolist(),
            yerr=r.stderr.tolist(),
            label=r.method,
            capsize=2,
            marker=markers[k % len(markers)],
            markersize=4,
            linestyle=styles[k % len(styles)],
        )
    ax.set_xlabel("Episode")
    ax.set_ylabel("Fraction scored")
    ax.xaxis.get_major_locator().set_params(integer=True)
    if preset is None:
        ax.set_title(f"{_title(preset, meta)}, {meta.get('experiment', '')}")
    else:
        ax.set_title(f"{preset} HFO (as the paper's Figure {'3' if preset == 'limited' else '4'})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_save_figure(fig, path)


def _beliefs(
    result: EvalResult,
    path: Path,
    names: list[str] | None,
    true_names: list[str] | None,
    trials: int = 4,
) -> None:
    """PLASTIC's belief in each library entry after each episode, for the first trials (the
    true type's line thicker when it is a library entry; held-out types have none)."""
    from matplotlib.figure import Figure

    trials = min(trials, result.beliefs.shape[0])
    entries = result.beliefs.shape[2]
    names = list(names) if names else [f"entry {e}" for e in range(entries)]
    rows = (trials + 1) // 2
    fig = Figure(figsize=(9, 2.6 * rows + 0.6), dpi=100)
    lines = []
    for i in range(trials):
        ax = fig.add_subplot(rows, 2, i + 1)
        b = result.beliefs[i]  # [episodes, E]
        true = int(result.true_types[i])
        own = true if true_names is names else None  # the true type's entry, if it has one
        x = range(1, b.shape[0] + 1)
        lines = [
            ax.plot(list(x), b[:, e].tolist(), lw=2.5 if e == own else 1)[0] for e in range(entries)
        ]
        label = true_names[true] if true_names and true < len(true_names) else f"{true}"
        ax.set_title(f"trial {i}: true type {label}", fontsize=9)
        ax.set_ylim(0, 1)
        ax.set_xlabel("episode")
        ax.set_ylabel("belief")
        ax.xaxis.get_major_locator().set_params(integer=True)
    fig.legend(lines, names, loc="lower center", ncol=min(entries, 7), fontsize=8)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    atomic_save_figure(fig, path)
