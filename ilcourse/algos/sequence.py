"""Behaviour cloning for sequences: a tiny causal language model, teacher forcing, DAgger.

Supervised fine-tuning (SFT) of a language model IS behaviour cloning. The state is the prefix
s_t = (w_1, ..., w_t) read so far, the action is the next token a_t, the expert's demonstrations
give (prefix, next token) pairs, and the loss is the cross-entropy of ``bc.py`` with a
``CategoricalPolicy``:

    L_TF(theta) = - (1 / |D|) sum_{(s, a) in D} log pi_theta(a | s)                       (1)

Teacher forcing is just the efficient way to evaluate (1): feed the expert's whole sequence once
and read the prediction at every position, because a causal model's output at position t depends
on tokens 1..t only. ``as_bc_policy`` wraps the model as a ``CategoricalPolicy`` on padded
prefixes, and the tests check that its ``loss`` is (1) to float precision, gradients included.

Free-running generation feeds the model its OWN tokens. After its first wrong token it reads
prefixes no demonstration contains: that is exposure bias (Ranzato et al. 2016, "Sequence level
training with recurrent neural networks", ICLR), the covariate shift of notebook 03 with the
prefix as the state. The fixes are those of notebook 04:

- **DAgger for sequences** (``train_dagger``; Ross, Gordon & Bagnell 2011): generate with the current
  model, ask the oracle for the right next token at every prefix the model produced, aggregate,
  retrain. It needs an oracle that can label ANY prefix (``RunningSum.oracle``).
- **Scheduled sampling** (Bengio et al. 2015, NeurIPS) is DAgger's heuristic cousin without an
  oracle: during teacher forcing, feed the model's own sampled token instead of the expert's with
  a probability that grows over training, but keep the demonstration's next token as the target.
  In the running-sum task that target happens to be the oracle's label; in free text, after the
  model's own deviation, the demonstration's next token is in general not the right continuation
  of the new prefix, which is why it is a heuristic and DAgger (which asks) a reduction.

Model: tokens -> embedding -> one GRU layer -> a linear head over the ``n_actions`` output tokens.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from ilcourse.data import Transitions
from ilcourse.envs.language import UNLABELLED, RunningSum, check_tokens
from ilcourse.policies import CategoricalPolicy


class SequenceModel(nn.Module):
    """pi_theta(a_t | w_1..w_t): a causal GRU language model.

    Args:
        vocab_size: number of input token ids (the model reads ids 0 .. vocab_size-1).
        n_actions: number of output tokens (the reply alphabet).
        hidden: GRU width; embed: embedding width; seed: the initial weights.
    """

    def __init__(self, vocab_size: int, n_actions: int, hidden: int = 64, embed: int = 16, seed: int = 0):
        super().__init__()
        for name, value in [("vocab_size", vocab_size), ("n_actions", n_actions), ("hidden", hidden),
                            ("embed", embed)]:
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        self.vocab_size, self.n_actions = int(vocab_size), int(n_actions)
        torch.manual_seed(seed)
        self.embedding = nn.Embedding(self.vocab_size, embed)
        self.gru = nn.GRU(embed, hidden, batch_first=True)
        self.head = nn.Linear(hidden, self.n_actions)

    def forward(self, tokens: torch.Tensor, h: torch.Tensor | None = None):
        """logits (N, L, n_actions): logits[:, t] scores the next token after tokens[:, :t+1]."""
        out, h = self.gru(self.embedding(tokens), h)
        return self.head(out), h

    def logits(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.forward(tokens)[0]

    def sequence_log_prob(self, tokens: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """log pi_theta(y) = sum_t log pi_theta(y_t | prefix_t), (N,), every position labelled."""
        logp = self.logits(tokens).log_softmax(-1)
        return torch.gather(logp, 2, targets[..., None])[..., 0].sum(1)


def _check_targets(targets, tokens: np.ndarray, n_actions: int) -> np.ndarray:
    targets = np.asarray(targets)
    if targets.shape != tokens.shape or not np.issubdtype(targets.dtype, np.integer):
        raise ValueError(f"targets must be an integer array of the tokens' shape {tokens.shape}, "
                         f"got {targets.dtype} {targets.shape}")
    bad = (targets != UNLABELLED) & ((targets < 0) | (targets >= n_actions))
    if bad.any():
        raise ValueError(f"targets must be output token ids in [0, {n_actions}) or UNLABELLED "
                         f"({UNLABELLED}), got {int(targets[bad][0])}")
    if not (targets != UNLABELLED).any():
        raise ValueError("targets must hold at least one label, got none (all UNLABELLED)")
    return targets.astype(np.int64)


def teacher_forcing_loss(model: SequenceModel, tokens: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Equation (1): mean over labelled positions of -log pi_theta(target | prefix), one pass."""
    logits = model.logits(tokens)
    return nn.functional.cross_entropy(logits.reshape(-1, model.n_actions), targets.reshape(-1),
                                       ignore_index=UNLABELLED)


