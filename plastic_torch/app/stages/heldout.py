"""``plastic heldout``: PLASTIC and the baselines when the true type is not in the library.

* ``sampled``: the trials' types are new teams drawn by ``sample_teams`` (no policy or model
  was trained with them), with the whole library;
* ``leave_one_out``: the trials' types are the library's, but each trial's library lacks its
  own type's entry (``allowed``), and its combined policy was fitted without that type.

Each also plays every fixed library policy with every held-out team (``[crossplay] episodes``
per cell) and reports each method's regret to the best of them (``oracle.{md,json}``,
:mod:`plastic_torch.app.reports.oracle`). ``[heldout] variants`` (selectors beyond the paper;
default ``plastic_returns``) run beside the paper's methods; those that use the cross-play are
given the library's policies' rates with the library's own types (played first; the same
matrix is the leave-one-out oracle's), never a sampled team's: with the leave-one-out trials
their belief in the left-out type is 0, so that type's column never weighs.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import torch

from envs.hfo.behaviors import sample_teams
from plastic_torch.app.config import ExperimentConfig
from plastic_torch.app.reports.evaluation import write_report
from plastic_torch.app.reports.oracle import write_oracle_report
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import derive_seed
from plastic_torch.app.stages.crossplay import play_rows
from plastic_torch.app.stages.evaluate import eval_meta
from plastic_torch.app.stages.methods import check_methods, run_methods, trial_types
from plastic_torch.app.stages.train import combined_subsets, dataset_sizes, fit_entry, with_data
from plastic_torch.app.task import env_factory, library_meta, load_library, task_spec
from plastic_torch.contract import TaskSpec
from plastic_torch.crossplay import CrossPlayResult
from plastic_torch.evaluate import run_trials
from plastic_torch.files import check_writable
from plastic_torch.library import PolicyLibrary
from plastic_torch.selectors import FixedSelector
from plastic_torch.workers import chunk_slices, make_pool

__all__ = ["fixed_policy_rates", "heldout_methods", "leave_one_out_combined", "run"]

# the paper's methods; ``[heldout] variants`` run after plastic. A variant that uses the
# cross-play is given the library's own, never the held-out teams' rates (those are the oracle's)
SAMPLED_METHODS = ("plastic", "combined", "bandit", "random")
LEAVE_ONE_OUT_METHODS = ("plastic", "bandit", "random")  # + the LOO combined


def heldout_methods(exp: ExperimentConfig) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The methods of the sampled and the leave-one-out evaluations: the paper's, with
    ``[heldout] variants`` after plastic (ValueError naming an unregistered one)."""
    check_methods(exp.heldout.variants)
    if "down_one" in exp.heldout.variants:
        raise ValueError("heldout.variants: down_one has no library policy to hold a type out of")
    variants = exp.heldout.variants
    return tuple(
        (methods[0], *variants, *methods[1:])
        for methods in (SAMPLED_METHODS, LEAVE_ONE_OUT_METHODS)
    )


def leave_one_out_combined(exp: ExperimentConfig, run_dir: RunDir, spec: TaskSpec):
    """A library whose entry ``k`` is a combined policy fitted without type ``k``'s data (the
    same per-type subsets as the combined policy), trained once and kept in ``library_loo/``."""
    folder = run_dir.library("library_loo")
    if (folder / "manifest.json").exists():
        return load_library(exp, folder, spec)
    types = exp.env.teammates
    subsets = list(zip(types, combined_subsets(exp, dataset_sizes(exp, run_dir, spec))))
    jobs = [
        {"exp": exp, "spec": spec, "run_dir": run_dir, "name": left_out, "model": False}
        | {"parts": [part for i, part in enumerate(subsets) if i != k]}
        for k, left_out in enumerate(types)
    ]
    fitted = {}
    with make_pool(exp.workers) as pool:
        for job, (entry, _) in pool.run(fit_entry, with_data(jobs, exp.workers.backend)):
            job.pop("data", None)
            fitted[entry.name] = entry
            print(f"combined without {entry.name}: fitted in {entry.info['fqi_seconds']} s")
    entries = [fitted[t] for t in types]
    library = PolicyLibrary(library_meta(exp, spec), entries)
    library.save(folder)
    return library


