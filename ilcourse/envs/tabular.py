"""Tabular MDPs whose model we know exactly, so that every quantity of the theory can be computed.

Conventions (the ones of Ross & Bagnell 2010, "Efficient reductions for imitation learning"):

- COSTS, not rewards: ``mdp.cost[s, a] = C(s, a)`` in [0, 1]. ``step`` returns
  ``reward = -C(s, a)``, so the env still reads like any Gymnasium env (higher reward is better).
- A finite horizon T = ``mdp.horizon``: an episode is exactly T actions a_0 .. a_{T-1}; ``step``
  truncates at T and never terminates (an absorbing state is an ordinary state that you never
  leave), so a rollout and the exact sums of ``ilcourse.theory`` count the same T costs:

      J(pi) = E[ sum_{t=0}^{T-1} C(s_t, a_t) ],   s_0 ~ mu0,  s_{t+1} ~ P(. | s_t, a_t).

- The model: ``P[s, a, s'] = P(s' | s, a)`` of shape (S, A, S), ``mu0`` (S,), ``success`` (S,)
  (``info['is_success']`` is ``success[s]`` of the state reached), ``features`` (S, k).

The tasks (each a function that returns a ``TabularMDP``):

- ``cliff_chain()``: one wrong action and you fall off for good: the T^2 epsilon regime.
- ``cliff_chain(recoverable=True)``: you fall into a ditch you can climb out of, but only with the
  "climb" action, which the expert never shows (it never falls): BC stays in the ditch, DAgger
  learns to climb.
- ``self_correcting_chain()``: the dynamics undo mistakes: the T epsilon regime.
- ``gridworld()``: a small grid with walls, slip and hazards, and a reward linear in features.

``TabularPolicy`` is a policy on these MDPs; the experts are ``TabularPolicy`` objects
(``ilcourse.envs.dp.optimal_expert(mdp)``), and the idealised BC learner ``imitate_with_error`` is an
exact analysis, in ``ilcourse.theory``.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ilcourse.utils import check_finite_array, check_int, check_probability

# Chain actions. On the track FORWARD keeps you on it and any other action falls off;
# in the ditch of the recoverable cliff only CLIMB moves you up one level.
FORWARD, CLIMB = 0, 1

# Gridworld actions: index -> (d_row, d_col). Rows grow downwards, as in a printed map.
ACTIONS = ("up", "right", "down", "left")
_MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))


class TabularMDP(gym.Env):
    """A finite MDP with a known model: observation = state index, action = action index.

    Args:
        P: (S, A, S) transition probabilities P(s' | s, a); every P[s, a, :] sums to 1.
        cost: (S, A) per-step cost C(s, a) in [0, 1]; ``step`` returns reward = -cost.
        mu0: (S,) initial state distribution.
        horizon: T, the number of actions in an episode (``step`` truncates after T).
        success: (S,) bools, ``info['is_success']`` of a state (default: all False).
        features: (S, k) state features phi(s), for IRL (default: one-hot, k = S).
        theta_true: (k,) weights with reward(s) = phi(s) . theta_true, when the task has them.
        state_names: S strings, for printing.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        P,
        cost,
        mu0,
        horizon: int,
        *,
        success=None,
        features=None,
        theta_true=None,
        state_names: Sequence[str] | None = None,
    ):
        P = check_finite_array("P", P)
        if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] < 1 or P.shape[1] < 1:
            raise ValueError(f"P must have shape (S, A, S), got shape {P.shape}")
        S, A = P.shape[:2]
        if np.any(P < 0):
            raise ValueError(f"P must be non-negative (probabilities), got min {P.min():.3g}")
        sums = P.sum(axis=2)
        if not np.allclose(sums, 1.0, atol=1e-8):
            s, a = np.argwhere(~np.isclose(sums, 1.0, atol=1e-8))[0]
            raise ValueError(
                f"P[s, a, :] must sum to 1 for every (s, a), got P[{s}, {a}, :].sum() = "
                f"{sums[s, a]:.6g}"
            )
        cost = check_finite_array("cost", cost, (S, A))
        if np.any(cost < 0) or np.any(cost > 1):
            raise ValueError(
                f"cost must be in [0, 1], got min {cost.min():.3g} and max {cost.max():.3g}"
            )
        mu0 = check_finite_array("mu0", mu0, (S,))
        if np.any(mu0 < 0) or not np.isclose(mu0.sum(), 1.0, atol=1e-8):
            raise ValueError(
                "mu0 must be a distribution over states (entries >= 0 summing to 1), "
                f"got min {mu0.min():.3g} and sum {mu0.sum():.6g}"
            )
        success = np.zeros(S, dtype=bool) if success is None else np.asarray(success)
        if success.shape != (S,) or success.dtype != bool:
            raise ValueError(
                f"success must be a bool array of shape ({S},), got {success.dtype} {success.shape}"
            )
        features = np.eye(S) if features is None else check_finite_array("features", features)
        if features.ndim != 2 or features.shape[0] != S:
            raise ValueError(f"features must have shape ({S}, k), got shape {features.shape}")
        if theta_true is not None:
            theta_true = check_finite_array("theta_true", theta_true, (features.shape[1],))
        if state_names is not None and len(state_names) != S:
            raise ValueError(f"state_names must have {S} entries, got {len(state_names)}")

        self.P, self.cost, self.mu0, self.success = P, cost, mu0, success
        self.features, self.theta_true = features, theta_true
        self.state_names = None if state_names is None else tuple(state_names)
        self.horizon = check_int("horizon", horizon, low=1)
        self.n_states, self.n_actions = S, A
        self.observation_space = spaces.Discrete(S)
        self.action_space = spaces.Discrete(A)
        self.render_mode = None
        self.state: int | None = None
        self.t = 0

    def with_dynamics(self, P) -> TabularMDP:
        """A copy with new transitions P (same costs, mu0, features, horizon): for transfer."""
        return TabularMDP(
            P, self.cost, self.mu0, self.horizon, success=self.success, features=self.features,
            theta_true=self.theta_true, state_names=self.state_names,
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        self.state = int(self.np_random.choice(self.n_states, p=self.mu0))  # s_0 ~ mu0
        return self.state, {"is_success": bool(self.success[self.state])}

    def step(self, action):
        if np.ndim(action) != 0 or not np.issubdtype(np.asarray(action).dtype, np.integer):
            raise TypeError(
                f"action must be an int in [0, {self.n_actions}), got {type(action).__name__} "
                f"({action!r})"
            )
        a = int(action)
        if not 0 <= a < self.n_actions:
            raise ValueError(f"action must be in [0, {self.n_actions}), got {a}")
        if self.state is None or self.t >= self.horizon:
            raise RuntimeError("call reset() first: the episode has not started or has ended")
        c = self.cost[self.state, a]
        self.state = int(self.np_random.choice(self.n_states, p=self.P[self.state, a]))
        self.t += 1
        # Never `terminated`: the episode always lasts T steps, as in the exact sums of J(pi).
        truncated = self.t >= self.horizon
        return self.state, -float(c), False, truncated, {"is_success": bool(self.success[self.state])}

    # ------------------------------------------------------------------ what the package asks a task
    def make_expert(self, horizon: int | None = None) -> TabularPolicy:
        """The expert of this task: the optimal policy by dynamic programming
        (``ilcourse.envs.dp.optimal_expert``; ``ilcourse.experts.expert_for``)."""
        from ilcourse.envs.dp import optimal_expert  # dp imports this module: a local import

        return optimal_expert(self, horizon=horizon)

    def replay_shapes(self, obs):
        """A tabular MDP has no replay geometry: its observation is a state index, not a position."""
        raise TypeError(
            "env must be a task whose bodies have positions to replay, got a TabularMDP, whose "
            "states are indices: plot its state distribution instead (ilcourse.viz.plots)"
        )


# ---------------------------------------------------------------------------------------------
# The chains
# ---------------------------------------------------------------------------------------------


def cliff_chain(
    horizon: int = 100, *, recoverable: bool = False, depth: int = 8, n_actions: int = 2
) -> TabularMDP:
    """A track beside a cliff: the expert walks FORWARD (action 0), any other action falls off.

    State 0 is the track (cost 0); falling costs 1 per step for as long as you are down.

    - ``recoverable=False`` (states ``track``, ``fallen``): ``fallen`` is absorbing. A learner
      that errs with probability epsilon per step on the track pays
      J = sum_t (1 - (1 - epsilon)^t) ~ epsilon T^2 / 2 while epsilon T << 1: the
      Ross & Bagnell (2010) bound J <= J* + T^2 epsilon is tight up to the factor 1/2.
    - ``recoverable=True`` (states ``track``, ``ditch-1`` .. ``ditch-<depth>``): you fall to the
      bottom of a ditch, ``ditch-<depth>``. From ``ditch-k``, CLIMB (action 1) moves you up to
      ``ditch-(k-1)`` (``ditch-0`` is the track); any other action slides you back to the bottom.
      The expert climbs, but it never falls, so its demonstrations never show a ditch state.
      BC (uniform at unseen states, see ``imitate_with_error``) needs ``depth`` lucky CLIMBs in a
      row, about n_actions^depth steps, so it stays down (~ T^2); DAgger gets expert labels in the
      ditch and climbs out in ``depth`` steps (~ depth * epsilon * T).

    The optimal policy is stationary (FORWARD on the track, CLIMB in the ditch) when
    depth < horizon; only in the last steps, where climbing no longer pays, does the DP tie.
    """
    check_int("horizon", horizon, low=1)
    check_int("depth", depth, low=1)
    A = check_int("n_actions", n_actions, low=2)
    if recoverable and depth >= horizon:
        raise ValueError(
            f"depth must be < horizon so that climbing out pays off, got depth={depth} and "
            f"horizon={horizon}"
        )
    bottom = depth if recoverable else 1
    S = bottom + 1
    P = np.zeros((S, A, S))
    P[0, :, bottom] = 1.0  # every action but FORWARD falls to the bottom...
    P[0, FORWARD] = np.eye(S)[0]  # ...and FORWARD stays on the track
    for k in range(1, S):
        P[k, :, bottom] = 1.0  # in the ditch, anything but CLIMB slides to the bottom
        if recoverable:
            P[k, CLIMB] = np.eye(S)[k - 1]
    cost = np.ones((S, A))
    cost[0] = 0.0
    names = ["track"] + ([f"ditch-{k}" for k in range(1, S)] if recoverable else ["fallen"])
    return TabularMDP(
        P, cost, np.eye(S)[0], horizon, success=np.arange(S) == 0, state_names=names
    )


def self_correcting_chain(
    horizon: int = 100, *, p_return: float = 0.5, n_actions: int = 2
) -> TabularMDP:
    """A track whose mistakes are undone by the dynamics (states ``track``, ``off``).

    On the track FORWARD (action 0) stays on it and any other action goes ``off`` (cost 1 per
    step). From ``off``, WHATEVER the action, you drift back to the track with probability
    ``p_return``. Each mistake costs 1 / p_return steps on average, so a learner with per-step
    error epsilon pays about epsilon T / p_return: linear in T, far below the T^2 epsilon bound.
    """
    check_int("horizon", horizon, low=1)
    p_return = check_probability("p_return", p_return)
    if p_return == 0:
        raise ValueError("p_return must be > 0 (with 0 this is the cliff chain), got 0")
    A = check_int("n_actions", n_actions, low=2)
    P = np.zeros((2, A, 2))
    P[0, :, 1] = 1.0
    P[0, FORWARD] = [1.0, 0.0]
    P[1, :] = [p_return, 1.0 - p_return]
    cost = np.array([[0.0] * A, [1.0] * A])
    return TabularMDP(
        P, cost, [1.0, 0.0], horizon, success=np.array([True, False]), state_names=["track", "off"]
    )


# ---------------------------------------------------------------------------------------------
# The gridworld
# ---------------------------------------------------------------------------------------------

#     0 1 2 3 4
#  0  S . . . .        S start, G goal (absorbing, cost 0), # wall, H hazard (cost 1),
#  1  . . . . .        . free cell (cost step_cost).
#  2  # # H # .        The short way to G crosses the hazard (8 steps, one of them on H);
#  3  . . . . .        the safe way round by the right-hand gap takes 12 steps. With
#  4  G . . . .        step_cost = 0.1 the expert goes round (0.4 more than 0.9 less).
DEFAULT_WALLS = ((2, 0), (2, 1), (2, 3))
DEFAULT_HAZARDS = ((2, 2),)


def gridworld(
    size: int = 5,
    *,
    walls: Sequence[tuple[int, int]] = DEFAULT_WALLS,
    hazards: Sequence[tuple[int, int]] = DEFAULT_HAZARDS,
    start: tuple[int, int] = (0, 0),
    goal: tuple[int, int] = (4, 0),
    slip: float = 0.1,
    step_cost: float = 0.1,
    horizon: int = 25,
) -> TabularMDP:
    """A ``size`` x ``size`` grid; state s = row * size + col (row-major, as ``np.reshape``).

    The defaults are the 5 x 5 map drawn above (cells are (row, col)).

    Actions ``ACTIONS = ("up", "right", "down", "left")``. With probability 1 - ``slip`` you move
    as asked, with probability ``slip`` in a uniformly random direction (it may be the one asked);
    a move into a wall or off the grid leaves you where you are. The goal is absorbing.
    Wall cells stay states (unreachable, self-looping), so S, the features and the reward are the
    same whatever the walls: call ``gridworld(walls=..., slip=...)`` again to get the same task
    with new dynamics, e.g. to test whether a reward learned by IRL transfers.

    Reward, linear in the state features (Ziebart et al. 2008):
        phi(s) = (not_goal(s), hazard(s)),   theta_true = (-step_cost, -(1 - step_cost)),
        reward(s) = phi(s) . theta_true,     cost(s, a) = -reward(s):
    0 at the goal, ``step_cost`` on a free cell, 1 on a hazard.
    """
    n = check_int("size", size, low=2)
    slip = check_probability("slip", slip)
    step_cost = check_probability("step_cost", step_cost)

    def cell(name, rc):
        if len(rc) != 2 or not all(0 <= x < n for x in rc):
            raise ValueError(f"{name} must be a (row, col) inside the {n}x{n} grid, got {rc!r}")
        return int(rc[0]) * n + int(rc[1])

    wall = np.zeros(n * n, dtype=bool)
    wall[[cell("walls", rc) for rc in walls]] = True
    hazard = np.zeros(n * n, dtype=bool)
    hazard[[cell("hazards", rc) for rc in hazards]] = True
    s_start, s_goal = cell("start", start), cell("goal", goal)
    if wall[s_start] or wall[s_goal] or s_start == s_goal:
        raise ValueError(
            f"start and goal must be two different free cells, got start={start}, goal={goal}"
        )

    S, A = n * n, len(ACTIONS)
    P = np.zeros((S, A, S))
    for s in range(S):
        if wall[s] or s == s_goal:
            P[s, :, s] = 1.0
            continue
        r, c = divmod(s, n)
        # Where each of the four moves lands (blocked moves stay put).
        lands = []
        for dr, dc in _MOVES:
            r2, c2 = r + dr, c + dc
            blocked = not (0 <= r2 < n and 0 <= c2 < n) or wall[r2 * n + c2]
            lands.append(s if blocked else r2 * n + c2)
        for a in range(A):
            P[s, a, lands[a]] += 1.0 - slip
            for s_next in lands:
                P[s, a, s_next] += slip / A

    not_goal = (np.arange(S) != s_goal).astype(float)
    features = np.stack([not_goal, hazard.astype(float)], axis=1)
    theta_true = np.array([-step_cost, -(1.0 - step_cost)])
    # cost = -reward = phi(s) . (-theta_true), written this way round so the goal's cost is +0.0.
    cost = np.repeat((features @ -theta_true)[:, None], A, axis=1)
    names = [f"({r},{c})" for r in range(n) for c in range(n)]
    return TabularMDP(
        P, cost, np.eye(S)[s_start], horizon, success=np.arange(S) == s_goal,
        features=features, theta_true=theta_true, state_names=names,
    )


# ---------------------------------------------------------------------------------------------
# Policies on a tabular MDP (the experts are these too: ``ilcourse.envs.dp.optimal_expert``)
# ---------------------------------------------------------------------------------------------


class TabularPolicy:
    """pi(a | s) as a table ``probs`` of shape (n_states, n_actions); rows sum to 1.

    Callable ``obs -> action`` like every policy of the course: ``pi(s)`` (or ``pi.act(s)``)
    plays the most likely action (ties: the lowest index) or, with ``deterministic=False``,
    samples with the policy's own generator (seeded). ``pi(states)`` maps an array of states to
    an array of actions. ``ilcourse.theory`` reads the table ``probs``; ``actions`` is the most
    likely action of every state (for a deterministic policy, the policy itself).
    """

    accepts_batch = True  # act() maps an array of states to an array of actions

    def __init__(self, probs, seed: int = 0):
        probs = np.asarray(probs, dtype=np.float64)
        if probs.ndim != 2:
            raise ValueError(f"probs must have shape (n_states, n_actions), got {probs.shape}")
        if not np.all(np.isfinite(probs)) or np.any(probs < 0):
            raise ValueError("probs must be finite and non-negative")
        if not np.allclose(probs.sum(1), 1.0, atol=1e-8):
            bad = int(np.argmax(np.abs(probs.sum(1) - 1.0)))
            raise ValueError(
                f"probs rows must sum to 1, row {bad} sums to {probs[bad].sum():.6g}"
            )
        self.probs = probs
        self.n_states, self.n_actions = probs.shape
        self._rng = np.random.default_rng(seed)

    @classmethod
    def from_actions(cls, actions, n_actions: int) -> TabularPolicy:
        """The deterministic policy that plays ``actions[s]`` in state s."""
        actions = np.asarray(actions)
        n_actions = check_int("n_actions", n_actions, low=1)
        if actions.ndim != 1 or not np.issubdtype(actions.dtype, np.integer) or (
                actions.size and (actions.min() < 0 or actions.max() >= n_actions)):
            raise ValueError(f"actions must be a 1-D array of ints in [0, {n_actions}), "
                             f"got {actions.tolist()!r:.80}")
        return cls(np.eye(n_actions)[actions])

    @property
    def actions(self) -> np.ndarray:
        """The most likely action in every state, shape (n_states,) (ties: the lowest index)."""
        return self.probs.argmax(1)

    def act(self, obs, deterministic: bool = True):
        s = np.asarray(obs)
        single = s.ndim == 0
        if not np.issubdtype(s.dtype, np.integer):  # 1.0 or "0" is not a state index
            raise TypeError(f"obs must be an int state index (or an array of them), got "
                            f"{type(obs).__name__} ({obs!r:.60})")
        s = s.reshape(-1)
        if np.any((s < 0) | (s >= self.n_states)):
            raise ValueError(f"obs must be in [0, {self.n_states}), got {obs!r}")
        if deterministic:
            a = self.probs[s].argmax(1)
        else:
            cdf = self.probs[s].cumsum(1)
            a = (self._rng.random((len(s), 1)) > cdf).sum(1)
            a = np.minimum(a, self.n_actions - 1)
        return int(a[0]) if single else a

    __call__ = act