def train(tokens, targets, *, model: SequenceModel | None = None, vocab_size: int | None = None,
          n_actions: int | None = None, hidden: int = 32, n_steps: int = 600, batch_size: int = 32,
          lr: float = 1e-2, seed: int = 0, verbose: bool = False):
    """Teacher forcing: minimise (1) over (prefix, next token) pairs with minibatch Adam.

    Args:
        tokens: (N, L) input ids; targets: (N, L) output ids, ``UNLABELLED`` where no loss is taken.
        model: a model to keep training (DAgger's warm start); else a new one of ``hidden`` width.
        n_steps: a fixed budget of gradient steps (comparisons between datasets fix it).
    Returns:
        ``(model, history)`` with per-step lists ``step`` and ``loss``.
    """
    if model is None:
        if vocab_size is None or n_actions is None:
            raise ValueError("vocab_size and n_actions must be given when no model is")
        model = SequenceModel(vocab_size, n_actions, hidden=hidden, seed=seed)
    tokens_np = check_tokens("tokens", tokens, model.vocab_size)
    targets_np = _check_targets(targets, tokens_np, model.n_actions)
    for name, value in [("n_steps", n_steps), ("batch_size", batch_size)]:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    if not (isinstance(lr, (int, float)) and lr > 0):
        raise ValueError(f"lr must be a positive number, got {lr!r}")
    tokens_t, targets_t = torch.as_tensor(tokens_np), torch.as_tensor(targets_np)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    rng = torch.Generator().manual_seed(seed)
    history: dict[str, list[float]] = {"step": [], "loss": []}
    for step in tqdm(range(1, n_steps + 1), desc="teacher forcing", disable=not verbose):
        idx = torch.randint(len(tokens_t), (min(batch_size, len(tokens_t)),), generator=rng)
        loss = teacher_forcing_loss(model, tokens_t[idx], targets_t[idx])  # ALGO LOGIC: eq. (1)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        history["step"].append(step)
        history["loss"].append(loss.item())
    return model, history


# -- teacher forcing is behaviour cloning: the same loss through bc.py's CategoricalPolicy --------
class _PrefixNet(nn.Module):
    """obs = a prefix padded with -1 on the right (float, as policies take it) -> next-token logits."""

    def __init__(self, model: SequenceModel):
        super().__init__()
        self.model = model

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        lengths = (obs >= 0).sum(1)
        logits = self.model.logits(obs.clamp_min(0).long())  # padding is after the prefix: causal
        return logits[torch.arange(len(obs)), lengths - 1]


def prefix_transitions(tokens, targets) -> Transitions:
    """The BC dataset D = {(s, a)}: one row per labelled position, s = the prefix padded with -1."""
    tokens, targets = np.asarray(tokens), np.asarray(targets)
    rows, cols = np.nonzero(targets != UNLABELLED)
    obs = np.full((len(rows), tokens.shape[1]), -1.0, dtype=np.float32)
    for i, (n, j) in enumerate(zip(rows, cols)):
        obs[i, : j + 1] = tokens[n, : j + 1]
    return Transitions(obs, targets[rows, cols])


