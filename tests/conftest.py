"""Shared test helpers.

``needs(tool_available, reason)``: skip when a tool is missing, except in CI
(``ILCOURSE_CI=1``, set by ``.ci/run``), where a missing tool is a failure so that a check
cannot silently vanish.
"""

import os

import pytest

IN_CI = os.environ.get("ILCOURSE_CI") == "1"


def skip_or_fail(reason: str):
    if IN_CI:
        pytest.fail(f"{reason} (ILCOURSE_CI=1: a missing tool fails in CI)")
    pytest.skip(reason)
