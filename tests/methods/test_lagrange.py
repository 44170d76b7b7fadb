"""Lagrange: compatible energy, hourglass control, the mesh, against Euler."""
import numpy as np
import pytest

import expansion
from expansion.methods.lagrange import solver as lagrange
from expansion.methods.lagrange.reference import NumpyLagrange
from expansion.core import mesh as lagrange_mesh
from expansion.core.problem import Problem
from expansion.core.scene import Scene


def test_every_zone_holds_the_same_mass():
    s = lagrange.LagrangeSolver(Problem(24), lagrange.Params())
    st = s.init()
    A, _ = lagrange_mesh.area_and_gradient(s.mesh.corners(st["X"]))
    np.testing.assert_allclose(A * (2 * st["e"]), 1 / 3.61, rtol=1e-12)  # rho A with rho = 2e
    assert A.sum() == pytest.approx(24 * 24, rel=1e-12)                   # the zones tile the box


def test_area_gradient_is_the_derivative_of_the_area():
    rng = np.random.default_rng(4)
    C = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)[:, None, None, :] + 0.2 * rng.normal(size=(4, 3, 3, 2))
    A, B = lagrange_mesh.area_and_gradient(C)
    d = 1e-7
    for k in range(4):
        for a in range(2):
            Cp = C.copy()
            Cp[k, ..., a] += d
            np.testing.assert_allclose((lagrange_mesh.area_and_gradient(Cp)[0] - A) / d, B[k, ..., a], atol=1e-6)


def test_hourglass_rate_ignores_linear_velocity_fields():
    # Flanagan-Belytschko gamma, as the solver computes it, is orthogonal to u = a + G x on any
    # quadrilateral (here a jittered mesh), and sees the pure hourglass pattern
    s = NumpyLagrange(Problem(12), lagrange.Params())     # the definition; the compiled forces equal it (test_baselines)
    X = s.init()["X"] + 0.1 * np.random.default_rng(5).normal(size=(12, 12, 2))
    C = s.mesh.corners(X)
    A, B = lagrange_mesh.area_and_gradient(C)
    gam = lagrange_mesh.hourglass_vectors(C, A, B)
    U = C @ np.array([[0.3, -0.2], [0.5, 0.1]]).T + 0.7       # a linear field at each zone's own corners
    assert np.abs(np.sum(gam[..., None] * U, axis=0)).max() < 1e-13
    hg = lagrange_mesh.HG[:, None, None, None] * np.ones_like(U)
    assert np.abs(np.sum(gam[..., None] * hg, axis=0)).min() > 0.1
    # and the solver's own hourglass rate uses these vectors: zero for a linear field on the nodes
    u = X @ np.array([[0.3, -0.2], [0.5, 0.1]]).T
    _, aux = s.forces_numpy(s.init()["X"], u * 0 + s.init()["X"] @ np.array([[0.3, -0.2], [0.5, 0.1]]).T, s.init()["e"],
                              s.init()["M"])
    assert np.abs(aux["qhg"]).max() < 1e-12


@pytest.mark.parametrize("kw", [{}, {"viscosity": "zone"}, {"controls": False}])
def test_energy_and_momentum_conserved_to_round_off(kw):
    rec = expansion.run("lagrange", 12, scene=Scene.table1().with_(t_end=12.0, quantities=("K", "energy", "momentum")),
                        save=False, **kw)
    assert rec.meta["status"] == "ok"
    assert rec.meta["energy_drift"] < 1e-13                     # compatible update: round-off only
    assert np.abs(rec["px"]).max() < 1e-12 and np.abs(rec["py"]).max() < 1e-12


def test_controls_remove_hourglass_energy_within_one_tau():
    # Fig. 1: without viscosity and hourglass control the 12 x 12 mesh fills with zero-energy
    # modes by t = tau (measured: 18% of K); with them, 0.1%
    scene = Scene.table1().with_(t_end=12.0)
    off = expansion.run("lagrange", 12, scene=scene, save=False, controls=False)
    on = expansion.run("lagrange", 12, scene=scene, save=False)
    assert off["E_hg"][-1] / off["K"][-1] > 0.05
    assert on["E_hg"][-1] / on["K"][-1] < 0.01


