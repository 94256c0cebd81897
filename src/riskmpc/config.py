"""Validated, immutable scenario settings and the YAML loader.

Every field carries its unit and, where there is one, the paper's symbol. A bad value fails at load
time with a message naming the field's path and the allowed values, never with a stack trace.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from riskmpc.types import LambdaSharing, Mode, Setting, SolverPath

if TYPE_CHECKING:
    from pydantic_core import ErrorDetails

__all__ = [
    "AgentConfig",
    "ModelConfig",
    "MPCConfig",
    "NoiseConfig",
    "ObstacleConfig",
    "PredictionConfig",
    "RiskConfig",
    "RuntimeConfig",
    "ScenarioConfig",
    "ScenarioError",
    "SimConfig",
    "SolverConfig",
    "SupportConfig",
    "WorldConfig",
    "apply_overrides",
    "solver_path",
    "load_scenario",
    "scenario_from_dict",
    "scenario_json_schema",
]

LINEAR_SOLVERS = ("mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "spral")
Vector3 = tuple[float, float, float]


class _Settings(BaseModel):
    # No setting may be infinite or NaN: such a value makes every solve fail (theta = inf).
    model_config = ConfigDict(
        frozen=True, extra="forbid", use_enum_values=False, allow_inf_nan=False
    )


class SolverConfig(_Settings):
    """NLP solver settings. MA27 (the paper's) needs an HSL licence; MUMPS ships with CasADi."""

    nlp_solver: Literal["auto", "halfspace", "ipopt", "fatrop"] = Field(
        "auto",
        description="Solver path: halfspace (certified half-space QPs, riskmpc.control.halfspace; "
        "real-time), ipopt (the paper's NLP, general sparse), fatrop (the NLP, stage-structured), "
        "or auto: halfspace where it is exact (deterministic, or DR-CVaR with support R^3 and a "
        "shared dual), ipopt otherwise.",
    )
    tightening_m: float = Field(
        0.01,
        ge=0,
        le=1,
        description="Halfspace path: the QP's half-spaces are this much tighter than the "
        "certificate [m], so that the nonlinear rollout of a QP solution passes it.",
    )
    max_neighbours: int = Field(
        16,
        ge=1,
        le=256,
        description="Halfspace path: most neighbours (robots and obstacles, nearest first) that "
        "get half-spaces in a period; the others are certified by a closed-form box bound.",
    )
    guide_offset_m: float = Field(
        2.0,
        gt=0,
        le=100,
        description="Halfspace path: how far the left/right candidates push the reference "
        "sideways to pick their normals [m].",
    )
    linear_solver: Literal["mumps", "ma27", "ma57", "ma77", "ma86", "ma97", "spral"] = Field(
        "mumps", description="IPOPT linear solver."
    )
    mu_strategy: Literal["adaptive", "monotone"] = Field(
        "adaptive", description="IPOPT barrier update; adaptive needs 3x fewer iterations here."
    )
    max_iter: int = Field(300, ge=1, le=100_000, description="IPOPT iteration limit.")
    tol: float = Field(1e-8, gt=0, lt=1, description="IPOPT convergence tolerance.")
    constr_viol_tol: float = Field(1e-7, gt=0, lt=1, description="IPOPT constraint tolerance.")
    max_wall_time_s: float | None = Field(
        None, gt=0, description="Cap on one solve's wall time [s]; None = no cap (deterministic)."
    )
    feasibility_tol: float = Field(
        1e-6, gt=0, lt=1, description="Our own check of the returned point: max violation allowed."
    )
    print_level: int = Field(0, ge=0, le=12, description="IPOPT print level.")
    extra: dict[str, float | int | str] = Field(
        default_factory=dict, description="Further IPOPT options, passed through verbatim."
    )


class MPCConfig(_Settings):
    """Finite-horizon problem (paper eq. OCP)."""

    horizon: int = Field(20, ge=1, le=200, description="Horizon T [steps].")
    dt: float = Field(0.1, gt=0, le=1.0, description="Sampling time [s].")
    position_weight: float = Field(10.0, gt=0, description="Q entries on position error.")
    altitude_weight: float | None = Field(
        None,
        gt=0,
        description="Q entry on the altitude error z; None: position_weight. Larger keeps a "
        "swarm at its flight level, trading vertical dodges for horizontal ones.",
    )
    velocity_weight: float = Field(1.0, ge=0, description="Q entries on velocity error.")
    attitude_weight: float = Field(1.0, ge=0, description="Q entries on angles and body rates.")
    heading_weight: float = Field(
        100.0,
        ge=0,
        description="Q entry on the heading psi (where the model has one): the robot holds its "
        "heading rather than yaw to steer its thrust past the per-axis tilt bounds (its shape "
        "turns with it).",
    )
    input_weight: float = Field(1.0, gt=0, description="R entries on input deviation from hover.")
    state_bound_penalty: float = Field(
        1e3, ge=0, description="L1 penalty of softened state bounds; 0 keeps them hard."
    )
    aux_regularization: float = Field(
        1e-4, ge=0, description="Weight of a tiny quadratic cost on the constraints' duals."
    )
    terminal_velocity_weight: float = Field(
        100.0,
        ge=0,
        description="Halfspace path: weight of ||v_T||^2, the terminal condition that keeps every "
        "committed plan ending near rest (so its shifted version stays a usable fallback).",
    )
    time_budget_s: float = Field(
        0.08,
        gt=0,
        le=10,
        description="Halfspace path: no new candidate QP starts after this much wall time in a "
        "period [s]; the best certified plan found by then is applied. A run is deterministic "
        "unless the budget cuts a period short, which its solver status records.",
    )
    fallback_share: float = Field(
        0.25,
        ge=0,
        lt=1,
        description="Halfspace path: the share of time_budget_s kept for the fallback chain's "
        "braking QPs: no candidate QP starts after (1 - fallback_share) * time_budget_s.",
    )
    reciprocal: bool = Field(
        True,
        description="Halfspace path: each pair of robots also keeps to its own side of a plane "
        "both build from the plans they last shared (distributed) or their present positions "
        "(decentralized), so that plans made at once stay clear (riskmpc.control.reciprocal).",
    )
    fallback: Literal["shifted", "checked"] = Field(
        "checked",
        description="After a failed solve: follow the last accepted plan, shifted, for up to T "
        "periods, then brake (shifted); or brake as soon as that plan fails the certificate "
        "against the current predictions (checked, riskmpc.control.certificate). The halfspace "
        "path always checks.",
    )
    prune_neighbours: bool = Field(
        False,
        description="Constrain only the neighbours within reach of the horizon; every plan is "
        "still checked against all of them (riskmpc.control.pruning). Off by default: safe "
        "plan by plan, but it changes closed-loop outcomes of the nonconvex problem.",
    )


class SupportConfig(_Settings):
    """Polyhedral error support Omega = {w : C w <= h} [m]."""

    C: list[Vector3] = Field(min_length=1, description="Rows of C.")
    h: list[float] = Field(min_length=1, description="Right-hand side h [m].")

    @model_validator(mode="after")
    def _rows_match(self) -> SupportConfig:
        if len(self.C) != len(self.h):
            raise ValueError(f"C has {len(self.C)} rows but h has {len(self.h)}; they must match")
        return self

    @classmethod
    def box(cls, half_width: float) -> SupportConfig:
        """The cube |w_x|, |w_y|, |w_z| <= half_width."""
        eye = np.eye(3)
        rows = [cast(Vector3, tuple(float(v) for v in s * e)) for e in eye for s in (1.0, -1.0)]
        return cls(C=rows, h=[half_width] * 6)


class RiskConfig(_Settings):
    """Collision constraint: DR-CVaR (paper eq. drcvar_final) or the deterministic dual form."""

    mode: Mode = Field(Mode.DRCVAR, description="Which collision constraint to impose.")
    alpha: float = Field(0.1, gt=0, lt=1, description="CVaR level alpha in (0, 1).")
    theta: float = Field(1e-3, ge=0, description="Wasserstein radius theta [m].")
    n_samples: int = Field(10, ge=1, le=1000, description="Error samples per horizon step N_s.")
    d_min: float = Field(0.3, ge=0, description="Safety margin d_min [m].")
    calibration: Literal["off", "adaptive"] = Field(
        "off",
        description="theta as given (off), or one theta per horizon step l, adapted online from "
        "the realised losses of the robot's own plans so that the violation rate tracks alpha "
        "(adaptive; riskmpc.calibrated; halfspace path, DR-CVaR only); theta is the start.",
    )
    calibration_step: float = Field(
        0.002,
        gt=0,
        le=1.0,
        description="adaptive: gamma, the change of theta_l per unit of (violation - alpha) [m].",
    )
    calibration_max: float = Field(
        0.5, gt=0, le=10.0, description="adaptive: the largest theta_l [m]."
    )
    calibration_start: list[float] | None = Field(
        None,
        description="adaptive: theta_l to start from, one per horizon step [m] (a previous run's "
        "summary.json calibrated_theta_mean: the calibration carried over); None: theta.",
    )
    calibration_band: float = Field(
        0.5,
        gt=0,
        description="adaptive: an instance counts when its nominal slack at planning time was "
        "below this [m] (near-active).",
    )
    lambda_sharing: LambdaSharing = Field(
        LambdaSharing.SHARED, description="One dual vector for all samples, or one per sample."
    )
    support: SupportConfig | None = Field(None, description="Polyhedral error support; None = R^3.")


class PredictionConfig(_Settings):
    """How neighbours' futures are predicted (paper Sec. II-A)."""

    setting: Setting = Field(Setting.DISTRIBUTED, description="Distributed or decentralized.")


class NoiseConfig(_Settings):
    """Noise on what an agent perceives of the others (paper Sec. III-C: Gaussian)."""

    observation_std: float = Field(0.0, ge=0, description="Std on perceived position/velocity.")
    prediction_std: float = Field(0.0, ge=0, description="Std on predicted positions [m].")
    distribution: Literal["gaussian", "student_t", "laplace"] = Field(
        "gaussian",
        description="Shape of both noises, each scaled to its std: Gaussian (the paper's), "
        "Student-t with 3 degrees of freedom (heavy tails) or Laplace.",
    )
    prediction_bias: Vector3 = Field(
        (0.0, 0.0, 0.0),
        description="Constant offset added to every predicted position [m] (a biased "
        "predictor); (0, 0, 0): none.",
    )
    shift_at_s: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description="From this time on [s], both stds are multiplied by shift_factor (the "
        "error distribution shifts during the run, and the learned errors lag it); null: never.",
    )
    shift_factor: float = Field(
        3.0, gt=0, le=100, description="The factor of that shift (3: 0.1 m becomes 0.3 m)."
    )


