"""The paper's stack: the MPC of `riskmpc.control.mpc` written the way the paper's authors did.

do-mpc on CasADi + IPOPT (MUMPS here; the paper's MA27 needs an HSL licence). It exists only so a
benchmark can time the paper's software stack next to `MPCController` on the same problem; it is
not a product path and does no fallback: a solve IPOPT does not accept, or whose point breaks a
constraint, is a `ControlResult` of status FAILED. It satisfies the `Controller` protocol of
`riskmpc.control.protocol` (with no audit record to `replay`). do-mpc is the optional extra
`paper-stack` and is imported only when a `PaperStackController` is built, never by
`import riskmpc`.

The formulation is paper eq. OCP with the DR-CVaR constraint of eq. drcvar_final, shared lambda:

* states: the robot state x; inputs: the robot input u PLUS, per neighbour j, the auxiliary
  variables lam (m,) >= 0, lam_theta >= 0, t, s (N_s,) >= 0 (do-mpc has no other kind of extra
  decision variable per stage);
* discrete-time RHS: x_{k+1} = F(x_k, u_k), the RK4 map of `riskmpc.dynamics.rk4_step`;
* cost: sum_{k=0}^{T-1} [e_k^T Q e_k + du_k^T R du_k] + e_T^T Q e_T with e_k = x_ref - x_k and
  du_k = u_k - u_hover. It differs from ours (l = 1..T) only by the constant e_0^T Q e_0;
* collision constraints via `set_nl_cons`. do-mpc imposes nl_cons at stages k = 0..T-1 on x_k,
  while ours acts on x_1..x_T. We therefore write them on the predicted NEXT state
  F(x_k, u_k) = x_{k+1}, using the aux inputs u_k and the tvp of stage k, which carries the data
  of horizon step l = k + 1. Stage T's tvp only supplies x_ref to the terminal cost.

Warm start is do-mpc's own: after the first solve the previous solution is reused unshifted.
The first solve (and the first after `reset`) starts from the same point as `MPCController`.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from contextlib import contextmanager
from typing import cast

import casadi as ca
import numpy as np

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints.base import NeighbourData
from riskmpc.constraints.dr_cvar import DRCVaRConstraint
from riskmpc.control.mpc import ipopt_options
from riskmpc.control.protocol import ControlResult, PeriodProblem, SolveRecord, stage_weights
from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.types import FloatArray, SolverPath, SolveStatus

__all__ = ["PaperStackController"]


@contextmanager
def _quiet_do_mpc():
    """Silence do-mpc's notices that are not about our problem.

    Its import warns about optional features (ONNX, OPC UA, torch) we do not use, and its setup
    calls numpy functions on CasADi values, which CasADi 3.8 flags with a FutureWarning.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*feature.*", category=UserWarning)
        warnings.filterwarnings(
            "ignore", message=r"\s*casadi: a numpy function", category=FutureWarning
        )
        yield


