"""Exact pieces shared by the tabular inverse-RL algorithms (``maxent_irl``, ``bayesian_irl``).

IRL asks which reward r makes the expert's behaviour (near-)optimal. On a ``TabularMDP`` every
quantity it needs can be computed exactly; this module holds the ones both algorithms use:

- linear rewards r_theta(s, a) = phi(s, a) . theta from state features (S, k) or state-action
  features (S, A, k);
- demonstrations (lists of ``ilcourse.data.Trajectory`` of exactly T actions, or a pair of integer
  arrays ``(states (N, T), actions (N, T))``), checked against the MDP, and their empirical
  occupancy rho_D[t, s, a] = (1/N) #{i : s_t^i = s, a_t^i = a};
- a vectorised sampler of demonstrations (the exact occupancy rho_pi[t, s, a] = d_pi^t(s) pi_t(a | s)
  of a policy, which ``demo_occupancy`` estimates, is ``ilcourse.theory.policy_occupancy``);
- the two reasons the IRL problem is ill-posed, as exact checks: a constant reward (every policy
  optimal) and potential-based shaping (Ng, Harada & Russell 1999; every optimal policy unchanged).

Conventions of ``ilcourse.envs.tabular``: t = 0 .. T-1, T = ``horizon`` (default ``mdp.horizon``),
rewards r(s_t, a_t) for t < T only (no reward after the last action), P[s, a, s'] = P(s' | s, a).
"""

from __future__ import annotations

import numpy as np

from ilcourse.data import Trajectory
from ilcourse.envs.dp import check_mdp, per_state_action
from ilcourse.theory import policy_table
from ilcourse.utils import check_finite_array, check_horizon, check_positive_int

# ---------------------------------------------------------------------------------------------
# Features and linear rewards
# ---------------------------------------------------------------------------------------------


def check_features(mdp, features=None) -> np.ndarray:
    """phi as a state-action array (S, A, k): state features (S, k) are repeated over actions.

    ``features=None`` takes ``mdp.features``.
    """
    mdp = check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    phi = mdp.features if features is None else features
    phi = np.asarray(phi, dtype=float)
    if phi.ndim == 2 and phi.shape[0] == S:
        phi = np.repeat(phi[:, None, :], A, axis=1)
    if phi.ndim != 3 or phi.shape[:2] != (S, A) or phi.shape[2] < 1:
        raise ValueError(
            f"features must have shape (S, k) = ({S}, k) or (S, A, k) = ({S}, {A}, k) with k >= 1, "
            f"got shape {phi.shape}"
        )
    return check_finite_array("features", phi)


def linear_reward(phi: np.ndarray, theta) -> np.ndarray:
    """r_theta(s, a) = phi(s, a) . theta, shape (S, A), for phi (S, A, k) and theta (k,)."""
    theta = check_finite_array("theta", theta, (phi.shape[2],))
    return phi @ theta


# ---------------------------------------------------------------------------------------------
# Demonstrations and occupancies
# ---------------------------------------------------------------------------------------------


