"""Workers: settings, the local pool, and Ray on this machine (2 worker processes)."""

from __future__ import annotations

import json
import os

import pytest
import torch

from plastic_torch.app.config import load_experiment
from plastic_torch.app.run_dir import RunDir
from plastic_torch.collect import load_transitions
from plastic_torch.evaluate import two_proportion_test
from plastic_torch.workers import (
    DEFAULT_CHUNKS,
    LocalPool,
    RayPool,
    WorkerSettings,
    available_cores,
)
from tests.plastic_torch.app.tiny_experiment import tiny_config

ray = pytest.importorskip("ray")

CONFIG = tiny_config("w", episodes=120, shard_episodes=40, capacity=2000)


def test_settings_name_the_bad_field():
    with pytest.raises(ValueError, match="backend"):
        WorkerSettings(backend="spark")
    with pytest.raises(ValueError, match="num_workers"):
        WorkerSettings(num_workers=0)
    with pytest.raises(ValueError, match=r"\[workers\] unknown key"):
        load_experiment(None, ["workers.nodes=3"])
    exp = load_experiment(None, ["workers.backend='ray'", "workers.num_workers=2"])
    assert exp.workers == WorkerSettings(backend="ray", num_workers=2)


def test_the_default_is_a_worker_process_per_core_and_fixed_chunks():
    """A process per core, one thread each; the chunks fixed, so results do not depend on the
    machine; a GPU experiment stays in one process unless its config says otherwise."""
    from plastic_torch.app.config import _table

    exp = load_experiment(None)
    assert exp.workers.backend == "processes"
    assert exp.workers.num_workers == available_cores() == len(os.sched_getaffinity(0))
    assert exp.workers.chunks == DEFAULT_CHUNKS == 2
    assert exp.workers.threads == max(1, available_cores() // exp.workers.num_workers)
    assert WorkerSettings(num_workers=1).threads == available_cores()
    assert _table("workers", {}, 0, "cuda").backend == "local"
    assert _table("workers", {"backend": "processes"}, 0, "cuda").backend == "processes"
    assert _table("workers", {}, 0, "cpu").backend == "processes"


def test_local_pool_runs_every_item_in_order():
    assert list(LocalPool().run(lambda x: x * x, [3, 1, 2])) == [(3, 9), (1, 1), (2, 4)]


@pytest.fixture(scope="module")
def ray_pool():
    pool = RayPool(WorkerSettings(backend="ray", num_workers=2, torch_threads=1, max_retries=2))
    yield pool
    pool.close()


def test_a_task_whose_worker_dies_is_run_again(ray_pool, tmp_path):
    marker = str(tmp_path / "died")

    def die_once_on_two(x):  # a nested function travels by value to the workers
        if x == 2 and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)  # the worker process dies mid-task
        return x * 10, os.getpid()

    results = dict(ray_pool.run(die_once_on_two, range(6)))
    assert os.path.exists(marker), "the worker should have died once"
    assert {k: v[0] for k, v in results.items()} == {k: 10 * k for k in range(6)}
    assert len({pid for _, pid in results.values()}) >= 2  # spread over several processes


def _experiment(path, *overrides, **values):
    return load_experiment(path, list(overrides), values)


def test_ray_collection_writes_the_same_shards_as_local(ray_pool, tmp_path, monkeypatch):
    from plastic_torch.app.stages import collect

    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.toml").write_text(CONFIG)
    for exp in (
        _experiment(tmp_path / "w.toml", "workers.backend='local'"),  # in this process
        _experiment(tmp_path / "w.toml", "name='w_ray'", "workers.backend='ray'"),
    ):
        collect.run(exp, RunDir.for_experiment(exp))
    for teammate in ("playmaker", "soloist"):
        local = load_transitions(tmp_path / "runs" / "w__0" / "data" / teammate)
        remote = load_transitions(tmp_path / "runs" / "w_ray__0" / "data" / teammate)
        assert torch.equal(local["episode"].unique(), torch.arange(120))
        # a shard's data depends on its seed only, not on the worker or the order
        assert (local == remote).all()


@pytest.mark.slow
def test_reproduce_locally_and_on_ray_gives_the_same_statistics(tmp_path, monkeypatch):
    """The same config, local vs Ray with 2 workers: identical data and library (shards are
    seeded), and the same evaluation chunks (seeded per chunk), so the same goal rates; the
    libraries' weights differ by float rounding, so each method's rate over all trials x
    episodes is compared by a two-proportion test (p > 0.001)."""
    from plastic_torch.app.stages import reproduce

    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.toml").write_text(CONFIG)
    results = {}
    for name, extra in (
        ("local", ["workers.backend='local'"]),
        ("ray", ["workers.backend='ray'", "workers.num_workers=2"]),
    ):
        exp = _experiment(
            tmp_path / "w.toml",
            f"name='{name}'",
            *extra,
            **{"evaluate.trials": 200, "evaluate.episodes": 3, "crossplay.episodes": 20},
            **{"evaluate.methods": ("plastic", "correct", "random", "combined", "bandit")},
        )
        reproduce.run(exp, RunDir.for_experiment(exp))
        folder = tmp_path / "runs" / f"{name}__0" / "results" / "results.json"
        results[name] = json.loads(folder.read_text())["fraction"]
    n = 200 * 3
    cross = {
        name: json.loads(
            (tmp_path / "runs" / f"{name}__0" / "results" / "crossplay.json").read_text()
        )
        for name in ("local", "ray")
    }  # the ray run's rows ran as 2 chunks on 2 workers
    assert cross["local"]["rows"] == cross["ray"]["rows"]
    assert cross["local"]["episodes"] == cross["ray"]["episodes"]
    for method in results["local"]:
        k1 = round(sum(results["local"][method]) * 200)
        k2 = round(sum(results["ray"][method]) * 200)
        _, p = two_proportion_test(k1, n, k2, n)
        assert p > 1e-3, (method, k1, k2)


