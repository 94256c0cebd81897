"""Video of a run: replay its recorded states in the MuJoCo scene and write an animated GIF.

Any run directory works, from either plant: the states come from steps.parquet (one frame per
control period), the plans from the audit record, and the scene is the physics plant's MJCF
(floor and hexacopters). Each robot's shape (the box the others avoid) is drawn translucent, at
most `_SHAPE_HEIGHT_M` tall so the crossing's 100 m prisms do not hide the scene, and its plan
as a line. Rendering is offscreen through the OpenGL context MUJOCO_GL names (egl by default:
Debian's Mesa EGL; osmesa needs libosmesa6), created here rather than by `mujoco.Renderer`, which
fixes its choice when mujoco is first imported (glfw, needing a display, if MUJOCO_GL was unset).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.config import scenario_from_dict
from riskmpc.sim.hexacopter import FIREFLY_HEX
from riskmpc.sim.mujoco_model import scene_mjcf
from riskmpc.sim.mujoco_state import free_joint_state
from riskmpc.types import FloatArray

_FORMATS = {".gif", ".mp4"}

__all__ = ["render_run"]

_SHAPE_HEIGHT_M = 1.0
_SHAPE_RGBA = np.array([0.2, 0.5, 1.0, 0.15], dtype=np.float32)
_PLAN_RGBA = np.array([1.0, 0.3, 0.1, 1.0], dtype=np.float32)
_PLAN_WIDTH_M = 0.04


def _poses(steps: pd.DataFrame, agent: str) -> FloatArray:
    """Per recorded step, the free-joint qpos (7,) and the heading psi of one agent, (n, 8)."""
    rows = steps[steps["agent"] == agent].sort_values("step")
    states = np.zeros((len(rows), 12))
    states[:, :3] = rows[["px", "py", "pz"]].to_numpy(float)
    states[:, 8] = rows["yaw"].to_numpy(float)
    for column, index in (("phi", 6), ("theta", 7)):  # quadrotor runs record the attitude
        if column in rows:
            states[:, index] = rows[column].to_numpy(float)
    return np.array([[*free_joint_state(x)[0], x[8]] for x in states])


def _plans(run_dir: Path, agent: str) -> FloatArray | None:
    """The planned positions (n_steps, T+1, 3) from the audit record, if it is there."""
    path = run_dir / f"audit_{agent}.npz"
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as audit:
        return np.asarray(audit["planned_positions"], float)


def _add_geom(mujoco: Any, scene: Any, kind: Any, size, pos, mat, rgba) -> Any:
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        kind,
        np.asarray(size, float),
        np.asarray(pos, float),
        np.asarray(mat, float).reshape(-1),
        rgba,
    )
    scene.ngeom += 1
    return geom


def _decorate(mujoco: Any, scene: Any, frame: int, agents, poses, plans) -> None:
    for spec in agents:
        pos, yaw = poses[spec.id][frame, :3], poses[spec.id][frame, 7]
        c, s = np.cos(yaw), np.sin(yaw)  # the shape turns with the heading only, as in the metric
        mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        half = np.array(spec.shape_size, float) / 2
        half[2] = min(half[2], _SHAPE_HEIGHT_M / 2)
        _add_geom(mujoco, scene, mujoco.mjtGeom.mjGEOM_BOX, half, pos, mat, _SHAPE_RGBA)
        plan = plans.get(spec.id)
        if plan is None or frame >= len(plan):
            continue
        for a, b in zip(plan[frame][:-1], plan[frame][1:], strict=True):
            geom = _add_geom(
                mujoco,
                scene,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                np.zeros(3),
                np.zeros(3),
                np.eye(3),
                _PLAN_RGBA,
            )
            if geom is not None:
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, _PLAN_WIDTH_M, a, b)


def _gl_context(width: int, height: int) -> Any:
    """An offscreen OpenGL context of the MUJOCO_GL backend (default egl), made current."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower() or "egl"
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        context = GLContext(width, height)
        context.make_current()
    except Exception as exc:  # each backend fails its own way (ImportError, OSError, EGL errors)
        raise RuntimeError(
            f"no OpenGL context for MUJOCO_GL={backend} ({exc}); egl needs libegl1, "
            "libegl-mesa0 and libgl1-mesa-dri, osmesa needs libosmesa6"
        ) from exc
    return context


