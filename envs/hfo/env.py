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
                                   ``teammates`` and ``ball`` (at its start),
                                   ``action``, ``reward`` (summed), ``cycles``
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
    * v6: the teammate zoo as team conventions (issue 20). The seven built-in types are
      :class:`~envs.hfo.behaviors.TeamStyle` objects -- a style for role 0 (the agent's place)
      and one for its teammates -- built on new conventions: who goes for a loose ball (``chase``:
      quickest, never, always, ball side), formation tables (ball position -> each role's home,
      interpolated), the wall pass (``return_pass``; the team remembers who passed),
      ``pass_reach`` and ``pass_min_dist``; the v5 zoo stays as ``STYLES_V5``, and with it
      seeded rollouts are those of v5 bit for bit. Same observations, actions and rewards; data
      and libraries of v5 are refused.
    * v7: a zoo chosen for conflict (issue 20). The seven types are candidates of a search over
      the space of conventions (:mod:`envs.hfo.tools.zoo_search`) whose best responses differ:
      ``striker``, ``presser``, ``target_man``, ``dribbler``, ``playmaker``, ``soloist``,
      ``sharpshooter`` (``wall_pass`` and ``winger`` are gone); a designed response each. Same
      physics, observations, actions and rewards; data and libraries of v6 are refused.
    * v8: full HFO's roles 2 and 3 (issues 19 and 20). Each type's roles 2 and 3 play a support
      of their own (``zoo.SUPPORTS``), chosen by a second search with role 0 and role 1 fixed, so
      that every full-HFO team is plausible (v7: roles 2 and 3 repeated role 1, and the
      ``target_man`` and ``playmaker`` teams hardly scored). Limited HFO, which fields roles 0
      and 1 only, plays as in v7. Down One plays the team without role 0 (it dropped the last
      role). Same physics, observations, actions and rewards; data and libraries of v7 are
      refused.
    * v9: agent2d's goalie (issues 19 and 21). Both defense presets field HFO's goalie, agent2d's
      ``Bhv_GoalieBasicMove`` and ``Bhv_GoalieChaseBall`` (:mod:`envs.hfo.behaviors.agent2d_goalie`:
      2.7 m off its line on the line from the ball to 7 m behind the goal centre, charging by
      agent2d's chase rule), instead of a goalie of this project's own that stood on the
      ball-goal line and charged more readily; ``goalie_scheme = "guard"`` keeps that one. With
      it a lone dribbler scored about as much as a whole scripted team (limited HFO 0.396 alone
      against 0.379); now 0.328 against 0.413 (``studies/lone_dribbler``). Recalibrated by dash
      power alone: ``press`` 88 (v5-v8 94), ``zonal`` 75 (82). Same physics, observations,
      actions and rewards; data and libraries of v8 are refused.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from envs.hfo.actions import ActionSet, OptionState, begin_options
from envs.hfo.behaviors import STYLES, ScriptedTeam, TeamMemory
from envs.hfo.behaviors.team import TeammateSpec
from envs.hfo.env_fastpath import DirectPaths, FastPaths, Restarts, StartPool, merge_reset_rows
from envs.hfo.env_options import OptionLimits, play_options
from envs.hfo.env_spec import OptionStart, done_flags, make_specs, moving_entries
from envs.hfo.features import PRESET_FEATURE_SETS, num_features, player_features
from envs.hfo.params import HFOConfig
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Status, WorldState

__all__ = ["HFOEnv", "make_env", "merge_reset_rows"]

ENV_VERSION = "v9"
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
        fast_paths: use the caches of :mod:`envs.hfo.env_fastpath` (default); False computes
            every observation afresh, for the same rollouts.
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
        fast_paths: bool = True,
    ) -> None:
        if config.num_offense < 1:
            raise ValueError("HFOEnv needs at least the ad hoc agent on offense")
        if mode not in ("sync", "async"):
            raise ValueError(f"mode = {mode!r}; allowed: 'sync', 'async'")
        if illegal_action not in ("raise", "fallback"):
            raise ValueError(f"illegal_action = {illegal_action!r}; allowed: 'raise', 'fallback'")
        self._limits = OptionLimits(off_ball_cycles, max_option_cycles)  # checks them
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.config, self.server, self.num_envs = config, config.server, num_envs
        self.feature_set, self.mode, self.illegal_action = feature_set, mode, illegal_action
        self.off_ball_cycles, self.max_option_cycles = off_ball_cycles, max_option_cycles
        self.actions = ActionSet(config.num_offense - 1)
        self.team = ScriptedTeam(config, teammates, defense, self.device)
        self.sim = HFOSimulator(config, num_envs, self.device, seed)
        self.memory = TeamMemory.empty(num_envs, config.num_players, self.device)
        if teammate_types is None:
            teammate_types = torch.arange(num_envs) % len(self.team.types)
        self.set_teammate_types(teammate_types)
        B, T, A = num_envs, self.actions.num_teammates, self.actions.num_actions
        F = num_features(feature_set, T)
        specs = make_specs(B, F, A, T, len(self.team.types), _DONE_KEYS, self.device)
        self.observation_spec, self.action_spec = specs["observation_spec"], specs["action_spec"]
        self.reward_spec, self.done_spec = specs["reward_spec"], specs["done_spec"]
        # the running options and, per episode, what the option began with (async mode)
        self._opt = OptionState.idle(num_envs, self.device)
        self._decide = torch.ones(num_envs, dtype=torch.bool, device=self.device)
        self._start = OptionStart.zeros(B, F, T, self.device)
        # the observation, teammates and ball of the last observation (what a decision starts
        # from)
        self._last = (self._start.observation, self._start.teammates, self._start.ball)
        self._features: tuple[torch.Tensor, torch.Tensor] | None = None  # each [B, F]
        self._paths = FastPaths(self) if fast_paths else DirectPaths(self)
        self._starts = StartPool(self, max(256, num_envs // 4), with_features=fast_paths)
        self._restarts: Restarts | None = None  # the next starts of the last step's ended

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
        return self.actions.legal_mask(self._paths.has_ball(self.sim.state))

    # ------------------------------------------------------------------ torchrl API
    def _set_seed(self, seed: int | None) -> None:
        self.sim.seed(0 if seed is None else seed)
        self._restarts = None  # drawn from the old seed's stream
        self._starts.clear()

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        """Restart the episodes of the ``_reset`` mask (all without one).

        The episodes the last step ended get the starts it set aside for them (when the mask
        is exactly those); any other reset draws its starts now.
        """
        mask = None if tensordict is None else tensordict.get("_reset", None)
        reset = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        if mask is not None:
            mask = reset = mask.reshape(self.num_envs).to(self.device)
        restarts, self._restarts = self._restarts, None
        if restarts is None or mask is None or not torch.equal(mask, restarts.mask):
            restarts = None
        emitted = self._paths.take_emitted(mask)  # (before the reset changes the state)
        old = self.sim.state
        self.sim.reset(mask, fresh=None if restarts is None else restarts.state)
        if restarts is None:
            self._features = self._paths.features(self.sim.state, mask)
        else:
            self._features = self._paths.installed(restarts, old)
        self.memory = self.memory.reset(reset)
        self._decide = self._decide | reset
        self._opt = self._opt.stopped(reset)
        out = self._paths.reset_observation(mask, restarts, emitted)
        if out is not None:
            return out
        zeros = torch.zeros(self.num_envs, 1, dtype=torch.int64, device=self.device)
        entries = self._observe(self.sim.state, zeros, self._decide, zeros > 0)
        return self._emit(entries, self._start.to_tensordict(self.batch_size, self.device))

    def _reset_proc_data(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        merged = self._paths.merge_reset(tensordict, tensordict_reset)
        if merged is None:
            return super()._reset_proc_data(tensordict, tensordict_reset)
        return merged

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").reshape(self.num_envs).to(self.device).long()
        state = self.sim.state
        deciding = ~state.done if self.mode == "sync" else self._decide & ~state.done
        has_ball = self._paths.has_ball(state)
        action, illegal = self.actions.legalize(
            action, has_ball, deciding, raises=self.illegal_action == "raise"
        )
        start, (last_observation, last_teammates, last_ball) = self._start, self._last
        rows = deciding.nonzero().squeeze(1)  # [K]: row copies beat a masked where over [B, F]
        started = deciding[:, None]
        self._opt = begin_options(
            state, action, self.actions, self.server, which=deciding, previous=self._opt
        )

        reward, cycles, ended = self._play(stop_at_first=self.mode == "async")
        self._start = start = OptionStart(
            observation=start.observation.index_copy(0, rows, last_observation[rows]),
            teammates=start.teammates.index_copy(0, rows, last_teammates[rows]),
            ball=start.ball.index_copy(0, rows, last_ball[rows]),
            action=torch.where(deciding, action, start.action),
            reward=torch.where(started, 0.0, start.reward) + reward[:, None],
            cycles=torch.where(started, 0, start.cycles) + cycles[:, None],
        )
        self._decide = ended
        state = self.sim.state
        # the ended episodes' next starts are set aside now (from the pool, in its order); the
        # reset that follows installs them
        self._restarts = Restarts.draw(self._starts, state.done)
        self._features = self._paths.features(state, ended if self.mode == "async" else None)
        entries = self._observe(state, cycles[:, None], ended, illegal[:, None])
        out = self._emit(entries, start.to_tensordict(self.batch_size, self.device))
        out.set("reward", reward[:, None])
        self._paths.stepped(out)
        return out

    # ------------------------------------------------------------------ internals
    def _play(self, stop_at_first: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Run cycles until every option has ended (sync), or until at least one has (async).

        Returns ``(reward [B], cycles [B], ended [B] bool)`` for this call: the reward earned,
        the cycles played and which options ended (or episodes).
        """
        was = self.sim.state
        played = play_options(
            self.sim,
            self.team,
            self.teammate_types,
            self.actions,
            self._limits,
            was,
            self.memory,
            self._opt,
            self._paths.has_ball(was),
            stop_at_first,
        )
        state = self.sim.state = played.state
        self.memory, self._opt = played.memory, played.opt
        self._paths.played(state, played.has_ball)
        finished = state.done & ~was.done
        goal = state.status == Status.GOAL
        reward = CYCLE_REWARD * played.cycles.float()
        reward = reward + torch.where(finished & goal, GOAL_REWARD, 0.0)
        reward = reward + torch.where(finished & ~goal, LOSS_REWARD, 0.0)
        return reward, played.cycles, played.ended | state.done

    def _features_of(
        self, pos: torch.Tensor, body: torch.Tensor, ball: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(normalized, raw)`` features ``[K, F]`` of players at ``pos`` ``[K, P, 2]``, facing
        ``body`` ``[K, P]``, with the ball at ``ball`` ``[K, 2]``."""
        n_off = self.config.num_offense
        feats = player_features(pos, body, n_off, self.feature_set, self.server, ball_pos=ball)
        return feats.normalized, feats.raw

    def _observe(
        self,
        state: WorldState,
        cycles: torch.Tensor,
        decision: torch.Tensor,
        illegal: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        """The observation entries of every episode of ``state`` (done flags included), with
        the features kept in ``self._features``: each episode's at its last decision."""
        normalized, raw = self._features
        has_ball = self._paths.has_ball(state)
        return {
            "observation": normalized,
            "observation_raw": raw,
            # episodes that are not deciding ignore their action: any is allowed for them
            "action_mask": self.actions.legal_mask(has_ball, decision),
            "has_ball": has_ball[:, None],
            **moving_entries(state),
            "teammate_type": self.teammate_types.clone(),
            "status": state.status.clone(),
            "cycles": cycles,
            "episode_cycle": state.cycle.long()[:, None],
            "illegal_action": illegal,
            "decision": decision[:, None].clone(),
            **done_flags(state, self.config.time_limit),
        }

    def _emit(self, entries: dict[str, torch.Tensor], option: TensorDict) -> TensorDict:
        """The observation tensordict of ``entries`` and ``option``; the action spec's mask and
        the start of the next decisions follow it."""
        self.action_spec.update_mask(entries["action_mask"])
        self._last = (entries["observation"], entries["teammates"], entries["ball"])
        out = TensorDict(entries, batch_size=self.batch_size, device=self.device)
        out.set("option", option)
        return out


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
        **kwargs: passed to :class:`HFOEnv` (``off_ball_cycles``, ``illegal_action``,
            ``mode``, ``fast_paths``, ...).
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
