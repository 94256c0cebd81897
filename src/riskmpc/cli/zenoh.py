"""The processes that join a Zenoh run from elsewhere (`agent`, `ros1-bridge`) and their
certificates (`certs`)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Annotated, Any

import typer

from riskmpc.cli.common import console, fail, parse_set
from riskmpc.cli.options import InsecureOption, SetOption, TlsDirOption
from riskmpc.cli.printers import print_counters
from riskmpc.config import ScenarioError, load_scenario


def runtime_extra() -> None:
    """Raise ImportError with the install hint when the `runtime` extra is missing."""
    try:
        import msgspec  # noqa: F401
        import zenoh  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            f"the zenoh runtime needs its extra: pip install 'riskmpc[runtime]' ({exc})"
        ) from None


def _security_settings(tls_dir: Path | None, insecure: bool) -> list[str]:
    """--tls-dir and --insecure as --set items."""
    items = [f"runtime.tls_dir={tls_dir.resolve()}"] if tls_dir is not None else []
    return items + (["runtime.insecure=true"] if insecure else [])


def _named_run(scenario: Path, run_name: str, set_: list[str]) -> Any:
    """The scenario of a zenoh run that other processes join by its name (`--run`)."""
    config = load_scenario(scenario, {**parse_set(set_), "runtime.run_name": run_name})
    if not config.runtime.run_name:
        raise ValueError("--run: the run's name must not be empty")
    return config


def agent(
    scenario: Annotated[Path, typer.Argument(help="The scenario the world runs (same --set).")],
    agent_id: Annotated[str, typer.Option("--id", help="Which agent of the scenario.")],
    connect: Annotated[str, typer.Option(help="The world's endpoint, e.g. tcp/10.0.0.1:7447.")],
    run_name: Annotated[str, typer.Option("--run", help="The run's runtime.run_name.")],
    listen: Annotated[
        str | None,
        typer.Option(
            help="Endpoint this agent listens on (peers connect to it); default "
            "tcp/127.0.0.1:0, tls/127.0.0.1:0 with --tls-dir."
        ),
    ] = None,
    ros2: Annotated[
        bool, typer.Option("--ros2", help="Also publish as ROS 2 topics (runtime.ros2).")
    ] = False,
    tls_dir: TlsDirOption = None,
    insecure: InsecureOption = False,
    odom_from_ros2: Annotated[
        bool,
        typer.Option(
            "--odom-from-ros2",
            help="Take this agent's odometry from the ROS 2 topic /riskmpc/<id>/odom_in "
            "(nav_msgs/msg/Odometry over rmw_zenoh); implies --ros2.",
        ),
    ] = False,
    set_: SetOption = None,
) -> None:
    """Run one agent of a zenoh run in this process, e.g. on another machine (see --remote)."""
    try:
        runtime_extra()
        from riskmpc.runtime.faults import Faults
        from riskmpc.runtime.node import NodeSpec, run_standalone

        extra = ["runtime.ros2=true"] if ros2 or odom_from_ros2 else []
        extra += _security_settings(tls_dir, insecure)
        config = _named_run(scenario, run_name, [*(set_ or []), *extra])
        scheme = "tls" if config.runtime.tls_dir else "tcp"
        ids = [a.id for a in config.agents]
        if agent_id not in ids:
            raise ValueError(f"--id: unknown agent '{agent_id}' (agents: {ids})")
        if config.runtime.ros2:
            from riskmpc.ros2.mirror import check_ros2

            check_ros2(config)
        spec = NodeSpec(
            config.model_dump(mode="json"),
            agent_id,
            config.runtime.run_name,
            listen or f"{scheme}/127.0.0.1:0",
            (connect,),
            Faults(),
            odom_from_ros2=odom_from_ros2,
        )
        report = dataclasses.asdict(run_standalone(spec))
    except (ValueError, ImportError, RuntimeError) as exc:
        raise fail(exc) from None
    print_counters(report, report["topics"])


def ros1_bridge(
    scenario: Annotated[Path, typer.Argument(help="The run's scenario (same --set values).")],
    run_name: Annotated[str, typer.Option("--run", help="The run's runtime.run_name.")],
    connect: Annotated[
        list[str] | None,
        typer.Option(help="Zenoh endpoint to connect to: the world's, or an agent's (repeatable)."),
    ] = None,
    listen: Annotated[
        str, typer.Option(help="Zenoh endpoint the bridge listens on (agents may connect to it).")
    ] = "tcp/127.0.0.1:0",
    odom_from_ros: Annotated[
        str,
        typer.Option(
            help="Comma-separated agents whose odometry comes from /riskmpc/<agent>/odom_in."
        ),
    ] = "",
    master_uri: Annotated[
        str | None,
        typer.Option(help="ROS master; default $ROS_MASTER_URI, else http://127.0.0.1:11311."),
    ] = None,
    set_: SetOption = None,
) -> None:
    """Mirror a zenoh run's odometry, plans and commands onto ROS 1 topics (and odometry back)."""
    try:
        runtime_extra()
        from riskmpc.ros1.env import exec_under_ros_python, rospy_importable

        config = _named_run(scenario, run_name, set_ or [])
        ids = [a.id for a in config.agents]
        from_ros = tuple(a.strip() for a in odom_from_ros.split(",") if a.strip())
        unknown = [a for a in from_ros if a not in ids]
        if unknown:
            raise ValueError(f"--odom-from-ros: unknown agents {unknown} (agents: {ids})")
        uri = master_uri or os.environ.get("ROS_MASTER_URI") or "http://127.0.0.1:11311"
        if not rospy_importable():
            args = [str(scenario), "--run", run_name, f"--listen={listen}"]
            args += [f"--connect={c}" for c in connect or []]
            args += [f"--odom-from-ros={odom_from_ros}", f"--master-uri={uri}"]
            exec_under_ros_python(["ros1-bridge", *args, *(f"--set={s}" for s in set_ or [])])
        from riskmpc.ros1.bridge import BridgeSpec, run_standalone

        spec = BridgeSpec(
            config.model_dump(mode="json"),
            config.runtime.run_name,
            listen,
            tuple(connect or ()),
            from_ros,
            uri,
        )
        report = dataclasses.asdict(run_standalone(spec))
    except (ValueError, ImportError, RuntimeError) as exc:  # no ROS environment, no master
        raise fail(exc) from None
    print_counters(report, report["zenoh"])


def certs(
    scenario: Annotated[Path, typer.Argument(help="The run's scenario: its agents get one each.")],
    out: Annotated[Path, typer.Option("--out", help="Folder to write (runtime.tls_dir).")],
    days: Annotated[int, typer.Option(help="Validity [days].", min=1, max=3650)] = 365,
    set_: SetOption = None,
) -> None:
    """Write a CA and a certificate and key for the world and every agent of a scenario, for
    mutually authenticated zenoh runs (--tls-dir); the CA's key is not kept."""
    try:
        from riskmpc.runtime.security import WORLD, make_certificates

        config = load_scenario(scenario, parse_set(set_ or []))
        names = [WORLD, *(a.id for a in config.agents)]
        written = make_certificates(out, names, days)
    except ScenarioError as exc:
        raise fail(exc) from None
    except (FileExistsError, ImportError) as exc:
        raise fail(exc) from None
    console.print(f"wrote {len(written)} files to {out}/: ca.pem and {len(names)} key pairs")
    console.print(f"use: riskmpc run {scenario} --runtime zenoh --tls-dir {out}")
