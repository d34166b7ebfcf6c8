"""An experiment's configuration: one TOML file, a table per concern, every CLI flag a field.

```toml
name = "limited"   # the run folder is runs/<name>__<seed>/
seed = 0           # the one seed: every random stream derives from it (plastic_torch.app.seeds)
device = "cpu"     # where every stage simulates, fits and evaluates ("cuda", "cuda:1", ...)
[hfo]        # the task: envs.hfo.HFOConfig (preset, time_limit, ...)
[env]        # the ad hoc agent's environment: teammates, feature_set, off_ball_cycles
[collect]    # CollectSettings: episodes per type, shards, which types
[q]          # plastic_torch.q_function.QConfig (with a [q.tile_coding] table)
[fqi]        # plastic_torch.fqi.FQIConfig
[model]      # plastic_torch.teammate_model.TeammateModelConfig
[train]      # TrainSettings: the combined policy's data
[workers]    # plastic_torch.workers.WorkerSettings: a process per core (default), local, Ray
[evaluate]   # EvaluateSettings: the paper's protocol (trials, episodes, methods)
[crossplay]  # CrossPlaySettings: episodes per cell
[playstyles] # PlayStylesSettings: episodes per policy and type
[heldout]    # HeldoutSettings: sampled teams
[capacity]   # CapacitySettings: the teammate-model capacity study
[render] [behaviors] [responses] [identify] [sanity] [soak] [bench]   # the tools' settings
```

Every table is optional (defaults apply). An unknown table or key, a wrong type or an impossible
value is an error naming the key. Seeds are not set per table: ``[collect]``, ``[q]``, ``[fqi]``
and ``[model]`` take theirs from the top-level ``seed`` (:func:`~plastic_torch.app.seeds.
derive_seed`). :func:`load_experiment` applies ``--set table.key=value`` overrides and the
flags' values (:data:`plastic_torch.app.cli.FLAGS` maps each flag to its field).
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from envs.hfo.behaviors import STYLES, resolve_teammate
from envs.hfo.params import HFOConfig, load_toml
from plastic_torch.app.overrides import apply_overrides, set_path
from plastic_torch.app.seeds import derive_seed
from plastic_torch.collect import CollectConfig
from plastic_torch.configs import check_device, strict_from_dict
from plastic_torch.fqi import FQIConfig
from plastic_torch.q_function import QConfig
from plastic_torch.teammate_model import TeammateModelConfig
from plastic_torch.workers import WorkerSettings

__all__ = [
    "BehaviorSettings",
    "BenchSettings",
    "CapacitySettings",
    "CollectSettings",
    "CrossPlaySettings",
    "EnvSettings",
    "EvaluateSettings",
    "ExperimentConfig",
    "HeldoutSettings",
    "RenderSettings",
    "SanitySettings",
    "SoakSettings",
    "TrainSettings",
    "field_type",
    "load_experiment",
    "to_toml",
]

METHODS = ("plastic", "correct", "random", "combined", "bandit", "down_one")


def _names(value: Any, key: str) -> tuple[str, ...]:
    """A list of names as a tuple; a bare string is refused (it would be split into letters)."""
    if isinstance(value, str):
        raise ValueError(f"{key} = {value!r} must be a list of names, e.g. [{value!r}]")
    out = tuple(value)
    if not all(isinstance(v, str) and v for v in out):
        raise ValueError(f"{key} = {value!r}: every entry must be a non-empty name")
    return out


def _positive(obj: Any, *names: str, allow_zero: tuple[str, ...] = ()) -> None:
    """Each named field an int >= 1 (>= 0 for those in ``allow_zero``), else ValueError."""
    for name in names:
        value, low = getattr(obj, name), 0 if name in allow_zero else 1
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name} = {value!r}: must be an integer >= {low}")


@dataclass(frozen=True)
class EnvSettings:
    """The ad hoc agent's environment."""

    teammates: tuple[str, ...] = tuple(STYLES)
    """The teammate types: the library's entries (built-in names or ``module:Class``)."""
    feature_set: str | None = None
    """None: the preset's ("paper" in limited, "hfo" in full)."""
    off_ball_cycles: int = 5
    """Cycles an off-ball move lasts."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "teammates", _names(self.teammates, "teammates"))
        if not self.teammates:
            raise ValueError("teammates = []: name at least one teammate type")
        _positive(self, "off_ball_cycles")


@dataclass(frozen=True)
class CollectSettings(CollectConfig):
    """Exploration data (see :class:`~plastic_torch.collect.CollectConfig`), plus which types."""

    types: tuple[str, ...] | None = None
    """Collect only these of ``[env] teammates`` (None: all). Each type's data does not depend
    on which others are collected."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.types is not None:
            object.__setattr__(self, "types", _names(self.types, "types"))


