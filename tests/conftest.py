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
import subprocess
import time
from pathlib import Path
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


CROSSING = Path(__file__).resolve().parents[1] / "scenarios" / "crossing.yaml"
# The crossing made quick for runs compared across runtimes: noise on perception and prediction,
# so that a run in processes must draw the lockstep loop's streams, and no wall-clock cut of the
# planning, so that the runs do not depend on the load.
COMPARABLE_CROSSING = {
    "model.kind": "double_integrator",
    "mpc.horizon": 10,
    "risk.n_samples": 5,
    "noise.observation_std": 0.02,
    "noise.prediction_std": 0.02,
    "mpc.time_budget_s": 10.0,
}


def far_crossing(folder: Path, half_m: float) -> Path:
    """The crossing with goals `2 half_m` apart, written into `folder`: a run that lasts until
    its time limit (or long), to be stopped or killed mid-run."""
    import yaml

    far = yaml.safe_load(CROSSING.read_text())
    for agent in far["agents"]:
        agent["goal"] = [half_m if agent["goal"][0] > 0 else -half_m, *agent["goal"][1:]]
    path = folder / "far.yaml"
    path.write_text(yaml.safe_dump(far))
    return path


def count_daqp_solves(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """DAQP's iterations of every call from now on, one entry per call (what `qps` counts)."""
    from riskmpc.solvers import qp

    solve, iterations = qp.daqp.solve, []

    def counting(*args, **kwargs):
        out = solve(*args, **kwargs)
        iterations.append(out[3]["iterations"])
        return out

    monkeypatch.setattr(qp.daqp, "solve", counting)
    return iterations


class StillClock:
    """`time.perf_counter` on a machine where time passes only when a test says so (`sleep`),
    and a microsecond at every reading (so that no two tie): what the controller's budget
    checks see does not depend on the machine's load. Installed by the `clock` fixture."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1e-6
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> StillClock:
    """A `StillClock` in place of `time.perf_counter` for the duration of a test."""
    still = StillClock()
    monkeypatch.setattr(time, "perf_counter", still)
    return still


@pytest.fixture
def bus(monkeypatch: pytest.MonkeyPatch):
    """The stand-in Zenoh session (tests/stand_in_bus.py) that every process of the test opens."""
    require("msgspec")
    from stand_in_bus import patch_sessions

    return patch_sessions(monkeypatch)


def wait_for_journal_segments(folder: Path, count: int, proc: subprocess.Popen) -> None:
    """Wait (up to 90 s) until the run `proc` has written `count` journal segments into
    `folder`: past its imports and its first periods, however loaded the machine is."""
    deadline = time.monotonic() + 90
    while len(list(folder.glob("steps-*.parquet"))) < count:
        assert proc.poll() is None, "the run ended before it could be stopped"
        assert time.monotonic() < deadline, f"no {count} journal segments within 90 s"
        time.sleep(0.1)


def orphans_after_killing(launcher: subprocess.Popen, children: int, cpu_s: float) -> list:
    """Wait (up to 60 s) until `launcher` has `children` spawned children that are past their
    imports (`cpu_s` of user CPU each), SIGKILL the launcher alone, and return those children
    still alive 10 s later."""
    import signal
    import time

    psutil = require("psutil")
    parent = psutil.Process(launcher.pid)
    deadline = time.monotonic() + 60
    busy: list = []
    while len(busy) < children:
        assert time.monotonic() < deadline, f"{children} children did not start within 60 s"
        busy = [
            c
            for c in parent.children()
            if "spawn_main" in " ".join(c.cmdline()) and c.cpu_times().user > cpu_s
        ]
        time.sleep(0.2)
    launcher.send_signal(signal.SIGKILL)
    launcher.wait()
    _, alive = psutil.wait_procs(busy, timeout=10)
    return alive
