"""The nearest stored row of each query by blocked matrix products, over one store or several.

``|s - y|^2 = |s|^2 - 2 s.y + |y|^2``, and ``|s|^2`` does not change which row is nearest, so a
query's nearest row has the least ``[s, 1] . [-2 y, |y|^2]``: one product with a store
*augmented* by its norms, ``[M, D + 1]``, scores a block of rows with no other pass over the
scores. The search keeps only each group of :data:`GROUP` rows' least score (``amin``, which is
vectorised on CPU where an index-returning reduction is not), picks each query's best group per
store, and scores that group's rows again to find the row. Several stores of equal width are
searched in the same products: each is padded with rows no query can pick (score ``+inf``) to
the longest store's length in whole groups, so a group never straddles two stores.

Float rounding of the products can swap two rows whose squared distances differ by about 1e-6
of ``|y|^2``; exact ties (identical rows) go to the lowest index. The scores are float32
products: on CUDA, TF32 matmuls (``torch.backends.cuda.matmul.allow_tf32``, off by default)
would coarsen them to about 1e-3.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["GROUP", "MAX_QUERIES", "augmented_stores", "block_rows", "nearest_rows"]

#: rows per group: each group's least score is kept, then the winning group is scored again
GROUP = 128
#: a block of rows holds at most this many scores (queries x rows) unless it is smaller than
#: :data:`MIN_BLOCK` rows: 56 queries against 7 x 50,000 rows took 14.4 ms in blocks of 8,192
#: rows, 17.9 ms in blocks of 2,048 (docs/performance.md)
MAX_SCORES = 2**19
MIN_BLOCK = 8192
#: queries searched at once: bounds the scores, the group minima and the rescored groups
#: (about 90 MB at 1,024 queries against 7 x 50,000 rows of 11 features)
MAX_QUERIES = 1024


def augmented_stores(stores: list[Tensor]) -> Tensor:
    """``[-2 y, |y|^2]`` of every row of each store ``[M_e, D]``, each padded with rows of score
    ``+inf`` to ``Mp`` rows, the longest store's length rounded up to whole groups:
    ``[E, Mp, D + 1]``."""
    if not stores:
        raise ValueError("augmented_stores needs at least one store")
    widths = {tuple(y.shape[1:]) for y in stores}
    if len(widths) != 1 or any(y.dim() != 2 or y.shape[0] == 0 for y in stores):
        shapes = [tuple(y.shape) for y in stores]
        raise ValueError(f"stores must be non-empty [M, D] of one width D, got {shapes}")
    width = stores[0].shape[1]
    padded = -(-max(y.shape[0] for y in stores) // GROUP) * GROUP
    aug = stores[0].new_zeros(len(stores), padded, width + 1)  # [E, Mp, D + 1]
    aug[:, :, width] = float("inf")
    for e, y in enumerate(stores):
        aug[e, : y.shape[0], :width] = -2 * y
        aug[e, : y.shape[0], width] = y.square().sum(dim=1)
    return aug


def block_rows(queries: int, limit: int | None = None) -> int:
    """Stored rows scored per product for ``queries`` queries: ``MAX_SCORES // queries``, at
    least ``MIN_BLOCK``, at most ``limit`` (a memory bound) rounded down to whole groups, and at
    least one group."""
    rows = max(MIN_BLOCK, MAX_SCORES // max(1, queries))
    if limit is not None:
        rows = min(rows, limit)
    return max(GROUP, rows // GROUP * GROUP)


@torch.no_grad()
def nearest_rows(aug: Tensor, s: Tensor, limit: int | None = None) -> Tensor:
    """Each query's nearest row in each store.

    Args:
        aug: augmented stores [E, Mp, D + 1] (:func:`augmented_stores`).
        s: queries [B, D], finite, on ``aug``'s device and dtype.
        limit: most stored rows per product (see :func:`block_rows`); the scores held at once
            are at most ``MAX_QUERIES`` x that many.

    Returns:
        index [E, B] (int64 rows of each store).
    """
    if s.shape[0] > MAX_QUERIES:
        parts = [nearest_rows(aug, part, limit) for part in s.split(MAX_QUERIES)]
        return torch.cat(parts, dim=1)
    stores, padded, width = aug.shape
    b = s.shape[0]
    if b == 0:
        return torch.zeros(stores, 0, dtype=torch.int64, device=aug.device)
    q = torch.cat((s, s.new_ones(b, 1)), dim=1)  # [B, D + 1]
    flat = aug.view(stores * padded, width)  # [E Mp, D + 1]
    step = block_rows(b, limit)
    scores = s.new_empty(b, min(step, flat.shape[0]))  # [B, step], reused by every block
    least = s.new_empty(b, flat.shape[0] // GROUP)  # [B, E Mp / G]: each group's least score
    for start in range(0, flat.shape[0], step):
        block = flat[start : start + step]
        out = scores[:, : block.shape[0]]
        torch.mm(q, block.T, out=out)
        first = start // GROUP
        least[:, first : first + block.shape[0] // GROUP] = out.view(b, -1, GROUP).amin(dim=2)
    group = least.view(b, stores, padded // GROUP).argmin(dim=2)  # [B, E], the first of ties
    store = torch.arange(stores, device=aug.device)
    rows = aug.view(stores, padded // GROUP, GROUP, width)[store, group]  # [B, E, G, D + 1]
    within = (rows @ q[:, None, :, None]).squeeze(-1).argmin(dim=2)  # [B, E]
    return (group * GROUP + within).T
