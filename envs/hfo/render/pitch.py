"""The pitch and the frames the pictures draw: sizes and colours, the pitch as plain shapes, and
one episode at one cycle as numpy.

The pitch is one list of plain shapes (:func:`pitch_shapes`) and every size and colour is a
constant here, so the matplotlib pictures (:mod:`~envs.hfo.render.draw`) and the HTML player's
canvas (:mod:`~envs.hfo.render.replay`) draw the same elements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from envs.hfo.params import ServerParams
from envs.hfo.state import Side, Status, WorldState

__all__ = [
    "Frame",
    "caption",
    "frame_of",
    "pitch_shapes",
    "player_style",
    "roles_of",
    "view_box",
]

# --- pitch markings not in ServerParams (rcssserver ServerParam constants) ---
GOAL_DEPTH = 2.44  # m, rcssserver goal_depth
GOAL_AREA_LENGTH = 5.5  # m
GOAL_AREA_WIDTH = 18.32  # m
PENALTY_SPOT_DIST = 11.0  # m from the goal line
CENTRE_CIRCLE_R = 9.15  # m, also the penalty arc's radius

# --- drawing sizes, in metres so every resolution looks alike ---
PLAYER_DRAW_RADIUS = 0.8  # m, drawn player radius (true player_size 0.3 m), for visibility
BALL_DRAW_RADIUS = 0.4  # m, drawn ball radius (true ball_size 0.085 m)
POST_DRAW_RADIUS = 0.3  # m, drawn goal post radius (true goal_post_radius 0.06 m)
BODY_LINE_LENGTH = 1.6  # m, from the player's centre along its body direction
LINE_WIDTH = 0.2  # m, pitch lines
BODY_LINE_WIDTH = 0.22  # m
EDGE_WIDTH = 0.1  # m, outline of players and ball
LABEL_SIZE = 1.5  # m, font size of the player index labels
VIEW_MARGIN = 4.0  # m of grass shown around the half field (the goal depth fits inside)

# --- colours ---
GRASS = "#3c8d3c"
LINE = "#ffffff"
GOAL_COLOR = "#2a2a2a"
OFFENSE_COLOR = "#f5d327"  # yellow
DEFENSE_COLOR = "#2f6fdb"  # blue
GOALIE_COLOR = "#5b2d9e"  # purple
EDGE_COLOR = "#000000"
BALL_COLOR = "#ffffff"
LABEL_COLOR = "#ffffff"
KICKABLE_FILL_ALPHA = 0.25  # the kickable-area disc is the player's colour, faint
KICKABLE_EDGE_ALPHA = 0.7  # and has a white outline

ROLE_COLORS = {"offense": OFFENSE_COLOR, "defense": DEFENSE_COLOR, "goalie": GOALIE_COLOR}
CAPTION_PX = 30  # height of the caption strip above the pitch, pixels
DEFAULT_WIDTH_PX = 600  # PNG width, pixels
DEFAULT_GIF_WIDTH_PX = 480  # GIF / HTML canvas width, pixels
DPI = 100

# zorders: grass, goal, lines, kickable discs, players, body lines, labels, ball
_Z = {"grass": 0, "goal": 1, "line": 2, "kick": 3, "player": 4, "body": 5, "label": 6, "ball": 7}


# ---------------------------------------------------------------------------- geometry
def view_box(server: ServerParams | None = None) -> tuple[float, float, float, float]:
    """The drawn area ``(x0, x1, y0, y1)`` in metres: the half field plus :data:`VIEW_MARGIN`."""
    sp = server or ServerParams()
    half_wid = sp.pitch_width / 2
    m = VIEW_MARGIN
    return (-m, sp.goal_line_x + m, -half_wid - m, half_wid + m)


def _rect(x0: float, y0: float, x1: float, y1: float, **style: Any) -> dict[str, Any]:
    return {"type": "rect", "x0": x0, "y0": y0, "x1": x1, "y1": y1, **style}


def _arc(cx: float, cy: float, r: float, a0: float, a1: float, **style: Any) -> dict[str, Any]:
    return {"type": "arc", "cx": cx, "cy": cy, "r": r, "a0": a0, "a1": a1, **style}


def _circle(cx: float, cy: float, r: float, **style: Any) -> dict[str, Any]:
    return {"type": "circle", "cx": cx, "cy": cy, "r": r, **style}


def pitch_shapes(server: ServerParams | None = None) -> list[dict[str, Any]]:
    """The static pitch as plain shapes in drawing order (metres, degrees, CSS colours).

    Each shape is a dict with ``type`` one of ``rect`` (``x0, y0, x1, y1``), ``arc`` (``cx, cy, r``
    and the angles ``a0 .. a1``, counter-clockwise) or ``circle`` (``cx, cy, r``), and the style
    keys ``fill``, ``stroke``, ``lw`` (m) and ``z`` (drawing layer). Both the matplotlib pictures
    and the HTML player draw this list.
    """
    sp = server or ServerParams()
    x0, x1, y0, y1 = view_box(sp)
    goal_x, half_wid, gw = sp.goal_line_x, sp.pitch_width / 2, sp.goal_half_width
    line = {"stroke": LINE, "lw": LINE_WIDTH, "z": _Z["line"]}
    pen_x, pen_hw = goal_x - sp.penalty_area_length, sp.penalty_area_width / 2
    spot_x = goal_x - PENALTY_SPOT_DIST
    # the penalty arc is the part of the spot's circle outside the penalty area
    arc_half = math.degrees(
        math.acos((sp.penalty_area_length - PENALTY_SPOT_DIST) / CENTRE_CIRCLE_R)
    )
    return [
        _rect(x0, y0, x1, y1, fill=GRASS, z=_Z["grass"]),
        _rect(goal_x, -gw, goal_x + GOAL_DEPTH, gw, fill=GOAL_COLOR, z=_Z["goal"]),
        _rect(0.0, -half_wid, goal_x, half_wid, **line),  # half-field boundary
        _rect(pen_x, -pen_hw, goal_x, pen_hw, **line),  # penalty area
        _rect(goal_x - GOAL_AREA_LENGTH, -GOAL_AREA_WIDTH / 2, goal_x, GOAL_AREA_WIDTH / 2, **line),
        _arc(0.0, 0.0, CENTRE_CIRCLE_R, -90.0, 90.0, **line),  # half of the centre circle
        _arc(spot_x, 0.0, CENTRE_CIRCLE_R, 180.0 - arc_half, 180.0 + arc_half, **line),
        _circle(spot_x, 0.0, 0.25, fill=LINE, z=_Z["line"]),  # penalty spot
        _circle(goal_x, gw, POST_DRAW_RADIUS, fill=LINE, z=_Z["line"]),  # posts
        _circle(goal_x, -gw, POST_DRAW_RADIUS, fill=LINE, z=_Z["line"]),
    ]


def player_style() -> dict[str, Any]:
    """The sizes (m) and colours of players, ball and labels, for the HTML player's canvas."""
    return {
        "colors": ROLE_COLORS,
        "player_radius": PLAYER_DRAW_RADIUS,
        "ball_radius": BALL_DRAW_RADIUS,
        "body_length": BODY_LINE_LENGTH,
        "body_width": BODY_LINE_WIDTH,
        "edge_width": EDGE_WIDTH,
        "label_size": LABEL_SIZE,
        "edge": EDGE_COLOR,
        "ball": BALL_COLOR,
        "label": LABEL_COLOR,
        "line": LINE,
        "kick_fill_alpha": KICKABLE_FILL_ALPHA,
        "kick_edge_alpha": KICKABLE_EDGE_ALPHA,
    }


