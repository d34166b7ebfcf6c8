"""Pictures of HFO states: PNG snapshots, GIF replays and a self-contained HTML replay player.

Every picture shows the HFO half field (0 <= x <= 52.5, |y| <= 34) with the attacked goal on the
right and +y pointing up (matplotlib's convention; rcssmonitor draws +y downwards):

* the pitch: grass, white lines for the half-field boundary, the penalty area (16.5 x 40.32 m), the
  goal area (5.5 x 18.32 m), the penalty spot and arc and the centre circle's half; the goal mouth
  (14.02 m) as a dark rectangle behind the line x = 52.5, with white posts;
* players as discs of radius :data:`PLAYER_DRAW_RADIUS` = 0.8 m (the true radius, 0.3 m, is too
  small to see): offense yellow, defense blue, the goalie purple; each with a black line along its
  body direction and its index ``p`` in ``state.player_pos[:, p]``; a faint disc of the kickable
  area (1.085 m) around every player that has the ball within reach;
* the ball white with a black edge, radius :data:`BALL_DRAW_RADIUS` = 0.4 m (true 0.085 m);
* a caption with the cycle and the status name.

Objects outside the view (the half field plus :data:`VIEW_MARGIN` metres) are clipped. The pitch is
one list of plain shapes (:func:`pitch_shapes`) and every size and colour is a constant here, so the
matplotlib pictures and the HTML player's canvas draw the same elements. Matplotlib is used through
its Agg canvas directly: no pyplot, no change of the user's backend, no window.

Usage::

    from envs.hfo import HFOConfig, HFOSimulator
    from envs.hfo.render import replay_episode, save_png

    sim = HFOSimulator(HFOConfig.preset("limited"), batch_size=8)
    save_png(sim.state, "start.png", episode=3)
    replay = replay_episode(HFOConfig.preset("limited"), seed=0)  # random commands
    replay.save_gif("episode.gif")
    replay.save_html("episode.html")
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Arc, Circle, Rectangle
from PIL import Image

from envs.hfo.params import HFOConfig, ServerParams
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Commands, Side, Status, WorldState

__all__ = [
    "BALL_DRAW_RADIUS",
    "PLAYER_DRAW_RADIUS",
    "Replay",
    "draw_state",
    "pitch_figure",
    "pitch_shapes",
    "replay_episode",
    "save_png",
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


def _roles(side: np.ndarray) -> list[str]:
    """``offense`` / ``defense`` / ``goalie`` per player (the goalie is the first defender)."""
    roles = ["offense" if s == Side.OFFENSE else "defense" for s in side.tolist()]
    if "defense" in roles:
        roles[roles.index("defense")] = "goalie"
    return roles


def _caption(cycle: int, status: int, title: str | None) -> str:
    text = f"cycle {cycle}  ·  {Status(status).name}"
    return f"{title}  ·  {text}" if title else text


# ---------------------------------------------------------------------------- frames
@dataclass(frozen=True)
class _Frame:
    """One episode at one cycle, as numpy."""

    ball: np.ndarray  # [2] m
    players: np.ndarray  # [P, 2] m
    body: np.ndarray  # [P] deg
    cycle: int
    status: int


def _frame(state: WorldState, episode: int) -> _Frame:
    if not 0 <= episode < state.batch_size:
        raise IndexError(f"episode = {episode}: the state holds episodes 0..{state.batch_size - 1}")

    def grab(t: torch.Tensor) -> np.ndarray:
        return t[episode].detach().to("cpu", torch.float32).numpy().copy()

    return _Frame(
        ball=grab(state.ball_pos),
        players=grab(state.player_pos),
        body=grab(state.body),
        cycle=int(state.cycle[episode]),
        status=int(state.status[episode]),
    )


# ---------------------------------------------------------------------------- matplotlib
def pitch_figure(
    server: ServerParams | None = None, width_px: int = DEFAULT_WIDTH_PX, dpi: int = DPI
) -> tuple[Figure, Axes]:
    """A new Agg figure ``width_px`` wide whose Axes shows exactly :func:`view_box`.

    The caption strip (:data:`CAPTION_PX` pixels) lies above the pitch; the figure's height
    follows from the pitch's proportions. Pictures of :func:`save_png` use this layout, so
    ``ax.transData`` of a figure made here maps metres to that PNG's pixels (y up from the bottom).
    """
    x0, x1, y0, y1 = view_box(server)
    pitch_px = round(width_px * (y1 - y0) / (x1 - x0))
    height_px = pitch_px + CAPTION_PX
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, pitch_px / height_px))
    return fig, ax


class _PitchView:
    """The artists of one picture: the pitch is drawn once, :meth:`update` moves the rest."""

    def __init__(
        self,
        ax: Axes,
        roles: list[str],
        server: ServerParams,
        title: str | None = None,
    ) -> None:
        self.ax, self.server, self.title = ax, server, title
        x0, x1, y0, y1 = view_box(server)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.apply_aspect()
        fig = ax.get_figure()
        width_px = ax.get_window_extent().width
        pt = width_px / (x1 - x0) * 72.0 / fig.dpi  # points per metre
        for shape in pitch_shapes(server):
            ax.add_artist(_shape_artist(shape, pt))

        edge = {"edgecolor": EDGE_COLOR, "linewidth": EDGE_WIDTH * pt}
        self.kick, self.disc, self.body, self.label = [], [], [], []
        for p, role in enumerate(roles):
            color = ROLE_COLORS[role]
            kick_fill, kick_edge = (
                to_rgba(color, KICKABLE_FILL_ALPHA),
                to_rgba(LINE, KICKABLE_EDGE_ALPHA),
            )
            self.kick.append(
                Circle((0.0, 0.0), server.kickable_area, facecolor=kick_fill, edgecolor=kick_edge)
            )
            self.kick[-1].set(linewidth=EDGE_WIDTH * pt, zorder=_Z["kick"], visible=False)
            self.disc.append(
                Circle((0.0, 0.0), PLAYER_DRAW_RADIUS, **edge, facecolor=color, zorder=_Z["player"])
            )
            self.body.append(
                Line2D([0.0] * 2, [0.0] * 2, color=EDGE_COLOR, linewidth=BODY_LINE_WIDTH * pt)
            )
            self.body[-1].set(solid_capstyle="butt", zorder=_Z["body"])
            self.label.append(
                ax.text(0.0, 0.0, str(p), color=LABEL_COLOR, fontsize=LABEL_SIZE * pt)
            )
            self.label[-1].set(fontweight="bold", ha="left", va="bottom", zorder=_Z["label"])
        for artist in self.kick + self.disc + self.body:
            ax.add_artist(artist)
        self.ball = Circle(
            (0.0, 0.0), BALL_DRAW_RADIUS, **edge, facecolor=BALL_COLOR, zorder=_Z["ball"]
        )
        ax.add_artist(self.ball)
        self.caption = ax.set_title("", fontsize=CAPTION_PX * 0.45 * 72.0 / fig.dpi, pad=4)

    def update(self, frame: _Frame) -> None:
        """Move the players, the ball and their kickable discs to ``frame``; set the caption."""
        ball = frame.ball
        self.ball.set_center((float(ball[0]), float(ball[1])))
        reach = self.server.kickable_area
        offset = PLAYER_DRAW_RADIUS * 0.8
        for p, (x, y) in enumerate(frame.players.tolist()):
            angle = math.radians(float(frame.body[p]))
            self.disc[p].set_center((x, y))
            self.kick[p].set_center((x, y))
            self.kick[p].set_visible(math.hypot(ball[0] - x, ball[1] - y) <= reach)
            self.body[p].set_data(
                [x, x + BODY_LINE_LENGTH * math.cos(angle)],
                [y, y + BODY_LINE_LENGTH * math.sin(angle)],
            )
            self.label[p].set_position((x + offset, y + offset))
        self.caption.set_text(_caption(frame.cycle, frame.status, self.title))


def _shape_artist(shape: dict[str, Any], pt: float) -> Any:
    """A matplotlib artist for one :func:`pitch_shapes` entry (``pt``: points per metre)."""
    style = {
        "facecolor": shape.get("fill") or "none",
        "edgecolor": shape.get("stroke") or "none",
        "linewidth": shape.get("lw", 0.0) * pt,
        "zorder": shape["z"],
    }
    kind = shape["type"]
    if kind == "rect":
        x0, y0 = shape["x0"], shape["y0"]
        return Rectangle((x0, y0), shape["x1"] - x0, shape["y1"] - y0, **style)
    if kind == "circle":
        return Circle((shape["cx"], shape["cy"]), shape["r"], **style)
    if kind == "arc":
        d = 2 * shape["r"]
        style.pop("facecolor")
        return Arc(
            (shape["cx"], shape["cy"]), d, d, theta1=shape["a0"], theta2=shape["a1"], **style
        )
    raise ValueError(f"unknown shape type {kind!r}; expected rect, circle or arc")


def draw_state(
    state: WorldState,
    episode: int = 0,
    ax: Axes | None = None,
    server: ServerParams | None = None,
    title: str | None = None,
) -> Axes:
    """Draw one episode of ``state`` on a matplotlib Axes.

    Args:
        state: any batch of episodes.
        episode: which episode of the batch to draw.
        ax: where to draw; a new :func:`pitch_figure` when None. Its limits, aspect and title
            are set here.
        server: the pitch dimensions and the kickable area (rcssserver defaults when None).
        title: put before the caption (the cycle and the status).

    Returns:
        The Axes drawn on (``ax.figure`` holds the picture).
    """
    server = server or ServerParams()
    frame = _frame(state, episode)
    if ax is None:
        _, ax = pitch_figure(server)
    view = _PitchView(ax, _roles(state.side.cpu().numpy()), server, title)
    view.update(frame)
    return ax


def save_png(
    state: WorldState,
    path: str | Path,
    episode: int = 0,
    width_px: int = DEFAULT_WIDTH_PX,
    **kw: Any,
) -> Path:
    """Write a PNG of one episode of ``state`` (layout of :func:`pitch_figure`).

    Args:
        state: any batch of episodes.
        path: the file to write (folders are created).
        episode: which episode of the batch.
        width_px: the picture's width in pixels; the height follows from the pitch.
        **kw: ``server`` and ``title``, passed to :func:`draw_state`.

    Returns:
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = pitch_figure(kw.get("server"), width_px)
    draw_state(state, episode, ax=ax, **kw)
    fig.savefig(path, dpi=fig.dpi, format="png")
    return path


