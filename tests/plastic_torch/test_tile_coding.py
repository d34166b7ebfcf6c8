"""CMAC tile coder: one tile per tiling, generalisation by distance, hash collisions, ranges."""

import math
import random

import pytest
import torch

from plastic_torch.tile_coding import (
    TileCoder,
    TileCodingConfig,
    expected_collisions_uniform,
    measure_collisions,
    mul32,
    tile_overlap,
    tiling_offsets,
)


def poisson_upper(mean: float) -> float:
    """A bound an ideal random hash exceeds with probability < 1e-6 (Poisson tail, 5 sigma)."""
    return mean + 5.0 * math.sqrt(mean) + 1.0


def test_every_input_activates_one_tile_per_tiling_and_that_tile_contains_it():
    cfg = TileCodingConfig(tiles_per_dim=6, num_tilings=8, groups=((0,), (1, 2), (3, 4, 0)))
    coder = TileCoder(cfg, num_features=5)
    g = torch.Generator().manual_seed(0)
    x = torch.rand(300, 5, generator=g) * 2 - 1
    x[0] = 1.0  # the upper edge belongs to a tile too
    x[1] = -1.0
    idx = coder(x)
    assert idx.shape == (300, 3 * 8) and idx.dtype == torch.int64
    assert int(idx.min()) >= 0 and int(idx.max()) < cfg.table_size
    w = cfg.tile_width
    for group, coords in zip(coder.groups, coder.tile_coordinates(x), strict=True):
        assert coords.shape == (300, 8, len(group))  # one tile per tiling
        off = tiling_offsets(8, len(group))  # [T, d] in tiles
        lo = cfg.low + (coords - off) * w  # tile's lower corner, input units
        xs = x[:, list(group)].double()[:, None, :]  # [B, 1, d]
        assert bool(((lo <= xs + 1e-9) & (xs < lo + w + 1e-9)).all())


def test_a_group_ignores_features_outside_it():
    cfg = TileCodingConfig(num_tilings=4, groups=((0, 1), (2,)))
    coder = TileCoder(cfg, num_features=3)
    x = torch.tensor([[0.1, -0.3, 0.5]])
    y = x.clone()
    y[0, 2] = -0.9  # only group 1 sees feature 2
    a, b = coder(x), coder(y)
    assert torch.equal(a[:, :4], b[:, :4])
    assert not bool((a[:, 4:] == b[:, 4:]).any())


@pytest.mark.parametrize("k", [0, 1, 4, 8, 12, 16])
def test_overlap_falls_linearly_with_distance(k):
    # With T a power of two the offsets along a dimension are the T multiples of 1/T, so a shift
    # of k/T tile along every feature changes the tile of exactly k of the T tilings.
    T, tiles, F = 16, 8, 8
    cfg = TileCodingConfig(tiles_per_dim=tiles, num_tilings=T, table_size=2**18)
    coder = TileCoder(cfg, num_features=F)
    shift = k / T * cfg.tile_width
    g = torch.Generator().manual_seed(k)
    x = torch.rand(400, F, generator=g, dtype=torch.float64) * (2 - shift) - 1
    overlap = tile_overlap(coder(x), coder(x + shift))  # [B]
    expected = 1 - k / T
    # Hash collisions can only add shared rows; allow 2 of the 128 tiles per row for them.
    assert float(overlap.min()) >= expected - 1e-6
    assert float(overlap.max()) <= expected + 2 / (F * T)


def test_far_inputs_share_almost_no_tiles():
    cfg = TileCodingConfig(tiles_per_dim=8, num_tilings=16, table_size=2**16)
    coder = TileCoder(cfg, num_features=8)
    g = torch.Generator().manual_seed(1)
    x = torch.rand(2000, 8, generator=g) - 1  # [-1, 0)
    overlap = tile_overlap(coder(x), coder(x + 1.0))  # 4 tile widths apart in every feature
    # Every tile coordinate differs, so only hash collisions are shared: each of a row's n tiles
    # meets one of the other row's n with probability about n / m, so a row shares
    # ~Poisson(n^2 / m = 0.25) tiles; 7 or more in any of 2000 rows has probability < 1e-4.
    n = coder.num_active
    expected = n / cfg.table_size
    assert float(overlap.mean()) <= 1.5 * expected
    assert float(overlap.max()) <= 6 / n


@pytest.mark.parametrize(
    ("groups", "features", "table_size"),
    [(None, 8, 2**18), (None, 8, 2**12), (((0, 1), (2, 3), (4,)), 5, 2**14)],
)
def test_hash_collisions_are_those_of_a_random_hash(groups, features, table_size, record_property):
    cfg = TileCodingConfig(groups=groups, table_size=table_size)
    coder = TileCoder(cfg, features)
    report = measure_collisions(coder)
    record_property("collisions", report.collisions)
    record_property("expected_collisions", report.expected_collisions)
    print(report, f"fraction={report.collision_fraction:.4%}")
    n = sum(16 * 9 ** len(g) for g in coder.groups)
    assert report.num_tiles == n
    assert report.collisions <= poisson_upper(report.expected_collisions)
    # The full 32-bit hash keeps every tile apart (expected collisions n^2 / 2^33 < 0.01).
    assert measure_collisions(coder, table_size=2**32).collisions == 0


