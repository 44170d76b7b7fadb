import math

import numpy as np
import pytest

from expansion.core import kernels
from expansion.core.problem import Problem


def test_box_sides():
    p = Problem(32)
    assert p.box("particles") == pytest.approx(60.8)
    assert p.box("grid") == 32.0
    assert p.N == 1024


def test_continuum_E0_is_the_papers():
    # docs/physics.md 2: E0 = 0.27341 N (5 digits as printed)
    assert Problem(32).E0_per_mass() == pytest.approx(0.27341, abs=5e-6)


@pytest.mark.parametrize("n", [8, 33, 64])
def test_mapped_lattice_solves_the_map(n):
    p = Problem(n)
    x, L = p.lattice()
    q = np.unique(x[:, 0])
    k = 2 * math.pi / L
    F = q + 0.9 * np.sin(k * q) / k
    target = (np.arange(n) + 0.5) * L / n - L / 2
    np.testing.assert_allclose(F, target, atol=1e-11 * L)
    assert x.shape == (n * n, 2)
    assert np.all(np.abs(x) < L / 2)


def test_lattice_holds_equal_mass():
    # each particle's strip [midpoint below, midpoint above] holds 1/n of the 1-D mass
    p = Problem(40)
    q = p.mapped_coordinates(40, p.box("particles"))
    L = p.box("particles")
    k = 2 * math.pi / L
    cum = lambda x: (x + 0.9 * np.sin(k * x) / k) / L  # integral of f / (L / 1.9) from -L/2 shifted
    edges = p.mapped_coordinates(40, L, offset=0.0)
    shares = np.diff(np.append(cum(edges), cum(edges[0] + L)))
    np.testing.assert_allclose(shares, 1 / 40, rtol=1e-10)
    assert np.all((edges < q) & (q < np.append(edges[1:], L / 2)))


def test_sph_internal_energy_matches_E0_at_n32():
    # docs/physics.md 2 / issue: sum_i rho_i/2 = 0.27341 N within 0.5% (n = 32). At larger n the
    # self term w(0) in the sparse corners (spacing 19 > h) raises it by ~1% (docs/decisions.md, "Initial internal energy").
    p = Problem(32)
    x, L = p.lattice()
    E = kernels.summation_density(x, L, p.h).sum() / 2
    assert E / p.N == pytest.approx(0.27341, rel=5e-3)


@pytest.mark.parametrize("n, tol", [(32, 0.02), (64, 0.005)])
def test_smoothed_density_matches_f_f_away_from_corners(n, tol):
    # Where rho > 0.5 (spacing <= 1.4, many neighbours) the only error is the smoothing,
    # O((h/L)^2 |lap rho|/rho): 1.6% at n = 32, 0.4% at n = 64 (measured).
    p = Problem(n)
    x, L = p.lattice()
    rho = kernels.summation_density(x, L, p.h)
    exact = p.density(x[:, 0], x[:, 1], L)
    core = exact > 0.5
    assert np.max(np.abs(rho[core] / exact[core] - 1)) < tol


def test_smoothing_error_is_second_order():
    errs = []
    for n in (32, 64):
        p = Problem(n)
        x, L = p.lattice()
        rho = kernels.summation_density(x, L, p.h)
        exact = p.density(x[:, 0], x[:, 1], L)
        core = exact > 0.5
        errs.append(np.max(np.abs(rho[core] / exact[core] - 1)))
    assert 3.0 < errs[0] / errs[1] < 5.0  # (h/L)^2 halves twice when L doubles


def test_mapped_mesh_zone_mass():
    p = Problem(24)
    nodes, L = p.mapped_mesh()
    assert nodes[0] == pytest.approx(-L / 2)
    widths = np.diff(np.append(nodes, nodes[0] + L))
    k = 2 * math.pi / L
    F = lambda x: x + 0.9 * np.sin(k * x) / k
    mass_1d = np.diff(F(np.append(nodes, nodes[0] + L))) / 1.9
    np.testing.assert_allclose(mass_1d, L / 24 / 1.9, rtol=1e-10)
    assert np.all(widths > 0)


@pytest.mark.parametrize("kw", [dict(n=3), dict(n=32, name="nope"), dict(n=32, amplitude=1.0), dict(n=4.5)])
def test_bad_problem(kw):
    with pytest.raises(ValueError):
        Problem(**kw)
