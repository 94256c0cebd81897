"""The fast solver path: one small convex QP per guidance candidate, every applied plan checked.

Each period (docs/method.md, "The collision constraint as geometry"):

1. The reference is the committed policy (plan plus LQR feedback) continued from the current
   state through the MPC's own model (RK4 at dt); after its end it hovers where the plan ended.
2. The neighbours are split (`riskmpc.control.neighbourhood`): the near ones, nearest first and
   at most `solver.max_neighbours`, get the paper's half-spaces; the others are certified by
   a closed-form bound (their box swept by the longest error). Every neighbour with a plan
   (near or far) shares a reciprocal plane with this robot (`riskmpc.control.reciprocal`),
   which both keep, so that plans made at once stay clear; where their plans were closer than
   the plane's gap, each gives its half of the shortfall back over the first half of the
   horizon (`restored`).
3. The model is linearised along the reference and condensed to a dense QP in the input
   deviations. Each near (neighbour, step) gets one half-space
   n^T z_i >= n^T z_j + h_K(n) + d_min + theta / alpha, which any unit n makes a certified inner
   approximation of the paper's constraint (eq. drcvar_final, support R^3;
   `riskmpc.control.certificate`). Rows enter where the reference comes near them, and then
   wherever the QP's own prediction breaks one, until it breaks none.
4. A candidate is a choice of normals: through the closest points of K to the reference (the
   committed way round every neighbour), or to the reference pushed sideways to the left or right
   (the other ways round, as in topology-guided MPC). Each is one QP (DAQP, dense). Its
   solution is rolled out through the nonlinear model with LQR feedback towards the QP's own
   prediction, and the rollout is checked; one that fails is linearised along its rollout and
   solved again, up to `_SQP_STEPS` times (sequential quadratic programming).
   The QP pulls towards `_target`: the goal with its heading within pi of the robot's, and no
   farther than twice a free flight over the horizon.
   A robot at rest for which no way is accepted tries the ways again towards a target drawn in
   to `_GENTLE_REACH` free flights (`certified:gentle-<way>`): a far target asks for tilts at
   which the rollouts leave the linearisation, and a robot hovering low that every rollout
   takes through the floor held its place for 55 s in a 32-robot circle (docs/results.md).
5. The cheapest accepted rollout is committed. The other ways round are only tried when the
   committed way is blocked (a row at its bound while the plan makes little headway) or fails,
   and nothing that takes time starts after the time budget; no candidate starts in its last
   `mpc.fallback_share`, which is kept for the fallback chain's braking QPs.

Terminal set: every plan ends hovering (at rest and level, within 5 cm/s and 0.05 rad or rad/s;
rows of the QP, and the rollout must end within five times that). Continued past its end, the
plan hovers there as long as it takes, held by an LQR gain of the hover: the committed plan,
which the neighbours have planned around, never runs out.

"Accepted" (`_Checks`) means: the paper's constraint certified against every neighbour, the
reciprocal half-spaces kept, the floor, the descent envelope (the braking law could still stop
the robot above the floor from every state) and the state bounds (attitude, rates, speed) kept.
Without an accepted candidate the fallback chain applies, in this order, the first that passes
its checks (every branch is checked; none is applied blindly):

- `fallback:shifted`: the committed policy continued, if it is still accepted as a whole;
- `fallback:brake`: a braking QP that stops the robot with the paper's half-spaces of the other
  robots softened, and the reciprocal half-spaces, the static obstacles' half-spaces, the floor
  and the state bounds hard; it is committed and shared, so the others plan around it;
- `fallback:committed`: the committed policy continued, if it keeps the floor, the bounds, the
  reciprocal half-spaces and the paper's constraint against every neighbour without one (the
  plan every paired neighbour has planned around), certified or not;
- `fallback:brake-soft`: the braking QP with the reciprocal and the obstacles' rows soft too
  (DAQP's hierarchy: the obstacles' rows kept first, then the reciprocal ones, then the robots'),
  which stays feasible where the robot can still keep the floor, the bounds and the terminal
  set; applied here if its rollout keeps every static obstacle's margin;
- the least bad of what is left, by the bounds first and then how far it comes inside a static
  obstacle's margin (none, or the least), in this order where they tie: `fallback:brake-soft`,
  `fallback:brake-input` (the model's braking law, which never descends through the floor bound
  but ignores the obstacles), `fallback:committed-last` (the committed policy continued, which
  was certified against them), and `fallback:escape-input` (where the law comes inside an
  obstacle's margin: the same velocity loop, at a higher gain, towards a slow speed away from
  that obstacle).

A numerical failure (a QP, a linearisation or rollout that diverges, a projection) makes that
candidate or check fail; it is counted by kind in `ControlResult.failures`, never raised, and
so is every candidate rejected after its last QP (`rejected:<reason>`).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TypeAlias, cast

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.certificate import Certificate, InflatedForecasts, certify
from riskmpc.control.halfspace_problem import HalfspaceProblem
from riskmpc.control.neighbourhood import split_neighbours
from riskmpc.control.protocol import ControlResult, PeriodProblem, SolveRecord, stage_weights
from riskmpc.control.reciprocal import aligned_half, reciprocal_halfspaces, restored
from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.dynamics.base import GUARD_HOLD_S, stopping_height
from riskmpc.dynamics.codegen import NumpyFunction, compiled
from riskmpc.geometry.inflated import BoxFrame
from riskmpc.geometry.polytope import yaw_matrix
from riskmpc.solvers.qp import DaqpQP
from riskmpc.types import BoolArray, FloatArray, Mode, SolverPath, SolveStatus

__all__ = ["HalfspaceController", "Policy", "RECIPROCAL_BASES"]

# A collision row this close to its bound [m], in a plan that gets less far towards the goal
# than half a free flight would, means the committed way round holds the plan back: then the
# other ways round are worth a QP each. Within _AT_GOAL_M of its goal nothing blocks a robot
# (else it circles its goal, keeping right of neighbours that wait at theirs).
_BLOCKED_M = 0.05
_AT_GOAL_M = 1.5
# Another way round must be this much cheaper (relative) to replace the committed one, so that
# the choice does not chatter between periods.
_SWITCH_MARGIN = 0.05
# A half-space enters the QP where the reference is less than this far outside it [m].
_ROW_BAND_M = 1.0
# The priority levels of the braking plans' rows (0: hard; then kept in order, each as well as
# it can be before the next: `DaqpQP.solve`). The braking plan softens only the paper's rows of
# the robots, which move too (and keep to their reciprocal sides), never a static obstacle's.
# The last braking plan softens every family, the obstacles' kept first: the robots may still
# move off, an obstacle never will.
_BRAKE_LEVELS = {"reciprocal": 0, "obstacles": 0, "robots": 1}
_LAST_BRAKE_LEVELS = {"obstacles": 1, "reciprocal": 2, "robots": 3}
_HARD_LEVELS = {"reciprocal": 0, "obstacles": 0, "robots": 0}
# An applied plan keeps the floor bound at every control instant, to the millimetre (a robot
# already below it may not sink further): between the instants the plant may dip a little
# further, which the 1 cm the requirement allows must cover. The QP keeps its plans
# _FLOOR_MARGIN_M above the bound, so that their rollouts keep it.
_FLOOR_TOL_M = 0.001
_FLOOR_MARGIN_M = 0.1
# An applied plan may exceed a state bound by this much, absolute plus relative to the bound
# (or the present state, if beyond it), before it is refused: the QP's linear prediction keeps
# the bound, the rollout around it may overshoot a little (a flip or a dive far more).
_BOUND_TOL = 0.25
_CANDIDATES = ("committed", "right", "left")
# A robot slower than this [m/s] with no accepted way tries the ways again towards a target this
# many free flights away (`_target`; 0.5 m at 2 m/s and T = 20): plans that tilt little, whose
# rollouts stay near their linear prediction.
_GENTLE_MPS = 0.1
_GENTLE_REACH = 0.25
# The escape law: the braking law's velocity loop towards this speed [m/s] away from an
# obstacle, at this horizontal gain [1/s] (the law's is 1/s, which takes about a metre per m/s
# to stop a quadrotor; at 2-8/s the loop's own tilt cap limits it, at 2.5 m/s^2 for the Firefly).
_ESCAPE_MPS = 0.5
_ESCAPE_GAIN = 4.0
# The terminal set: every committed plan ends hovering, within these of rest per state (speed
# [m/s], attitude and body rates [rad, rad/s]); the rollout of a QP plan may end within
# _REST_SLACK times that (its linearisation error).
_REST_MPS = 0.05
_REST_RAD = 0.05
_REST_SLACK = 5.0
# Rounds of one QP that add the rows its own prediction breaks (rarely more than two are needed).
_ROW_ROUNDS = 4
# QPs after a candidate's first, each linearised along the previous one's rollout, while that
# rollout is not accepted (sequential quadratic programming, within the time budget).
_SQP_STEPS = 6
# The cost of a stage [s], measured as an upper envelope of its durations (a longer one is
# taken at once, a shorter one by an exponential average whose earlier samples weigh
# _COST_MEMORY): a QP's set-up (condensing, rows), its rollout and checks, and the braking
# law's (the last resort). No QP starts without time for its set-up and checks, a QP's time
# limit leaves its checks' time, and the braking QPs' deadline the last resort's, so that a
# period ends within its budget plus one QP.
_COST_MEMORY = 0.8
_FIRST_COST_S = 1e-3
# What the reciprocal half-spaces are built from: the plans the robots last shared (distributed
# setting), or their present positions (decentralized: no plans travel).
RECIPROCAL_BASES = ("plans", "positions")


class _Cost:
    """A stage's measured cost [s]: the upper envelope of its durations (`_COST_MEMORY`), so
    that the time kept for it covers its recent worst case, not its average.

    A stage that the estimate keeps from starting is never measured again, so `idle` lets the
    estimate of one that did not run in a period fall by `_COST_MEMORY` (to no less than
    `_FIRST_COST_S`): without it, a robot whose checks once took most of the budget in a
    crowd started no QP in any of its 848 periods after, long after the crowd had gone (a
    64-robot circle at 4b06e28). It may then start a QP that ends the period one stage late,
    once, and is measured again."""

    def __init__(self) -> None:
        self.seconds = _FIRST_COST_S
        self._ran = True  # measured since the last `idle` (before the first period: as if)

    def add(self, seconds: float) -> None:
        self.seconds = max(seconds, _COST_MEMORY * self.seconds + (1.0 - _COST_MEMORY) * seconds)
        self._ran = True

    def idle(self) -> None:
        """A period starts: if the stage did not run in the last one, let its estimate fall."""
        if not self._ran:
            self.seconds = max(_FIRST_COST_S, _COST_MEMORY * self.seconds)
        self._ran = False


@dataclass(frozen=True)
class Policy:
    """A plan and the feedback that tracks it: u_l = inputs_l + gains_l (x - states_l).

    Attributes:
        inputs: Feedforward inputs, (T, n_u).
        states: The planned states x_0..x_T, (T+1, n_x).
        gains: LQR gains, (T, n_u, n_x).
    """

    inputs: FloatArray
    states: FloatArray
    gains: FloatArray


@dataclass(frozen=True)
class _Checks:
    """Everything an applied plan is checked for, besides the paper's constraint."""

    certificate: Certificate  # the paper's constraint against the near neighbours
    far_slack: float  # the smallest closed-form bound over the far ones [m] (inf: none)
    reciprocal_slack: float  # the smallest margin of the reciprocal half-spaces [m] (inf: none)
    unpaired_slack: float  # the smallest slack (certificate or bound) over the neighbours with
    # no reciprocal half-space (static obstacles, robots without a plan) [m] (inf: none)
    unpaired_far_slack: float  # the same over the far ones only [m]
    obstacle_slack: float  # the same over the static obstacles only, near and far [m]
    bounds: bool  # floor and state bounds kept
    tolerance: float  # [m] of the certificate (solver round-off)
    reciprocal_tolerance: float  # [m] of the reciprocal rows: the QP's tightening, which a
    # rollout may use up (a row at its limit is moved off it by that much in every QP)

    @property
    def certified(self) -> bool:
        """The paper's constraint holds against every neighbour, near and far."""
        return self.certificate.certified and self.far_slack >= -self.tolerance

    @property
    def safe(self) -> bool:
        """The floor and the state bounds are kept, every paired neighbour's reciprocal
        half-spaces too, and the paper's constraint against every other neighbour: what
        keeps a plan clear when its paired neighbours keep to their sides."""
        rows = self.reciprocal_slack >= -self.reciprocal_tolerance
        return self.bounds and rows and self.unpaired_slack >= -self.tolerance

    @property
    def braking(self) -> bool:
        """What a braking plan must keep: the floor, the bounds, the reciprocal half-spaces, the
        far bounds of the unpaired neighbours and every static obstacle's margin. It may stay
        inside a near robot's inflated shape while it stops, as little as it can (that robot
        moves, and keeps to its reciprocal side); an obstacle's never moves off."""
        rows = self.reciprocal_slack >= -self.reciprocal_tolerance
        clear = self.unpaired_far_slack >= -self.tolerance and self.obstacles_clear
        return self.bounds and rows and clear

    @property
    def obstacles_clear(self) -> bool:
        """Every static obstacle's margin is kept, near (the certificate) and far (the bounds)."""
        return self.obstacle_slack >= -self.tolerance

    @property
    def obstacle_shortfall(self) -> float:
        """How far the plan comes inside a static obstacle's margin [m] (0: clear)."""
        return max(-self.obstacle_slack - self.tolerance, 0.0)

    @property
    def accepted(self) -> bool:
        return self.certified and self.safe

    @property
    def min_slack(self) -> float:
        return min(self.certificate.min_slack, self.far_slack)


