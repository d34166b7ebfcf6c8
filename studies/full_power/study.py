"""Can the scripted offense reach the paper's rates against agent2d's full-power defense? The
full-power study.

The defenses were calibrated by slowing the defenders (``press`` dashes at 94, ``zonal`` at 82),
and a lone dribbler beats them (``studies/lone_dribbler``); agent2d's defenders intercept at
full power and go to their formation homes at 76.5 (LARG/HFO ``src/bhv_basic_move.cpp``). At
full power the scripted teams fall below the calibration ranges. This study asks what ends
their attacks there, and whether any setting of the offense's parameter space reaches the
ranges. Each variant
(``variants/<name>.toml``) names a preset (full HFO by default), sets fields of the preset's
defense (:class:`DefenseStyle`) and fields of every role of every built-in type
(:class:`OffenseStyle`), then plays

* the all-scripted teams (``--episodes`` per type) through the behaviour report
  (:func:`~envs.hfo.tools.behavior_report.behavior_report`): over the seven types, the mean
  scoring rate and end-status mix, passes, dribbles and shots per episode (and each type's),
  and where the passes and shots went;
* the all-scripted teams and their Down One again (``--episodes`` per type, on a seed of their
  own), with the share of the out-of-bounds ends whose last player within kickable reach
  (HFORef's holder) was a defender (a tackle from further out leaves the attacker the holder);
* with ``space_teams`` > 0, that many random teams of the whole offense space
  (:func:`~envs.hfo.behaviors.offense.style.sample_teams`: conventions and thresholds),
  ``space_episodes`` each, and the :data:`REPLAYED` best of them again on another seed,
  ``--episodes`` each (the best of a noisy screen reads high; the replays read it again, and
  their best reads a little high too); the record
  names them by their index in ``sample_teams(space_teams, torch.Generator().manual_seed(seed +
  300))``.

and writes one JSON record to ``runs/studies/full_power/<name>.json``. ``--check`` compares a
record with its line of ``results.jsonl``, number for number::

    PYTHONPATH=. python studies/full_power/study.py full_base full_dash100
    PYTHONPATH=. python studies/full_power/study.py --all --check

A variant file::

    description = "the zonal defense at full power, attackers off the ball at full power"
    preset = "full"         # or "limited"
    space_teams = 0         # random teams of the offense space to screen
    [defense]               # DefenseStyle fields of the preset's defense
    dash_power = 100.0
    [offense]               # OffenseStyle fields of every role of every built-in type
    off_ball_power = 100.0
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from envs.hfo.behaviors import STYLES, DefenseStyle, OffenseStyle, TeamStyle
from envs.hfo.behaviors.match import down_one_config, play_scripted
from envs.hfo.behaviors.offense.style import MAX_ROLES, sample_teams
from envs.hfo.behaviors.team import ScriptedTeam, preset_defense
from envs.hfo.config_util import ConfigError, strict_from_dict
from envs.hfo.params import HFOConfig
from envs.hfo.state import Status
from envs.hfo.tools.behavior_report import behavior_report
from studies.variant_runner import (
    json_report,
    load_preset_variant,
    recorded_differences,
    run_variants,
    study_parser,
    timed_record,
    variant_names,
)

HERE = Path(__file__).resolve().parent
VARIANTS = HERE / "variants"
RECORDED = HERE / "results.jsonl"
OUT = HERE.parents[1] / "runs" / "studies" / "full_power"
PRESETS = ("limited", "full")
#: The best screened random teams played again.
REPLAYED = 10
#: Episodes stepped together.
BATCH = 4096
#: The behaviour report's statistics kept (means over the types).
STATS = ("goal", "captured", "out_of_bounds", "out_of_time", "passes", "dribbles", "shots")
KICKS = (
    ("pass", "teammate"),
    ("pass", "opponent"),
    ("pass", "out_of_bounds"),
    ("shot", "goal"),
    ("shot", "opponent"),
    ("shot", "out_of_bounds"),
)


@dataclass(frozen=True)
class Variant:
    """One variant of the study, as its TOML file gives it."""

    description: str
    preset: str = "full"  # of PRESETS
    space_teams: int = 0  # random teams of the offense space screened (0: none)
    space_episodes: int = 100  # episodes per screened team
    defense: dict = field(default_factory=dict)  # DefenseStyle fields of the preset's defense
    offense: dict = field(default_factory=dict)  # OffenseStyle fields of every role

    @classmethod
    def load(cls, name: str) -> Variant:
        variant = load_preset_variant(cls, VARIANTS, name, PRESETS)
        if variant.space_teams < 0 or variant.space_episodes < 1:
            raise ConfigError(f"[{VARIANTS / name}.toml] space_teams >= 0 and space_episodes >= 1")
        variant.teams()  # unknown offense fields are named here
        return variant

    def the_defense(self) -> DefenseStyle:
        return preset_defense(HFOConfig.preset(self.preset), self.defense)

    def teams(self) -> list[TeamStyle]:
        """The built-in types with the variant's offense fields in every role."""
        teams = []
        for name, team in STYLES.items():
            roles = []
            for r in range(MAX_ROLES):
                fields = {**dataclasses.asdict(team.role(r)), **self.offense}
                roles.append(strict_from_dict(OffenseStyle, fields, f"offense ({name})"))
            teams.append(TeamStyle(tuple(roles)))
        return teams


