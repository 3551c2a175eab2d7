"""ilcourse.stats: the nested-bootstrap interval of BC's on-own / on-expert action-error ratio
(``ratio_bootstrap_ci``, kept for comparison with ``evaluation.ratio_ci``), and the units of the
energy distance D that ``distribution_distance`` returns (the square root of a length)."""

import numpy as np
import pytest

from ilcourse.stats import distribution_distance, ratio_bootstrap_ci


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
