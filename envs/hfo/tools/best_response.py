"""The best-response table: every designed response (and the heuristic agent) with every type.

Each response plays ``episodes`` episodes with each teammate type in the env (async mode, the
types spread over one batch); a cell is the fraction scored with its standard error. What the
table shows:

* ``own``: each type's designed response against the best other designed response with that
  type (the margin should be large: knowing the type changes what to do);
* ``per_type_best - best_single``: what knowing the type is worth to a designed agent (the best
  response per type, averaged over types, minus the best single response's average).

``python -m envs.hfo.tools.best_response --preset limited --episodes 2000``; with ``--family``
it plays the rules the designed responses were chosen from, with ``--rules a.json`` the family
rules a JSON ``{type: rule}`` names in the types' places (:mod:`envs.hfo.tools.assign_responses`
writes one; ``--vary shoot_distance=14 ...`` with either: each rule also with each change
alone), and with ``--role-swap`` the all-scripted role-swap table
(:func:`role_swap_table`).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase

from envs.hfo.behaviors import STYLES, TeamStyle, play_scripted, resolve_teammate
from envs.hfo.behaviors.team import TeammateSpec
from envs.hfo.env import make_env
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import HeuristicPolicy
from envs.hfo.responses import (
    CHASES,
    DESIGNED_RESPONSES,
    ON_BALL,
    DesignedResponse,
    ResponseRule,
    designed_responses,
)
from envs.hfo.state import Status
from envs.hfo.tools.play_style import play_episodes

__all__ = [
    "FAMILY_CHASES",
    "BestResponseTable",
    "best_response_table",
    "named_rules",
    "play_policy",
    "role_swap_table",
    "rule_family",
]

Policy = Callable[[TensorDictBase], TensorDictBase]


def play_policy(
    preset: str,
    make_policy: Callable[[str, int], Policy],
    teammates: Sequence[TeammateSpec],
    episodes: int,
    seed: int = 0,
    num_envs: int | None = None,
    device: str = "cpu",
) -> torch.Tensor:
    """Goals scored by a policy with each type: ``[len(teammates)]`` counts of ``episodes``
    episodes each. ``make_policy(feature_set, num_teammates)`` builds the policy.

    It counts each type's first ``episodes`` episodes to end (``counting="first_finished"``),
    the rule the recorded best-response tables used: it leaves out the last episodes of each
    slot, and so reads rates a little low (on the same episodes, the reference agents 0.003-0.009
    lower than per-slot counting: ``python -m envs.hfo.tools.play_style``).
    :func:`~envs.hfo.tools.play_style.play_episodes` counts fixed episodes per slot by
    default."""
    n_types = len(teammates)
    num_envs = num_envs or min(episodes * n_types, 128 * n_types)
    env = make_env(
        preset, num_envs, device=device, seed=seed, teammates=list(teammates), mode="async"
    )
    env.set_teammate_types(torch.arange(num_envs, device=env.device) % n_types)
    policy = make_policy(env.feature_set, env.actions.num_teammates)
    names = [str(t) for t in teammates]
    return play_episodes(env, policy, names, episodes, counting="first_finished").goals


@dataclass
class BestResponseTable:
    """Goal rates ``[responses, types]`` of ``episodes`` episodes per cell."""

    preset: str
    responses: list[str]
    types: list[str]
    episodes: int
    goals: torch.Tensor  # [R, T] long
    seconds: float = 0.0
    meta: dict = field(default_factory=dict)

    @property
    def rate(self) -> torch.Tensor:  # [R, T]
        return self.goals.double() / self.episodes

    @property
    def stderr(self) -> torch.Tensor:  # [R, T]
        p = self.rate
        return (p * (1 - p) / self.episodes).sqrt()

    def margins(self) -> dict[str, float]:
        """Per type with a designed response: its own response minus the best other designed
        response (the heuristic is not a designed response; in a role-swap table the rows are
        the types' role-0 styles)."""
        names = [r.removeprefix("role 0 of ") for r in self.responses]
        designed = [i for i, r in enumerate(names) if r in DESIGNED_RESPONSES]
        out = {}
        for t, name in enumerate(self.types):
            if name not in names:
                continue
            own = names.index(name)
            others = [self.rate[i, t] for i in designed if i != own]
            if others:  # a margin needs another designed response in the table
                out[name] = float(self.rate[own, t] - max(others))
        return out

    def value_of_knowing(self) -> tuple[float, float]:
        """(per-type best averaged over types, best single response's average)."""
        per_type = float(self.rate.amax(dim=0).mean())
        single = float(self.rate.mean(dim=1).amax())
        return per_type, single

    def to_markdown(self) -> str:
        rate, se = self.rate, self.stderr
        head = "| response | " + " | ".join(self.types) + " | mean |"
        lines = [head, "|---" * (len(self.types) + 2) + "|"]
        best = rate.argmax(dim=0)
        for i, r in enumerate(self.responses):
            cells = []
            for t in range(len(self.types)):
                cell = f"{rate[i, t]:.3f} ± {se[i, t]:.3f}"
                cells.append(f"**{cell}**" if int(best[t]) == i else cell)
            lines.append(f"| {r} | " + " | ".join(cells) + f" | {rate[i].mean():.3f} |")
        per_type, single = self.value_of_knowing()
        margins = self.margins()
        lines += [
            "",
            "| type | own response minus the best other designed response |",
            "|---|---|",
            *(f"| {t} | {m:+.3f} |" for t, m in margins.items()),
            "",
            f"Per-type best {per_type:.3f}, best single response {single:.3f}: knowing the type "
            f"is worth {per_type - single:+.3f}. {self.episodes} episodes per cell, "
            f"{self.preset} HFO, {self.seconds:.0f} s.",
        ]
        return "\n".join(lines) + "\n"

    def to_json(self) -> dict:
        return {
            "preset": self.preset,
            "responses": self.responses,
            "types": self.types,
            "episodes": self.episodes,
            "goals": self.goals.tolist(),
            "margins": self.margins(),
            "value_of_knowing": self.value_of_knowing(),
            "seconds": self.seconds,
            **self.meta,
        }


def _response_factory(rule: ResponseRule | None) -> Callable[[str, int], Policy]:
    if rule is None:
        return lambda features, t: HeuristicPolicy(features, t)
    return lambda features, t: DesignedResponse(rule, features, t)


def role_swap_table(
    preset: str,
    episodes: int,
    types: Sequence[str] = tuple(STYLES),
    seed: int = 0,
    device: str = "cpu",
) -> BestResponseTable:
    """The conventions without the agent's action set: all-scripted teams whose role 0 plays
    one type's role-0 style (a row) beside another type's teammates (a column), ``episodes``
    per cell. The diagonal is each type's own team; where it dominates its column, the types'
    conventions need different partners."""
    start = time.perf_counter()
    config = HFOConfig.preset(preset)
    teams = [resolve_teammate(t) for t in types]
    if not all(isinstance(t, TeamStyle) for t in teams):
        raise ValueError("role_swap_table needs TeamStyle types (a style per role)")
    rows = []
    for lead in teams:
        mixed = [TeamStyle((lead.role(0), *mates.roles[1:])) for mates in teams]
        played = play_scripted(config, mixed, None, episodes * len(types), seed=seed, device=device)
        goal = (played.status == Status.GOAL).cpu()
        kind = played.type_idx.cpu()
        rows.append(torch.stack([goal[kind == i].sum() for i in range(len(types))]))
    return BestResponseTable(
        preset,
        [f"role 0 of {t}" for t in types],
        list(types),
        episodes,
        torch.stack(rows),
        time.perf_counter() - start,
        {"seed": seed, "table": "role_swap"},
    )


#: The family's chase rules: the four of the searches that chose the zoo (the zone rules came
#: later; ``rule_family(CHASES)`` adds them).
FAMILY_CHASES = CHASES[:4]


def rule_family(chases: Sequence[str] = FAMILY_CHASES) -> dict[str, ResponseRule]:
    """The 64 rules designed responses are chosen from: every chase rule of ``chases`` x four
    support moves x every on-ball rule (``give_and_go`` with a 12 m pass reach), shooting within
    24 m (with all of ``CHASES``, the zone rules too: 96)."""
    rules = {}
    for chase, support, on_ball in itertools.product(
        chases, ("stay", "to_goal", "to_teammate", "from_teammate"), ON_BALL
    ):
        reach = 12.0 if on_ball == "give_and_go" else 40.0
        rule = ResponseRule(chase=chase, support=support, on_ball=on_ball, pass_reach=reach)
        rules[f"{chase}/{support}/{on_ball}"] = rule
    return rules


def named_rules(path: str) -> dict[str, ResponseRule]:
    """A JSON file ``{row name: rule}`` -> the rules by row name, a rule named as in
    :func:`rule_family` or ``"designed:<type>"`` (that type's designed response), optionally
    with :class:`ResponseRule` fields changed: ``"nearest/to_goal/feed+shoot_distance=32"``
    (:func:`rule_variant`); SystemExit naming the file and the names that are none of these."""
    with open(path) as f:
        named = json.load(f)
    rules, unknown = {}, []
    for row, name in named.items():
        try:
            rules[row] = rule_variant(name)
        except ValueError as err:
            unknown.append(f"{name} ({err})" if "+" in name else name)
    if unknown:
        raise SystemExit(
            f"{path}: {sorted(unknown)} are neither rules of rule_family() nor "
            "'designed:<type>' (with '+FIELD=VALUE' changes of ResponseRule's fields)"
        )
    return rules


def rule_variant(name: str) -> ResponseRule:
    """``"base+field=value+..."`` -> the rule ``base`` (a :func:`rule_family` name or
    ``"designed:<type>"``) with those :class:`ResponseRule` fields changed (numbers for the
    numeric fields, names for the others); ValueError naming what is wrong."""
    from envs.hfo.tools.calibrate import parse_fields

    base, *changes = name.split("+")
    known = dict(rule_family())
    known.update({f"designed:{t}": rule for t, rule in DESIGNED_RESPONSES.items()})
    if base not in known:
        raise ValueError(f"unknown rule {base!r}")
    rule = known[base]
    fields = parse_fields(changes)
    kinds = {f.name: type(getattr(rule, f.name)) for f in dataclasses.fields(ResponseRule)}
    for key, value in fields.items():
        if key not in kinds:
            raise ValueError(f"{key!r} is not a field of ResponseRule")
        if kinds[key] is float and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise ValueError(f"{key}={value!r}: expected a number")
        if kinds[key] is str and not isinstance(value, str):
            raise ValueError(f"{key}={value!r}: expected a name")
    return dataclasses.replace(
        rule, **{k: float(v) if kinds[k] is float else v for k, v in fields.items()}
    )


def rule_variants(base: Mapping[str, str], changes: Sequence[str]) -> dict[str, str]:
    """``{row: rule name}`` with, after each rule, its one-at-a-time variants: one per
    ``"field=value"`` of ``changes`` that changes it, named ``"<row>+field=value"``. Each name
    is checked by :func:`rule_variant` (ValueError)."""
    out = {}
    for row, name in base.items():
        rule = rule_variant(name)
        out[row] = name
        for change in changes:
            variant = rule_variant(f"{name}+{change}")
            if variant != rule:
                out[f"{row}+{change}"] = f"{name}+{change}"
    return out


def varied_rules(base: Mapping[str, str], vary: Sequence[str]) -> dict[str, ResponseRule]:
    """``{row: rule name}`` -> the rules, each followed by its variants by ``vary``
    (:func:`rule_variants`), for the ``--vary`` options; SystemExit naming a bad change."""
    try:
        names = rule_variants(base, vary)
    except ValueError as err:
        raise SystemExit(f"--vary: {err}") from None
    return {row: rule_variant(name) for row, name in names.items()}


def best_response_table(
    preset: str,
    episodes: int,
    types: Sequence[str] | Mapping[str, TeammateSpec] = tuple(STYLES),
    responses: Sequence[str] | Mapping[str, ResponseRule | None] | None = None,
    seed: int = 0,
    device: str = "cpu",
    progress: Callable[[str], None] | None = None,
) -> BestResponseTable:
    """Play every response with every type (``episodes`` per cell). ``types``: teammate type
    names, or teammate types by the name the table gives them (a variant of a built-in type
    under its name, say). ``responses``: names of the preset's designed responses
    (:func:`~envs.hfo.responses.designed_responses`: limited HFO's or full HFO's) and
    ``"heuristic"``, or rules by name (None: the heuristic); default: all designed responses
    and the heuristic."""
    names = list(types)
    specs = list(types.values()) if isinstance(types, Mapping) else names
    designed = designed_responses(HFOConfig.preset(preset).num_offense)
    if responses is None:
        responses = [*designed, "heuristic"]
    if not isinstance(responses, Mapping):
        unknown = [r for r in responses if r != "heuristic" and r not in designed]
        if unknown:
            raise ValueError(f"unknown responses {unknown}; known: {list(designed)}")
        responses = {r: designed.get(r) for r in responses}
    start = time.perf_counter()
    rows = []
    for name, rule in responses.items():
        rows.append(
            play_policy(preset, _response_factory(rule), specs, episodes, seed, device=device)
        )
        if progress is not None:
            progress(name)
    return BestResponseTable(
        preset,
        list(responses),
        names,
        episodes,
        torch.stack(rows),
        time.perf_counter() - start,
        {"seed": seed},
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="limited")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--responses", nargs="*")
    parser.add_argument(
        "--family", action="store_true", help="play the 64 rules of rule_family() instead"
    )
    parser.add_argument(
        "--role-swap", action="store_true", help="the all-scripted role-swap table instead"
    )
    parser.add_argument(
        "--rules", help="a JSON {type: family rule} (assign_responses --json): play those rules"
    )
    parser.add_argument(
        "--vary",
        nargs="*",
        default=[],
        help="with --family or --rules: FIELD=VALUE of ResponseRule; each rule is also played "
        "with each change alone (rows '<row>+FIELD=VALUE')",
    )
    parser.add_argument("--json", help="also write the table as JSON here")
    args = parser.parse_args()
    if args.vary and not (args.family or args.rules):
        raise SystemExit("--vary changes the rules --family or --rules plays: give one")
    torch.set_num_threads(1)
    if args.role_swap:
        table = role_swap_table(args.preset, args.episodes, seed=args.seed)
        print(table.to_markdown())
        if args.json:
            with open(args.json, "w") as f:
                json.dump(table.to_json(), f, indent=1)
        return
    responses = rule_family() if args.family else args.responses
    if args.rules:
        if args.family or args.responses:
            raise SystemExit("--rules names the rows to play: leave out --family and --responses")
        responses = {**named_rules(args.rules), "heuristic": None}
    if args.vary:
        if args.rules:
            with open(args.rules) as f:
                responses = {**varied_rules(json.load(f), args.vary), "heuristic": None}
        else:
            responses = varied_rules({name: name for name in rule_family()}, args.vary)
    table = best_response_table(
        args.preset,
        args.episodes,
        responses=responses,
        seed=args.seed,
        progress=lambda name: print(f"  {name} done", flush=True),
    )
    print(table.to_markdown())
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table.to_json(), f, indent=1)


if __name__ == "__main__":
    main()
