"""HFOEnv: torchrl specs, the options' effects, masks, collectors and the sanity bounds."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import _update_during_reset, check_env_specs

from envs.hfo.env import HFOEnv, make_env, merge_reset_rows
from envs.hfo.params import HFOConfig
from envs.hfo.reference_agents import RandomLegalPolicy
from envs.hfo.state import Status, WorldState


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_check_env_specs(preset):
    env = make_env(preset, num_envs=8, seed=0)
    check_env_specs(env)
    assert env.observation_spec["observation"].shape[-1] == (8 if preset == "limited" else 20)
    assert env.action_spec.n == (11 if preset == "limited" else 13)


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_check_env_specs_async(preset):
    check_env_specs(make_env(preset, num_envs=8, seed=0, mode="async"))


def test_async_options_add_up_to_the_episode_returns():
    env = make_env("limited", num_envs=32, seed=10, mode="async")
    policy = RandomLegalPolicy(3)
    td = env.reset()
    step_return = torch.zeros(32)
    option_return = torch.zeros(32)
    finished = []
    for _ in range(400):
        out = env.step(policy(td))["next"]
        decision = out["decision"].reshape(-1)
        step_return += out["reward"].reshape(-1)
        option_return += torch.where(decision, out["option", "reward"].reshape(-1), 0.0)
        # every option lasts at least one cycle and ends where a decision is asked for
        assert (out["option", "cycles"].reshape(-1)[decision] >= 1).all()
        done = out["done"].reshape(-1)
        for b in done.nonzero().squeeze(1).tolist():
            finished.append((step_return[b].item(), option_return[b].item()))
        step_return[done], option_return[done] = 0.0, 0.0
        td = env.reset(out.set("_reset", out["done"].clone())) if done.any() else out
    assert len(finished) > 20
    for by_step, by_option in finished:
        assert by_step == pytest.approx(by_option)
        assert by_step < -900 or by_step > 400  # every episode ends with the -1000 / +1000


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_an_option_records_the_teammates_and_the_ball_at_its_decision(mode):
    env = make_env("full", num_envs=24, seed=4, mode=mode)
    policy = RandomLegalPolicy(5)
    td = env.reset()
    at_decision = {key: td[key].clone() for key in ("teammates", "ball")}
    checked = 0
    for _ in range(60):
        decided = td["decision"].reshape(-1, 1)
        for key in at_decision:  # what each episode's running option began with
            at_decision[key] = torch.where(decided, td[key], at_decision[key])
        out = env.step(policy(td))["next"]
        ended = out["decision"].reshape(-1)
        for key, value in at_decision.items():
            assert torch.equal(out["option", key][ended], value[ended])
        checked += int(ended.sum())
        td = env.reset(out.set("_reset", out["done"].clone())) if out["done"].any() else out
    assert checked > 24 * 10


@pytest.mark.parametrize("caller", ["as_returned", "written_in_place", "replaced", "types_changed"])
def test_partial_reset_merges_like_torchrl(caller):
    """HFOEnv merges a partial reset by row copies, taking whole the entries the caller still
    holds as the step returned them (merge_reset_rows); torchrl's own masked merge must give
    the same tensordict, entries the caller alone has included, whatever the caller did to the
    step's output in between."""
    env = make_env("full", num_envs=64, seed=4, mode="async")
    policy = RandomLegalPolicy(1)
    resets = []
    real_reset = env._reset

    def spy(tensordict, **kwargs):
        resets.append(real_reset(tensordict, **kwargs))
        return resets[-1]

    env._reset = spy
    td = env.reset()
    merged = 0
    for _ in range(60):
        out = env.step(policy(td))["next"]
        done = out["done"].clone()
        if not done.any():
            td = out
            continue
        out.set("extra", torch.arange(64.0)[:, None])  # only the caller's tensordict has it
        if caller == "written_in_place":
            out["ball"][~done[:, 0]] += 1.0
        elif caller == "replaced":
            out.set("ball", out["ball"] + 1.0)
        elif caller == "types_changed":
            env.set_teammate_types((torch.arange(64) + merged + 1) % len(env.teammate_names))
        before, before_too = out.clone(), out.clone()
        td = env.reset(out.set("_reset", done))
        theirs = _update_during_reset(resets[-1], before.set("_reset", done), env.reset_keys)
        assert set(td.keys(True, True)) == set(theirs.keys(True, True))
        for key in theirs.keys(True, True):
            assert torch.equal(td.get(key), theirs.get(key)), key
        rows = done[:, 0]  # the new episodes start afresh
        assert (td["cycles"][rows] == 0).all() and (td["episode_cycle"][rows] == 0).all()
        assert td["decision"][rows].all() and not td["illegal_action"][rows].any()
        assert (td["status"][rows] == Status.IN_GAME).all() and not td["done"][rows].any()
        assert torch.equal(td["teammate_type"][rows], env.teammate_types[rows])
        assert torch.equal(
            td["ball"][rows], torch.cat((env.state.ball_pos, env.state.ball_vel), -1)[rows]
        )
        ours = merge_reset_rows(before_too, resets[-1], done)  # the plain row copies
        for key in theirs.keys(True, True):
            assert torch.equal(ours.get(key), theirs.get(key)), key
        td = td.exclude("extra")
        merged += 1
    assert merged > 5


