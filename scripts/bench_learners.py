"""The learners' hot paths, each form against the other, alternately in one process.

- ``cmac``: the visit-normalised CMAC step's two paths (``cmac_update``): gathering each entry's
  visit count, against whole-table passes (``index_add_`` of the steps and of the visits), at
  several batch sizes; ``DENSE_UPDATE_RATIO`` picks between them. The whole-table path also
  with int64 indices (``INT32_INDEX_LIMIT = 0``), as it ran before int32 became the default.
- ``nearest``: the teammate models' nearest stored state, one ``torch.cdist`` in
  ``use_mm_for_euclid_dist`` mode and a ``min`` against the model's blocked matmul form.
- ``likelihoods``: PLASTIC's likelihoods under 7 models of 50,000 stored states, asked one
  model at a time against one :class:`ModelBank` (what ``PolicyLibrary.likelihoods`` uses).

Synthetic inputs (uniform states, their CMAC tiles); medians of ``--rounds`` alternating rounds.
Usage::

    PYTHONPATH=. python scripts/bench_learners.py [--rounds 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from plastic_torch import q_function
from plastic_torch.model_bank import ModelBank
from plastic_torch.q_function import QConfig, cmac_update
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig


def _alternate(forms: dict[str, Callable[[], object]], rounds: int, repeat: int) -> dict:
    """Median milliseconds per call of each form, the forms alternating round by round."""
    times: dict[str, list[float]] = {name: [] for name in forms}
    for _ in range(rounds):
        for name, fn in forms.items():
            start = time.perf_counter()
            for _ in range(repeat):
                fn()
            times[name].append((time.perf_counter() - start) / repeat * 1000)
    return {name: statistics.median(t) for name, t in times.items()}


def _with(fn: Callable[[], object], **settings: float) -> Callable[[], object]:
    """``fn`` run with q_function's module constants set to ``settings``, then restored."""

    def run():
        saved = {name: getattr(q_function, name) for name in settings}
        for name, value in settings.items():
            setattr(q_function, name, value)
        try:
            return fn()
        finally:
            for name, value in saved.items():
                setattr(q_function, name, value)

    return run


def bench_cmac(rounds: int, features: int = 20, actions: int = 13) -> None:
    g = torch.Generator().manual_seed(0)
    q = QConfig().build(features, actions)
    weight = q.weight.data
    for batch in (1024, 4096, 16384):
        tiles = q.encode(torch.rand(batch, features, generator=g) * 2 - 1)  # [B, n]
        acts = torch.randint(0, actions, (batch,), generator=g)
        targets = torch.randn(batch, generator=g) * 100

        def step(tiles=tiles, acts=acts, targets=targets):
            return cmac_update(weight, tiles, acts, targets, 0.1, visit_normalized=True)

        forms = {
            "gather": _with(step, DENSE_UPDATE_RATIO=0.0),
            "whole-table": _with(step, DENSE_UPDATE_RATIO=float("inf")),
            "whole-table int64": _with(step, DENSE_UPDATE_RATIO=float("inf"), INT32_INDEX_LIMIT=0),
        }
        ms = _alternate(forms, rounds, repeat=5)
        entries = batch * tiles.shape[1]
        print(
            f"cmac B={batch:5d} ({entries / weight.numel():.2f} of the table's entries): "
            + ", ".join(f"{name} {t:.1f} ms" for name, t in ms.items())
        )


def bench_nearest(rounds: int, stored: int = 50_000, dim: int = 14) -> None:
    g = torch.Generator().manual_seed(0)
    states, teammates = torch.rand(stored, dim, generator=g), torch.rand(stored, 3, generator=g)
    config = TeammateModelConfig(chunk_size=65536, compute_mode="use_mm_for_euclid_dist")
    model = NearestNeighborModel(dim, torch.zeros(3, dtype=torch.bool), config)
    model.fit(states, teammates, teammates)
    for queries in (100, 500, 1000):
        s = torch.rand(queries, dim, generator=g)

        def by_cdist(s=s):
            return torch.cdist(s, model.states, compute_mode="use_mm_for_euclid_dist").min(dim=1)

        def by_matmul(s=s):
            return model.nearest(s)

        ms = _alternate({"cdist": by_cdist, "matmul": by_matmul}, rounds, 5)
        same = torch.equal(by_cdist()[1], model.nearest(s)[0])
        print(
            f"nearest {queries:4d} queries x {stored} stored: cdist {ms['cdist']:.1f} ms, "
            f"matmul {ms['matmul']:.1f} ms ({ms['cdist'] / ms['matmul']:.2f}x), "
            f"same rows: {same}"
        )


def bench_likelihoods(rounds: int, models: int = 7, stored: int = 50_000, dim: int = 11) -> None:
    g = torch.Generator().manual_seed(1)
    config = TeammateModelConfig(chunk_size=65536, compute_mode="use_mm_for_euclid_dist")
    bank_of = []
    for _ in range(models):
        model = NearestNeighborModel(dim, [False, False, True], config)
        before = torch.rand(stored, 3, generator=g) * 40
        after = before + torch.randn(stored, 3, generator=g)
        bank_of.append(model.fit(torch.rand(stored, dim, generator=g), before, after))
    bank = ModelBank(bank_of)
    for queries in (16, 56, 200):
        s = torch.rand(queries, dim, generator=g)
        x = torch.rand(queries, 3, generator=g) * 40
        x_next = x + torch.randn(queries, 3, generator=g)

        def one_at_a_time(s=s, x=x, x_next=x_next):
            return torch.stack([m.likelihood(s, x, x_next) for m in bank_of])

        def together(s=s, x=x, x_next=x_next):
            return bank.likelihood(s, x, x_next)

        ms = _alternate({"models": one_at_a_time, "bank": together}, rounds, 5)
        print(
            f"likelihoods {queries:3d} queries x {models} models x {stored} stored: one model at "
            f"a time {ms['models']:.1f} ms, bank {ms['bank']:.1f} ms "
            f"({ms['models'] / ms['bank']:.2f}x), same: {torch.equal(one_at_a_time(), together())}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bench_cmac(args.rounds)
    bench_nearest(args.rounds)
    bench_likelihoods(args.rounds)


if __name__ == "__main__":
    main()
