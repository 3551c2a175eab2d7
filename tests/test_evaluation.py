"""ilcourse.evaluation: the batched evaluator equals the sequential rollout; the bootstrap intervals
cover what they should and pair what they should."""

import numpy as np
import pytest

import ilcourse  # noqa: F401  (registers the envs)
from ilcourse.data import rollout
from ilcourse.envs.tabular import cliff_chain
from ilcourse.evaluation import (
    Episodes,
    bootstrap_ci,
    difference_ci,
    evaluate,
    evaluate_many,
    mean_ci,
    paired_bootstrap_ci,
    ratio_ci,
)
from ilcourse.experts import expert_for
from ilcourse.policies import DeterministicPolicy


class _Counting:
    """An MLP policy that records the batch sizes it was called with."""

    accepts_batch = True

    def __init__(self, policy):
        self.policy, self.batch_sizes = policy, []

    def __call__(self, obs):
        self.batch_sizes.append(len(obs))
        return self.policy(obs)


def test_batched_evaluation_equals_sequential_rollouts():
    import gymnasium as gym

    env = gym.make("ilcourse/PushBox-v0")
    policy = _Counting(DeterministicPolicy(env.observation_space.shape[0], 2, seed=3))
    seeds = list(range(7, 19))
    batched = evaluate("ilcourse/PushBox-v0", policy, seeds, n_envs=5, keep_trajectories=True)
    assert max(policy.batch_sizes) == 5  # really batched
    again = evaluate("ilcourse/PushBox-v0", policy.policy, seeds, n_envs=5)
    np.testing.assert_array_equal(again.returns, batched.returns)  # same settings: same numbers
    for j, s in enumerate(seeds):
        (ref,) = rollout(env, policy.policy, 1, seed=s)
        traj = batched.trajectories[j]
        # A float32 forward pass on a batch rounds differently from one on a single row (BLAS
        # blocks the sums differently), so the match is to rounding, not bit for bit.
        np.testing.assert_allclose(traj.obs, ref.obs, atol=1e-4)
        np.testing.assert_allclose(traj.acts, ref.acts, atol=1e-4)
        assert batched.returns[j] == pytest.approx(ref.ret, abs=1e-3)
        assert batched.lengths[j] == len(ref)
        assert batched.success[j] == ref.is_success


def test_expert_evaluated_per_observation_and_succeeds():
    import gymnasium as gym

    env = gym.make("ilcourse/Reacher-v0")
    result = evaluate(env, expert_for(env), range(6), n_envs=3)
    assert isinstance(result, Episodes)
    assert result.success.tolist() == [True] * 6
    assert result.lengths.tolist() == [100] * 6


def test_tabular_env_without_spec_is_copied():
    mdp = cliff_chain()
    pi_star = expert_for(mdp)
    result = evaluate(mdp, pi_star, range(4))
    # The expert never falls off the cliff: zero cost, so return 0 in every episode.
    assert result.returns.tolist() == [0.0] * 4
    assert result.lengths.tolist() == [mdp.horizon] * 4


def test_max_steps_cuts_episodes():
    result = evaluate("ilcourse/Reacher-v0", lambda obs: np.zeros(2), range(3), max_steps=7)
    assert result.lengths.tolist() == [7, 7, 7]


def test_policy_with_reset_runs_one_episode_at_a_time():
    class Stateful:
        accepts_batch = True  # must be ignored: per-episode state

        def __init__(self):
            self.resets, self.calls = 0, []

        def reset(self):
            self.resets += 1

        def __call__(self, obs):
            self.calls.append(np.ndim(obs))
            return np.zeros(2)

    pol = Stateful()
    evaluate("ilcourse/Reacher-v0", pol, range(3), max_steps=4)
    assert pol.resets == 3
    assert set(pol.calls) == {1}  # single observations, never a batch


def test_evaluate_many_shapes_and_pairing():
    env = "ilcourse/Reacher-v0"
    policies = [DeterministicPolicy(10, 2, seed=s) for s in range(3)]
    success, returns = evaluate_many(env, policies, range(4), max_steps=5)
    assert success.shape == returns.shape == (3, 4)
    again = evaluate(env, policies[1], range(4), max_steps=5)
    np.testing.assert_array_equal(returns[1], again.returns)


