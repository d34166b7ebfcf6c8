"""The experiment stages behind ``plastic collect / train / evaluate / crossplay / heldout /
reproduce``: each reads an experiment config, works in ``runs/<name>__<seed>/`` and resumes or
reuses what an earlier stage wrote there. With ``cli.py``, the only module of ``plastic_torch``
that imports ``envs``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

RUNS = Path("runs")


def _experiment(args: argparse.Namespace):
    from envs.hfo.allocator import tune_allocator
    from plastic_torch.experiment import load_experiment

    tune_allocator()  # keep glibc from returning big buffers (cdist, batches) after each use
    overrides = list(args.set or [])
    if getattr(args, "device", None):  # --device beats the config and --set
        overrides.append(f"device = {json.dumps(args.device)}")
    return load_experiment(args.config, overrides)


def _run_folder(exp) -> Path:
    """Where an experiment's data and library live (the same for every stage, to resume)."""
    return RUNS / f"{exp.name}__{exp.seed}"


def _writer(exp, stage: str):
    """A tensorboard run ``runs/<exp>__<seed>__<time>/`` with the config logged as text."""
    from torch.utils.tensorboard import SummaryWriter

    stamp = time.strftime("%Y%m%d-%H%M%S")
    writer = SummaryWriter(str(RUNS / f"{exp.name}__{exp.seed}__{stamp}_{stage}"))
    writer.add_text("config", "```\n" + json.dumps(exp.to_dict(), indent=1, default=str) + "\n```")
    return writer


def _env_factory(exp, teammates, mode: str = "async"):
    """``make(seed, num_envs, types=None)`` of the experiment's env with ``teammates`` (one type,
    or a list that ``types`` [num_envs] indexes)."""
    from envs.hfo.env import make_env
    from envs.hfo.params import HFOConfig

    config = HFOConfig.from_dict(exp.hfo, where="hfo")
    teammates = teammates if isinstance(teammates, str) else list(teammates)

    def make(seed: int, num_envs: int, types=None):
        return make_env(
            exp.preset,
            num_envs=num_envs,
            seed=seed,
            teammates=teammates,
            teammate_types=types,
            feature_set=exp.env.feature_set,
            config=config,
            off_ball_cycles=exp.env.off_ball_cycles,
            mode=mode,
            device=exp.device,
        )

    return make


def _collect_shard(job: tuple) -> tuple:
    """One shard of exploration data (runs on a worker): ``(exp, type, type index, k)`` ->
    ``(transitions, seconds)``. The policy's seed depends on the type and the shard only, so a
    shard's data is the same on any worker, in any order, after any restart."""
    from envs.hfo.reference_agents import RandomLegalPolicy
    from plastic_torch.collect import play_shard

    exp, teammate, i, k = job
    started = time.perf_counter()
    policy = RandomLegalPolicy(exp.seed * 1_000_003 + 7919 * i + k + 1, exp.device)
    data = play_shard(_env_factory(exp, teammate), policy, exp.collect, k)
    return data, time.perf_counter() - started


def cmd_collect(args: argparse.Namespace) -> Path:
    """The missing shards of every type, on the configured workers, written as they finish."""
    from envs.hfo.env import ENV_VERSION
    from plastic_torch.collect import missing_shards, write_shard
    from plastic_torch.workers import make_pool

    exp = _experiment(args)
    root = _run_folder(exp) / "data"
    types = args.types.split(",") if args.types else list(exp.env.teammates)
    jobs = [
        (exp, teammate, i, k)
        for i, teammate in enumerate(types)
        for k, _ in missing_shards(root / teammate, exp.collect, ENV_VERSION)
    ]
    started = time.perf_counter()
    with make_pool(exp.workers) as pool:
        for (_, teammate, _, k), (data, seconds) in pool.run(_collect_shard, jobs):
            write_shard(root / teammate, exp.collect, k, data, seconds, ENV_VERSION)
            print(
                f"{teammate}: shard {k}, {data.shape[0]} transitions in {seconds:.1f} s "
                f"-> {root / teammate}"
            )
    print(f"collected {len(jobs)} shards in {time.perf_counter() - started:.1f} s -> {root}")
    return root


def _action_set(exp):
    from envs.hfo.actions import ActionSet
    from envs.hfo.params import HFOConfig

    return ActionSet(HFOConfig.from_dict(exp.hfo, where="hfo").num_offense - 1)


