"""The exact Riemann solver against Toro's own test cases (Riemann Solvers and Numerical Methods for
Fluid Dynamics, Tables 4.1 and 4.3: gamma = 1.4), his vacuum solution, and the conservation laws."""
import math

import numpy as np
import pytest

from expansion.core.riemann import State, kinetic_energy_rate, sample, solve

# (left, right), (p*, u*, rho*_L, rho*_R) as Toro prints them (5-6 digits)
TORO = [
    (((1.0, 0.0, 1.0), (0.125, 0.0, 0.1)), (0.30313, 0.92745, 0.42632, 0.26557)),
    (((1.0, -2.0, 0.4), (1.0, 2.0, 0.4)), (0.00189, 0.00000, 0.02185, 0.02185)),
    (((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01)), (460.894, 19.5975, 0.57506, 5.99924)),
    (((1.0, 0.0, 0.01), (1.0, 0.0, 100.0)), (46.0950, -6.19633, 5.99242, 0.57511)),
    (((5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950)), (1691.64, 8.68975, 14.2823, 31.0426)),
]


@pytest.mark.parametrize("states, star", TORO, ids=[f"test{i + 1}" for i in range(5)])
def test_the_star_state_of_toros_test_cases(states, star):
    s = solve(State(*states[0]), State(*states[1]), gamma=1.4)
    # Toro prints 5-6 significant digits; test 5's input states are themselves rounded: 1e-5 relative
    for got, want in zip((s.p_star, s.u_star, s.rho_star_left, s.rho_star_right), star):
        assert got == pytest.approx(want, rel=2e-5, abs=6e-6)


def test_sods_profile_at_toros_output_time():
    # Toro's test 1 at t = 0.25 around x0 = 0.5: the waves sit at 0.5 + S t
    s = solve(State(1.0, 0.0, 1.0), State(0.125, 0.0, 0.1), gamma=1.4)
    assert s.left_wave == "rarefaction" and s.right_wave == "shock"
    assert s.speeds["left_head_speed"] == pytest.approx(-math.sqrt(1.4), rel=1e-12)
    assert s.speeds["right_shock_speed"] == pytest.approx(1.75216, rel=1e-5)
    rho, u, p = sample(s, [-2.0, -0.5, 0.5, 1.2, 1.8, 2.0])
    np.testing.assert_allclose(rho[[0, -1]], [1.0, 0.125])
    assert rho[2] == pytest.approx(0.42632, rel=1e-4) and rho[3] == pytest.approx(0.26557, rel=1e-4)
    assert np.all(np.diff(rho[:3]) < 0) and u[2] == pytest.approx(0.92745, rel=1e-4)


def test_the_solution_conserves_mass_momentum_and_energy_across_its_waves():
    # integrated over a box that holds every wave, mass, momentum and energy change only by the
    # fluxes at the box's ends (the undisturbed states): here equal and opposite
    g = 2.0
    L_, R_ = State(1.0, 0.0, 0.5), State(0.25, 0.0, 0.03125)
    s = solve(L_, R_, g)
    x = np.linspace(-3.0, 3.0, 600_001)
    mid = 0.5 * (x[1:] + x[:-1])
    rho, u, p = sample(s, mid)
    dx = np.diff(x)
    mass = np.sum(rho * dx)
    assert mass == pytest.approx(3.0 * 1.0 + 3.0 * 0.25 + (R_.rho * R_.u - L_.rho * L_.u), rel=1e-5)   # at t = 1
    mom = np.sum(rho * u * dx)
    assert mom == pytest.approx(L_.p - R_.p, rel=1e-5)          # the pressure difference pushes it
    E = np.sum((p / (g - 1) + 0.5 * rho * u * u) * dx)
    assert E == pytest.approx(3.0 * L_.p / (g - 1) + 3.0 * R_.p / (g - 1), rel=1e-5)   # no work at the ends
    assert kinetic_energy_rate(s) == pytest.approx(np.sum(0.5 * rho * u * u * dx), rel=1e-5)


def test_a_rarefaction_into_vacuum_has_its_front_at_two_c_over_gamma_minus_one():
    s = solve(State(1.0, 0.0, 0.5), State(0.0, 0.0, 0.0), gamma=2.0)   # c = 1: the free expansion's face
    assert s.right_wave == "vacuum" and s.speeds["front_speed"] == pytest.approx(2.0)
    rho, u, p = sample(s, [-1.5, -1.0, 0.0, 1.0, 1.999, 2.5])
    assert rho[0] == 1.0 and rho[-1] == 0.0 and rho[-2] == pytest.approx((4 / 9) * (1 - 1.999 / 2) ** 2, rel=1e-9)
    assert rho[2] == pytest.approx(4.0 / 9.0) and u[3] == pytest.approx(4.0 / 3.0)   # rho = (2 - xi)^2 / 9, u = 2(1 + xi)/3


def test_the_double_shock_tubes_interface():
    s = solve(State(1.0, 0.0, 0.5), State(0.25, 0.0, 0.03125), gamma=2.0)
    assert s.left_wave == "rarefaction" and s.right_wave == "shock"
    # the shock's Rankine-Hugoniot jump for gamma = 2: rho*/rho_R = (3 r + 1) / (r + 3), r = p*/p_R
    r = s.p_star / 0.03125
    assert s.rho_star_right / 0.25 == pytest.approx((3 * r + 1) / (r + 3), rel=1e-12)
    assert 1.0 < s.speeds["shock_speed"] < 1.25      # the shocks meet only after t = 0.2 L (at 0.249 L)
