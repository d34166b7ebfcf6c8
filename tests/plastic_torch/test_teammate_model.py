"""Nearest-neighbour teammate model: neighbours, prediction, likelihood, capacity, save/load."""

import math

import pytest
import torch

from plastic_torch.teammate_model import (
    MIN_GROUP,
    NearestNeighborModel,
    TeammateModelConfig,
    row_min,
    wrap_degrees,
)

IS_ANGLE = [False, False, True]  # one teammate: x (m), y (m), body angle (deg)


def random_model(m=500, d=4, seed=0, **config) -> NearestNeighborModel:
    g = torch.Generator().manual_seed(seed)
    s = torch.randn(m, d, generator=g)
    before = torch.randn(m, 3, generator=g) * torch.tensor([20.0, 20.0, 100.0])
    after = before + torch.randn(m, 3, generator=g) * torch.tensor([1.0, 1.0, 30.0])
    return NearestNeighborModel(d, IS_ANGLE, TeammateModelConfig(**config)).fit(s, before, after)


def queries(b=64, d=4, seed=1):
    return torch.randn(b, d, generator=torch.Generator().manual_seed(seed))


@pytest.mark.parametrize("cols", [1, MIN_GROUP - 1, MIN_GROUP, 3 * MIN_GROUP, 3 * MIN_GROUP + 37])
def test_row_min_is_min_over_rows_bit_for_bit(cols):
    """Values and first-occurrence indices as ``min(dim=1)`` gives them: coarse values tie
    often, within a group, across groups and between the groups and the tail columns."""
    g = torch.Generator().manual_seed(cols)
    scores = torch.round(torch.randn(40, cols, generator=g) * 2) / 2  # many ties
    scores[0] = 3.0  # a whole row of ties: index 0
    scores[1, -1] = -50.0  # the minimum in the last column (the tail, when there is one)
    if cols > MIN_GROUP:
        scores[2, [5, MIN_GROUP + 5, cols - 1]] = -60.0  # ties across groups and the tail
        scores[3, [MIN_GROUP + 7, MIN_GROUP + 3]] = -70.0  # the earlier of two in one group
    scores[4, :] = float("inf")
    scores[4, cols // 2] = 1e30
    for view in (scores, scores[:, : max(1, cols - 1)]):  # a strided view too
        low, index = row_min(view)
        expected = view.min(dim=1)
        assert torch.equal(low, expected.values)
        assert torch.equal(index, expected.indices)


@pytest.mark.parametrize("mode", ["donot_use_mm_for_euclid_dist", "use_mm_for_euclid_dist"])
def test_nearest_matches_a_brute_force_loop(mode):
    model = random_model(chunk_size=37, compute_mode=mode)
    s = queries()
    index, dist = model.nearest(s)
    stored = model.states.tolist()
    for i, q in enumerate(s.tolist()):
        d = [math.dist(q, row) for row in stored]
        best = min(range(len(d)), key=d.__getitem__)
        assert int(index[i]) == best
        assert float(dist[i]) == pytest.approx(d[best], rel=1e-5)


@pytest.mark.parametrize("chunk", [1, 7, 128, 499, 500, 10_000])
def test_chunked_search_equals_one_big_cdist(chunk):
    model = random_model(chunk_size=chunk)
    s = queries(b=100)
    full = torch.cdist(s, model.states, compute_mode="donot_use_mm_for_euclid_dist")  # [B, M]
    dist, index = full.min(dim=1)
    got_index, got_dist = model.nearest(s)
    assert torch.equal(got_index, index)
    assert torch.equal(got_dist, dist)


@pytest.mark.parametrize("mode", ["donot_use_mm_for_euclid_dist", "use_mm_for_euclid_dist"])
@pytest.mark.parametrize("chunk", [1, 3])
def test_ties_go_to_the_lowest_index_across_chunks(mode, chunk):
    s = torch.tensor([[0.0], [1.0], [0.0], [1.0]])
    model = NearestNeighborModel(
        1, IS_ANGLE, TeammateModelConfig(chunk_size=chunk, compute_mode=mode)
    )
    model.fit(s, torch.zeros(4, 3), torch.zeros(4, 3))
    assert model.nearest(torch.tensor([[0.1], [0.9]]))[0].tolist() == [0, 1]


def test_the_matmul_search_follows_a_new_or_loaded_store():
    """The augmented store is cached; a refit or a loaded state_dict replaces it."""
    config = TeammateModelConfig(compute_mode="use_mm_for_euclid_dist")
    model = NearestNeighborModel(1, IS_ANGLE, config)
    zeros = torch.zeros(2, 3)
    model.fit(torch.tensor([[0.0], [10.0]]), zeros, zeros)
    assert model.nearest(torch.tensor([[9.0]]))[0].tolist() == [1]
    model.fit(torch.tensor([[10.0], [0.0]]), zeros, zeros)
    assert model.nearest(torch.tensor([[9.0]]))[0].tolist() == [0]
    other = NearestNeighborModel(1, IS_ANGLE, config).fit(
        torch.tensor([[0.0], [8.0]]), zeros, zeros
    )
    model.load_state_dict(other.state_dict())  # copied into the same buffers
    index, dist = model.nearest(torch.tensor([[9.0]]))
    assert index.tolist() == [1] and dist.tolist() == [1.0]  # the distance is exact


def test_likelihood_by_hand_with_an_angle_wrapping_across_180():
    # Stored: state 0 -> teammate moved +1 m in x, turned 170 -> -170 deg (i.e. +20 deg);
    # state 10 -> a far transition that must not be chosen.
    s = torch.tensor([[0.0], [10.0]])
    before = torch.tensor([[0.0, 0.0, 170.0], [0.0, 0.0, 0.0]])
    after = torch.tensor([[1.0, 0.0, -170.0], [-9.0, 9.0, 90.0]])
    config = TeammateModelConfig(prediction="displacement")
    model = NearestNeighborModel(1, IS_ANGLE, config).fit(s, before, after)
    x = torch.tensor([[10.0, 5.0, 170.0]])
    x_next = torch.tensor([[12.0, 5.0, -175.0]])
    # prediction: (11, 5, 190 -> -170); error: (1, 0, -175 - (-170) = -5 deg)
    torch.testing.assert_close(
        model.predict(torch.tensor([[0.2]]), x), torch.tensor([[11.0, 5.0, -170.0]])
    )
    expected = math.exp(-0.5 * ((1 / 4.0) ** 2 + (5 / 40.0) ** 2))
    p = model.likelihood(torch.tensor([[0.2]]), x, x_next)
    assert float(p[0]) == pytest.approx(expected, rel=1e-6)
    # Without the wrap the angle error would be 355 deg and P about 1e-17.
    assert float(p[0]) > 0.9


def test_likelihood_is_one_for_a_perfect_prediction_and_lies_in_0_1():
    model = random_model()
    s = queries()
    x = torch.randn(64, 3) * 10
    x_hat = model.predict(s, x)
    assert torch.allclose(model.likelihood(s, x, x_hat), torch.ones(64))
    p = model.likelihood(s, x, x + torch.randn(64, 3) * 20)
    assert bool(((p >= 0) & (p <= 1)).all())
    assert float(p.min()) < 0.5


def test_prediction_is_the_neighbours_displacement():
    model = random_model(prediction="displacement")
    s, x = queries(), torch.randn(64, 3) * 10
    index, _ = model.nearest(s)
    moved = x + model.after[index] - model.before[index]
    moved[:, 2] = wrap_degrees(moved[:, 2])
    torch.testing.assert_close(model.predict(s, x), moved, atol=1e-4, rtol=0)


def paper_store() -> NearestNeighborModel:
    """Three stored transitions, far apart in state; the paper's form is the default."""
    s = torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    before = torch.tensor([[0.0, 0.0, 0.0], [5.0, 5.0, 90.0], [-5.0, 0.0, 170.0]])
    after = torch.tensor([[1.0, 2.0, 10.0], [6.0, 4.0, 80.0], [-4.0, 1.0, -170.0]])
    return NearestNeighborModel(2, IS_ANGLE).fit(s, before, after)


def test_paper_form_compares_the_observed_next_state_with_the_neighbours():
    model = paper_store()
    assert model.config.prediction == "next_state" and model.config.neighbors == 1
    s = torch.tensor([[0.5, -0.5], [9.0, 1.0], [0.0, 9.0]])  # nearest: rows 0, 1, 2
    x = torch.tensor([[30.0, -20.0, 45.0]]).expand(3, 3)  # where the teammate is now: unused
    exact = model.after.clone()
    assert torch.equal(model.likelihood(s, x, exact), torch.ones(3))
    four_m = exact + torch.tensor([4.0, 0.0, 0.0])  # 4 m off in x: one sigma
    forty_deg = exact + torch.tensor([0.0, 0.0, 40.0])  # 40 deg off in body angle: one sigma
    both_y = exact + torch.tensor([0.0, -4.0, -40.0])
    half = math.exp(-0.5)
    torch.testing.assert_close(model.likelihood(s, x, four_m), torch.full((3,), half))
    torch.testing.assert_close(model.likelihood(s, x, forty_deg), torch.full((3,), half))
    torch.testing.assert_close(model.likelihood(s, x, both_y), torch.full((3,), half * half))
    # row 2's neighbour turned to -170 deg: an observed 170 deg is 20 deg off, not 340
    p = model.likelihood(s[2:], x[2:], torch.tensor([[-4.0, 1.0, 170.0]]))
    assert float(p) == pytest.approx(math.exp(-0.5 * (20 / 40) ** 2), rel=1e-6)


def test_paper_form_scores_a_poor_match_lower_than_the_displacement_form():
    # The teammate sits 20 m from where the stored neighbour's teammate was and moves as it did:
    # the displacement form predicts it perfectly, the paper's form sees 20 m of error.
    model = paper_store()
    s, x = torch.tensor([[0.0, 0.0]]), torch.tensor([[20.0, 0.0, 0.0]])
    x_next = x + (model.after[0] - model.before[0])
    displaced = NearestNeighborModel.from_state_dict(
        model.state_dict(), TeammateModelConfig(prediction="displacement")
    )
    assert float(displaced.likelihood(s, x, x_next)) == pytest.approx(1.0)
    assert float(model.likelihood(s, x, x_next)) == pytest.approx(math.exp(-0.5 * 25.0), rel=1e-5)


def test_k_neighbours_average_their_next_states_with_a_circular_mean_for_angles():
    s = torch.tensor([[0.0], [1.0], [2.0], [50.0]])
    before = torch.zeros(4, 3)
    after = torch.tensor(
        [[0.0, 0.0, 170.0], [2.0, 4.0, -170.0], [4.0, 8.0, 180.0], [99.0, 99.0, 0.0]]
    )
    model = NearestNeighborModel(1, IS_ANGLE, TeammateModelConfig(neighbors=3)).fit(
        s, before, after
    )
    index, dist = model.nearest_k(torch.tensor([[0.9]]), 3)
    assert index.tolist() == [[1, 0, 2]] and dist[0].tolist() == pytest.approx([0.1, 0.9, 1.1])
    x_hat = model.predict(torch.tensor([[0.9]]), torch.zeros(1, 3))
    assert x_hat[0, :2].tolist() == pytest.approx([2.0, 4.0])
    # the mean of 170, -170 and 180 deg is 180 (wrapped: -180), not the arithmetic 60
    assert abs(float(wrap_degrees(x_hat[0, 2] - 180.0))) < 1e-3
    displaced = NearestNeighborModel(
        1, IS_ANGLE, TeammateModelConfig(neighbors=2, prediction="displacement")
    ).fit(s, before, after)
    x = torch.tensor([[10.0, 10.0, 0.0]])
    torch.testing.assert_close(
        displaced.predict(torch.tensor([[0.4]]), x), torch.tensor([[11.0, 12.0, -180.0]])
    )


def test_nearest_k_matches_a_sort_of_all_distances_across_chunks():
    model = random_model(chunk_size=37)
    s = queries()
    dist = torch.cdist(s, model.states, compute_mode="donot_use_mm_for_euclid_dist")
    want_dist, want_idx = dist.sort(dim=1)
    got_idx, got_dist = model.nearest_k(s, 5)
    assert torch.equal(got_idx, want_idx[:, :5])
    torch.testing.assert_close(got_dist, want_dist[:, :5])
    assert torch.equal(model.nearest_k(s, 1)[0][:, 0], model.nearest(s)[0])
    with pytest.raises(ValueError, match="stores 500"):
        model.nearest_k(s, 501)


def test_wrap_degrees():
    got = wrap_degrees(torch.tensor([180.0, -180.0, 190.0, -190.0, 540.0, 0.0, -1e-9]))
    assert got.tolist() == pytest.approx([-180.0, -180.0, -170.0, 170.0, -180.0, 0.0, 0.0])
    assert bool((got >= -180).all() and (got < 180).all())


def test_capacity_keeps_a_seeded_uniform_subset():
    full = random_model(m=1000)
    a = random_model(m=1000, capacity=100, seed=0)
    b = random_model(m=1000, capacity=100, seed=0)
    assert len(a) == 100 and a.states.shape == (100, 4) and a.after.shape == (100, 3)
    assert torch.equal(a.states, b.states)
    # Every kept row is a whole stored transition (states, before and after stay aligned).
    rows = torch.cdist(a.states, full.states).argmin(dim=1)
    assert rows.unique().numel() == 100
    assert torch.equal(full.before[rows], a.before) and torch.equal(full.after[rows], a.after)
    other = NearestNeighborModel(4, IS_ANGLE, TeammateModelConfig(capacity=100, seed=1))
    other.fit(full.states, full.before, full.after)
    assert not torch.equal(other.states, a.states)
    assert len(random_model(m=50, capacity=100)) == 50


def test_state_dict_round_trip_gives_identical_likelihoods(tmp_path):
    model = random_model(capacity=300)
    torch.save(model.state_dict(), tmp_path / "model.pt")
    loaded = torch.load(tmp_path / "model.pt", weights_only=True)
    rebuilt = NearestNeighborModel.from_state_dict(loaded)
    s, x = queries(), torch.randn(64, 3) * 10
    x_next = x + torch.randn(64, 3) * 3
    assert torch.equal(rebuilt.likelihood(s, x, x_next), model.likelihood(s, x, x_next))
    assert torch.equal(rebuilt.is_angle, model.is_angle) and torch.equal(rebuilt.sigma, model.sigma)
    empty = NearestNeighborModel.empty(300, 4, 3)
    empty.load_state_dict(loaded)
    assert torch.equal(empty.likelihood(s, x, x_next), model.likelihood(s, x, x_next))


def test_errors_are_clear():
    empty = NearestNeighborModel(4, IS_ANGLE)
    with pytest.raises(ValueError, match="fit"):
        empty.nearest(queries())
    model = random_model()
    with pytest.raises(ValueError, match=r"\[B, 4\]"):
        model.nearest(torch.zeros(3, 5))
    with pytest.raises(ValueError, match="teammate states"):
        model.likelihood(queries(b=3), torch.zeros(3, 3), torch.zeros(3, 2))
    nan_query = queries(b=3)
    nan_query[1, 2] = float("nan")  # no stored state is nearer than a NaN: it must not pass
    with pytest.raises(ValueError, match=r"query states hold NaN or inf values \(rows \[1\]\)"):
        model.nearest(nan_query)
    with pytest.raises(ValueError, match="teammate states hold NaN"):
        model.likelihood(queries(b=3), torch.full((3, 3), float("inf")), torch.zeros(3, 3))
    with pytest.raises(ValueError, match="before"):
        empty.fit(torch.zeros(5, 4), torch.zeros(4, 3), torch.zeros(5, 3))
    stored = torch.zeros(5, 4)
    stored[3, 0] = float("nan")  # in the matmul search it would be every query's neighbour
    with pytest.raises(ValueError, match=r"states hold NaN or inf values \(rows \[3\]\)"):
        empty.fit(stored, torch.zeros(5, 3), torch.zeros(5, 3))
    with pytest.raises(ValueError, match="after hold NaN"):
        empty.fit(torch.zeros(5, 4), torch.zeros(5, 3), torch.full((5, 3), float("inf")))
    with pytest.raises(ValueError, match="capacity"):
        TeammateModelConfig(capacity=0)
    with pytest.raises(ValueError, match="compute_mode"):
        TeammateModelConfig(compute_mode="fast")
    with pytest.raises(ValueError, match="prediction must be one of"):
        TeammateModelConfig(prediction="delta")
    with pytest.raises(ValueError, match=r"query must be one of \('state', 'ball_relative'\)"):
        TeammateModelConfig(query="ball")
    with pytest.raises(ValueError, match="neighbors must be >= 1"):
        TeammateModelConfig(neighbors=0)
    with pytest.raises(ValueError, match="neighbors must be an int"):
        TeammateModelConfig(neighbors=2.5)
    with pytest.raises(ValueError, match="missing"):
        NearestNeighborModel.from_state_dict({"states": torch.zeros(1, 1)})
