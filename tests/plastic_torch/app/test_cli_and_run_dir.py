"""The joining layer's bookkeeping: flags are config fields, seeds are named streams, run
folders record their config and provenance."""

from __future__ import annotations

import argparse
import json

import pytest
import tomllib

from plastic_torch.app.cli import FLAGS, _experiment, build_parser, main
from plastic_torch.app.config import config_document, field_type, load_experiment, to_toml
from plastic_torch.app.run_dir import RunDir
from plastic_torch.app.seeds import STREAMS, derive_seed

META_FLAGS = {"--help", "--config", "--set"}  # the config itself, not one of its fields


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_flag_of_every_command_is_a_config_field():
    commands = _subparsers(build_parser())
    assert set(commands) == set(FLAGS)
    for command, sub in commands.items():
        for action in sub._actions:
            flags = [f for f in action.option_strings if f.startswith("--")]
            if not flags or set(flags) & META_FLAGS:
                continue
            flag = flags[0]  # --gif (and --no-gif) for a bool
            path = FLAGS[command].get(flag)
            assert path is not None, f"plastic {command} {flag} maps to no config field"
            assert action.dest == path
            field_type(path)  # KeyError if the field does not exist


def _parse(*argv: str):
    return _experiment(build_parser().parse_args(list(argv)))


def test_a_flag_sets_the_same_field_as_set_and_unset_flags_keep_the_config(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text("[evaluate]\ntrials = 40\nepisodes = 3\n")
    by_flag = _parse("evaluate", "--config", str(path), "--trials", "12", "--methods", "a,b")
    by_set = load_experiment(path, ["evaluate.trials=12", "evaluate.methods=['a', 'b']"])
    assert by_flag.evaluate == by_set.evaluate
    assert by_flag.evaluate.episodes == 3  # not given: the file's value, not a CLI default
    assert _parse("bench", "--num-envs", "256", "1024", "--in-process").bench.num_envs == (
        256,
        1024,
    )
    assert _parse("capacity", "--capacities", "10,20").capacity.capacities == (10, 20)


def test_preset_reaches_every_stage_and_names_the_run():
    for command in ("collect", "train", "evaluate", "crossplay", "heldout", "reproduce"):
        exp = _parse(command, "--preset", "full")
        assert exp.preset == "full" and exp.hfo_config().num_offense == 4
        assert RunDir.for_experiment(exp).root.name == "full__0"


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["env.teammates='presser'"], r"must be a list of names, e.g. \['presser'\]"),
        (["collect.episodes='many'"], r"\[collect\]"),
        (["seed='zero'"], "seed = 'zero' must be a int"),
        (["evaluate.trials=0"], r"\[evaluate\] trials = 0: must be an integer >= 1"),
        (["evaluate.episodes=2.5"], r"\[evaluate\] episodes = 2.5"),
        (["fqi.seed=3"], r"\[fqi\] seed: a table takes its seed from the experiment's top-level"),
        (["collect.types=['nope']"], r"\[collect\] types \['nope'\] are not in \[env\]"),
        (["hfo.num_offense=12"], "num_offense"),
    ],
)
def test_bad_values_are_refused_by_name(overrides, needle):
    with pytest.raises(ValueError, match=needle):
        load_experiment(None, overrides)


def test_seeds_come_from_named_streams_of_the_one_seed():
    assert derive_seed(0, "collect.env", 3) == 3
    assert derive_seed(2, "collect.policy", 1, 0) != derive_seed(2, "collect.policy", 0, 0)
    assert derive_seed(5, "eval.env", 1) != derive_seed(6, "eval.env", 1)
    with pytest.raises(ValueError, match="unknown seed stream"):
        derive_seed(0, "eval.nope")
    with pytest.raises(ValueError, match="takes 1 key"):
        derive_seed(0, "eval.env")
    exp = load_experiment(None, ["seed=4"])
    assert (exp.collect.seed, exp.fqi.seed, exp.q.seed, exp.model.seed) == (4, 4, 4, 4)
    # every stream is derived from the seed: two experiments' streams differ
    for stream, formula in STREAMS.items():
        keys = [1] * (formula.__code__.co_argcount - 1)
        assert derive_seed(1, stream, *keys) != derive_seed(2, stream, *keys), stream


def test_config_toml_reads_back_as_the_same_config(tmp_path):
    exp = load_experiment(
        None, ["seed=3", "name='x'", "evaluate.trials=9", "env.teammates=['soloist']"]
    )
    text = to_toml(exp)
    tomllib.loads(text)  # valid TOML
    path = tmp_path / "config.toml"
    path.write_text(text)
    again = load_experiment(path)
    assert again.to_dict() == exp.to_dict()


