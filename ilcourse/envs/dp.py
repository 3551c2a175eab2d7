"""Exact dynamic programming on tabular MDPs: the optimal and the soft-optimal (maximum-entropy)
finite-horizon policies.

These solvers sit beside the MDPs (layer ``envs``) because the tasks' experts are defined by them
(``optimal_expert``, here) and because everything above, ``theory`` and the IRL algorithms, needs them.
Costs follow ``ilcourse.envs.tabular``: C(s, a) in [0, 1], t = 0 .. T-1, ``horizon`` defaults to
``mdp.horizon``.

References:
    Bellman (1957); Puterman (1994), "Markov decision processes", ch. 4 (finite horizon).
    Ziebart, Maas, Bagnell & Dey (2008), "Maximum entropy inverse reinforcement learning", AAAI;
        Ziebart, Bagnell & Dey (2010) for the soft (causal) Bellman backup.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from ilcourse.envs.tabular import TabularMDP, TabularPolicy
from ilcourse.utils import check_horizon

# Two actions whose Q-values differ by less than this are a tie (broken towards the lower
# index), so that rounding in sums such as 0.1 + 0.2 does not decide which action is "optimal".
TIE_TOLERANCE = 1e-9


def check_mdp(mdp) -> TabularMDP:
    """``mdp`` (or the TabularMDP under its Gymnasium wrappers), else a TypeError naming it."""
    base = getattr(mdp, "unwrapped", mdp)
    if not isinstance(base, TabularMDP):
        raise TypeError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    return base


def per_state_action(mdp: TabularMDP, values, name: str) -> np.ndarray:
    """A cost or reward given per state (S,) or per state-action (S, A), as (S, A); finite, else a
    ValueError naming ``name``."""
    S, A = mdp.n_states, mdp.n_actions
    values = np.asarray(values, dtype=float)
    if values.shape == (S,):
        values = np.repeat(values[:, None], A, axis=1)
    if values.shape != (S, A) or not np.all(np.isfinite(values)):
        raise ValueError(
            f"{name} must be finite with shape (S,) = ({S},) or (S, A) = ({S}, {A}), "
            f"got shape {values.shape}"
        )
    return values


def _horizon(mdp: TabularMDP, horizon) -> int:
    return check_horizon(horizon, default=mdp.horizon)


# ---------------------------------------------------------------------------------------------
# Dynamic programming
# ---------------------------------------------------------------------------------------------


def optimal_q(mdp, horizon: int | None = None, cost=None) -> tuple[np.ndarray, np.ndarray]:
    """Finite-horizon Bellman backup (costs, minimised), from V*_T = 0 backwards:

        Q*_t(s, a) = C(s, a) + sum_{s'} P(s' | s, a) V*_{t+1}(s'),   V*_t(s) = min_a Q*_t(s, a).

    Returns Q (T, S, A) and V (T + 1, S); J(pi*) = mu0 @ V[0].
    """
    mdp = check_mdp(mdp)
    T = _horizon(mdp, horizon)
    C = mdp.cost if cost is None else per_state_action(mdp, cost, "cost")
    Q = np.zeros((T, mdp.n_states, mdp.n_actions))
    V = np.zeros((T + 1, mdp.n_states))
    for t in reversed(range(T)):
        Q[t] = C + mdp.P @ V[t + 1]
        V[t] = Q[t].min(axis=1)
    return Q, V


def optimal_policy(mdp, horizon: int | None = None, cost=None) -> tuple[np.ndarray, np.ndarray]:
    """The optimal time-dependent policy pi*[t, s, a] (T, S, A), one-hot, and V* (T + 1, S).

    pi*_t(s) = argmin_a Q*_t(s, a) (see ``optimal_q``); ties go to the lowest action index.
    """
    Q, V = optimal_q(mdp, horizon, cost)
    # First action within TIE_TOLERANCE of the minimum.
    best = np.argmax(Q <= Q.min(axis=-1, keepdims=True) + TIE_TOLERANCE, axis=-1)
    return np.eye(Q.shape[-1])[best], V


def soft_optimal_policy(mdp, reward, horizon: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Maximum-entropy (soft) finite-horizon DP for ``reward`` (S,) or (S, A), from V_T = 0:

        Q_t(s, a) = r(s, a) + sum_{s'} P(s' | s, a) V_{t+1}(s'),
        V_t(s)    = log sum_a exp Q_t(s, a)          (computed stably with logsumexp),
        pi_t(a|s) = exp(Q_t(s, a) - V_t(s)).

    pi maximises E[sum_t r(s_t, a_t) - log pi_t(a_t | s_t)] and that maximum is mu0 @ V[0]
    (Ziebart et al. 2008; 2010). Returns pi (T, S, A) and V (T + 1, S).
    """
    mdp = check_mdp(mdp)
    T = _horizon(mdp, horizon)
    r = per_state_action(mdp, reward, "reward")
    pi = np.zeros((T, mdp.n_states, mdp.n_actions))
    V = np.zeros((T + 1, mdp.n_states))
    for t in reversed(range(T)):
        Q = r + mdp.P @ V[t + 1]
        V[t] = logsumexp(Q, axis=1)
        pi[t] = np.exp(Q - V[t][:, None])
    return pi, V


# ---------------------------------------------------------------------------------------------
# The tabular tasks' expert
# ---------------------------------------------------------------------------------------------


def optimal_expert(mdp, horizon: int | None = None) -> TabularPolicy:
    """pi_expert: the optimal policy of finite-horizon DP, made stationary (a deterministic
    ``TabularPolicy``).

    The finite-horizon optimal policy pi*_t can depend on t (near the end, actions that only
    pay off later tie). The expert plays pi*_0, the optimal first action with the whole horizon
    T = ``horizon`` (default ``mdp.horizon``) to go, in every state; ties go to the lowest action
    index. On the chains pi*_t = pi*_0 wherever it matters, so this expert is exactly optimal.
    """
    pi_star, _ = optimal_policy(mdp, horizon)
    return TabularPolicy(pi_star[0])
