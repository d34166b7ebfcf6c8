"""An example of a structurally different teammate type, written the way a user would.

``KickAndRush`` does not use the parameterised offense at all: whoever has the ball shoots at the
goal centre at once, and every other attacker runs at the ball. Use it by name once this module
is imported (``"kick_and_rush"``), or by path from a config::

    teammates = ["envs.hfo.behaviors.examples:KickAndRush"]
"""

from __future__ import annotations

import torch

from envs.hfo.behaviors.memory import TeamMemory
from envs.hfo.behaviors.team import OffenseBehavior, register_teammate
from envs.hfo.params import ServerParams
from envs.hfo.physics import vec_norm
from envs.hfo.skills import Action, Intercept, go_to, kick_to
from envs.hfo.state import WorldState

__all__ = ["KickAndRush"]


@register_teammate("kick_and_rush")
class KickAndRush(OffenseBehavior):
    """Shoot on sight; everyone else chases the ball."""

    def act(
        self, state: WorldState, memory: TeamMemory, icpt: Intercept, server: ServerParams
    ) -> tuple[Action, TeamMemory]:
        n = state.num_offense
        pos, vel, body = state.player_pos[:, :n], state.player_vel[:, :n], state.body[:, :n]
        action = go_to(pos, vel, body, icpt.point[:, :n], server, tolerance=0.3)
        near = (vec_norm(pos - state.ball_pos[:, None]) <= server.kickable_area).nonzero()
        if near.shape[0] > 0:
            b, p = near[:, 0], near[:, 1]
            goal = torch.tensor([server.goal_line_x + 1.0, 0.0], device=pos.device).expand(
                len(b), 2
            )
            kick, _ = kick_to(
                pos[b, p],
                vel[b, p],
                body[b, p],
                state.ball_pos[b],
                state.ball_vel[b],
                goal,
                torch.full_like(b, server.ball_speed_max, dtype=pos.dtype),
                server,
            )
            action = action.put((b, p), kick)
        return action, memory
