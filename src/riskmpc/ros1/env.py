"""Which interpreter runs the bridge: Debian's rospy is built for the system Python 3.

`riskmpc ros1-bridge` started from an interpreter that cannot import rospy (e.g. the project's
main venv) re-executes itself under the ROS environment's interpreter: `$RISKMPC_ROS_PYTHON` if
set, else `.venv-ros/bin/python` in the source tree (`make ros1` builds it).
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from typing import NoReturn

__all__ = [
    "PYTHON_ENV",
    "REEXEC_ENV",
    "RosEnvironmentError",
    "default_ros_venv",
    "exec_under_ros_python",
    "find_ros_python",
    "rospy_importable",
    "setup_hint",
]

PYTHON_ENV = "RISKMPC_ROS_PYTHON"
REEXEC_ENV = "RISKMPC_ROS1_REEXEC"  # set in the re-executed process: never re-execute twice
_DEBS = "ros-core python3-rospy python3-rosmaster python3-std-msgs python3-geometry-msgs"
_DEBS += " python3-nav-msgs"


class RosEnvironmentError(RuntimeError):
    """No interpreter that imports rospy could be found."""


def rospy_importable() -> bool:
    """Whether this interpreter can import rospy and the message packages the bridge uses."""
    return all(importlib.util.find_spec(m) is not None for m in ("rospy", "nav_msgs", "std_msgs"))


def default_ros_venv() -> Path:
    """`.venv-ros` at the root of the source tree this package is installed from (editable)."""
    return Path(__file__).resolve().parents[3] / ".venv-ros"


def setup_hint() -> str:
    """How to make an environment that imports rospy."""
    return (
        "run `make ros1` as root (installs Debian's ROS 1 and builds .venv-ros), or by hand: "
        f"apt-get install --no-install-recommends {_DEBS}; "
        "/usr/bin/python3 -m venv --system-site-packages .venv-ros; "
        ".venv-ros/bin/pip install -e '.[runtime]'; or set $RISKMPC_ROS_PYTHON to an "
        "interpreter that imports both rospy and riskmpc"
    )


def find_ros_python() -> Path:
    """The interpreter to re-execute the bridge under.

    Raises:
        RosEnvironmentError: `$RISKMPC_ROS_PYTHON` names no file, or there is no .venv-ros.
    """
    named = os.environ.get(PYTHON_ENV)
    candidate = Path(named) if named else default_ros_venv() / "bin" / "python"
    if not (candidate.is_file() and os.access(candidate, os.X_OK)):
        where = f"${PYTHON_ENV}={named}" if named else str(candidate)
        raise RosEnvironmentError(
            f"rospy cannot be imported here and there is no ROS 1 interpreter at {where}: "
            + setup_hint()
        )
    return candidate


def exec_under_ros_python(cli_args: list[str]) -> NoReturn:
    """Replace this process by `python -m riskmpc.cli CLI_ARGS` under the ROS interpreter.

    Raises:
        RosEnvironmentError: There is none, or this process already is the re-executed one
            (its interpreter still cannot import rospy).
    """
    if os.environ.get(REEXEC_ENV):
        raise RosEnvironmentError(f"{sys.executable} cannot import rospy: {setup_hint()}")
    python = str(find_ros_python())
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(python, [python, "-m", "riskmpc.cli", *cli_args], {**os.environ, REEXEC_ENV: "1"})
