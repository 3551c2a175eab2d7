"""RLHF: Bradley-Terry loss, reward model, the KL-regularised optimum, best-of-n, bad input."""

import copy

import numpy as np
import pytest
import torch

from ilcourse.algos import rlhf
from ilcourse.algos import sequence as sq
from ilcourse.envs.language import PreferenceTask


@pytest.fixture(scope="module")
def small():
    task = PreferenceTask(length=4, n_words=3, word_value=(1.0, 0.3, 0.0))
    seqs = task.all_sequences()
    return task, seqs, task.demonstrator_log_probs(seqs)


def test_bradley_terry_loss_values_and_convention():
    ra, rb = torch.tensor([2.0, 0.0]), torch.tensor([0.0, 0.0])
    z = torch.tensor([1, 0])
    expected = -(np.log(1 / (1 + np.exp(-2.0))) + np.log(0.5)) / 2
    assert abs(rlhf.bradley_terry_loss(ra, rb, z).item() - expected) < 1e-6
    # swapping the pair and the label leaves it unchanged; a large difference stays finite
    assert torch.allclose(rlhf.bradley_terry_loss(rb, ra, 1 - z), rlhf.bradley_terry_loss(ra, rb, z))
    big = rlhf.bradley_terry_loss(torch.tensor([0.0]), torch.tensor([200.0]), torch.tensor([1]))
    assert torch.isfinite(big) and abs(big.item() - 200.0) < 1e-3


def test_demonstrator_and_enumeration(small):
    task, seqs, logp = small
    assert seqs.shape == (3**4, 4)
    assert abs(np.exp(logp).sum() - 1) < 1e-12
    demos = task.demonstrations(4000, seed=0)
    repeat_rate = (demos[:, 1:] == demos[:, :-1]).mean()
    assert abs(repeat_rate - task.demo_repeat_prob) < 0.01
    assert task.gold_reward(np.array([[0, 0, 1, 0]])).tolist() == [3.3 - 1.0]


def test_reward_model_learns_the_gold_order(small):
    task, seqs, logp = small
    train = rlhf.sample_preferences(task, logp, 3000, seed=0)
    test = rlhf.sample_preferences(task, logp, 2000, seed=1)
    rm, hist = rlhf.train_reward_model(task, train["a"], train["b"], train["a_preferred"],
                                       weight_decay=1e-4, n_steps=300)
    assert hist["loss"][-1] < hist["loss"][0]
    assert rlhf.preference_accuracy(rm, task, test["a"], test["b"]) > 0.9
    few = rlhf.sample_preferences(task, logp, 30, seed=0)
    rm_few, _ = rlhf.train_reward_model(task, few["a"], few["b"], few["a_preferred"], weight_decay=1e-2)
    assert rlhf.preference_accuracy(rm_few, task, test["a"], test["b"]) < \
        rlhf.preference_accuracy(rm, task, test["a"], test["b"])


def test_kl_regularised_optimum_is_the_argmax_of_the_objective(small):
    task, seqs, logp = small
    r = task.gold_reward(seqs)
    beta = 0.5
    opt = rlhf.kl_regularised_optimum(logp, r, beta)
    J = lambda lp: float(np.exp(lp) @ r) - beta * rlhf.kl_divergence(lp, logp)  # noqa: E731
    rng = np.random.default_rng(0)
    for _ in range(20):  # any perturbation of the optimum scores lower
        other = opt + 0.3 * rng.standard_normal(len(opt))
        other -= np.log(np.exp(other).sum())
        assert J(other) < J(opt)
    # closed form of the optimal value: beta log E_ref[exp(r / beta)]
    assert abs(J(opt) - beta * np.log(np.exp(logp) @ np.exp(r / beta))) < 1e-9
    # the path: proxy rises, KL rises as beta falls
    curve = rlhf.overoptimisation_curve(logp, r, r, np.geomspace(10, 0.01, 30))
    assert np.all(np.diff(curve["proxy"]) > -1e-9) and np.all(np.diff(curve["kl"]) > -1e-9)


def test_best_of_n_exact(small):
    task, seqs, logp = small
    r = task.gold_reward(seqs)
    assert np.allclose(np.exp(rlhf.best_of_n(logp, r, 1)), np.exp(logp))
    lp = rlhf.best_of_n(logp, r, 4)
    # Monte Carlo check of the exact distribution of E[r] under best-of-4
    rng = np.random.default_rng(0)
    draws = rng.choice(len(seqs), size=(20000, 4), p=np.exp(logp))
    mc = r[draws].max(1).mean()
    assert abs(np.exp(lp) @ r - mc) < 0.02
    kl = rlhf.kl_divergence(lp, logp)
    assert kl <= np.log(4) - 3 / 4 + 1e-9


