"""Support for the notebooks' graded "Your turn" exercises.

An exercise asks for a piece of the lecture that the package also implements (the
Bradley-Terry loss is ``ilcourse.algos.rlhf.bradley_terry_loss``). Calling the package's
version is not an answer, so each exercise's first visible test runs the student's function
under :func:`forbid_package`, which replaces the package's functions by sentinels for the
duration of the ``with`` block::

    with forbid_package("ilcourse.algos.rlhf:bradley_terry_loss"):
        bt_loss(reward_a, reward_b, a_preferred)

A call is detected however it is made: through the module attribute, an alias imported
earlier (``from ilcourse.algos.rlhf import bradley_terry_loss as f``), ``getattr``,
``importlib`` or a default argument, because the sentinel replaces the function object's
code (``__code__``), which every one of those references shares. What it cannot prevent is
copying the package's source by hand: that is an honour-code matter (grading/README.md).

The exercises' tests compare what a student returns with :func:`as_float_array` and
:func:`close`, so that every correct answer passes: numpy or torch, float32 or float64, a
Python float or a 0-d tensor, with or without a graph attached::

    check = close(bt_loss(d), reference, rtol=1e-4, atol=1e-6)
    assert check, f"equal rewards mean P(a preferred) = 1/2, so the loss is log 2; {check}"
"""

from __future__ import annotations

import contextlib
import importlib
import types
from collections.abc import Iterator

import numpy as np

__all__ = ["Comparison", "PackageAnswerCalled", "as_float_array", "close", "forbid_package",
           "resolve"]


class PackageAnswerCalled(AssertionError):
    """Raised when an exercise's answer calls the package's own implementation.

    An AssertionError, so that a test cell reports it as a failed check with its message,
    not as a crash of the grader.
    """


def _lookup(target: str):
    """The object named by ``"package.module:qualname"``, and the module's name."""
    if not isinstance(target, str) or target.count(":") != 1:
        raise ValueError(f"target must be a string 'package.module:qualname', got {target!r}")
    module_name, qualname = target.split(":")
    try:
        obj = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"target {target!r}: cannot import module {module_name!r} ({err})") from None
    for part in qualname.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"target {target!r}: {module_name} has no attribute {qualname!r}") from None
    return obj


def resolve(target: str):
    """The function named by ``"package.module:qualname"`` (``qualname`` may be ``Class.method``).

    A class names its constructor: its own ``__init__`` (None when it inherits one, which
    :func:`forbid_package` then shadows on the class alone, never on the parent).
    """
    obj = _lookup(target)
    if isinstance(obj, type):
        return obj.__dict__.get("__init__")
    function = getattr(obj, "__func__", obj)  # a classmethod/staticmethod/bound method's function
    if not isinstance(function, types.FunctionType):
        raise ValueError(f"target {target!r} is a {type(function).__name__}, not a Python function")
    return function


def _message(target: str) -> str:
    short = target.replace(":", ".").removeprefix("ilcourse.").removeprefix("algos.")
    return f"write it yourself: this answer calls ilcourse's own {short}"


def _sentinel_code(target: str, n_free: int) -> types.CodeType:
    """A code object that raises PackageAnswerCalled, with ``n_free`` free variables.

    A function's ``__code__`` may only be replaced by code with as many free variables as the
    function has closure cells, so the sentinel is built to match.
    """
    names = [f"_free{i}" for i in range(n_free)]
    uses = "".join(f"    {name}\n" for name in names)  # reference each so it is a free variable
    source = ("def _outer():\n" + "".join(f"    {name} = None\n" for name in names)
              + "    def _sentinel(*args, **kwargs):\n"
              + "".join(f"    {line}\n" for line in uses.splitlines())
              # The sentinel runs with the package module's globals (only __code__ is swapped),
              # so it reaches this module's exception through __import__, a builtin.
              + "        raise __import__('ilcourse.exercises', fromlist=['_']).PackageAnswerCalled("
              + f"{_message(target)!r})\n"
              + "    return _sentinel\n")
    namespace: dict = {}
    exec(compile(source, "<forbid_package>", "exec"), namespace)  # noqa: S102 (fixed, local source)
    return namespace["_outer"]().__code__


def _patch(target: str) -> list:
    """Replace what ``target`` runs by a sentinel; return the undo steps, one per change."""
    undo = []
    function = resolve(target)
    if function is None:  # a class that inherits its constructor: shadow it on this class only
        cls = _lookup(target)

        def constructor(self, *args, **kwargs):
            raise PackageAnswerCalled(_message(target))

        cls.__init__ = constructor
        return [lambda: delattr(cls, "__init__")]
    seen = set()
    while isinstance(function, types.FunctionType) and id(function) not in seen:
        # a decorated function (functools.wraps) and the function it wraps: both, so that
        # calling ``__wrapped__`` directly is caught too
        seen.add(id(function))
        saved = function.__code__
        function.__code__ = _sentinel_code(target, len(saved.co_freevars))
        undo.append(lambda function=function, saved=saved: setattr(function, "__code__", saved))
        function = getattr(function, "__wrapped__", None)
    return undo


