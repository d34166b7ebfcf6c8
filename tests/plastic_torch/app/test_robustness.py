"""Bad input, damaged or stale data, and interruptions: refused early, by name, nothing lost."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from plastic_torch.app.cli import main
from plastic_torch.app.config import load_experiment
from plastic_torch.app.reports.evaluation import top_pick_accuracy, write_report
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.task import library_meta, load_library, task_spec
from plastic_torch.collect import CollectConfig, load_transitions, missing_shards, write_shard
from plastic_torch.evaluate import EvalResult
from plastic_torch.files import check_writable
from plastic_torch.library import LibraryEntry, LibraryError, PolicyLibrary
from plastic_torch.q_function import QConfig
from plastic_torch.tile_coding import TileCodingConfig

CONFIG = CollectConfig(episodes=20, num_envs=4, shard_episodes=10, frames_per_batch=2)


def _shards(folder: Path, inputs=None) -> None:
    for k in range(2):
        data = TensorDict({"x": torch.arange(6.0) + k, "y": torch.ones(6, 3)}, batch_size=[6])
        write_shard(folder, CONFIG, k, data, env_version="v9", inputs=inputs)


def test_a_truncated_shard_is_refused_by_name_left_as_is_and_collected_again(tmp_path):
    folder = tmp_path / "playmaker"
    _shards(folder)
    target = folder / "shard_00001" / "y.memmap"
    target.write_bytes(target.read_bytes()[:30])  # 30 of 72 bytes
    with pytest.raises(ValueError, match=r"shard_00001: y.memmap has 30 bytes, its tensor 72"):
        load_transitions(folder, "v9")
    assert target.stat().st_size == 30  # the check opened no memory map (it did not grow)
    said = []
    assert missing_shards(folder, CONFIG, "v9", log=said.append) == [(1, 10)]
    assert "damaged" in said[0] and "shard_00001" in said[0]


@pytest.mark.parametrize("damage", ["file", "folder", "meta"])
def test_missing_shard_files_are_named(tmp_path, damage):
    folder = tmp_path / "playmaker"
    _shards(folder)
    shard = folder / "shard_00000"
    if damage == "file":
        (shard / "x.memmap").unlink()
        needle = "x.memmap is missing"
    elif damage == "meta":
        (shard / "meta.json").unlink()
        needle = "no readable meta.json"
    else:
        for path in shard.iterdir():
            path.unlink()
        shard.rmdir()
        needle = "no readable meta.json"
    with pytest.raises(ValueError, match=needle):
        load_transitions(folder, "v9")
    assert [k for k, _ in missing_shards(folder, CONFIG, "v9")] == [0]


def test_an_unfinished_collection_is_refused_unless_allowed(tmp_path):
    folder = tmp_path / "playmaker"
    data = TensorDict({"x": torch.arange(6.0)}, batch_size=[6])
    write_shard(folder, CONFIG, 0, data, env_version="v9")
    with pytest.raises(ValueError, match=r"unfinished collection: 1 of 2 shards \(missing \[1\]\)"):
        load_transitions(folder, "v9", require=CONFIG)
    assert len(load_transitions(folder, "v9")) == 6  # allow_partial: what is there


def test_data_from_other_inputs_is_refused_naming_the_fields(tmp_path):
    exp = load_experiment(None)
    spec = task_spec(exp)
    from plastic_torch.app.task import data_inputs

    folder = tmp_path / "playmaker"
    _shards(folder, data_inputs(exp, spec, "playmaker"))
    changed = load_experiment(None, ["hfo.time_limit=300"])
    with pytest.raises(ValueError, match=r"hfo.time_limit: 500 -> 300"):
        missing_shards(folder, CONFIG, "v9", data_inputs(changed, spec, "playmaker"))
    assert len(load_transitions(folder, "v9", data_inputs(exp, spec, "playmaker"))) == 12


def _tiny_library(exp) -> PolicyLibrary:
    spec = task_spec(exp)
    q = QConfig(tile_coding=TileCodingConfig(table_size=64, num_tilings=2))
    entries = [LibraryEntry(t, q.build(spec.num_features, spec.num_actions), None) for t in "ab"]
    return PolicyLibrary(library_meta(exp, spec), entries)


def test_a_library_trained_from_other_settings_is_refused_naming_them(tmp_path):
    exp = load_experiment(None)
    _tiny_library(exp).save(tmp_path / "library")
    assert len(load_library(exp, tmp_path / "library", task_spec(exp))) == 2
    mlp = load_experiment(None, ["q.head='mlp'", "fqi.iterations=3"])
    with pytest.raises(LibraryError, match=r"fqi.iterations: 30 -> 3; q.head: 'linear' -> 'mlp'"):
        load_library(mlp, tmp_path / "library", task_spec(mlp))


def test_a_run_folder_is_worked_in_by_one_process_at_a_time(tmp_path):
    exp = load_experiment(None)
    run = RunDir(tmp_path / "x__0")
    busy = pytest.raises(ValueError, match=r"in use by plastic \(pid \d+\)")
    with run.stage(exp, "collect", "v9"), busy, run.stage(exp, "train", "v9"):
        pass
    with run.stage(exp, "train", "v9"):  # free again
        pass


def test_an_unwritable_results_folder_is_found_before_the_work(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="cannot write into"):
        check_writable(tmp_path / "file" / "results")


def test_beliefs_are_drawn_for_fewer_trials_than_four_and_results_replace_whole(tmp_path):
    beliefs = torch.full((2, 3, 2), 0.5)
    result = EvalResult(
        "plastic", torch.zeros(2, 3, dtype=torch.bool), torch.tensor([0, 1]), beliefs
    )
    out = write_report([result], tmp_path, "limited", {"trials": 2, "types": ["a", "b"]})
    assert (out / "beliefs.png").stat().st_size > 0
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left beside the results
    assert json.loads((out / "results.json").read_text())["fraction"]["plastic"] == [0.0] * 3


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["evaluate", "--trials", "0"], "trials = 0: must be an integer >= 1"),
        (["evaluate", "--trials", "-3"], "trials = -3"),
        (["evaluate", "--episodes", "-1"], "episodes = -1"),
        (["collect", "--set", "env.teammates=['presser', 'my.module:Nope']"], "my.module:Nope"),
        (["collect", "--set", "env.teammates='presser'"], "must be a list of names"),
        (["collect", "--set", "collect.num_envs='many'"], "[collect] num_envs = 'many' must be"),
        (["evaluate"], "library"),  # no library in the run folder yet
        (["train"], "progress.json"),  # nothing collected yet
        (["collect", "--config", "empty.toml"], "empty.toml sets nothing: it would run the paper"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty.toml").write_text("# nothing set\n")
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1


def test_ctrl_c_stops_with_a_line_and_exit_130(tmp_path, monkeypatch, capsys):
    from plastic_torch.app import stages

    def interrupted(exp, run_dir):
        raise KeyboardInterrupt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(stages.STAGES, "collect", interrupted)
    with pytest.raises(SystemExit) as stop:
        main(["collect"])
    assert stop.value.code == 130
    assert "interrupted; finished work is kept" in capsys.readouterr().err


def test_an_evaluation_reuses_the_chunks_an_earlier_run_finished(tmp_path, monkeypatch):
    from plastic_torch.app.stages import methods
    from plastic_torch.app.stages.cache import PieceCache

    exp = load_experiment(None, ["workers.backend='local'"])  # 2 chunks, played here
    spec, library = task_spec(exp), _tiny_library(exp)
    teammates = ["playmaker", "soloist"]
    types = torch.tensor([0, 1, 1, 0])
    cache = PieceCache(tmp_path / "pieces")
    key = {"library": "tiny"}
    first = methods.run_methods(
        exp, spec, library, teammates, ["random"], types, 2, cache=cache, key=key
    )
    assert len(list((tmp_path / "pieces").glob("random__*.pt"))) == 2  # one per chunk

    def must_not_play(job):
        raise AssertionError("a finished chunk was played again")

    monkeypatch.setattr(methods, "_trials_chunk", must_not_play)
    again = methods.run_methods(
        exp, spec, library, teammates, ["random"], types, 2, cache=cache, key=key
    )
    assert torch.equal(first[0].scored, again[0].scored)
    with pytest.raises(AssertionError, match="played again"):  # another key: played again
        methods.run_methods(
            exp, spec, library, teammates, ["random"], types, 2, cache=cache, key={"x": 1}
        )


def test_the_report_gives_plastics_top_pick_accuracy_by_hand(tmp_path):
    # 4 trials x 5 episodes x 2 entries; true types 0, 1, 1, 0; after episode 1 trials 0 and 1
    # believe the right entry most (trial 2's tie counts for entry 0), after episode 5 trial 2
    # too
    beliefs = torch.full((4, 5, 2), 0.5)
    beliefs[0, :, 0] = 0.9
    beliefs[1, :, 1] = 0.8
    beliefs[2, 4, 1] = 0.7
    beliefs[3, :, 1] = 0.6
    scored = torch.zeros(4, 5, dtype=torch.bool)
    result = EvalResult("plastic", scored, torch.tensor([0, 1, 1, 0]), beliefs)
    assert top_pick_accuracy(result) == {1: 0.5, 5: 0.75}
    beliefs[2, 0] = torch.tensor([0.4, 0.6])  # trial 2 now right after episode 1 ...
    beliefs[0, 0] = torch.tensor([0.3, 0.7])  # ... and trial 0 wrong
    out = write_report([result], tmp_path, "limited", {"trials": 4, "types": ["a", "b"]})
    assert json.loads((out / "results.json").read_text())["plastic_top_pick"] == {
        "1": 0.5,
        "5": 0.75,
    }
    assert "0.500 after episode 1, 0.750 after episode 5" in (out / "table.md").read_text()
    # any method that keeps beliefs gets its line; one without (random) does not
    bayes = EvalResult("bayes", scored, result.true_types, beliefs.flip(-1))  # always wrong
    random = EvalResult("random", scored, result.true_types)
    out = write_report([result, bayes, random], tmp_path / "all", "limited", {"trials": 4})
    summary = json.loads((out / "results.json").read_text())
    assert summary["top_pick"] == {
        "plastic": {"1": 0.5, "5": 0.75},
        "bayes": {"1": 0.5, "5": 0.25},  # from the flipped beliefs
    }
    assert "`bayes`'s top pick is the true type" in (out / "table.md").read_text()
    meta = {"types": ["a", "b"], "true_types": ["x", "y"]}  # held-out types: no top pick
    held = write_report([result], tmp_path / "held", None, meta)
    assert json.loads((held / "results.json").read_text())["plastic_top_pick"] == {}


def test_beliefs_of_held_out_types_name_them_apart_from_the_entries(tmp_path):
    beliefs = torch.full((3, 2, 2), 0.5)  # 2 library entries, trials of held-out types 0..4
    scored = torch.zeros(3, 2, dtype=torch.bool)
    result = EvalResult("plastic", scored, torch.tensor([4, 0, 3]), beliefs)
    meta = {"types": ["a", "b"], "true_types": [f"style {k}" for k in range(5)]}
    write_report([result], tmp_path, None, meta)
    assert (tmp_path / "beliefs.png").stat().st_size > 0
