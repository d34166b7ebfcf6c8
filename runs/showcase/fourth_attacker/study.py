"""Why a fourth attacker does not help the scripted teams in full HFO: the README's study.

This is a research script, not part of the package: each variant patches the source of one of
the offense's functions (or the ``zonal`` defense's dash power) in this process only, then
plays all-scripted teams of the seven types and prints one JSON line of goal rates and end
statuses per team size. The patches are written against env ``v4``'s code; an ``AssertionError``
naming a patch means the code it patches has changed.

    .venv/bin/python runs/showcase/fourth_attacker/study.py base
    .venv/bin/python runs/showcase/fourth_attacker/study.py pass_gains --zonal-power 85 \
        --sizes 4v5,3v5

Results of 2026-12-17 (seed 1, 1,000 episodes per type): ``results.jsonl`` beside this file.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import time

import torch

import envs.hfo.behaviors.defense as defense
import envs.hfo.behaviors.offense as offense
import envs.hfo.behaviors.team as team_module
from envs.hfo.behaviors import STYLES, ScriptedMatch, ScriptedTeam
from envs.hfo.params import HFOConfig
from envs.hfo.state import Status

_SAFE_PASS = (
    '    can_pass_to &= (pass_margin <= -_param(style, "pass_safety")[:, None])'
    " & (pass_dist > 3.0)\n"
)
_PRESSURE_PASS = "    intent = torch.where(can_pass & pressed, int(Intent.PASS), intent)\n"
_IS_ME = "    is_me = torch.arange(n_off, device=dev)[None] == p[:, None]"
_NOT_TO_4TH = (
    "    is_me = (torch.arange(n_off, device=dev)[None] == p[:, None])"
    " | (torch.arange(n_off, device=dev)[None] == 3)"
)
_QUICKEST = "    quickest = cycles.argmin(dim=1)  # [B]"
_QUICKEST_NOT_4TH = "    quickest = cycles[:, :3].argmin(dim=1)  # [B]"
_POSITIONS = "    goal_to = _positions(state, params, server)  # [B, n_off, 2]"
_CLAMP = (
    "    x = x.clamp(1.0, server.goal_line_x - 3.0)\n"
    "    y = y.clamp(-half_wid + 1.0, half_wid - 1.0)"
)

#: variant -> [(function of envs.hfo.behaviors.offense, old source text, new source text)]
VARIANTS: dict[str, list[tuple[str, str, str]]] = {
    "base": [],
    # pressed holders dribble when they can (the pass-under-pressure priority removed)
    "no_pressure_pass": [("_decide", _PRESSURE_PASS, "")],
    # every type passes forward only (as wing_play and long_ball do)
    "forward_all": [
        ("_decide", '| (\n        _param(style, "forward_only")[:, None] < 0.5\n    )', "")
    ],
    # the pass-under-pressure priority only when the chosen pass goes forward
    "pressure_pass_forward": [
        (
            "_decide",
            _PRESSURE_PASS,
            "    fwd = lead.gather(1, best_pass[:, None, None].expand(-1, 1, 2))[:, 0, 0]"
            " >= me[:, 0] - 1.0\n"
            "    intent = torch.where(can_pass & pressed & fwd, int(Intent.PASS), intent)\n",
        )
    ],
    # every pass must end at least 1 m nearer the goal than the ball is
    "pass_gains": [
        (
            "_decide",
            _SAFE_PASS,
            _SAFE_PASS + "    can_pass_to &= vec_norm(torch.tensor([server.goal_line_x, 0.0], "
            "device=dev) - lead) < goal_dist[:, None] - 1.0\n",
        )
    ],
    # holders never pass
    "no_passes": [
        ("_decide", _SAFE_PASS, _SAFE_PASS + "    can_pass_to &= False\n"),
        (
            "_decide",
            "    any_pass = torch.where(is_me | ~forward_ok | ~pass_inside, math.inf,"
            " pass_margin).min(dim=1)",
            "    any_pass = torch.where(torch.ones_like(is_me), math.inf, pass_margin).min(dim=1)",
        ),
    ],
    # a position beyond the touchline moves ahead instead of being clamped onto it
    "overflow_ahead": [
        (
            "_positions",
            _CLAMP,
            "    over = (y.abs() - (half_wid - 1.0)).clamp_min(0.0)\n"
            "    x = (x + over).clamp(1.0, server.goal_line_x - 3.0)\n"
            "    y = y.clamp(-half_wid + 1.0, half_wid - 1.0)",
        )
    ],
    # 4v5 only: attacker 3 is never passed to (it still positions and chases)
    "never_passed_to_4th": [("_decide", _IS_ME, _NOT_TO_4TH)],
    # 4v5 only: attacker 3 is never passed to and never the chaser (it still positions)
    "no_passes_to_4th": [
        ("_decide", _IS_ME, _NOT_TO_4TH),
        ("style_offense", _QUICKEST, _QUICKEST_NOT_4TH),
    ],
    # 4v5 only: ... and it stands in a far corner (3v5 plus a bystander)
    "bystander": [
        ("_decide", _IS_ME, _NOT_TO_4TH),
        ("style_offense", _QUICKEST, _QUICKEST_NOT_4TH),
        (
            "style_offense",
            _POSITIONS,
            _POSITIONS + "\n    goal_to = goal_to.clone()\n"
            "    goal_to[:, 3] = torch.tensor([2.0, -32.0], device=dev)",
        ),
    ],
}
SIZES = {"4v5": ("full", 4), "3v5": ("full", 3), "2v2": ("limited", 2)}


def apply(variant: str, zonal_power: float | None) -> None:
    """Patch this process's offense functions (and the ``zonal`` dash power) for ``variant``."""
    sources: dict[str, str] = {}
    for function, old, new in VARIANTS[variant]:
        source = sources.get(function) or inspect.getsource(getattr(offense, function))
        if old not in source:
            raise AssertionError(f"{variant}: the code this patch expects in {function} is gone")
        sources[function] = source.replace(old, new)
    for function, source in sources.items():
        exec(compile(source, f"<{variant}:{function}>", "exec"), offense.__dict__)
    team_module.style_offense = offense.style_offense  # the team imported it by name
    if zonal_power is not None:
        zonal = defense.DEFENSES["zonal"]
        defense.DEFENSES["zonal"] = dataclasses.replace(zonal, dash_power=zonal_power)


