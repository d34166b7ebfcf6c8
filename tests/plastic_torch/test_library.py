"""Policy library: save/load round trip, error messages, atomic overwrite, compatibility checks."""

import json
import subprocess
import sys
from dataclasses import replace

import pytest
import torch

import plastic_torch
from plastic_torch.library import LibraryEntry, LibraryError, LibraryMeta, PolicyLibrary
from plastic_torch.q_function import MLPQ, QConfig, TileCodedQ
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig
from plastic_torch.tile_coding import TileCodingConfig

F, A, D, K = 4, 3, 5, 3  # features, actions, matching features, teammate components
META = LibraryMeta("paper", F, A, 1, "limited", {"offense": 2, "defense": 1, "goalie": True})
SMALL_TILES = TileCodingConfig(tiles_per_dim=4, num_tilings=4, table_size=2**10)


def gen(seed):
    return torch.Generator().manual_seed(seed)


def linear_q(seed) -> TileCodedQ:
    q = QConfig(head="linear", tile_coding=SMALL_TILES).build(F, A)
    q.weight.data = torch.randn(q.weight.shape, generator=gen(seed))
    return q


def mlp_q(seed) -> MLPQ:
    q = QConfig(head="mlp", hidden_sizes=(8,), value_scale=10.0, seed=seed).build(F, A)
    for p in q.parameters():  # the last layer starts at zero; make every output differ
        p.data = torch.randn(p.shape, generator=gen(seed + 100))
    return q


def fitted_model(seed) -> NearestNeighborModel:
    g = gen(seed)
    model = NearestNeighborModel(D, [False, False, True], TeammateModelConfig(chunk_size=7))
    before = torch.randn(30, K, generator=g) * 10
    return model.fit(torch.randn(30, D, generator=g), before, before + torch.randn(30, K) * 2)


def make_library() -> PolicyLibrary:
    entries = [
        LibraryEntry("agent2d", linear_q(0), fitted_model(0), {"episodes": 100, "fqi": [1.5, 0.2]}),
        LibraryEntry("helios", linear_q(1), fitted_model(1), {"episodes": 50}),
        LibraryEntry("yushan-v2.0", mlp_q(2), fitted_model(2)),
    ]
    return PolicyLibrary(META, entries, LibraryEntry("combined", linear_q(3), None, {"all": 1}))


def queries(b=16, seed=9):
    g = gen(seed)
    x = torch.rand(b, F, generator=g) * 2 - 1
    s = torch.randn(b, D, generator=g)
    tm = torch.randn(b, K, generator=g) * 10
    return x, s, tm, tm + torch.randn(b, K, generator=g)


def test_names_lookup_and_stacked_shapes():
    lib = make_library()
    assert lib.names == ["agent2d", "helios", "yushan-v2.0"] and len(lib) == 3
    assert lib["helios"].info == {"episodes": 50}
    x, s, tm, tm_next = queries()
    q = lib.q_values(x)
    assert q.shape == (3, 16, A)
    assert torch.equal(q[2], lib["yushan-v2.0"].q.q_values(x).detach())
    p = lib.likelihoods(s, tm, tm_next)
    assert p.shape == (3, 16) and bool(((p >= 0) & (p <= 1)).all())
    with pytest.raises(KeyError, match="nobody"):
        lib["nobody"]


def test_save_load_round_trip_is_identical(tmp_path):
    lib = make_library()
    path = lib.save(tmp_path / "lib")
    loaded = PolicyLibrary.load(path, device="cpu")
    x, s, tm, tm_next = queries()
    assert loaded.names == lib.names
    assert torch.equal(loaded.q_values(x), lib.q_values(x))
    assert torch.equal(loaded.likelihoods(s, tm, tm_next), lib.likelihoods(s, tm, tm_next))
    assert loaded.meta == META
    assert [loaded[n].info for n in lib.names] == [lib[n].info for n in lib.names]
    assert isinstance(loaded["yushan-v2.0"].q, MLPQ)
    assert loaded["agent2d"].model.config == lib["agent2d"].model.config
    assert loaded.combined.name == "combined" and loaded.combined.model is None
    assert loaded.combined.info == {"all": 1}
    assert torch.equal(loaded.combined.q.q_values(x), lib.combined.q.q_values(x))
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest["format_version"] == 1
    assert manifest["plastic_torch_version"] == plastic_torch.__version__
    assert manifest["torch_version"] == torch.__version__
    assert manifest["entries"][0]["files"]["q"] == "agent2d/q.pt"
    assert (path / "_combined" / "q.json").is_file()
    assert not (path / "_combined" / "model.pt").exists()