def test_a_stage_records_its_config_and_provenance(tmp_path):
    exp = load_experiment(None, ["name='p'"])
    run = RunDir(tmp_path / "p__0")
    with run.stage(exp, "train", "v9") as record:
        assert (run.root / "config.toml").exists()
        assert not json.loads((run.root / "provenance.json").read_text())["stages"]["train"][
            "finished"
        ]
    saved = json.loads((run.root / "provenance.json").read_text())["stages"]["train"]
    assert saved == record and saved["finished"] is True
    assert saved["env_version"] == "v9" and saved["packages"]["torch"]
    # the config as run: config.toml's fields, which read back as the same experiment
    assert saved["config"] == json.loads(json.dumps(config_document(exp)))
    again = tmp_path / "again.toml"
    again.write_text((run.root / "config.toml").read_text())
    assert json.loads(json.dumps(config_document(load_experiment(again)))) == saved["config"]
    for key in ("git_describe", "git_dirty", "command", "device", "torch_threads", "machine"):
        assert key in saved
    import torch

    assert saved["machine"]["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert saved["wall_s"] >= 0 and saved["peak_memory_mb"] > 0
    with pytest.raises(RuntimeError), run.stage(exp, "evaluate", "v9"):
        raise RuntimeError("boom")
    stages = json.loads((run.root / "provenance.json").read_text())["stages"]
    assert stages["evaluate"]["finished"] is False and stages["train"]["finished"] is True


def test_a_stage_into_another_results_folder_keeps_the_default_record(tmp_path):
    """``plastic evaluate --results eval_x`` records itself, and its config, beside the main
    evaluation."""
    exp = load_experiment(None, ["name='p'"])
    variant_exp = load_experiment(None, ["name='p'", "evaluate.trials=7"])
    run = RunDir(tmp_path / "p__0")
    with run.stage(exp, "evaluate", "v9") as main:
        pass
    with run.stage(variant_exp, "evaluate", "v9", results="eval_x") as variant:
        pass
    stages = json.loads((run.root / "provenance.json").read_text())["stages"]
    assert stages["evaluate"] == main and stages["evaluate:eval_x"] == variant
    assert variant["stage"] == "evaluate" and variant["finished"] is True
    assert load_experiment(run.root / "config.toml").evaluate.trials == exp.evaluate.trials
    assert load_experiment(run.results("eval_x") / "config.toml").evaluate.trials == 7
    assert variant["config"]["evaluate"]["trials"] == 7
    assert main["config"]["evaluate"]["trials"] == exp.evaluate.trials


def test_simulation_commands_take_one_thread_unless_told(monkeypatch):
    import torch

    from plastic_torch.app.cli import set_threads

    before = torch.get_num_threads()
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    try:
        assert set_threads("collect", None) == 1 and torch.get_num_threads() == 1
        assert set_threads("evaluate", 2) == 2 and torch.get_num_threads() == 2  # the config
        monkeypatch.setenv("OMP_NUM_THREADS", "2")
        assert set_threads("bench", None) == 2  # the user's environment
        assert set_threads("train", None) == torch.get_num_threads()  # left as it is
    finally:
        torch.set_num_threads(before)


def test_the_zoo_measures_run_from_the_cli_on_the_configured_types(tmp_path):
    config = tmp_path / "zoo.toml"
    config.write_text('[env]\nteammates = ["striker", "presser"]\n')
    out = tmp_path / "responses.md"
    main(["responses", "--config", str(config), "--episodes", "4", "--out", str(out)])
    table = json.loads(out.with_suffix(".json").read_text())
    assert table["types"] == ["striker", "presser"] and table["episodes"] == 4
    assert table["responses"][-1] == "heuristic" and len(table["goals"]) == 8
    out = tmp_path / "identify.md"
    flags = ["--episodes", "3", "--train-episodes", "5", "--out", str(out)]
    main(["identify", "--config", str(config), *flags])
    result = json.loads(out.with_suffix(".json").read_text())
    assert result["types"] == ["striker", "presser"] and result["episodes"] == 6
    assert result["train_episodes"] == 5
    assert 0.0 <= result["per_episode"] <= 1.0
    with pytest.raises(SystemExit):
        main(["identify", "--config", str(config), "--agent", "clever"])
    # the behaviour report of the team, and of the team without role 0 (Down One: a lone
    # attacker, who has nobody to pass to)
    for flags in ([], ["--down-one"]):
        out = tmp_path / f"behaviors{len(flags)}.md"
        main(["behaviors", "--config", str(config), "--episodes", "3", "--out", str(out), *flags])
        row = next(line for line in out.read_text().splitlines() if line.startswith("| striker |"))
        passes = row.split("|")[6]  # the passes column
        assert passes.startswith(" 0.000 ± 0.000") or not flags
    lone = tmp_path / "lone.toml"
    lone.write_text('[hfo]\nnum_offense = 1\n[env]\nteammates = ["striker"]\n')
    with pytest.raises(SystemExit):
        main(["behaviors", "--config", str(lone), "--down-one", "--episodes", "3"])
