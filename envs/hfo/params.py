"""Parameters of the simulated world and of the HFO task.

Two frozen dataclasses:

* :class:`ServerParams` -- the rcssserver 15.2.2 defaults (the server version LARG/HFO builds),
  named as in ``server.conf`` / ``player.conf``, each with its unit. Source: rcssserver
  ``serverparam.cpp`` and ``playerparam.cpp`` defaults, as summarised in ``shared/DESIGN.md`` §1.
* :class:`HFOConfig` -- the Half Field Offense task: team sizes, start rules, referee rules, time
  limits and noise. Named presets (``limited``, ``full``, ``hfo_later``, ``paper_2015`` and
  their ``full_`` versions) and TOML loading with strict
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
    "HFO_OFFSETS",
    "PRESETS",
    "REFEREES",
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
    goal_width: float = 14.02  # m, the mouth between the posts' inner edges is |y| <= 7.01
    goal_post_radius: float = 0.06  # m; posts centred at (52.44, +-7.07): see ``post_centres``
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

    # --- tackle (serverparam.cpp defaults; player.cpp ``Player::tackle``, protocol >= 12) ---
    tackle_dist: float = 2.0  # m, body-frame reach ahead: fail prob (x / tackle_dist)^exponent + ..
    tackle_back_dist: float = 0.0  # m, reach behind the body (0: a ball behind always fails)
    tackle_width: float = 1.25  # m, body-frame reach sideways: ... + (|y| / tackle_width)^exponent
    tackle_exponent: float = 6.0  # exponent of the failure probability (fouls: 10, never called)
    tackle_cycles: int = 10  # cycles a tackle takes: its own and the 9 after, commands ignored
    tackle_power_rate: float = 0.027  # ball accel per unit tackle power
    max_tackle_power: float = 100.0  # power of a tackle directed straight ahead (0 deg)
    max_back_tackle_power: float = 0.0  # power of a tackle directed backwards (180 deg)
    tackle_rand_factor: float = 2.0  # tackle noise = kick_rand x this x (pos_rate + speed_rate)

    # --- goalie catch (serverparam.cpp defaults; player.cpp ``Player::goalieCatch``) ---
    catchable_area_l: float = 1.2  # m, catch rectangle length along the catch direction
    catchable_area_w: float = 1.0  # m, catch rectangle width across it (reach ~1.30 m)
    catch_probability: float = 1.0  # success probability inside the rectangle (default type)
    catch_ban_cycle: int = 5  # cycles after a catch attempt in which the next one fails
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

    @property
    def post_centres(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Centres of the attacked goal's posts, ``(52.44, +-7.07)``: one radius inside the goal
        line and outside the mouth (rcssserver object.cpp ``nearestPost``)."""
        x = self.goal_line_x - self.goal_post_radius
        y = self.goal_half_width + self.goal_post_radius
        return ((x, y), (x, -y))


#: HFO's 10 offense offsets, in units of 0.1 x pitch length (10.5 m), from the ball: an attacker
#: starts at ball + 10.5 m x (U[0, 1)^2 + offset). LARG/HFO rcssserver ``HFORef::HFORef``
#: (``offset_x``, ``offset_y``) and the early-2015 ``Trainer.py`` ``resetPositions`` (same list).
HFO_OFFSETS: tuple[tuple[float, float], ...] = (
    (-1, -1),
    (-1, 1),
    (1, 1),
    (1, -1),
    (0, 2),
    (0, -2),
    (-2, -2),
    (-2, 2),
    (2, 2),
    (2, -2),
)

START_RULES: dict[str, dict[str, Any]] = {
    # The paper's text (Barrett & Stone 2015, section 5.1 as read in shared/DESIGN.md): ball in
    # the 25 % of the half nearest the midline; attackers on distinct random vertices of the
    # square of edge 21 m around the ball, each shifted U[0, 10.5] m on each axis; defenders in
    # the back half of their half.
    "paper": {
        "ball_x": (0.0, 13.125),
        "defense_x": (26.25, 52.5),
        "offense": "square",
        "offense_x": (0.0, 52.5),
        "offense_y": 34.0,
    },
    # LARG/HFO's later trainer (rcssserver ``HFORef::resetField`` with bin/HFO's defaults):
    # ball x in [0, 0.2 x 52.5] m, defenders x in [0.4, 0.5] x 105 m; the 10 HFO_OFFSETS
    # shuffled per episode (``std::random_shuffle``), attacker i on offset i, clamped to
    # x in [-0.1, 52.5], |y| <= 0.4 x 68 = 27.2.
    "hfo_later": {
        "ball_x": (0.0, 10.5),
        "defense_x": (42.0, 52.5),
        "offense": "shuffled_offsets",
        "offense_x": (-0.1, 52.5),
        "offense_y": 27.2,
    },
    # LARG/HFO's early-2015 trainer (git b8a5eef..3bc47bf, bin/Trainer.py ``resetPositions``):
    # ball in 0.2 x [-0.1, 52.5] + 5.25 = [5.23, 15.75] m, defenders x in [0.25, 0.375] x 105 m;
    # attacker i on HFO_OFFSETS[i] in the list's order (2v2: both on the back corners (-1, +-1)
    # of the square), clamped to the trainer's ball bounds x in [-0.1, 52.5], |y| <= 34.
    "paper_2015": {
        "ball_x": (5.23, 15.75),
        "defense_x": (26.25, 39.375),
        "offense": "fixed_offsets",
        "offense_x": (-0.1, 52.5),
        "offense_y": 34.0,
    },
}