def check_demonstrations(mdp, demonstrations, horizon: int | None = None):
    """``(states (N, T), actions (N, T))`` integer arrays of the demonstrations s_t, a_t, t < T.

    Accepts a list of ``Trajectory`` (obs s_0..s_T, acts a_0..a_{T-1}: integer states and actions
    of ``mdp``) or a pair of integer arrays (states with T or T + 1 columns, actions with T).
    Every demonstration must have exactly T = ``horizon`` actions: the exact sums of IRL count
    T rewards per episode, as ``TabularMDP`` episodes do.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    if isinstance(demonstrations, tuple) and len(demonstrations) == 2:
        states, actions = (np.asarray(x) for x in demonstrations)
    else:
        trajs = list(demonstrations) if demonstrations is not None else []
        if not trajs:
            raise ValueError("demonstrations must hold at least one trajectory, got none")
        for i, traj in enumerate(trajs):
            if not isinstance(traj, Trajectory):
                raise TypeError(f"demonstrations[{i}] must be a Trajectory, got {type(traj).__name__}")
            if len(traj) != T:
                raise ValueError(f"demonstrations[{i}] must have horizon = {T} actions, got {len(traj)}")
        states = np.stack([np.asarray(traj.obs) for traj in trajs])
        actions = np.stack([np.asarray(traj.acts) for traj in trajs])
    if states.ndim != 2 or actions.ndim != 2 or actions.shape[1] != T or len(states) != len(actions) \
            or states.shape[1] not in (T, T + 1) or len(states) == 0:
        raise ValueError(
            f"demonstrations must be (states (N, {T}) or (N, {T + 1}), actions (N, {T})) with N >= 1, "
            f"got states {states.shape} and actions {actions.shape}"
        )
    for name, arr, n in [("states", states, mdp.n_states), ("actions", actions, mdp.n_actions)]:
        if not np.issubdtype(arr.dtype, np.integer) and not (
            np.issubdtype(arr.dtype, np.floating) and np.all(arr == np.round(arr))
        ):
            raise ValueError(f"demonstration {name} must be integers in [0, {n}), got dtype {arr.dtype}")
        if arr.min() < 0 or arr.max() >= n:
            raise ValueError(
                f"demonstration {name} must be in [0, {n}), got values from {arr.min()} to {arr.max()}"
            )
    return states[:, :T].astype(int), actions.astype(int)


def demo_occupancy(mdp, demonstrations, horizon: int | None = None) -> np.ndarray:
    """The empirical occupancy rho_D[t, s, a] = (1/N) #{i : s_t^i = s, a_t^i = a}, shape (T, S, A).

    Each rho_D[t] sums to 1; sum_t rho_D . phi is the demonstrations' feature expectation mu_D.
    """
    mdp = check_mdp(mdp)
    states, actions = check_demonstrations(mdp, demonstrations, horizon)
    N, T = actions.shape
    rho = np.zeros((T, mdp.n_states, mdp.n_actions))
    t = np.broadcast_to(np.arange(T), (N, T))
    np.add.at(rho, (t, states, actions), 1.0 / N)
    return rho


def sample_demonstrations(mdp, pi, n_demos: int, *, horizon: int | None = None, seed: int = 0):
    """``n_demos`` episodes of pi (stationary (S, A) or time-dependent (T, S, A)), all sampled at once.

    Returns a list of ``Trajectory`` (obs s_0..s_T, acts a_0..a_{T-1}, rews -C(s_t, a_t)).
    Same seed, same demonstrations.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    pi = policy_table(mdp, pi, T)
    n_demos = check_positive_int("n_demos", n_demos)
    rng = np.random.default_rng(seed)

    def draw(p):  # one sample per row of the (N, n) probabilities p, by inverting the CDF
        u = rng.random((len(p), 1))
        return np.minimum((u > np.cumsum(p, axis=1)).sum(axis=1), p.shape[1] - 1)

    states = np.zeros((n_demos, T + 1), dtype=int)
    actions = np.zeros((n_demos, T), dtype=int)
    states[:, 0] = draw(np.broadcast_to(mdp.mu0, (n_demos, mdp.n_states)))
    for t in range(T):
        actions[:, t] = draw(pi[t, states[:, t]])
        states[:, t + 1] = draw(mdp.P[states[:, t], actions[:, t]])
    rews = -mdp.cost[states[:, :-1], actions]
    return [Trajectory(obs=s, acts=a, rews=r) for s, a, r in zip(states, actions, rews)]


def log_likelihood_of_policy(mdp, pi, rho_expert) -> float:
    """sum_{t, s, a} rho_E[t, s, a] log pi_t(a | s): the mean log-probability that pi gives to the
    expert's actions (per demonstration; with an empirical rho_E, the average over demonstrations
    of sum_t log pi_t(a_t | s_t)). A zero-probability action the expert took gives -inf."""
    T = rho_expert.shape[0]
    pi = policy_table(mdp, pi, T)
    with np.errstate(divide="ignore"):
        logp = np.where(rho_expert > 0, np.log(np.where(rho_expert > 0, pi, 1.0)), 0.0)
    return float(np.sum(rho_expert * logp))


# ---------------------------------------------------------------------------------------------
# Ill-posedness, exactly: rewards that change nothing about which behaviour is optimal
# ---------------------------------------------------------------------------------------------


