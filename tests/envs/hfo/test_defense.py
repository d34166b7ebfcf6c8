"""The scripted defense's tackles and the goalie's catches (agent2d's Bhv_BasicTackle(0.8, 80),
Bhv_GoalieBasicMove's (0.8, 90) and RoleGoalie's catch rule)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from envs.hfo.behaviors.defense import DEFENSES
from envs.hfo.behaviors.memory import TeamMemory
from envs.hfo.behaviors.team import ScriptedTeam
from envs.hfo.params import HFOConfig
from envs.hfo.state import Command, WorldState

CONFIG = HFOConfig(num_offense=1, num_defense=2)


def commands_for(ball, players, body, ball_vel=(0.0, 0.0), defense="press", **fields):
    state = WorldState.from_positions(
        torch.tensor([ball]),
        torch.tensor([players]),
        1,
        body=torch.tensor([body], dtype=torch.float32),
        ball_vel=torch.tensor([ball_vel]),
    )
    state = state.replace(**fields)
    team = ScriptedTeam(CONFIG, ("playmaker",), defense=defense)
    memory = TeamMemory.empty(1, 3)
    cmds, _, _ = team.act(state, memory, torch.zeros(1, dtype=torch.long))
    return cmds


def test_a_defender_tackles_a_ball_an_attacker_holds():
    # attacker at 29.3 has the ball at 30.0; the defender at 31.2 faces it (body 180 deg): the
    # ball is 1.2 m dead ahead, success 1 - 0.6^6 = 0.95 >= 0.8
    cmds = commands_for([30.0, 0.0], [[29.3, 0.0], [52.5, 0.0], [31.2, 0.0]], [0.0, 180.0, 180.0])
    assert int(cmds.kind[0, 2]) == Command.TACKLE
    # it tackles the ball away from its goal: the direction (relative to the body) is ~0
    assert abs(float(cmds.angle[0, 2])) < 1.0


def test_no_tackle_below_the_success_threshold_or_when_frozen():
    players = [[29.3, 0.0], [52.5, 0.0], [31.2, 0.0]]
    sideways = commands_for([30.0, 0.0], players, [0.0, 180.0, 90.0])  # ball beside: fails
    assert int(sideways.kind[0, 2]) != Command.TACKLE
    frozen = commands_for(
        [30.0, 0.0],
        players,
        [0.0, 180.0, 180.0],
        tackle_freeze=torch.tensor([[0, 0, 4]], dtype=torch.int32),
    )
    assert int(frozen.kind[0, 2]) != Command.TACKLE
    strict = dataclasses.replace(DEFENSES["press"], tackle_prob=0.99)
    assert int(commands_for([30.0, 0.0], players, [0, 180, 180], defense=strict).kind[0, 2]) != (
        Command.TACKLE
    )


def test_no_tackle_when_the_defender_gets_to_a_loose_ball_first():
    # nobody holds the ball and the attacker is far: intercepting is safer than tackling
    cmds = commands_for([30.0, 0.0], [[10.0, 0.0], [52.5, 0.0], [31.2, 0.0]], [0.0, 180.0, 180.0])
    assert int(cmds.kind[0, 2]) != Command.TACKLE


def test_the_goalie_catches_a_catchable_ball_in_its_area():
    # the ball 1.2 m from the goalie, inside the penalty area: out of kicking reach, catchable
    cmds = commands_for([50.0, 0.0], [[40.0, 5.0], [51.2, 0.0], [30.0, 20.0]], [0.0, 180.0, 0.0])
    assert int(cmds.kind[0, 1]) == Command.CATCH


def test_the_goalie_does_not_catch_outside_its_area_or_during_a_ban():
    out = commands_for([34.0, 0.0], [[20.0, 5.0], [35.2, 0.0], [10.0, 20.0]], [0.0, 180.0, 0.0])
    assert int(out.kind[0, 1]) != Command.CATCH
    banned = commands_for(
        [50.0, 0.0],
        [[40.0, 5.0], [51.2, 0.0], [30.0, 20.0]],
        [0.0, 180.0, 0.0],
        catch_ban=torch.tensor([[0, 2, 0]], dtype=torch.int32),
    )
    assert int(banned.kind[0, 1]) != Command.CATCH


def test_a_catch_beyond_the_rectangle_length_aims_along_its_diagonal():
    # 1.24 m away: straight ahead the rectangle (1.2 long) misses; its diagonal (1.30) reaches
    cmds = commands_for([50.0, 0.0], [[40.0, 5.0], [51.24, 0.0], [30.0, 20.0]], [0.0, 180.0, 0.0])
    assert int(cmds.kind[0, 1]) == Command.CATCH
    assert abs(abs(float(cmds.angle[0, 1])) - 22.6) < 0.5


def test_field_defenders_off_the_ball_dash_at_the_position_power():
    """agent2d intercepts at full power and moves to its position at get_normal_dash_power:
    with ``position_dash_power`` the chaser keeps ``dash_power`` and the marker takes the
    other; without it every defender dashes at ``dash_power``."""
    from envs.hfo.behaviors.defense import scripted_defense
    from envs.hfo.params import ServerParams
    from envs.hfo.skills import intercept

    server = ServerParams()
    # a loose ball at 30 m; field defender 1 (at 33) is nearest it, field defender 2 far back
    state = WorldState.from_positions(
        torch.tensor([[30.0, 0.0]]),
        torch.tensor([[[20.0, 5.0], [20.0, -5.0], [52.5, 0.0], [33.0, 0.0], [45.0, 10.0]]]),
        2,
    )
    icpt = intercept(state, server)
    style = dataclasses.replace(DEFENSES["press"], dash_power=100.0, position_dash_power=76.5)
    plan = scripted_defense(state, style, icpt, server)
    assert plan.power[0, 1:].tolist() == [100.0, 76.5]  # the chaser, the marker
    plain = scripted_defense(state, DEFENSES["press"], icpt, server)
    assert plain.power[0, 1:].tolist() == [DEFENSES["press"].dash_power] * 2
    # agent2d's goalie with the ball 22.5 m out (agent2d's x = -30, no attacker within 3 cycles
    # of it) runs at 60 % of full power
    assert plan.power[0, 0].item() == pytest.approx(60.0)
