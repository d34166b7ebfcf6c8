"""The behaviour report: how each teammate type plays when its team plays alone.

For each type, ``episodes`` episodes of a team of that type (every attacker scripted) against the
preset's defense; per type the scoring rate and end-status mix, passes / shots / dribbles per
episode, the mean distance to the goal of its shots, and the mean spread of its off-ball
attackers (their distance to the ball), each with a 95 % confidence interval. :func:`distinct_pairs`
checks that every pair of types differs in at least one statistic beyond its 95 % interval. A
second table says where the passes and shots went (:mod:`~envs.hfo.tools.kick_outcomes`): the
fraction of them that reached a teammate, an opponent, went out of play, scored.

``plastic behaviors --preset limited --episodes 2000`` writes the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

from envs.hfo.behaviors.defense import DefenseStyle
from envs.hfo.behaviors.match import PlayedEpisodes, down_one_config, play_scripted
from envs.hfo.behaviors.offense import STYLES
from envs.hfo.behaviors.team import ScriptedTeam, TeammateSpec
from envs.hfo.params import HFOConfig
from envs.hfo.state import Status
from envs.hfo.tools.kick_outcomes import KINDS, OUTCOMES, KickOutcomes

__all__ = ["STATS", "BehaviorReport", "behavior_report", "distinct_pairs"]

#: The statistics of the report, in table order.
STATS = (
    "goal",
    "captured",
    "out_of_bounds",
    "out_of_time",
    "passes",
    "shots",
    "dribbles",
    "shot_distance",
    "spread",
    "cycles",
)
Z95 = 1.959964
_PLURAL = {"pass": "passes", "shot": "shots"}


@dataclass
class TypeStats:
    """Mean and 95 % half-width of each statistic for one teammate type."""

    name: str
    episodes: int
    mean: dict[str, float] = field(default_factory=dict)
    half_width: dict[str, float] = field(default_factory=dict)
    kicks: dict[str, int] = field(default_factory=dict)
    """Passes and shots followed to their end, by kind."""
    kick_fraction: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    """``(kind, outcome)`` -> (fraction of that kind's kicks, its 95 % half-width)."""


@dataclass
class BehaviorReport:
    preset: str
    episodes: int
    seed: int
    types: list[TypeStats]

    def to_markdown(self) -> str:
        head = "| type | " + " | ".join(STATS) + " |"
        rule = "|---" * (len(STATS) + 1) + "|"
        rows = [head, rule]
        for t in self.types:
            cells = [f"{t.mean[s]:.3f} ± {t.half_width[s]:.3f}" for s in STATS]
            rows.append(f"| {t.name} | " + " | ".join(cells) + " |")
        if len(self.types) > 1:  # the calibration row: the mean over the types, by end status
            k = len(self.types)
            cells = [
                f"{sum(t.mean[s] for t in self.types) / k:.3f} ± "
                f"{math.sqrt(sum(t.half_width[s] ** 2 for t in self.types)) / k:.3f}"
                for s in STATS
            ]
            rows.append(f"| mean of {k} types | " + " | ".join(cells) + " |")
        pairs = distinct_pairs(self)
        lines = [
            f"Behaviour report: preset `{self.preset}`, {self.episodes} episodes per type, "
            f"seed {self.seed}. Values: mean ± 95 % CI half-width; shot_distance in m (over "
            f"episodes with a shot), spread in m (off-ball attackers' distance to the ball).",
            "",
            *rows,
            "",
            "Every pair of types and the statistic that tells them apart best (difference / its "
            "95 % interval; > 1 means distinct):",
            "",
            "| pair | statistic | ratio |",
            "|---|---|---|",
        ]
        for (a, b), (stat, ratio) in pairs.items():
            lines.append(f"| {a} vs {b} | {stat} | {ratio:.1f} |")
        return "\n".join(lines) + "\n\n" + self._kick_table()

    def _kick_table(self) -> str:
        """Where the passes and the shots went: one table per kind, a row per type, the
        outcomes as fractions of that type's kicks of that kind (each row sums to 1)."""
        lines = [
            "Where the kicks went: the fraction of each type's passes (then shots) by what "
            "happened first after the kick, at the end of a cycle -- a goal, out of bounds, a "
            "defender or another attacker had the ball in reach, the kicker kicked it again, "
            "or the episode ended otherwise; ± 95 % CI over episodes "
            "(`envs/hfo/tools/kick_outcomes.py`).",
        ]
        for kind in KINDS:
            lines += [
                "",
                f"| type | {_PLURAL[kind]} | " + " | ".join(OUTCOMES) + " |",
                "|---" * (len(OUTCOMES) + 2) + "|",
            ]
            for t in self.types:
                cells = [
                    "n/a" if math.isnan(f) else f"{f:.3f} ± {h:.3f}"
                    for f, h in (t.kick_fraction[(kind, o)] for o in OUTCOMES)
                ]
                lines.append(f"| {t.name} | {t.kicks[kind]} | " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


def _episode_stats(played: PlayedEpisodes) -> dict[str, torch.Tensor]:
    """Per-episode values ``[B]`` of every statistic (NaN where undefined)."""
    state, memory = played.state, played.memory
    status = state.status
    shots = memory.shots.float()
    return {
        "goal": (status == Status.GOAL).float(),
        "captured": (status == Status.CAPTURED_BY_DEFENSE).float(),
        "out_of_bounds": (status == Status.OUT_OF_BOUNDS).float(),
        "out_of_time": (status == Status.OUT_OF_TIME).float(),
        "passes": memory.passes.float(),
        "shots": shots,
        "dribbles": memory.dribbles.float(),
        "shot_distance": torch.where(
            shots > 0, memory.shot_distance / shots.clamp_min(1), math.nan
        ),
        "spread": memory.spread / memory.spread_cycles.clamp_min(1).float(),
        "cycles": state.cycle.float(),
    }


def behavior_report(
    preset: str | HFOConfig = "limited",
    episodes: int = 2000,
    teammates: tuple[TeammateSpec, ...] = tuple(STYLES),
    seed: int = 0,
    device: str = "cpu",
    chunk: int = 4096,
    down_one: bool = False,
    defense: str | DefenseStyle | None = None,
) -> BehaviorReport:
    """Play ``episodes`` episodes of every type (all types share each batch) and summarise.
    With ``down_one``, of the team without role 0, the ad hoc agent's place (Down One: one
    attacker fewer, playing roles 1, 2, ...). ``defense``: a :data:`DEFENSES` name or a
    :class:`DefenseStyle` (default: the preset's, by team size)."""
    config = HFOConfig.preset(preset) if isinstance(preset, str) else preset
    if down_one:
        config = down_one_config(config)
    team = ScriptedTeam(config, teammates, device=device, defense=defense, first_role=int(down_one))
    n_types = len(team.types)
    per_type: list[dict[str, list[torch.Tensor]]] = [{s: [] for s in STATS} for _ in range(n_types)]
    kicks: list[dict[tuple[str, str], list[torch.Tensor]]] = [{} for _ in range(n_types)]
    done_per_type, part = 0, 0
    while done_per_type < episodes:
        per_chunk = max(1, min(episodes - done_per_type, chunk // n_types))
        types = torch.arange(n_types).repeat_interleave(per_chunk)
        tracker = KickOutcomes(len(types), config.num_offense, config.server, team.device)

        def observe(before, counters, after, memory, tracker=tracker):
            tracker.observe(
                before,
                after,
                memory.passes > counters.passes,
                memory.shots > counters.shots,
                memory.dribbles > counters.dribbles,
            )

        played = play_scripted(
            config, team, types, seed=seed + part, device=device, observer=observe
        )
        values = _episode_stats(played)
        for i in range(n_types):
            sel = (types == i).to(played.state.device)
            for s in STATS:
                per_type[i][s].append(values[s][sel].cpu())
            for key, count in tracker.counts.items():
                kicks[i].setdefault(key, []).append(count[sel].cpu())
        done_per_type += per_chunk
        part += 1

    summaries = []
    for name, values, kick_counts in zip(team.names, per_type, kicks):
        stats = TypeStats(name=name, episodes=episodes)
        for s in STATS:
            x = torch.cat(values[s])
            x = x[~torch.isnan(x)]
            n = max(len(x), 1)
            stats.mean[s] = float(x.mean()) if len(x) else math.nan
            sd = float(x.std()) if len(x) > 1 else math.nan
            stats.half_width[s] = Z95 * sd / math.sqrt(n)
        _summarise_kicks(stats, {key: torch.cat(v) for key, v in kick_counts.items()})
        summaries.append(stats)
    name = preset if isinstance(preset, str) else "custom"
    return BehaviorReport(preset=name, episodes=episodes, seed=seed, types=summaries)


def _summarise_kicks(stats: TypeStats, counts: dict[tuple[str, str], torch.Tensor]) -> None:
    """Fill ``stats.kicks`` and ``stats.kick_fraction`` from per-episode outcome counts ``[n]``."""
    for kind in KINDS:
        total = sum(counts[(kind, outcome)] for outcome in OUTCOMES).double()  # [n]
        stats.kicks[kind] = int(total.sum())
        for outcome in OUTCOMES:
            stats.kick_fraction[(kind, outcome)] = _pooled_fraction(
                counts[(kind, outcome)].double(), total
            )


def _pooled_fraction(hits: torch.Tensor, totals: torch.Tensor) -> tuple[float, float]:
    """``sum(hits) / sum(totals)`` over episodes (``[n]`` each) and its 95 % half-width by the
    delta method (a ratio estimator: an episode's kicks are not independent of each other)."""
    n, total = totals.numel(), float(totals.sum())
    if total == 0:
        return math.nan, math.nan
    ratio = float(hits.sum()) / total
    if n < 2:
        return ratio, math.nan
    residual = hits - ratio * totals
    se = math.sqrt(float((residual**2).sum()) / (n * (n - 1))) / (total / n)
    return ratio, Z95 * se


def distinct_pairs(report: BehaviorReport) -> dict[tuple[str, str], tuple[str, float]]:
    """For every pair of types, the statistic with the largest ``|difference| / CI`` ratio, where
    CI is the 95 % half-width of the difference (``sqrt(h_a^2 + h_b^2)``)."""
    out = {}
    types = report.types
    for i in range(len(types)):
        for j in range(i + 1, len(types)):
            a, b = types[i], types[j]
            best = ("", 0.0)
            for s in STATS:
                ci = math.hypot(a.half_width[s], b.half_width[s])
                diff = abs(a.mean[s] - b.mean[s])
                if math.isnan(diff) or math.isnan(ci):
                    continue
                ratio = diff / ci if ci > 0 else (math.inf if diff > 0 else 0.0)
                if ratio > best[1]:
                    best = (s, ratio)
            out[(a.name, b.name)] = best
    return out
