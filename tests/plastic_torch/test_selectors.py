"""The selectors: Algorithm 1's belief update on hand-made likelihoods, and the baselines."""

from __future__ import annotations

import pytest
import torch

from plastic_torch.selectors import (
    COMBINED,
    SELECTORS,
    FixedSelector,
    PlasticSelector,
    Selector,
    argmax_random_ties,
    belief_update,
    make_selector,
    register_selector,
)


def test_belief_update_matches_algorithm_1_by_hand():
    belief = torch.tensor([[0.5, 0.25, 0.25]])
    p = torch.tensor([[0.9, 0.2, 0.0]])
    eta = 0.1
    # loss = 1 - P = [0.1, 0.8, 1.0]; b *= 1 - eta * loss = [0.99, 0.92, 0.90]
    raw = torch.tensor([0.5 * 0.99, 0.25 * 0.92, 0.25 * 0.90])
    expected = raw / raw.sum()
    assert torch.allclose(belief_update(belief, p, eta), expected[None], atol=1e-7)
    # the jmribeiro/PLASTIC-Algorithms form b *= 1 - eta (1 - P), then normalise, is the same
    jm = belief * (1 - eta * (1 - p))
    assert torch.allclose(belief_update(belief, p, eta), jm / jm.sum(), atol=1e-7)


def test_beliefs_concentrate_on_the_model_that_predicts_well():
    selector = make_selector("plastic", num_entries=4, episodes=10)
    selector.start_trials(torch.tensor([2, 0]))
    gen = torch.Generator().manual_seed(0)
    for _ in range(200):
        p = torch.rand(2, 4, generator=gen) * 0.3  # poor predictions everywhere ...
        p[0, 2] = 0.9  # ... but trial 0's true model (entry 2) predicts well
        p[1, 0] = 0.9
        selector.observe(p, torch.tensor([True, True]))
    assert selector.belief[0, 2] > 0.99 and selector.belief[1, 0] > 0.99
    assert torch.equal(selector.choose(), torch.tensor([2, 0]))


def test_beliefs_only_move_where_the_mask_is_set_and_persist_across_episodes():
    selector = make_selector("plastic", num_entries=3, episodes=10)
    selector.start_trials(torch.tensor([0, 1]))
    p = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    selector.observe(p, torch.tensor([True, False]))
    assert torch.allclose(selector.belief[1], torch.full((3,), 1 / 3))
    before = selector.belief.clone()
    selector.end_episode(torch.tensor([True, False]))
    assert torch.equal(selector.belief, before)


def test_correct_random_combined():
    types = torch.tensor([3, 1, 4, 1, 5])
    correct = make_selector("correct", 7, 25)
    correct.start_trials(types)
    assert torch.equal(correct.choose(), types)
    random = make_selector("random", 7, 25, seed=1)
    random.start_trials(types)
    first = random.choose()
    random.end_episode(torch.ones(5, dtype=torch.bool))
    assert torch.equal(random.choose(), first)  # one policy for the whole trial
    # its picks do not repeat a draw of the true types made from the same seed
    types = torch.randint(0, 7, (200,), generator=torch.Generator().manual_seed(1))
    random = make_selector("random", 7, 25, seed=1)
    random.start_trials(types)
    assert (random.choose() == types).float().mean() < 0.4
    combined = make_selector("combined", 7, 25)
    combined.start_trials(types)
    assert (combined.choose() == COMBINED).all()


def test_bandit_tries_every_arm_then_exploits_with_decaying_epsilon():
    bandit = make_selector("bandit", num_entries=3, episodes=100, seed=0)
    bandit.start_trials(torch.zeros(500, dtype=torch.long))
    assert bandit.current_epsilon()[0].item() == pytest.approx(0.1)
    good = 2  # only arm 2 scores
    for _ in range(99):
        scored = bandit.choose() == good
        bandit.end_episode(scored)
    assert bandit.current_epsilon()[0].item() == pytest.approx(0.0)
    assert (bandit.choose() == good).float().mean() > 0.99
    assert (bandit.counts.sum(dim=1) == 99).all()
    # trials end episodes at their own pace: only the masked ones count one more
    mask = torch.zeros(500, dtype=torch.bool)
    mask[:10] = True
    bandit.end_episode(torch.zeros(500, dtype=torch.bool), mask)
    assert (bandit.counts.sum(dim=1)[:10] == 100).all() and (
        bandit.counts.sum(dim=1)[10:] == 99
    ).all()


