"""Exact quantities on tabular MDPs (no sampling): d_pi^t, the occupancies rho_pi (step by step and
discounted) and feature expectations, J(pi), epsilon, TV, DP, the bounds, and
the exact analyses of imitation (the idealised learner ``imitate_with_error``, ``tabular_dagger``).

A policy is an array: ``pi[s, a] = pi(a | s)`` (stationary, shape (S, A)) or ``pi[t, s, a]``
(time-dependent, shape (T, S, A)); every function takes both. An object with a ``probs`` table
(a ``TabularPolicy``, e.g. the expert ``envs.dp.optimal_expert(mdp)``) is read as its table.
Costs follow ``ilcourse.envs.tabular``: C(s, a) in [0, 1], t = 0 .. T-1, and ``horizon``
defaults to ``mdp.horizon``.

References:
    Ross & Bagnell (2010), "Efficient reductions for imitation learning", AISTATS (Thm 2.1: BC).
    Ross, Gordon & Bagnell (2011), "A reduction of imitation learning and structured prediction
        to no-regret online learning", AISTATS (Thm 2.2: forward training's u T epsilon; Thm 3.2:
        DAgger).
    Ziebart, Maas, Bagnell & Dey (2008), "Maximum entropy inverse reinforcement learning", AAAI;
        Ziebart, Bagnell & Dey (2010) for the soft (causal) Bellman backup used here.
"""

from __future__ import annotations

import numpy as np

from ilcourse.envs.dp import check_mdp, optimal_q, per_state_action
from ilcourse.envs.tabular import TabularMDP
from ilcourse.utils import (
    beta_at,
    beta_schedule,
    check_horizon,
    check_number,
    check_positive_int,
    check_probability,
)


def policy_table(mdp: TabularMDP, pi, horizon: int, name: str = "pi") -> np.ndarray:
    """``pi`` as a (T, S, A) array pi[t, s, a] (a stationary pi is repeated T times), checked: the
    shape, and probabilities summing to 1 over a (else a ValueError naming ``name``)."""
    S, A, T = mdp.n_states, mdp.n_actions, horizon
    pi = np.asarray(getattr(pi, "probs", pi), dtype=float)
    if pi.shape == (S, A):
        pi = np.broadcast_to(pi, (T, S, A))
    elif pi.shape != (T, S, A):
        raise ValueError(
            f"{name} must have shape (S, A) = ({S}, {A}) or (T, S, A) = ({T}, {S}, {A}), "
            f"got shape {pi.shape}"
        )
    if not np.all(np.isfinite(pi)) or np.any(pi < 0) or not np.allclose(pi.sum(-1), 1, atol=1e-8):
        raise ValueError(f"{name} must hold probabilities pi(a | s) >= 0 summing to 1 over a")
    return pi



# ---------------------------------------------------------------------------------------------
# Where a policy goes, and what it costs
# ---------------------------------------------------------------------------------------------


