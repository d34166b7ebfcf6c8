"""The ``plastic`` commands over the simulator alone: bench, render, behaviors, sanity, soak,
and demo (the smoke experiment end to end, then replays). Each reads its own table of the
experiment config (``[bench]``, ``[render]``, ...)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from plastic_torch.app.config import ExperimentConfig, load_experiment
from plastic_torch.app.run_dir import RUNS, RunDir

__all__ = ["TOOLS", "demo"]

SMOKE = Path("configs/smoke.toml")


def _write(text: str, out: str | Path | None) -> None:
    if out:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
        print(f"wrote {out}", file=sys.stderr)


def bench(exp: ExperimentConfig) -> None:
    from envs.hfo.tools.bench import SCENARIOS, compare_records, run_suite

    s = exp.bench
    names = list(s.name or sorted(SCENARIOS))
    if s.against:
        comparisons = [
            compare_records(name, s.against, size, exp.device, s.rounds, s.seconds)
            for name in names
            for size in s.num_envs
        ]
        text = json.dumps({"comparisons": [c.__dict__ for c in comparisons]}, indent=1)
    else:
        records = run_suite(names, s.num_envs, exp.device, s.seconds, isolate=not s.in_process)
        text = json.dumps({"records": records}, indent=1)
    print(text)
    _write(text, s.out)


def render(exp: ExperimentConfig) -> Path:
    import torch

    from envs.hfo.behaviors import STYLES
    from envs.hfo.behaviors.team import ScriptedPolicy, ScriptedTeam
    from envs.hfo.referee import sample_start
    from envs.hfo.render import replay_episode, save_png
    from envs.hfo.state import Status

    s, config = exp.render, exp.hfo_config()
    out = Path(s.out) if s.out else RUNS / "render" / f"{exp.name}__{s.seed}"
    out.mkdir(parents=True, exist_ok=True)
    start = sample_start(config, 1, torch.Generator().manual_seed(s.seed))
    print(f"start state: {save_png(start, out / 'start.png')}")
    for teammate in list(STYLES) if s.teammate == "all" else [s.teammate]:
        policy = None
        if teammate != "random":
            policy = ScriptedPolicy(ScriptedTeam(config, [teammate]), 0)
        replay = replay_episode(config, policy=policy, seed=s.seed, max_cycles=s.max_cycles)
        stem = out / teammate
        replay.save_png(stem.with_suffix(".png"), t=len(replay) // 2)
        gif = replay.save_gif(stem.with_suffix(".gif")) if s.gif else None
        html = replay.save_html(stem.with_suffix(".html"), title=f"{exp.name}: {teammate}")
        status = Status(int(replay.final_status)).name
        print(
            f"{teammate:13s} {len(replay):4d} frames, {status:20s} {html}"
            + (f" {gif}" if gif else "")
        )
    return out


def behaviors(exp: ExperimentConfig) -> Path:
    """The behaviour report of the configured teammate types (``[env] teammates``), or of the
    team without role 0 (``[behaviors] down_one``)."""
    from envs.hfo.tools.behavior_report import behavior_report

    s = exp.behaviors
    report = behavior_report(
        exp.hfo_config(),
        s.episodes,
        tuple(exp.env.teammates),
        s.seed,
        exp.device,
        down_one=s.down_one,
    )
    report.preset = exp.name
    stem = f"{exp.name}_down_one" if s.down_one else exp.name
    out = Path(s.out) if s.out else RUNS / "behaviors" / f"{stem}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report.to_markdown())
    print(report.to_markdown())
    print(f"wrote {out}")
    return out


def _report(text: str, data: dict, out: str | None, default: Path) -> Path:
    """Write a report's markdown (and its JSON beside it) and print it."""
    import json

    out_path = Path(out) if out else default
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(text)
    out_path.with_suffix(".json").write_text(json.dumps(data, indent=1) + "\n")
    print(text)
    print(f"wrote {out_path} and {out_path.with_suffix('.json').name}")
    return out_path


def responses(exp: ExperimentConfig) -> Path:
    """The best-response table (or the role-swap table) of the configured teammate types."""
    from envs.hfo.tools.best_response import best_response_table, role_swap_table

    s, types = exp.responses, tuple(exp.env.teammates)
    if s.role_swap:
        table = role_swap_table(exp.preset, s.episodes, types, s.seed, exp.device)
    else:
        table = best_response_table(
            exp.preset,
            s.episodes,
            types,
            seed=s.seed,
            device=exp.device,
            progress=lambda r: print(f"  {r} done"),
        )
    name = "role_swap" if s.role_swap else "responses"
    return _report(table.to_markdown(), table.to_json(), s.out, RUNS / name / f"{exp.name}.md")


def identify(exp: ExperimentConfig) -> Path:
    """The identifiability of the configured teammate types."""
    from envs.hfo.tools.identify import identifiability

    s = exp.identify
    types = tuple(exp.env.teammates)
    result = identifiability(
        exp.preset, s.episodes, types, s.seed, s.agent, exp.device, s.train_episodes
    )
    default = RUNS / "identify" / f"{exp.name}.md"
    return _report(result.to_markdown(), result.to_json(), s.out, default)


def sanity(exp: ExperimentConfig) -> Path:
    from envs.hfo.tools.sanity import scoring_rates
    from plastic_torch.app.reports.sanity import sanity_table

    s = exp.sanity
    rates = scoring_rates(exp.preset, s.episodes, s.seed, exp.device)
    text = sanity_table(rates, exp.preset, s.episodes, s.seed)
    out = Path(s.out) if s.out else RUNS / "sanity" / f"{exp.name}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text + f"wrote {out}")
    return out


def soak(exp: ExperimentConfig) -> dict:
    from tqdm import tqdm

    from envs.hfo.tools.soak import soak as run_soak

    s = exp.soak
    with tqdm(total=s.episodes, unit="ep", disable=None, mininterval=5) as bar:
        record = run_soak(
            exp.hfo_config(), s.episodes, s.num_envs, s.seed, exp.device, progress=bar.update
        )
    text = json.dumps(record, indent=1)
    print(text)
    _write(text, s.out)
    return record


def demo(exp: ExperimentConfig) -> Path:
    """``reproduce`` on ``configs/smoke.toml`` (its ``seed`` from ``exp``), then a replay per
    teammate type into ``runs/demo/``."""
    from plastic_torch.app.stages import reproduce

    started = time.perf_counter()
    print(f"== plastic demo: collect -> train -> evaluate -> cross-play, {SMOKE} ==")
    smoke = load_experiment(SMOKE, values={"seed": exp.seed})
    out = reproduce.run(smoke, RunDir.for_experiment(smoke))
    replays = RUNS / "demo"
    render(load_experiment(None, values={"render.out": str(replays), "render.seed": exp.seed}))
    print(f"\ndone in {time.perf_counter() - started:.0f} s")
    print(f"table:      {out / 'table.md'}\nfigure:     {out / 'fraction_scored.png'}")
    print(f"cross-play: {out / 'crossplay.md'}, {out / 'crossplay.png'}")
    print(f"replays:    {replays}/<type>.html")
    return out


TOOLS = {
    "bench": bench,
    "render": render,
    "behaviors": behaviors,
    "responses": responses,
    "identify": identify,
    "sanity": sanity,
    "soak": soak,
    "demo": demo,
}
