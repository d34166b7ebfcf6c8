"""Which rules of a family could be the types' designed responses: the best assignment.

Given a family table (every rule with every type, ``python -m envs.hfo.tools.best_response
--family --json t.json``; a ``heuristic`` row is left out), :func:`assign_rules` gives each type
a rule of its own, the rules all
different, so that as many types as possible have a **margin** (its rule's rate with it minus
the best rate of the other types' rules with it, as :meth:`BestResponseTable.margins` measures
designed responses) of at least :data:`MARGIN`; among those, the largest sum of margins, each
capped at :data:`CAP`. The search is exhaustive over each type's ``top`` best rules in its
column (``top ** types`` assignments, in chunks); a rule outside them is not tried.

Chosen on one table, the margins are biased upwards (the best of many noisy cells): play the
assignment again on another seed before reading them (``best_response --rules a.json``).

``python -m envs.hfo.tools.assign_responses t.json [--top 10] [--json a.json]``
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import torch

__all__ = ["CAP", "MARGIN", "Assignment", "assign_rules", "margins_of"]

MARGIN = 0.05  # the margin: 3 standard errors at 2,000 episodes a cell
CAP = 0.12  # a margin beyond this adds nothing to an assignment's score
CHUNK = 1 << 20  # assignments scored at a time


@dataclass
class Assignment:
    """One rule per type (``rules[t]`` indexes the table's rows) and each type's margin."""

    rules: list[int]
    margins: list[float]

    @property
    def cleared(self) -> int:
        """Types whose margin is at least :data:`MARGIN`."""
        return int(clears(torch.tensor(self.margins, dtype=torch.float64)).sum())


def clears(margin: torch.Tensor) -> torch.Tensor:
    """Which margins reach :data:`MARGIN` (bool, same shape), float rounding forgiven."""
    return margin >= MARGIN - 1e-12


def margins_of(rate: torch.Tensor, rules: torch.Tensor) -> torch.Tensor:
    """Margins ``[n, T]`` of ``n`` assignments ``rules`` ``[n, T]`` (type t plays row
    ``rules[:, t]`` of ``rate`` ``[R, T]``): the own rate minus the best other assigned rule's
    rate in the type's column."""
    t = rate.shape[1]
    cells = rate[rules]  # [n, T (the types' rules), T (the columns)]
    own = cells.diagonal(dim1=1, dim2=2)  # [n, T]
    eye = torch.eye(t, dtype=torch.bool, device=rate.device)
    others = cells.masked_fill(eye, float("-inf")).amax(dim=1)  # [n, T]
    return own - others


def assign_rules(rate: torch.Tensor, top: int = 10) -> Assignment:
    """The best assignment of distinct rows of ``rate`` ``[R, T]`` to the T types (see the
    module docstring); ties go to the first in enumeration order."""
    r, t = rate.shape
    if t < 2 or r < t:
        raise ValueError(f"need at least 2 types and as many rules as types, got {r} x {t}")
    top = min(top, r)
    if top**t > 1 << 34:
        raise ValueError(f"{top}**{t} assignments are too many; lower top")
    rate = rate.double()
    best_rows = rate.topk(top, dim=0).indices.T  # [T, top]
    best_score, best = float("-inf"), None
    columns = torch.arange(t)
    pairs = torch.triu_indices(t, t, offset=1)  # [2, T(T-1)/2]
    for start in range(0, top**t, CHUNK):
        code = torch.arange(start, min(start + CHUNK, top**t))  # [n] mixed-radix codes
        digits = torch.stack([(code // top**i) % top for i in range(t)], dim=1)  # [n, T]
        rules = best_rows[columns, digits]  # [n, T]
        distinct = (rules[:, pairs[0]] != rules[:, pairs[1]]).all(dim=1)  # [n]
        margin = margins_of(rate, rules)
        # a cleared margin outweighs any capped sum: the sums lie within [-t, t * CAP]
        score = clears(margin).sum(dim=1) * (t * (1.0 + CAP) + 1.0)
        score = score + margin.clamp(max=CAP).sum(dim=1)
        score = score.masked_fill(~distinct, float("-inf"))
        i = int(score.argmax())
        if float(score[i]) > best_score:
            best_score, best = float(score[i]), (rules[i], margin[i])
    if best is None or best_score == float("-inf"):
        raise ValueError("no assignment of distinct rules among each type's top rows; raise top")
    return Assignment(best[0].tolist(), best[1].tolist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("table", help="a family table's JSON (best_response --family --json)")
    parser.add_argument("--top", type=int, default=10, help="rules per type searched")
    parser.add_argument("--json", help="write {type: rule} here")
    args = parser.parse_args()
    with open(args.table) as f:
        table = json.load(f)
    # the heuristic agent is a reference, not a rule a type could be given
    rows = [i for i, name in enumerate(table["responses"]) if name != "heuristic"]
    rate = torch.tensor(table["goals"], dtype=torch.float64)[rows] / table["episodes"]
    found = assign_rules(rate, args.top)
    names = [table["responses"][i] for i in rows]
    print(f"{found.cleared} of {len(found.margins)} margins >= {MARGIN}\n")
    print("| type | rule | own rate | margin |\n|---|---|---|---|")
    for t, (row, margin) in enumerate(zip(found.rules, found.margins)):
        print(f"| {table['types'][t]} | {names[row]} | {rate[row, t]:.3f} | {margin:+.3f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({ty: names[row] for ty, row in zip(table["types"], found.rules)}, f, indent=1)


if __name__ == "__main__":
    main()
