"""Scores against the exact answer (core/exact.py): the exact fields score zero, a displaced copy scores
what it should, and the K errors are relative to K_exact at the end."""
import numpy as np
import pytest

from expansion.core import exact
from expansion.core.initial import DoubleShockTube


def _fields(state, t, L, n, shift=0.0):
    c = np.arange(n) + 0.5 - L / 2
    X, Y = np.meshgrid(c, c, indexing="ij")
    dA = np.ones_like(X)
    out = {}
    for name, k in exact.FIELDS.items():
        out[name] = (X, Y, exact.cell_mean(state, X + shift, np.ones_like(X), t, L, k), dA)
    return out


def test_the_exact_fields_score_zero_and_a_displaced_shock_its_share():
    d, L, n = DoubleShockTube(), 64.0, 64
    t = 0.2 * L
    assert all(v < 1e-14 for v in exact.field_errors(d, _fields(d, t, L, n), t, L).values())
    shifted = exact.field_errors(d, _fields(d, t, L, n, shift=1.0), t, L)
    # one unit's shift of every wave: the jumps' heights over the unit, relative to the whole
    rho = d.exact(np.linspace(-L / 2, L / 2, 100001), t, L)[0]
    jumps = np.abs(np.diff(rho)).sum()            # the total variation along x, per unit shift
    assert shifted["L1_rho"] == pytest.approx(jumps / np.abs(rho).sum() * (100001 / L), rel=0.05)


def test_k_errors_are_relative_to_the_exact_k_at_the_end():
    d, L, M = DoubleShockTube(), 32.0, 0.625 * 32 * 32
    t = np.linspace(0, 0.2 * L, 11)
    K = d.exact_K(t, L)
    got = exact.k_errors(d, t, K, L, M)
    assert got["K_end_rel"] == 0 and got["K_err_max"] == 0
    got = exact.k_errors(d, t, 0.9 * K, L, M)
    assert got["K_end_rel"] == pytest.approx(-0.1) and got["K_err_max"] == pytest.approx(0.1)
    assert got["K_end_over_M_exact"] == pytest.approx(0.3378457 * 0.2, rel=1e-6)


def test_profiles_average_over_y_in_strips_along_x():
    d, L, n = DoubleShockTube(), 32.0, 32
    f = _fields(d, 0.0, L, n)
    x, rho = exact.profiles(f, L, 16)["rho"]
    assert len(x) == 16 and np.allclose(rho, np.where(np.abs(x) < L / 4, 1.0, 0.25))
