"""Physical parameters of the multirotor models."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class QuadrotorParams:
    """Rigid-body and actuator parameters of the 12-state quadrotor (paper eq. nonlin).

    Attributes:
        mass_kg: Mass m, kg.
        inertia_kgm2: Principal moments of inertia (I_xx, I_yy, I_zz), kg m^2.
        gravity: Gravitational acceleration g, m/s^2.
        max_thrust_n: Largest collective thrust u_1, N; must exceed the hover thrust m g.
        max_moment_nm: Largest absolute body moments (|u_2|, |u_3|, |u_4|), N m.
        max_tilt_rad: Largest absolute roll phi and pitch theta, rad; below pi/2 because
            the Euler-rate equations are singular at phi = pi/2.
        max_speed_mps: Largest absolute velocity component, m/s.
        max_rate_radps: Largest absolute body rate p, q, r, rad/s.
    """

    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    gravity: float
    max_thrust_n: float
    max_moment_nm: tuple[float, float, float]
    max_tilt_rad: float
    max_speed_mps: float
    max_rate_radps: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "gravity", "max_thrust_n", "max_speed_mps", "max_rate_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in ("inertia_kgm2", "max_moment_nm"):
            value = tuple(getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(v) and v > 0.0 for v in value):
                raise ValueError(f"{name} must be three finite numbers > 0, got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if not 0.0 < self.max_tilt_rad < math.pi / 2:
            raise ValueError(f"max_tilt_rad must be in (0, pi/2), got {self.max_tilt_rad!r}")
        if self.max_thrust_n <= self.mass_kg * self.gravity:
            raise ValueError(
                f"max_thrust_n must exceed the hover thrust mass_kg * gravity = "
                f"{self.mass_kg * self.gravity:.3f} N, got {self.max_thrust_n!r}"
            )

    @property
    def hover_thrust_n(self) -> float:
        """Thrust m g that balances gravity when level, N."""
        return self.mass_kg * self.gravity


# AscTec Firefly-like hexacopter (the paper's Gazebo/RotorS model); thrust margin 2 m g.
FIREFLY = QuadrotorParams(
    mass_kg=1.5,
    inertia_kgm2=(0.0348, 0.0459, 0.0977),
    gravity=9.81,
    max_thrust_n=2.0 * 1.5 * 9.81,
    max_moment_nm=(1.0, 1.0, 0.3),
    max_tilt_rad=0.5,
    max_speed_mps=3.0,
    max_rate_radps=3.0,
)
