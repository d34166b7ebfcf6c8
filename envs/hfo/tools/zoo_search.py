"""How the zoo's types were found: candidates from a space of conventions, chosen for conflict.

A candidate is a teammate style drawn from a structured space of conventions and thresholds
(:func:`candidate`: who chases, how far it shoots from, one pass convention -- none, lay-offs
within 9 m, switches of 15 m or more, crosses that gain 8 m, no passes, the wall pass -- how it
dribbles, its formation table or lane, ...). Each candidate plays with every rule of the
designed-response family (:func:`~envs.hfo.tools.best_response.rule_family`) in the agent's
place; its **column** is the goal rate of each rule. :func:`conflict_set` then picks ``k``
candidates whose best rules differ and each do clearly worse with the others: the set whose
margins (a type's own best rule minus the best of the others' best rules, in its column) are
largest. This is best-response diversity (BRDiv; Rahman et al., TMLR 2023) over a hand-made
response family, not over learned policies.

``python -m envs.hfo.tools.zoo_search --candidates 0:120 --episodes 150 --seed 11 --json c.json``
plays candidates (each record also holds the all-scripted and Down One goal rates of the
candidate's team, :data:`ROLE0` in role 0); ``--select c.json [more.json ...]`` drops the
candidates whose all-scripted rate lies outside ``--plausible`` (default :data:`PLAUSIBLE`) and
prints the best conflict set and a shortlist (the candidates of the 30 best sets), to replay on
another seed with ``--candidates 3,9,16,...`` (``--rules r.json``: only the rules it names;
``--vary shoot_distance=32 dribble=long ...``: each of them also with each change alone, to
find responses the family's fixed fields miss).
:mod:`envs.hfo.tools.zoo_constraints` scores every set of a small pool against the zoo's other
targets.

Full HFO's roles 2 and 3 (a type's *support*; limited HFO has no role 2) were found the same
way, with role 0 and role 1 fixed: ``--supports 120:160 --preset full --episodes 120 --seed 21``
plays every type with every support of :func:`support_pool` and the designed responses;
``--shortlist s.json --family --episodes 300 --seed 22`` replays a shortlist with the whole
family, and ``--rules r.json`` with the rules a JSON ``{row: family rule}`` names (a candidate
rule beside the other types' designed responses, to check a margin on another seed);
``--select-supports`` prints the team :func:`choose_team` keeps: one support per type,
its team plausible, by a grouped conflict search.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import random
import time
from collections import Counter
from collections.abc import Mapping, Sequence

import torch

from envs.hfo.behaviors import TeamStyle, register_teammate
from envs.hfo.behaviors.offense.formations import FORMATION_NAMES
from envs.hfo.behaviors.offense.style import OffenseStyle
from envs.hfo.behaviors.offense.zoo import ROLE0
from envs.hfo.behaviors.team import TEAMMATES
from envs.hfo.responses import ResponseRule
from envs.hfo.tools.best_response import (
    best_response_table,
    named_rules,
    rule_family,
    varied_rules,
)

__all__ = [
    "PASS_CONVENTIONS",
    "candidate",
    "choose_team",
    "conflict_set",
    "load_records",
    "plausible",
    "play_candidates",
    "play_supports",
    "support_pool",
]

#: The one pass convention a candidate holds to, and the fields each sets.
PASS_CONVENTIONS: dict[str, dict[str, float]] = {
    "none": {},
    "reach": {"pass_reach": 9.0},
    "min": {"pass_min_dist": 15.0},
    "gain": {"pass_gain_min": 8.0},
    "no_passes": {"no_passes": 1.0},
    "return": {"return_pass": 1.0},
}
CANDIDATE_SEED = 1000  # candidate i is drawn from random.Random(CANDIDATE_SEED + i)
MARGIN_CAP = 0.12  # a margin beyond this adds nothing to a set's score
MARGIN_FLOOR = 0.05  # the weakest margin counts again up to this


def candidate(index: int) -> tuple[OffenseStyle, str]:
    """Candidate ``index``: ``(teammate style, its pass convention)``, the same on every
    machine (Python's ``random.Random(CANDIDATE_SEED + index)``)."""
    rng = random.Random(CANDIDATE_SEED + index)
    v: dict[str, float] = {}
    v["chase"] = float(rng.randrange(4))
    v["shoot_range"] = rng.choice([10.0, 16.0, 22.0, 32.0])
    v["shoot_safety"] = rng.choice([0.0, 1.0, 2.0])
    convention = rng.choice(list(PASS_CONVENTIONS))
    v.update(PASS_CONVENTIONS[convention])
    v["pass_safety"] = rng.choice([0.0, 1.0, 3.0])
    v["pass_pressure"] = rng.choice([0.0, 4.0, 8.0])
    v["prefer_open"] = rng.choice([0.0, 1.0])
    v["pass_lead"] = rng.choice([0.0, 3.0])
    v["dribble_length"] = rng.choice([0.0, 3.0, 10.0])
    v["dribble_safety"] = rng.choice([0.0, 1.0])
    v["forward_only"] = rng.choice([0.0, 1.0])
    v["formation_table"] = float(rng.randrange(len(FORMATION_NAMES) + 1) - 1)
    v["forward"] = rng.choice([-5.0, 5.0, 15.0])
    v["width"] = rng.choice([0.1, 0.9])
    v["run_behind"] = rng.choice([0.0, 1.0])
    v["off_ball_power"] = rng.choice([70.0, 100.0])
    v["come_to_ball"] = rng.choice([0.0, 1.0])
    return OffenseStyle(**v), convention


def play_candidates(
    indices: Sequence[int],
    episodes: int,
    seed: int,
    preset: str = "limited",
    batch: int = 10,
    rules: Mapping[str, ResponseRule] | None = None,
    knobs: Mapping[str, float] | None = None,
) -> list[dict]:
    """Every rule (default: the whole family; none: the rates alone) with each candidate
    (``episodes`` per cell): a record per candidate with its style, pass convention, column
    (goal rate by rule) and the goal rates of its all-scripted team (``scripted``:
    :data:`ROLE0` in role 0) and of its Down One (``down_one``). ``knobs``:
    :class:`OffenseStyle` fields set in every candidate's style (a record keeps the
    candidate's name)."""
    from envs.hfo.behaviors.match import goal_rates_with_down_one
    from envs.hfo.params import HFOConfig

    family = rule_family() if rules is None else rules
    config = HFOConfig.preset(preset)
    records = []
    for start in range(0, len(indices), batch):
        teams = {}
        for i in indices[start : start + batch]:
            style, convention = candidate(i)
            style = dataclasses.replace(style, **(knobs or {}))
            teams[f"candidate{i}"] = TeamStyle((ROLE0, style))
            records.append(
                {"name": f"candidate{i}", "style": dataclasses.asdict(style), "conv": convention}
            )
        if family:
            table = best_response_table(preset, episodes, types=teams, responses=family, seed=seed)
        rates = goal_rates_with_down_one(config, list(teams.values()), episodes, seed)
        for t in range(len(teams)):
            records[start + t]["col"] = table.rate[:, t].tolist() if family else []
            records[start + t]["scripted"] = rates["scripted"][t]
            records[start + t]["down_one"] = rates["down_one"][t]
        print(f"{len(records)} of {len(indices)} candidates", flush=True)
    return records


def _set_score(cols: torch.Tensor, best: torch.Tensor, chosen: list[int]) -> tuple[float, list]:
    """``(score, margins)`` of the candidates ``chosen`` (``best`` ``[N]``: each candidate's best
    rule); -inf when two of them share a best rule."""
    rules = [int(best[i]) for i in chosen]
    if len(set(rules)) < len(rules):
        return -math.inf, []
    margins = []
    for i in chosen:
        others = max(float(cols[i, best[j]]) for j in chosen if j != i)
        margins.append(float(cols[i, best[i]]) - others)
    score = sum(min(m, MARGIN_CAP) for m in margins) + 0.5 * min(min(margins), MARGIN_FLOOR)
    return score, margins


def conflict_set(
    cols: torch.Tensor,
    k: int = 7,
    restarts: int = 400,
    seed: int = 0,
    groups: Sequence[int] | None = None,
) -> list[tuple[float, list[int]]]:
    """``cols`` ``[N, R]`` (candidates x rules) -> the distinct local optima of the set score,
    best first: ``(score, candidate indices)``. A set's rules are its candidates' best rules
    and must differ; its score sums the margins (capped at :data:`MARGIN_CAP`) and adds half
    the weakest (up to :data:`MARGIN_FLOOR`). Local search: swap one member at a time while
    the score grows, from ``restarts`` random sets. With ``groups`` (``[N]``, each candidate's
    group) a set holds one candidate of each group (``k`` is then the number of groups), and a
    member is swapped only for another of its group."""
    best = cols.argmax(dim=1)
    n = cols.shape[0]
    rng = random.Random(seed)
    if groups is None:
        slots = None
    else:
        labels = sorted(set(groups))
        slots = [[i for i in range(n) if groups[i] == g] for g in labels]
        k = len(slots)
    optima: dict[tuple[int, ...], float] = {}
    for _ in range(restarts):
        chosen = rng.sample(range(n), k) if slots is None else [rng.choice(m) for m in slots]
        score, _ = _set_score(cols, best, chosen)
        improved = True
        while improved:
            improved = False
            for slot in range(k):
                for c in range(n) if slots is None else slots[slot]:
                    if c in chosen:
                        continue
                    trial = [*chosen[:slot], c, *chosen[slot + 1 :]]
                    s, _ = _set_score(cols, best, trial)
                    if s > score + 1e-9:
                        chosen, score, improved = trial, s, True
        optima[tuple(sorted(chosen))] = score
    return sorted(((s, list(c)) for c, s in optima.items()), key=lambda sc: -sc[0])


def support_pool(indices: Sequence[int]) -> dict[str, OffenseStyle | None]:
    """The styles roles 2 and 3 may play in full HFO beside a type's role 1: ``"same"`` (role
    1's own style, None here), each zoo type's teammate style (``"mates_<type>"``), the
    all-rounder :data:`~envs.hfo.behaviors.offense.zoo.ROLE0` (``"role0"``), and candidates
    ``indices`` (``"candidate<i>"``)."""
    from envs.hfo.behaviors.offense.zoo import STYLES

    pool: dict[str, OffenseStyle | None] = {"same": None, "role0": ROLE0}
    pool.update({f"mates_{name}": team.roles[1] for name, team in STYLES.items()})
    pool.update({f"candidate{i}": candidate(i)[0] for i in indices})
    return pool


def supported(type_name: str, support: OffenseStyle | None) -> TeamStyle:
    """Built-in type ``type_name`` with ``support`` playing roles 2 and 3 (None: as before)."""
    from envs.hfo.behaviors.offense.zoo import STYLES

    team = STYLES[type_name]
    return team if support is None else TeamStyle((*team.roles[:2], support))


def play_supports(
    types: Sequence[str],
    pool: Mapping[str, OffenseStyle | None],
    episodes: int,
    seed: int,
    preset: str = "full",
    batch: int = 24,
    rules: Mapping[str, ResponseRule] | None = None,
) -> list[dict]:
    """Each type with each support of ``pool`` in roles 2 and 3 (see :func:`supported`): the
    goal rate of every rule (default: the designed responses) in the agent's place (``col``),
    of the all-scripted team (``scripted``) and of the team without role 0 (``down_one``),
    ``episodes`` each. ``pool`` maps a support's name to its style, or a type to its own
    names: ``{type: {name: style}}``."""
    from envs.hfo.behaviors.match import goal_rates_with_down_one
    from envs.hfo.params import HFOConfig
    from envs.hfo.responses import DESIGNED_RESPONSES

    config = HFOConfig.preset(preset)
    per_type = {t: pool[t] if isinstance(pool.get(t), Mapping) else pool for t in types}
    styles = {(t, s): style for t in types for s, style in per_type[t].items()}
    pairs = list(styles)
    responses = list(DESIGNED_RESPONSES) if rules is None else rules
    records = []
    for start in range(0, len(pairs), batch):
        names = []
        for t, s in pairs[start : start + batch]:
            name = f"{t}+{s}"
            if name not in TEAMMATES:
                register_teammate(name, supported(t, styles[(t, s)]))
            names.append(name)
        table = best_response_table(preset, episodes, types=names, responses=responses, seed=seed)
        rates = goal_rates_with_down_one(config, names, episodes, seed)
        for i, (t, s) in enumerate(pairs[start : start + batch]):
            records.append(
                {
                    "type": t,
                    "support": s,
                    "col": table.rate[:, i].tolist(),
                    "scripted": rates["scripted"][i],
                    "down_one": rates["down_one"][i],
                }
            )
        print(f"{len(records)} of {len(pairs)} teams", flush=True)
    return records


PLAUSIBLE = (0.15, 0.55)  # the all-scripted goal rates a team may have (issue 20's range)


def plausible(records: Sequence[dict], bounds: tuple[float, float] = PLAUSIBLE) -> list[dict]:
    """The records whose all-scripted goal rate (``"scripted"``) lies within ``bounds``;
    a record without one is kept."""
    low, high = bounds
    return [r for r in records if low <= r.get("scripted", low) <= high]


def choose_team(records: Sequence[dict], restarts: int = 300) -> tuple[float, list[dict]]:
    """Records of :func:`play_supports` -> ``(score, one record per type)``: the best set of a
    grouped :func:`conflict_set` (a group per type) over the plausible teams (all-scripted goal
    rate within :data:`PLAUSIBLE`)."""
    ok = plausible(records)
    types = sorted({r["type"] for r in ok})
    cols = torch.tensor([r["col"] for r in ok])
    groups = [types.index(r["type"]) for r in ok]
    score, chosen = conflict_set(cols, restarts=restarts, groups=groups)[0]
    return score, [ok[i] for i in chosen]


def load_records(paths: Sequence[str]) -> tuple[list[dict], list[str]]:
    """Files of ``--candidates`` runs -> ``(their records, the rules they played)``;
    SystemExit naming a file that played other rules than the first."""
    records, rules = [], None
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        if rules is not None and data["rules"] != rules:
            raise SystemExit(f"{path} played other rules than {paths[0]}")
        records, rules = records + data["results"], data["rules"]
    return records, rules


def _knobs(items: Sequence[str]) -> dict[str, float]:
    """``["lone_dribble=4", ...]`` -> ``{"lone_dribble": 4.0}``; SystemExit naming an item that
    is not ``FIELD=NUMBER`` of :class:`OffenseStyle`."""
    from envs.hfo.tools.calibrate import parse_fields

    try:
        fields = parse_fields(items)
    except ValueError as err:
        raise SystemExit(f"--knob {err}") from None
    names = set(OffenseStyle.field_names())
    bad = [
        f"{k}={v}"
        for k, v in fields.items()
        if k not in names or isinstance(v, bool) or not isinstance(v, int | float)
    ]
    if bad:
        raise SystemExit(f"--knob {bad}: expected FIELD=NUMBER, FIELD of OffenseStyle")
    return {k: float(v) for k, v in fields.items()}


def _varied_rules(path: str, vary: Sequence[str]) -> dict[str, ResponseRule]:
    """The rules a JSON ``{row: rule name}`` names, each followed by its variants by ``vary``
    (:func:`~envs.hfo.tools.best_response.varied_rules`)."""
    if not vary:
        return named_rules(path)
    with open(path) as f:
        return varied_rules(json.load(f), vary)


def _indices(spec: str) -> list[int]:
    """``"0:120"`` or ``"3,9,16"`` -> candidate indices."""
    if ":" in spec:
        start, stop = spec.split(":")
        return list(range(int(start), int(stop)))
    return [int(i) for i in spec.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", help="'start:stop' or 'i,j,k': candidates to play")
    parser.add_argument("--episodes", type=int, default=150)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--preset", default="limited")
    parser.add_argument("--json", help="write the candidates' columns here")
    parser.add_argument(
        "--knob",
        nargs="*",
        default=[],
        help="with --candidates: FIELD=VALUE set in every candidate's style (lone_dribble=4)",
    )
    parser.add_argument("--select", nargs="+", help="columns files: print the best sets")
    parser.add_argument(
        "--plausible",
        default=f"{PLAUSIBLE[0]}:{PLAUSIBLE[1]}",
        help="with --select: 'low:high', the all-scripted goal rates a candidate may have",
    )
    parser.add_argument(
        "--supports", help="'start:stop' or 'i,j,k': play support_pool(these) in roles 2-3"
    )
    parser.add_argument("--types", help="with --supports: 'a,b,c' (default: the zoo)")
    parser.add_argument(
        "--family", action="store_true", help="with --supports: every rule of the family"
    )
    parser.add_argument(
        "--shortlist", help="with --supports: a JSON file {type: [support names]} to play only"
    )
    parser.add_argument(
        "--rules",
        help="with --candidates or --supports: a JSON {row: family rule} of the rules to play",
    )
    parser.add_argument(
        "--vary",
        nargs="*",
        default=[],
        help="with --candidates and --rules: FIELD=VALUE of ResponseRule; each rule is also "
        "played with each change alone (rows '<row>+FIELD=VALUE')",
    )
    parser.add_argument("--select-supports", nargs="+", help="support files: the best team")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.select_supports:
        _print_team(args.select_supports)
        return
    if args.supports:
        _play_supports_cli(args)
        return
    if args.select:
        records, rules = load_records(args.select)
        bounds = tuple(float(x) for x in args.plausible.split(":"))
        kept = plausible(records, bounds)
        if len(kept) < len(records):
            print(f"{len(records) - len(kept)} candidates outside {bounds} all-scripted: dropped")
        records = kept
        cols = torch.tensor([r["col"] for r in records])
        optima = conflict_set(cols)
        score, chosen = optima[0]
        _, margins = _set_score(cols, cols.argmax(dim=1), chosen)
        print(f"best set (score {score:.3f}):")
        for i, m in zip(chosen, margins):
            best = int(cols[i].argmax())
            print(
                f"  {records[i]['name']:14s} {records[i]['conv']:10s} {rules[best]:36s} "
                f"{float(cols[i, best]):.3f}  margin {m:+.3f}  "
                f"all-scripted {records[i].get('scripted', math.nan):.3f}"
            )
        shortlist = Counter(i for _, c in optima[:30] for i in c).most_common(20)
        print(
            "shortlist:",
            ",".join(records[i]["name"].removeprefix("candidate") for i, _ in shortlist),
        )
        return
    start = time.perf_counter()
    if args.vary and not args.rules:
        raise SystemExit("--vary changes the rules --rules names: give --rules")
    rules = _varied_rules(args.rules, args.vary) if args.rules else None
    knobs = _knobs(args.knob)
    records = play_candidates(
        _indices(args.candidates), args.episodes, args.seed, args.preset, rules=rules, knobs=knobs
    )
    meta = {
        "rules": list(rule_family() if rules is None else rules),
        "knobs": knobs,
        "vary": list(args.vary),
        "episodes": args.episodes,
        "seed": args.seed,
        "preset": args.preset,
        "seconds": time.perf_counter() - start,
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump({**meta, "results": records}, f, indent=1)
    print(f"{len(records)} candidates in {meta['seconds']:.0f} s")


def _play_supports_cli(args: argparse.Namespace) -> None:
    from envs.hfo.behaviors.offense.zoo import STYLES

    types = args.types.split(",") if args.types else list(STYLES)
    if args.family and args.rules:
        raise SystemExit("--family plays the whole family; --rules plays the rules named: one")
    rules = rule_family() if args.family else named_rules(args.rules) if args.rules else None
    start = time.perf_counter()
    pool: Mapping = support_pool(_indices(args.supports))
    if args.shortlist:
        with open(args.shortlist) as f:
            shortlist = json.load(f)
        pool = {t: {name: pool[name] for name in shortlist[t]} for t in types}
    records = play_supports(types, pool, args.episodes, args.seed, args.preset, rules=rules)
    rule_names = list(rules) if rules else None
    meta = {"rules": rule_names, "episodes": args.episodes, "seed": args.seed}
    if args.rules:  # the rows are named by the file: record which rule each played
        with open(args.rules) as f:
            meta["rule_of_row"] = json.load(f)
    if args.json:
        with open(args.json, "w") as f:
            elapsed = time.perf_counter() - start
            json.dump({**meta, "seconds": elapsed, "results": records}, f, indent=1)
    print(f"{len(records)} teams in {time.perf_counter() - start:.0f} s")


def _print_team(paths: Sequence[str]) -> None:
    from envs.hfo.responses import DESIGNED_RESPONSES

    records, rules = [], None
    for path in paths:
        with open(path) as f:
            data = json.load(f)
        records += data["results"]
        rules = data.get("rules") or rules
    score, team = choose_team(records)
    print(f"best team (score {score:.3f}):")
    for rec in team:
        best = max(range(len(rec["col"])), key=rec["col"].__getitem__)
        rule = rules[best] if rules else f"{list(DESIGNED_RESPONSES)[best]}'s response"
        print(
            f"  {rec['type']:13s} {rec['support']:19s} {rule:36s} {rec['col'][best]:.3f}  "
            f"all-scripted {rec['scripted']:.3f}, Down One {rec['down_one']:.3f}"
        )


if __name__ == "__main__":
    main()
