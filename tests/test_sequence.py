"""The sequence model: teacher forcing is BC's cross-entropy, exposure bias, DAgger, bad input."""

import numpy as np
import pytest
import torch

from ilcourse.algos import sequence as sq
from ilcourse.envs.language import UNLABELLED, PreferenceTask, RunningSum


@pytest.fixture(scope="module")
def task():
    return RunningSum(length=8, modulus=3)


def test_running_sum_expert_and_oracle(task):
    prompts = np.array([[1, 2, 0, 1, 1, 2, 0, 0]])
    expert = task.expert_replies(prompts)
    assert expert.tolist() == [[1, 0, 0, 1, 2, 1, 1, 1]]
    wrong = expert.copy()
    wrong[0, 2] = 2  # one mistake at turn 2
    errors = task.errors(prompts, wrong)
    assert errors.tolist() == [[False, False, True, False, False, False, False, False]]
    # the oracle labels every prefix with the true total, even after the mistake
    assert np.array_equal(task.oracle(prompts, wrong), expert)
    # the on-track oracle labels up to and including the wrong turn, then abstains
    on_track = task.oracle(prompts, wrong, labels_off_track=False)
    assert on_track[0, :3].tolist() == expert[0, :3].tolist()
    assert (on_track[0, 3:] == UNLABELLED).all()


def test_turn_tokens_carry_previous_reply(task):
    prompts = np.array([[1, 2, 0, 1, 1, 2, 0, 0]])
    tokens = task.turn_tokens(prompts, task.expert_replies(prompts))
    M = task.modulus
    assert tokens[0, 0] == 0 * M + 1                 # no previous reply, user digit 1
    assert tokens[0, 1] == (1 + 1) * M + 2           # previous reply 1, user digit 2
    assert tokens.max() < task.vocab_size


def test_teacher_forcing_is_bc_cross_entropy_exactly(task):
    """L_TF computed in one pass == bc.py's CategoricalPolicy.loss on the (prefix, next token) pairs,
    and so are the gradients."""
    prompts = task.sample_prompts(16, seed=3)
    rng = np.random.default_rng(0)
    replies = rng.integers(0, task.modulus, size=prompts.shape)     # arbitrary prefixes (DAgger-like)
    labels = task.oracle(prompts, replies, labels_off_track=False)  # with UNLABELLED holes
    tokens, targets = task.training_pairs(prompts, replies, labels)
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=16, seed=1)
    loss_tf = sq.teacher_forcing_loss(model, torch.as_tensor(tokens), torch.as_tensor(targets))
    grads_tf = torch.autograd.grad(loss_tf, list(model.parameters()))

    policy = sq.as_bc_policy(model, tokens.shape[1])
    data = sq.prefix_transitions(tokens, targets)
    assert len(data) == int((targets != UNLABELLED).sum())
    loss_bc = policy.loss(torch.as_tensor(data.obs), torch.as_tensor(data.acts))
    grads_bc = torch.autograd.grad(loss_bc, list(model.parameters()))
    assert abs(loss_tf.item() - loss_bc.item()) < 1e-6
    for a, b in zip(grads_tf, grads_bc):
        assert torch.allclose(a, b, atol=1e-6)
    # and the policy acts like the model: the argmax reply after each prefix
    acts = policy.act(data.obs[:5])
    logits = model.logits(torch.as_tensor(tokens))
    rows, cols = np.nonzero(targets != UNLABELLED)
    assert np.array_equal(acts, logits[rows[:5], cols[:5]].argmax(-1).numpy())


def test_teacher_forced_error_matches_sampling(task):
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=8, seed=0)  # untrained: errs
    prompts = task.sample_prompts(1, seed=0).repeat(4000, axis=0)
    eps = sq.teacher_forced_error(model, task, prompts[:1])[0, 0]
    replies = sq.generate(model, task, prompts, seed=1)
    assert abs(task.errors(prompts, replies)[:, 0].mean() - eps) < 0.03  # turn 1: same prefix


def test_exposure_bias_and_dagger_fix():
    """Fixed seeds and margins: BC's free-running error is several times its teacher-forced one and
    stays wrong after a mistake; DAgger (same labels, same steps) recovers."""
    task = RunningSum(length=12)
    prompts = task.sample_prompts(200, seed=999)
    bc_model, _ = sq.train_bc(task, n_conversations=300, n_steps=450, seed=0)
    dagger_model, hist = sq.train_dagger(task, n_expert=100, n_rounds=2, per_round=100, steps_per_round=150,
                                         typo_rate=0.02, seed=0)
    assert hist["n_labels"][-1] == 300 * 12
    tf = sq.teacher_forced_error(bc_model, task, prompts, typo_rate=0.02).mean()
    fr_bc = sq.free_running_errors(bc_model, task, prompts, typo_rate=0.02, seed=1)
    fr_dagger = sq.free_running_errors(dagger_model, task, prompts, typo_rate=0.02, seed=1)
    assert tf < 0.03
    assert fr_bc.mean() > 2.5 * tf
    after_bc, _ = sq.after_first_mistake(fr_bc, 3)
    after_dagger, _ = sq.after_first_mistake(fr_dagger, 3)
    assert after_bc.mean() > 0.6 and after_dagger.mean() < 0.4
    assert fr_dagger.mean() < 0.6 * fr_bc.mean()


