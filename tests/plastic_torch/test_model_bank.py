"""The matmul search over several stores, the model bank behind the library's likelihoods, and
the encodings the library's actor shares between entries."""

import pytest
import torch
from tensordict import TensorDict

from plastic_torch import matmul_search
from plastic_torch.evaluate import library_actor
from plastic_torch.library import LibraryEntry, LibraryMeta, PolicyLibrary
from plastic_torch.matmul_search import GROUP, augmented_stores, nearest_rows
from plastic_torch.model_bank import ModelBank
from plastic_torch.q_function import QConfig
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig
from plastic_torch.tile_coding import TileCodingConfig

IS_ANGLE = [False, False, True, False, False, True]  # two teammates: x, y (m), body (deg)
MATMUL = "use_mm_for_euclid_dist"


def gen(seed):
    return torch.Generator().manual_seed(seed)


def model(m, d=5, seed=0, **config) -> NearestNeighborModel:
    g = gen(seed)
    before = torch.randn(m, 6, generator=g) * torch.tensor([20.0, 20.0, 100.0] * 2)
    after = before + torch.randn(m, 6, generator=g) * torch.tensor([2.0, 2.0, 60.0] * 2)
    config = TeammateModelConfig(compute_mode=MATMUL, **config)
    return NearestNeighborModel(d, IS_ANGLE, config).fit(
        torch.randn(m, d, generator=g), before, after
    )


def _store(m):
    """A store of m random states whose teammates never move."""
    g = gen(3)
    return torch.randn(m, 5, generator=g), torch.zeros(m, 6), torch.zeros(m, 6)


