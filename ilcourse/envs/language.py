"""Two toy language tasks for notebook 08 (behaviour cloning as supervised fine-tuning, and RLHF).

Both are small enough to train a language model on from scratch on a laptop CPU in seconds, and
both have what a real language task lacks: a ground truth we can query anywhere.

``RunningSum``: a dialogue with an expert that can be asked at ANY prefix
-----------------------------------------------------------------------------
A user says a digit, the assistant answers with the running total modulo ``modulus``; then the
user says the next digit, and so on for ``length`` turns::

    user:  +2   +4   +1   +3          prompt   x_1 .. x_T   (digits in 0 .. modulus-1)
    reply:  2    1    2    0          replies  y_t = (x_1 + ... + x_t) mod modulus  (modulus 5)

The model reads one token per turn, its own previous reply together with the user's new digit
(``turn_tokens``), and writes the reply. The **oracle** knows the prompt, so it
can say what the right reply is after any prefix, including one where the model has already said
something wrong: the right reply at turn t is always the true total y_t. That is the expert DAgger
needs. It is also what makes a mistake compound here: a model that learned the shortcut "new
total = my last answer + the new digit" is exactly right on the expert's prefixes, and wrong at
every turn after its own first mistake (the cliff of notebook 03, in a sequence).

Two knobs separate the two shifts that the lecture's "degrades on novel prompts" runs together:

- the **prompt distribution**: ``sample_prompts(..., shifted=False)`` draws the user's digits from
  ``digit_probs`` (skewed: some digits are rare), ``shifted=True`` from ``shifted_digit_probs``
  (the rare ones become common). This changes which prefixes the model sees even when it makes
  no mistake at all;
- **exposure bias**: the model's own replies in the prefix (``errors`` marks the wrong ones).

``oracle(prompts, replies, labels_off_track=False)`` is an expert that can only label prefixes that
are still on the expert's track (no wrong reply so far): it returns ``UNLABELLED`` (-1) elsewhere.
It is the labeller of an open-ended task, who can say what comes next in a good answer but not how
to continue a bad one; with it DAgger gets no label that behaviour cloning did not have.

``PreferenceTask``: a hidden gold reward over a sequence space small enough to enumerate
--------------------------------------------------------------------------------------------
Replies are ``length`` words from ``n_words`` words (4^6 = 4096 replies by default), so every
expectation under a policy is an exact sum. A demonstrator (a Markov chain that rarely repeats a
word) writes the SFT data. The gold reward, hidden from the learner, is what a rater likes::

    r*(y) = sum_t word_value[y_t]  -  repeat_penalty * #{t : y_t = y_{t-1}}

good words are worth more, and saying the same word twice in a row is bad. The demonstrator seldom
repeats, so preference data drawn from the SFT model holds few repeats, and a reward model trained on
it learns the penalty only as fast as the comparisons show it: the hole that RLHF's optimiser finds.
"""

from __future__ import annotations

import itertools

import numpy as np

from ilcourse.utils import check_int

UNLABELLED = -1  # the oracle's answer where it cannot label a prefix (and the loss's ignore index)




def _check_probs(name: str, probs, size: int) -> np.ndarray:
    p = np.asarray(probs, dtype=np.float64)
    if p.shape != (size,) or not np.all(np.isfinite(p)) or np.any(p < 0) or abs(p.sum() - 1) > 1e-9:
        raise ValueError(f"{name} must be {size} non-negative probabilities summing to 1, got {probs!r}")
    return p


def check_tokens(name: str, tokens, vocab_size: int, ndim: int = 2) -> np.ndarray:
    """``tokens`` as an int64 array of shape (N, L) with N, L >= 1 and ids in [0, vocab_size)."""
    arr = np.asarray(tokens)
    if arr.ndim != ndim or arr.size == 0 or 0 in arr.shape:
        raise ValueError(f"{name} must be a non-empty integer array with {ndim} axes "
                         f"(sequences, positions), got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must hold integer token ids, got dtype {arr.dtype}")
    if arr.min() < 0 or arr.max() >= vocab_size:
        bad = arr[(arr < 0) | (arr >= vocab_size)][0]
        raise ValueError(f"{name} must hold token ids in [0, {vocab_size}), got {int(bad)}")
    return arr.astype(np.int64)