class ModelConfig(_Settings):
    """Robot dynamics."""

    kind: Literal["quadrotor", "double_integrator"] = Field("quadrotor", description="Model.")
    max_accel: float = Field(2.0, gt=0, description="Double integrator: |a| bound [m/s^2].")
    max_speed: float = Field(3.0, gt=0, description="Speed bound per axis [m/s].")
    max_yaw_moment: float = Field(
        0.3,
        gt=0,
        allow_inf_nan=False,
        description=(
            "Quadrotor: |u_4| bound [N m]. The Firefly-like hexacopter of the physics plant "
            "delivers about 0.1 N m at every thrust up to 2 m g (formation6 sets that)."
        ),
    )


def _finite_vector(v: Vector3) -> Vector3:
    if not all(math.isfinite(c) for c in v):
        raise ValueError("coordinates must be finite numbers")
    return v


def _side_lengths(v: Vector3) -> Vector3:
    if not all(c > 0 and math.isfinite(c) for c in v):
        raise ValueError("side lengths must be finite and > 0 m")
    return v


class AgentConfig(_Settings):
    """One robot: where it starts, where it goes, the shape the others see."""

    id: str = Field(pattern=r"^[A-Za-z0-9_\-]{1,32}$", description="Unique agent name.")
    start: Vector3 = Field(description="Start position [m].")
    goal: Vector3 = Field(description="Goal position [m].")
    start_yaw: float = Field(0.0, description="Initial heading psi [rad].")
    shape_size: Vector3 = Field((2.0, 2.0, 100.0), description="Box side lengths [m].")

    @field_validator("start", "goal")
    @classmethod
    def _finite(cls, v: Vector3) -> Vector3:
        return _finite_vector(v)

    @field_validator("shape_size")
    @classmethod
    def _positive(cls, v: Vector3) -> Vector3:
        return _side_lengths(v)