def test_ties_are_broken_uniformly_at_random():
    score = torch.tensor([[1.0, 3.0, 3.0, 0.0, 3.0]]).expand(30_000, -1)
    allowed = torch.tensor([[True, True, True, True, False]]).expand(30_000, -1)
    tiebreak = torch.rand(30_000, 5, generator=torch.Generator().manual_seed(0))
    picks = argmax_random_ties(score, allowed, tiebreak)
    # entries 1 and 2 tie for the best allowed score (4 scores as high but is not allowed)
    assert set(picks.tolist()) == {1, 2}
    assert abs((picks == 1).float().mean().item() - 0.5) < 0.02


def test_bandit_tries_untried_arms_in_a_uniformly_random_order():
    # a float32 noise of 1e-6 on 2.0 once took 5 values only: first picks fell 0.24 .. 0.07
    bandit = make_selector("bandit", num_entries=7, episodes=25, seed=1)
    bandit.start_trials(torch.zeros(14_000, dtype=torch.long))
    greedy_first = bandit.choose()  # epsilon = 0.1: a tenth of these are random, also uniform
    counts = torch.bincount(greedy_first, minlength=7).float() / 14_000
    assert (counts - 1 / 7).abs().max() < 0.015, counts
    bandit.end_episode(torch.zeros(14_000, dtype=torch.bool))
    second = bandit.choose()  # greedy rows avoid the arm just tried (its mean is 0 < 2)
    assert (second != greedy_first).float().mean() > 0.85


def test_plastic_first_pick_is_uniform_over_the_allowed_and_kept_while_beliefs_tie():
    selector = make_selector("plastic", num_entries=4, episodes=10, seed=2)
    allowed = torch.tensor([[True, False, True, True]]).expand(9_000, -1)
    selector.start_trials(torch.zeros(9_000, dtype=torch.long), allowed)
    first = selector.choose()
    counts = torch.bincount(first, minlength=4).float() / 9_000
    assert counts[1] == 0 and (counts[[0, 2, 3]] - 1 / 3).abs().max() < 0.02, counts
    # equal likelihoods keep the beliefs tied: each trial keeps its own pick
    selector.observe(torch.full((9_000, 4), 0.5), torch.ones(9_000, dtype=torch.bool))
    assert torch.equal(selector.choose(), first)
    # then the evidence decides, whatever the tie order was
    p = torch.tensor([[0.1, 0.1, 0.9, 0.1]]).expand(9_000, -1)
    selector.observe(p, torch.ones(9_000, dtype=torch.bool))
    assert (selector.choose() == 2).all()


def test_plastic_refuses_what_would_corrupt_its_beliefs():
    with pytest.raises(ValueError, match=r"eta = 1.0: must lie in \(0, 1\)"):
        PlasticSelector(3, 10, eta=1.0)
    with pytest.raises(ValueError, match="finite"):
        PlasticSelector(3, 10, prior=torch.tensor([0.5, float("nan"), 0.5]))
    for name in ("plastic", "bayes"):
        selector = make_selector(name, num_entries=3, episodes=10)
        selector.start_trials(torch.zeros(4, dtype=torch.long))
        p = torch.full((4, 3), 0.5)
        p[2, 1] = float("nan")
        before = selector.belief.clone()
        with pytest.raises(
            ValueError, match=r"non-finite teammate-model likelihoods in trials \[2\]"
        ):
            selector.observe(p, torch.ones(4, dtype=torch.bool))
        assert torch.equal(selector.belief, before)  # nothing was updated
        # a row outside the mask is not read
        selector.observe(p, torch.tensor([True, True, False, True]))
        assert torch.isfinite(selector.belief).all()


