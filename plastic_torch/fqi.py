"""Fitted Q Iteration (Ernst, Geurts & Wehenkel 2005) over stored SMDP transitions.

Each iteration k computes, for every stored sample ``(s, a, r, s', tau, done, legal')``, the
target ``y = r + gamma**tau * max_{a' legal at s'} Q_k(s', a')`` (no bootstrap after a terminal,
nor when no action is legal at s'), then refits Q on ``(s, a, y)`` for ``epochs`` shuffled passes
of minibatches. ``tau`` is the number of cycles the option lasted, so a decision that took three
cycles is discounted by ``gamma**3``: an SMDP Bellman backup (Sutton, Precup & Singh 1999).

The fit is warm-started: iteration k+1 continues from Q_k, as in the paper ("this estimate is
iteratively improved by looping over the stored samples"), rather than refitting from scratch.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import torch
from torch import Tensor
from tqdm.auto import trange

from plastic_torch.configs import strict_from_dict
from plastic_torch.q_function import QConfig, QFunction, Workspace, masked_max

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter


@dataclass
class FQIConfig:
    """Fitted Q Iteration settings."""

    iterations: int = 30
    """Bellman backups (target recomputations); at least the task's horizon in decisions."""
    epochs: int = 1
    """Passes over the samples per iteration when refitting Q on the targets."""
    batch_size: int = 1024
    """Samples per fit_step."""
    lr: float | None = None
    """Step size of fit_step; None uses the Q head's default (QConfig.lr)."""
    gamma: float = 0.99
    """Discount per cycle; a sample that lasted tau cycles is discounted by gamma**tau."""
    seed: int = 0
    """Seed of the minibatch shuffling and of the probe-state choice."""
    device: str = "cpu"
    """Device the samples and Q live on during fitting ("cpu", "cuda", "cuda:1", ...)."""
    probe_size: int = 256
    """Fixed non-terminal next states whose mean greedy value is logged as fqi/probe_value."""
    eval_batch_size: int = 65536
    """Rows per chunk when evaluating Q over all samples (bounds memory)."""
    cache_encoding: bool = True
    """Encode each needed state once (linear head: 4 B x n_active a state); False: per batch."""
    progress: bool = True
    """Show a tqdm progress bar over iterations (on a terminal only)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field with an impossible value."""
        for name in ("iterations", "epochs", "batch_size", "eval_batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"FQIConfig.{name} must be an integer >= 1, got {value!r}")
        if self.probe_size < 0:
            raise ValueError(f"FQIConfig.probe_size must be >= 0, got {self.probe_size}")
        if self.lr is not None and not self.lr > 0:
            raise ValueError(f"FQIConfig.lr must be > 0 or None, got {self.lr}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"FQIConfig.gamma must lie in [0, 1], got {self.gamma}")

    def to_dict(self) -> dict:
        """A JSON-serialisable dict that :meth:`from_dict` reads back."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> FQIConfig:
        """Builds a config from a dict, rejecting unknown keys by name."""
        return strict_from_dict(cls, data, "fqi")


@dataclass
class Transitions:
    """N stored SMDP samples, every tensor with the sample index first."""

    state: Tensor
    """s [N, F] float features at the decision."""
    action: Tensor
    """a [N] int64, the option taken."""
    reward: Tensor
    """r [N] float, reward summed over the option's cycles (undiscounted within the option)."""
    next_state: Tensor
    """s' [N, F] float features at the next decision (anything finite after a terminal)."""
    tau: Tensor
    """[N] cycles the option lasted (>= 0)."""
    done: Tensor
    """[N] bool, the episode ended during the option (no bootstrap)."""
    legal_next: Tensor
    """[N, A] bool, the actions legal at s' (e.g. on-ball vs off-ball options)."""

    def validate(self) -> None:
        """Raises ValueError on a wrong shape, dtype or value, naming the field."""
        s = self.state
        if s.dim() != 2:
            raise ValueError(f"Transitions.state must be [N, F], got {tuple(s.shape)}")
        n, f = s.shape
        if self.legal_next.dim() != 2 or self.legal_next.shape[0] != n:
            raise ValueError(
                f"Transitions.legal_next must be [N={n}, A], got {tuple(self.legal_next.shape)}"
            )
        expected = {
            "action": (n,),
            "reward": (n,),
            "next_state": (n, f),
            "tau": (n,),
            "done": (n,),
        }
        for name, shape in expected.items():
            got = tuple(getattr(self, name).shape)
            if got != shape:
                raise ValueError(f"Transitions.{name} must have shape {list(shape)}, got {got}")
        if self.done.dtype != torch.bool or self.legal_next.dtype != torch.bool:
            raise ValueError("Transitions.done and Transitions.legal_next must be bool tensors")
        if self.action.dtype not in (torch.int64, torch.int32):
            raise ValueError(f"Transitions.action must be integer, got {self.action.dtype}")
        a = self.num_actions
        if n and (self.action.min() < 0 or self.action.max() >= a):
            raise ValueError(f"Transitions.action must lie in [0, {a}) (legal_next has {a})")
        if n and self.tau.min() < 0:
            raise ValueError("Transitions.tau must be >= 0 (cycles elapsed)")
        for name in ("state", "reward", "next_state"):
            if not torch.isfinite(getattr(self, name)).all():
                raise ValueError(f"Transitions.{name} holds NaN or infinite values")

    def __len__(self) -> int:
        return self.state.shape[0]

    @property
    def num_features(self) -> int:
        """F, the feature width."""
        return self.state.shape[1]

    @property
    def num_actions(self) -> int:
        """A, the number of actions (columns of legal_next)."""
        return self.legal_next.shape[1]

    def to(self, device: torch.device | str) -> Transitions:
        """A copy on ``device`` (actions as int64, rewards and tau as float32)."""
        return Transitions(
            state=self.state.to(device),
            action=self.action.to(device, torch.int64),
            reward=self.reward.to(device, torch.float32),
            next_state=self.next_state.to(device),
            tau=self.tau.to(device, torch.float32),
            done=self.done.to(device),
            legal_next=self.legal_next.to(device),
        )


def discount(gamma: float, tau: Tensor) -> Tensor:
    """gamma**tau [N] for option durations tau [N] (cycles)."""
    return torch.pow(torch.as_tensor(gamma, dtype=torch.float32, device=tau.device), tau.float())


def bellman_targets(
    q_next: Tensor,
    reward: Tensor,
    tau: Tensor,
    done: Tensor,
    legal_next: Tensor,
    gamma: float,
) -> Tensor:
    """SMDP Bellman targets ``r + gamma**tau * max_{a' legal} Q(s', a')``.

    The bootstrap term is 0 where ``done`` or where no action is legal at s'.

    Args:
        q_next: Q(s', .) [N, A].
        reward: r [N].
        tau: cycles elapsed [N].
        done: episode ended [N] bool.
        legal_next: legal actions at s' [N, A] bool.
        gamma: discount per cycle.

    Returns:
        Targets [N] (float32).
    """
    best, _ = masked_max(q_next.float(), legal_next)  # [N], -inf where nothing is legal
    bootstrap = torch.where(done | ~legal_next.any(dim=1), torch.zeros_like(best), best)  # [N]
    return reward.float() + discount(gamma, tau) * bootstrap


@torch.no_grad()
def _evaluate(q: QFunction, inputs: Tensor, encoded: bool, chunk: int) -> Tensor:
    """Q values [N, A] of all N inputs (encoded or raw features), chunk rows at a time."""
    parts = []
    for i in range(0, inputs.shape[0], chunk):
        block = inputs[i : i + chunk]
        parts.append(q.q_values_encoded(block) if encoded else q.q_values(block))
    return torch.cat(parts) if parts else torch.zeros(0, q.num_actions, device=inputs.device)


#: rows encoded at a time: the tile coder's [rows, G, T] temporaries stay small enough to be
#: reused by the allocator instead of mapped afresh (2.5x faster than 65,536 rows on CPU)
ENCODE_CHUNK = 4096


@torch.no_grad()
def _encode_all(q: QFunction, x: Tensor, chunk: int = ENCODE_CHUNK) -> Tensor:
    """q.encode of every row of x [N, F], chunk rows at a time, written into one tensor."""
    first = q.encode(x[:chunk])
    out = first.new_empty((x.shape[0], *first.shape[1:]))  # [N, ...]
    out[: first.shape[0]] = first
    for i in range(chunk, x.shape[0], chunk):
        out[i : i + chunk] = q.encode(x[i : i + chunk])
    return out


def _gather_rows(workspace: Workspace, idx: Tensor, *sources: Tensor) -> list[Tensor]:
    """``source[idx]`` of each source (rows first), written into the workspace's buffers: a
    fresh [batch, n_active] gather is page-faulted in on every step, which costs more than the
    gather itself on CPU."""
    out = []
    for i, source in enumerate(sources):
        shape = (idx.numel(), *source.shape[1:])
        buf = workspace.buffer(f"rows{i}", math.prod(shape), source.dtype, source.device)
        out.append(torch.index_select(source, 0, idx, out=buf.view(shape)))
    return out


def states_to_evaluate(data: Transitions) -> tuple[Tensor, Tensor]:
    """The distinct states whose Q values FQI needs, and where each sample's s' is among them.

    An SMDP sample's next state is, but for the last decision of an episode, the state of the
    episode's next sample; so evaluating Q once over the N stored states, plus the few next
    states that are not stored states, gives both Q(s, a) and Q(s', .) at half the cost (and
    without encoding every s' again). Terminal next states are never evaluated (no bootstrap).
    Rows are matched by value (exactly equal features: a hash of each row's values finds the
    candidates, a comparison of the rows decides), so the values are those of evaluating every
    s' on its own.

    Returns:
        ``extra`` [E] indices of the samples whose s' is not a stored state (their s' follow the
        N states), and ``next_row`` [N] the row of each sample's s' in ``cat(state,
        next_state[extra])`` (0 for terminal samples, whose s' is not needed).
    """
    n = len(data)
    dev = data.state.device
    live = (~data.done).nonzero().squeeze(1)  # [M] samples that bootstrap from s'
    next_row = torch.zeros(n, dtype=torch.int64, device=dev)
    if n == 0 or live.numel() == 0:
        return live, next_row
    wanted = data.next_state[live]  # [M, F]
    keys, order = _row_hash(data.state).sort()  # [N] each: stored states by hash
    wanted_keys = _row_hash(wanted)  # [M]
    first = torch.searchsorted(keys, wanted_keys).clamp_max(n - 1)  # [M]
    found = order[first]  # [M] a stored state with the same hash, if any
    same_hash = keys[first] == wanted_keys  # [M]
    hit = same_hash & (data.state[found] == wanted).all(dim=1)
    # equal hashes of different rows (rare): look at every stored state with that hash
    for j in (same_hash & ~hit).nonzero().squeeze(1).tolist():
        run = torch.searchsorted(keys, wanted_keys[j : j + 1], side="right")
        same = order[int(first[j]) : int(run)]
        match = (data.state[same] == wanted[j]).all(dim=1).nonzero()
        if match.numel():
            found[j], hit[j] = same[match[0, 0]], True
    extra = live[~hit]  # [E]
    found[~hit] = n + torch.arange(extra.numel(), device=dev)
    next_row[live] = found
    return extra, next_row


def _row_hash(rows: Tensor) -> Tensor:
    """An int64 hash [R] of each row's values (rows [R, F] float): equal rows (0.0 and -0.0
    alike) hash alike. Each column's bits are mixed as splitmix64 does (with arithmetic shifts;
    int64 products wrap) and the columns summed."""
    canonical = rows.contiguous() + 0.0  # -0.0 + 0.0 = +0.0
    x = canonical.view({4: torch.int32, 8: torch.int64}[canonical.element_size()]).long()
    column = torch.arange(rows.shape[1], dtype=torch.int64, device=rows.device)
    x = x + (column + 1) * _GOLDEN  # [R, F]
    x = (x ^ (x >> 30)) * _MIX1
    x = (x ^ (x >> 27)) * _MIX2
    return (x ^ (x >> 31)).sum(dim=1)


# splitmix64's constants as signed int64
_GOLDEN = 0x9E3779B97F4A7C15 - (1 << 64)
_MIX1 = 0xBF58476D1CE4E5B9 - (1 << 64)
_MIX2 = 0x94D049BB133111EB - (1 << 64)


def _choose_probes(
    data: Transitions, size: int, generator: torch.Generator
) -> tuple[Tensor, Tensor]:
    """Up to ``size`` random non-terminal next states with a legal action, and their masks."""
    ok = (~data.done & data.legal_next.any(dim=1)).nonzero().squeeze(1).cpu()
    pick = ok[torch.randperm(ok.numel(), generator=generator)[:size]].to(data.state.device)
    return data.next_state[pick], data.legal_next[pick]


HISTORY_SCALARS = ("bellman_residual", "mean_q", "probe_value", "fit_loss")


def log_history(writer: SummaryWriter, history: list[dict], tag: str = "fqi") -> None:
    """FQI's per-iteration records as tensorboard scalars ``<tag>/<scalar>`` by iteration."""
    for record in history:
        for key in HISTORY_SCALARS:
            writer.add_scalar(f"{tag}/{key}", record[key], record["iteration"])


def fitted_q_iteration(
    data: Transitions,
    q: QFunction | QConfig,
    config: FQIConfig | None = None,
    writer: SummaryWriter | None = None,
    probe_states: Tensor | None = None,
    probe_legal: Tensor | None = None,
    tag: str = "fqi",
) -> tuple[QFunction, list[dict]]:
    """Runs Fitted Q Iteration on stored transitions.

    Args:
        data: the samples (validated here).
        q: a Q function to continue from, or a QConfig to build a fresh one (sized from data).
        config: FQI settings (defaults when None).
        writer: optional tensorboard writer; per iteration it gets ``<tag>/bellman_residual``,
            ``<tag>/mean_q``, ``<tag>/probe_value`` and ``<tag>/fit_loss``.
        probe_states: fixed states [P, F] whose mean greedy value is tracked; by default
            ``config.probe_size`` non-terminal next states drawn from the data with the seed.
        probe_legal: legal actions [P, A] at the probe states (default: all legal).
        tag: the scalars' group in ``writer`` (one per fit, e.g. ``fqi/<type>``).

    Returns:
        The fitted Q (on ``config.device``) and one dict per iteration with ``iteration``,
        ``bellman_residual`` (RMS of y - Q(s, a) before the refit: 0 at the fixed point of a
        deterministic task, the spread of the targets for a stochastic one), ``mean_q`` (mean
        Q(s, a) over samples after the refit), ``probe_value``, ``fit_loss`` (mean minibatch MSE
        during the refit) and ``seconds``.
    """
    config = FQIConfig() if config is None else config
    config.validate()
    data.validate()
    device = torch.device(config.device)
    data = data.to(device)
    if isinstance(q, QConfig):
        q = q.build(data.num_features, data.num_actions)
    if (q.num_features, q.num_actions) != (data.num_features, data.num_actions):
        raise ValueError(
            f"Q function takes {q.num_features} features and {q.num_actions} actions, but the "
            f"data has {data.num_features} features and {data.num_actions} actions"
        )
    q = q.to(device)
    lr = q.config.default_lr if config.lr is None else config.lr
    generator = torch.Generator().manual_seed(config.seed)

    if probe_states is None:
        probe_states, probe_legal = _choose_probes(data, config.probe_size, generator)
    probe_states = probe_states.to(device)
    if probe_legal is None:
        probe_legal = torch.ones(probe_states.shape[0], q.num_actions, dtype=torch.bool)
    probe_legal = probe_legal.to(device)

    chunk = config.eval_batch_size
    encoded = config.cache_encoding
    extra, next_row = states_to_evaluate(data)  # [E], [N]
    rows = torch.cat([data.state, data.next_state[extra]])  # [N + E, F]: every s and s' needed
    phi = _encode_all(q, rows) if encoded else rows
    n = len(data)
    history: list[dict] = []
    # disable=None: no bar when stderr is not a terminal (logs, CI), as tqdm documents
    bar = trange(
        config.iterations, desc="fqi", disable=None if config.progress else True, leave=False
    )
    taken = data.action[:, None]  # [N, 1]
    batch = Workspace()  # the minibatch's rows, kept between steps
    q_rows = _evaluate(q, phi, encoded, chunk)  # [N + E, A], Q_0
    q_sa = q_rows[:n].gather(1, taken).squeeze(1)  # [N], Q_0(s, a)
    for it in bar:
        start = time.perf_counter()
        q_next = q_rows[next_row]  # [N, A], Q_k(s', .)
        y = bellman_targets(q_next, data.reward, data.tau, data.done, data.legal_next, config.gamma)
        residual = (y - q_sa).square().mean().sqrt() if n else torch.zeros(())

        loss_sum = torch.zeros((), device=device)
        steps = 0
        for _ in range(config.epochs):
            order = torch.randperm(n, generator=generator).to(device)
            for i in range(0, n, config.batch_size):
                idx = order[i : i + config.batch_size]
                rows, actions, targets = _gather_rows(batch, idx, phi, data.action, y)
                if encoded:
                    loss = q.fit_step_encoded(rows, actions, targets, lr)
                else:
                    loss = q.fit_step(rows, actions, targets, lr)
                loss_sum = loss_sum + loss
                steps += 1

        # Q_{k+1}: this iteration's mean_q, the next one's residual and targets
        q_rows = _evaluate(q, phi, encoded, chunk)
        q_sa = q_rows[:n].gather(1, taken).squeeze(1)
        probe = masked_max(_evaluate(q, probe_states, False, chunk), probe_legal)[0]
        record = {
            "iteration": it,
            "bellman_residual": float(residual),
            "mean_q": float(q_sa.mean()) if n else math.nan,
            "probe_value": float(probe.mean()) if probe.numel() else math.nan,
            "fit_loss": float(loss_sum) / max(steps, 1),
            "seconds": time.perf_counter() - start,
        }
        if not (math.isfinite(record["bellman_residual"]) and math.isfinite(record["mean_q"])):
            raise RuntimeError(
                f"FQI diverged at iteration {it}: Q is no longer finite. Lower FQIConfig.lr or "
                f"batch_size, or (linear head) set QConfig.visit_normalized=True"
            )
        history.append(record)
        bar.set_postfix(residual=f"{record['bellman_residual']:.4g}")
        if writer is not None:
            log_history(writer, [record], tag)
    return q, history
