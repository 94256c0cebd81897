"""The fast solver path: one small convex QP per guidance candidate, every applied plan certified.

Each period (shared DESIGN.md, "The collision constraint as geometry"):

1. The reference is the committed policy (plan plus LQR feedback) continued from the current
   state through the MPC's own model (RK4 at dt), holding its last state after its end.
2. The model is linearised along it once and condensed to a dense QP in the input deviations.
   Each (neighbour, step) gets one half-space n^T z_i >= n^T z_j + h_K(n) + d_min + theta / alpha,
   which any unit n makes a certified inner approximation of the paper's constraint
   (eq. drcvar_final, support R^3; `riskmpc.control.certificate`).
3. A candidate is a choice of normals: through the closest points of K to the reference (the
   committed way round every neighbour), or to the reference pushed sideways to the left or right
   (the other ways round, as in topology-guided MPC). Each is one QP (DAQP, dense). Its
   solution is rolled out through the nonlinear model with LQR feedback towards the QP's own
   prediction, and the rollout is certified. A rollout that fails is re-linearised once, with the
   normals through its own closest points.
4. The cheapest certified rollout is committed. The other ways round are only tried when the
   committed way is blocked (a collision row at its bound) or fails, and no QP starts after the
   time budget.
5. Without a certified candidate, the committed policy, continued, is applied if its rollout
   still passes the certificate against the current predictions; otherwise the robot brakes
   (a QP that stops it with the half-spaces softened, or the model's braking input).

Terminal condition: ||v_T||^2 is penalised heavily, so every committed plan ends near rest; held
at its last state by the feedback, the continued plan stays a dynamically consistent fallback
that the certificate can check period after period (a zero-velocity terminal set, softened so
that the QP is never infeasible for it).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from threadpoolctl import threadpool_limits

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints.base import NeighbourForecast
from riskmpc.control.certificate import Certificate, InflatedForecasts, certify
from riskmpc.control.mpc import ControlResult, SolveRecord, stage_weights
from riskmpc.control.qp import DaqpQP
from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.types import FloatArray, SolveStatus

__all__ = ["HalfspaceController", "Policy"]

# A collision row this close to its bound [m] means the committed way round holds the plan back,
# which is when the other ways round are worth a QP each.
_BLOCKED_M = 0.05
# Another way round must be this much cheaper (relative) to replace the committed one, so that
# the choice does not chatter between periods.
_SWITCH_MARGIN = 0.05
# A half-space enters the QP where the reference is less than this far outside it [m].
_ROW_BAND_M = 1.0
# The braking plan's slacks on the half-spaces: an exact L1 penalty [per m] and a small
# quadratic term that keeps the QP strictly convex.
_SLACK_PENALTY = 1e4
_SLACK_WEIGHT = 1.0
# How far [m] a rollout may dip below the floor bound (or the reference, if lower).
_FLOOR_TOL_M = 0.01
# A rollout may exceed a (relaxed) state bound by this much, relative, before it is refused.
_BOUND_TOL = 0.25
_CANDIDATES = ("committed", "right", "left")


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
class _Candidate:
    """A rolled-out, checked candidate."""

    name: str
    policy: Policy  # its realised inputs and states, with the gains that produced them
    cost: float
    certificate: Certificate
    du: FloatArray  # the QP's solution, (T n_u,)
    blocked: bool  # a collision row of its QP is within _BLOCKED_M of its bound
    missed: FloatArray  # (J, T): the half-spaces its rollout violates
    out_of_bounds: bool  # its rollout leaves the state bounds (relaxed) by more than _BOUND_TOL

    @property
    def accepted(self) -> bool:
        """Certified, and within the state bounds."""
        return self.certificate.certified and not self.out_of_bounds


class HalfspaceController:
    """MPC by certified half-space QPs against a fixed number of neighbours.

    Args:
        dynamics: The robot model (continuous time; RK4 at dt).
        mpc: Horizon, sampling time, weights, terminal weight, time budget.
        solver: QP solver, tightening and guidance settings; its `feasibility_tol` [m] is the
            certificate's tolerance.
        n_neighbours: Neighbours the QP has rows for.
        robust: DR-CVaR (True) or the deterministic baseline (False).
        floor_z: Lowest allowed height z_floor + clearance [m] (a hard bound on z); None: none.
        obstacles: Static boxes, avoided like neighbours with the deterministic constraint
            (their forecasts have no samples: the warm-up rule makes the margin d_min).
    """

    def __init__(
        self,
        dynamics: Dynamics,
        mpc: MPCConfig,
        solver: SolverConfig,
        n_neighbours: int,
        robust: bool = True,
        floor_z: float | None = None,
        obstacles: tuple[NeighbourForecast, ...] = (),
    ) -> None:
        self.dynamics = dynamics
        self.config = mpc
        self.solver_config = solver
        self.n_neighbours = n_neighbours
        self.robust = robust
        # The algebra here is small and dense: BLAS threads only contend with the plant and the
        # other agents (one agent per core is the design), so this process uses one.
        threadpool_limits(1, user_api="blas")
        T, nx, nu = mpc.horizon, dynamics.n_x, dynamics.n_u
        self._step = rk4_step(dynamics, mpc.dt)
        x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
        x_next = self._step(x, u)
        self._linearise = ca.Function(
            "lin", [x, u], [ca.jacobian(x_next, x), ca.jacobian(x_next, u)]
        ).map(T)
        self._track = self._tracking_rollout()
        self._q, self._r = stage_weights(dynamics, mpc)
        self._hover = dynamics.hover_input()
        self.obstacles = tuple(obstacles)
        # The floor is a lower bound on z, checked (unlike the soft state bounds) to a centimetre.
        self._x_lb, self._x_ub = dynamics.x_lb.copy(), dynamics.x_ub.copy()
        z = dynamics.position_index.start + 2
        self._floor = None if floor_z is None else float(floor_z)
        if self._floor is not None:
            self._x_lb[z] = max(self._x_lb[z], self._floor)
        self._bounded = np.flatnonzero(np.isfinite(self._x_lb) | np.isfinite(self._x_ub))
        self._qp = DaqpQP()
        self._committed: Policy | None = None
        self._age = 0  # periods since it was committed

    @property
    def constraint(self):
        """What the audit record names the collision constraint."""
        return _ConstraintName("drcvar" if self.robust else "deterministic")

    def _tracking_rollout(self) -> ca.Function:
        """(x0, u_ff, x_plan, K) over T steps -> (states x_1..T, applied inputs), one CasADi call.

        u_l = clip(u_ff,l + K_l (x_l - x_plan,l)) to the input bounds, then one RK4 step.
        """
        dyn = self.dynamics
        nx, nu = dyn.n_x, dyn.n_u
        x, uff, xp = ca.SX.sym("x", nx), ca.SX.sym("uff", nu), ca.SX.sym("xp", nx)
        K = ca.SX.sym("K", nu, nx)
        lo = ca.DM(np.where(np.isfinite(dyn.u_lb), dyn.u_lb, -1e20))
        hi = ca.DM(np.where(np.isfinite(dyn.u_ub), dyn.u_ub, 1e20))
        u = ca.fmin(ca.fmax(uff + K @ (x - xp), lo), hi)
        one = ca.Function("track", [x, uff, xp, ca.vec(K)], [self._step(x, u), u])
        return one.mapaccum("tracking", self.config.horizon)

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget the committed plan."""
        self._committed, self._age = None, 0

    def snapshot(self) -> tuple[Policy | None, int]:
        """The state that `step` changes: the committed policy and its age [periods]."""
        return self._committed, self._age

    def restore(self, state: tuple[Policy | None, int]) -> None:
        """Continue from a `snapshot` (of this controller or one with the same settings)."""
        self._committed, self._age = state

    # ----------------------------------------------------------------- rollouts
    def track(self, x0: FloatArray, policy: Policy) -> Policy:
        """Roll a policy out from x0 through the model; the realised inputs and states."""
        K = policy.gains.transpose(0, 2, 1).reshape(len(policy.gains), -1)  # columns of each K_l
        states, inputs = self._track(x0, policy.inputs.T, policy.states[:-1].T, K.T)
        states = np.vstack([x0, np.asarray(states).T])
        return Policy(np.asarray(inputs).T, states, policy.gains)

    def brake_rollout(self, x0: FloatArray) -> Policy:
        """The brake controller in closed loop from x0 (no gains: it is its own feedback)."""
        states, inputs = [np.asarray(x0, float)], []
        for _ in range(self.config.horizon):
            inputs.append(self.dynamics.brake_input(states[-1]))
            states.append(np.asarray(self._step(states[-1], inputs[-1])).ravel())
        T, nu, nx = self.config.horizon, self.dynamics.n_u, self.dynamics.n_x
        return Policy(np.array(inputs), np.array(states), np.zeros((T, nu, nx)))

    def _continued(self, x0: FloatArray) -> Policy:
        """The committed policy continued from x0, holding its last state after its end."""
        if self._committed is None or self._age >= self.config.horizon:
            return self.brake_rollout(x0)
        c, a, T = self._committed, self._age, self.config.horizon
        inputs = np.vstack([c.inputs[a:], np.tile(self._hover, (a, 1))])
        states = np.vstack([c.states[a:T], np.tile(c.states[T], (a, 1)), c.states[T]])
        gains = np.concatenate([c.gains[a:], np.repeat(c.gains[-1:], a, 0)])
        return self.track(x0, Policy(inputs, states, gains))

    # ----------------------------------------------------------------- solve
    def step(
        self,
        x0: FloatArray,
        goal_state: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> ControlResult:
        """One period: continue the committed policy, plan within the time budget, commit."""
        start = time.perf_counter()
        if len(neighbours) != self.n_neighbours:
            raise ValueError(f"expected {self.n_neighbours} neighbours, got {len(neighbours)}")
        x0 = np.asarray(x0, float)
        if self._committed is not None:
            self._age += 1
        has_plan = self._committed is not None and self._age < self.config.horizon
        reference = self._continued(x0) if has_plan else self.brake_rollout(x0)
        if not np.all(np.isfinite(reference.states)):
            reference, has_plan = self.brake_rollout(x0), False
        # The period is planned from the very vectors the record keeps (not from the objects):
        # arrays unpacked from them sum in the same order, so `replay` repeats it bit for bit.
        data = _pack_problem(x0, goal_state, theta, alpha, d_min, [*neighbours, *self.obstacles])
        guess = np.concatenate([[float(has_plan)], _pack_policy(reference)])
        result, best = self._plan(data, guess, start + self.config.time_budget_s)
        if best is not None:
            self._committed, self._age = best, 0
        return dataclasses.replace(result, solve_time_s=time.perf_counter() - start)

    def replay(self, params: FloatArray, initial_guess: FloatArray) -> ControlResult:
        """Plan again from a recorded period (`SolveRecord.params`, `.initial_guess`).

        Without a time budget: a period the budget cut short plans more candidates here.
        """
        start = time.perf_counter()
        result, _ = self._plan(np.asarray(params), np.asarray(initial_guess), np.inf)
        return dataclasses.replace(result, solve_time_s=time.perf_counter() - start)

    def _plan(
        self, data: FloatArray, guess: FloatArray, deadline: float
    ) -> tuple[ControlResult, Policy | None]:
        """The candidates, the choice and the fallback chain of one period, from recorded data.

        Args:
            data: `_pack_problem` of the period.
            guess: 1.0 if the reference continues a committed plan (else it brakes), then
                `_pack_policy` of the reference.
            deadline: `time.perf_counter()` value after which no QP starts.

        Returns:
            The result, and the policy to commit (None after a fallback).
        """
        T, dyn = self.config.horizon, self.dynamics
        x0, goal, theta, alpha, d_min, neighbours = _unpack_problem(
            data, dyn.n_x, T, self.n_neighbours + len(self.obstacles)
        )
        has_plan = bool(guess[0])
        reference = _unpack_policy(guess[1:], T, dyn.n_x, dyn.n_u)
        inflated = InflatedForecasts.from_forecasts(neighbours, theta, alpha, d_min, self.robust, T)
        lin = self._linearisation(reference)
        gains = self._lqr(lin)
        found: list[_Candidate] = []
        qps, cut = 0, False
        for name in _CANDIDATES:
            # Another way round only while none is settled: the committed way failed or is
            # blocked, and (keeping right) the right way was not accepted.
            settled = [c for c in found if c.accepted and not (c.name == "committed" and c.blocked)]
            if name != "committed" and settled:
                break
            if time.perf_counter() >= deadline:
                cut = True
                break
            candidate, n = self._candidate(name, x0, goal, reference, lin, gains, inflated)
            qps += n
            if candidate is not None:
                found.append(candidate)
        best = self._choose(found)
        pos, tol = dyn.position_index, self.solver_config.feasibility_tol
        braking_law = False
        if best is not None:
            applied, status, certified = best.policy, SolveStatus.OK, True
            text, slack = f"certified:{best.name}", best.certificate.min_slack
        else:
            check = certify(reference.states[1:, pos], inflated, tolerance=tol)
            slack = check.min_slack
            if check.certified and has_plan:
                applied, status, text = reference, SolveStatus.FALLBACK_SHIFTED, "fallback:shifted"
            else:
                # Brake: stop where the robot is, keeping as far outside every half-space as it
                # can (a QP with the half-spaces softened); the model's braking input if even
                # that fails or the budget is spent. Neither plan is certified.
                status = SolveStatus.FALLBACK_BRAKE
                hold = dyn.hover_state(x0[pos], dyn.yaw(x0))
                normals = inflated.directions(reference.states[1:, pos])
                stop = None
                if time.perf_counter() < deadline:
                    stop = self._solve(
                        "brake", x0, hold, reference, lin, gains, normals, inflated, None, soft=True
                    )
                    qps += 1
                applied, text = (
                    (stop.policy, "fallback:brake")
                    if stop
                    else (
                        self.brake_rollout(x0),
                        "fallback:brake-input",
                    )
                )
                braking_law = stop is None
            certified = status is SolveStatus.FALLBACK_SHIFTED
        result = ControlResult(
            applied.inputs[0].copy(),
            applied.states,
            applied.inputs,
            status,
            text + (" (time budget)" if cut else ""),
            0.0,
            qps,
            max(-slack, 0.0),
            SolveRecord(data, guess, applied.inputs.ravel()),
            certified=certified,
            # The braking law is its own feedback (its plan's gains are zero): say so.
            gains=None if braking_law else applied.gains,
        )
        return result, None if best is None else best.policy

    def _linearisation(self, policy: Policy) -> tuple[FloatArray, FloatArray]:
        """A_l, B_l along a policy's states and inputs, (T, n_x, n_x) and (T, n_x, n_u)."""
        T, nx, nu = self.config.horizon, self.dynamics.n_x, self.dynamics.n_u
        A, B = self._linearise(policy.states[:-1].T, policy.inputs.T)
        A = np.asarray(A).reshape(nx, T, nx).transpose(1, 0, 2)
        B = np.asarray(B).reshape(nx, T, nu).transpose(1, 0, 2)
        return A, B

    def _lqr(self, lin: tuple[FloatArray, FloatArray]) -> FloatArray:
        """Time-varying LQR gains K_l (T, n_u, n_x) of the stage weights along the linearisation."""
        A, B = lin
        Q, R = np.diag(self._q), np.diag(self._r)
        P = Q.copy()
        P[self.dynamics.velocity_index, self.dynamics.velocity_index] += (
            self.config.terminal_velocity_weight
        )
        gains = np.empty((len(A), self.dynamics.n_u, self.dynamics.n_x))
        for l in range(len(A) - 1, -1, -1):
            BP = B[l].T @ P
            gains[l] = -np.linalg.solve(R + BP @ B[l], BP @ A[l])
            closed = A[l] + B[l] @ gains[l]
            P = Q + A[l].T @ P @ closed
            P = 0.5 * (P + P.T)
        return gains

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
        return positions + side * self.solver_config.guide_offset_m * ramp * lateral

    def _candidate(self, name, x0, goal, reference, lin, gains, inflated):
        """One QP, and one re-linearised QP if its rollout fails; (candidate or None, QPs).

        A side candidate whose normals cannot be met (the way round is out of reach within the
        horizon) is tried again with the committed normals: it then slides along the
        neighbour's face towards the side, which a later period can turn round.
        """
        pos = self.dynamics.position_index
        guides = self._guides(name, reference.states, x0, goal)
        pull = None if name == "committed" else guides
        normals = inflated.directions(guides)
        first = self._solve(name, x0, goal, reference, lin, gains, normals, inflated, pull)
        qps = 1
        if first is None and pull is not None and len(inflated):
            normals = inflated.directions(reference.states[1:, pos])
            first = self._solve(name, x0, goal, reference, lin, gains, normals, inflated, pull)
            qps += 1
        if first is None or first.accepted:
            return first, qps
        normals = inflated.directions(first.policy.states[1:, pos])
        lin = self._linearisation(first.policy)
        second = self._solve(
            name, x0, goal, first.policy, lin, gains, normals, inflated, pull, first.missed
        )
        if second is not None and second.accepted:
            return second, qps + 1
        return None, qps + 1

    def _solve(
        self, name, x0, goal, reference, lin, gains, normals, inflated, pull, force=None, soft=False
    ) -> _Candidate | None:
        """Condense, solve the QP, roll its solution out with feedback and certify it.

        Half-spaces are generated lazily: one enters the QP only where the reference comes
        near it (`_ROW_BAND_M`), or where `force` (a previous rollout's violations, (J, T))
        says so. The certificate checks every neighbour and step all the same, so a row left
        out can only cost a QP, never safety.

        `pull` (T, 3), when given, adds position_weight * ||z_l - pull_l||^2 to the QP's cost
        (a side candidate's way round); candidates are compared without it. With `soft`, every
        half-space row gets a slack with an exact L1 penalty, so the QP is always feasible (the
        braking plan: as little inside the half-spaces as it can be).
        """
        dyn, cfg, sc = self.dynamics, self.config, self.solver_config
        T, nu = cfg.horizon, dyn.n_u
        ref_x, ref_u = reference.states, reference.inputs
        G = _condense(*lin)
        vel, pos = dyn.velocity_index, dyn.position_index
        # Cost 1/2 du^T H du + g^T du: the stage cost plus the terminal velocity penalty.
        flat = G.reshape(-1, T * nu)
        qG = np.tile(self._q, T)[:, None] * flat
        Gv = G[-1, vel]
        w_T = cfg.terminal_velocity_weight
        r = np.tile(self._r, T)
        H = 2.0 * (flat.T @ qG + np.diag(r) + w_T * Gv.T @ Gv)
        g = 2.0 * (
            qG.T @ (ref_x[1:] - goal).ravel()
            + r * (ref_u - self._hover).ravel()
            + w_T * Gv.T @ ref_x[-1, vel]
        )
        if pull is not None:
            Gp = G[:, pos].reshape(-1, T * nu)
            H += 2.0 * cfg.position_weight * Gp.T @ Gp
            g += 2.0 * cfg.position_weight * Gp.T @ (ref_x[1:, pos] - pull).ravel()
        # State bounds, relaxed to contain the reference (du = 0 always meets them).
        lo, hi = self._x_lb[self._bounded], self._x_ub[self._bounded]
        xb = ref_x[1:, self._bounded]
        rows = [G[:, self._bounded].reshape(-1, T * nu)]
        lba = [np.minimum(lo - xb, 0.0).ravel()]
        uba = [np.maximum(hi - xb, 0.0).ravel()]
        lower = np.zeros(0)
        if len(inflated):
            gap = np.einsum("jtk,tk->jt", normals, ref_x[1:, pos])
            need = inflated.halfspace_offsets(normals) + sc.tightening_m - gap
            # Where the reference already meets a half-space, du = 0 may keep it (untightened):
            # a plan that held at the margin must not become infeasible for the tightening.
            need = np.where(need <= sc.tightening_m, np.minimum(need, 0.0), need)
            close = need > -_ROW_BAND_M
            if force is not None:
                close |= force
            j_idx, t_idx = np.nonzero(close)
            lower = need[j_idx, t_idx]
            rows.append(np.einsum("ck,cka->ca", normals[j_idx, t_idx], G[t_idx][:, pos]))
            lba.append(lower)
            uba.append(np.full(lower.size, np.inf))
        A = np.vstack(rows)
        lbx, ubx = (dyn.u_lb - ref_u).ravel(), (dyn.u_ub - ref_u).ravel()
        if soft and lower.size:
            n, m = A.shape[1], lower.size
            H = np.block([[H, np.zeros((n, m))], [np.zeros((m, n)), _SLACK_WEIGHT * np.eye(m)]])
            g = np.concatenate([g, np.full(m, _SLACK_PENALTY)])
            A = np.hstack([A, np.vstack([np.zeros((A.shape[0] - m, m)), np.eye(m)])])
            lbx, ubx = np.concatenate([lbx, np.zeros(m)]), np.concatenate([ubx, np.full(m, np.inf)])
        solution = self._qp.solve(H, g, A, np.concatenate(lba), np.concatenate(uba), lbx, ubx)
        if solution is None or not np.all(np.isfinite(solution)):
            return None
        du = solution[: T * nu]
        A = A[:, : T * nu]
        planned = np.vstack([x0, ref_x[1:] + G @ du])
        policy = self.track(x0, Policy(ref_u + du.reshape(T, nu), planned, gains))
        if not np.all(np.isfinite(policy.states)):
            return None
        certificate = certify(policy.states[1:, pos], inflated, normals, sc.feasibility_tol)
        blocked = bool(lower.size) and bool(np.any(A[-lower.size :] @ du - lower < _BLOCKED_M))
        xs = policy.states[1:, self._bounded]
        slack = _BOUND_TOL + np.abs(xb) * _BOUND_TOL
        outside = bool(
            np.any((xs > np.maximum(hi, xb) + slack) | (xs < np.minimum(lo, xb) - slack))
        )
        if self._floor is not None:
            z, z_ref = policy.states[1:, pos.start + 2], ref_x[1:, pos.start + 2]
            outside |= bool(np.any(z < np.minimum(self._floor, z_ref) - _FLOOR_TOL_M))
        missed = certificate.slack < -sc.feasibility_tol
        cost = self._cost(policy, goal)
        return _Candidate(name, policy, cost, certificate, du, blocked, missed, outside)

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
        """The cheapest certified candidate; when the committed way is blocked, keep right.

        A blocked robot passes its neighbours on the right whenever that way is certified: two
        robots that meet head on then both turn the same way, rather than each waiting for the
        other (a rule of the road, which the cost alone does not give within a short horizon).
        """
        certified = [c for c in found if c.accepted]
        if not certified:
            return None
        committed = next((c for c in certified if c.name == "committed"), None)
        right = next((c for c in certified if c.name == "right"), None)
        if right is not None and (committed is None or committed.blocked):
            return right
        best = min(certified, key=lambda c: c.cost)
        if committed is not None and best.cost > (1 - _SWITCH_MARGIN) * committed.cost:
            return committed
        return best


def _pack_problem(x0, goal, theta, alpha, d_min, neighbours: list[NeighbourForecast]) -> FloatArray:
    """Everything one period is given, as one vector: x0, x_ref, theta, alpha, d_min, then per
    neighbour its centers, A, b, samples and weights (the audit record's `params`)."""
    parts = [np.asarray(x0, float), np.asarray(goal, float), [theta, alpha, d_min]]
    for f in neighbours:
        parts += [f.centers.ravel(), f.A.ravel(), f.b, f.samples.ravel(), f.weights.ravel()]
    return np.concatenate(parts)


def _unpack_problem(data: FloatArray, nx: int, T: int, J: int):
    x0, goal = data[:nx], data[nx : 2 * nx]
    theta, alpha, d_min = (float(v) for v in data[2 * nx : 2 * nx + 3])
    rest = data[2 * nx + 3 :]
    block = rest.size // J if J else 0
    n_s = (block - 3 * T - 24) // (4 * T) if J else 0
    neighbours = []
    for j in range(J):
        chunk, at = rest[j * block : (j + 1) * block], 0
        arrays = []
        for shape in ((T, 3), (6, 3), (6,), (T, n_s, 3), (T, n_s)):
            size = int(np.prod(shape))
            arrays.append(chunk[at : at + size].reshape(shape))
            at += size
        neighbours.append(NeighbourForecast(*arrays))
    return x0, goal, theta, alpha, d_min, neighbours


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