def _feature_set(exp) -> str:
    from envs.hfo.features import PRESET_FEATURE_SETS

    return exp.env.feature_set or PRESET_FEATURE_SETS.get(exp.preset, "paper")


def _library_meta(exp):
    from envs.hfo.env import ENV_VERSION
    from envs.hfo.features import num_features
    from plastic_torch.library import LibraryMeta

    actions, feature_set = _action_set(exp), _feature_set(exp)
    return LibraryMeta(
        feature_set=feature_set,
        num_features=num_features(feature_set, actions.num_teammates),
        num_actions=actions.num_actions,
        num_teammates=actions.num_teammates,
        preset=exp.preset,
        extra={"hfo": exp.hfo, "experiment": exp.name, "env_version": ENV_VERSION},
    )


def _combined_subsets(datasets: list, per_type: int | None, seed: int) -> list:
    """Each type's share of the combined policy's data: ``per_type`` transitions drawn without
    replacement (all when None or fewer), the same draws for the same seed and type order."""
    import torch

    generator = torch.Generator().manual_seed(seed)
    return [
        d
        if per_type is None or len(d) <= per_type
        else d[torch.randperm(len(d), generator=generator)[:per_type]]
        for d in datasets
    ]


def cmd_train(args: argparse.Namespace) -> Path:
    import torch

    from envs.hfo.env import ENV_VERSION
    from plastic_torch.collect import load_transitions
    from plastic_torch.library import LibraryEntry, PolicyLibrary
    from plastic_torch.train import fit_policy, fit_teammate_model

    exp = _experiment(args)
    num_actions = _action_set(exp).num_actions
    folder = _run_folder(exp)
    writer = _writer(exp, "train")
    entries, datasets = [], []
    for teammate in exp.env.teammates:
        data = load_transitions(folder / "data" / teammate, ENV_VERSION)
        datasets.append(data)
        started = time.perf_counter()
        q, history = fit_policy(data, exp.q, exp.fqi, num_actions, writer=writer)
        model = fit_teammate_model(data, exp.model)
        info = {
            "transitions": data.shape[0],
            "fqi_seconds": round(time.perf_counter() - started, 1),
            "bellman_residual": history[-1]["bellman_residual"] if history else None,
        }
        entries.append(LibraryEntry(teammate, q, model, info))
        print(f"{teammate}: {data.shape[0]} transitions, fitted in {info['fqi_seconds']} s")
    combined_data = torch.cat(_combined_subsets(datasets, exp.train.combined_per_type, exp.seed))
    q, history = fit_policy(combined_data, exp.q, exp.fqi, num_actions, writer=writer)
    combined = LibraryEntry("combined", q, None, {"transitions": combined_data.shape[0]})
    library = PolicyLibrary(_library_meta(exp), entries, combined=combined)
    out = folder / "library"
    library.save(out)
    writer.close()
    print(f"library of {len(library)} entries (+ combined): {out}")
    return out


def _load_library(exp, folder: str = "library"):
    """The experiment's library, refused (LibraryError) when it does not fit its env."""
    from plastic_torch.library import PolicyLibrary

    library = PolicyLibrary.load(_run_folder(exp) / folder, device=exp.device)
    m = _library_meta(exp)
    library.check_compatible(m.feature_set, m.num_features, m.num_actions, m.num_teammates)
    library.check_env_version(m.extra["env_version"])
    return library


def _down_one(exp, trials: int, episodes: int, seed: int):
    """The team without the ad hoc agent, all scripted: [trials, episodes] scored."""
    import torch

    from envs.hfo.behaviors import ScriptedMatch, ScriptedTeam
    from envs.hfo.params import HFOConfig
    from envs.hfo.state import Status
    from plastic_torch.evaluate import EvalResult

    config = HFOConfig.from_dict(exp.hfo, where="hfo")
    config = HFOConfig.from_dict({**exp.hfo, "num_offense": config.num_offense - 1}, where="hfo")
    team = ScriptedTeam(config, list(exp.env.teammates), device=exp.device)
    types = torch.randint(
        0, len(exp.env.teammates), (trials,), generator=torch.Generator().manual_seed(seed)
    )
    batch = types.repeat_interleave(episodes).to(exp.device)
    match = ScriptedMatch(
        config, team, batch, len(batch), device=exp.device, seed=seed, autoreset=False
    )
    while not bool(match.state.done.all()):
        match.step()
    scored = (match.state.status == Status.GOAL).reshape(trials, episodes)
    return EvalResult("down_one", scored.cpu(), types)


