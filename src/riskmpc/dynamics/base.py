"""The contract every robot model satisfies (continuous time, SI units)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import casadi as ca
import numpy as np
import numpy.typing as npt

from riskmpc.types import FloatArray


class Dynamics(ABC):
    """A continuous-time robot model x_dot = f(x, u) with box bounds.

    Every model puts the position (m) in states 0..2 and the velocity (m/s) in states 3..5,
    so geometry and prediction code can slice any state with `position_index` and
    `velocity_index`. Discretisation lives in `riskmpc.dynamics.integrators`.

    Attributes:
        name: Short model identifier.
        state_names: Name of each state, length n_x.
        input_names: Name of each input, length n_u.
        position_index: Slice of the position (x, y, z) in the state, m.
        velocity_index: Slice of the velocity (vx, vy, vz) in the state, m/s.
        f: CasADi function 'f' (x[n_x], u[n_u]) -> xdot[n_x], the right-hand side in SI units.
        x_lb, x_ub: State bounds, shape (n_x,); +-inf where unbounded. Read-only.
        u_lb, u_ub: Input bounds, shape (n_u,); +-inf where unbounded. Read-only.
    """

    name: ClassVar[str]
    state_names: ClassVar[tuple[str, ...]]
    input_names: ClassVar[tuple[str, ...]]
    position_index: ClassVar[slice] = slice(0, 3)
    velocity_index: ClassVar[slice] = slice(3, 6)

    def __init__(
        self,
        f: ca.Function,
        x_lb: npt.ArrayLike,
        x_ub: npt.ArrayLike,
        u_lb: npt.ArrayLike,
        u_ub: npt.ArrayLike,
    ) -> None:
        """Store the right-hand side and bounds after checking them against the names.

        Args:
            f: CasADi function (x[n_x], u[n_u]) -> xdot[n_x].
            x_lb: State lower bounds, shape (n_x,).
            x_ub: State upper bounds, shape (n_x,).
            u_lb: Input lower bounds, shape (n_u,).
            u_ub: Input upper bounds, shape (n_u,).
        """
        if f.n_in() != 2 or f.n_out() != 1:
            raise ValueError(
                f"f must map (x, u) -> xdot, got {f.n_in()} inputs, {f.n_out()} outputs"
            )
        if f.size_in(0) != (self.n_x, 1) or f.size_in(1) != (self.n_u, 1):
            raise ValueError(
                f"f inputs must be ({self.n_x}, 1) and ({self.n_u}, 1), "
                f"got {f.size_in(0)} and {f.size_in(1)}"
            )
        if f.size_out(0) != (self.n_x, 1):
            raise ValueError(f"f output must be ({self.n_x}, 1), got {f.size_out(0)}")
        self.f = f
        self.x_lb, self.x_ub = _bounds("x", x_lb, x_ub, self.n_x)
        self.u_lb, self.u_ub = _bounds("u", u_lb, u_ub, self.n_u)

    @property
    def n_x(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def n_u(self) -> int:
        """Number of inputs."""
        return len(self.input_names)

    @abstractmethod
    def hover_input(self) -> FloatArray:
        """Equilibrium input at rest, shape (n_u,)."""

    @abstractmethod
    def hover_state(self, position: npt.ArrayLike, yaw: float = 0.0) -> FloatArray:
        """Equilibrium state at rest at `position` (3,) m with heading `yaw` rad, shape (n_x,)."""

    @abstractmethod
    def yaw(self, x: npt.ArrayLike) -> float:
        """Heading (rad) that orients the robot's shape in the world frame."""

    def yaws(self, states: npt.ArrayLike) -> FloatArray:
        """Headings (rad) of a trajectory of states (n, n_x), shape (n,): `yaw` of each row."""
        return np.array([self.yaw(x) for x in np.atleast_2d(states)], dtype=float)

    @property
    @abstractmethod
    def brake_climb_accel(self) -> float:
        """The upward acceleration [m/s^2] the braking law commands near the floor (> 0)."""

    @property
    @abstractmethod
    def velocity_loop_accel(self) -> float:
        """The largest horizontal acceleration the velocity loop commands [m/s^2]."""

    @abstractmethod
    def velocity_input(
        self,
        x: npt.ArrayLike,
        velocity: npt.ArrayLike,
        floor_z: float | None = None,
        gain: float | None = None,
    ) -> FloatArray:
        """The velocity loop: an input within the bounds towards world velocity (3,) [m/s],
        shape (n_u,); with `floor_z` [m] it never descends through that height (`floor_guard`).
        `gain` [1/s] sets the horizontal loop gain (None: the braking law's)."""

    def brake_input(self, x: npt.ArrayLike, floor_z: float | None = None) -> FloatArray:
        """Safe fallback input within the bounds that brings the robot to rest, shape (n_u,):
        the velocity loop towards zero.

        Used when the MPC has no checked plan left. With `floor_z` [m] (the floor plus its
        clearance) it never lets the robot descend through that height (`floor_guard`).
        """
        return self.velocity_input(x, np.zeros(3), floor_z)

    def validate_state(self, x: npt.ArrayLike) -> FloatArray:
        """Return `x` as a finite float array of shape (n_x,), or raise ValueError."""
        return _vector("x", x, self.n_x)

    def validate_input(self, u: npt.ArrayLike) -> FloatArray:
        """Return `u` as a finite float array of shape (n_u,), or raise ValueError."""
        return _vector("u", u, self.n_u)

    def validate_position(self, position: npt.ArrayLike) -> FloatArray:
        """Return `position` (m) as a finite float array of shape (3,), or raise ValueError."""
        return _vector("position", position, 3)

    def clip_input(self, u: npt.ArrayLike) -> FloatArray:
        """Clip `u` (n_u,) to [u_lb, u_ub]."""
        return np.clip(self.validate_input(u), self.u_lb, self.u_ub)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_x={self.n_x}, n_u={self.n_u})"


