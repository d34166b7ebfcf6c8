"""Behaviour of envs.hfo.render: PNG pixels, GIF frames, the HTML player, recorded episodes."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.colors import to_rgb
from PIL import Image

from envs.hfo import Commands, HFOConfig, HFOSimulator, Status, WorldState
from envs.hfo.render import (
    GRASS,
    Replay,
    draw_state,
    pitch_figure,
    replay_episode,
    save_png,
)

GRASS_RGB = np.array(to_rgb(GRASS)) * 255

# ball, two attackers, the goalie and one field defender (bodies face +x, so the body lines point
# right; the index labels sit up-right of each player)
BALL = (20.0, 10.0)
PLAYERS = [(10.0, -5.0), (15.0, 25.0), (51.0, 0.0), (35.0, 15.0)]


def _state(ball: tuple[float, float] = BALL, players: list | None = None) -> WorldState:
    players = PLAYERS if players is None else players
    return WorldState.from_positions(torch.tensor([ball]), torch.tensor([players]), num_offense=2)


def _to_pixels(state: WorldState) -> Callable[[float, float], tuple[int, int]]:
    """Metres -> (row, col) in a save_png picture, through the Axes of the same layout."""
    fig, ax = pitch_figure()
    draw_state(state, ax=ax)
    fig.canvas.draw()
    height = fig.canvas.get_width_height()[1]

    def pixel(x: float, y: float) -> tuple[int, int]:
        col, up = ax.transData.transform((x, y))
        return int(height - up), int(col)

    return pixel


def _rgb_at(picture: np.ndarray, rc: tuple[int, int]) -> np.ndarray:
    return picture[rc[0], rc[1], :3].astype(float)


def _read_png(state: WorldState, path: Path) -> np.ndarray:
    written = save_png(state, path)
    with Image.open(written) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def test_png_is_written_with_the_figure_size(tmp_path: Path) -> None:
    path = save_png(_state(), tmp_path / "sub" / "state.png", title="test")
    fig, _ = pitch_figure()
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == fig.canvas.get_width_height()
        picture = np.asarray(im.convert("RGB"))
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 10  # not a uniform picture


def test_png_pixels_show_grass_ball_and_teams(tmp_path: Path) -> None:
    state = _state()
    picture = _read_png(state, tmp_path / "state.png")
    pixel = _to_pixels(state)

    grass = _rgb_at(picture, pixel(25.0, -20.0))
    assert np.abs(grass - GRASS_RGB).max() < 3

    ball = _rgb_at(picture, pixel(*BALL))
    assert ball.min() > 200  # white
    assert np.abs(ball - grass).max() > 50

    behind = -0.4  # m, behind the player's centre, away from its body line
    r, g, b = _rgb_at(picture, pixel(PLAYERS[0][0] + behind, PLAYERS[0][1]))
    assert r > 180 and g > 150 and b < 110, "an attacker is yellow"
    r, g, b = _rgb_at(picture, pixel(PLAYERS[3][0] + behind, PLAYERS[3][1]))
    assert b > r + 60 and b > g + 40, "a field defender is blue"
    r, g, b = _rgb_at(picture, pixel(PLAYERS[2][0] + behind, PLAYERS[2][1]))
    assert b > g + 40 and r > g, "the goalie is purple"


def test_kickable_area_drawn_only_when_the_ball_is_in_reach(tmp_path: Path) -> None:
    x, y = PLAYERS[0]
    ring = (x, y - 0.95)  # outside the drawn disc (0.8 m), inside the kickable area (1.085 m)
    near = _state(ball=(x + 0.9, y))
    far = _state()
    picture_near = _read_png(near, tmp_path / "near.png")
    picture_far = _read_png(far, tmp_path / "far.png")
    assert np.abs(_rgb_at(picture_far, _to_pixels(far)(*ring)) - GRASS_RGB).max() < 3
    assert np.abs(_rgb_at(picture_near, _to_pixels(near)(*ring)) - GRASS_RGB).max() > 10


def test_draw_state_rejects_a_missing_episode() -> None:
    with pytest.raises(IndexError, match="episode"):
        draw_state(_state(), episode=1)


def test_gif_has_one_frame_per_replay_frame(tmp_path: Path) -> None:
    replay = replay_episode(HFOConfig.preset("limited"), seed=0, max_cycles=15)
    assert len(replay) == 16  # the start and 15 cycles
    path = replay.save_gif(tmp_path / "episode.gif", fps=10)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(replay)
        assert im.info["duration"] == 100


def _html(tmp_path: Path, replay: Replay) -> str:
    return replay.save_html(tmp_path / "episode.html").read_text(encoding="utf-8")


def test_html_is_self_contained_and_embeds_every_frame(tmp_path: Path) -> None:
    replay = replay_episode(HFOConfig.preset("limited"), seed=1, max_cycles=12)
    page = _html(tmp_path, replay)
    assert re.search(r"https?:", page) is None
    assert "<script src" not in page and "<link" not in page
    assert "<canvas" in page
    assert f"{len(replay)} frames" in page
    block = re.search(
        r'<script type="application/json" id="replay-data">(.*?)</script>', page, re.S
    )
    data = json.loads(block.group(1))
    assert data["num_frames"] == len(replay) == len(data["ball"]) == len(data["players"])
    assert data["cycle"] == replay.cycle.tolist()
    assert data["status"] == replay.status.tolist()


_NODE_HARNESS = r"""
const html = require("fs").readFileSync(process.argv[2], "utf8");
const data = html.match(/id="replay-data">([\s\S]*?)<\/script>/)[1];
const code = html.match(/<script>\n([\s\S]*?)<\/script>/)[1];
let calls = 0;
const ctx = new Proxy({}, {
  get: (t, k) => (k in t ? t[k] : () => { calls++; }),
  set: (t, k, v) => { t[k] = v; return true; },
});
const el = (extra) => Object.assign(
  {addEventListener(ev, f) { this["on" + ev] = f; }, textContent: "", value: "0"}, extra);
