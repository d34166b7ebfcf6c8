"""Replays: the frames of one episode, written as a GIF, PNGs or a self-contained HTML player
(``replay_player.html`` beside this file: inline JS, no network)."""

from __future__ import annotations

import html
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image

from envs.hfo.params import HFOConfig, ServerParams
from envs.hfo.render.draw import PitchView, pitch_figure
from envs.hfo.render.pitch import (
    DEFAULT_GIF_WIDTH_PX,
    DEFAULT_WIDTH_PX,
    Frame,
    frame_of,
    pitch_shapes,
    player_style,
    roles_of,
    view_box,
)
from envs.hfo.simulator import HFOSimulator
from envs.hfo.state import Commands, Status, WorldState

__all__ = ["Replay", "replay_episode"]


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
        frames = [frame_of(s, episode) for s in states]
        return cls._from_frames(frames, states[0].side, server)

    @classmethod
    def _from_frames(
        cls, frames: list[Frame], side: torch.Tensor, server: ServerParams | None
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

    def frame_at(self, t: int) -> Frame:
        return Frame(
            self.ball[t], self.players[t], self.body[t], int(self.cycle[t]), int(self.status[t])
        )

    def save_png(self, path: str | Path, t: int = -1, width_px: int = DEFAULT_WIDTH_PX) -> Path:
        """Write frame ``t`` (the last by default) as a PNG."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig, ax = pitch_figure(self.server, width_px)
        PitchView(ax, roles_of(self.side), self.server).update(self.frame_at(t))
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
        view = PitchView(ax, roles_of(self.side), self.server, title)
        canvas = fig.canvas
        images = []
        for t in range(len(self)):
            view.update(self.frame_at(t))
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
            "roles": roles_of(self.side),
            "kickable_area": self.server.kickable_area,
            "status_names": [s.name for s in Status],
            "style": player_style(),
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
    frames = [frame_of(sim.state, 0)]
    for _ in range(limit):
        if bool(sim.state.done[0]):
            break
        if policy is None:
            commands = Commands.random(1, sim.num_players, generator)
        else:
            commands = policy(sim.state)
        frames.append(frame_of(sim.step(commands), 0))
    return Replay._from_frames(frames, sim.state.side, config.server)


# ---------------------------------------------------------------------------- HTML player
# the self-contained HTML player (inline JS, no network), filled in by Replay.save_html
_HTML_TEMPLATE = (Path(__file__).with_name("replay_player.html")).read_text()
