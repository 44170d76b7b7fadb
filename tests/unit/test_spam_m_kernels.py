"""The SPAM_M pair loops against a direct O(N^2) evaluation of docs/physics.md's equations."""

import numpy as np
import pytest

from expansion.core import kernels
from expansion.methods.spam_m import equations

H = 6.0


def _reference(x, v, e, alpha, beta, eps):
    d = x[:, None, :] - x[None, :, :]
    r = np.sqrt((d ** 2).sum(-1))
    w = kernels.lucy_w(r, H)
    rho = w.sum(1)  # self term: w(0) on the diagonal
    with np.errstate(invalid="ignore", divide="ignore"):
        grad = np.where(r[..., None] > 0, kernels.lucy_dwdr(r, H)[..., None] * d / r[..., None], 0.0)
    vij = v[:, None, :] - v[None, :, :]
    vr = (vij * d).sum(-1)
    mu = H * vr / (r ** 2 + 0.01 * H * H)
    c = np.sqrt(2 * e)
    Pi = np.where(vr < 0, (-alpha * 0.5 * (c[:, None] + c[None, :]) * mu + beta * mu ** 2)
                  / (0.5 * (rho[:, None] + rho[None, :])), 0.0)
    coef = (e / rho)[:, None] + (e / rho)[None, :] + Pi
    a = -(coef[..., None] * grad).sum(1)
    edot = 0.5 * (coef * (vij * grad).sum(-1)).sum(1)
    edot_own = (((e / rho)[:, None] + 0.5 * Pi) * (vij * grad).sum(-1)).sum(1)   # the "own" split
    xsph = eps * ((w / (0.5 * (rho[:, None] + rho[None, :])))[..., None] * (-vij)).sum(1)
    smoothed = (w[..., None] * v[None, :, :]).sum(1) / w.sum(1)[:, None] - v
    return rho, a, edot, xsph, smoothed, edot_own


@pytest.fixture
def cloud():
    rng = np.random.default_rng(7)
    x = rng.uniform(0, 25, size=(160, 2))
    v = rng.normal(scale=0.3, size=(160, 2))
    e = rng.uniform(0.05, 0.5, size=160)
    return x, v, e


def test_rates_match_direct_sums(cloud):
    x, v, e = cloud
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x).copy()
    a, edot, dv = vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", 1.0)
    R = _reference(x, v, e, 1.0, 2.0, 1.0)
    np.testing.assert_allclose(rho, R[0], rtol=1e-12)
    np.testing.assert_allclose(a, R[1], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(edot, R[2], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(dv, R[3], rtol=1e-9, atol=1e-14)
    _, _, sm = vl.rates(x, v, rho, e, 1.0, 2.0, "smoothed")
    np.testing.assert_allclose(sm, R[4], rtol=1e-9, atol=1e-14)


def test_conservation_in_the_pair_sums(cloud):
    x, v, e = cloud
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x)
    a, edot, dv = vl.rates(x, v, rho, e, 1.0, 2.0, "xsph")
    scale = np.abs(a).max()
    assert np.abs(a.sum(0)).max() < 1e-12 * scale * len(x)       # momentum
    assert np.abs(dv.sum(0)).max() < 1e-12 * np.abs(dv).max() * len(x)  # XSPH moves no momentum
    # d/dt (sum v^2/2 + sum e) = sum v.a + sum edot = 0: the viscosity only converts energy
    assert abs((v * a).sum() + edot.sum()) < 1e-12 * np.abs(v * a).sum()


def test_viscous_heating_is_never_negative(cloud):
    # Pi_ij > 0 and v_ij . grad_i w_ij > 0 for approaching pairs, Pi = 0 otherwise: the viscosity's
    # share of de/dt is >= 0 for every particle, and > 0 somewhere when pairs approach
    x, v, e = cloud
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x).copy()
    with_visc = vl.rates(x, v, rho, e, 1.0, 2.0)[1].copy()
    without = vl.rates(x, v, rho, e, 0.0, 0.0)[1].copy()
    heat = with_visc - without
    assert np.all(heat >= -1e-15) and heat.sum() > 0


