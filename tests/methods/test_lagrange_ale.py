"""Lagrange's ALE (rezone and remap) and its time-step control: conservation, exactness, the mesh
never made worse, and the long runs that failed without them."""
import numpy as np
import pytest

import expansion
from expansion.core import mesh as lagrange_mesh
from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods.lagrange import ale
from expansion.methods.lagrange import solver as lagrange


def _state(n=16, seed=1, move=0.15):
    """The mapped mesh, e = rho/2, a random velocity field, and a random move of every node by up to
    ``move`` of a unit zone (the mesh stays valid)."""
    s = lagrange.LagrangeSolver(Problem(n), lagrange.Params())
    st = s.init()
    rng = np.random.default_rng(seed)
    u = rng.normal(size=st["X"].shape)
    X1 = st["X"] + move * rng.uniform(-1, 1, size=st["X"].shape) * 0.3
    return s, st, u, X1


def _totals(X, M, e, u):
    m = ale.node_mass(M)
    K = 0.5 * np.sum(m * np.sum(u * u, axis=-1))
    return M.sum(), np.sum(m[..., None] * u, axis=(0, 1)), K, np.sum(M * e)


@pytest.mark.parametrize("order", [1, 2])
def test_remap_conserves_mass_momentum_and_total_energy_to_round_off(order):
    s, st, u, X1 = _state()
    M1, e1, u1, mass, dK, amin = ale.remap(st["X"], X1, s.L, st["M"], st["e"], u, order)
    m0, p0, K0, U0 = _totals(st["X"], st["M"], st["e"], u)
    m1, p1, K1, U1 = _totals(X1, M1, e1, u1)
    assert abs(m1 - m0) <= 1e-14 * m0
    assert np.abs(p1 - p0).max() <= 1e-13 * np.abs(u).sum()
    assert abs((K1 + U1) - (K0 + U0)) <= 1e-13 * (K0 + U0)
    assert dK == pytest.approx(K0 - K1, rel=1e-10) and dK > 0     # the remap dissipates: heat, reported
    assert mass > 0 and amin > 0


def test_remap_is_exact_for_uniform_fields_and_the_identity_for_no_move():
    s, st, u, X1 = _state(seed=2)
    A0, _ = lagrange_mesh.area_and_gradient(s.mesh.corners(st["X"]))
    A1, _ = lagrange_mesh.area_and_gradient(s.mesh.corners(X1))
    M1, e1, u1, _, dK, _ = ale.remap(st["X"], X1, s.L, 0.3 * A0, np.full_like(A0, 0.7), np.ones_like(u) * [0.2, -0.1], 2)
    np.testing.assert_allclose(M1 / A1, 0.3, rtol=1e-13)         # the swept areas are exactly the area changes
    np.testing.assert_allclose(e1, 0.7, rtol=1e-13)
    np.testing.assert_allclose(u1, np.ones_like(u) * [0.2, -0.1], rtol=1e-12)
    assert abs(dK) < 1e-13
    M2, e2, u2, mass, _, _ = ale.remap(st["X"], st["X"], s.L, st["M"], st["e"], u, 2)
    assert mass == 0 and np.array_equal(M2, st["M"]) and np.array_equal(e2, st["e"]) and np.array_equal(u2, u)


def test_remap_reuses_its_scratch_arrays_without_carrying_anything_over():
    # the scratch arrays live for the process and a call resets only the entries it uses: a remap
    # after others (a larger move, the other order, an identity) equals the same remap on fresh arrays
    s, st, u, X1 = _state(seed=3)
    n = st["M"].shape[0]
    part = st["X"].copy()
    part[3:6, 9:12] = X1[3:6, 9:12]                  # touches a few zones only
    args = lambda X: (st["X"], X, s.L, st["M"], st["e"], u)
    ale._SCRATCH.pop(n, None)
    fresh = [ale.remap(*args(part), order) for order in (1, 2)]
    for order in (1, 2):
        ale.remap(*args(X1), 2)                      # every zone touched: the whole scratch written
        ale.remap(*args(X1), 1)
        ale.remap(*args(st["X"]), 2)
        again = ale.remap(*args(part), order)
        for a, b in zip(fresh[order - 1], again):
            assert np.array_equal(a, b)
    assert not ale._scratch(n)[-1].any()             # the node mask is left clear