def render_run(
    run_dir: str | Path,
    out: str | Path | None = None,
    width: int = 640,
    height: int = 360,
) -> Path:
    """Write `out` (default RUN_DIR/run.gif): one frame per control period, in real time.

    The suffix picks the format: .gif (Pillow) or .mp4 (H.264 through imageio's ffmpeg).

    Raises:
        FileNotFoundError: the run directory lacks summary.json or steps.parquet.
        ImportError: mujoco is not installed.
        RuntimeError: no offscreen OpenGL context could be made.
    """
    from PIL import Image

    from riskmpc.sim.mujoco_plant import import_mujoco

    mujoco = import_mujoco()
    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "run.gif"
    if out.suffix.lower() not in _FORMATS:
        raise ValueError(f"out: {out.name} must end in one of {sorted(_FORMATS)}")
    for name in ("summary.json", "steps.parquet"):
        if not (run_dir / name).exists():
            raise FileNotFoundError(f"{run_dir}: no {name} (is it a run directory?)")
    scenario = scenario_from_dict(json.loads((run_dir / "summary.json").read_text())["scenario"])
    steps = pd.read_parquet(run_dir / "steps.parquet")
    model = mujoco.MjModel.from_xml_string(
        scene_mjcf(scenario.agents, FIREFLY_HEX, scenario.world, scenario.sim.plant_dt)
    )
    model.vis.global_.offwidth, model.vis.global_.offheight = max(width, 1280), max(height, 720)
    data = mujoco.MjData(model)
    poses = {a.id: _poses(steps, a.id) for a in scenario.agents}
    plans = {a.id: _plans(run_dir, a.id) for a in scenario.agents}
    qpos_adr = {
        a.id: int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, a.id)])
        for a in scenario.agents
    }
    ends = np.array([[*a.start] for a in scenario.agents] + [[*a.goal] for a in scenario.agents])
    camera = mujoco.MjvCamera()
    camera.lookat[:] = ends.mean(axis=0)
    # Far enough that the starts, the goals and the shapes around them stay in the frame.
    camera.distance = 1.2 * float(np.ptp(ends[:, :2], axis=0).max()) + 3.0
    camera.elevation, camera.azimuth = -35.0, 90.0
    frames = []
    n_frames = min(len(p) for p in poses.values())
    gl = _gl_context(width, height)
    try:
        scene = mujoco.MjvScene(model, maxgeom=10_000)
        option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
        context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
        viewport = mujoco.MjrRect(0, 0, width, height)
        pixels = np.empty((height, width, 3), dtype=np.uint8)
        for k in range(n_frames):
            for a, adr in qpos_adr.items():
                data.qpos[adr : adr + 7] = poses[a][k, :7]
            mujoco.mj_forward(model, data)
            mujoco.mjv_updateScene(
                model, data, option, perturb, camera, mujoco.mjtCatBit.mjCAT_ALL, scene
            )
            _decorate(mujoco, scene, k, scenario.agents, poses, plans)
            mujoco.mjr_render(viewport, scene, context)
            mujoco.mjr_readPixels(pixels, None, viewport, context)
            frames.append(Image.fromarray(np.flipud(pixels).copy()))  # OpenGL rows run upwards
        context.free()
    finally:
        gl.free()
    if out.suffix.lower() == ".mp4":
        import imageio.v2 as imageio

        fps = 1.0 / scenario.mpc.dt
        # H.264 wants even sizes: macro_block_size=2 pads an odd frame by one pixel at most.
        imageio.mimwrite(out, [np.asarray(f) for f in frames], fps=fps, macro_block_size=2)
    else:
        period_ms = round(1000 * scenario.mpc.dt)
        frames[0].save(out, save_all=True, append_images=frames[1:], duration=period_ms, loop=0)
    return out