def test_own_mistakes_compound_without_typos():
    """No injected typos: an under-trained SFT model's own first mistakes arrive at the teacher-forced
    rate and it stays wrong after them (the shortcut), so its free-running count is many times T eps."""
    task = RunningSum()
    prompts = task.sample_prompts(1000, seed=30_000)
    model, _ = sq.train_bc(task, n_conversations=50, n_steps=40, seed=0)
    eps = sq.teacher_forced_error(model, task, prompts)
    wrong = sq.free_running_errors(model, task, prompts, seed=0)
    assert 1e-3 < eps.mean() < 1e-2                                     # it errs, rarely, by itself
    assert wrong.sum(1).mean() > 5 * eps.sum(1).mean()
    after, count = sq.after_first_mistake(wrong, 4)
    assert count[0] >= 20 and np.nanmean(after) > 0.8


def test_after_first_mistake():
    errors = np.array([[0, 1, 1, 0, 1], [0, 0, 0, 0, 0], [1, 0, 0, 0, 0]], dtype=bool)
    rate, count = sq.after_first_mistake(errors, 3)
    assert count.tolist() == [2, 2, 2]
    assert rate.tolist() == [0.5, 0.0, 0.5]


def test_bad_input(task):
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=8)
    with pytest.raises(ValueError, match="tokens"):  # an id outside the vocabulary
        sq.train(np.array([[0, task.vocab_size]]), np.array([[0, 0]]), model=model, n_steps=1)
    with pytest.raises(ValueError, match="tokens"):  # empty sequences
        sq.train(np.zeros((3, 0), dtype=int), np.zeros((3, 0), dtype=int), model=model, n_steps=1)
    with pytest.raises(ValueError, match="targets"):
        sq.train(np.array([[0, 1]]), np.array([[0, task.n_actions]]), model=model, n_steps=1)
    with pytest.raises(ValueError, match="targets"):
        sq.train(np.array([[0, 1]]), np.array([[UNLABELLED, UNLABELLED]]), model=model, n_steps=1)
    with pytest.raises(ValueError, match="prompts"):
        sq.generate(model, task, np.array([[0, 5]]))
    with pytest.raises(ValueError, match="replies"):
        task.errors(np.zeros((1, 8), dtype=int), np.full((1, 8), -2))
    with pytest.raises(ValueError, match="typo_rate"):
        sq.generate(model, task, np.zeros((1, 8), dtype=int), typo_rate=1.5)
    with pytest.raises(ValueError, match="replies"):  # a reply id outside the reply alphabet
        task.oracle(np.zeros((1, 8), dtype=int), np.full((1, 8), task.modulus))
    with pytest.raises(ValueError, match="typo_rate"):
        sq.teacher_forced_error(model, task, np.zeros((1, 8), dtype=int), typo_rate=-0.1)
    with pytest.raises(ValueError, match="n_steps"):
        sq.train(np.array([[0, 1]]), np.array([[0, 1]]), model=model, n_steps=0)
    with pytest.raises(ValueError, match="sequences"):
        PreferenceTask().gold_reward(np.array([[0, 1, 2, 3, 4, 0]]))
    with pytest.raises(TypeError, match="task"):
        sq.generate(model, PreferenceTask(), np.zeros((1, 8), dtype=int))


def test_inject_typos_and_the_noisy_sft_control(task):
    prompts = task.sample_prompts(400, seed=3)
    expert = task.expert_replies(prompts)
    noisy = sq.inject_typos(task, prompts, expert, 0.2, seed=0)
    wrong = noisy != expert
    assert abs(wrong.mean() - 0.2) < 0.02  # the typo rate
    shifts = ((noisy - expert) % task.modulus)[wrong]
    assert set(np.unique(shifts)) == set(range(1, task.modulus))  # every wrong digit occurs
    one_kind = sq.inject_typos(task, prompts, expert, 0.2, seed=0, typo_shift=1)
    assert np.all(((one_kind - expert) % task.modulus)[one_kind != expert] == 1)
    assert np.array_equal(sq.inject_typos(task, prompts, expert, 0.0), expert)
    # generate's typos of one kind: every typo is the true total + shift
    model = sq.SequenceModel(task.vocab_size, task.n_actions, hidden=8, seed=0)
    replies = sq.generate(model, task, prompts[:50], typo_rate=1.0, typo_shift=2, seed=0)
    assert np.array_equal(replies, (task.expert_replies(prompts[:50]) + 2) % task.modulus)
    # the control trains on off-track prefixes labelled with the true totals
    clean, _ = sq.train_bc(task, n_conversations=20, n_steps=2, seed=0)
    same, _ = sq.train_bc(task, n_conversations=20, n_steps=2, typo_rate=0.0, seed=0)
    for p, q in zip(clean.parameters(), same.parameters()):
        assert torch.equal(p, q)  # typo_rate 0 is plain SFT, bit for bit (same data, same seed)
    with pytest.raises(ValueError, match="typo_shift"):
        sq.inject_typos(task, prompts, expert, 0.1, typo_shift=task.modulus)
    with pytest.raises(ValueError, match="typo_rate"):
        sq.train_bc(task, n_conversations=5, n_steps=1, typo_rate=1.5)