def _trial_types(exp, trials: int, num_types: int):
    """The trials' true types: uniform over ``num_types``, from a stream of their own."""
    import torch

    generator = torch.Generator().manual_seed(exp.seed + 7_000_001)
    return torch.randint(0, num_types, (trials,), generator=generator)


def _trials_chunk(job: dict):
    """One method over a chunk of trials (runs on a worker) -> EvalResult."""
    from plastic_torch.evaluate import run_trials
    from plastic_torch.selectors import make_selector

    exp, library, chunk = job["exp"], job["library"], job["chunk"]
    selector = make_selector(
        job["method"], len(library), job["episodes"], seed=exp.seed + 1_000_033 * chunk
    )
    return run_trials(
        _env_factory(exp, job["teammates"]),
        library,
        selector,
        job["types"],
        job["episodes"],
        seed=exp.seed + 1 + 7919 * chunk,
        allowed=job["allowed"],
    )


def _run_methods(exp, library, teammates, methods, types, episodes, allowed=None) -> list:
    """Each selector of ``methods`` (``down_one`` included) over the same trials; with W
    workers each method's trials run as W chunks (chunk c from seeds of its own; one chunk
    reproduces the single-process run)."""
    import torch

    from plastic_torch.evaluate import EvalResult
    from plastic_torch.selectors import SELECTORS
    from plastic_torch.workers import chunk_slices, make_pool

    unknown = [m for m in methods if m != "down_one" and m not in SELECTORS]
    if unknown:  # before anything runs
        raise ValueError(f"unknown method(s) {unknown}; registered: {sorted(SELECTORS)}, down_one")
    slices = chunk_slices(len(types), exp.workers.num_workers)
    chunks = len(slices)
    jobs = [
        {
            "exp": exp,
            "library": library,
            "teammates": teammates,
            "method": method,
            "chunk": c,
            "types": types[part],
            "allowed": None if allowed is None else allowed[part],
            "episodes": episodes,
        }
        for method in methods
        if method != "down_one"
        for c, part in enumerate(slices)
    ]
    started = time.perf_counter()
    parts: dict[tuple[str, int], EvalResult] = {}
    with make_pool(exp.workers) as pool:
        for job, result in pool.run(_trials_chunk, jobs):
            parts[job["method"], job["chunk"]] = result
    results = []
    for method in methods:
        if method == "down_one":
            result = _down_one(exp, len(types), episodes, exp.seed)
        else:
            pieces = [parts[method, c] for c in range(chunks)]
            beliefs = [p.beliefs for p in pieces]
            result = EvalResult(
                method,
                torch.cat([p.scored for p in pieces]),
                torch.cat([p.true_types for p in pieces]),
                None if beliefs[0] is None else torch.cat(beliefs),
            )
        results.append(result)
        print(f"{method:9s} mean fraction scored {result.fraction.mean():.3f}")
    print(f"{len(methods)} methods in {time.perf_counter() - started:.0f} s")
    return results


def _results(exp, args: argparse.Namespace) -> Path:
    """The folder an evaluation writes into: ``runs/<name>__<seed>/<--results>``."""
    return _run_folder(exp) / getattr(args, "results", "results")


def _eval_meta(exp, args, **extra) -> dict:
    return {
        "trials": args.trials,
        "episodes": args.episodes,
        "seed": exp.seed,
        "library": str(_run_folder(exp) / "library"),
        "experiment": exp.name,
        **extra,
    }


def cmd_evaluate(args: argparse.Namespace) -> Path:
    from plastic_torch.report import write_report

    exp = _experiment(args)
    library = _load_library(exp)
    types = _trial_types(exp, args.trials, len(library))
    methods = args.methods.split(",")
    results = _run_methods(exp, library, library.names, methods, types, args.episodes)
    out = write_report(results, _results(exp, args), exp.preset, _eval_meta(exp, args))
    print(
        f"table:   {out / 'table.md'}\nfigure:  {out / 'fraction_scored.png'}\n"
        f"results: {out / 'results.json'}, {out / 'results.csv'}"
    )
    return out