def fixed_policy_rates(
    exp: ExperimentConfig,
    spec: TaskSpec,
    library: PolicyLibrary,
    teammates: list,
    columns: list[str],
) -> CrossPlayResult:
    """Each library policy (rows) with each of ``teammates`` (columns named ``columns``),
    ``[crossplay] episodes`` per cell, the rows in ``[workers] chunks`` chunks."""
    names = library.names
    slices = chunk_slices(len(names), exp.workers.chunks)
    jobs = [
        {"exp": exp, "spec": spec, "library": library, "rows": names[part], "chunk": c}
        | {"teammates": teammates, "columns": columns, "stream": "heldout.fixed"}
        | {"episodes": exp.crossplay.episodes}
        for c, part in enumerate(slices)
    ]
    with make_pool(exp.workers) as pool:
        parts = {job["chunk"]: part for job, part in pool.run(play_rows, jobs)}
    return CrossPlayResult.stack([parts[c] for c in range(len(slices))])


def run(exp: ExperimentConfig, run_dir: RunDir) -> Path:
    """Both held-out evaluations -> ``heldout_{sampled,leave_one_out}/`` in the results folder."""
    spec = task_spec(exp)
    sampled_methods, loo_methods = heldout_methods(exp)
    trials, episodes = exp.evaluate.trials, exp.evaluate.episodes
    root = check_writable(run_dir.results(exp.evaluate.results))
    with run_dir.stage(exp, "heldout", spec.env_version, exp.evaluate.results) as record:
        library = load_library(exp, run_dir.library(), spec)
        generator = torch.Generator().manual_seed(derive_seed(exp.seed, "heldout.styles"))
        styles = sample_teams(exp.heldout.types, generator)
        print("== the library's policies with its own types (the variants' values) ==")
        fixed_loo = fixed_policy_rates(exp, spec, library, library.names, library.names)
        values = fixed_loo.values(library.names)
        print(f"== held out: {len(styles)} sampled teams ==")
        types = trial_types(exp, trials, len(styles))
        sampled = run_methods(
            exp, spec, library, styles, sampled_methods, types, episodes, values=values
        )

        print("== held out: leave one type out ==")
        types = trial_types(exp, trials, len(library))
        allowed = torch.ones(len(types), len(library), dtype=torch.bool)
        allowed[torch.arange(len(types)), types] = False
        loo = run_methods(
            exp,
            spec,
            library,
            library.names,
            loo_methods,
            types,
            episodes,
            allowed,
            values=values,
        )
        loo_combined = leave_one_out_combined(exp, run_dir, spec)
        started = time.perf_counter()
        combined = run_trials(
            env_factory(exp, library.names),
            loo_combined,
            FixedSelector(types, episodes, num_entries=len(library)),
            types,
            episodes,
            seed=derive_seed(exp.seed, "eval.env", 0),
            spec=spec,
        )
        combined.method = "combined"
        print(
            f"combined  mean fraction scored {combined.fraction.mean():.3f} "
            f"({time.perf_counter() - started:.0f} s)"
        )
        loo.insert(1 + len(exp.heldout.variants), combined)
        print("== fixed library policies with the held-out teams (the oracle) ==")
        held_out = [f"sampled team {k}" for k in range(len(styles))]
        fixed_sampled = fixed_policy_rates(exp, spec, library, styles, held_out)
    styles_meta = [asdict(s) for s in styles]
    meta = eval_meta(
        exp,
        run_dir,
        record,
        held_out="sampled",
        styles=styles_meta,
        types=library.names,
        true_types=held_out,
    )
    write_report(sampled, root / "heldout_sampled", None, meta)
    write_oracle_report(fixed_sampled, sampled, root / "heldout_sampled", "Sampled teams")
    meta = eval_meta(exp, run_dir, record, held_out="leave_one_out", types=library.names)
    write_report(loo, root / "heldout_leave_one_out", None, meta)
    title = "Leave one type out"
    out = root / "heldout_leave_one_out"
    write_oracle_report(fixed_loo, loo, out, title, allowed=~torch.eye(len(library), dtype=bool))
    print(f"tables:  {root}/heldout_{{sampled,leave_one_out}}/table.md")
    return root
