"""The modules whose annotations are complete pass mypy (issue 18: types checked in CI).

The list grows as more of the package is annotated throughout; a module on it that stops
type-checking fails the suite.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import require

ROOT = Path(__file__).resolve().parents[2]
CHECKED = [
    "src/riskmpc/atomic.py",
    "src/riskmpc/types.py",
    "src/riskmpc/risk.py",
    "src/riskmpc/calibrated.py",
    "src/riskmpc/memory.py",
    "src/riskmpc/geometry",
    "src/riskmpc/control/reciprocal.py",
    "src/riskmpc/control/problem.py",
    "src/riskmpc/control/qp.py",
    "src/riskmpc/ros2",
]


def test_the_annotated_modules_type_check():
    require("mypy")
    done = subprocess.run(
        [sys.executable, "-m", "mypy", *CHECKED],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
