"""Choosing which library policy to act with: PLASTIC-Policy and its baselines, batched over trials.

Every selector answers, for N trials at once, "which library entry acts now?" and learns from
what it is told:

* :meth:`Selector.start_trials` -- N new trials with their (hidden) true types, and optionally
  which entries each trial may use (``allowed`` [N, E]; e.g. a leave-one-type-out library);
* :meth:`Selector.choose` -- ``[N]`` entry indices (``COMBINED`` = the combined policy);
* :meth:`Selector.observe` -- after a decision: the ``[N, E]`` likelihoods of the observed
  teammate moves under each entry's model, for the trials in a ``[N]`` mask;
* :meth:`Selector.end_episode` -- after an episode of the trials in a ``[N]`` mask: scored or
  not (trials run their episodes at their own pace).

The baselines: ``correct`` (knows the type: upper bound), ``random`` (one random library policy per
trial: lower bound), ``combined`` (one policy over every type's data), ``bandit`` (epsilon-greedy
over the library, one pick per episode, reward = scored, epsilon from 0.1 down to 0 over the
trial) and ``plastic`` (Algorithm 1); beyond the paper, ``bayes`` (the exact posterior) and
``plastic_returns`` (Algorithm 1's beliefs, also weighed by the goals it observes, acting for the
highest expected return) and its ablation ``plastic_expected`` (the same without the goals).
Register another with ``@register_selector("name")``; a selector that
sets ``uses_cross_play`` is given ``values=`` the library's cross-play matrix.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = [
    "COMBINED",
    "SELECTORS",
    "BanditSelector",
    "BayesSelector",
    "CorrectSelector",
    "ExpectedReturnSelector",
    "FixedSelector",
    "PlasticSelector",
    "RandomSelector",
    "ReturnsSelector",
    "Selector",
    "argmax_random_ties",
    "belief_update",
    "make_selector",
    "register_selector",
    "uniform_allowed",
]

COMBINED = -1  # the index that means "the combined policy"
SELECTORS: dict[str, type[Selector]] = {}


def register_selector(name: str) -> Callable[[type[Selector]], type[Selector]]:
    def wrap(cls: type[Selector]) -> type[Selector]:
        if name in SELECTORS:
            raise ValueError(f"selector {name!r} is already registered")
        SELECTORS[name] = cls
        cls.name = name
        return cls

    return wrap


def make_selector(name: str, num_entries: int, episodes: int, **kwargs) -> Selector:
    if name not in SELECTORS:
        raise ValueError(f"unknown selector {name!r}; registered: {sorted(SELECTORS)}")
    return SELECTORS[name](num_entries, episodes, **kwargs)


def _stream(seed: int, name: str) -> int:
    """A seed of its own for each selector, so that no selector's draws repeat another stream
    seeded with the same number (e.g. the draw of the trials' true types)."""
    return (seed * 1_000_003 + sum(ord(c) * 31**i for i, c in enumerate(name))) % (2**63)


def belief_update(belief: torch.Tensor, likelihood: torch.Tensor, eta: float) -> torch.Tensor:
    """Algorithm 1's UpdateBeliefs then Normalize: ``b *= 1 - eta * (1 - P)``, rows sum to 1.

    Args:
        belief: ``[N, E]`` current beliefs; likelihood: ``[N, E]`` P(observed | model, s) in [0, 1].
    """
    loss = 1.0 - likelihood.clamp(0.0, 1.0)
    belief = belief * (1.0 - eta * loss)
    return belief / belief.sum(dim=-1, keepdim=True).clamp_min(1e-30)


def argmax_random_ties(
    score: torch.Tensor, allowed: torch.Tensor, tiebreak: torch.Tensor
) -> torch.Tensor:
    """Per row, the allowed entry of highest ``score``, exact ties going to the largest
    ``tiebreak`` key: ``[N, E]`` each -> ``[N]``. With keys drawn uniformly, each of the tied
    entries is equally likely (a plain ``argmax`` would always take the first)."""
    best = score.masked_fill(~allowed, -torch.inf)
    top = (best == best.amax(dim=1, keepdim=True)) & allowed  # [N, E]
    return torch.where(top, tiebreak, -1.0).argmax(dim=1)


def uniform_allowed(allowed: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One entry per row drawn uniformly among the row's allowed ones: ``[N, E]`` -> ``[N]``."""
    n, e = allowed.shape
    if bool(allowed.all()):
        return torch.randint(0, e, (n,), generator=generator)
    return torch.multinomial(allowed.float(), 1, generator=generator).squeeze(1)


class Selector:
    """Base class: subclasses override what they need (defaults learn nothing)."""

    name = "selector"
    #: True: :func:`make_selector` must be given ``values``, the ``[E, E]`` cross-play fractions
    #: of the library (row: the entry's policy, column: the entry's teammate type)
    uses_cross_play = False

    def __init__(self, num_entries: int, episodes: int, seed: int = 0) -> None:
        self.num_entries = num_entries
        self.episodes = episodes
        self.generator = torch.Generator().manual_seed(_stream(seed, type(self).name))

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        """New trials: ``true_types`` [N]; ``allowed`` [N, E] bool, the entries each trial's
        library holds (None: all of them)."""
        self.true_types = true_types.long()
        n = self.true_types.shape[0]
        self.episode = torch.zeros_like(self.true_types)  # [N] episodes each trial has played
        if allowed is None:
            allowed = torch.ones(n, self.num_entries, dtype=torch.bool)
        if allowed.shape != (n, self.num_entries):
            raise ValueError(
                f"allowed has shape {tuple(allowed.shape)}; expected [{n}, {self.num_entries}] "
                f"(trials x library entries)"
            )
        if not bool(allowed.any(dim=1).all()):
            raise ValueError("allowed leaves some trial with an empty library")
        self.allowed = allowed.bool()

    def choose(self) -> torch.Tensor:  # [N]
        raise NotImplementedError

    def observe(self, likelihood: torch.Tensor, mask: torch.Tensor) -> None:
        """``likelihood`` [N, E] for the trials where ``mask`` [N] is set."""

    def end_episode(self, scored: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        """``scored`` [N] bool for the trials in ``mask`` [N] (all when None)."""
        mask = torch.ones_like(scored, dtype=torch.bool) if mask is None else mask
        self.episode = self.episode + mask.long()

    @property
    def needs_likelihoods(self) -> bool:
        return False


@register_selector("correct")
class CorrectSelector(Selector):
    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        if bool((self.true_types < 0).any() | (self.true_types >= self.num_entries).any()):
            raise ValueError("correct: a true type is not an entry of the library")
        if not bool(self.allowed.gather(1, self.true_types[:, None]).all()):
            raise ValueError("correct: a trial's true type is not in its (allowed) library")

    def choose(self) -> torch.Tensor:
        return self.true_types.clone()


class FixedSelector(Selector):
    """Each trial acts with a given entry throughout (``pick`` [N]; ``COMBINED`` allowed): the
    cross-play matrix's rows. Not registered: it needs the picks."""

    name = "fixed"

    def __init__(self, pick: torch.Tensor, episodes: int, num_entries: int | None = None):
        num_entries = int(pick.max()) + 1 if num_entries is None else num_entries
        super().__init__(max(num_entries, 1), episodes)
        self.pick = pick.long()

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        if self.pick.shape != self.true_types.shape:
            raise ValueError(f"{self.pick.shape[0]} picks for {self.true_types.shape[0]} trials")

    def choose(self) -> torch.Tensor:
        return self.pick.clone()


@register_selector("random")
class RandomSelector(Selector):
    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        self.pick = uniform_allowed(self.allowed, self.generator)

    def choose(self) -> torch.Tensor:
        return self.pick.clone()


@register_selector("combined")
class CombinedSelector(Selector):
    def choose(self) -> torch.Tensor:
        return torch.full_like(self.true_types, COMBINED)


@register_selector("bandit")
class BanditSelector(Selector):
    """Epsilon-greedy over the library policies; one pick per episode; epsilon falls linearly
    from ``epsilon`` to 0 over the trial's episodes; reward 1 for a goal."""

    def __init__(self, num_entries: int, episodes: int, seed: int = 0, epsilon: float = 0.1):
        super().__init__(num_entries, episodes, seed)
        self.epsilon = epsilon

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        n = true_types.shape[0]
        self.counts = torch.zeros(n, self.num_entries)
        self.values = torch.zeros(n, self.num_entries)
        self._pick()

    def current_epsilon(self) -> torch.Tensor:  # [N]
        frac = 1.0 - self.episode.float() / max(1, self.episodes - 1)
        return self.epsilon * frac.clamp_min(0.0)

    def _pick(self, mask: torch.Tensor | None = None) -> None:
        n = self.true_types.shape[0]
        # untried arms first, then the best mean; ties broken uniformly at random
        score = torch.where(self.counts > 0, self.values, torch.full_like(self.values, 2.0))
        tiebreak = torch.rand(n, self.num_entries, generator=self.generator)
        greedy = argmax_random_ties(score, self.allowed, tiebreak)
        explore = torch.rand(n, generator=self.generator) < self.current_epsilon()
        random = uniform_allowed(self.allowed, self.generator)
        pick = torch.where(explore, random, greedy)
        self.pick = pick if mask is None else torch.where(mask, pick, self.pick)

    def choose(self) -> torch.Tensor:
        return self.pick.clone()

    def end_episode(self, scored: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        mask = torch.ones_like(scored, dtype=torch.bool) if mask is None else mask
        rows = mask.nonzero().squeeze(1)
        arm = self.pick[rows]
        self.counts[rows, arm] += 1
        n = self.counts[rows, arm]
        self.values[rows, arm] += (scored[rows].float() - self.values[rows, arm]) / n
        super().end_episode(scored, mask)
        self._pick(mask)


@register_selector("plastic")
class PlasticSelector(Selector):
    """PLASTIC-Policy (Barrett & Stone 2015, Algorithm 1): beliefs over the library's entries from
    a prior, updated after every decision by ``b *= 1 - eta (1 - P)``, kept across the episodes of
    a trial; acts with the most likely entry."""

    def __init__(
        self,
        num_entries: int,
        episodes: int,
        seed: int = 0,
        eta: float = 0.1,
        prior: torch.Tensor | None = None,
    ):
        super().__init__(num_entries, episodes, seed)
        if not 0.0 < eta < 1.0:
            raise ValueError(
                f"eta = {eta}: must lie in (0, 1) (at 1 a likelihood of 0 zeroes a belief for "
                "good; the paper uses 0.1)"
            )
        self.eta = eta
        prior = torch.full((num_entries,), 1.0 / num_entries) if prior is None else prior
        if (
            prior.shape != (num_entries,)
            or not bool(torch.isfinite(prior).all())
            or bool((prior < 0).any())
            or prior.sum() <= 0
        ):
            raise ValueError(
                f"prior must be [{num_entries}] finite and non-negative with a positive sum"
            )
        self.prior = prior / prior.sum()

    @property
    def needs_likelihoods(self) -> bool:
        return True

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        n = self.true_types.shape[0]
        # a trial's own order among entries of equal belief (the uniform prior's first pick):
        # kept for the whole trial, uniformly random across trials
        self.tiebreak = torch.rand(n, self.num_entries, generator=self.generator)
        if bool(self.allowed.all()):
            self.belief = self.prior.expand(n, -1).clone()  # [N, E]
            return
        belief = self.prior * self.allowed  # no belief in the entries a trial's library lacks
        if not bool((belief.sum(dim=1) > 0).all()):
            raise ValueError("the prior puts no mass on some trial's allowed entries")
        self.belief = belief / belief.sum(dim=1, keepdim=True)

    def choose(self) -> torch.Tensor:
        return argmax_random_ties(self.belief, self.allowed, self.tiebreak)

    def observe(self, likelihood: torch.Tensor, mask: torch.Tensor) -> None:
        _check_likelihoods(likelihood, mask)
        updated = belief_update(self.belief, likelihood, self.eta)
        self.belief = torch.where(mask[:, None], updated, self.belief)


@register_selector("bayes")
class BayesSelector(PlasticSelector):
    """Not in the paper: the exact Bayesian posterior over the library, ``b ∝ prior x prod P``
    (kept as log-beliefs; each P floored at ``floor`` so one surprising move cannot rule a type
    out for good). Where Algorithm 1 multiplies by ``1 - eta (1 - P)`` (at most a factor
    ``1 - eta`` per decision), this multiplies by P itself: a much sharper update when the
    models' likelihoods differ."""

    def __init__(self, num_entries: int, episodes: int, seed: int = 0, floor: float = 1e-12):
        super().__init__(num_entries, episodes, seed)
        self.floor = floor

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        self.log_belief = self.belief.log()  # [N, E], -inf where not allowed

    def observe(self, likelihood: torch.Tensor, mask: torch.Tensor) -> None:
        _check_likelihoods(likelihood, mask)
        step = likelihood.clamp(self.floor, 1.0).log()
        updated = self.log_belief + step
        updated = updated - updated.logsumexp(dim=1, keepdim=True)
        self.log_belief = torch.where(mask[:, None], updated, self.log_belief)
        self.belief = self.log_belief.exp()


@register_selector("plastic_returns")
class ReturnsSelector(PlasticSelector):
    """Not in the paper: PLASTIC-Policy that also weighs the goals it observes, and acts for the
    highest expected return instead of with the most likely type's policy.

    It knows the library's cross-play matrix ``values`` [E, E]: ``values[i, j]``, the fraction of
    episodes that scored with policy i and teammates of type j (measured by ``plastic
    crossplay`` on episodes of their own). Its beliefs over the types start as PLASTIC's and
    move with each decision as in Algorithm 1; after each episode they also take the exact
    Bayes step of its outcome, ``b_j *= p_j`` for a goal and ``1 - p_j`` for none, where
    ``p_j = sum_i w_i values[i, j]`` and ``w`` is the share of the episode's options (the
    decisions it was told the outcome of, :meth:`observe`) played with each policy; ``p`` is
    clamped to [``floor``, 1 - ``floor``], since the matrix is an estimate and one episode should
    not rule a type out. It acts with ``argmax_i sum_j b_j values[i, j]`` over the allowed
    policies (the values unclamped).

    With a type of the library's whose own policy is best for it, it acts as PLASTIC does once
    the beliefs are sure; with teammates that move like one type but play better with another
    type's policy (a held-out team), their goals, not only their moves, decide.
    """

    uses_cross_play = True
    weighs_goals = True  # the Bayes step of each episode's outcome (plastic_expected: off)

    def __init__(
        self,
        num_entries: int,
        episodes: int,
        seed: int = 0,
        eta: float = 0.1,
        values: torch.Tensor | None = None,
        floor: float = 0.02,
    ):
        super().__init__(num_entries, episodes, seed, eta)
        if values is None:
            raise ValueError(
                f"{self.name} needs values=, the library's cross-play matrix (run `plastic "
                "crossplay` first)"
            )
        values = torch.as_tensor(values, dtype=torch.float32, device="cpu")
        if values.shape != (num_entries, num_entries) or not bool(
            ((values >= 0) & (values <= 1)).all()
        ):
            raise ValueError(
                f"values must be [{num_entries}, {num_entries}] fractions in [0, 1] (policies x "
                f"types); got shape {tuple(values.shape)}"
            )
        if not 0.0 < floor < 0.5:
            raise ValueError(f"floor = {floor}: must lie in (0, 0.5)")
        self.values = values  # [E policies, E types]
        self.floor = floor

    def start_trials(self, true_types: torch.Tensor, allowed: torch.Tensor | None = None) -> None:
        super().start_trials(true_types, allowed)
        self.decisions = torch.zeros(self.true_types.shape[0], self.num_entries)  # [N, E]

    def expected_return(self) -> torch.Tensor:  # [N, E]: each policy's, under the beliefs
        return self.belief @ self.values.T

    def choose(self) -> torch.Tensor:
        return argmax_random_ties(self.expected_return(), self.allowed, self.tiebreak)

    def observe(self, likelihood: torch.Tensor, mask: torch.Tensor) -> None:
        if self.weighs_goals:  # the goal step weighs an episode by the policies that played it
            # the policy that played the option just observed: the beliefs have not moved since
            # the choice that started it (the last update was the previous observe or episode end)
            rows = mask.nonzero().squeeze(1)
            self.decisions[rows, self.choose()[rows]] += 1
        super().observe(likelihood, mask)

    def end_episode(self, scored: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        mask = torch.ones_like(scored, dtype=torch.bool) if mask is None else mask
        if self.weighs_goals:
            self._weigh_goals(scored, mask)
        self.decisions[mask] = 0.0
        super().end_episode(scored, mask)

    def _weigh_goals(self, scored: torch.Tensor, mask: torch.Tensor) -> None:
        # w [N, E]: the share of the episode's decisions per policy (the current choice if none)
        told = self.decisions.sum(dim=1, keepdim=True)
        now = torch.nn.functional.one_hot(self.choose(), self.num_entries).float()
        w = torch.where(told > 0, self.decisions / told.clamp_min(1), now)
        p = (w @ self.values).clamp(self.floor, 1.0 - self.floor)  # [N, E types]: P(goal)
        step = torch.where(scored[:, None].bool(), p, 1.0 - p)
        updated = self.belief * step
        updated = updated / updated.sum(dim=1, keepdim=True).clamp_min(1e-30)
        self.belief = torch.where(mask[:, None], updated, self.belief)


@register_selector("plastic_expected")
class ExpectedReturnSelector(ReturnsSelector):
    """Not in the paper: an ablation of ``plastic_returns`` without the goal step. Its beliefs
    are PLASTIC's (Algorithm 1, from the teammates' movement only); it acts for the highest
    expected return under them, ``argmax_i sum_j b_j values[i, j]``. Beside ``plastic`` and
    ``plastic_returns`` it tells what acting on the cross-play adds and what weighing the goals
    adds."""

    weighs_goals = False


def _check_likelihoods(likelihood: torch.Tensor, mask: torch.Tensor) -> None:
    """Refuse NaN or infinite likelihoods in the trials of ``mask``: one would spread through a
    trial's beliefs for the rest of it."""
    bad = ~torch.isfinite(likelihood) & mask[:, None]  # [N, E]
    if bool(bad.any()):
        trials = bad.any(dim=1).nonzero().squeeze(1)[:8].tolist()
        raise ValueError(f"non-finite teammate-model likelihoods in trials {trials}")
