"""agent2d's formation: the home position of every field defender, given the ball's position.

agent2d (HFO's ``base`` team) moves each player that is not going for the ball to the home
position its formation gives for the ball's position (``Bhv_BasicMove``, LARG/HFO
src/bhv_basic_move.cpp). A formation is a file of sample ball positions with every player's
position at each; librcsc's ``FormationDT`` triangulates the sample ball positions (Delaunay)
and interpolates linearly inside the triangle that holds the ball. The team picks a file by the
situation (``Strategy::updateSituation``, src/strategy.cpp), but the base team's play-on
formations (normal, defense, offense) are one file (LARG/HFO
bin/teams/base/config/formations-dt/; set plays have others), copied here unchanged as
``agent2d/formation.conf``: agent2d's data, under the GNU GPL v3 or later (``agent2d/NOTICE.md``).
agent2d also keeps homes behind the offside line (``Strategy::updatePosition``); of HFO's
defenders only the sixth and later field players' homes reach it, and that clip is left out.

The file is in agent2d's frame (its own goal at x = -52.5). HFO's defense defends the goal at
x = +52.5 here, so the frame is turned half a turn: ``(x, y) -> (-x, -y)``. HFO gives its
defenders unums in :data:`DEFENSE_ORDER` after the goalie (LARG/HFO bin/Teams.py), so field
defender k plays the k-th unum of it. The file is read and triangulated once (Bowyer-Watson),
and the homes tabulated on a :data:`GRID` m grid of ball positions over the half field; between
grid points they are interpolated bilinearly: 0.01 m from the triangles' linear interpolation on
average, at most 0.8 m near edges where the homes change fast (agent2d itself stops within
``max(1, 0.1 x ball distance)`` m of its home).
"""

from __future__ import annotations

from pathlib import Path

import torch

__all__ = [
    "DEFENSE_ORDER",
    "GRID",
    "defender_homes",
    "delaunay",
    "interpolate",
    "read_formation",
]

FORMATION_FILE = Path(__file__).with_name("agent2d") / "formation.conf"
#: The unums HFO gives the defense's field players, in order (the goalie is unum 1).
DEFENSE_ORDER = (2, 3, 4, 5, 6, 7, 8, 11, 9, 10)
GRID = 1.0  # m between the tabulated ball positions
GRID_X = (0.0, 53.0)  # m, ball x covered (the half field and a little beyond the goal line)
GRID_Y = (-35.0, 35.0)  # m, ball y covered
_TABLES: dict[torch.device, torch.Tensor] = {}


def read_formation(path: Path = FORMATION_FILE) -> tuple[torch.Tensor, torch.Tensor]:
    """A ``FormationDT`` file's samples: ball positions ``[N, 2]`` and the players' positions
    ``[N, 11, 2]`` (unum u in column u - 1), in agent2d's frame."""
    text = path.read_text()
    if "Begin Samples" not in text:
        raise ValueError(f"{path}: no 'Begin Samples' section (not a FormationDT file)")
    balls, players = [], []
    for block in text.split("Begin Samples", 1)[1].split("-----")[2::2]:
        rows = [line.split() for line in block.strip().splitlines()]
        rows = [r for r in rows if r and r[0] not in ("End",)]
        if rows[0][0] != "Ball" or len(rows) != 12:
            raise ValueError(f"{path}: a sample is a Ball line and 11 players, got {rows[:2]}")
        balls.append([float(rows[0][1]), float(rows[0][2])])
        players.append([[float(r[1]), float(r[2])] for r in rows[1:]])
    return torch.tensor(balls, dtype=torch.float64), torch.tensor(players, dtype=torch.float64)


def delaunay(points: torch.Tensor) -> torch.Tensor:
    """The Delaunay triangles ``[T, 3]`` (indices) of 2-D ``points`` ``[N, 2]`` (Bowyer-Watson,
    from a super-triangle; a point within 1e-9 of a circumcircle counts as outside it, so which
    diagonal a cocircular quad gets is left to rounding; the file's homes come out left-right
    symmetric all the same, as a test checks)."""
    pts = [tuple(map(float, p)) for p in points.tolist()]
    n = len(pts)
    lo = [min(p[i] for p in pts) for i in (0, 1)]
    span = max(max(p[i] for p in pts) - lo[i] for i in (0, 1)) or 1.0
    cx, cy = lo[0] + span / 2, lo[1] + span / 2
    pts += [
        (cx - 20 * span, cy - 10 * span),
        (cx + 20 * span, cy - 10 * span),
        (cx, cy + 20 * span),
    ]
    triangles = [(n, n + 1, n + 2)]
    for i in range(n):
        px, py = pts[i]
        bad = [t for t in triangles if _in_circumcircle(pts, t, px, py)]
        edges: dict[tuple[int, int], int] = {}
        for t in bad:
            for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                key = tuple(sorted(e))
                edges[key] = edges.get(key, 0) + 1
        triangles = [t for t in triangles if t not in bad]
        triangles += [(a, b, i) for (a, b), count in edges.items() if count == 1]
    kept = [t for t in triangles if max(t) < n]
    return torch.tensor(kept, dtype=torch.long)