#: Referee rule sets (see :mod:`envs.hfo.referee`): ``hfo`` is rcssserver's ``HFORef`` (HFO
#: mode, the default of every preset but ``paper_2015``); ``paper_2015`` is the early-2015
#: trainer's (``Trainer.py`` ``calcBallHolder`` / ``isGoal`` / ``isOOB``), which the paper ran.
REFEREES = ("hfo", "paper_2015")

MAX_PLAYERS_PER_SIDE = 11


@dataclass(frozen=True)
class HFOConfig:
    """The Half Field Offense task (the paper's rules by default).

    Offense players are indexed first, the ad hoc agent (when present) is offense player 0; the
    first defense player is the goalie.
    """

    num_offense: int = 2  # offense players, the ad hoc agent included (limited 2, full 4)
    num_defense: int = 2  # defense players, the goalie included (limited 2, full 5)
    start_rules: str = "paper"  # one of START_RULES: "paper", "hfo_later" or "paper_2015"
    referee: str = "hfo"  # one of REFEREES: "hfo" (HFORef) or "paper_2015" (early trainer)
    # the early-2015 trainer's goal test |y| < goal_width (the full width as the half width;
    # fixed upstream in June 2015, LARG/HFO 0f0a2ce): balls up to 14.02 m off-centre score
    wide_goal: bool = False
    ball_y_frac: float = 0.8  # ball and defenders start with |y| <= ball_y_frac * pitch_width / 2
    offense_square_frac: float = 0.2  # edge of the square around the ball, fraction of pitch length
    offense_shift_frac: float = 0.1  # offense shift U[0, frac * pitch length] on each axis
    # OUT_OF_TIME when the ball has been untouched for more than this many cycles (HFORef:
    # declared on the 102nd untouched cycle with 100, hfo_max_untouched_time)
    untouched_time: int = 100
    # OUT_OF_TIME when more than this many cycles have elapsed (the paper: 500 steps = 50 s;
    # HFORef: hfo_max_trial_time, declared on cycle 501 with 500)
    time_limit: int = 500
    defender_capture_cycles: int = 2  # cycles a field defender must hold the ball to capture it
    deterministic: bool = False  # zero every noise (HFO --deterministic)
    server: ServerParams = field(default_factory=ServerParams)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> HFOConfig:
        """A named preset (``limited``, ``full``, ``hfo_later``, ``full_hfo_later``,
        ``paper_2015``, ``full_paper_2015``)."""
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
    if cfg.referee not in REFEREES:
        raise ConfigError(f"referee = {cfg.referee!r} is unknown; allowed: {list(REFEREES)}")
    for name in ("ball_y_frac", "offense_square_frac", "offense_shift_frac"):
        value = getattr(cfg, name)
        if not 0.0 <= value <= 1.0:
            raise ConfigError(f"{name} = {value}: must lie in [0, 1]")
    for name in ("untouched_time", "time_limit", "defender_capture_cycles"):
        value = getattr(cfg, name)
        if value <= 0:
            raise ConfigError(f"{name} = {value}: must be a positive number of cycles")
    sp = cfg.server
    for name in ("tackle_dist", "tackle_width", "tackle_exponent", "catchable_area_l"):
        if getattr(sp, name) <= 0:
            raise ConfigError(f"server.{name} = {getattr(sp, name)}: must be positive")
    if sp.catchable_area_w <= 0:
        raise ConfigError(f"server.catchable_area_w = {sp.catchable_area_w}: must be positive")
    if sp.tackle_back_dist < 0:
        raise ConfigError(f"server.tackle_back_dist = {sp.tackle_back_dist}: must be >= 0")
    if not 0.0 <= sp.catch_probability <= 1.0:
        raise ConfigError(f"server.catch_probability = {sp.catch_probability}: must lie in [0, 1]")
    if sp.tackle_cycles < 1 or sp.catch_ban_cycle < 0:
        raise ConfigError(
            f"server.tackle_cycles = {sp.tackle_cycles} (>= 1) / server.catch_ban_cycle = "
            f"{sp.catch_ban_cycle} (>= 0): impossible number of cycles"
        )


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning a missing file or a syntax error into a :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"config file {path} is not valid TOML: {err}") from err


_HFO_LATER = {"start_rules": "hfo_later", "time_limit": 1000}  # bin/HFO --frames-per-trial 1000
_PAPER_2015 = {"start_rules": "paper_2015", "referee": "paper_2015"}

PRESETS: dict[str, dict[str, Any]] = {
    "limited": {"num_offense": 2, "num_defense": 2, "start_rules": "paper"},
    "full": {"num_offense": 4, "num_defense": 5, "start_rules": "paper"},
    "hfo_later": {"num_offense": 2, "num_defense": 2, **_HFO_LATER},
    "full_hfo_later": {"num_offense": 4, "num_defense": 5, **_HFO_LATER},
    # the rules the paper ran (LARG/HFO's early-2015 trainer); wide_goal stays off (a flag)
    "paper_2015": {"num_offense": 2, "num_defense": 2, **_PAPER_2015},
    "full_paper_2015": {"num_offense": 4, "num_defense": 5, **_PAPER_2015},
}