def _centroid(C):
    """The area centroid of each quad (corners C, shape (4, n, n, 2))."""
    x, y = C[..., 0], C[..., 1]
    xn, yn = np.roll(x, -1, 0), np.roll(y, -1, 0)
    cross = x * yn - xn * y
    A = cross.sum(0) / 2
    return np.stack([((x + xn) * cross).sum(0), ((y + yn) * cross).sum(0)], -1) / (6 * A[..., None])


def test_remap_of_a_linear_density_is_second_order_and_bounded():
    # a density linear in x on the mapped (non-uniform) mesh, moved smoothly: donor cell is not exact
    # there (on a uniform mesh it would be), the limited linear reconstruction is far closer; the
    # comparison stays away from the periodic seam, where the field jumps
    n = 24
    s = lagrange.LagrangeSolver(Problem(n), lagrange.Params())
    X = s.init()["X"]
    C = s.mesh.corners(X)
    A, _ = lagrange_mesh.area_and_gradient(C)
    rho = 1.0 + 0.01 * _centroid(C)[..., 0]          # exact zone mean of the linear field
    X1 = X + 0.2 * np.stack([np.sin(2 * np.pi * X[..., 1] / s.L), np.cos(2 * np.pi * X[..., 0] / s.L)], axis=-1)
    C1 = s.mesh.corners(X1)
    A1, _ = lagrange_mesh.area_and_gradient(C1)
    exact = 1.0 + 0.01 * _centroid(C1)[..., 0]
    inner = (slice(3, -3), slice(3, -3))
    err, rho1 = {}, {}
    for order in (1, 2):
        M1, *_ = ale.remap(X, X1, s.L, rho * A, np.ones_like(A), np.zeros_like(X), order)
        rho1[order] = M1 / A1
        err[order] = np.abs(rho1[order] - exact)[inner].max()
    assert err[1] > 1e-5 and err[2] < 1e-2 * err[1]
    for r in rho1.values():                           # no new extrema
        assert r.min() >= rho.min() - 1e-12 and r.max() <= rho.max() + 1e-12


@pytest.mark.parametrize("threshold, halo", [(4.0, 1), (2.5, 1), (4.0, 3)])
def test_rezone_never_lowers_a_zone_past_the_threshold_and_leaves_unflagged_regions_alone(threshold, halo):
    # a node's move may lower the worst quality 1/kappa of its four zones down to 1/threshold, or
    # where that worst is already below, not at all: the mesh's worst never drops below either
    n = 16
    s = lagrange.LagrangeSolver(Problem(n, jitter=0.35, seed=7), lagrange.Params())
    X = s.init()["X"]
    kappa, jac = lagrange_mesh.corner_quality(s.mesh.corners(X))
    flagged = kappa > threshold
    assert 0 < flagged.sum() < n * n
    Y, moved = ale.rezone(X, s.L, flagged, 4, 1.0 / threshold, halo)
    assert moved > 0
    k1, j1 = lagrange_mesh.corner_quality(s.mesh.corners(Y))
    q = lambda k: np.where(np.isfinite(k), 1 / k, 0)
    assert q(k1).min() >= min(q(kappa).min(), 1.0 / threshold) - 1e-12
    assert np.sum(k1 > threshold) < flagged.sum()      # and it improves what it was asked to
    near = np.any([np.roll(np.roll(flagged, a, 0), b, 1) for a in range(-halo, halo + 2)
                   for b in range(-halo, halo + 2)], axis=0)   # zone (i, j)'s corners are nodes (i..i+1, j..j+1)
    assert np.array_equal(Y[~near], X[~near])          # nodes farther than the halo do not move
    assert not np.array_equal(Y[near], X[near])


def test_compiled_quality_equals_the_numpy_definition():
    s = lagrange.LagrangeSolver(Problem(12, jitter=0.3, seed=3), lagrange.Params())
    st = s.init()
    X = st["X"].copy()
    X[4, 4] = 0.3 * X[4, 4] + 0.7 * X[5, 5]          # past zone (4, 4)'s diagonal: a dart, re-entrant at node (4, 4)
    _, aux = s.forces(X, st["u"], st["e"], st["M"])
    kappa, jac = lagrange_mesh.corner_quality(s.mesh.corners(X))
    np.testing.assert_allclose(aux["jac"], jac, rtol=1e-10, atol=1e-12)
    finite = np.isfinite(kappa)
    assert np.array_equal(np.isfinite(aux["kappa"]), finite) and (~finite).any()
    np.testing.assert_allclose(aux["kappa"][finite], kappa[finite], rtol=1e-10)
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)[:, None, None, :]
    rect = sq * [4.0, 1.0]
    assert lagrange_mesh.corner_quality(sq)[0][0, 0] == pytest.approx(1.0)
    assert lagrange_mesh.corner_quality(rect)[0][0, 0] == pytest.approx((4 + 1 / 4) / 2)