def _actors(exp, library) -> dict:
    """Cross-play rows: each library policy, the combined policy, random legal actions and the
    hand-written heuristic (``envs.hfo.reference_agents``)."""
    from envs.hfo.reference_agents import HeuristicPolicy, RandomLegalPolicy
    from plastic_torch.q_function import masked_max

    def greedy(q):
        return lambda td: masked_max(q.q_values(td.get("observation")), td.get("action_mask"))[1]

    actors = {name: greedy(library[name].q) for name in library.names}
    if library.combined is not None:
        actors["combined"] = greedy(library.combined.q)
    random = RandomLegalPolicy(exp.seed + 11, exp.device)
    heuristic = HeuristicPolicy(_feature_set(exp), _action_set(exp).num_teammates)
    actors["random"] = lambda td: random(td).get("action")  # td: a fresh sub-batch
    actors["heuristic"] = lambda td: heuristic(td).get("action")
    return actors


def _cross_play_rows(job: dict):
    """Some rows of the cross-play matrix (runs on a worker) -> CrossPlayResult."""
    from plastic_torch.crossplay import cross_play

    exp, library = job["exp"], job["library"]
    actors = _actors(exp, library)
    return cross_play(
        _env_factory(exp, library.names),
        {row: actors[row] for row in job["rows"]},
        library.names,
        episodes=job["episodes"],
        seed=exp.seed + 3 + 7919 * job["chunk"],
    )


def cmd_crossplay(args: argparse.Namespace) -> Path:
    """Every library policy (and references) with every library type -> crossplay.{json,md,png};
    with W workers the rows run as W chunks."""
    import torch

    from plastic_torch.crossplay import CrossPlayResult, write_cross_play
    from plastic_torch.workers import chunk_slices, make_pool

    exp = _experiment(args)
    library = _load_library(exp)
    started = time.perf_counter()
    rows = list(_actors(exp, library))
    slices = chunk_slices(len(rows), exp.workers.num_workers)
    jobs = [
        {
            "exp": exp,
            "library": library,
            "rows": rows[part],
            "chunk": c,
            "episodes": args.cross_play_episodes,
        }
        for c, part in enumerate(slices)
    ]
    with make_pool(exp.workers) as pool:
        parts = {job["chunk"]: part for job, part in pool.run(_cross_play_rows, jobs)}
    parts = [parts[c] for c in range(len(slices))]
    result = CrossPlayResult(
        rows,
        library.names,
        torch.cat([p.goals for p in parts]),
        torch.cat([p.episodes for p in parts]),
    )
    meta = {"seed": exp.seed, "experiment": exp.name, "episodes": args.cross_play_episodes}
    paths = write_cross_play(result, _results(exp, args), meta)
    wins = result.diagonal_wins()
    print(
        f"cross-play in {time.perf_counter() - started:.0f} s: own policy best in "
        f"{sum(wins.values())} of {len(wins)} columns\n"
        f"table:   {paths['table']}\nheatmap: {paths['heatmap']}"
    )
    return paths["table"]


def _leave_one_out_combined(exp):
    """A library whose entry ``k`` is a combined policy fitted without type ``k``'s data (the
    same per-type subsets as the combined policy), trained once and kept in ``library_loo/``."""
    import torch

    from envs.hfo.env import ENV_VERSION
    from plastic_torch.collect import load_transitions
    from plastic_torch.library import LibraryEntry, PolicyLibrary
    from plastic_torch.train import fit_policy

    folder = _run_folder(exp)
    if (folder / "library_loo" / "manifest.json").exists():
        return _load_library(exp, "library_loo")
    datasets = [load_transitions(folder / "data" / t, ENV_VERSION) for t in exp.env.teammates]
    subsets = _combined_subsets(datasets, exp.train.combined_per_type, exp.seed)
    del datasets
    entries = []
    for k, left_out in enumerate(exp.env.teammates):
        started = time.perf_counter()
        data = torch.cat([d for i, d in enumerate(subsets) if i != k])
        q, _ = fit_policy(data, exp.q, exp.fqi, _action_set(exp).num_actions)
        entries.append(LibraryEntry(left_out, q, None, {"transitions": data.shape[0]}))
        print(f"combined without {left_out}: fitted in {time.perf_counter() - started:.0f} s")
    library = PolicyLibrary(_library_meta(exp), entries)
    library.save(folder / "library_loo")
    return library


