"""Fitted Q Iteration reaches the known optimum of small (S)MDPs with both Q heads."""

from dataclasses import replace

import pytest
import torch

from plastic_torch import fqi
from plastic_torch.fqi import (
    FQIConfig,
    Transitions,
    bellman_targets,
    fitted_q_iteration,
    states_to_evaluate,
)
from plastic_torch.q_function import QConfig
from plastic_torch.tile_coding import TileCodingConfig

# An MDP: outcomes[(s, a)] = [(count, next_state, reward, tau, terminal), ...]; the counts are the
# sample multiplicities, so the data's empirical transition probabilities are exactly count / sum.

# Tiles of width 0.25 and states 0.5 apart: no two states share a tile, so the linear head can
# represent any Q table exactly.
EXACT_TILES = TileCodingConfig(tiles_per_dim=8, num_tilings=8, table_size=2**16)


def encode(states: torch.Tensor, num_states: int) -> torch.Tensor:
    """State i -> one feature -1 + 2 i / (num_states - 1) (well separated for the tiles)."""
    return (-1.0 + 2.0 * states.float() / (num_states - 1))[:, None]  # [N, 1]


def value_iteration(outcomes, legal, num_states, gamma, use_tau=True, sweeps=1000):
    """Exact Q* of the empirical SMDP; ``legal[s]`` lists the actions legal in state s."""
    q = {key: 0.0 for key in outcomes}
    for _ in range(sweeps):
        v = [max((q[(s, a)] for a in legal[s]), default=0.0) for s in range(num_states)]
        new = {}
        for (s, a), outs in outcomes.items():
            total = sum(c for c, *_ in outs)
            new[(s, a)] = sum(
                c / total * (r + gamma ** (t if use_tau else 1) * (0.0 if end else v[s2]))
                for c, s2, r, t, end in outs
            )
        q = new
    return q


def transitions(outcomes, legal, num_states, num_actions) -> Transitions:
    rows = [(s, a, *o[1:]) for (s, a), outs in outcomes.items() for o in outs for _ in range(o[0])]
    s, a, s2, r, tau, done = (torch.tensor(col) for col in zip(*rows, strict=True))
    mask = torch.zeros(num_states, num_actions, dtype=torch.bool)
    for i, acts in enumerate(legal):
        mask[i, list(acts)] = True
    legal_next = mask[s2] | done.bool()[:, None]  # after a terminal: anything, done must stop it
    return Transitions(
        state=encode(s, num_states),
        action=a.long(),
        reward=r.float(),
        next_state=encode(s2, num_states),
        tau=tau,
        done=done.bool(),
        legal_next=legal_next,
    )


def greedy(q_table, legal):
    return [max(acts, key=lambda a: q_table[(s, a)]) for s, acts in enumerate(legal) if acts]


def check_solution(q, outcomes, legal, num_states, gamma, rtol):
    exact = value_iteration(outcomes, legal, num_states, gamma)
    atol = rtol * max(abs(v) for v in exact.values())
    states = torch.arange(num_states)
    with torch.no_grad():
        learnt = q.q_values(encode(states, num_states))  # [S, A]
    for (s, a), value in exact.items():
        assert float(learnt[s, a]) == pytest.approx(value, abs=atol), (s, a)
    learnt_table = {(s, a): float(learnt[s, a]) for (s, a) in exact}
    assert greedy(learnt_table, legal) == greedy(exact, legal)


def chain(slip: bool):
    """States 0..4, 4 the terminal goal (+1 on entering); actions left 0, right 1."""
    outcomes = {}
    for s in range(4):
        left = max(s - 1, 0)
        outcomes[(s, 0)] = [(4, left, 0.0, 1, False)]
        # right: with slip 70 % forward, 20 % stays, 10 % back; without, always forward
        moves = [(7, s + 1), (2, s), (1, max(s - 1, 0))] if slip else [(4, s + 1)]
        outcomes[(s, 1)] = [(c, s2, float(s2 == 4), 1, s2 == 4) for c, s2 in moves]
    legal = [(0, 1)] * 4 + [()]
    return outcomes, legal