@pytest.mark.parametrize("reset_rows", ["ended", "other"])
def test_reset_observes_the_new_starts(reset_rows):
    """A step draws the next starts of the episodes it ended (and their features); the reset of
    exactly those installs them. Any other reset mask draws afresh. Either way the observation
    of every deciding episode is the features of its current state."""
    from envs.hfo.features import compute_features

    env = make_env("limited", num_envs=64, seed=4, mode="async")
    policy = RandomLegalPolicy(5)
    td, resets = env.reset(), 0
    for _ in range(300):
        out = env.step(policy(td))["next"]
        done = out["done"].reshape(-1)
        if not done.any():
            td = out
            continue
        mask = done.clone() if reset_rows == "ended" else done | (torch.arange(64) == resets % 64)
        before = env.state
        td = env.reset(out.set("_reset", mask))
        resets += 1
        after = env.state
        # the reset episodes restarted (cycle 0), the others are untouched
        assert (after.cycle[mask] == 0).all()
        assert torch.equal(after.pos[~mask], before.pos[~mask])
        decide = td["decision"].reshape(-1)
        assert decide[mask].all()
        want = compute_features(after, env.feature_set, env.server).normalized
        torch.testing.assert_close(td["observation"][decide], want[decide])
        if resets >= 5:
            break
    assert resets >= 5


@pytest.mark.parametrize("preset", ["limited", "full"])
def test_a_reset_of_no_rows_changes_nothing(preset):
    """A ``_reset`` mask with no row set (a caller resetting "the done ones" when none is done)
    returns the step's observation unchanged and leaves every episode where it was."""
    env = make_env(preset, num_envs=16, seed=0, mode="async")
    td, policy = env.reset(), RandomLegalPolicy(1)
    out = env.step(policy(td))["next"]
    kept, before = out.clone(), env.state
    none = torch.zeros(16, 1, dtype=torch.bool)
    td = env.reset(out.set("_reset", none))
    assert env.state.cycle.equal(before.cycle) and env.state.pos.equal(before.pos)
    for key in kept.keys(True, True):
        assert torch.equal(td.get(key), kept.get(key)), key


def test_reseeding_after_a_step_gives_the_seeds_starts():
    """Starts drawn by a step for its ended episodes are dropped by ``set_seed``."""
    env = make_env("limited", num_envs=16, seed=0, mode="async")
    td, policy = env.reset(), RandomLegalPolicy(1)
    while not td["done"].any():
        td = env.step(policy(td))["next"]
    env.set_seed(123)
    first = env.reset(td.set("_reset", td["done"].clone()))["observation"].clone()
    env.set_seed(123)
    again = env.reset(td.set("_reset", td["done"].clone()))["observation"]
    assert torch.equal(first, again)


def test_the_script_does_not_plan_for_the_agent():
    """Player 0 is the agent's: the scripted team never gives it an intent of its own (its
    passes reach the team through the option instead)."""
    from envs.hfo.behaviors.memory import Intent

    env = make_env("limited", num_envs=64, seed=2, mode="async")
    td, policy = env.reset(), RandomLegalPolicy(2)
    held = 0
    for _ in range(200):
        out = env.step(policy(td))["next"]
        assert (env.memory.intent[:, 0] == int(Intent.NONE)).all()
        held += int(out["has_ball"].sum())
        done = out["done"]
        td = env.reset(out.set("_reset", done.clone())) if done.any() else out
    assert held > 100  # the agent did hold the ball, and the script still left it alone


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_check_env_specs_cuda():
    check_env_specs(make_env("limited", num_envs=8, device="cuda"))


