"""Which fields of the offense space go with a high rate against a variant's defense? Reads a
variant's record of ``results.jsonl`` (its screen's rate for every team), draws the same teams
again (``sample_teams`` on the record's seed + 300), and prints the correlation of each style
parameter of role 0 and role 1 (role 1 plays roles 1-3) with the rate, largest first, then the
mean rate for each value of each convention::

    PYTHONPATH=. python studies/full_power/space_fields.py full_agent2d
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch

from envs.hfo.behaviors.offense.style import BOUNDS, CONVENTIONS, sample_teams

RECORDED = Path(__file__).resolve().parent / "results.jsonl"
#: The space's seed offset in study.py's records.
SPACE_SEED = 300


def correlation(xs: list[float], ys: list[float]) -> float:
    """Pearson's r (NaN when either side is constant)."""
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    vx = sum((x - mx) ** 2 for x in xs)
    vy = sum((y - my) ** 2 for y in ys)
    if vx == 0 or vy == 0:
        return math.nan
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / math.sqrt(vx * vy)


def report(name: str, recorded: Path = RECORDED, top: int = 8) -> list[str]:
    """The lines printed for variant ``name``."""
    records = [json.loads(line) for line in recorded.read_text().splitlines()]
    record = next((r for r in records if r["variant"] == name and "space" in r), None)
    if record is None or "screen_rates" not in record["space"]:
        raise SystemExit(f"{recorded} has no screen rates for {name!r}")
    rates = record["space"]["screen_rates"]
    generator = torch.Generator().manual_seed(record["seed"] + SPACE_SEED)
    teams = sample_teams(len(rates), generator)
    found = []
    for role in (0, 1):
        for field in BOUNDS:
            r = correlation([getattr(t.role(role), field) for t in teams], rates)
            found.append((abs(r), f"role {role} {field}: r = {r:+.2f}"))
    lines = [f"{name}: {len(rates)} teams, mean rate {sum(rates) / len(rates):.3f}"]
    lines += [text for _, text in sorted(found, reverse=True)[:top]]
    for role in (0, 1):
        for field in CONVENTIONS:
            groups: dict[float, list[float]] = {}
            for team, rate in zip(teams, rates):
                groups.setdefault(getattr(team.role(role), field), []).append(rate)
            cells = ", ".join(
                f"{value:g}: {sum(v) / len(v):.3f} (n={len(v)})"
                for value, v in sorted(groups.items())
            )
            lines.append(f"role {role} {field}: {cells}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variant")
    args = parser.parse_args()
    print("\n".join(report(args.variant)))


if __name__ == "__main__":
    main()