def options_chain():
    """States 0..4 (4 the goal, +10 on entering); walk (0): +1 state in 1 cycle, reward -1;
    bus (1): +2 states in 3 cycles, reward -1, illegal in state 3."""
    outcomes = {}
    for s in range(4):
        for a, hop, tau in ((0, 1, 1), (1, 2, 3)):
            if a == 1 and s == 3:
                continue
            s2 = min(s + hop, 4)
            outcomes[(s, a)] = [(3, s2, -1.0 + 10.0 * (s2 == 4), tau, s2 == 4)]
    legal = [(0, 1), (0, 1), (0, 1), (0,), ()]
    return outcomes, legal


LINEAR = QConfig(head="linear", tile_coding=EXACT_TILES)
MLP = QConfig(head="mlp", hidden_sizes=(32, 32), value_scale=10.0)  # learns Q / 10
# Per head: the Q config, FQI settings, and the tolerance on Q relative to the largest |Q*|.
# With full batches the (visit-normalised) CMAC step moves each Q(s, a) half way to the mean of
# its samples' targets, the expected backup, so it gets the values to float precision; Adam on
# an MLP only gets close, hence the looser tolerance.
HEADS = {
    "linear": (LINEAR, {"lr": 0.5, "epochs": 8}, 1e-3),
    "mlp": (MLP, {"lr": 3e-3, "epochs": 60}, 0.03),
}


def run(outcomes, legal, head, gamma, iterations, init_value=0.0):
    q_config, fqi_kwargs, rtol = HEADS[head]
    data = transitions(outcomes, legal, 5, 2)
    q_config = replace(q_config, init_value=init_value)
    cfg = FQIConfig(
        iterations=iterations,
        gamma=gamma,
        batch_size=len(data),
        progress=False,
        **fqi_kwargs,
    )
    q, history = fitted_q_iteration(data, q_config, cfg)
    return q, history, rtol


@pytest.mark.parametrize("head", ["linear", "mlp"])
def test_deterministic_chain_reaches_optimal_values_and_policy(head):
    outcomes, legal = chain(slip=False)
    q, history, rtol = run(outcomes, legal, head, gamma=0.9, iterations=25)
    check_solution(q, outcomes, legal, 5, 0.9, rtol)
    assert history[-1]["bellman_residual"] < history[0]["bellman_residual"]


@pytest.mark.parametrize("head", ["linear", "mlp"])
def test_stochastic_chain_reaches_expected_values(head):
    outcomes, legal = chain(slip=True)
    q, _, rtol = run(outcomes, legal, head, gamma=0.9, iterations=40)
    check_solution(q, outcomes, legal, 5, 0.9, rtol)


@pytest.mark.parametrize("head", ["linear", "mlp"])
def test_multi_cycle_options_are_discounted_by_gamma_to_the_tau(head):
    outcomes, legal = options_chain()
    gamma = 0.8
    # The test can tell: discounting once per decision instead would prefer the bus in state 0.
    ignoring_tau = value_iteration(outcomes, legal, 5, gamma, use_tau=False)
    assert greedy(ignoring_tau, legal) != greedy(value_iteration(outcomes, legal, 5, gamma), legal)
    # A high initial value makes the untrained Q of the illegal bus in state 3, and of the
    # terminal goal, attractive unless the legal mask and the terminal flag are respected.
    q, _, rtol = run(outcomes, legal, head, gamma=gamma, iterations=30, init_value=50.0)
    check_solution(q, outcomes, legal, 5, gamma, rtol)