class SimConfig(_Settings):
    """The plant the robots fly in, and the run's time limit and collision metric."""

    t_final: float = Field(30.0, gt=0, le=3600, description="Time limit [s].")
    plant_dt: float = Field(1e-3, gt=0, le=0.1, description="Plant integration step [s].")
    goal_tolerance: float = Field(0.25, gt=0, description="Goal reached within this [m].")
    collision: Literal["point", "shapes"] = Field(
        "point", description="point: a centre enters another's shape; shapes: boxes intersect."
    )
    plant: Literal["numerical", "mujoco"] = Field(
        "numerical",
        description="Plant: numerical (the MPC's own model at plant_dt) or mujoco (a Firefly-like "
        "hexacopter with rotors, motor lag, a floor and contacts; the riskmpc[mujoco] extra).",
    )

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data: Any) -> Any:
        """Read sim.backend, the name of sim.plant until 2026-12, as sim.plant: scenarios and
        the records of runs written before still load."""
        if isinstance(data, dict) and "backend" in data:
            if "plant" in data:
                raise ValueError("backend is the old name of plant: give sim.plant only")
            data = {("plant" if k == "backend" else k): v for k, v in data.items()}
        return data

    low_level: Literal["rate", "direct"] = Field(
        "rate",
        description="mujoco: how the MPC's thrust and moments reach the rotors. rate: a 1 kHz "
        "body-rate loop follows the model's response to the held moments; direct: the "
        "allocation alone (the motor lag then acts on the MPC's moments unchecked).",
    )
    real_time_factor: float = Field(
        1.0,
        ge=0,
        le=10,
        description="Zenoh runtime clock: plant seconds per wall second; 1 = real time, "
        "smaller = slower, 0 = barrier (every period waits for every command: deterministic). "
        "The lockstep runtime ignores it.",
    )