# How long the floor guard assumes a braking command is held before its climb takes effect [s]:
# one control period of the paper's 0.1 s.
GUARD_HOLD_S = 0.1


def stopping_height(vz: npt.ArrayLike, climb: float) -> FloatArray:
    """Height [m] a descent at vz [m/s] needs to stop once the braking law climbs at `climb`
    [m/s^2] from the next period on: v^2 / 2 climb + |v| GUARD_HOLD_S (0 while not descending)."""
    down = np.minimum(np.asarray(vz, dtype=float), 0.0)
    return down * down / (2.0 * climb) - down * GUARD_HOLD_S


def floor_guard(z: float, vz: float, accel_z: float, floor_z: float | None, climb: float) -> float:
    """The vertical acceleration [m/s^2] a braking law commands, overruled near the floor.

    Below `floor_z`, or descending so fast that the climb acceleration `climb` held from the
    next period on could not stop the descent above it (v^2 / 2 climb + |v| period), the law
    climbs at `climb`; otherwise it keeps `accel_z`. The hold is `GUARD_HOLD_S`.

    Args:
        z, vz: Height [m] and vertical velocity [m/s].
        accel_z: The law's own vertical acceleration [m/s^2].
        floor_z: The lowest allowed height [m]; None: no floor.
        climb: The largest upward acceleration the law may command [m/s^2], > 0.
    """
    if floor_z is None:
        return accel_z
    height = z - floor_z
    if height <= 0.0 or height <= float(stopping_height(vz, climb)):
        return max(accel_z, climb)
    return accel_z


def _vector(arg: str, value: npt.ArrayLike, n: int) -> FloatArray:
    array = np.asarray(value, dtype=np.float64).reshape(-1)
    if array.shape != (n,):
        raise ValueError(f"{arg} must have {n} elements, got shape {np.shape(value)}")
    if not np.isfinite(array).all():
        raise ValueError(f"{arg} must be finite, got {array}")
    return array


def _bounds(
    arg: str, lower: npt.ArrayLike, upper: npt.ArrayLike, n: int
) -> tuple[FloatArray, FloatArray]:
    lb = np.array(lower, dtype=np.float64).reshape(-1)
    ub = np.array(upper, dtype=np.float64).reshape(-1)
    if lb.shape != (n,) or ub.shape != (n,):
        raise ValueError(
            f"{arg}_lb and {arg}_ub must have {n} elements, got {lb.shape}, {ub.shape}"
        )
    if np.any(np.isnan(lb)) or np.any(np.isnan(ub)) or np.any(lb > ub):
        raise ValueError(f"{arg}_lb must be <= {arg}_ub element-wise, got {lb} and {ub}")
    # Bounds are shared by every consumer of the model, so nobody may edit them in place.
    lb.setflags(write=False)
    ub.setflags(write=False)
    return lb, ub
