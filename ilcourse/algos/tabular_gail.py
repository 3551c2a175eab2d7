"""GAIL on a tabular MDP, exactly: occupancies, the optimal discriminator, the game's value and
GAIL's alternation computed with no sampling, so that notebook 06 checks the theory to 1e-6.

    occupancy(mdp, pi)                      rho_pi(s, a) = (1/T) sum_t d_pi^t(s) pi_t(a | s)
    optimal_discriminator(rho_E, rho_pi)    D*(s, a) = rho_E / (rho_E + rho_pi)
    gail_objective(D, rho_E, rho_pi)        E_rho_E[log D] + E_rho_pi[log(1 - D)]
                                            (= 2 JS(rho_E, rho_pi) - log 4 at D*)
    train(mdp, rho_E)                       alternate D's fit and a policy-gradient step on its reward

The label convention and the reward forms are GAIL's (``ilcourse.algos.gail``'s module docstring).
"""

from __future__ import annotations

import numpy as np
import torch

from ilcourse import theory
from ilcourse.algos.gail import check_reward_form, reward_from_d  # GAIL's reward forms, exactly


def occupancy(mdp, pi, horizon: int | None = None) -> np.ndarray:
    """The normalised state-action occupancy rho_pi(s, a) = (1/T) sum_t d_pi^t(s) pi_t(a | s),
    shape (S, A), a distribution over pairs (sums to 1): the step-by-step
    ``theory.policy_occupancy`` averaged over t, the distribution GAIL's discriminator samples."""
    return theory.policy_occupancy(mdp, pi, horizon).mean(axis=0)


def final_success(mdp, pi, horizon: int | None = None) -> float:
    """P(s_T is a success state): where the episode is after its last action a_{T-1}, exactly
    (``maxent_irl.reward_transfer``'s ``success_*``). ``pi`` (S, A) or (T, S, A)."""
    T = mdp.horizon if horizon is None else horizon
    table = theory.policy_table(mdp, pi, T)
    return _success_after(mdp, theory.state_distributions(mdp, table, T)[-1], table[-1])


def _success_after(mdp, d_last, pi_last) -> float:
    """P(s_T is a success state) from the last step's state distribution and policy (one step on)."""
    return float(np.einsum("s,sa,sap->p", d_last, pi_last, mdp.P) @ mdp.success)


def _check_occupancies(rho_expert, rho_policy) -> tuple[np.ndarray, np.ndarray]:
    p, q = np.asarray(rho_expert, dtype=np.float64), np.asarray(rho_policy, dtype=np.float64)
    if p.shape != q.shape:
        raise ValueError(f"rho_expert and rho_policy must have the same shape, got {p.shape} and {q.shape}")
    for name, x in [("rho_expert", p), ("rho_policy", q)]:
        if not np.all(np.isfinite(x)) or np.any(x < 0) or not np.isclose(x.sum(), 1.0, atol=1e-8):
            raise ValueError(f"{name} must be a distribution (finite, >= 0, sums to 1), got sum "
                             f"{x.sum():.6g} and min {x.min():.3g}")
    return p, q


def optimal_discriminator(rho_expert, rho_policy) -> np.ndarray:
    """D*(s, a) = rho_E / (rho_E + rho_pi) where rho_E + rho_pi > 0, and 1/2 elsewhere (no pair
    is ever seen there, so every D is optimal; 1/2 is the convention)."""
    p, q = _check_occupancies(rho_expert, rho_policy)
    total = p + q
    return np.divide(p, total, out=np.full_like(p, 0.5), where=total > 0)


def gail_objective(D, rho_expert, rho_policy) -> float:
    """V(D) = E_{rho_E}[log D] + E_{rho_pi}[log(1 - D)] (terms with zero weight count 0)."""
    p, q = _check_occupancies(rho_expert, rho_policy)
    D = np.asarray(D, dtype=np.float64)
    if D.shape != p.shape:
        raise ValueError(f"D must have the shape of the occupancies {p.shape}, got {D.shape}")
    if np.any((D < 0) | (D > 1)) or not np.all(np.isfinite(D)):
        raise ValueError("D must be probabilities in [0, 1]")
    with np.errstate(divide="ignore"):
        return float(np.sum(np.where(p > 0, p * np.log(np.where(p > 0, D, 1.0)), 0.0))
                     + np.sum(np.where(q > 0, q * np.log(np.where(q > 0, 1.0 - D, 1.0)), 0.0)))


def js_divergence(p, q) -> float:
    """JS(p, q) = KL(p || m) / 2 + KL(q || m) / 2 with m = (p + q) / 2, in nats."""
    p, q = _check_occupancies(p, q)
    m = (p + q) / 2

    def kl(a):  # KL(a || m), with 0 log 0 = 0
        ratio = np.where(a > 0, a, 1.0) / np.where(a > 0, m, 1.0)
        return float(np.sum(np.where(a > 0, a * np.log(ratio), 0.0)))

    return 0.5 * kl(p) + 0.5 * kl(q)


