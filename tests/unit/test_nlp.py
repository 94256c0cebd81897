"""The NLP builder: row-major blocks, one-step shifts, optimal-control stage order."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from riskmpc.solvers.nlp import Layout, ProblemBuilder


def test_matrix_blocks_are_row_major_like_numpy():
    nb = ProblemBuilder()
    m = nb.variable("m", (2, 3))
    nlp = nb.nlp()
    value = np.arange(6.0).reshape(2, 3)
    flat = nb.x_layout.get(np.arange(6.0), "m")
    np.testing.assert_array_equal(flat, value)
    f = ca.Function("f", [nlp["x"]], [m])
    np.testing.assert_array_equal(np.asarray(f(value.ravel())), value)


def test_shift_moves_each_step_block_one_step_earlier_and_keeps_the_last():
    layout = Layout()
    for k in range(3):
        layout.add(f"u.{k}", (2,), step=k)
    v = np.arange(6.0)
    shifted = layout.shifted(v, {"u.0": "u.1", "u.1": "u.2"})
    np.testing.assert_array_equal(shifted, [2, 3, 4, 5, 4, 5])


def test_blocks_are_ordered_by_stage_states_first_and_gap_rows_first():
    nb = ProblemBuilder()
    x0 = nb.parameter("x0", (1,))
    prev, u_prev = x0, None
    for k in range(3):
        with nb.stage(k):
            if k > 0:
                x = nb.variable(f"x.{k}", (1,), state=True)
                with nb.stage(k - 1):
                    nb.constrain(f"dyn.{k}", x - prev - u_prev, 0.0, 0.0, gap=True)
                nb.constrain(f"path.{k}", x, -1.0, 1.0)
                prev = x
            if k < 2:
                u_prev = nb.variable(f"u.{k}", (1,))
                nb.constrain(f"upath.{k}", u_prev, -1.0, 1.0)
    order = sorted(nb.x_layout.blocks, key=lambda n: nb.x_layout.blocks[n].start)
    assert order == ["u.0", "x.1", "u.1", "x.2"]
    rows = sorted(nb.g_layout.blocks, key=lambda n: nb.g_layout.blocks[n].start)
    assert rows == ["dyn.1", "upath.0", "dyn.2", "path.1", "upath.1", "path.2"]
    assert nb.structure() == {"N": 2, "nx": [0, 1, 1], "nu": [1, 1, 0], "ng": [1, 2, 1]}


def test_structure_rejects_unstaged_blocks_and_late_declarations():
    nb = ProblemBuilder()
    nb.variable("free", (1,))
    with pytest.raises(ValueError, match="inside a stage"):
        nb.structure()
    with pytest.raises(RuntimeError, match="already assembled"):
        nb.variable("late", (1,))
