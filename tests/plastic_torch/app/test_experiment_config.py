"""Experiment configs: the shipped ones load, bad ones are refused by name, overrides apply."""

from __future__ import annotations

from pathlib import Path

import pytest

from plastic_torch.app.config import load_experiment

CONFIGS = sorted((Path(__file__).parents[3] / "configs").glob("*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_load(path):
    exp = load_experiment(path)
    assert exp.collect.episodes > 0 and exp.fqi.iterations > 0
    assert len(exp.env.teammates) == 7


def test_paper_budgets_in_the_presets():
    for name in ("limited", "full"):
        exp = load_experiment(CONFIGS[0].parent / f"{name}.toml")
        assert exp.collect.episodes == 100_000 and exp.preset == name


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[fqii]\niterations = 3\n", "fqii"),
        ("[fqi]\niteratons = 3\n", "iteratons"),
        ("[collect]\nepisodes = -5\n", "episodes"),
        ("[q]\nhead = 'transformer'\n", "head"),
        ("[env]\ncolour = 'red'\n", "colour"),
        ("[fqi\n", "not valid TOML"),
        ("[heldout]\nvariants = 'plastic_returns'\n", "must be a list"),
        ("[heldout]\nvariants = ['bandit']\n", "the paper's methods always run"),
    ],
)
def test_bad_configs_name_the_problem(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=needle):
        load_experiment(path)


def test_overrides_and_missing_file(tmp_path):
    exp = load_experiment(None, ["fqi.iterations=7", "collect.episodes=12", "name=x"])
    assert (exp.fqi.iterations, exp.collect.episodes, exp.name) == (7, 12, "x")
    with pytest.raises(ValueError, match="does not exist"):
        load_experiment(tmp_path / "nope.toml")


def test_heldout_runs_the_paper_s_methods_with_the_variants_after_plastic():
    from plastic_torch.app.stages.heldout import heldout_methods

    exp = load_experiment(None, ['heldout.variants=["plastic_returns", "plastic_expected"]'])
    sampled, loo = heldout_methods(exp)
    assert sampled == (
        "plastic",
        "plastic_returns",
        "plastic_expected",
        "combined",
        "bandit",
        "random",
    )
    assert loo == ("plastic", "plastic_returns", "plastic_expected", "bandit", "random")
    assert heldout_methods(load_experiment(None, ["heldout.variants=[]"]))[1] == (
        "plastic",
        "bandit",
        "random",
    )
    with pytest.raises(ValueError, match="unknown method"):
        heldout_methods(load_experiment(None, ['heldout.variants=["plastik"]']))


def test_the_device_reaches_fqi_and_cli_device_beats_the_config(tmp_path):
    from plastic_torch.app.cli import _experiment, build_parser

    exp = load_experiment(None)
    assert exp.device == "cpu" and exp.fqi.device == "cpu"
    path = tmp_path / "exp.toml"
    path.write_text('device = "cpu"\n[fqi]\ndevice = "cpu"\n')  # the same device twice is fine
    assert load_experiment(path).fqi.device == "cpu"
    argv = ["train", "--config", str(path), "--set", "device='cuda:3'", "--device", "cpu"]
    assert _experiment(build_parser().parse_args(argv)).device == "cpu"  # flag > --set > file


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["device='meta'"], "device = 'meta': the stages run on 'cpu' or 'cuda"),
        (["device='tpu'"], "device = 'tpu' is not a torch device"),
        (["fqi.device='cuda'"], r"\[fqi\] device = 'cuda' differs from the experiment's device"),
    ],
)
def test_bad_devices_name_the_problem(overrides, needle):
    with pytest.raises(ValueError, match=needle):
        load_experiment(None, overrides)


@pytest.mark.skipif(
    __import__("torch").cuda.is_available(), reason="checks the error on a machine without CUDA"
)
def test_cuda_without_a_gpu_is_refused_before_anything_runs():
    with pytest.raises(ValueError, match="CUDA is not available here"):
        load_experiment(None, ["device='cuda'"])


@pytest.mark.skipif(
    __import__("torch").cuda.is_available(), reason="checks the error on a machine without CUDA"
)
@pytest.mark.parametrize(
    "argv",
    [
        ["soak", "--episodes", "10", "--device", "cuda"],
        ["soak", "--episodes", "10", "--set", "device='cuda'"],  # the config's device counts too
        ["collect", "--set", "collect.episodes=1", "--device", "cuda"],
    ],
)
def test_cli_refuses_an_unavailable_device_with_exit_2(argv, capsys, tmp_path, monkeypatch):
    from plastic_torch.app.cli import main

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert "CUDA is not available here" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()  # refused before anything was written