def test_policy_optimisation_reaches_the_closed_form(small):
    task, seqs, logp = small
    demos = task.demonstrations(300, seed=0)
    tokens, targets = task.encode(demos)
    sft, _ = sq.train(tokens, targets, vocab_size=task.vocab_size, n_actions=task.n_actions, hidden=16,
                      n_steps=200, lr=0.01, seed=0)
    log_ref = rlhf.policy_log_probs(sft, task)
    r = task.gold_reward(seqs)
    beta = 0.5
    model, hist = rlhf.optimise_policy(copy.deepcopy(sft), task, r, beta=beta, n_steps=150, lr=0.02)
    target = rlhf.kl_regularised_optimum(log_ref, r, beta)
    assert rlhf.kl_divergence(rlhf.policy_log_probs(model, task), target) < 0.02
    assert hist["objective"][-1] > hist["objective"][0] + 0.2
    # REINFORCE with the KL-penalised reward improves the same objective
    model_rf, hist_rf = rlhf.optimise_policy(copy.deepcopy(sft), task, r, beta=beta, n_steps=100, lr=0.02,
                                             method="reinforce", n_samples=256, seed=0)
    assert hist_rf["objective"][-1] > hist_rf["objective"][0] + 0.1


def test_bad_input(small):
    task, seqs, logp = small
    with pytest.raises(ValueError, match="reward_b"):
        rlhf.bradley_terry_loss(torch.zeros(3), torch.zeros(2), torch.zeros(3))
    with pytest.raises(ValueError, match="a_preferred"):
        rlhf.bradley_terry_loss(torch.zeros(3), torch.zeros(3), torch.zeros(2))
    with pytest.raises(ValueError, match="b"):
        rlhf.train_reward_model(task, seqs[:3], seqs[:2], np.array([1, 0, 1]))
    with pytest.raises(ValueError, match="beta"):
        rlhf.kl_regularised_optimum(logp, task.gold_reward(seqs), -0.1)
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=4)
    with pytest.raises(ValueError, match="beta"):
        rlhf.optimise_policy(model, task, task.gold_reward(seqs), beta=-1.0)
    with pytest.raises(ValueError, match="n_samples"):
        rlhf.optimise_policy(model, task, task.gold_reward(seqs), method="reinforce", n_samples=0)
    with pytest.raises(ValueError, match="sequences"):  # word ids outside the vocabulary
        task.gold_reward(np.array([[0, 1, 2, 3]]))
    with pytest.raises(ValueError, match="sequences"):  # empty sequences
        task.gold_reward(np.zeros((2, 0), dtype=int))
    with pytest.raises(ValueError, match="a_preferred"):
        rlhf.train_reward_model(task, seqs[:2], seqs[:2], np.array([1, 2]))
    with pytest.raises(ValueError, match="n"):
        rlhf.best_of_n(logp, task.gold_reward(seqs), 0)


def test_dpo_in_the_reward_class_is_the_reward_model_and_pi_beta(small):
    task, seqs, logp = small
    pairs = rlhf.sample_preferences(task, logp, 300, seed=0)
    rm, _ = rlhf.train_reward_model(task, pairs["a"], pairs["b"], pairs["a_preferred"], weight_decay=1e-2)
    for beta in (0.2, 1.0):
        lp = rlhf.dpo_log_linear(task, logp, pairs["a"], pairs["b"], pairs["a_preferred"], beta=beta,
                                 weight_decay=1e-2)
        assert abs(np.exp(lp).sum() - 1) < 1e-9
        assert rlhf.kl_divergence(lp, rlhf.kl_regularised_optimum(logp, rm(seqs), beta)) < 1e-6
    # the loss is Bradley-Terry on beta log(pi / pi_ref): a shift of log pi common to a pair cancels
    la, lb = torch.tensor([-1.0, -2.0]), torch.tensor([-3.0, -0.5])
    ra, rb = torch.tensor([-2.0]), torch.tensor([-1.0])
    z = torch.tensor([1, 0])
    value = rlhf.dpo_loss(la, lb, ra.expand(2), rb.expand(2), z, 0.5)
    assert torch.allclose(value, rlhf.dpo_loss(la + 7.0, lb + 7.0, ra.expand(2), rb.expand(2), z, 0.5))
    assert torch.allclose(value, rlhf.bradley_terry_loss(0.5 * (la - ra), 0.5 * (lb - rb), z))
    with pytest.raises(ValueError, match="beta"):
        rlhf.dpo_loss(la, lb, ra.expand(2), rb.expand(2), z, 0.0)


