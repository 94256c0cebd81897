"""A small builder for CasADi NLPs with named, step-indexed variables and parameters.

It replaces do-mpc's string-addressed `'_x'` dictionaries with explicit blocks: every variable and
parameter block has a name, a shape and (for variables) an optional horizon step, so a solution
can be unpacked by name and shifted by one step for the warm start without knowing what the
block means.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from riskmpc.types import FloatArray

__all__ = ["Block", "Layout", "ProblemBuilder"]


@dataclass(frozen=True)
class Block:
    """A named slice of a flat vector; values are stored row-major with `shape`."""

    name: str
    start: int
    shape: tuple[int, ...]
    step: int | None = None  # horizon step the block belongs to, if any

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    @property
    def index(self) -> slice:
        return slice(self.start, self.start + self.size)


@dataclass
class Layout:
    """Where each named block lives inside a flat vector."""

    blocks: dict[str, Block] = field(default_factory=dict)
    size: int = 0

    def add(self, name: str, shape: tuple[int, ...], step: int | None = None) -> Block:
        if name in self.blocks:
            raise ValueError(f"block '{name}' is declared twice")
        block = Block(name, self.size, shape, step)
        self.blocks[name] = block
        self.size += block.size
        return block

    def get(self, vector: FloatArray, name: str) -> FloatArray:
        block = self.blocks[name]
        return np.asarray(vector[block.index]).reshape(block.shape)

    def set(self, vector: FloatArray, name: str, value: FloatArray | float) -> None:
        block = self.blocks[name]
        vector[block.index] = np.broadcast_to(np.asarray(value, dtype=float), block.shape).ravel()

    def shifted(self, vector: FloatArray, step_names: dict[str, str]) -> FloatArray:
        """Shift step-indexed blocks one step earlier; the last step keeps its own value.

        Args:
            vector: A flat solution.
            step_names: Maps each step-indexed block's name to the name of the same block one
                step later (absent for the last step).
        """
        out = np.array(vector, dtype=float, copy=True)
        for name, later in step_names.items():
            out[self.blocks[name].index] = vector[self.blocks[later].index]
        return out


def _symbol(name: str, shape: tuple[int, ...]) -> tuple[ca.SX, ca.SX]:
    """A flat symbol and its (rows, cols) view, row-major so numpy's ravel order matches."""
    rows, cols = (shape[0], 1) if len(shape) == 1 else shape
    flat = ca.SX.sym(name, rows * cols)
    return flat, (flat if len(shape) == 1 else ca.reshape(flat, cols, rows).T)


@dataclass
class _Entry:
    name: str
    flat: ca.SX
    shape: tuple[int, ...]
    lb: FloatArray
    ub: FloatArray
    key: tuple[int, int]
    step: int | None = None


_UNSTAGED = 1 << 30  # blocks declared outside any stage go last


