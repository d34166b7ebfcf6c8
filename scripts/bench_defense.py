"""What a defense setting costs: ``sim/<preset>/scripted`` against the same all-scripted match
with some :class:`~envs.hfo.behaviors.DefenseStyle` fields of the preset's defense changed,
alternately in one process (``envs.hfo.tools.bench.compare_records``: the ratio is the preset's
cycles/s over the changed defense's). Usage::

    PYTHONPATH=. python scripts/bench_defense.py goalie_scheme=guard [--presets limited full]
        [--num-envs 4096] [--rounds 12] [--seconds 2]

Values are parsed as TOML values (``dash_power=100.0``, ``goalie_scheme="guard"`` or bare
``goalie_scheme=guard`` for a string).
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import torch

from envs.hfo.behaviors.team import preset_defense
from envs.hfo.params import HFOConfig
from envs.hfo.tools import bench
from envs.hfo.tools.calibrate import parse_fields


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fields", nargs="+", help="FIELD=VALUE of DefenseStyle")
    parser.add_argument("--presets", nargs="+", default=["limited", "full"])
    parser.add_argument("--num-envs", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    fields = parse_fields(args.fields)
    torch.set_num_threads(1)
    for preset in args.presets:
        name = f"sim/{preset}/scripted_changed"
        defense = preset_defense(HFOConfig.preset(preset), fields)
        bench.SCENARIOS[name] = bench.scripted_scenario(preset, defense)
        result = bench.compare_records(
            f"sim/{preset}/scripted", name, args.num_envs, rounds=args.rounds, seconds=args.seconds
        )
        print(json.dumps({"fields": fields, **dataclasses.asdict(result)}), flush=True)


if __name__ == "__main__":
    main()
