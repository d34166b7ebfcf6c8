"""``HFOEnv``: Half Field Offense for one ad hoc agent, as a batched torchrl environment.

Description:
    Barrett & Stone (AAAI 2015), "Cooperating with Unknown Teammates in Complex Domains": an ad hoc
    agent (offense player 0) joins a team of scripted teammates it was not designed with and
    attacks the goal at x = +52.5 against a scripted goalie and defenders. The world is this
    project's batched rcssserver simulator (:mod:`envs.hfo.simulator`); the teammates come from
    the zoo (:mod:`envs.hfo.behaviors`). One environment step is one *decision* of the agent (an
    SMDP step): the scripted players and the physics run the cycles of the chosen option inside
    it, and each episode advances exactly through its own option.

    Two modes. ``mode="sync"`` (default): every step is one decision in every episode; episodes
    whose option ended wait, frozen, until the others finish theirs (simple, but at large B most
    simulated cycles are spent waiting). ``mode="async"``: a step lasts until at least one option
    ends (usually one cycle at large B); ``decision`` marks the episodes whose option just ended:
    only they use the next action and have fresh features, and their finished option's
    transition is in ``option`` (its start observation, action, summed reward, cycles and
    teammates) -- the same transitions as sync mode, without the waiting.

Action Space:
    ``Categorical(3 + T + 7)`` with T teammates (limited 2v2: 11 actions, full 4v5: 13); the table
    is in :mod:`envs.hfo.actions`. ``action_mask`` tells which are legal (on-ball actions when
    the ball is within the agent's kickable distance, the 7 off-ball moves otherwise) and the
    action spec carries the same mask, so ``env.rand_action()`` samples legal actions. An illegal
    action raises ``ValueError`` naming the episodes (``illegal_action="raise"``, the default),
    or is replaced by a documented fallback (``"fallback"``: SHORT_DRIBBLE with the ball, STAY
    without) and flagged in ``illegal_action``.

Observation Space:
    ==================  =========  ====================================================
    key                 shape      meaning
    ==================  =========  ====================================================
    observation         [B, F]     the paper's features, normalised to [-1, 1]
    observation_raw     [B, F]     the same in metres and degrees
    action_mask         [B, A]     legal actions
    has_ball            [B, 1]     the agent has the ball in reach
    teammates           [B, 3T]    each teammate's x, y (m) and body direction (deg), in
                                   offense-index order (``td`` is before the decision,
                                   ``td["next"]`` after it: what teammate models learn)
    ball                [B, 4]     the ball's x, y (m) and velocity (m/cycle)
    teammate_type       [B]        index of each episode's teammate type
    status              [B]        the HFO status (``envs.hfo.state.Status``)
    cycles              [B, 1]     cycles the last decision lasted (tau, for gamma^tau)
    episode_cycle       [B, 1]     cycles since the episode started
    decision            [B, 1]     a new action is asked for (always, in sync mode)
    option              [B]        the option that just ended: ``observation``,
                                   ``teammates`` (at its start), ``action``,
                                   ``reward`` (summed), ``cycles``
    ==================  =========  ====================================================

    F = 5 + 3T for the ``paper`` feature set (limited: 8) and 5 + 5T for ``hfo`` (full: 20).

Rewards:
    -1 per cycle elapsed, +1000 when the offense scores, -1000 at any other end (the paper).

Starting State:
    The paper's HFO start: ball uniform in x in [0, 13.125] m, |y| <= 27.2 m; attackers on random
    vertices of a 21 m square around it, shifted by U[0, 10.5] m; goalie on the goal line;
    defenders uniform in the back half of their half (``envs.hfo.referee.sample_start``).
    Restarts after a partial reset take their starts from a pool drawn ahead in blocks from
    the simulator's generator (each still an independent draw).

Episode End:
    Termination: GOAL, CAPTURED_BY_DEFENSE, OUT_OF_BOUNDS, or OUT_OF_TIME because nobody touched
    the ball for ``untouched_time`` cycles. Truncation: OUT_OF_TIME at the ``time_limit`` (500
    cycles). Both pay the -1000 of a non-goal end, as in the paper.

Arguments:
    See :func:`make_env`.

Version History:
    * v0: first version (this project's simulator 0.1).
    * v1: the scripted team no longer plans a move of its own for the agent's player (its
      intents used to reach the team's memory, so a teammate could go to receive a pass the
      agent never made); the agent's commands go through the team's skill calls. Same
      observations, actions and rewards; the teammates' behaviour around the agent differs.
      Later v1 commits made the step faster without changing the dynamics (trajectories equal
      to float rounding), but restarts now come from starts drawn ahead in blocks, so a seed
      gives other episodes than before (from the same distribution).
    * v2: the simulator follows rcssserver and HFO where a review against their sources found
      it did not: a ball collides with a player only if it ends the cycle within 0.385 m of it
      (no sweep of its path: a fast ball can pass a player), and both are pushed apart about
      their midpoint; dash directions are rounded to 45 deg (``dash_angle_step``); a ball both
      sides have in reach counts towards the defense's capture. Limited HFO's ``press``
      defense dashes at power 92 (was 100), which keeps the all-scripted 2v2 team at 0.305.
      Run folders record the version and refuse data or libraries of another.
    * v3: shots aim at points on the goal line. Their targets used to lie 1 m behind it, so an
      oblique shot at a near-post target crossed the line outside the post: in full HFO
      20-75 % of the scripted teams' shots went out of bounds, depending on the type (the
      behaviour report's kick table, 300 episodes per type), and the agent's SHOOT had the same
      fault. Of equally safe targets the most central is taken (``skills.safest_shot``). The
      all-scripted 2v2 team went from 0.305 to 0.362 (``plastic sanity``, 2,000 episodes).
    * v4: receiving. A scripted holder that decides to pass tells its receiver at once (as
      agent2d's pass message does), and the receiver goes to where the pass is aimed while the
      holder collects and kicks; it used to keep running to its own position, so a pass without
      lead, aimed where it stood, missed it (in full HFO 23 % of possession's passes rolled out
      of bounds untouched, now 0.3 %). The agent's PASS_i tells its receiver the same way (a
      custom ``OffenseBehavior`` learns of a pass only at the kick, as before).
      TO_BALL goes to where the agent first reaches the ball (its intercept point, within
      0.2 m as the dribbles' chase; it went to within 0.5 m of where the ball was), so the
      agent can meet a pass. Same observations, actions and rewards.
    * v5: the real defense (issue 19). The physics has rcssserver 15.2.2's tackle (every player;
      the tackler frozen for 10 cycles) and goalie catch (``Command.TACKLE`` / ``CATCH``,
      :mod:`envs.hfo.tackle`); the posts sit at (52.44, +-7.07) and every object bounces off
      them within its move. The referee follows HFORef to the cycle: out of bounds on the
      previous ball position (a cycle later), a field defender's capture a cycle after its
      second hold, OUT_OF_TIME on the 102nd untouched cycle and on cycle 501, a ball both an
      attacker and a field defender reach counts for the offense (v2-v4: the defense). The
      scripted defense tackles and the goalie catches as agent2d's; ``press`` dashes at 94,
      ``zonal`` at 82. New presets ``paper_2015`` (the early-2015 trainer's rules) and
      ``hfo_later`` with HFO's 10 shuffled offsets and 1,000 cycles. Same observations,
      actions and rewards; data and libraries of v4 are refused.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from envs.hfo.actions import (
    ActionSet,
    OptionState,
    agent_has_ball,
    agent_plan,
    begin_options,
    update_options,
)
from envs.hfo.behaviors import STYLES, ScriptedTeam, TeamMemory
from envs.hfo.behaviors.team import TeammateSpec
from envs.hfo.features import PRESET_FEATURE_SETS, num_features, player_features
from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.skills import intercept
from envs.hfo.state import Status, WorldState

__all__ = ["HFOEnv", "make_env", "merge_reset_rows"]

ENV_VERSION = "v5"
_DONE_KEYS = ("done", "terminated", "truncated")
GOAL_REWARD = 1000.0
LOSS_REWARD = -1000.0
CYCLE_REWARD = -1.0


class HFOEnv(EnvBase):
    """Batched HFO for the ad hoc agent (see the module docstring for the full description).

    Args:
        config: the task (team sizes, rules, noise).
        num_envs: B, the number of episodes stepped together.
        teammates: the teammate types the episodes draw from (names, ``module:Class`` paths,
            styles or behaviours).
        teammate_types: ``[B]`` long, each episode's type (index into ``teammates``); default:
            episode ``b`` plays with type ``b % len(teammates)``. Kept across resets; change it
            with :meth:`set_teammate_types`.
        feature_set: ``"paper"`` (5 + 3T) or ``"hfo"`` (5 + 5T).
        off_ball_cycles: cycles an off-ball move lasts (default 5: ~10-20 decisions/episode).
        max_option_cycles: cycles after which any option is cut short.
        defense: a defense preset name (default: by team size).
        illegal_action: ``"raise"`` or ``"fallback"``.
        mode: ``"sync"`` (one decision per episode per step) or ``"async"`` (see above).
        device, seed: where the tensors live; the simulator's seed.
    """

    batch_locked = True

    def __init__(
        self,
        config: HFOConfig,
        num_envs: int,
        teammates: Sequence[TeammateSpec] = tuple(STYLES),
        teammate_types: torch.Tensor | None = None,
        feature_set: str = "paper",
        off_ball_cycles: int = 5,
        max_option_cycles: int = 100,
        defense: str | None = None,
        illegal_action: str = "raise",
        mode: str = "sync",
        device: torch.device | str = "cpu",
        seed: int = 0,
    ) -> None:
        if config.num_offense < 1:
            raise ValueError("HFOEnv needs at least the ad hoc agent on offense")
        if mode not in ("sync", "async"):
            raise ValueError(f"mode = {mode!r}; allowed: 'sync', 'async'")
        if illegal_action not in ("raise", "fallback"):
            raise ValueError(f"illegal_action = {illegal_action!r}; allowed: 'raise', 'fallback'")
        if off_ball_cycles < 1 or max_option_cycles < off_ball_cycles:
            raise ValueError(
                f"off_ball_cycles = {off_ball_cycles}, max_option_cycles = {max_option_cycles}: "
                "need 1 <= off_ball_cycles <= max_option_cycles"
            )
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.config = config
        self.server = config.server
        self.num_envs = num_envs
        self.feature_set = feature_set
        self.off_ball_cycles = off_ball_cycles
        self.max_option_cycles = max_option_cycles
        self.illegal_action = illegal_action
        self.mode = mode
        self.actions = ActionSet(config.num_offense - 1)
        self.team = ScriptedTeam(config, teammates, defense, self.device)
        self.sim = HFOSimulator(config, num_envs, self.device, seed)
        self.memory = TeamMemory.empty(num_envs, config.num_players, self.device)
        if teammate_types is None:
            teammate_types = torch.arange(num_envs) % len(self.team.types)
        self.set_teammate_types(teammate_types)
        self._make_specs()
        # the running options and, per episode, what the option began with (async mode)
        B, T = num_envs, self.actions.num_teammates
        F = num_features(feature_set, T)
        self._opt = OptionState.idle(num_envs, self.device)
        self._decide = torch.ones(num_envs, dtype=torch.bool, device=self.device)
        self._start = _OptionStart(
            observation=torch.zeros(B, F, device=self.device),
            teammates=torch.zeros(B, 3 * T, device=self.device),
            action=torch.zeros(B, dtype=torch.long, device=self.device),
            reward=torch.zeros(B, 1, device=self.device),
            cycles=torch.zeros(B, 1, dtype=torch.int64, device=self.device),
        )
        # the observation and teammates of the last observation (what a decision starts from)
        self._last = (self._start.observation, self._start.teammates)
        self._restarts: _Restarts | None = None  # the next starts of the last step's ended
        self._starts = _StartPool(self, block=max(256, num_envs // 4))
        self._ball_memo: tuple[WorldState | None, torch.Tensor | None] = (None, None)
        self._emitted: _Emitted | None = None  # what the last step returned
        self._reset_of: _Emitted | None = None  # ... when the last reset returned the same

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, T = self.num_envs, self.actions.num_teammates
        F = num_features(self.feature_set, T)
        A = self.actions.num_actions
        dev = self.device
        self.observation_spec = Composite(
            observation=Bounded(-1.0, 1.0, shape=(B, F), device=dev),
            observation_raw=Unbounded(shape=(B, F), device=dev),
            action_mask=Binary(n=A, shape=(B, A), dtype=torch.bool, device=dev),
            has_ball=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            teammates=Unbounded(shape=(B, 3 * T), device=dev),
            ball=Unbounded(shape=(B, 4), device=dev),
            teammate_type=Categorical(len(self.team.types), shape=(B,), device=dev),
            status=Categorical(5, shape=(B,), device=dev),
            cycles=Unbounded(shape=(B, 1), dtype=torch.int64, device=dev),
            episode_cycle=Unbounded(shape=(B, 1), dtype=torch.int64, device=dev),
            illegal_action=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            decision=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            option=Composite(
                observation=Bounded(-1.0, 1.0, shape=(B, F), device=dev),
                teammates=Unbounded(shape=(B, 3 * T), device=dev),
                action=Categorical(A, shape=(B,), device=dev),
                reward=Unbounded(shape=(B, 1), device=dev),
                cycles=Unbounded(shape=(B, 1), dtype=torch.int64, device=dev),
                shape=(B,),
                device=dev,
            ),
            shape=(B,),
            device=dev,
        )
        self.action_spec = Categorical(A, shape=(B,), device=dev)
        self.reward_spec = Unbounded(shape=(B, 1), device=dev)
        self.done_spec = Composite(
            done=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            terminated=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            truncated=Binary(n=1, shape=(B, 1), dtype=torch.bool, device=dev),
            shape=(B,),
            device=dev,
        )

    # ------------------------------------------------------------------ public helpers
    @property
    def state(self) -> WorldState:
        return self.sim.state

    @property
    def action_names(self) -> list[str]:
        return self.actions.names

    @property
    def teammate_names(self) -> list[str]:
        return self.team.names

    def set_teammate_types(self, teammate_types: torch.Tensor | int) -> None:
        """Set each episode's teammate type (``[B]`` long or one int); takes effect at once."""
        if isinstance(teammate_types, int):
            teammate_types = torch.full((self.num_envs,), teammate_types, dtype=torch.long)
        teammate_types = torch.as_tensor(teammate_types, dtype=torch.long)
        if teammate_types.shape != (self.num_envs,):
            raise ValueError(
                f"teammate_types must be [{self.num_envs}], got {tuple(teammate_types.shape)}"
            )
        n = len(self.team.types)
        if teammate_types.min() < 0 or teammate_types.max() >= n:
            raise ValueError(f"teammate_types must lie in 0..{n - 1} (the {n} teammate types)")
        self.teammate_types = teammate_types.to(self.device)

    def legal_mask(self) -> torch.Tensor:  # [B, A]
        return self.actions.legal_mask(self._has_ball(self.sim.state))

    # ------------------------------------------------------------------ torchrl API
    def _set_seed(self, seed: int | None) -> None:
        self.sim.seed(0 if seed is None else seed)
        self._restarts = None  # drawn from the old seed's stream
        self._starts.clear()

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is not None:
            mask = mask.reshape(self.num_envs).to(self.device)
        restarts, self._restarts = self._restarts, None
        # nothing changed since the last step but the reset rows: then this reset's observation
        # is the step's with those rows replaced
        emitted, self._emitted = self._emitted, None
        partial_of_last_step = (
            mask is not None
            and emitted is not None
            and self.sim.state is emitted.state
            and self.teammate_types is emitted.teammate_types
        )
        installs = restarts is not None and mask is not None and torch.equal(mask, restarts.mask)
        if installs:
            # the usual case: the episodes the last step ended, whose starts (and their
            # features) that step has already drawn and computed
            has_ball = self._has_ball(self.sim.state)
            self.sim.reset(mask, fresh=restarts.state)
            self._put_features(restarts.idx, restarts.features)
            fresh_has_ball = agent_has_ball(restarts.state, self.server)
            self._ball_memo = (self.sim.state, has_ball.index_copy(0, restarts.idx, fresh_has_ball))
        else:
            self.sim.reset(mask)
            self._refresh_features(self.sim.state, mask)
        reset = (
            torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
            if mask is None
            else mask
        )
        self.memory = self.memory.reset(reset)
        self._decide = self._decide | reset
        self._opt = self._opt.stopped(reset)
        self._reset_of = emitted if partial_of_last_step else None
        if partial_of_last_step:
            rows = mask.nonzero().squeeze(1)
            fresh = restarts.state if installs else self.sim.state.index(rows)
            return self._restarted_observation(rows, fresh, emitted)
        zeros = torch.zeros(self.num_envs, 1, dtype=torch.int64, device=self.device)
        entries = self._observe(
            self.sim.state, cycles=zeros, decision=self._decide, illegal=zeros > 0
        )
        return self._emit(entries, self._start.to_tensordict(self.batch_size, self.device))

    def _reset_proc_data(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        """torchrl's merge of a partial reset into the caller's ``tensordict``, by row copies.

        torchrl (``_update_during_reset``) merges with a masked ``where`` over every entry,
        which at large B costs as much as a third of a cycle (``where`` with a row mask over
        ``[B, F]`` is slow on CPU). :func:`merge_reset_rows` gives the same result with row
        copies. Anything but a plain root ``_reset`` mask takes torchrl's own path.
        """
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None or not isinstance(reset, torch.Tensor) or bool(reset.all()):
            return super()._reset_proc_data(tensordict, tensordict_reset)
        self._complete_done(self.full_done_spec, tensordict_reset)
        self._reset_check_done(tensordict, tensordict_reset)
        # entries the caller still holds as the last step returned them equal the reset's
        # outside the reset rows: those are taken whole
        same, self._reset_of = self._reset_of, None
        return merge_reset_rows(tensordict, tensordict_reset, tensordict.pop("_reset"), same)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(self.num_envs).to(self.device).long()
        state = self.sim.state
        deciding = ~state.done if self.mode == "sync" else self._decide & ~state.done
        action, illegal = self._check_actions(state, action, deciding)
        start, (last_observation, last_teammates) = self._start, self._last
        rows = deciding.nonzero().squeeze(1)  # [K]: row copies beat a masked where over [B, F]
        started = deciding[:, None]
        self._opt = begin_options(
            state, action, self.actions, self.server, which=deciding, previous=self._opt
        )

        reward, cycles, ended = self._play(stop_at_first=self.mode == "async")
        self._start = start = _OptionStart(
            observation=start.observation.index_copy(0, rows, last_observation[rows]),
            teammates=start.teammates.index_copy(0, rows, last_teammates[rows]),
            action=torch.where(deciding, action, start.action),
            reward=torch.where(started, 0.0, start.reward) + reward[:, None],
            cycles=torch.where(started, 0, start.cycles) + cycles[:, None],
        )
        self._decide = ended
        state = self.sim.state
        refresh = ended if self.mode == "async" else None
        # the ended episodes' next starts (with their features, from the pool) are set aside
        # now; the reset that follows installs them
        self._restarts = _Restarts.draw(self._starts, state.done)
        self._refresh_features(state, refresh)
        entries = self._observe(
            state, cycles=cycles[:, None], decision=ended, illegal=illegal[:, None]
        )
        out = self._emit(entries, start.to_tensordict(self.batch_size, self.device))
        out.set("reward", reward[:, None])
        self._emitted = _Emitted.of(out, state, self.teammate_types)
        return out

    def _check_actions(
        self, state: WorldState, action: torch.Tensor, deciding: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Raise on (or replace) illegal actions of the deciding episodes."""
        ok = self.actions.is_legal(action, self._has_ball(state))
        illegal = ~ok & deciding  # the other episodes' actions are not used
        if bool(illegal.any()):
            if self.illegal_action == "raise":
                bad = illegal.nonzero().squeeze(1)[:8].tolist()
                last_on_ball = self.actions.num_on_ball - 1
                raise ValueError(
                    f"illegal actions in episodes {bad}: on-ball actions (0..{last_on_ball}) need "
                    "the ball in reach, off-ball moves need it out of reach; see 'action_mask'"
                )
            fallback = torch.where(self._has_ball(state), 1, self.actions.num_on_ball)
            action = torch.where(illegal, fallback, action)
        return action, illegal

    # ------------------------------------------------------------------ internals
    def _play(self, stop_at_first: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Run cycles until every option has ended (sync), or until at least one has (async).

        Episodes whose option has ended wait frozen. Returns ``(reward [B], cycles [B],
        ended [B] bool)`` for this call: the reward earned, the cycles played and which options
        ended.
        """
        state, memory, opt = self.sim.state, self.memory, self._opt
        opt = opt.stopped(state.done)
        was_done = state.done
        cycles = torch.zeros(self.num_envs, dtype=torch.int64, device=self.device)
        ended = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        has_ball = self._has_ball(state)
        first = True  # every episode in game has a running option in the first cycle
        while bool(opt.running.any()):
            icpt = intercept(state, self.server)
            agent = agent_plan(state, opt, self.actions, icpt, self.server, has_ball)
            commands, new_memory, released = self.team.act_with_agent(
                state, memory, self.teammate_types, icpt, agent
            )
            new_state = self.sim.advance(state, commands)
            new_memory = _tell_receiver(new_memory, opt, released)
            if not first:  # (the simulator itself freezes ended episodes)
                frozen = ~opt.running & ~state.done
                if bool(frozen.any()):
                    new_state = new_state.where(frozen, state)
                    new_memory = new_memory.where(frozen, memory)
            first = False
            cycles += opt.running.long()
            was_running = opt.running
            opt, has_ball = update_options(
                new_state,
                opt,
                released,
                self.actions,
                self.server,
                self.off_ball_cycles,
                self.max_option_cycles,
            )
            ended |= was_running & ~opt.running
            state, memory = new_state, new_memory
            if stop_at_first and bool(ended.any()):
                break
        self.sim.state, self.memory, self._opt = state, memory, opt
        self._ball_memo = (state, has_ball)
        finished = state.done & ~was_done
        goal = state.status == Status.GOAL
        reward = CYCLE_REWARD * cycles.float()
        reward = reward + torch.where(finished & goal, GOAL_REWARD, 0.0)
        reward = reward + torch.where(finished & ~goal, LOSS_REWARD, 0.0)
        return reward, cycles, ended | state.done

    def _has_ball(self, state: WorldState) -> torch.Tensor:
        """``[B]`` bool, :func:`agent_has_ball` of ``state``, computed once per state (the
        step, the mask, the observation and the next cycle all ask)."""
        if self._ball_memo[0] is not state:
            self._ball_memo = (state, agent_has_ball(state, self.server))
        return self._ball_memo[1]

    def _refresh_features(self, state: WorldState, refresh: torch.Tensor | None = None) -> None:
        """Recompute the features of the episodes in ``refresh`` (``[B]`` bool; all when None)
        and keep the others' from the last call (async mode: an episode that is not deciding
        has its action ignored, so its features can wait)."""
        pos, body = state.player_pos, state.body  # all the features read
        if refresh is None or not hasattr(self, "_features"):
            idx = None
        else:
            idx = refresh.nonzero().squeeze(1)
            if idx.numel() == 0:
                return
            pos, body = pos[idx], body[idx]
        feats = self._features_of(pos, body)
        if idx is None:
            self._features = feats
        else:
            self._put_features(idx, feats)

    def _features_of(
        self, pos: torch.Tensor, body: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(normalized, raw)`` features ``[K, F]`` of players at ``pos`` ``[K, P, 2]``, facing
        ``body`` ``[K, P]``."""
        feats = player_features(pos, body, self.config.num_offense, self.feature_set, self.server)
        return feats.normalized, feats.raw

    def _put_features(self, idx: torch.Tensor, features: tuple[torch.Tensor, torch.Tensor]) -> None:
        """Write ``(normalized, raw)`` (each ``[K, F]``) into the kept features' rows ``idx``."""
        self._features = tuple(
            full.index_copy(0, idx, sub) for full, sub in zip(self._features, features)
        )

    def _restarted_observation(
        self, rows: torch.Tensor, fresh: WorldState, emitted: _Emitted
    ) -> TensorDict:
        """The observation after a partial reset of the episodes ``rows`` (``[K]``) to the
        start states ``fresh`` when nothing else changed since the last step (``emitted``): the
        step's, those rows replaced by a new episode's (a decision, 0 cycles, in game)."""
        has_ball = self._has_ball(self.sim.state)[rows]
        new_rows = {
            "action_mask": self.actions.legal_mask(has_ball),
            "has_ball": has_ball[:, None],
            **_moving_entries(fresh),
        }
        entries = {key: emitted.get(key).index_copy(0, rows, new) for key, new in new_rows.items()}
        fills = {"status": int(Status.IN_GAME), "episode_cycle": 0, "cycles": 0, "decision": True}
        fills.update({key: False for key in ("illegal_action", *_DONE_KEYS)})
        entries.update({key: emitted.get(key).index_fill(0, rows, v) for key, v in fills.items()})
        entries["observation"], entries["observation_raw"] = self._features
        entries["teammate_type"] = emitted.get("teammate_type")  # unchanged, as was checked
        return self._emit(entries, emitted.option())

    def _observe(
        self,
        state: WorldState,
        cycles: torch.Tensor,
        decision: torch.Tensor,
        illegal: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        """The observation entries of every episode of ``state`` (done flags included), with
        the features :meth:`_refresh_features` keeps."""
        normalized, raw = self._features
        has_ball = self._has_ball(state)
        return {
            "observation": normalized,
            "observation_raw": raw,
            # episodes that are not deciding ignore their action: any is allowed for them
            "action_mask": self.actions.legal_mask(has_ball, decision),
            "has_ball": has_ball[:, None],
            **_moving_entries(state),
            "teammate_type": self.teammate_types.clone(),
            "status": state.status.clone(),
            "cycles": cycles,
            "episode_cycle": state.cycle.long()[:, None],
            "illegal_action": illegal,
            "decision": decision[:, None].clone(),
            **self._done_flags(state),
        }

    def _emit(self, entries: dict[str, torch.Tensor], option: TensorDict) -> TensorDict:
        """The observation tensordict of ``entries`` and ``option``; the action spec's mask and
        the start of the next decisions follow it."""
        self.action_spec.update_mask(entries["action_mask"])
        self._last = (entries["observation"], entries["teammates"])
        out = TensorDict(entries, batch_size=self.batch_size, device=self.device)
        out.set("option", option)
        return out

    def _done_flags(self, state: WorldState) -> dict[str, torch.Tensor]:
        done = state.done
        truncated = (
            done & (state.status == Status.OUT_OF_TIME) & (state.cycle >= self.config.time_limit)
        )
        return {
            "done": done[:, None],
            "terminated": (done & ~truncated)[:, None],
            "truncated": truncated[:, None],
        }


def _moving_entries(state: WorldState) -> dict[str, torch.Tensor]:
    """The ``teammates`` ``[K, 3T]`` and ``ball`` ``[K, 4]`` entries of the K episodes of
    ``state``."""
    n_off = state.num_offense
    mates = torch.cat((state.player_pos[:, 1:n_off], state.body[:, 1:n_off, None]), dim=-1)
    return {
        "teammates": mates.reshape(state.batch_size, 3 * (n_off - 1)),  # K may be 0
        "ball": torch.cat((state.ball_pos, state.ball_vel), dim=-1),
    }


@dataclass(frozen=True)
class _OptionStart:
    """Per episode, the option running (async mode) or just played: what it began with, and
    the reward and cycles it has summed so far."""

    observation: torch.Tensor  # [B, F] the features at its decision
    teammates: torch.Tensor  # [B, 3T] the teammates then
    action: torch.Tensor  # [B] long
    reward: torch.Tensor  # [B, 1]
    cycles: torch.Tensor  # [B, 1] int64

    def to_tensordict(self, batch_size: torch.Size, device: torch.device) -> TensorDict:
        """A copy as the ``option`` entry of an observation."""
        fields = {f.name: getattr(self, f.name).clone() for f in dataclasses.fields(self)}
        return TensorDict(fields, batch_size=batch_size, device=device)


@dataclass
class _Restarts:
    """Start states for the episodes a step ended (``mask``: ``[B]`` bool, ``idx``: ``[K]``),
    and their features (``(normalized, raw)``, each ``[K, F]``), for the reset that follows."""

    mask: torch.Tensor
    idx: torch.Tensor
    state: WorldState
    features: tuple[torch.Tensor, torch.Tensor]

    @classmethod
    def draw(cls, starts: _StartPool, mask: torch.Tensor) -> _Restarts | None:
        idx = mask.nonzero().squeeze(1)
        if idx.numel() == 0:
            return None
        return cls(mask.clone(), idx, *starts.take(idx.numel()))


class _StartPool:
    """Start states drawn ahead from the simulator's generator in blocks of ``block``, with
    their features, and handed out in order: one draw and one feature pass per block rather than
    per step (each restart is still an independent draw of the paper's start)."""

    def __init__(self, env: HFOEnv, block: int) -> None:
        self.env, self.block = env, block
        self.clear()

    def clear(self) -> None:
        """Forget the drawn starts (after a reseed they belong to the old stream)."""
        self.states: WorldState | None = None
        self.features: tuple[torch.Tensor, torch.Tensor] | None = None
        self.next = 0

    def take(self, k: int) -> tuple[WorldState, tuple[torch.Tensor, torch.Tensor]]:
        """The next ``k`` start states and their features."""
        if self.states is None or self.next + k > self.states.batch_size:
            self.states = self.env.sim.draw_starts(max(self.block, k))
            self.features = self.env._features_of(self.states.player_pos, self.states.body)
            self.next = 0
        rows = slice(self.next, self.next + k)
        self.next += k
        return self.states.index(rows), (self.features[0][rows], self.features[1][rows])


def merge_reset_rows(
    tensordict: TensorDictBase,
    tensordict_reset: TensorDictBase,
    reset: torch.Tensor,
    same: _Emitted | None = None,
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
class _Emitted:
    """What a step returned: its leaf tensors (with their version counters, which in-place
    writes advance), and the state and teammate types it was observed from."""

    tensors: dict
    state: WorldState
    teammate_types: torch.Tensor

    @classmethod
    def of(cls, out: TensorDictBase, state: WorldState, teammate_types: torch.Tensor) -> _Emitted:
        leaves = {key: (t, t._version) for key, t in out.items(True, True)}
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
        return entry is not None and entry[0] is tensor and tensor._version == entry[1]


def _tell_receiver(memory: TeamMemory, opt: OptionState, released: torch.Tensor) -> TeamMemory:
    """A pass the agent has just made is for ``opt.receiver``: the team goes by it."""
    passed = released & (opt.receiver >= 0)
    if not bool(passed.any()):
        return memory
    return memory.replace(
        receiver=torch.where(passed, opt.receiver, memory.receiver),
        receive_at=torch.where(passed[:, None], opt.target, memory.receive_at),
    )


def make_env(
    preset: str = "limited",
    num_envs: int = 64,
    device: torch.device | str = "cpu",
    seed: int = 0,
    teammates: TeammateSpec | Sequence[TeammateSpec] | None = None,
    teammate_types: torch.Tensor | None = None,
    feature_set: str | None = None,
    config: HFOConfig | None = None,
    **kwargs,
) -> HFOEnv:
    """An :class:`HFOEnv` for a preset.

    Args:
        preset: ``limited`` (2v2, the ``paper`` features) or ``full`` (4v5, the ``hfo`` features),
            or another :data:`envs.hfo.params.PRESETS` name.
        num_envs: episodes stepped together.
        teammates: one type for all episodes, or a list the episodes draw from (default: the
            seven built-in styles, spread over the batch).
        teammate_types: ``[B]`` indices into ``teammates`` (default ``b % len(teammates)``).
        feature_set: default by preset.
        config: a full task config (overrides ``preset``).
        **kwargs: passed to :class:`HFOEnv` (``off_ball_cycles``, ``illegal_action``, ...).
    """
    config = config or HFOConfig.preset(preset)
    if teammates is None:
        teammates = tuple(STYLES)
    elif isinstance(teammates, (str,)) or not isinstance(teammates, Sequence):
        teammates = (teammates,)
    feature_set = feature_set or PRESET_FEATURE_SETS.get(preset, "paper")
    return HFOEnv(
        config,
        num_envs,
        teammates=teammates,
        teammate_types=teammate_types,
        feature_set=feature_set,
        device=device,
        seed=seed,
        **kwargs,
    )
