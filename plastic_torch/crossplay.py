"""The cross-play matrix: each policy (row) playing with each teammate type (column).

A cell is the fraction of ``episodes`` episodes that scored when the ad hoc agent acts with the
row's policy and its teammates are of the column's type. The rows are the library's per-type
policies (row i trained with type i), optionally the combined policy, and any reference agents
(random legal actions, a heuristic); the columns are the environment's teammate types. Every cell
runs in one batch of environments: ``slots`` environment slots per cell, each playing
``ceil(episodes / slots)`` consecutive episodes with a fixed policy and type.

What it tells: PLASTIC can only gain over the combined policy if the diagonal dominates its
column -- if knowing the type and using its policy beats the other policies with that type.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

from plastic_torch.contract import TaskSpec
from plastic_torch.evaluate import run_trials
from plastic_torch.files import atomic_save_figure, atomic_write_text
from plastic_torch.markdown import markdown_table
from plastic_torch.selectors import FixedSelector

__all__ = ["CrossPlayResult", "cross_play", "write_cross_play"]

#: ``actor(td [H]) -> actions [H]`` for the deciding episodes.
Actor = Callable[[TensorDictBase], torch.Tensor]


@dataclass
class CrossPlayResult:
    """Goals and episodes per (policy, teammate type) cell."""

    rows: list[str]  # the policies
    columns: list[str]  # the teammate types
    goals: torch.Tensor  # [R, C] episodes that scored
    episodes: torch.Tensor  # [R, C] episodes played

    @classmethod
    def stack(cls, parts: list[CrossPlayResult]) -> CrossPlayResult:
        """One matrix from chunks of its rows (in order), all with the same columns."""
        return cls(
            [row for p in parts for row in p.rows],
            parts[0].columns,
            torch.cat([p.goals for p in parts]),
            torch.cat([p.episodes for p in parts]),
        )

    @property
    def fraction(self) -> torch.Tensor:  # [R, C]
        return self.goals.double() / self.episodes.double()

    @property
    def stderr(self) -> torch.Tensor:  # [R, C]
        p = self.fraction
        return (p * (1 - p) / self.episodes.double()).sqrt()

    def diagonal_wins(self) -> dict[str, bool]:
        """Per column that has a row of the same name: is that row the column's best policy
        among the per-type policies (the rows named like a column)?"""
        typed = [r for r in self.rows if r in self.columns]
        wins = {}
        for j, column in enumerate(self.columns):
            if column not in typed:
                continue
            scores = {r: float(self.fraction[self.rows.index(r), j]) for r in typed}
            wins[column] = max(scores, key=scores.get) == column
        return wins

    def beats(self, row: str, other: str) -> dict[str, bool]:
        """Per column: does policy ``row`` (the column's own policy when ``row`` is "own")
        score more often than ``other`` by more than two standard errors of the difference?"""
        out = {}
        j_other = self.rows.index(other)
        for j, column in enumerate(self.columns):
            name = column if row == "own" else row
            if name not in self.rows:
                continue
            i = self.rows.index(name)
            gap = self.fraction[i, j] - self.fraction[j_other, j]
            se = math.sqrt(float(self.stderr[i, j] ** 2 + self.stderr[j_other, j] ** 2))
            out[column] = bool(gap > 2 * se)
        return out

    def values(self, names: list[str]) -> torch.Tensor:
        """``[E, E]`` float fractions of the per-type block in ``names``' order (row: the policy
        of ``names[i]``, column: teammates of type ``names[j]``): what ``uses_cross_play``
        selectors are given. KeyError naming the names the matrix lacks."""
        missing = [n for n in names if n not in self.rows or n not in self.columns]
        if missing:
            raise KeyError(f"the cross-play matrix has no row or column for {missing}")
        rows = [self.rows.index(n) for n in names]
        columns = [self.columns.index(n) for n in names]
        return self.fraction[rows][:, columns].float()

    @classmethod
    def from_dict(cls, data: dict) -> CrossPlayResult:
        """The inverse of :meth:`to_dict` (the derived fields are recomputed)."""
        return cls(
            list(data["rows"]),
            list(data["columns"]),
            torch.tensor(data["goals"], dtype=torch.long),
            torch.tensor(data["episodes"], dtype=torch.long),
        )

    def decomposition(self) -> dict | None:
        """The per-type block (policy i trained with type i, with type j) as a two-way additive
        model plus interaction: ``M[i, j] = mean + quality[i] + strength[j] + e[i, j]``, the
        policy's quality and the teammates' strength as row and column means less the mean.
        ``type_specific``, the mean of the diagonal's interaction, is what knowing the type adds
        beyond good policies and strong teammates: Correct (the diagonal's mean) is ``mean +
        type_specific``. None without a per-type row for every column."""
        if not all(c in self.rows for c in self.columns):
            return None
        block = self.fraction[[self.rows.index(c) for c in self.columns]]  # [T, T]
        mean = block.mean()
        quality = block.mean(dim=1) - mean  # [T] by policy
        strength = block.mean(dim=0) - mean  # [T] by teammate type
        interaction = block - mean - quality[:, None] - strength[None, :]
        return {
            "mean": float(mean),
            "policy_quality": dict(zip(self.columns, quality.tolist())),
            "teammate_strength": dict(zip(self.columns, strength.tolist())),
            "type_specific": float(interaction.diagonal().mean()),
            "correct": float(block.diagonal().mean()),
            "best_single": float(block.mean(dim=1).max()),
        }

    def to_dict(self) -> dict:
        return {
            "rows": self.rows,
            "columns": self.columns,
            "goals": self.goals.tolist(),
            "episodes": self.episodes.tolist(),
            "fraction": self.fraction.tolist(),
            "stderr": self.stderr.tolist(),
            "diagonal_best_in_column": self.diagonal_wins(),
            "decomposition": self.decomposition(),
        }


def cross_play(
    make_env: Callable[[int, int, torch.Tensor], EnvBase],
    actors: dict[str, Actor],
    columns: list[str],
    episodes: int = 1000,
    slots: int = 125,
    seed: int = 0,
    *,
    spec: TaskSpec,
    progress: Callable[[int], None] | None = None,
) -> CrossPlayResult:
    """Every actor with every teammate type, ``episodes`` episodes per cell, all cells in one
    batch: ``slots`` slots per cell (or the largest divisor of ``episodes`` below it, so that the
    count is exact, unless that is under a quarter of ``slots``: then rounded up).

    Args:
        make_env: ``(seed, num_envs, types [N]) -> env`` whose teammate list is ``columns``.
        actors: row name -> actor.
        columns: the environment's teammate types, in its order.
        spec: the task's facts (its goal status).
        progress: called with the number of episodes that just ended.
    """
    if episodes < 1 or slots < 1:
        raise ValueError(f"episodes = {episodes}, slots = {slots}: both must be >= 1")
    slots = min(slots, episodes)
    divisor = max(d for d in range(1, slots + 1) if episodes % d == 0)
    if divisor * 4 >= slots:  # exactly ``episodes`` per cell unless that needs far fewer slots
        slots = divisor
    per_slot = math.ceil(episodes / slots)
    rows, act_by_row = list(actors), list(actors.values())
    r, c = len(rows), len(columns)
    row_of = torch.arange(r).repeat_interleave(c * slots)  # [N] slot -> row
    column_of = torch.arange(c).repeat_interleave(slots).repeat(r)  # [N] slot -> column

    def act(choice: torch.Tensor, td: TensorDictBase) -> torch.Tensor:  # choice on the CPU
        action = torch.zeros(choice.shape[0], dtype=torch.long, device=td.device)
        for i in choice.unique().tolist():
            at = (choice == i).nonzero().squeeze(1).to(td.device)
            action[at] = act_by_row[i](td[at])
        return action

    selector = FixedSelector(row_of, per_slot, num_entries=r)
    result = run_trials(
        make_env,
        None,
        selector,
        column_of,
        per_slot,
        seed=seed,
        act=act,
        spec=spec,
        progress=progress,
    )
    scored = result.scored.reshape(r, c, slots * per_slot)  # [R, C, episodes per cell]
    played = torch.full((r, c), slots * per_slot)
    return CrossPlayResult(rows, columns, scored.sum(dim=2), played)


def write_cross_play(result: CrossPlayResult, out: str | Path, meta: dict) -> dict[str, Path]:
    """``crossplay.json``, ``crossplay.md`` (the table with standard errors) and
    ``crossplay.png`` (the heatmap) into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out / "crossplay.json",
        "table": out / "crossplay.md",
        "heatmap": out / "crossplay.png",
    }
    atomic_write_text(paths["json"], json.dumps({"meta": meta, **result.to_dict()}, indent=1))
    atomic_write_text(paths["table"], _table(result, meta))
    _heatmap(result, paths["heatmap"])
    return paths


