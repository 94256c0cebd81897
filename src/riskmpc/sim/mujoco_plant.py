"""The physics plant: Firefly-like hexacopters in MuJoCo behind the `Plant` seam.

Each control period the MPC's command (thrust u1 [N], body moments u2..u4 [N m]) of every
agent goes through the low-level controller at every plant step (sim.low_level "rate": a body-rate
loop following the MPC model's response to the held moments, then the allocation to rotor speeds
within the rotor limits; "direct": the allocation alone) and the motor lag, then MuJoCo steps the
scene at plant_dt (1 ms). The states handed
back use the Quadrotor model's 12-state layout; the MPC's model (mass, inertia, no rotors)
differs from this plant on purpose (model mismatch, as in the paper's Gazebo runs).

MuJoCo resets a state it finds bad (NaN, huge accelerations) by itself and only counts a
warning; every step checks those counts and ends the run with `ExitStatus.UNSTABLE` instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskmpc.config import AgentConfig, SimConfig, WorldConfig
from riskmpc.dynamics import Dynamics, Quadrotor
from riskmpc.sim.hexacopter import (
    FIREFLY_HEX,
    HexacopterParams,
    LowLevelController,
    MotorLag,
    RateLoop,
)
from riskmpc.sim.monitor import (
    ContactMetrics,
    MonitoredPlant,
    RunMonitor,
    StepInfo,
    checked_commands,
)
from riskmpc.sim.mujoco_model import FLOOR_GEOM, scene_mjcf
from riskmpc.sim.mujoco_state import quadrotor_state
from riskmpc.types import ExitStatus, FloatArray

__all__ = ["MujocoPlant", "import_mujoco"]

# Body-rate loop gain K [1/s] (sim.low_level "rate"). On the crossing (T = 8, N_s = 5) the lowest
# altitude over 3 s was 0.78 m at K = 20, 0.85 m at 50, 0.95 m at 100 and 0.96 m at 200
# (docs/physics.md); 100 keeps the loop's crossover within a few times 1 / tau_down of the motors.
_RATE_GAIN = 100.0


def import_mujoco() -> Any:
    """The mujoco module, or an ImportError that says how to install it."""
    try:
        import mujoco
    except ImportError as exc:
        raise ImportError(
            "sim.plant 'mujoco' needs the mujoco package: pip install 'riskmpc[mujoco]'"
        ) from exc
    return mujoco


class MujocoPlant(MonitoredPlant):
    """Multi-robot MuJoCo plant stepped at the control period under zero-order-hold commands.

    Args:
        dynamics: The MPC's model; must be a `Quadrotor` (its input is thrust and moments).
        agents: The robots; each becomes a hexacopter body named by its id.
        sim: Plant settings (plant_dt is MuJoCo's timestep; t_final, goal tolerance, collision).
        control_dt: Control period [s], a whole number of plant steps.
        world: The floor and the static obstacles.
        params: The hexacopter.

    Attributes:
        model, data: MuJoCo's MjModel and MjData of the scene.
        contacts: Robot-robot, robot-floor and robot-obstacle contacts since the reset.
        instability: MuJoCo's warning that ended the run ("mjWARN_BADQACC at t = ... s"), or None.
    """

    def __init__(
        self,
        dynamics: Dynamics,
        agents: list[AgentConfig],
        sim: SimConfig,
        control_dt: float,
        world: WorldConfig | None = None,
        params: HexacopterParams = FIREFLY_HEX,
    ) -> None:
        if not isinstance(dynamics, Quadrotor):
            raise ValueError(
                f"the mujoco plant needs a Quadrotor model, got {type(dynamics).__name__}"
            )
        ratio = control_dt / sim.plant_dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"control_dt {control_dt} must be a multiple of plant_dt")
        self._mj = import_mujoco()
        self.dynamics: Dynamics = dynamics  # the contract's type (a Quadrotor, checked above)
        self.agents = list(agents)
        self.config = sim
        self.world = world or WorldConfig()
        self.control_dt = control_dt
        self.params = params
        self.ids = [a.id for a in agents]
        self.time = 0.0
        self._n_sub = round(ratio)
        self.model = self._mj.MjModel.from_xml_string(
            scene_mjcf(self.agents, params, self.world, sim.plant_dt)
        )
        self.data = self._mj.MjData(self.model)
        self._index_model()
        self._controller = LowLevelController(params)
        self._rate_loop = (
            RateLoop(
                dynamics.params.inertia_kgm2, params.body_inertia_kgm2, _RATE_GAIN, sim.plant_dt
            )
            if sim.low_level == "rate"
            else None
        )
        self._lag = MotorLag(params, sim.plant_dt, len(self.ids) * params.n_rotors)
        self._monitor = RunMonitor(dynamics, self.agents, sim, self.world.obstacles)
        self._yaw: dict[str, float] = {}
        self.contacts = ContactMetrics()
        self.instability: str | None = None

    def _index_model(self) -> None:
        mj, m = self._mj, self.model
        obj = mj.mjtObj
        self._qpos, self._qvel, actuators = {}, {}, []
        root_to_agent = {}
        for a in self.ids:
            joint = mj.mj_name2id(m, obj.mjOBJ_JOINT, a)
            self._qpos[a] = int(m.jnt_qposadr[joint])
            self._qvel[a] = int(m.jnt_dofadr[joint])
            root_to_agent[mj.mj_name2id(m, obj.mjOBJ_BODY, a)] = a
            actuators += [
                mj.mj_name2id(m, obj.mjOBJ_ACTUATOR, f"{a}_rotor{k}")
                for k in range(self.params.n_rotors)
            ]
        self._actuators = np.asarray(actuators)
        # qvel indices of every agent's body rates, (n_agents, 3).
        self._rates = np.array([[self._qvel[a] + 3 + i for i in range(3)] for a in self.ids])
        # Which robot, "floor" or "obstacle<k>" each geom belongs to (its name for the world's).
        self._owner = [
            root_to_agent.get(int(m.body_rootid[m.geom_bodyid[g]]))
            or (mj.mj_id2name(m, obj.mjOBJ_GEOM, g) if m.geom_bodyid[g] == 0 else None)
            for g in range(m.ngeom)
        ]

    @property
    def rotor_speeds(self) -> FloatArray:
        """Current rotor speeds [rad/s], (n_agents, n_rotors), agents in `agents` order."""
        return self._lag.speeds.reshape(len(self.ids), self.params.n_rotors).copy()

    def set_rotor_speeds(self, speeds: FloatArray) -> None:
        """Set the rotors' current speeds [rad/s], (n_agents, n_rotors) (e.g. 0: rotors off)."""
        speeds = np.broadcast_to(np.asarray(speeds, float), (len(self.ids), self.params.n_rotors))
        self._lag.reset(speeds.reshape(-1))

    def hover_rotor_speed(self) -> float:
        """Rotor speed that holds this plant's whole mass level, sqrt(m g / (n k_f)) [rad/s]."""
        body = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_BODY, self.ids[0])
        mass = float(self.model.body_subtreemass[body])
        p = self.params
        return float(np.sqrt(mass * p.gravity / (p.n_rotors * p.thrust_constant)))

    def reset(self, seed: int | None = None) -> dict[str, FloatArray]:
        """Every robot level and at rest at its start, rotors at hover speed; the true states.

        `seed` is accepted for the common contract; the plant is deterministic.
        """
        del seed
        self._mj.mj_resetData(self.model, self.data)
        self._mj.mj_forward(self.model, self.data)
        self._lag.reset(np.full(self._actuators.size, self.hover_rotor_speed()))
        self.time = 0.0
        self.contacts = ContactMetrics()
        self.instability = None
        self._yaw = {a.id: float(a.start_yaw) for a in self.agents}
        first = self._states_from(self.data.qpos[None], self.data.qvel[None])
        states = {a: x[0] for a, x in first.items()}
        self._monitor.reset(states)
        return states

    def step(
        self, commands: dict[str, FloatArray]
    ) -> tuple[dict[str, FloatArray], ExitStatus, StepInfo]:
        """Hold each command for one control period; MuJoCo steps at plant_dt.

        Raises:
            CommandError: a command is missing, not finite or out of range (names the agent).
        """
        held = checked_commands(self.dynamics, self.ids, commands)
        u = np.array([held[a] for a in self.ids])  # (n_agents, 4)
        mj, m, d = self._mj, self.model, self.data
        if self._rate_loop is None:
            # The allocation alone is a static map of the held command: rotor speed commands
            # are constant over the period, the lag and the physics evolve at every plant step.
            speeds = self._controller.rotor_speeds(u).reshape(-1)
        else:
            self._rate_loop.start(d.qvel[self._rates])
        qpos = np.empty((self._n_sub + 1, m.nq))
        qvel = np.empty((self._n_sub + 1, m.nv))
        qpos[0], qvel[0] = d.qpos, d.qvel
        k_f, n = self.params.thrust_constant, 0
        for n in range(1, self._n_sub + 1):
            if self._rate_loop is not None:
                u[:, 1:] = self._rate_loop.moments(
                    np.array([held[a][1:] for a in self.ids]), d.qvel[self._rates]
                )
                speeds = self._controller.rotor_speeds(u).reshape(-1)
            d.ctrl[self._actuators] = k_f * self._lag.step(speeds) ** 2
            mj.mj_step(m, d)
            self.instability = self._warning()
            if self.instability is not None:
                n -= 1  # MuJoCo has already reset this step's state: keep the samples before it
                break
            if d.ncon:
                self._count_contacts(self.time + n * self.config.plant_dt)
            qpos[n], qvel[n] = d.qpos, d.qvel
        trajectories = self._states_from(qpos[: n + 1], qvel[: n + 1])
        times = self.time + self.config.plant_dt * np.arange(n + 1)
        self.time = float(times[-1])
        status = self._monitor.update(trajectories, times)
        if self.instability is not None and status is not ExitStatus.COLLISION:
            status = ExitStatus.UNSTABLE
        states = {a: trajectories[a][-1].copy() for a in self.ids}
        return states, status, StepInfo(self.time, trajectories)

    def report(self) -> dict[str, Any]:
        """What the physics saw, JSON-ready: contact counts and the instability, if any."""
        c = self.contacts
        return {
            "kind": "mujoco",
            "mujoco_version": self._mj.__version__,
            "contacts": {
                "robot_robot_steps": c.robot_robot_steps,
                "robot_ground_steps": c.robot_ground_steps,
                "robot_obstacle_steps": c.robot_obstacle_steps,
                "first_robot_robot_s": c.first_robot_robot_s,
                "first_robot_ground_s": c.first_robot_ground_s,
                "first_robot_obstacle_s": c.first_robot_obstacle_s,
                "by_pair": dict(c.by_pair),
            },
            "instability": self.instability,
            **self._monitor.report(),
        }

    def _states_from(self, qpos: FloatArray, qvel: FloatArray) -> dict[str, FloatArray]:
        out = {}
        for a in self.ids:
            i, j = self._qpos[a], self._qvel[a]
            out[a] = quadrotor_state(qpos[:, i : i + 7], qvel[:, j : j + 6], self._yaw[a])
            self._yaw[a] = float(out[a][-1, 8])
        return out

    def _warning(self) -> str | None:
        """The first MuJoCo warning raised since the reset, named, with the time; else None."""
        for kind in self._mj.mjtWarning.__members__.values():
            if int(kind) < len(self.data.warning) and self.data.warning[int(kind)].number > 0:
                return f"{kind.name} at t = {self.data.time:.3f} s"
        return None

    def _count_contacts(self, t: float) -> None:
        d, c = self.data, self.contacts
        kinds = set()
        for g1, g2 in zip(d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon], strict=True):
            a, b = self._owner[g1], self._owner[g2]
            if a is None or b is None or a == b:
                continue
            robots = [o for o in (a, b) if o in self.ids]
            if len(robots) == 2:
                first, second = sorted(robots, key=self.ids.index)
                kinds.add(("robot", f"{first}-{second}"))
            elif len(robots) == 1:
                other = b if a == robots[0] else a
                kind = "ground" if other == FLOOR_GEOM else "obstacle"
                kinds.add((kind, f"{robots[0]}-{other}"))
        for _, key in kinds:
            c.by_pair[key] = c.by_pair.get(key, 0) + 1
        found = {k for k, _ in kinds}
        if "ground" in found:
            c.robot_ground_steps += 1
            if c.first_robot_ground_s is None:
                c.first_robot_ground_s = t
        if "robot" in found:
            c.robot_robot_steps += 1
            if c.first_robot_robot_s is None:
                c.first_robot_robot_s = t
        if "obstacle" in found:
            c.robot_obstacle_steps += 1
            if c.first_robot_obstacle_s is None:
                c.first_robot_obstacle_s = t
