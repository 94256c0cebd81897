"""Shared test helpers: optional extras that skip locally but must be present under CI.

`require(module)` imports an extra's module inside a test; `@pytest.mark.mujoco` marks a test that
needs the mujoco package. Where an extra is missing such tests are skipped with the reason, except
under CI (the CI variable set to anything but "", "0" or "false"), where `make test` installs every
extra, so a missing package is a broken install and the tests fail.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from types import ModuleType

import pytest

# Import name -> the extra that installs it (pyproject.toml optional-dependencies).
EXTRAS = {
    "ray": "ray",
    "do_mpc": "paper-stack",
    "mujoco": "mujoco",
    "zenoh": "runtime",
    "msgspec": "runtime",
    "psutil": "runtime",
    "mcap": "runtime",
    "rosbags": "ros2",
    "xxhash": "ros2",
    "hypothesis": "test",
    "jsonschema": "test",
    "mkdocs": "docs",
    "mypy": "test",
}


def _under_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


def require(module: str) -> ModuleType:
    """Import an optional extra's module, or skip the test with the reason (fail under CI)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra = EXTRAS.get(module, module)
        reason = f"{module} is not installed (pip install -e '.[{extra}]'): {exc}"
        if _under_ci():
            pytest.fail(f"CI is set but the '{extra}' extra is missing: {reason}", pytrace=False)
        pytest.skip(reason, allow_module_level=True)


def pytest_runtest_setup(item: pytest.Item) -> None:
    if item.get_closest_marker("mujoco") is None or importlib.util.find_spec("mujoco"):
        return
    reason = "mujoco is not installed (pip install 'riskmpc[mujoco]')"
    if _under_ci():
        pytest.fail(f"{reason}, but CI installs it with `make test`", pytrace=False)
    pytest.skip(reason)
