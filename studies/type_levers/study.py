"""Which new conventions would give a full-HFO type a response of its own? The type-levers study.

In full HFO four of the seven built-in types have no designed response of their own: neither
the 64 rules of the response family nor the 49 supports of the support pool give `target_man`
and `playmaker` a margin, and `striker` and `sharpshooter` fall short of 0.05
([docs/results.md](../../docs/results.md#env-v8-the-teammate-zoo)). Each variant
(``variants/<name>.toml``) changes one built-in type: it sets :class:`OffenseStyle` fields in
given roles (roles 2 and 3 are full HFO's support; role 1 plays in limited HFO too, so a variant
that changes it changes limited HFO's type unless the field does nothing there, as
``pass_only_to = 0`` does with role 0 its only teammate). The study asks two things, on
different seeds:

* ``screen``: every rule of the family (:func:`~envs.hfo.tools.best_response.rule_family`)
  with each variant type in the agent's place, and the variant's all-scripted and Down One
  rates. A variant's **free rule** is its best rule that no other type's designed response
  plays; its **margin** is that rule's rate minus the best of the six other types' designed
  responses, as the best-response table measures margins. The largest of 58 noisy cells (90
  with ``--zone-rules``, the family with the zone chase rules) is biased upwards, hence:
* ``validate``: the free rule found by ``screen`` (read from its record), the type's own
  designed response and the six others, played again on another seed; the margins of the free
  rule and of the designed response, with a standard error.

The variants named in one ``screen`` share one batch, and the seed draws other episodes for
another batch: a screen record names its batch (``batch``). In Down One, offense player 0 plays
role 1, so a ``pass_only_to = 0`` variant's Down One passes only to role 1 (``pass_to_home``
does nothing there). Each variant's record goes to
``runs/studies/type_levers/<mode>/<name>.json``; ``--check`` compares it with its line of
``results.jsonl``, number for number (a screen with the same batch)::

    python studies/type_levers/study.py screen tm_home_support tm_home_all pm_home_support \
        pm_home_all --episodes 400 --seed 41 --check
    python studies/type_levers/study.py validate tm_home_support --episodes 2000 --seed 42

A variant file::

    description = "role 1 lays the ball off only to role 0, the agent's place"
    type = "target_man"
    [roles.1]
    pass_only_to = 0.0
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from envs.hfo.behaviors import STYLES, TeamStyle
from envs.hfo.behaviors.match import goal_rates_with_down_one
from envs.hfo.config_util import ConfigError, strict_from_dict
from envs.hfo.params import HFOConfig, load_toml
from envs.hfo.responses import CHASES, FULL_HFO_RESPONSES
from envs.hfo.tools.best_response import FAMILY_CHASES, best_response_table, rule_family
from studies.variant_runner import with_role_fields

HERE = Path(__file__).resolve().parent
VARIANTS = HERE / "variants"
RECORDED = HERE / "results.jsonl"
OUT = HERE.parents[1] / "runs" / "studies" / "type_levers"
PRESET = "full"
ROLES = 4  # full HFO's attackers
MARGIN = 0.05  # issue 20's margin: 3 standard errors at 2,000 episodes a cell


@dataclass(frozen=True)
class Variant:
    """One variant: a built-in type with fields set in some of its roles."""

    description: str
    type: str
    roles: dict = field(default_factory=dict)  # role index (a string) -> OffenseStyle fields

    @classmethod
    def load(cls, name: str) -> Variant:
        path = VARIANTS / f"{name}.toml"
        if not path.exists():
            known = sorted(p.stem for p in VARIANTS.glob("*.toml"))
            raise ConfigError(f"no variant {name!r} ({path}); known: {known}")
        variant = strict_from_dict(cls, load_toml(path), str(path))
        if variant.type not in STYLES:
            raise ConfigError(f"[{path}] type {variant.type!r} is not one of {list(STYLES)}")
        variant.team(str(path))  # every role and field checked
        return variant

    def team(self, where: str = "variant") -> TeamStyle:
        return with_role_fields(STYLES[self.type], self.roles, ROLES, where)


def _family_names() -> dict[str, str]:
    """Each designed response's name in the family (every designed response is a family rule)."""
    family = rule_family()
    by_rule = {rule: name for name, rule in family.items()}
    return {t: by_rule[rule] for t, rule in FULL_HFO_RESPONSES.items()}


