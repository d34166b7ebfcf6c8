"""Experiment configs: the shipped ones load, bad ones are refused by name, overrides apply."""

from __future__ import annotations

from pathlib import Path

import pytest

from plastic_torch.experiment import load_experiment

CONFIGS = sorted((Path(__file__).parents[2] / "configs").glob("*.toml"))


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