class ProblemBuilder:
    """Collects decision variables, parameters, constraints and a cost, then builds an NLP.

    Blocks declared inside `with builder.stage(k):` are ordered stage by stage when the NLP is
    assembled: per stage its states, then its controls; per stage the gap-closing (dynamics)
    rows, then its path constraints. That is the layout structure-exploiting solvers (FATROP)
    need, and `structure()` reports the stage sizes; IPOPT does not care.
    """

    def __init__(self) -> None:
        self.p_layout = Layout()
        self._p: list[ca.SX] = []
        self._xs: list[_Entry] = []
        self._gs: list[_Entry] = []
        self._x_by_name: dict[str, ca.SX] = {}
        self._cost: ca.SX = ca.SX(0)
        self._step_successor: dict[str, str] = {}
        self._stage: int | None = None
        self._final: tuple[list[_Entry], list[_Entry], Layout, Layout] | None = None

    @contextmanager
    def stage(self, k: int) -> Iterator[None]:
        """Tag the blocks declared inside as belonging to stage k of the optimal control problem."""
        previous, self._stage = self._stage, k
        try:
            yield
        finally:
            self._stage = previous

    def _key(self, first: bool) -> tuple[int, int]:
        if self._final is not None:
            raise RuntimeError("the NLP is already assembled; declare everything before using it")
        return (_UNSTAGED if self._stage is None else self._stage, 0 if first else 1)

    def variable(
        self,
        name: str,
        shape: tuple[int, ...],
        lb: float | FloatArray = -np.inf,
        ub: float | FloatArray = np.inf,
        step: int | None = None,
        state: bool = False,
    ) -> ca.SX:
        """Declare a decision-variable block (a stage's state when `state`, else a control).

        `step` marks the block as belonging to a horizon step (for warm-start shifts).
        """
        if name in self._x_by_name:
            raise ValueError(f"block '{name}' is declared twice")
        flat, sym = _symbol(name, shape)
        self._xs.append(
            _Entry(
                name,
                flat,
                shape,
                np.broadcast_to(np.asarray(lb, float), shape).ravel(),
                np.broadcast_to(np.asarray(ub, float), shape).ravel(),
                self._key(state),
                step,
            )
        )
        self._x_by_name[name] = flat
        return sym

    def flat_variable(self, name: str) -> ca.SX:
        """The flat symbol of a declared variable block."""
        return self._x_by_name[name]

    def link_steps(self, name: str, later: str) -> None:
        """Record that block `later` is block `name` one horizon step on (for warm starts)."""
        self._step_successor[name] = later

    def parameter(self, name: str, shape: tuple[int, ...]) -> ca.SX:
        """Declare a parameter block (data set before each solve, never a rebuild)."""
        self.p_layout.add(name, shape)
        flat, sym = _symbol(name, shape)
        self._p.append(flat)
        return sym

    def constrain(
        self,
        name: str,
        expr: ca.SX,
        lb: float | FloatArray,
        ub: float | FloatArray,
        gap: bool = False,
    ) -> None:
        """Add lb <= expr <= ub (expr is flattened); `gap` marks dynamics x_{k+1} - F(x_k, u_k)."""
        flat = ca.vec(expr.T) if expr.shape[1] > 1 else expr
        n = flat.shape[0]
        self._gs.append(
            _Entry(
                name,
                flat,
                (n,),
                np.broadcast_to(np.asarray(lb, float), (n,)).copy(),
                np.broadcast_to(np.asarray(ub, float), (n,)).copy(),
                self._key(gap),
            )
        )

    def add_cost(self, expr: ca.SX) -> None:
        self._cost = self._cost + expr

    @property
    def step_successor(self) -> dict[str, str]:
        return dict(self._step_successor)

    def _assembled(self) -> tuple[list[_Entry], list[_Entry], Layout, Layout]:
        if self._final is None:
            xs = sorted(self._xs, key=lambda e: e.key)  # stable: declaration order within a key
            gs = sorted(self._gs, key=lambda e: e.key)
            x_layout, g_layout = Layout(), Layout()
            for e in xs:
                x_layout.add(e.name, e.shape, e.step)
            for e in gs:
                g_layout.add(e.name, e.shape)
            self._final = (xs, gs, x_layout, g_layout)
        return self._final

    @property
    def x_layout(self) -> Layout:
        return self._assembled()[2]

    @property
    def g_layout(self) -> Layout:
        return self._assembled()[3]

    def nlp(self) -> dict[str, ca.SX]:
        xs, gs, _, _ = self._assembled()
        return {
            "x": ca.vertcat(*[e.flat for e in xs]),
            "p": ca.vertcat(*self._p),
            "f": self._cost,
            "g": ca.vertcat(*[e.flat for e in gs]),
        }

    def bounds(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """lbx, ubx, lbg, ubg as flat arrays."""
        xs, gs, _, _ = self._assembled()
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0)  # noqa: E731
        return (
            cat([e.lb for e in xs]),
            cat([e.ub for e in xs]),
            cat([e.lb for e in gs]),
            cat([e.ub for e in gs]),
        )

    def structure(self) -> dict[str, object]:
        """FATROP's manual structure: horizon N and per-stage nx, nu, ng (each of length N+1).

        Raises:
            ValueError: Some block is outside a stage, or the gap rows of stage k do not match
                the states of stage k+1.
        """
        xs, gs, _, _ = self._assembled()
        if any(e.key[0] == _UNSTAGED for e in xs + gs):
            raise ValueError("every block must be declared inside a stage for FATROP")
        n = max(e.key[0] for e in xs + gs)
        size = lambda entries, k, r: sum(  # noqa: E731
            int(np.prod(e.shape)) for e in entries if e.key == (k, r)
        )
        nx = [size(xs, k, 0) for k in range(n + 1)]
        nu = [size(xs, k, 1) for k in range(n + 1)]
        ng = [size(gs, k, 1) for k in range(n + 1)]
        for k in range(n + 1):
            expected = nx[k + 1] if k < n else 0
            if size(gs, k, 0) != expected:
                raise ValueError(f"stage {k}: {size(gs, k, 0)} gap rows for {expected} next states")
        return {"N": n, "nx": nx, "nu": nu, "ng": ng}
