"""Seeded-rollout digests: both presets, both env modes, and all-scripted matches.

A refactor or speed-up must leave every digest unchanged (the env version does not change);
a change of behaviour changes them and bumps ``ENV_VERSION``. Usage:

    PYTHONPATH=. python scripts/rollout_digest.py [--out FILE] [--styles v5]

``--styles v5`` plays the v5 zoo (``STYLES_V5``) instead of today's: a change to the offense
that adds conventions must leave those digests as they were under v5.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import torch

from envs.hfo.behaviors import STYLES, STYLES_V5, ScriptedMatch, ScriptedTeam
from envs.hfo.env import make_env
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import RandomLegalPolicy


def _update(digest, td) -> None:
    """Every leaf of a tensordict, in key order, into ``digest``."""
    for key in sorted(td.keys(include_nested=True, leaves_only=True), key=str):
        digest.update(str(key).encode())
        digest.update(td.get(key).detach().cpu().contiguous().numpy().tobytes())


def env_digest(preset: str, mode: str, styles: dict, steps: int = 60, num_envs: int = 48) -> str:
    """Random legal decisions in the env (seed 3, policy seed 5): every step's tensordict."""
    env = make_env(preset, num_envs=num_envs, seed=3, mode=mode, teammates=list(styles.values()))
    policy = RandomLegalPolicy(5)
    digest = hashlib.sha256()
    td = env.reset()
    for _ in range(steps):
        td = env.step(policy(td))
        _update(digest, td)
        td = env.step_mdp(td)
    return digest.hexdigest()


def match_digest(preset: str, styles: dict, cycles: int = 400, num_envs: int = 64) -> str:
    """All-scripted play, the seven types spread over the batch (seed 7): every cycle's state."""
    config = HFOConfig.preset(preset)
    team = ScriptedTeam(config, list(styles.values()))
    match = ScriptedMatch(config, team, torch.arange(num_envs) % len(styles), num_envs, seed=7)
    digest = hashlib.sha256()
    for _ in range(cycles):
        match.step()
        s = match.sim.state
        for t in (s.ball_pos, s.ball_vel, s.player_pos, s.player_vel, s.status):
            digest.update(t.contiguous().numpy().tobytes())
    return digest.hexdigest()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="also write the digests here (JSON)")
    parser.add_argument("--styles", choices=("zoo", "v5"), default="zoo")
    args = parser.parse_args()
    styles = STYLES_V5 if args.styles == "v5" else STYLES
    torch.set_num_threads(1)
    digests = {}
    for preset in ("limited", "full"):
        for mode in ("sync", "async"):
            digests[f"env/{preset}/{mode}"] = env_digest(preset, mode, styles)
        digests[f"match/{preset}"] = match_digest(preset, styles)
    text = json.dumps(digests, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
