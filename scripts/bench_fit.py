"""One whole FQI fit on a type's collected data: its time, its iterations' and its weights' SHA-1.

Fits the policy as the train stage does (``plastic_torch.train.fit_policy``, the config's Q
and FQI settings) on ``<run>/data/<type>``, with fewer iterations when asked, and prints one
line: the fit's seconds (lookup and encoding included), the median iteration, the SHA-1 of the
weights and the process's peak resident memory. To compare two trees, run it from each in its
own process, alternately (the weights' SHA-1 says whether they fit the same Q)::

    PYTHONPATH=<tree> python scripts/bench_fit.py --config configs/full.toml \\
        --run runs/<name>__0 --type striker --iterations 4
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import resource
import statistics
import time

import torch

from plastic_torch.app.config import load_experiment
from plastic_torch.collect import load_transitions
from plastic_torch.train import fit_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--run", required=True, help="a run folder with data/<type>/")
    parser.add_argument("--type", required=True)
    parser.add_argument("--iterations", type=int, default=None, help="default: the config's")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    exp = load_experiment(args.config)
    data = load_transitions(f"{args.run}/data/{args.type}")
    fqi = dataclasses.replace(
        exp.fqi, iterations=args.iterations or exp.fqi.iterations, progress=False
    )
    start = time.perf_counter()
    q, history = fit_policy(data, exp.q, fqi, int(data["legal_next"].shape[1]))
    seconds = time.perf_counter() - start
    digest = hashlib.sha1()
    for tensor in q.state_dict().values():  # the linear head's table, or the MLP's layers
        digest.update(tensor.numpy().tobytes())
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024
    iteration = statistics.median(record["seconds"] for record in history)
    print(
        f"{args.type}: {data.shape[0]} transitions, {len(history)} iterations, fit "
        f"{seconds:.1f} s, an iteration {iteration:.2f} s, weights {digest.hexdigest()[:12]}, "
        f"peak {peak_mb} MB"
    )


if __name__ == "__main__":
    main()
