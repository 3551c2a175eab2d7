"""Shared test helpers.

``skip_or_fail(reason)``: skip when a tool is missing, except in CI
(``ILCOURSE_CI=1``, set by ``.ci/run``), where a missing tool is a failure so that a check
cannot silently vanish.
"""

import os
from pathlib import Path

import pytest

# Hypothesis keeps its files under artifacts/ (git-ignored), not in the repository root. It reads
# this variable when it first needs its directory, which is after conftest is imported.
os.environ.setdefault(
    "HYPOTHESIS_STORAGE_DIRECTORY", str(Path(__file__).resolve().parents[1] / "artifacts" / "hypothesis")
)

IN_CI = os.environ.get("ILCOURSE_CI") == "1"


def skip_or_fail(reason: str):
    if IN_CI:
        pytest.fail(f"{reason} (ILCOURSE_CI=1: a missing tool fails in CI)")
    pytest.skip(reason)