# A linearisation along a policy: A_l, B_l, (T, n_x, n_x) and (T, n_x, n_u).
_Linearisation: TypeAlias = tuple[FloatArray, FloatArray]
# A fallback branch: (plan, status, text, checks, what to commit: a policy, None or `_KEEP`).
_Branch: TypeAlias = tuple[Policy, SolveStatus, str, _Checks, Policy | None | object]


@dataclass(frozen=True)
class _Candidate:
    """A rolled-out, checked candidate."""

    name: str
    policy: Policy  # its realised inputs and states, with the gains that produced them
    cost: float
    checks: _Checks
    blocked: bool  # a collision or reciprocal row of its QP is within _BLOCKED_M of its bound
    missed: BoolArray  # (J, T): the half-spaces its rollout violates
    at_rest: bool  # its rollout ends in the terminal set, within _REST_SLACK of it

    @property
    def accepted(self) -> bool:
        """Checked, and at rest at its end: only such a plan may be committed, since its
        continuation (hovering there) is the fallback the neighbours plan around."""
        return self.checks.accepted and self.at_rest

    @property
    def rejection(self) -> str:
        """Why it is not accepted (the first reason of: bounds, reciprocal, certificate, rest)."""
        c = self.checks
        if not c.bounds:
            return "bounds"
        if c.reciprocal_slack < -c.reciprocal_tolerance:
            return "reciprocal"
        if not c.certified or not c.safe:
            return "certificate"
        return "rest" if not self.at_rest else ""


@dataclass(frozen=True)
class _Fallback:
    """The branch the fallback chain applied: (plan, status, text, checks, what to commit),
    with the QPs it took and whether the time budget cut it short."""

    branch: _Branch
    qps: int
    cut: bool


@dataclass(frozen=True)
class _Period:
    """What every QP of a period shares: the problem, the neighbours' shapes and the rows."""

    problem: HalfspaceProblem
    reference: Policy
    inflated: InflatedForecasts
    # The reciprocal rows n^T z_l >= offset, relaxed where the reference does not meet them.
    reciprocal_normals: FloatArray  # (R, T, 3)
    reciprocal_offsets: FloatArray  # (R, T)
    paired: BoolArray  # (J,) bool: which near neighbours have reciprocal rows
    far_paired: BoolArray  # (F,) bool: which far ones have
    static: BoolArray  # (J,) bool: which near neighbours are static obstacles
    far_static: BoolArray  # (F,) bool: which far ones are
    failures: Counter[str]
    deadline: float
    qp_seconds: list[float] = dataclasses.field(default_factory=list)  # every QP's wall time [s]
    qp_iterations: list[int] = dataclasses.field(default_factory=list)  # every QP's DAQP iterations


