"""The selectors: Algorithm 1's belief update on hand-made likelihoods, and the baselines."""

from __future__ import annotations

import pytest
import torch

from plastic_torch.selectors import (
    COMBINED,
    SELECTORS,
    FixedSelector,
    Selector,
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