@dataclass(frozen=True)
class TrainSettings:
    """What ``plastic train`` fits beyond each type's FQI and model."""

    combined_per_type: int | None = 200_000
    """Transitions per type in the combined policy's data (None: all; the paper used all, which
    at 100,000 episodes x 7 types exceeds 8 GB here)."""
    allow_partial: bool = False
    """Train on an unfinished collection (default: refused, naming the missing shards)."""


@dataclass(frozen=True)
class EvaluateSettings:
    """The paper's protocol (section 6): trials x episodes per method."""

    trials: int = 1000
    """Trials per method; each draws its team uniformly from the library's types."""
    episodes: int = 25
    """Episodes per trial (the paper's figures: 25)."""
    methods: tuple[str, ...] = METHODS
    """Registered selectors, and ``down_one`` (the team without the ad hoc agent)."""
    results: str = "results"
    """Output folder inside the run folder (another name keeps earlier results)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "methods", _names(self.methods, "methods"))
        _positive(self, "trials", "episodes")
        if not self.results or "/" in self.results or self.results.startswith("."):
            raise ValueError(f"results = {self.results!r}: a plain folder name")


@dataclass(frozen=True)
class CrossPlaySettings:
    """The cross-play matrix: each library policy (and references) with each type."""

    episodes: int = 1000
    """Episodes per cell (``reproduce``: 0 skips the cross-play)."""

    def __post_init__(self) -> None:
        _positive(self, "episodes", allow_zero=("episodes",))


@dataclass(frozen=True)
class PlayStylesSettings:
    """``plastic playstyles``: what each library policy does with each type."""

    episodes: int = 500
    """Episodes per policy and type."""

    def __post_init__(self) -> None:
        _positive(self, "episodes")


@dataclass(frozen=True)
class HeldoutSettings:
    """Evaluations with types the library was not trained with."""

    types: int = 7
    """Teams drawn by ``sample_teams`` for the sampled held-out evaluation."""
    variants: tuple[str, ...] = ("plastic_returns",)
    """Registered selectors beyond the paper, run in both settings beside the paper's methods
    (``plastic``, ``combined``, ``bandit``, ``random``), given the library's own cross-play."""

    def __post_init__(self) -> None:
        _positive(self, "types")
        object.__setattr__(self, "variants", _names(self.variants, "heldout.variants"))
        paper = sorted(set(self.variants) & {"plastic", "combined", "bandit", "random"})
        if paper or len(set(self.variants)) < len(self.variants):
            raise ValueError(
                f"heldout.variants = {list(self.variants)}: the paper's methods always run "
                f"({paper} named again) and each variant runs once"
            )