@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        (dict(episode_seeds=5), TypeError, ["episode_seeds", "sequence", "5"]),
        (dict(episode_seeds=[]), ValueError, ["episode_seeds", "non-empty"]),
        (dict(episode_seeds=[0.5, 1.0]), TypeError, ["episode_seeds", "float"]),
        (dict(episode_seeds=[-1, 2]), ValueError, ["episode_seeds", ">= 0", "-1"]),
        (dict(episode_seeds=[0], n_envs=0), ValueError, ["n_envs", ">= 1", "0"]),
        (dict(episode_seeds=[0], max_steps=0), ValueError, ["max_steps", ">= 1", "0"]),
    ],
)
def test_evaluate_rejects_bad_arguments(kwargs, exc, words):
    with pytest.raises(exc) as err:
        evaluate("ilcourse/Reacher-v0", lambda o: np.zeros(2), **kwargs)
    for w in words:
        assert w in str(err.value)


def test_evaluate_rejects_non_env_and_non_policy():
    with pytest.raises(TypeError, match="env"):
        evaluate(3.0, lambda o: 0, [0])
    with pytest.raises(TypeError, match="policy"):
        evaluate("ilcourse/Reacher-v0", "not a policy", [0])


# --- bootstrap -------------------------------------------------------------------------------


def test_one_level_interval_covers_the_true_mean_at_about_the_nominal_rate():
    rng = np.random.default_rng(0)
    p, hits, trials = 0.7, 0, 300
    for t in range(trials):
        x = rng.random(100) < p
        ci = bootstrap_ci(x, n_boot=500, seed=t)
        hits += ci.low <= p <= ci.high
        assert ci.low <= ci.estimate <= ci.high
    # Percentile bootstrap of a binomial mean at n=100: coverage close to 95 %.
    assert 0.90 <= hits / trials <= 0.98


def test_two_level_interval_is_wider_than_one_level_when_seeds_differ():
    rng = np.random.default_rng(1)
    # Five "training seeds" whose success rates really differ (0.3 .. 0.9).
    rates = np.array([0.3, 0.45, 0.6, 0.75, 0.9])
    x = (rng.random((5, 200)) < rates[:, None]).astype(float)
    two = bootstrap_ci(x)
    one = bootstrap_ci(x.reshape(-1))
    assert two.estimate == pytest.approx(one.estimate)
    assert (two.high - two.low) > 2.0 * (one.high - one.low)


def test_two_level_interval_covers_the_algorithm_mean():
    """Seeds drawn around an algorithm-level mean of 0.6: the two-level interval covers it at
    close to the nominal rate, the one-level interval over pooled episodes far less often."""
    rng = np.random.default_rng(2)
    hits_two = hits_one = 0
    trials = 200
    for t in range(trials):
        rates = np.clip(rng.normal(0.6, 0.12, size=6), 0, 1)
        x = (rng.random((6, 100)) < rates[:, None]).astype(float)
        hits_two += bootstrap_ci(x, n_boot=400, seed=t).low <= 0.6 <= bootstrap_ci(
            x, n_boot=400, seed=t).high
        one = bootstrap_ci(x.reshape(-1), n_boot=400, seed=t)
        hits_one += one.low <= 0.6 <= one.high
    assert hits_two / trials >= 0.80
    assert hits_one / trials < hits_two / trials - 0.2


def test_pairing_cancels_shared_episode_difficulty():
    rng = np.random.default_rng(3)
    difficulty = rng.normal(0, 5, size=(5, 150))  # shared by both methods, episode by episode
    a = difficulty + 1.0 + rng.normal(0, 0.5, size=difficulty.shape)
    b = difficulty + rng.normal(0, 0.5, size=difficulty.shape)
    paired = paired_bootstrap_ci(a, b)
    assert paired.estimate == pytest.approx(float(np.mean(a - b)))
    assert 0.8 < paired.low < 1.0 < paired.high < 1.2
    # Unpaired, the shared difficulty dominates: each method's own interval is far wider.
    unpaired = bootstrap_ci(a)
    assert (unpaired.high - unpaired.low) > 4 * (paired.high - paired.low)


def test_same_seed_same_interval_and_different_seed_differs():
    x = np.random.default_rng(4).random((5, 100))
    assert bootstrap_ci(x, seed=1) == bootstrap_ci(x, seed=1)
    assert bootstrap_ci(x, seed=1) != bootstrap_ci(x, seed=2)