def test_a_model_spec_without_a_prediction_field_loads_as_the_displacement_form(tmp_path):
    lib = make_library()
    path = lib.save(tmp_path / "lib")
    spec_file = path / "agent2d" / "model.json"
    spec = json.loads(spec_file.read_text())
    assert spec["config"]["prediction"] == "next_state"
    del spec["config"]["prediction"], spec["config"]["neighbors"]  # as written before them
    spec_file.write_text(json.dumps(spec))
    loaded = PolicyLibrary.load(path, device="cpu")
    assert loaded["agent2d"].model.config.prediction == "displacement"
    assert loaded["helios"].model.config.prediction == "next_state"


def test_the_models_query_is_saved_one_per_library_and_state_when_unrecorded(tmp_path):
    lib = make_library()
    assert lib.model_query == "state"
    for entry in lib.entries.values():
        entry.model.config = replace(entry.model.config, query="ball_relative")
    path = lib.save(tmp_path / "lib")
    assert PolicyLibrary.load(path, device="cpu").model_query == "ball_relative"
    spec_file = path / "agent2d" / "model.json"
    spec = json.loads(spec_file.read_text())
    del spec["config"]["query"]  # as written before models had one
    spec_file.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match="match on different states"):
        _ = PolicyLibrary.load(path, device="cpu").model_query


def test_load_maps_tensors_to_the_device(tmp_path):
    lib = make_library()
    lib.save(tmp_path / "lib")
    loaded = PolicyLibrary.load(tmp_path / "lib", device=torch.device("cpu"))
    tensors = [t for e in loaded.entries.values() for t in e.q.state_dict().values()]
    tensors += [t for e in loaded.entries.values() for t in e.model.state_dict().values()]
    assert all(t.device.type == "cpu" for t in tensors)


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_load_onto_cuda_matches_cpu(tmp_path):
    lib = make_library()
    lib.save(tmp_path / "lib")
    loaded = PolicyLibrary.load(tmp_path / "lib", device="cuda")
    x, s, tm, tm_next = queries()
    torch.testing.assert_close(loaded.q_values(x.cuda()).cpu(), lib.q_values(x))
    got = loaded.likelihoods(s.cuda(), tm.cuda(), tm_next.cuda()).cpu()
    torch.testing.assert_close(got, lib.likelihoods(s, tm, tm_next))
    assert loaded.to("cpu")["agent2d"].model.states.device.type == "cpu"


def test_meta_dict_round_trip_rejects_unknown_keys():
    assert LibraryMeta.from_dict(META.to_dict()) == META
    with pytest.raises(ValueError, match="colour"):
        LibraryMeta.from_dict({**META.to_dict(), "colour": "red"})
    with pytest.raises(ValueError, match="num_actions"):
        LibraryMeta("paper", F, 0, 1, "limited")


def test_check_compatible_passes_for_a_matching_env():
    make_library().check_compatible("paper", F, A, 1)


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        ({"feature_set": "hfo"}, "feature_set 'paper' vs 'hfo'"),
        ({"num_features": 20}, f"num_features {F} vs 20"),
        ({"num_actions": 7}, f"num_actions {A} vs 7"),
        ({"num_teammates": 3}, "num_teammates 1 vs 3"),
    ],
)
def test_check_compatible_names_the_mismatching_field(kwargs, expected):
    env = {"feature_set": "paper", "num_features": F, "num_actions": A, "num_teammates": 1}
    with pytest.raises(LibraryError) as info:
        make_library().check_compatible(**{**env, **kwargs})
    assert expected in str(info.value)
    for other in set(env) - set(kwargs):
        assert f"{other} " not in str(info.value).split("Mismatch")[1]


def test_check_compatible_names_every_mismatch_for_a_full_hfo_env():
    with pytest.raises(LibraryError) as info:
        make_library().check_compatible("hfo", 20, A, 3)
    msg = str(info.value)
    assert "feature_set 'paper' (4 features)" in msg and "'hfo' (20)" in msg
    assert "num_features 4 vs 20" in msg and "num_teammates 1 vs 3" in msg
    assert "num_actions" not in msg


def test_a_library_from_another_env_version_is_refused():
    lib = PolicyLibrary(LibraryMeta("paper", F, A, 1, "limited", {"env_version": "v2"}))
    lib.check_env_version("v2")
    with pytest.raises(LibraryError, match=r"env v1; this code is env v2"):
        PolicyLibrary(
            LibraryMeta("paper", F, A, 1, "limited", {"env_version": "v1"})
        ).check_env_version("v2")
    with pytest.raises(LibraryError, match=r"\(unrecorded\)"):
        PolicyLibrary(META).check_env_version("v2")


@pytest.mark.parametrize("name", ["agent2d/q.pt", "helios/model.pt"])
def test_a_truncated_tensor_file_raises_library_error_naming_it(tmp_path, name):
    make_library().save(tmp_path / "lib")
    file = tmp_path / "lib" / name
    file.write_bytes(file.read_bytes()[:100])
    with pytest.raises(LibraryError, match=name.split("/")[1]) as info:
        PolicyLibrary.load(tmp_path / "lib")
    assert str(file) in str(info.value)


