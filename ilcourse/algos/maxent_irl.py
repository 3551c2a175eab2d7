"""Maximum-entropy inverse RL on a tabular MDP (Ziebart et al. 2008; the causal version of
Ziebart, Bagnell & Dey 2010), for a reward linear in features: r_theta(s, a) = phi(s, a) . theta.

The model. Among all policies whose expected feature counts match the expert's,

    E_pi[ sum_{t<T} phi(s_t, a_t) ] = mu_E,

take the one of maximum (causal) entropy. Its Lagrange dual says that this policy is the
soft-optimal policy of the reward r_theta for the theta that maximises the log-likelihood of the
demonstrations,

    L(theta) = sum_{t,s,a} rho_E[t, s, a] log pi^theta_t(a | s)
             = theta . mu_E - mu0 . V^theta_0          (when rho_E is consistent with P, see below)
    grad L   = mu_E - mu(theta),     mu(theta) = sum_{t,s,a} rho^theta[t, s, a] phi(s, a),

with V^theta the soft value (log-partition function) of the backward pass and rho^theta the
occupancy of the forward pass. L is concave, so gradient ascent finds the maximum; at the maximum
the features match (when mu_E is attainable by a soft-optimal policy: for a deterministic, hard-
argmax expert it is not, and theta grows without bound; notebook 05, section 8). ``rho_E`` is the
expert's occupancy: exact (from ``expert_policy``) or empirical (from ``demonstrations``). The
second line of L holds exactly whenever rho_E satisfies the flow equations of P and starts from mu0
(an exact occupancy; or sampled demonstrations on deterministic dynamics from a deterministic
start); for sampled demonstrations on stochastic dynamics the two differ by a zero-mean term and
MaxEnt IRL follows the second line, whose gradient is mu_E - mu(theta) (``log_likelihood`` computes
both lines).

Pseudocode (``train`` follows it line by line)::

    mu_E <- sum_t rho_E[t] . phi                        # the expert's feature expectations
    theta <- theta_init (0)
    repeat n_iters times, or until max |grad| < tol:
        r      <- phi . theta                           # r_theta(s, a)
        # backward pass: soft value iteration, from V_T = 0
        for t = T-1 .. 0:  Q_t = r + P V_{t+1};  V_t = logsumexp_a Q_t;  pi_t = exp(Q_t - V_t)
        # forward pass: expected visitation under pi, from d_0 = mu0
        for t = 0 .. T-1:  rho_t = d_t pi_t;  d_{t+1}(s') = sum_{s,a} rho_t(s, a) P(s' | s, a)
        grad   <- mu_E - sum_t rho_t . phi - l2 theta   # feature-matching gradient
        theta  <- Adam step on +grad (gradient ASCENT)
    return r_theta, pi (the soft-optimal policy of r_theta), history

One iteration costs one backward and one forward pass: 2 T sparse products with the (S A, S)
transition matrix. That inner solve, repeated for every candidate reward, is the double loop
whose cost motivates GAIL.

References:
    Ziebart, Maas, Bagnell & Dey (2008), "Maximum entropy inverse reinforcement learning", AAAI.
    Ziebart, Bagnell & Dey (2010), "Modeling interaction via the principle of maximum causal
        entropy", ICML; Ziebart (2010), PhD thesis, ch. 9-10.
    Gleave & Toyer (2022), "A primer on maximum causal entropy inverse reinforcement learning".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse
from tqdm.auto import tqdm

from ilcourse.algos.irl_common import check_features, demo_occupancy, linear_reward, log_likelihood_of_policy
from ilcourse.envs.dp import check_mdp, optimal_policy, per_state_action
from ilcourse.theory import (
    expected_return,
    occupancy_features,
    policy_occupancy,
    policy_table,
    state_distributions,
)
from ilcourse.utils import (
    check_finite_array,
    check_horizon,
    check_number,
    check_positive,
    check_positive_int,
    make_config,
)

# ---------------------------------------------------------------------------------------------
# The two passes (the inner loop)
# ---------------------------------------------------------------------------------------------


# Above this many states the transitions are stored sparse (below it, dense products are faster).
SPARSE_ABOVE = 200


def transition_matrix(mdp):
    """P as an (S A, S) matrix: row s A + a is P(. | s, a); scipy.sparse for S > SPARSE_ABOVE.

    A gridworld row has at most 5 non-zeros, so in sparse form a product with a value vector
    costs O(S A), not O(S^2 A).
    """
    mdp = check_mdp(mdp)
    P = mdp.P.reshape(mdp.n_states * mdp.n_actions, mdp.n_states)
    return sparse.csr_matrix(P) if mdp.n_states > SPARSE_ABOVE else P


def _logsumexp_rows(Q):
    """log sum_a exp Q[s, a] for each row s, stably: subtract the row's max before exp."""
    q_max = Q.max(axis=1)
    return q_max + np.log(np.exp(Q - q_max[:, None]).sum(axis=1))