def cmd_heldout(args: argparse.Namespace) -> Path:
    """PLASTIC, Combined, Bandit and Random when the true type is not in the library.

    * ``sampled``: the trials' types are new styles drawn by ``sample_styles`` (no policy or
      model was trained with them), with the whole library;
    * ``leave_one_out``: the trials' types are the library's, but each trial's library lacks its
      own type's entry (``allowed``), and its combined policy was fitted without that type.
    """
    from dataclasses import asdict

    import torch

    from envs.hfo.behaviors import sample_styles
    from plastic_torch.evaluate import run_trials
    from plastic_torch.report import write_report
    from plastic_torch.selectors import FixedSelector

    exp = _experiment(args)
    library = _load_library(exp)
    results_root = _results(exp, args)
    methods = ["plastic", "combined", "bandit", "random"]

    # 1. sampled types, never trained with
    styles = sample_styles(args.heldout_types, torch.Generator().manual_seed(exp.seed + 5))
    types = _trial_types(exp, args.trials, len(styles))
    print(f"== held out: {len(styles)} sampled styles ==")
    sampled = _run_methods(exp, library, styles, methods, types, args.episodes)
    meta = _eval_meta(exp, args, held_out="sampled", styles=[asdict(s) for s in styles])
    write_report(sampled, results_root / "heldout_sampled", None, meta)

    # 2. leave one type out
    print("== held out: leave one type out ==")
    types = _trial_types(exp, args.trials, len(library))
    allowed = torch.ones(len(types), len(library), dtype=torch.bool)
    allowed[torch.arange(len(types)), types] = False
    loo = _run_methods(
        exp, library, library.names, ["plastic", "bandit", "random"], types, args.episodes, allowed
    )
    loo_combined = _leave_one_out_combined(exp)
    started = time.perf_counter()
    combined = run_trials(
        _env_factory(exp, library.names),
        loo_combined,
        FixedSelector(types, args.episodes, num_entries=len(library)),
        types,
        args.episodes,
        seed=exp.seed + 1,
    )
    combined.method = "combined"
    print(
        f"combined  mean fraction scored {combined.fraction.mean():.3f} "
        f"({time.perf_counter() - started:.0f} s)"
    )
    loo.insert(1, combined)
    write_report(
        loo,
        results_root / "heldout_leave_one_out",
        None,
        _eval_meta(exp, args, held_out="leave_one_out"),
    )
    print(f"tables:  {results_root}/heldout_{{sampled,leave_one_out}}/table.md")
    return results_root


def cmd_capacity(args: argparse.Namespace) -> Path:
    """The teammate-model capacity study (speed and accuracy) -> results/capacity.{json,md}."""
    import json

    from envs.hfo.env import ENV_VERSION
    from plastic_torch.collect import load_transitions
    from plastic_torch.model_study import capacity_study

    exp = _experiment(args)
    folder = _run_folder(exp)
    datasets = {t: load_transitions(folder / "data" / t, ENV_VERSION) for t in exp.env.teammates}
    capacities = [int(c) for c in args.capacities.split(",")]
    records = capacity_study(datasets, capacities, exp.model, args.test_episodes)
    out = _results(exp, args)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "experiment": exp.name,
        "test_episodes_per_type": args.test_episodes,
        "model": exp.model.to_dict(),
    }
    (out / "capacity.json").write_text(json.dumps({"meta": meta, "records": records}, indent=1))
    lines = [
        f"# Teammate-model capacity ({exp.name}; {args.test_episodes} held-out episodes per type)",
        "",
        f"| capacity | query ms ({records[0]['queries']} states) | position error (m) | "
        "top-1 per decision | "
        "top-1 per episode | PLASTIC belief in the true type after 1 episode |",
        "|---|---|---|---|---|---|",
    ]
    for r in records:
        lines.append(
            f"| {r['stored']} | {r['query_ms']} | {r['position_error_m']} | {r['top1']} | "
            f"{r['episode_top1']} | {r['belief_true']} |"
        )
    lines += ["", f"Chance: {records[0]['chance']} (uniform over {len(datasets)} types)."]
    (out / "capacity.md").write_text("\n".join(lines) + "\n")
    print(f"table: {out / 'capacity.md'}")
    return out / "capacity.md"


def cmd_reproduce(args: argparse.Namespace) -> Path:
    """collect -> train -> evaluate -> cross-play -> report, each stage resuming where it
    stopped."""
    started = time.perf_counter()
    cmd_collect(args)
    if not (_run_folder(_experiment(args)) / "library" / "manifest.json").exists():
        cmd_train(args)
    out = cmd_evaluate(args)
    if args.cross_play_episodes > 0:
        cmd_crossplay(args)
    print(f"reproduce finished in {time.perf_counter() - started:.0f} s")
    return out