def _table(result: CrossPlayResult, meta: dict) -> str:
    f, se = result.fraction, result.stderr
    lines = [
        "# Cross-play: policy (row) with teammate type (column)",
        "",
        f"Fraction of {int(result.episodes[0, 0])} episodes per cell that scored (± standard "
        f"error), seed {meta.get('seed')}. **Bold**: the best per-type policy in its column.",
        "",
    ]
    best = _best_per_type_rows(result)
    rows = []
    for i, row in enumerate(result.rows):
        cells = [row]
        for j in range(len(result.columns)):
            text = f"{f[i, j]:.3f} ± {se[i, j]:.3f}"
            cells.append(f"**{text}**" if best.get(j) == i else text)
        rows.append(cells)
    lines.append(markdown_table(["policy", *result.columns], rows).rstrip("\n"))
    wins = result.diagonal_wins()
    lines += [
        "",
        f"- The type's own policy is the best per-type policy in its column for "
        f"{sum(wins.values())} of {len(wins)} types"
        + (f": {', '.join(k for k, v in wins.items() if v)}." if any(wins.values()) else "."),
    ]
    for reference in ("random", "heuristic", "combined"):
        if reference in result.rows:
            beats = result.beats("own", reference)
            lines.append(
                f"- The type's own policy beats `{reference}` by more than 2 standard errors "
                f"with {sum(beats.values())} of {len(beats)} types."
            )
    parts = result.decomposition()
    if parts is not None:
        quality = ", ".join(f"{k} {v:+.3f}" for k, v in parts["policy_quality"].items())
        strength = ", ".join(f"{k} {v:+.3f}" for k, v in parts["teammate_strength"].items())
        lines += [
            f"- The per-type block as mean + policy quality + teammate strength + interaction: "
            f"mean {parts['mean']:.3f}; Correct (its diagonal) {parts['correct']:.3f} = mean + "
            f"the type-specific part {parts['type_specific']:+.3f}; the best single per-type "
            f"policy {parts['best_single']:.3f}.",
            f"- Policy quality (row mean less the mean): {quality}.",
            f"- Teammate strength (column mean less the mean): {strength}.",
        ]
    return "\n".join(lines) + "\n"