def soft_backward_pass(P, reward, horizon: int):
    """Soft value iteration, finite horizon (Ziebart 2010, eq. 9.1-9.3), from V_T = 0:

        Q_t(s, a) = r_t(s, a) + sum_{s'} P(s' | s, a) V_{t+1}(s'),
        V_t(s)    = log sum_a exp Q_t(s, a)        (logsumexp: a SOFT max),
        pi_t(a|s) = exp(Q_t(s, a) - V_t(s))        (rows sum to 1 because of the logsumexp).

    ``P`` (S A, S) (dense or sparse), ``reward`` (S,), (S, A) or (T, S, A).
    Returns pi (T, S, A) and V (T + 1, S); mu0 . V[0] is the log-partition function log Z(theta)
    (the soft value of the start: with stochastic dynamics, of the causal model).
    """
    S = P.shape[1]
    A = P.shape[0] // S
    horizon = check_horizon(horizon)
    reward = check_finite_array("reward", reward)
    if reward.shape not in [(S,), (S, A), (horizon, S, A)]:
        raise ValueError(f"reward must have shape (S,) = ({S},), (S, A) = ({S}, {A}) or (T, S, A) = "
                         f"({horizon}, {S}, {A}), got shape {reward.shape}")
    r = np.broadcast_to(reward[:, None] if reward.ndim == 1 else reward, (horizon, S, A))  # r_t(s, a)
    pi = np.empty((horizon, S, A))
    V = np.zeros((horizon + 1, S))
    for t in reversed(range(horizon)):
        Q = r[t] + (P @ V[t + 1]).reshape(S, A)
        V[t] = _logsumexp_rows(Q)
        pi[t] = np.exp(Q - V[t][:, None])
    return pi, V


def forward_pass(P, mu0, pi) -> np.ndarray:
    """Expected visitation rho[t, s, a] = d_t(s) pi_t(a | s), shape (T, S, A), from d_0 = mu0:

        d_{t+1}(s') = sum_{s, a} d_t(s) pi_t(a | s) P(s' | s, a),   t = 0 .. T-2.

    Each rho[t] sums to 1 (a distribution over (s, a) at step t); sum_t rho[t] sums to T.
    """
    T, S, A = pi.shape
    P_T = P.T.tocsr() if sparse.issparse(P) else P.T  # (S, S A); row-major once, not at every step
    rho = np.empty((T, S, A))
    d = np.asarray(mu0, dtype=float)
    for t in range(T):
        rho[t] = d[:, None] * pi[t]
        d = P_T @ rho[t].reshape(S * A)  # d_{t+1}: P^T times the flat (s, a) occupancy
    return rho


# ---------------------------------------------------------------------------------------------
# The objective and its gradient (exact)
# ---------------------------------------------------------------------------------------------


def _expert_occupancy(mdp, demonstrations, expert_policy, T) -> np.ndarray:
    if (demonstrations is None) == (expert_policy is None):
        raise ValueError("give exactly one of demonstrations (sampled) and expert_policy (exact), "
                         f"got {'both' if demonstrations is not None else 'neither'}")
    if expert_policy is not None:
        return policy_occupancy(mdp, expert_policy, T)
    return demo_occupancy(mdp, demonstrations, T)


