"""The initial states (core/initial.py): a scene is a state, and every discretisation starts from it."""
import numpy as np
import pytest

from expansion.core import kernels
from expansion.core.initial import Cosine, DoubleShockTube, TopHat
from expansion.core.problem import Problem


def test_the_double_shock_tubes_sizes_masses_and_energy():
    p = Problem(64, name="riemann")
    assert p.box("grid") == 64 and p.mass("grid") == pytest.approx(0.625 * 64 * 64)
    L = p.box("particles")
    assert L == 80 and p.particles() == 4000 and p.mass("particles") == 4000   # N = 5 L^2 / 8, about n^2
    assert p.E0_per_mass() == pytest.approx((0.5 * 0.5 + 0.5 * 0.25 ** 2 * 0.5) / 0.625)   # 0.425


def test_the_double_shock_tubes_lattice_has_spacing_1_and_2_and_the_slab_densities():
    p = Problem(64, name="riemann")
    x, L = p.lattice()
    assert x.shape == (p.particles(), 2) and np.all(np.abs(x) < L / 2)
    dense = np.abs(x[:, 0]) < L / 4
    assert dense.sum() == L * L / 2 and (~dense).sum() == (L / 2) ** 2 / 2
    assert set(np.round(np.diff(np.unique(x[dense, 1])), 12)) == {1.0}
    assert set(np.round(np.diff(np.unique(x[~dense, 1])), 12)) == {2.0}
    # the summation density, away from the interfaces (more than h): 1 and 1/4 to the lattice sum's own
    # error, which grows as h / spacing falls (measured: 9e-5 at 6 spacings, 2.9e-3 at 3)
    rho = kernels.summation_density(x, L, p.h)
    far = np.abs(np.abs(x[:, 0]) - L / 4) > p.h + 1
    assert np.allclose(rho[far & dense], 1.0, rtol=3e-4) and np.allclose(rho[far & ~dense], 0.25, rtol=4e-3)


def test_exact_cell_averages_hold_the_mass_on_any_grid():
    # n = 30: the slab's edges fall inside cells; the averages are their overlaps, and the total mass is exact
    for n in (30, 32):
        p = Problem(n, name="riemann")
        rho, rho_e = p.cell_averages()
        assert rho.sum() == pytest.approx(p.mass("grid"), rel=1e-13)
        assert rho_e.sum() == pytest.approx(p.E0_per_mass() * p.mass("grid"), rel=1e-13)
    f = TopHat(1.0, 0.25)
    assert f.mean(np.array([7.0]), np.array([8.0]), 30.0)[0] == pytest.approx(0.5 * 1.0 + 0.5 * 0.25)
    assert f(np.array([7.5, -7.5, 0.0, 10.0]), 30.0).tolist() == [0.625, 0.625, 1.0, 0.25]   # the mean on a jump


def test_the_sinusoids_factor_averages_exactly():
    f, L = Cosine(0.9), 48.0
    lo, hi = np.array([-3.0]), np.array([-2.0])
    xs = np.linspace(-3.0, -2.0, 200_001)
    for power in (1, 2):
        assert f.mean(lo, hi, L, power)[0] == pytest.approx(np.trapezoid(f(xs, L) ** power, xs), rel=1e-10)


def test_the_grids_start_from_the_state_every_zone_mass_and_energy_exact():
    from expansion.methods.euler.solver import EulerSolver, Params as EP
    from expansion.methods.lagrange.solver import LagrangeSolver, Params as LP
    p = Problem(32, name="riemann")
    U = EulerSolver(p, EP()).init()
    assert U[0].sum() == pytest.approx(p.mass("grid"), rel=1e-13) and not U[1:3].any()
    s = LagrangeSolver(p, LP()).init()
    assert s["M"].sum() == pytest.approx(p.mass("grid"), rel=1e-13)
    assert np.allclose(s["e"], 0.5 * s["M"])      # unit zones: e = rho/2


def test_the_exact_solution_is_two_mirror_copies_and_k_grows_linearly():
    d, L = DoubleShockTube(), 64.0
    x = np.linspace(0.01, L / 2 - 0.01, 257)
    rho, u, P = d.exact(x, 0.2 * L, L)
    mirror = d.exact(-x, 0.2 * L, L)
    assert np.array_equal(rho, mirror[0]) and np.array_equal(u, -mirror[1]) and np.array_equal(P, mirror[2])
    assert d.exact_K(0.2 * L, L) == pytest.approx(2 * d.exact_K(0.1 * L, L))
    rho0, _, P0 = d.exact(x, 0.0, L)
    assert np.allclose(P0, 0.5 * rho0 ** 2)
