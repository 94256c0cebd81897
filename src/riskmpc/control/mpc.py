"""One agent's MPC (paper eq. OCP): built once, re-parameterised and warm-started every period."""

from __future__ import annotations

import dataclasses
import functools
import re
import time
from collections.abc import Mapping, Sequence
from typing import Any, cast

import casadi as ca
import numpy as np

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.constraints.base import CollisionConstraint, NeighbourForecast, NeighbourSymbols
from riskmpc.control.certificate import InflatedForecasts, certify
from riskmpc.control.protocol import ControlResult, PeriodProblem, SolveRecord, stage_weights
from riskmpc.dynamics import Dynamics, rk4_step
from riskmpc.solvers.nlp import Layout, ProblemBuilder
from riskmpc.types import FloatArray, Mode, SolverPath, SolveStatus

__all__ = ["MPCController", "ipopt_options"]

# Variable blocks of neighbour slot j are named "n<j>.<rest>".
_NEIGHBOUR_BLOCK = re.compile(r"n(\d+)\.")


def ipopt_options(cfg: SolverConfig) -> dict[str, Any]:
    """CasADi `nlpsol` options for IPOPT from the solver settings."""
    opts: dict[str, Any] = {
        "print_time": False,
        "error_on_fail": False,
        "ipopt.print_level": cfg.print_level,
        "ipopt.sb": "yes",
        "ipopt.linear_solver": cfg.linear_solver,
        "ipopt.max_iter": cfg.max_iter,
        "ipopt.mu_strategy": cfg.mu_strategy,
        "ipopt.tol": cfg.tol,
        "ipopt.constr_viol_tol": cfg.constr_viol_tol,
    }
    if cfg.max_wall_time_s is not None:
        opts["ipopt.max_wall_time"] = cfg.max_wall_time_s
    opts.update({k if "." in k else f"ipopt.{k}": v for k, v in cfg.extra.items()})
    return opts


def _fatrop_options(cfg: SolverConfig, structure: dict[str, object]) -> dict[str, Any]:
    # FATROP's own option names: its stopping tolerance is `tolerance` (an IPOPT-style `tol`
    # passes CasADi's check but FATROP ignores it).
    fatrop: dict[str, object] = {
        "print_level": cfg.print_level,
        "max_iter": cfg.max_iter,
        "tolerance": cfg.tol,
        "mu_init": 1e-1,
    }
    fatrop.update(cfg.extra)
    return {
        "print_time": False,
        "error_on_fail": False,
        "structure_detection": "manual",
        **structure,
        "fatrop": fatrop,
    }


@functools.cache
def _linear_solver_loads(name: str) -> bool:
    """Whether IPOPT can load this linear solver (HSL's ma27 needs a licensed library)."""
    x = ca.SX.sym("x")
    probe = ca.nlpsol(
        "probe",
        "ipopt",
        {"x": x, "f": x**2},
        {
            "print_time": False,
            "error_on_fail": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.linear_solver": name,
        },
    )
    probe(x0=1.0)
    status: str = probe.stats()["return_status"]  # CasADi is untyped: its stats are Any
    return status != "Invalid_Option"