def test_hourglass_time_step_limit_is_far_off_on_a_good_mesh_and_binds_when_it_is_the_smallest():
    # the explicit hourglass damping is stable for dt < 2 / lambda, lambda bounded (Gershgorin) by
    # the largest sum over a node's zones of hg_rate / m_p; on the initial mesh that is far above the
    # sound step; with node masses made 1e-4 times smaller it is the binding limit
    s = lagrange.LagrangeSolver(Problem(12, amplitude=0.0), lagrange.Params(rezone="none"))
    st = s.init()
    _, aux = s.forces_at(st)

    def hg_limit(state):
        rate = s.mesh.gather(np.broadcast_to(aux["hg_rate"][None, ..., None], (4, 12, 12, 1)))[..., 0]
        return s.p.step_cfl * 2 / np.max(rate / state["m"])

    sound = s.p.step_cfl * aux["ell"].min() / np.sqrt(2 * st["e"].max())
    assert hg_limit(st) > 4 * sound and s.max_dt(st) == pytest.approx(sound, rel=1e-12)
    light = dict(st, m=st["m"] * 1e-4)
    assert hg_limit(light) < sound and s.max_dt(light) == pytest.approx(hg_limit(light), rel=1e-12)


def test_ale_state_is_accounted_and_total_energy_conserved_in_a_long_run():
    # 24^2 to 4 tau: the pure Lagrangian mesh breaks near 4.6 tau; the ALE run rezones, keeps mass,
    # momentum and total energy to round-off (energy_drift: the loop's max over samples) and says
    # what the remap did
    scene = Scene.table1().with_(t_end=96.0, quantities=("K", "energy", "momentum", "mass", "health", "dissipation"))
    rec = expansion.run("lagrange", 24, scene=scene, save=False)
    m = rec.meta
    assert m["status"] == "ok" and m["ale_events"] > 0 and m["ale_mass"] > 0 and m["W_ale"] > 0
    assert m["energy_drift"] < 1e-13
    assert np.ptp(rec["mass"]) <= 1e-13 * rec["mass"][0]
    assert np.abs(rec["px"]).max() < 1e-12 and np.abs(rec["py"]).max() < 1e-12
    assert np.all(np.diff(rec["ale_events"]) >= 0)
    assert m["rezone"] == "winslow" and m["kappa_max"] > 0


def test_the_rezone_keeps_every_zone_convex_through_10_tau():
    # 48^2 to 10 tau on Table I's scene: the rezone of before (every move forbidden to lower any of
    # its zones, 2 sweeps over the flagged zones and 1 ring, kappa 20) let zones turn re-entrant
    # (kappa infinite; 8039 steps, 6004 events); the rezone holds them near its threshold
    scene = Scene.table1().with_(t_end=480.0, quantities=("K", "energy", "health", "dissipation"))
    rec = expansion.run("lagrange", 48, scene=scene, save=False)
    m = rec.meta
    assert m["status"] == "ok" and m["ale_events"] > 0 and m["energy_drift"] < 1e-13
    assert np.isfinite(m["kappa_max"]) and m["kappa_max"] < 2 * lagrange.Params().rezone_kappa


def test_pure_lagrange_stays_available_and_fig1_keeps_the_bare_mesh():
    p = lagrange.Params(rezone="none")
    assert p.active_rezone() == "none" and lagrange.Params(controls=False).active_rezone() == "none"
    assert lagrange.Params().active_rezone() == "winslow" and lagrange.Params().active_rezone(vacuum=True) == "eulerian"
    rec = expansion.run("lagrange", 12, scene=Scene.table1().with_(t_end=12.0), save=False, controls=False)
    assert rec.meta["rezone"] == "none" and rec.meta.get("ale_events", 0) == 0
