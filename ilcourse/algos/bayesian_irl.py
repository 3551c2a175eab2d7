"""Bayesian inverse RL on a tabular MDP (Ramachandran & Amir 2007): a posterior over rewards.

Instead of one reward, keep a distribution over them given the demonstrations D:

    p(theta | D)  ∝  p(D | theta) p(theta),        r_theta(s, a) = phi(s, a) . theta.

The likelihood is Boltzmann-rational in the optimal Q-values of r_theta (finite horizon T):

    pi^theta_t(a | s) = exp(Q*_t(s, a) / temperature) / sum_a' exp(Q*_t(s, a') / temperature),
    log p(D | theta) = sum_i sum_{t<T} log pi^theta_t(a_t^i | s_t^i),

with Q* the OPTIMAL (hard-max) Q-values of the candidate reward r_theta, from exact DP
(``irl_common.optimal_q_time``): the expert is assumed to pick better actions more often, and
``temperature`` says how noisy it is (-> 0: always optimal; large: random). Ramachandran & Amir
write the same model with a confidence alpha = 1 / temperature, Pr(a | s) ∝ exp(alpha Q*(s, a)),
for a discounted infinite horizon; here the horizon is the MDP's finite T, so Q* depends on t.
This is not MaxEnt IRL's model (``maxent_irl``), whose policy is exp(Q_soft - V_soft) with the
SOFT (logsumexp) backup: the two coincide only for T = 1 and temperature 1. The sum runs over
ALL demonstrations, so the posterior sharpens as N grows. The prior is Gaussian,
theta ~ N(0, prior_scale^2 I), or uniform on the box [-prior_scale, prior_scale]^k.

Sampling by random-walk Metropolis-Hastings (each proposal needs the optimal Q of a new reward,
one exact DP solve). Three symmetric proposals, mixed: a small move of the whole theta, a move
of ONE coordinate with its own step (as in Ramachandran & Amir's PolicyWalk, which changes one
reward entry at a time), and, when the features can express a constant reward, a move along the
direction u that adds the same constant to every reward (phi . u = 1). The last two let directions
the data cannot see (whose likelihood is flat) explore their whole prior, which tiny joint steps,
sized for the sharp directions, never do: a constant added to every reward changes no Q-value
difference, so the likelihood cannot see it, but reaching it one coordinate at a time takes
thousands of steps::

    theta <- theta_init (0);  logp <- log p(D | theta) + log p(theta)
    for i = 1 .. burn_in + n_samples:
        with probability coordinate_prob:  pick j;  theta' <- theta + coord_step_j * N(0, 1) e_j
        with probability shift_prob:       theta' <- theta + shift_step * N(0, 1) u / |u|
        otherwise:                          theta' <- theta + step_size * N(0, I)
        Q'     <- optimal Q of r_theta' (one backward pass)    # the inner solve
        logp'  <- log p(D | theta') + log p(theta')
        accept with probability min(1, exp(logp' - logp)):  theta, logp <- theta', logp'
        (during burn-in, adapt step_size towards 30% acceptance, coord_step_j and shift_step
         towards 44%)
        after burn-in: record theta                             # a sample of p(theta | D)
    return the posterior mean reward, its optimal policy, the samples and the acceptance rate

One chain can look settled and still be stuck, or move so slowly that its few thousand draws hold
only a few dozen independent ones. ``train_chains`` therefore runs several independent chains
(different seeds, starts dispersed over the prior) and reports, per reward parameter, the two
diagnostics of Vehtari, Gelman, Simpson, Carpenter & Bürkner (2021):

    split R-hat: cut every chain in half, rank-normalise all draws together
        (z = Phi^-1((rank - 3/8) / (n + 1/4))), and compare the variance between the half-chains
        with the variance within them: R = sqrt(((n_h - 1) / n_h W + B / n_h) / W). Chains that
        agree give R ~ 1; R > 1.01 says they have not mixed. The reported R-hat is the larger of
        the value for the draws and for their distance to the median (the folded draws), which
        also catches chains that agree on the centre but not on the spread.
    bulk ESS: the number of independent draws worth as much as the chains, S / tau, with
        tau = 1 + 2 sum_t rho_t the integrated autocorrelation of the rank-normalised split
        chains (rho_t pooled over chains, truncated and made monotone by Geyer's initial
        monotone sequence). The Monte Carlo standard error of a posterior mean is
        sd / sqrt(ESS) (``mcse_mean``, with the ESS of the draws themselves), that of a posterior
        std follows from the ESS of the squared deviations (``mcse_std``).

What the posterior shows: along directions the data cannot see (a constant added to every
reward; states no trajectory can reach) the likelihood is flat, so the posterior there is the
prior: those rewards stay uncertain however many demonstrations you add. States the expert
rarely visits are only weakly constrained, so their posterior stays wide until it visits them.

References:
    Ramachandran & Amir (2007), "Bayesian inverse reinforcement learning", IJCAI.
    Vehtari, Gelman, Simpson, Carpenter & Bürkner (2021), "Rank-normalization, folding, and
    localization: an improved R-hat for assessing convergence of MCMC", Bayesian Analysis: split
    R-hat and bulk ESS; Geyer (1992), "Practical Markov chain Monte Carlo", Statistical Science:
    the initial monotone sequence; Gelman & Rubin (1992) for the original R-hat.
    Metropolis et al. (1953); Hastings (1970). Roberts, Gelman & Gilks (1997) for the ~0.23
    acceptance rate of random-walk proposals in many dimensions; Gelman, Roberts & Gilks (1996)
    for ~0.44 in one dimension; Andrieu & Thoms (2008) on adapting steps (here only during burn-in,
    so the recorded chain is an ordinary Metropolis-Hastings chain).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import logsumexp, ndtri
from scipy.stats import rankdata
from tqdm.auto import tqdm

from ilcourse.algos.irl_common import check_demonstrations, check_features, linear_reward, optimal_q_time
from ilcourse.envs.dp import check_mdp, optimal_policy
from ilcourse.utils import (
    check_choice,
    check_finite_array,
    check_horizon,
    check_int,
    check_positive,
    check_positive_int,
    check_probability,
    make_config,
)

PRIORS = ("gaussian", "uniform")


def _log_boltzmann(Q, temperature) -> np.ndarray:
    """log pi_t(a | s) = Q*_t(s, a) / temperature - log sum_a' exp(Q*_t(s, a') / temperature)."""
    z = Q / temperature
    return z - logsumexp(z, axis=-1, keepdims=True)


def boltzmann_policy(mdp, reward, *, temperature: float = 1.0, horizon: int | None = None) -> np.ndarray:
    """pi_t(a | s) ∝ exp(Q*_t(s, a) / temperature), shape (T, S, A): the likelihood's expert model.

    ``reward`` (S,) or (S, A). As temperature -> 0 it tends to the uniform choice among optimal
    actions; it is NOT MaxEnt's soft-optimal policy, which uses the soft Q (a logsumexp backup).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    temperature = check_positive("temperature", temperature)
    return np.exp(_log_boltzmann(optimal_q_time(mdp, reward, T), temperature))


