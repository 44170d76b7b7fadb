"""The compiled kernels do their NumPy definitions' arithmetic (else their speed says nothing)."""
import numpy as np
import pytest

from expansion.methods.euler import solver as euler
from expansion.methods.lagrange import solver as lagrange
from expansion.methods.lagrange.reference import NumpyLagrange
from expansion.core import mesh as lagrange_mesh
from expansion.methods.euler import kernels as euler_kernels
from expansion.methods.lagrange import kernels as lagrange_kernels
from expansion.core.problem import Problem


def _euler_state(n=16, steps=10):
    s = euler.EulerSolver(Problem(n), euler.Params(eta=0.05))
    U = s.init()
    for _ in range(steps):
        U, _ = s.advance(U, s.max_dt(U))
    return s, U


@pytest.mark.parametrize("hyp,par", [(True, True), (True, False), (False, True)])
def test_compiled_euler_rhs_equals_the_numpy_form(hyp, par):
    s, U = _euler_state()
    ref = s.rhs_numpy(U, hyperbolic=hyp, parabolic=par)
    got = euler_kernels.euler_rhs(U, 0.05, 0.05 / 3, 0.05, hyp, par)
    assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))


@pytest.mark.parametrize("params", [{}, {"hourglass": 0.0}, {"viscosity": "none"}, {"controls": False},
                                    {"limiter": "none"}, {"viscosity": "zone"}, {"viscosity": "zone", "limiter": "none"}])
def test_compiled_lagrange_forces_equal_the_numpy_form(params):
    s = lagrange.LagrangeSolver(Problem(12, jitter=0.1, seed=4), lagrange.Params(**params))
    st = s.init()
    for _ in range(15):
        st, _ = s.advance(st, s.max_dt(st))
    ref, aux_ref = NumpyLagrange(Problem(12, jitter=0.1, seed=4), lagrange.Params(**params)).forces_numpy(
        st["X"], st["u"], st["e"], st["M"])
    got, aux = s.forces(st["X"], st["u"], st["e"], st["M"])
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert set(aux) == set(aux_ref)
    for k in aux:
        scale = max(np.max(np.abs(aux_ref[k])), 1e-300)
        assert np.max(np.abs(aux[k] - aux_ref[k])) <= 1e-12 * scale, k


@pytest.mark.parametrize("method,params", [("euler", {"integrator": "rkl2"}), ("euler", {}), ("lagrange", {})])
def test_runs_with_compiled_kernels_equal_the_numpy_runs(method, params, monkeypatch):
    from expansion.api import run
    from expansion.core.scene import Scene
    from expansion.methods.grid_driver import run_grid
    scene = Scene.table1().with_(t_end=12.0)
    fast = run(method, 24, scene=scene, save=False, **params)
    if method == "lagrange":      # the NumPy definition of every step, through the same loop
        slow = run_grid(NumpyLagrange(Problem(24), lagrange.Params(**params)), scene, 24.0)
    else:
        slow = run(method, 24, scene=scene, save=False, compiled=False, **params)
    assert len(fast.t) == len(slow.t) and fast.meta["steps"] == slow.meta["steps"]
    assert np.max(np.abs(fast["K"] - slow["K"])) <= 1e-11 * np.max(slow["K"])


def test_compiled_step_helpers_equal_their_numpy_forms():
    # the Lagrange predictor and corrector (corner forces in their (4, 2, n, n) layout) against the
    # NumPy gather and corner work of the solver's definition
    rng = np.random.default_rng(5)
    n, dt = 9, 0.3
    X, u, e = rng.normal(size=(n, n, 2)), rng.normal(size=(n, n, 2)), rng.random((n, n))
    F, m, M = rng.normal(size=(4, 2, n, n)), 1 + rng.random((n, n)), 1 + rng.random((n, n))
    f = F.transpose(0, 2, 3, 1)
    mesh = lagrange_mesh.Mesh(n, float(n))
    gather, work = mesh.gather(f), lambda v: np.sum(f * mesh.corner_values(v), axis=(0, -1))
    pad = lambda v: np.pad(v.transpose(2, 0, 1), ((0, 0), (0, 1), (0, 1)), mode="wrap")   # noqa: E731
    P, Xp = np.zeros((4, n + 1, n + 1)), pad(X)
    Xp[0, n, :] += n                       # the periodic images: x + L past the last row, y + L past the last column
    Xp[1, :, n] += n
    lagrange_kernels.pad_nodes(X, u, float(n), P)
    np.testing.assert_array_equal(P, np.concatenate([Xp, pad(u)]))
    Ph = np.zeros((4, n + 1, n + 1))
    eh = lagrange_kernels.predictor(X, u, e, F, pad(u), m, M, dt, float(n), Ph)
    want = np.zeros_like(Ph)
    lagrange_kernels.pad_nodes(X + 0.5 * dt * u, u + 0.5 * dt * gather / m[..., None], float(n), want)
    np.testing.assert_allclose(Ph, want, rtol=0, atol=1e-14)       # the half step's nodes, padded
    np.testing.assert_allclose(eh, e - 0.5 * dt * work(u) / M, rtol=0, atol=1e-14)
    U = np.zeros((2, n + 1, n + 1))
    X1, u1, e1 = lagrange_kernels.corrector(X, u, e, F, m, M, dt, U)
    ubar = u + 0.5 * dt * gather / m[..., None]
    np.testing.assert_allclose(u1, u + dt * gather / m[..., None], rtol=0, atol=1e-14)
    np.testing.assert_allclose(X1, X + dt * ubar, rtol=0, atol=1e-14)
    np.testing.assert_allclose(e1, e - dt * work(ubar) / M, rtol=0, atol=1e-14)
    np.testing.assert_allclose(U, pad(ubar), rtol=0, atol=1e-15)     # ubar, padded
    Y = [rng.normal(size=(4, 7, 7)) for _ in range(5)]
    want = 0.7 * Y[0] + 0.2 * Y[1] + (1.0 - 0.7 - 0.2) * Y[2] + 0.3 * Y[3] + -0.1 * Y[4]
    np.testing.assert_allclose(euler_kernels.rkl2_stage(*Y, 0.7, 0.2, 0.3, -0.1), want, rtol=0, atol=1e-14)