class HalfspaceController:
    """MPC by certified half-space QPs, with reciprocal half-spaces between robots.

    Args:
        dynamics: The robot model (continuous time; RK4 at dt).
        mpc: Horizon, sampling time, weights, terminal weight, time budget.
        solver: QP solver, tightening, guidance and neighbour cap; its `feasibility_tol` [m]
            is the certificate's tolerance.
        n_neighbours: How many neighbours every period is given (checked), or None: any.
        mode: The collision constraint: DR-CVaR, the deterministic baseline, or the
            chance-constrained baseline (Gaussian errors).
        floor_z: Lowest allowed height z_floor + clearance [m] (a hard bound on z); None: none.
        obstacles: Static boxes, avoided like neighbours with the deterministic constraint
            (their forecasts have no samples: the warm-up rule makes the margin d_min).
        own_size: This robot's box side lengths [m], (3,), for the reciprocal half-spaces.
        reciprocal: What the reciprocal half-spaces are built from ("plans" or "positions",
            see `RECIPROCAL_BASES`), or None: none.
    """

    def __init__(
        self,
        dynamics: Dynamics,
        mpc: MPCConfig,
        solver: SolverConfig,
        n_neighbours: int | None = None,
        mode: Mode = Mode.DRCVAR,
        floor_z: float | None = None,
        obstacles: tuple[NeighbourForecast, ...] = (),
        own_size: FloatArray | None = None,
        reciprocal: str | None = None,
    ) -> None:
        if reciprocal is not None and reciprocal not in RECIPROCAL_BASES:
            raise ValueError(
                f"reciprocal: must be one of {RECIPROCAL_BASES} or None, got {reciprocal!r}"
            )
        if reciprocal is not None and own_size is None:
            raise ValueError("own_size: the reciprocal half-spaces need this robot's box size")
        self.dynamics = dynamics
        self.config = mpc
        self.solver_config = solver
        self.n_neighbours = n_neighbours
        self.mode = mode
        self.reciprocal = reciprocal
        self.own_size = None if own_size is None else np.asarray(own_size, float)
        # The algebra here is small and dense: BLAS threads only contend with the plant and the
        # other agents (one agent per core is the design), so this process uses one.
        threadpool_limits(1, user_api="blas")
        T, nx, nu = mpc.horizon, dynamics.n_x, dynamics.n_u
        step = rk4_step(dynamics, mpc.dt)
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        x_next = step(x, u)
        jacobians = [ca.densify(ca.jacobian(x_next, x)), ca.densify(ca.jacobian(x_next, u))]
        # Compiled once per model and dt (the horizon maps them, in CasADi's C++).
        self._step = NumpyFunction(compiled(step))
        self._linearise = NumpyFunction(compiled(ca.Function("lin", [x, u], jacobians)).map(T))
        self._track = NumpyFunction(self._tracking_step(step).mapaccum("tracking", T))
        self._q, self._r = stage_weights(dynamics, mpc)
        self._riccati = NumpyFunction(self._riccati_step().mapaccum("riccati", T))
        self._hover = dynamics.hover_input()
        self.obstacles = tuple(obstacles)
        # The floor is a lower bound on z, checked (unlike the soft state bounds) to a millimetre.
        self._x_lb, self._x_ub = dynamics.x_lb.copy(), dynamics.x_ub.copy()
        self._z = dynamics.position_index.start + 2
        self._floor = None if floor_z is None else float(floor_z)
        if self._floor is not None:
            self._x_lb[self._z] = max(self._x_lb[self._z], self._floor)
        self._bounded = np.flatnonzero(np.isfinite(self._x_lb) | np.isfinite(self._x_ub))
        # The QP keeps the floor with a margin, so that its rollout keeps the floor.
        self._qp_lb = self._x_lb[self._bounded].copy()
        if self._floor is not None:
            self._qp_lb[self._bounded == self._z] += _FLOOR_MARGIN_M
        # The bounds `_bound_broken` checks, each widened by its tolerance.
        lo, hi = self._x_lb[self._bounded], self._x_ub[self._bounded]
        slack = _BOUND_TOL * (1.0 + np.where(np.isfinite(hi), np.abs(hi), 0.0))
        self._checked_lb, self._checked_ub = lo - slack, hi + slack
        # The stage weights over the horizon, as the condensed QP's cost takes them.
        self._q_T, self._r_T = np.tile(self._q, T), np.tile(self._r, T)
        self._R_T = np.diag(self._r_T)
        # The descent envelope: every applied state can still be stopped above the floor by the
        # braking law (height >= `stopping_height`), whichever branch comes next. The QP keeps
        # its linear bound z + tau v_z >= floor + margin, which implies it for every descent
        # within the speed bound: tau |v| >= v^2 / 2 climb + |v| hold while |v| <= v_max.
        self._vz = dynamics.velocity_index.start + 2
        self._climb = dynamics.brake_climb_accel
        self._descent_tau = -dynamics.x_lb[self._vz] / (2.0 * self._climb) + GUARD_HOLD_S
        # How far the robot can fly by step l: its speed bound per axis, with the rollout's
        # tolerance, along the diagonal.
        speed = dynamics.x_ub[dynamics.velocity_index]
        self._speed = float(np.sqrt(3.0) * np.max(speed) * (1 + _BOUND_TOL))
        # Half a free flight at the speed bound over the horizon [m], for `_stalled`/`_target`.
        self._free_flight = 0.5 * float(np.min(speed)) * mpc.horizon * mpc.dt
        # The terminal set: every state but the position and the heading, at its hover value
        # (zero for the models here), within a tolerance.
        free = set(range(dynamics.position_index.start, dynamics.position_index.stop))
        headings = [k for k, name in enumerate(dynamics.state_names) if name == "psi"]
        self._psi = headings[0] if headings else None
        free |= set(headings)
        self._rest = np.array([k for k in range(nx) if k not in free])
        velocity = set(range(dynamics.velocity_index.start, dynamics.velocity_index.stop))
        self._rest_tol = np.array([_REST_MPS if k in velocity else _REST_RAD for k in self._rest])
        self._qp = DaqpQP()
        self._before_qp, self._after_qp, self._last_resort = _Cost(), _Cost(), _Cost()
        self._committed: Policy | None = None
        self._age = 0  # periods since it was committed
        self._shared: FloatArray | None = None  # the positions of the plan applied last period
        self._hold: dict[float, FloatArray] = {}  # `_hold_gain` by heading

    @property
    def solver_path(self) -> SolverPath:
        """What the run record names this path."""
        return SolverPath.HALFSPACE

    @property
    def constraint(self) -> _ConstraintName:
        """What the audit record names the collision constraint."""
        return _ConstraintName(self.mode.value)

    def _tracking_step(self, step: ca.Function) -> ca.Function:
        """(x_l, u_ff,l, x_plan,l, K_l) -> (x_l+1, u_l), compiled: one step of a policy's
        rollout (`track` maps it over the horizon).

        u_l = clip(u_ff,l + K_l (x_l - x_plan,l)) to the input bounds, then one RK4 step.
        """
        dyn = self.dynamics
        nx, nu = dyn.n_x, dyn.n_u
        x, uff, xp = ca.SX.sym("x", nx), ca.SX.sym("uff", nu), ca.SX.sym("xp", nx)
        K = ca.SX.sym("K", nu, nx)
        lo = ca.DM(np.where(np.isfinite(dyn.u_lb), dyn.u_lb, -1e20))
        hi = ca.DM(np.where(np.isfinite(dyn.u_ub), dyn.u_ub, 1e20))
        u = ca.fmin(ca.fmax(uff + K @ (x - xp), lo), hi)
        return compiled(ca.Function("track", [x, uff, xp, ca.vec(K)], [step(x, u), u]))

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the committed plan and the plan shared last."""
        self._committed, self._age, self._shared = None, 0, None

    def snapshot(self) -> tuple[Policy | None, int, FloatArray | None]:
        """The state that `step` changes: the committed policy, its age, the last shared plan."""
        return self._committed, self._age, self._shared

    def restore(self, state: object) -> None:
        """Continue from a `snapshot` (of this controller or one with the same settings)."""
        self._committed, self._age, self._shared = cast(
            "tuple[Policy | None, int, FloatArray | None]", state
        )

    # ----------------------------------------------------------------- rollouts
    def track(self, x0: FloatArray, policy: Policy) -> Policy:
        """Roll a policy out from x0 through the model; the realised inputs and states."""
        K = policy.gains.transpose(0, 2, 1).reshape(len(policy.gains), -1)  # columns of each K_l
        # Compiled: a diverging rollout gives inf or NaN states, and no NumPy warning.
        states, inputs = self._track(x0, policy.inputs.T, policy.states[:-1].T, K.T)
        return Policy(inputs.T, np.concatenate([x0[None], states.T]), policy.gains)

    def brake_rollout(
        self, x0: FloatArray, velocity: FloatArray | None = None, gain: float | None = None
    ) -> Policy:
        """The braking law in closed loop from x0 (no gains: it is its own feedback); with
        `velocity` [m/s], (3,), and `gain` [1/s], the same velocity loop towards that velocity
        instead of rest, at that horizontal gain."""
        states, inputs = [np.asarray(x0, float)], []
        target = np.zeros(3) if velocity is None else np.asarray(velocity, float)
        for _ in range(self.config.horizon):
            x = states[-1]
            inputs.append(
                self.dynamics.velocity_input(x, target, floor_z=self._floor, gain=gain)
                if np.isfinite(x).all()
                else self._hover
            )
            with np.errstate(over="ignore", invalid="ignore"):
                states.append(self._step(x, inputs[-1])[0].ravel())
        T, nu, nx = self.config.horizon, self.dynamics.n_u, self.dynamics.n_x
        return Policy(np.array(inputs), np.array(states), np.zeros((T, nu, nx)))

    def _continued(self, x0: FloatArray) -> Policy:
        """The committed policy continued from x0; after its end it hovers at its last position.

        A committed plan ends near rest, so holding its end at rest is the plan's own
        continuation, as long as it takes: the plan the neighbours planned around never runs out.
        """
        if self._committed is None:
            return self.brake_rollout(x0)
        c, T, dyn = self._committed, self.config.horizon, self.dynamics
        a = min(self._age, T)
        end = c.states[T]
        rest = dyn.hover_state(end[dyn.position_index], dyn.yaw(end))
        inputs, states, gains = (np.empty_like(p) for p in (c.inputs, c.states, c.gains))
        inputs[: T - a], inputs[T - a :] = c.inputs[a:], self._hover
        states[: T - a], states[T - a :] = c.states[a:T], rest
        gains[: T - a], gains[T - a :] = c.gains[a:], self._hold_gain(rest)
        return self.track(x0, Policy(inputs, states, gains))

    def _hold_gain(self, rest: FloatArray) -> FloatArray:
        """The feedback that holds the robot at rest at `rest`, (n_u, n_x): the first gain of
        the LQR over the horizon along hover there (a plan's own last gain looks one step ahead
        only, and does not hold it)."""
        # Hover is the same everywhere but for the heading: one gain per 0.01 rad of it, taken
        # modulo a turn (the heading is not wrapped in the state), so at most 629 of them.
        key = round(float(self.dynamics.yaw(rest)) % (2 * np.pi), 2)
        if key not in self._hold:
            T = self.config.horizon
            at = self.dynamics.hover_state(np.zeros(3), key)
            hover = Policy(
                np.tile(self._hover, (T, 1)), np.tile(at, (T + 1, 1)), np.zeros((T, 1, 1))
            )
            self._hold[key] = self._lqr(self._linearisation(hover))[0]
        return self._hold[key]

    # ----------------------------------------------------------------- solve
    def step(self, problem: PeriodProblem) -> ControlResult:
        """One period: continue the committed policy, plan within the time budget, commit.

        `problem.neighbours[j].plan` (when given) is the side of neighbour j's reciprocal
        half-spaces; `problem.theta` is one number or one per step l = 1..T, (T,).
        """
        start = time.perf_counter()
        neighbours = problem.neighbours
        if self.n_neighbours is not None and len(neighbours) != self.n_neighbours:
            raise ValueError(f"expected {self.n_neighbours} neighbours, got {len(neighbours)}")
        x0 = np.asarray(problem.x0, float)
        if self._committed is not None:
            self._age += 1
        has_plan = self._committed is not None
        reference = self._continued(x0) if has_plan else self.brake_rollout(x0)
        if not np.isfinite(reference.states).all():
            reference, has_plan = self.brake_rollout(x0), False
        # The period is planned from the very vectors the record keeps (not from the objects):
        # arrays unpacked from them sum in the same order, so `replay` repeats it bit for bit.
        data = self._problem(
            x0,
            problem.goal_state,
            problem.theta,
            problem.alpha,
            problem.d_min,
            list(neighbours),
            reference,
        ).pack()
        guess = np.concatenate([[float(has_plan)], _pack_policy(reference)])
        budget = self.config.time_budget_s
        result, commit = self._plan(
            data, guess, start + budget, self.config.fallback_share * budget
        )
        if commit is not _KEEP:
            # `_KEEP` is a bare object(), which mypy cannot narrow away: what is left is a policy
            # or None.
            self._committed, self._age = cast("Policy | None", commit), 0
        self._shared = result.states[:, self.dynamics.position_index].copy()
        return dataclasses.replace(result, solve_time_s=time.perf_counter() - start)

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """Plan recorded period `step` again (see `Controller.replay`; `replan`)."""
        params, guess = audit["params"][step], audit["initial_guess"][step]
        return self.replan(params[~np.isnan(params)], guess[~np.isnan(guess)])

    def replan(self, params: FloatArray, initial_guess: FloatArray) -> ControlResult:
        """Plan again from a recorded period (`SolveRecord.params`, `.initial_guess`).

        Without a time budget: a period the budget cut short plans more candidates here.
        """
        start = time.perf_counter()
        result, _ = self._plan(np.asarray(params), np.asarray(initial_guess), np.inf)
        return dataclasses.replace(result, solve_time_s=time.perf_counter() - start)

    def _kept(self, problem: HalfspaceProblem) -> tuple[int, ...] | None:
        """Whose data the agent's record keeps in full: every neighbour's (None) while they are
        no more than the cap, so that the record of a small fleet covers far ones too; beyond
        it the near ones' only, so that a swarm's record stays bounded."""
        if len(problem.near_index) + len(problem.far) <= self.solver_config.max_neighbours:
            return None
        return tuple(int(j) for j in problem.near_index)

    def _problem(
        self,
        x0: FloatArray,
        goal: FloatArray,
        theta: float | FloatArray,
        alpha: float,
        d_min: float,
        neighbours: list[NeighbourForecast],
        reference: Policy,
    ) -> HalfspaceProblem:
        """The period's data: near neighbours in full, far ones by bounds, the reciprocal sides."""
        T, dt = self.config.horizon, self.config.dt
        pos = self.dynamics.position_index
        given = [*neighbours, *self.obstacles]
        speed = max(self._speed, float(np.linalg.norm(x0[self.dynamics.velocity_index])))
        reach = cast(FloatArray, speed * dt * np.arange(1, T + 1))
        split = split_neighbours(
            given,
            reference.states[1:, pos],
            x0[pos],
            reach,
            theta,
            alpha,
            d_min,
            self.mode,
            self.solver_config.max_neighbours,
        )
        near = tuple(given[j] for j in split.near)
        own_plan, own_half = None, np.zeros(3)
        paired = []
        if self.reciprocal is not None:
            if self.reciprocal == "plans" and self._shared is not None:
                rows = np.minimum(np.arange(2, T + 2), len(self._shared) - 1)
                own_plan = self._shared[rows]
            else:
                own_plan = np.tile(x0[pos], (T, 1))
            # __init__ refuses a `reciprocal` basis without `own_size`: it is set here.
            assert self.own_size is not None
            own_half = aligned_half(yaw_matrix(self.dynamics.yaw(x0)), self.own_size / 2)
            paired = [j for j, f in enumerate(given) if f.plan is not None]
        return HalfspaceProblem(
            x0,
            np.asarray(goal, float),
            float(theta) if np.ndim(theta) == 0 else np.asarray(theta, float).reshape(T),
            float(alpha),
            float(d_min),
            near,
            own_plan,
            own_half,
            np.array([given[j].plan for j in paired]).reshape(len(paired), T, 3),
            np.array(
                [
                    aligned_half(frame.rotation, frame.half)
                    # split_neighbours raised for a neighbour without a box frame: none is None.
                    for frame in (cast(BoxFrame, given[j].frame) for j in paired)
                ]
            ).reshape(len(paired), 3),
            np.asarray(paired, float),
            split.far,
            np.asarray(split.near, float),
        )

    def _plan(
        self, data: FloatArray, guess: FloatArray, deadline: float, reserve_s: float = 0.0
    ) -> tuple[ControlResult, Policy | None | object]:
        """The candidates, the choice and the fallback chain of one period, from recorded data.

        Args:
            data: `HalfspaceProblem.pack()` of the period.
            guess: 1.0 if the reference continues a committed plan (else it brakes), then
                `_pack_policy` of the reference.
            deadline: `time.perf_counter()` value after which nothing that takes time starts.
            reserve_s: The end of the budget kept for the fallback chain [s]: no candidate
                starts after deadline - reserve_s, so that a period the candidates use up still
                has time for a braking QP (`mpc.fallback_share`).

        Returns:
            The result, and what to commit: a policy, None (the braking law) or `_KEEP`.
        """
        T, dyn = self.config.horizon, self.dynamics
        for stage in (self._before_qp, self._after_qp):  # they decide whether a QP starts
            stage.idle()
        problem = HalfspaceProblem.unpack(data, dyn.n_x, T)
        has_plan = bool(guess[0])
        reference = _unpack_policy(guess[1:], T, dyn.n_x, dyn.n_u)
        period = self._period(problem, reference, deadline - reserve_s)
        failures = period.failures
        lin, gains = self._model_along(reference, failures)
        best, qps, cut = self._ways(period, lin, gains, None)
        speed = np.linalg.norm(problem.x0[dyn.velocity_index])
        if best is None and not cut and speed < _GENTLE_MPS:
            reach = _GENTLE_REACH * self._free_flight
            gentle, n, cut = self._ways(period, lin, gains, reach)
            qps += n
            if gentle is not None:
                best = dataclasses.replace(gentle, name=f"gentle-{gentle.name}")
        commit: Policy | None | object = _KEEP
        if best is not None:
            applied, status, text, checks = (
                best.policy,
                SolveStatus.OK,
                f"certified:{best.name}",
                best.checks,
            )
            commit = best.policy
        else:
            # The fallback has the whole budget: the reserve is its time.
            whole = dataclasses.replace(period, deadline=deadline)
            fallback = self._fallback(whole, has_plan, lin, gains)
            applied, status, text, checks, commit = fallback.branch
            qps += fallback.qps
            cut |= fallback.cut
        cut |= "budget:row_rounds" in failures
        result = ControlResult(
            command=applied.inputs[0].copy(),
            states=applied.states,
            inputs=applied.inputs,
            status=status,
            solver_status=text + (" (time budget)" if cut else ""),
            solve_time_s=0.0,
            iterations=sum(period.qp_iterations),
            max_violation=max(-checks.min_slack, 0.0),
            record=SolveRecord(data, guess, applied.inputs.ravel()),
            active_neighbours=tuple(int(j) for j in problem.near_index),
            full_neighbours=self._kept(problem),
            certified=checks.certified and checks.bounds,
            # The braking law is its own feedback (its plan's gains are zero): say so.
            gains=None if commit is None else applied.gains,
            failures=dict(failures),
            budget_cut=cut,
            qp_time_max_s=max(period.qp_seconds, default=0.0),
            qps=qps,
        )
        return result, commit

    def _ways(
        self,
        period: _Period,
        lin: _Linearisation | None,
        gains: FloatArray | None,
        reach: float | None,
    ) -> tuple[_Candidate | None, int, bool]:
        """The ways round (`_CANDIDATES`) towards `_target` at `reach` [m] (None: its
        default), and the choice among them; (the chosen or None, QPs, whether the budget cut
        them short)."""
        found: list[_Candidate] = []
        qps, cut = 0, False
        for name in _CANDIDATES if lin is not None else ():
            # Another way round only while none is settled: the committed way failed or is
            # blocked, and (keeping right) the right way was not accepted.
            settled = [c for c in found if c.accepted and not (c.name == "committed" and c.blocked)]
            if name != "committed" and settled:
                break
            if self._no_time(period):
                cut = True
                break
            candidate, n = self._candidate(name, period, lin, gains, reach)
            qps += n
            if candidate is not None:
                found.append(candidate)
        return self._choose(found), qps, cut

    def _fallback(
        self,
        period: _Period,
        has_plan: bool,
        lin: _Linearisation | None,
        gains: FloatArray | None,
    ) -> _Fallback:
        """The fallback chain (module docstring), the first branch whose checks pass.

        Without a committed plan (the first period, or after the braking law) the reference is
        the braking law continued, which is what this robot shared last: it is applied again if
        it is accepted outright, and otherwise the braking QPs come first.
        """
        dyn, reference, x0 = self.dynamics, period.reference, period.problem.x0
        continued = self._checks(reference, period)
        if has_plan:
            shifted = (
                reference,
                SolveStatus.FALLBACK_SHIFTED,
                "fallback:shifted",
                continued,
                _KEEP,
            )
            committed = (
                reference,
                SolveStatus.FALLBACK_SHIFTED,
                "fallback:committed",
                continued,
                _KEEP,
            )
        else:  # the braking law, continued: applied only while it is accepted outright
            law_branch = (
                reference,
                SolveStatus.FALLBACK_BRAKE,
                "fallback:brake-input",
                continued,
                None,
            )
            shifted, committed = law_branch, None
        if continued.accepted:
            return _Fallback(shifted, 0, False)
        hold = dyn.hover_state(x0[dyn.position_index], dyn.yaw(x0))
        qps, cut = 0, False
        # The braking QPs leave the time the last resort takes (the braking law, checked).
        braking = dataclasses.replace(period, deadline=period.deadline - self._last_resort.seconds)
        # The braking QP with the reciprocal rows hard, then (before the last choice) with
        # them soft too, which stays feasible where the robot can still keep the floor,
        # the bounds and the terminal set: as far inside its neighbours' sides as it must.
        last: list[_Branch] = []
        for soft_rows, text in ((False, "fallback:brake"), (True, "fallback:brake-soft")):
            if soft_rows and committed is not None and continued.safe:
                return _Fallback(committed, qps, cut)
            stop, n, late = self._braking_plan(braking, hold, lin, gains, soft_rows)
            qps, cut = qps + n, cut or late
            if stop is None:
                continue
            branch = (stop.policy, SolveStatus.FALLBACK_BRAKE, text, stop.checks, stop.policy)
            if not soft_rows or stop.checks.obstacles_clear:
                return _Fallback(branch, qps, cut)
            last.append(branch)
        started = time.perf_counter()
        law = self.brake_rollout(x0)
        law_checks = self._checks(law, period)
        self._last_resort.add(time.perf_counter() - started)
        last.append((law, SolveStatus.FALLBACK_BRAKE, "fallback:brake-input", law_checks, None))
        if committed is not None:
            kept = (reference, SolveStatus.FALLBACK_SHIFTED, "fallback:committed-last")
            last.append((*kept, continued, _KEEP))
        inside = not law_checks.obstacles_clear and np.isfinite(law.states).all()
        if inside and np.any(period.static):
            escape = self._escape_rollout(period, law_checks)
            escape_checks = self._checks(escape, period)
            last.append(
                (escape, SolveStatus.FALLBACK_BRAKE, "fallback:escape-input", escape_checks, None)
            )
        # The least bad of what is left, in that order: the bounds first, then the least far
        # inside a static obstacle's margin (the robots move, and keep to their sides; an
        # obstacle never does). The braking law ignores the obstacles: a robot it would carry
        # into one's margin keeps its committed plan, which was certified against them, if that
        # comes less far in, or else backs off the obstacle (the escape law).
        best = max(last, key=lambda b: (b[3].bounds, -b[3].obstacle_shortfall))
        return _Fallback(best, qps, cut)

    def _escape_rollout(self, period: _Period, law: _Checks) -> Policy:
        """The braking law's velocity loop, at _ESCAPE_GAIN, towards _ESCAPE_MPS away from the
        static obstacle whose margin the law's plan comes deepest into (along the normal through
        the closest point of its shape to where the robot is): it brakes harder towards the
        obstacle than the law, which ignores it, and then backs off."""
        x0, pos = period.problem.x0, self.dynamics.position_index
        near = np.flatnonzero(period.static)
        worst = near[np.argmin(law.certificate.slack[near].min(axis=1))]
        T = self.config.horizon
        away = period.inflated.directions(np.tile(x0[pos], (T, 1)))[worst, 0]
        return self.brake_rollout(x0, _ESCAPE_MPS * away, _ESCAPE_GAIN)

    def _braking_plan(
        self,
        period: _Period,
        hold: FloatArray,
        lin: _Linearisation | None,
        gains: FloatArray | None,
        soft_rows: bool,
    ) -> tuple[_Candidate | None, int, bool]:
        """The braking QP, linearised along its rollout again while that fails its checks (up
        to `_SQP_STEPS` times); (the plan or None, QPs, whether the budget cut it short)."""
        pos, reference = self.dynamics.position_index, period.reference
        along, qps = reference, 0
        for attempt in range(1 + _SQP_STEPS):
            if lin is None or gains is None:  # `_model_along` gives both or neither
                return None, qps, False
            if self._no_time(period):
                return None, qps, True
            normals = period.inflated.directions(along.states[1:, pos])
            stop = self._solve(
                "brake",
                period,
                hold,
                along,
                lin,
                gains,
                normals,
                None,
                levels=_LAST_BRAKE_LEVELS if soft_rows else _BRAKE_LEVELS,
            )
            qps += 1
            if stop is None:
                return None, qps, False
            if stop.checks.bounds if soft_rows else stop.checks.braking:
                return stop, qps, False
            kind = "brake-soft" if soft_rows else "brake"
            period.failures[f"{kind}_qp_unsafe"] += 1
            # Linearise again only for a QP that will run: the last attempt's, or one after
            # the deadline, would only add to the overrun (a few ms, in the last resort's time).
            if attempt == _SQP_STEPS:
                break
            if self._no_time(period):
                return None, qps, True
            along = stop.policy
            lin, gains = self._model_along(along, period.failures)
        return None, qps, False

    def _period(self, problem: HalfspaceProblem, reference: Policy, deadline: float) -> _Period:
        """The inflated shapes and the reciprocal rows of a period (relaxed to the reference)."""
        T, pos = self.config.horizon, self.dynamics.position_index
        inflated = InflatedForecasts.from_forecasts(
            list(problem.neighbours), problem.theta, problem.alpha, problem.d_min, self.mode, T
        )
        normals, offsets = np.zeros((0, T, 3)), np.zeros((0, T))
        if problem.own_plan is not None and len(problem.pair_index):
            normals, offsets, shortfall = reciprocal_halfspaces(
                problem.own_plan,
                problem.own_half,
                problem.pair_plans,
                problem.pair_halves,
                problem.d_min,
            )
            reached = np.einsum("rtk,tk->rt", normals, reference.states[1:, pos])
            # Where the reference (the committed plan, rolled out from where the robot is)
            # falls short of its own side by a tracking error, keep it no worse than that;
            # and where the plans were closer than G, give back this robot's half of it.
            held, ramp = np.minimum(offsets, reached), restored(T)[None]
            if self.reciprocal == "positions":
                # Planes from present positions move with both robots, so the committed plan,
                # made against the last one, may be far across this one: get back to this
                # side by the middle of the horizon. Held where it is, two robots both on their
                # committed plans flew into each other (a decentralized 32-robot circle).
                held += ramp * (offsets - held)
            offsets = held + ramp * shortfall
        paired = _member(problem.near_index, problem.pair_index)
        far_paired = _member(problem.far.index, problem.pair_index)
        # The obstacles are the last of the neighbours given (`_problem`), near or far.
        first_static = len(problem.near_index) + len(problem.far.index) - len(self.obstacles)
        return _Period(
            problem,
            reference,
            inflated,
            normals,
            offsets,
            paired,
            far_paired,
            np.asarray(problem.near_index) >= first_static,
            np.asarray(problem.far.index) >= first_static,
            Counter(),
            deadline,
        )

    def _model_along(
        self, reference: Policy, failures: Counter[str]
    ) -> tuple[_Linearisation, FloatArray] | tuple[None, None]:
        """Linearisation and LQR gains along the reference, or (None, None) if they diverge."""
        # Both compiled: a diverging reference or a singular recursion shows as non-finite
        # numbers (the compiled solve does not raise), and no NumPy warning.
        lin = self._linearisation(reference)
        if not all(np.isfinite(m).all() for m in lin):
            failures["linearisation"] += 1
            return None, None
        gains = self._lqr(lin)
        if not np.isfinite(gains).all():
            failures["lqr"] += 1
            return None, None
        return lin, gains

    def _checks(
        self,
        policy: Policy,
        period: _Period,
        normals: FloatArray | None = None,
        offsets: FloatArray | None = None,
    ) -> _Checks:
        """Check an applied plan: the paper's constraint (near and far), the reciprocal
        half-spaces, the floor and the state bounds (`offsets`: those of `normals`, if known)."""
        pos, tol = self.dynamics.position_index, self.solver_config.feasibility_tol
        positions = policy.states[1:, pos]
        if not np.isfinite(policy.states).all():
            period.failures["rollout"] += 1
            empty = Certificate(np.full((1, 1), -np.inf), 0, tol)
            return _Checks(empty, -np.inf, -np.inf, -np.inf, -np.inf, -np.inf, False, tol, tol)
        certificate = certify(positions, period.inflated, normals, tol, period.deadline, offsets)
        if certificate.exact_failed:
            period.failures["exact_unsolved"] += certificate.exact_failed
        if certificate.exact_skipped:
            period.failures["exact_skipped"] += certificate.exact_skipped
        far = period.problem.far
        bounds = far.slack(positions)
        far_slack = float(bounds.min()) if bounds.size else np.inf
        alone = bounds[~period.far_paired]
        unpaired_far = float(alone.min()) if alone.size else np.inf
        if len(period.reciprocal_offsets):
            margins = np.einsum("rtk,tk->rt", period.reciprocal_normals, positions)
            reciprocal = float((margins - period.reciprocal_offsets).min())
        else:
            reciprocal = np.inf
        unpaired_slack = min(_lowest(certificate.slack[~period.paired]), unpaired_far)
        obstacle_slack = min(
            _lowest(certificate.slack[period.static]), _lowest(bounds[period.far_static])
        )
        broken = self._bound_broken(policy.states, period.problem.x0)
        checks = _Checks(
            certificate,
            far_slack,
            reciprocal,
            unpaired_slack,
            unpaired_far,
            obstacle_slack,
            broken is None,
            tol,
            max(tol, self.solver_config.tightening_m),
        )
        if broken is not None:
            period.failures[f"bounds:{broken}"] += 1
        return checks

    def _descent_slack(self, states: FloatArray) -> FloatArray:
        """Height above the floor bound minus the braking law's stopping height [m], (n,)."""
        assert self._floor is not None
        height = states[:, self._z] - self._floor
        return height - stopping_height(states[:, self._vz], self._climb)

    def _bound_broken(self, states: FloatArray, x0: FloatArray) -> str | None:
        """The first state whose bound the plan breaks at steps 1..T (the floor: "floor", the
        descent envelope: "descent"), or None: within _BOUND_TOL of each bound, never worse than
        x0, the floor and the envelope within 1 mm."""
        if self._floor is not None:
            # Anchored at the floor: a robot already below it (a disturbance) may only rise.
            if (states[1:, self._z] < min(self._floor - _FLOOR_TOL_M, x0[self._z])).any():
                return "floor"
            # A descent the braking law could no longer stop above the floor (a plan that
            # free-falls to pull up late) is refused, anchored the same way.
            descent_now = float(self._descent_slack(x0[None])[0])
            if (self._descent_slack(states[1:]) < min(-_FLOOR_TOL_M, descent_now)).any():
                return "descent"
        xs, now = states[1:, self._bounded], x0[self._bounded]
        broken = (
            (xs > np.maximum(self._checked_ub, now)) | (xs < np.minimum(self._checked_lb, now))
        ).any(axis=0)
        if broken.any():
            name: str = self.dynamics.state_names[self._bounded[int(np.argmax(broken))]]
            return name
        return None

    def _linearisation(self, policy: Policy) -> tuple[FloatArray, FloatArray]:
        """A_l, B_l along a policy's states and inputs, (T, n_x, n_x) and (T, n_x, n_u)."""
        T, nx, nu = self.config.horizon, self.dynamics.n_x, self.dynamics.n_u
        A, B = self._linearise(policy.states[:-1].T, policy.inputs.T)
        A = A.reshape(nx, T, nx).transpose(1, 0, 2)
        B = B.reshape(nx, T, nu).transpose(1, 0, 2)
        return A, B

    def _lqr(self, lin: tuple[FloatArray, FloatArray]) -> FloatArray:
        """Time-varying LQR gains K_l (T, n_u, n_x) of the stage weights along the linearisation:
        the Riccati recursion from P_T = Q + w_T 1 1^T (velocity block) back to l = 0, compiled.

        The terminal weight is added to all nine entries of the velocity block, a cost of
        w_T (vx + vy + vz)^2, softer than the QP's w_T ||v_T||^2 in two of three directions.
        That was a slip, and is now a choice: with w_T on the diagonal (the QP's cost) the
        32-robot circle collided in 2 of 15 runs at the default budget and deadlocked in 1 of 6
        at a 10 s one, where this gain had neither, in 13 and 6 runs (docs/results.md, "The
        LQR's terminal weight").
        """
        A, B = lin
        T, nx, nu = len(A), self.dynamics.n_x, self.dynamics.n_u
        P = np.diag(self._q)
        # Both slices: the whole 3 x 3 block (the docstring says why).
        P[self.dynamics.velocity_index, self.dynamics.velocity_index] += (
            self.config.terminal_velocity_weight
        )
        # Backwards in time: step l of the accumulation is time T-1-l.
        backwards_A = A[::-1].transpose(1, 0, 2).reshape(nx, T * nx)
        backwards_B = B[::-1].transpose(1, 0, 2).reshape(nx, T * nu)
        _, K = self._riccati(P, backwards_A, backwards_B)
        return K.reshape(nu, T, nx).transpose(1, 0, 2)[::-1].copy()

    def _riccati_step(self) -> ca.Function:
        """(P_l+1, A_l, B_l) -> (P_l, K_l) of the LQR recursion, compiled.

        K_l = -(R + B^T P B)^-1 B^T P A, P_l = Q + A^T P (A + B K_l), symmetrised.
        """
        nx, nu = self.dynamics.n_x, self.dynamics.n_u
        P, A, B = ca.SX.sym("P", nx, nx), ca.SX.sym("A", nx, nx), ca.SX.sym("B", nx, nu)
        BP = B.T @ P
        K = -ca.solve(ca.diag(self._r) + BP @ B, BP @ A)
        before = ca.diag(self._q) + A.T @ P @ (A + B @ K)
        return compiled(ca.Function("riccati", [P, A, B], [0.5 * (before + before.T), K]))

    def _guides(
        self, name: str, states: FloatArray, x0: FloatArray, goal: FloatArray
    ) -> FloatArray:
        """Points whose closest points on K fix the normals: the reference, or it pushed aside."""
        positions = states[1:, self.dynamics.position_index]
        if name == "committed":
            return positions
        heading = goal[:3] - x0[:3]
        lateral = np.array([-heading[1], heading[0], 0.0])
        norm = np.linalg.norm(lateral)
        lateral = lateral / norm if norm > 1e-9 else np.array([0.0, 1.0, 0.0])
        side = 1.0 if name == "left" else -1.0
        # The push grows along the horizon: the first steps cannot leave the committed way.
        ramp = np.arange(len(positions))[:, None] / max(len(positions) - 1, 1)
        pushed: FloatArray = positions + side * self.solver_config.guide_offset_m * ramp * lateral
        return pushed

    def _candidate(
        self,
        name: str,
        period: _Period,
        lin: _Linearisation | None,
        gains: FloatArray | None,
        reach: float | None = None,
    ) -> tuple[_Candidate | None, int]:
        """One QP, then up to `_SQP_STEPS` more, each linearised along the last rollout, while
        the rollout is not accepted; (the accepted candidate or None, QPs). The QP pulls
        towards `_target` at `reach`.

        A side candidate whose normals cannot be met (the way round is out of reach within the
        horizon) is tried again with the committed normals: it then slides along the
        neighbour's face towards the side, which a later period can turn round.
        """
        if lin is None or gains is None:  # `_plan` asks for candidates only with a linearisation
            return None, 0
        pos = self.dynamics.position_index
        problem, reference, inflated = period.problem, period.reference, period.inflated
        guides = self._guides(name, reference.states, problem.x0, problem.goal)
        pull = None if name == "committed" else guides
        normals = inflated.directions(guides)
        target = self._target(problem.x0, problem.goal, reach)
        found = self._solve(name, period, target, reference, lin, gains, normals, pull)
        qps = 1
        if found is None and pull is not None and len(inflated):
            if self._no_time(period):
                return None, qps
            normals = inflated.directions(reference.states[1:, pos])
            found = self._solve(name, period, target, reference, lin, gains, normals, pull)
            qps += 1
        for _ in range(_SQP_STEPS):
            if found is None or found.accepted or self._no_time(period):
                break
            along = found.policy
            lin, gains = self._model_along(along, period.failures)
            if lin is None or gains is None:
                return None, qps
            normals = inflated.directions(along.states[1:, pos])
            found = self._solve(
                name, period, target, along, lin, gains, normals, pull, found.missed
            )
            qps += 1
        if found is not None and not found.accepted:
            period.failures[f"rejected:{found.rejection}"] += 1
            found = None
        return found, qps

    def _no_time(self, period: _Period) -> bool:
        """Whether a QP started now would end the period later than its deadline plus the
        QP itself: too little time left for its set-up and its rollout and checks."""
        needed = self._before_qp.seconds + self._after_qp.seconds
        return time.perf_counter() + needed >= period.deadline

    def _solve(
        self,
        name: str,
        period: _Period,
        goal: FloatArray,
        reference: Policy,
        lin: _Linearisation,
        gains: FloatArray,
        normals: FloatArray,
        pull: FloatArray | None,
        force: BoolArray | None = None,
        levels: dict[str, int] = _HARD_LEVELS,
    ) -> _Candidate | None:
        """Condense, solve the QP, roll its solution out with feedback and check it.

        Half-spaces are generated lazily: one enters the QP only where the reference comes
        near it (`_ROW_BAND_M`), or where `force` (a previous rollout's violations, (J, T))
        says so. The certificate checks every neighbour and step all the same, so a row left
        out can only cost a QP, never safety.

        `pull` (T, 3), when given, adds position_weight * ||z_l - pull_l||^2 to the QP's cost
        (a side candidate's way round); candidates are compared without it. `levels` gives the
        priority level of each family of half-spaces (0: hard): the braking plans' soft rows
        (`_BRAKE_LEVELS`: as little inside the other robots' shapes as it can be).
        """
        entered = time.perf_counter()
        dyn, cfg, sc = self.dynamics, self.config, self.solver_config
        T, nu = cfg.horizon, dyn.n_u
        x0, inflated = period.problem.x0, period.inflated
        ref_x, ref_u = reference.states, reference.inputs
        with np.errstate(over="ignore", invalid="ignore"):
            G = _condense(*lin)
        vel, pos = dyn.velocity_index, dyn.position_index
        # Cost 1/2 du^T H du + g^T du: the stage cost plus the terminal velocity penalty.
        flat = G.reshape(-1, T * nu)
        qG = self._q_T[:, None] * flat
        Gv = G[-1, vel]
        w_T = cfg.terminal_velocity_weight
        r = self._r_T
        with np.errstate(over="ignore", invalid="ignore"):
            H = 2.0 * (flat.T @ qG + self._R_T + w_T * Gv.T @ Gv)
            g = 2.0 * (
                qG.T @ (ref_x[1:] - goal).ravel()
                + r * (ref_u - self._hover).ravel()
                + w_T * Gv.T @ ref_x[-1, vel]
            )
        if pull is not None:
            Gp = G[:, pos].reshape(-1, T * nu)
            H += 2.0 * cfg.position_weight * Gp.T @ Gp
            g += 2.0 * cfg.position_weight * Gp.T @ (ref_x[1:, pos] - pull).ravel()
        if not (np.isfinite(H).all() and np.isfinite(g).all()):
            period.failures["qp_data"] += 1
            return None
        # State bounds, relaxed to contain the reference (du = 0 always meets them).
        lo, hi = self._qp_lb, self._x_ub[self._bounded]
        xb = ref_x[1:, self._bounded]
        # The terminal set: hovering at step T (at rest and level, the heading free; rows of
        # the QP), so that every committed plan stops within the horizon and, held there,
        # stays a plan the neighbours can plan around for as long as it takes.
        end = ref_x[-1, self._rest]
        parts = [
            (G[:, self._bounded].reshape(-1, T * nu), np.minimum(lo - xb, 0.0).ravel(),
             np.maximum(hi - xb, 0.0).ravel()),
            (G[-1, self._rest], -self._rest_tol - end, self._rest_tol - end),
        ]  # fmt: skip
        if self._floor is not None:
            # The descent envelope's linear bound, relaxed like the others.
            tau = self._descent_tau
            reached = ref_x[1:, self._z] + tau * ref_x[1:, self._vz]
            parts.append(
                (
                    G[:, self._z] + tau * G[:, self._vz],
                    np.minimum(self._floor + _FLOOR_MARGIN_M - reached, 0.0),
                    np.full(T, np.inf),
                )
            )
        bound_rows = np.concatenate([rows for rows, _, _ in parts])
        bound_lo = np.concatenate([low for _, low, _ in parts])
        bound_hi = np.concatenate([high for _, _, high in parts])
        Gz = G[:, pos]
        # Half-space rows n^T dz_l >= need (dz = the QP's change of the positions): the
        # reciprocal ones, then the paper's, at their priority levels (`_BRAKE_LEVELS`).
        families: list[tuple[FloatArray, FloatArray, BoolArray | None, int]] = []
        # (normals, need, forced rows, the priority level of its rows; 0: hard)
        if len(period.reciprocal_offsets):
            gap = np.einsum("rtk,tk->rt", period.reciprocal_normals, ref_x[1:, pos])
            need = period.reciprocal_offsets + sc.tightening_m - gap
            # Not relaxed: a reference at its side's limit moves the tightening off it, so that
            # the rollout (checked to within the tightening) never eats into the neighbour's.
            families.append((period.reciprocal_normals, need, None, levels["reciprocal"]))
        offsets = None
        if len(inflated):
            gap = np.einsum("jtk,tk->jt", normals, ref_x[1:, pos])
            offsets = inflated.halfspace_offsets(normals)
            need = _relaxed(offsets + sc.tightening_m - gap, sc.tightening_m)
            if levels["robots"] == levels["obstacles"]:
                families.append((normals, need, force, levels["robots"]))
            else:
                for keep, kind in ((~period.static, "robots"), (period.static, "obstacles")):
                    if np.any(keep):
                        forced = None if force is None else force[keep]
                        families.append((normals[keep], need[keep], forced, levels[kind]))
        # A row enters where the reference comes near it (or `force` says so), and then
        # wherever the QP's own prediction breaks it: rows are added until it breaks none.
        masks = [
            (need > -_ROW_BAND_M) | (False if forced is None else forced)
            for _, need, forced, _ in families
        ]
        lbx, ubx = (dyn.u_lb - ref_u).ravel(), (dyn.u_ub - ref_u).ravel()
        du = None
        for round_ in range(_ROW_ROUNDS):
            # The QP may not run past the deadline by more than a millisecond, and leaves the
            # time its rollout and checks take; a further round of rows starts only if there
            # is time for it (the checks catch a row it would have added).
            left = period.deadline - time.perf_counter() - self._after_qp.seconds
            if round_ > 0 and left <= 0:
                period.failures["budget:row_rounds"] += 1
                break
            picked = [np.nonzero(mask) for mask in masks]
            rows = [bound_rows] + [
                np.einsum("ck,cka->ca", n[j, t], Gz[t])
                for (n, *_), (j, t) in zip(families, picked, strict=True)
            ]
            lows = [bound_lo] + [
                need[j, t] for (_, need, *_), (j, t) in zip(families, picked, strict=True)
            ]
            highs = [bound_hi] + [np.full(j.size, np.inf) for j, _ in picked]
            A, lba, uba = np.concatenate(rows), np.concatenate(lows), np.concatenate(highs)
            priority = np.concatenate(
                [np.zeros(bound_rows.shape[0], int)]
                + [
                    np.full(j.size, level)
                    for (*_, level), (j, _) in zip(families, picked, strict=True)
                ]
            )
            started = time.perf_counter()
            if round_ == 0:
                self._before_qp.add(started - entered)
            solution = self._qp.solve(
                H,
                g,
                A,
                lba,
                uba,
                lbx,
                ubx,
                priority if priority.any() else None,
                max(left, 1e-3) if np.isfinite(left) else None,
            )
            period.qp_seconds.append(time.perf_counter() - started)
            period.qp_iterations.append(self._qp.last_iterations)
            if solution is None or not np.isfinite(solution).all():
                # By DAQP's reason ("qp:infeasible", "qp:iteration_limit", ...).
                why = "not finite" if solution is not None else self._qp.last_failure
                period.failures[f"qp:{why or 'failed'}"] += 1
                return None
            if self._qp.last_partial:  # the braking QP's later levels left as they were
                period.failures["qp:partial_accepted"] += 1
            du = solution[: T * nu]
            moved = Gz @ du  # (T, 3)
            added = False
            for k, (n, need, _, level) in enumerate(families):
                if level > 0:
                    continue  # soft rows: a violation is the plan's choice, not a missing row
                broken = ~masks[k] & (np.einsum("jtk,tk->jt", n, moved) < need - sc.feasibility_tol)
                if broken.any():
                    masks[k] = masks[k] | broken
                    added = True
            if not added:
                break
        else:
            period.failures["qp_rows"] += 1
        solved = time.perf_counter()
        # The first round (round_ == 0) never breaks before setting du, and returns if its QP
        # fails: after the loop (_ROW_ROUNDS >= 1 rounds) du is set.
        assert du is not None
        planned = np.concatenate([x0[None], ref_x[1:] + G @ du])
        policy = self.track(x0, Policy(ref_u + du.reshape(T, nu), planned, gains))
        checks = self._checks(policy, period, normals, offsets)
        held = any(  # `moved`: the last QP's, of this du
            bool(((np.einsum("jtk,tk->jt", n, moved) - need)[mask] < _BLOCKED_M).any())
            for (n, need, *_), mask in zip(families, masks, strict=True)
        )
        blocked = held and self._stalled(x0, policy.states[-1], period.problem.goal)
        missed = checks.certificate.slack < -sc.feasibility_tol
        cost = self._cost(policy, goal) if np.isfinite(policy.states).all() else np.inf
        at_rest = bool(
            np.all(np.abs(policy.states[-1, self._rest]) <= _REST_SLACK * self._rest_tol)
        )
        self._after_qp.add(time.perf_counter() - solved)
        return _Candidate(name, policy, cost, checks, blocked, missed, at_rest)

    def _target(self, x0: FloatArray, goal: FloatArray, reach: float | None = None) -> FloatArray:
        """The goal the QP pulls towards, no farther than `reach` [m] (None: as below).

        - Its heading is the goal's turned by whole turns to within pi of the robot's: the
          heading is not wrapped in the state, and a robot whose dodges had turned it by
          7.6 rad was pulled through more than a full turn, whose plans tilted past the bounds
          and were rejected period after period (it hovered 11 m from its goal for 50 s in a
          32-robot circle).
        - Its position is the goal's, or, farther than twice the flight at the speed bound
          over the horizon (8 m at 2 m/s and T = 20), the point that far along the way: a goal
          far out pulls every step hard, which a plan that must end at rest can only follow
          by tilting far, where the linearisation is poor and rollouts get rejected.
        """
        target = np.array(goal, float)
        if self._psi is not None:
            turn = target[self._psi] - x0[self._psi]
            target[self._psi] = x0[self._psi] + (turn + np.pi) % (2 * np.pi) - np.pi
        pos = self.dynamics.position_index
        gap = goal[pos] - x0[pos]
        distance = float(np.linalg.norm(gap))
        reach = 4.0 * self._free_flight if reach is None else reach
        if distance > reach:
            target[pos] = x0[pos] + gap * (reach / distance)
        return target

    def _stalled(self, x0: FloatArray, end: FloatArray, goal: FloatArray) -> bool:
        """Whether a plan that ends at `end` gets less far towards the goal than half a free
        flight at the speed bound over the horizon would (and the goal is not at hand)."""
        pos = self.dynamics.position_index
        # np.linalg.norm of a vector: an np.float64, a float.
        start = cast(float, np.linalg.norm(x0[pos] - goal[pos]))
        finish = np.linalg.norm(end[pos] - goal[pos])
        free = min(start, self._free_flight)
        return bool(start > _AT_GOAL_M and start - finish < free)

    def _cost(self, policy: Policy, goal: FloatArray) -> float:
        """The QP's objective evaluated on a nonlinear rollout, plus any bound excess."""
        dyn, states = self.dynamics, policy.states
        err = states[1:] - goal
        dev = policy.inputs - self._hover
        v_T = states[-1, dyn.velocity_index]
        excess = np.maximum(np.maximum(states[1:] - self._x_ub, self._x_lb - states[1:]), 0.0)
        return float(
            np.sum(err * self._q * err)
            + np.sum(dev * self._r * dev)
            + self.config.terminal_velocity_weight * np.sum(v_T**2)
            + self.config.state_bound_penalty * excess.sum()
        )

    @staticmethod
    def _choose(found: list[_Candidate]) -> _Candidate | None:
        """The cheapest accepted candidate; when the committed way is blocked, keep right.

        A blocked robot passes its neighbours on the right whenever that way is accepted: two
        robots that meet head on then both turn the same way, rather than each waiting for the
        other (a rule of the road, which the cost alone does not give within a short horizon).
        """
        accepted = [c for c in found if c.accepted]
        if not accepted:
            return None
        committed = next((c for c in accepted if c.name == "committed"), None)
        right = next((c for c in accepted if c.name == "right"), None)
        if right is not None and (committed is None or committed.blocked):
            return right
        best = min(accepted, key=lambda c: c.cost)
        if committed is not None and best.cost > (1 - _SWITCH_MARGIN) * committed.cost:
            return committed
        return best