const nodes = {"replay-data": el({textContent: data}), pitch: el({getContext: () => ctx}),
               slider: el({}), play: el({}), caption: el({})};
const listeners = {};
global.document = {getElementById: (id) => nodes[id],
                   addEventListener: (ev, f) => { listeners[ev] = f; }};
require("vm").runInThisContext(code);
const first = nodes.caption.textContent;
const T = JSON.parse(data).num_frames;
for (let i = 0; i < T + 2; i++) listeners.keydown({key: "ArrowRight", preventDefault() {}});
console.log(JSON.stringify({first, last: nodes.caption.textContent, slider: nodes.slider.value,
                            calls, width: nodes.pitch.width, height: nodes.pitch.height}));
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the inline player")
def test_html_player_draws_every_frame(tmp_path: Path) -> None:
    replay = replay_episode(HFOConfig.preset("limited"), seed=2)
    page = tmp_path / "episode.html"
    replay.save_html(page)
    harness = tmp_path / "harness.js"
    harness.write_text(_NODE_HARNESS)
    run = subprocess.run(
        ["node", str(harness), str(page)], capture_output=True, text=True, timeout=60, check=True
    )
    out = json.loads(run.stdout)
    t = len(replay)
    assert out["first"].startswith(f"frame 1/{t}") and "IN_GAME" in out["first"]
    assert "\u00b7" in out["first"] and "\\u00b7" not in out["first"]  # a dot, not its escape
    assert out["last"].startswith(f"frame {t}/{t}") and replay.final_status.name in out["last"]
    assert out["slider"] == str(t - 1)
    assert out["calls"] > 0 and out["width"] > 0 and out["height"] > 0


def test_replay_episode_runs_to_the_end() -> None:
    config = HFOConfig.preset("limited")
    replay = replay_episode(config, seed=0)
    assert replay.final_status != Status.IN_GAME
    assert (replay.status[:-1] == Status.IN_GAME).all()
    assert len(replay) <= config.time_limit + 1
    assert (np.diff(replay.cycle) == 1).all()
    assert replay.players.shape == (len(replay), config.num_players, 2)


def test_replay_episode_stops_at_max_cycles_and_uses_the_policy() -> None:
    config = HFOConfig.preset("limited")
    seen = []

    def stand_still(state: WorldState) -> Commands:
        seen.append(int(state.cycle[0]))
        return Commands.none(1, config.num_players)

    replay = replay_episode(config, policy=stand_still, seed=3, max_cycles=5)
    assert seen == [0, 1, 2, 3, 4]
    assert len(replay) == 6 and replay.final_status == Status.IN_GAME
    np.testing.assert_array_equal(replay.players[0], replay.players[-1])  # nobody moved


def test_from_states_keeps_the_chosen_episode() -> None:
    sim = HFOSimulator(HFOConfig.preset("limited"), batch_size=3, seed=0)
    gen = torch.Generator().manual_seed(0)
    states = [sim.state] + [sim.step(Commands.random(3, sim.num_players, gen)) for _ in range(4)]
    replay = Replay.from_states(states, episode=1)
    assert len(replay) == 5
    for t, state in enumerate(states):
        np.testing.assert_allclose(replay.ball[t], state.ball_pos[1].numpy())
        np.testing.assert_allclose(replay.body[t], state.body[1].numpy())
    with pytest.raises(ValueError, match="empty"):
        Replay.from_states([])
