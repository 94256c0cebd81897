"""Fixed-step discretisation (for the MPC) and the fine-step plant (for the simulator)."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from riskmpc.dynamics.base import Dynamics
from riskmpc.dynamics.codegen import NumpyFunction, compiled
from riskmpc.types import FloatArray

# Relative slack when checking that duration / dt is a whole number of steps.
_STEP_COUNT_RTOL = 1e-9


def rk4_step(dynamics_or_f: Dynamics | ca.Function, dt: float, n_substeps: int = 1) -> ca.Function:
    """Classic fourth-order Runge-Kutta map over one sampling period with a held input.

    Args:
        dynamics_or_f: A model, or a CasADi function (x, u) -> xdot.
        dt: Sampling period, s; split into `n_substeps` equal RK4 steps.
        n_substeps: Number of RK4 steps per period, >= 1.

    Returns:
        CasADi function 'F' (x[n_x], u[n_u]) -> x_next[n_x], the discrete-time f_i of
        paper eq. OCP under a zero-order-hold input.
    """
    f = dynamics_or_f.f if isinstance(dynamics_or_f, Dynamics) else dynamics_or_f
    if not isinstance(f, ca.Function):
        raise ValueError(
            f"dynamics_or_f must be a Dynamics or a casadi.Function, got {type(f).__name__}"
        )
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
    if isinstance(n_substeps, bool) or not isinstance(n_substeps, int) or n_substeps < 1:
        raise ValueError(f"n_substeps must be an integer >= 1, got {n_substeps!r}")
    # SX keeps the step a flat expression graph (fast to evaluate and differentiate);
    # other function types are wrapped symbolically with MX. (Any: the steps below are the same
    # for either symbol type, which the stubs' SX/MX overloads cannot say of a union.)
    sym: Any = ca.SX if f.is_a("SXFunction") else ca.MX
    x = sym.sym("x", f.size1_in(0))
    u = sym.sym("u", f.size1_in(1))
    h = dt / n_substeps
    x_next = x
    for _ in range(n_substeps):
        k1 = f(x_next, u)
        k2 = f(x_next + h / 2 * k1, u)
        k3 = f(x_next + h / 2 * k2, u)
        k4 = f(x_next + h * k3, u)
        x_next = x_next + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u], [x_next], ["x", "u"], ["x_next"])


class Plant:
    """The continuous model integrated at a fine step under one zero-order-hold input.

    Every intermediate state is kept because the simulator checks collisions at the fine
    step, not only at the control period. The CasADi function is built once here.

    Args:
        dynamics: The model to integrate.
        duration: Length of the hold (the control period), s.
        dt: Integration step, s; `duration / dt` must be a whole number.
    """

    def __init__(self, dynamics: Dynamics, duration: float = 0.1, dt: float = 1e-3) -> None:
        if not isinstance(dynamics, Dynamics):
            raise ValueError(f"dynamics must be a Dynamics, got {type(dynamics).__name__}")
        self.dynamics = dynamics
        self.n_steps = _step_count(duration, dt)
        self.dt = float(dt)
        self.duration = self.n_steps * self.dt
        # One RK4 step compiled, accumulated over the hold in CasADi's C++ (no Python per step).
        self._rollout = NumpyFunction(
            compiled(rk4_step(dynamics, dt)).mapaccum("rollout", self.n_steps)
        )

    def simulate(self, x0: npt.ArrayLike, u: npt.ArrayLike) -> FloatArray:
        """Integrate from `x0` (n_x,) under the held input `u` (n_u,).

        Returns:
            States at t = 0, dt, ..., duration, shape (n_steps + 1, n_x); row 0 is x0.
        """
        x0 = self.dynamics.validate_state(x0)
        u = self.dynamics.validate_input(u)
        (states,) = self._rollout(x0, np.tile(u[:, None], (1, self.n_steps)))
        return np.vstack([x0, states.T])


def simulate_zoh(
    dynamics: Dynamics,
    x0: npt.ArrayLike,
    u: npt.ArrayLike,
    duration: float = 0.1,
    dt: float = 1e-3,
) -> FloatArray:
    """Integrate the continuous model at step `dt` under an input held for `duration`.

    Uses a `Plant` cached per (dynamics, duration, dt), so repeated calls do not rebuild it.

    Args:
        dynamics: The model to integrate.
        x0: Initial state, shape (n_x,).
        u: Input held constant over the interval, shape (n_u,).
        duration: Hold length, s.
        dt: Integration step, s; `duration / dt` must be a whole number.

    Returns:
        States at t = 0, dt, ..., duration, shape (duration / dt + 1, n_x); row 0 is x0.
    """
    n_steps = _step_count(duration, dt)
    return _cached_plant(dynamics, n_steps, float(dt)).simulate(x0, u)


@lru_cache(maxsize=64)
def _cached_plant(dynamics: Dynamics, n_steps: int, dt: float) -> Plant:
    return Plant(dynamics, duration=n_steps * dt, dt=dt)


def _step_count(duration: float, dt: float) -> int:
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be a finite number > 0 (s), got {duration!r}")
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > _STEP_COUNT_RTOL * duration:
        raise ValueError(
            f"duration / dt must be a whole number of steps, got duration={duration!r}, dt={dt!r}"
        )
    return n_steps