def test_viscosity_heats_only_approaching_pairs():
    x = np.array([[0.0, 0.0], [2.0, 0.0]])
    e = np.array([0.3, 0.3])
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(2))
    rho = vl.density(x)
    apart = np.array([[-0.1, 0.0], [0.1, 0.0]])
    edot = lambda v, alpha, beta: vl.rates(x, v, rho, e, alpha, beta)[1].copy()  # results are reused buffers
    ed0, ed1 = edot(apart, 0.0, 0.0), edot(apart, 1.0, 2.0)
    np.testing.assert_array_equal(ed0, ed1)                      # receding: Pi = 0
    ed2, ed3 = edot(-apart, 1.0, 2.0), edot(-apart, 0.0, 0.0)
    assert np.all(ed2 > ed3)                                     # approaching: heated


def test_list_rebuilds_only_when_needed(cloud):
    x, _, _ = cloud
    vl = equations.VerletList(H, 1.0)
    ids = np.arange(len(x))
    vl.update(x, ids)
    vl.update(x + np.array([0.4, 0.0]), ids)  # moved less than skin/2 = 0.5
    assert vl.builds == 1
    vl.update(x + np.array([0.6, 0.0]), ids)
    assert vl.builds == 2
    vl.update(x[::-1].copy(), ids[::-1].copy())  # atoms re-ordered (LAMMPS sorted them)
    assert vl.builds == 3


def test_the_threaded_list_build_holds_exactly_the_pairs_within_range():
    """Each row i of the half list: every j > i within rc, nothing else, each once (rows are counted
    and filled on the threads)."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 40, size=(900, 2))
    rc = H + 1.0
    start, nbr = equations._csr_open(x, rc)
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    for i in range(len(x)):
        row = nbr[start[i]:start[i + 1]]
        assert len(set(row.tolist())) == len(row)
        expected = {j for j in np.nonzero(d2[i] < rc * rc)[0].tolist() if j > i}
        assert set(row.tolist()) == expected


def test_rates_over_the_density_pass_pairs_inside_h_are_the_same_bit_for_bit(cloud):
    x, v, e = cloud
    vl = equations.VerletList(H, 2.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x).copy()
    whole = [a.copy() for a in vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", 1.0)]
    inside = vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", 1.0, inside=True)
    assert all(np.array_equal(a, b) for a, b in zip(whole, inside))
    assert int(vl._buf["count"].sum()) < vl.start[-1]           # the skin's pairs were skipped
    with pytest.raises(ValueError, match="density"):
        vl.rates(x.copy(), v, rho, e, 1.0, 2.0, "xsph", 1.0, inside=True)   # other positions than density's


# -- the energy equation's split and positivity (SPAM_M at 512^2) ---------------------------------

def test_own_energy_split_matches_its_direct_sum_and_conserves_the_same_total(cloud):
    x, v, e = cloud
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x).copy()
    a_sym, ed_sym, _ = (r.copy() for r in vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", energy="symmetric"))
    a_own, ed_own, _ = (r.copy() for r in vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", energy="own"))
    np.testing.assert_array_equal(a_own, a_sym)                  # the forces do not change
    np.testing.assert_allclose(ed_own, _reference(x, v, e, 1.0, 2.0, 1.0)[5], rtol=1e-9, atol=1e-14)
    # the same total: sum edot = -sum v.a in both splits
    assert abs(ed_own.sum() - ed_sym.sum()) < 1e-12 * np.abs(ed_sym).sum()
    assert abs((v * a_own).sum() + ed_own.sum()) < 1e-12 * np.abs(v * a_own).sum()


def test_a_cold_particle_outrunning_its_neighbours_is_cooled_through_zero_only_by_the_symmetric_split():
    # what stopped SPAM_M at 512^2 (t = 451.2): particle 13, with 4 to 7 neighbours within h in the
    # rarefied corner, 0.7 faster than their mean; its own P/rho^2 term vanished with its e while
    # the neighbours' term kept de/dt at -0.016. Here: a particle moving away from a small cluster.
    x = np.array([[0.0, 0.0], [-2.0, 0.5], [-2.0, -0.5], [-3.0, 0.0], [-1.5, 1.5]])
    v = np.array([[0.7, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    vl = equations.VerletList(H, 1.0)
    vl.update(x, np.arange(len(x)))
    rho = vl.density(x).copy()
    for e0 in (1e-2, 1e-6, 1e-10):
        e = np.array([e0, 0.2, 0.2, 0.2, 0.2])
        sym = vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", energy="symmetric")[1][0]
        own = vl.rates(x, v, rho, e, 1.0, 2.0, "xsph", energy="own")[1][0]
        assert sym < -1e-3                    # cooled at a rate that does not vanish with e0
        assert own < 0 and abs(own) <= 10 * e0   # cooled in proportion to its own e