def play(size: str, episodes_per_type: int, seed: int) -> dict:
    """Goal rate (overall and per type) and end statuses of all-scripted teams of ``size``."""
    preset, num_offense = SIZES[size]
    config = HFOConfig.preset(preset, num_offense=num_offense)
    names = list(STYLES)
    batch = episodes_per_type * len(names)
    types = torch.arange(batch) % len(names)
    match = ScriptedMatch(
        config, ScriptedTeam(config, tuple(STYLES)), types, batch, seed=seed, autoreset=False
    )
    while not bool(match.state.done.all()):
        match.step()
    status = match.state.status
    goal = (status == Status.GOAL).float()
    return {
        "goal": round(goal.mean().item(), 3),
        "status": {
            Status(k).name: round((status == k).float().mean().item(), 3) for k in (1, 2, 3, 4)
        },
        "per_type": {
            name: round(goal[types == i].mean().item(), 3) for i, name in enumerate(names)
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("variant", choices=sorted(VARIANTS))
    parser.add_argument("--zonal-power", type=float, default=None)
    parser.add_argument("--sizes", default="4v5,3v5,2v2")
    parser.add_argument("--episodes", type=int, default=1000, help="per teammate type")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    apply(args.variant, args.zonal_power)
    start = time.time()
    results = {size: play(size, args.episodes, args.seed) for size in args.sizes.split(",")}
    record = {
        "variant": args.variant,
        "zonal_power": args.zonal_power,
        "episodes_per_type": args.episodes,
        "seed": args.seed,
        "seconds": round(time.time() - start),
        **results,
    }
    print(json.dumps(record))


if __name__ == "__main__":
    main()
