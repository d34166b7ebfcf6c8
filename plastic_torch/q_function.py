"""Action-value functions Q(s, .) for all actions at once, batched.

Two heads share one interface (:class:`QFunction`), chosen by ``QConfig.head``:

- ``"linear"`` (:class:`TileCodedQ`, the paper's learner): ``Q(s, a) = sum_i w[i, a] f_i(s)`` over
  the binary CMAC features of :mod:`plastic_torch.tile_coding`, i.e. the sum of the weights of
  the active tiles; trained by the classic linear CMAC step (:func:`cmac_update`).
- ``"mlp"`` (:class:`MLPQ`): an MLP from the raw features [B, F] to [B, A], trained by Adam on
  the squared error of the taken action's value.

Both can split work into ``encode`` (done once per sample, e.g. tile indices) and the ``*_encoded``
methods, which is what Fitted Q Iteration uses to tile every stored state only once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import Tensor, nn
from torch.nn.functional import embedding_bag, mse_loss

from plastic_torch.configs import strict_from_dict
from plastic_torch.tile_coding import TileCoder, TileCodingConfig

HEADS = ("linear", "mlp")
DEFAULT_LR = {"linear": 0.1, "mlp": 1e-3}  # CMAC step size; Adam learning rate
#: cmac_update works on the whole weight table once a batch has at least 1 / DENSE_UPDATE_RATIO
#: as many entries (B x n_active) as the table has weights: then a few passes over the table
#: cost less than a gather per entry (scripts/bench_learners.py, docs/performance.md)
DENSE_UPDATE_RATIO = 1
#: cmac_update indexes a table of fewer weights than this with int32, not int64: a batch's
#: [B x n] index array then stays below glibc's largest heap allocation (32 MB), which is
#: otherwise mapped afresh and page-faulted in on every step, twice the step's cost on CPU
#: (docs/performance.md)
INT32_INDEX_LIMIT = 2**31


@dataclass
class QConfig:
    """Which Q head to build and how. ``build(num_features, num_actions)`` makes the module."""

    head: str = "linear"
    """"linear": tile-coded linear Q (the paper's CMAC); "mlp": an MLP over the raw features."""
    tile_coding: TileCodingConfig = field(default_factory=TileCodingConfig)
    """Tiling of the features (linear head only)."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Widths of the MLP's hidden layers, ReLU between them (mlp head only)."""
    lr: float | None = None
    """Default step size of fit_step: CMAC step (linear, default 0.1) or Adam rate (mlp, 1e-3)."""
    init_value: float = 0.0
    """Q(s, a) of every state and action before any update (the paper starts from 0)."""
    value_scale: float = 1.0
    """MLP outputs are multiplied by this, so the net learns Q / value_scale (e.g. 1000 in HFO)."""
    visit_normalized: bool = True
    """Linear head: average (True) or sum (False) the updates batch samples make to one weight."""
    seed: int = 0
    """Seed of the MLP's initial weights (the linear head starts deterministic anyway)."""

    def __post_init__(self) -> None:
        if isinstance(self.tile_coding, dict):
            self.tile_coding = TileCodingConfig.from_dict(self.tile_coding)
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field with an impossible value."""
        if self.head not in HEADS:
            raise ValueError(f"QConfig.head must be one of {HEADS}, got {self.head!r}")
        if any(h < 1 for h in self.hidden_sizes):
            raise ValueError(f"QConfig.hidden_sizes must all be >= 1, got {self.hidden_sizes}")
        if self.lr is not None and not self.lr > 0:
            raise ValueError(f"QConfig.lr must be > 0 or None, got {self.lr}")
        if not self.value_scale > 0:
            raise ValueError(f"QConfig.value_scale must be > 0, got {self.value_scale}")
        self.tile_coding.validate()

    @property
    def default_lr(self) -> float:
        """``lr``, or the head's default when ``lr`` is None."""
        return DEFAULT_LR[self.head] if self.lr is None else self.lr

    def build(self, num_features: int, num_actions: int) -> QFunction:
        """A freshly initialised Q function for ``num_features`` inputs and ``num_actions``."""
        if num_features < 1 or num_actions < 1:
            raise ValueError(
                f"num_features and num_actions must be >= 1, got {num_features}, {num_actions}"
            )
        if self.head == "linear":
            return TileCodedQ(self, num_features, num_actions)
        return MLPQ(self, num_features, num_actions)

    def to_dict(self) -> dict:
        """A JSON-serialisable dict that :meth:`from_dict` reads back."""
        out = asdict(self)
        out["tile_coding"] = self.tile_coding.to_dict()
        out["hidden_sizes"] = list(self.hidden_sizes)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> QConfig:
        """Builds a config from a dict, rejecting unknown keys by name."""
        return strict_from_dict(cls, data, "q")


def masked_max(q: Tensor, legal: Tensor) -> tuple[Tensor, Tensor]:
    """Max and argmax over the legal actions of q [B, A] given legal [B, A] bool.

    Rows with no legal action get value -inf and action 0.
    """
    masked = q.masked_fill(~legal, float("-inf"))  # [B, A]
    return masked.max(dim=1)


class QFunction(nn.Module):
    """Common interface of the Q heads. Subclasses implement the three ``*encoded`` methods."""

    def __init__(self, config: QConfig, num_features: int, num_actions: int) -> None:
        super().__init__()
        self.config = config
        self.num_features = num_features
        self.num_actions = num_actions

    def encode(self, x: Tensor) -> Tensor:
        """What the head consumes, computed from features x [B, F] (cacheable per sample)."""
        raise NotImplementedError

    def q_values_encoded(self, phi: Tensor) -> Tensor:
        """Q values [B, A] of encoded states."""
        raise NotImplementedError

    def encoding_key(self) -> tuple | None:
        """Q functions with equal keys (not None) encode every input alike, so one
        :meth:`encode` serves them all (the library's actor shares it); None: not shared."""
        return None

    def fit_step_encoded(self, phi: Tensor, actions: Tensor, targets: Tensor, lr: float) -> Tensor:
        """One training step towards Q(s, a) = target; returns the batch MSE before it (0-dim)."""
        raise NotImplementedError

    def q_values(self, x: Tensor) -> Tensor:
        """Q(s, .) [B, A] of features x [B, F]."""
        return self.q_values_encoded(self.encode(x))

    def forward(self, x: Tensor) -> Tensor:
        """Same as :meth:`q_values`."""
        return self.q_values(x)

    def fit_step(
        self, x: Tensor, actions: Tensor, targets: Tensor, lr: float | None = None
    ) -> Tensor:
        """One training step on features x [B, F], actions [B] (int) and targets [B].

        Args:
            lr: step size; None uses ``config.default_lr``.

        Returns:
            The batch mean squared error before the step, a detached 0-dim tensor.
        """
        lr = self.config.default_lr if lr is None else lr
        return self.fit_step_encoded(self.encode(x), actions, targets, lr)

    def greedy_actions(self, x: Tensor, legal: Tensor | None = None) -> Tensor:
        """argmax_a Q(s, a) [B] over the legal actions (legal [B, A] bool; None: all)."""
        q = self.q_values(x)
        if legal is None:
            return q.argmax(dim=1)
        return masked_max(q, legal)[1]

    def spec(self) -> dict:
        """JSON-serialisable description that :meth:`from_spec` rebuilds (weights apart)."""
        return {
            "config": self.config.to_dict(),
            "num_features": self.num_features,
            "num_actions": self.num_actions,
        }

    @staticmethod
    def from_spec(spec: dict) -> QFunction:
        """A fresh Q function of the shape ``spec`` describes; then ``load_state_dict``."""
        config = QConfig.from_dict(spec["config"])
        return config.build(int(spec["num_features"]), int(spec["num_actions"]))


def _check_batch(actions: Tensor, targets: Tensor, batch: int, num_actions: int) -> None:
    if actions.shape != (batch,) or targets.shape != (batch,):
        raise ValueError(
            f"actions and targets must have shape [{batch}], got {tuple(actions.shape)} and "
            f"{tuple(targets.shape)}"
        )
    if actions.dtype not in (torch.int64, torch.int32):
        raise ValueError(f"actions must be integer (int64), got {actions.dtype}")
    if batch and (actions.min() < 0 or actions.max() >= num_actions):
        raise ValueError(f"actions must lie in [0, {num_actions}), got {actions.tolist()[:8]}...")


class Workspace:
    """Scratch buffers reused from one training step to the next, by name.

    A step of the CMAC update makes temporaries of ``B x n_active`` entries (8-21 MB at the
    configs' batches) and of the whole table; allocated afresh, each is page-faulted in again on
    most steps, which costs as much as the arithmetic on CPU (docs/performance.md). Buffers grow
    to the largest size asked for and are dropped when the owner is pickled or copied.
    """

    def __init__(self) -> None:
        self._buffers: dict[str, Tensor] = {}

    def buffer(self, name: str, numel: int, dtype: torch.dtype, device: torch.device) -> Tensor:
        """The first ``numel`` entries [numel] of the buffer ``name`` (contents undefined)."""
        have = self._buffers.get(name)
        if have is None or have.numel() < numel or have.dtype != dtype or have.device != device:
            have = torch.empty(numel, dtype=dtype, device=device)
            self._buffers[name] = have
        return have[:numel]

    def __getstate__(self) -> dict:
        return {"_buffers": {}}


def cmac_update(
    weight: Tensor,
    tiles: Tensor,
    actions: Tensor,
    targets: Tensor,
    lr: float,
    visit_normalized: bool = False,
    workspace: Workspace | None = None,
) -> Tensor:
    """The classic linear CMAC step, in place: every active tile moves by ``lr * delta / n``.

    ``delta = target - Q(s, a)`` is computed for the whole batch with the weights before the step;
    the ``n`` active tiles of each sample share its correction uniformly. Updates to the same
    weight from different samples of the batch accumulate (``index_add_``), so a batch equals
    that many simultaneous single-sample steps. That sum is stable only while ``lr`` times the
    number of batch samples sharing a weight stays below 2: with HFO-like data (rewards of
    +-1000, batches of 1024) it diverges at lr = 0.1. ``visit_normalized`` divides each weight's
    accumulated change by the number of samples that touched it, so a sample moves Q(s, a) by at
    most ``lr`` times the largest error whatever the batch size; a weight touched by one sample
    gets exactly the classic step either way (so the two agree for batches of 1).

    Args:
        weight: the table [table_size, A], updated in place.
        tiles: active rows [B, n] (int32 or int64).
        actions: taken actions [B].
        targets: regression targets [B].
        lr: step size; 1.0 makes a lone sample's Q(s, a) equal its target.
        visit_normalized: average instead of sum the updates sharing a weight.
        workspace: where the step's temporaries live between calls (None: fresh ones); the
            result is the same either way.

    Returns:
        delta [B], the errors before the step.
    """
    ws = Workspace() if workspace is None else workspace
    num_actions = weight.shape[1]
    b, n = tiles.shape
    table = weight.view(-1)  # [table_size * A], row-major: (tile, action) -> tile * A + action
    dtype, dev = table.dtype, table.device
    index = torch.int32 if table.numel() < INT32_INDEX_LIMIT else torch.int64
    flat = ws.buffer("flat", b * n, index, dev)  # [B * n]
    torch.add(actions.to(index)[:, None], tiles.to(index), alpha=num_actions, out=flat.view(b, n))
    entries = ws.buffer("entries", b * n, dtype, dev)  # [B * n], a value per (sample, tile)
    torch.index_select(table, 0, flat, out=entries)
    q_sa = entries.view(b, n).sum(dim=1)  # [B]
    delta = targets.to(weight.dtype) - q_sa  # [B]
    step = ws.buffer("step", b * n, dtype, dev)  # [B * n]
    step.view(b, n).copy_((lr / n * delta)[:, None].expand(-1, n))
    one = torch.ones((), dtype=dtype, device=dev).expand(flat.numel())
    if not visit_normalized:
        table.index_add_(0, flat, step)
    elif flat.numel() * DENSE_UPDATE_RATIO >= table.numel():
        # big batch: each weight's summed steps over its visits, in whole-table passes
        change = ws.buffer("change", table.numel(), dtype, dev).zero_().index_add_(0, flat, step)
        visits = ws.buffer("visits", table.numel(), dtype, dev).zero_()
        visits.index_add_(0, flat, one)  # exact counts below 2**24
        table.add_(change.div_(visits.clamp_(min=1)))
    else:
        # small batch: divide each sample's step by its weight's visits, then add
        visits = ws.buffer("visits", table.numel(), dtype, dev).zero_().index_add_(0, flat, one)
        torch.index_select(visits, 0, flat, out=entries)
        table.index_add_(0, flat, step.div_(entries))
    return delta


class TileCodedQ(QFunction):
    """Linear Q over CMAC tiles: weights [table_size, A], Q(s, a) = sum of active tile weights.

    ``encode`` returns the active tile rows [B, n_active]; ``q_values_encoded`` sums their weight
    rows with ``embedding_bag`` (no [B, n, A] intermediate). The weights are a Parameter without
    gradient, so they are in the state_dict; they are changed only by :func:`cmac_update`.
    """

    def __init__(self, config: QConfig, num_features: int, num_actions: int) -> None:
        super().__init__(config, num_features, num_actions)
        self.coder = TileCoder(config.tile_coding, num_features)
        self._coder_key = ("tiles", num_features, repr(asdict(config.tile_coding)))
        n = self.coder.num_active
        init = torch.full((config.tile_coding.table_size, num_actions), config.init_value / n)
        self.weight = nn.Parameter(init, requires_grad=False)  # [table_size, A]
        self._workspace = Workspace()  # cmac_update's temporaries, kept between fit steps

    @property
    def num_active(self) -> int:
        """Active tiles per state (groups x tilings)."""
        return self.coder.num_active

    def encode(self, x: Tensor) -> Tensor:
        """Active tile rows [B, n_active], int32 (half the memory of int64 when cached)."""
        return self.coder(x).to(torch.int32)

    def encoding_key(self) -> tuple:
        """The tile coder is a function of its config and the feature width alone (read when
        it was built), on the device of its weights."""
        return (*self._coder_key, self.weight.device)

    def q_values_encoded(self, phi: Tensor) -> Tensor:
        """Q [B, A] from active tile rows phi [B, n_active]."""
        return embedding_bag(phi, self.weight, mode="sum")

    @torch.no_grad()
    def fit_step_encoded(self, phi: Tensor, actions: Tensor, targets: Tensor, lr: float) -> Tensor:
        """One :func:`cmac_update` on tiles phi [B, n]; returns the MSE before the step."""
        _check_batch(actions, targets, phi.shape[0], self.num_actions)
        delta = cmac_update(
            self.weight,
            phi,
            actions.long(),
            targets,
            lr,
            self.config.visit_normalized,
            self._workspace,
        )
        return delta.square().mean()


class MLPQ(QFunction):
    """MLP Q head: raw features [B, F] -> hidden ReLU layers -> [B, A], times ``value_scale``.

    The last layer starts at zero weights with bias ``init_value / value_scale``, so every Q value
    starts at ``init_value`` like the linear head. Trained by Adam (created on the first step; its
    state is not part of the state_dict) on the mean squared error of the taken actions' values.
    """

    def __init__(self, config: QConfig, num_features: int, num_actions: int) -> None:
        super().__init__(config, num_features, num_actions)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(config.seed)
            layers: list[nn.Module] = []
            width = num_features
            for h in config.hidden_sizes:
                layers += [nn.Linear(width, h), nn.ReLU()]
                width = h
            last = nn.Linear(width, num_actions)
            nn.init.zeros_(last.weight)
            nn.init.constant_(last.bias, config.init_value / config.value_scale)
            self.net = nn.Sequential(*layers, last)
        self._optimizer: torch.optim.Optimizer | None = None

    def encode(self, x: Tensor) -> Tensor:
        """The raw features themselves [B, F]."""
        if x.dim() != 2 or x.shape[1] != self.num_features:
            raise ValueError(
                f"MLPQ expects inputs of shape [B, {self.num_features}], got {tuple(x.shape)}"
            )
        return x.to(self.net[0].weight.dtype)

    def q_values_encoded(self, phi: Tensor) -> Tensor:
        """Q [B, A] of raw features phi [B, F]."""
        return self.net(phi) * self.config.value_scale

    def fit_step_encoded(self, phi: Tensor, actions: Tensor, targets: Tensor, lr: float) -> Tensor:
        """One Adam step on the MSE of Q(s, a) against targets; returns the MSE before it."""
        _check_batch(actions, targets, phi.shape[0], self.num_actions)
        if self._optimizer is None:
            self._optimizer = torch.optim.Adam(self.net.parameters(), lr=lr)
        for group in self._optimizer.param_groups:
            group["lr"] = lr
        scale = self.config.value_scale
        pred = self.net(phi).gather(1, actions.long()[:, None]).squeeze(1)  # [B], Q / scale
        loss = mse_loss(pred, targets.to(pred.dtype) / scale)
        self._optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self._optimizer.step()
        return loss.detach() * scale**2
