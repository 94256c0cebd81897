"""A small builder for CasADi NLPs with named, step-indexed variables and parameters.

It replaces do-mpc's string-addressed `'_x'` dictionaries with explicit blocks: every variable and
parameter block has a name, a shape and (for variables) an optional horizon step, so a solution
can be unpacked by name and shifted by one step for the warm start without knowing what the
block means.
"""

from __future__ import annotations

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


class ProblemBuilder:
    """Collects decision variables, parameters, constraints and a cost, then builds an nlpsol."""

    def __init__(self) -> None:
        self.x_layout = Layout()
        self.p_layout = Layout()
        self.g_layout = Layout()
        self._x: list[ca.SX] = []
        self._x_by_name: dict[str, ca.SX] = {}
        self._lbx: list[FloatArray] = []
        self._ubx: list[FloatArray] = []
        self._p: list[ca.SX] = []
        self._g: list[ca.SX] = []
        self._lbg: list[FloatArray] = []
        self._ubg: list[FloatArray] = []
        self._cost: ca.SX = ca.SX(0)
        self._step_successor: dict[str, str] = {}

    def variable(
        self,
        name: str,
        shape: tuple[int, ...],
        lb: float | FloatArray = -np.inf,
        ub: float | FloatArray = np.inf,
        step: int | None = None,
    ) -> ca.SX:
        """Declare a decision-variable block; `step` marks it as belonging to a horizon step."""
        self.x_layout.add(name, shape, step)
        flat, sym = _symbol(name, shape)
        self._x.append(flat)
        self._x_by_name[name] = flat
        self._lbx.append(np.broadcast_to(np.asarray(lb, float), shape).ravel())
        self._ubx.append(np.broadcast_to(np.asarray(ub, float), shape).ravel())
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
        self, name: str, expr: ca.SX, lb: float | FloatArray, ub: float | FloatArray
    ) -> None:
        """Add lb <= expr <= ub (expr is flattened)."""
        flat = ca.vec(expr.T) if expr.shape[1] > 1 else expr
        n = flat.shape[0]
        self.g_layout.add(name, (n,))
        self._g.append(flat)
        self._lbg.append(np.broadcast_to(np.asarray(lb, float), (n,)).copy())
        self._ubg.append(np.broadcast_to(np.asarray(ub, float), (n,)).copy())

    def add_cost(self, expr: ca.SX) -> None:
        self._cost = self._cost + expr

    @property
    def step_successor(self) -> dict[str, str]:
        return dict(self._step_successor)

    def nlp(self) -> dict[str, ca.SX]:
        return {
            "x": ca.vertcat(*self._x),
            "p": ca.vertcat(*self._p),
            "f": self._cost,
            "g": ca.vertcat(*self._g),
        }

    def bounds(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """lbx, ubx, lbg, ubg as flat arrays."""
        return (
            np.concatenate(self._lbx),
            np.concatenate(self._ubx),
            np.concatenate(self._lbg) if self._lbg else np.zeros(0),
            np.concatenate(self._ubg) if self._ubg else np.zeros(0),
        )
