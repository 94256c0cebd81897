"""The package passes mypy (issue 18: types checked in CI).

`CHECKED`: the whole package, in mypy's default mode; `STRICT`: the controllers (every solver
path and its certificate), the geometry, the risk evaluators and the multi-process runtime, also
under `--strict`. A module on either list that stops type-checking fails the suite; `STRICT`
grows as more of the package is annotated strictly.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import require

ROOT = Path(__file__).resolve().parents[2]
CHECKED = ["src/riskmpc"]
STRICT = [
    "src/riskmpc/control",
    "src/riskmpc/geometry",
    "src/riskmpc/risk.py",
    "src/riskmpc/runtime",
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


def test_the_strictly_annotated_modules_pass_strict_mode():
    require("mypy")
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", *STRICT],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


# Every agent controller, where a `Controller` is wanted: mypy checks each against the protocol
# (members, and `step`'s signature), reading the controllers' modules without judging them.
_CONFORMANCE = """
from riskmpc.control import Controller, HalfspaceController, MPCController, PrunedController
from riskmpc.control.orca import OrcaController


def wants(controller: Controller) -> str:
    return controller.solver_path


def each(
    h: HalfspaceController, m: MPCController, p: PrunedController, o: OrcaController
) -> None:
    wants(h)
    wants(m)
    wants(p)
    wants(o)
"""


def test_every_solver_path_satisfies_the_controller_protocol(tmp_path):
    require("mypy")
    probe = tmp_path / "conformance.py"
    probe.write_text(_CONFORMANCE)
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--follow-imports=silent", str(probe)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    # And the check has teeth: an object without `step` is refused.
    probe.write_text(_CONFORMANCE + "\n\nclass Lame:\n    n_neighbours = None\n\n\nwants(Lame())\n")
    refused = subprocess.run(
        [sys.executable, "-m", "mypy", "--follow-imports=silent", str(probe)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert refused.returncode == 1 and "Controller" in refused.stdout
