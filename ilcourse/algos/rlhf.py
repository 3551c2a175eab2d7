"""RLHF on a sequence space small enough to enumerate: preferences, a reward model, KL-regularised RL.

The pipeline (Christiano et al. 2017, "Deep RL from human preferences"; Ouyang et al. 2022,
"Training language models to follow instructions with human feedback"):

1. **SFT**: behaviour cloning of demonstrations gives pi_ref (``sequence.train``).
2. **Preferences**: a rater compares two replies (y_a, y_b) drawn from pi_ref. Bradley-Terry (1952):

       P(y_a preferred to y_b) = sigmoid(r*(y_a) - r*(y_b))                                (BT)

   with r* the rater's hidden gold reward (``PreferenceTask.gold_reward``). The label z = 1 when
   y_a was preferred; noisy: a reply worth 1 more wins only 73% of its comparisons.
3. **Reward model** r_phi: maximise the likelihood of the labels under (BT), i.e. minimise

       L_BT(phi) = - mean_i [ z_i log sigmoid(d_i) + (1 - z_i) log sigmoid(-d_i) ],
       d_i = r_phi(y_a,i) - r_phi(y_b,i)                                                   (2)

   Here r_phi is linear in indicators of which word stands at each position and which pair of
   words at each pair of adjacent positions (``features``; a class that contains r*: what limits
   it is data, not capacity).
4. **KL-regularised RL** against r_phi (Jaques et al. 2017; Ziegler et al. 2019):

       max_pi  J_beta(pi) = E_{y~pi}[ r_phi(y) ] - beta KL(pi || pi_ref)                      (3)

   equivalently the per-sequence KL-penalised reward r_phi(y) - beta log(pi(y) / pi_ref(y)).
   Over ALL distributions the maximiser is pi_beta(y) = pi_ref(y) exp(r_phi(y) / beta) / Z
   (``kl_regularised_optimum``); ``optimise_policy`` trains the GRU itself, by the exact gradient
   of (3) (every reply enumerated) or by REINFORCE on samples.
5. **Best-of-n**: sample n replies from pi_ref, keep the one r_phi likes best; its distribution is
   exact by enumeration (``best_of_n``), KL <= log n - (n - 1) / n.

Over-optimisation (Gao, Schulman & Hilton 2022, "Scaling laws for reward model over-optimization"):
along the path pi_beta as beta falls, E[r_phi] keeps rising (it is what is maximised) while the gold
E[r*] rises and then, when r_phi was fitted to too few comparisons, falls: the optimiser finds where
r_phi is wrong (Gao et al. fit gold = d (alpha - b d) for best-of-n and d (alpha - b log d) for RL, with
d = sqrt(KL)). ``overoptimisation_curve`` computes the whole path exactly.
"""

from __future__ import annotations

import numpy as np
import torch
from tqdm.auto import tqdm

from ilcourse.algos.sequence import SequenceModel  # RLHF fine-tunes the SFT model (as DAgger builds on BC)
from ilcourse.envs.language import PreferenceTask
from ilcourse.utils import check_int, check_number


def _check_pairs(name_a: str, a, name_b: str, b):
    if len(a) != len(b):
        raise ValueError(f"{name_a} and {name_b} must have the same batch size (one pair per row), "
                         f"got {len(a)} and {len(b)}")