@pytest.mark.parametrize(
    "call, exc, words",
    [
        (lambda: bootstrap_ci([]), ValueError, ["values", "non-empty"]),
        (lambda: bootstrap_ci(np.zeros((2, 3, 4))), ValueError, ["values", "(2, 3, 4)"]),
        (lambda: bootstrap_ci([1.0, np.nan]), ValueError, ["values", "finite"]),
        (lambda: bootstrap_ci([1.0, 0.0], level=95), ValueError, ["level", "(0, 1)", "95"]),
        (lambda: bootstrap_ci([1.0, 0.0], level="high"), TypeError, ["level", "str"]),
        (lambda: bootstrap_ci([1.0, 0.0], n_boot=10), ValueError, ["n_boot", ">= 100", "10"]),
        (lambda: paired_bootstrap_ci(np.zeros((5, 100)), np.zeros((5, 99))), ValueError,
         ["same shape", "(5, 100)", "(5, 99)"]),
        (lambda: evaluate_many("ilcourse/Reacher-v0", [], [0]), ValueError, ["policies", "non-empty"]),
    ],
)
def test_statistics_reject_bad_input(call, exc, words):
    with pytest.raises(exc) as err:
        call()
    for w in words:
        assert w in str(err.value)


# ---------------------------------------------------------------------------------------------
# Coverage under the crossed design: seeds x the same episodes, shared by both arms
# ---------------------------------------------------------------------------------------------

# (sigma_seed, sigma_episode): from episode-dominated to seed-dominated. Every setting also has
# an episode x method interaction (0.3) and a residual (1.0); binary outcomes threshold the same
# model on the logit scale, y ~ Bernoulli(sigmoid(logit p + a_s + b_e + g_e + r)).
CROSSED_GRID = {"episode-dominated": (0.1, 1.5), "balanced": (0.5, 0.5), "seed-dominated": (1.0, 0.3),
                "noise only": (0.0, 0.0)}


def _crossed_experiments(rng, n_exp, n_seeds, n_eps, sigma_seed, sigma_episode, kind, paired):
    """n_exp simulated evaluations (n_exp, n_seeds, n_eps) and the population value they estimate."""
    from scipy import special

    shape = (n_exp, n_seeds, n_eps)
    episode = rng.normal(0, sigma_episode, (n_exp, 1, n_eps))  # shared by every seed and both arms

    def arm(centre):
        latent = (centre + rng.normal(0, sigma_seed, (n_exp, n_seeds, 1)) + episode
                  + rng.normal(0, 0.3, (n_exp, 1, n_eps)))
        if kind == "continuous":
            return latent + rng.normal(0, 1.0, shape)
        return (rng.random(shape) < special.expit(latent + rng.normal(0, 1.0, shape))).astype(float)

    def population(centre):
        if kind == "continuous":
            return centre
        draws = centre + rng.normal(0, np.sqrt(sigma_seed**2 + sigma_episode**2 + 0.3**2 + 1.0), 400_000)
        return float(special.expit(draws).mean())

    centre = 0.0 if kind == "continuous" else float(special.logit(kind))
    if not paired:
        return arm(centre), population(centre)
    return (arm(centre), arm(centre - 0.8)), population(centre) - population(centre - 0.8)


@pytest.mark.parametrize("n_seeds", [5, 3])
@pytest.mark.parametrize("kind", ["continuous", 0.5, 0.9])  # a float: binary with that success rate
def test_crossed_intervals_keep_their_95_percent_where_the_nested_bootstrap_does_not(n_seeds, kind):
    rng = np.random.default_rng(2026)
    n_exp, coverage, nested = 2000, {}, {}
    for name, (sigma_seed, sigma_episode) in CROSSED_GRID.items():
        x, truth = _crossed_experiments(rng, n_exp, n_seeds, 100, sigma_seed, sigma_episode, kind, False)
        cis = [mean_ci(v) for v in x]
        coverage[name, "mean"] = np.mean([c.low <= truth <= c.high for c in cis])
        (a, b), truth_d = _crossed_experiments(rng, n_exp, n_seeds, 100, sigma_seed, sigma_episode,
                                               kind, True)
        cis = [difference_ci(u, w) for u, w in zip(a, b)]
        coverage[name, "difference"] = np.mean([c.low <= truth_d <= c.high for c in cis])
        # the two-stage bootstrap on the same kind of data, for comparison (fewer experiments: slow)
        boots = [bootstrap_ci(v, n_boot=400, seed=i) for i, v in enumerate(x[:200])]
        nested[name] = np.mean([c.low <= truth <= c.high for c in boots])
    print(f"\n{n_seeds} seeds x 100 episodes, {kind}:")
    for (name, what), c in coverage.items():
        print(f"  {name:18s} {what:10s} crossed {c:.3f}" + (f"   nested bootstrap {nested[name]:.3f}"
                                                          if what == "mean" else ""))
    assert min(coverage.values()) >= 0.93, coverage
    if kind == "continuous":
        # The nested bootstrap misses the shared episode difficulty: below 90 % where it dominates.
        assert nested["episode-dominated"] < 0.90


