"""KickOutcomes on hand-made cycles: who touched a pass or shot first, or how the episode ended."""

import torch

from envs.hfo.state import Status, WorldState
from envs.hfo.tools.kick_outcomes import OUTCOMES, KickOutcomes

# players: attackers 0 (the kicker) and 1, then defenders 2 (goalie) and 3
FAR = [[-30.0, 30.0], [-30.0, -30.0], [52.0, 0.0], [-30.0, 0.0]]


def world(ball, moved=None, status=Status.IN_GAME) -> WorldState:
    """One episode: the ball at ``ball``, the kicker on it, the others far away unless ``moved``
    (``{player: [x, y]}``)."""
    players = [list(p) for p in FAR]
    players[0] = [ball[0] - 0.5, ball[1]]
    for p, xy in (moved or {}).items():
        players[p] = xy
    state = WorldState.from_positions(torch.tensor([ball]), torch.tensor([players]), 2)
    return state.replace(status=torch.tensor([int(status)]))


def kick(tracker, before, after, kind="pass"):
    flags = {k: torch.tensor([k == kind]) for k in ("pass", "shot", "dribble")}
    tracker.observe(before, after, flags["pass"], flags["shot"], flags["dribble"])


def coast(tracker, before, after):
    no = torch.tensor([False])
    tracker.observe(before, after, no, no)


def counts(tracker, kind):
    return {o: int(tracker.counts[(kind, o)][0]) for o in OUTCOMES if tracker.counts[(kind, o)][0]}


def test_a_pass_reached_by_a_teammate():
    t = KickOutcomes(1, num_offense=2)
    start = world([10.0, 0.0])
    flying = world([12.0, 0.0], moved={0: [9.5, 0.0]})  # out of everyone's reach
    kick(t, start, flying)
    assert counts(t, "pass") == {}  # still in flight
    coast(t, flying, world([14.0, 0.0], moved={0: [9.5, 0.0], 1: [14.5, 0.0]}))
    assert counts(t, "pass") == {"teammate": 1}
    assert int(t.total("pass")[0]) == 1 and int(t.total("shot")[0]) == 0


def test_a_contested_pass_counts_for_the_opponent():
    t = KickOutcomes(1, num_offense=2)
    after = world([12.0, 0.0], moved={0: [9.5, 0.0], 1: [12.5, 0.0], 3: [11.5, 0.0]})
    kick(t, world([10.0, 0.0]), after)  # resolved in the cycle it was released
    assert counts(t, "pass") == {"opponent": 1}


def test_the_kicker_touching_its_kick_does_not_end_it_but_kicking_again_does():
    t = KickOutcomes(1, num_offense=2)
    near_kicker = world([10.0, 0.0])  # the kicker still has it in reach
    kick(t, world([10.0, 0.0]), near_kicker)
    assert counts(t, "pass") == {}
    kick(t, near_kicker, world([13.0, 0.0], moved={0: [9.5, 0.0]}), kind="shot")
    assert counts(t, "pass") == {"kicker": 1} and counts(t, "shot") == {}


def test_shots_and_passes_that_end_the_episode():
    t = KickOutcomes(2, num_offense=2)
    goal = world([53.0, 0.0], moved={0: [50.0, 0.0], 2: [52.0, 5.0]}, status=Status.GOAL)
    out = world([30.0, 34.5], moved={0: [20.0, 20.0]}, status=Status.OUT_OF_BOUNDS)
    both_before = WorldState.cat([world([48.0, 0.0]), world([25.0, 25.0])])
    both_after = WorldState.cat([goal, out])
    yes_no, no_yes = torch.tensor([False, True]), torch.tensor([True, False])
    t.observe(both_before, both_after, yes_no, no_yes)  # episode 0 shoots, episode 1 passes
    assert int(t.counts[("shot", "goal")][0]) == 1
    assert int(t.counts[("pass", "out_of_bounds")][1]) == 1
    assert [int(x) for x in t.total("shot")] == [1, 0]
    assert [int(x) for x in t.total("pass")] == [0, 1]
    # an ended episode is frozen: later cycles change nothing
    t.observe(both_after, both_after, torch.tensor([True, True]), torch.tensor([True, True]))
    assert [int(x) for x in t.total("shot")] == [1, 0]
    assert [int(x) for x in t.total("pass")] == [0, 1]


def test_a_goal_counts_as_a_goal_with_the_goalie_next_to_the_ball():
    t = KickOutcomes(1, num_offense=2)
    scored = world([53.0, 0.0], moved={0: [50.0, 0.0], 2: [52.4, 0.5]}, status=Status.GOAL)
    kick(t, world([51.0, 0.0]), scored, kind="shot")
    assert counts(t, "shot") == {"goal": 1}


def test_a_dribble_by_the_kicker_ends_its_pass_and_is_not_followed():
    t = KickOutcomes(1, num_offense=2)
    near_kicker = world([10.0, 0.0])
    kick(t, world([10.0, 0.0]), near_kicker)
    kick(t, near_kicker, world([13.0, 0.0], moved={0: [9.5, 0.0]}), kind="dribble")
    coast(t, near_kicker, world([14.0, 0.0], moved={0: [9.5, 0.0], 1: [14.5, 0.0]}))
    assert counts(t, "pass") == {"kicker": 1}
    assert int(t.total("pass")[0]) == 1 and int(t.total("shot")[0]) == 0


def test_a_pass_still_rolling_when_time_runs_out_is_another_end():
    t = KickOutcomes(1, num_offense=2)
    late = world([12.0, 0.0], moved={0: [9.5, 0.0]}, status=Status.OUT_OF_TIME)
    kick(t, world([10.0, 0.0]), late)
    assert counts(t, "pass") == {"other_end": 1}