def test_converges_to_the_euler_history_not_the_papers_early_times():
    # docs/physics.md 5: a faithful Lagrangian solver gives the Euler times (the paper's sit ~25% early)
    lag = expansion.run("lagrange", 48, save=False).meta
    eul = expansion.run("euler", 48, save=False, eta=0.05, integrator="rkl2").meta
    assert lag["status"] == "ok" and lag["min_confirmed"] and lag["inverted_max"] == 0
    assert lag["t_max"] == pytest.approx(eul["t_max"], rel=0.03)
    assert lag["t_min"] == pytest.approx(eul["t_min"], rel=0.06)
    assert lag["K_max"] == pytest.approx(eul["K_max"], rel=0.12)


def test_inverted_zones_are_counted():
    s = lagrange.LagrangeSolver(Problem(12), lagrange.Params())
    st = s.init()
    X = st["X"].copy()
    X[5, 5] = X[6, 6] + 0.3   # drag a node past its diagonal neighbour
    obs = s.observers["health"](dict(st, X=X))
    assert obs["inverted"] >= 1


def test_mesh_pngs(tmp_path):
    rec = expansion.run("lagrange", 12, scene=Scene.table1().with_(t_end=2.0, images=("mesh",)),
                        out=tmp_path / "r")
    files = sorted(p.name for p in (tmp_path / "r").iterdir())
    assert "mesh-t0.png" in files and "mesh-final.png" in files and "snapshots.npz" in files
    assert list(rec.snapshots) == [0.0, 2.0] and rec.snapshots[2.0].shape == (12, 12, 2)   # the initial and final mesh


@pytest.mark.parametrize("kw", [dict(viscosity="bulk"), dict(hourglass=-1.0), dict(cfl=5.0)])
def test_bad_params(kw):
    with pytest.raises(ValueError):
        lagrange.Params(**kw)


# -- Christensen's limiter and the dissipation accounts ------------------------------------------

def _jittered_nodes(n=12, seed=3):
    s = lagrange.LagrangeSolver(Problem(n, jitter=0.2, seed=seed), lagrange.Params())
    return s, s.init()["X"]


def test_limiter_switches_the_viscosity_off_for_uniform_compression():
    # a velocity field linear in x (uniform compression plus a shear): on the mapped mesh (unequal
    # zones, straight mesh lines) every gradient along a mesh line is the same, so psi = 1 on every
    # edge; the zone limiter sees div u = tr G in every zone even on a jittered mesh (exact for a
    # linear field on any quadrilateral), so psi = 1 there too
    G = np.array([[-0.05, 0.02], [-0.01, -0.04]])
    s = lagrange.LagrangeSolver(Problem(12), lagrange.Params())
    X = s.init()["X"]
    psi_e = lagrange.edge_limiter(X, X @ G.T, s.L)
    inner = (slice(1, -2), slice(1, -2))          # away from the periodic seam, where u = G x jumps
    assert np.allclose(psi_e[:, inner[0], inner[1]], 1.0, atol=1e-12)
    s, X = _jittered_nodes()
    C = s.mesh.corners(X)
    A, B = lagrange_mesh.area_and_gradient(C)
    div = np.sum(B * s.mesh.corner_values(X @ G.T), axis=(0, -1)) / A
    assert np.allclose(div[inner], np.trace(G), rtol=1e-12)
    assert np.allclose(lagrange.zone_limiter(div)[inner], 1.0, atol=1e-12)