class ObstacleConfig(_Settings):
    """A static box: a geom in the physics plant, a shape in the collision metric."""

    center: Vector3 = Field(description="Box centre [m].")
    size: Vector3 = Field(description="Box side lengths [m].")
    yaw: float = Field(0.0, allow_inf_nan=False, description="Heading about z [rad].")

    @field_validator("center")
    @classmethod
    def _finite(cls, v: Vector3) -> Vector3:
        return _finite_vector(v)

    @field_validator("size")
    @classmethod
    def _positive(cls, v: Vector3) -> Vector3:
        return _side_lengths(v)

    def contains(self, point: Vector3) -> bool:
        """Whether `point` [m] lies inside the box (boundary included)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy, dz = (p - q for p, q in zip(point, self.center, strict=True))
        local = (c * dx + s * dy, -s * dx + c * dy, dz)
        return all(abs(v) <= h / 2 for v, h in zip(local, self.size, strict=True))


class WorldConfig(_Settings):
    """What surrounds the robots: the floor (a ground plane in the physics plant), obstacles."""

    floor_z: float = Field(0.0, allow_inf_nan=False, description="Floor height z_floor [m].")
    floor_clearance: float = Field(
        0.3, ge=0, allow_inf_nan=False, description="Required height above the floor [m]."
    )
    obstacles: list[ObstacleConfig] = Field(
        default_factory=list,
        max_length=64,
        description="Static boxes. Both plants count a robot centre inside one as a collision "
        "and MuJoCo reports contacts with them; the halfspace path avoids them with the "
        "deterministic distance constraint (the NLP path does not).",
    )


class RuntimeConfig(_Settings):
    """Multi-process runtime over Zenoh: network, message and liveness settings."""

    listen_host: str = Field(
        "127.0.0.1",
        pattern=r"^[0-9A-Za-z.\-]{1,64}$",
        description="IPv4 address or host name every process listens on; loopback by default.",
    )
    world_port: int = Field(
        0, ge=0, le=65535, description="TCP port of the world's endpoint; 0 = a free one."
    )
    tls_dir: str = Field(
        "",
        max_length=4096,
        description="Folder of `riskmpc certs` (ca.pem, <name>.pem, <name>.key): every process "
        "links over mutually authenticated TLS and an access-control list lets each publish "
        "only its own keys; empty = plain TCP (loopback only, unless insecure).",
    )
    insecure: bool = Field(
        False,
        description="Allow listening off loopback without TLS (anyone who reaches the port "
        "can publish odometry and commands).",
    )
    run_name: str = Field(
        "",
        pattern=r"^[A-Za-z0-9_\-]{0,32}$",
        description="Key prefix riskmpc/<run_name>/...; empty = a random one per run.",
    )
    max_message_bytes: int = Field(
        65536, ge=1024, le=1 << 20, description="Largest riskmpc message accepted [bytes]."
    )
    stale_periods: float = Field(
        3.5, gt=0, le=100, description="A neighbour's odometry or plan older than this is stale."
    )
    barrier_timeout_s: float = Field(
        60.0, gt=0, le=3600, description="Barrier mode: wall time to wait for a live command [s]."
    )
    ros2: bool = Field(
        False,
        description=(
            "Also publish every robot's odometry, plan, command and /tf as ROS 2 topics in "
            "rmw_zenoh's format (ROS 2 Jazzy types, domain ROS_DOMAIN_ID): ROS 2 nodes on "
            "rmw_zenoh see the run with no bridge. Needs the ros2 extra; agent ids must be "
            "legal ROS 2 names."
        ),
    )
    delay_compensation: bool = Field(
        True,
        description=(
            "Paced mode: when odometry latency x 2 + compute exceeds a period, plan for "
            "the period the command will act in (own state predicted, neighbours extrapolated)."
        ),
    )


class ScenarioConfig(_Settings):
    """A whole run: model, agents and every layer's settings."""

    name: str = Field("scenario", description="Scenario name.")
    description: str = Field("", description="Free text.")
    seed: int = Field(0, ge=0, description="Seed of every random stream of the run.")
    model: ModelConfig = Field(default_factory=ModelConfig)
    agents: list[AgentConfig] = Field(min_length=1, max_length=64)
    mpc: MPCConfig = Field(default_factory=MPCConfig)
    solver: SolverConfig = Field(default_factory=SolverConfig)
    risk: RiskConfig = Field(default_factory=RiskConfig)
    prediction: PredictionConfig = Field(default_factory=PredictionConfig)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    world: WorldConfig = Field(default_factory=WorldConfig)
    runtime: RuntimeConfig = Field(default_factory=RuntimeConfig)

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioConfig:
        ids = [a.id for a in self.agents]
        if len(set(ids)) != len(ids):
            raise ValueError(f"agents: ids must be unique, got {ids}")
        ratio = self.mpc.dt / self.sim.plant_dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(
                f"sim.plant_dt ({self.sim.plant_dt}) must divide mpc.dt ({self.mpc.dt}) exactly"
            )
        exact = self.risk.mode in (Mode.DETERMINISTIC, Mode.CHANCE) or (
            self.risk.support is None and self.risk.lambda_sharing is LambdaSharing.SHARED
        )
        if self.risk.mode is Mode.CHANCE and solver_path(self) is not SolverPath.HALFSPACE:
            raise ValueError(
                "risk.mode: chance runs on the halfspace path only (solver.nlp_solver: "
                f"halfspace or auto, got {self.solver.nlp_solver})"
            )
        if self.risk.calibration != "off" and (
            self.risk.mode is not Mode.DRCVAR or solver_path(self) is not SolverPath.HALFSPACE
        ):
            raise ValueError(
                "risk.calibration: adaptive needs risk.mode: drcvar on the halfspace path "
                "(solver.nlp_solver: halfspace or auto with the exact risk setting)"
            )
        start = self.risk.calibration_start
        if start is not None and (
            len(start) != self.mpc.horizon
            or not all(0 <= v <= self.risk.calibration_max for v in start)
        ):
            raise ValueError(
                f"risk.calibration_start: needs one theta_l in [0, risk.calibration_max = "
                f"{self.risk.calibration_max}] per step (mpc.horizon = {self.mpc.horizon}), got "
                f"{len(start)} values"
            )
        if self.solver.nlp_solver == "halfspace" and not exact:
            raise ValueError(
                "solver.nlp_solver: halfspace is exact only for the deterministic constraint and "
                "DR-CVaR with support R^3 and a shared dual (risk.support: null, "
                "risk.lambda_sharing: shared); use ipopt or fatrop (or auto) for this risk setting"
            )
        for a in self.agents:
            for b in self.agents:
                half = np.asarray(b.shape_size) / 2
                offset = np.abs(np.asarray(a.start) - np.asarray(b.start))
                if a is not b and np.all(offset < half):
                    raise ValueError(
                        f"agents: start of '{a.id}' {a.start} lies inside the shape of '{b.id}'"
                    )
        return self

    @model_validator(mode="after")
    def _physics_consistent(self) -> ScenarioConfig:
        if self.sim.plant == "mujoco" and self.model.kind != "quadrotor":
            raise ValueError(
                "sim.plant 'mujoco' flies hexacopters commanded by thrust and moments; it needs "
                f"model.kind 'quadrotor' (got '{self.model.kind}')"
            )
        for a in self.agents:
            for k, obstacle in enumerate(self.world.obstacles):
                for where in ("start", "goal"):
                    if obstacle.contains(getattr(a, where)):
                        raise ValueError(
                            f"agents: {where} of '{a.id}' {getattr(a, where)} lies inside "
                            f"world.obstacles[{k}]"
                        )
        return self