class RunningSum:
    """The running-total dialogue (see the module docstring).

    Args:
        length: T, the number of turns (user digit + reply) in a conversation.
        modulus: M, digits and totals are in 0 .. M-1.
        digit_probs: the training prompt distribution of a user digit (i.i.d. per turn).
        shifted_digit_probs: the shifted prompt distribution (default: ``digit_probs`` reversed).

    Input token ids: (previous reply + 1) * M + user digit, ``vocab_size = (M + 1) * M``; the
    model's output alphabet is the M reply digits (``n_actions``).
    """

    def __init__(self, length: int = 20, modulus: int = 3, digit_probs=(0.6, 0.3, 0.1),
                 shifted_digit_probs=None):
        self.length = check_int("length", length, low=1)
        self.modulus = check_int("modulus", modulus, low=2)
        self.digit_probs = _check_probs("digit_probs", digit_probs, self.modulus)
        shifted = self.digit_probs[::-1] if shifted_digit_probs is None else shifted_digit_probs
        self.shifted_digit_probs = _check_probs("shifted_digit_probs", shifted, self.modulus)
        self.vocab_size = (self.modulus + 1) * self.modulus
        self.n_actions = self.modulus

    # -- prompts and the expert ------------------------------------------------------------
    def sample_prompts(self, n: int, seed: int = 0, shifted: bool = False) -> np.ndarray:
        """n prompts (the user's digits), shape (n, length); ``shifted`` uses the other distribution."""
        n = check_int("n", n, low=1)
        probs = self.shifted_digit_probs if shifted else self.digit_probs
        return np.random.default_rng(seed).choice(self.modulus, size=(n, self.length), p=probs)

    def check_prompts(self, prompts) -> np.ndarray:
        return check_tokens("prompts", prompts, self.modulus)

    def check_replies(self, replies, prompts: np.ndarray) -> np.ndarray:
        replies = check_tokens("replies", replies, self.modulus)
        if replies.shape[0] != prompts.shape[0] or replies.shape[1] > prompts.shape[1]:
            raise ValueError(f"replies must have shape ({prompts.shape[0]}, <= {prompts.shape[1]}) "
                             f"to match prompts, got {replies.shape}")
        return replies

    def expert_replies(self, prompts) -> np.ndarray:
        """pi_expert's replies: the true running totals y_t = (x_1 + ... + x_t) mod M."""
        prompts = self.check_prompts(prompts)
        return np.cumsum(prompts, axis=1) % self.modulus

    def errors(self, prompts, replies) -> np.ndarray:
        """Bool (n, t): reply t differs from the oracle's label at its prefix (the 0-1 loss)."""
        prompts = self.check_prompts(prompts)
        replies = self.check_replies(replies, prompts)
        return replies != self.expert_replies(prompts)[:, : replies.shape[1]]

    def oracle(self, prompts, replies, labels_off_track: bool = True) -> np.ndarray:
        """The expert's label for the reply at every turn of the conversations (prompts, replies).

        The label at turn t is the reply the expert would give after the prefix
        ``x_1, y_1, ..., x_{t-1}, y_{t-1}, x_t`` whatever y_1 .. y_{t-1} were: the true total y_t.
        With ``labels_off_track=False`` the oracle labels a turn only if every earlier reply was
        right, and returns ``UNLABELLED`` after the first mistake.
        """
        prompts = self.check_prompts(prompts)
        replies = self.check_replies(replies, prompts)  # the labels ignore them, but they must be replies
        labels = self.expert_replies(prompts)[:, : replies.shape[1]].copy()
        if not labels_off_track:
            wrong = self.errors(prompts, replies)
            off_track = np.cumsum(wrong, axis=1) - wrong > 0  # a mistake strictly before turn t
            labels[off_track] = UNLABELLED
        return labels

    # -- the token stream ------------------------------------------------------------------
    def turn_tokens(self, prompts, replies) -> np.ndarray:
        """The model's input tokens, one per turn, (n, T): token t carries the assistant's previous
        reply y_{t-1} (``none`` at t = 1) and the user's new digit x_t, id = (y_{t-1} + 1) * M + x_t.

        (One token per turn keeps the sequences short, so the GRU trains in about a second; the model
        still reads its own previous reply, which is all that exposure bias needs.)
        """
        prompts = self.check_prompts(prompts)
        replies = self.check_replies(replies, prompts)
        n, T = prompts.shape
        if replies.shape[1] < T - 1:
            raise ValueError(f"replies must cover at least the first {T - 1} turns, got {replies.shape[1]}")
        previous = np.concatenate([np.full((n, 1), -1), replies[:, : T - 1]], axis=1)
        return (previous + 1) * self.modulus + prompts

    def training_pairs(self, prompts, replies, labels) -> tuple[np.ndarray, np.ndarray]:
        """``(tokens, targets)`` for the sequence model: ``targets[n, t]`` is the label of the reply
        predicted after ``tokens[n, :t+1]`` (``UNLABELLED``: no loss there).

        Teacher forcing: replies = labels = the expert's. DAgger: replies = the model's own, labels
        = the oracle's at those prefixes.
        """
        tokens = self.turn_tokens(prompts, replies)
        labels = np.asarray(labels, dtype=np.int64)
        if labels.shape != tokens.shape:
            raise ValueError(f"labels must have shape {tokens.shape}, got {labels.shape}")
        return tokens, labels.copy()