def test_limiter_keeps_the_viscosity_on_in_a_jump():
    # a velocity step (a shock's profile) along x: the gradient on the jump's edges dwarfs its
    # neighbours', their ratios are ~0, psi = 0: the full viscosity acts there
    s, X = _jittered_nodes(seed=4)
    u = np.zeros_like(X)
    u[:6, :, 0] = 0.5                 # nodes i < 6 move right into those at rest
    psi_e = lagrange.edge_limiter(X, u, s.L)
    assert np.all(psi_e[0, 5, :] == 0.0)      # edge 1->2 of zones (5, j): from node 5 (moving) to 6 (at rest)
    assert lagrange.mc_limiter(np.array([0.0]), np.array([0.0]))[0] == 0.0
    assert lagrange.mc_limiter(np.array([1.0]), np.array([1.0]))[0] == 1.0


@pytest.mark.parametrize("kw", [{}, {"limiter": "none"}, {"viscosity": "zone"}, {"viscosity": "zone", "limiter": "none"},
                                {"viscosity": "none"}, {"controls": False}, {"hourglass": 0.0}])
def test_compiled_step_and_its_dissipation_accounts_equal_the_numpy_step(kw):
    # the compiled step sums the viscous and hourglass work in a zone loop of its own (no corner
    # shares stored): one step of each, from the same state, with the accounts on
    fast = lagrange.LagrangeSolver(Problem(12, jitter=0.1, seed=4), lagrange.Params(**kw))
    slow = NumpyLagrange(Problem(12, jitter=0.1, seed=4), lagrange.Params(**kw))
    st = fast.init()
    for _ in range(15):
        st, _ = fast.advance(st, fast.max_dt(st))
    fast.accounts = slow.accounts = True
    dt = fast.max_dt(st)
    got, want = fast.advance(st, dt)[0], slow.advance(st, dt)[0]
    for k in ("X", "u", "e"):
        assert np.max(np.abs(got[k] - want[k])) <= 1e-12 * np.max(np.abs(want[k])), k
    for k in ("W_q", "W_hg"):
        assert abs(got[k] - want[k]) <= 1e-12 * max(abs(want[k]), 1e-300), k
    if kw.get("viscosity") != "none" and kw.get("controls", True):
        assert want["W_q"] > 0          # the case tests a viscous work that is there


def test_dissipation_accounts_only_dissipate_and_the_limiter_spares_the_expansion():
    # the viscosity and the hourglass control only turn flow into heat (W >= 0 and growing), and
    # before the first maximum (smooth compression, few shocks) the limiter removes most of W_q
    scene = Scene.table1().with_(t_end=16.0, quantities=("K", "energy", "dissipation"))
    on = expansion.run("lagrange", 48, scene=scene, save=False)
    off = expansion.run("lagrange", 48, scene=scene, save=False, limiter="none")
    for rec in (on, off):
        assert np.all(np.diff(rec["W_q"]) >= -1e-14) and np.all(np.diff(rec["W_hg"]) >= -1e-14)
        assert rec.meta["energy_drift"] < 1e-13          # the work stays in the internal energy
    assert on["W_q"][-1] < 0.6 * off["W_q"][-1]
    none = expansion.run("lagrange", 24, scene=scene.with_(t_end=4.0), save=False, viscosity="none", hourglass=0.0)
    assert np.all(none["W_q"] == 0) and np.all(none["W_hg"] == 0)


def test_the_default_cfl_is_the_viscositys_own_and_is_recorded():
    CFL_EDGE, CFL_ZONE, Params = lagrange.CFL_EDGE, lagrange.CFL_ZONE, lagrange.Params
    assert Params().step_cfl == CFL_EDGE and Params(viscosity="none").step_cfl == CFL_EDGE
    assert Params(viscosity="zone").step_cfl == CFL_ZONE < CFL_EDGE          # zone goes unstable above 0.3
    assert Params(viscosity="zone", controls=False).step_cfl == CFL_EDGE     # controls off: no zone viscosity
    assert Params(viscosity="zone", cfl=0.45).step_cfl == 0.45               # a given cfl is the user's
    rec = expansion.run("lagrange", 12, scene=Scene.table1().with_(t_end=2.0), save=False, viscosity="zone")
    assert rec.meta["cfl"] == CFL_ZONE and rec.meta["params"]["cfl"] == 0.0