def test_collisions_over_the_tiles_inputs_activate():
    coder = TileCoder(TileCodingConfig(table_size=2**12), 8)
    x = torch.rand(500, 8, generator=torch.Generator().manual_seed(2)) * 2 - 1
    report = measure_collisions(coder, x=x)
    assert report.num_tiles == measure_collisions(coder, x=torch.cat([x, x])).num_tiles
    assert report.num_tiles <= 8 * 16 * 9
    assert report.collisions <= poisson_upper(report.expected_collisions)
    small = measure_collisions(coder, table_size=100)  # more tiles than rows: forced collisions
    assert small.num_rows_used <= 100 and small.collisions >= small.num_tiles - 100


def test_expected_collisions_formula():
    assert expected_collisions_uniform(1, 10) == pytest.approx(0.0)
    assert expected_collisions_uniform(2, 10) == pytest.approx(0.1)  # second key hits the first
    assert expected_collisions_uniform(100, 1) == 99


def test_inputs_outside_the_range_are_clipped_or_rejected():
    coder = TileCoder(TileCodingConfig(), 3)
    x = torch.tensor([[1.7, -5.0, 0.2]])
    assert torch.equal(coder(x), coder(torch.tensor([[1.0, -1.0, 0.2]])))
    strict = TileCoder(TileCodingConfig(out_of_range="error"), 3)
    with pytest.raises(ValueError, match=r"feature 0 of row 0.*out_of_range"):
        strict(x)
    with pytest.raises(ValueError, match="NaN"):
        coder(torch.tensor([[0.0, float("nan"), 0.0]]))
    with pytest.raises(ValueError, match=r"shape \[B, 3\]"):
        coder(torch.zeros(2, 4))


def test_precomputed_lookup_gives_the_same_rows_as_hashing_on_the_fly():
    cfg = TileCodingConfig(groups=((0,), (1, 2), (3, 4, 0), (2,)), num_tilings=5, table_size=999)
    x = torch.rand(3000, 5, generator=torch.Generator().manual_seed(4)) * 2.4 - 1.2
    x[0], x[1] = 1.0, -1.0
    fast = TileCoder(cfg, 5)
    slow = TileCoder(cfg, 5, max_lookup_entries=0)
    mixed = TileCoder(cfg, 5, max_lookup_entries=5 * 9**2 * 1)  # the 3-d group is hashed
    assert fast._lookup == [True, True, True] and slow._lookup == [False, False, False]
    assert mixed._lookup == [True, True, False]
    expected = fast.hash32(x) % 999
    for coder in (fast, slow, mixed):
        assert torch.equal(coder(x), expected)


def test_hash_is_deterministic_and_seeded():
    x = torch.rand(64, 6, generator=torch.Generator().manual_seed(3)) * 2 - 1
    a = TileCoder(TileCodingConfig(hash_seed=7), 6)(x)
    b = TileCoder(TileCodingConfig(hash_seed=7), 6)(x)
    c = TileCoder(TileCodingConfig(hash_seed=8), 6)(x)
    assert torch.equal(a, b)
    assert float((a == c).float().mean()) < 0.01


def test_mul32_is_exact_modular_multiplication():
    rng = random.Random(0)
    a = [rng.randrange(2**32) for _ in range(200)] + [0, 1, 2**32 - 1]
    for b in (0x85EBCA6B, 0xC2B2AE35, 1, 2**32 - 1):
        got = mul32(torch.tensor(a, dtype=torch.int64), b).tolist()
        assert got == [(v * b) % 2**32 for v in a]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tiles_per_dim": 0}, "tiles_per_dim"),
        ({"num_tilings": 2.5}, "num_tilings"),
        ({"table_size": 2**33}, "table_size"),
        ({"low": 1.0, "high": -1.0}, "low"),
        ({"out_of_range": "wrap"}, "out_of_range"),
        ({"groups": ((0, 0),)}, "groups"),
        ({"groups": ()}, "groups"),
    ],
)
def test_config_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        TileCodingConfig(**kwargs)


def test_config_dict_round_trip_and_unknown_keys():
    cfg = TileCodingConfig(groups=[[0, 1], [2]], num_tilings=4)
    assert cfg.groups == ((0, 1), (2,))
    assert TileCodingConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="tilings"):
        TileCodingConfig.from_dict({"tilings": 4})
    with pytest.raises(ValueError, match=r"groups.*feature 2"):
        TileCoder(cfg, num_features=2)
