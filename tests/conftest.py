"""Shared test helpers: optional extras that skip locally but must be present under CI."""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest

# Import name -> the extra that installs it (pyproject.toml optional-dependencies).
EXTRAS = {"ray": "ray", "do_mpc": "paper-stack", "mujoco": "mujoco", "zenoh": "zenoh"}


def require(module: str) -> ModuleType:
    """Import an optional extra's module, or skip the test with the reason.

    Under CI (the environment variable CI set to anything but "" or "0"/"false") a missing
    extra fails the test instead: CI installs every extra, so a skip there would hide tests
    that never ran.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra = EXTRAS.get(module, module)
        reason = f"{module} is not installed (pip install -e '.[{extra}]'): {exc}"
        if os.environ.get("CI", "").strip().lower() not in ("", "0", "false"):
            pytest.fail(f"CI is set but the '{extra}' extra is missing: {reason}", pytrace=False)
        pytest.skip(reason, allow_module_level=True)
