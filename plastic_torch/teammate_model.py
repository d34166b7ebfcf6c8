"""Nearest-neighbour teammate models (PLASTIC-Policy, Barrett & Stone 2015, §4.2).

One model per teammate type stores M transitions: the matching features S [M, D] of the state
at a decision, and the teammates' states before X [M, K] and after X' [M, K] the decision step
(K components, e.g. x, y and body angle per teammate). For a running episode in state s with
teammates x that then moved to x':

1. ``nearest``: the stored row n closest to s in Euclidean distance (``torch.cdist``, chunked over
   the store so memory stays at [B, chunk_size] whatever M is);
2. ``predict``: by default the paper's form, x_hat = X'[n], the neighbour's stored next state,
   the model "mapping states s to the teammates' next states s'". How well the neighbour
   matches is part of the evidence: a query far from every stored state predicts badly.
   ``prediction = "displacement"``: x_hat = x + (X'[n] - X[n]), the neighbour's move applied to
   the current teammates (angles wrapped to [-180, 180)). With ``neighbors = k > 1`` either form
   averages the k nearest rows (angles by their circular mean);
3. ``likelihood``: ``P = prod_k exp(-0.5 (err_k / sigma_k)^2)``, err = x' - x_hat (angle errors
   wrapped to [-180, 180)), sigma = 4.0 m for distance/position components and 40 deg for
   orientations (the paper's values).

P is the product of normal densities each divided by its peak value ``1 / (sigma sqrt(2 pi))``,
i.e. each factor is 1 for a perfect prediction and decays like a Gaussian; so P lies in [0, 1]
and PLASTIC's loss ``1 - P`` lies in [0, 1] as its bounded-loss update needs. This rescaling only
multiplies every model's density by the same constant (for equal K and sigmas), so it keeps the
models' ranking while making the loss bounded.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from plastic_torch.contract import MODEL_QUERIES
from plastic_torch.matmul_search import augmented_stores, nearest_rows

DISTANCE_SIGMA = 4.0  # metres, the paper's noise model for distance differences
ANGLE_SIGMA = 40.0  # degrees, the paper's noise model for orientation differences
PREDICTIONS = ("next_state", "displacement")
CDIST_MODES = (
    "donot_use_mm_for_euclid_dist",
    "use_mm_for_euclid_dist_if_necessary",
    "use_mm_for_euclid_dist",
)
#: columns per group in :func:`row_min`
MIN_GROUP = 128


@dataclass
class TeammateModelConfig:
    """Settings of a nearest-neighbour teammate model."""

    capacity: int | None = None
    """Most transitions kept; fit() keeps a uniform random subset beyond it (None: keep all)."""
    chunk_size: int = 8192
    """Stored rows compared per cdist call or product (memory ~ 4 B x queries x chunk_size
    bytes; the matmul search rounds it down to whole groups of 128 rows)."""
    distance_sigma: float = DISTANCE_SIGMA
    """Noise scale of distance/position components (metres)."""
    angle_sigma: float = ANGLE_SIGMA
    """Noise scale of orientation components (degrees)."""
    seed: int = 0
    """Seed of the capacity subsampling."""
    prediction: str = "next_state"
    """``next_state``: the neighbour's stored next state (the paper); ``displacement``: the
    neighbour's move applied to the current teammates."""
    neighbors: int = 1
    """k nearest stored states averaged into the prediction (the paper: 1)."""
    query: str = "state"
    """What the model matches on (:meth:`plastic_torch.contract.TaskSpec.model_inputs`):
    ``state``, the features and the teammates (the paper's state, with the teammates added);
    ``ball_relative``, the teammates' positions from the ball and the ball's position (a
    variant; with either prediction, measured in docs/results.md)."""
    compute_mode: str = "donot_use_mm_for_euclid_dist"
    """torch.cdist mode; the default is exact per pair, so any chunk size gives the same result.
    ``use_mm_for_euclid_dist`` ranks the stored rows by one matmul per block instead (fast; the
    distance returned is then computed exactly for the chosen row)."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field with an impossible value."""
        if self.capacity is not None and self.capacity < 1:
            raise ValueError(
                f"TeammateModelConfig.capacity must be >= 1 or None, got {self.capacity}"
            )
        if self.prediction not in PREDICTIONS:
            raise ValueError(
                f"TeammateModelConfig.prediction must be one of {PREDICTIONS}, "
                f"got {self.prediction!r}"
            )
        if self.query not in MODEL_QUERIES:
            raise ValueError(
                f"TeammateModelConfig.query must be one of {MODEL_QUERIES}, got {self.query!r}"
            )
        if isinstance(self.neighbors, bool) or not isinstance(self.neighbors, int):
            raise ValueError(
                f"TeammateModelConfig.neighbors must be an int, got {self.neighbors!r}"
            )
        if self.neighbors < 1:
            raise ValueError(f"TeammateModelConfig.neighbors must be >= 1, got {self.neighbors}")
        if self.chunk_size < 1:
            raise ValueError(f"TeammateModelConfig.chunk_size must be >= 1, got {self.chunk_size}")
        for name in ("distance_sigma", "angle_sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"TeammateModelConfig.{name} must be > 0, got {getattr(self, name)}"
                )
        if self.compute_mode not in CDIST_MODES:
            raise ValueError(
                f"TeammateModelConfig.compute_mode must be one of {CDIST_MODES}, "
                f"got {self.compute_mode!r}"
            )

    def to_dict(self) -> dict:
        """A JSON-serialisable dict."""
        return asdict(self)