def test_users_register_their_own_selector():
    @register_selector("always_first_test")
    class AlwaysFirst(Selector):
        def choose(self):
            return torch.zeros_like(self.true_types)

    try:
        s = make_selector("always_first_test", 5, 3)
        s.start_trials(torch.tensor([4, 2]))
        assert torch.equal(s.choose(), torch.tensor([0, 0]))
        with pytest.raises(ValueError, match="already registered"):
            register_selector("always_first_test")(AlwaysFirst)
    finally:
        SELECTORS.pop("always_first_test")
    with pytest.raises(ValueError, match="plastic"):
        make_selector("thompson_nope", 5, 3)


def test_a_trial_never_uses_an_entry_its_library_lacks():
    # leave-one-type-out: trial i's library lacks entry true_types[i]
    types = torch.arange(300) % 4
    allowed = torch.ones(300, 4, dtype=torch.bool)
    allowed[torch.arange(300), types] = False
    random = make_selector("random", 4, 10, seed=0)
    random.start_trials(types, allowed)
    pick = random.choose()
    assert not (pick == types).any()
    counts = torch.bincount(pick[types == 0], minlength=4)  # uniform over entries 1..3
    assert counts[0] == 0 and counts[1:].min() > 15
    plastic = make_selector("plastic", 4, 10)
    plastic.start_trials(types, allowed)
    assert torch.allclose(plastic.belief.sum(dim=1), torch.ones(300))
    assert torch.allclose(plastic.belief[allowed], torch.tensor(1 / 3))
    assert (plastic.belief[~allowed] == 0).all()
    p = torch.zeros(300, 4)
    p[torch.arange(300), types] = 1.0  # the missing entry's model would predict perfectly
    for _ in range(50):
        plastic.observe(p, torch.ones(300, dtype=torch.bool))
    assert not (plastic.choose() == types).any()
    bandit = make_selector("bandit", 4, 20, seed=0)
    bandit.start_trials(types, allowed)
    for _ in range(19):
        assert not (bandit.choose() == types).any()
        bandit.end_episode(torch.rand(300) < 0.5)
    with pytest.raises(ValueError, match="not in its"):
        make_selector("correct", 4, 10).start_trials(types, allowed)
    with pytest.raises(ValueError, match="empty library"):
        make_selector("random", 4, 10).start_trials(types, torch.zeros(300, 4, dtype=torch.bool))
    with pytest.raises(ValueError, match="shape"):
        make_selector("random", 4, 10).start_trials(types, allowed[:, :3])


def test_fixed_selector_keeps_its_picks():
    pick = torch.tensor([2, 0, COMBINED])
    fixed = FixedSelector(pick, episodes=5, num_entries=3)
    fixed.start_trials(torch.tensor([1, 1, 1]))
    fixed.end_episode(torch.tensor([True, False, True]))
    assert torch.equal(fixed.choose(), pick)
    with pytest.raises(ValueError, match="picks"):
        fixed.start_trials(torch.tensor([1, 1]))


def test_bayes_is_the_exact_posterior_by_hand():
    bayes = make_selector("bayes", num_entries=3, episodes=5)
    bayes.start_trials(torch.tensor([0]))
    p1, p2 = torch.tensor([[0.9, 0.2, 0.5]]), torch.tensor([[0.5, 0.4, 0.0]])
    bayes.observe(p1, torch.tensor([True]))
    bayes.observe(p2, torch.tensor([True]))
    raw = torch.tensor([0.9 * 0.5, 0.2 * 0.4, 0.5 * 1e-12])  # P = 0 is floored at 1e-12
    assert torch.allclose(bayes.belief[0], raw / raw.sum(), rtol=1e-5)
    assert bayes.choose().item() == 0
    # sharper than Algorithm 1 on the same evidence
    plastic = make_selector("plastic", num_entries=3, episodes=5)
    plastic.start_trials(torch.tensor([0]))
    plastic.observe(p1, torch.tensor([True]))
    plastic.observe(p2, torch.tensor([True]))
    assert bayes.belief[0, 0] > plastic.belief[0, 0] + 0.3