def test_summed_cmac_steps_that_overshoot_are_reported_as_divergence():
    outcomes, legal = chain(slip=True)
    data = transitions(outcomes, legal, 5, 2)
    # 10 samples per (s, a) summed at lr 1: each step multiplies the error by -9.
    q_config = replace(LINEAR, visit_normalized=False)
    cfg = FQIConfig(iterations=40, epochs=8, batch_size=len(data), lr=1.0, progress=False)
    with pytest.raises(RuntimeError, match="diverged"):
        fitted_q_iteration(data, q_config, cfg)


def test_bellman_targets_on_hand_made_inputs():
    q_next = torch.tensor([[1.0, 5.0, 3.0], [2.0, -1.0, 0.0], [4.0, 4.0, 4.0], [7.0, 8.0, 9.0]])
    legal = torch.tensor([[1, 0, 1], [0, 1, 0], [1, 1, 1], [0, 0, 0]], dtype=torch.bool)
    done = torch.tensor([False, False, True, False])
    reward = torch.tensor([1.0, 0.0, 2.0, -1.0])
    tau = torch.tensor([1, 2, 1, 3])
    y = bellman_targets(q_next, reward, tau, done, legal, gamma=0.5)
    # illegal 5 ignored; 0.5**2 * -1; terminal: no bootstrap; nothing legal: no bootstrap.
    assert y.tolist() == [1.0 + 0.5 * 3.0, -0.25, 2.0, -1.0]


def test_history_tensorboard_and_seeded_reproducibility(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    outcomes, legal = chain(slip=True)
    data = transitions(outcomes, legal, 5, 2)
    cfg = FQIConfig(iterations=3, batch_size=8, lr=0.1, gamma=0.9, progress=False, probe_size=4)
    writer = SummaryWriter(tmp_path)
    q, history = fitted_q_iteration(data, QConfig(tile_coding=EXACT_TILES), cfg, writer=writer)
    writer.close()
    assert [h["iteration"] for h in history] == [0, 1, 2]
    events = EventAccumulator(str(tmp_path))
    events.Reload()
    for tag in ("fqi/bellman_residual", "fqi/mean_q", "fqi/probe_value"):
        logged = events.Scalars(tag)
        assert [e.step for e in logged] == [0, 1, 2]
        key = tag.split("/")[1]
        assert logged[-1].value == pytest.approx(history[-1][key], rel=1e-6)
    again, _ = fitted_q_iteration(data, QConfig(tile_coding=EXACT_TILES), cfg)
    assert torch.equal(q.weight, again.weight)


def test_probe_value_is_the_greedy_value_of_the_probe_states():
    outcomes, legal = chain(slip=False)
    data = transitions(outcomes, legal, 5, 2)
    probes = encode(torch.tensor([0, 3]), 5)
    cfg = FQIConfig(iterations=25, batch_size=8, lr=0.2, epochs=4, gamma=0.9, progress=False)
    _, history = fitted_q_iteration(
        data, QConfig(tile_coding=EXACT_TILES), cfg, probe_states=probes
    )
    assert history[-1]["probe_value"] == pytest.approx((0.9**3 + 1.0) / 2, abs=1e-3)


def test_bad_data_and_configs_raise_errors_naming_the_field():
    outcomes, legal = chain(slip=False)
    data = transitions(outcomes, legal, 5, 2)
    data.tau = data.tau[:-1]
    with pytest.raises(ValueError, match=r"Transitions\.tau"):
        fitted_q_iteration(data, QConfig(), FQIConfig(progress=False))
    with pytest.raises(ValueError, match="gamma"):
        FQIConfig(gamma=1.5)
    with pytest.raises(ValueError, match="batch_size"):
        FQIConfig(batch_size=0)
    with pytest.raises(ValueError, match="itarations"):
        FQIConfig.from_dict({"itarations": 3})
    good = transitions(outcomes, legal, 5, 2)
    with pytest.raises(ValueError, match="3 actions"):
        fitted_q_iteration(good, QConfig().build(1, 3), FQIConfig(progress=False))


def four_samples(state: torch.Tensor, next_state: torch.Tensor) -> Transitions:
    """Four samples of these states and next states [4, F]; sample 2 ends its episode."""
    return Transitions(
        state=state,
        action=torch.zeros(4, dtype=torch.int64),
        reward=torch.zeros(4),
        next_state=next_state,
        tau=torch.ones(4),
        done=torch.tensor([False, False, True, False]),
        legal_next=torch.ones(4, 2, dtype=torch.bool),
    )


def test_next_states_are_looked_up_among_the_stored_states_by_value():
    # s' of sample 0 is sample 1's state, s' of sample 1 is new, sample 2 is terminal (its s'
    # is never needed), s' of sample 3 equals sample 0's state (and the new s' of sample 1)
    state = torch.tensor([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]])
    next_state = torch.tensor([[0.3, 0.4], [0.9, 1.0], [0.3, 0.4], [0.1, 0.2]])
    data = four_samples(state, next_state)  # sample 2 is terminal
    extra, next_row = states_to_evaluate(data)
    assert extra.tolist() == [1]
    assert next_row.tolist() == [1, 4, 0, 0]
    rows = torch.cat([state, next_state[extra]])
    live = ~data.done
    assert torch.equal(rows[next_row][live], next_state[live])


