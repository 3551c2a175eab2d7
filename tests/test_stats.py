"""The interval of BC's on-own / on-expert action-error ratio: ilcourse.evaluation.ratio_ci (crossed
design) and ilcourse.stats.ratio_bootstrap_ci (nested bootstrap, kept for comparison); and the units
of the energy distance D that ilcourse.stats returns (the square root of a length)."""

import numpy as np
import pytest

from ilcourse.evaluation import ratio_ci
from ilcourse.stats import distribution_distance, ratio_bootstrap_ci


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


def test_constant_rows_give_the_exact_ratio():
    ci = ratio_bootstrap_ci(np.full((5, 20), 3.0), np.full((5, 30), 1.5))
    assert ci.estimate == pytest.approx(2.0)
    assert ci.low == pytest.approx(2.0) and ci.high == pytest.approx(2.0)


def test_interval_covers_the_ratio_and_shrinks_with_more_episodes():
    rng = np.random.default_rng(0)
    small = ratio_bootstrap_ci(rng.exponential(4.0, (5, 20)), rng.exponential(1.0, (5, 20)))
    large = ratio_bootstrap_ci(rng.exponential(4.0, (5, 2000)), rng.exponential(1.0, (5, 2000)))
    assert small.low < 4.0 < small.high and large.low < 4.0 < large.high
    assert large.high - large.low < (small.high - small.low) / 3


def test_seed_level_variation_widens_the_interval():
    rng = np.random.default_rng(1)
    seed_effect = np.array([1.0, 2.0, 3.0, 4.0, 5.0])[:, None]
    noisy = ratio_bootstrap_ci(seed_effect * np.ones((5, 100)), np.ones((5, 100)))
    assert noisy.high - noisy.low > 1.0  # between-seed spread survives infinitely many episodes
    one = ratio_bootstrap_ci(rng.exponential(2.0, 200), rng.exponential(1.0, 100))  # 1-D: one policy
    assert one.low < one.estimate < one.high


@pytest.mark.parametrize("num, den", [(np.ones((5, 3)), np.ones((4, 3))), (np.ones(3), np.zeros(3))])
def test_bad_input(num, den):
    with pytest.raises(ValueError):
        ratio_bootstrap_ci(num, den)


def test_energy_distance_is_in_the_square_root_of_the_states_units():
    # two point masses delta apart: D = sqrt(2 E|X - Y| - 0 - 0) = sqrt(2 delta)
    for delta in (0.01, 0.5, 3.0):
        x, y = np.zeros((4, 2)), np.tile([delta, 0.0], (4, 1))
        assert distribution_distance(x, y) == pytest.approx(np.sqrt(2 * delta), rel=1e-12)
    # states in centimetres instead of metres (x 100): D grows 10-fold, not 100-fold
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(200, 2)), rng.normal(0.3, 1.0, size=(150, 2))
    assert distribution_distance(100 * a, 100 * b) == pytest.approx(
        10 * distribution_distance(a, b), rel=1e-9)