@contextlib.contextmanager
def forbid_package(*targets: str) -> Iterator[None]:
    """Within the block, calling any of ``targets`` raises :class:`PackageAnswerCalled`.

    ``targets`` are ``"package.module:qualname"`` strings (a class means its constructor). The
    original code is restored on exit, also when the block raises.
    """
    if not targets:
        raise ValueError("forbid_package needs at least one target 'package.module:qualname', got none")
    for target in targets:
        resolve(target)  # every target is checked before anything is changed
    undo = []
    try:
        for target in targets:
            undo += _patch(target)
        yield
    finally:
        for step in reversed(undo):  # nested guards of the same target unwind in order
            step()


# --- comparisons that every correct answer passes ------------------------------------------------


def as_float_array(x, name: str = "the answer") -> np.ndarray:
    """``x`` as a float64 numpy array: a numpy array or scalar, a torch tensor (any float dtype,
    on any device, with or without ``requires_grad``), a Python number or a nested list.

    Raises TypeError naming ``name`` when ``x`` is None (the function returned nothing) or is not
    numbers (a string, a dict, a complex value), so that a test reports what was given.
    """
    if x is None:
        raise TypeError(f"{name} is None: the function must return its value (is a `return` "
                        "missing?)")
    if hasattr(x, "detach") and hasattr(x, "cpu"):  # a torch tensor (torch is not imported here)
        x = x.detach().cpu()
        if x.is_complex():
            raise TypeError(f"{name} must be real numbers, got a complex tensor of dtype {x.dtype}")
        x = x.double().numpy()  # .double() also covers bfloat16 and integer tensors
    try:
        array = np.asarray(x)
    except Exception as err:  # ragged lists and other objects numpy cannot read
        raise TypeError(f"{name} must be numbers (a numpy array, a torch tensor or a float), "
                        f"got {type(x).__name__}: {err}") from None
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be real numbers (a numpy array, a torch tensor or a float), "
                        f"got {type(x).__name__} with dtype {array.dtype}")
    return array.astype(np.float64)


class Comparison:
    """The result of :func:`close`: true when the values agree; its text says how they differ."""

    def __init__(self, ok: bool, text: str):
        self.ok, self.text = bool(ok), text

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        return self.text

    __repr__ = __str__


def _show(array: np.ndarray) -> str:
    return np.array2string(array, precision=6, threshold=8, edgeitems=3, separator=", ")


def close(given, expected, *, rtol: float = 1e-4, atol: float = 1e-6) -> Comparison:
    """Whether ``given`` agrees with ``expected`` within ``|given - expected| <= atol + rtol *
    |expected|``, element by element, after :func:`as_float_array` on both.

    The default tolerances are met by a correct float32 answer. Shapes must agree exactly (no
    broadcasting: a (N, 1) answer to a (N,) question is a mistake), NaN never agrees, and an
    infinite value agrees only with the same infinity. Returns a :class:`Comparison`, true or
    false, whose text names the shapes or the worst element, e.g.::

        got 0.6931 where 1.3133 was expected (|difference| 0.6202 > tolerance 0.000132)
    """
    given = as_float_array(given, "the answer")
    expected = as_float_array(expected, "the expected value")
    if given.shape != expected.shape:
        return Comparison(False, f"got shape {given.shape} where shape {expected.shape} was "
                                 f"expected (values {_show(given)})")
    tolerance = atol + rtol * np.abs(expected)
    with np.errstate(invalid="ignore", over="ignore"):
        difference = np.abs(given - expected)
        same_infinity = np.isinf(given) & np.isinf(expected) & (given == expected)
        finite = np.isfinite(given) & np.isfinite(expected)
        bad = ~(same_infinity | (finite & (difference <= tolerance)))
    if not bad.any():
        return Comparison(True, f"got {_show(given)} as expected")
    if given.ndim == 0:
        where, g, e, d, t = "", given, expected, difference, tolerance
    else:
        scores = np.where(np.isnan(difference) | np.isinf(difference), np.inf,
                          difference - tolerance)
        index = np.unravel_index(int(np.argmax(np.where(bad, scores, -np.inf))), given.shape)
        where = f" at index {tuple(int(i) for i in index)} ({int(bad.sum())} of {bad.size} differ)"
        g, e, d, t = given[index], expected[index], difference[index], tolerance[index]
    return Comparison(False, f"got {float(g):.6g} where {float(e):.6g} was expected{where} "
                             f"(|difference| {float(d):.3g} > tolerance {float(t):.3g})")
