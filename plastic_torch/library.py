"""The policy library of PLASTIC-Policy (Barrett & Stone 2015, §4): one entry per teammate type.

Each entry pairs a policy (a :class:`QFunction` learnt by FQI with that type) with its
nearest-neighbour teammate model; a ``combined`` entry (a policy trained on every type's data)
may sit beside them without a model. The environment is plain metadata (:class:`LibraryMeta`).

On disk a library is a folder::

    manifest.json          format version, versions, time, meta, entries with their files + info
    <name>/q.pt, q.json    Q state_dict (torch.save) and QFunction.spec()
    <name>/model.pt, .json teammate-model state_dict and its constructor args
    _combined/...          the combined entry, when there is one

Only state_dicts and JSON are written, read back with ``torch.load(weights_only=True)``. A save
builds a sibling folder and swaps it in once complete: an interrupted save leaves the old intact.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import uuid
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from datetime import datetime, timezone
from pathlib import Path

import torch
from torch import Tensor, nn

from plastic_torch import __version__
from plastic_torch.model_bank import ModelBank
from plastic_torch.q_function import QFunction
from plastic_torch.teammate_model import NearestNeighborModel, TeammateModelConfig

FORMAT_VERSION = 1  # bump when the folder layout or a file's meaning changes
SUPPORTED_FORMATS = (1,)
MANIFEST = "manifest.json"
COMBINED_DIR = "_combined"  # cannot clash with an entry: entry names start with a letter/digit
_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class LibraryError(ValueError):
    """A policy library on disk is corrupt, unsupported or unfit for the environment."""


def check_name(name: str) -> str:
    """Returns ``name`` if it is a safe folder name, else raises ValueError naming it.

    Safe: 1-64 characters from letters, digits, ``_``, ``.`` and ``-``, starting with a letter or
    digit (so no ``..``, no hidden folders, no path separators).
    """
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ValueError(
            f"library entry name {name!r} is not a safe folder name: use 1-64 letters, digits, "
            f"'_', '.' or '-', starting with a letter or digit (e.g. 'agent2d')"
        )
    return name


@dataclass(frozen=True)
class LibraryMeta:
    """What the library was trained for (the environment's facts, as plain data)."""

    feature_set: str
    """Name of the state features the Q functions read (e.g. "paper", "hfo")."""
    num_features: int
    """F, width of those features."""
    num_actions: int
    """A, number of discrete actions."""
    num_teammates: int
    """Teammates of the ad hoc agent the library was trained with."""
    preset: str
    """Environment preset it was trained on (e.g. "limited", "full")."""
    extra: dict = field(default_factory=dict)
    """Free-form JSON-serialisable data, e.g. the whole environment config."""

    def __post_init__(self) -> None:
        for name, low in (("num_features", 1), ("num_actions", 1), ("num_teammates", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"LibraryMeta.{name} must be an integer >= {low}, got {value!r}")

    def to_dict(self) -> dict:
        """A JSON-serialisable dict that :meth:`from_dict` reads back."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> LibraryMeta:
        """Builds the meta from a dict, rejecting unknown or missing keys by name."""
        known = {f.name for f in fields(cls)}
        unknown, missing = sorted(set(data) - known), sorted(known - set(data) - {"extra"})
        if unknown or missing:
            raise ValueError(
                f"LibraryMeta: unknown key(s) {unknown or '-'}, missing {missing or '-'}"
            )
        return cls(**data)


@dataclass
class LibraryEntry:
    """One policy of the library: its Q function, teammate model and free-form info."""

    name: str
    """Teammate type it was trained with; also its folder name."""
    q: QFunction
    """The policy: act greedily on ``q.q_values``."""
    model: NearestNeighborModel | None = None
    """Nearest-neighbour model of that teammate type (None for a combined policy)."""
    info: dict = field(default_factory=dict)
    """JSON-serialisable notes, e.g. training episodes and an FQI history summary."""


class PolicyLibrary:
    """Ordered entries (name -> :class:`LibraryEntry`) plus an optional combined entry.

    Args:
        meta: what the library was trained for.
        entries: the per-type entries, in order; names must be unique and safe folder names.
        combined: a policy trained on every type's data (not among ``names``).
    """

    def __init__(
        self,
        meta: LibraryMeta,
        entries: list[LibraryEntry] | tuple[LibraryEntry, ...] = (),
        combined: LibraryEntry | None = None,
    ) -> None:
        self.meta = meta
        self.entries: dict[str, LibraryEntry] = {}
        self._bank: ModelBank | None = None  # the entries' teammate models searched together
        for entry in entries:
            self.add(entry)
        if combined is not None:
            self._check_entry(combined)
        self.combined = combined

    def _check_entry(self, entry: LibraryEntry) -> None:
        check_name(entry.name)
        q, m = entry.q, self.meta
        if (q.num_features, q.num_actions) != (m.num_features, m.num_actions):
            raise ValueError(
                f"entry {entry.name!r}: its Q function maps {q.num_features} features to "
                f"{q.num_actions} actions, the library's meta says {m.num_features} and "
                f"{m.num_actions}"
            )

    def add(self, entry: LibraryEntry) -> None:
        """Appends a per-type entry; ValueError on a bad, duplicate or case-clashing name."""
        self._check_entry(entry)
        clash = [n for n in self.entries if n.lower() == entry.name.lower()]
        if clash:
            raise ValueError(
                f"entry name {entry.name!r} clashes with existing entry {clash[0]!r} "
                f"(names must differ beyond letter case, as folders on some file systems)"
            )
        self.entries[entry.name] = entry

    @property
    def names(self) -> list[str]:
        """Names of the per-type entries in order (the combined entry excluded)."""
        return list(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, name: str) -> LibraryEntry:
        if name not in self.entries:
            raise KeyError(f"no library entry {name!r}; the library has {self.names}")
        return self.entries[name]

    def _values(self) -> list[LibraryEntry]:
        if not self.entries:
            raise ValueError("the policy library has no entries; add() some first")
        return list(self.entries.values())

    @torch.no_grad()
    def q_values(self, x: Tensor) -> Tensor:
        """Q values [E, B, A] of every entry (in ``names`` order) for features x [B, F]."""
        return torch.stack([e.q.q_values(x) for e in self._values()])

    @property
    def model_query(self) -> str:
        """What the entries' teammate models match on (their ``query``; one for all)."""
        queries = {e.name: e.model.config.query for e in self._values() if e.model is not None}
        if len(set(queries.values())) > 1:
            raise ValueError(
                f"the entries' teammate models match on different states {queries}; "
                "a library's models must share one query"
            )
        return next(iter(queries.values()), "state")

    @torch.no_grad()
    def likelihoods(self, s: Tensor, x: Tensor, x_next: Tensor) -> Tensor:
        """P [E, B] of the observed teammate move under every entry's teammate model.

        Args:
            s: matching features [B, D].
            x: teammates' states at the decision [B, K].
            x_next: teammates' states at the next decision [B, K].
        """
        missing = [e.name for e in self._values() if e.model is None]
        if missing:
            raise ValueError(f"entries {missing} have no teammate model, so no likelihood")
        models = [e.model for e in self._values()]
        if self._bank is None or not self._bank.holds(models):  # an entry or a store changed
            self._bank = ModelBank(models) if ModelBank.supports(models) else None
        if self._bank is None:
            return torch.stack([m.likelihood(s, x, x_next) for m in models])
        return self._bank.likelihood(s, x, x_next)

    def check_compatible(
        self, feature_set: str, num_features: int, num_actions: int, num_teammates: int
    ) -> None:
        """Raises LibraryError naming every field where the library and the environment differ."""
        m, args = self.meta, (feature_set, num_features, num_actions, num_teammates)
        env = dict(zip(("feature_set", "num_features", "num_actions", "num_teammates"), args))
        diffs = [f"{k} {getattr(m, k)!r} vs {v!r}" for k, v in env.items() if getattr(m, k) != v]
        if diffs:
            raise LibraryError(
                f"library was trained with feature_set {m.feature_set!r} ({m.num_features} "
                f"features), preset {m.preset!r}; the environment has {feature_set!r} "
                f"({num_features}). Mismatch (library vs environment): {'; '.join(diffs)}. "
                f"Train a library on this environment or configure the environment to match."
            )

    def check_env_version(self, env_version: str) -> None:
        """Raises LibraryError when another version of the environment, whose dynamics differ,
        made the library's training data."""
        found = self.meta.extra.get("env_version")
        if found != env_version:
            raise LibraryError(
                f"library was trained on data from env {found or '(unrecorded)'}; this code is "
                f"env {env_version}. Collect and train again under another experiment name "
                "(--set name=...), or remove the run folder"
            )

    def to(self, device: str | torch.device) -> PolicyLibrary:
        """Moves every Q function and teammate model to ``device``; returns self."""
        for entry in [*self.entries.values(), *([self.combined] if self.combined else [])]:
            entry.q.to(device)
            if entry.model is not None:
                entry.model.to(device)
        return self

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the library folder at ``path`` atomically (see the module doc); returns it.

        An existing library at ``path`` is replaced only once the new one is complete; a folder
        that is not a library (no manifest) and is not empty is refused with FileExistsError.
        """
        path = Path(path)
        if path.is_file() or (
            path.is_dir() and not (path / MANIFEST).is_file() and any(path.iterdir())
        ):
            raise FileExistsError(f"{path} exists and is not a policy library; not overwriting it")
        folders = [(name, e) for name, e in self.entries.items()]
        if self.combined is not None:
            folders.append((COMBINED_DIR, self.combined))
        manifest = {
            "format_version": FORMAT_VERSION,
            "plastic_torch_version": __version__,
            "torch_version": torch.__version__,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "meta": self.meta.to_dict(),
            "entries": [_entry_record(e, name) for name, e in self.entries.items()],
            "combined": self.combined and _entry_record(self.combined, COMBINED_DIR),
        }
        try:
            manifest_text = json.dumps(manifest, indent=2)
        except (TypeError, ValueError) as err:
            raise ValueError(f"library meta.extra or an entry's info is not JSON ({err})") from err
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.saving-", dir=path.parent))
        try:
            for folder, entry in folders:
                _write_entry(entry, tmp / folder)
            _write(tmp / MANIFEST, manifest_text)  # last: marks the folder complete
            _swap_in(tmp, path)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, device: str | torch.device = "cpu") -> PolicyLibrary:
        """Rebuilds a saved library, its tensors loaded onto ``device``.

        Raises:
            FileNotFoundError: no folder or no manifest at ``path``.
            LibraryError: a corrupt manifest or tensor file (named), or an unsupported format.
        """
        root, device = Path(path), torch.device(device)
        file = root / MANIFEST
        if not root.is_dir():
            raise FileNotFoundError(f"no policy library at {root}: the folder does not exist")
        if not file.is_file():
            raise FileNotFoundError(f"{root} is not a policy library: {MANIFEST} is missing")
        manifest = _read_json(file)
        version = _get(manifest, "format_version", file)
        if version not in SUPPORTED_FORMATS:
            raise LibraryError(
                f"{file}: format_version {version!r} is not supported; plastic_torch "
                f"{__version__} reads format version(s) {list(SUPPORTED_FORMATS)}. Use the "
                f"plastic_torch version that wrote it ({manifest.get('plastic_torch_version')})"
            )
        try:
            meta = LibraryMeta.from_dict(_get(manifest, "meta", file))
            combined = manifest.get("combined")
            return cls(
                meta,
                [_load_entry(root, r, device) for r in _get(manifest, "entries", file)],
                None if combined is None else _load_entry(root, combined, device),
            )
        except LibraryError:
            raise
        except (TypeError, ValueError, KeyError, AttributeError) as err:
            raise LibraryError(f"{file} is inconsistent: {err}") from err


def _entry_record(entry: LibraryEntry, folder: str) -> dict:
    files = {"q": f"{folder}/q.pt", "q_spec": f"{folder}/q.json"}
    if entry.model is not None:
        files |= {"model": f"{folder}/model.pt", "model_spec": f"{folder}/model.json"}
    return {"name": entry.name, "files": files, "info": entry.info}


def _write_entry(entry: LibraryEntry, folder: Path) -> None:
    folder.mkdir()
    _write(folder / "q.pt", entry.q)
    _write(folder / "q.json", json.dumps(entry.q.spec(), indent=2))
    if (m := entry.model) is not None:
        _write(folder / "model.pt", m)
        spec = {"num_stored": len(m), "state_dim": m.state_dim, "teammate_dim": m.teammate_dim}
        _write(folder / "model.json", json.dumps({**spec, "config": m.config.to_dict()}, indent=2))


def _write(file: Path, content: str | nn.Module) -> None:
    """Writes text, or a module's state_dict (on CPU) via torch.save, and fsyncs the file."""
    with open(file, "wb") as f:
        if isinstance(content, str):
            f.write(content.encode("utf-8"))
        else:
            torch.save({k: v.detach().cpu() for k, v in content.state_dict().items()}, f)
        f.flush()
        os.fsync(f.fileno())


def _swap_in(tmp: Path, path: Path) -> None:
    """Renames the finished ``tmp`` folder to ``path``, moving an old one aside first."""
    old = path.with_name(f".{path.name}.old-{uuid.uuid4().hex[:8]}") if path.exists() else None
    if old is not None:
        os.replace(path, old)
    try:
        os.replace(tmp, path)
    except BaseException:
        if old is not None:
            os.replace(old, path)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _get(data: object, key: str, file: Path) -> object:
    if not isinstance(data, dict) or key not in data:
        raise LibraryError(f"{file}: missing key {key!r}; the library is corrupt, save it again")
    return data[key]


def _read_json(file: Path) -> dict:
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise LibraryError(f"{file} is not valid JSON ({err}); the library is corrupt") from err
    if not isinstance(data, dict):
        raise LibraryError(f"{file} should hold a JSON object, got {type(data).__name__}")
    return data


def _file(root: Path, files: object, key: str) -> Path:
    """The existing library file that the manifest's ``files[key]`` names."""
    file = (root / str(_get(files, key, root / MANIFEST))).resolve()
    if root.resolve() not in file.parents:
        raise LibraryError(f"{root / MANIFEST}: file {file} lies outside the library folder")
    if not file.is_file():
        raise LibraryError(f"{file} is missing: the library is incomplete, save it again")
    return file


def _rebuild(
    root: Path, files: object, key: str, build: Callable[[dict], nn.Module], device: torch.device
) -> nn.Module:
    """Builds a module from ``files[key + "_spec"]`` (JSON), then loads ``files[key]`` into it."""
    spec_file = _file(root, files, f"{key}_spec")
    spec = _read_json(spec_file)
    try:
        module = build(spec)
    except (KeyError, TypeError, ValueError) as err:
        raise LibraryError(f"{spec_file} is not a valid {key} spec ({err})") from err
    state_file = _file(root, files, key)
    try:
        module.load_state_dict(torch.load(state_file, weights_only=True, map_location=device))
    except Exception as err:
        msg = str(err).strip().split(". ")[0][:160] or type(err).__name__
        raise LibraryError(f"{state_file} is corrupt or truncated ({msg}); save it again") from err
    return module.to(device)


def _build_model(spec: dict) -> NearestNeighborModel:
    sizes = (int(spec["num_stored"]), int(spec["state_dim"]), int(spec["teammate_dim"]))
    # a spec from before the prediction field predicted by displacement, the only form then
    config = {"prediction": "displacement", **spec["config"]}
    return NearestNeighborModel.empty(*sizes, TeammateModelConfig(**config))


def _load_entry(root: Path, record: dict, device: torch.device) -> LibraryEntry:
    name, files = _get(record, "name", root / MANIFEST), _get(record, "files", root / MANIFEST)
    q = _rebuild(root, files, "q", QFunction.from_spec, device)
    model = _rebuild(root, files, "model", _build_model, device) if "model" in files else None
    return LibraryEntry(name, q, model, dict(record.get("info", {})))