def place(env: HFOEnv, ball, players, ball_vel=None, body=None):
    """Put every episode of ``env`` in the same hand-built state."""
    B = env.num_envs
    state = WorldState.from_positions(
        torch.tensor([ball]).repeat(B, 1),
        torch.tensor([players]).repeat(B, 1, 1),
        env.config.num_offense,
        ball_vel=None if ball_vel is None else torch.tensor([ball_vel]).repeat(B, 1),
        body=None if body is None else torch.tensor([body]).repeat(B, 1),
    )
    env.sim.state = state
    env.memory = env.memory.reset(torch.ones(B, dtype=torch.bool))


def act(env: HFOEnv, action: int):
    td = TensorDict({"action": torch.full((env.num_envs,), action)}, batch_size=[env.num_envs])
    return env.step(td)["next"]


def test_shot_from_10m_at_an_empty_goal_scores():
    config = HFOConfig(num_offense=2, num_defense=0)
    env = HFOEnv(config, num_envs=200, seed=1)
    place(env, [42.6, 0.0], [[42.0, 0.0], [20.0, 10.0]], body=[0.0, 0.0])
    out = act(env, 0)  # SHOOT
    goals = (out["status"] == Status.GOAL).float().mean().item()
    assert goals >= 0.95
    assert (out["reward"][out["status"] == Status.GOAL] > 900).all()


def test_an_oblique_shot_past_the_goalie_goes_in():
    # from 12 m out on the right, the goalie on the far side: the shot takes the near side.
    # Targets 1 m behind the goal line (before env v3) crossed the line wide of the near post:
    # 46 % of these shots scored then.
    config = HFOConfig(num_offense=2, num_defense=1)
    env = HFOEnv(config, num_envs=200, seed=1)
    place(env, [44.6, 10.0], [[44.0, 10.0], [20.0, 10.0], [52.0, -4.0]])
    out = act(env, 0)  # SHOOT
    target = env._opt.target  # [B, 2]
    assert (target[:, 0] == config.server.goal_line_x).all() and (target[:, 1] > 0).all()
    assert (out["status"] == Status.GOAL).float().mean().item() >= 0.9


def test_pass_to_an_unmarked_teammate_15m_away_is_received():
    env = make_env("limited", num_envs=100, seed=2, teammates="target_man")
    # agent with the ball at (20, 0), teammate at (35, 0), defenders far away
    place(
        env,
        [20.6, 0.0],
        [[20.0, 0.0], [35.0, 0.0], [52.5, 0.0], [45.0, 30.0]],
        body=[0, 180, 180, 180],
    )
    out = act(env, 3)  # PASS0
    state = env.state
    mate_dist = (state.player_pos[:, 1] - state.ball_pos).norm(dim=-1)
    received = (mate_dist <= env.server.kickable_area) & (out["status"] == Status.IN_GAME)
    assert received.float().mean().item() >= 0.9


def test_to_ball_meets_a_rolling_ball_where_it_will_be():
    # a ball rolling across 5 m in front of the agent: TO_BALL goes to where the agent first
    # reaches it (env v4), in a median of 9 cycles here. Heading for where the ball was, as
    # before v4, the agent ran behind it and needed 19.
    config = HFOConfig(num_offense=2, num_defense=0)
    env = HFOEnv(config, num_envs=200, seed=8, off_ball_cycles=30, max_option_cycles=30)
    place(env, [20.0, 10.0], [[25.0, 0.0], [5.0, -30.0]], ball_vel=[0.0, -1.0], body=[180.0, 0.0])
    out = act(env, env.action_names.index("TO_BALL"))  # lasts until the agent has the ball
    assert out["has_ball"].float().mean().item() >= 0.95
    assert out["option", "cycles"].float().median().item() <= 12


def test_the_agents_pending_pass_names_its_receiver():
    """``agent_plan`` tells the team who the agent's pass is for while the kick is pending (the
    receiver then goes to the pass's aim); shots and dribbles name nobody."""
    from envs.hfo.actions import agent_has_ball, agent_plan, begin_options
    from envs.hfo.skills import intercept

    env = make_env("full", num_envs=1, seed=0)
    place(
        env,
        [20.5, 0.0],
        [[20.0, 0.0], [30, 5], [30, -8], [25, 9], [52.5, 0], [40, 0], [40, 5], [40, -5], [40, 10]],
    )
    state, server = env.state, env.server
    has_ball = agent_has_ball(state, server)
    icpt = intercept(state, server)
    for action in range(env.actions.num_on_ball):
        opt = begin_options(state, torch.tensor([action]), env.actions, server)
        plan = agent_plan(state, opt, env.actions, icpt, server, has_ball)
        assert plan.kicks.item()
        if action >= 3:  # PASS_i: teammate i by distance, offense index 1, 2 or 3
            assert plan.pass_to.item() == opt.receiver.item() == [3, 1, 2][action - 3]
            assert torch.equal(plan.kick_target, state.player_pos[:, plan.pass_to.item()])
        else:
            assert plan.pass_to.item() == -1