def test_next_states_are_matched_exactly_when_every_hash_collides(monkeypatch):
    # with one hash for every row the lookup must still decide by the rows themselves; -0.0
    # equals 0.0, as it does for the features
    state = torch.tensor([[0.0, 0.2], [0.3, 0.4], [0.5, 0.6], [0.7, 0.8]])
    next_state = torch.tensor([[0.3, 0.4], [0.9, 1.0], [0.3, 0.4], [-0.0, 0.2]])
    data = four_samples(state, next_state)  # sample 2 is terminal
    expected = states_to_evaluate(data)
    assert expected[0].tolist() == [1] and expected[1].tolist() == [1, 4, 0, 0]
    monkeypatch.setattr(fqi, "_row_hash", lambda rows: torch.zeros(rows.shape[0], dtype=torch.long))
    extra, next_row = states_to_evaluate(data)
    assert extra.tolist() == [1]
    assert next_row.tolist() == [1, 4, 0, 0]


def test_shared_next_states_give_the_values_of_evaluating_every_next_state():
    # a chain of states, each s' the next sample's s: the residual FQI reports from the shared
    # rows equals the one computed from Q evaluated on every s' directly
    g = torch.Generator().manual_seed(0)
    n = 512
    cells = torch.randint(0, 40, (n + 1, 3), generator=g).float() / 20 - 1  # [N + 1, 3]
    data = Transitions(
        state=cells[:-1],
        action=torch.randint(0, 3, (n,), generator=g),
        reward=torch.randn(n, generator=g),
        next_state=cells[1:],
        tau=torch.ones(n),
        done=torch.rand(n, generator=g) < 0.1,
        legal_next=torch.ones(n, 3, dtype=torch.bool),
    )
    config = FQIConfig(iterations=3, batch_size=64, progress=False, probe_size=0)
    _, history = fitted_q_iteration(data, QConfig(tile_coding=EXACT_TILES), config)
    extra, _ = states_to_evaluate(data)
    assert extra.numel() <= 1  # only the last s' can be new
    # the last iteration's targets, from Q evaluated on every s' directly
    q_prev, _ = fitted_q_iteration(
        data, QConfig(tile_coding=EXACT_TILES), replace(config, iterations=2)
    )
    y = bellman_targets(
        q_prev.q_values(data.next_state), data.reward, data.tau, data.done, data.legal_next, 0.99
    )
    q_sa = q_prev.q_values(data.state).gather(1, data.action[:, None]).squeeze(1)
    residual = float((y - q_sa).square().mean().sqrt())
    assert history[2]["bellman_residual"] == pytest.approx(residual, rel=1e-6)
