"""Every entry's teammate model queried at once: PLASTIC's likelihoods in one search.

After each decision PLASTIC asks every entry's model how likely the teammates' observed move
was (:meth:`PolicyLibrary.likelihoods`). Asked one model at a time, the same queries are scored
against each store in turn, with the small per-call operations repeated for each. A
:class:`ModelBank` stacks the stores (augmented for the matmul search, each padded to whole
groups of rows) and their next states, so one pass of blocked products finds each query's
nearest row in every store and the likelihoods follow as one ``[E, B]`` computation. It runs
each model's own search and arithmetic (:meth:`NearestNeighborModel.likelihood`) over other
blocks of rows; on CPU every score comes out bit for bit the same whatever its block, so the
answers are each model's own (tested). A GPU's BLAS may pick its kernels by shape, and could
round a near tie otherwise.

It holds the models that use the matmul search with one neighbour and share their
prediction form and teammate layout (the configs' default); :meth:`ModelBank.supports` says
which, and the library asks the models one at a time otherwise.
"""

from __future__ import annotations

import torch
from torch import Tensor

from plastic_torch.matmul_search import augmented_stores, nearest_rows
from plastic_torch.teammate_model import (
    NearestNeighborModel,
    component_difference,
    gaussian_log_score,
    same_store,
    wrap_angles,
)

__all__ = ["ModelBank"]


def _stacked(rows: list[Tensor], length: int) -> Tensor:
    """[E, length, K]: each [M_e, K] zero-padded to ``length`` rows."""
    out = rows[0].new_zeros(len(rows), length, rows[0].shape[1])
    for e, r in enumerate(rows):
        out[e, : r.shape[0]] = r
    return out


class ModelBank:
    """The teammate models of a library's entries, searched together.

    Args:
        models: E models that :meth:`supports` accepts, in the library's entry order.
    """

    def __init__(self, models: list[NearestNeighborModel]) -> None:
        if not self.supports(models):
            raise ValueError(
                "a ModelBank holds non-empty models of one state width, teammate layout, device "
                "and dtype that use compute_mode 'use_mm_for_euclid_dist', neighbors = 1 and "
                "one prediction form"
            )
        self.key = self.store_key(models)
        self.forms = [self._form(m) for m in models]
        self.check_query = models[0].check_query  # the shapes and finiteness every model needs
        self.prediction = models[0].config.prediction
        self.chunk_size = min(m.config.chunk_size for m in models)
        self.is_angle = models[0].is_angle  # [K]
        self.sigma = torch.stack([m.sigma for m in models])[:, None]  # [E, 1, K]
        self.aug = augmented_stores([m.states for m in models])  # [E, Mp, D + 1]
        padded = self.aug.shape[1]
        self.after = _stacked([m.after for m in models], padded)  # [E, Mp, K]
        self.moved = None  # [E, Mp, K] the stored displacements X' - X
        if self.prediction == "displacement":
            self.moved = _stacked([m.displacement(slice(None)) for m in models], padded)

    @staticmethod
    def _form(model: NearestNeighborModel) -> tuple:
        """The settings the bank answers by (a config may be changed in place)."""
        return (model.config.compute_mode, model.config.neighbors, model.config.prediction)

    def holds(self, models: list[NearestNeighborModel]) -> bool:
        """Were these models, their stores and settings as they are now, the bank's?"""
        return same_store(self.key, self.store_key(models)) and self.forms == [
            self._form(m) for m in models
        ]

    @staticmethod
    def supports(models: list[NearestNeighborModel]) -> bool:
        """Can one bank hold these models and answer as each would?"""
        if not models or any(len(m) == 0 for m in models):
            return False
        first = models[0]
        buffers = ("states", "before", "after", "sigma", "is_angle")
        return all(
            all(getattr(m, b).device == first.states.device for b in buffers)
            and m.states.dtype == first.states.dtype
            and m.config.compute_mode == "use_mm_for_euclid_dist"
            and m.config.neighbors == 1
            and m.config.prediction == first.config.prediction
            and m.state_dim == first.state_dim
            and torch.equal(m.is_angle, first.is_angle)
            for m in models
        )

    @staticmethod
    def store_key(models: list[NearestNeighborModel]) -> tuple:
        """The models' store keys in one tuple (compare with ``same_store``)."""
        return tuple(pair for m in models for pair in m.store_key())

    @torch.no_grad()
    def nearest(self, s: Tensor) -> Tensor:
        """index [E, B]: each query's nearest row in each store, as
        :meth:`NearestNeighborModel.nearest` finds it, for the query states ``s`` [B, D]."""
        self.check_query(s)
        return self._nearest(s)

    def _nearest(self, s: Tensor) -> Tensor:
        return nearest_rows(self.aug, s.to(self.aug.device, self.aug.dtype), self.chunk_size)

    @torch.no_grad()
    def likelihood(self, s: Tensor, x: Tensor, x_next: Tensor) -> Tensor:
        """P [E, B] of the observed teammates' next state under each model (see
        :meth:`NearestNeighborModel.likelihood`).

        Args:
            s: query states [B, D]; x, x_next: the teammates' states [B, K] at the decision and
                at the next one.
        """
        self.check_query(s, x, x_next)
        index = self._nearest(s)  # [E, B]
        store = torch.arange(index.shape[0], device=index.device)[:, None]
        if self.prediction == "next_state":
            x_hat = wrap_angles(self.after[store, index], self.is_angle)  # [E, B, K]
        else:
            x = x.to(self.aug.device, torch.float32)
            x_hat = wrap_angles(x + self.moved[store, index], self.is_angle)
        x_next = x_next.to(x_hat.device, torch.float32)
        err = component_difference(x_next, x_hat, self.is_angle)  # [E, B, K]
        return gaussian_log_score(err, self.sigma).exp()
