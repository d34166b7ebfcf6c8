"""Q heads: the CMAC sum and update rule, the MLP head, config and rebuild from a spec."""

import pickle

import pytest
import torch

from plastic_torch.q_function import (
    MLPQ,
    QConfig,
    QFunction,
    TileCodedQ,
    Workspace,
    cmac_update,
)
from plastic_torch.tile_coding import TileCodingConfig

SMALL_TILES = TileCodingConfig(tiles_per_dim=4, num_tilings=8, table_size=2**14)


def linear_q(num_features=3, num_actions=4, **kwargs) -> TileCodedQ:
    q = QConfig(head="linear", tile_coding=SMALL_TILES, **kwargs).build(num_features, num_actions)
    assert isinstance(q, TileCodedQ)
    return q


def random_states(n, f, seed=0):
    return torch.rand(n, f, generator=torch.Generator().manual_seed(seed)) * 2 - 1


def test_q_is_the_sum_of_the_active_tile_weights():
    q = linear_q()
    q.weight.data = torch.randn(q.weight.shape, generator=torch.Generator().manual_seed(0))
    x = random_states(10, 3)
    tiles = q.coder(x)  # [B, n]
    expected = q.weight[tiles].sum(dim=1)  # [B, A]
    torch.testing.assert_close(q.q_values(x), expected)
    assert q.q_values(x).shape == (10, 4)


def test_one_step_with_lr_1_reaches_the_target_split_uniformly():
    q = linear_q()
    x = random_states(1, 3)
    before = q.weight.clone()
    q.fit_step(x, torch.tensor([2]), torch.tensor([8.0]), lr=1.0)
    values = q.q_values(x)[0]
    assert float(values[2]) == pytest.approx(8.0, abs=1e-5)
    assert values[[0, 1, 3]].abs().max() == 0  # other actions untouched
    change = q.weight - before
    tiles = q.coder(x)[0]
    n = q.num_active
    assert torch.allclose(change[tiles, 2], torch.full((n,), 8.0 / n))
    assert int((change != 0).sum()) == n


def test_repeated_samples_in_a_batch_accumulate():
    q = linear_q(visit_normalized=False)
    x = random_states(1, 3).repeat(2, 1)  # the same state twice
    q.fit_step(x, torch.tensor([1, 1]), torch.tensor([4.0, 4.0]), lr=0.25)
    # Two simultaneous steps of 0.25 each: 0.5 of the error (lost updates would give 0.25).
    assert float(q.q_values(x[:1])[0, 1]) == pytest.approx(2.0, abs=1e-5)


def test_visit_normalized_averages_instead_of_summing():
    q = linear_q()  # the default
    x = random_states(1, 3).repeat(4, 1)
    q.fit_step(x, torch.zeros(4, dtype=torch.long), torch.tensor([1.0, 2.0, 3.0, 6.0]), lr=1.0)
    assert float(q.q_values(x[:1])[0, 0]) == pytest.approx(3.0, abs=1e-5)  # the mean target