def _team_rates(teams: dict[str, TeamStyle], episodes: int, seed: int) -> dict[str, list]:
    """Each team's all-scripted goal rate and its Down One's (the team without role 0)."""
    config = HFOConfig.preset(PRESET)
    rates = goal_rates_with_down_one(config, list(teams.values()), episodes, seed)
    return {key: [round(x, 4) for x in values] for key, values in rates.items()}


def free_rule(col: dict[str, float], type_name: str) -> tuple[str, float, float]:
    """A family column (rule name -> goal rate with a type) -> the type's free rule (its best
    rule that no other type's designed response plays), that rule's margin (its rate minus the
    best of the other types' designed responses) and the type's own designed response's."""
    designed = _family_names()
    others = [designed[o] for o in FULL_HFO_RESPONSES if o != type_name]
    best_other = max(col[r] for r in others)
    free = max((r for r in col if r not in others), key=col.__getitem__)
    return free, col[free] - best_other, col[designed[type_name]] - best_other


def screen(
    names: list[str], episodes: int, seed: int, chases: tuple[str, ...] = FAMILY_CHASES
) -> list[dict[str, Any]]:
    """One family table (the rules of ``chases``) with every variant as a column: each
    variant's record."""
    variants = {n: Variant.load(n) for n in names}
    teams = {n: v.team() for n, v in variants.items()}
    start = time.time()
    family = rule_family(chases)
    table = best_response_table(PRESET, episodes, types=teams, responses=family, seed=seed)
    rates = _team_rates(teams, episodes, seed)
    seconds = round(time.time() - start)
    records = []
    for t, (name, variant) in enumerate(variants.items()):
        col = dict(zip(table.responses, table.rate[:, t].tolist()))
        free, free_margin, own_margin = free_rule(col, variant.type)
        records.append(
            {
                "variant": name,
                "type": variant.type,
                "episodes": episodes,
                "seed": seed,
                "seconds": seconds,
                "batch": list(variants),  # the variants played together (the columns' draws)
                "chases": list(chases),  # the family's chase rules: col is rule_family(chases)
                "col": [round(x, 4) for x in col.values()],
                "free_rule": free,
                "free_margin": round(free_margin, 4),
                "own_margin": round(own_margin, 4),
                "scripted": rates["scripted"][t],
                "down_one": rates["down_one"][t],
            }
        )
    return records


def screen_record(screened: Path, name: str) -> dict[str, Any]:
    """The ``screen`` record of variant ``name`` in ``screened``; SystemExit if there is none."""
    path = screened / f"{name}.json"
    if not path.exists():
        raise SystemExit(f"{path}: no screen record of {name!r}; run `screen {name}` first")
    return json.loads(path.read_text())