def state_distributions(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """d_pi^t for t = 0 .. T-1, shape (T, S): the distribution of s_t when following pi.

        d^0 = mu0,   d^{t+1}(s') = sum_{s, a} d^t(s) pi_t(a | s) P(s' | s, a).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    pi = policy_table(mdp, pi, T)
    d = np.zeros((T, mdp.n_states))
    d[0] = mdp.mu0
    for t in range(T - 1):
        d[t + 1] = np.einsum("s,sa,sap->p", d[t], pi[t], mdp.P)
    return d


def average_visitation(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """d_pi(s) = (1/T) sum_t d_pi^t(s), shape (S,): the state distribution BC trains on."""
    return state_distributions(mdp, pi, horizon).mean(axis=0)


def visited_states(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """The states pi reaches with probability > 0 at some t < T (sorted indices).

    For the expert these are the only states in its demonstrations: the ``known_states`` of BC.
    """
    return np.flatnonzero(state_distributions(mdp, pi, horizon).sum(axis=0) > 0)


def expected_cost(mdp, pi, horizon: int | None = None, cost=None) -> float:
    """J(pi) = sum_{t=0}^{T-1} E_{s ~ d_pi^t, a ~ pi_t(.|s)}[C(s, a)], the expected total cost.

    ``cost`` (S,) or (S, A) replaces ``mdp.cost`` (e.g. to score a policy under another cost).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    C = mdp.cost if cost is None else per_state_action(mdp, cost, "cost")
    pi = policy_table(mdp, pi, T)
    d = state_distributions(mdp, pi, T)
    return float(np.einsum("ts,tsa,sa->", d, pi, C))


def expected_return(mdp, pi, horizon: int | None = None, reward=None) -> float:
    """sum_t E[r(s_t, a_t)] with ``reward`` (S,) or (S, A), default r = -C (so it is -J(pi))."""
    mdp = check_mdp(mdp)
    r = -mdp.cost if reward is None else per_state_action(mdp, reward, "reward")
    return -expected_cost(mdp, pi, horizon, cost=-r)


def policy_occupancy(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """The state-action occupancy rho_pi[t, s, a] = d_pi^t(s) pi_t(a | s), shape (T, S, A): where pi
    is, and what it does there, at each step (each rho_pi[t] sums to 1).

    The one finite-horizon occupancy of the package: GAIL's normalised occupancy is its mean over t
    (``tabular_gail.occupancy``), feature expectations its sum against the features
    (``occupancy_features``); ``discounted_occupancy`` is the infinite-horizon discounted one.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    pi = policy_table(mdp, pi, T)
    return state_distributions(mdp, pi, T)[:, :, None] * pi


def occupancy_features(rho, phi) -> np.ndarray:
    """mu = sum_{t, s, a} rho[t, s, a] phi(s, a), shape (k,): the feature expectations of an
    occupancy rho (T, S, A), exact (``policy_occupancy``) or empirical (a demonstrations' counts),
    for state features phi (S, k) or state-action features (S, A, k)."""
    rho, phi = np.asarray(rho, dtype=float), np.asarray(phi, dtype=float)
    if rho.ndim != 3 or phi.ndim not in (2, 3) or phi.shape[: phi.ndim - 1] != rho.shape[1 : phi.ndim]:
        raise ValueError(f"rho must be (T, S, A) and phi (S, k) or (S, A, k) of the same S (and A), got "
                         f"rho {rho.shape} and phi {phi.shape}")
    if phi.ndim == 2:  # state features: the same phi(s) for every action
        return np.einsum("tsa,sk->k", rho, phi)
    return np.einsum("tsa,sak->k", rho, phi)


def feature_expectations(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """mu(pi) = E[sum_t phi(s_t)] = sum_t d_pi^t @ features, shape (k,) (Ziebart et al. 2008): the
    ``occupancy_features`` of pi's occupancy with the state features ``mdp.features``.

    MaxEnt IRL matches these between the learner and the expert.
    """
    mdp = check_mdp(mdp)
    return occupancy_features(policy_occupancy(mdp, pi, horizon), mdp.features)


def discounted_occupancy(mdp, pi, *, gamma: float = 0.9) -> np.ndarray:
    """rho_pi(s, a, s') = (1 - gamma) sum_t gamma^t Pr(s_t = s, a_t = a, s_{t+1} = s'), shape (S, A, S),
    a distribution (sums to 1), for a stationary pi (S, A): the infinite-horizon discounted occupancy
    of AIRL's theory. The state part solves d = (1 - gamma) mu0 + gamma P_pi^T d exactly."""
    mdp = check_mdp(mdp)
    gamma = check_number("gamma", gamma, 0.0, 1.0, high_open=True)  # discounted, infinite horizon
    pi = np.asarray(getattr(pi, "probs", pi), dtype=float)
    if pi.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"pi must have shape (S, A) = ({mdp.n_states}, {mdp.n_actions}), got {pi.shape}")
    P_pi = np.einsum("sa,sap->sp", pi, mdp.P)
    d = np.linalg.solve(np.eye(mdp.n_states) - gamma * P_pi.T, (1 - gamma) * mdp.mu0)
    return d[:, None, None] * pi[:, :, None] * mdp.P


def total_variation(p, q):
    """TV(p, q) = 1/2 sum_s |p(s) - q(s)|, of (S,) arrays, or row by row of (T, S) arrays."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if p.shape != q.shape or p.ndim not in (1, 2):
        raise ValueError(
            f"p and q must have the same shape, (S,) or (T, S), got {p.shape} and {q.shape}"
        )
    tv = 0.5 * np.abs(p - q).sum(axis=-1)
    return float(tv) if p.ndim == 1 else tv


def per_step_error(mdp, pi, pi_expert, horizon: int | None = None, under: str = "expert") -> float:
    """epsilon = (1/T) sum_t E_{s ~ d^t}[ pi_t(a != pi_expert(s) | s) ], the expected 0-1 loss.

    ``under='expert'``: d^t = d_expert^t, the epsilon of BC's bound (Ross & Bagnell 2010,
    Thm 2.1), the error measured on the expert's own states, i.e. on the training distribution.
    ``under='learner'``: d^t = d_pi^t, the error on the learner's own states, the epsilon of
    J(pi) <= J(pi*) + u T epsilon (forward training's bound, Thm 2.2 of Ross, Gordon & Bagnell
    2011). DAgger's Thm 3.2 bounds it, for its best iterate, by the best-in-hindsight surrogate
    loss epsilon_N on the iterates' distributions plus O(1/N) terms (see ``dagger_bound``).
    ``pi_expert`` must be deterministic (one-hot rows).
    """
    return float(np.mean(per_step_errors(mdp, pi, pi_expert, horizon, under)))


# ---------------------------------------------------------------------------------------------
# Dynamic programming (the solvers live in ilcourse.envs.dp, beside the MDPs)
# ---------------------------------------------------------------------------------------------


def policy_q(mdp, pi, horizon: int | None = None, cost=None) -> tuple[np.ndarray, np.ndarray]:
    """Q^pi and V^pi of a fixed policy, by the backward recursion from V^pi_T = 0:

        Q^pi_t(s, a) = C(s, a) + sum_{s'} P(s' | s, a) V^pi_{t+1}(s'),
        V^pi_t(s)    = sum_a pi_t(a | s) Q^pi_t(s, a),

    the expected cost of taking a at step t and following pi afterwards. Returns Q (T, S, A) and
    V (T + 1, S); J(pi) = mu0 @ V[0]. (``optimal_q`` is the same recursion with min_a in place of
    the average over pi, and equals ``policy_q`` of any policy optimal at every step and state, such
    as ``optimal_policy``'s.)
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    C = mdp.cost if cost is None else per_state_action(mdp, cost, "cost")
    pi = policy_table(mdp, pi, T)
    Q = np.zeros((T, mdp.n_states, mdp.n_actions))
    V = np.zeros((T + 1, mdp.n_states))
    for t in reversed(range(T)):
        Q[t] = C + mdp.P @ V[t + 1]
        V[t] = np.sum(pi[t] * Q[t], axis=1)
    return Q, V


def recoverability(mdp, horizon: int | None = None, pi_expert=None) -> float:
    """u = max_{t, s, a} Q^{pi*}_t(s, a) - Q^{pi*}_t(s, pi*): the most one wrong action can add
    to the expert's cost-to-go.

    Q^{pi*}_t(s, a) is the expected cost of taking a at step t and following the expert pi* from
    t + 1 on (``policy_q``), and Q^{pi*}_t(s, pi*) = V^{pi*}_t(s) its value when the expert acts
    at t too. This is the u of Ross, Gordon & Bagnell (2011, Thm 2.2 and Thm 3.2): the
    performance-difference lemma, J(pi) - J(pi*) = sum_t E_{s ~ d_pi^t}[Q^{pi*}_t(s, pi) -
    V^{pi*}_t(s)], turns a per-step disagreement with pi* into at most u of cost, so
    J(pi) <= J(pi*) + u T epsilon (``dagger_bound``). The max runs over every state, an upper bound
    on the max over the states the learner reaches, which is all the theorem needs.

    ``pi_expert``: the expert pi*, an (S, A) or (T, S, A) table or a ``TabularPolicy``; default
    (None) an optimal policy, for which Q^{pi*} = Q* and V^{pi*} = V* (``optimal_q``), so
    u = max Q*_t(s, a) - V*_t(s). The two coincide when the given expert is optimal at every step
    and in every state (a dynamic-programming solution is), not merely optimal for J from the
    start distribution: an expert that acts badly where it never goes has a larger Q^{pi*} there.
    For an expert that is not, its own Q^{pi*} is the one the bound needs (and the gap can
    be smaller or larger than with Q*). u ~ T on the cliff chain (a fall is forever),
    u -> 1 / p_return on the self-correcting chain once T >> 1 / p_return (the episode's end
    truncates it).
    """
    if pi_expert is None:
        Q, V = optimal_q(mdp, horizon)
    else:
        Q, V = policy_q(mdp, pi_expert, horizon)
    return float(np.max(Q - V[:-1, :, None]))


# ---------------------------------------------------------------------------------------------
# The bounds, and reading a growth rate off a curve
# ---------------------------------------------------------------------------------------------


def bc_bound(T, epsilon):
    """T^2 epsilon: behaviour cloning's J(pi) - J(pi_expert) <= T^2 epsilon, epsilon the 0-1 loss
    under d_expert and costs in [0, 1] (Ross & Bagnell 2010; Thm 2.1 in Ross, Gordon & Bagnell 2011)."""
    return np.asarray(T, dtype=float) ** 2 * epsilon


def dagger_bound(T, epsilon, u: float = 1.0):
    """u T epsilon, the leading term of DAgger's guarantee and the whole of forward training's.

    DAgger (Ross, Gordon & Bagnell 2011, AISTATS, Thm 3.2 with 4.1): with infinitely many rollouts
    per round, after N = O~(uT) rounds the best of the learned policies pi_hat_1 .. pi_hat_N (not
    the mixtures pi_i) has J(pi_hat) <= J(pi*) + u T epsilon_N + O(1), where

        epsilon_N = min_{pi in Pi} (1/N) sum_{i=1}^N E_{s ~ d_{pi_i}}[ l(s, pi) ]

    is the best-in-hindsight surrogate loss on the distributions d_{pi_i} of the policies DAgger
    actually ran (the mixtures beta_i pi* + (1 - beta_i) pi_hat_i), not a loss on the expert's
    states. The loss l must upper-bound the 0-1 loss and be bounded, l in [0, l_max] (and
    strongly convex, for Follow-The-Leader's no regret). The O(1) is dropped here: u T gamma_N (the
    regret, O~(1/N)) plus u T (l_max / N) sum_n min(1, T beta_n) (the beta term), both O~(uT/N).
    With m rollouts a round the bound holds with probability 1 - delta for the training loss
    eps_hat_N after m N = O(u^2 T^2 log(1 / delta)) trajectories (Thm 3.4 with 4.2).
    u is ``recoverability`` (the Q of the expert pi*).

    With epsilon = the 0-1 loss of one policy pi under its own state distributions
    (``per_step_error(..., under='learner')``), J(pi) - J(pi*) <= u T epsilon holds with no O(1):
    the performance-difference step, which is forward training's bound (Ross & Bagnell 2010;
    Thm 2.2 of Ross, Gordon & Bagnell 2011)."""
    return u * np.asarray(T, dtype=float) * epsilon


def fit_exponent(T, J) -> float:
    """k of the least-squares fit log J = a + k log T: J ~ T^k (k = 2 quadratic, 1 linear)."""
    T, J = np.asarray(T, dtype=float), np.asarray(J, dtype=float)
    if T.shape != J.shape or T.ndim != 1 or len(T) < 2:
        raise ValueError(
            f"T and J must be 1-D with the same length >= 2, got shapes {T.shape} and {J.shape}"
        )
    if np.any(T <= 0) or np.any(J <= 0):
        raise ValueError("T and J must be > 0 to take logs, got min T "
                         f"{T.min():.3g} and min J {J.min():.3g}")
    if np.ptp(T) == 0:
        raise ValueError("T must take at least two different values")
    k, _a = np.polyfit(np.log(T), np.log(J), 1)
    return float(k)


# ---------------------------------------------------------------------------------------------
# Behaviour cloning's gap, term by term, and the numbers of "any mistake is fatal"
# ---------------------------------------------------------------------------------------------


def per_step_errors(mdp, pi, pi_expert, horizon: int | None = None,
                    under: str = "expert") -> np.ndarray:
    """epsilon_t = E_{s ~ d^t}[ pi_t(a != pi_expert(s) | s) ] for t = 0 .. T-1, shape (T,).

    Their mean is ``per_step_error`` (the epsilon of Ross & Bagnell 2010, Thm 2.1, for
    ``under='expert'``); ``pi_expert`` must be deterministic.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    pi = policy_table(mdp, pi, T)
    pi_e = policy_table(mdp, pi_expert, T, name="pi_expert")
    if not np.all((pi_e == 0) | (pi_e == 1)):
        raise ValueError("pi_expert must be deterministic (every row one-hot)")
    if under not in ("expert", "learner"):
        raise ValueError(f"under must be 'expert' or 'learner', got {under!r}")
    d = state_distributions(mdp, pi_e if under == "expert" else pi, T)
    p_agree = (pi * pi_e).sum(axis=-1)  # pi_t(pi_expert(s) | s), shape (T, S)
    return np.sum(d * (1.0 - p_agree), axis=1)


def bc_gap_decomposition(mdp, pi, pi_expert, horizon: int | None = None) -> dict:
    """The gap J(pi) - J(pi_expert) split as in the proof of the T^2 epsilon bound.

    With c_pi(s) = sum_a pi_t(a | s) C(s, a) and d^t, d_E^t the two state distributions:

        gap   = sum_t (E_{d^t}[c_pi] - E_{d_E^t}[c_pi])  +  sum_t E_{d_E^t}[c_pi - c_E]
              =               shift                      +        on_expert        (exactly)
        shift     <= sum_tv   = sum_t TV(d^t, d_E^t)       (c_pi in [0, 1])
        sum_tv    <= coupling = sum_t sum_{k<t} epsilon_k  (P(left the expert's path by t))
        on_expert <= T_eps    = sum_t epsilon_t = T epsilon (a wrong action costs at most 1)

    so gap <= T epsilon + sum_t TV_t <= T epsilon + T (T - 1) epsilon <= T^2 epsilon
    (Ross & Bagnell 2010; Thm 2.1 in Ross, Gordon & Bagnell 2011). Costs are in [0, 1]
    (``TabularMDP`` checks it);
    ``pi_expert`` must be deterministic.

    Returns a dict of floats: ``gap``, ``shift``, ``on_expert``, ``sum_tv``, ``coupling``,
    ``T_eps``, ``epsilon`` and ``bound`` (= ``bc_bound(T, epsilon)``).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    pi = policy_table(mdp, pi, T)
    pi_e = policy_table(mdp, pi_expert, T, name="pi_expert")
    eps_t = per_step_errors(mdp, pi, pi_e, T)
    d, d_e = state_distributions(mdp, pi, T), state_distributions(mdp, pi_e, T)
    c_pi = np.einsum("tsa,sa->ts", pi, mdp.cost)  # expected cost of pi's action at (t, s)
    c_e = np.einsum("tsa,sa->ts", pi_e, mdp.cost)
    shift = float(np.sum((d - d_e) * c_pi))
    on_expert = float(np.sum(d_e * (c_pi - c_e)))
    epsilon = float(eps_t.mean())
    return {
        "gap": shift + on_expert,
        "shift": shift,
        "on_expert": on_expert,
        "sum_tv": float(total_variation(d, d_e).sum()),
        # sum_{t<T} sum_{k<t} eps_k: eps_k counts once for every later step t = k+1 .. T-1
        "coupling": float(np.sum((T - 1 - np.arange(T)) * eps_t)),
        "T_eps": float(eps_t.sum()),
        "epsilon": epsilon,
        "bound": float(bc_bound(T, epsilon)),
    }


def _check_epsilon_T(epsilon, T):
    epsilon, T = np.asarray(epsilon, dtype=float), np.asarray(T, dtype=float)
    if np.any(~np.isfinite(epsilon)) or np.any(epsilon < 0) or np.any(epsilon > 1):
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon.tolist()}")
    if np.any(~np.isfinite(T)) or np.any(T < 0) or np.any(T != np.round(T)):
        raise ValueError(f"T must be a whole number of steps >= 0, got {T.tolist()}")
    return epsilon, T


def _scalar_or_array(x: np.ndarray):
    return float(x) if x.ndim == 0 else x


def no_mistake_probability(epsilon, T):
    """(1 - epsilon)^T: the probability of T steps without a mistake when each step errs
    independently with probability epsilon. Where any mistake is fatal (the cliff chain),
    this is the success rate."""
    epsilon, T = _check_epsilon_T(epsilon, T)
    return _scalar_or_array((1.0 - epsilon) ** T)


def success_lower_bound(epsilon, T):
    """max(0, 1 - T epsilon): P(no mistake in T steps) >= 1 - sum_t epsilon_t (union bound).

    It needs no independence, only that the per-step error on the expert's states averages
    epsilon: before the first mistake the learner IS on the expert's states. The floor is
    vacuous (0) once T epsilon >= 1.
    """
    epsilon, T = _check_epsilon_T(epsilon, T)
    return _scalar_or_array(np.maximum(0.0, 1.0 - T * epsilon))


# ---------------------------------------------------------------------------------------------
# Exact analyses of imitation: the idealised supervised learner, and DAgger computed exactly
# ---------------------------------------------------------------------------------------------


def imitate_with_error(mdp, pi_expert, epsilon: float, known_states, default="uniform"):
    """The idealised supervised learner: pi[s, a] (S, A) with 0-1 loss exactly epsilon where it
    was trained.

    On ``known_states`` (the states in its training data) it plays the expert's action with
    probability 1 - epsilon and spreads epsilon evenly over the other actions, so its per-step
    error there is epsilon (the epsilon of Ross & Bagnell 2010, Thm 2.1). On the other states it
    has never seen a label and plays ``default``: ``'uniform'`` (1/A each), an action index, or an
    (A,) distribution.

    BC is ``known_states = visited_states(mdp, pi_expert)``: only the expert's
    states. DAgger's limit is the states the learner itself visits, with labels there.

    Args:
        pi_expert: a deterministic (S, A) table, or a ``TabularPolicy`` (its ``probs``).
        known_states: state indices, or an (S,) bool mask.
    """
    mdp = check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    table = np.asarray(getattr(pi_expert, "probs", pi_expert), dtype=float)
    if table.shape != (S, A) or not np.all((table == 0) | (table == 1)) or not np.all(
        table.sum(1) == 1
    ):
        raise ValueError(
            f"pi_expert must be a deterministic (one-hot) table of shape ({S}, {A}), got "
            f"shape {table.shape}"
        )
    epsilon = check_probability("epsilon", epsilon)
    if A < 2:
        raise ValueError(f"mdp must have at least 2 actions to make a mistake, got {A}")
    known = np.asarray(known_states)
    if known.dtype == bool:
        if known.shape != (S,):
            raise ValueError(f"known_states as a mask must have shape ({S},), got {known.shape}")
    else:
        if known.size and (not np.issubdtype(known.dtype, np.integer) or known.min() < 0
                           or known.max() >= S):
            raise ValueError(f"known_states must be state indices in [0, {S}), got {known_states!r}")
        known = np.isin(np.arange(S), known)
    if isinstance(default, str):
        if default != "uniform":
            raise ValueError(
                f"default must be 'uniform', an action index or a distribution of shape ({A},), "
                f"got {default!r}"
            )
        default_row = np.full(A, 1.0 / A)
    elif isinstance(default, (int, np.integer)) and not isinstance(default, bool):
        if not 0 <= default < A:
            raise ValueError(f"default must be an action in [0, {A}), got {default}")
        default_row = np.eye(A)[default]
    else:
        default_row = np.asarray(default, dtype=float)
        if (default_row.shape != (A,) or np.any(default_row < 0)
                or not np.isclose(default_row.sum(), 1.0)):
            raise ValueError(
                f"default must be 'uniform', an action index or a distribution of shape ({A},), "
                f"got {default!r}"
            )
    # Known states: 1 - epsilon on the expert's action, epsilon / (A - 1) on each other one.
    learned = (1.0 - epsilon) * table + epsilon * (1.0 - table) / (A - 1)
    return np.where(known[:, None], learned, default_row[None, :])


def sample_visited_states(mdp, pi, n_episodes: int, horizon: int | None = None,
                          seed: int | np.random.Generator = 0) -> np.ndarray:
    """Run ``n_episodes`` episodes of ``pi`` (S, A) on the model of ``mdp`` and return an (S,) bool
    mask of the states at which an action was taken (t = 0 .. T-1): what a finite DAgger round
    actually gets to label. (``visited_states`` is its limit: every state with d_pi^t(s) > 0.)

    The episodes are simulated from P and mu0 directly (all at once), seeded by ``seed``.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    n_episodes = check_positive_int("n_episodes", n_episodes)
    pi = policy_table(mdp, pi, T)
    rng = np.random.default_rng(seed)

    def draw(probs):  # one categorical draw per row of probs (n, K), by inverting the CDF
        return np.minimum((rng.random((len(probs), 1)) > probs.cumsum(1)).sum(1), probs.shape[1] - 1)

    seen = np.zeros(mdp.n_states, dtype=bool)
    s = draw(np.broadcast_to(mdp.mu0, (n_episodes, mdp.n_states)))
    for t in range(T):
        seen[s] = True
        a = draw(pi[t, s])
        s = draw(mdp.P[s, a])
    return seen


def tabular_dagger(mdp, pi_expert, epsilon: float, n_rounds: int = 5, beta="pure",
                   horizon: int | None = None, default="uniform", episodes_per_round: int | None = None,
                   seed: int = 0):
    """DAgger with the idealised supervised learner; J and epsilon exact.

    The learner is ``imitate_with_error``: on the states it has labels for, it errs with
    probability ``epsilon``; elsewhere it plays ``default``. With ``n_rounds = 1`` (or beta = 1
    every round) this is behaviour cloning. ``beta`` is read by ``ilcourse.utils.beta_schedule``,
    as in ``ilcourse.algos.dagger``. Which states round n labels:

    - ``episodes_per_round=None`` (the limit of many episodes): every state that pi_mix reaches
      with positive probability. Then any beta_n < 1 labels all of them at once, so schedules
      with beta_2 < 1 give identical curves.
    - an int E: the states visited by E simulated episodes of pi_mix (``sample_visited_states``,
      seeded by ``seed + n``): a rare state is labelled only once some episode reaches it, so a
      large beta_n (the expert drives, the learner seldom strays) delays the labels DAgger needs.

    Returns ``(pi, history)``: the last learner's (S, A) table and per-round lists ``round``,
    ``beta``, ``J`` (exact expected total cost of pi_n), ``known_states`` (how many states have
    labels) and ``epsilon_learner`` (the 0-1 loss on the learner's own distribution).
    """
    mdp = check_mdp(mdp)
    beta_fn = beta_schedule(beta, n_rounds)
    if episodes_per_round is not None:
        episodes_per_round = check_positive_int("episodes_per_round", episodes_per_round)
    expert_table = np.asarray(getattr(pi_expert, "probs", pi_expert), dtype=float)
    known = np.zeros(mdp.n_states, dtype=bool)
    pi = None
    history: dict[str, list] = {"round": [], "beta": [], "J": [], "known_states": [], "epsilon_learner": []}
    for n in range(1, n_rounds + 1):
        beta_n = beta_at(beta_fn, n)
        if pi is None and beta_n != 1.0:
            raise ValueError(f"beta_1 must be 1 (there is no learner yet), got {beta_n}")
        # pi_mix = beta_n pi_expert + (1 - beta_n) pi_n: per step, a convex mixture of the tables
        pi_mix = expert_table if pi is None else beta_n * expert_table + (1 - beta_n) * pi
        if episodes_per_round is None:                                       # label every state
            known[visited_states(mdp, pi_mix, horizon)] = True               # reached w.p. > 0
        else:                                                                # ... or every state
            known |= sample_visited_states(mdp, pi_mix, episodes_per_round,  # E episodes visited
                                           horizon, seed=seed + n)
        pi = imitate_with_error(mdp, expert_table, epsilon, known, default)  # retrain on D
        history["round"].append(n)
        history["beta"].append(beta_n)
        history["J"].append(expected_cost(mdp, pi, horizon))
        history["known_states"].append(int(known.sum()))
        history["epsilon_learner"].append(per_step_error(mdp, pi, expert_table, horizon, under="learner"))
    return pi, history