def brute_force(store: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """[B] the nearest row of each query in float64, ties to the lowest index."""
    return torch.cdist(s.double(), store.double()).min(dim=1).indices


@pytest.mark.parametrize("limit", [None, 1, GROUP, 3 * GROUP + 5])
def test_nearest_rows_of_stores_of_several_lengths_match_a_brute_force_search(limit):
    """Stores shorter and longer than a group, and not whole groups: the padding is never
    picked, and a block limit (rounded to whole groups) changes nothing."""
    g = gen(1)
    stores = [torch.randn(m, 4, generator=g) for m in (1, GROUP - 3, GROUP, 5 * GROUP + 17)]
    s = torch.randn(300, 4, generator=g)
    index = nearest_rows(augmented_stores(stores), s, limit)  # [E, B]
    assert index.shape == (4, 300)
    for e, store in enumerate(stores):
        assert torch.equal(index[e], brute_force(store, s))


@pytest.mark.parametrize("limit", [None, GROUP])
def test_exact_ties_go_to_the_lowest_index_within_and_across_groups_and_blocks(limit):
    store = torch.zeros(3 * GROUP, 2)
    store[:, 0] = torch.arange(3 * GROUP, dtype=torch.float32) + 10.0
    store[[7, 3, GROUP + 1, 2 * GROUP + 9]] = torch.tensor([1.0, 1.0])  # four copies of a row
    s = torch.tensor([[1.2, 0.9], [130.0, 0.0]])
    index = nearest_rows(augmented_stores([store, store.flip(0)]), s, limit)
    assert index[:, 0].tolist() == [3, 3 * GROUP - 1 - (2 * GROUP + 9)]
    assert index[:, 1].tolist() == [120, 3 * GROUP - 1 - 120]


def test_many_queries_are_searched_in_parts_with_the_same_rows(monkeypatch):
    g = gen(2)
    aug = augmented_stores([torch.randn(500, 3, generator=g), torch.randn(70, 3, generator=g)])
    s = torch.randn(50, 3, generator=g)
    whole = nearest_rows(aug, s)
    monkeypatch.setattr(matmul_search, "MAX_QUERIES", 7)
    assert torch.equal(nearest_rows(aug, s), whole)


def test_no_queries_and_bad_stores():
    aug = augmented_stores([torch.zeros(3, 2)])
    assert nearest_rows(aug, torch.zeros(0, 2)).shape == (1, 0)
    with pytest.raises(ValueError, match="one width"):
        augmented_stores([torch.zeros(3, 2), torch.zeros(3, 4)])
    with pytest.raises(ValueError, match="non-empty"):
        augmented_stores([torch.zeros(0, 2)])


@pytest.mark.parametrize("prediction", ["next_state", "displacement"])
def test_the_bank_answers_as_each_model_does(prediction):
    """Rows and likelihoods bit for bit, with stores of different lengths and sigmas."""
    models = [
        model(700, seed=0, prediction=prediction),
        model(GROUP + 1, seed=1, prediction=prediction, distance_sigma=2.0),
        model(3000, seed=2, prediction=prediction, angle_sigma=25.0),
    ]
    bank = ModelBank(models)
    g = gen(5)
    s = torch.randn(250, 5, generator=g)
    x = torch.randn(250, 6, generator=g) * 20
    x_next = x + torch.randn(250, 6, generator=g) * 3
    index = bank.nearest(s)
    for e, m in enumerate(models):
        assert torch.equal(index[e], m.nearest(s)[0])
    expected = torch.stack([m.likelihood(s, x, x_next) for m in models])
    assert torch.equal(bank.likelihood(s, x, x_next), expected)
    assert bool((expected > 0).any() and (expected < 1).all())


def test_models_with_other_block_sizes_share_a_bank():
    models = [model(900, seed=0, chunk_size=GROUP), model(600, seed=1, chunk_size=65536)]
    s = torch.randn(30, 5, generator=gen(4))
    index = ModelBank(models).nearest(s)
    assert all(torch.equal(index[e], m.nearest(s)[0]) for e, m in enumerate(models))


def test_the_bank_refuses_models_it_cannot_answer_for():
    assert not ModelBank.supports([])
    empty = NearestNeighborModel(5, IS_ANGLE, TeammateModelConfig(compute_mode=MATMUL))
    assert not ModelBank.supports([model(50), empty])
    assert not ModelBank.supports([model(50), model(50).double()])
    assert not ModelBank.supports([model(50), model(50, neighbors=2)])
    assert not ModelBank.supports([model(50), model(50, prediction="displacement")])
    exact = NearestNeighborModel(5, IS_ANGLE).fit(*_store(50))
    assert not ModelBank.supports([exact])
    assert not ModelBank.supports([model(50), model(50, d=4)])
    with pytest.raises(ValueError, match="neighbors = 1"):
        ModelBank([model(50), model(50, neighbors=2)])
    bank = ModelBank([model(50)])
    with pytest.raises(ValueError, match="query states must be"):
        bank.likelihood(torch.zeros(3, 4), torch.zeros(3, 6), torch.zeros(3, 6))
    with pytest.raises(ValueError, match="NaN"):
        bank.likelihood(torch.full((3, 5), float("nan")), torch.zeros(3, 6), torch.zeros(3, 6))


META = LibraryMeta("paper", 4, 3, 2, "limited")
TILES = TileCodingConfig(tiles_per_dim=4, num_tilings=4, table_size=2**10)


def library(models) -> PolicyLibrary:
    entries = []
    for e, m in enumerate(models):
        q = QConfig(head="linear", tile_coding=TILES).build(4, 3)
        q.weight.data = torch.randn(q.weight.shape, generator=gen(e))
        entries.append(LibraryEntry(f"type{e}", q, m))
    return PolicyLibrary(META, entries)


def test_the_library_follows_a_refit_store_and_falls_back_for_other_models():
    lib = library([model(400, seed=0), model(300, seed=1)])
    g = gen(8)
    s, x = torch.randn(40, 5, generator=g), torch.randn(40, 6, generator=g) * 20
    x_next = x + torch.randn(40, 6, generator=g)

    def one_at_a_time():
        return torch.stack([lib[n].model.likelihood(s, x, x_next) for n in lib.names])

    def same_and_bank():
        assert torch.equal(lib.likelihoods(s, x, x_next), one_at_a_time())
        return lib._bank

    first = same_and_bank()
    assert first is not None and same_and_bank() is first  # kept while nothing changes
    lib["type1"].model.fit(*_store(200))  # a refit: the bank must not answer from the old store
    refit = same_and_bank()
    assert refit is not first and len(refit.key) == len(first.key)
    lib["type0"].model.load_state_dict(model(400, seed=4).state_dict())  # copied in place
    loaded = same_and_bank()
    assert loaded is not refit
    for name in lib.names:  # settings changed in place: the other prediction form
        lib[name].model.config.prediction = "displacement"
    assert same_and_bank() is not loaded
    lib.entries["type1"] = LibraryEntry(
        "type1", lib["type1"].q, model(300, seed=5, prediction="displacement")
    )
    assert same_and_bank() is not None  # an entry replaced
    lib.add(LibraryEntry("type2", lib["type0"].q, model(100, seed=6, neighbors=3)))
    assert same_and_bank() is None  # a model the bank cannot hold: one model at a time


def test_the_actor_shares_one_encoding_between_entries_that_encode_alike():
    lib = library([model(50, seed=0), model(50, seed=1), model(50, seed=2)])
    other_tiles = TileCodingConfig(tiles_per_dim=6, num_tilings=4, table_size=2**10)
    lib.entries["type2"].q = QConfig(head="linear", tile_coding=other_tiles).build(4, 3)
    lib.entries["type2"].q.weight.data = torch.randn(2**10, 3, generator=gen(9))
    mlp = QConfig(head="mlp", hidden_sizes=(8,)).build(4, 3)
    keys = [lib[n].q.encoding_key() for n in lib.names]
    assert keys[0] == keys[1] != keys[2] and mlp.encoding_key() is None
    g = gen(10)
    obs = torch.rand(60, 4, generator=g) * 2 - 1
    mask = torch.rand(60, 3, generator=g) > 0.3
    mask[:, 0] = True
    choice = torch.randint(0, 3, (60,), generator=g)
    td = TensorDict({"observation": obs, "action_mask": mask}, batch_size=[60])
    actions = library_actor(lib)(choice, td)
    for i in range(60):
        q = lib[lib.names[int(choice[i])]].q.q_values(obs[i : i + 1])[0]
        assert int(actions[i]) == int(q.masked_fill(~mask[i], float("-inf")).argmax())


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_the_bank_on_cuda_finds_the_cpu_rows():
    """Random stores have no near ties, so the GPU's products must find the same rows."""
    sizes = (3000, 700, 5000)
    cpu = ModelBank([model(m, seed=e) for e, m in enumerate(sizes)])
    cuda = ModelBank([model(m, seed=e).to("cuda") for e, m in enumerate(sizes)])
    g = gen(11)
    s = torch.randn(1500, 5, generator=g)  # more than MAX_QUERIES: searched in parts
    x = torch.randn(1500, 6, generator=g) * 20
    x_next = x + torch.randn(1500, 6, generator=g) * 3
    assert torch.equal(cuda.nearest(s.cuda()).cpu(), cpu.nearest(s))
    torch.testing.assert_close(
        cuda.likelihood(s.cuda(), x.cuda(), x_next.cuda()).cpu(), cpu.likelihood(s, x, x_next)
    )
