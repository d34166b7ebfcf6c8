"""What the studies' command lines share: the variants to run, one record each, and ``--check``.

A study gives its variant names, a function that plays one variant into a JSON record, one that
lists where a record differs from its recorded line, and one that reports a record as a line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from envs.hfo.behaviors import OffenseStyle, TeamStyle
from envs.hfo.config_util import ConfigError, strict_from_dict
from envs.hfo.env import ENV_VERSION
from envs.hfo.params import load_toml

Record = dict[str, Any]


def with_role_fields(team: TeamStyle, roles: dict, n_roles: int, where: str) -> TeamStyle:
    """``team`` with ``roles`` (a role index as a string -> :class:`OffenseStyle` fields) set in
    its first ``n_roles`` roles; a ConfigError naming ``where`` for a role outside them."""
    bad = sorted(k for k in roles if k not in {str(r) for r in range(n_roles)})
    if bad:
        raise ConfigError(f"[{where}] roles {bad} are not roles 0-{n_roles - 1}")
    styles = []
    for r in range(n_roles):
        fields = {**dataclasses.asdict(team.role(r)), **roles.get(str(r), {})}
        styles.append(strict_from_dict(OffenseStyle, fields, f"{where}: roles.{r}"))
    return TeamStyle(tuple(styles))


def load_preset_variant(cls: type, folder: Path, name: str, presets: tuple[str, ...]):
    """``folder/<name>.toml`` as a ``cls`` dataclass whose ``preset`` field is one of
    ``presets``; a ConfigError naming the file otherwise."""
    path = folder / f"{name}.toml"
    variant = strict_from_dict(cls, load_toml(path), str(path))
    if variant.preset not in presets:
        raise ConfigError(f"[{path}] preset {variant.preset!r}: one of {presets}")
    return variant


def variant_names(folder: Path) -> list[str]:
    """Every variant of a study: the stems of ``folder/*.toml``, sorted."""
    return sorted(p.stem for p in folder.glob("*.toml"))


def timed_record(
    name: str, preset: str, episodes: int, seed: int, play: Callable[[], Record]
) -> Record:
    """A variant's record: its name, the env version, preset, episodes per type, seed, the
    seconds ``play()`` took, then what it returned."""
    start = time.time()
    result = play()
    return {
        "variant": name,
        "env_version": ENV_VERSION,
        "preset": preset,
        "episodes_per_type": episodes,
        "seed": seed,
        "seconds": round(time.time() - start),
        **result,
    }


def recorded_differences(recorded: Path, record: Record, numbers: tuple[str, ...]) -> list[str]:
    """Where ``record`` differs in ``numbers`` from the line of ``recorded`` (JSON lines) with
    its variant, env version, episodes per type and seed (empty: identical numbers). Lines
    recorded before records named their env version match none."""

    def key(r: Record) -> tuple:
        return (r["variant"], r.get("env_version"), r["episodes_per_type"], r["seed"])

    for line in recorded.read_text().splitlines() if recorded.exists() else []:
        old = json.loads(line)
        if key(old) == key(record):
            return [
                f"{k}: {old.get(k)} != {record.get(k)}"
                for k in numbers
                if old.get(k) != record.get(k)
            ]
    return [
        f"no recorded line for {record['variant']} under env {record.get('env_version')} with "
        "these episodes and seed"
    ]


def study_parser(description: str, episodes: int, episodes_help: str, out: Path):
    """The options every study takes: variant names or ``--all``, ``--episodes``, ``--seed``,
    ``--out`` and ``--check``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("variants", nargs="*", help="names of variants/*.toml")
    parser.add_argument("--all", action="store_true", help="every variant")
    parser.add_argument("--episodes", type=int, default=episodes, help=episodes_help)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=out)
    parser.add_argument("--check", action="store_true", help="compare with results.jsonl")
    return parser


def verdict(diffs: list[str]) -> str:
    """``--check``'s word on a record: ``identical``, or ``DIFFERS`` and where."""
    return "identical" if not diffs else "DIFFERS " + "; ".join(diffs)


def json_report(record: Record, diffs: list[str] | None) -> str:
    """A report for :func:`run_variants`: the record as JSON, or with ``--check`` whether it is
    as recorded (and how long it took)."""
    if diffs is None:
        return json.dumps(record)
    return f"{record['variant']}: {verdict(diffs)} ({record['seconds']} s)"


def run_variants(
    parser: argparse.ArgumentParser,
    args: argparse.Namespace,
    every: list[str],
    run: Callable[[str, int, int], Record],
    differences: Callable[[Record], list[str]],
    report: Callable[[Record, list[str] | None], str],
) -> None:
    """Play the named variants (``every`` with ``--all``), write each record to
    ``<out>/<name>.json``, print ``report(record, differences or None)`` for each, and exit 1 if
    ``--check`` found a difference."""
    names = every if args.all else args.variants
    if not names:
        parser.error("name variants or give --all")
    args.out.mkdir(parents=True, exist_ok=True)
    failed = False
    for name in names:
        record = run(name, args.episodes, args.seed)
        (args.out / f"{name}.json").write_text(json.dumps(record) + "\n")
        diffs = differences(record) if args.check else None
        failed |= bool(diffs)
        print(report(record, diffs), flush=True)
    sys.exit(1 if failed else 0)
