"""The ``plastic`` command line: ``plastic <command> [options]``, a thin parser.

Every command reads one experiment config: ``--config FILE`` (TOML; see
:mod:`plastic_torch.app.config`), then ``--set table.key=value`` overrides, then its flags. Each
flag is a field of the config (:data:`FLAGS`), so what a flag does can also be written in a
config file. Commands:

* ``collect`` / ``train`` / ``evaluate`` / ``crossplay`` / ``playstyles`` / ``heldout`` /
  ``capacity`` / ``reproduce`` -- the experiment stages (:mod:`plastic_torch.app.stages`), in
  ``runs/<name>__<seed>/``;
* ``bench``, ``render``, ``behaviors``, ``responses``, ``identify``, ``sanity``, ``soak`` --
  tools over the simulator;
* ``demo`` -- what ``make demo`` runs: ``reproduce`` on ``configs/smoke.toml``, then replays.
"""

from __future__ import annotations

import argparse
import sys
import types
import typing
from pathlib import Path
from typing import Any

__all__ = ["FLAGS", "build_parser", "main"]

_COMMON = {"--preset": "hfo.preset", "--device": "device"}
_EVALUATE = {
    "--trials": "evaluate.trials",
    "--episodes": "evaluate.episodes",
    "--results": "evaluate.results",
}

#: Each command's flags and the config field each sets (besides --config and --set).
FLAGS: dict[str, dict[str, str]] = {
    "collect": {**_COMMON, "--types": "collect.types"},
    "train": {**_COMMON},
    "evaluate": {**_COMMON, **_EVALUATE, "--methods": "evaluate.methods"},
    "crossplay": {
        **_COMMON,
        "--cross-play-episodes": "crossplay.episodes",
        "--results": "evaluate.results",
    },
    "playstyles": {
        **_COMMON,
        "--playstyle-episodes": "playstyles.episodes",
        "--results": "evaluate.results",
    },
    "heldout": {
        **_COMMON,
        **_EVALUATE,
        "--heldout-types": "heldout.types",
        "--cross-play-episodes": "crossplay.episodes",  # the oracle's cells
    },
    "capacity": {
        **_COMMON,
        "--capacities": "capacity.capacities",
        "--test-episodes": "capacity.test_episodes",
        "--results": "evaluate.results",
    },
    "reproduce": {
        **_COMMON,
        **_EVALUATE,
        "--methods": "evaluate.methods",
        "--cross-play-episodes": "crossplay.episodes",
        "--types": "collect.types",
    },
    "bench": {
        "--device": "device",
        "--name": "bench.name",
        "--num-envs": "bench.num_envs",
        "--seconds": "bench.seconds",
        "--in-process": "bench.in_process",
        "--against": "bench.against",
        "--rounds": "bench.rounds",
        "--out": "bench.out",
    },
    "render": {
        "--preset": "hfo.preset",
        "--seed": "render.seed",
        "--max-cycles": "render.max_cycles",
        "--out": "render.out",
        "--teammate": "render.teammate",
        "--gif": "render.gif",
    },
    "behaviors": {
        **_COMMON,
        "--episodes": "behaviors.episodes",
        "--seed": "behaviors.seed",
        "--out": "behaviors.out",
        "--down-one": "behaviors.down_one",
    },
    "responses": {
        **_COMMON,
        "--episodes": "responses.episodes",
        "--seed": "responses.seed",
        "--out": "responses.out",
        "--role-swap": "responses.role_swap",
    },
    "identify": {
        **_COMMON,
        "--episodes": "identify.episodes",
        "--train-episodes": "identify.train_episodes",
        "--seed": "identify.seed",
        "--out": "identify.out",
        "--agent": "identify.agent",
    },
    "sanity": {
        **_COMMON,
        "--episodes": "sanity.episodes",
        "--seed": "sanity.seed",
        "--out": "sanity.out",
    },
    "soak": {
        **_COMMON,
        "--episodes": "soak.episodes",
        "--num-envs": "soak.num_envs",
        "--seed": "soak.seed",
        "--out": "soak.out",
    },
    "demo": {"--seed": "seed"},
}

_HELP = {
    "collect": "exploration data, N episodes per teammate type",
    "train": "FQI policies + teammate models -> a policy library",
    "evaluate": "the paper's protocol: trials x episodes per method",
    "crossplay": "each library policy with each teammate type",
    "playstyles": "what each library policy does with each type: options, who scores",
    "heldout": "PLASTIC and baselines with types not in the library",
    "capacity": "teammate-model capacity: speed and accuracy",
    "reproduce": "collect -> train -> evaluate -> cross-play",
    "bench": "simulator throughput benchmarks (JSON)",
    "render": "PNG of a start state and a replay per teammate type",
    "behaviors": "how each teammate type plays (a table)",
    "responses": "designed responses x teammate types: the best-response table",
    "identify": "how well the teammates' movement tells their type",
    "sanity": "scoring rates of random / heuristic agents, Down One",
    "soak": "a long all-scripted run checked for NaN, bounds, memory",
    "demo": "what `make demo` runs",
}