def test_a_missing_entry_file_raises_library_error(tmp_path):
    make_library().save(tmp_path / "lib")
    (tmp_path / "lib" / "helios" / "q.json").unlink()
    with pytest.raises(LibraryError, match=r"q\.json is missing"):
        PolicyLibrary.load(tmp_path / "lib")


def test_a_bad_manifest_raises_library_error(tmp_path):
    make_library().save(tmp_path / "lib")
    manifest = tmp_path / "lib" / "manifest.json"
    manifest.write_text('{"format_version": 1, "meta": ')
    with pytest.raises(LibraryError, match=r"manifest\.json is not valid JSON"):
        PolicyLibrary.load(tmp_path / "lib")
    manifest.write_text(json.dumps({"format_version": 1, "meta": META.to_dict()}))
    with pytest.raises(LibraryError, match="missing key 'entries'"):
        PolicyLibrary.load(tmp_path / "lib")


def test_an_unknown_format_version_says_which_are_supported(tmp_path):
    make_library().save(tmp_path / "lib")
    manifest = tmp_path / "lib" / "manifest.json"
    manifest.write_text(json.dumps({**json.loads(manifest.read_text()), "format_version": 99}))
    with pytest.raises(LibraryError, match=r"format_version 99 is not supported.*\[1\]"):
        PolicyLibrary.load(tmp_path / "lib")


def test_a_missing_path_raises_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        PolicyLibrary.load(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"manifest\.json is missing"):
        PolicyLibrary.load(tmp_path / "empty")


def test_saving_over_a_library_replaces_it_and_leaves_nothing_behind(tmp_path):
    make_library().save(tmp_path / "lib")
    smaller = PolicyLibrary(META, [LibraryEntry("solo", linear_q(5))])
    smaller.save(tmp_path / "lib")
    loaded = PolicyLibrary.load(tmp_path / "lib")
    assert loaded.names == ["solo"] and loaded.combined is None
    assert not (tmp_path / "lib" / "agent2d").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib"]


def test_a_failed_save_keeps_the_previous_library(tmp_path, monkeypatch):
    old = make_library()
    old.save(tmp_path / "lib")
    manifest_before = (tmp_path / "lib" / "manifest.json").read_bytes()
    real_save, calls = torch.save, []

    def failing_save(obj, f, *args, **kwargs):
        calls.append(f)
        if len(calls) > 1:
            raise OSError("disk full")
        real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", failing_save)
    new = PolicyLibrary(META, [LibraryEntry("other", linear_q(7), fitted_model(7))])
    with pytest.raises(OSError, match="disk full"):
        new.save(tmp_path / "lib")
    monkeypatch.undo()
    assert len(calls) == 2
    assert (tmp_path / "lib" / "manifest.json").read_bytes() == manifest_before
    loaded = PolicyLibrary.load(tmp_path / "lib")
    x, s, tm, tm_next = queries()
    assert loaded.names == old.names
    assert torch.equal(loaded.q_values(x), old.q_values(x))
    assert torch.equal(loaded.likelihoods(s, tm, tm_next), old.likelihoods(s, tm, tm_next))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib"]  # the temp folder is gone


def test_save_refuses_to_overwrite_a_folder_that_is_not_a_library(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="not a policy library"):
        make_library().save(tmp_path / "data")
    assert (tmp_path / "data" / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("name", ["", "a/b", "..", ".hidden", "_combined", "a b", "x\\y", "é"])
def test_unsafe_entry_names_are_rejected(name):
    with pytest.raises(ValueError, match="not a safe folder name") as info:
        PolicyLibrary(META, [LibraryEntry(name, linear_q(0))])
    assert repr(name) in str(info.value)


def test_duplicate_names_and_wrong_shapes_are_rejected():
    with pytest.raises(ValueError, match="clashes with existing entry 'Helios'"):
        PolicyLibrary(META, [LibraryEntry("Helios", linear_q(0)), LibraryEntry("helios", mlp_q(1))])
    wide = QConfig(head="linear", tile_coding=SMALL_TILES).build(F + 1, A)
    with pytest.raises(ValueError, match="5 features"):
        PolicyLibrary(META, [LibraryEntry("wide", wide)])


def test_likelihoods_need_every_entry_to_have_a_model():
    lib = PolicyLibrary(META, [LibraryEntry("a", linear_q(0), fitted_model(0))])
    lib.add(LibraryEntry("b", linear_q(1)))
    _, s, tm, tm_next = queries()
    with pytest.raises(ValueError, match=r"\['b'\] have no teammate model"):
        lib.likelihoods(s, tm, tm_next)
    with pytest.raises(ValueError, match="no entries"):
        PolicyLibrary(META).q_values(queries()[0])


def test_the_library_module_does_not_import_the_envs_package():
    code = "import sys, plastic_torch.library; assert 'envs' not in sys.modules, 'envs imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
