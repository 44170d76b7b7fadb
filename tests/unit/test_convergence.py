"""The extrapolations, on manufactured sequences with known limits and orders."""
import math

import numpy as np
import pytest

from expansion.core import convergence as cv


@pytest.mark.parametrize("p", [1.0, 2.0, 0.5])
def test_richardson_recovers_the_limit_and_the_order_of_a_power_law(p):
    h = np.array([1 / 16, 1 / 32, 1 / 64, 1 / 128])
    values = list(0.25 + 3.0 * h ** p)
    assert cv.observed_order(*values[-3:]) == pytest.approx(p, rel=1e-12)
    got = cv.richardson_ladder(values)
    assert got["asymptotic"] and got["value"] == pytest.approx(0.25, abs=1e-12) and got["err"] < 1e-12
    curves = [np.full(5, v) * np.arange(1, 6) for v in values]           # curves extrapolate pointwise
    np.testing.assert_allclose(cv.richardson_ladder(curves)["value"], 0.25 * np.arange(1, 6), atol=1e-12)


def test_outside_the_asymptotic_range_the_finest_value_stands_with_its_last_change():
    got = cv.richardson_ladder([1.0, 1.5, 1.2, 1.6])          # changes that do not shrink
    assert not got["asymptotic"] and got["value"] == 1.6 and got["err"] == pytest.approx(0.4)


def test_linear_fit_and_the_forms_recover_their_own_laws():
    x = 1.0 / np.array([24.0, 48.0, 96.0, 192.0])
    a, err, b = cv.linear_fit(x, 0.11 - 0.5 * x)
    assert a == pytest.approx(0.11, abs=1e-14) and b == pytest.approx(-0.5) and err < 1e-12
    assert cv.fit_form("quadratic", x, 0.11 - 0.5 * x + 3.0 * x * x)[0] == pytest.approx(0.11, abs=1e-12)
    assert cv.fit_form("order", x, 0.11 - 2.0 * x ** 1.5)[0] == pytest.approx(0.11, abs=1e-12)
    assert math.isnan(cv.fit_form("order", x, np.array([1.0, 2.0, 3.0, 4.0]))[0])   # not converging


def test_the_limit_uses_the_asymptotic_range_and_refuses_a_turn():
    sizes = [12, 24, 48, 96, 192, 384]
    x = [1.0 / n for n in sizes]
    y = [0.05, 0.12] + [0.11 - 40.0 / n ** 2 for n in sizes[2:]]
    got = cv.limit(x, y, sizes)
    assert got["sizes"] == [48, 96, 192, 384] and got["value"] == pytest.approx(0.11, abs=1e-6)
    turned = cv.limit(x[:5], [0.10, 0.105, 0.108, 0.109, 0.107], sizes[:5])
    assert turned["value"] is None and "turns down at 192^2" in turned["why"]
