"""Can full HFO's teammate types need their own responses? The role-0-hub study.

In full HFO three of the seven types need their own designed response (the margins of the
best-response table, [docs/results.md](../../docs/results.md#env-v8-the-teammate-zoo)): with three
teammates the agent is one attacker of four and what it does matters less. Each variant
(``variants/<name>.toml``) sets :class:`OffenseStyle` fields in given roles of every built-in
type (roles 2 and 3 are full HFO's supports, which limited HFO does not field), then plays

* the best-response table: each designed response (``envs.hfo.responses``) and the heuristic
  agent with each variant type in the env, ``--episodes`` per cell;
* the all-scripted teams of the variant types (role 0 scripted), the same number per type.

and writes one JSON record to ``runs/studies/role0_hub/<name>.json``. ``--check`` compares a
record with its line of ``results.jsonl``, number for number::

    python studies/role0_hub/study.py base hub_supports
    python studies/role0_hub/study.py --all --check

A variant file::

    description = "roles 2 and 3 pass only to role 0"
    [roles.2]               # OffenseStyle fields set in role 2 of every type
    pass_only_to = 0.0
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envs.hfo.behaviors import STYLES, TeamStyle, play_scripted
from envs.hfo.config_util import strict_from_dict
from envs.hfo.params import HFOConfig, load_toml
from envs.hfo.tools.best_response import best_response_table
from studies.variant_runner import run_variants, study_parser, verdict, with_role_fields

HERE = Path(__file__).resolve().parent
VARIANTS = HERE / "variants"
RECORDED = HERE / "results.jsonl"
OUT = HERE.parents[1] / "runs" / "studies" / "role0_hub"
PRESET = "full"
ROLES = 4  # full HFO's attackers


@dataclass(frozen=True)
class Variant:
    """One variant of the study, as its TOML file gives it."""

    description: str
    roles: dict = field(default_factory=dict)  # role index (a string) -> OffenseStyle fields

    @classmethod
    def load(cls, name: str) -> Variant:
        path = VARIANTS / f"{name}.toml"
        variant = strict_from_dict(cls, load_toml(path), str(path))
        variant.teams(str(path))  # every role and field checked
        return variant

    def teams(self, where: str = "variant") -> dict[str, TeamStyle]:
        """The seven types with this variant's fields in its roles."""
        return {
            name: with_role_fields(team, self.roles, ROLES, where) for name, team in STYLES.items()
        }


def run(name: str, episodes: int, seed: int) -> dict[str, Any]:
    """The record of one variant: its best-response table and its all-scripted rates."""
    teams = Variant.load(name).teams()
    start = time.time()
    table = best_response_table(PRESET, episodes, types=teams, seed=seed)
    per_type, single = table.value_of_knowing()
    played = play_scripted(
        HFOConfig.preset(PRESET), list(teams.values()), None, episodes * len(teams), seed=seed
    )
    scored = played.scored.float()
    return {
        "variant": name,
        "episodes": episodes,
        "seed": seed,
        "seconds": round(time.time() - start),
        "rates": {
            r: [round(x, 4) for x in row] for r, row in zip(table.responses, table.rate.tolist())
        },
        "margins": {t: round(m, 4) for t, m in table.margins().items()},
        "value_of_knowing": round(per_type - single, 4),
        "scripted": {
            t: round(scored[played.type_idx == i].mean().item(), 3) for i, t in enumerate(teams)
        },
    }


def summary(record: dict[str, Any]) -> str:
    margins = record["margins"]
    clear = sum(m >= 0.05 for m in margins.values())
    parts = ", ".join(f"{t} {m:+.3f}" for t, m in margins.items())
    scripted = sum(record["scripted"].values()) / len(record["scripted"])
    return (
        f"{record['variant']}: {clear} of {len(margins)} margins >= 0.05 ({parts}); knowing the "
        f"type worth {record['value_of_knowing']:+.3f}; all-scripted mean {scripted:.3f} "
        f"({record['seconds']} s)"
    )


def differences(record: dict[str, Any]) -> list[str]:
    """Where ``record`` differs from its recorded line (empty: identical numbers)."""
    key = (record["variant"], record["episodes"], record["seed"])
    for line in RECORDED.read_text().splitlines() if RECORDED.exists() else []:
        old = json.loads(line)
        if (old["variant"], old["episodes"], old["seed"]) == key:
            fields = ("rates", "margins", "value_of_knowing", "scripted")
            return [f"{f}: {old[f]} != {record[f]}" for f in fields if old[f] != record[f]]
    return [f"no recorded line for {key}"]


def report(record: dict[str, Any], diffs: list[str] | None) -> str:
    """The summary line, and with ``--check`` whether the record is as recorded."""
    if diffs is None:
        return summary(record)
    return f"{summary(record)} | {verdict(diffs)}"


def main() -> None:
    parser = study_parser(__doc__.splitlines()[0], 500, "per cell and per type", OUT)
    args = parser.parse_args()
    every = sorted(p.stem for p in VARIANTS.glob("*.toml"))
    run_variants(parser, args, every, run, differences, report)


if __name__ == "__main__":
    main()