VALUES = torch.tensor([[0.8, 0.2], [0.3, 0.6]])  # [policy, type]: each type's own policy is best


def _returns(values=VALUES, **kwargs):
    return make_selector("plastic_returns", values.shape[0], 10, values=values, **kwargs)


def test_plastic_returns_acts_for_the_highest_expected_return_and_weighs_goals_by_hand():
    selector = _returns()
    selector.start_trials(torch.tensor([1]))
    # uniform beliefs: policy 0 expects 0.5 * 0.8 + 0.5 * 0.2 = 0.50, policy 1 0.45
    assert torch.allclose(selector.expected_return(), torch.tensor([[0.50, 0.45]]))
    assert selector.choose().item() == 0
    # an episode played with policy 0 that did not score: b *= 1 - values[0] = [0.2, 0.8]
    selector.observe(torch.ones(1, 2), torch.tensor([True]))  # moves that tell nothing
    selector.end_episode(torch.tensor([False]))
    assert torch.allclose(selector.belief, torch.tensor([[0.2, 0.8]]))
    # now policy 1 expects 0.2 * 0.3 + 0.8 * 0.6 = 0.54 against policy 0's 0.32
    assert torch.allclose(selector.expected_return(), torch.tensor([[0.32, 0.54]]))
    assert selector.choose().item() == 1
    # a goal with policy 1: b *= values[1] = [0.3, 0.6]
    selector.observe(torch.ones(1, 2), torch.tensor([True]))
    selector.end_episode(torch.tensor([True]))
    raw = torch.tensor([0.2 * 0.3, 0.8 * 0.6])
    assert torch.allclose(selector.belief[0], raw / raw.sum())


def test_plastic_returns_weighs_an_episode_by_the_policies_that_played_it():
    selector = _returns()
    selector.start_trials(torch.tensor([0]))
    told = torch.tensor([True])
    # as run_trials plays: choose() starts an option, observe() is told of its end. Movement
    # against type 0 makes b = [0.9^k, 1] / sum after k options; policy 0 expects 0.500, 0.484,
    # 0.469, 0.453 and policy 1 0.450, 0.458, 0.466, 0.474 for k = 0..3
    played = []
    for _ in range(4):
        played.append(selector.choose().item())
        selector.observe(torch.tensor([[0.0, 1.0]]), told)
    played.append(selector.choose().item())
    selector.observe(torch.tensor([[1.0, 1.0]]), told)  # the option that ends the episode
    assert played == [0, 0, 0, 1, 1]
    assert selector.decisions.tolist() == [[3.0, 2.0]]
    belief = selector.belief.clone()
    selector.end_episode(torch.tensor([True]))
    # p = 0.6 * values[0] + 0.4 * values[1] = [0.60, 0.36]
    raw = belief[0] * torch.tensor([0.60, 0.36])
    assert torch.allclose(selector.belief[0], raw / raw.sum())
    assert selector.decisions.sum() == 0  # counted afresh each episode
    # an episode it was told nothing of is weighed by the policy it would act with
    belief = selector.belief.clone()
    now = selector.choose().item()
    selector.end_episode(torch.tensor([False]))
    raw = belief[0] * (1 - VALUES[now])
    assert torch.allclose(selector.belief[0], raw / raw.sum())


def test_plastic_returns_acts_on_the_values_it_is_given_and_clamps_only_the_goal_step():
    values = torch.tensor([[0.0, 0.0], [0.01, 0.0]])
    selector = _returns(values)
    selector.start_trials(torch.tensor([0]))
    assert selector.choose().item() == 1  # expects 0.005 against 0.0: no clamp ties them
    # a goal with policy 1: p = values[1] = [0.01, 0.0] clamped to [0.02, 0.02], so one goal
    # does not rule type 1 out (unclamped, b would be [1, 0])
    selector.end_episode(torch.tensor([True]))
    assert torch.allclose(selector.belief, torch.tensor([[0.5, 0.5]]))


