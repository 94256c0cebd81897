"""The MJCF scene of the physics plant: a floor and one Firefly-like hexacopter per agent.

Built as a string by our code (no files to ship) from `HexacopterParams`; MuJoCo compiles it in
`riskmpc.sim.mujoco_plant`. Each rotor is a site-based `<motor>`: its control is the rotor's
thrust [N], and the gear (0, 0, 1, 0, 0, -spin c) applies it along the rotor axis together with
the reaction yaw moment, after mujoco_menagerie's skydio_x2.
"""

from __future__ import annotations

from collections.abc import Sequence

from scipy.spatial.transform import Rotation

from riskmpc.config import AgentConfig, ObstacleConfig, WorldConfig
from riskmpc.sim.hexacopter import HexacopterParams
from riskmpc.sim.mujoco_state import free_joint_state
from riskmpc.types import FloatArray

__all__ = ["FLOOR_GEOM", "HUB_HALF_SIZE_M", "robot_mjcf", "scene_mjcf"]

FLOOR_GEOM = "floor"
HUB_HALF_SIZE_M = (0.08, 0.08, 0.03)  # collision box of the central body [m]
_ROTOR_HALF_THICKNESS_M = 0.005
_ARM_RADIUS_M = 0.01


def _num(values: Sequence[float] | FloatArray) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def robot_mjcf(agent: AgentConfig, params: HexacopterParams) -> str:
    """One hexacopter body at the agent's start, level, heading start_yaw."""
    qpos, _ = free_joint_state([*agent.start, 0, 0, 0, 0, 0, agent.start_yaw, 0, 0, 0])
    name = agent.id
    radius = params.rotor_radius_m
    # Thin-disc inertia of each rotor about its own centre.
    disc = (radius**2 / 4 * params.rotor_mass_kg,) * 2 + (radius**2 / 2 * params.rotor_mass_kg,)
    rotors = []
    for k, (pos, spin) in enumerate(zip(params.rotor_positions(), params.spin, strict=True)):
        rgba = "0.2 0.6 1 0.6" if spin > 0 else "1 0.5 0.2 0.6"
        rotors.append(
            f"""      <geom type="capsule" fromto="0 0 0 {_num(pos)}" size="{_ARM_RADIUS_M}"
            contype="0" conaffinity="0" group="1" rgba="0.3 0.3 0.3 1"/>
      <body name="{name}_rotor{k}" pos="{_num(pos)}">
        <inertial pos="0 0 0" mass="{params.rotor_mass_kg:.9g}" diaginertia="{_num(disc)}"/>
        <geom name="{name}_rotor{k}" type="cylinder" size="{radius} {_ROTOR_HALF_THICKNESS_M}"
              rgba="{rgba}"/>
        <site name="{name}_rotor{k}" size="0.01"/>
      </body>"""
        )
    rotor_xml = "\n".join(rotors)
    return f"""    <body name="{name}" pos="{_num(qpos[:3])}" quat="{_num(qpos[3:])}">
      <freejoint name="{name}"/>
      <inertial pos="0 0 0" mass="{params.body_mass_kg:.9g}"
                diaginertia="{_num(params.body_inertia_kgm2)}"/>
      <geom name="{name}_hub" type="box" size="{_num(HUB_HALF_SIZE_M)}" rgba="0.2 0.2 0.2 1"/>
{rotor_xml}
    </body>"""


def _motors(agent: AgentConfig, params: HexacopterParams) -> str:
    top = params.max_rotor_thrust_n
    return "\n".join(
        f'    <motor name="{agent.id}_rotor{k}" site="{agent.id}_rotor{k}" '
        f'gear="0 0 1 0 0 {c:.9g}" ctrllimited="true" ctrlrange="0 {top:.9g}"/>'
        for k, c in enumerate(params.yaw_coefficients())
    )


def _obstacle(k: int, obstacle: ObstacleConfig) -> str:
    quat = Rotation.from_euler("z", obstacle.yaw).as_quat()[[3, 0, 1, 2]]
    half = [v / 2 for v in obstacle.size]
    return (
        f'    <geom name="obstacle{k}" type="box" pos="{_num(obstacle.center)}" '
        f'quat="{_num(quat)}" size="{_num(half)}" rgba="0.55 0.4 0.3 1"/>'
    )


def scene_mjcf(
    agents: Sequence[AgentConfig], params: HexacopterParams, world: WorldConfig, timestep: float
) -> str:
    """The whole scene: options (timestep, gravity, RK4), floor, obstacles, every robot, motors."""
    bodies = "\n".join(
        [_obstacle(k, o) for k, o in enumerate(world.obstacles)]
        + [robot_mjcf(a, params) for a in agents]
    )
    motors = "\n".join(_motors(a, params) for a in agents)
    return f"""<mujoco model="riskmpc">
  <option timestep="{timestep:.9g}" gravity="0 0 {-params.gravity:.9g}" integrator="RK4"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.35 0.4 0.45" rgb2="0.3 0.34 0.38"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="40 40"/>
  </asset>
  <worldbody>
    <light pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="{FLOOR_GEOM}" type="plane" pos="0 0 {world.floor_z:.9g}" size="0 0 1"
          material="grid"/>
{bodies}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""
