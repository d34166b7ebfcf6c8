"""Throughput and memory benchmarks of the simulator; ``plastic bench`` prints their JSON.

Each record is measured in a fresh subprocess so that its ``peak_rss_mb`` is its own::

    {"name": "sim/limited/random_commands", "num_envs": 4096, "cycles_per_s": ...,
     "episodes_per_s": ..., "peak_rss_mb": ..., "device": "cpu", "threads": 2}

``cycles_per_s`` counts simulated cycles summed over the batch; ``decisions_per_s`` (env records
only) the ad hoc agent's decisions. Scenarios live in :data:`SCENARIOS`; a scenario builds a
``step()`` closure that advances its batch and returns ``(cycles, episodes ended, decisions)``.

:func:`compare_records` measures one scenario against another in the same process, alternately
(``plastic bench --name env/limited/random_actions --against sim/limited/scripted``): on a shared
machine whose speed drifts by 10 % from minute to minute, that is how a ratio of two rates is
measured reliably.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch

from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Commands

__all__ = [
    "SCENARIOS",
    "BenchRecord",
    "Comparison",
    "compare_records",
    "register_scenario",
    "run_record",
    "run_suite",
    "scripted_scenario",
]

#: A scenario: (batch_size, device, seed) -> a step function returning
#: (cycles simulated, episodes ended, decisions taken) summed over the batch.
Scenario = Callable[[int, str, int], Callable[[], tuple[int, int, int]]]
SCENARIOS: dict[str, Scenario] = {}


def register_scenario(name: str) -> Callable[[Scenario], Scenario]:
    def wrap(fn: Scenario) -> Scenario:
        SCENARIOS[name] = fn
        return fn

    return wrap


def _random_commands(preset: str) -> Scenario:
    def build(batch_size: int, device: str, seed: int):
        config = HFOConfig.preset(preset)
        sim = HFOSimulator(config, batch_size, device=device, seed=seed, autoreset=True)
        gen = torch.Generator(device=device).manual_seed(seed + 1)
        # a pool of pre-drawn random commands, so that drawing them is not what gets measured
        pool = [Commands.random(batch_size, config.num_players, gen, device) for _ in range(16)]
        counter = iter(range(1 << 62))

        return _cycle_stepper(sim, lambda: sim.step(pool[next(counter) % len(pool)]))

    return build


def _cycle_stepper(sim: HFOSimulator, advance: Callable[[], object]):
    """Wrap a one-cycle ``advance`` of an auto-resetting batch as a scenario step."""

    def step() -> tuple[int, int, int]:
        before = sim.state.cycle
        advance()
        # an episode restarted by the reset has a cycle counter that did not grow
        return sim.batch_size, int((sim.state.cycle <= before).sum()), 0

    return step


def scripted_scenario(preset: str, defense=None) -> Scenario:
    """Every player scripted; the seven teammate types spread over the batch; ``defense``: a
    :class:`~envs.hfo.behaviors.DefenseStyle` (default: the preset's)."""

    def build(batch_size: int, device: str, seed: int):
        from envs.hfo.behaviors import STYLES, ScriptedMatch, ScriptedTeam

        config = HFOConfig.preset(preset)
        team = ScriptedTeam(config, tuple(STYLES), defense=defense, device=device)
        types = torch.arange(batch_size, device=device) % len(STYLES)
        match = ScriptedMatch(config, team, types, batch_size, device=device, seed=seed)
        return _cycle_stepper(match.sim, match.step)

    return build


def _env_random_actions(preset: str, mode: str) -> Scenario:
    """The torchrl environment: random legal high-level actions, decisions per second."""

    def build(batch_size: int, device: str, seed: int):
        from envs.hfo.env import make_env
        from envs.hfo.reference_agents import RandomLegalPolicy

        env = make_env(preset, num_envs=batch_size, device=device, seed=seed, mode=mode)
        return _env_stepper(env, RandomLegalPolicy(seed, device))

    return build


def _env_stepper(env, policy: Callable):
    """A scenario step of ``env`` driven by ``policy``: one env step, then a partial reset of
    the ended episodes, as a collector does."""
    holder = {"td": env.reset()}

    def step() -> tuple[int, int, int]:
        td = env.step(policy(holder["td"]))["next"]
        done = td["done"]
        # counted before the reset, which writes the new episodes' rows (0 cycles) into ``td``:
        # an episode that ended in this step played its last cycles too
        counts = int(td["cycles"].sum()), int(done.sum()), int(td["decision"].sum())
        holder["td"] = env.reset(td.set("_reset", done.clone())) if done.any() else td
        return counts

    return step


SCENARIOS["sim/limited/random_commands"] = _random_commands("limited")
SCENARIOS["sim/full/random_commands"] = _random_commands("full")
SCENARIOS["sim/limited/scripted"] = scripted_scenario("limited")
SCENARIOS["sim/full/scripted"] = scripted_scenario("full")
SCENARIOS["env/limited/random_actions"] = _env_random_actions("limited", "async")
SCENARIOS["env/full/random_actions"] = _env_random_actions("full", "async")
SCENARIOS["env/limited/random_actions_sync"] = _env_random_actions("limited", "sync")
SCENARIOS["env/full/random_actions_sync"] = _env_random_actions("full", "sync")


@dataclass
class BenchRecord:
    name: str
    num_envs: int
    cycles_per_s: float
    episodes_per_s: float
    decisions_per_s: float | None
    peak_rss_mb: float
    device: str
    threads: int


def run_record(
    name: str, batch_size: int, device: str = "cpu", seconds: float = 3.0, seed: int = 0
) -> BenchRecord:
    """Measure one scenario in this process: warm up, then step for ``seconds``."""
    step = _warm_scenario(name, batch_size, device, seed)
    cycles, ended, decisions, elapsed = _measure(step, seconds, device)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return BenchRecord(
        name=name,
        num_envs=batch_size,
        cycles_per_s=round(cycles / elapsed, 1),
        episodes_per_s=round(ended / elapsed, 1),
        decisions_per_s=round(decisions / elapsed, 1) if decisions else None,
        peak_rss_mb=round(peak_kb / 1024, 1),
        device=device,
        threads=torch.get_num_threads(),
    )


def _warm_scenario(name: str, batch_size: int, device: str, seed: int):
    if name not in SCENARIOS:
        raise KeyError(f"unknown benchmark {name!r}; known: {sorted(SCENARIOS)}")
    step = SCENARIOS[name](batch_size, device, seed)
    for _ in range(5):
        step()
    return step


def _measure(step, seconds: float, device: str) -> tuple[int, int, int, float]:
    """Step for ``seconds``: (cycles, episodes ended, decisions, elapsed seconds)."""
    _sync(device)
    cycles = ended = decisions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        c, e, d = step()
        cycles, ended, decisions = cycles + c, ended + e, decisions + d
    _sync(device)
    return cycles, ended, decisions, time.perf_counter() - start


@dataclass
class Comparison:
    name: str
    baseline: str
    num_envs: int
    cycles_per_s: float  # median over the rounds
    baseline_cycles_per_s: float  # median over the rounds
    ratio: float  # median of the rounds' ratios
    ratio_min: float
    ratio_max: float
    ratio_quartiles: tuple[float, float]  # the rounds' 25th and 75th percentiles
    rounds: int
    device: str
    threads: int


def compare_records(
    name: str,
    baseline: str,
    batch_size: int,
    device: str = "cpu",
    rounds: int = 10,
    seconds: float = 1.0,
    seed: int = 0,
) -> Comparison:
    """``name``'s cycles/s as a fraction of ``baseline``'s, both built in this process.

    Each round measures the baseline, ``name`` and the baseline again for ``seconds`` each, and
    divides ``name``'s rate by the mean of the two baseline rates; the result is the median over
    the rounds (with their range and quartiles). Drifts of the machine's speed slower than a
    round cancel.
    """
    if rounds < 1:
        raise ValueError(f"rounds = {rounds}: need at least 1")
    step = _warm_scenario(name, batch_size, device, seed)
    base_step = _warm_scenario(baseline, batch_size, device, seed)

    def rate(advance) -> float:
        cycles, _, _, elapsed = _measure(advance, seconds, device)
        return cycles / elapsed

    rates, base_rates, ratios = [], [], []
    for _ in range(rounds):
        before, own, after = rate(base_step), rate(step), rate(base_step)
        rates.append(own)
        base_rates.append((before + after) / 2)
        ratios.append(own / base_rates[-1])
    return Comparison(
        name=name,
        baseline=baseline,
        num_envs=batch_size,
        cycles_per_s=round(statistics.median(rates), 1),
        baseline_cycles_per_s=round(statistics.median(base_rates), 1),
        ratio=round(statistics.median(ratios), 3),
        ratio_min=round(min(ratios), 3),
        ratio_max=round(max(ratios), 3),
        ratio_quartiles=_quartiles(ratios),
        rounds=rounds,
        device=device,
        threads=torch.get_num_threads(),
    )


def _quartiles(values: list[float]) -> tuple[float, float]:
    """The 25th and 75th percentiles of ``values`` (both the value itself for one)."""
    if len(values) == 1:
        return (round(values[0], 3),) * 2
    low, _, high = statistics.quantiles(values, n=4, method="inclusive")
    return round(low, 3), round(high, 3)


def _sync(device: str) -> None:
    if str(device).startswith("cuda"):
        torch.cuda.synchronize()


def run_suite(
    names: list[str] | None = None,
    batch_sizes: tuple[int, ...] = (256, 1024, 4096),
    device: str = "cpu",
    seconds: float = 3.0,
    isolate: bool = True,
) -> list[dict]:
    """Every (scenario, batch size) record; each in its own subprocess when ``isolate``."""
    records = []
    for name in names or sorted(SCENARIOS):
        if name not in SCENARIOS:
            raise KeyError(f"unknown benchmark {name!r}; known: {sorted(SCENARIOS)}")
        for batch in batch_sizes:
            if isolate:
                cmd = [sys.executable, "-m", "envs.hfo.tools.bench", "--one", name, str(batch)]
                cmd += ["--device", device, "--seconds", str(seconds)]
                out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
                records.append(json.loads(out.strip().splitlines()[-1]))
            else:
                records.append(run_record(name, batch, device, seconds).__dict__)
    return records


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--one", nargs=2, metavar=("NAME", "B"), help="measure one record")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args(argv)
    if args.one:
        record = run_record(args.one[0], int(args.one[1]), args.device, args.seconds)
        print(json.dumps(record.__dict__))
    else:
        print(json.dumps(run_suite(device=args.device, seconds=args.seconds), indent=1))


if __name__ == "__main__":
    main()