def test_plastic_returns_moves_its_beliefs_with_the_moves_as_plastic_does():
    plastic, returns = make_selector("plastic", 2, 10), _returns()
    gen = torch.Generator().manual_seed(3)
    for selector in (plastic, returns):
        selector.start_trials(torch.tensor([0, 1, 1]))
    for _ in range(20):
        p, mask = torch.rand(3, 2, generator=gen), torch.rand(3, generator=gen) < 0.7
        plastic.observe(p, mask)
        returns.observe(p, mask)
    assert torch.allclose(plastic.belief, returns.belief)


def test_plastic_returns_takes_the_policy_that_plays_best_with_the_believed_type():
    # type 0's own policy is worse with it than policy 1: PLASTIC takes 0, this takes 1
    values = torch.tensor([[0.30, 0.2], [0.45, 0.6]])
    plastic, returns = make_selector("plastic", 2, 10), _returns(values)
    for selector in (plastic, returns):
        selector.start_trials(torch.tensor([0]))
        for _ in range(30):
            selector.observe(torch.tensor([[0.9, 0.1]]), torch.tensor([True]))
    assert returns.belief[0, 0] > 0.9
    assert plastic.choose().item() == 0 and returns.choose().item() == 1


def test_plastic_returns_never_uses_an_entry_its_library_lacks_and_needs_its_values():
    values = torch.tensor([[0.9, 0.9, 0.9], [0.1, 0.2, 0.3], [0.2, 0.1, 0.3]])
    selector = make_selector("plastic_returns", 3, 10, values=values)
    allowed = torch.tensor([[False, True, True]])  # policy 0 would be best for every type
    selector.start_trials(torch.tensor([0]), allowed)
    for scored in (True, False, True):
        assert selector.choose().item() != 0
        selector.end_episode(torch.tensor([scored]))
    assert selector.belief[0, 0] == 0
    assert SELECTORS["plastic_returns"].uses_cross_play
    assert not SELECTORS["plastic"].uses_cross_play
    with pytest.raises(ValueError, match="crossplay"):
        make_selector("plastic_returns", 3, 10)
    with pytest.raises(ValueError, match="values must be"):
        make_selector("plastic_returns", 3, 10, values=torch.ones(2, 2))
    with pytest.raises(ValueError, match="values must be"):
        make_selector("plastic_returns", 2, 10, values=torch.tensor([[1.5, 0.0], [0.0, 0.0]]))


def test_plastic_expected_acts_as_plastic_returns_but_keeps_plastic_s_beliefs():
    # type 0's own policy is worse with it than policy 1 (as above); no goal moves the beliefs
    values = torch.tensor([[0.30, 0.2], [0.45, 0.6]])
    plastic, returns = make_selector("plastic", 2, 10), _returns(values)
    expected = make_selector("plastic_expected", 2, 10, values=values)
    assert SELECTORS["plastic_expected"].uses_cross_play
    gen = torch.Generator().manual_seed(5)
    for selector in (plastic, returns, expected):
        selector.start_trials(torch.tensor([0, 1]))
    for episode in range(3):
        for _ in range(5):
            p, mask = torch.rand(2, 2, generator=gen), torch.rand(2, generator=gen) < 0.8
            for selector in (plastic, returns, expected):
                selector.observe(p, mask)
        scored = torch.tensor([episode % 2 == 0, True])
        for selector in (plastic, returns, expected):
            selector.end_episode(scored)
        assert torch.allclose(expected.belief, plastic.belief)  # the goals do not move them
        assert not torch.allclose(returns.belief, plastic.belief)  # they move plastic_returns'
        # it acts for the highest expected return under PLASTIC's beliefs
        by_hand = (plastic.belief @ values.T).argmax(dim=1)
        assert torch.equal(expected.choose(), by_hand)
