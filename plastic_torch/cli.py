"""The ``plastic`` command line: ``plastic <command> [options]``.

Commands (each prints where its outputs went):

* ``bench``  -- simulator throughput and memory, one JSON object of records;
* ``render`` -- a PNG of a start state and an animated replay (GIF + HTML) of one episode;
* ``behaviors`` -- the behaviour report of the teammate zoo (a markdown table);
* ``soak``   -- a long all-scripted run checked every cycle for NaN, bounds and memory growth;
* ``sanity`` -- scoring rates of random and heuristic ad hoc agents, Down One, scripted teams;
* ``collect`` / ``train`` / ``evaluate`` / ``crossplay`` / ``heldout`` / ``reproduce`` -- the
  experiment stages (``plastic_torch.stages``);
* ``demo``   -- what ``make demo`` runs: ``reproduce`` on the smoke budget, then replays.

Configs: ``--config configs/limited.toml`` (or ``--preset limited``), then ``--set hfo.key=value``
for any field. The CLI (this module and ``stages``) is the only part of ``plastic_torch`` that
imports ``envs``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from plastic_torch.config_overrides import apply_overrides
from plastic_torch.stages import (
    RUNS,
    cmd_capacity,
    cmd_collect,
    cmd_crossplay,
    cmd_evaluate,
    cmd_heldout,
    cmd_reproduce,
    cmd_train,
)


def _config_doc(args: argparse.Namespace) -> dict:
    """The ``--config`` document (the ``--preset``'s when none) with ``--set`` applied."""
    from envs.hfo.params import load_toml

    doc = load_toml(args.config) if args.config else {"hfo": {"preset": args.preset}}
    return apply_overrides(doc, args.set or [])


def _hfo_config(args: argparse.Namespace):
    from envs.hfo.params import HFOConfig

    doc = _config_doc(args)
    return HFOConfig.from_dict(doc.get("hfo", {}), where=str(args.config or args.preset))


def _device(args: argparse.Namespace) -> str:
    """``--device``, else the config's top-level ``device`` (after ``--set``), else cpu."""
    from plastic_torch.experiment import check_device

    return check_device(str(args.device or _config_doc(args).get("device", "cpu")))


def _add_config_args(parser: argparse.ArgumentParser, device: bool = True) -> None:
    parser.add_argument("--config", type=Path, help="a TOML experiment config (configs/*.toml)")
    parser.add_argument("--preset", default="limited", help="HFO preset when no --config is given")
    parser.add_argument(
        "--set", action="append", metavar="TABLE.KEY=VALUE", help="override a config field"
    )
    if device:
        parser.add_argument(
            "--device",
            default=None,
            help="cpu, cuda, cuda:1, ...: where the command runs (beats the config's device)",
        )


def cmd_bench(args: argparse.Namespace) -> None:
    from envs.hfo.tools.bench import SCENARIOS, compare_records, run_suite

    names = args.name or sorted(SCENARIOS)
    sizes = tuple(args.num_envs)
    if args.against:
        comparisons = [
            compare_records(name, args.against, size, args.device, args.rounds, args.seconds)
            for name in names
            for size in sizes
        ]
        text = json.dumps({"comparisons": [c.__dict__ for c in comparisons]}, indent=1)
    else:
        records = run_suite(names, sizes, args.device, args.seconds, isolate=not args.in_process)
        text = json.dumps({"records": records}, indent=1)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
        print(f"wrote {args.out}", file=sys.stderr)


def cmd_render(args: argparse.Namespace) -> Path:
    import torch

    from envs.hfo.behaviors import STYLES
    from envs.hfo.behaviors.team import ScriptedPolicy, ScriptedTeam
    from envs.hfo.referee import sample_start
    from envs.hfo.render import replay_episode, save_png

    config = _hfo_config(args)
    name = args.config.stem if args.config else args.preset
    out = args.out or RUNS / "render" / f"{name}__{args.seed}"
    out.mkdir(parents=True, exist_ok=True)
    png = save_png(
        sample_start(config, 1, torch.Generator().manual_seed(args.seed)), out / "start.png"
    )
    print(f"start state: {png}")
    types = list(STYLES) if args.teammate == "all" else [args.teammate]
    for teammate in types:
        policy = None
        if teammate != "random":
            team = ScriptedTeam(config, [teammate])
            policy = ScriptedPolicy(team, 0)
        replay = replay_episode(config, policy=policy, seed=args.seed, max_cycles=args.max_cycles)
        stem = out / teammate
        replay.save_png(stem.with_suffix(".png"), t=len(replay) // 2)
        gif = replay.save_gif(stem.with_suffix(".gif")) if args.gif else None
        html = replay.save_html(stem.with_suffix(".html"), title=f"{name}: {teammate}")
        from envs.hfo.state import Status

        status = Status(int(replay.final_status)).name
        print(
            f"{teammate:13s} {len(replay):4d} frames, {status:20s} {html}"
            + (f" {gif}" if gif else "")
        )
    return out


def cmd_behaviors(args: argparse.Namespace) -> None:
    from envs.hfo.tools.behavior_report import behavior_report

    config = _hfo_config(args)
    name = args.config.stem if args.config else args.preset
    report = behavior_report(config, episodes=args.episodes, seed=args.seed, device=_device(args))
    report.preset = name
    out = args.out or RUNS / "behaviors" / f"{name}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report.to_markdown())
    print(report.to_markdown())
    print(f"wrote {out}")


def cmd_sanity(args: argparse.Namespace) -> None:
    from envs.hfo.tools.sanity import scoring_rates

    rates = scoring_rates(args.preset, args.episodes, args.seed, args.device)
    lines = [
        f"Scoring rates, preset `{args.preset}`, {args.episodes} episodes each, seed {args.seed}:",
        "",
        "| who plays | goal | ± s.e. | captured | out of bounds | out of time | decisions/ep |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, r in rates.items():
        if not r:
            continue
        lines.append(
            f"| {name} | {r['goal']:.3f} | {r['goal_se']:.3f} | {r['captured']:.3f} | "
            f"{r['out_of_bounds']:.3f} | {r['out_of_time']:.3f} | "
            f"{r.get('decisions_per_episode', float('nan')):.1f} |"
        )
    text = "\n".join(lines) + "\n"
    out = args.out or RUNS / "sanity" / f"{args.preset}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text + f"wrote {out}")


def cmd_demo(args: argparse.Namespace) -> None:
    """The smoke budget of the limited preset end to end, then a replay per teammate type."""
    started = time.perf_counter()
    print("== plastic demo: collect -> train -> evaluate -> cross-play, configs/smoke.toml ==")
    args.config, args.set, args.types = Path("configs/smoke.toml"), [], None
    args.trials, args.episodes, args.cross_play_episodes = 100, 5, 100
    args.methods = "plastic,correct,random,combined,bandit,down_one"
    out = cmd_reproduce(args)
    args.preset, args.max_cycles, args.config = "limited", None, None
    args.out, args.teammate, args.gif = RUNS / "demo", "all", False
    cmd_render(args)
    print(f"\ndone in {time.perf_counter() - started:.0f} s")
    print(f"table:      {out / 'table.md'}\nfigure:     {out / 'fraction_scored.png'}")
    print(f"cross-play: {out / 'crossplay.md'}, {out / 'crossplay.png'}")
    print(f"replays:    {RUNS / 'demo'}/<type>.html")


def cmd_soak(args: argparse.Namespace) -> dict:
    from tqdm import tqdm

    from envs.hfo.tools.soak import soak

    config = _hfo_config(args)
    with tqdm(total=args.episodes, unit="ep", disable=None, mininterval=5) as bar:
        record = soak(
            config,
            args.episodes,
            args.num_envs,
            args.seed,
            _device(args),
            progress=bar.update,
        )
    text = json.dumps(record, indent=1)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
        print(f"wrote {args.out}", file=sys.stderr)
    return record


def _add_eval_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=25, help="episodes per trial")
    parser.add_argument(
        "--methods",
        default="plastic,correct,random,combined,bandit,down_one",
        help="comma-separated selectors (registered names) and down_one",
    )
    parser.add_argument(
        "--cross-play-episodes",
        type=int,
        default=1000,
        help="episodes per cell of the cross-play matrix (reproduce: 0 skips it)",
    )
    parser.add_argument(
        "--results",
        default="results",
        help="output folder inside runs/<name>__<seed>/ (another name keeps earlier results)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plastic", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="simulator throughput benchmarks (JSON)")
    bench.add_argument("--name", action="append", help="a benchmark name (repeatable)")
    bench.add_argument("--num-envs", type=int, nargs="+", default=[256, 1024, 4096])
    bench.add_argument("--device", default="cpu")
    bench.add_argument("--seconds", type=float, default=3.0, help="measuring time per record")
    bench.add_argument("--in-process", action="store_true", help="no subprocess per record")
    bench.add_argument(
        "--against",
        metavar="BASELINE",
        help="measure each --name against this one, alternately in one process (ratio)",
    )
    bench.add_argument("--rounds", type=int, default=10, help="rounds of --against")
    bench.add_argument("--out", type=Path, help="also write the JSON here")
    bench.set_defaults(func=cmd_bench)

    render = sub.add_parser("render", help="PNG of a start state and a replay of one episode")
    _add_config_args(render, device=False)  # replays are drawn on the CPU
    render.add_argument("--seed", type=int, default=0)
    render.add_argument("--max-cycles", type=int, default=None)
    render.add_argument("--out", type=Path, default=None, help="output folder")
    render.add_argument(
        "--teammate", default="all", help="a teammate type, 'all' (each style) or 'random' commands"
    )
    render.add_argument("--gif", action="store_true", help="also write animated GIFs")
    render.set_defaults(func=cmd_render)

    behaviors = sub.add_parser("behaviors", help="how each teammate type plays (a table)")
    _add_config_args(behaviors)
    behaviors.add_argument("--episodes", type=int, default=2000, help="episodes per type")
    behaviors.add_argument("--seed", type=int, default=0)
    behaviors.add_argument("--out", type=Path, default=None, help="the markdown table's path")
    behaviors.set_defaults(func=cmd_behaviors)

    sanity = sub.add_parser("sanity", help="scoring rates of random / heuristic agents, Down One")
    sanity.add_argument("--preset", default="limited")
    sanity.add_argument("--episodes", type=int, default=2000)
    sanity.add_argument("--seed", type=int, default=0)
    sanity.add_argument("--device", default="cpu")
    sanity.add_argument("--out", type=Path, default=None)
    sanity.set_defaults(func=cmd_sanity)

    soak = sub.add_parser("soak", help="a long all-scripted run checked for NaN, bounds, memory")
    _add_config_args(soak)
    soak.add_argument("--episodes", type=int, default=1_000_000)
    soak.add_argument("--num-envs", type=int, default=4096)
    soak.add_argument("--seed", type=int, default=0)
    soak.add_argument("--out", type=Path, default=None, help="also write the JSON record here")
    soak.set_defaults(func=cmd_soak)

    collect = sub.add_parser("collect", help="exploration data, N episodes per teammate type")
    _add_config_args(collect)
    collect.add_argument(
        "--types", default=None, help="comma-separated teammate types (default: all)"
    )
    collect.set_defaults(func=cmd_collect)

    train = sub.add_parser("train", help="FQI policies + teammate models -> a policy library")
    _add_config_args(train)
    train.set_defaults(func=cmd_train)

    evaluate = sub.add_parser("evaluate", help="the paper's protocol: trials x episodes per method")
    _add_config_args(evaluate)
    _add_eval_args(evaluate)
    evaluate.set_defaults(func=cmd_evaluate)

    crossplay = sub.add_parser("crossplay", help="each library policy with each teammate type")
    _add_config_args(crossplay)
    _add_eval_args(crossplay)
    crossplay.set_defaults(func=cmd_crossplay)

    heldout = sub.add_parser("heldout", help="PLASTIC and baselines with types not in the library")
    _add_config_args(heldout)
    _add_eval_args(heldout)
    heldout.add_argument("--heldout-types", type=int, default=7, help="sampled styles to draw")
    heldout.set_defaults(func=cmd_heldout)

    capacity = sub.add_parser("capacity", help="teammate-model capacity: speed and accuracy")
    _add_config_args(capacity)
    capacity.add_argument("--capacities", default="2000,10000,50000,200000")
    capacity.add_argument("--test-episodes", type=int, default=500, help="held out per type")
    capacity.add_argument("--results", default="results", help="output folder in the run folder")
    capacity.set_defaults(func=cmd_capacity)

    reproduce = sub.add_parser("reproduce", help="collect -> train -> evaluate -> report")
    _add_config_args(reproduce)
    _add_eval_args(reproduce)
    reproduce.add_argument("--types", default=None, help=argparse.SUPPRESS)
    reproduce.set_defaults(func=cmd_reproduce)

    demo = sub.add_parser("demo", help="what `make demo` runs")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> None:
    from envs.hfo.params import ConfigError

    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (ConfigError, ValueError, KeyError) as err:
        print(f"plastic {args.command}: error: {err}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
