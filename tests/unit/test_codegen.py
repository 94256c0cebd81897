"""Compiled model functions: equal to CasADi's own evaluation, cached, and a clear fallback."""

from __future__ import annotations

import stat

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

from riskmpc.config import MPCConfig, SolverConfig
from riskmpc.control.halfspace import HalfspaceController
from riskmpc.dynamics import FIREFLY, DoubleIntegrator, Quadrotor, codegen, rk4_step
from riskmpc.dynamics.codegen import NumpyFunction, compiled


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RISKMPC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("RISKMPC_CODEGEN", raising=False)
    monkeypatch.setitem(codegen.STATUS, "model_code", "not used")
    return tmp_path / "cache"


def _quadrotor_jacobians() -> ca.Function:
    dyn = Quadrotor(FIREFLY)
    step = rk4_step(dyn, 0.1)
    x, u = ca.SX.sym("x", dyn.n_x), ca.SX.sym("u", dyn.n_u)
    nxt = step(x, u)
    return ca.Function("lin", [x, u], [nxt, ca.jacobian(nxt, x), ca.jacobian(nxt, u)])


def test_a_compiled_function_returns_what_casadi_evaluates_bit_for_bit(cache):
    f = _quadrotor_jacobians()
    assert codegen.model_code().startswith("compiled: ")  # before any is built
    fast = NumpyFunction(compiled(f).map(7))
    assert codegen.STATUS["model_code"].startswith("compiled")
    rng = np.random.default_rng(3)
    X = 0.3 * rng.standard_normal((12, 7))
    U = rng.uniform(0.0, 20.0, (4, 7))
    want = [np.asarray(out) for out in f.map(7)(X, U)]  # CasADi's virtual machine
    got = fast(X, U)
    assert [g.shape for g in got] == [w.shape for w in want]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_compiled_code_is_built_once_and_kept_by_a_key_of_the_code(cache):
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    compiled(rk4_step(dyn, 0.1))
    (library,) = cache.glob("*.so")
    built = library.stat().st_mtime_ns
    compiled(rk4_step(dyn, 0.1))  # the same code: loaded, not built again
    assert [p.name for p in cache.glob("*.so")] == [library.name]
    assert library.stat().st_mtime_ns == built
    compiled(rk4_step(dyn, 0.05))  # another dt is another function
    assert len(list(cache.glob("*.so"))) == 2