def test_train_dpo_lowers_its_loss_and_iterated_rlhf_rounds(small):
    task, seqs, logp = small
    tokens, targets = task.encode(task.demonstrations(200, seed=0))
    sft, _ = sq.train(tokens, targets, vocab_size=task.vocab_size, n_actions=task.n_actions, hidden=8,
                      n_steps=50, seed=0)
    log_ref = rlhf.policy_log_probs(sft, task)
    pairs = rlhf.sample_preferences(task, log_ref, 200, seed=0)
    model, hist = rlhf.train_dpo(copy.deepcopy(sft), task, pairs["a"], pairs["b"], pairs["a_preferred"],
                                 beta=0.5, n_steps=30, lr=0.01)
    assert abs(hist["loss"][0] - np.log(2)) < 1e-5  # at the reference the implicit rewards are all 0
    assert hist["loss"][-1] < hist["loss"][0] - 0.05
    rounds = rlhf.iterated_rlhf(task, log_ref, n_rounds=3, per_round=40, beta=0.3, seed=0)
    assert [r["n_pairs"] for r in rounds] == [40, 80, 120]
    for r in rounds:
        assert np.allclose(r["log_pi"], rlhf.kl_regularised_optimum(log_ref, r["proxy"], 0.3))
    with pytest.raises(ValueError, match="per_round"):
        rlhf.iterated_rlhf(task, log_ref, n_rounds=2, per_round=0, beta=0.3)


def test_reinforce_gradient_is_unbiased(small):
    task, seqs, logp = small
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=8, seed=0)
    r = task.gold_reward(seqs)
    exact, draws = rlhf.gradient_estimates(model, task, r, beta=0.3, n_samples=32, n_draws=200, seed=0)
    single = np.linalg.norm(draws - exact, axis=1).mean()
    assert single > 0.1 * np.linalg.norm(exact)  # one estimate is noisy
    # the mean of 200 unbiased draws is within a few standard errors of the exact gradient
    assert np.linalg.norm(draws.mean(0) - exact) < 4 * single / np.sqrt(200)


def test_reward_models_fitted_together_match_separate_fits(small):
    task, seqs, logp = small
    datasets = [tuple(rlhf.sample_preferences(task, logp, n, seed=s)[k] for k in ("a", "b", "a_preferred"))
                for s, n in [(0, 40), (1, 300)]]
    together, hist = rlhf.train_reward_models(task, datasets, weight_decay=[1e-2, 1e-3])
    assert hist["loss"][-1] < hist["loss"][0]
    for (a, b, z), wd, rm in zip(datasets, [1e-2, 1e-3], together):
        alone, _ = rlhf.train_reward_model(task, a, b, z, weight_decay=wd)
        assert np.allclose(rm(seqs), alone(seqs), atol=1e-5)
        # the fit is what its name says: the Bradley-Terry loss + L2 of the fitted weights is near stationary
        w = torch.tensor(rm.weights, requires_grad=True)
        phi_a, phi_b = (torch.as_tensor(rlhf.features(task, x)) for x in (a, b))
        loss = rlhf.bradley_terry_loss(phi_a @ w, phi_b @ w, torch.as_tensor(z)) + wd * (w**2).sum()
        (grad,) = torch.autograd.grad(loss, w)
        assert grad.abs().max() < 1e-2
    assert np.array_equal(rlhf.reply_index(task, seqs), np.arange(len(seqs)))
    with pytest.raises(ValueError, match="weight_decay"):
        rlhf.train_reward_models(task, datasets, weight_decay=-1.0)


def test_batched_paths_match_one_at_a_time(small):
    task, seqs, logp = small
    rewards = np.stack([task.gold_reward(seqs), np.random.default_rng(0).normal(size=len(seqs))])
    both = rlhf.softmax_gradient_path(logp, rewards, task.gold_reward(seqs), lr=0.5, n_steps=30)
    for j, r in enumerate(rewards):
        one = rlhf.softmax_gradient_path(logp, r, task.gold_reward(seqs), lr=0.5, n_steps=30)
        for key in ("kl", "proxy", "gold"):
            assert both[key].shape == (2, 31) and np.allclose(both[key][j], one[key], atol=1e-10)
    lockstep = rlhf.iterated_rlhf(task, logp, n_rounds=2, per_round=30, beta=0.3, seed=[0, 5])
    for s, rounds in zip([0, 5], lockstep):
        alone = rlhf.iterated_rlhf(task, logp, n_rounds=2, per_round=30, beta=0.3, seed=s)
        assert [r["n_pairs"] for r in rounds] == [30, 60]
        assert all(np.allclose(x["proxy"], y["proxy"], atol=1e-5) for x, y in zip(rounds, alone))