def fit_tabular_discriminator(rho_expert, rho_policy, *, n_steps: int = 40, seed: int = 0
                              ) -> tuple[np.ndarray, list]:
    """Train a table of logits f(s, a) on the EXACT logistic loss

        L(f) = -sum_{s,a} rho_E log sigmoid(f) - sum_{s,a} rho_pi log(1 - sigmoid(f))

    by Newton's method (iteratively reweighted least squares, the classical way to fit a logistic
    regression; here the loss is a sum of one convex function per cell, so each cell has its own
    1-D Newton step, clipped to +-5 for safety). Returns D = sigmoid(f) and the loss curve.

    Its minimiser is D* = rho_E / (rho_E + rho_pi); where one occupancy is 0 the optimum is at
    D = 0 or 1 (logit -inf or +inf), which Newton approaches by about one logit unit per step.
    Pairs neither occupancy visits keep their initial D (the loss does not depend on them).
    """
    p, q = _check_occupancies(rho_expert, rho_policy)
    f = 0.1 * np.random.default_rng(seed).standard_normal(p.shape)
    curve = []
    for _ in range(n_steps):
        D = 1.0 / (1.0 + np.exp(-f))
        curve.append(float(np.sum(p * np.logaddexp(0.0, -f)) + np.sum(q * np.logaddexp(0.0, f))))
        grad = (p + q) * D - p  # dL/df, zero exactly at D = p / (p + q)
        hess = (p + q) * D * (1.0 - D)
        step = np.divide(grad, hess, out=np.zeros_like(f), where=hess > 0)
        f = f - np.clip(step, -5.0, 5.0)
    return 1.0 / (1.0 + np.exp(-f)), curve


def train(mdp, rho_expert, *, n_iterations: int = 300, lr: float = 0.1,
          reward_form: str = "-log(1-D)", task_reward_weight: float = 0.0, eps: float = 1e-8,
          terminal_states=None, seed: int = 0):
    """Exact tabular GAIL: D = D*(rho_E, rho_pi) exactly, then one Adam step along the EXACT policy
    gradient of the per-step return E_{rho_pi}[r_D(s, a)] of a stationary softmax table pi_theta.

    With ``"-log(1-D)"`` and D = D*, that gradient is the gradient of -(2 JS - log 4) (envelope
    theorem: D* depends on pi, but dV/dD = 0 at D*), so this is gradient descent on
    JS(rho_E, rho_pi). The gradient is the policy-gradient theorem, computed exactly: with
    Q_t(s, a) = r(s, a) + sum_s' P(s'|s, a) V_{t+1}(s') and V_t(s) = sum_a pi(a|s) Q_t(s, a),

        dJ / dtheta(s, a) = (1/T) sum_t d_pi^t(s) pi(a|s) (Q_t(s, a) - V_t(s)).

    D is clipped to [eps, 1 - eps] so that log D stays finite where the expert never goes.
    ``rho_expert`` may come from another MDP (the expert demonstrated where the dynamics were
    different: question 3). ``task_reward_weight`` w adds w * (-C(s, a)), the task's own reward,
    to the discriminator's (GAIL + task reward).

    ``terminal_states`` (an (S,) bool mask) models an env that TERMINATES there, as sampled GAIL
    sees it: no pair is ever recorded after the end (both occupancies are restricted to the other
    states and renormalised) and no reward is paid there (r = 0, whatever D would say). Without it
    the goal is an absorbing state that D scores like any other (the fix of Kostrikov et al.).
    Returns ``(pi, history)``: pi (S, A) and
    per-iteration ``js``, ``success`` (exact probability that s_T, the state after the last action,
    is a success state: ``final_success``) and ``return`` (exact expected task return -J).
    """
    check_reward_form(reward_form)
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    p = _check_occupancies(rho_expert, np.full((S, A), 1.0 / (S * A)))[0]
    if p.shape != (S, A):
        raise ValueError(f"rho_expert must have shape (S, A) = ({S}, {A}), got {p.shape}")
    rng = np.random.default_rng(seed)
    theta = torch.as_tensor(np.zeros((S, A)) + 0.01 * rng.standard_normal((S, A))).requires_grad_(False)
    live = np.ones(S, bool) if terminal_states is None else ~np.asarray(terminal_states, dtype=bool)
    if live.shape != (S,):
        raise ValueError(f"terminal_states must be a bool mask of shape ({S},), got {live.shape}")
    if terminal_states is not None:  # the expert's pairs as a terminating env records them
        p = p * live[:, None]
        p = p / p.sum()
    opt = torch.optim.Adam([theta], lr=lr)
    history: dict[str, list] = {"js": [], "success": [], "return": []}
    for _ in range(n_iterations):
        pi = torch.softmax(theta, dim=1).numpy()
        # Forward: d_pi^t, the occupancy rho_pi and the exact discriminator D*.
        rho_t = theory.policy_occupancy(mdp, pi, T)  # d_pi^t(s) pi(a | s), (T, S, A)
        d, rho = rho_t.sum(axis=2), rho_t.mean(axis=0)
        rho_seen = rho * live[:, None]  # the pairs a sampled rollout would record
        rho_seen = rho_seen / rho_seen.sum()
        D = np.clip(optimal_discriminator(p, rho_seen), eps, 1 - eps)
        r = (reward_from_d(D, reward_form) - task_reward_weight * mdp.cost) * live[:, None]
        history["js"].append(js_divergence(p, rho_seen))
        history["success"].append(_success_after(mdp, d[-1], pi))  # final_success, from this d
        history["return"].append(-float(T * (rho * mdp.cost).sum()))
        # Backward: Q_t and V_t under r, and the policy-gradient theorem.
        grad, V = np.zeros((S, A)), np.zeros(S)
        for t in reversed(range(T)):
            Q = r + mdp.P @ V
            V = (pi * Q).sum(1)
            grad += d[t][:, None] * pi * (Q - V[:, None])
        theta.grad = torch.as_tensor(-grad / T)  # Adam minimises: ascend the return
        opt.step()
    return torch.softmax(theta, dim=1).numpy(), history
