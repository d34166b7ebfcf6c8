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

Objects outside the view (the half field plus :data:`VIEW_MARGIN` metres) are clipped.

* :mod:`~envs.hfo.render.pitch` -- sizes, colours, the pitch as plain shapes, frames;
* :mod:`~envs.hfo.render.draw` -- matplotlib pictures (:func:`draw_state`, :func:`save_png`);
* :mod:`~envs.hfo.render.replay` -- :class:`Replay` (GIF, PNG, HTML player), :func:`replay_episode`.

Usage::

    from envs.hfo import HFOConfig, HFOSimulator
    from envs.hfo.render import replay_episode, save_png

    sim = HFOSimulator(HFOConfig.preset("limited"), batch_size=8)
    save_png(sim.state, "start.png", episode=3)
    replay = replay_episode(HFOConfig.preset("limited"), seed=0)  # random commands
    replay.save_gif("episode.gif")
    replay.save_html("episode.html")
"""

from envs.hfo.render.draw import draw_state, pitch_figure, save_png
from envs.hfo.render.pitch import (
    BALL_DRAW_RADIUS,
    GRASS,
    PLAYER_DRAW_RADIUS,
    VIEW_MARGIN,
    pitch_shapes,
    view_box,
)
from envs.hfo.render.replay import Replay, replay_episode

__all__ = [
    "BALL_DRAW_RADIUS",
    "GRASS",
    "PLAYER_DRAW_RADIUS",
    "VIEW_MARGIN",
    "Replay",
    "draw_state",
    "pitch_figure",
    "pitch_shapes",
    "replay_episode",
    "save_png",
    "view_box",
]
