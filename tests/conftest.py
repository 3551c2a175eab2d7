"""Shared test helpers and the suite's two speeds.

``skip_or_fail(reason)``: skip when a tool is missing, except in CI
(``ILCOURSE_CI=1``, set by ``.ci/run``), where a missing tool is a failure so that a check
cannot silently vanish.

Marker ``integration``: tests that start another program (JupyterLab through ``make lab``,
headless Chromium, a Sphinx build of the book, the otter grading pipeline, a meshcat server)
or run notebook cells (the exercise harness: each notebook's set-up cell in a fresh interpreter).
``make test`` runs them; ``make test-fast`` (``-m "not integration"``) leaves them out. Whole
files are listed in ``INTEGRATION`` below; single tests carry ``@pytest.mark.integration``.

After the run, the terminal summary adds each notebook's total time (nbval runs a notebook as
one test per cell, so ``--durations`` alone shows cells, not notebooks).
"""

import importlib.util
import os
from collections import defaultdict
from pathlib import Path

import pytest

# Hypothesis keeps its files under artifacts/ (git-ignored), not in the repository root. It reads
# this variable when it first needs its directory, which is after conftest is imported.
os.environ.setdefault(
    "HYPOTHESIS_STORAGE_DIRECTORY", str(Path(__file__).resolve().parents[1] / "artifacts" / "hypothesis")
)

IN_CI = os.environ.get("ILCOURSE_CI") == "1"

# At the session's end nothing a test started still runs, and nothing was written outside
# artifacts/ and temporary directories (tests/leftovers.py; ILCOURSE_LEFTOVERS=0 switches it off).
# The browser tests share one Playwright fixture, `offline_browser` (tests/browser.py).
pytest_plugins = ["leftovers", "browser"]

INTEGRATION = {"test_lab.py", "test_browser.py", "test_book.py", "test_grading.py", "test_exercises.py"}


def load_grading_module(name: str):
    """``grading/<name>.py`` as a module (the grading scripts are not a package)."""
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(f"grading_{name}", root / "grading" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def skip_or_fail(reason: str):
    if IN_CI:
        pytest.fail(f"{reason} (ILCOURSE_CI=1: a missing tool fails in CI)")
    pytest.skip(reason)


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "integration: starts another program (lab, browser, book, grader); not in test-fast"
    )


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in INTEGRATION:
            item.add_marker(pytest.mark.integration)


@pytest.hookimpl(trylast=True)  # after --durations' list
def pytest_terminal_summary(terminalreporter):
    """Each notebook's time (setup + cells + teardown), slowest first, when notebooks ran."""
    totals = defaultdict(float)
    for reports in terminalreporter.stats.values():
        for report in reports:
            path = getattr(report, "nodeid", "").split("::")[0]
            if path.endswith(".ipynb") and getattr(report, "when", None):
                totals[path] += report.duration
    if totals:
        terminalreporter.write_sep("=", f"slowest notebooks ({len(totals)} ran)")
        for path, seconds in sorted(totals.items(), key=lambda kv: -kv[1])[:15]:
            terminalreporter.write_line(f"{seconds:8.2f}s  {path}")
        # The course's total: what a student running every notebook once waits, summed (under
        # xdist the notebooks share the cores with each other and with the tests); test fixtures
        # are not lessons.
        course = {path: s for path, s in totals.items() if path.startswith("notebooks/")}
        if course:
            terminalreporter.write_line(f"{sum(course.values()):8.2f}s  the course: {len(course)} notebooks, "
                                        f"{sum(course.values()) / 60:.1f} minutes summed")


@pytest.fixture(scope="module")
def reacher_pair():
    """A short Reacher episode twice (test_replay, test_live): the expert holds still, the learner swings."""
    import numpy as np

    from ilcourse.data import Trajectory
    from ilcourse.envs.reacher import ReacherEnv

    env = ReacherEnv(horizon=20)
    obs0, _ = env.reset(seed=3)
    expert = Trajectory(np.repeat(obs0[None], 21, axis=0), np.zeros((20, 2)))
    learner_obs = [obs0]
    for _ in range(20):
        learner_obs.append(env.step(np.array([1.0, -0.5]))[0])
    return env, Trajectory(np.array(learner_obs), np.zeros((20, 2))), expert