# -- 2. preferences ----------------------------------------------------------------------------------
def sample_preferences(task: PreferenceTask, log_probs, n_pairs: int, seed: int = 0) -> dict:
    """n_pairs comparisons of two replies drawn independently from the policy whose log-probabilities
    over ``task.all_sequences()`` are ``log_probs``, labelled by the noisy rater (BT).

    Returns a dict of ``a`` (n, L), ``b`` (n, L), ``a_preferred`` (n,) in {0, 1}.
    """
    if not isinstance(n_pairs, (int, np.integer)) or isinstance(n_pairs, bool) or n_pairs < 1:
        raise ValueError(f"n_pairs must be an int >= 1, got {n_pairs!r}")
    seqs = task.all_sequences()
    probs = np.exp(np.asarray(log_probs, dtype=np.float64))
    if probs.shape != (len(seqs),) or abs(probs.sum() - 1) > 1e-6:
        raise ValueError(f"log_probs must be {len(seqs)} log-probabilities (one per reply) summing to 1 "
                         f"in probability, got shape {probs.shape}")
    rng = np.random.default_rng(seed)
    ia, ib = rng.choice(len(seqs), size=(2, n_pairs), p=probs / probs.sum())
    gold = task.gold_reward(seqs)
    p_a = 1.0 / (1.0 + np.exp(-(gold[ia] - gold[ib])))  # (BT)
    return {"a": seqs[ia], "b": seqs[ib], "a_preferred": (rng.random(n_pairs) < p_a).astype(np.int64)}


def bradley_terry_loss(reward_a: torch.Tensor, reward_b: torch.Tensor,
                       a_preferred: torch.Tensor) -> torch.Tensor:
    """Equation (2): the negative log-likelihood of the labels under Bradley-Terry, mean over pairs.

    ``logsigmoid`` keeps it finite when the reward difference is large (log(sigmoid(-50)) in float32
    is fine, log(sigmoid(-200)) is -inf).
    """
    _check_pairs("reward_a", reward_a, "reward_b", reward_b)
    _check_pairs("reward_a", reward_a, "a_preferred", a_preferred)
    z = a_preferred.to(reward_a.dtype)
    d = reward_a - reward_b
    logsig = torch.nn.functional.logsigmoid
    return -(z * logsig(d) + (1 - z) * logsig(-d)).mean()


# -- 3. the reward model -----------------------------------------------------------------------------
def features(task: PreferenceTask, sequences) -> np.ndarray:
    """phi(y): one-hot of the word at each position (L * n_words) and of the pair of words at each
    pair of adjacent positions ((L - 1) * n_words ** 2). The gold reward is a linear function of
    them (it does not care where a word is, the reward model has to find that out)."""
    seqs = task.check_sequences(sequences)
    V, L = task.n_words, task.length
    n = len(seqs)
    unigram = np.zeros((n, L, V))
    unigram[np.arange(n)[:, None], np.arange(L)[None], seqs] = 1.0
    bigram = np.zeros((n, L - 1, V * V))
    bigram[np.arange(n)[:, None], np.arange(L - 1)[None], seqs[:, :-1] * V + seqs[:, 1:]] = 1.0
    return np.concatenate([unigram.reshape(n, -1), bigram.reshape(n, -1)], axis=1)


def reply_index(task: PreferenceTask, sequences) -> np.ndarray:
    """The row of each reply in ``task.all_sequences()`` (lexicographic order: base-n_words digits)."""
    seqs = task.check_sequences(sequences)
    return seqs @ (task.n_words ** np.arange(task.length - 1, -1, -1))


class RewardModel:
    """r_phi(y) = w . phi(y): linear in the position-word and position-pair indicators of
    ``features``. Call it on (N, L) replies."""

    def __init__(self, task: PreferenceTask, weights):
        self.task = task
        self.weights = np.asarray(weights, dtype=np.float64)

    def __call__(self, sequences) -> np.ndarray:
        return features(self.task, sequences) @ self.weights


def train_reward_model(task: PreferenceTask, a, b, a_preferred, *, weight_decay: float = 1e-2,
                       n_steps: int = 200, lr: float = 0.1, seed: int = 0, verbose: bool = False):
    """Fit r_phi by minimising L_BT (2) + weight_decay * ||w||^2 with full-batch Adam (convex).

    The L2 term pulls every weight towards 0 (no preference) until the comparisons say otherwise:
    a pair of words the comparisons rarely show keeps a weight near 0 whatever its gold value.
    Returns ``(reward_model, history)`` with per-step ``loss``.
    """
    models, history = train_reward_models(task, [(a, b, a_preferred)], weight_decay=[weight_decay],
                                          n_steps=n_steps, lr=lr, seed=seed, verbose=verbose)
    return models[0], history


