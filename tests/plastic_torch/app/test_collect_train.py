"""Collection (exact episode counts, resume after a kill), training and the library, end to end."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from envs.hfo.env import ENV_VERSION, make_env
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import RandomLegalPolicy
from envs.hfo.task import task_facts
from plastic_torch.collect import (
    CollectConfig,
    collect_type,
    load_transitions,
    missing_shards,
    write_shard,
)
from plastic_torch.contract import TaskSpec
from plastic_torch.evaluate import run_trials
from plastic_torch.library import LibraryEntry, LibraryError, LibraryMeta, PolicyLibrary
from plastic_torch.q_function import QConfig
from plastic_torch.selectors import make_selector
from plastic_torch.teammate_model import TeammateModelConfig
from plastic_torch.train import fit_teammate_model
from tests.plastic_torch.app.tiny_experiment import tiny_config

REPO = Path(__file__).parents[3]


def factory(seed: int, num_envs: int):
    return make_env("limited", num_envs=num_envs, seed=seed, teammates="playmaker", mode="async")


def test_collect_gives_exactly_the_requested_episodes(tmp_path):
    config = CollectConfig(episodes=250, num_envs=64, shard_episodes=100, frames_per_batch=16)
    collect = dict(log=lambda _: None, env_version=ENV_VERSION)
    collect_type(tmp_path, "playmaker", factory, RandomLegalPolicy(0), config, **collect)
    data = load_transitions(tmp_path / "playmaker")
    episodes = data["episode"].unique()
    assert torch.equal(episodes, torch.arange(250))
    assert int(data["done"].sum()) == 250  # each episode ends exactly once
    last = torch.zeros(250, dtype=torch.long)
    last.scatter_reduce_(0, data["episode"], torch.arange(len(data)), reduce="amax")
    assert data["done"][last].all()  # ... with its last transition
    assert (data["tau"] >= 1).all() and torch.isfinite(data["observation"]).all()
    progress = json.loads((tmp_path / "playmaker" / "progress.json").read_text())
    assert progress["env_version"] == ENV_VERSION  # recorded, so a later version refuses it
    # a second run finds everything done and adds nothing
    collect_type(tmp_path, "playmaker", factory, RandomLegalPolicy(0), config, **collect)
    assert len(load_transitions(tmp_path / "playmaker")) == len(data)


def limited_spec() -> TaskSpec:
    facts = task_facts(HFOConfig.preset("limited"), None, "limited")
    facts.pop("builtin_teammates")
    return TaskSpec(**facts)


def test_a_ball_relative_teammate_model_from_collected_data_runs_plastic(tmp_path):
    config = CollectConfig(episodes=40, num_envs=40, shard_episodes=40, frames_per_batch=16)
    spec, names = limited_spec(), ("playmaker", "soloist")
    data = {}
    for name in names:

        def make(seed, num_envs, name=name):
            return make_env("limited", num_envs=num_envs, seed=seed, teammates=name, mode="async")

        collect_type(tmp_path, name, make, RandomLegalPolicy(0), config, log=lambda _: None)
        data[name] = load_transitions(tmp_path / name)
    episode = data["playmaker"]["episode"]  # rows of the episodes interleave
    first = torch.full((40,), len(episode)).scatter_reduce(
        0, episode, torch.arange(len(episode)), reduce="amin"
    )
    ball = data["playmaker"]["ball"]  # [N, 4] at each decision
    assert ball.shape == (len(data["playmaker"]), 4)
    assert (ball[first, 0] >= 0).all() and (ball[first, 0] <= 13.125).all()  # the HFO start
    model_config = TeammateModelConfig(query="ball_relative", prediction="displacement")
    models = {n: fit_teammate_model(data[n], model_config, spec) for n in names}
    own = data["playmaker"]
    s = spec.model_inputs(own["observation"], own["teammates"], own["ball"], "ball_relative")
    assert models["playmaker"].state_dim == spec.num_features + 3 + 2
    # each stored decision is its own nearest neighbour: its own move, P = 1
    p = models["playmaker"].likelihood(s, own["teammates"], own["next_teammates"])
    assert torch.allclose(p, torch.ones_like(p))
    meta = LibraryMeta("paper", spec.num_features, spec.num_actions, 1, "limited")
    q = QConfig().build(spec.num_features, spec.num_actions)
    library = PolicyLibrary(meta, [LibraryEntry(n, q, models[n]) for n in names])
    assert library.model_query == "ball_relative"

    def make_trials(seed, num_envs, types):
        return make_env(
            "limited",
            num_envs=num_envs,
            seed=seed,
            teammates=list(names),
            teammate_types=types,
            mode="async",
        )

    selector = make_selector("plastic", len(names), 2, seed=0)
    types = torch.tensor([0, 1] * 4)
    result = run_trials(make_trials, library, selector, types, 2, seed=3, spec=spec)
    assert result.beliefs is not None
    assert torch.allclose(result.beliefs.sum(-1), torch.ones(8, 2))
    assert not torch.allclose(result.beliefs, torch.full_like(result.beliefs, 0.5))  # it learnt
    # data without the ball cannot feed a ball-relative model, and say so
    with pytest.raises(ValueError, match="needs the ball's position"):
        fit_teammate_model(own.exclude("ball"), model_config, spec)


def test_shards_of_different_entries_are_refused_by_name(tmp_path):
    config = CollectConfig(episodes=20, num_envs=16, shard_episodes=10, frames_per_batch=8)
    folder = tmp_path / "playmaker"
    write_shard(folder, config, 0, TensorDict({"x": torch.arange(5.0)}, [5]))
    both = TensorDict({"x": torch.arange(3.0), "ball": torch.zeros(3, 4)}, [3])
    write_shard(folder, config, 1, both)
    with pytest.raises(ValueError, match=r"shards \['shard_00001'\] hold other entries"):
        load_transitions(folder)


def test_collect_refuses_a_folder_with_other_settings(tmp_path):
    config = CollectConfig(episodes=20, num_envs=16, shard_episodes=20, frames_per_batch=8)
    collect_type(tmp_path, "playmaker", factory, RandomLegalPolicy(0), config, log=lambda _: None)
    other = CollectConfig(episodes=40, num_envs=16, shard_episodes=20, frames_per_batch=8)
    with pytest.raises(ValueError, match="other settings"):
        collect_type(
            tmp_path, "playmaker", factory, RandomLegalPolicy(0), other, log=lambda _: None
        )


def test_data_from_another_env_version_is_refused_and_kept(tmp_path):
    config = CollectConfig(episodes=20, num_envs=16, shard_episodes=10, frames_per_batch=8)
    folder = tmp_path / "playmaker"
    assert [k for k, _ in missing_shards(folder, config, "v2")] == [0, 1]
    data = TensorDict({"x": torch.arange(5.0)}, batch_size=[5])
    write_shard(folder, config, 0, data, env_version="v2")
    assert [k for k, _ in missing_shards(folder, config, "v2")] == [1]
    assert len(load_transitions(folder, "v2")) == 5
    for call in (
        lambda: missing_shards(folder, config, "v3"),
        lambda: load_transitions(folder, "v3"),
        lambda: write_shard(folder, config, 1, data.clone(), env_version="v3"),
    ):
        with pytest.raises(ValueError, match=r"collected by env v2; this code is env v3"):
            call()
    assert len(load_transitions(folder)) == 5  # nothing was lost; no version given, no check
    assert sorted(p.name for p in folder.iterdir()) == ["progress.json", "shard_00000"]
    progress = json.loads((folder / "progress.json").read_text())
    del progress["env_version"]  # a folder from before versions were recorded
    (folder / "progress.json").write_text(json.dumps(progress))
    with pytest.raises(
        ValueError, match=r"collected by an unrecorded env version; this code is env v2"
    ):
        load_transitions(folder, "v2")


SMOKE = tiny_config("t", episodes=200, shard_episodes=50, capacity=5000)


def _plastic(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        [sys.executable, "-m", "plastic_torch.app.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("backend", ["local", pytest.param("ray", marks=pytest.mark.slow)])
def test_collect_killed_and_resumed_loses_and_duplicates_nothing(tmp_path, backend):
    (tmp_path / "exp.toml").write_text(SMOKE)
    progress = tmp_path / "runs" / "t__0" / "data" / "playmaker" / "progress.json"
    command = ["collect", "--config", "exp.toml", "--types", "playmaker"]
    command += ["--set", f"workers.backend={backend}"]
    proc = _plastic(command, tmp_path)
    # up to 10 min for the first shard: beside two CPU-bound processes, Ray's start and the
    # first shard have taken over 3
    deadline = time.time() + 600
    while time.time() < deadline:  # kill the driver once the first shard has landed
        if progress.exists() and json.loads(progress.read_text())["shards"]:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    shards = json.loads(progress.read_text())["shards"]
    assert 1 <= len(shards) < 4, "the run should have been killed mid-way"
    resumed = _plastic(command, tmp_path)
    assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
    data = load_transitions(progress.parent)
    assert torch.equal(data["episode"].unique(), torch.arange(200))
    assert int(data["done"].sum()) == 200


def test_collect_train_and_load_the_library(tmp_path):
    (tmp_path / "exp.toml").write_text(SMOKE)
    for stage in ("collect", "train"):
        proc = _plastic([stage, "--config", "exp.toml"], tmp_path)
        assert proc.wait(timeout=600) == 0, proc.stderr.read()
    library = PolicyLibrary.load(tmp_path / "runs" / "t__0" / "library")
    assert library.names == ["playmaker", "soloist"] and library.combined is not None
    library.check_compatible("paper", 8, 11, 1)  # limited HFO
    with pytest.raises(LibraryError, match="num_teammates"):
        library.check_compatible("hfo", 20, 13, 3)  # a full-HFO env is refused
    env = make_env("limited", num_envs=16, seed=1)
    td = env.reset()
    q = library.q_values(td["observation"])
    assert q.shape == (2, 16, 11) and torch.isfinite(q).all()
    # tensorboard run with the config as text
    assert list((tmp_path / "runs" / "t__0" / "tb").glob("train__*/events.out.tfevents*"))
    # plastic_returns needs the library's cross-play: refused, by name, before any
    proc = _plastic(["evaluate", "--config", "exp.toml", "--methods", "plastic_returns"], tmp_path)
    assert proc.wait(timeout=600) == 2 and "run `plastic crossplay`" in proc.stderr.read()
    # reproduce resumes: collection and training are done, so it evaluates and cross-plays
    # (first, since plastic_returns is asked for)
    methods = {"plastic", "correct", "random", "combined", "bandit", "down_one", "plastic_returns"}
    proc = _plastic(
        [
            "reproduce",
            "--config",
            "exp.toml",
            "--trials",
            "12",
            "--episodes",
            "3",
            "--cross-play-episodes",
            "10",
            "--methods",
            *sorted(methods),
        ],
        tmp_path,
    )
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    results = tmp_path / "runs" / "t__0" / "results"
    summary = json.loads((results / "results.json").read_text())
    assert set(summary["fraction"]) == methods
    assert all(len(v) == 3 and all(0 <= x <= 1 for x in v) for v in summary["fraction"].values())
    assert set(summary["p_values_plastic_vs"]) == methods - {"plastic"}
    for name in ("table.md", "results.csv", "fraction_scored.png", "beliefs.png", "crossplay.png"):
        assert (results / name).stat().st_size > 0
    # the table shows results.json's numbers
    table = (results / "table.md").read_text()
    for method, fraction in summary["fraction"].items():
        se = summary["stderr"][method]
        row = next(line for line in table.splitlines() if line.startswith(f"| {method} |"))
        assert f"{fraction[0]:.3f} ± {se[0]:.3f}" in row
        assert f"| {sum(fraction) / 3:.3f} |" in row
    cross = json.loads((results / "crossplay.json").read_text())
    assert cross["meta"]["library"] == library.meta.extra["inputs"]
    # plastic_returns refuses a cross-play of another library
    cross["meta"]["library_manifest"] = "0" * 40
    (results / "crossplay.json").write_text(json.dumps(cross))
    argv = ["evaluate", "--config", "exp.toml", "--methods", "plastic_returns", "--results", "r"]
    proc = _plastic(argv, tmp_path)
    assert proc.wait(timeout=600) == 2 and "another library" in proc.stderr.read()
    assert cross["rows"] == ["playmaker", "soloist", "combined", "random", "heuristic"]
    assert cross["columns"] == ["playmaker", "soloist"] and cross["episodes"][0] == [10, 10]
    cross_table = (results / "crossplay.md").read_text()
    assert f"{cross['fraction'][2][1]:.3f} ± {cross['stderr'][2][1]:.3f}" in cross_table
    # the play styles: each cross-play row with each type, its goals and decisions by option
    proc = _plastic(["playstyles", "--config", "exp.toml", "--playstyle-episodes", "4"], tmp_path)
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    styles = json.loads((results / "playstyles.json").read_text())["styles"]
    assert list(styles) == cross["rows"]
    for style in styles.values():
        assert style["types"] == ["playmaker", "soloist"] and style["episodes"] == 4
        assert all(0 <= own <= goals <= 4 for own, goals in zip(style["own_goals"], style["goals"]))
        assert len(style["decisions"][0]) == 11 and sum(map(sum, style["decisions"])) > 0
    combined = styles["combined"]
    cell = f"{combined['goals'][1] / 4:.3f} ("
    row = next(
        line
        for line in (results / "playstyles.md").read_text().splitlines()
        if line.startswith("| combined |")
    )
    assert cell in row
    # held-out types: sampled teams, and leave-one-type-out libraries
    proc = _plastic(
        [
            "heldout",
            "--config",
            "exp.toml",
            "--trials",
            "8",
            "--episodes",
            "2",
            "--heldout-types",
            "3",
            "--cross-play-episodes",
            "10",
        ],
        tmp_path,
    )
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    for setting in ("heldout_sampled", "heldout_leave_one_out"):
        held = json.loads((results / setting / "results.json").read_text())
        assert set(held["fraction"]) == {
            "plastic",
            "plastic_returns",
            "combined",
            "bandit",
            "random",
        }
        assert held["meta"]["held_out"] == setting.removeprefix("heldout_")
        assert held["plastic_top_pick"] == {}  # the true type is not in the trial's library
        assert "top pick" not in (results / setting / "table.md").read_text()
    sampled = json.loads((results / "heldout_sampled" / "results.json").read_text())
    held_styles = sampled["meta"]["styles"]
    # the config as run, with its overrides, in the results and in the run's provenance
    as_run = sampled["meta"]["provenance"]["config"]
    assert as_run["heldout"]["types"] == 3 and as_run["evaluate"]["trials"] == 8
    stages = json.loads((tmp_path / "runs" / "t__0" / "provenance.json").read_text())["stages"]
    assert stages["heldout"]["config"] == as_run
    assert stages["evaluate"]["config"]["evaluate"]["trials"] == 12
    assert len(held_styles) == 3 and all("shoot_range" in s["roles"][0] for s in held_styles)
    # the oracle: each fixed library policy with each held-out team, the regret to the best
    oracle = json.loads((results / "heldout_sampled" / "oracle.json").read_text())
    fixed = oracle["fixed_policies"]
    assert fixed["rows"] == ["playmaker", "soloist"] and len(fixed["columns"]) == 3
    assert fixed["episodes"] == [[10] * 3] * 2  # [crossplay] episodes per cell
    assert [t["oracle"] for t in oracle["teams"]] == [max(c) for c in zip(*fixed["fraction"])]
    assert set(oracle["methods"]) == {"plastic", "plastic_returns", "combined", "bandit", "random"}
    loo_oracle = json.loads((results / "heldout_leave_one_out" / "oracle.json").read_text())
    own = loo_oracle["fixed_policies"]["fraction"]  # [policy, type]: a type's own is shut out
    assert [t["oracle"] for t in loo_oracle["teams"]] == [own[1][0], own[0][1]]
    assert [t["best_policy"] for t in loo_oracle["teams"]] == ["soloist", "playmaker"]
    assert "regret" in (results / "heldout_leave_one_out" / "oracle.md").read_text()
    loo = PolicyLibrary.load(tmp_path / "runs" / "t__0" / "library_loo")
    assert loo.names == ["playmaker", "soloist"]
    assert [e.info["transitions"] for e in loo.entries.values()] == [
        library["soloist"].info["transitions"],
        library["playmaker"].info["transitions"],
    ]


def _kill_when(proc, folder: Path, pattern: str, timeout: float = 300) -> int:
    """SIGKILL ``proc`` once a file matching ``pattern`` lands in ``folder``; how many had."""
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if list(folder.glob(pattern)):
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return len(list(folder.glob(pattern)))


@pytest.mark.slow
def test_evaluate_and_crossplay_killed_and_resumed_give_the_uninterrupted_results(tmp_path):
    """3 chunks per method (played here one after another): a run killed after its first
    chunk, started again, ends with the results of a run never interrupted."""
    workers = 'backend = "local"\nchunks = 3'
    (tmp_path / "exp.toml").write_text(
        tiny_config("t", episodes=200, shard_episodes=50, capacity=5000, workers=workers)
    )
    for stage in ("collect", "train"):
        proc = _plastic([stage, "--config", "exp.toml"], tmp_path)
        assert proc.wait(timeout=900) == 0, proc.stderr.read()
    pieces = tmp_path / "runs" / "t__0" / "results" / ".pieces"
    for command, extra, kind in (
        (
            "evaluate",
            ["--trials", "30", "--episodes", "2", "--methods", "random,correct"],
            "evaluate",
        ),
        ("crossplay", ["--cross-play-episodes", "6"], "crossplay"),
    ):
        argv = [command, "--config", "exp.toml", *extra]
        done = _kill_when(_plastic(argv, tmp_path), pieces / kind, "*.pt")
        assert 1 <= done < (6 if kind == "evaluate" else 3), "killed mid-way"
        resumed = _plastic(argv, tmp_path)
        assert resumed.wait(timeout=900) == 0, resumed.stderr.read()
        whole = _plastic([*argv, "--results", "whole"], tmp_path)
        assert whole.wait(timeout=900) == 0, whole.stderr.read()
        name = "results.json" if kind == "evaluate" else "crossplay.json"
        a, b = (
            json.loads((tmp_path / "runs" / "t__0" / folder / name).read_text())
            for folder in ("results", "whole")
        )
        if kind == "evaluate":
            assert a["fraction"] == b["fraction"]
        else:
            assert a["goals"] == b["goals"] and a["episodes"] == b["episodes"]


def test_an_interrupted_training_fits_only_what_it_had_not_finished(tmp_path, monkeypatch):
    """The fits that came back before a crash are kept with their inputs; the rerun fits the
    rest, gives the library an uninterrupted run gives, and then drops the kept pieces."""
    from plastic_torch.app.config import load_experiment
    from plastic_torch.app.run_dir import RunDir
    from plastic_torch.app.stages import collect, train

    monkeypatch.chdir(tmp_path)
    (tmp_path / "t.toml").write_text(SMOKE)
    exp = load_experiment(tmp_path / "t.toml", [], {})
    run = RunDir.for_experiment(exp)
    collect.run(exp, run)
    fitted, real_fit = [], train.fit_entry

    def crash_on_the_second(job):
        if len(fitted) == 1:
            raise KeyboardInterrupt
        fitted.append(job["name"])
        return real_fit(job)

    monkeypatch.setattr(train, "fit_entry", crash_on_the_second)
    with pytest.raises(KeyboardInterrupt):
        train.run(exp, run)
    assert fitted == ["combined"] and (run.root / ".pieces" / "train" / "combined.pt").exists()
    assert not (run.library() / "manifest.json").exists()
    fitted.clear()
    monkeypatch.setattr(train, "fit_entry", lambda job: fitted.append(job["name"]) or real_fit(job))
    resumed = PolicyLibrary.load(train.run(exp, run))
    assert fitted == ["playmaker", "soloist"]  # the combined policy was kept
    assert not (run.root / ".pieces" / "train").exists()
    fitted.clear()
    fresh = PolicyLibrary.load(train.run(exp, run))  # nothing kept now: every fit again
    assert fitted == ["combined", "playmaker", "soloist"]
    for a, b in zip(
        [*resumed.entries.values(), resumed.combined], [*fresh.entries.values(), fresh.combined]
    ):
        assert a.name == b.name
        torch.testing.assert_close(a.q.state_dict(), b.q.state_dict(), rtol=0, atol=0)


def test_fits_read_their_rows_one_type_at_a_time_and_ray_jobs_carry_them(tmp_path):
    from plastic_torch.app.config import load_experiment
    from plastic_torch.app.run_dir import RunDir
    from plastic_torch.app.stages.train import (
        combined_subsets,
        dataset_sizes,
        load_parts,
        with_data,
    )
    from plastic_torch.app.task import data_inputs, task_spec

    exp = load_experiment(None, ["train.combined_per_type=4", "train.allow_partial=true"])
    spec, run_dir = task_spec(exp), RunDir(tmp_path)
    config = CollectConfig(episodes=20, num_envs=4, shard_episodes=10, frames_per_batch=2)
    types = exp.env.teammates
    for i, t in enumerate(types):  # type i's rows hold x = 10 i + 0..5
        data = TensorDict({"x": torch.arange(6.0) + 10 * i}, batch_size=[6])
        inputs = data_inputs(exp, spec, t)
        write_shard(run_dir.data / t, config, 0, data, env_version=spec.env_version, inputs=inputs)

    sizes = dataset_sizes(exp, run_dir, spec)
    assert sizes == [6] * len(types)
    rows = combined_subsets(exp, sizes)
    assert all(torch.equal(r, again) for r, again in zip(rows, combined_subsets(exp, sizes)))
    job = {"exp": exp, "spec": spec, "run_dir": run_dir, "parts": list(zip(types, rows))}
    combined = load_parts(job)["x"].view(len(types), 4)  # 4 distinct rows of each type, in order
    for i, block in enumerate(combined):
        assert torch.equal(block, rows[i].float() + 10 * i)
        assert block.unique().numel() == 4
    assert torch.equal(load_parts(job | {"parts": [(types[2], None)]})["x"], torch.arange(6.0) + 20)

    # on this machine the worker reads the data; a Ray job carries it (no shared disk needed)
    assert "data" not in with_data([job], "processes")[0]
    carried = with_data([job], "ray")[0]
    assert torch.equal(carried["data"]["x"], combined.reshape(-1)) and "data" not in job
    assert load_parts(carried) is carried["data"]
