"""``HFOEnv``'s restart stream and its fast paths: what makes a step and a partial reset cheap at
large B without changing what they return.

* :class:`StartPool` -- restarts are drawn ahead from the simulator's generator in blocks and
  handed out in order. This fixes which random numbers a restart uses, so it is part of the
  env's behaviour (both settings below draw the same numbers at the same moments);
  :class:`Restarts` -- the starts a step sets aside for the episodes it ended, which the reset of
  exactly those episodes installs.
* :class:`FastPaths` (``HFOEnv(fast_paths=True)``, the default) -- caches: the features of the
  pool's starts (one feature pass per block), ``has_ball`` computed once per state, the
  features of only the episodes that need them, the observation of a partial reset built from the
  step's by row copies, and torchrl's merge of a partial reset done by row copies
  (:func:`merge_reset_rows`). :class:`DirectPaths` (``fast_paths=False``) computes each of these
  afresh: the same rollouts (``tests/envs/hfo/test_env_fastpath.py`` says exactly how same).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDict, TensorDictBase

from envs.hfo.actions import agent_has_ball
from envs.hfo.env_spec import moving_entries
from envs.hfo.state import Status, WorldState

if TYPE_CHECKING:
    from envs.hfo.env import HFOEnv

__all__ = ["DirectPaths", "FastPaths", "Restarts", "StartPool", "merge_reset_rows"]

Features = tuple[torch.Tensor, torch.Tensor]  # (normalized, raw), each [K, F]


class StartPool:
    """Start states drawn ahead from the simulator's generator in blocks of ``block``, handed
    out in order: one draw per block rather than per step (each restart is still an independent
    draw of the paper's start). With ``with_features``, each block's features are computed
    once too."""

    def __init__(self, env: HFOEnv, block: int, with_features: bool) -> None:
        self.env, self.block, self.with_features = env, block, with_features
        self.clear()

    def clear(self) -> None:
        """Forget the drawn starts (after a reseed they belong to the old stream)."""
        self.states: WorldState | None = None
        self.features: Features | None = None
        self.next = 0

    def take(self, k: int) -> tuple[WorldState, Features | None]:
        """The next ``k`` start states, and their features when the pool computes them."""
        if self.states is None or self.next + k > self.states.batch_size:
            self.states = self.env.sim.draw_starts(max(self.block, k))
            if self.with_features:
                self.features = self.env._features_of(
                    self.states.player_pos, self.states.body, self.states.ball_pos
                )
            self.next = 0
        rows = slice(self.next, self.next + k)
        self.next += k
        features = (
            None if self.features is None else (self.features[0][rows], self.features[1][rows])
        )
        return self.states.index(rows), features


@dataclass
class Restarts:
    """Start states for the episodes a step ended (``mask``: ``[B]`` bool, ``idx``: ``[K]``),
    and their features (each ``[K, F]``, when the pool computes them), for the reset that
    follows."""

    mask: torch.Tensor
    idx: torch.Tensor
    state: WorldState
    features: Features | None

    @classmethod
    def draw(cls, starts: StartPool, mask: torch.Tensor) -> Restarts | None:
        idx = mask.nonzero().squeeze(1)
        if idx.numel() == 0:
            return None
        return cls(mask.clone(), idx, *starts.take(idx.numel()))


class DirectPaths:
    """Every observation computed afresh from the state (``HFOEnv(fast_paths=False)``)."""

    def __init__(self, env: HFOEnv) -> None:
        self.env = env

    def has_ball(self, state: WorldState) -> torch.Tensor:  # [B] bool
        return agent_has_ball(state, self.env.server)

    def played(self, state: WorldState, has_ball: torch.Tensor) -> None:
        """The option loop ended in ``state``, whose ``has_ball`` it computed."""

    def features(self, state: WorldState, refresh: torch.Tensor | None) -> Features:
        """The kept features with the rows ``refresh`` (``[B]`` bool; all when None)
        recomputed from ``state``."""
        fresh = self.env._features_of(state.player_pos, state.body, state.ball_pos)
        if refresh is None or self.env._features is None:
            return fresh
        keep = ~refresh[:, None]
        return tuple(torch.where(keep, old, new) for old, new in zip(self.env._features, fresh))

    def installed(self, restarts: Restarts, old: WorldState) -> Features:
        """Features after ``restarts`` were installed (the state before: ``old``)."""
        return self.features(self.env.sim.state, restarts.mask)

    def stepped(self, out: TensorDictBase) -> None:
        """A step returned ``out``."""

    def take_emitted(self, mask: torch.Tensor | None) -> Emitted | None:
        """What the last step returned, when a reset of ``mask`` may reuse it (never here)."""
        return None

    def reset_observation(
        self, mask: torch.Tensor | None, restarts: Restarts | None, emitted: Emitted | None
    ) -> TensorDict | None:
        """The reset's observation built from the step's (None here: :meth:`HFOEnv._observe`)."""
        return None

    def merge_reset(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase | None:
        """The caller's tensordict merged with the reset's (None here: torchrl's merge)."""
        return None


class FastPaths(DirectPaths):
    """The caches of ``HFOEnv(fast_paths=True)``: the same observations for less work."""

    def __init__(self, env: HFOEnv) -> None:
        super().__init__(env)
        self.ball: tuple[WorldState | None, torch.Tensor | None] = (None, None)
        self.emitted: Emitted | None = None  # what the last step returned
        self.reset_of: Emitted | None = None  # ... when the last reset returned the same

    def has_ball(self, state: WorldState) -> torch.Tensor:
        """Computed once per state (the step, the mask, the observation and the next cycle ask)."""
        if self.ball[0] is not state:
            self.ball = (state, agent_has_ball(state, self.env.server))
        return self.ball[1]

    def played(self, state: WorldState, has_ball: torch.Tensor) -> None:
        self.ball = (state, has_ball)

    def features(self, state: WorldState, refresh: torch.Tensor | None) -> Features:
        """Only the rows ``refresh`` computed (async mode: an episode that is not deciding has
        its action ignored, so its features can wait)."""
        kept = self.env._features
        if refresh is None or kept is None:
            return self.env._features_of(state.player_pos, state.body, state.ball_pos)
        idx = refresh.nonzero().squeeze(1)
        if idx.numel() == 0:
            return kept
        fresh = self.env._features_of(state.player_pos[idx], state.body[idx], state.ball_pos[idx])
        return _put_rows(kept, idx, fresh)

    def installed(self, restarts: Restarts, old: WorldState) -> Features:
        """The pool's features of the restarts, and ``has_ball`` of the new state by rows."""
        env = self.env
        has_ball = self.has_ball(old).index_copy(
            0, restarts.idx, agent_has_ball(restarts.state, env.server)
        )
        self.ball = (env.sim.state, has_ball)
        return _put_rows(env._features, restarts.idx, restarts.features)

    def stepped(self, out: TensorDictBase) -> None:
        self.emitted = Emitted.of(out, self.env.sim.state, self.env.teammate_types)

    def take_emitted(self, mask: torch.Tensor | None) -> Emitted | None:
        """What the last step returned, if a reset of ``mask`` (``[B]`` bool, or None: all) comes
        right after it, with nothing else changed since (called before the reset)."""
        emitted, self.emitted = self.emitted, None
        env = self.env
        partial = (
            mask is not None
            and emitted is not None
            and env.sim.state is emitted.state
            and env.teammate_types is emitted.teammate_types
        )
        self.reset_of = emitted if partial else None
        return self.reset_of

    def reset_observation(
        self, mask: torch.Tensor | None, restarts: Restarts | None, emitted: Emitted | None
    ) -> TensorDict | None:
        """After a reset of ``mask`` right after a step (``emitted``, from :meth:`take_emitted`),
        the step's observation with the reset rows replaced by a new episode's; else None."""
        if emitted is None:
            return None
        env = self.env
        rows = mask.nonzero().squeeze(1)  # [K]
        fresh = restarts.state if restarts is not None else env.sim.state.index(rows)
        has_ball = self.has_ball(env.sim.state)[rows]
        new_rows = {
            "action_mask": env.actions.legal_mask(has_ball),
            "has_ball": has_ball[:, None],
            **moving_entries(fresh),
        }
        entries = {key: emitted.get(key).index_copy(0, rows, new) for key, new in new_rows.items()}
        fills = {"status": int(Status.IN_GAME), "episode_cycle": 0, "cycles": 0, "decision": True}
        fills.update({key: False for key in ("illegal_action", *env.done_keys)})
        entries.update({key: emitted.get(key).index_fill(0, rows, v) for key, v in fills.items()})
        entries["observation"], entries["observation_raw"] = env._features
        entries["teammate_type"] = emitted.get("teammate_type")  # unchanged, as was checked
        return env._emit(entries, emitted.option())

    def merge_reset(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase | None:
        """torchrl's merge of a partial reset into the caller's ``tensordict``, by row copies.

        torchrl (``_update_during_reset``) merges with a masked ``where`` over every entry,
        which at large B costs as much as a third of a cycle (``where`` with a row mask over
        ``[B, F]`` is slow on CPU). :func:`merge_reset_rows` gives the same result with row
        copies. Anything but a plain root ``_reset`` mask returns None (torchrl's own path).
        """
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None or not isinstance(reset, torch.Tensor) or bool(reset.all()):
            return None
        env = self.env
        env._complete_done(env.full_done_spec, tensordict_reset)
        env._reset_check_done(tensordict, tensordict_reset)
        # entries the caller still holds as the last step returned them equal the reset's
        # outside the reset rows: those are taken whole
        same, self.reset_of = self.reset_of, None
        return merge_reset_rows(tensordict, tensordict_reset, tensordict.pop("_reset"), same)


def _put_rows(full: Features, idx: torch.Tensor, rows: Features) -> Features:
    """``full`` (each ``[B, F]``) with the rows ``idx`` (``[K]``) replaced by ``rows``."""
    return tuple(f.index_copy(0, idx, r) for f, r in zip(full, rows))


def merge_reset_rows(
    tensordict: TensorDictBase,
    tensordict_reset: TensorDictBase,
    reset: torch.Tensor,
    same: Emitted | None = None,
) -> TensorDictBase:
    """``tensordict`` with the rows ``reset`` (``[B]`` or ``[B, 1]`` bool) taken from
    ``tensordict_reset``: what torchrl's ``_update_during_reset`` does for a root ``_reset``
    mask (an entry only one side has is 0 in the rows the other side would fill), by row copies
    instead of a masked ``where`` per entry. Returns ``tensordict``, updated in place.

    ``same``: tensors ``tensordict_reset`` equals outside the reset rows; an entry of
    ``tensordict`` that still is one of them, unmodified, is replaced whole (no copy).
    """
    rows = reset.reshape(-1).nonzero().squeeze(1)  # [K]
    new_keys = list(tensordict_reset.keys(True, True))
    new_set = set(new_keys)
    for key in [key for key in tensordict.keys(True, True) if key not in new_set]:
        tensordict.set(key, tensordict.get(key).index_fill(0, rows, 0))
    for key in new_keys:
        value = tensordict_reset.get(key)
        kept = tensordict.get(key, None)
        if kept is None:
            merged = torch.zeros_like(value).index_copy(0, rows, value.index_select(0, rows))
        elif same is not None and same.holds(key, kept):
            merged = value
        else:
            merged = kept.index_copy(0, rows, value.index_select(0, rows))
        tensordict.set(key, merged)
    return tensordict


@dataclass
class Emitted:
    """What a step returned: its leaf tensors (with their version counters, which in-place
    writes advance), and the state and teammate types it was observed from. An inference tensor
    (a step run under the caller's ``torch.inference_mode``) has no version counter: it is never
    taken as unmodified."""

    tensors: dict
    state: WorldState
    teammate_types: torch.Tensor

    @classmethod
    def of(cls, out: TensorDictBase, state: WorldState, teammate_types: torch.Tensor) -> Emitted:
        leaves = {
            key: (t, None if t.is_inference() else t._version) for key, t in out.items(True, True)
        }
        return cls(leaves, state, teammate_types)

    def get(self, key) -> torch.Tensor:
        return self.tensors[key][0]

    def option(self) -> TensorDict:
        """The step's ``option`` entry, as a new tensordict of the same tensors."""
        fields = {
            key[1]: t
            for key, (t, _) in self.tensors.items()
            if isinstance(key, tuple) and key[0] == "option"
        }
        return TensorDict(fields, batch_size=self.state.batch_size, device=self.state.device)

    def holds(self, key, tensor: torch.Tensor) -> bool:
        """``tensor`` is this step's entry ``key``, unmodified since."""
        entry = self.tensors.get(key)
        if entry is None or entry[0] is not tensor or entry[1] is None:
            return False
        return tensor._version == entry[1]