def train_reward_models(task: PreferenceTask, datasets, *, weight_decay, n_steps: int = 200, lr: float = 0.1,
                        seed: int = 0, verbose: bool = False):
    """``train_reward_model`` for several independent data sets at once: ``datasets`` is a list of
    ``(a, b, a_preferred)``, ``weight_decay`` one value per data set (or one for all).

    The models' weights are the rows of one matrix W and the loss is the SUM of their losses
    (each L_BT is still the mean over its own pairs). The gradient of that sum in row j is model j's
    own gradient, and Adam updates every weight from its own gradient history, so each row takes
    exactly the steps it would take alone: one batched fit instead of a Python loop of them.
    Returns ``(reward_models, history)``, ``history["loss"]`` the summed loss per step.
    """
    check_int("n_steps", n_steps, low=1)
    decays = np.broadcast_to(np.asarray(weight_decay, dtype=np.float64), (len(datasets),))
    if len(datasets) == 0 or np.any(decays < 0):
        raise ValueError(f"datasets must be a non-empty list and weight_decay >= 0, got {len(datasets)} "
                         f"data sets and weight_decay {weight_decay!r}")
    index_a, index_b, labels, owner = [], [], [], []
    for j, (a, b, a_preferred) in enumerate(datasets):
        _check_pairs("a", np.asarray(a), "b", np.asarray(b))
        _check_pairs("a", np.asarray(a), "a_preferred", np.asarray(a_preferred))
        z_j = np.asarray(a_preferred)
        if z_j.ndim != 1 or not np.isin(z_j, (0, 1)).all():
            raise ValueError(f"a_preferred must be a 1-D array of 0/1 labels, got {z_j!r}")
        index_a.append(reply_index(task, a))
        index_b.append(reply_index(task, b))
        labels.append(z_j)
        owner.append(np.full(len(z_j), j))
    # every reply's features once: r_phi over all replies is one product, and each pair reads two of them
    # float64: a constant added to every word's weight at one position changes no reward difference, and
    # Adam, which scales each weight's step by its own gradient, turns float32 rounding along such
    # directions into visible changes; in float64 the fit follows its exact trajectory to ~1e-12
    phi = torch.as_tensor(features(task, task.all_sequences()), dtype=torch.float64)   # (S, F)
    owner_np, n_replies = np.concatenate(owner), len(phi)
    flat_a = torch.as_tensor(owner_np * n_replies + np.concatenate(index_a))
    flat_b = torch.as_tensor(owner_np * n_replies + np.concatenate(index_b))
    z = torch.as_tensor(np.concatenate(labels)).to(torch.float64)
    owner_t = torch.as_tensor(owner_np)
    per_pair = 1.0 / torch.bincount(owner_t, minlength=len(datasets)).to(torch.float64)[owner_t]  # 1 / n_j
    decay_t = torch.as_tensor(decays.copy(), dtype=torch.float64)
    torch.manual_seed(seed)
    w = torch.zeros(len(datasets), phi.shape[1], dtype=torch.float64, requires_grad=True)
    optimizer = torch.optim.Adam([w], lr=lr)
    logsig = torch.nn.functional.logsigmoid
    history: dict[str, list[float]] = {"loss": []}
    for _ in tqdm(range(n_steps), desc="reward model", disable=not verbose):
        reward = (w @ phi.T).reshape(-1)                        # r_phi of every model j on every reply
        d = reward[flat_a] - reward[flat_b]                     # r_phi(y_a) - r_phi(y_b), every pair
        nll = -(z * logsig(d) + (1 - z) * logsig(-d))           # (2) per pair, as bradley_terry_loss
        loss = (nll * per_pair).sum() + (decay_t * (w**2).sum(1)).sum()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        history["loss"].append(loss.item())
    weights = w.detach().numpy().astype(np.float64)
    return [RewardModel(task, row) for row in weights], history