def test_a_proportion_at_0_or_1_gets_the_exact_bound_not_a_point():
    n = 5 * 100
    all_ok = mean_ci(np.ones((5, 100)))
    assert all_ok.high == 1.0 and all_ok.low == pytest.approx(0.025 ** (1 / n))  # Clopper-Pearson
    none = mean_ci(np.zeros(100))
    assert none.low == 0.0 and none.high == pytest.approx(1 - 0.025 ** (1 / 100))
    # a difference of two success rates stays inside [-1, 1]
    wide = difference_ci(np.ones((5, 4)), np.r_[[[0, 0, 0, 0]] * 4, [[1, 1, 1, 1]]].astype(float))
    assert wide.high == 1.0 and wide.estimate == pytest.approx(0.8)
    near = mean_ci(np.r_[np.ones(99), 0.0])
    assert 0.9 < near.low < 0.99 and near.high < 1.0  # logit scale: inside [0, 1], not [x, 1.0x]


def test_crossed_interval_widens_with_a_seed_effect_the_nested_variance_formula_ignores():
    rng = np.random.default_rng(0)
    episode = rng.normal(0, 1, (1, 100))
    shared = episode + rng.normal(0, 0.5, (5, 100))             # hard episodes hard for every seed
    fresh = rng.normal(0, 1, (5, 100)) + rng.normal(0, 0.5, (5, 100))  # same spread, not shared
    assert mean_ci(shared).high - mean_ci(shared).low > 1.5 * (mean_ci(fresh).high - mean_ci(fresh).low)
    # pairing: the shared difficulty cancels in a difference
    other = shared - 0.2 + rng.normal(0, 0.1, (5, 100))
    paired = difference_ci(shared, other)
    assert paired.high - paired.low < 0.3 * (mean_ci(shared).high - mean_ci(shared).low)
    assert paired.low > 0.1


@pytest.mark.parametrize("n_seeds", [5, 3])
@pytest.mark.parametrize("centre", [0.7, 0.95])
def test_bounded_rates_keep_their_95_percent_and_stay_inside_the_bounds(n_seeds, centre):
    """Rates in [0, 1] that are not 0/1 outcomes (an accuracy per seed and rater, a per-seed
    success rate): the crossed model on the logit scale, y = expit(logit c + a_s + b_e + r)."""
    from scipy import special

    rng = np.random.default_rng(7)
    n_exp, n_eps, coverage, plain, outside_plain = 1000, 20, {}, {}, 0
    for name, (sigma_seed, sigma_episode) in CROSSED_GRID.items():
        latent = (special.logit(centre) + rng.normal(0, sigma_seed, (n_exp, n_seeds, 1))
                  + rng.normal(0, sigma_episode, (n_exp, 1, n_eps))
                  + rng.normal(0, 0.5, (n_exp, n_seeds, n_eps)))
        y = special.expit(latent)
        spread = np.sqrt(sigma_seed**2 + sigma_episode**2 + 0.25)
        big = special.logit(centre) + spread * rng.normal(size=400_000)
        truth = float(special.expit(big).mean())
        cis = [mean_ci(v, bounds=(0, 1)) for v in y]
        assert all(0.0 <= c.low <= c.estimate <= c.high <= 1.0 for c in cis)
        coverage[name] = np.mean([c.low <= truth <= c.high for c in cis])
        plain_cis = [mean_ci(v) for v in y]
        plain[name] = np.mean([c.low <= truth <= c.high for c in plain_cis])
        outside_plain += sum(c.high > 1.0 for c in plain_cis)
    print(f"\n{n_seeds} seeds x {n_eps}, rates around {centre}: bounded {coverage}, plain t {plain}; "
          f"plain t intervals past 1: {outside_plain}")
    # Never worse than the plain t interval it replaces, and >= 93 % wherever the seeds' rates are
    # not strongly skewed. The corner where a large seed effect meets a rate near 1 (seed rates
    # from ~0.7 to ~0.99, 5 seeds) is skewed beyond what a delta method corrects: there the
    # bounded interval covers ~92 % against the plain interval's ~88 % (evaluation's docstring).
    assert all(coverage[k] >= plain[k] - 0.01 for k in coverage), (coverage, plain)
    skewed = {"seed-dominated"} if centre >= 0.95 else set()
    assert min(v for k, v in coverage.items() if k not in skewed) >= 0.93, coverage
    assert min(coverage.values()) >= 0.90, coverage
    if centre == 0.95:
        assert outside_plain > 0  # the case the bounds exist for: the plain interval leaves [0, 1]