def log_likelihood(mdp, theta, *, demonstrations=None, expert_policy=None, features=None,
                   horizon: int | None = None, form: str = "policy") -> float:
    """The MaxEnt IRL objective at theta, exactly (per demonstration).

    ``form='policy'``: sum_{t,s,a} rho_E[t, s, a] log pi^theta_t(a | s), the mean log-likelihood
    of the expert's actions under the soft-optimal policy of r_theta.
    ``form='dual'``: theta . mu_E - mu0 . V^theta_0, the Lagrange dual of maximum causal entropy.
    The two are equal when rho_E is consistent with the dynamics (see the module docstring).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    phi = check_features(mdp, features)
    rho_E = _expert_occupancy(mdp, demonstrations, expert_policy, T)
    pi, V = soft_backward_pass(transition_matrix(mdp), linear_reward(phi, theta), T)
    if form == "policy":
        return log_likelihood_of_policy(mdp, pi, rho_E)
    if form == "dual":
        return float(np.asarray(theta) @ occupancy_features(rho_E, phi) - mdp.mu0 @ V[0])
    raise ValueError(f"form must be 'policy' or 'dual', got {form!r}")


def gradient(mdp, theta, *, demonstrations=None, expert_policy=None, features=None,
             horizon: int | None = None) -> np.ndarray:
    """grad L(theta) = mu_E - mu(theta), shape (k,): one backward and one forward pass."""
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    phi = check_features(mdp, features)
    rho_E = _expert_occupancy(mdp, demonstrations, expert_policy, T)
    P = transition_matrix(mdp)
    pi, _ = soft_backward_pass(P, linear_reward(phi, theta), T)
    return occupancy_features(rho_E, phi) - occupancy_features(forward_pass(P, mdp.mu0, pi), phi)


# ---------------------------------------------------------------------------------------------
# The algorithm (the outer loop)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MaxEntConfig:
    """MaxEnt IRL's optimiser settings; ``__post_init__`` checks them once, so ``train`` below
    reads as the pseudocode. ``train(mdp, demos, n_iters=500)`` builds one for you."""

    n_iters: int = 3000
    """At most this many gradient steps (one backward + one forward pass each)."""
    lr: float = 0.5
    """Adam's step size for theta, > 0."""
    tol: float = 1e-6
    """Stop when max_k |grad_k| < tol (the features match to tol), > 0."""
    l2: float = 0.0
    """An L2 penalty (l2 / 2) ||theta||^2, a Gaussian prior on theta (0: none), >= 0."""

    def __post_init__(self):
        check_positive_int("n_iters", self.n_iters)
        check_positive("lr", self.lr)
        check_positive("tol", self.tol)
        check_number("l2", self.l2, low=0.0)


def train(mdp, demonstrations=None, config: MaxEntConfig | None = None, *, expert_policy=None,
          features=None, horizon: int | None = None, theta_init=None, verbose: bool = False, **settings):
    """Maximum-entropy IRL by gradient ascent on the demonstrations' log-likelihood.

    Args:
        mdp: a ``TabularMDP`` (its dynamics P and mu0 are known; its cost is NOT used).
        demonstrations: expert episodes (a list of ``Trajectory`` with T actions, or
            ``(states (N, T), actions (N, T))``), or ...
        config, settings: a ``MaxEntConfig`` (n_iters, lr, tol, l2), with any of its fields given
            as keywords replacing the config's.
        expert_policy: ... the expert's policy table (S, A) or (T, S, A), for its exact occupancy.
        features: phi, (S, k) or (S, A, k); default ``mdp.features``.
        horizon: T (default ``mdp.horizon``).
        theta_init: (k,) start (default 0: the constant reward, the uniform policy).

    Returns:
        reward: r_theta, (S,) for state features, (S, A) for state-action features.
        policy: pi (T, S, A), the soft-optimal policy of r_theta (the MaxEnt model of the expert).
        history: per-iteration lists ``theta``, ``log_likelihood`` (dual form), ``grad_max``
            (max |mu_E - mu(theta)|), and the inner-loop counters ``n_backward``, ``n_forward``
            and ``work`` (cumulative non-zeros of P touched: 2 T nnz(P) per iteration);
            ``mu_expert`` (k,) and ``converged`` (bool) as single values.
    """
    cfg = make_config(MaxEntConfig, config, settings, what="MaxEnt IRL")
    lr, tol, l2 = cfg.lr, cfg.tol, cfg.l2
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    state_features = features is None or np.ndim(features) == 2
    phi = check_features(mdp, features)
    k = phi.shape[2]
    theta = np.zeros(k) if theta_init is None else check_finite_array("theta_init", theta_init, (k,)).copy()
    rho_E = _expert_occupancy(mdp, demonstrations, expert_policy, T)

    P = transition_matrix(mdp)
    nnz = int(np.count_nonzero(mdp.P))  # the work of one product with P, dense or sparse
    mu_E = occupancy_features(rho_E, phi)  # the expert's feature expectations
    m, v = np.zeros(k), np.zeros(k)           # Adam's moment estimates
    beta1, beta2, adam_eps = 0.9, 0.999, 1e-12
    history: dict[str, Any] = {"theta": [], "log_likelihood": [], "grad_max": [], "n_backward": [],
                               "n_forward": [], "work": [], "mu_expert": mu_E, "converged": False}
    n_solves = 0
    for it in tqdm(range(1, cfg.n_iters + 1), disable=not verbose, desc="MaxEnt IRL"):
        # ALGO LOGIC: the inner loop: the soft-optimal policy of the current reward, and where it goes
        reward = linear_reward(phi, theta)
        pi, V = soft_backward_pass(P, reward, T)
        rho = forward_pass(P, mdp.mu0, pi)
        n_solves += 1
        # the gradient of the log-likelihood: expert's minus the model's feature expectations
        grad = mu_E - occupancy_features(rho, phi) - l2 * theta
        history["theta"].append(theta.copy())
        history["log_likelihood"].append(float(theta @ mu_E - mdp.mu0 @ V[0] - 0.5 * l2 * theta @ theta))
        history["grad_max"].append(float(np.max(np.abs(grad))))
        history["n_backward"].append(n_solves)
        history["n_forward"].append(n_solves)
        history["work"].append(2 * T * nnz * n_solves)
        if history["grad_max"][-1] < tol:
            history["converged"] = True
            break
        # the outer loop: one Adam step of gradient ASCENT on theta
        m = beta1 * m + (1 - beta1) * grad
        v = beta2 * v + (1 - beta2) * grad**2
        theta = theta + lr * (m / (1 - beta1**it)) / (np.sqrt(v / (1 - beta2**it)) + adam_eps)

    reward = reward[:, 0] if state_features else reward
    return reward, pi, history