def test_short_dribble_keeps_the_ball():
    env = make_env("limited", num_envs=100, seed=3)
    place(
        env,
        [15.6, 0.0],
        [[15.0, 0.0], [10.0, 20.0], [52.5, 0.0], [45.0, -30.0]],
        body=[0, 0, 180, 180],
    )
    start = env.state.ball_pos.clone()
    out = act(env, 1)  # SHORT_DRIBBLE
    kept = out["has_ball"].reshape(-1) & (out["status"] == Status.IN_GAME)
    assert kept.float().mean().item() >= 0.9
    moved = (env.state.ball_pos - start).norm(dim=-1)[kept]
    assert (moved > 1.5).float().mean() > 0.9 and (moved < 6.0).all()


@pytest.mark.parametrize(
    ("name", "reference", "closer"),
    [
        ("TO_BALL", "ball", True),
        ("TO_GOAL", "goal", True),
        ("TO_TEAMMATE", "teammate", True),
        ("FROM_TEAMMATE", "teammate", False),
        ("TO_OPPONENT", "opponent", True),
        ("FROM_OPPONENT", "opponent", False),
    ],
)
def test_off_ball_moves_change_distance_the_right_way(name, reference, closer):
    env = make_env("limited", num_envs=50, seed=4, teammates="playmaker", illegal_action="raise")
    players = [[20.0, 0.0], [28.0, 8.0], [52.5, 0.0], [27.0, -6.0]]
    place(env, [10.0, 12.0], players, body=[90.0, 0.0, 180.0, 180.0])

    def reference_point(state):
        return {
            "ball": state.ball_pos,
            "goal": torch.tensor([52.5, 0.0]).expand(env.num_envs, 2),
            "teammate": state.player_pos[:, 1],
            "opponent": state.player_pos[:, 3],
        }[reference]

    # the agent's own displacement along the direction to the reference where it started (the
    # reference may move too: a marking defender follows the agent)
    me = env.state.player_pos[:, 0].clone()
    towards = reference_point(env.state) - me
    towards = towards / towards.norm(dim=-1, keepdim=True)
    act(env, env.action_names.index(name))
    along = ((env.state.player_pos[:, 0] - me) * towards).sum(-1)
    assert ((along > 0.5) if closer else (along < -0.5)).float().mean().item() > 0.9


def test_stay_keeps_the_agent_in_place():
    env = make_env("limited", num_envs=10, seed=5)
    place(env, [10.0, 12.0], [[20.0, 0.0], [28.0, 8.0], [52.5, 0.0], [27.0, -6.0]])
    start = env.state.player_pos[:, 0].clone()
    act(env, env.action_names.index("STAY"))
    assert (env.state.player_pos[:, 0] - start).norm(dim=-1).max().item() < 0.05


def test_mask_is_on_ball_with_the_ball_and_off_ball_without():
    env = make_env("full", num_envs=4, seed=6)
    place(
        env,
        [20.5, 0.0],
        [[20.0, 0.0], [30, 5], [30, -5], [25, 10], [52.5, 0], [40, 0], [40, 5], [40, -5], [40, 10]],
    )
    mask = env.legal_mask()
    assert mask[:, :6].all() and not mask[:, 6:].any()
    place(
        env,
        [10.5, 0.0],
        [[20.0, 0.0], [30, 5], [30, -5], [25, 10], [52.5, 0], [40, 0], [40, 5], [40, -5], [40, 10]],
    )
    mask = env.legal_mask()
    assert not mask[:, :6].any() and mask[:, 6:].all()


def test_illegal_action_raises_or_falls_back():
    env = make_env("limited", num_envs=4, seed=7)
    place(env, [10.0, 12.0], [[20.0, 0.0], [28.0, 8.0], [52.5, 0.0], [27.0, -6.0]])
    with pytest.raises(ValueError, match="illegal actions in episodes"):
        act(env, 0)  # SHOOT without the ball
    env = make_env("limited", num_envs=4, seed=7, illegal_action="fallback")
    place(env, [10.0, 12.0], [[20.0, 0.0], [28.0, 8.0], [52.5, 0.0], [27.0, -6.0]])
    start = env.state.player_pos[:, 0].clone()
    out = act(env, 0)
    assert out["illegal_action"].all()
    assert (env.state.player_pos[:, 0] - start).norm(
        dim=-1
    ).max().item() < 0.05  # fell back to STAY