# `_plan`'s "commit nothing new": the committed policy stays, one period older.
_KEEP = object()


def _member(values: FloatArray, among: FloatArray) -> BoolArray:
    """np.isin for the few indices of a period, without its sorting (10x faster at that size)."""
    values, among = np.asarray(values), np.asarray(among)
    member: BoolArray = (
        (values.reshape(-1, 1) == among.reshape(1, -1)).any(axis=1).reshape(values.shape)
    )
    return member


def _lowest(values: FloatArray) -> float:
    """The smallest of the values, inf of none."""
    return float(values.min()) if values.size else np.inf


def _relaxed(need: FloatArray, tightening: float) -> FloatArray:
    """Where the reference already meets a half-space (need <= tightening), du = 0 may keep it
    (untightened): a plan that held at the margin must not become infeasible for the tightening."""
    return np.where(need <= tightening, np.minimum(need, 0.0), need)


def _pack_policy(policy: Policy) -> FloatArray:
    return np.concatenate([policy.inputs.ravel(), policy.states.ravel(), policy.gains.ravel()])


def _unpack_policy(data: FloatArray, T: int, nx: int, nu: int) -> Policy:
    inputs = data[: T * nu].reshape(T, nu)
    states = data[T * nu : T * nu + (T + 1) * nx].reshape(T + 1, nx)
    gains = data[T * nu + (T + 1) * nx :].reshape(T, nu, nx)
    return Policy(inputs, states, gains)


def _condense(A: FloatArray, B: FloatArray) -> FloatArray:
    """G with dx_{l+1} = G[l] du for dx_{l+1} = A_l dx_l + B_l du_l, dx_0 = 0; (T, n_x, T n_u)."""
    T, nx, nu = B.shape
    G = np.zeros((T, nx, T * nu))
    for l in range(T):
        if l:
            G[l] = A[l] @ G[l - 1]
        G[l][:, l * nu : (l + 1) * nu] = B[l]
    return G


@dataclass(frozen=True)
class _ConstraintName:
    name: str
