"""Array aliases and the enums shared by several layers."""

from __future__ import annotations

from enum import StrEnum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]  # masks


class Mode(StrEnum):
    """Which collision constraint the MPC imposes."""

    DRCVAR = "drcvar"
    DETERMINISTIC = "deterministic"
    # The chance-constrained baseline: Gaussian errors (mean and covariance of the same error
    # samples), P(collision) <= alpha (Zhu & Alonso-Mora 2019); halfspace path only.
    CHANCE = "chance"
    # ORCA (RVO2 through pyrvo): 2-D reciprocal velocities flown by the velocity loop; the
    # baseline extra.
    ORCA = "orca"


class Setting(StrEnum):
    """How an agent learns the neighbours' future positions (paper Sec. II-A)."""

    DISTRIBUTED = "distributed"  # neighbours share their last MPC plan
    DECENTRALIZED = "decentralized"  # constant-velocity extrapolation of observations


class LambdaSharing(StrEnum):
    """Whether the DR-CVaR constraint uses one dual vector for all samples or one per sample."""

    SHARED = "shared"
    PER_SAMPLE = "per_sample"


class SolverPath(StrEnum):
    """The solver path a controller runs, as the run record names it."""

    HALFSPACE = "halfspace"  # certified half-space QPs (DAQP), the default
    IPOPT = "ipopt"  # the NLP of paper eq. OCP through IPOPT
    FATROP = "fatrop"  # the same NLP through FATROP
    ORCA = "orca"  # the ORCA baseline (risk.mode orca), no solve
    PAPER_STACK = "paper-stack"  # the NLP through do-mpc as the paper built it (bench only)


class SolveStatus(StrEnum):
    """Outcome of one MPC solve, after our own feasibility check of the returned point."""

    OK = "ok"  # solver converged and the point satisfies every constraint to tolerance
    FAILED = "failed"  # a raw solve that was rejected (before any fallback is chosen)
    FALLBACK_SHIFTED = "fallback_shifted"  # solve failed; previous plan shifted by one step
    FALLBACK_BRAKE = "fallback_brake"  # solve failed and no previous plan left; braking input

    @property
    def is_fallback(self) -> bool:
        return self in (SolveStatus.FALLBACK_SHIFTED, SolveStatus.FALLBACK_BRAKE)


class ExitStatus(StrEnum):
    """Why a closed-loop run ended."""

    RUNNING = "running"
    GOAL_REACHED = "goal_reached"
    COLLISION = "collision"
    TIME_LIMIT = "time_limit"
    UNSTABLE = "unstable"  # the physics engine reported a bad state (e.g. MuJoCo's bad qacc)
    ERROR = "error"  # an exception ended the run (a bug); what was recorded up to it is kept
    INTERRUPTED = "interrupted"  # stopped by SIGINT (Ctrl-C) or SIGTERM; kept likewise
    KILLED = "killed"  # the process was killed (SIGKILL); `riskmpc recover` read its journal

    @property
    def is_terminal(self) -> bool:
        return self is not ExitStatus.RUNNING