@dataclass(frozen=True)
class CapacitySettings:
    """The teammate-model capacity study (speed and accuracy)."""

    capacities: tuple[int, ...] = (2000, 10_000, 50_000, 200_000)
    """Stored transitions per model, one record each."""
    test_episodes: int = 500
    """Episodes per type held out of the models to test them."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "capacities", tuple(self.capacities))
        if not self.capacities or any(
            isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in self.capacities
        ):
            raise ValueError(f"capacities = {self.capacities!r}: positive integers")
        _positive(self, "test_episodes")


@dataclass(frozen=True)
class RenderSettings:
    """``plastic render``: a start state and replays."""

    seed: int = 0
    """Seed of the start state and the replays."""
    max_cycles: int | None = None
    """Cycles per replay at most (None: to the episode's end)."""
    out: str | None = None
    """Output folder (None: runs/render/<name>__<seed>/)."""
    teammate: str = "all"
    """A teammate type, 'all' (each built-in style) or 'random' commands."""
    gif: bool = False
    """Also write animated GIFs."""


@dataclass(frozen=True)
class _ReportSettings:
    """A report over all-scripted and reference-agent matches."""

    episodes: int = 2000
    """Episodes per row (per teammate type, per player set)."""
    seed: int = 0
    """Seed of the matches."""
    out: str | None = None
    """The markdown file (None: runs/<report>/<name>.md)."""

    def __post_init__(self) -> None:
        _positive(self, "episodes")


@dataclass(frozen=True)
class BehaviorSettings(_ReportSettings):
    """``plastic behaviors``: the behaviour report of the teammate zoo."""

    down_one: bool = False
    """Report the team without role 0, the ad hoc agent's place (Down One: 1v2 / 3v5),
    instead of the whole team."""


@dataclass(frozen=True)
class ResponsesSettings(_ReportSettings):
    """``plastic responses``: the best-response table of the configured teammate types (each
    designed response and the heuristic with each type, episodes per cell)."""

    role_swap: bool = False
    """Play the all-scripted role-swap table instead (built-in TeamStyle types only)."""


@dataclass(frozen=True)
class IdentifySettings(_ReportSettings):
    """``plastic identify``: how well the teammates' movement tells their type (a
    nearest-neighbour classifier, trained on ``seed``, tested on ``seed + 1``)."""

    episodes: int = 300
    """Episodes per type, for testing (and for training, unless ``train_episodes``)."""
    train_episodes: int | None = None
    """Episodes per type the classifier is trained on (None: ``episodes``); its accuracy grows
    with them."""
    agent: str = "heuristic"
    """The agent that plays beside the teammates: 'heuristic' or 'random'."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.agent not in ("heuristic", "random"):
            raise ValueError(f"identify.agent = {self.agent!r}; allowed: 'heuristic', 'random'")
        if self.train_episodes is not None and self.train_episodes < 1:
            raise ValueError(f"identify.train_episodes = {self.train_episodes}: must be >= 1")


@dataclass(frozen=True)
class SanitySettings(_ReportSettings):
    """``plastic sanity``: scoring rates of reference agents, Down One and scripted teams."""


@dataclass(frozen=True)
class SoakSettings:
    """``plastic soak``: a long all-scripted run checked every cycle."""

    episodes: int = 1_000_000
    """Episodes to play."""
    num_envs: int = 4096
    """Episodes in parallel."""
    seed: int = 0
    """Seed of the run."""
    out: str | None = None
    """Also write the JSON record here."""

    def __post_init__(self) -> None:
        _positive(self, "episodes", "num_envs")


@dataclass(frozen=True)
class BenchSettings:
    """``plastic bench``: throughput and memory records."""

    name: tuple[str, ...] | None = None
    """Benchmark names (None: all)."""
    num_envs: tuple[int, ...] = (256, 1024, 4096)
    """Batch sizes."""
    seconds: float = 3.0
    """Measuring time per record."""
    in_process: bool = False
    """Measure in this process (default: a subprocess per record)."""
    against: str | None = None
    """Measure each name against this one, alternately in one process (their ratio)."""
    rounds: int = 10
    """Rounds of ``against``."""
    out: str | None = None
    """Also write the JSON here."""

    def __post_init__(self) -> None:
        if self.name is not None:
            object.__setattr__(self, "name", _names(self.name, "name"))
        object.__setattr__(self, "num_envs", tuple(self.num_envs))
        _positive(self, "rounds")


_TABLES: dict[str, type] = {
    "env": EnvSettings,
    "collect": CollectSettings,
    "q": QConfig,
    "fqi": FQIConfig,
    "model": TeammateModelConfig,
    "train": TrainSettings,
    "workers": WorkerSettings,
    "evaluate": EvaluateSettings,
    "crossplay": CrossPlaySettings,
    "playstyles": PlayStylesSettings,
    "heldout": HeldoutSettings,
    "capacity": CapacitySettings,
    "render": RenderSettings,
    "behaviors": BehaviorSettings,
    "responses": ResponsesSettings,
    "identify": IdentifySettings,
    "sanity": SanitySettings,
    "soak": SoakSettings,
    "bench": BenchSettings,
}
# the tables whose ``seed`` field comes from a stream; collect's is the base of its shards' seeds
# (shard k plays from CollectConfig.seed + k = derive_seed(seed, "collect.env", k))
_SEEDED = {
    "collect": ("collect.env", 0),
    "q": ("train.q_init",),
    "fqi": ("train.fqi",),
    "model": ("train.model",),
}
_TOP = {"name": str, "seed": int, "device": str}


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: its name, seed and device, and a table per concern."""

    name: str = "limited"
    seed: int = 0
    device: str = "cpu"
    hfo: dict[str, Any] = field(default_factory=lambda: {"preset": "limited"})
    env: EnvSettings = field(default_factory=EnvSettings)
    collect: CollectSettings = field(default_factory=CollectSettings)
    q: QConfig = field(default_factory=QConfig)
    fqi: FQIConfig = field(default_factory=FQIConfig)
    model: TeammateModelConfig = field(default_factory=TeammateModelConfig)
    train: TrainSettings = field(default_factory=TrainSettings)
    workers: WorkerSettings = field(default_factory=WorkerSettings)
    evaluate: EvaluateSettings = field(default_factory=EvaluateSettings)
    crossplay: CrossPlaySettings = field(default_factory=CrossPlaySettings)
    playstyles: PlayStylesSettings = field(default_factory=PlayStylesSettings)
    heldout: HeldoutSettings = field(default_factory=HeldoutSettings)
    capacity: CapacitySettings = field(default_factory=CapacitySettings)
    render: RenderSettings = field(default_factory=RenderSettings)
    behaviors: BehaviorSettings = field(default_factory=BehaviorSettings)
    responses: ResponsesSettings = field(default_factory=ResponsesSettings)
    identify: IdentifySettings = field(default_factory=IdentifySettings)
    sanity: SanitySettings = field(default_factory=SanitySettings)
    soak: SoakSettings = field(default_factory=SoakSettings)
    bench: BenchSettings = field(default_factory=BenchSettings)

    @property
    def preset(self) -> str:
        return str(self.hfo.get("preset", "limited"))

    def hfo_config(self) -> HFOConfig:
        """The task (``[hfo]`` resolved against its preset)."""
        return HFOConfig.from_dict(self.hfo, where="hfo")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def field_type(path: str) -> Any:
    """The type hint of a config field by its dotted path (``evaluate.trials``, ``seed``,
    ``hfo.preset``: ``[hfo]`` keys are HFOConfig's). KeyError for an unknown path."""
    if path in _TOP:
        return _TOP[path]
    table, _, key = path.partition(".")
    cls = HFOConfig if table == "hfo" else _TABLES.get(table)
    hints = typing.get_type_hints(cls) if cls is not None else {}
    if key == "preset" and table == "hfo":
        return str
    if key not in hints:
        raise KeyError(f"no config field {path!r}")
    return hints[key]


def _without_seed(table: str, data: dict[str, Any]) -> dict[str, Any]:
    if "seed" in data:
        raise ValueError(
            f"[{table}] seed: a table takes its seed from the experiment's top-level seed "
            "(plastic_torch.app.seeds); set `seed = ...` at the top of the config instead"
        )
    return data


def _table(name: str, data: Any, seed: int, device: str) -> Any:
    cls = _TABLES[name]
    data = dict(data) if isinstance(data, dict) else data
    if name in _SEEDED and isinstance(data, dict):
        data = {**_without_seed(name, data), "seed": derive_seed(seed, *_SEEDED[name])}
    if name == "fqi" and isinstance(data, dict):
        if "device" in data and data["device"] != device:
            raise ValueError(
                f"[fqi] device = {data['device']!r} differs from the experiment's device = "
                f"{device!r}: set the top-level device (or --device), which every stage uses"
            )
        data["device"] = device
    if name == "workers" and isinstance(data, dict) and device != "cpu":
        data.setdefault("backend", "local")  # one process owns the GPU unless told otherwise
    return strict_from_dict(cls, data, name)


def load_experiment(
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    values: dict[str, Any] | None = None,
) -> ExperimentConfig:
    """An experiment from a TOML file (defaults when None), then ``--set`` overrides
    (``table.key=value`` as TOML values), then ``values`` (dotted path -> value, the flags).

    Raises:
        ValueError (or envs.hfo's ConfigError): a missing or invalid file, an unknown table or
        key, a wrong type or an impossible value, named.
    """
    doc = load_toml(path) if path is not None else {}
    if path is not None and not doc:
        raise ValueError(
            f"{path} sets nothing: it would run the paper's budget (100,000 episodes per type) "
            f"as experiment {Path(path).stem!r}; start from configs/smoke.toml (small) or "
            "configs/limited.toml (the paper's)"
        )
    doc = apply_overrides(doc, overrides or [])
    for key, value in (values or {}).items():
        set_path(doc, key, value)
    unknown = sorted(set(doc) - set(_TABLES) - set(_TOP) - {"hfo"})
    if unknown:
        allowed = sorted({*_TABLES, *_TOP, "hfo"})
        raise ValueError(f"unknown table(s) or key(s) {unknown}; allowed: {allowed}")
    for key, kind in _TOP.items():
        if key in doc and (not isinstance(doc[key], kind) or isinstance(doc[key], bool)):
            raise ValueError(f"{key} = {doc[key]!r} must be a {kind.__name__}")
    seed = doc.get("seed", 0)
    device = check_device(doc.get("device", "cpu"))
    hfo = dict(doc.get("hfo", {"preset": "limited"}))
    HFOConfig.from_dict(hfo, where="hfo")  # refused now, before any stage writes anything
    tables = {name: _table(name, doc.get(name, {}), seed, device) for name in _TABLES}
    if tables["workers"].backend == "ray" and device != "cpu":
        raise ValueError(
            f"workers.backend = 'ray' with device = {device!r}: Ray tasks are given no GPU here; "
            "run GPU stages with the local backend"
        )
    exp = ExperimentConfig(
        name=doc.get("name", Path(path).stem if path else str(hfo.get("preset", "limited"))),
        seed=seed,
        device=device,
        hfo=hfo,
        **tables,
    )
    for name in exp.env.teammates:  # a type that does not resolve stops here, before any work
        try:
            resolve_teammate(name)
        except (KeyError, ValueError, ImportError, AttributeError, TypeError) as err:
            raise ValueError(f"[env] teammates: {name!r} is not a teammate type ({err})") from None
    unknown_types = sorted(set(exp.collect.types or ()) - set(exp.env.teammates))
    if unknown_types:
        raise ValueError(
            f"[collect] types {unknown_types} are not in [env] teammates {list(exp.env.teammates)}"
        )
    return exp


def config_document(exp: ExperimentConfig) -> dict[str, Any]:
    """The resolved config as a config file gives it: every field, less the derived seeds (they
    follow from ``seed``) and ``fqi.device`` (it follows from ``device``)."""
    doc = exp.to_dict()
    for table in _SEEDED:
        doc[table].pop("seed", None)
    doc["fqi"].pop("device", None)
    return doc


def to_toml(exp: ExperimentConfig) -> str:
    """The resolved config as TOML (what ``config.toml`` in a run folder holds:
    :func:`config_document`); a field whose value is None is written as a comment, since TOML
    has no null."""
    doc = config_document(exp)
    lines = [f"{k} = {_toml_value(doc.pop(k))}" for k in ("name", "seed", "device")]
    lines += _toml_tables(doc, [])
    return "\n".join(lines) + "\n"


def _toml_tables(doc: dict[str, Any], prefix: list[str]) -> list[str]:
    lines: list[str] = []
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict)}
    if prefix:
        lines += ["", f"[{'.'.join(prefix)}]"]
    for key, value in scalars.items():
        lines.append(f"# {key} = None" if value is None else f"{key} = {_toml_value(value)}")
    for key, value in doc.items():
        if isinstance(value, dict):
            lines += _toml_tables(value, [*prefix, key])
    return lines


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value if v is not None) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")