def _best_per_type_rows(result: CrossPlayResult) -> dict[int, int]:
    """Column j -> the row of the best per-type policy in it (none without per-type rows)."""
    f = result.fraction
    typed = [i for i, r in enumerate(result.rows) if r in result.columns]
    if not typed:
        return {}
    return {j: max(typed, key=lambda i, j=j: float(f[i, j])) for j in range(len(result.columns))}


def _heatmap(result: CrossPlayResult, path: Path) -> None:
    """The matrix as colours; bold: the best per-type policy in each column (as the table);
    a frame: the type's own policy."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    f = result.fraction.numpy()
    best = _best_per_type_rows(result)
    fig = Figure(figsize=(1.1 * len(result.columns) + 2.5, 0.5 * len(result.rows) + 1.8), dpi=100)
    ax = fig.add_subplot()
    image = ax.imshow(f, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(result.columns)), result.columns, rotation=30, ha="right")
    ax.set_yticks(range(len(result.rows)), result.rows)
    ax.set_xlabel("teammate type")
    ax.set_ylabel("policy")
    for i in range(f.shape[0]):
        for j in range(f.shape[1]):
            if result.rows[i] == result.columns[j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.5))
            ax.text(
                j,
                i,
                f"{f[i, j]:.2f}",
                ha="center",
                va="center",
                fontsize=8,
                fontweight="bold" if best.get(j) == i else "normal",
                color="black" if f[i, j] > 0.6 * f.max() else "white",
            )
    fig.colorbar(image, ax=ax, label="fraction scored")
    ax.set_title(
        f"cross-play, {int(result.episodes[0, 0])} episodes per cell "
        "(bold: best per-type policy; frame: own policy)",
        fontsize=9,
    )
    fig.tight_layout()
    atomic_save_figure(fig, path)