@pytest.mark.parametrize("batch", [3, 600])  # 3 x 8 entries: the gather path; 600 x 8: dense
def test_visit_normalized_update_is_the_mean_of_the_samples_steps(batch):
    """Each weight moves by the mean of the steps of the batch samples whose tiles include it."""
    table_size, num_actions, n = 64, 3, 8
    g = torch.Generator().manual_seed(1)
    weight = torch.randn(table_size, num_actions, generator=g)
    tiles = torch.randint(0, table_size, (batch, n), generator=g)
    actions = torch.randint(0, num_actions, (batch,), generator=g)
    targets = torch.randn(batch, generator=g) * 10
    q_sa = weight[tiles, actions[:, None]].sum(dim=1)  # [B]
    steps = 0.3 / n * (targets - q_sa)  # [B]
    total = torch.zeros(table_size, num_actions, dtype=torch.float64)
    visits = torch.zeros(table_size, num_actions, dtype=torch.float64)
    for b in range(batch):  # one sample at a time, a tile listed twice counts twice
        for tile in tiles[b].tolist():
            total[tile, actions[b]] += float(steps[b])
            visits[tile, actions[b]] += 1
    expected = weight.double() + total / visits.clamp(min=1)
    cmac_update(weight, tiles, actions, targets, 0.3, visit_normalized=True)
    torch.testing.assert_close(weight.double(), expected, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("visit_normalized", [False, True])
def test_a_reused_workspace_gives_the_steps_of_fresh_temporaries(visit_normalized):
    """Steps of changing batch sizes (both paths of the normalised step) through one workspace
    leave the weights a fresh-temporaries run leaves, bit for bit; pickling drops its buffers."""
    g = torch.Generator().manual_seed(2)
    fresh = torch.randn(64, 3, generator=g)
    reused, workspace = fresh.clone(), Workspace()
    for batch in (600, 3, 600, 1, 40):  # 600 x 8 entries: dense; 3, 1, 40 x 8: gather
        tiles = torch.randint(0, 64, (batch, 8), generator=g, dtype=torch.int32)
        actions = torch.randint(0, 3, (batch,), generator=g)
        targets = torch.randn(batch, generator=g) * 10
        a = cmac_update(fresh, tiles, actions, targets, 0.3, visit_normalized)
        b = cmac_update(reused, tiles, actions, targets, 0.3, visit_normalized, workspace)
        assert torch.equal(a, b)
        assert torch.equal(fresh, reused)
    assert pickle.loads(pickle.dumps(workspace))._buffers == {}
    assert workspace._buffers  # the original keeps them


def test_cmac_update_returns_errors_before_the_step():
    weight = torch.zeros(10, 2)
    delta = cmac_update(weight, torch.tensor([[1, 2]]), torch.tensor([0]), torch.tensor([3.0]), 0.5)
    assert delta.tolist() == [3.0]
    assert weight[:, 0].tolist() == [0, 0.75, 0.75, 0, 0, 0, 0, 0, 0, 0]


@pytest.mark.parametrize("head", ["linear", "mlp"])
def test_every_head_starts_at_init_value(head):
    q = QConfig(head=head, tile_coding=SMALL_TILES, init_value=-2.5).build(3, 5)
    torch.testing.assert_close(q.q_values(random_states(7, 3)), torch.full((7, 5), -2.5))


def test_mlp_head_learns_a_regression_with_adam():
    q = QConfig(head="mlp", hidden_sizes=(32, 32), lr=1e-2, value_scale=10.0).build(2, 3)
    assert isinstance(q, MLPQ)
    x = random_states(64, 2)
    a = torch.arange(64) % 3
    y = 10.0 * x[:, 0] - 5.0 * x[:, 1] * (a == 1)
    first = float(q.fit_step(x, a, y))
    for _ in range(400):
        last = float(q.fit_step(x, a, y))
    assert first > 5.0
    assert last < 0.05 * first


@pytest.mark.parametrize("head", ["linear", "mlp"])
def test_spec_and_state_dict_rebuild_the_same_function(head, tmp_path):
    q = QConfig(head=head, tile_coding=SMALL_TILES, hidden_sizes=(8,)).build(3, 4)
    x = random_states(20, 3)
    q.fit_step(x, torch.arange(20) % 4, torch.randn(20, generator=torch.Generator()), lr=0.3)
    torch.save(q.state_dict(), tmp_path / "q.pt")
    spec = q.spec()
    rebuilt = QFunction.from_spec(spec)
    rebuilt.load_state_dict(torch.load(tmp_path / "q.pt", weights_only=True))
    assert type(rebuilt) is type(q) and rebuilt.config == q.config
    assert torch.equal(rebuilt.q_values(x), q.q_values(x))


def test_greedy_actions_respect_the_legal_mask():
    q = linear_q(num_actions=3)
    x = random_states(2, 3)
    for a, target in ((0, 5.0), (1, 3.0), (2, 1.0)):
        q.fit_step(x, torch.full((2,), a), torch.full((2,), target), lr=0.5)
    assert q.greedy_actions(x).tolist() == [0, 0]
    legal = torch.tensor([[False, True, True], [False, False, True]])
    assert q.greedy_actions(x, legal).tolist() == [1, 2]


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="head"):
        QConfig(head="tree")
    with pytest.raises(ValueError, match="value_scale"):
        QConfig(value_scale=0.0)
    with pytest.raises(ValueError, match="hidden"):
        QConfig.from_dict({"hidden": [4]})
    with pytest.raises(ValueError, match="actions must lie"):
        linear_q().fit_step(random_states(1, 3), torch.tensor([9]), torch.tensor([0.0]))
    cfg = QConfig(head="mlp", hidden_sizes=[4, 4], tile_coding={"num_tilings": 2})
    assert QConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.default_lr == 1e-3 and QConfig().default_lr == 0.1
