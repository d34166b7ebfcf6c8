"""The paper's protocol (§6): trials of consecutive episodes with an unknown teammate type.

Each of N trials draws a teammate type uniformly from the library's types, and plays ``episodes``
episodes with it; all N trials of a selector run in parallel as one batch of environments (one
trial per environment slot, which keeps its type across resets). The agent acts greedily with the
Q function of the entry its selector chooses; after each decision the selector is told the
likelihoods of the teammates' observed moves under each entry's model (when it wants them), and
after each episode whether it scored. The measure: the fraction of trials that scored at each
episode index.

The environment must follow ``envs.hfo.HFOEnv``'s async conventions (``decision``, ``option``,
``teammates``, ``status``, ``action_mask``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

from plastic_torch.contract import TaskSpec
from plastic_torch.library import PolicyLibrary
from plastic_torch.q_function import masked_max
from plastic_torch.selectors import COMBINED, Selector

__all__ = ["Act", "EvalResult", "library_actor", "run_trials", "two_proportion_test"]


#: ``act(choice [H], td [H]) -> actions [H]``: the actions of the deciding trials, given the entry
#: (or actor) index each one's selector chose.
Act = Callable[[torch.Tensor, TensorDictBase], torch.Tensor]


@dataclass
class EvalResult:
    """Scored-or-not of every trial's episodes for one selector."""

    method: str
    scored: torch.Tensor  # [N, episodes] bool
    true_types: torch.Tensor  # [N]
    beliefs: torch.Tensor | None = None  # [N, episodes, E] beliefs at each episode's end

    @property
    def fraction(self) -> torch.Tensor:  # [episodes]
        return self.scored.float().mean(dim=0)

    @property
    def stderr(self) -> torch.Tensor:  # [episodes]
        p = self.fraction
        return (p * (1 - p) / self.scored.shape[0]).sqrt()


def library_actor(library: PolicyLibrary) -> Act:
    """Greedy legal actions with each row's chosen entry of ``library`` (``COMBINED``: its
    combined policy)."""

    @torch.no_grad()
    def act(choice: torch.Tensor, td: TensorDictBase) -> torch.Tensor:
        obs, mask = td.get("observation"), td.get("action_mask")  # on the env's device
        q = torch.zeros(mask.shape, device=mask.device)
        choice = choice.to(mask.device)
        modules = {
            entry: library.combined.q if entry == COMBINED else library[library.names[entry]].q
            for entry in choice.unique().tolist()
        }
        shared: dict[tuple, list[int]] = {}  # encoding key -> the entries that encode alike
        for entry, module in modules.items():
            key = module.encoding_key()
            if key is None:
                rows = (choice == entry).nonzero().squeeze(1)
                q[rows] = module.q_values(obs[rows])
            else:
                shared.setdefault(key, []).append(entry)
        for entries in shared.values():
            # the rows of these entries, encoded once; each entry's Q from its own rows' codes
            picked = torch.isin(choice, torch.tensor(entries, device=choice.device))
            rows = picked.nonzero().squeeze(1)  # [R]
            codes = modules[entries[0]].encode(obs[rows])  # [R, ...]
            for entry in entries:
                mine = (choice[rows] == entry).nonzero().squeeze(1)  # positions within rows
                q[rows[mine]] = modules[entry].q_values_encoded(codes[mine])
        return masked_max(q, mask)[1]

    return act


def two_proportion_test(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """The two-population binomial (pooled two-proportion z) test of H0: p1 == p2.

    Returns ``(z, two-sided p-value)``; ``(0, 1)`` when the pooled rate is 0 or 1.
    """
    p1, p2 = k1 / n1, k2 / n2
    pooled = (k1 + k2) / (n1 + n2)
    var = pooled * (1 - pooled) * (1 / n1 + 1 / n2)
    if var <= 0:
        return 0.0, 1.0
    z = (p1 - p2) / math.sqrt(var)
    return z, math.erfc(abs(z) / math.sqrt(2))


def run_trials(
    make_env: Callable[[int, int, torch.Tensor], EnvBase],
    library: PolicyLibrary | None,
    selector: Selector,
    true_types: torch.Tensor,
    episodes: int,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
    act: Act | None = None,
    allowed: torch.Tensor | None = None,
    *,
    spec: TaskSpec,
) -> EvalResult:
    """Play ``episodes`` episodes of each of the trials.

    Args:
        make_env: ``(seed, num_envs, types [N]) -> env``.
        library: the policies and teammate models (None when ``act`` is given and the selector
            needs no likelihoods).
        selector: picks an entry per trial; told likelihoods and goals.
        true_types: ``[N]`` indices into the environment's teammate list (the library's entry
            order when the types are the library's; other types for held-out evaluations).
        episodes: per trial.
        act: maps the selector's choices to actions (default: greedy with the library's entry).
        allowed: ``[N, E]`` the entries each trial's library holds (None: all).
        spec: the task's facts (the goal status, the teammate models' matching state).

    The env, the actions and the library's Q functions and models run on the env's device; the
    selector and the bookkeeping stay on the CPU (a few ``[N]`` flags cross per step).
    """
    n = true_types.shape[0]
    if act is None:
        if library is None:
            raise ValueError("run_trials needs a library or an act function")
        act = library_actor(library)
    if selector.needs_likelihoods and library is None:
        raise ValueError(f"selector {selector.name!r} needs the library's teammate models")
    env = make_env(seed, n, true_types)
    selector.start_trials(true_types.clone(), allowed)
    scored = torch.zeros(n, episodes, dtype=torch.bool)
    played = torch.zeros(n, dtype=torch.long)
    tracks_belief = hasattr(selector, "belief") or selector.needs_likelihoods
    belief_log = torch.zeros(n, episodes, selector.num_entries) if tracks_belief else None
    device = env.device
    query = library.model_query if selector.needs_likelihoods else None
    td = env.reset()
    action = torch.zeros(n, dtype=torch.long, device=device)
    while bool((played < episodes).any()):
        # only the trials asked for a decision use their action: compute Q for those alone
        deciding = td.get("decision").reshape(-1).nonzero().squeeze(1)  # [K] on the device
        if deciding.numel() > 0:
            action = action.clone()
            action[deciding] = act(selector.choose()[deciding.cpu()], td[deciding]).to(device)
        out = env.step(td.set("action", action))["next"]
        decision = out.get("decision").reshape(-1).cpu() & (played < episodes)
        if selector.needs_likelihoods and bool(decision.any()):
            rows = decision.nonzero().squeeze(1)
            at = rows.to(device)
            option = out.get("option")[at]
            s = spec.matching_state(option, query)
            p = library.likelihoods(s, option.get("teammates"), out.get("teammates")[at])
            likelihood = torch.zeros(n, len(library))
            likelihood[rows] = p.T.cpu()  # [E, H] -> [H, E]
            selector.observe(likelihood, decision)
        done = out.get("done").reshape(-1).cpu() & (played < episodes)
        if bool(done.any()):
            idx = done.nonzero().squeeze(1)
            goal = out.get("status").reshape(-1).cpu() == spec.goal_status
            scored[idx, played[idx]] = goal[idx]
            selector.end_episode(goal, done)  # before the log: a selector may learn from goals
            if belief_log is not None:
                belief_log[idx, played[idx]] = selector.belief[idx]
            played = played + done.long()
            if progress is not None:
                progress(int(done.sum()))
            td = env.reset(out.set("_reset", out.get("done").clone()))
        else:
            td = out
    return EvalResult(selector.name, scored, true_types, belief_log)
