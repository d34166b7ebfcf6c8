"""Parameters of the simulated world and of the HFO task.

Two frozen dataclasses:

* :class:`ServerParams` -- the rcssserver 15.2.2 defaults (the server version LARG/HFO builds),
  named as in ``server.conf`` / ``player.conf``, each with its unit. Source: rcssserver
  ``serverparam.cpp`` and ``playerparam.cpp`` defaults, as summarised in ``shared/DESIGN.md`` §1.
* :class:`HFOConfig` -- the Half Field Offense task: team sizes, start rules, time limits and
  noise. Named presets (``limited``, ``full``, ``hfo_later``) and TOML loading with strict
  validation (an unknown key or an impossible value raises :class:`ConfigError` naming the key).

All lengths are metres, speeds metres/cycle, angles degrees, one cycle is 100 ms.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from envs.hfo.config_util import ConfigError, strict_from_dict

__all__ = [
    "PRESETS",
    "START_RULES",
    "ConfigError",
    "HFOConfig",
    "ServerParams",
    "check_fields",
    "load_toml",
]


@dataclass(frozen=True)
class ServerParams:
    """rcssserver 15.2.2 default parameters (units in the comments; default player type)."""

    # --- field (rcssserver ServerParam constants) ---
    pitch_length: float = 105.0  # m
    pitch_width: float = 68.0  # m
    goal_width: float = 14.02  # m, posts at y = +-7.01
    goal_post_radius: float = 0.06  # m
    penalty_area_length: float = 16.5  # m
    penalty_area_width: float = 40.32  # m
    pitch_margin: float = 5.0  # m, players are kept within the pitch plus this margin

    # --- ball ---
    ball_size: float = 0.085  # m, radius
    ball_decay: float = 0.94  # velocity kept per cycle
    ball_rand: float = 0.05  # movement noise, fraction of speed
    ball_speed_max: float = 3.0  # m/cycle
    ball_accel_max: float = 2.7  # m/cycle^2

    # --- player (default heterogeneous type 0) ---
    player_size: float = 0.3  # m, radius
    player_decay: float = 0.4  # velocity kept per cycle
    player_rand: float = 0.1  # movement and turn noise, fraction
    player_speed_max: float = 1.05  # m/cycle
    player_accel_max: float = 1.0  # m/cycle^2
    inertia_moment: float = 5.0  # turn inertia: turn = moment / (1 + inertia_moment * speed)
    kickable_margin: float = 0.7  # m, beyond player_size + ball_size

    # --- commands ---
    max_power: float = 100.0  # dash / kick power bound
    min_power: float = -100.0
    max_moment: float = 180.0  # deg, turn moment bound
    min_moment: float = -180.0
    dash_power_rate: float = 0.006  # accel per unit dash power
    dash_angle_step: float = 45.0  # deg: dash directions are rounded to its multiples (0: any)
    side_dash_rate: float = 0.4  # dash rate at 90 deg off the body direction
    back_dash_rate: float = 0.6  # dash rate at 180 deg off the body direction
    kick_power_rate: float = 0.027  # accel per unit kick power
    kick_rand: float = 0.1  # kick noise factor

    # --- stamina ---
    stamina_max: float = 8000.0
    stamina_inc_max: float = 45.0  # recovered per cycle (times recovery)
    stamina_capacity: float = 130600.0  # total stamina that can be recovered in an episode
    extra_stamina: float = 50.0  # dash power available below zero stamina (default type)
    recover_dec_thr: float = 0.3  # fraction of stamina_max below which recovery decays
    recover_dec: float = 0.002
    recover_min: float = 0.5
    effort_dec_thr: float = 0.3  # fraction of stamina_max below which effort decays
    effort_dec: float = 0.005
    effort_inc_thr: float = 0.6  # fraction of stamina_max above which effort recovers
    effort_inc: float = 0.01
    effort_min: float = 0.6
    effort_max: float = 1.0

    # --- collisions (rcssserver Stadium::collisions) ---
    collision_vel_factor: float = -0.1  # velocity factor of objects that collided

    @property
    def kickable_area(self) -> float:
        """Centre-to-centre distance within which a player can kick: 1.085 m."""
        return self.player_size + self.ball_size + self.kickable_margin

    @property
    def goal_line_x(self) -> float:
        """x of the attacked goal line (the offense attacks +x)."""
        return self.pitch_length / 2

    @property
    def goal_half_width(self) -> float:
        return self.goal_width / 2


START_RULES: dict[str, dict[str, float]] = {
    # The paper's rules (Barrett & Stone 2015; HFO of 2014): ball in the 25 % of the half
    # nearest the midline, defenders in the back half of their half.
    "paper": {
        "ball_x_min_frac": 0.0,
        "ball_x_max_frac": 0.25,
        "defense_x_min_frac": 0.5,
        "defense_x_max_frac": 1.0,
    },
    # LARG/HFO's later trainer: ball x in [0, 10.5] m, defenders x in [42, 52.5] m.
    "hfo_later": {
        "ball_x_min_frac": 0.0,
        "ball_x_max_frac": 0.2,
        "defense_x_min_frac": 0.8,
        "defense_x_max_frac": 1.0,
    },
}

MAX_PLAYERS_PER_SIDE = 11


@dataclass(frozen=True)
class HFOConfig:
    """The Half Field Offense task (the paper's rules by default).

    Offense players are indexed first, the ad hoc agent (when present) is offense player 0; the
    first defense player is the goalie.
    """

    num_offense: int = 2  # offense players, the ad hoc agent included (limited 2, full 4)
    num_defense: int = 2  # defense players, the goalie included (limited 2, full 5)
    start_rules: str = "paper"  # one of START_RULES: "paper" or "hfo_later"
    ball_y_frac: float = 0.8  # ball and defenders start with |y| <= ball_y_frac * pitch_width / 2
    offense_square_frac: float = 0.2  # edge of the square around the ball, fraction of pitch length
    offense_shift_frac: float = 0.1  # offense shift U[0, frac * pitch length] on each axis
    untouched_time: int = 100  # cycles with no player near the ball before OUT_OF_TIME
    time_limit: int = 500  # cycles before OUT_OF_TIME (the paper: 50 s)
    defender_capture_cycles: int = 2  # cycles a field defender must hold the ball to capture it
    deterministic: bool = False  # zero every noise (HFO --deterministic)
    server: ServerParams = field(default_factory=ServerParams)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> HFOConfig:
        """A named preset (``limited``, ``full``, ``hfo_later``, ``full_hfo_later``)."""
        if name not in PRESETS:
            raise ConfigError(f"unknown HFO preset {name!r}; allowed: {sorted(PRESETS)}")
        return cls.from_dict({**PRESETS[name], **overrides}, where=f"preset {name!r}")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "hfo") -> HFOConfig:
        """Build from a plain dict (a TOML table), rejecting unknown keys by name.

        The key ``preset`` names a starting preset whose fields the other keys override.
        """
        data = dict(data)
        if "preset" in data:
            name = data.pop("preset")
            if name not in PRESETS:
                raise ConfigError(
                    f"[{where}] preset = {name!r} is unknown; allowed: {sorted(PRESETS)}"
                )
            data = {**PRESETS[name], **data}
        server = data.pop("server", {})
        if not isinstance(server, dict):
            raise ConfigError(f"[{where}] server must be a table of ServerParams fields")
        server = strict_from_dict(ServerParams, server, f"{where}.server")
        return strict_from_dict(cls, {**data, "server": server}, where, also_allowed=["preset"])

    @classmethod
    def from_toml(cls, path: str | Path, table: str = "hfo") -> HFOConfig:
        """Load the ``[hfo]`` table of a TOML file."""
        doc = load_toml(path)
        return cls.from_dict(doc.get(table, {}), where=f"{path}:[{table}]")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def num_players(self) -> int:
        return self.num_offense + self.num_defense


def check_fields(cfg: HFOConfig) -> None:
    """Raise :class:`ConfigError` naming the first impossible value of ``cfg``."""
    if not 1 <= cfg.num_offense <= MAX_PLAYERS_PER_SIDE:
        raise ConfigError(
            f"num_offense = {cfg.num_offense}: a side fields 1..{MAX_PLAYERS_PER_SIDE} players"
        )
    if not 0 <= cfg.num_defense <= MAX_PLAYERS_PER_SIDE:
        raise ConfigError(
            f"num_defense = {cfg.num_defense}: a side fields 0..{MAX_PLAYERS_PER_SIDE} players"
        )
    if cfg.start_rules not in START_RULES:
        raise ConfigError(
            f"start_rules = {cfg.start_rules!r} is unknown; allowed: {sorted(START_RULES)}"
        )
    for name in ("ball_y_frac", "offense_square_frac", "offense_shift_frac"):
        value = getattr(cfg, name)
        if not 0.0 <= value <= 1.0:
            raise ConfigError(f"{name} = {value}: must lie in [0, 1]")
    for name in ("untouched_time", "time_limit", "defender_capture_cycles"):
        value = getattr(cfg, name)
        if value <= 0:
            raise ConfigError(f"{name} = {value}: must be a positive number of cycles")


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning a missing file or a syntax error into a :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"config file {path} is not valid TOML: {err}") from err


PRESETS: dict[str, dict[str, Any]] = {
    "limited": {"num_offense": 2, "num_defense": 2, "start_rules": "paper"},
    "full": {"num_offense": 4, "num_defense": 5, "start_rules": "paper"},
    "hfo_later": {"num_offense": 2, "num_defense": 2, "start_rules": "hfo_later"},
    "full_hfo_later": {"num_offense": 4, "num_defense": 5, "start_rules": "hfo_later"},
}
