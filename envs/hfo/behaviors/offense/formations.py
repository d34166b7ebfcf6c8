"""Formations as agent2d's are: tables from the ball's position to each role's home position.

A table is ``[GX, GY, R, 2]``: at every point of a grid of ball positions over the half field
(:data:`GRID_X` x :data:`GRID_Y`), the home position (m) of each of R = 4 roles (the offense
index: role 0 is player 0, the ad hoc agent's place in the env). Between grid points the home
positions are interpolated bilinearly, as agent2d interpolates its formation's sample points.

The built-in tables are tabulated from the rules below (each a few lines that say what the
formation does); :func:`register_formation` adds any table, and a style names a table by its
index in :data:`FORMATION_NAMES` (its ``formation_table`` field).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

__all__ = [
    "FORMATIONS",
    "FORMATION_NAMES",
    "GRID_X",
    "GRID_Y",
    "formation_index",
    "home_positions",
    "register_formation",
    "tabulate",
]

GRID_X = tuple(7.5 * i for i in range(8))  # m, ball x of the grid points (0 .. 52.5)
GRID_Y = tuple(-34.0 + 8.5 * j for j in range(9))  # m, ball y (-34 .. 34)
ROLES = 4  # home positions per table (the largest offense)

#: ``rule(bx, by) -> [..., ROLES, 2]``: each role's home position for balls at ``(bx, by)``.
FormationRule = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def _side(by: torch.Tensor) -> torch.Tensor:
    """+1 where the ball is on the left (y >= 0), -1 on the right."""
    return torch.where(by >= 0, 1.0, -1.0)


def _roles(*points: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """Role positions ``(x, y)`` (each ``[...]``) -> ``[..., ROLES, 2]``."""
    return torch.stack([torch.stack(torch.broadcast_tensors(x, y), dim=-1) for x, y in points], -2)


def _high_striker(bx, by):
    """Role 0 works the ball; the others stay high: role 1 central in front of the goal (never
    drawn out), roles 2 and 3 at the edges of the box."""
    s = _side(by)
    return _roles(
        (bx - 2.0, by),
        (torch.full_like(bx, 46.0), 0.2 * by),
        (torch.full_like(bx, 40.0), -s * 14.0),
        (torch.full_like(bx, 36.0), s * 17.0),
    )


def _press_feed(bx, by):
    """Role 0 waits high as the finisher, on the far side of the goal from the ball; the others
    hunt behind the ball, on its outer side, for the second ball (they press every loose one)."""
    s = _side(by)
    return _roles(
        (torch.full_like(bx, 45.0), -s * 5.0 - 0.15 * by),
        (bx - 4.0, by + s * 4.0),
        (bx - 6.0, by - s * 3.0),
        (bx - 2.0, by + s * 9.0),
    )


def _come_short(bx, by):
    """The others come short to the ball, ahead of it on its inner side (towards the centre),
    about 7 m away, where a ball at their feet can go straight back; role 0 a little ahead of
    the ball."""
    s = _side(by)
    return _roles(
        ((bx + 8.0).clamp(max=46.0), 0.6 * by),
        ((bx + 5.0).clamp(max=47.0), by - s * 5.0),
        (bx - 2.0, by - s * 7.0),
        ((bx + 6.0).clamp(max=47.0), by + s * 6.0),
    )


def _wide(bx, by):
    """Role 1 holds the far touchline and role 2 the near one, level with play; role 0 stays
    central, in the box; role 3 behind the ball."""
    s = _side(by)
    return _roles(
        ((bx + 12.0).clamp(max=46.0), 0.15 * by),
        ((bx + 6.0).clamp(max=47.0), -s * 28.0),
        ((bx + 4.0).clamp(max=47.0), s * 28.0),
        (bx - 8.0, 0.3 * by),
    )


def _drop_deep(bx, by):
    """The others drop between the lines, central and 10 m behind the ball (the playmakers);
    role 0 goes ahead of the ball towards the goal."""
    s = _side(by)
    return _roles(
        ((bx + 12.0).clamp(max=46.0), -0.3 * by),
        ((bx - 10.0).clamp(min=2.0), torch.zeros_like(by)),
        ((bx - 6.0).clamp(min=2.0), -s * 10.0),
        ((bx - 12.0).clamp(min=2.0), s * 6.0),
    )


def _target_man(bx, by):
    """Role 1 is the target: it stands high and central, back to goal, for balls to its feet;
    role 0 supports it from 6-8 m behind; roles 2 and 3 wide of it."""
    s = _side(by)
    tx = (bx + 10.0).clamp(min=25.0, max=44.0)
    return _roles(
        (tx - 7.0, 0.3 * by),
        (tx, 0.15 * by),
        (tx - 3.0, -s * 15.0),
        (tx - 5.0, s * 15.0),
    )


def _solo(bx, by):
    """Off the ball the soloists run ahead of it on its outer side, 8 m up and 8 m out, to take
    it on; role 0 stays wide and behind, out of their way."""
    s = _side(by)
    return _roles(
        ((bx - 4.0).clamp(min=2.0), -s * 24.0),
        ((bx + 8.0).clamp(max=46.0), by + s * 8.0),
        ((bx + 4.0).clamp(max=46.0), by - s * 10.0),
        ((bx + 12.0).clamp(max=46.0), 0.5 * by),
    )


def tabulate(rule: FormationRule) -> torch.Tensor:
    """A rule sampled on the grid: ``[GX, GY, ROLES, 2]``."""
    bx, by = torch.meshgrid(torch.tensor(GRID_X), torch.tensor(GRID_Y), indexing="ij")
    table = rule(bx, by)
    if table.shape != (len(GRID_X), len(GRID_Y), ROLES, 2):
        raise ValueError(f"a formation rule must give [..., {ROLES}, 2], got {tuple(table.shape)}")
    return table


#: The formation tables, by name; a style's ``formation_table`` is an index into
#: :data:`FORMATION_NAMES`.
FORMATIONS: dict[str, torch.Tensor] = {
    "high_striker": tabulate(_high_striker),
    "press_feed": tabulate(_press_feed),
    "come_short": tabulate(_come_short),
    "wide": tabulate(_wide),
    "drop_deep": tabulate(_drop_deep),
    "target_man": tabulate(_target_man),
    "solo": tabulate(_solo),
}
FORMATION_NAMES: list[str] = list(FORMATIONS)
_STACKED: dict[torch.device, torch.Tensor] = {}


def register_formation(name: str, table: torch.Tensor) -> int:
    """Add a ``[GX, GY, 4, 2]`` table (m); returns its index for ``formation_table``."""
    if name in FORMATIONS:
        raise ValueError(f"formation {name!r} is already registered")
    shape = (len(GRID_X), len(GRID_Y), ROLES, 2)
    if tuple(table.shape) != shape:
        raise ValueError(f"a formation table is {list(shape)}, got {list(table.shape)}")
    FORMATIONS[name] = table.float()
    FORMATION_NAMES.append(name)
    _STACKED.clear()
    return len(FORMATION_NAMES) - 1


def formation_index(name: str) -> float:
    """The ``formation_table`` value of a registered table."""
    if name not in FORMATIONS:
        raise ValueError(f"unknown formation {name!r}; registered: {FORMATION_NAMES}")
    return float(FORMATION_NAMES.index(name))


def home_positions(
    table_idx: torch.Tensor, ball: torch.Tensor, n_roles: int, first_role: int = 0
) -> torch.Tensor:
    """``[B, n_roles, 2]`` the home positions of roles ``first_role .. first_role + n_roles -
    1``: table ``table_idx`` (``[B, n_roles]`` long, clamped to a valid table) at the ball's
    position ``ball`` (``[B, 2]``), interpolated bilinearly between the grid points."""
    dev = ball.device
    if dev not in _STACKED:  # [F * GX * GY * R, 2]: one gather finds every corner
        _STACKED[dev] = torch.stack([FORMATIONS[n] for n in FORMATION_NAMES]).reshape(-1, 2).to(dev)
    flat = _STACKED[dev]
    nx, ny = len(GRID_X), len(GRID_Y)
    fx = ((ball[:, 0] - GRID_X[0]) / (GRID_X[1] - GRID_X[0])).clamp(0, nx - 1)
    fy = ((ball[:, 1] - GRID_Y[0]) / (GRID_Y[1] - GRID_Y[0])).clamp(0, ny - 1)
    i0 = fx.floor().long().clamp(max=nx - 2)
    j0 = fy.floor().long().clamp(max=ny - 2)
    tx, ty = (fx - i0)[:, None, None], (fy - j0)[:, None, None]  # [B, 1, 1]
    t = table_idx.clamp(0, len(FORMATION_NAMES) - 1)  # [B, n]
    if first_role + n_roles > ROLES:
        raise ValueError(f"roles {first_role}..{first_role + n_roles - 1}: the tables hold {ROLES}")
    roles = torch.arange(first_role, first_role + n_roles, device=dev)[None]  # [1, n]
    base = ((t * nx + i0[:, None]) * ny + j0[:, None]) * ROLES + roles  # [B, n]: corner (i0, j0)
    step_i, step_j = ny * ROLES, ROLES
    corners = torch.stack((base, base + step_i, base + step_j, base + step_i + step_j), -1)
    c = flat[corners]  # [B, n, 4, 2]
    return (
        (1 - tx) * (1 - ty) * c[:, :, 0]
        + tx * (1 - ty) * c[:, :, 1]
        + (1 - tx) * ty * c[:, :, 2]
        + tx * ty * c[:, :, 3]
    )
