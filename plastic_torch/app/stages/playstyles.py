"""``plastic playstyles``: what each library policy does with each library type.

Every row of the cross-play (each per-type policy, the combined policy, random legal actions and
the heuristic) plays ``[playstyles] episodes`` episodes with each type
(:mod:`envs.hfo.tools.play_style`). Per policy and type: the scoring rate, the share of the goals
the agent scored itself, and its decisions by option. ``playstyles.json`` holds every cell;
``playstyles.md`` the rates with those shares, and each policy's options over all types, on the
ball (per episode and as shares) and off it.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDictBase

from envs.hfo.tools.play_style import PlayStyle, play_episodes
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.crossplay import actors
from plastic_torch.app.task import env_factory, load_library, task_spec
from plastic_torch.files import atomic_write_text, check_writable
from plastic_torch.markdown import markdown_table

__all__ = ["on_decisions", "playstyles_markdown", "run"]

#: Episodes of one policy and type stepped together (fewer when fewer are asked for).
SLOTS = 125


def on_decisions(actor: Callable[[TensorDictBase], torch.Tensor]) -> Callable:
    """A policy over the whole batch from an actor of the deciding episodes' rows (a cross-play
    row: ``td [K] -> actions [K]``); the other episodes' actions are not read."""

    def policy(td: TensorDictBase) -> TensorDictBase:
        action = torch.zeros(td.batch_size[0], dtype=torch.long, device=td.device)
        rows = td.get("decision").reshape(-1).nonzero().squeeze(1)
        if rows.numel():
            action[rows] = actor(td[rows]).to(action.device)
        return td.set("action", action)

    return policy


def _pooled_shares(style: PlayStyle) -> tuple[torch.Tensor, torch.Tensor]:
    """The policy's on-ball and off-ball option shares over all types' decisions."""
    total = style.decisions.sum(dim=0).double()  # [A]
    on, off = total[: style.num_on_ball], total[style.num_on_ball :]
    return on / on.sum().clamp(min=1), off / off.sum().clamp(min=1)


def playstyles_markdown(styles: dict[str, PlayStyle], episodes: int) -> str:
    """The report: rates and the agent's share of the goals per cell, then each policy's
    options over all types."""
    first = next(iter(styles.values()))
    types, names, n_on = first.types, first.options, first.num_on_ball
    rates = [
        [name]
        + [
            f"{int(s.goals[t]) / s.episodes:.3f} ({float(s.own_share[t]):.2f})"
            for t in range(len(types))
        ]
        for name, s in styles.items()
    ]
    on_rows, off_rows = [], []
    for name, s in styles.items():
        on, off = _pooled_shares(s)
        per_episode = float(s.decisions[:, :n_on].sum()) / (s.episodes * len(types))
        on_rows.append([name, f"{per_episode:.2f}", *(f"{v:.2f}" for v in on.tolist())])
        off_rows.append([name, *(f"{v:.2f}" for v in off.tolist())])
    return "\n".join(
        [
            "# Play styles: what each policy (row) does with each teammate type\n",
            f"{episodes} episodes per policy and type. Each cell: the fraction that scored and, "
            "in brackets, the share of those goals the agent scored itself (it was the last "
            "player with the ball in reach).\n",
            markdown_table(["policy", *types], rates),
            "On the ball, over all types: the agent's on-ball decisions per episode, and each "
            "option's share of them.\n",
            markdown_table(["policy", "per episode", *names[:n_on]], on_rows),
            "Off the ball, over all types: each move's share of the off-ball decisions.\n",
            markdown_table(["policy", *names[n_on:]], off_rows),
        ]
    )


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """``[playstyles] episodes`` per policy and type -> ``playstyles.{json,md}`` in the results
    folder."""
    spec = task_spec(exp)
    episodes = exp.playstyles.episodes
    out = check_writable(run_dir.results(exp.evaluate.results))
    with run_dir.stage(exp, "playstyles", spec.env_version, exp.evaluate.results) as record:
        library = load_library(exp, run_dir.library(), spec)
        started = time.perf_counter()
        types = list(library.names)
        slots = min(episodes, SLOTS)
        kinds = torch.arange(len(types)).repeat_interleave(slots)  # [B] each slot's type
        make = env_factory(exp, types)
        styles = {}
        for i, (name, actor) in enumerate(actors(exp, spec, library).items()):
            env = make(derive_seed(exp.seed, "playstyles.env", i), kinds.numel(), kinds)
            styles[name] = play_episodes(env, on_decisions(actor), types, episodes)
        seconds = time.perf_counter() - started
    data = {
        "meta": {"seed": exp.seed, "experiment": exp.name, "episodes": episodes}
        | {"seconds": seconds, "provenance": record},
        "styles": {name: s.to_json() for name, s in styles.items()},
    }
    atomic_write_text(out / "playstyles.json", json.dumps(data, indent=1))
    table = atomic_write_text(out / "playstyles.md", playstyles_markdown(styles, episodes))
    print(f"play styles in {seconds:.0f} s\ntable: {table}")
    return table