def row_min(scores: Tensor) -> tuple[Tensor, Tensor]:
    """``scores.min(dim=1)`` of a ``[B, C]`` float tensor: each row's least value and the index
    of its first occurrence, the same bit for bit, about 5x faster on CPU at the teammate
    models' block sizes.

    On this build a reduction that returns indices runs element by element (1.4 ms for 64 x
    8,192 scores) while ``amin`` is vectorised (0.08 ms). So each row's groups of
    :data:`MIN_GROUP` columns are reduced by ``amin``, the index reduction runs over the group
    minima only, then over the winning group's columns; columns past the last whole group
    follow, and win only when strictly less (the first occurrence is kept, as ``min`` keeps it).
    """
    rows, cols = scores.shape
    head = cols - cols % MIN_GROUP
    if head == 0:
        return scores.min(dim=1)
    groups = scores[:, :head].reshape(rows, head // MIN_GROUP, MIN_GROUP)
    low, group = groups.amin(dim=2).min(dim=1)  # [B] each
    within = groups[torch.arange(rows, device=scores.device), group].argmin(dim=1)  # [B]
    index = group * MIN_GROUP + within
    if head < cols:
        tail_low, tail_index = scores[:, head:].min(dim=1)
        later = tail_low < low
        low = torch.where(later, tail_low, low)
        index = torch.where(later, tail_index + head, index)
    return low, index


def wrap_degrees(angle: Tensor) -> Tensor:
    """Angles in degrees wrapped to [-180, 180)."""
    wrapped = torch.remainder(angle + 180.0, 360.0) - 180.0
    return torch.where(wrapped >= 180.0, wrapped - 360.0, wrapped)  # guards rounding to 360


def wrap_angles(x: Tensor, is_angle: Tensor) -> Tensor:
    """x [..., K] with the orientation components (is_angle [K]) wrapped to [-180, 180)."""
    return torch.where(is_angle, wrap_degrees(x), x)


def check_finite(*named: tuple[str, Tensor]) -> None:
    """ValueError naming the first ``(name, [B, ...] tensor)`` with NaN or inf values, and up to
    8 of its rows."""
    for name, t in named:
        if not bool(torch.isfinite(t).all()):
            bad = (~torch.isfinite(t)).reshape(t.shape[0], -1).any(dim=1).nonzero()[:8, 0]
            raise ValueError(f"{name} hold NaN or inf values (rows {bad.tolist()})")


def same_store(a: tuple | None, b: tuple) -> bool:
    """Do two :meth:`NearestNeighborModel.store_key` keys (or tuples of their pairs) name the
    same live buffers at the same versions?"""
    return (
        a is not None
        and len(a) == len(b)
        and all(
            x() is not None and x() is y() and u == v for (x, u), (y, v) in zip(a, b, strict=True)
        )
    )


def component_difference(a: Tensor, b: Tensor, is_angle: Tensor) -> Tensor:
    """a - b [..., K], with the orientation components (is_angle [K]) wrapped to [-180, 180)."""
    return wrap_angles(a - b, is_angle)


def gaussian_log_score(err: Tensor, sigma: Tensor) -> Tensor:
    """sum_k -0.5 (err_k / sigma_k)^2 over the last dim: log of the peak-normalised density."""
    return -0.5 * (err / sigma).square().sum(dim=-1)


class NearestNeighborModel(nn.Module):
    """Nearest-neighbour model of one teammate type; the store lives in buffers.

    Buffers (all in the state_dict): ``states`` [M, D], ``before`` [M, K], ``after`` [M, K],
    ``is_angle`` [K] bool and ``sigma`` [K] (per-component noise scale). Save with
    ``torch.save(model.state_dict(), path)``; load with
    ``NearestNeighborModel.from_state_dict(torch.load(path, weights_only=True))``.

    Args:
        state_dim: D, width of the matching features.
        is_angle: [K] bool (or a list), True where a teammate component is an orientation in
            degrees, False where it is a distance or position in metres.
        config: settings (defaults when None).
    """

    def __init__(
        self,
        state_dim: int,
        is_angle: Tensor | list[bool],
        config: TeammateModelConfig | None = None,
    ) -> None:
        super().__init__()
        self.config = TeammateModelConfig() if config is None else config
        self.config.validate()
        is_angle = torch.as_tensor(is_angle, dtype=torch.bool)
        if state_dim < 1 or is_angle.dim() != 1 or is_angle.numel() < 1:
            raise ValueError(
                f"state_dim must be >= 1 and is_angle a non-empty [K] mask, got state_dim="
                f"{state_dim}, is_angle shape {tuple(is_angle.shape)}"
            )
        k = is_angle.numel()
        sigma = torch.where(
            is_angle,
            torch.tensor(self.config.angle_sigma),
            torch.tensor(self.config.distance_sigma),
        )
        self.register_buffer("is_angle", is_angle)  # [K]
        self.register_buffer("sigma", sigma.float())  # [K]
        self.register_buffer("states", torch.zeros(0, state_dim))  # [M, D]
        self.register_buffer("before", torch.zeros(0, k))  # [M, K]
        self.register_buffer("after", torch.zeros(0, k))  # [M, K]
        self._augmented: Tensor | None = None  # [1, Mp, D + 1] the store for the matmul search
        self._augmented_key: tuple | None = None  # the store it was built from

    @property
    def state_dim(self) -> int:
        """D, width of the matching features."""
        return self.states.shape[1]

    @property
    def teammate_dim(self) -> int:
        """K, teammate components per transition."""
        return self.is_angle.numel()

    def __len__(self) -> int:
        return self.states.shape[0]

    @classmethod
    def empty(
        cls,
        num_stored: int,
        state_dim: int,
        teammate_dim: int,
        config: TeammateModelConfig | None = None,
    ) -> NearestNeighborModel:
        """A model with zero-filled buffers of the given sizes, ready for ``load_state_dict``."""
        model = cls(state_dim, torch.zeros(teammate_dim, dtype=torch.bool), config)
        model.states = torch.zeros(num_stored, state_dim)
        model.before = torch.zeros(num_stored, teammate_dim)
        model.after = torch.zeros(num_stored, teammate_dim)
        return model

    @classmethod
    def from_state_dict(
        cls, state_dict: dict[str, Tensor], config: TeammateModelConfig | None = None
    ) -> NearestNeighborModel:
        """Rebuilds a model from a saved state_dict, reading the sizes from its tensors."""
        missing = sorted({"states", "before", "after", "is_angle", "sigma"} - set(state_dict))
        if missing:
            raise ValueError(f"not a NearestNeighborModel state_dict: missing {missing}")
        m, d = state_dict["states"].shape
        model = cls.empty(m, d, state_dict["is_angle"].numel(), config)
        model.load_state_dict(state_dict)
        return model

    def fit(self, states: Tensor, before: Tensor, after: Tensor) -> NearestNeighborModel:
        """Replaces the store with these transitions (a seeded uniform subset past capacity).

        Args:
            states: matching features [M, D].
            before: teammates' states at the decision [M, K].
            after: teammates' states at the next decision [M, K].

        Returns:
            self.
        """
        m = states.shape[0]
        if states.dim() != 2 or states.shape[1] != self.state_dim:
            raise ValueError(f"states must be [M, {self.state_dim}], got {tuple(states.shape)}")
        for name, t in (("before", before), ("after", after)):
            if t.shape != (m, self.teammate_dim):
                raise ValueError(
                    f"{name} must be [{m}, {self.teammate_dim}] to match states, "
                    f"got {tuple(t.shape)}"
                )
        # a stored NaN would be every query's nearest neighbour in the matmul search
        check_finite(("states", states), ("before", before), ("after", after))
        cap = self.config.capacity
        if cap is not None and m > cap:
            generator = torch.Generator().manual_seed(self.config.seed)
            keep = torch.randperm(m, generator=generator)[:cap].sort().values.to(states.device)
            states, before, after = states[keep], before[keep], after[keep]
        device = self.sigma.device
        self.states = states.to(device, torch.float32).contiguous()
        self.before = before.to(device, torch.float32).contiguous()
        self.after = after.to(device, torch.float32).contiguous()
        return self

    def check_query(self, s: Tensor, *teammates: Tensor) -> None:
        """ValueError naming a query or teammate state of the wrong shape, or not finite."""
        if len(self) == 0:
            raise ValueError("the teammate model stores no transitions; call fit() first")
        if s.dim() != 2 or s.shape[1] != self.state_dim:
            raise ValueError(f"query states must be [B, {self.state_dim}], got {tuple(s.shape)}")
        for t in teammates:
            if t.shape != (s.shape[0], self.teammate_dim):
                raise ValueError(
                    f"teammate states must be [{s.shape[0]}, {self.teammate_dim}], "
                    f"got {tuple(t.shape)}"
                )
        check_finite(("query states", s), *(("teammate states", t) for t in teammates))

    @torch.no_grad()
    def nearest(self, s: Tensor) -> tuple[Tensor, Tensor]:
        """Nearest stored state of each query.

        Args:
            s: query states [B, D].

        Returns:
            index [B] (int64 rows of the store; the lowest index among exact ties) and
            Euclidean distance [B].
        """
        self.check_query(s)
        s = s.to(self.states.device, self.states.dtype)
        if self.config.compute_mode == "use_mm_for_euclid_dist":
            return self._nearest_by_matmul(s)
        mode = self.config.compute_mode
        best_dist, best_idx = self._blockwise_min(
            s.shape[0],
            self.config.chunk_size,
            lambda start, block: torch.cdist(s, block, compute_mode=mode),
        )
        return best_idx, best_dist

    def _blockwise_min(
        self, queries: int, step: int, score: Callable[[int, Tensor], Tensor]
    ) -> tuple[Tensor, Tensor]:
        """The lowest ``score(start, stored[start : start + step])`` [B, C] of each query over
        the store, block by block, and its row; earlier blocks win ties, like one argmin."""
        device = self.states.device
        best = torch.full((queries,), float("inf"), device=device)  # [B]
        best_idx = torch.zeros(queries, dtype=torch.int64, device=device)  # [B]
        for start in range(0, len(self), step):
            low, idx = row_min(score(start, self.states[start : start + step]))
            better = low < best  # strict
            best = torch.where(better, low, best)
            best_idx = torch.where(better, idx + start, best_idx)
        return best, best_idx

    def _nearest_by_matmul(self, s: Tensor) -> tuple[Tensor, Tensor]:
        """``nearest`` by blocked products with the store augmented by its norms
        (:mod:`plastic_torch.matmul_search`; ``chunk_size`` bounds the rows per product), then
        the exact distance to the chosen row."""
        best_idx = nearest_rows(self.augmented_store(), s, self.config.chunk_size)[0]
        return best_idx, (s - self.states[best_idx]).norm(dim=1)

    def store_key(self) -> tuple:
        """Weak references to the model's buffers, with their versions: another key after a
        refit, a load (in place) or a move to another device. Compare keys with
        :func:`same_store`. Writes that bypass the version counter (through ``.data`` or a
        NumPy view) are not seen: refit or load instead."""
        buffers = (self.states, self.before, self.after, self.sigma, self.is_angle)
        return tuple((weakref.ref(t), t._version) for t in buffers)

    def augmented_store(self) -> Tensor:
        """``[1, Mp, D + 1]`` the store for the matmul search, rebuilt whenever it changes."""
        key = self.store_key()
        if not same_store(self._augmented_key, key):
            self._augmented = augmented_stores([self.states])
            self._augmented_key = key
        return self._augmented

    @torch.no_grad()
    def nearest_k(self, s: Tensor, k: int) -> tuple[Tensor, Tensor]:
        """The k nearest stored states of each query, nearest first.

        Args:
            s: query states [B, D]; k: neighbours (at most the store's size).

        Returns:
            index [B, k] (int64 rows of the store) and Euclidean distance [B, k]. For k = 1 this
            is :meth:`nearest` (ties to the lowest index); for k > 1 ties at the k-th place
            are broken by ``torch.topk``.
        """
        if k == 1:
            index, dist = self.nearest(s)
            return index[:, None], dist[:, None]
        self.check_query(s)
        if not 1 <= k <= len(self):
            raise ValueError(f"neighbors = {k}: the model stores {len(self)} transitions")
        s = s.to(self.states.device, self.states.dtype)
        best_dist = s.new_full((s.shape[0], 0), float("inf"))  # [B, <=k]
        best_idx = torch.zeros(s.shape[0], 0, dtype=torch.int64, device=s.device)
        step = self.config.chunk_size
        for start in range(0, len(self), step):
            d = torch.cdist(
                s, self.states[start : start + step], compute_mode=self.config.compute_mode
            )  # [B, C]
            dist, idx = d.topk(min(k, d.shape[1]), dim=1, largest=False)
            dist = torch.cat((best_dist, dist), dim=1)
            idx = torch.cat((best_idx, idx + start), dim=1)
            best_dist, pick = dist.topk(min(k, dist.shape[1]), dim=1, largest=False)
            best_idx = idx.gather(1, pick)
        return best_idx, best_dist

    def displacement(self, index: Tensor) -> Tensor:
        """Stored teammate displacements X'[index] - X[index] [B, K] (angles wrapped)."""
        return component_difference(self.after[index], self.before[index], self.is_angle)

    def _mean(self, rows: Tensor) -> Tensor:
        """[B, k, K] -> [B, K]: the mean over k, circular for the angle components."""
        if rows.shape[1] == 1:
            return rows[:, 0]
        rad = torch.deg2rad(rows)
        circular = torch.rad2deg(torch.atan2(rad.sin().mean(1), rad.cos().mean(1)))
        return torch.where(self.is_angle, wrap_degrees(circular), rows.mean(1))

    @torch.no_grad()
    def predict(self, s: Tensor, x: Tensor) -> Tensor:
        """Predicted teammates' next state [B, K] (angles wrapped): the k nearest neighbours'
        stored next states X'[nn] (``prediction = "next_state"``) or x + (X'[nn] - X[nn])
        (``"displacement"``), averaged over the k.

        Args:
            s: query states [B, D].
            x: the teammates' current states [B, K].
        """
        self.check_query(s, x)
        index, _ = self.nearest_k(s, self.config.neighbors)  # [B, k]
        if self.config.prediction == "next_state":
            return wrap_angles(self._mean(self.after[index]), self.is_angle)
        x = x.to(self.states.device, torch.float32)
        moved = x + self._mean(self.displacement(index))  # [B, K]
        return wrap_angles(moved, self.is_angle)

    @torch.no_grad()
    def log_likelihood(self, s: Tensor, x: Tensor, x_next: Tensor) -> Tensor:
        """log P [B] of the observed teammates' next state (see :meth:`likelihood`)."""
        self.check_query(s, x, x_next)
        x_hat = self.predict(s, x)  # [B, K]
        err = component_difference(x_next.to(x_hat.device, torch.float32), x_hat, self.is_angle)
        return gaussian_log_score(err, self.sigma)

    @torch.no_grad()
    def likelihood(self, s: Tensor, x: Tensor, x_next: Tensor) -> Tensor:
        """P [B] in [0, 1]: prod_k exp(-0.5 (err_k / sigma_k)^2), err = x_next - predict(s, x).

        Args:
            s: query states [B, D].
            x: the teammates' states at the decision [B, K].
            x_next: the teammates' observed states at the next decision [B, K].
        """
        return self.log_likelihood(s, x, x_next).exp()