def test_chunk_slices_cover_the_range_in_order():
    from plastic_torch.workers import chunk_slices

    assert chunk_slices(10, 3) == [slice(0, 3), slice(3, 7), slice(7, 10)]
    assert chunk_slices(2, 5) == [slice(0, 1), slice(1, 2)]  # never an empty chunk
    assert chunk_slices(7, 1) == [slice(0, 7)]
    with pytest.raises(ValueError, match=r"workers\.chunks = 0"):
        WorkerSettings(chunks=0)


def _threads_and_pid(x):
    return torch.get_num_threads(), os.getpid(), x * x


def test_worker_processes_run_every_item_with_one_thread_each():
    from plastic_torch.workers import ProcessPool

    with ProcessPool(WorkerSettings(backend="processes", num_workers=2, torch_threads=1)) as pool:
        results = dict(pool.run(_threads_and_pid, range(6)))
    assert {k: v[2] for k, v in results.items()} == {k: k * k for k in range(6)}
    assert {v[0] for v in results.values()} == {1}
    assert os.getpid() not in {v[1] for v in results.values()}


def test_processes_give_the_results_of_the_same_chunks_in_this_process(tmp_path, monkeypatch):
    """Collection, training and evaluation on 2 worker processes equal the same work here:
    the data and evaluation bit for bit, the library's weights to float rounding (the fits
    here use torch's threads, the workers one thread each)."""
    from plastic_torch.app.stages import collect, train
    from plastic_torch.app.stages.methods import run_methods, trial_types
    from plastic_torch.app.task import load_library, task_spec

    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.toml").write_text(CONFIG)
    runs, libraries = {}, {}
    for backend in ("local", "processes"):
        exp = _experiment(
            tmp_path / "w.toml",
            f"name='{backend}'",
            f"workers.backend='{backend}'",
            "workers.num_workers=2",
        )
        run = RunDir.for_experiment(exp)
        collect.run(exp, run)
        train.run(exp, run)
        spec = task_spec(exp)
        libraries[backend] = load_library(exp, run.library(), spec)
        library = libraries["local"]  # the same library for both evaluations
        types = trial_types(exp, 12, len(library))
        methods = ["plastic", "random"]
        runs[backend] = run_methods(exp, spec, library, library.names, methods, types, 2)
    for teammate in ("playmaker", "soloist"):
        local = load_transitions(tmp_path / "runs" / "local__0" / "data" / teammate)
        procs = load_transitions(tmp_path / "runs" / "processes__0" / "data" / teammate)
        assert (local == procs).all()
    for a, b in zip(runs["local"], runs["processes"], strict=True):
        assert torch.equal(a.scored, b.scored) and a.method == b.method
    local, procs = libraries["local"], libraries["processes"]
    assert procs.names == local.names == ["playmaker", "soloist"]
    for x, y in zip(
        [*local.entries.values(), local.combined], [*procs.entries.values(), procs.combined]
    ):
        assert x.name == y.name and x.info["transitions"] == y.info["transitions"]
        torch.testing.assert_close(x.q.state_dict(), y.q.state_dict(), rtol=1e-4, atol=1e-3)
        if x.model is not None:
            torch.testing.assert_close(x.model.state_dict(), y.model.state_dict())
    # the chunks, not the workers, decide the results: one worker playing 2 chunks
    exp = _experiment(
        tmp_path / "w.toml", "name='local'", "workers.backend='local'", "workers.num_workers=1"
    )
    assert (exp.workers.num_workers, exp.workers.chunks) == (1, DEFAULT_CHUNKS)
    library = load_library(exp, RunDir.for_experiment(exp).library(), task_spec(exp))
    one = run_methods(exp, task_spec(exp), library, library.names, methods, types, 2)
    for a, b in zip(runs["local"], one, strict=True):
        assert torch.equal(a.scored, b.scored)


def _sleep_then_report(seconds):
    import signal
    import time

    time.sleep(seconds)
    return os.getpid(), signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (read from /proc, so that it does not
    depend on who reaps the child)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_stopped_run_stops_its_worker_processes_at_once():
    """Ctrl-C reaches the whole process group: the workers ignore it, and the driver, whose
    loop it interrupts, stops them rather than waiting for the long item to finish."""
    import time

    from plastic_torch.workers import ProcessPool

    pool = ProcessPool(WorkerSettings(backend="processes", num_workers=2, torch_threads=1))
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt), pool:
        for item, (pid, ignores_sigint) in pool.run(_sleep_then_report, [0.0, 120.0, 120.0]):
            assert item == 0.0 and ignores_sigint and pid != os.getpid()
            workers = list(pool.executor._processes.values())
            assert len(workers) == 2 and all(process.is_alive() for process in workers)
            raise KeyboardInterrupt  # as Ctrl-C in the driver's loop
    assert time.monotonic() - started < 60, "the workers finished their items first"
    deadline = time.monotonic() + 30
    while any(_running(p.pid) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_running(p.pid) for p in workers), "a worker process is still running"