def roles_of(side: np.ndarray) -> list[str]:
    """``offense`` / ``defense`` / ``goalie`` per player (the goalie is the first defender)."""
    roles = ["offense" if s == Side.OFFENSE else "defense" for s in side.tolist()]
    if "defense" in roles:
        roles[roles.index("defense")] = "goalie"
    return roles


def caption(cycle: int, status: int, title: str | None) -> str:
    text = f"cycle {cycle}  ·  {Status(status).name}"
    return f"{title}  ·  {text}" if title else text


# ---------------------------------------------------------------------------- frames
@dataclass(frozen=True)
class Frame:
    """One episode at one cycle, as numpy."""

    ball: np.ndarray  # [2] m
    players: np.ndarray  # [P, 2] m
    body: np.ndarray  # [P] deg
    cycle: int
    status: int


def frame_of(state: WorldState, episode: int) -> Frame:
    if not 0 <= episode < state.batch_size:
        raise IndexError(f"episode = {episode}: the state holds episodes 0..{state.batch_size - 1}")

    def grab(t: torch.Tensor) -> np.ndarray:
        return t[episode].detach().to("cpu", torch.float32).numpy().copy()

    return Frame(
        ball=grab(state.ball_pos),
        players=grab(state.player_pos),
        body=grab(state.body),
        cycle=int(state.cycle[episode]),
        status=int(state.status[episode]),
    )
