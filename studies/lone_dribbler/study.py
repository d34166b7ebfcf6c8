"""Does the defense stop a lone dribbler? The lone-dribbler study.

The learned policies of limited HFO do not pass: they chase the ball, dribble and shoot, and
the agent scores most of its team's goals itself (`plastic playstyles`,
[docs/results.md](../../docs/results.md#env-v8-what-the-learned-policies-do)). This study asks
how far that play goes against the defense with no learning at all. A hand-written agent, the
*lone dribbler*, goes to every loose ball, long-dribbles while it is short of ``shoot_x`` and
shoots beyond it, and never passes. Each variant (``variants/<name>.toml``) names a preset
(limited HFO by default), sets its ``shoot_x`` and fields of the preset's defense
(:class:`DefenseStyle`: ``press`` in limited HFO, ``zonal`` in full HFO), then plays

* the lone dribbler alone against the whole defense (1v2, 1v5), ``7 x --episodes`` episodes;
* the lone dribbler with each built-in type (2v2, 4v5), ``--episodes`` per type, with the share
  of the goals it scored itself (:mod:`envs.hfo.tools.play_style`);
* the all-scripted teams and their Down One (the team without role 0), ``--episodes`` per type,

and writes one JSON record to ``runs/studies/lone_dribbler/<name>.json``. ``--check`` compares
a record with its line of ``results.jsonl``, number for number::

    PYTHONPATH=. python studies/lone_dribbler/study.py base press_dash100
    PYTHONPATH=. python studies/lone_dribbler/study.py --all --check

A variant file::

    description = "the defenders dash at full power"
    preset = "limited"      # or "full"
    [dribbler]
    shoot_x = 40.0          # m: shoots beyond it (the goal line at 52.5)
    [defense]               # DefenseStyle fields of the preset's defense
    dash_power = 100.0
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from envs.hfo.behaviors import STYLES, DefenseStyle, play_scripted
from envs.hfo.behaviors.match import down_one_config
from envs.hfo.behaviors.team import preset_defense
from envs.hfo.config_util import strict_from_dict
from envs.hfo.env import make_env
from envs.hfo.params import HFOConfig
from envs.hfo.tools.play_style import play_episodes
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
OUT = HERE.parents[1] / "runs" / "studies" / "lone_dribbler"
PRESETS = ("limited", "full")
#: Episodes of one type stepped together.
SLOTS = 125


@dataclass(frozen=True)
class Dribbler:
    """The lone dribbler's one setting."""

    shoot_x: float = 40.0
    """m: it long-dribbles while its x is at most this and shoots beyond it."""


@dataclass(frozen=True)
class Variant:
    """One variant of the study, as its TOML file gives it."""

    description: str
    preset: str = "limited"  # of PRESETS
    dribbler: dict = field(default_factory=dict)  # Dribbler fields
    defense: dict = field(default_factory=dict)  # DefenseStyle fields of the preset's defense

    @classmethod
    def load(cls, name: str) -> Variant:
        return load_preset_variant(cls, VARIANTS, name, PRESETS)

    def the_dribbler(self) -> Dribbler:
        return strict_from_dict(Dribbler, self.dribbler, "dribbler")

    def the_defense(self) -> DefenseStyle:
        return preset_defense(HFOConfig.preset(self.preset), self.defense)


def lone_dribbler(names: list[str], dribbler: Dribbler):
    """The policy: off the ball to the ball; on it a long dribble, or a shot beyond shoot_x."""
    dribble, shoot, to_ball = (names.index(n) for n in ("LONG_DRIBBLE", "SHOOT", "TO_BALL"))

    def policy(td):
        has_ball = td.get("has_ball").reshape(-1)
        near = td.get("observation_raw")[:, 0] > dribbler.shoot_x  # the agent's x leads
        on_ball = torch.where(near, shoot, dribble)
        return td.set("action", torch.where(has_ball, on_ball, to_ball))

    return policy


def play(variant: Variant, episodes: int, seed: int) -> dict[str, Any]:
    """The variant's rates (see the module's docstring)."""
    types = list(STYLES)
    config, defense, dribbler = (
        HFOConfig.preset(variant.preset),
        variant.the_defense(),
        variant.the_dribbler(),
    )
    slots = min(episodes, SLOTS)
    kinds = torch.arange(len(types)).repeat_interleave(slots)
    common = {"seed": seed, "defense": defense, "mode": "async"}  # async: as the learners play
    env = make_env(variant.preset, kinds.numel(), teammates=types, teammate_types=kinds, **common)
    together = play_episodes(env, lone_dribbler(env.actions.names, dribbler), types, episodes)
    alone_config = dataclasses.replace(config, num_offense=1)
    env = make_env(
        variant.preset, slots * len(types), teammates=types[:1], config=alone_config, **common
    )
    alone = play_episodes(
        env, lone_dribbler(env.actions.names, dribbler), ["alone"], len(types) * episodes
    )
    rates = {}
    for key, cfg, first in (("scripted", config, 0), ("down_one", down_one_config(config), 1)):
        played = play_scripted(
            cfg, types, None, episodes * len(types), seed=seed, defense=defense, first_role=first
        )
        goal = played.scored.float()
        rates[key] = {
            t: round(goal[played.type_idx == i].mean().item(), 3) for i, t in enumerate(types)
        }
    with_types = {t: round(int(g) / episodes, 3) for t, g in zip(types, together.goals.tolist())}
    return {
        "alone": round(float(alone.goals.sum()) / (len(types) * episodes), 3),
        "with_types": with_types,
        "with_types_mean": round(float(together.goals.sum()) / (len(types) * episodes), 3),
        "own_share": round(float(together.own_goals.sum() / together.goals.sum().clamp(min=1)), 3),
        **rates,
        "scripted_mean": round(sum(rates["scripted"].values()) / len(types), 3),
        "down_one_mean": round(sum(rates["down_one"].values()) / len(types), 3),
    }


def run(name: str, episodes: int, seed: int) -> dict[str, Any]:
    """The record of one variant."""
    variant = Variant.load(name)
    return timed_record(name, variant.preset, episodes, seed, lambda: play(variant, episodes, seed))


NUMBERS = ("alone", "with_types", "own_share", "scripted", "down_one")


def differences(record: dict[str, Any]) -> list[str]:
    """Where ``record`` differs from its recorded line (empty: identical numbers)."""
    return recorded_differences(RECORDED, record, NUMBERS)


def main() -> None:
    parser = study_parser(__doc__.splitlines()[0], 1000, "per teammate type", OUT)
    args = parser.parse_args()
    run_variants(parser, args, variant_names(VARIANTS), run, differences, json_report)


if __name__ == "__main__":
    main()