class PaperStackController:
    """Paper eq. OCP with DR-CVaR collision constraints, as a do-mpc `MPC` (built once).

    Attributes:
        solver_path: `SolverPath.PAPER_STACK`.
        constraint: The DR-CVaR constraint (shared lambda) it imposes.

    Args:
        dynamics: The robot model (continuous time; discretised here with RK4 over dt).
        mpc: Horizon T, sampling time dt [s] and weights.
        solver: IPOPT settings (the same options `MPCController` passes).
        n_neighbours: Neighbours the NLP has slots for.
        n_samples: Error-sample slots N_s per step.
        shape_faces: Rows m of every neighbour's A (6 for boxes).
    """

    def __init__(
        self,
        dynamics: Dynamics,
        mpc: MPCConfig,
        solver: SolverConfig,
        n_neighbours: int,
        n_samples: int,
        shape_faces: int = 6,
    ) -> None:
        sizes = (("n_neighbours", n_neighbours, 0), ("n_samples", n_samples, 1))
        for arg, value, low in (*sizes, ("shape_faces", shape_faces, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{arg} must be an integer >= {low}, got {value!r}")
        self.dynamics, self.config, self.solver_config = dynamics, mpc, solver
        self.n_neighbours, self.n_samples, self.shape_faces = n_neighbours, n_samples, shape_faces
        self.constraint = DRCVaRConstraint(n_samples)  # and the cold start of MPCController
        self._stage_data: list[list[NeighbourData]] = []  # [stage k][neighbour j], step l = k + 1
        self._x_ref = np.zeros(dynamics.n_x)
        self._alpha, self._d_min = 0.0, 0.0
        self._cold = True
        self._step_map = rk4_step(dynamics, mpc.dt)  # F(x, u) of paper eq. OCP
        with _quiet_do_mpc():
            import do_mpc
        self._mpc = self._build(do_mpc)

    # ------------------------------------------------------------------ build
    def _model(self, do_mpc):
        """The do-mpc model: state x, input u + aux variables, tvp data, RK4 RHS."""
        dyn, m, n_s = self.dynamics, self.shape_faces, self.n_samples
        model = do_mpc.model.Model("discrete")
        x = model.set_variable("_x", "x", (dyn.n_x, 1))
        u = model.set_variable("_u", "u", (dyn.n_u, 1))
        for name, shape in (("x_ref", (dyn.n_x, 1)), ("alpha", (1, 1)), ("d_min", (1, 1))):
            model.set_variable("_tvp", name, shape)
        for j in range(self.n_neighbours):
            for name, shape in (("lam", (m, 1)), ("lam_theta", (1, 1)), ("t", (1, 1))):
                model.set_variable("_u", f"{name}_{j}", shape)
            model.set_variable("_u", f"s_{j}", (n_s, 1))
            data = {"A": (m, 3), "b": (m, 1), "center": (3, 1), "samples": (n_s, 3)}
            for name, shape in {**data, "weights": (n_s, 1), "theta": (1, 1)}.items():
                model.set_variable("_tvp", f"{name}_{j}", shape)
        model.set_rhs("x", self._step_map(x, u))
        model.setup()
        return model

    def _collision_rows(self, model) -> list[tuple[str, ca.SX]]:
        """DR-CVaR rows (as DRCVaRConstraint, squared norms) on z_{k+1}, each of the form expr <= 0.

        Built after `model.setup()`, which replaces the symbols `set_variable` returned.
        """
        u, p = model.u, model.tvp
        z = self._step_map(model.x["x"], u["u"])[self.dynamics.position_index]
        rows = []
        for j in range(self.n_neighbours):
            lam, lam_theta, t, s = (u[f"{v}_{j}"] for v in ("lam", "lam_theta", "t", "s"))
            A, b, samples = p[f"A_{j}"], p[f"b_{j}"], p[f"samples_{j}"]
            at_lam = A.T @ lam  # A^T lambda, (3, 1)
            dual_value = ca.dot(lam, A @ (z - p[f"center_{j}"]) - b)
            norm_sq = ca.dot(at_lam, at_lam)
            budget = lam_theta * p[f"theta_{j}"] - t * p["alpha"] + ca.dot(p[f"weights_{j}"], s)
            rows += [
                (f"budget_{j}", budget),
                (f"samples_{j}", p["d_min"] + t - s - (dual_value - samples @ at_lam)),
                (f"norm_{j}", norm_sq - 1.0),
                (f"norm_theta_{j}", norm_sq - lam_theta**2),
            ]
        return rows

    def _build(self, do_mpc):
        dyn, cfg = self.dynamics, self.config
        model = self._model(do_mpc)
        x, u, x_ref = model.x["x"], model.u["u"], model.tvp["x_ref"]
        mpc = do_mpc.controller.MPC(model)
        mpc.set_param(
            n_horizon=cfg.horizon,
            t_step=cfg.dt,
            state_discretization="discrete",
            store_full_solution=True,
            nlpsol_opts=ipopt_options(self.solver_config),
        )
        q, r = stage_weights(dyn, cfg)
        du = u - dyn.hover_input()
        err = x_ref - x
        mpc.set_objective(
            mterm=ca.dot(err, q * err), lterm=ca.dot(err, q * err) + ca.dot(du, r * du)
        )
        mpc.set_rterm(u=0.0)  # no input-rate penalty; setting it avoids do-mpc's 2 s warning
        for name, expr in self._collision_rows(model):
            mpc.set_nl_cons(name, expr, ub=np.zeros(expr.shape))
        mpc.bounds["lower", "_x", "x"] = dyn.x_lb
        mpc.bounds["upper", "_x", "x"] = dyn.x_ub
        mpc.bounds["lower", "_u", "u"] = dyn.u_lb
        mpc.bounds["upper", "_u", "u"] = dyn.u_ub
        for j in range(self.n_neighbours):
            for name in (f"lam_{j}", f"lam_theta_{j}", f"s_{j}"):
                mpc.bounds["lower", "_u", name] = 0.0
        template = mpc.get_tvp_template()
        # Flat positions of every (stage, tvp entry), so a step writes one numpy vector instead of
        # ~10 (T+1) struct items (the per-item loop alone cost ~9 ms at T = 20, N_s = 10).
        self._tvp_index = {
            name: np.array([template.f["_tvp", k, name] for k in range(cfg.horizon + 1)])
            for name in model.tvp.keys()
            if name != "default"
        }
        mpc.set_tvp_fun(lambda _t: self._fill_tvp(template))
        with _quiet_do_mpc():
            mpc.setup()
        return mpc

    def _fill_tvp(self, tvp):
        """Write the stored data into do-mpc's tvp struct: stage k carries step l = k + 1.

        Stage T (terminal cost only) repeats step T's neighbour data; entries are column-major.
        """
        T, values = self.config.horizon, np.zeros(tvp.master.shape[0])
        values[self._tvp_index["x_ref"]] = self._x_ref
        values[self._tvp_index["alpha"]], values[self._tvp_index["d_min"]] = (
            self._alpha,
            self._d_min,
        )
        # Empty only in do-mpc's probe call during setup, before any step.
        stages = self._stage_data + self._stage_data[-1:]
        for j in range(self.n_neighbours if self._stage_data else 0):
            for name in ("A", "b", "center", "samples", "weights", "theta"):
                rows = [np.ravel(getattr(stage[j], name), order="F") for stage in stages]
                values[self._tvp_index[f"{name}_{j}"]] = np.reshape(rows, (T + 1, -1))
        tvp.master = ca.DM(values)
        return tvp

    solver_path = SolverPath.PAPER_STACK

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Cold-start the next solve (forget do-mpc's warm start)."""
        self._cold = True

    def snapshot(self) -> tuple[FloatArray, FloatArray | None, FloatArray | None, bool, bool]:
        """do-mpc's warm start (the last primal point and, after a solve, its multipliers),
        whether do-mpc has solved once, and whether the next solve starts cold."""
        mpc = self._mpc
        solved = bool(mpc.flags["initial_run"])
        return (
            np.array(mpc.opt_x_num.cat).ravel(),
            np.array(mpc.lam_x_num).ravel() if solved else None,
            np.array(mpc.lam_g_num).ravel() if solved else None,
            solved,
            self._cold,
        )

    def restore(self, state: object) -> None:
        """Carry on from a `snapshot` of this controller."""
        primal, lam_x, lam_g, solved, cold = cast(
            "tuple[FloatArray, FloatArray | None, FloatArray | None, bool, bool]", state
        )
        mpc = self._mpc
        mpc.opt_x_num.master = ca.DM(primal)
        mpc.flags["set_initial_guess"] = True  # the primal point is the guess
        if lam_x is not None and lam_g is not None:
            mpc.lam_x_num, mpc.lam_g_num = ca.DM(lam_x), ca.DM(lam_g)
        mpc.flags["initial_run"] = solved
        self._cold = cold

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """The paper stack flies no runs: always a ValueError (see `Controller.replay`)."""
        raise ValueError("replay: the paper stack only answers the benchmark's problems")

    # ------------------------------------------------------------------ solve

    def _cold_start(self, x0: FloatArray) -> None:
        """Hover input, x_k = x0 and the dual-certificate aux guess, as MPCController does."""
        mpc, dyn = self._mpc, self.dynamics
        mpc.x0["x"] = x0
        mpc.u0["u"] = dyn.hover_input()
        mpc.set_initial_guess()
        z_i = x0[dyn.position_index]
        for k, stage in enumerate(self._stage_data):
            for j, data in enumerate(stage):
                guess = self.constraint.initial_guess("g", z_i, data)
                for name in ("lam", "lam_theta", "t", "s"):
                    mpc.opt_x_num["_u", k, 0, f"{name}_{j}"] = guess[f"g.{name}"].ravel()

    def step(self, problem: PeriodProblem) -> ControlResult:
        """Solve the period once, as the paper's stack does (`Controller.step`'s problem)."""
        x0, goal_state, neighbours = problem.x0, problem.goal_state, problem.neighbours
        theta, alpha, d_min = problem.scalar_theta("paper stack's"), problem.alpha, problem.d_min
        if len(neighbours) != self.n_neighbours:
            raise ValueError(
                f"neighbours must have {self.n_neighbours} entries, got {len(neighbours)}"
            )
        dyn, T, mpc = self.dynamics, self.config.horizon, self._mpc
        x0 = dyn.validate_state(x0)
        self._x_ref = dyn.validate_state(goal_state)
        self._alpha, self._d_min = float(alpha), float(d_min)
        self._stage_data = [
            [nbr.at(k + 1, theta, alpha, d_min) for nbr in neighbours] for k in range(T)
        ]
        if self._cold:
            self._cold_start(x0)
            self._cold = False
        guess = np.array(mpc.opt_x_num.cat).ravel()
        with _quiet_do_mpc():
            t0 = time.perf_counter()
            mpc.make_step(x0)
            elapsed = time.perf_counter() - t0
        stats = mpc.solver_stats
        sol = mpc.opt_x_num_unscaled
        states = np.vstack([np.asarray(sol["_x", k, 0, -1]).ravel() for k in range(T + 1)])
        inputs = np.vstack([np.asarray(sol["_u", k, 0, "u"]).ravel() for k in range(T)])
        solution = np.array(mpc.opt_x_num.cat).ravel()
        violation = self._violation()
        accepted = (
            bool(stats.get("success", False))
            and bool(np.all(np.isfinite(solution)))
            and violation <= self.solver_config.feasibility_tol
        )
        return ControlResult(
            command=inputs[0].copy(),
            states=states,
            inputs=inputs,
            status=SolveStatus.OK if accepted else SolveStatus.FAILED,
            solver_status=str(stats.get("return_status", "unknown")),
            solve_time_s=elapsed,
            iterations=int(stats.get("iter_count", -1)),
            max_violation=violation,
            record=SolveRecord(np.array(mpc.opt_p_num.cat).ravel(), guess, solution),
        )

    def _violation(self) -> float:
        """The largest constraint violation of the returned point (IPOPT keeps the bounds)."""
        mpc = self._mpc
        g = np.asarray(mpc.opt_g_num).ravel()
        lbg, ubg = np.asarray(mpc.nlp_cons_lb).ravel(), np.asarray(mpc.nlp_cons_ub).ravel()
        return float(np.max(np.maximum(lbg - g, g - ubg), initial=0.0))