def as_bc_policy(model: SequenceModel, max_len: int) -> CategoricalPolicy:
    """The model as bc.py's CategoricalPolicy over prefixes of up to ``max_len`` tokens (shares weights)."""
    policy = CategoricalPolicy(max_len, model.n_actions, hidden=())
    # the normaliser stays the identity (mean 0, std 1); the policy only calls its net, so any module
    # mapping observations to logits fits where mlp() put an nn.Sequential
    policy.net = _PrefixNet(model)  # type: ignore[assignment]
    return policy


# -- the running-sum dialogue: free-running generation and the two error measurements -------------
def _check_task(task):
    if not isinstance(task, RunningSum):
        raise TypeError(f"task must be an ilcourse.envs.language.RunningSum, got {type(task).__name__}")


def _check_shift(typo_shift, task: RunningSum):
    if typo_shift is None:
        return None
    if not isinstance(typo_shift, (int, np.integer)) or isinstance(typo_shift, bool) or \
            not 1 <= typo_shift < task.modulus:
        raise ValueError(f"typo_shift must be None (any wrong digit) or an int in [1, {task.modulus}), "
                         f"got {typo_shift!r}")
    return int(typo_shift)


@torch.no_grad()
def generate(model: SequenceModel, task: RunningSum, prompts, greedy: bool = False, typo_rate: float = 0.0,
             seed: int = 0, typo_shift: int | None = None) -> np.ndarray:
    """Free-running replies (n, T): the reply at each turn is sampled (or its argmax with ``greedy``)
    and fed back in the next turn's token: the model conditions on its own outputs.

    ``typo_rate``: with this probability a reply is replaced by a uniformly drawn WRONG digit (a
    controlled per-token error, like sampling at a high temperature), so that first mistakes are
    frequent enough to measure what the model does after them. ``typo_shift = k`` makes every
    typo the same kind of mistake, the true total + k (mod M), instead of a uniformly drawn one.
    """
    if not 0.0 <= typo_rate <= 1.0:
        raise ValueError(f"typo_rate must be in [0, 1], got {typo_rate!r}")
    _check_task(task)
    typo_shift = _check_shift(typo_shift, task)
    prompts = task.check_prompts(prompts)
    n, T = prompts.shape
    gen = torch.Generator().manual_seed(seed)
    replies = np.empty((n, T), dtype=np.int64)
    previous, h = np.full(n, -1), None  # no reply before the first turn
    for t in range(T):
        token = (previous + 1) * task.modulus + prompts[:, t]  # as in task.turn_tokens
        logits, h = model(torch.as_tensor(token).reshape(n, 1), h)
        probs = logits[:, -1].softmax(-1)
        reply = (probs.argmax(-1) if greedy else torch.multinomial(probs, 1, generator=gen)[:, 0]).numpy()
        typo = torch.rand(n, generator=gen).numpy() < typo_rate
        shift = 1 + torch.randint(task.modulus - 1, (n,), generator=gen).numpy()  # never the model's reply
        if typo_shift is not None:
            shift = np.full(n, typo_shift)
        right = (np.cumsum(prompts[:, : t + 1], axis=1)[:, -1]) % task.modulus
        wrong_digit = (right + shift) % task.modulus  # a typo is a wrong total, whatever the model said
        replies[:, t] = previous = np.where(typo, wrong_digit, reply)
    return replies


@torch.no_grad()
def teacher_forced_error(model: SequenceModel, task: RunningSum, prompts,
                         typo_rate: float = 0.0) -> np.ndarray:
    """epsilon_t per prompt, (n, T): the exact probability that the reply at turn t is wrong on the
    EXPERT's prefix, typo_rate + (1 - typo_rate) (1 - pi_theta(y*_t | prefix)) (no sampling needed).

    (A typo is always a wrong digit, so the chance of a wrong reply is the typo's plus, without a typo,
    the model's own.) This is the epsilon_t of the bounds: P(any mistake in T) <= sum_t epsilon_t and
    E[# wrong in T] <= sum_t sum_{k<=t} epsilon_k, by coupling the free-running model with the expert
    until its first mistake."""
    if not 0.0 <= typo_rate <= 1.0:
        raise ValueError(f"typo_rate must be in [0, 1], got {typo_rate!r}")
    _check_task(task)
    prompts = task.check_prompts(prompts)
    expert = task.expert_replies(prompts)
    probs = model.logits(torch.as_tensor(task.turn_tokens(prompts, expert))).softmax(-1)  # (n, T, M)
    p_right = torch.gather(probs, 2, torch.as_tensor(expert)[..., None])[..., 0]
    return typo_rate + (1.0 - typo_rate) * (1.0 - p_right.numpy())


