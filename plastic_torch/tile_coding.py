"""CMAC tile coding (Albus 1975), batched, as a torch module.

Continuous features (normalised to ``[low, high]``, by default ``[-1, 1]`` like HFO's features)
become binary features: for every *group* of features tiled together, ``num_tilings`` grids of
``tiles_per_dim`` tiles per dimension, each grid shifted by a fraction of a tile, cover the input
box; an input lies in exactly one tile of each grid. The tiles are named by integer coordinates
``(group, tiling, c_1, ..., c_d)`` and hashed into a weight table of ``table_size`` rows, so the
memory does not grow with the number of tiles (Sutton & Barto 2018, §9.5.4).

Offsets: tiling ``t`` of a ``d``-dimensional group is shifted by ``((t * (2i + 1)) mod T) / T``
of a tile along dimension ``i`` (T = ``num_tilings``); these are the asymmetric "odd
displacement" offsets of Miller & Glanz (1996), which avoid the diagonal artefacts of equal
shifts. When T is a power of two, the shifts along every dimension are a permutation of
``{0, 1/T, ..., (T-1)/T}``, so moving an input by ``k/T`` of a tile along one dimension changes
the tile of exactly ``k`` tilings.

Hash: a deterministic 32-bit integer hash computed in int64 arithmetic (no overflow, same result
on CPU and CUDA). Starting from ``h = fmix32(hash_seed ^ 0x9E3779B9)``, every coordinate ``c`` is
folded in by ``h = fmix32(h ^ (c mod 2**32))``, where ``fmix32`` is MurmurHash3's finaliser (a
bijection on 32-bit words); the table row is ``h mod table_size``. Distinct tiles may share a row
(a collision); :func:`measure_collisions` counts them at any table size.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn

from plastic_torch.configs import strict_from_dict

MASK32 = 0xFFFFFFFF  # 32-bit word mask
_MURMUR_C1 = 0x85EBCA6B  # MurmurHash3 fmix32 multipliers
_MURMUR_C2 = 0xC2B2AE35
_GOLDEN32 = 0x9E3779B9  # 2**32 / golden ratio, mixes the seed
OUT_OF_RANGE_MODES = ("clip", "error")


@dataclass
class TileCodingConfig:
    """How continuous features are tiled. Every field can come from TOML (lists become tuples)."""

    tiles_per_dim: int = 8
    """Tiles across [low, high] along each dimension of one tiling (tile width (high-low)/tiles)."""
    num_tilings: int = 16
    """Offset tilings per group; every input activates exactly one tile in each."""
    groups: tuple[tuple[int, ...], ...] | None = None
    """Feature indices tiled together, one tuple per group; None tiles every feature on its own."""
    table_size: int = 2**18
    """Rows of the hashed weight table (tiles are hashed into [0, table_size))."""
    low: float = -1.0
    """Lower end of the input range (the same for every feature)."""
    high: float = 1.0
    """Upper end of the input range (the same for every feature)."""
    out_of_range: str = "clip"
    """Inputs outside [low, high]: "clip" clamps them to the range, "error" raises ValueError."""
    hash_seed: int = 0
    """Seed of the integer hash; another seed gives another, equally good, table layout."""

    def __post_init__(self) -> None:
        if self.groups is not None:
            self.groups = tuple(tuple(int(i) for i in g) for g in self.groups)
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field with an impossible value."""
        for name in ("tiles_per_dim", "num_tilings", "table_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"TileCodingConfig.{name} must be an integer >= 1, got {value!r}")
        if self.table_size > 2**31:
            raise ValueError(
                f"TileCodingConfig.table_size must be <= 2**31 (rows are stored as int32), "
                f"got {self.table_size}"
            )
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(
                f"TileCodingConfig.low and .high must be finite with low < high, "
                f"got low={self.low!r}, high={self.high!r}"
            )
        if self.out_of_range not in OUT_OF_RANGE_MODES:
            raise ValueError(
                f"TileCodingConfig.out_of_range must be one of {OUT_OF_RANGE_MODES}, "
                f"got {self.out_of_range!r}"
            )
        bad = [g for g in self.groups or () if not g or len(set(g)) != len(g) or min(g) < 0]
        if self.groups == () or bad:
            raise ValueError(
                f"TileCodingConfig.groups must be None or non-empty tuples of distinct feature "
                f"indices >= 0, got {self.groups!r}"
            )

    def resolved_groups(self, num_features: int) -> tuple[tuple[int, ...], ...]:
        """The groups for ``num_features`` inputs (one group per feature when ``groups`` is None).

        Raises:
            ValueError: a group names a feature index >= num_features.
        """
        if num_features < 1:
            raise ValueError(f"num_features must be >= 1, got {num_features}")
        if self.groups is None:
            return tuple((i,) for i in range(num_features))
        for g in self.groups:
            if max(g) >= num_features:
                raise ValueError(
                    f"TileCodingConfig.groups: group {g!r} names feature {max(g)}, but there are "
                    f"only {num_features} features (indices 0..{num_features - 1})"
                )
        return self.groups

    @property
    def tile_width(self) -> float:
        """Width of one tile in input units."""
        return (self.high - self.low) / self.tiles_per_dim

    def to_dict(self) -> dict:
        """A JSON-serialisable dict (groups as lists) that :meth:`from_dict` reads back."""
        out = asdict(self)
        if self.groups is not None:
            out["groups"] = [list(g) for g in self.groups]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> TileCodingConfig:
        """Builds a config from a dict, rejecting unknown keys by name."""
        return strict_from_dict(cls, data, "q.tile_coding")


def mul32(a: Tensor, b: int) -> Tensor:
    """``(a * b) mod 2**32`` for int64 ``a`` in [0, 2**32) and a 32-bit constant ``b``.

    Splits ``b`` into 16-bit halves so that no intermediate exceeds 2**49 (no int64 overflow).
    """
    lo, hi = b & 0xFFFF, b >> 16
    return (a * lo + (((a * hi) & 0xFFFF) << 16)) & MASK32


def fmix32(h: Tensor) -> Tensor:
    """MurmurHash3's 32-bit finaliser on int64 tensors holding values in [0, 2**32)."""
    h = h ^ (h >> 16)
    h = mul32(h, _MURMUR_C1)
    h = h ^ (h >> 13)
    h = mul32(h, _MURMUR_C2)
    return h ^ (h >> 16)


def hash_combine(h: Tensor, c: Tensor) -> Tensor:
    """Folds integer coordinate ``c`` into running 32-bit hash ``h`` (broadcasting)."""
    return fmix32(h ^ (c & MASK32))


def tiling_offsets(num_tilings: int, dim: int) -> Tensor:
    """Offsets, in tiles, of every tiling along every dimension: ``((t (2i+1)) mod T) / T``.

    Returns:
        float64 tensor [num_tilings, dim] with values in [0, 1).
    """
    t = torch.arange(num_tilings, dtype=torch.int64)[:, None]  # [T, 1]
    odd = 2 * torch.arange(dim, dtype=torch.int64)[None, :] + 1  # [1, d]
    return ((t * odd) % num_tilings).to(torch.float64) / num_tilings  # [T, d]


def expected_collisions_uniform(num_tiles: int, table_size: int) -> float:
    """Expected collisions when ``num_tiles`` keys go to ``table_size`` slots uniformly at random.

    A collision is a key whose slot is already taken: ``n - m (1 - (1 - 1/m)^n)``.
    """
    if table_size == 1:
        return float(max(num_tiles - 1, 0))
    used = -table_size * math.expm1(num_tiles * math.log1p(-1.0 / table_size))
    return num_tiles - used


@dataclass(frozen=True)
class CollisionReport:
    """How many distinct tiles share table rows at one table size."""

    table_size: int
    """Rows of the table the tiles were hashed into."""
    num_tiles: int
    """Distinct tile coordinates considered."""
    num_rows_used: int
    """Distinct table rows those tiles landed in."""
    expected_collisions: float
    """Collisions an ideal uniformly random hash would give on average."""

    @property
    def collisions(self) -> int:
        """Tiles that landed in a row already used by another tile."""
        return self.num_tiles - self.num_rows_used

    @property
    def collision_fraction(self) -> float:
        """collisions / num_tiles (0 when there are no tiles)."""
        return self.collisions / self.num_tiles if self.num_tiles else 0.0


class TileCoder(nn.Module):
    """Maps features [B, F] to the table rows of their active tiles [B, G * T].

    Output column ``g * T + t`` is the tile of tiling ``t`` of group ``g`` (groups in config
    order). Every input activates exactly one tile per tiling per group, so ``n_active = G * T``
    is fixed. Holds no learnable state; the offsets are buffers so ``.to(device)`` moves them.

    Speed: a tiling of a ``d``-dimensional group has only ``(tiles_per_dim + 1)^d`` tiles, so for
    small groups the hashed row of every tile is computed once, at construction, into a lookup
    table (the same rows the hash gives, memoised); ``forward`` then costs one gather per tile
    instead of one 32-bit hash per coordinate (about 5x faster for singleton groups on CPU).
    Groups whose lookup would pass ``max_lookup_entries`` are hashed on the fly.

    Args:
        config: the tiling.
        num_features: F, the width of the inputs.
        max_lookup_entries: largest lookup table (entries per bucket of equal-size groups) to
            precompute (capped at 2**21, so float32 indexing stays exact); 0 always hashes.
    """

    def __init__(
        self, config: TileCodingConfig, num_features: int, max_lookup_entries: int = 2**21
    ) -> None:
        super().__init__()
        config.validate()
        self.config = config
        self.num_features = num_features
        self.groups = config.resolved_groups(num_features)
        self.num_active = len(self.groups) * config.num_tilings
        # Groups are processed in buckets of equal size so that all singleton groups (the common
        # case) are tiled in one vectorised pass.
        sizes = sorted({len(g) for g in self.groups})
        self._bucket_sizes = sizes
        order: list[int] = []
        for b, d in enumerate(sizes):
            members = [i for i, g in enumerate(self.groups) if len(g) == d]
            order.extend(members)
            self.register_buffer(
                f"_features_{b}", torch.tensor([self.groups[i] for i in members]), persistent=False
            )  # [G_b, d]
            self.register_buffer(f"_group_ids_{b}", torch.tensor(members), persistent=False)
            self.register_buffer(
                f"_offsets_{b}", tiling_offsets(config.num_tilings, d), persistent=False
            )  # [T, d]
        # Output columns come out bucket by bucket; this puts them back in group order.
        inverse = torch.empty(len(order), dtype=torch.int64)
        inverse[torch.tensor(order)] = torch.arange(len(order))
        columns = inverse[:, None] * config.num_tilings + torch.arange(config.num_tilings)
        self.register_buffer("_column_order", columns.reshape(-1), persistent=False)
        self._reorder = order != sorted(order)
        self._lookup = [self._build_lookup(b, max_lookup_entries) for b in range(len(sizes))]

    def _build_lookup(self, b: int, max_entries: int) -> bool:
        """Precomputes the rows of every tile of bucket ``b``; False when it would be too big."""
        T, V = self.config.num_tilings, self.config.tiles_per_dim + 1
        num_groups, d = getattr(self, f"_features_{b}").shape
        if num_groups * T * V**d > min(max_entries, 2**21):
            return False
        rows = self._bucket_hash32(self._all_coordinates(b), b) % self.config.table_size
        # rows [V^d, G_b, T] -> entry (j * T + t) * V^d + k, k the cell's mixed-radix number
        self.register_buffer(f"_lut_{b}", rows.permute(1, 2, 0).reshape(-1), persistent=False)
        self.register_buffer(f"_radix_{b}", V ** torch.arange(d), persistent=False)  # [d]
        base = torch.arange(num_groups * T).reshape(num_groups, T) * V**d  # [G_b, T]
        self.register_buffer(f"_lut_base_{b}", base, persistent=False)
        return True

    def _all_coordinates(self, b: int) -> Tensor:
        """Every tile of bucket ``b`` once: coordinates [V^d, G_b, T, d], V = tiles_per_dim + 1.

        Cell k has coordinates ``(k // V^i) mod V`` (mixed radix, dimension i of weight V^i).
        """
        T, V = self.config.num_tilings, self.config.tiles_per_dim + 1
        num_groups, d = getattr(self, f"_features_{b}").shape
        radix = V ** torch.arange(d)  # [d]
        grid = torch.arange(V**d)[:, None] // radix % V  # [V^d, d]
        return grid[:, None, None, :].expand(-1, num_groups, T, -1)

    def _scaled(self, x: Tensor) -> Tensor:
        """Validates x [B, F] and maps it to tile units [0, tiles_per_dim] (float32 or wider)."""
        cfg = self.config
        if x.dim() != 2 or x.shape[1] != self.num_features:
            raise ValueError(
                f"TileCoder expects inputs of shape [B, {self.num_features}], got {tuple(x.shape)}"
            )
        if not torch.isfinite(x).all():
            raise ValueError("TileCoder inputs contain NaN or infinite values")
        x = x.to(torch.promote_types(x.dtype, torch.float32))
        if cfg.out_of_range == "error":
            bad = (x < cfg.low) | (x > cfg.high)
            if bad.any():
                row, col = (int(v) for v in bad.nonzero()[0])
                raise ValueError(
                    f"TileCoder input feature {col} of row {row} is {float(x[row, col])}, outside "
                    f"[{cfg.low}, {cfg.high}] (set TileCodingConfig.out_of_range='clip' to clamp)"
                )
        x = x.clamp(cfg.low, cfg.high)
        return (x - cfg.low) * (cfg.tiles_per_dim / (cfg.high - cfg.low))  # [B, F]

    def _bucket_cells(self, u: Tensor, b: int) -> Tensor:
        """Tile coordinates [B, G_b, T, d] of bucket ``b``'s groups, as whole floats."""
        feats = getattr(self, f"_features_{b}")  # [G_b, d]
        offsets = getattr(self, f"_offsets_{b}").to(u.dtype)  # [T, d]
        return torch.floor(u[:, feats][:, :, None, :] + offsets)

    def _lookup_entries(self, cells: Tensor, b: int) -> Tensor:
        """Lookup-table entries [B, G_b, T] of tile coordinates [B, G_b, T, d] (floats).

        Computed in floating point, exact because every entry is below 2**21 < 2**24.
        """
        if cells.shape[-1] == 1:
            flat = cells.squeeze(-1)
        else:
            flat = (cells * getattr(self, f"_radix_{b}").to(cells.dtype)).sum(dim=-1)
        return (flat + getattr(self, f"_lut_base_{b}").to(cells.dtype)).to(torch.int64)

    def _bucket_hash32(self, coords: Tensor, b: int) -> Tensor:
        """32-bit hashes [B, G_b, T] of the coordinates [B, G_b, T, d] of bucket ``b``."""
        cfg = self.config
        gids = getattr(self, f"_group_ids_{b}")  # [G_b]
        seed = torch.full((), cfg.hash_seed, dtype=torch.int64, device=coords.device)
        h = fmix32((seed & MASK32) ^ _GOLDEN32)
        h = hash_combine(h, gids[:, None].to(coords.device))  # [G_b, 1]
        h = hash_combine(h, torch.arange(cfg.num_tilings, device=coords.device))  # [G_b, T]
        h = h.expand(coords.shape[:-1])  # [B, G_b, T]
        for i in range(coords.shape[-1]):
            h = hash_combine(h, coords[..., i])
        return h

    def tile_coordinates(self, x: Tensor) -> list[Tensor]:
        """The unhashed tiles: one int64 tensor [B, T, d_g] per group, in group order.

        Tile ``c`` of tiling ``t`` along a dimension covers tile units ``[c - o_t, c + 1 - o_t)``,
        ``o_t`` the tiling's offset (:func:`tiling_offsets`).
        """
        u = self._scaled(x)
        out: list[Tensor | None] = [None] * len(self.groups)
        for b in range(len(self._bucket_sizes)):
            coords = self._bucket_cells(u, b).to(torch.int64)
            for j, g in enumerate(getattr(self, f"_group_ids_{b}").tolist()):
                out[g] = coords[:, j]
        return out  # type: ignore[return-value]

    def _rows(self, x: Tensor, full_hash: bool) -> Tensor:
        """Table rows [B, G * T] of x's active tiles, or their full 32-bit hashes."""
        u = self._scaled(x)
        parts = []
        for b in range(len(self._bucket_sizes)):
            cells = self._bucket_cells(u, b)  # [B, G_b, T, d]
            if self._lookup[b] and not full_hash:
                rows = getattr(self, f"_lut_{b}")[self._lookup_entries(cells, b)]  # [B, G_b, T]
            else:
                rows = self._bucket_hash32(cells.to(torch.int64), b)
                rows = rows if full_hash else rows % self.config.table_size
            parts.append(rows.flatten(1))  # [B, G_b * T]
        out = torch.cat(parts, dim=1)
        return out[:, self._column_order] if self._reorder else out

    def hash32(self, x: Tensor) -> Tensor:
        """Full 32-bit hashes [B, G * T] of the active tiles (before ``mod table_size``)."""
        return self._rows(x, full_hash=True)

    def forward(self, x: Tensor) -> Tensor:
        """Active tiles of x [B, F]: int64 table rows [B, G * T] in [0, table_size)."""
        return self._rows(x, full_hash=False)


def tile_overlap(a: Tensor, b: Tensor) -> Tensor:
    """Fraction of the active tiles of each row of ``a`` [B, n] that are also active in ``b``.

    Returns:
        float tensor [B] in [0, 1].
    """
    return (a[:, :, None] == b[:, None, :]).any(dim=-1).to(torch.float32).mean(dim=-1)


def measure_collisions(
    coder: TileCoder,
    x: Tensor | None = None,
    table_size: int | None = None,
    max_tiles: int = 20_000_000,
) -> CollisionReport:
    """Counts distinct tiles that share a table row after hashing.

    Args:
        coder: the tile coder whose hash is measured.
        x: inputs [N, F]; when given, only the distinct tiles these inputs activate are counted.
            When None, every coordinate each tiling can produce is counted
            (``G T (tiles_per_dim + 1)^d`` tiles; this slightly over-counts the edge tiles that
            only an input exactly at ``high`` reaches).
        table_size: table rows to measure at; defaults to the coder's own.
        max_tiles: refuse to enumerate more tiles than this (pass ``x`` instead).

    Returns:
        The report, with the mean an ideal random hash would give for comparison.
    """
    cfg = coder.config
    m = cfg.table_size if table_size is None else int(table_size)
    if m < 1:
        raise ValueError(f"table_size must be >= 1, got {m}")
    T, V = cfg.num_tilings, cfg.tiles_per_dim + 1
    total = sum(T * V ** len(g) for g in coder.groups)
    if x is None and total > max_tiles:
        raise ValueError(
            f"enumerating all {total} tiles exceeds max_tiles={max_tiles}; pass inputs x "
            f"to count only the tiles they activate"
        )
    hashes = []
    for b in range(len(coder._bucket_sizes)):
        if x is None:
            hashes.append(coder._bucket_hash32(coder._all_coordinates(b), b).reshape(-1))
            continue
        coords = coder._bucket_cells(coder._scaled(x), b).long()  # [N, G_b, T, d]
        num_groups, d = coords.shape[1], coords.shape[3]
        # A collision-free id per tile: (j * T + t) * V^d + mixed-radix cell number.
        radix = V ** torch.arange(d, device=coords.device)  # [d]
        base = torch.arange(num_groups * T, device=coords.device).reshape(num_groups, T) * V**d
        ids = (coords * radix).sum(dim=-1) + base  # [N, G_b, T]
        unique, inverse = torch.unique(ids.reshape(-1), return_inverse=True)
        h = coder._bucket_hash32(coords, b).reshape(-1)
        # One hash per distinct tile (every occurrence of a tile has the same hash).
        hashes.append(torch.zeros_like(unique).scatter_(0, inverse, h))
    h = torch.cat(hashes)
    rows = torch.unique(h % m).numel()
    return CollisionReport(m, h.numel(), rows, expected_collisions_uniform(h.numel(), m))
