"""Calibrate a defense preset: sweep one :class:`~envs.hfo.behaviors.DefenseStyle` field and read
the all-scripted teams' and Down One's goal rates, means over the built-in types.

The presets' dash powers were set by such sweeps against the paper's rates (limited 2v2 in [0.30,
0.45], Down One 1v2 in [0.12, 0.25]; full 4v5 in [0.28, 0.42], 3v5 at least 0.03 below)::

    python -m envs.hfo.tools.calibrate --preset limited --values 86 88 90 92 --episodes 600
    python -m envs.hfo.tools.calibrate --preset full --values 72 75 78 --set goalie_scheme=guard

``--field`` picks the swept field (default ``dash_power``); ``--set FIELD=VALUE`` fixes others
(values as TOML, a bare word as a string). The defense is the preset's
with those fields set (:func:`~envs.hfo.behaviors.team.preset_defense`).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence

import tomllib
import torch

from envs.hfo.behaviors import STYLES
from envs.hfo.behaviors.match import goal_rates_with_down_one
from envs.hfo.behaviors.team import preset_defense
from envs.hfo.params import HFOConfig

__all__ = ["parse_fields", "sweep"]


def parse_fields(pairs: Sequence[str]) -> dict:
    """``["FIELD=VALUE", ...]`` -> ``{field: value}``, values parsed as TOML (a bare word is a
    string)."""
    fields = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"{pair!r}: expected FIELD=VALUE")
        try:
            fields[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            fields[key] = text
    return fields


def sweep(
    preset: str,
    field: str,
    values: Sequence[float],
    episodes: int,
    seed: int = 11,
    fixed: dict | None = None,
) -> list[dict]:
    """For each value of ``field``: the built-in types' all-scripted and Down One goal rates
    (``episodes`` per type, on ``seed``) and their means."""
    config = HFOConfig.preset(preset)
    rows = []
    for value in values:
        defense = preset_defense(config, {**(fixed or {}), field: value})
        start = time.perf_counter()
        rates = goal_rates_with_down_one(config, tuple(STYLES), episodes, seed, defense)
        scripted, down_one = rates["scripted"], rates["down_one"]
        rows.append(
            {
                field: value,
                "scripted": dict(zip(STYLES, (round(r, 3) for r in scripted))),
                "scripted_mean": round(sum(scripted) / len(scripted), 3),
                "down_one": dict(zip(STYLES, (round(r, 3) for r in down_one))),
                "down_one_mean": round(sum(down_one) / len(down_one), 3),
                "seconds": round(time.perf_counter() - start, 1),
            }
        )
    return rows


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="limited")
    parser.add_argument("--field", default="dash_power")
    parser.add_argument("--values", nargs="+", type=float, required=True)
    parser.add_argument("--episodes", type=int, default=600, help="per type")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    fixed = parse_fields(args.set)
    for row in sweep(args.preset, args.field, args.values, args.episodes, args.seed, fixed):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