def preference_accuracy(reward_model, task: PreferenceTask, a, b) -> float:
    """Share of pairs that r_phi orders as the gold reward does (pairs of equal gold left out)."""
    d_gold = task.gold_reward(a) - task.gold_reward(b)
    d_model = reward_model(a) - reward_model(b)
    keep = np.abs(d_gold) > 1e-9
    return float(np.mean(np.sign(d_model[keep]) == np.sign(d_gold[keep])))


# -- 4. KL-regularised optimisation --------------------------------------------------------------------
def kl_divergence(log_p, log_q) -> float:
    """KL(p || q) = sum_y p(y) (log p(y) - log q(y)), exact over the enumerated replies."""
    log_p, log_q = np.asarray(log_p, dtype=np.float64), np.asarray(log_q, dtype=np.float64)
    p = np.exp(log_p)
    support = p > 0  # 0 log 0 = 0: replies pi never says contribute nothing
    return float(np.sum(p[support] * (log_p[support] - log_q[support])))


def _log_normalise(x: np.ndarray) -> np.ndarray:
    m = x.max()
    return x - (m + np.log(np.exp(x - m).sum()))


def kl_regularised_optimum(log_pi_ref, reward, beta: float) -> np.ndarray:
    """log pi_beta, the maximiser of (3) over all distributions: pi_ref(y) exp(r(y) / beta) / Z.

    (Take the derivative of (3) in pi(y) under sum_y pi(y) = 1: r(y) - beta (log pi(y)/pi_ref(y) + 1)
    is constant in y.) ``beta = 0`` gives the argmax of r restricted to pi_ref's support.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    log_pi_ref, reward = np.asarray(log_pi_ref, dtype=np.float64), np.asarray(reward, dtype=np.float64)
    if beta == 0:
        best = reward == reward[np.isfinite(log_pi_ref)].max()
        return _log_normalise(np.where(best, log_pi_ref, -np.inf))
    return _log_normalise(log_pi_ref + reward / beta)


def overoptimisation_curve(log_pi_ref, proxy, gold, betas) -> dict:
    """Exact KL(pi_beta || pi_ref), E[proxy] and E[gold] along pi_beta for each beta in ``betas``."""
    out: dict[str, list[float]] = {"beta": [], "kl": [], "proxy": [], "gold": []}
    for beta in betas:
        log_pi = kl_regularised_optimum(log_pi_ref, proxy, beta)
        p = np.exp(log_pi)
        out["beta"].append(float(beta))
        out["kl"].append(kl_divergence(log_pi, log_pi_ref))
        out["proxy"].append(float(p @ proxy))
        out["gold"].append(float(p @ gold))
    return {k: np.array(v) for k, v in out.items()}


def best_of_n(log_pi_ref, reward, n: int) -> np.ndarray:
    """log-probabilities of best-of-n: draw n replies from pi_ref, keep the highest-reward one.

    Exact: with the replies sorted by reward, P(best has reward v) = F(v)^n - F(<v)^n, where F is
    pi_ref's distribution function of the reward; replies tied at v share it in proportion to pi_ref.
    """
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n must be an int >= 1, got {n!r}")
    p = np.exp(np.asarray(log_pi_ref, dtype=np.float64))
    reward = np.round(np.asarray(reward, dtype=np.float64), 12)  # ties up to float noise
    values, inverse = np.unique(reward, return_inverse=True)
    mass = np.bincount(inverse, weights=p, minlength=len(values))
    cdf = np.cumsum(mass)
    below = cdf - mass
    p_value = np.clip(cdf, 0, 1) ** n - np.clip(below, 0, 1) ** n
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(mass[inverse] > 0, p * p_value[inverse] / mass[inverse], 0.0)
    with np.errstate(divide="ignore"):
        return np.log(out / out.sum())


def policy_log_probs(model: SequenceModel, task: PreferenceTask) -> np.ndarray:
    """log pi_theta(y) for every reply y in ``task.all_sequences()``."""
    tokens, targets = task.encode(task.all_sequences())
    with torch.no_grad():
        return model.sequence_log_prob(torch.as_tensor(tokens), torch.as_tensor(targets)).numpy()


def optimise_policy(model: SequenceModel, task: PreferenceTask, reward, *, beta: float = 0.1,
                    log_pi_ref=None, n_steps: int = 200, lr: float = 0.01, method: str = "exact",
                    n_samples: int = 256, gold=None, record_every: int = 10, seed: int = 0,
                    verbose: bool = False):
    """Maximise (3) for the GRU policy ``model`` (trained in place) from its current weights.

    Args:
        reward: r_phi(y) for every reply of ``task.all_sequences()`` (shape (S,)).
        beta: the KL coefficient (>= 0). log_pi_ref: pi_ref's log-probabilities (default: the
            model's own before training, i.e. the SFT model).
        method: ``"exact"`` differentiates (3) summed over every reply, or ``"reinforce"``, the
            score-function estimate from ``n_samples`` replies of pi_theta:
            grad J = E_{y~pi}[ (r(y) - beta log(pi(y)/pi_ref(y)) - b) grad log pi(y) ], with b the
            batch mean of the KL-penalised reward (a baseline: less variance; because the mean includes
            the reply itself, the estimate's expectation is (1 - 1/n_samples) grad J).
        gold: optional r*(y) to record E_pi[r*] in the history (never used for training).
    Returns:
        ``(model, history)`` with lists ``step``, ``kl``, ``proxy``, ``gold`` (exact, every
        ``record_every`` steps) and ``objective`` = proxy - beta kl.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    for name, value in [("n_steps", n_steps), ("n_samples", n_samples), ("record_every", record_every)]:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    if method not in ("exact", "reinforce"):
        raise ValueError(f"method must be 'exact' or 'reinforce', got {method!r}")
    seqs = task.all_sequences()
    reward_t = torch.as_tensor(np.asarray(reward, dtype=np.float64), dtype=torch.float32)
    if reward_t.shape != (len(seqs),):
        raise ValueError(f"reward must have one value per reply, shape ({len(seqs)},), "
                         f"got {tuple(reward_t.shape)}")
    tokens, targets = (torch.as_tensor(x) for x in task.encode(seqs))
    if log_pi_ref is None:
        log_pi_ref = policy_log_probs(model, task)
    log_ref = torch.as_tensor(np.asarray(log_pi_ref), dtype=torch.float32)
    gold_np = None if gold is None else np.asarray(gold, dtype=np.float64)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(seed)
    history: dict[str, list[float]] = {"step": [], "kl": [], "proxy": [], "gold": [], "objective": []}

    def record(step):
        log_pi = policy_log_probs(model, task)
        p = np.exp(log_pi)
        kl = kl_divergence(log_pi, log_pi_ref)
        proxy = float(p @ reward_t.numpy())
        history["step"].append(step)
        history["kl"].append(kl)
        history["proxy"].append(proxy)
        history["gold"].append(float("nan") if gold_np is None else float(p @ gold_np))
        history["objective"].append(proxy - beta * kl)

    record(0)
    for step in tqdm(range(1, n_steps + 1), desc="rlhf", disable=not verbose):
        if method == "exact":
            # ALGO LOGIC: J = sum_y pi(y) [ r(y) - beta (log pi(y) - log pi_ref(y)) ], differentiated
            log_pi = model.sequence_log_prob(tokens, targets)  # log pi_theta(y), every reply
            pi = log_pi.exp()
            objective = (pi * (reward_t - beta * (log_pi - log_ref))).sum()
        else:
            # ALGO LOGIC: REINFORCE with the KL-penalised reward of sampled replies and a mean baseline
            objective = _reinforce_objective(model, tokens, targets, reward_t, log_ref, beta, n_samples, gen)
        optimizer.zero_grad()
        (-objective).backward()
        optimizer.step()
        if step % record_every == 0 or step == n_steps:
            record(step)
    return model, history


def _reinforce_objective(model, tokens, targets, reward_t, log_ref, beta, n_samples, gen):
    """The surrogate whose gradient is the REINFORCE estimate: replies sampled from pi_theta (its
    probabilities computed without a graph), the KL-penalised reward with the batch mean as baseline,
    times log pi_theta of the sampled replies only (the only ones the estimate differentiates)."""
    with torch.no_grad():
        probs = model.sequence_log_prob(tokens, targets).exp()
    idx = torch.multinomial(probs, n_samples, replacement=True, generator=gen)
    log_pi = model.sequence_log_prob(tokens[idx], targets[idx])
    shaped = reward_t[idx] - beta * (log_pi.detach() - log_ref[idx])
    return ((shaped - shaped.mean()) * log_pi).mean()


def softmax_gradient_path(log_pi_ref, reward, gold, *, lr: float = 1.0, n_steps: int = 400,
                          beta: float = 0.0) -> dict:
    """Plain gradient ascent on (3) for a TABULAR policy pi = softmax(theta), theta_0 = log pi_ref,
    every step exact: dJ/dtheta_y = pi(y) (A(y) - E_pi[A]) with A = r - beta log(pi / pi_ref).

    Run with beta = 0 and stopped early, it is "no KL penalty, stop at some KL"; run with beta > 0
    to convergence it reaches pi_beta. The step on y grows with pi(y), so a large ``lr`` jumps in
    one step to a nearly deterministic policy: keep it small enough that ``kl`` moves little per
    step before reading the path at a given KL. (NATURAL gradient with beta = 0 would walk
    exactly along pi_beta: theta_k = log pi_ref + k lr r, i.e. beta = 1 / (k lr).)
    ``reward`` may hold several rewards as rows (m, S): m paths computed together.
    Returns per-step arrays ``kl``, ``proxy``, ``gold`` ((n_steps + 1,), or (m, n_steps + 1)).
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    log_ref = np.asarray(log_pi_ref, dtype=np.float64)
    r, g = np.asarray(reward, dtype=np.float64), np.asarray(gold, dtype=np.float64)
    theta = np.broadcast_to(log_ref, r.shape).copy()  # several rewards (rows of r): one path each, in step
    out: dict[str, list[float]] = {"kl": [], "proxy": [], "gold": []}
    for _ in range(n_steps + 1):
        top = theta.max(-1, keepdims=True)
        log_pi = theta - top - np.log(np.exp(theta - top).sum(-1, keepdims=True))  # log softmax(theta)
        pi = np.exp(log_pi)
        out["kl"].append((pi * (log_pi - log_ref)).sum(-1))
        out["proxy"].append((pi * r).sum(-1))
        out["gold"].append((pi * g).sum(-1))
        advantage = r - beta * (log_pi - log_ref)
        theta = theta + lr * pi * (advantage - (pi * advantage).sum(-1, keepdims=True))
    return {k: np.moveaxis(np.array(v), 0, -1) for k, v in out.items()}


# -- 6. DPO: the KL-regularised optimum without a separate reward model ------------------------------
def dpo_loss(log_pi_a: torch.Tensor, log_pi_b: torch.Tensor, log_ref_a: torch.Tensor, log_ref_b: torch.Tensor,
             a_preferred: torch.Tensor, beta: float) -> torch.Tensor:
    """Direct preference optimisation (Rafailov et al. 2023, eq. 7): the Bradley-Terry loss (2) of the
    IMPLICIT reward r_pi(y) = beta log(pi(y) / pi_ref(y)).

    Inverting pi_beta = pi_ref exp(r / beta) / Z gives r = beta log(pi_beta / pi_ref) + beta log Z; the
    log Z is the same for both replies of a pair, so it cancels in the difference that (BT) reads:
    fitting the policy to the comparisons through this loss fits the reward r_pi, and the policy IS
    that reward's pi_beta.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    if beta == 0:
        raise ValueError("DPO needs beta > 0 (the implicit reward is beta log(pi / pi_ref))")
    return bradley_terry_loss(beta * (log_pi_a - log_ref_a), beta * (log_pi_b - log_ref_b), a_preferred)


def dpo_log_linear(task: PreferenceTask, log_pi_ref, a, b, a_preferred, *, beta: float,
                   weight_decay: float = 1e-2, n_steps: int = 200, lr: float = 0.1) -> np.ndarray:
    """DPO over the policies pi_theta(y) = pi_ref(y) exp(theta . phi(y)) / Z(theta), ``features`` phi.

    The policy is trained (full-batch Adam, as ``train_reward_model``) on ``dpo_loss`` computed from its
    normalised log-probabilities, plus ``weight_decay * ||beta theta||^2`` (the reward model's prior on
    the implicit reward's weights). For this class DPO's loss is the reward model's loss with
    w = beta theta, so its minimiser is pi_beta of the fitted reward model: the closed-form pipeline
    without the reward model. Returns log pi_theta over ``task.all_sequences()``.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    seqs = task.all_sequences()
    index = {tuple(y): i for i, y in enumerate(seqs)}
    ia = torch.as_tensor([index[tuple(y)] for y in task.check_sequences(a)])
    ib = torch.as_tensor([index[tuple(y)] for y in task.check_sequences(b)])
    _check_pairs("a", ia, "b", ib)
    _check_pairs("a", ia, "a_preferred", np.asarray(a_preferred))
    phi = torch.as_tensor(features(task, seqs))
    log_ref = torch.as_tensor(np.asarray(log_pi_ref, dtype=np.float64))
    z = torch.as_tensor(np.asarray(a_preferred))
    theta = torch.zeros(phi.shape[1], dtype=torch.float64, requires_grad=True)
    # the same steps as Adam on w = beta theta: the gradient in theta is beta times that in w, so both the
    # step and Adam's eps (added to sqrt(v), which scales with beta too) are divided by beta
    optimizer = torch.optim.Adam([theta], lr=lr / beta, eps=1e-8 * beta)
    for _ in range(n_steps):
        log_pi = torch.log_softmax(log_ref + phi @ theta, 0)
        loss = dpo_loss(log_pi[ia], log_pi[ib], log_ref[ia], log_ref[ib], z, beta) + \
            weight_decay * ((beta * theta) ** 2).sum()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    with torch.no_grad():
        return torch.log_softmax(log_ref + phi @ theta, 0).numpy()


def train_dpo(model: SequenceModel, task: PreferenceTask, a, b, a_preferred, *, beta: float,
              log_pi_ref=None, n_steps: int = 100, lr: float = 0.01, seed: int = 0):
    """DPO on the GRU policy ``model`` (trained in place from its weights, the SFT model): full-batch
    Adam on ``dpo_loss`` over the given comparisons. Returns ``(model, history)`` with ``loss``."""
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    ia, ib = reply_index(task, a), reply_index(task, b)
    _check_pairs("a", ia, "b", ib)
    z = torch.as_tensor(np.asarray(a_preferred))
    _check_pairs("a", ia, "a_preferred", z)
    # the distinct replies of the comparisons: each one's log pi is computed once per step
    distinct, inverse = np.unique(np.concatenate([ia, ib]), return_inverse=True)
    tokens, targets = (torch.as_tensor(x) for x in task.encode(task.all_sequences()[distinct]))
    pos_a, pos_b = torch.as_tensor(inverse[: len(ia)]), torch.as_tensor(inverse[len(ia):])
    with torch.no_grad():
        ref = model.sequence_log_prob(tokens, targets)
    if log_pi_ref is not None:  # a reference other than the model's starting point
        ref = torch.as_tensor(np.asarray(log_pi_ref), dtype=torch.float32)[torch.as_tensor(distinct)]
    ref_a, ref_b = ref[pos_a], ref[pos_b]
    torch.manual_seed(seed)
    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    history: dict[str, list[float]] = {"loss": []}
    for _ in range(n_steps):
        log_pi = model.sequence_log_prob(tokens, targets)
        # ALGO LOGIC: Bradley-Terry on the implicit rewards beta log(pi / pi_ref) of the compared replies
        loss = dpo_loss(log_pi[pos_a], log_pi[pos_b], ref_a, ref_b, z, beta)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        history["loss"].append(loss.item())
    return model, history


# -- 7. iterated preference collection ---------------------------------------------------------------
def iterated_rlhf(task: PreferenceTask, log_pi_ref, *, n_rounds: int, per_round: int, beta: float,
                  seed=0, weight_decay=None) -> list:
    """Collect comparisons in rounds on the CURRENT policy's replies (Bai et al. 2022's "online"
    RLHF; the DAgger of preference learning): round 0 compares replies of pi_ref; after each round the
    reward model is refitted on every comparison so far and the policy becomes its pi_beta (closed
    form, against pi_ref); the next round compares that policy's replies.

    ``weight_decay``: as ``train_reward_model``'s, by default 1 / (number of comparisons so far).
    ``seed``: one seed, or a list of seeds for independent runs done in lockstep (their reward
    models fitted together by ``train_reward_models``, each exactly as alone).
    Returns one dict per round: ``proxy`` (r_phi over all replies), ``log_pi`` (that round's pi_beta),
    ``n_pairs`` (comparisons so far); for a list of seeds, one such list per seed.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    for name, value in [("n_rounds", n_rounds), ("per_round", per_round)]:
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    seeds = [seed] if isinstance(seed, (int, np.integer)) else list(seed)
    seqs = task.all_sequences()
    samplers = [np.asarray(log_pi_ref, dtype=np.float64)] * len(seeds)
    data: list[tuple[list, list, list]] = [([], [], []) for _ in seeds]
    out: list[list] = [[] for _ in seeds]
    for r in range(n_rounds):
        # ALGO LOGIC: compare replies of the current policy, refit on everything, move the policy
        for (a, b, z), sampler, s in zip(data, samplers, seeds):
            new = sample_preferences(task, sampler, per_round, seed=s * 1000 + r)
            a.append(new["a"])
            b.append(new["b"])
            z.append(new["a_preferred"])
        n = per_round * (r + 1)
        wd = 1.0 / n if weight_decay is None else weight_decay
        models, _ = train_reward_models(task, [tuple(np.concatenate(x) for x in d) for d in data],
                                        weight_decay=wd)
        for i, rm in enumerate(models):
            proxy = rm(seqs)
            samplers[i] = kl_regularised_optimum(log_pi_ref, proxy, beta)
            out[i].append({"proxy": proxy, "log_pi": samplers[i], "n_pairs": n})
    return out[0] if isinstance(seed, (int, np.integer)) else out


def gradient_estimates(model: SequenceModel, task: PreferenceTask, reward, *, beta: float, n_samples: int,
                       n_draws: int, log_pi_ref=None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The exact gradient of (3) at ``model``'s weights, and ``n_draws`` independent REINFORCE estimates
    of it from ``n_samples`` replies each (``optimise_policy``'s estimator, mean baseline included).

    Returns ``(exact (P,), estimates (n_draws, P))`` over the P flattened parameters; nothing is trained.
    """
    beta = check_number("beta", beta, 0.0)  # the KL coefficient
    seqs = task.all_sequences()
    tokens, targets = (torch.as_tensor(x) for x in task.encode(seqs))
    reward_t = torch.as_tensor(np.asarray(reward, dtype=np.float64), dtype=torch.float32)
    if log_pi_ref is None:
        log_pi_ref = policy_log_probs(model, task)
    log_ref = torch.as_tensor(np.asarray(log_pi_ref), dtype=torch.float32)
    params = list(model.parameters())
    gen = torch.Generator().manual_seed(seed)

    def flat(objective):
        return torch.cat([g.reshape(-1) for g in torch.autograd.grad(objective, params)]).numpy()

    log_pi = model.sequence_log_prob(tokens, targets)
    exact = flat((log_pi.exp() * (reward_t - beta * (log_pi - log_ref))).sum())
    draws = [flat(_reinforce_objective(model, tokens, targets, reward_t, log_ref, beta, n_samples, gen))
             for _ in range(n_draws)]
    return exact, np.stack(draws)
