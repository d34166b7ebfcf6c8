"""Which zoos of a small candidate pool meet every target at once: an exhaustive check.

:func:`~envs.hfo.tools.zoo_search.conflict_set` looks for the set of ``k`` candidates whose best
rules conflict most. A zoo must also be plausible: each type's all-scripted goal rate within
:data:`~envs.hfo.tools.zoo_search.PLAUSIBLE`, the means of the all-scripted teams and of their
Down One within the defense's calibration ranges (:data:`SCRIPTED_MEAN`, :data:`DOWN_ONE_MEAN`),
and, where asked, each type's Down One below its team with the agent's best rule. For a pool of
a few dozen candidates every ``k``-set can be scored, so :func:`constrained_sets` reports the
best set under each added constraint: where the counts fall to zero, the targets conflict.

``python -m envs.hfo.tools.zoo_constraints a.json b.json [--scripted candidate30=0.247 ...]``
reads the records of :func:`~envs.hfo.tools.zoo_search.play_candidates` (files that played
the same rules); ``--scripted`` replaces a candidate's recorded all-scripted rate (a built-in
type's, whose role 0 plays its formation table, say); ``--down-one r.json`` its Down One rate
by another run's (``zoo_search --knob lone_dribble=4``, say); ``--assigned rules.json --sets
i,j,...`` prints the margins of given sets with each member's rule fixed beforehand.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from envs.hfo.tools.calibrate import parse_fields
from envs.hfo.tools.zoo_search import MARGIN_FLOOR, PLAUSIBLE, load_records

__all__ = ["CONSTRAINTS", "SetScore", "assigned_margins", "constrained_sets", "score_sets"]

SCRIPTED_MEAN = (0.30, 0.45)  # limited HFO's calibration range for the all-scripted mean
DOWN_ONE_MEAN = (0.12, 0.25)  # ... and for the Down One mean (the paper: 0.190)


@dataclass(frozen=True)
class SetScore:
    """One set of candidates (indices into the records) and what it meets."""

    members: tuple[int, ...]
    margins: tuple[float, ...]  # each member's best rule minus the best of the others' rules
    worth: float  # the per-type best minus the best single rule of the set, over the set
    each_plausible: bool
    scripted_mean: float
    down_one_mean: float
    below_team: bool  # every member's Down One below its team with its best rule

    @property
    def clear(self) -> int:
        """How many margins reach :data:`~envs.hfo.tools.zoo_search.MARGIN_FLOOR`."""
        return sum(m >= MARGIN_FLOOR for m in self.margins)


#: The constraints :func:`constrained_sets` adds one at a time, in this order.
CONSTRAINTS = {
    "each type plausible": lambda s: s.each_plausible,
    "all-scripted mean in range": lambda s: SCRIPTED_MEAN[0] <= s.scripted_mean <= SCRIPTED_MEAN[1],
    "Down One mean in range": lambda s: DOWN_ONE_MEAN[0] <= s.down_one_mean <= DOWN_ONE_MEAN[1],
    "each Down One below its team": lambda s: s.below_team,
}


def score_sets(
    cols: torch.Tensor, scripted: Sequence[float], down_one: Sequence[float], k: int = 7
) -> list[SetScore]:
    """``cols`` ``[N, R]`` (candidates x rules) -> every ``k``-set whose members' best rules
    differ, scored (ordered as the candidates are). Enumerated by best rule: ``k`` of the
    rules some candidate holds best, then one candidate of each."""
    best = cols.argmax(dim=1).tolist()
    top = cols.amax(dim=1).tolist()
    low, high = PLAUSIBLE
    holders: dict[int, list[int]] = {}
    for i, rule in enumerate(best):
        holders.setdefault(rule, []).append(i)
    chosen = [
        tuple(sorted(members))
        for rules in itertools.combinations(sorted(holders), k)
        for members in itertools.product(*(holders[r] for r in rules))
    ]
    sets = []
    for members in sorted(chosen):
        margins, worth = assigned_margins(cols[list(members)], [best[i] for i in members])
        sets.append(
            SetScore(
                members=members,
                margins=margins,
                worth=worth,
                each_plausible=all(low <= scripted[i] <= high for i in members),
                scripted_mean=sum(scripted[i] for i in members) / k,
                down_one_mean=sum(down_one[i] for i in members) / k,
                below_team=all(down_one[i] < top[i] for i in members),
            )
        )
    return sets


def constrained_sets(sets: Sequence[SetScore]) -> list[tuple[str, int, SetScore | None]]:
    """``(constraints, how many sets meet them, the best of those)`` with no constraint, then
    each of :data:`CONSTRAINTS` added in turn, then each alone; best: the most margins
    cleared, then the largest weakest margin."""

    def best(kept):
        return max(kept, key=lambda s: (s.clear, min(s.margins)), default=None)

    rows = [("none", len(sets), best(sets))]
    kept = list(sets)
    for name, test in CONSTRAINTS.items():
        kept = [s for s in kept if test(s)]
        rows.append((f"+ {name}", len(kept), best(kept)))
    for name, test in CONSTRAINTS.items():
        alone = [s for s in sets if test(s)]
        rows.append((f"{name}, alone", len(alone), best(alone)))
    return rows


def assigned_margins(cols: torch.Tensor, rules: Sequence[int]) -> tuple[tuple[float, ...], float]:
    """``cols`` ``[k, R]`` (a set's members x rules) and each member's own rule (fixed
    beforehand, say on another seed) -> ``(margins, worth)`` as :class:`SetScore` has them."""
    k = len(rules)
    sub = cols[:, list(rules)]  # [k, k]
    others = sub.masked_fill(torch.eye(k, dtype=torch.bool), -torch.inf).amax(dim=1)
    margins = tuple((sub.diagonal() - others).tolist())
    return margins, float(sub.diagonal().mean() - sub.mean(dim=0).max())


def _load(
    paths: Sequence[str], overrides: Mapping[str, float], down_one: Sequence[str] = ()
) -> tuple[list[dict], list[str]]:
    records, rules = load_records(paths)
    unknown = sorted(set(overrides) - {r["name"] for r in records})
    if unknown:
        raise SystemExit(f"--scripted names {unknown}, which the files do not hold")
    for r in records:
        r["scripted"] = overrides.get(r["name"], r["scripted"])
    if down_one:
        rates = {}
        for path in down_one:
            with open(path) as f:
                rates.update({r["name"]: r["down_one"] for r in json.load(f)["results"]})
        missing = sorted({r["name"] for r in records} - set(rates))
        if missing:
            raise SystemExit(f"--down-one {' '.join(down_one)} has no rate for {missing}")
        for r in records:
            r["down_one"] = rates[r["name"]]
    return records, rules


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", help="records of zoo_search --candidates")
    parser.add_argument("--k", type=int, default=7)
    parser.add_argument("--scripted", nargs="*", default=[], help="NAME=RATE overrides")
    parser.add_argument(
        "--assigned",
        help="a JSON {candidate name: rule row}: print the margins of --sets with these rules",
    )
    parser.add_argument("--sets", nargs="*", default=[], help="with --assigned: 'i,j,k,...'")
    parser.add_argument(
        "--down-one",
        nargs="*",
        default=[],
        help="records whose Down One rates replace the files' (zoo_search --knob ...)",
    )
    args = parser.parse_args()
    try:
        overrides = parse_fields(args.scripted)
    except ValueError as err:
        raise SystemExit(f"--scripted {err}") from None
    bad = [k for k, v in overrides.items() if isinstance(v, bool) or not isinstance(v, int | float)]
    if bad:
        raise SystemExit(f"--scripted {bad}: expected NAME=RATE")
    records, rules = _load(args.files, overrides, args.down_one)
    cols = torch.tensor([r["col"] for r in records])
    if args.assigned:
        _print_assigned(records, rules, cols, args.assigned, args.sets)
        return
    sets = score_sets(
        cols, [r["scripted"] for r in records], [r["down_one"] for r in records], args.k
    )
    print(f"{len(records)} candidates, {len(rules)} rules, {len(sets)} sets of distinct rules")
    print("| constraints (added in turn) | sets | margins >= 0.05 | best set | its margins |")
    print("|---|---|---|---|---|")
    for name, count, best in constrained_sets(sets):
        if best is None:
            print(f"| {name} | 0 | | | |")
            continue
        members = ", ".join(records[i]["name"].removeprefix("candidate") for i in best.members)
        margins = " ".join(f"{m:+.3f}" for m in best.margins)
        print(f"| {name} | {count} | {best.clear} | {members} | {margins} |")


def _print_assigned(records, rules, cols, path: str, sets: Sequence[str]) -> None:
    with open(path) as f:
        assigned = json.load(f)
    row = {r["name"]: i for i, r in enumerate(records)}
    print("| set | its margins (each member's assigned rule) | margins >= 0.05 | worth |")
    print("|---|---|---|---|")
    for spec in sets:
        names = [f"candidate{i}" for i in spec.split(",")]
        missing = [n for n in names if n not in row or n not in assigned]
        if missing:
            raise SystemExit(f"--sets {spec}: {missing} have no record or no assigned rule")
        unknown = sorted({assigned[n] for n in names} - set(rules))
        if unknown:
            raise SystemExit(f"{path}: rules {unknown} were not played")
        margins, worth = assigned_margins(
            cols[[row[n] for n in names]], [rules.index(assigned[n]) for n in names]
        )
        clear = sum(m >= MARGIN_FLOOR for m in margins)
        print(f"| {spec} | {' '.join(f'{m:+.3f}' for m in margins)} | {clear} | {worth:+.3f} |")


if __name__ == "__main__":
    main()
