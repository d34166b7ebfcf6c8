"""Matplotlib pictures of HFO states (through its Agg canvas: no pyplot, no change of the
user's backend, no window)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Arc, Circle, Rectangle

from envs.hfo.params import ServerParams
from envs.hfo.render.pitch import (
    _Z,
    BALL_COLOR,
    BALL_DRAW_RADIUS,
    BODY_LINE_LENGTH,
    BODY_LINE_WIDTH,
    CAPTION_PX,
    DEFAULT_WIDTH_PX,
    DPI,
    EDGE_COLOR,
    EDGE_WIDTH,
    KICKABLE_EDGE_ALPHA,
    KICKABLE_FILL_ALPHA,
    LABEL_COLOR,
    LABEL_SIZE,
    LINE,
    PLAYER_DRAW_RADIUS,
    ROLE_COLORS,
    Frame,
    caption,
    frame_of,
    pitch_shapes,
    roles_of,
    view_box,
)
from envs.hfo.state import WorldState

__all__ = ["PitchView", "draw_state", "pitch_figure", "save_png"]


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


class PitchView:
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

    def update(self, frame: Frame) -> None:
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
        self.caption.set_text(caption(frame.cycle, frame.status, self.title))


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
    frame = frame_of(state, episode)
    if ax is None:
        _, ax = pitch_figure(server)
    view = PitchView(ax, roles_of(state.side.cpu().numpy()), server, title)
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