def solver_path(scenario: ScenarioConfig) -> SolverPath:
    """The solver path a scenario runs: halfspace, ipopt or fatrop (`auto` resolved), or orca
    (risk.mode orca, whatever the solver)."""
    if scenario.risk.mode is Mode.ORCA:
        return SolverPath.ORCA
    chosen = scenario.solver.nlp_solver
    if chosen != "auto":
        return SolverPath(chosen)
    risk = scenario.risk
    exact = risk.mode in (Mode.DETERMINISTIC, Mode.CHANCE) or (
        risk.support is None and risk.lambda_sharing is LambdaSharing.SHARED
    )
    return SolverPath.HALFSPACE if exact else SolverPath.IPOPT


class ScenarioError(ValueError):
    """A scenario file or override that cannot be used; `messages` lists each problem."""

    def __init__(self, source: str, messages: list[str]) -> None:
        self.messages = messages
        super().__init__(f"{source}:\n" + "\n".join(f"  - {m}" for m in messages))


def _format_error(err: ErrorDetails) -> str:
    path = ".".join(str(p) for p in err["loc"]) or "(top level)"
    if err["type"] == "extra_forbidden":
        parent = _model_at(err["loc"][:-1])
        allowed = ", ".join(parent.model_fields) if parent else "see the documentation"
        return f"{path}: unknown setting (allowed here: {allowed})"
    value = err.get("input")
    shown = "" if isinstance(value, dict | list) else f" (got {value!r})"
    return f"{path}: {err['msg'].removeprefix('Value error, ')}{shown}"


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    model: Any = ScenarioConfig
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        candidates = [ann, *getattr(ann, "__args__", ())]
        model = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
        if model is None:
            return None
    return model