def optimal_q_time(mdp, reward, horizon: int | None = None) -> np.ndarray:
    """Q*_t(s, a) (T, S, A) for a reward that may depend on time: (S,), (S, A) or (T, S, A).

        Q*_t(s, a) = r_t(s, a) + sum_{s'} P(s' | s, a) max_{a'} Q*_{t+1}(s', a'),   Q*_T = 0.
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    r = np.asarray(reward, dtype=float)
    r = r if r.shape == (T, mdp.n_states, mdp.n_actions) else np.broadcast_to(
        per_state_action(mdp, r, "reward"), (T, mdp.n_states, mdp.n_actions))
    check_finite_array("reward", r)
    Q = np.zeros((T, mdp.n_states, mdp.n_actions))
    V_next = np.zeros(mdp.n_states)
    for t in reversed(range(T)):
        Q[t] = r[t] + mdp.P @ V_next
        V_next = Q[t].max(axis=1)
    return Q


def optimal_action_sets(Q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The bool mask (T, S, A) of optimal actions: Q*_t(s, a) within ``tol`` of max_a Q*_t(s, a).

    A deterministic policy is optimal iff it only picks actions in these sets (at reachable states).
    """
    return Q >= Q.max(axis=-1, keepdims=True) - tol


def shaped_reward(mdp, reward, potential, horizon: int | None = None) -> np.ndarray:
    """Potential-based shaping (Ng, Harada & Russell 1999) for a finite horizon, shape (T, S, A):

        r'_t(s, a) = r(s, a) + sum_{s'} P(s' | s, a) Phi_{t+1}(s') - Phi_t(s),   Phi_T = 0.

    The added term is E[Phi_{t+1}(s_{t+1}) | s_t, a_t] - Phi_t(s_t) (Ng et al.'s F(s, a, s') =
    Phi(s') - Phi(s), undiscounted, with the next state averaged out), so in expectation the added
    terms telescope to -Phi_0(s_0) (along every trajectory if P is deterministic): every policy's
    expected return moves by the same amount from a given start state, and
    Q'_t(s, a) = Q_t(s, a) - Phi_t(s): the optimal (and the soft-optimal) policy is unchanged
    while the reward changes almost everywhere.
    ``potential``: (S,) (the same Phi_t = Phi for t < T) or (T, S). Phi_T = 0 is what makes the
    finite-horizon version exact (with Phi_T = Phi the last step would see Phi(s_T)).
    """
    mdp = check_mdp(mdp)
    T = check_horizon(horizon, default=mdp.horizon)
    r = per_state_action(mdp, reward, "reward")
    phi = np.asarray(potential, dtype=float)
    if phi.shape == (mdp.n_states,):
        phi = np.broadcast_to(phi, (T, mdp.n_states))
    if phi.shape != (T, mdp.n_states):
        raise ValueError(
            f"potential must have shape (S,) = ({mdp.n_states},) or (T, S) = ({T}, {mdp.n_states}), "
            f"got shape {np.shape(potential)}"
        )
    phi = check_finite_array("potential", phi)
    phi_next = np.vstack([phi[1:], np.zeros((1, mdp.n_states))])  # Phi_{t+1}, with Phi_T = 0
    return r[None] + np.einsum("sap,tp->tsa", mdp.P, phi_next) - phi[:, :, None]


def tabular_bc(rho_expert) -> np.ndarray:
    """Behaviour cloning on a tabular MDP, in the limit of its data: pi_BC(a | s) (S, A) is the
    expert's action frequency at s, sum_t rho_E[t, s, a] / sum_{t, a} rho_E[t, s, a], the maximum-
    likelihood (cross-entropy) fit of a table. Where the data has no state s, uniform (1/A each).
    With an exact rho_E it is what BC learns from infinite data; with an empirical one, what BC
    learns from those demonstrations: the sampled frequencies.
    """
    rho = np.asarray(rho_expert, dtype=float)
    if rho.ndim != 3 or not np.all(np.isfinite(rho)) or np.any(rho < 0):
        raise ValueError(
            f"rho_expert must be a finite non-negative (T, S, A) occupancy, got shape {rho.shape}")
    counts = rho.sum(axis=0)  # how often a was taken in s, over all steps
    seen = counts.sum(axis=1) > 0
    A = counts.shape[1]
    return np.where(seen[:, None], counts / np.where(seen, counts.sum(axis=1), 1.0)[:, None], 1.0 / A)