def rates_by_team(
    config: HFOConfig,
    teams: list[TeamStyle],
    episodes: int,
    seed: int,
    defense: DefenseStyle,
    first_role: int = 0,
) -> tuple[list[float], float]:
    """Each team's scoring rate over ``episodes`` all-scripted episodes, and the share of the
    out-of-bounds ends whose last holder was a defender."""
    goals = torch.zeros(len(teams))
    out = out_by_defense = 0
    per_batch = max(1, BATCH // episodes)
    for start in range(0, len(teams), per_batch):
        some = teams[start : start + per_batch]
        team = ScriptedTeam(config, some, defense=defense, first_role=first_role)
        kinds = torch.arange(len(some)).repeat_interleave(episodes)
        played = play_scripted(config, team, kinds, seed=seed + start)
        scored = played.scored.float()
        goals[start : start + len(some)] = torch.bincount(kinds, scored, len(some))
        outs = played.status == Status.OUT_OF_BOUNDS
        out += int(outs.sum())
        out_by_defense += int((outs & (played.state.holder >= config.num_offense)).sum())
    return (goals / episodes).tolist(), out_by_defense / max(out, 1)


def screen_space(
    config: HFOConfig, variant: Variant, episodes: int, seed: int, defense: DefenseStyle
) -> dict[str, Any]:
    """Random teams of the offense space: the screen's spread, and the best replayed."""
    teams = sample_teams(variant.space_teams, torch.Generator().manual_seed(seed))
    screened, _ = rates_by_team(config, teams, variant.space_episodes, seed, defense)
    r = torch.tensor(screened)
    best = r.argsort(descending=True)[:REPLAYED].tolist()
    replayed, _ = rates_by_team(config, [teams[i] for i in best], episodes, seed + 1, defense)
    return {
        "screened": variant.space_teams,
        "screen_rates": [round(x, 3) for x in screened],  # every screened team's rate
        "screen_mean": round(r.mean().item(), 3),
        "screen_q90": round(r.quantile(0.9).item(), 3),
        "screen_max": round(r.max().item(), 3),
        "replayed_teams": best,  # indices into sample_teams(screened, seed + 300)
        "replayed": [round(x, 3) for x in replayed],
        "replayed_best": round(max(replayed), 3),
    }


def play(variant: Variant, episodes: int, seed: int) -> dict[str, Any]:
    """The variant's numbers (see the module's docstring)."""
    config, defense, teams = (
        HFOConfig.preset(variant.preset),
        variant.the_defense(),
        variant.teams(),
    )
    report = behavior_report(config, episodes, tuple(teams), seed=seed, defense=defense)
    k = len(report.types)
    skills = {s: round(sum(t.mean[s] for t in report.types) / k, 3) for s in STATS}
    kicks = {f"{kind}:{end}": _mean_defined(report, kind, end) for kind, end in KICKS}
    scripted, out_by_defense = rates_by_team(config, teams, episodes, seed + 100, defense)
    down_one, _ = rates_by_team(
        down_one_config(config), teams, episodes, seed + 200, defense, first_role=1
    )
    by_type = {
        name: {stat: round(t.mean[stat], 3) for stat in STATS}
        for name, t in zip(STYLES, report.types)
    }
    record = {
        "skills": skills,
        "skills_by_type": by_type,
        "kicks": kicks,
        "scripted": {t: round(x, 3) for t, x in zip(STYLES, scripted)},
        "scripted_mean": round(sum(scripted) / len(scripted), 3),
        "down_one": {t: round(x, 3) for t, x in zip(STYLES, down_one)},
        "down_one_mean": round(sum(down_one) / len(down_one), 3),
        "out_of_bounds_by_defense": round(out_by_defense, 3),
    }
    if variant.space_teams:
        record["space"] = screen_space(config, variant, episodes, seed + 300, defense)
    return record


def _mean_defined(report, kind: str, end: str) -> float | None:
    """The mean over the types that made a kick of this kind of the fraction that ended so."""
    values = [t.kick_fraction[(kind, end)][0] for t in report.types if t.kicks[kind] > 0]
    return round(sum(values) / len(values), 3) if values else None


def run(name: str, episodes: int, seed: int) -> dict[str, Any]:
    """The record of one variant."""
    variant = Variant.load(name)
    return timed_record(name, variant.preset, episodes, seed, lambda: play(variant, episodes, seed))


NUMBERS = (
    "skills",
    "skills_by_type",
    "kicks",
    "scripted",
    "down_one",
    "out_of_bounds_by_defense",
    "space",
)


def differences(record: dict[str, Any]) -> list[str]:
    """Where ``record`` differs from its recorded line (empty: identical numbers)."""
    return recorded_differences(RECORDED, record, NUMBERS)


def main() -> None:
    parser = study_parser(__doc__.splitlines()[0], 1000, "per teammate type", OUT)
    args = parser.parse_args()
    torch.set_num_threads(1)
    run_variants(parser, args, variant_names(VARIANTS), run, differences, json_report)


if __name__ == "__main__":
    main()
