"""Why a fourth attacker does not help the scripted teams in full HFO: the fourth-attacker study.

Each variant (``variants/<name>.toml``) turns on rule knobs of the offense
(:data:`envs.hfo.behaviors.offense.KNOBS`, or any :class:`OffenseStyle` field) in all seven
teammate types and overrides fields of the defense presets, then plays all-scripted teams of
each team size and writes one JSON record of goal rates and end statuses per size to
``runs/studies/fourth_attacker/<name>.json``. ``--check`` compares each record with the line of
``results.jsonl`` (recorded 2026-12-17 under env v4, seed 1, 1,000 episodes per type) that its
variant names, exactly::

    python studies/fourth_attacker/study.py base pass_gains__zonal85
    python studies/fourth_attacker/study.py --all --check

A variant file::

    description = "every pass ... nearer the goal"
    sizes = ["4v5", "3v5"]                 # of SIZES
    recorded = { variant = "pass_gains", zonal_power = 85.0 }   # its line of results.jsonl
    [style]                                # OffenseStyle fields, set in all seven types
    pass_gain_min = 1.0
    [defense.zonal]                        # DefenseStyle fields of a DEFENSES preset
    dash_power = 85.0
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envs.hfo.behaviors import DEFENSES, STYLES_V5, DefenseStyle, OffenseStyle, play_scripted
from envs.hfo.behaviors.team import default_defense
from envs.hfo.config_util import ConfigError, strict_from_dict
from envs.hfo.params import HFOConfig, load_toml
from envs.hfo.state import Status
from studies.variant_runner import json_report, run_variants, study_parser

HERE = Path(__file__).resolve().parent
VARIANTS = HERE / "variants"
RECORDED = HERE / "results.jsonl"
OUT = HERE.parents[1] / "runs" / "studies" / "fourth_attacker"
#: team size -> (preset, attackers)
SIZES = {"4v5": ("full", 4), "3v5": ("full", 3), "2v2": ("limited", 2)}


@dataclass(frozen=True)
class Variant:
    """One variant of the study, as its TOML file gives it."""

    description: str
    sizes: list = field(default_factory=lambda: list(SIZES))  # team sizes played
    recorded: dict = field(default_factory=dict)  # its line of results.jsonl: variant, zonal_power
    style: dict = field(default_factory=dict)  # OffenseStyle fields set in all seven types
    defense: dict = field(default_factory=dict)  # preset name -> DefenseStyle fields

    @classmethod
    def load(cls, name: str) -> Variant:
        path = VARIANTS / f"{name}.toml"
        variant = strict_from_dict(cls, load_toml(path), str(path))
        unknown = sorted(set(variant.sizes) - set(SIZES))
        if unknown:
            raise ConfigError(f"[{path}] sizes {unknown} are unknown; allowed: {sorted(SIZES)}")
        return variant

    def styles(self) -> list[OffenseStyle]:
        """The seven types with this variant's style fields."""
        return [
            strict_from_dict(OffenseStyle, {**dataclasses.asdict(s), **self.style}, "style")
            for s in STYLES_V5.values()
        ]

    def defense_for(self, config: HFOConfig) -> DefenseStyle:
        """The defense a team of ``config``'s size plays against, with this variant's fields."""
        name = default_defense(config)
        fields = {**dataclasses.asdict(DEFENSES[name]), **self.defense.get(name, {})}
        return strict_from_dict(DefenseStyle, fields, f"defense.{name}")


def play(variant: Variant, size: str, episodes_per_type: int, seed: int) -> dict[str, Any]:
    """Goal rate (overall and per type) and end statuses of all-scripted teams of ``size``."""
    preset, num_offense = SIZES[size]
    config = HFOConfig.preset(preset, num_offense=num_offense)
    names = list(STYLES_V5)
    played = play_scripted(
        config,
        variant.styles(),
        None,
        episodes_per_type * len(names),
        seed=seed,
        defense=variant.defense_for(config),
    )
    status, goal = played.status, played.scored.float()
    return {
        "goal": round(goal.mean().item(), 3),
        "status": {
            Status(k).name: round((status == k).float().mean().item(), 3) for k in (1, 2, 3, 4)
        },
        "per_type": {
            name: round(goal[played.type_idx == i].mean().item(), 3) for i, name in enumerate(names)
        },
    }


def run(name: str, episodes_per_type: int, seed: int) -> dict[str, Any]:
    """The record of one variant."""
    variant = Variant.load(name)
    start = time.time()
    results = {size: play(variant, size, episodes_per_type, seed) for size in variant.sizes}
    return {
        "variant": name,
        "recorded": variant.recorded,
        "episodes_per_type": episodes_per_type,
        "seed": seed,
        "seconds": round(time.time() - start),
        **results,
    }


def describe(variant: Variant) -> str:
    """One line: the sizes, the changed fields of the offense and the defenses played."""
    defenses = []
    for size in variant.sizes:
        preset, num_offense = SIZES[size]
        defense = variant.defense_for(HFOConfig.preset(preset, num_offense=num_offense))
        defenses.append(f"{size} vs dash power {defense.dash_power:g}")
    variant.styles()  # every style field is checked
    return f"{variant.description} [{', '.join(defenses)}; style {variant.style or 'as v4'}]"


def differences(record: dict[str, Any]) -> list[str]:
    """Where ``record`` differs from its recorded line (empty: identical numbers)."""
    want = record["recorded"]
    key = (
        want.get("variant"),
        want.get("zonal_power"),
        record["episodes_per_type"],
        record["seed"],
    )
    for line in RECORDED.read_text().splitlines():
        old = json.loads(line)
        if (old["variant"], old["zonal_power"], old["episodes_per_type"], old["seed"]) != key:
            continue
        sizes = dict.fromkeys(k for k in (*old, *record) if k in SIZES)
        return [
            f"{s}: {old.get(s)} != {record.get(s)}" for s in sizes if old.get(s) != record.get(s)
        ]
    return [f"no recorded line for {want} with these episodes and seed"]


def main() -> None:
    parser = study_parser(__doc__.splitlines()[0], 1000, "per teammate type", OUT)
    parser.add_argument("--list", action="store_true", help="check and list the variants")
    args = parser.parse_args()
    every = sorted(p.stem for p in VARIANTS.glob("*.toml"))
    if args.list:
        for name in every:
            print(f"{name}: {describe(Variant.load(name))}")
        return
    run_variants(parser, args, every, run, differences, json_report)


if __name__ == "__main__":
    main()
