"""ilcourse.utils: one exception type per kind of mistake, messages that name the argument, the
expected value and the given one, and the beta schedules shared by theory and algos."""

import math

import numpy as np
import pytest

from ilcourse import theory, utils
from ilcourse.algos import bc, dagger
from ilcourse.algos import hg_dagger as hg
from ilcourse.data import Transitions
from ilcourse.envs import dp
from ilcourse.envs.tabular import cliff_chain, gridworld, self_correcting_chain


@pytest.mark.parametrize("good, expected", [(3, 3), (np.int64(7), 7), (1, 1)])
def test_check_int_accepts_ints(good, expected):
    value = utils.check_int("n", good, low=1)
    assert value == expected and type(value) is int


@pytest.mark.parametrize("bad", [2.0, "3", True, np.bool_(True), None, [1]])
def test_check_int_wrong_type_is_a_type_error_naming_everything(bad):
    with pytest.raises(TypeError) as err:
        utils.check_int("n_rounds", bad, low=1)
    message = str(err.value)
    assert message.startswith("n_rounds must be an int >= 1, got ")
    assert type(bad).__name__ in message and repr(bad) in message


@pytest.mark.parametrize("bad, low, high, expected", [(0, 1, None, "an int >= 1"),
                                                      (11, 0, 10, "an int in [0, 10]"),
                                                      (5, None, 4, "an int <= 4")])
def test_check_int_wrong_value_is_a_value_error(bad, low, high, expected):
    with pytest.raises(ValueError) as err:
        utils.check_int("k", bad, low=low, high=high)
    assert str(err.value) == f"k must be {expected}, got {bad}"


def test_check_positive_int_and_horizon():
    assert utils.check_positive_int("n", 4) == 4
    with pytest.raises(ValueError, match="^n must be an int >= 1, got 0$"):
        utils.check_positive_int("n", 0)
    assert utils.check_horizon(None, default=7) == 7 and utils.check_horizon(3, default=7) == 3
    with pytest.raises(ValueError, match="^horizon must be an int >= 1, got 0$"):
        utils.check_horizon(0, default=7)
    with pytest.raises(TypeError, match=r"^horizon must be an int >= 1, got float \(2.5\)$"):
        utils.check_horizon(2.5)
    with pytest.raises(ValueError, match="horizon must be an int >= 1, got None"):
        utils.check_horizon(None)


@pytest.mark.parametrize("good", [0, 1, 0.25, np.float32(0.5), np.int64(1)])
def test_check_probability_accepts_numbers_in_the_unit_interval(good):
    value = utils.check_probability("p", good)
    assert value == float(good) and type(value) is float


@pytest.mark.parametrize("bad, error", [("half", TypeError), (True, TypeError), (None, TypeError),
                                        ([0.5], TypeError), (-0.1, ValueError), (1.5, ValueError),
                                        (math.nan, ValueError), (math.inf, ValueError)])
def test_check_probability_errors(bad, error):
    with pytest.raises(error) as err:
        utils.check_probability("beta", bad)
    message = str(err.value)
    assert message.startswith("beta must be a number in [0, 1], got ")
    assert repr(bad) in message


def test_half_as_a_probability_is_the_same_type_error_everywhere():
    """The motivating case: "half" raised TypeError in one module and ValueError in another."""
    calls = {
        "constant_beta": lambda: utils.constant_beta("half"),
        "exponential_beta": lambda: utils.exponential_beta("half"),
        "MixturePolicy": lambda: dagger.MixturePolicy(None, None, "half"),
        "self_correcting_chain": lambda: self_correcting_chain(p_return="half"),
        "gridworld slip": lambda: gridworld(slip="half"),
        "imitate_with_error": lambda: theory.imitate_with_error(
            cliff_chain(5), np.eye(2)[[0, 0]], "half", [0]),
        "tabular_dagger": lambda: theory.tabular_dagger(cliff_chain(5), np.eye(2)[[0, 0]], 0.1,
                                                        beta=lambda n: "half"),
        "val_fraction": lambda: bc.train(Transitions(np.zeros((4, 1)), np.zeros((4, 1))),
                                         val_fraction="half"),
    }
    for where, call in calls.items():
        with pytest.raises(TypeError, match=r"must be a number in \[0, 1\)?\]?, got str \('half'\)"):
            call()
        assert where  # (the loop names the failing call in pytest's traceback)


