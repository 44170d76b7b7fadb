"""Euler: conservation by construction, the paper's rows, the two integrators, instability."""
import math

import numpy as np
import pytest

import expansion
from expansion.methods.euler import solver as euler
from expansion.core.problem import Problem
from expansion.core.reference import paper_row
from expansion.core.scene import Scene


def _grid(n=8, seed=0):
    return np.random.default_rng(seed).normal(size=(n, n))


def test_stencils_sum_by_parts():
    # sum_nodes f * div(g) = -sum_centres (D f) . g: what makes the node updates conservative
    f, gx, gy = _grid(seed=1), _grid(seed=2), _grid(seed=3)
    Dx, Dy = euler.node_diff(f)
    assert np.sum(f * euler.centre_div(gx, gy)) == pytest.approx(-np.sum(Dx * gx + Dy * gy), rel=1e-12)
    assert abs(euler.centre_div(gx, gy).sum()) < 1e-12 and abs(Dx.sum()) < 1e-12
    assert euler.node_to_centre(f).sum() == pytest.approx(f.sum()) and euler.centre_to_node(f).sum() == pytest.approx(f.sum())


def test_checkerboard_is_invisible_to_four_point_differences():
    i = np.arange(8)
    cb = (-1.0) ** (i[:, None] + i[None, :])
    Dx, Dy = euler.node_diff(cb)
    assert np.abs(Dx).max() == 0 and np.abs(Dy).max() == 0
    assert np.abs(euler.node_diff((-1.0) ** i[:, None] * np.ones(8))[0]).max() > 1  # a stripe is seen


def test_initial_state():
    s = euler.EulerSolver(Problem(24), euler.Params())
    U = s.init()
    assert U[0].sum() == pytest.approx(24 * 24 / 3.61, rel=1e-12)   # mean density 1/3.61
    assert U[3].sum() / U[0].sum() == pytest.approx(0.27341, rel=0.01)  # E0 / M on a 24^2 grid


@pytest.mark.parametrize("integrator", ["rk4", "rkl2"])
def test_conserves_mass_momentum_energy_to_round_off(integrator):
    rec = expansion.run("euler", 12, scene=Scene.table1().with_(t_end=8.0, quantities=("K", "energy", "momentum", "mass")), save=False,
                        eta=0.05, integrator=integrator)
    assert rec.meta["status"] == "ok"
    for k in ("mass", "E"):
        assert np.max(np.abs(rec[k] - rec[k][0])) < 1e-12 * rec[k][0], k
    assert np.max(np.abs(rec["px"])) < 1e-12 and np.max(np.abs(rec["py"])) < 1e-12


@pytest.mark.parametrize("eta", [0.05, 0.10])
def test_n24_reproduces_table1_row(eta):
    # the agreement asked of Euler: a faithful scheme reaches K_max and t_max within 5% at n >= 24
    m, ref = expansion.run("euler", 24, save=False, eta=eta).meta, paper_row(f"euler-{eta:.2f}", 24)
    assert m["status"] == "ok" and m["min_confirmed"]
    assert m["t_max"] == pytest.approx(ref["t_max"], rel=0.05)
    assert m["K_max"] == pytest.approx(ref["K_max"], rel=0.05)
    assert m["t_min"] == pytest.approx(ref["t_min"], rel=0.05)


def test_rkl2_gives_the_explicit_answer_with_fewer_evaluations():
    a = expansion.run("euler", 24, save=False, eta=0.10, integrator="rk4")
    b = expansion.run("euler", 24, save=False, eta=0.10, integrator="rkl2")
    m = min(len(a.t), len(b.t))
    np.testing.assert_allclose(a.t[:m], b.t[:m])
    assert np.max(np.abs(a["K"][:m] - b["K"][:m])) < 0.005 * np.max(a["K"])  # within 0.5%
    assert b.meta["evaluations"] < a.meta["evaluations"]


def test_rkl2_super_step_is_second_order_and_stable_on_diffusion():
    # du/dt = -lam u: one step's error falls eightfold when dt halves (local O(dt^3)) ...
    lam, fe = 50.0, 2 / 50.0
    err = [abs(euler._rkl2(lambda u: -lam * u, np.array([1.0]), dt, fe)[0][0] - math.exp(-lam * dt))
           for dt in (0.004, 0.002)]
    assert 6.5 < err[0] / err[1] < 9.5
    # ... and the amplification stays within [-1, 1] up to 60 forward-Euler limits
    for dt in np.linspace(0.01, 60 * fe, 97):
        u, s = euler._rkl2(lambda u: -lam * u, np.array([1.0]), dt, fe)
        assert abs(u[0]) <= 1.0 + 1e-12 and s == euler.rkl2_stages(dt, fe)


def test_inviscid_run_is_detected_unstable_and_keeps_its_history(tmp_path):
    rec = expansion.run("euler", 12, out=tmp_path / "r", eta=0.0)
    assert rec.meta["status"] == "unstable"
    assert "negative" in rec.meta["message"] or "non-finite" in rec.meta["message"]
    t_fail = float(rec.meta["message"].split("t = ")[1].split()[0])
    assert 0 < t_fail < 12 and rec.t[-1] <= t_fail and len(rec.t) > 10
    assert (tmp_path / "r" / "history.csv").exists()


@pytest.mark.parametrize("kw", [dict(eta=-0.1), dict(integrator="euler"), dict(cfl=0.0)])
def test_bad_params(kw):
    with pytest.raises(ValueError):
        euler.Params(**kw)
