"""Statistics of covariate shift: how far apart are the expert's and the learner's states, and
how much worse does the learner act on its own states than on the expert's?

Distances between state distributions
-------------------------------------

On a tabular MDP we can compute TV(d_expert^t, d_learner^t) exactly (see ``ilcourse.theory``).
On a continuous task (PushBox, Reacher) we only have samples, so we *estimate* a distance
between the two distributions from states visited by each policy:

- ``'energy'`` (the default): the energy distance (Szekely & Rizzo, 2013)

      D(P, Q) = sqrt( 2 E|X - Y| - E|X - X'| - E|Y - Y'| ),   X, X' ~ P,  Y, Y' ~ Q,

  with every expectation replaced by the mean over all pairs of samples (a V-statistic, the
  same formula as ``scipy.stats.energy_distance`` in 1-D). D = 0 iff P = Q, and it keeps growing
  as the learner drifts away, with no bandwidth to tune. Units: D^2 (Szekely & Rizzo's energy
  distance) is a mean distance, in the units of the states; this function returns its square root
  D, in the square root of those units (sqrt(m) for positions in metres). Scaling the states by c
  scales D by sqrt(c); two point masses a distance delta apart are at D = sqrt(2 delta).
  With n samples D^2 is biased upwards by O(1/n), so D by O(1/sqrt(n)): compare curves that use
  the same n.
- ``'mmd'``: the unbiased estimate of the squared maximum mean discrepancy (Gretton et al.,
  2012, eq. 3) with the RBF kernel k(x, y) = exp(-|x - y|^2 / (2 sigma^2)),

      MMD^2 = mean_{i != j} k(x_i, x_j) + mean_{i != j} k(y_i, y_j) - 2 mean_{i, j} k(x_i, y_j),

  and sigma = the median pairwise distance of the pooled samples (the median heuristic) unless
  ``bandwidth`` is given. It lies in [0, 2] up to sampling noise (it can be slightly < 0).
- ``'nn_tv'``: a classifier estimate of the total variation distance. For any set A of states,
  TV(P, Q) >= P(A) - Q(A); take A = {states a k-nearest-neighbour vote calls "expert"} and
  measure P(A) (true-positive rate) and Q(A) (false-positive rate) by leave-one-out. So
  TV_hat = max(0, TPR - FPR) estimates a lower bound on TV, on the same [0, 1] scale as the
  exact tabular TV.

Action error on the learner's own states (``on_policy_vs_expert_error``)
-----------------------------------------------------------------------
The mechanism behind BC's failure, measured: query pi_expert at the states the learner visits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial.distance import cdist

from ilcourse.evaluation import Interval
from ilcourse.utils import check_choice, check_finite_array, check_int, check_positive

METHODS = ("energy", "mmd", "nn_tv")


def _as_states(name: str, states) -> np.ndarray:
    """Return ``states`` as a float (N, d) array with N >= 2; a 1-D array means d = 1."""
    arr = check_finite_array(name, states)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 1:
        raise ValueError(f"{name} must have shape (N, d) with N >= 2, got shape {arr.shape}")
    return arr


def _subsample(states: np.ndarray, max_samples: int, rng: np.random.Generator) -> np.ndarray:
    # Pairwise distances cost O(N^2) memory: a random subset keeps large inputs laptop-sized.
    if len(states) <= max_samples:
        return states
    return states[rng.choice(len(states), size=max_samples, replace=False)]


def median_bandwidth(states) -> float:
    """The median heuristic: sigma = median pairwise Euclidean distance of ``states`` (N, d)."""
    states = _as_states("states", states)
    dists = cdist(states, states)
    sigma = float(np.median(dists[np.triu_indices(len(states), k=1)]))
    if sigma <= 0.0:
        raise ValueError(
            "bandwidth: the median pairwise distance is 0 (most states are identical); "
            "pass bandwidth= explicitly, e.g. a typical distance between states"
        )
    return sigma


def _energy(x: np.ndarray, y: np.ndarray) -> float:
    squared = 2 * cdist(x, y).mean() - cdist(x, x).mean() - cdist(y, y).mean()
    return float(np.sqrt(max(squared, 0.0)))  # >= 0 exactly; max() only absorbs round-off


def _mmd2(x: np.ndarray, y: np.ndarray, bandwidth: float) -> float:
    def kernel(a, b):
        return np.exp(-cdist(a, b, "sqeuclidean") / (2 * bandwidth**2))

    n, m = len(x), len(y)
    k_xx, k_yy = kernel(x, x), kernel(y, y)
    # Unbiased: leave out the diagonal k(x_i, x_i) = 1 terms of the within-sample means.
    mean_xx = (k_xx.sum() - n) / (n * (n - 1))
    mean_yy = (k_yy.sum() - m) / (m * (m - 1))
    return float(mean_xx + mean_yy - 2 * kernel(x, y).mean())


def _nn_tv(x: np.ndarray, y: np.ndarray, k: int) -> float:
    pooled = np.concatenate([x, y])
    is_expert = np.arange(len(pooled)) < len(x)
    dists = cdist(pooled, pooled)
    np.fill_diagonal(dists, np.inf)  # leave-one-out: a state is not its own neighbour
    kth = np.sort(dists, axis=1)[:, k - 1 : k]
    neighbours = dists <= kth  # ties at the k-th distance all vote, so duplicates are fair
    frac_expert = (neighbours & is_expert).sum(axis=1) / neighbours.sum(axis=1)
    # Compare with the expert share of the data, so unequal sample sizes do not bias the vote.
    called_expert = frac_expert > is_expert.mean()
    tpr = called_expert[is_expert].mean()  # P(A)
    fpr = called_expert[~is_expert].mean()  # Q(A)
    return float(max(tpr - fpr, 0.0))


def distribution_distance(
    expert_states,
    learner_states,
    method: str = "energy",
    *,
    bandwidth: float | None = None,
    k: int = 5,
    max_samples: int = 1000,
    seed: int = 0,
) -> float:
    """Estimate a distance between d_expert and d_learner from samples (see the module docstring).

    Args:
        expert_states: (N, d) states visited by the expert (a 1-D array is read as d = 1).
        learner_states: (M, d) states visited by the learner, same d.
        method: ``'energy'`` (D, the square root of the energy distance), ``'mmd'`` (unbiased
            MMD^2, RBF kernel) or ``'nn_tv'`` (k-nearest-neighbour lower-bound estimate of TV).
        bandwidth: RBF kernel width sigma for ``'mmd'``; default: the median heuristic.
        k: number of neighbours for ``'nn_tv'``.
        max_samples: each sample set larger than this is randomly subsampled to this size.
        seed: seeds that subsampling (same seed, same number).
    """
    x = _as_states("expert_states", expert_states)
    y = _as_states("learner_states", learner_states)
    if x.shape[1] != y.shape[1]:
        raise ValueError(
            f"learner_states must have d={x.shape[1]} columns like expert_states, "
            f"got shape {y.shape}"
        )
    check_choice("method", method, METHODS)
    max_samples = check_int("max_samples", max_samples, low=2)
    rng = np.random.default_rng(seed)
    x, y = _subsample(x, max_samples, rng), _subsample(y, max_samples, rng)

    if method == "energy":
        return _energy(x, y)
    if method == "mmd":
        if bandwidth is None:
            bandwidth = median_bandwidth(np.concatenate([x, y]))
        return _mmd2(x, y, check_positive("bandwidth", bandwidth))
    return _nn_tv(x, y, check_int("k", k, 1, len(x) + len(y) - 1))


def _episodes(name: str, trajs_obs, key) -> list[np.ndarray]:
    """Turn an (n_episodes, T+1, d) array, or a list of (T_i+1, d) arrays / Trajectory objects,
    into a list of float (T_i+1, k) arrays, keeping only the columns that ``key`` selects."""
    if isinstance(trajs_obs, np.ndarray):
        if trajs_obs.ndim != 3:
            raise ValueError(
                f"{name} must be an array of shape (n_episodes, T+1, d) or a list of "
                f"(T+1, d) arrays, got shape {trajs_obs.shape}"
            )
        trajs_obs = list(trajs_obs)
    if not isinstance(trajs_obs, Sequence) or len(trajs_obs) < 2:
        raise ValueError(f"{name} must hold at least 2 episodes, got {trajs_obs!r:.80}")
    episodes = []
    for i, traj in enumerate(trajs_obs):
        obs = check_finite_array(f"{name}[{i}]", getattr(traj, "obs", traj))  # Trajectory or array
        if obs.ndim == 1:
            obs = obs[:, None]
        if obs.ndim != 2 or len(obs) == 0:
            raise ValueError(f"{name}[{i}] must have shape (T+1, d), got shape {obs.shape}")
        if key is not None:
            obs = np.asarray(key(obs) if callable(key) else obs[:, key], dtype=np.float64)
            obs = obs.reshape(len(obs), -1)
        episodes.append(obs)
    if len({ep.shape[1] for ep in episodes}) != 1:
        raise ValueError(f"{name}: every episode must have the same d, got {episodes[0].shape}...")
    return episodes


def per_step_distance(
    expert_trajs_obs,
    learner_trajs_obs,
    key: Callable | int | slice | Sequence[int] | None = None,
    method: str = "energy",
    *,
    bandwidth: float | None = None,
    k: int = 5,
    seed: int = 0,
) -> np.ndarray:
    """distance[t] = distribution_distance(expert states at step t, learner states at step t),
    taken across episodes: the sample version of t -> TV(d_expert^t, d_learner^t).

    Args:
        expert_trajs_obs: an (n_episodes, T+1, d) array, or a list of (T_i+1, d) arrays or of
            ``Trajectory`` objects (their ``.obs`` is used), e.g. straight from ``rollout``.
        learner_trajs_obs: the same for the learner (any number of episodes >= 2).
        key: which part of an observation to compare: ``None`` (all of it), column index(es)
            (an int, slice or list, e.g. ``slice(0, 2)`` for the box xy), or a callable mapping
            an episode's (T+1, d) obs to (T+1, k).
        method, bandwidth, k, seed: as in ``distribution_distance``. For ``'mmd'`` one bandwidth
            (median heuristic over all steps) is shared by every t, so the curve has one scale.

    Episodes that end early are padded with their last state (an episode that has ended stays
    where it ended, as in an absorbing state), so distance has max_i(T_i + 1) entries.
    """
    expert = _episodes("expert_trajs_obs", expert_trajs_obs, key)
    learner = _episodes("learner_trajs_obs", learner_trajs_obs, key)
    if expert[0].shape[1] != learner[0].shape[1]:
        raise ValueError(
            f"learner_trajs_obs must have d={expert[0].shape[1]} like expert_trajs_obs "
            f"(after key), got d={learner[0].shape[1]}"
        )
    length = max(len(ep) for ep in expert + learner)

    def stack(episodes):  # -> (n_episodes, length, d), padded with each episode's last state
        return np.stack([np.concatenate([ep, np.repeat(ep[-1:], length - len(ep), 0)])
                         for ep in episodes])

    x, y = stack(expert), stack(learner)
    if method == "mmd" and bandwidth is None:
        pooled = np.concatenate([x, y]).reshape(-1, x.shape[-1])
        pooled = _subsample(pooled, 1000, np.random.default_rng(seed))
        bandwidth = median_bandwidth(pooled)
    return np.array([
        distribution_distance(x[:, t], y[:, t], method, bandwidth=bandwidth, k=k, seed=seed)
        for t in range(length)
    ])


# ---------------------------------------------------------------------------------------------
# Covariate shift measured through the actions: the learner's error on its own states vs on
# the expert's. The expert can be asked at ANY state, so we can label the states the learner
# itself visits and see how much worse it imitates there than on the training distribution.
# ---------------------------------------------------------------------------------------------

ERROR_METRICS = ("squared", "l2", "mismatch")


def _actions_at(policy, states: np.ndarray) -> np.ndarray:
    """policy(s) for every row of ``states``: one batched call if the policy accepts batches."""
    if getattr(policy, "accepts_batch", False):
        return np.asarray(policy(states))
    return np.asarray([policy(s) for s in states])


def action_errors(policy, pi_expert, states, metric: str = "squared") -> np.ndarray:
    """The per-state imitation error e(s) between ``policy`` and ``pi_expert``, shape (N,).

    ``metric``: ``'squared'`` ||pi(s) - pi_expert(s)||^2 (the per-sample MSE that BC minimises),
    ``'l2'`` ||pi(s) - pi_expert(s)|| (in the units of the actions) or ``'mismatch'``
    1[pi(s) != pi_expert(s)] (the 0-1 loss of the theory, for discrete actions).
    ``states``: (N, obs_dim) observations, or (N,) integer states of a tabular MDP.
    """
    check_choice("metric", metric, ERROR_METRICS)
    states = np.asarray(states)
    if states.ndim not in (1, 2) or len(states) == 0:
        raise ValueError(f"states must have shape (N, obs_dim) or (N,) with N >= 1, got shape "
                         f"{states.shape}")
    a = _actions_at(policy, states)
    a_star = _actions_at(pi_expert, states)
    if a.shape != a_star.shape:
        raise ValueError(f"policy and pi_expert must give actions of the same shape, got {a.shape} "
                         f"and {a_star.shape}")
    if metric == "mismatch":
        diff = a != a_star
        return (diff.reshape(len(states), -1).any(axis=1)).astype(np.float64)
    sq = ((a.astype(np.float64) - a_star.astype(np.float64)) ** 2).reshape(len(states), -1).sum(1)
    return sq if metric == "squared" else np.sqrt(sq)


def episode_action_errors(policy, pi_expert, trajectories, metric: str = "squared") -> np.ndarray:
    """Mean action error over the states of each episode, shape (n_episodes,).

    The state at which an action was taken is ``traj.obs[t]`` for t < len(traj), so the final
    observation (after the last action) is not counted. One number per episode is the unit a
    bootstrap interval resamples (``ilcourse.evaluation.bootstrap_ci``).
    """
    if isinstance(trajectories, (str, bytes)) or not isinstance(trajectories, Sequence) or len(
            trajectories) == 0:
        raise ValueError(f"trajectories must be a non-empty list of Trajectory, got "
                         f"{type(trajectories).__name__}")
    return np.array([action_errors(policy, pi_expert, t.obs[: len(t)], metric).mean()
                     for t in trajectories])


def on_policy_vs_expert_error(policy, pi_expert, learner_trajectories, expert_trajectories,
                              metric: str = "squared") -> dict:
    """BC's covariate shift in one number: the error on the learner's own states vs on the expert's.

    e_learner = E_{s ~ d_learner}[e(s)]  (the expert queried at the states the learner visited),
    e_expert  = E_{s ~ d_expert}[e(s)]   (the training distribution: what BC's loss controls).

    Ross & Bagnell (2010) bound BC by the error under d_expert; what the learner pays is the
    error under d_learner. A ratio well above 1 says the learner is worse exactly where it goes.

    Returns a dict: ``on_learner`` (n_learner_episodes,) and ``on_expert`` (n_expert_episodes,)
    per-episode means (``episode_action_errors``), and ``ratio`` = mean(on_learner) / mean(on_expert)
    (inf if the error on the expert's states is exactly 0).
    """
    on_learner = episode_action_errors(policy, pi_expert, learner_trajectories, metric)
    on_expert = episode_action_errors(policy, pi_expert, expert_trajectories, metric)
    den = on_expert.mean()
    ratio = float(on_learner.mean() / den) if den > 0 else float("inf")
    return {"on_learner": on_learner, "on_expert": on_expert, "ratio": ratio}


def dataset_shift(trajectories, data_obs, *, max_samples: int = 500, seed: int = 0) -> float:
    """Energy distance D (the square root, as ``distribution_distance``) between the states visited
    in ``trajectories`` and the training states ``data_obs`` (N, d): how far deployment is from the
    data a learner was trained on.

    NaN for integer (tabular) states, where the exact TV of ``ilcourse.theory`` is the measure.
    """
    visited = np.concatenate([np.asarray(getattr(t, "obs", t)) for t in trajectories])
    if visited.ndim == 1 or np.asarray(data_obs).ndim == 1:
        return float("nan")
    return distribution_distance(np.asarray(data_obs, dtype=np.float64), visited.astype(np.float64),
                                 max_samples=max_samples, seed=seed)


def ratio_bootstrap_ci(numerator, denominator, *, level: float = 0.95, n_boot: int = 2000,
                       seed: int = 0):
    """Percentile bootstrap interval for mean(numerator) / mean(denominator), NESTED design.

    Kept for comparison: it resamples seeds, then episodes within each seed, as if every seed had
    its own episodes. The course's episodes are crossed with its seeds; assert claims on
    ``ilcourse.evaluation.ratio_ci``, which estimates the crossed variance.

    For BC's covariate shift: ``numerator`` = per-episode action errors on the learner's own
    states, ``denominator`` = on the expert's states (``on_policy_vs_expert_error``). Shapes:
    (n_episodes,) and (m_episodes,) for one trained policy, or (n_seeds, n_episodes) and
    (n_seeds, m_episodes) for one per training seed: then both levels are resampled (training
    seeds, the SAME resampled seed rows for both arrays since row i is one trained policy, then
    episodes within each row, independently for the two arrays), as ``ilcourse.evaluation`` does.
    Returns an ``ilcourse.evaluation.Interval``; the estimate is the ratio of the grand means.
    """
    num = np.atleast_2d(check_finite_array("numerator", numerator))
    den = np.atleast_2d(check_finite_array("denominator", denominator))
    if num.ndim != 2 or den.ndim != 2 or num.shape[0] != den.shape[0] or 0 in num.shape + den.shape:
        raise ValueError(f"numerator and denominator must be non-empty, (n,) or (n_seeds, n) with the "
                         f"same n_seeds, got shapes {np.shape(numerator)} and {np.shape(denominator)}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n_boot = check_int("n_boot", n_boot, low=100)
    if den.mean() <= 0:
        raise ValueError(f"denominator must have a positive mean, got {den.mean()}")
    rng = np.random.default_rng(seed)
    n_seeds = num.shape[0]
    rows = rng.integers(0, n_seeds, size=(n_boot, n_seeds))  # stage 1: training seeds, shared

    def means(x):  # stage 2: episodes within each resampled row
        cols = rng.integers(0, x.shape[1], size=(n_boot, n_seeds, x.shape[1]))
        return x[rows[:, :, None], cols].mean(axis=(1, 2))

    ratios = means(num) / np.maximum(means(den), np.finfo(float).tiny)
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(ratios, [alpha, 1.0 - alpha])
    return Interval(float(num.mean() / den.mean()), float(low), float(high), float(level))
