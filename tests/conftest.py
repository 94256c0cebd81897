"""Markers for tests that need an optional extra.

`@pytest.mark.mujoco` tests need the mujoco package (the riskmpc[mujoco] extra). Where it is
missing they are skipped with the reason, except under CI (the CI variable set), where `make test`
installs the extra, so a missing package is a broken install and the tests fail.
"""

from __future__ import annotations

import importlib.util
import os

import pytest


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("mujoco") is None or importlib.util.find_spec("mujoco"):
        return
    reason = "mujoco is not installed (pip install 'riskmpc[mujoco]')"
    if os.environ.get("CI"):
        pytest.fail(f"{reason}, but CI installs it with `make test`", pytrace=False)
    pytest.skip(reason)
