"""The experiment stages on CUDA give the CPU's statistics (within noise): collect, train and
evaluate of a small experiment run once with ``--device cpu`` and once with ``--device cuda``.

Skipped without a CUDA device (CI has none); ``make gpu-check`` runs these on a GPU machine.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from plastic_torch.app.config import load_experiment
from plastic_torch.collect import load_transitions
from plastic_torch.evaluate import two_proportion_test
from plastic_torch.train import fit_policy
from tests.plastic_torch.app.tiny_experiment import tiny_config

pytestmark = [
    pytest.mark.cuda,
    pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device"),
]

REPO = Path(__file__).parents[3]
TRIALS, EPISODES = 200, 5  # 1,000 episodes per method and device


def _plastic(args: list[str], cwd: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "plastic_torch.app.cli", *args],
        cwd=cwd,
        # the repo first, then what the caller's path holds (on the GPU machine: carried wheels)
        env={
            **os.environ,
            "PYTHONPATH": os.pathsep.join((str(REPO), os.environ.get("PYTHONPATH", ""))),
        },
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The same experiment (its own name per device) reproduced on each device."""
    root = tmp_path_factory.mktemp("devices")
    out = {}
    for device in ("cpu", "cuda"):
        (root / f"{device}.toml").write_text(
            tiny_config(device, episodes=400, shard_episodes=200, capacity=5000)
        )
        _plastic(
            [
                "reproduce",
                "--config",
                f"{device}.toml",
                "--device",
                device,
                "--trials",
                str(TRIALS),
                "--episodes",
                str(EPISODES),
                "--cross-play-episodes",
                "40",
            ],
            root,
        )
        out[device] = root / "runs" / f"{device}__0"
    return out


def test_collection_on_cuda_has_the_cpu_statistics(runs):
    for teammate in ("playmaker", "soloist"):
        cpu, cuda = (load_transitions(runs[d] / "data" / teammate) for d in ("cpu", "cuda"))
        assert cuda["observation"].device.type == "cpu"  # shards are stored on the CPU
        assert int(cpu["done"].sum()) == int(cuda["done"].sum()) == 400  # episodes
        per_episode = [d.shape[0] / 400 for d in (cpu, cuda)]
        assert per_episode[1] == pytest.approx(per_episode[0], rel=0.15)
        goals = [int((d["done"] & (d["reward"] > 0)).sum()) for d in (cpu, cuda)]
        _, p = two_proportion_test(goals[0], 400, goals[1], 400)
        assert p > 1e-3, (teammate, goals)


def test_fqi_on_cuda_fits_the_cpu_q_on_the_same_data(runs):
    exp = load_experiment(None, ["fqi.iterations=3", "fqi.progress=false"])
    data = load_transitions(runs["cpu"] / "data" / "playmaker")
    cuda_fqi = dataclasses.replace(exp.fqi, device="cuda")
    q_cpu, _ = fit_policy(data, exp.q, exp.fqi, 11)
    q_cuda, _ = fit_policy(data, exp.q, cuda_fqi, 11)
    obs = data["observation"][:2000].float()
    a, b = q_cpu.q_values(obs), q_cuda.q_values(obs.cuda()).cpu()
    assert (a.argmax(1) == b.argmax(1)).float().mean() > 0.95
    assert (a - b).abs().mean() < 0.01 * a.abs().mean()


def test_evaluation_on_cuda_has_the_cpu_statistics(runs):
    results = {
        d: json.loads((runs[d] / "results" / "results.json").read_text()) for d in ("cpu", "cuda")
    }
    n = TRIALS * EPISODES
    for method in results["cpu"]["fraction"]:
        k = [round(sum(results[d]["fraction"][method]) * TRIALS) for d in ("cpu", "cuda")]
        _, p = two_proportion_test(k[0], n, k[1], n)
        assert p > 1e-3, (method, k)
    cross = [json.loads((runs[d] / "results" / "crossplay.json").read_text()) for d in runs]
    assert cross[0]["rows"] == cross[1]["rows"]