def _validate(data: Any, source: str) -> ScenarioConfig:
    if not isinstance(data, dict):
        raise ScenarioError(
            source, [f"expected a mapping at the top level, got {type(data).__name__}"]
        )
    try:
        return ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(source, [_format_error(e) for e in exc.errors()]) from None


# Settings renamed since, old dotted name -> new: an override by the old name sets the new one
# (recorded command lines still reproduce their runs).
RENAMED_SETTINGS = {"sim.backend": "sim.plant"}


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Return a copy of raw scenario data with dotted-path overrides set ("risk.alpha": 0.05)."""
    out = yaml.safe_load(yaml.safe_dump(data))
    for dotted, value in overrides.items():
        dotted = RENAMED_SETTINGS.get(dotted, dotted)
        node = out
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ScenarioError("override", [f"{dotted}: '{key}' is not a section"])
        node[leaf] = value
        for renamed in (o for o, n in RENAMED_SETTINGS.items() if n == dotted):
            node.pop(renamed.rpartition(".")[2], None)  # the override replaces it
    return out


# Scenario files are refused above this size [bytes] before they are read (a scenario of 64
# robots is about 10 kB; a huge file would take a minute to parse only to be rejected).
MAX_SCENARIO_BYTES = 1 << 20
MAX_BYTES_ENV = "RISKMPC_MAX_SCENARIO_BYTES"


def max_scenario_bytes() -> int:
    """The cap on a scenario file's size: `MAX_SCENARIO_BYTES`, or the environment's
    RISKMPC_MAX_SCENARIO_BYTES (a positive integer)."""
    given = os.environ.get(MAX_BYTES_ENV)
    if given is None:
        return MAX_SCENARIO_BYTES
    try:
        cap = int(given)
    except ValueError:
        cap = 0
    if cap < 1:
        raise ScenarioError(MAX_BYTES_ENV, [f"must be a positive integer of bytes, got {given!r}"])
    return cap


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> ScenarioConfig:
    """Load and validate a YAML scenario file, applying dotted-path overrides first.

    Raises:
        ScenarioError: the file is missing, over `max_scenario_bytes()`, or malformed, or a
            value is out of range.
    """
    path = Path(path)
    cap = max_scenario_bytes()
    try:
        size = path.stat().st_size
        if size > cap:
            raise ScenarioError(
                str(path),
                [
                    f"the file has {size} bytes, over the cap of {cap} (a scenario is a few "
                    f"kB; {MAX_BYTES_ENV} sets another cap)"
                ],
            )
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(str(path), [f"cannot read the file: {exc.strerror}"]) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            str(path), [f"not UTF-8 text (byte {exc.start}): a scenario is a YAML text file"]
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(str(path), [f"not valid YAML: {exc}"]) from None
    if overrides:
        data = apply_overrides(data if isinstance(data, dict) else {}, overrides)
    return _validate(data, str(path))


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file (draft 2020-12, from `ScenarioConfig`).

    It checks the types, bounds and allowed values of every field; the checks that span
    fields (agent ids unique, goals apart, ...) are `ScenarioConfig`'s own.
    """
    schema = ScenarioConfig.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


def scenario_from_dict(
    data: dict[str, Any], overrides: dict[str, Any] | None = None
) -> ScenarioConfig:
    """Validate raw scenario data (as read from YAML) with optional overrides."""
    return _validate(apply_overrides(data, overrides or {}), "scenario")