def free_running_errors(model: SequenceModel, task: RunningSum, prompts, typo_rate: float = 0.0,
                        seed: int = 0, typo_shift: int | None = None) -> np.ndarray:
    """Bool (n, T): the model's own sampled reply at turn t is not the oracle's label at its prefix."""
    return task.errors(prompts, generate(model, task, prompts, typo_rate=typo_rate, seed=seed,
                                         typo_shift=typo_shift))


def after_first_mistake(errors, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Error rate k = 1 .. max_lag turns after each conversation's first mistake.

    Returns ``(rate, count)``: rate[k-1] is the fraction of wrong replies k turns after the first
    wrong one, over the conversations long enough to have that turn; count[k-1] how many those are.
    """
    errors = np.asarray(errors, dtype=bool)
    n, T = errors.shape
    first = np.where(errors.any(1), errors.argmax(1), T)
    rate, count = np.full(max_lag, np.nan), np.zeros(max_lag, dtype=int)
    for k in range(1, max_lag + 1):
        rows = np.nonzero(first + k < T)[0]
        count[k - 1] = len(rows)
        if len(rows):
            rate[k - 1] = errors[rows, first[rows] + k].mean()
    return rate, count


# -- DAgger for sequences ---------------------------------------------------------------------------
def train_dagger(task: RunningSum, *, n_expert: int = 100, n_rounds: int = 3, per_round: int = 100,
                 steps_per_round: int = 120, labels_off_track: bool = True, typo_rate: float = 0.0,
                 typo_shift: int | None = None, hidden: int = 32, batch_size: int = 32, lr: float = 1e-2,
                 seed: int = 0, verbose: bool = False):
    """DAgger with the model's own generated prefixes (Ross, Gordon & Bagnell 2011, Alg. 3.1, beta = 0
    after the first round).

    Pseudocode::

        D <- teacher-forcing pairs of n_expert expert conversations;  pi <- train(D)
        for round = 1 .. n_rounds:
            prompts <- per_round fresh training prompts
            replies <- pi's free-running replies                  (the learner's own prefixes)
            labels  <- oracle(prompts, replies)                   (right reply at each prefix)
            D <- D + (those prefixes, labels);  pi <- keep training on D

    Each round trains ``steps_per_round`` gradient steps (warm start), so a BC baseline at equal
    labels gets (n_expert + n_rounds * per_round) expert conversations and
    (n_rounds + 1) * steps_per_round steps. ``labels_off_track=False`` uses the oracle that cannot
    label a prefix after the first wrong reply (question 5's failure of DAgger). ``typo_rate`` and
    ``typo_shift`` set the mistakes injected into the learner's rollouts (``generate``).

    Returns ``(model, history)``: per-round lists ``round``, ``n_labels`` (cumulative oracle labels),
    ``new_labels``, ``loss`` (last training loss), ``free_running_error`` (error rate of the
    replies generated in that round; NaN for round 0).
    """
    _check_task(task)
    for name, value in [("n_expert", n_expert), ("per_round", per_round)]:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    if not isinstance(n_rounds, (int, np.integer)) or isinstance(n_rounds, bool) or n_rounds < 0:
        raise ValueError(f"n_rounds must be an int >= 0, got {n_rounds!r}")
    prompts = task.sample_prompts(n_expert, seed=seed)
    tokens, targets = task.training_pairs(prompts, task.expert_replies(prompts), task.expert_replies(prompts))
    kwargs: dict = dict(n_steps=steps_per_round, batch_size=batch_size, lr=lr)
    model, h = train(tokens, targets, vocab_size=task.vocab_size, n_actions=task.n_actions, hidden=hidden,
                     seed=seed, **kwargs)
    n_labels = int((targets != UNLABELLED).sum())
    history = {"round": [0], "n_labels": [n_labels], "new_labels": [n_labels], "loss": [h["loss"][-1]],
               "free_running_error": [float("nan")]}
    for r in tqdm(range(1, n_rounds + 1), desc="dagger", disable=not verbose):
        # ALGO LOGIC: roll out the learner, label ITS prefixes with the oracle, aggregate, retrain
        new_prompts = task.sample_prompts(per_round, seed=seed * 1000 + r)
        replies = generate(model, task, new_prompts, typo_rate=typo_rate, seed=seed * 1000 + r,
                           typo_shift=typo_shift)
        labels = task.oracle(new_prompts, replies, labels_off_track=labels_off_track)
        new_tokens, new_targets = task.training_pairs(new_prompts, replies, labels)
        tokens, targets = np.concatenate([tokens, new_tokens]), np.concatenate([targets, new_targets])
        model, h = train(tokens, targets, model=model, seed=seed * 1000 + r, **kwargs)
        new = int((new_targets != UNLABELLED).sum())
        n_labels += new
        history["round"].append(r)
        history["n_labels"].append(n_labels)
        history["new_labels"].append(new)
        history["loss"].append(h["loss"][-1])
        history["free_running_error"].append(float(task.errors(new_prompts, replies).mean()))
    return model, history


def inject_typos(task: RunningSum, prompts, replies, typo_rate: float, seed: int = 0,
                 typo_shift: int | None = None) -> np.ndarray:
    """``replies`` with each one replaced, with probability ``typo_rate``, by a uniformly drawn WRONG
    total (the same kind of typo as ``generate``'s, drawn independently of the model); with
    ``typo_shift = k`` always by the true total + k (mod M)."""
    if not 0.0 <= typo_rate <= 1.0:
        raise ValueError(f"typo_rate must be in [0, 1], got {typo_rate!r}")
    _check_task(task)
    typo_shift = _check_shift(typo_shift, task)
    prompts = task.check_prompts(prompts)
    replies = task.check_replies(replies, prompts).copy()
    rng = np.random.default_rng(seed)
    typo = rng.random(replies.shape) < typo_rate
    shift = 1 + rng.integers(task.modulus - 1, size=replies.shape) if typo_shift is None else typo_shift
    right = task.expert_replies(prompts)[:, : replies.shape[1]]
    replies[typo] = ((right + shift) % task.modulus)[typo]
    return replies


def train_bc(task: RunningSum, *, n_conversations: int = 400, n_steps: int = 480,
             typo_rate: float = 0.0, typo_shift: int | None = None, hidden: int = 32,
             batch_size: int = 32, lr: float = 1e-2, seed: int = 0):
    """SFT / BC baseline: teacher forcing on n_conversations expert conversations (same prompt
    seeds as ``train_dagger``'s first round). Returns ``(model, history)``.

    ``typo_rate > 0`` is the off-policy control for DAgger: the expert's replies get typos
    (``inject_typos``), so some prefixes are off the expert's track, and every turn is labelled by
    the oracle (the true total, whatever the prefix says). No model is in the loop: the off-track
    prefixes come from the noise, not from the learner (noise injection into the demonstrations, as
    DART's, but with clean labels). ``typo_shift``: one kind of typo only (``inject_typos``).
    """
    _check_task(task)
    prompts = task.sample_prompts(n_conversations, seed=seed)
    expert = task.expert_replies(prompts)
    replies = (inject_typos(task, prompts, expert, typo_rate, seed=seed + 7919, typo_shift=typo_shift)
               if typo_rate else expert)
    tokens, targets = task.training_pairs(prompts, replies, task.oracle(prompts, replies))
    return train(tokens, targets, vocab_size=task.vocab_size, n_actions=task.n_actions, hidden=hidden,
                 n_steps=n_steps, batch_size=batch_size, lr=lr, seed=seed)