def test_rewards_count_cycles_and_the_end():
    env = make_env("limited", num_envs=64, seed=8)
    td = env.reset()
    policy = RandomLegalPolicy(0)
    for _ in range(30):
        out = env.step(policy(td))["next"]
        cycles = out["cycles"].reshape(-1).float()
        reward = out["reward"].reshape(-1)
        status = out["status"]
        ended = out["done"].reshape(-1) & (cycles > 0)
        expected = -cycles + torch.where(
            ended, torch.where(status == Status.GOAL, 1000.0, -1000.0), 0.0
        )
        assert torch.equal(reward, expected)
        done = out["done"]
        td = env.reset(out.set("_reset", done.clone())) if done.any() else out


def test_collector_keeps_types_and_statuses_consistent_across_resets():
    types = torch.tensor([0, 3, 6, 1, 5, 2, 4, 0])
    env = make_env("limited", num_envs=8, seed=9, teammate_types=types)
    collector = Collector(env, RandomLegalPolicy(1), frames_per_batch=8 * 40, total_frames=8 * 80)
    resets_seen = 0
    for batch in collector:
        assert torch.equal(batch["teammate_type"], types[:, None].expand(8, 40))
        assert torch.equal(batch["next", "teammate_type"], types[:, None].expand(8, 40))
        done = batch["next", "done"].squeeze(-1)
        status = batch["next", "status"]
        assert torch.equal(done, status != Status.IN_GAME)
        assert (batch["status"] == Status.IN_GAME).all()  # every decision starts in game
        resets_seen += int(done.sum())
    collector.shutdown()
    assert resets_seen > 5


@pytest.fixture(scope="module")
def sanity_rates():
    from envs.hfo.tools.sanity import scoring_rates

    return scoring_rates("limited", episodes=700, seed=0)


def test_heuristic_agent_beats_random_actions(sanity_rates):
    rates = sanity_rates
    assert 0.0 < rates["random"]["goal"] < rates["heuristic"]["goal"] < 0.6
    assert 0.0 <= rates["down_one"]["goal"] < 0.6
    assert 0.0 < rates["scripted_team"]["goal"] < 0.8
    for policy in ("random", "heuristic"):
        assert 5 < rates[policy]["decisions_per_episode"] < 60


def test_random_legal_policy_is_uniform_over_the_legal_actions():
    mask = torch.zeros(20_000, 11, dtype=torch.bool)
    mask[:10_000, :4] = True  # on the ball: the 4 on-ball actions
    mask[10_000:, 4:] = True  # off it: the 7 moves
    action = RandomLegalPolicy(0)(TensorDict({"action_mask": mask}, batch_size=[20_000]))["action"]
    assert mask.gather(1, action[:, None]).all()
    on = torch.bincount(action[:10_000], minlength=11)[:4] / 10_000
    off = torch.bincount(action[10_000:], minlength=11)[4:] / 10_000
    assert (on - 1 / 4).abs().max() < 0.02 and (off - 1 / 7).abs().max() < 0.02


def test_random_legal_policy_draws_only_where_a_decision_is_asked_for():
    mask = torch.zeros(4_000, 11, dtype=torch.bool)
    mask[:, 4:] = True  # the 7 off-ball moves
    decision = (torch.arange(4_000) % 2 == 0)[:, None]
    td = TensorDict({"action_mask": mask, "decision": decision}, batch_size=[4_000])
    action = RandomLegalPolicy(0)(td)["action"]
    deciding = decision[:, 0]
    assert (action[~deciding] == 0).all()
    assert (action[deciding] >= 4).all()
    counts = torch.bincount(action[deciding], minlength=11)[4:] / deciding.sum()
    assert (counts - 1 / 7).abs().max() < 0.03


def test_restarts_come_from_a_pool_drawn_ahead_and_never_repeat():
    env = make_env("limited", num_envs=8, seed=3)
    pool = env._starts
    first, first_features = pool.take(5)
    second, _ = pool.take(5)
    assert pool.states.batch_size == pool.block  # one draw of a block
    assert not torch.isclose(first.ball_pos[:, None], second.ball_pos[None]).all(-1).any()
    from envs.hfo.features import compute_features

    torch.testing.assert_close(
        first_features[0], compute_features(first, env.feature_set).normalized
    )
    big, _ = pool.take(pool.block + 3)  # more than a block: one draw of that many
    assert big.batch_size == pool.block + 3 and pool.states.batch_size == pool.block + 3
    env.set_seed(3)
    assert pool.states is None  # a reseed forgets the starts drawn from the old stream