def test_without_a_compiler_the_function_runs_interpreted_with_one_warning(cache, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    # What a sweep's parent records, before any function is built in it.
    assert codegen.model_code().startswith("interpreted: no C compiler")
    f = _quadrotor_jacobians()
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        same = compiled(f)
    assert same is f
    assert codegen.STATUS["model_code"].startswith("interpreted: no C compiler")
    assert not cache.exists()
    monkeypatch.setenv("RISKMPC_CODEGEN", "0")
    assert compiled(f) is f  # no second warning: pytest turns riskmpc's RuntimeWarnings to errors


def test_a_cache_that_cannot_be_written_runs_interpreted(cache, monkeypatch):
    cache.parent.mkdir(exist_ok=True)
    cache.write_text("a file where the cache's folder should be")
    f = _quadrotor_jacobians()
    with pytest.warns(RuntimeWarning, match="cannot build in"):
        assert compiled(f) is f


def test_a_compiler_that_fails_on_the_code_is_an_error_not_a_silent_fallback(
    cache, tmp_path, monkeypatch
):
    fake = tmp_path / "fake-cc"
    fake.write_text(
        '#!/bin/sh\n[ "$1" = --version ] && { echo fake 1.0; exit 0; }\necho broken >&2\nexit 1\n'
    )
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(RuntimeError, match="compiling .* failed .*broken"):
        compiled(_quadrotor_jacobians())
    assert not list(cache.glob("*.so"))  # nothing half-built is left to be loaded later


def test_numpy_function_densifies_takes_vectors_and_checks_its_arguments():
    x = ca.SX.sym("x", 3)
    y = ca.SX.sym("y", 2, 2)
    f = ca.Function("f", [x, y], [ca.diag(x), y @ x[:2]])  # a sparse first output
    call = NumpyFunction(f)
    d, v = call(np.array([1.0, 2.0, 3.0]), np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_array_equal(d, np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(v, [[5.0], [11.0]])
    d[0, 0] = 99.0  # the result is the caller's: the next call does not overwrite it
    call(np.zeros(3), np.zeros((2, 2)))
    assert d[0, 0] == 99.0
    with pytest.raises(ValueError, match="expected 2 arguments"):
        call(np.zeros(3))
    s = ca.SX.sym("s", ca.Sparsity.diag(3))
    with pytest.raises(ValueError, match="not dense"):
        NumpyFunction(ca.Function("g", [s], [s]))


def test_the_compiled_riccati_recursion_converges_to_the_discrete_riccati_gain(cache):
    """Long horizon, time-invariant model: the first gain of the finite-horizon LQR is the
    stationary gain of SciPy's discrete algebraic Riccati solution."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    T = 200
    c = HalfspaceController(dyn, MPCConfig(horizon=T), SolverConfig())
    step = rk4_step(dyn, c.config.dt)
    x, u = ca.SX.sym("x", dyn.n_x), ca.SX.sym("u", dyn.n_u)
    A = np.asarray(ca.Function("A", [x, u], [ca.jacobian(step(x, u), x)])(0, 0))
    B = np.asarray(ca.Function("B", [x, u], [ca.jacobian(step(x, u), u)])(0, 0))
    K = c._lqr((np.repeat(A[None], T, 0), np.repeat(B[None], T, 0)))
    Q, R = np.diag(c._q), np.diag(c._r)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    stationary = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(K[0], stationary, atol=1e-8)
    assert np.abs(K[-1] - stationary).max() > 1e-3  # the last gain still sees the terminal weight


def _riccati_recursion(A, B, Q, R, P):
    """K_l of NumPy's backward recursion from P_T = P (A, B: (T, n, n), (T, n, m))."""
    gains = np.zeros((len(A), B.shape[2], A.shape[1]))
    for l in reversed(range(len(A))):
        K = -np.linalg.solve(R + B[l].T @ P @ B[l], B[l].T @ P @ A[l])
        gains[l] = K
        P = Q + A[l].T @ P @ (A[l] + B[l] @ K)
        P = 0.5 * (P + P.T)
    return gains


def _time_varying_model(dyn, T):
    rng = np.random.default_rng(5)
    A = np.eye(dyn.n_x) + 0.1 * rng.normal(size=(T, dyn.n_x, dyn.n_x))
    return A, 0.1 * rng.normal(size=(T, dyn.n_x, dyn.n_u))


def test_the_lqr_gains_of_a_time_varying_model_are_the_riccati_recursion(cache):
    """Short horizon, a different (A_l, B_l) at every step, no terminal weight: each gain K_l
    is NumPy's backward recursion from P_T = Q, K_l = -(R + B_l^T P B_l)^-1 B_l^T P A_l,
    P <- Q + A_l^T P (A_l + B_l K_l)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    T = 6
    c = HalfspaceController(dyn, MPCConfig(horizon=T, terminal_velocity_weight=0.0), SolverConfig())
    A, B = _time_varying_model(dyn, T)
    Q, R = np.diag(c._q), np.diag(c._r)
    expected = _riccati_recursion(A, B, Q, R, Q)
    np.testing.assert_allclose(c._lqr((A, B)), expected, rtol=1e-9, atol=1e-11)


def test_the_lqr_s_terminal_cost_is_w_t_times_the_velocity_sum_squared(cache):
    """With the terminal weight: P_T = Q + w_T 1 1^T on the velocity block, w_T (vx+vy+vz)^2,
    the shipped choice (`HalfspaceController._lqr`: the QP's w_T ||v_T||^2 made the 32-robot
    circle collide more often, docs/data/lqr-seeds)."""
    dyn = DoubleIntegrator(dim=3, max_accel=3.0, max_speed=2.0)
    T = 6
    c = HalfspaceController(dyn, MPCConfig(horizon=T), SolverConfig())
    A, B = _time_varying_model(dyn, T)
    Q, R = np.diag(c._q), np.diag(c._r)
    velocity = np.isin(dyn.state_names, ["vx", "vy", "vz"]).astype(float)
    assert c.config.terminal_velocity_weight > 0 and velocity.sum() == 3
    P = Q + c.config.terminal_velocity_weight * np.outer(velocity, velocity)
    np.testing.assert_allclose(c._lqr((A, B)), _riccati_recursion(A, B, Q, R, P), rtol=1e-9)
    diagonal = Q + c.config.terminal_velocity_weight * np.diag(velocity)  # the QP's cost
    assert np.abs(c._lqr((A, B))[-1] - _riccati_recursion(A, B, Q, R, diagonal)[-1]).max() > 1e-3
