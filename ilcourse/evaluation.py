"""Closed-loop evaluation and the statistics every learning claim of the course is asserted on.

One evaluator for every notebook and algorithm::

    result = evaluate("ilcourse/Reacher-v0", policy, episode_seeds=range(100))
    result.success_rate, result.mean_return          # the point estimates
    bootstrap_ci(result.success)                     # a 95 % interval over the episodes

and, for a claim about a LEARNING ALGORITHM rather than one trained network, over independently
trained policies (training seeds), each run on the same episode seeds::

    success_bc, _ = evaluate_many(env, [bc_policy(seed) for seed in range(5)], range(100))
    success_dagger, _ = evaluate_many(env, [dagger_policy(seed) for seed in range(5)], range(100))
    ci = difference_ci(success_dagger, success_bc)  # DAgger - BC, paired by episode seed
    assert ci.low > 0.3                             # the claim, on the interval's lower end

Why a crossed design needs its own interval. The success rate of "BC with 20 demonstrations"
varies with the training seed (initial weights, minibatch order) and with the episode (some
initial states are harder). The course evaluates every training seed, and both arms of a
comparison, on the SAME episode seeds: seeds and episodes are CROSSED, not nested, so one hard
episode lowers every seed's score at once. Model an outcome as

    y[s, e] = mu + a_s + b_e + r_{s,e}      (seed effect, episode difficulty, the rest)

The grand mean then has variance sigma_a^2 / S + sigma_b^2 / E + sigma_r^2 / (S E), and the
two-way analysis of variance estimates it without bias (Searle, Casella & McCulloch 1992, ch. 4):

    Var(mean) = (MS_seeds + MS_episodes - MS_residual) / (S E).

``mean_ci`` and ``difference_ci`` use this estimate with a t quantile on S - 1 degrees of
freedom. With 5 seeds the seed term is estimated from 4 degrees of freedom, so a normal quantile
(or a percentile bootstrap) is too narrow when seeds dominate; t on S - 1 is exact when they
do and conservative when episodes dominate. A success rate's interval is formed on the logit
scale and mapped back (per-seed rates near 1 are skewed; the logit makes them symmetric), so it
stays inside [0, 1]; at 0 or 1 exactly, where the data carry no variance, the exact
Clopper-Pearson bound over the S E episodes is reported instead. ``tests/test_evaluation.py``
simulates the crossed model from episode-dominated to seed-dominated at 5 x 100 and 3 x 100,
binary and continuous, and checks >= 93 % coverage for means and paired differences.

``bootstrap_ci`` and ``paired_bootstrap_ci`` keep the two-stage (nested) percentile bootstrap,
which resamples seeds, then episodes within each seed. It treats every seed's episodes as
fresh draws, so it misses the shared episode difficulty: in the same simulation its nominal 95 %
intervals cover 63-87 % when episodes or seeds matter. Use it for one policy's episodes (1-D
input, where it is the ordinary bootstrap) or for comparison; assert claims on ``mean_ci`` and
``difference_ci``.

Pairing (the same episode seeds for both methods, differences taken per episode) removes the
variation that comes from some initial states simply being harder, which is why paired
intervals are much narrower than the difference of two unpaired ones.

Why batched. Episodes are stepped in lockstep over ``n_envs`` copies of the env and the policy
is called once per step on the stacked observations of all running episodes: for an MLP policy
the forward pass of 16 observations costs about as much as one, so evaluating 100 episodes costs
a few seconds instead of a minute. The episodes are still exactly the sequential ones: episode
``i`` starts from ``env.reset(seed=episode_seeds[i])`` in its own env copy. (A float32 forward
pass over a batch rounds differently from one over a single row, by ~1e-7, so a batched episode
matches the sequential one to rounding; the same ``n_envs`` always gives the same numbers.)
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from ilcourse.data import Trajectory
from ilcourse.utils import check_finite_array, check_int, check_number

__all__ = [
    "Episodes",
    "Interval",
    "bootstrap_ci",
    "difference_ci",
    "evaluate",
    "evaluate_many",
    "mean_ci",
    "paired_bootstrap_ci",
]


# ---------------------------------------------------------------------------------------------
# Closed-loop evaluation
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Episodes:
    """The outcome of one policy on a list of seeded episodes (one entry per episode seed)."""

    success: np.ndarray  # (n,) bool: info["is_success"] at the episode's last step
    returns: np.ndarray  # (n,) float: the undiscounted return sum_t r_t
    lengths: np.ndarray  # (n,) int: the number of actions taken
    episode_seeds: np.ndarray  # (n,) int
    trajectories: list[Trajectory] | None = None  # kept only with keep_trajectories=True

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.success))

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns))

    def __repr__(self) -> str:
        return (f"Episodes(n={len(self.success)}, success_rate={self.success_rate:.3f}, "
                f"mean_return={self.mean_return:.3f})")


def _episode_seeds(episode_seeds) -> np.ndarray:
    if isinstance(episode_seeds, (int, np.integer)) and not isinstance(episode_seeds, bool):
        raise TypeError(
            "episode_seeds must be a sequence of ints (for example range(100)), "
            f"got the single int {episode_seeds!r}"
        )
    seeds = np.asarray(list(episode_seeds) if isinstance(episode_seeds, Iterable) else episode_seeds)
    if seeds.ndim != 1 or len(seeds) == 0:
        raise ValueError(
            f"episode_seeds must be a non-empty 1-D sequence of ints, got shape {seeds.shape}"
        )
    if not np.issubdtype(seeds.dtype, np.integer):
        raise TypeError(f"episode_seeds must hold ints, got dtype {seeds.dtype}")
    if np.any(seeds < 0):
        raise ValueError(f"episode_seeds must be >= 0, got {int(seeds.min())}")
    return seeds.astype(np.int64)


def _env_factory(env) -> Callable[[], gym.Env]:
    """A zero-argument function that makes one independent copy of ``env``."""
    if isinstance(env, str):
        return lambda: gym.make(env)
    if isinstance(env, gym.Env):
        spec = getattr(env, "spec", None)
        if spec is not None:
            # Rebuild from the registration: same id, same keyword arguments (goal, obstacle, ...).
            return lambda: gym.make(spec.id, **(spec.kwargs or {}))
        # An env built directly (a TabularMDP, an env class called by hand): copy it. Copies are
        # made before any episode runs, so they share no simulator state with each other.
        return lambda: copy.deepcopy(env)
    if callable(env):
        return env
    raise TypeError(
        "env must be a Gymnasium id string, a Gymnasium env or a zero-argument function making one, "
        f"got {type(env).__name__}"
    )


def _act(policy, obs: list, batched: bool) -> list:
    """Actions of ``policy`` for a list of observations: one batched call when it can take one."""
    if batched:
        actions = policy(np.stack(obs))
        if len(actions) != len(obs):
            raise ValueError(
                f"policy returned {len(actions)} actions for a batch of {len(obs)} observations; "
                "a policy with accepts_batch = True must map (N, obs_dim) to N actions"
            )
        return list(actions)
    return [policy(o) for o in obs]


def evaluate(
    env,
    policy,
    episode_seeds,
    *,
    n_envs: int = 16,
    max_steps: int | None = None,
    keep_trajectories: bool = False,
) -> Episodes:
    """Run ``policy`` closed loop from ``env.reset(seed=s)`` for every ``s`` in ``episode_seeds``.

    Args:
        env: a Gymnasium id (``"ilcourse/Reacher-v0"``), an env (copied through its spec, or
            deep-copied when it has none), or a zero-argument function that makes one.
        policy: any callable ``obs -> action``. If it has ``accepts_batch = True`` (the MLP and
            tabular policies do) it is called once per step on the stacked observations of all
            running episodes; otherwise once per observation. A policy with a ``reset()`` method
            (for example a DAgger mixture that draws its coin per episode) is run one episode at a
            time, with ``reset()`` before each, so that its per-episode state stays per episode.
        episode_seeds: the reset seeds, one episode each (the same list for every policy makes
            the comparison paired).
        n_envs: how many episodes run in lockstep (env copies).
        max_steps: cut an episode after this many actions (the env's own horizon otherwise).
        keep_trajectories: also return every episode as a ``Trajectory``.

    Returns:
        ``Episodes`` with ``success``, ``returns``, ``lengths`` in the order of ``episode_seeds``.
    """
    if not callable(policy):
        raise TypeError(f"policy must be callable obs -> action, got {type(policy).__name__}")
    seeds = _episode_seeds(episode_seeds)
    if not isinstance(n_envs, (int, np.integer)) or isinstance(n_envs, bool) or n_envs < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
    if max_steps is not None and (not isinstance(max_steps, (int, np.integer))
                                  or isinstance(max_steps, bool) or max_steps < 1):
        raise ValueError(f"max_steps must be None or an int >= 1, got {max_steps!r}")
    make = _env_factory(env)
    stateful = hasattr(policy, "reset")
    batched = bool(getattr(policy, "accepts_batch", False)) and not stateful
    n_copies = 1 if stateful else min(int(n_envs), len(seeds))
    envs = [make() for _ in range(n_copies)]

    n = len(seeds)
    success = np.zeros(n, dtype=bool)
    returns = np.zeros(n)
    lengths = np.zeros(n, dtype=np.int64)
    trajectories: list[Trajectory | None] = [None] * n

    # Each env copy runs one episode at a time; `running[k]` is the episode index it is on.
    next_episode = 0
    running: dict[int, dict] = {}

    def start(k: int) -> None:
        nonlocal next_episode
        i = next_episode
        next_episode += 1
        if stateful:
            policy.reset()
        obs, _ = envs[k].reset(seed=int(seeds[i]))
        running[k] = {"i": i, "obs": [obs], "acts": [], "rews": [], "infos": []}

    for k in range(n_copies):
        if next_episode < n:
            start(k)
    try:
        while running:
            slots = sorted(running)
            actions = _act(policy, [running[k]["obs"][-1] for k in slots], batched)
            for k, action in zip(slots, actions):
                ep = running[k]
                obs, reward, terminated, truncated, info = envs[k].step(action)
                ep["obs"].append(obs)
                ep["acts"].append(action)
                ep["rews"].append(float(reward))
                ep["infos"].append(info)
                cut = max_steps is not None and len(ep["acts"]) >= max_steps
                if terminated or truncated or cut:
                    i = ep["i"]
                    success[i] = bool(info.get("is_success", False))
                    returns[i] = float(np.sum(ep["rews"]))
                    lengths[i] = len(ep["acts"])
                    if keep_trajectories:
                        trajectories[i] = Trajectory(
                            np.asarray(ep["obs"]), np.asarray(ep["acts"]),
                            np.asarray(ep["rews"], dtype=np.float64), ep["infos"],
                            terminal=bool(terminated),
                        )
                    del running[k]
                    if next_episode < n:
                        start(k)
    finally:
        for e in envs:
            e.close()
    return Episodes(success, returns, lengths, seeds,
                    [t for t in trajectories if t is not None] if keep_trajectories else None)


def evaluate_many(env, policies: Sequence, episode_seeds, **kwargs) -> tuple[np.ndarray, np.ndarray]:
    """``evaluate`` each of ``policies`` (one per training seed) on the SAME ``episode_seeds``.

    Returns ``success`` (n_policies, n_episodes) as floats 0/1 and ``returns`` of the same shape:
    the two-level data ``bootstrap_ci`` and ``paired_bootstrap_ci`` take.
    """
    if isinstance(policies, (str, bytes)) or not isinstance(policies, Sequence) or len(policies) == 0:
        raise ValueError(
            "policies must be a non-empty list of policies (one per training seed), "
            f"got {type(policies).__name__}"
        )
    results = [evaluate(env, p, episode_seeds, **kwargs) for p in policies]
    return (np.stack([r.success.astype(np.float64) for r in results]),
            np.stack([r.returns for r in results]))


# ---------------------------------------------------------------------------------------------
# Bootstrap intervals
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval ``[low, high]`` at ``level``."""

    estimate: float
    low: float
    high: float
    level: float = 0.95

    def __str__(self) -> str:
        return f"{self.estimate:.3f} [{self.low:.3f}, {self.high:.3f}]"

    def __repr__(self) -> str:
        pct = int(round(100 * self.level))
        return f"Interval({self.estimate:.4g}, {pct}% CI [{self.low:.4g}, {self.high:.4g}])"


def _values(name: str, values) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim not in (1, 2) or arr.size == 0 or 0 in arr.shape:
        raise ValueError(
            f"{name} must be a non-empty array of shape (n_episodes,) or (n_seeds, n_episodes), "
            f"got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return arr


def _paired(a, b) -> tuple[np.ndarray, np.ndarray]:
    """Both arms of a paired comparison, checked: same seeds, same episodes."""
    a, b = _values("a", a), _values("b", b)
    if a.shape != b.shape:
        raise ValueError(
            f"a and b must have the same shape (paired: same seeds, same episodes), "
            f"got a {a.shape} and b {b.shape}"
        )
    return a, b






def _bounds(bounds) -> tuple[float, float]:
    if not (isinstance(bounds, (tuple, list)) and len(bounds) == 2):
        raise TypeError(f"bounds must be a pair (lo, hi), got {bounds!r}")
    lo, hi = check_number("bounds[0]", bounds[0]), check_number("bounds[1]", bounds[1])
    if not lo < hi:
        raise ValueError(f"bounds must have lo < hi, got {tuple(bounds)}")
    return float(lo), float(hi)


def _level(level) -> float:
    """A confidence level, in (0, 1) (through the shared check, so its messages are the package's)."""
    return check_number("level", level, 0.0, 1.0, low_open=True, high_open=True,
                        expected="a number in (0, 1), for example 0.95")


def _bootstrap_means(x: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``n_boot`` bootstrap replicates of the grand mean of ``x``.

    1-D ``x`` (episodes): resample episodes with replacement.
    2-D ``x`` (seeds, episodes): resample seeds with replacement, then, within each resampled
    seed, its episodes with replacement (two-stage bootstrap). The grand mean weights seeds
    equally, as the point estimate does (every seed has the same number of episodes).
    """
    if x.ndim == 1:
        idx = rng.integers(0, len(x), size=(n_boot, len(x)))
        return x[idx].mean(axis=1)
    n_seeds, n_eps = x.shape
    seed_idx = rng.integers(0, n_seeds, size=(n_boot, n_seeds))          # stage 1: seeds
    ep_idx = rng.integers(0, n_eps, size=(n_boot, n_seeds, n_eps))       # stage 2: episodes
    return x[seed_idx[:, :, None], ep_idx].mean(axis=(1, 2))


def bootstrap_ci(values, *, level: float = 0.95, n_boot: int = 2000, seed: int = 0) -> Interval:
    """Percentile bootstrap interval for the mean of ``values``.

    ``values`` (n_episodes,): one policy's per-episode outcomes (success as 0/1, or returns).
    ``values`` (n_seeds, n_episodes): one algorithm trained with n_seeds seeds, each evaluated on
    the same episodes; resampled at both levels (see the module docstring). With a single seed
    the interval only reflects episode noise, so a claim about an algorithm needs >= 5 seeds.
    """
    x = _values("values", values)
    level, n_boot = _level(level), check_int("n_boot", n_boot, low=100)
    means = _bootstrap_means(x, n_boot, np.random.default_rng(seed))
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return Interval(float(x.mean()), float(low), float(high), level)


def paired_bootstrap_ci(a, b, *, level: float = 0.95, n_boot: int = 2000, seed: int = 0) -> Interval:
    """Interval for mean(a) - mean(b), paired: ``a[i, j]`` and ``b[i, j]`` share episode seed j
    (and row i pairs the i-th training seed of each method).

    The per-episode differences ``a - b`` are bootstrapped (two levels for 2-D input), so that the
    difficulty of episode j, common to both methods, cancels before resampling.
    """
    a, b = _paired(a, b)
    return bootstrap_ci(a - b, level=level, n_boot=n_boot, seed=seed)


# ---------------------------------------------------------------------------------------------
# Intervals for the crossed design (seeds x the same episodes): the ones claims are asserted on
# ---------------------------------------------------------------------------------------------


def _variance_of_mean(x: np.ndarray) -> tuple[float, int]:
    """Var(grand mean of x) and its degrees of freedom, for x of shape (S, E) or (E,).

    (S, E): the two-way ANOVA estimate (MS_seeds + MS_episodes - MS_residual) / (S E) of the
    module docstring, never below its largest single term (each variance component is >= 0), on
    S - 1 degrees of freedom. (E,) or S = 1: one policy, Var = s^2 / E on E - 1.
    """
    if x.ndim == 1 or x.shape[0] == 1:
        x = x.ravel()
        return (float(x.var(ddof=1)) / len(x) if len(x) > 1 else 0.0), max(len(x) - 1, 1)
    S, E = x.shape
    if E == 1:
        return float(x.var(ddof=1)) / S, S - 1
    seed_means, episode_means, grand = x.mean(1), x.mean(0), x.mean()
    ms_seeds = E * seed_means.var(ddof=1)
    ms_episodes = S * episode_means.var(ddof=1)
    residual = x - seed_means[:, None] - episode_means[None, :] + grand
    ms_residual = (residual**2).sum() / ((S - 1) * (E - 1))
    var = (ms_seeds + ms_episodes - ms_residual) / (S * E)
    return float(max(var, ms_seeds / (S * E), ms_episodes / (S * E))), S - 1


def _t_interval(x: np.ndarray, level: float, proportion: bool) -> Interval:
    from scipy import special, stats

    estimate = float(x.mean())
    var, df = _variance_of_mean(x)
    t = float(stats.t.ppf(0.5 + level / 2, df))
    if proportion and estimate in (0.0, 1.0):
        # No variance to estimate: the exact (Clopper-Pearson) bound on the S E episodes.
        n, alpha = x.size, 1.0 - level
        bound = (alpha / 2) ** (1.0 / n)
        return Interval(estimate, 0.0, 1.0 - bound, level) if estimate == 0.0 else Interval(
            estimate, bound, 1.0, level)
    if proportion:
        # Delta method on the logit scale: se(logit p) = se(p) / (p (1 - p)).
        half = t * np.sqrt(var) / (estimate * (1.0 - estimate))
        centre = special.logit(estimate)
        return Interval(estimate, float(special.expit(centre - half)),
                        float(special.expit(centre + half)), level)
    half = t * np.sqrt(var)
    return Interval(estimate, estimate - half, estimate + half, level)


def mean_ci(values, *, level: float = 0.95, bounds: tuple[float, float] | None = None) -> Interval:
    """Interval for the mean of ``values`` under the crossed design (module docstring).

    ``values`` (n_seeds, n_episodes): one algorithm trained with n_seeds seeds, each evaluated on
    the same episodes: the ANOVA variance with t on n_seeds - 1 degrees of freedom.
    ``values`` (n_episodes,): one policy's episodes, t on n_episodes - 1.
    Success (only 0s and 1s): formed on the logit scale, inside [0, 1]; Clopper-Pearson at 0 or 1.

    ``bounds=(lo, hi)``: the values are known to lie in [lo, hi] (a rate or an accuracy per seed:
    ``bounds=(0, 1)``). The interval is then formed on the logit scale of (x - lo) / (hi - lo), as
    for a success rate, so it stays inside the bounds: a plain t interval of rates near 1 runs past
    1 (0.97 +- 0.05). Values outside the bounds are an error, never clipped. Values all on the
    bounds (every seed's rate at 0 or 1) have no logit: the plain t interval is kept, within the
    bounds (zero width when they agree); these are rates, not 0/1 outcomes, so no exact bound
    applies; for one, pass the outcomes themselves without ``bounds``. Coverage, simulated in
    ``tests/test_evaluation.py`` (crossed model on the logit scale, 3 and 5 seeds): >= 93 % except
    where a large seed effect meets a rate near 1 (seeds' rates skewed from ~0.7 to ~0.99), where
    it is ~92 % against the plain t interval's ~88 %; with so few seeds no symmetric-scale method
    corrects that skew, so read such intervals as approximate.
    """
    x = _values("values", values)
    level = _level(level)
    if bounds is None:
        return _t_interval(x, level, proportion=bool(np.all((x == 0) | (x == 1))))
    lo, hi = _bounds(bounds)
    if x.min() < lo or x.max() > hi:
        raise ValueError(f"values must lie inside bounds [{lo}, {hi}], got values from {x.min()} to "
                         f"{x.max()}")
    u = (x - lo) / (hi - lo)
    if np.all((u == 0) | (u == 1)):
        plain = _t_interval(u, level, proportion=False)
        ci = Interval(plain.estimate, max(plain.low, 0.0), min(plain.high, 1.0), plain.level)
    else:  # at least one value strictly inside, so the scaled mean is too: its logit exists
        ci = _t_interval(u, level, proportion=True)
    scale = hi - lo
    return Interval(lo + scale * ci.estimate, lo + scale * ci.low, lo + scale * ci.high, ci.level)


def difference_ci(a, b, *, level: float = 0.95) -> Interval:
    """Interval for mean(a) - mean(b), paired by episode: ``a[i, j]`` and ``b[i, j]`` share
    episode seed j; row i of each is an independently trained seed (any pairing of the rows
    serves: their difference carries both arms' seed variance).

    The per-episode differences ``a - b`` go through ``mean_ci``'s crossed-design variance, so the
    difficulty of episode j, common to both arms, cancels before anything is estimated. For two
    success rates (only 0s and 1s) the interval is kept inside [-1, 1], the range of the difference.
    """
    a, b = _paired(a, b)
    ci = _t_interval(a - b, _level(level), proportion=False)
    if np.all((a == 0) | (a == 1)) and np.all((b == 0) | (b == 1)):
        ci = Interval(ci.estimate, max(ci.low, -1.0), min(ci.high, 1.0), ci.level)
    return ci


def ratio_ci(numerator, denominator, *, level: float = 0.95) -> Interval:
    """Interval for mean(numerator) / mean(denominator) under the crossed design.

    For the covariate-shift ratio: ``numerator`` = per-episode action errors on the learner's own
    states, ``denominator`` = on the expert's states, one row per training seed, the SAME episode
    seeds in every row and both arrays (shapes (S, E)). The ratio R = N / D is linearised (the
    delta method, as for Fieller's ratio): Z = N - R D has mean 0 at the true R, so its crossed
    variance (``mean_ci``'s ANOVA estimate, in which an episode's difficulty shared by both arrays
    cancels) gives se(log R) = sqrt(Var(mean Z)) / mean(N), and the interval is
    exp(log R +- t_{S-1} se): it stays positive and is skewed as a ratio is.

    Arrays whose columns are different episodes ((S, E) and (S, M), or 1-D of any lengths for one
    policy): Var(log R) = Var(N)/N^2 + Var(D)/D^2 - 2 Cov(N, D)/(N D), each variance the crossed
    estimate of its own array and the covariance that of the seed means (row i of both arrays is
    one trained policy). ``tests/test_evaluation.py`` checks coverage by simulation.
    """
    from scipy import stats as scipy_stats

    level = _level(level)
    num = np.atleast_2d(check_finite_array("numerator", numerator))
    den = np.atleast_2d(check_finite_array("denominator", denominator))
    if num.ndim != 2 or den.ndim != 2 or num.shape[0] != den.shape[0] or 0 in num.shape + den.shape:
        raise ValueError(f"numerator and denominator must be non-empty, (n,) or (n_seeds, n) with the "
                         f"same n_seeds, got shapes {np.shape(numerator)} and {np.shape(denominator)}")
    n_mean, d_mean = float(num.mean()), float(den.mean())
    if d_mean <= 0 or n_mean <= 0:
        raise ValueError(f"numerator and denominator must have positive means (errors, costs), got "
                         f"{n_mean} and {d_mean}")
    ratio = n_mean / d_mean
    if num.shape == den.shape:
        var, df = _variance_of_mean(num - ratio * den)
        var_log = var / n_mean**2
    else:
        var_n, df_n = _variance_of_mean(num)
        var_d, df_d = _variance_of_mean(den)
        S = num.shape[0]
        cov = float(np.cov(num.mean(1), den.mean(1), ddof=1)[0, 1]) / S if S > 1 else 0.0
        var_log = max(var_n / n_mean**2 + var_d / d_mean**2 - 2 * cov / (n_mean * d_mean), 0.0)
        df = min(df_n, df_d)
    half = float(scipy_stats.t.ppf(0.5 + level / 2, df)) * np.sqrt(var_log)
    return Interval(ratio, float(ratio * np.exp(-half)), float(ratio * np.exp(half)), level)