class PreferenceTask:
    """Replies of ``length`` words over ``n_words`` words, with a hidden gold reward (module docstring).

    Args:
        length, n_words: the sequence space has n_words ** length replies (enumerated exactly).
        word_value: the gold value of each word (one word is clearly the best; None: evenly spaced).
        repeat_penalty: the gold cost of saying a word twice in a row.
        demo_repeat_prob: how often the demonstrator repeats the previous word.
        demo_word_probs: the demonstrator's word frequencies (default uniform).
    """

    def __init__(self, length: int = 6, n_words: int = 4, word_value=(1.0, 0.3, 0.2, 0.0),
                 repeat_penalty: float = 1.0, demo_repeat_prob: float = 0.02, demo_word_probs=None):
        self.length = check_int("length", length, low=1)
        self.n_words = check_int("n_words", n_words, low=2)
        if self.n_words**self.length > 200_000:
            raise ValueError(f"n_words ** length must be <= 200000 (it is enumerated), got "
                             f"{self.n_words}**{self.length}")
        if word_value is None:
            word_value = np.linspace(1.0, 0.0, self.n_words)
        elif len(word_value) != self.n_words:
            raise ValueError(f"word_value must have n_words = {self.n_words} entries, got {len(word_value)}")
        self.word_value = np.asarray(word_value, dtype=np.float64)
        if self.word_value.shape != (self.n_words,) or not np.all(np.isfinite(self.word_value)):
            raise ValueError(f"word_value must be {self.n_words} finite numbers, got {word_value!r}")
        if not np.isfinite(repeat_penalty):
            raise ValueError(f"repeat_penalty must be finite, got {repeat_penalty!r}")
        self.repeat_penalty = float(repeat_penalty)
        if not 0.0 <= demo_repeat_prob < 1.0:
            raise ValueError(f"demo_repeat_prob must be in [0, 1), got {demo_repeat_prob!r}")
        self.demo_repeat_prob = float(demo_repeat_prob)
        probs = np.full(self.n_words, 1.0 / self.n_words) if demo_word_probs is None else demo_word_probs
        self.demo_word_probs = _check_probs("demo_word_probs", probs, self.n_words)
        self.BOS = self.n_words  # input token ids: words 0 .. n_words-1, then BOS
        self.vocab_size = self.n_words + 1
        self.n_actions = self.n_words

    def all_sequences(self) -> np.ndarray:
        """Every reply, shape (n_words ** length, length), in lexicographic order."""
        return np.array(list(itertools.product(range(self.n_words), repeat=self.length)), dtype=np.int64)

    def check_sequences(self, sequences) -> np.ndarray:
        seqs = check_tokens("sequences", sequences, self.n_words)
        if seqs.shape[1] != self.length:
            raise ValueError(f"sequences must have {self.length} words each, got shape {seqs.shape}")
        return seqs

    def gold_reward(self, sequences) -> np.ndarray:
        """r*(y) = sum_t word_value[y_t] - repeat_penalty * (number of adjacent repeats)."""
        seqs = self.check_sequences(sequences)
        repeats = (seqs[:, 1:] == seqs[:, :-1]).sum(1)
        return self.word_value[seqs].sum(1) - self.repeat_penalty * repeats

    def demonstrator_log_probs(self, sequences) -> np.ndarray:
        """log pi_demo(y): the first word from demo_word_probs; then repeat the last word with
        probability demo_repeat_prob, else a different word in proportion to demo_word_probs."""
        seqs = self.check_sequences(sequences)
        p = self.demo_word_probs
        logp = np.log(p[seqs[:, 0]])
        for t in range(1, self.length):
            prev, cur = seqs[:, t - 1], seqs[:, t]
            other = (1 - self.demo_repeat_prob) * p[cur] / (1 - p[prev])
            logp += np.log(np.where(cur == prev, self.demo_repeat_prob, other))
        return logp

    def demonstrations(self, n: int, seed: int = 0) -> np.ndarray:
        """n replies written by the demonstrator (the SFT data), shape (n, length)."""
        n = check_int("n", n, low=1)
        rng = np.random.default_rng(seed)
        seqs = np.empty((n, self.length), dtype=np.int64)
        seqs[:, 0] = rng.choice(self.n_words, size=n, p=self.demo_word_probs)
        for t in range(1, self.length):
            for i in range(n):
                prev = seqs[i, t - 1]
                q = (1 - self.demo_repeat_prob) * self.demo_word_probs / (1 - self.demo_word_probs[prev])
                q[prev] = self.demo_repeat_prob
                seqs[i, t] = rng.choice(self.n_words, p=q / q.sum())
        return seqs

    def encode(self, sequences) -> tuple[np.ndarray, np.ndarray]:
        """``(tokens, targets)`` for the sequence model: tokens = BOS y_1 .. y_{L-1}, targets = y."""
        seqs = self.check_sequences(sequences)
        tokens = np.concatenate([np.full((len(seqs), 1), self.BOS), seqs[:, :-1]], axis=1)
        return tokens, seqs.copy()
