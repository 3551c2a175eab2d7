"""ilcourse.exercises: the package-call guard of the graded exercises, and the comparisons.

`forbid_package` must catch a call of an answer function by every route a student might take (a
name, an alias imported earlier, getattr, importlib, a default argument, a method, a class), and
give the code back afterwards, also when the block raises. `close` must accept every correct
form of an answer (numpy or torch, float32 or float64) and reject the others with a message.
"""

import importlib
import sys
import types

import numpy as np
import pytest
import torch

from ilcourse import theory
from ilcourse.exercises import (
    PackageAnswerCalled,
    as_float_array,
    close,
    forbid_package,
    resolve,
)
from ilcourse.policies import DeterministicPolicy, GaussianPolicy
from ilcourse.theory import total_variation as tv_alias  # imported before the guard

TV = "ilcourse.theory:total_variation"
P, Q = np.array([0.5, 0.5]), np.array([1.0, 0.0])


def _calls(function, *args, **kwargs) -> str:
    """The guard's message when ``function(*args)`` runs under the guard (fails if it does not)."""
    with pytest.raises(PackageAnswerCalled) as caught:
        function(*args, **kwargs)
    return str(caught.value)


@pytest.mark.parametrize("route", ["name", "alias", "getattr", "importlib", "default argument"])
def test_every_route_to_a_function_is_caught(route):
    def by_default(p, q, distance=theory.total_variation):
        return distance(p, q)

    calls = {
        "name": lambda: theory.total_variation(P, Q),
        "alias": lambda: tv_alias(P, Q),
        "getattr": lambda: getattr(theory, "total_variation")(P, Q),  # noqa: B009
        "importlib": lambda: importlib.import_module("ilcourse.theory").total_variation(P, Q),
        "default argument": lambda: by_default(P, Q),
    }
    with forbid_package(TV):
        message = _calls(calls[route])
    assert message == "write it yourself: this answer calls ilcourse's own theory.total_variation"
    assert isinstance(PackageAnswerCalled(message), AssertionError)  # a failed check, not a crash
    assert np.isclose(calls[route](), 0.5)  # restored


def test_code_is_restored_after_an_exception_and_after_nesting():
    original = theory.total_variation.__code__
    with pytest.raises(ZeroDivisionError):
        with forbid_package(TV):
            1 / 0  # noqa: B018
    assert theory.total_variation.__code__ is original
    with forbid_package(TV):
        with forbid_package(TV, "ilcourse.theory:bc_bound"):
            _calls(theory.bc_bound, 10, 0.1)
        _calls(theory.total_variation, P, Q)
        assert theory.bc_bound(10, 0.1) > 0  # the inner guard's other target is back
    assert theory.total_variation.__code__ is original


def test_a_method_is_caught_and_other_methods_work():
    policy = DeterministicPolicy(obs_dim=2, act_dim=1, hidden=(4,))
    obs, acts = torch.zeros(3, 2), torch.zeros(3, 1)
    with forbid_package("ilcourse.policies:DeterministicPolicy.loss"):
        message = _calls(policy.loss, obs, acts)
        assert policy(obs).shape == (3, 1)  # forward is not forbidden
    assert "policies.DeterministicPolicy.loss" in message
    assert torch.isfinite(policy.loss(obs, acts))


def test_a_class_is_its_constructor_and_its_siblings_are_untouched():
    with forbid_package("ilcourse.policies:DeterministicPolicy"):
        _calls(DeterministicPolicy, obs_dim=2, act_dim=1)
        assert GaussianPolicy(obs_dim=2, act_dim=1, hidden=(4,)) is not None
    assert DeterministicPolicy(obs_dim=2, act_dim=1, hidden=(4,)) is not None


def test_a_class_that_inherits_its_constructor_is_caught_without_touching_the_parent():
    module = types.ModuleType("guard_example")

    class Parent:
        def __init__(self, x):
            self.x = x

    class Child(Parent):
        pass

    module.Parent, module.Child = Parent, Child
    sys.modules["guard_example"] = module
    try:
        assert resolve("guard_example:Child") is None  # no constructor of its own
        with forbid_package("guard_example:Child"):
            _calls(Child, 1)
            assert Parent(2).x == 2
        assert Child(3).x == 3 and "__init__" not in Child.__dict__
    finally:
        del sys.modules["guard_example"]


def test_a_decorated_function_and_what_it_wraps_are_both_caught():
    import functools

    module = types.ModuleType("guard_decorated")

    def inner(x):
        return x + 1

    @functools.wraps(inner)
    def outer(x):
        return inner(x)

    module.f = outer
    sys.modules["guard_decorated"] = module
    try:
        with forbid_package("guard_decorated:f"):
            _calls(module.f, 1)
            _calls(module.f.__wrapped__, 1)
        assert module.f(1) == 2 and module.f.__wrapped__(1) == 2
    finally:
        del sys.modules["guard_decorated"]


@pytest.mark.parametrize("targets, match", [
    ((), "at least one target"),
    (("ilcourse.theory.total_variation",), "'package.module:qualname'"),
    (("ilcourse.no_such_module:f",), "cannot import module"),
    (("ilcourse.theory:no_such_function",), "has no attribute"),
    (("ilcourse.theory:np",), "not a Python function"),
])
def test_bad_targets_are_refused_before_anything_changes(targets, match):
    original = theory.total_variation.__code__
    with pytest.raises(ValueError, match=match):
        with forbid_package(TV, *targets) if targets else forbid_package():
            pass
    assert theory.total_variation.__code__ is original


# --- as_float_array and close -------------------------------------------------------------------


@pytest.mark.parametrize("given", [
    0.6931471805599453,
    np.float32(0.6931472),
    np.array(0.6931471805599453),
    torch.tensor(0.6931472, dtype=torch.float32),
    torch.tensor(0.6931471805599453, dtype=torch.float64, requires_grad=True) * 1.0,
    torch.tensor(0.6931, dtype=torch.bfloat16),
])
def test_close_accepts_every_correct_form(given):
    rtol = 1e-2 if getattr(given, "dtype", None) == torch.bfloat16 else 1e-4
    check = close(given, np.log(2), rtol=rtol)
    assert check, str(check)
    assert as_float_array(given).dtype == np.float64


def test_close_rejects_with_a_message_that_says_expected_and_given():
    check = close(np.array([1.0, 2.0, 3.5]), np.array([1.0, 2.0, 3.0]))
    assert not check
    assert "got 3.5 where 3 was expected at index (2,)" in str(check)
    assert not close(np.zeros(3), np.zeros((3, 1))) and "shape (3,)" in str(
        close(np.zeros(3), np.zeros((3, 1))))
    assert not close(np.nan, 1.0)
    assert close(np.array([np.inf, 1.0]), np.array([np.inf, 1.0]))
    assert not close(np.inf, -np.inf)
    assert not close(np.float32(1.001), 1.0)  # 1e-3 off is beyond a float32 answer's error


@pytest.mark.parametrize("given, match", [
    (None, "is None"),
    ("0.5", "real numbers"),
    ({"a": 1}, "real numbers"),
    (torch.tensor([1 + 1j]), "complex"),
])
def test_as_float_array_names_what_was_given(given, match):
    with pytest.raises(TypeError, match=match):
        as_float_array(given)
