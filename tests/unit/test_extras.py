"""`require`: a missing optional extra skips the test locally and fails it under CI."""

from __future__ import annotations

import sys

import pytest

from conftest import require


def test_a_present_module_is_returned(monkeypatch):
    monkeypatch.setenv("CI", "true")
    assert require("json") is sys.modules["json"]


def test_a_missing_extra_skips_with_the_install_hint_outside_ci(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    with pytest.raises(pytest.skip.Exception, match=r"pip install -e '\.\[ray\]'"):
        require("ray")


@pytest.mark.parametrize("value", ["", "0", "false"])
def test_ci_switched_off_still_skips(monkeypatch, value):
    monkeypatch.setenv("CI", value)
    monkeypatch.setitem(sys.modules, "do_mpc", None)
    with pytest.raises(pytest.skip.Exception):
        require("do_mpc")


@pytest.mark.parametrize("value", ["true", "1", "yes"])
def test_a_missing_extra_fails_under_ci_naming_the_extra(monkeypatch, value):
    monkeypatch.setenv("CI", value)
    monkeypatch.setitem(sys.modules, "do_mpc", None)
    with pytest.raises(pytest.fail.Exception, match="CI is set but the 'paper-stack' extra"):
        require("do_mpc")