class MPCController:
    """Nonlinear MPC of one agent with collision constraints against a fixed number of neighbours.

    Args:
        dynamics: The robot model (continuous time; discretised here with RK4).
        mpc: Horizon T, sampling time and weights.
        solver: IPOPT settings.
        constraint: The collision constraint imposed for every (neighbour, step).
        n_neighbours: Neighbours the NLP has slots for.
        n_samples: Error-sample slots N_s per step.
        shape_faces: Rows m of every neighbour's A (6 for boxes).
    """

    def __init__(
        self,
        dynamics: Dynamics,
        mpc: MPCConfig,
        solver: SolverConfig,
        constraint: CollisionConstraint,
        n_neighbours: int,
        n_samples: int = 1,
        shape_faces: int = 6,
    ) -> None:
        self.dynamics = dynamics
        self.config = mpc
        self.solver_config = solver
        self.constraint = constraint
        self.n_neighbours = n_neighbours
        self.n_samples = n_samples
        self.shape_faces = shape_faces
        if not _linear_solver_loads(solver.linear_solver):
            raise ValueError(
                f"solver.linear_solver: IPOPT cannot load '{solver.linear_solver}' on this "
                "machine (HSL solvers need the licensed libhsl on the library path); "
                "use 'mumps', which ships with CasADi"
            )
        self._builder = self._build()
        nlp = self._builder.nlp()
        if solver.nlp_solver == "fatrop":
            self._solver = ca.nlpsol(
                "mpc", "fatrop", nlp, _fatrop_options(solver, self._builder.structure())
            )
        else:
            self._solver = ca.nlpsol("mpc", "ipopt", nlp, ipopt_options(solver))
        self._g_fun = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])
        self._lbx, self._ubx, self._lbg, self._ubg = self._builder.bounds()
        self._last_ok: ControlResult | None = None
        self._age = 0  # control periods since the last accepted plan
        self._warm: FloatArray | None = None

    # ------------------------------------------------------------------ build
    def _build(self) -> ProblemBuilder:
        """The NLP in optimal-control stage order (FATROP-ready; IPOPT is indifferent).

        Stage l holds the state x_l (l >= 1) and, as "controls", the input u_l (l < T), the
        state-bound slack and every collision constraint's variables for step l.
        """
        dyn, cfg, T = self.dynamics, self.config, self.config.horizon
        nb = ProblemBuilder()
        x0 = nb.parameter("x0", (dyn.n_x,))
        x_ref = nb.parameter("x_ref", (dyn.n_x,))
        alpha = nb.parameter("alpha", (1,))
        d_min = nb.parameter("d_min", (1,))
        shapes = [
            (
                nb.parameter(f"n{j}.A", (self.shape_faces, 3)),
                nb.parameter(f"n{j}.b", (self.shape_faces,)),
            )
            for j in range(self.n_neighbours)
        ]
        step = rk4_step(dyn, cfg.dt)
        q, r = stage_weights(dyn, cfg)
        hover = dyn.hover_input()
        bounded = np.flatnonzero(np.isfinite(dyn.x_lb) | np.isfinite(dyn.x_ub))
        soft = cfg.state_bound_penalty > 0 and bounded.size > 0
        x_prev, u_prev = x0, None
        for l in range(T + 1):
            with nb.stage(l):
                if l >= 1:
                    x = self._state(nb, l, soft)
                    assert u_prev is not None  # the input of step l - 1, made there
                    with nb.stage(l - 1):
                        nb.constrain(f"dyn.{l}", x - step(x_prev, u_prev), 0.0, 0.0, gap=True)
                    if soft:
                        self._soften_bounds(nb, x, l, bounded)
                    err = x_ref - x
                    nb.add_cost(ca.dot(err, q * err))
                    for j, (A, b) in enumerate(shapes):
                        self._collision(nb, j, l, x[dyn.position_index], A, b, alpha, d_min)
                    x_prev = x
                if l < T:
                    u_prev = nb.variable(f"u.{l}", (dyn.n_u,), dyn.u_lb, dyn.u_ub, step=l)
                    du = u_prev - hover
                    nb.add_cost(ca.dot(du, r * du))
        for l in range(T - 1):
            nb.link_steps(f"u.{l}", f"u.{l + 1}")
            nb.link_steps(f"x.{l + 1}", f"x.{l + 2}")
            if soft:
                nb.link_steps(f"slack.{l + 1}", f"slack.{l + 2}")
        return nb

    def _state(self, nb: ProblemBuilder, l: int, soft: bool) -> ca.SX:
        dyn = self.dynamics
        if soft:
            return nb.variable(f"x.{l}", (dyn.n_x,), step=l, state=True)
        return nb.variable(f"x.{l}", (dyn.n_x,), dyn.x_lb, dyn.x_ub, step=l, state=True)

    def _collision(
        self,
        nb: ProblemBuilder,
        j: int,
        l: int,
        z_i: ca.SX,
        A: ca.SX,
        b: ca.SX,
        alpha: ca.SX,
        d_min: ca.SX,
    ) -> None:
        """Neighbour j's constraint at step l, its data as parameters, warm-start links."""
        data = NeighbourSymbols(
            center=nb.parameter(f"n{j}.l{l}.center", (3,)),
            A=A,
            b=b,
            samples=nb.parameter(f"n{j}.l{l}.samples", (self.n_samples, 3)),
            weights=nb.parameter(f"n{j}.l{l}.weights", (self.n_samples,)),
            theta=nb.parameter(f"n{j}.l{l}.theta", (1,)),
            alpha=alpha,
            d_min=d_min,
        )
        for name in self.constraint.add(nb, f"n{j}.l{l}", z_i, data):
            # The duals lambda, t, s have flat directions where the constraint is slack; a tiny
            # convex cost removes them. Feasibility (and so safety) is untouched.
            nb.add_cost(self.config.aux_regularization * ca.sumsqr(nb.flat_variable(name)))
            if l > 1:
                nb.link_steps(name.replace(f"n{j}.l{l}.", f"n{j}.l{l - 1}.", 1), name)

    def _soften_bounds(self, nb: ProblemBuilder, x: ca.SX, l: int, bounded: np.ndarray) -> None:
        """State bounds with one slack per step and an exact L1 penalty.

        Velocity and attitude bounds cannot always be met one step ahead (the attitude
        dynamics need time to turn the thrust), and a hard bound then makes the whole problem
        infeasible. The slack is in units of each bound's magnitude; collision constraints stay
        hard, so safety is not traded for it.
        """
        dyn = self.dynamics
        slack = nb.variable(f"slack.{l}", (1,), lb=0.0, step=l)
        lo, hi = dyn.x_lb[bounded], dyn.x_ub[bounded]
        scale = np.maximum(np.where(np.isfinite(hi), np.abs(hi), np.abs(lo)), 1e-3)
        xb = x[bounded.tolist()]
        if np.isfinite(hi).any():
            keep = np.flatnonzero(np.isfinite(hi)).tolist()
            nb.constrain(f"xub.{l}", xb[keep] - hi[keep] - slack * scale[keep], -np.inf, 0.0)
        if np.isfinite(lo).any():
            keep = np.flatnonzero(np.isfinite(lo)).tolist()
            nb.constrain(f"xlb.{l}", lo[keep] - xb[keep] - slack * scale[keep], -np.inf, 0.0)
        nb.add_cost(self.config.state_bound_penalty * slack)

    # ------------------------------------------------------------------ solve
    @property
    def parameter_layout(self) -> Layout:
        return self._builder.p_layout

    @property
    def variable_layout(self) -> Layout:
        return self._builder.x_layout

    @property
    def solver_path(self) -> SolverPath:
        """What the run record names this path: the NLP solver, IPOPT or FATROP."""
        if self.solver_config.nlp_solver == "fatrop":
            return SolverPath.FATROP
        return SolverPath.IPOPT

    def replay(self, audit: Mapping[str, FloatArray], step: int) -> ControlResult:
        """Solve recorded period `step` again (see `Controller.replay`): the recorded
        parameters and initial guess, cut to this controller's layouts."""
        n_p, n_x = self.parameter_layout.size, self.variable_layout.size
        return self.solve(audit["params"][step, :n_p], audit["initial_guess"][step, :n_x])

    def reset(self) -> None:
        """Forget the previous plan and warm start."""
        self._last_ok, self._age, self._warm = None, 0, None

    def parameters(
        self,
        x0: FloatArray,
        goal_state: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> FloatArray:
        """The NLP parameter vector for one solve."""
        if len(neighbours) != self.n_neighbours:
            raise ValueError(f"expected {self.n_neighbours} neighbours, got {len(neighbours)}")
        lay = self._builder.p_layout
        p = np.zeros(lay.size)
        lay.set(p, "x0", x0)
        lay.set(p, "x_ref", goal_state)
        lay.set(p, "alpha", alpha)
        lay.set(p, "d_min", d_min)
        for j, nbr in enumerate(neighbours):
            lay.set(p, f"n{j}.A", nbr.A)
            lay.set(p, f"n{j}.b", nbr.b)
            for l in range(1, self.config.horizon + 1):
                data = nbr.at(l, theta, alpha, d_min)
                lay.set(p, f"n{j}.l{l}.center", data.center)
                lay.set(p, f"n{j}.l{l}.samples", data.samples)
                lay.set(p, f"n{j}.l{l}.weights", data.weights)
                lay.set(p, f"n{j}.l{l}.theta", data.theta)
        return p

    def _initial_guess(
        self,
        x0: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
        base: FloatArray | None = None,
    ) -> FloatArray:
        """A starting point: `base` where it is known (not NaN), otherwise a cold guess.

        The cold guess hovers at x0; each constraint's variables come from its dual certificate
        at the planned position of its step (from `base` when that has states, else x0).
        """
        lay, dyn, T = self._builder.x_layout, self.dynamics, self.config.horizon
        v = np.zeros(lay.size)
        for l in range(T):
            lay.set(v, f"u.{l}", dyn.hover_input())
            lay.set(v, f"x.{l + 1}", x0)
        if base is not None:
            known = ~np.isnan(base)
            v[known] = base[known]
        for j, nbr in enumerate(neighbours):
            for l in range(1, T + 1):
                z_i = lay.get(v, f"x.{l}")[dyn.position_index]
                guess = self.constraint.initial_guess(
                    f"n{j}.l{l}", z_i, nbr.at(l, theta, alpha, d_min)
                )
                for name, value in guess.items():
                    if base is None or np.isnan(lay.get(base, name)).any():
                        lay.set(v, name, value)
        return v

    def snapshot(self) -> tuple[ControlResult | None, int, FloatArray | None]:
        """The state that `step` changes (last accepted plan, its age, the warm start)."""
        return self._last_ok, self._age, self._warm

    def restore(self, state: object) -> None:
        """Undo the steps taken since `snapshot`."""
        self._last_ok, self._age, self._warm = cast(
            "tuple[ControlResult | None, int, FloatArray | None]", state
        )

    def adopt(self, other: MPCController, slots: dict[int, int]) -> None:
        """Continue from another controller's plan after the set of neighbours changed.

        Takes over its warm start and fallback state; the variables of neighbour slot j come
        from `other`'s slot `slots[j]`, and those of new neighbours are guessed at the next step.
        Both controllers must share the model, horizon and constraint type.
        """
        self._last_ok, self._age = other._last_ok, other._age
        if other._warm is None:
            self._warm = None
            return
        mine, theirs = self._builder.x_layout, other._builder.x_layout
        warm = np.full(mine.size, np.nan)
        for name in mine.blocks:
            slot = _NEIGHBOUR_BLOCK.match(name)
            if slot is None:
                mine.set(warm, name, theirs.get(other._warm, name))
            elif int(slot[1]) in slots:
                key = f"n{slots[int(slot[1])]}.{name[slot.end() :]}"
                mine.set(warm, name, theirs.get(other._warm, key))
        self._warm = warm

    def step(
        self,
        problem: PeriodProblem,
        fallback_check: Sequence[NeighbourForecast] | None = None,
    ) -> ControlResult:
        """Solve once from `problem.x0` and return the command, the plan and the status.

        `fallback_check` lists the forecasts a fallback plan is checked against when
        `mpc.fallback` is "checked" (default: the problem's; a pruning caller passes them all).
        """
        x0, goal_state, neighbours = problem.x0, problem.goal_state, list(problem.neighbours)
        theta, alpha, d_min = problem.scalar_theta("NLP"), problem.alpha, problem.d_min
        p = self.parameters(x0, goal_state, neighbours, theta, alpha, d_min)
        if self._warm is None:
            guess = self._initial_guess(x0, neighbours, theta, alpha, d_min)
            result = self.solve(p, guess)
        else:
            guess = self._warm
            if np.isnan(guess).any():
                guess = self._initial_guess(x0, neighbours, theta, alpha, d_min, base=guess)
            result = self.solve(p, guess)
            if result.status is not SolveStatus.OK:
                # The bilinear dual terms make the NLP nonconvex: IPOPT can stall in a local
                # infeasibility from a stale warm start. One cold retry before falling back.
                guess = self._initial_guess(x0, neighbours, theta, alpha, d_min)
                result = self.solve(p, guess, previous_time_s=result.solve_time_s)
        if result.status is SolveStatus.OK:
            self._last_ok, self._age = result, 0
        else:
            check = neighbours if fallback_check is None else list(fallback_check)
            result = self._fallback(result, check, theta, alpha, d_min)
        self._warm = self._builder.x_layout.shifted(
            result.record.solution if result.status is SolveStatus.OK else guess,
            self._builder.step_successor,
        )
        return result

    def solve(
        self,
        params: FloatArray,
        guess: FloatArray,
        previous_time_s: float = 0.0,
    ) -> ControlResult:
        """One solve from an explicit parameter vector and initial guess (used by replay).

        Args:
            params: The NLP parameter vector.
            guess: Primal starting point.
            previous_time_s: Added to the reported solve time (time spent on a failed try).
        """
        t0 = time.perf_counter()
        sol = self._solver(
            x0=guess, p=params, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg
        )
        elapsed = time.perf_counter() - t0 + previous_time_s
        stats = self._solver.stats()
        x = np.asarray(sol["x"]).ravel()
        g = np.asarray(self._g_fun(x, params)).ravel()
        violation = float(
            max(
                np.max(np.maximum(self._lbx - x, x - self._ubx), initial=0.0),
                np.max(np.maximum(self._lbg - g, g - self._ubg), initial=0.0),
            )
        )
        finite = bool(np.all(np.isfinite(x)))
        ok = (
            bool(stats.get("success", False))
            and finite
            and violation <= self.solver_config.feasibility_tol
        )
        record = SolveRecord(params, np.array(guess, copy=True), x)
        status_text = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", -1))
        if ok:
            states, inputs = self._unpack(x, params)
            status = SolveStatus.OK
        else:
            states = inputs = np.full((0, 0), np.nan)
            status = SolveStatus.FAILED
        command = inputs[0].copy() if ok else np.full(self.dynamics.n_u, np.nan)
        return ControlResult(
            command,
            states,
            inputs,
            status,
            status_text,
            elapsed,
            iterations,
            violation,
            record,
            certified=ok,
        )

    def _unpack(self, x: FloatArray, params: FloatArray) -> tuple[FloatArray, FloatArray]:
        lay, T = self._builder.x_layout, self.config.horizon
        x0 = self._builder.p_layout.get(params, "x0")
        states = np.vstack([x0] + [lay.get(x, f"x.{l}") for l in range(1, T + 1)])
        inputs = np.vstack([lay.get(x, f"u.{l}") for l in range(T)])
        return states, inputs

    def _fallback(
        self,
        failed: ControlResult,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> ControlResult:
        """Shifted previous plan while it lasts (and, when checked, while it passes), then brake."""
        self._age += 1
        x0 = self._builder.p_layout.get(failed.record.params, "x0")
        inputs, states = self._shifted_plan(x0)
        status, checked = SolveStatus.FALLBACK_SHIFTED, False
        if states is not None and self.config.fallback == "checked":
            checked = self._passes(states[1:], neighbours, theta, alpha, d_min)
        if states is None or (self.config.fallback == "checked" and not checked):
            T = self.config.horizon
            inputs = np.repeat(self.dynamics.brake_input(x0)[None, :], T, 0)
            states = np.repeat(np.asarray(x0)[None, :], T + 1, 0)
            status = SolveStatus.FALLBACK_BRAKE
        assert inputs is not None  # _shifted_plan gives both of a plan or neither
        return dataclasses.replace(
            failed,
            command=inputs[0].copy(),
            states=states,
            inputs=inputs,
            status=status,
            certified=checked and status is SolveStatus.FALLBACK_SHIFTED,
        )

    def _shifted_plan(self, x0: FloatArray) -> tuple[FloatArray | None, FloatArray | None]:
        """The last accepted plan shifted by its age, from x0; (None, None) once it has run out."""
        last, age = self._last_ok, self._age
        if last is None or age >= self.config.horizon:
            return None, None
        inputs = np.vstack([last.inputs[age:], np.repeat(last.inputs[-1:], age, 0)])
        states = np.vstack([x0, last.states[age + 1 :], np.repeat(last.states[-1:], age, 0)])
        return inputs, states

    def _passes(
        self,
        states: FloatArray,
        neighbours: list[NeighbourForecast],
        theta: float,
        alpha: float,
        d_min: float,
    ) -> bool:
        """Whether planned states x_1..x_T pass the certificate against every forecast.

        The certificate is the R^3, shared-dual DR-CVaR constraint (or the deterministic one);
        it implies the per-sample and polyhedral-support variants, which are less conservative.
        """
        if not neighbours:
            return True
        mode = Mode.DETERMINISTIC if self.constraint.name == "deterministic" else Mode.DRCVAR
        inflated = InflatedForecasts.from_forecasts(
            neighbours, theta, alpha, d_min, mode, self.config.horizon
        )
        positions = states[:, self.dynamics.position_index]
        return certify(positions, inflated, tolerance=self.solver_config.feasibility_tol).certified