def log_likelihood(mdp, theta, demonstrations, *, features=None, temperature: float = 1.0,
                   horizon: int | None = None) -> float:
    """log p(D | theta) = sum_i sum_t log pi^theta_t(a_t^i | s_t^i), exactly (the Boltzmann model of
    the module docstring; a SUM over the N demonstrations)."""
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    phi = check_features(mdp, features)
    temperature = check_positive("temperature", temperature)
    return _log_likelihood_from_counts(mdp, linear_reward(phi, theta), _demo_counts(mdp, demonstrations, T),
                                       temperature, T)


def _demo_counts(mdp, demonstrations, T) -> np.ndarray:
    """n[t, s, a] = #{i : s_t^i = s, a_t^i = a}, (T, S, A): how often the demonstrations took a in s
    at step t. The likelihood is a product over demonstrations, so it needs only these counts."""
    states, actions = check_demonstrations(mdp, demonstrations, T)
    counts = np.zeros((T, mdp.n_states, mdp.n_actions))
    np.add.at(counts, (np.broadcast_to(np.arange(T), states.shape), states, actions), 1.0)
    return counts


def _log_likelihood_from_counts(mdp, reward, counts, temperature, T) -> float:
    log_pi = _log_boltzmann(optimal_q_time(mdp, reward, T), temperature)  # log pi_t(a | s), (T, S, A)
    return float(np.sum(counts * log_pi))