def _in_circumcircle(pts: list, t: tuple[int, int, int], px: float, py: float) -> bool:
    (ax, ay), (bx, by), (cx, cy) = (pts[k] for k in t)
    if (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) < 0:  # counter-clockwise for the test
        (bx, by), (cx, cy) = (cx, cy), (bx, by)
    ax, ay, bx, by, cx, cy = ax - px, ay - py, bx - px, by - py, cx - px, cy - py
    det = (
        (ax * ax + ay * ay) * (bx * cy - cx * by)
        - (bx * bx + by * by) * (ax * cy - cx * ay)
        + (cx * cx + cy * cy) * (ax * by - bx * ay)
    )
    return det > 1e-9


def interpolate(
    points: torch.Tensor, values: torch.Tensor, triangles: torch.Tensor, queries: torch.Tensor
) -> torch.Tensor:
    """``values`` ``[N, ...]`` at ``points`` ``[N, 2]`` interpolated linearly inside the
    ``triangles`` ``[T, 3]`` at ``queries`` ``[Q, 2]`` -> ``[Q, ...]``; a query outside every
    triangle takes the values of its nearest point (as ``FormationDT`` does)."""
    a, b, c = (points[triangles[:, k]] for k in range(3))  # [T, 2]
    v0, v1 = b - a, c - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]  # [T]
    d = queries[:, None] - a[None]  # [Q, T, 2]
    w1 = (d[..., 0] * v1[:, 1] - d[..., 1] * v1[:, 0]) / det
    w2 = (v0[:, 0] * d[..., 1] - v0[:, 1] * d[..., 0]) / det
    w0 = 1 - w1 - w2  # [Q, T]
    weights = torch.stack((w0, w1, w2), -1)  # [Q, T, 3]
    inside = (weights >= -1e-9).all(-1)  # [Q, T]
    found = inside.any(1)
    tri = inside.float().argmax(1)  # [Q] the first triangle holding the query
    w = weights[torch.arange(len(queries)), tri]  # [Q, 3]
    corners = values[triangles[tri]]  # [Q, 3, ...]
    shape = (len(queries), 3) + (1,) * (values.dim() - 1)
    linear = (w.reshape(shape) * corners).sum(1)
    nearest = values[torch.cdist(queries, points).argmin(1)]
    return torch.where(found.reshape((-1,) + (1,) * (values.dim() - 1)), linear, nearest)


def _grid_axes() -> tuple[torch.Tensor, torch.Tensor]:
    nx = round((GRID_X[1] - GRID_X[0]) / GRID) + 1
    ny = round((GRID_Y[1] - GRID_Y[0]) / GRID) + 1
    return (
        torch.linspace(GRID_X[0], GRID_X[1], nx, dtype=torch.float64),
        torch.linspace(GRID_Y[0], GRID_Y[1], ny, dtype=torch.float64),
    )


def _table() -> torch.Tensor:
    """``[GX, GY, 10, 2]`` the field defenders' homes (simulator frame) at the grid's balls."""
    balls, players = read_formation()
    field = players[:, [u - 1 for u in DEFENSE_ORDER]]  # [N, 10, 2]
    gx, gy = _grid_axes()
    queries = torch.cartesian_prod(gx, gy)  # [GX * GY, 2], simulator frame
    homes = -interpolate(balls, field, delaunay(balls), -queries)  # agent2d's frame and back
    return homes.reshape(len(gx), len(gy), len(DEFENSE_ORDER), 2).float()


def defender_homes(ball: torch.Tensor, n_field: int) -> torch.Tensor:
    """``[B, n_field, 2]`` the homes of field defenders 1 .. n_field (unums ``DEFENSE_ORDER``)
    for balls at ``ball`` ``[B, 2]`` (simulator frame), bilinear between the grid's points."""
    if n_field > len(DEFENSE_ORDER):
        raise ValueError(f"{n_field} field defenders: the formation places {len(DEFENSE_ORDER)}")
    dev = ball.device
    if dev not in _TABLES:
        if torch.device("cpu") not in _TABLES:
            _TABLES[torch.device("cpu")] = _table()
        _TABLES[dev] = _TABLES[torch.device("cpu")].to(dev)
    table = _TABLES[dev][:, :, :n_field]  # [GX, GY, F, 2]
    nx, ny = table.shape[0], table.shape[1]
    fx = ((ball[:, 0] - GRID_X[0]) / GRID).clamp(0, nx - 1)
    fy = ((ball[:, 1] - GRID_Y[0]) / GRID).clamp(0, ny - 1)
    i0 = fx.floor().long().clamp(max=nx - 2)
    j0 = fy.floor().long().clamp(max=ny - 2)
    tx, ty = (fx - i0)[:, None, None], (fy - j0)[:, None, None]  # [B, 1, 1]
    return (
        (1 - tx) * (1 - ty) * table[i0, j0]
        + tx * (1 - ty) * table[i0 + 1, j0]
        + (1 - tx) * ty * table[i0, j0 + 1]
        + tx * ty * table[i0 + 1, j0 + 1]
    )
