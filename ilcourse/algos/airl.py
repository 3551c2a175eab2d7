"""Adversarial inverse RL (Fu, Luo & Levine 2018): a discriminator whose logit IS a reward.

GAIL's discriminator D(s, a) tends to 1/2 wherever the policy matches the expert, so at GAIL's
equilibrium it says nothing about the task: a training signal, not a reward to carry to new
dynamics. AIRL gives the discriminator a special form (paper, section 4, and eq. 4 of section 6),

    D(s, a, s') = exp f(s, a, s') / (exp f(s, a, s') + pi(a | s)),
    f(s, a, s') = g(s) + gamma h(s') - h(s),

so its logit is log D - log(1 - D) = f - log pi(a | s), and RL on that logit is entropy-regularised
RL on f. Label convention as in ``ilcourse.algos.gail``: expert label 1.

The identities (why g is a reward), with the paper's numbering. The expert is soft-optimal for a
state-only reward r(s) in the discounted, infinite-horizon MaxEnt model: Q*(s, a) = r(s) +
gamma E_{s'} V*(s'), V*(s) = log sum_a exp Q*(s, a), pi_E = exp(Q* - V*).

1. At the game's optimum pi = pi_E and D = 1/2 on every pair either side visits, i.e.
   f = log pi_E(a | s) = Q*(s, a) - V*(s), the soft ADVANTAGE (section 4; proof in appendix A.4).
2. With DETERMINISTIC dynamics (s' = next(s, a)) the advantage is r(s) + gamma V*(s') - V*(s): of
   AIRL's form with g = r, h = V*. Conversely if g(s) + gamma h(s') - h(s) = r(s) + gamma V*(s') -
   V*(s) on every reachable (s, s'), then with phi = V* - h, g(s) - r(s) + phi(s) = gamma phi(s')
   for every successor s' of s: two successors of one state have the same phi, and when the
   successor relation links every reachable state (the paper's "decomposability condition",
   appendix B; a grid with stay-in-place moves meets it), phi is one constant c and
   g = r - (1 - gamma) c, h = V* - c: the TRUE reward up to a constant (section 6; Theorem C.1 of
   appendix C, which assumes deterministic and decomposable dynamics).
3. Why that transfers: a state-only reward r'(s) that gives the same soft-optimal policy as r(s)
   in decomposable dynamics equals r + const, so it gives r's optimal policy under EVERY dynamics,
   "disentangled" (Theorem 5.1); and a reward that is disentangled for all dynamics must be
   state-only (Theorem 5.2, the converse). Re-optimised under new dynamics, g gives the true
   reward's optimal policy (a constant per step changes no ranking of policies at a fixed horizon).

Which assumptions the transfer guarantee needs, and which our gridworlds meet:

- a state-only reward r(s): YES (``cost`` is the same for every action of a state);
- an expert soft-optimal for r, discounted with gamma < 1: YES by construction
  (``soft_value_iteration`` below, with a rationality beta: r is beta * (-cost));
- deterministic dynamics: only the two-route maps (``transfer_pairs()["new wall"]``, slip 0);
  the other pairs slip 0.1 (then log pi_E is NOT of the form g + gamma h(s') - h(s): the fit is a
  best approximation, and Theorem C.1 says nothing);
- decomposable dynamics: YES on every reachable part of our grids;
- the ground-truth reward is identified only on states the expert reaches: g of a wall cell (never
  visited) keeps its initial value 0. A changed map that opens a wall cell (``"shortcut"``) asks
  g about a state it never saw.

``train`` plays the game exactly: exact discounted (s, a, s') occupancies, the discriminator
(g, h tables) fitted by L-BFGS to the exact logistic loss, and one Adam step of the policy along the
exact discounted policy gradient of its reward f - log pi. ``soft_value_iteration`` builds the
soft-optimal expert that the theory assumes.

Reference: Fu, Luo & Levine (2018), "Learning robust rewards with adversarial inverse reinforcement
learning", ICLR.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from ilcourse.envs.dp import check_mdp
from ilcourse.theory import discounted_occupancy  # rho_pi(s, a, s'), the theory's occupancy
from ilcourse.utils import check_number, check_positive, check_positive_int, make_config

# ---------------------------------------------------------------------------------------------
# Discounted soft value iteration (the theory's setting; its occupancy is theory.discounted_occupancy)
# ---------------------------------------------------------------------------------------------


def _reward_sa(mdp, reward) -> np.ndarray:
    """r(s), r(s, a) or r(s, a, s') as its expectation E_{s'}[r(s, a, s')], shape (S, A)."""
    S, A = mdp.n_states, mdp.n_actions
    r = np.asarray(reward, dtype=float)
    if not np.all(np.isfinite(r)):
        raise ValueError("reward must be finite")
    if r.shape == (S,):
        return np.repeat(r[:, None], A, axis=1)
    if r.shape == (S, A):
        return r
    if r.shape == (S, A, S):
        return np.einsum("sap,sap->sa", mdp.P, r)
    raise ValueError(f"reward must have shape (S,), (S, A) or (S, A, S) with S={S}, A={A}, got {r.shape}")


def soft_value_iteration(mdp, reward, *, gamma: float = 0.9, tol: float = 1e-12, max_iter: int = 100_000):
    """Discounted soft value iteration (the MaxEnt model behind AIRL's theorems), to ``tol``:

        Q(s, a) = r(s, a) + gamma sum_{s'} P(s' | s, a) V(s'),   V(s) = log sum_a exp Q(s, a),
        pi(a | s) = exp(Q(s, a) - V(s)).

    A gamma-contraction, so it converges from V = 0. ``reward`` (S,), (S, A) or (S, A, S).
    Returns ``(pi, Q, V)``: (S, A), (S, A), (S,).
    """
    mdp = check_mdp(mdp)
    gamma = check_number("gamma", gamma, 0.0, 1.0, high_open=True)  # discounted, infinite horizon
    r = _reward_sa(mdp, reward)
    V = np.zeros(mdp.n_states)
    for _ in range(check_positive_int("max_iter", max_iter)):
        Q = r + gamma * mdp.P @ V
        m = Q.max(1)
        V_new = m + np.log(np.exp(Q - m[:, None]).sum(1))
        done = np.max(np.abs(V_new - V)) < tol
        V = V_new
        if done:
            break
    Q = r + gamma * mdp.P @ V
    return np.exp(Q - V[:, None]), Q, V


# ---------------------------------------------------------------------------------------------
# The AIRL discriminator, exactly
# ---------------------------------------------------------------------------------------------


def airl_f(g, h, gamma: float):
    """f(s, a, s') = g(s) + gamma h(s') - h(s), broadcast to (S, 1, S) (the same for every a)."""
    return g[:, None, None] + gamma * h[None, None, :] - h[:, None, None]


def fit_airl_discriminator(rho_expert, rho_policy, pi, *, gamma: float = 0.9, g=None, h=None,
                           n_steps: int = 200):
    """Minimise AIRL's exact logistic loss over the tables g, h (L-BFGS, float64):

        L(g, h) = E_{rho_E}[softplus(-(f - log pi))] + E_{rho_pi}[softplus(f - log pi)]
                = -E_{rho_E}[log D] - E_{rho_pi}[log(1 - D)],   logit D = f(s, a, s') - log pi(a | s).

    ``rho_expert``, ``rho_policy`` (S, A, S) distributions, ``pi`` (S, A) the current policy
    (log pi enters D). g, h warm-start (default 0). Returns ``(g, h, loss)``.
    """
    p = torch.as_tensor(np.asarray(rho_expert, dtype=float))
    q = torch.as_tensor(np.asarray(rho_policy, dtype=float))
    if p.ndim != 3 or p.shape != q.shape or p.shape[0] != p.shape[2]:
        raise ValueError(f"rho_expert and rho_policy must both have shape (S, A, S), got "
                         f"{tuple(p.shape)} and {tuple(q.shape)}")
    S = p.shape[0]
    pi = np.asarray(pi, dtype=float)
    log_pi = torch.as_tensor(np.log(np.clip(pi, 1e-300, None)))[:, :, None]
    g = torch.zeros(S, dtype=torch.float64) if g is None else torch.as_tensor(np.array(g, dtype=float))
    h = torch.zeros(S, dtype=torch.float64) if h is None else torch.as_tensor(np.array(h, dtype=float))
    g.requires_grad_(True)
    h.requires_grad_(True)
    seen = (p + q) > 0  # pairs neither side visits carry no loss (and log pi may be -inf there)
    opt = torch.optim.LBFGS([g, h], lr=1.0, max_iter=check_positive_int("n_steps", n_steps),
                            tolerance_grad=1e-12, tolerance_change=1e-15, line_search_fn="strong_wolfe")

    def loss_fn():
        logit = torch.where(seen, airl_f(g, h, gamma) - log_pi, torch.zeros(()))
        return (p * F.softplus(-logit)).sum() + (q * F.softplus(logit)).sum()

    def closure():
        opt.zero_grad()
        loss = loss_fn()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        loss = float(loss_fn())
    return g.detach().numpy(), h.detach().numpy(), loss


@dataclass(frozen=True)
class AIRLConfig:
    """Tabular AIRL's settings; ``__post_init__`` checks them once, so ``train`` below reads
    as its pseudocode. ``train(mdp, pi_e, n_iterations=150)`` builds one for you."""

    gamma: float = 0.9
    """The discount of the theory's infinite-horizon model, in [0, 1)."""
    n_iterations: int = 300
    """Alternations of (1) the discriminator's fit and (2) one policy step."""
    lr: float = 0.1
    """Adam's step size for the policy's softmax logits, > 0."""
    disc_steps: int = 20
    """L-BFGS iterations of each discriminator fit (warm-started)."""

    def __post_init__(self):
        object.__setattr__(self, "gamma", check_number("gamma", self.gamma, 0.0, 1.0, high_open=True))
        check_positive_int("n_iterations", self.n_iterations)
        check_positive("lr", self.lr)
        check_positive_int("disc_steps", self.disc_steps)


def train(mdp, pi_expert, config: AIRLConfig | None = None, *, seed: int = 0, **settings):
    """Exact tabular AIRL: alternate (1) the discriminator g, h fitted (L-BFGS, warm-started) to the
    exact discounted occupancies of the expert and of pi, and (2) one Adam step of the policy's
    softmax logits along the EXACT discounted policy gradient of its AIRL reward

        R(s, a, s') = log D - log(1 - D) = f(s, a, s') - log pi(a | s)     (pi held fixed in R),

        dJ / dtheta(s, a) = d_pi(s) pi(a | s) (Q(s, a) - V(s)) / (1 - gamma),
        Q = E_{s'}[R] + gamma P V,   V = sum_a pi Q   (solved exactly, a linear system).

    With D at its optimum, logit D = log(rho_E / rho_pi), so this ascends -KL(rho_pi || rho_E):
    the policy's occupancy moves to the expert's. (Jumping to the soft-optimal policy of f instead,
    even damped, stalls at a fixed point with the occupancies still apart; we measured TV 0.08.)

    ``pi_expert`` (S, A): the model is a soft-optimal expert (full support where it goes), e.g.
    ``soft_value_iteration(mdp, beta * r, gamma=gamma)[0]``. ``config``, ``settings``: an
    ``AIRLConfig`` (gamma, n_iterations, lr, disc_steps), with any of its fields given as keywords
    replacing the config's. ``seed`` draws the policy's start (a small random perturbation of uniform).

    Returns ``(g, pi, history)``: the state-only reward g (S,), the final policy (S, A) and
    per-iteration ``disc_loss`` and ``tv`` (total variation between the policy's and the expert's
    discounted state-action occupancies), and the final shaping table ``h`` in ``history["h"]``.
    """
    cfg = make_config(AIRLConfig, config, settings, what="AIRL")
    gamma, disc_steps = cfg.gamma, cfg.disc_steps
    mdp = check_mdp(mdp)
    S, A = mdp.n_states, mdp.n_actions
    pe = np.asarray(getattr(pi_expert, "probs", pi_expert), dtype=float)
    if pe.shape != (S, A):
        raise ValueError(f"pi_expert must have shape (S, A) = ({S}, {A}), got {pe.shape}")
    rho_e = discounted_occupancy(mdp, pe, gamma=gamma)
    rng = np.random.default_rng(seed)
    theta = torch.as_tensor(0.01 * rng.standard_normal((S, A)))
    opt = torch.optim.Adam([theta], lr=cfg.lr)
    g = h = None
    history: dict[str, Any] = {"disc_loss": [], "tv": []}
    for _ in range(cfg.n_iterations):
        pi = torch.softmax(theta, dim=1).numpy()
        rho_pi = discounted_occupancy(mdp, pi, gamma=gamma)
        history["tv"].append(0.5 * float(np.abs(rho_pi.sum(2) - rho_e.sum(2)).sum()))
        # ALGO LOGIC (1): the discriminator, logit = f(s, a, s') - log pi(a | s); expert label 1.
        g, h, loss = fit_airl_discriminator(rho_e, rho_pi, pi, gamma=gamma, g=g, h=h, n_steps=disc_steps)
        history["disc_loss"].append(loss)
        # ALGO LOGIC (2): the policy's reward R = f - log pi, its exact Q and V, the policy gradient.
        R = np.einsum("sap,sap->sa", mdp.P, airl_f(g, h, gamma) * np.ones((1, A, 1))) - np.log(pi)
        P_pi = np.einsum("sa,sap->sp", pi, mdp.P)
        V = np.linalg.solve(np.eye(S) - gamma * P_pi, (pi * R).sum(1))
        Q = R + gamma * mdp.P @ V
        d = rho_pi.sum((1, 2))
        theta.grad = torch.as_tensor(-d[:, None] * pi * (Q - V[:, None]) / (1 - gamma))  # Adam minimises
        opt.step()
    history["h"] = h
    return g, torch.softmax(theta, dim=1).numpy(), history