def _constant_direction(phi):
    """The unit u with phi(s, a) . u the same for every (s, a), if the features allow it, else None."""
    flat = phi.reshape(-1, phi.shape[2])
    u = np.linalg.lstsq(flat, np.ones(len(flat)), rcond=None)[0]
    if not np.allclose(flat @ u, 1.0, atol=1e-9) or not np.any(u):
        return None
    return u / np.linalg.norm(u)


def log_prior(theta, prior: str, prior_scale: float) -> float:
    """log p(theta) up to a constant: -||theta||^2 / (2 scale^2) (Gaussian), 0 or -inf (uniform box)."""
    if prior == "gaussian":
        return float(-0.5 * np.sum(theta**2) / prior_scale**2)
    return 0.0 if np.all(np.abs(theta) <= prior_scale) else -np.inf


@dataclass(frozen=True)
class BayesianIRLConfig:
    """Bayesian IRL's model and sampler settings; ``__post_init__`` checks them once, so
    ``train`` below reads as its pseudocode. ``train(mdp, demos, n_samples=500)``
    builds one for you."""

    temperature: float = 1.0
    """The expert's Boltzmann temperature in the likelihood, > 0."""
    prior: str = "gaussian"
    """``'gaussian'`` (N(0, prior_scale^2 I)) or ``'uniform'`` ([-prior_scale, prior_scale]^k)."""
    prior_scale: float = 1.0
    """The prior's scale, > 0."""
    n_samples: int = 2000
    """Recorded steps of the chain ..."""
    burn_in: int = 1000
    """... after this many discarded ones (>= 0)."""
    step_size: float = 0.1
    """The joint proposal's standard deviation per coordinate (adapted during burn-in towards 30%
    acceptance when ``adapt``; fixed afterwards, so the chain stays valid)."""
    coordinate_prob: float = 0.5
    """The probability of a one-coordinate proposal instead (its steps start at ``prior_scale`` and
    adapt towards 44% acceptance per coordinate during burn-in)."""
    shift_prob: float = 0.1
    """The probability of a move along the constant-reward direction u (phi . u = 1), its step
    starting at ``prior_scale`` and adapting towards 44%; ignored (no such move) when no theta makes
    the reward constant. ``coordinate_prob + shift_prob <= 1`` when it is used."""
    adapt: bool = True
    """Adapt the step sizes during burn-in."""

    def __post_init__(self):
        for name in ("temperature", "prior_scale", "step_size"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("coordinate_prob", "shift_prob"):
            object.__setattr__(self, name, check_probability(name, getattr(self, name)))
        check_choice("prior", self.prior, PRIORS)
        object.__setattr__(self, "n_samples", check_positive_int("n_samples", self.n_samples))
        object.__setattr__(self, "burn_in", check_int("burn_in", self.burn_in, low=0))


def train(mdp, demonstrations, config: BayesianIRLConfig | None = None, *, features=None,
          horizon: int | None = None, theta_init=None, seed: int = 0, verbose: bool = False,
          **settings):
    """Sample the posterior over linear rewards by random-walk Metropolis-Hastings.

    Args:
        mdp: a ``TabularMDP`` (its P and mu0 are known; its cost is NOT used).
        demonstrations: a list of ``Trajectory`` with T actions, or ``(states (N, T), actions (N, T))``.
        config, settings: a ``BayesianIRLConfig`` (the likelihood's temperature, the prior, the
            sampler), with any of its fields given as keywords replacing the config's.
        features: phi, (S, k) or (S, A, k); default ``mdp.features`` (``np.eye(S)``: one reward
            per state, the setting of Ramachandran & Amir).
        horizon: T (default ``mdp.horizon``).
        theta_init: (k,) start (default 0).
        seed: the proposals' and acceptances' random numbers.

    Returns:
        reward: the posterior mean reward E[r_theta | D], (S,) for state features, (S, A) otherwise.
        policy: (T, S, A), the optimal policy of the posterior mean reward (one-hot).
        history: per-step lists ``theta`` (the recorded samples), ``log_posterior``, ``accepted``;
            single values ``acceptance_rate`` (after burn-in), ``step_size`` and ``coord_step``
            (after adaptation),
            ``reward_mean`` and ``reward_std`` (per state (S,) or (S, A), over the samples) and
            ``n_solves`` (inner DP solves: one per proposal inside the prior's support, + the start).
    """
    cfg = make_config(BayesianIRLConfig, config, settings, what="Bayesian IRL")
    temperature, prior, prior_scale, step_size = cfg.temperature, cfg.prior, cfg.prior_scale, cfg.step_size
    n_samples, burn_in, coordinate_prob = cfg.n_samples, cfg.burn_in, cfg.coordinate_prob
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    state_features = features is None or np.ndim(features) == 2
    phi = check_features(mdp, features)
    k = phi.shape[2]
    shift = _constant_direction(phi)  # unit u with phi . u constant, or None
    shift_prob = 0.0 if shift is None else cfg.shift_prob
    if coordinate_prob + shift_prob > 1:
        raise ValueError(f"coordinate_prob + shift_prob must be <= 1, got {coordinate_prob} + {shift_prob}")
    theta = np.zeros(k) if theta_init is None else check_finite_array("theta_init", theta_init, (k,)).copy()
    counts = _demo_counts(mdp, demonstrations, T)  # how often the demonstrations took a in s at t

    n_solves = 0  # inner DP solves (the double loop's count)

    def log_posterior(th):
        nonlocal n_solves
        lp = log_prior(th, prior, prior_scale)
        if not np.isfinite(lp):
            return lp  # outside the uniform prior's box: no need to solve the MDP
        n_solves += 1
        return lp + _log_likelihood_from_counts(mdp, phi @ th, counts, temperature, T)

    rng = np.random.default_rng(seed)
    logp = log_posterior(theta)
    if not np.isfinite(logp):
        raise ValueError(f"theta_init must lie inside the prior's support, got {theta.tolist()}")
    history: dict[str, Any] = {"theta": [], "log_posterior": [], "accepted": []}
    n_accepted = 0
    coord_step = np.full(k, prior_scale)  # one step size per coordinate
    coord_tries = np.zeros(k)
    shift_step, shift_tries = prior_scale, 0
    for i in tqdm(range(burn_in + n_samples), disable=not verbose, desc="Bayesian IRL"):
        # ALGO LOGIC: propose, solve the MDP for the proposed reward, accept or reject
        proposal = theta.copy()
        move = rng.random()
        one_coordinate = move < coordinate_prob
        shifting = coordinate_prob <= move < coordinate_prob + shift_prob
        if one_coordinate:
            j = rng.integers(k)
            proposal[j] += coord_step[j] * rng.standard_normal()
        elif shifting:
            proposal += shift_step * rng.standard_normal() * shift
        else:
            proposal += step_size * rng.standard_normal(k)
        logp_new = log_posterior(proposal)  # one exact DP solve (unless outside the prior's box)
        accept = np.log(rng.random()) < logp_new - logp
        if accept:
            theta, logp = proposal, logp_new
        if i < burn_in:
            if cfg.adapt:  # Robbins-Monro on log(step): up when accepting too often, down otherwise
                if one_coordinate:
                    coord_tries[j] += 1
                    coord_step[j] *= np.exp((float(accept) - 0.44) / np.sqrt(coord_tries[j]))
                elif shifting:
                    shift_tries += 1
                    shift_step *= np.exp((float(accept) - 0.44) / np.sqrt(shift_tries))
                else:
                    step_size *= np.exp((float(accept) - 0.3) / np.sqrt(i + 1.0))
            continue
        n_accepted += int(accept)
        history["theta"].append(theta.copy())
        history["log_posterior"].append(float(logp))
        history["accepted"].append(bool(accept))

    samples = np.array(history["theta"])                   # (n_samples, k)
    rewards = np.einsum("sak,nk->nsa", phi, samples)       # r_theta for every sample
    mean, std = rewards.mean(axis=0), rewards.std(axis=0)
    pi, _ = optimal_policy(mdp, T, cost=-mean)
    history.update(acceptance_rate=n_accepted / n_samples, step_size=step_size, coord_step=coord_step,
                   shift_step=shift_step if shift is not None else None,
                   n_solves=n_solves,
                   reward_mean=mean[:, 0] if state_features else mean,
                   reward_std=std[:, 0] if state_features else std)
    return history["reward_mean"], pi, history


# ---------------------------------------------------------------------------------------------
# Convergence diagnostics for several chains (Vehtari et al. 2021).
# Every function takes draws of shape (n_chains, n_draws) or (n_chains, n_draws, k) and returns
# a float or a (k,) array: one value per parameter.
# ---------------------------------------------------------------------------------------------


def _check_draws(draws) -> np.ndarray:
    x = np.asarray(draws, dtype=float)
    if x.ndim not in (2, 3) or x.shape[1] < 4 or not np.all(np.isfinite(x)):
        raise ValueError(f"draws must be finite, of shape (n_chains, n_draws >= 4[, k]), got shape {x.shape}")
    return x


def _per_parameter(function, draws):
    x = _check_draws(draws)
    if x.ndim == 2:
        return float(function(x))
    return np.array([function(x[:, :, j]) for j in range(x.shape[2])])


def _split(x) -> np.ndarray:
    """(M, N) -> (2M, N // 2): each chain's first and last halves (the middle draw dropped if N is odd)."""
    half = x.shape[1] // 2
    return np.concatenate([x[:, :half], x[:, x.shape[1] - half:]])


def _rank_normalise(x) -> np.ndarray:
    """z = Phi^-1((r - 3/8) / (n + 1/4)), r the rank of each draw among ALL chains' draws (ties: average)."""
    return ndtri((rankdata(x, axis=None).reshape(x.shape) - 0.375) / (x.size + 0.25))


def _rhat(x) -> float:
    """Gelman-Rubin on (M, N): sqrt(var_plus / W), var_plus = (N - 1) / N W + B / N."""
    n = x.shape[1]
    within = x.var(axis=1, ddof=1).mean()
    between_over_n = x.mean(axis=1).var(ddof=1)
    if within <= 0:
        return 1.0 if between_over_n <= 0 else np.inf  # every chain constant: agree, or stuck apart
    return float(np.sqrt(((n - 1) / n * within + between_over_n) / within))


def _ess(x) -> float:
    """S / tau for (M, N) chains: autocorrelations pooled over chains (Vehtari et al. 2021, eq. 10),
    summed in pairs until a pair is negative, pairs made non-increasing (Geyer's initial monotone
    sequence)."""
    m, n = x.shape
    if np.ptp(x) < np.finfo(float).resolution:
        return float(x.size)  # constant draws: no autocorrelation to estimate
    centred = x - x.mean(axis=1, keepdims=True)
    size = 1 << (2 * n - 1).bit_length()  # zero padding: the FFT gives the linear autocovariance
    f = np.fft.rfft(centred, n=size, axis=1)
    acov = np.fft.irfft(f * np.conj(f), n=size, axis=1)[:, :n] / n  # (M, N), biased, lag 0 .. N-1
    within = acov[:, 0].mean() * n / (n - 1)
    var_plus = within * (n - 1) / n + (x.mean(axis=1).var(ddof=1) if m > 1 else 0.0)
    rho = 1.0 - (within - acov.mean(axis=0)) / var_plus  # rho_0 = 1 up to rounding
    rho[0] = 1.0
    pair_sums: list[np.ndarray] = []
    for t in range(0, n - 1, 2):
        p = rho[t] + rho[t + 1]
        if p < 0:
            break
        pair_sums.append(min(p, pair_sums[-1]) if pair_sums else p)
    tau = -1.0 + 2.0 * sum(pair_sums)
    return float(x.size / max(tau, 1.0 / np.log10(x.size)))


def split_rhat(draws):
    """Rank-normalised split R-hat per parameter (Vehtari et al. 2021): the larger of the values for
    the draws and for the folded draws |x - median|. About 1 when the chains agree; use the draws
    only when it is below 1.01."""
    def one(x):
        folded = np.abs(x - np.median(x))
        return max(_rhat(_rank_normalise(_split(x))), _rhat(_rank_normalise(_split(folded))))
    return _per_parameter(one, draws)


def ess_bulk(draws):
    """Bulk effective sample size per parameter: the ESS of the rank-normalised split chains."""
    return _per_parameter(lambda x: _ess(_rank_normalise(_split(x))), draws)


def mcse_mean(draws):
    """Monte Carlo standard error of the posterior mean per parameter: sd / sqrt(ESS of the draws)."""
    return _per_parameter(lambda x: x.std(ddof=1) / np.sqrt(_ess(_split(x))), draws)


def mcse_std(draws):
    """Monte Carlo standard error of the posterior std per parameter, by the delta method: the variance
    s^2 is the mean of d = (x - mean)^2, so se(s^2) = sd(d) / sqrt(ESS of d) and se(s) = se(s^2) / (2 s)."""
    def one(x):
        d = (x - x.mean()) ** 2
        s = np.sqrt(d.mean())
        return d.std(ddof=1) / np.sqrt(_ess(_split(d))) / (2 * s) if s > 0 else 0.0
    return _per_parameter(one, draws)


def train_chains(mdp, demonstrations, config: BayesianIRLConfig | None = None, *, n_chains: int = 4,
                 init_scale: float = 2.0, features=None, horizon: int | None = None, seed: int = 0,
                 theta_init=None, verbose: bool = False, **settings):
    """``train`` run as ``n_chains`` independent chains, pooled, with their diagnostics.

    Chain c has its own random numbers (seed c of ``np.random.SeedSequence(seed)``) and its own start,
    drawn from the prior widened by ``init_scale`` (N(0, (init_scale prior_scale)^2 I) for the Gaussian
    prior; uniform in the box for the uniform prior), so that chains which do not mix show it as R-hat
    > 1. ``config``, ``settings``, ``features`` and ``horizon`` are ``train``'s (the same for
    every chain).

    Returns:
        reward: the posterior mean reward over ALL chains' draws, (S,) or (S, A).
        policy: (T, S, A), the optimal policy of that reward (one-hot).
        history: ``chains`` (n_chains, n_samples, k), the draws of theta; ``rhat`` and ``ess_bulk`` (k,)
            per parameter; ``reward_mean``/``reward_std`` over the pooled draws; ``acceptance_rate``
            (n_chains,); ``n_solves`` (total); ``starts`` (n_chains, k); ``runs``, each chain's history.
    """
    if theta_init is not None:
        raise ValueError("theta_init is drawn per chain by train_chains; use init_scale")
    cfg = make_config(BayesianIRLConfig, config, settings, what="Bayesian IRL")
    mdp = check_mdp(mdp)
    n_chains = check_int("n_chains", n_chains, low=2)
    init_scale = check_positive("init_scale", init_scale)
    k = check_features(mdp, features).shape[2]
    children = np.random.SeedSequence(check_int("seed", seed, low=0)).spawn(n_chains)
    runs, starts = [], []
    for child in children:
        chain_seed = int(child.generate_state(1)[0])
        start_rng = np.random.default_rng(child.spawn(1)[0])
        if cfg.prior == "gaussian":
            start = init_scale * cfg.prior_scale * start_rng.standard_normal(k)
        else:
            start = cfg.prior_scale * start_rng.uniform(-1.0, 1.0, k)
        starts.append(start)
        runs.append(train(mdp, demonstrations, cfg, features=features, horizon=horizon,
                          theta_init=start, seed=chain_seed, verbose=verbose)[2])
    chains = np.stack([np.array(run["theta"]) for run in runs])  # (n_chains, n_samples, k)
    phi = check_features(mdp, features)
    rewards = np.einsum("sak,nk->nsa", phi, chains.reshape(-1, k))
    mean, std = rewards.mean(axis=0), rewards.std(axis=0)
    T = check_horizon(horizon, default=mdp.horizon)
    pi, _ = optimal_policy(mdp, T, cost=-mean)
    state_features = features is None or np.ndim(features) == 2
    history = dict(chains=chains, rhat=split_rhat(chains), ess_bulk=ess_bulk(chains), starts=np.array(starts),
                   acceptance_rate=np.array([run["acceptance_rate"] for run in runs]),
                   n_solves=sum(run["n_solves"] for run in runs), runs=runs,
                   reward_mean=mean[:, 0] if state_features else mean,
                   reward_std=std[:, 0] if state_features else std)
    return history["reward_mean"], pi, history