def _split(kind: type):
    """argparse ``type`` for a list field: comma-separated values of ``kind``."""

    def parse(text: str) -> list:
        try:
            return [kind(v) for v in text.split(",") if v]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: {kind.__name__}s, comma-separated"
            ) from None

    return parse


class _Extend(argparse.Action):
    """``--flag a,b c --flag d``: every value, split at commas, in one list."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, self.dest, None) or [])
        setattr(namespace, self.dest, items + [v for part in values for v in part])


def _argument(hint: Any) -> dict[str, Any]:
    """argparse keywords for a field's type hint (every default None: an unset flag leaves the
    config's value)."""
    if isinstance(hint, types.UnionType):  # X | None
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if hint is bool:
        return {"action": argparse.BooleanOptionalAction, "default": None}
    if typing.get_origin(hint) is tuple:
        (kind, _) = typing.get_args(hint)
        return {"type": _split(kind), "nargs": "+", "action": _Extend, "default": None}
    return {"type": hint, "default": None}


def build_parser() -> argparse.ArgumentParser:
    from plastic_torch.app.config import field_type

    parser = argparse.ArgumentParser(prog="plastic", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for command, flags in FLAGS.items():
        p = sub.add_parser(command, help=_HELP[command])
        if command != "demo":
            p.add_argument("--config", type=Path, help="a TOML experiment config (configs/)")
            p.add_argument(
                "--set", action="append", metavar="TABLE.KEY=VALUE", help="override any field"
            )
        for flag, path in flags.items():
            metavar = flag.lstrip("-").replace("-", "_").upper()
            table, _, key = path.rpartition(".")
            where = f"[{table}] {key}" if table else key
            kwargs = _argument(field_type(path))
            if kwargs.get("action") is not argparse.BooleanOptionalAction:
                kwargs["metavar"] = metavar
            p.add_argument(flag, dest=path, help=f"sets {where} of the config", **kwargs)
    return parser


#: Commands whose work is the simulator's many small tensor ops: one intra-op thread does nearly
#: what two do on a quiet machine and keeps its speed when another program competes for the
#: cores, where torch's threads spin against it (docs/performance.md). The others fit Q
#: functions or query models with larger ops (train, capacity, and reproduce and demo, which
#: train) and keep torch's default, a thread per core.
SIMULATION = {"collect", "evaluate", "crossplay", "playstyles", "heldout", "bench"} | {
    "render",
    "behaviors",
    "responses",
    "identify",
    "sanity",
    "soak",
}


def set_threads(command: str, configured: int | None) -> int:
    """This process's torch intra-op threads for ``command``: ``[workers] torch_threads`` when
    set, else ``OMP_NUM_THREADS`` when the environment sets it, else 1 for a simulation command
    and torch's default (the cores) for the others. Returns the count set."""
    import os

    import torch

    if configured is not None:
        threads = configured
    elif os.environ.get("OMP_NUM_THREADS", "").isdigit():
        threads = int(os.environ["OMP_NUM_THREADS"])
    elif command in SIMULATION:
        threads = 1
    else:
        return torch.get_num_threads()
    torch.set_num_threads(max(1, threads))
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))  # for the processes it starts
    return threads


def _experiment(args: argparse.Namespace):
    from envs.hfo.allocator import tune_allocator
    from plastic_torch.app.config import load_experiment

    tune_allocator()  # keep glibc from returning big buffers (cdist, batches) after each use
    values = {path: getattr(args, path) for path in FLAGS[args.command].values()}
    values = {path: v for path, v in values.items() if v is not None}
    for path, value in values.items():
        if isinstance(value, list):
            values[path] = tuple(value)
    if "hfo.preset" in values and not getattr(args, "config", None):
        values.setdefault("name", values["hfo.preset"])  # --preset full: runs/full__<seed>/
    return load_experiment(getattr(args, "config", None), getattr(args, "set", None), values)


def main(argv: list[str] | None = None) -> None:
    from envs.hfo.params import ConfigError
    from plastic_torch.app.run_dir import RunDir
    from plastic_torch.app.stages import STAGES
    from plastic_torch.app.tools import TOOLS

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        exp = _experiment(args)
        set_threads(args.command, exp.workers.torch_threads)
        if args.command in STAGES:
            STAGES[args.command](exp, RunDir.for_experiment(exp))
        else:
            TOOLS[args.command](exp)
    except (ConfigError, ValueError, KeyError, FileNotFoundError) as err:
        print(f"plastic {args.command}: error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    except PermissionError as err:  # a read-only run folder, an unwritable --out
        print(f"plastic {args.command}: error: cannot write {err.filename}", file=sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print(f"plastic {args.command}: interrupted; finished work is kept", file=sys.stderr)
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