def validate(names: list[str], episodes: int, seed: int, screened: Path) -> list[dict[str, Any]]:
    """Each variant's free rule (from its ``screen`` record in ``screened``), its type's designed
    response and the other six, played again: the margins on this seed."""
    family = rule_family(CHASES)  # every rule a screen may have found
    screens = {name: screen_record(screened, name) for name in names}
    records = []
    for name in names:
        variant = Variant.load(name)
        free = screens[name]["free_rule"]
        rows = {"free": family[free], **{t: FULL_HFO_RESPONSES[t] for t in FULL_HFO_RESPONSES}}
        start = time.time()
        table = best_response_table(
            PRESET, episodes, types={name: variant.team()}, responses=rows, seed=seed
        )
        rates = _team_rates({name: variant.team()}, episodes, seed)
        rate = {r: float(table.rate[i, 0]) for i, r in enumerate(table.responses)}
        others = [o for o in FULL_HFO_RESPONSES if o != variant.type]
        best_other = max(rate[o] for o in others)
        se = math.sqrt(2 * 0.25 / episodes)  # a margin's standard error at most
        records.append(
            {
                "variant": name,
                "type": variant.type,
                "episodes": episodes,
                "seed": seed,
                "seconds": round(time.time() - start),
                "free_rule": free,
                "screened": {k: screens[name].get(k) for k in ("seed", "episodes", "chases")},
                "rates": {r: round(x, 4) for r, x in rate.items()},
                "free_margin": round(rate["free"] - best_other, 4),
                "own_margin": round(rate[variant.type] - best_other, 4),
                "margin_se": round(se, 4),
                "scripted": rates["scripted"][0],
                "down_one": rates["down_one"][0],
            }
        )
    return records


def summary(record: dict[str, Any]) -> str:
    mark = "clears" if record["free_margin"] >= MARGIN else "short"
    return (
        f"{record['variant']} ({record['type']}): free rule {record['free_rule']} margin "
        f"{record['free_margin']:+.3f} ({mark}), designed response {record['own_margin']:+.3f}; "
        f"all-scripted {record['scripted']:.3f}, Down One {record['down_one']:.3f}"
    )


def differences(mode: str, record: dict[str, Any]) -> list[str]:
    """Where ``record`` differs from its recorded line (empty: identical numbers)."""

    def key(r: dict[str, Any]) -> tuple:  # a screen's family and batch are what it played
        return (r["mode"], r["variant"], r["episodes"], r["seed"], r.get("chases"), r.get("batch"))

    for line in RECORDED.read_text().splitlines() if RECORDED.exists() else []:
        old = json.loads(line)
        if key(old) == key({"mode": mode, **record}):
            fields = [k for k in old if k not in ("mode", "seconds")]
            return [f"{k}: {old[k]} != {record.get(k)}" for k in fields if old[k] != record.get(k)]
    return [f"no recorded line for {key({'mode': mode, **record})}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("screen", "validate"))
    parser.add_argument("variants", nargs="*", help="names of variants/*.toml")
    parser.add_argument("--all", action="store_true", help="every variant")
    parser.add_argument("--episodes", type=int, default=400, help="per cell and per team")
    parser.add_argument("--seed", type=int, default=41)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--check", action="store_true", help="compare with results.jsonl")
    parser.add_argument(
        "--zone-rules", action="store_true", help="screen: the family with the zone chase rules"
    )
    args = parser.parse_args()
    if args.all and args.variants:
        parser.error("name variants or give --all, not both")
    if args.zone_rules and args.mode != "screen":
        parser.error("--zone-rules is screen's: validate plays the rule its screen found")
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    names = sorted(p.stem for p in VARIANTS.glob("*.toml")) if args.all else args.variants
    if not names:
        parser.error("name variants or give --all")
    try:
        for name in names:
            Variant.load(name)
    except (ConfigError, TypeError) as error:
        sys.exit(f"bad variant: {error}")
    if args.mode == "validate":
        for name in names:
            screen_record(args.out / "screen", name)
    torch.set_num_threads(1)
    if args.mode == "screen":
        chases = tuple(CHASES) if args.zone_rules else FAMILY_CHASES
        records = screen(names, args.episodes, args.seed, chases)
    else:
        records = validate(names, args.episodes, args.seed, args.out / "screen")
    out = args.out / args.mode
    out.mkdir(parents=True, exist_ok=True)
    failed = False
    for record in ({"mode": args.mode, **r} for r in records):
        (out / f"{record['variant']}.json").write_text(json.dumps(record) + "\n")
        line = summary(record)
        if args.check:
            diffs = differences(args.mode, record)
            failed |= bool(diffs)
            line += " | " + ("identical" if not diffs else "DIFFERS " + "; ".join(diffs))
        print(line, flush=True)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