# ---------------------------------------------------------------------------- replays
@dataclass
class Replay:
    """The frames of one episode, kept as small numpy arrays (T frames, P players).

    Build it with :meth:`from_states` or :func:`replay_episode`; write it with :meth:`save_gif`,
    :meth:`save_html` or :meth:`save_png`.
    """

    ball: np.ndarray  # [T, 2] float32, m
    players: np.ndarray  # [T, P, 2] float32, m
    body: np.ndarray  # [T, P] float32, deg
    cycle: np.ndarray  # [T] int64
    status: np.ndarray  # [T] int64, a Status
    side: np.ndarray  # [P] int64, a Side
    server: ServerParams = field(default_factory=ServerParams)

    @classmethod
    def from_states(
        cls, states: list[WorldState], episode: int = 0, server: ServerParams | None = None
    ) -> Replay:
        """Keep episode ``episode`` of each state, in order (only positions, bodies, counters).

        Raises:
            ValueError: ``states`` is empty.
        """
        if not states:
            raise ValueError("Replay.from_states needs at least one WorldState, got an empty list")
        frames = [_frame(s, episode) for s in states]
        return cls._from_frames(frames, states[0].side, server)

    @classmethod
    def _from_frames(
        cls, frames: list[_Frame], side: torch.Tensor, server: ServerParams | None
    ) -> Replay:
        return cls(
            ball=np.stack([f.ball for f in frames]),
            players=np.stack([f.players for f in frames]),
            body=np.stack([f.body for f in frames]),
            cycle=np.array([f.cycle for f in frames], dtype=np.int64),
            status=np.array([f.status for f in frames], dtype=np.int64),
            side=side.cpu().numpy().astype(np.int64),
            server=server or ServerParams(),
        )

    def __len__(self) -> int:
        return int(self.cycle.shape[0])

    @property
    def num_players(self) -> int:
        """P, the players in every frame."""
        return int(self.side.shape[0])

    @property
    def final_status(self) -> Status:
        """The status of the last frame (``IN_GAME`` when cut at ``max_cycles``)."""
        return Status(int(self.status[-1]))

    def _frame(self, t: int) -> _Frame:
        return _Frame(
            self.ball[t], self.players[t], self.body[t], int(self.cycle[t]), int(self.status[t])
        )

    def save_png(self, path: str | Path, t: int = -1, width_px: int = DEFAULT_WIDTH_PX) -> Path:
        """Write frame ``t`` (the last by default) as a PNG."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig, ax = pitch_figure(self.server, width_px)
        _PitchView(ax, _roles(self.side), self.server).update(self._frame(t))
        fig.savefig(path, dpi=fig.dpi, format="png")
        return path

    def save_gif(
        self,
        path: str | Path,
        fps: float = 10.0,
        width_px: int = DEFAULT_GIF_WIDTH_PX,
        title: str | None = None,
    ) -> Path:
        """Write an animated GIF, one picture per frame, looping.

        The pitch is drawn once; each frame moves the players and the ball, renders with Agg and
        is quantised by Pillow (fast octree). Every frame differs (the caption shows the cycle), so
        Pillow keeps them all.

        Args:
            path: the file to write (folders are created).
            fps: frames per second (10 plays at the simulator's real-time speed).
            width_px: picture width in pixels.
            title: put before each frame's caption.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig, ax = pitch_figure(self.server, width_px)
        view = _PitchView(ax, _roles(self.side), self.server, title)
        canvas = fig.canvas
        images = []
        for t in range(len(self)):
            view.update(self._frame(t))
            canvas.draw()
            rgba = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
            images.append(rgba.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE))
        images[0].save(
            path,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000.0 / fps),
            loop=0,
        )
        return path

    def to_json(self) -> dict[str, Any]:
        """The data the HTML player draws: view, pitch shapes, style, roles and frames."""
        x0, x1, y0, y1 = view_box(self.server)
        return {
            "num_frames": len(self),
            "view": {"x0": x0, "x1": x1, "y0": y0, "y1": y1},
            "pitch": pitch_shapes(self.server),
            "roles": _roles(self.side),
            "kickable_area": self.server.kickable_area,
            "status_names": [s.name for s in Status],
            "style": {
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
            },
            "ball": np.round(self.ball, 3).tolist(),
            "players": np.round(self.players, 3).tolist(),
            "body": np.round(self.body, 1).tolist(),
            "cycle": self.cycle.tolist(),
            "status": self.status.tolist(),
        }

    def save_html(
        self,
        path: str | Path,
        fps: float = 10.0,
        width_px: int = DEFAULT_GIF_WIDTH_PX,
        title: str = "HFO replay",
    ) -> Path:
        """Write a self-contained HTML replay player (no network, no external script).

        The page holds an inline ``<canvas>``, a play/pause button, a slider over the frames and
        the cycle and status of the frame shown; keys: space plays/pauses, arrows step. The frames
        are embedded as JSON (:meth:`to_json`) and drawn like :func:`draw_state` draws.

        Args:
            path: the file to write (folders are created).
            fps: playback frames per second.
            width_px: canvas width in pixels.
            title: the page's heading.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = {**self.to_json(), "fps": fps, "width_px": width_px}
        # "<" escaped so no "</script>" can close the data block early
        payload = json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")
        page = (
            _HTML_TEMPLATE.replace("%%TITLE%%", html.escape(title))
            .replace("%%NUM_FRAMES%%", str(len(self)))
            .replace("%%DATA%%", payload)
        )
        path.write_text(page, encoding="utf-8")
        return path


Policy = Callable[[WorldState], Commands]


def replay_episode(
    config: HFOConfig,
    policy: Policy | None = None,
    seed: int = 0,
    max_cycles: int | None = None,
) -> Replay:
    """Run one episode (batch size 1) and record every frame, the start and the end included.

    Args:
        config: the task.
        policy: ``policy(sim.state) -> Commands`` for ``[1, P]`` players; uniformly random
            commands (:meth:`Commands.random`, a ``torch.Generator`` seeded by ``seed``) when None.
        seed: seeds the simulator and the random commands.
        max_cycles: stop after this many cycles even if the episode goes on (default: the
            config's time limit, by which the referee has ended it).

    Returns:
        The :class:`Replay`, whose last frame carries the final status.
    """
    sim = HFOSimulator(config, batch_size=1, seed=seed)
    generator = torch.Generator().manual_seed(seed)
    limit = config.time_limit if max_cycles is None else max_cycles
    frames = [_frame(sim.state, 0)]
    for _ in range(limit):
        if bool(sim.state.done[0]):
            break
        if policy is None:
            commands = Commands.random(1, sim.num_players, generator)
        else:
            commands = policy(sim.state)
        frames.append(_frame(sim.step(commands), 0))
    return Replay._from_frames(frames, sim.state.side, config.server)


# ---------------------------------------------------------------------------- HTML player
# the self-contained HTML player (inline JS, no network), filled in by Replay.save_html
_HTML_TEMPLATE = (Path(__file__).with_name("replay_player.html")).read_text()