# ---------------------------------------------------------------------------------------------
# Reward transfer: is the learned reward still right when the dynamics change?
# ---------------------------------------------------------------------------------------------


def reward_transfer(mdp_new, learned_reward, bc_policy, *, true_reward=None,
                    horizon: int | None = None) -> dict:
    """The exact comparison of what each learner does in NEW dynamics ``mdp_new``.

    - ``optimal``: the optimal policy of the TRUE reward in the new dynamics (the best possible);
    - ``irl``: the optimal policy of ``learned_reward`` ((S,) or (S, A)), re-optimised by exact DP
      in the new dynamics: what IRL gives once you run RL on its reward;
    - ``bc``: ``bc_policy`` ((S, A) or (T, S, A)) carried over unchanged: what a copied policy does.

    Every policy is scored exactly under the true reward (default ``-mdp_new.cost``) in the new
    dynamics. Any reward learner plugs in (MaxEnt IRL, Bayesian IRL's posterior mean, AIRL's
    reward as a table), and any policy learner as ``bc_policy``.

    Returns a dict: ``return_optimal``, ``return_irl``, ``return_bc`` (expected true returns,
    sum_t E[r(s_t, a_t)]), ``regret_irl`` and ``regret_bc`` (return_optimal minus each),
    ``success_optimal``, ``success_irl``, ``success_bc`` (P(s_T is a success state)) and the three
    policies (``pi_optimal``, ``pi_irl``: (T, S, A) one-hot; ``pi_bc``: (T, S, A)).
    """
    mdp_new = check_mdp(mdp_new)
    T = check_horizon(horizon, default=mdp_new.horizon)
    r_true = -mdp_new.cost if true_reward is None else per_state_action(mdp_new, true_reward, "true_reward")
    r_learned = per_state_action(mdp_new, learned_reward, "learned_reward")
    bc_policy = policy_table(mdp_new, bc_policy, T, name="bc_policy")
    pi_opt, _ = optimal_policy(mdp_new, T, cost=-r_true)
    pi_irl, _ = optimal_policy(mdp_new, T, cost=-r_learned)
    out = {}
    for name, pi in [("optimal", pi_opt), ("irl", pi_irl), ("bc", bc_policy)]:
        out[f"return_{name}"] = expected_return(mdp_new, pi, T, reward=r_true)
        d_last = state_distributions(mdp_new, pi, T)[-1]  # d^{T-1}, then one more step to s_T
        s_T = np.einsum("s,sa,sap->p", d_last, policy_table(mdp_new, pi, T)[-1], mdp_new.P)
        out[f"success_{name}"] = float(s_T @ mdp_new.success)
        out[f"pi_{name}"] = pi
    out["regret_irl"] = out["return_optimal"] - out["return_irl"]
    out["regret_bc"] = out["return_optimal"] - out["return_bc"]
    return out
