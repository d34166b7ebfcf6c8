"""Seeded-rollout digests: both presets, both env modes, and all-scripted matches.

A refactor or speed-up must leave every digest unchanged (the env version does not change);
a change of behaviour changes them and bumps ``ENV_VERSION``. Usage:

    PYTHONPATH=. python scripts/rollout_digest.py [--out FILE]
"""

import hashlib
import json
import sys

import torch

torch.set_num_threads(1)
from envs.hfo.behaviors import ScriptedMatch, ScriptedTeam
from envs.hfo.env import make_env
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import RandomLegalPolicy


def h_td(h, td):
    for key in sorted(td.keys(include_nested=True, leaves_only=True), key=str):
        t = td.get(key)
        h.update(str(key).encode())
        h.update(t.detach().cpu().contiguous().numpy().tobytes())


def env_digest(preset, mode, steps=60, n=48):
    env = make_env(preset, num_envs=n, seed=3, mode=mode)
    pol = RandomLegalPolicy(5)
    h = hashlib.sha256()
    td = env.reset()
    for _ in range(steps):
        td = pol(td)
        td = env.step(td)
        h_td(h, td)
        td = env.step_mdp(td) if hasattr(env, "step_mdp") else td["next"]
    return h.hexdigest()


def match_digest(preset, cycles=400, n=64):
    config = HFOConfig.preset(preset)
    from envs.hfo.behaviors import STYLES

    team = ScriptedTeam(config, list(STYLES))
    types = torch.arange(n) % len(STYLES)
    m = ScriptedMatch(config, team, types, n, seed=7)
    h = hashlib.sha256()
    for _ in range(cycles):
        m.step()
        s = m.sim.state
        for t in (s.ball_pos, s.ball_vel, s.player_pos, s.player_vel, s.status):
            h.update(t.contiguous().numpy().tobytes())
    return h.hexdigest()


out = {}
for preset in ("limited", "full"):
    for mode in ("sync", "async"):
        out[f"env/{preset}/{mode}"] = env_digest(preset, mode)
    out[f"match/{preset}"] = match_digest(preset)
print(json.dumps(out, indent=1))
if len(sys.argv) > 2 and sys.argv[1] == "--out":
    open(sys.argv[2], "w").write(json.dumps(out, indent=1) + "\n")