def test_check_number_and_positive():
    assert utils.check_number("x", 2, 0.0, 3.0) == 2.0
    with pytest.raises(ValueError, match="^x must be a finite number >= 0 and <= 3, got 4$"):
        utils.check_number("x", 4, 0.0, 3.0)
    with pytest.raises(ValueError, match="^lr must be a finite number > 0, got 0$"):
        utils.check_positive("lr", 0)
    with pytest.raises(TypeError, match=r"^lr must be a finite number > 0, got str \('fast'\)$"):
        utils.check_positive("lr", "fast")
    with pytest.raises(ValueError, match="^x must be a finite number, got nan$"):
        utils.check_number("x", float("nan"))


def test_check_choice():
    assert utils.check_choice("loss", "mse", ("mse", "ce")) == "mse"
    with pytest.raises(ValueError, match=r"^loss must be one of \('mse', 'ce'\), got 'l1'$"):
        utils.check_choice("loss", "l1", ("mse", "ce"))
    with pytest.raises(ValueError, match="loss must be one of"):
        utils.check_choice("loss", ["mse"], {"mse"})  # unhashable: a wrong value, not a crash


def test_check_finite_array():
    np.testing.assert_array_equal(utils.check_finite_array("x", [[1, 2]], (None, 2)), [[1.0, 2.0]])
    with pytest.raises(ValueError, match=r"^x must have shape \(N, 3\), got shape \(1, 2\)$"):
        utils.check_finite_array("x", [[1, 2]], (None, 3))
    with pytest.raises(ValueError, match=r"x must be finite \(no NaN or inf\), got \[ 1. nan\]"):
        utils.check_finite_array("x", [1, np.nan])
    with pytest.raises(TypeError, match="x must be a numeric array, got str"):
        utils.check_finite_array("x", "abc")


def test_beta_schedules_and_their_names():
    assert [utils.linear_beta(4)(n) for n in range(1, 7)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    assert [utils.exponential_beta(0.5)(n) for n in range(1, 5)] == [1.0, 0.5, 0.25, 0.125]
    assert [utils.pure_beta()(n) for n in range(1, 4)] == [1.0, 0.0, 0.0]
    by_name = {name: [utils.beta_schedule(name, 5)(n) for n in range(1, 6)]
               for name in utils.BETA_SCHEDULES}
    assert by_name == {"pure": [1.0, 0.0, 0.0, 0.0, 0.0],
                       "linear": [1.0, 0.75, 0.5, 0.25, 0.0],
                       "exponential": [1.0, 0.5, 0.25, 0.125, 0.0625],
                       "constant": [0.5] * 5}
    assert utils.beta_schedule(0.3, 5)(4) == 0.3
    custom = lambda n: 1 / n  # noqa: E731
    assert utils.beta_schedule(custom, 5) is custom
    with pytest.raises(ValueError, match=r"beta must be one of \('pure', 'linear', 'exponential', "
                                         r"'constant'\), got 'cosine'"):
        utils.beta_schedule("cosine", 5)
    with pytest.raises(ValueError, match=r"^beta_3 must be a number in \[0, 1\], got 3.0$"):
        utils.beta_at(lambda n: float(n), 3)
    # the exact and the sampled DAgger read a name the same way: both go through beta_schedule
    mdp = cliff_chain(20, recoverable=True, depth=3)
    expert = dp.optimal_expert(mdp)
    for name in ("pure", "linear", "exponential"):  # ("constant" has beta_1 = 0.5: no learner yet)
        _, h = theory.tabular_dagger(mdp, expert, 0.01, n_rounds=5, beta=name)
        assert h["beta"] == by_name[name]


def test_simulated_human_validators():
    with pytest.raises(TypeError, match=r"delay must be an int >= 0, got float \(1.5\)"):
        hg.SimulatedHuman(None, delay=1.5)
    with pytest.raises(TypeError, match=r"threshold must be a finite number > 0, got str"):
        hg.SimulatedHuman(None, threshold="high")


def test_beta_schedules_give_documented_values():
    assert [utils.constant_beta(0.3)(n) for n in (1, 5)] == [0.3, 0.3]
    assert [utils.linear_beta(4)(n) for n in range(1, 7)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
    assert [utils.exponential_beta(0.5)(n) for n in range(1, 5)] == [1.0, 0.5, 0.25, 0.125]
    assert [utils.pure_beta()(n) for n in range(1, 4)] == [1.0, 0.0, 0.0]