def test_bounded_interval_scales_reads_outcomes_and_rejects_values_outside():
    rates = np.array([[0.91, 0.97, 0.99], [0.95, 0.99, 1.0]])
    ci = mean_ci(rates, bounds=(0, 1))
    assert ci.estimate == pytest.approx(rates.mean()) and ci.high < 1.0 and ci.low < ci.estimate
    # the same rates on a percent scale give the same interval, scaled
    pct = mean_ci(100 * rates, bounds=(0, 100))
    assert (pct.low, pct.high) == pytest.approx((100 * ci.low, 100 * ci.high))
    # rates all on a bound: no logit; the t interval within the bounds (zero width when they agree),
    # not the exact bound of as many single outcomes (these are rates: pass outcomes without bounds)
    at_one = mean_ci(np.ones(5), bounds=(0, 1))
    assert (at_one.estimate, at_one.low, at_one.high) == (1.0, 1.0, 1.0)
    assert mean_ci(np.ones((5, 100))).low < 1.0  # the outcomes themselves keep Clopper-Pearson
    mixed = mean_ci(np.array([0.0, 1.0, 1.0, 1.0, 1.0]), bounds=(0, 1))
    assert mixed.high == 1.0 and 0.0 <= mixed.low < mixed.estimate == 0.8
    for bad, exc, words in [((0.0, 0.9), ValueError, ["bounds [0.0, 0.9]", "1.0"]),
                            ((1, 0), ValueError, ["lo < hi", "(1, 0)"]),
                            (0.5, TypeError, ["bounds", "pair", "0.5"]),
                            (("a", 1), TypeError, ["bounds[0]"])]:
        with pytest.raises(exc) as err:
            mean_ci(rates, bounds=bad)
        for w in words:
            assert w in str(err.value), (bad, str(err.value))


# The interval of BC's on-own / on-expert action-error ratio (crossed design)


def _crossed(rng, S, E, sd_seed, sd_episode, skewed):
    """Errors on the learner's states (mean 4) and on the expert's (mean 1), seeds x the SAME
    episodes: a seed effect, an episode difficulty shared by both arrays, and per-cell noise
    (exponential: as skewed as squared action errors are)."""
    a, c = rng.normal(0, sd_seed, (S, 1)), rng.normal(0, sd_seed / 4, (S, 1))
    b = rng.normal(0, sd_episode, (1, E))
    if skewed:
        return 4 * (1 + a + b) * rng.exponential(1.0, (S, E)), (1 + c + b / 2) * rng.exponential(1.0, (S, E))
    return 4 * (1 + a + b + rng.normal(0, 0.3, (S, E))), 1 + c + b / 2 + rng.normal(0, 0.3, (S, E))


@pytest.mark.parametrize("sd_seed, sd_episode, skewed", [(0.0, 0.0, True), (0.2, 0.0, False),
                                                         (0.0, 0.2, True), (0.2, 0.2, True)])
def test_ratio_ci_keeps_its_coverage_in_the_crossed_design(sd_seed, sd_episode, skewed):
    rng = np.random.default_rng(0)
    hits = [ci.low <= 4.0 <= ci.high
            for ci in (ratio_ci(*_crossed(rng, 5, 100, sd_seed, sd_episode, skewed)) for _ in range(400))]
    assert np.mean(hits) >= 0.93, f"coverage {np.mean(hits):.3f} (nominal 0.95)"


def test_ratio_ci_exact_ratio_shrinks_with_episodes_and_refuses_bad_input():
    ci = ratio_ci(np.full((5, 20), 3.0), np.full((5, 30), 1.5))
    assert ci.estimate == pytest.approx(2.0)
    assert ci.low == pytest.approx(2.0) and ci.high == pytest.approx(2.0)
    rng = np.random.default_rng(0)
    small = ratio_ci(rng.exponential(4.0, (5, 20)), rng.exponential(1.0, (5, 20)))
    large = ratio_ci(rng.exponential(4.0, (5, 2000)), rng.exponential(1.0, (5, 2000)))
    assert small.low < 4.0 < small.high and large.low < 4.0 < large.high
    assert large.high - large.low < (small.high - small.low) / 3
    one = ratio_ci(rng.exponential(2.0, 200), rng.exponential(1.0, 100))  # 1-D: one policy, other episodes
    assert one.low < one.estimate < one.high
    bad = [(np.ones((5, 3)), np.ones((4, 3))), (np.ones(3), np.zeros(3)), (np.ones(3), [1, np.nan, 1])]
    for num, den in bad:
        with pytest.raises(ValueError, match="numerator|denominator"):
            ratio_ci(num, den)
