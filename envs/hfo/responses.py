"""Designed best responses: a hand-written ad hoc agent for each built-in teammate type.

Each response plays role 0 the way that type's teammates expect (see
:mod:`envs.hfo.behaviors.offense.zoo`): a :class:`ResponseRule` says who goes for a loose ball,
where the agent goes when it does not, and what it does with the ball. :class:`DesignedResponse`
turns a rule into a policy over the env's tensordict (raw features, teammates, ball), like the
reference agents of :mod:`envs.hfo.reference_agents`. The best-response table
(:mod:`envs.hfo.tools.best_response`) plays every response with every type: where each type's
own response is clearly best, knowing the type pays.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDictBase

from envs.hfo.actions import OFF_BALL_NAMES, ActionSet
from envs.hfo.behaviors.offense.play import HIGH_ZONE_X
from envs.hfo.features import feature_names

__all__ = [
    "DESIGNED_RESPONSES",
    "FULL_HFO_RESPONSES",
    "DesignedResponse",
    "ResponseRule",
    "designed_responses",
]

GOAL = (52.5, 0.0)  # m, the goal centre
HELD = 1.2  # m: a teammate this near the ball has it
PRESSED = 3.5  # m: an opponent this near presses the agent
NEAR_BALL = 2.0  # m: a "never" chaser still takes a ball this near
COMING_SPEED = 0.4  # m/cycle
CENTRE_BAND = 3.0  # m: a ball this near the centre line is on both sides
BALL_DECAY = 0.94  # rcssserver's ball_decay: a ball at v stops v / (1 - decay) further on

CHASES = ("always", "nearest", "never", "own_side", "high_zone", "deep_zone")
ON_BALL = ("pass_first", "shoot_first", "give_and_go", "feed")
PASS_TO = ("advanced", "open")
DRIBBLES = ("short", "long")


@dataclass(frozen=True)
class ResponseRule:
    """How a designed response plays.

    chase: when the agent goes for a loose ball: ``always``; ``nearest`` (nearer to it than every
        teammate); ``never`` (only a ball within 2 m); ``own_side`` (on its side of the pitch,
        or nearest); ``high_zone`` / ``deep_zone`` (in the attacking zone, at least
        ``HIGH_ZONE_X`` m up the pitch / short of it, or nearest). Whatever the rule, it goes
        for a moving ball that will stop nearer to it than to any teammate (a pass to it), and
        leaves a ball a teammate has.
    support: the off-ball move otherwise (a lower-case name of ``OFF_BALL_NAMES``), until the
        agent is ``hold_x`` m up the pitch or further; there it stays.
    on_ball: ``pass_first`` (pass when the pass is open, else shoot in range, else dribble);
        ``shoot_first`` (shoot in range; pass only when pressed); ``give_and_go`` (shoot in
        range, else pass to a near teammate); ``feed`` (pass to a teammate nearer the goal than
        the agent, else shoot in range).
    pass_to: which teammate: the ``advanced`` one (nearest the goal) or the most ``open``.
    shoot_distance, shoot_angle: shoot within this many m of the goal centre with at least this
        goal opening (deg).
    pass_angle: a pass needs this open angle (deg); pass_reach: and a teammate this near (m).
    dribble: ``short`` or ``long``.
    """

    chase: str = "nearest"
    support: str = "to_goal"
    hold_x: float = 44.0
    on_ball: str = "shoot_first"
    pass_to: str = "advanced"
    shoot_distance: float = 24.0
    shoot_angle: float = 8.0
    pass_angle: float = 15.0
    pass_reach: float = 40.0
    dribble: str = "short"

    def __post_init__(self) -> None:
        supports = tuple(n.lower() for n in OFF_BALL_NAMES)
        for name, allowed in (
            ("chase", CHASES),
            ("support", supports),
            ("on_ball", ON_BALL),
            ("pass_to", PASS_TO),
            ("dribble", DRIBBLES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"ResponseRule.{name} = {getattr(self, name)!r}; allowed: {allowed}"
                )


#: A designed response for each built-in type in limited HFO, by the type's name: the best
#: assignment of distinct rules (:mod:`envs.hfo.tools.assign_responses`) on a 2,000-episode
#: table (seed 0) of each type's four best rules among rules of
#: :func:`~envs.hfo.tools.best_response.rule_family` and their variants (``best_response
#: --vary``: shooting within 10, 14 or 18 m, long dribbles, then other shot, pass and hold
#: fields; 400 episodes per cell on seeds 11 and 13); the best-response table plays them on
#: seed 1 (docs/results.md).
DESIGNED_RESPONSES: dict[str, ResponseRule] = {
    "striker": ResponseRule(
        chase="always",
        support="to_goal",
        on_ball="give_and_go",
        pass_reach=12.0,
        shoot_distance=10.0,
        dribble="long",
    ),
    "presser": ResponseRule(chase="never", support="from_teammate", on_ball="feed"),
    "target_man": ResponseRule(
        chase="never", support="to_teammate", on_ball="feed", shoot_distance=14.0
    ),
    "dribbler": ResponseRule(chase="nearest", support="to_goal", on_ball="feed", dribble="long"),
    "playmaker": ResponseRule(
        chase="always", support="to_goal", on_ball="give_and_go", pass_reach=12.0, dribble="long"
    ),
    "soloist": ResponseRule(chase="always", support="stay", on_ball="feed", shoot_distance=18.0),
    "sharpshooter": ResponseRule(
        chase="always", support="stay", on_ball="shoot_first", shoot_distance=18.0
    ),
}

#: Full HFO's designed responses (four attackers: the types' supports play roles 2 and 3): each
#: type's best rule of the 64, found with the type in the search that chose the zoo
#: (:mod:`envs.hfo.tools.zoo_search`, limited HFO: 150 episodes per rule and candidate on seed
#: 11, then 400 on seed 12 for the shortlist). Responses chosen in full HFO, from the family
#: and from its variants, did no better on another seed (docs/results.md).
FULL_HFO_RESPONSES: dict[str, ResponseRule] = {
    "striker": ResponseRule(chase="always", support="stay", on_ball="shoot_first"),
    "presser": ResponseRule(chase="never", support="from_teammate", on_ball="feed"),
    "target_man": ResponseRule(chase="never", support="to_teammate", on_ball="feed"),
    "dribbler": ResponseRule(chase="nearest", support="to_goal", on_ball="shoot_first"),
    "playmaker": ResponseRule(
        chase="always", support="to_goal", on_ball="give_and_go", pass_reach=12.0
    ),
    "soloist": ResponseRule(chase="always", support="stay", on_ball="feed"),
    "sharpshooter": ResponseRule(chase="own_side", support="from_teammate", on_ball="shoot_first"),
}


def designed_responses(num_offense: int) -> dict[str, ResponseRule]:
    """The built-in types' designed responses for a team of ``num_offense`` attackers, the ad hoc
    agent among them: limited HFO's with two, full HFO's with more (roles 2 and 3, the
    types' supports, on the pitch)."""
    if num_offense < 1:
        raise ValueError(f"num_offense = {num_offense}: the ad hoc agent is one attacker")
    return DESIGNED_RESPONSES if num_offense <= 2 else FULL_HFO_RESPONSES


class DesignedResponse:
    """A :class:`ResponseRule` as a policy: ``tensordict -> tensordict`` with ``"action"`` set.

    Args:
        rule: the response.
        feature_set: the env's feature set; num_teammates: T.
    """

    def __init__(self, rule: ResponseRule, feature_set: str, num_teammates: int) -> None:
        names = feature_names(feature_set, num_teammates)
        self.col = {name: i for i, name in enumerate(names)}
        self.rule = rule
        self.actions = ActionSet(num_teammates)
        self.num_teammates = num_teammates
        self.support = self.actions.num_on_ball + OFF_BALL_NAMES.index(rule.support.upper())
        self.dribble = 1 if rule.dribble == "short" else 2

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        raw = td.get("observation_raw")  # [B, F]
        has_ball = td.get("has_ball").reshape(-1)
        c, T = self.col, self.num_teammates
        me = torch.stack((raw[:, c["agent_x"]], raw[:, c["agent_y"]]), dim=-1)  # [B, 2]
        goal = torch.tensor(GOAL, device=me.device)
        ball = td.get("ball")  # [B, 4]
        mates = td.get("teammates").reshape(me.shape[0], T, 3)[..., :2]  # [B, T, 2] index order
        mate_dist = (mates - me[:, None]).norm(dim=-1)  # [B, T]
        order = mate_dist.argsort(dim=1)  # PASS_k is to teammate order[:, k]
        near = mates.gather(1, order[..., None].expand(-1, -1, 2))  # [B, T, 2] nearest first
        on = self._on_ball(raw, me, goal, near, mate_dist.gather(1, order))
        off = self._off_ball(me, ball, mates)
        td.set("action", torch.where(has_ball, on, off))
        return td

    def _on_ball(self, raw, me, goal, near, near_dist) -> torch.Tensor:
        """``[B]`` the on-ball action (``near`` ``[B, T, 2]``: teammates nearest first)."""
        r, c, T = self.rule, self.col, self.num_teammates
        goal_dist = (goal - me).norm(dim=-1)
        shoot = (goal_dist < r.shoot_distance) & (raw[:, c["agent_goal_angle"]] > r.shoot_angle)
        dribble = torch.full_like(goal_dist, self.dribble, dtype=torch.long)
        if T == 0:
            return torch.where(shoot, 0, dribble)
        angles = torch.stack([raw[:, c[f"teammate{k}_pass_angle"]] for k in range(T)], 1)
        mate_goal = (goal - near).norm(dim=-1)  # [B, T]
        score = -mate_goal if r.pass_to == "advanced" else angles
        open_ = (angles > r.pass_angle) & (near_dist < r.pass_reach)
        k = torch.where(open_, score, -torch.inf).argmax(dim=1)  # [B]
        can_pass = open_.any(dim=1)
        ahead = mate_goal.gather(1, k[:, None])[:, 0] < goal_dist
        pass_action = 3 + k
        pressed = raw[:, c["agent_opponent_dist"]] < PRESSED
        if r.on_ball == "pass_first":
            return torch.where(can_pass, pass_action, torch.where(shoot, 0, dribble))
        if r.on_ball == "feed":
            return torch.where(can_pass & ahead, pass_action, torch.where(shoot, 0, dribble))
        passes = can_pass & (pressed if r.on_ball == "shoot_first" else torch.ones_like(shoot))
        return torch.where(shoot, 0, torch.where(passes, pass_action, dribble))

    def _off_ball(self, me, ball, mates) -> torch.Tensor:
        """``[B]`` the off-ball move."""
        r = self.rule
        first = self.actions.num_on_ball
        pos, vel = ball[:, :2], ball[:, 2:4]
        my_dist = (pos - me).norm(dim=-1)
        mate_ball = (mates - pos[:, None]).norm(dim=-1)  # [B, T]
        held = (mate_ball < HELD).any(dim=1) if self.num_teammates else my_dist < 0
        nearest = my_dist <= mate_ball.amin(dim=1) if self.num_teammates else my_dist >= 0
        # a moving ball that will stop nearer to the agent than to any teammate is a pass to it
        rest = pos + vel / (1 - BALL_DECAY)
        rest_mate = (mates - rest[:, None]).norm(dim=-1).amin(dim=1) if self.num_teammates else 1e9
        coming = (vel.norm(dim=-1) > COMING_SPEED) & ((rest - me).norm(dim=-1) <= rest_mate)
        if r.chase == "always":
            chase = torch.ones_like(nearest)
        elif r.chase == "nearest":
            chase = nearest
        elif r.chase == "never":
            chase = my_dist < NEAR_BALL
        elif r.chase == "own_side":
            chase = (me[:, 1] * pos[:, 1] > 0) | (pos[:, 1].abs() < CENTRE_BAND) | nearest
        else:  # a zone
            high = pos[:, 0] >= HIGH_ZONE_X
            chase = (high if r.chase == "high_zone" else ~high) | nearest
        chase = (chase | coming) & ~held
        support = torch.full_like(my_dist, self.support, dtype=torch.long)
        stay = first + OFF_BALL_NAMES.index("STAY")
        support = torch.where(me[:, 0] >= r.hold_x, stay, support)
        return torch.where(chase, first + OFF_BALL_NAMES.index("TO_BALL"), support)
