"""The free-expansion scene: the problem, the entropy diagnostic, and what each method does."""
import math

import numpy as np
import pytest

import expansion
from expansion.core import diagnostics as dg
from expansion.core.problem import Problem
from expansion.core.scene import Scene


def test_problem_geometry():
    p = Problem(16, name="free-expansion")
    x, L = p.lattice()
    assert L == 32 and np.allclose(np.abs(x).max(), 7.5)          # a unit lattice in the central half
    assert p.box("grid") == 16 and p.mass("grid") == 64 and p.E0_per_mass() == 0.5


def test_entropy_at_rest_is_ln_half_and_thermal_motion_raises_it():
    p = Problem(24, name="free-expansion")
    x, L = p.lattice()
    S0 = dg.coarse_grained_entropy(x, np.zeros_like(x), L, p.h)
    assert S0 == pytest.approx(math.log(0.5), abs=1e-14)           # e = rho/2 for every particle
    rng = np.random.default_rng(0)
    v = rng.normal(scale=0.3, size=x.shape)
    assert dg.coarse_grained_entropy(x, v, L, p.h) > S0 + 0.05
    assert dg.coarse_grained_entropy(x, np.tile([0.3, 0.0], (len(x), 1)), L, p.h) == pytest.approx(S0, abs=1e-12)  # flow is not heat


def test_rise_times_interpolate():
    t = np.linspace(0, 10, 11)
    S = 1 - np.exp(-t)
    r = dg.rise_times(t, S, total=1.0)
    assert r[0.5] == pytest.approx(math.log(2), abs=0.15) and r[0.9] == pytest.approx(math.log(10), abs=0.2)
    assert dg.rise_times(t, 0.1 * S, total=1.0)[0.5] is None


@pytest.mark.lammps
def test_spam_entropy_rises_toward_ln4(tmp_path):
    n = 16
    L = Problem(n, name="free-expansion").box("particles")
    # dt = 0.05: the drift bound is for that step (at the default 0.2 it is 1.6e-4: it grows as dt^2)
    rec = expansion.run("spam", n, scene=Scene.free_expansion().with_(t_end=L), out=tmp_path / "r", dt=0.05)
    m = rec.meta
    assert m["status"] == "ok" and m["energy_drift"] < 1e-4
    assert m["S0"] == pytest.approx(math.log(0.5))
    # most of the ln 4 = 1.386 rise within one sound traversal time (the paper); at n = 16 ~0.8 of it
    assert 0.5 * math.log(4) < m["dS_tau"] < 1.2 * math.log(4)
    assert (tmp_path / "r" / "snapshots.png").exists()


@pytest.mark.parametrize("method", ["euler", "lagrange", "fv"])
def test_grid_methods_run_the_free_expansion_and_report_their_vacuum(method, tmp_path):
    # the grids failed here in the paper; with their vacuum treatments (docs/decisions.md) they run to
    # 2 tau with the total energy conserved to round-off and most of ln 4 risen
    rec = expansion.run(method, 32, scene=Scene.free_expansion(), out=tmp_path / "r")
    m = rec.meta
    assert m["status"] == "ok" and m["energy_drift"] < 1e-12, m["message"]
    assert m["dS_2tau"] > 0.7 * math.log(4)
    added = m["vacuum_added"]        # the floor gas: 1e-3 over 3/4 of the box
    assert added["mass_over_M"] == pytest.approx(3 * 1e-3, rel=1e-9) and added["energy_over_E0"] < 1e-5
    f = m["front"]
    assert len(f["t"]) == 4 and all(math.isfinite(x) for x in f["x"]) and 1.0 < f["speed"] < 2.5
    if method == "lagrange":
        assert m["rezone"] == "eulerian" and m["ale_events"] > 0 and m["W_ale"] > 0
    if method == "euler":
        assert m["vacuum"]["W_cap"] >= 0 and "positivity cap" in m["vacuum"]["treatment"]


def test_euler_without_its_positivity_cap_still_says_it_fails(tmp_path):
    rec = expansion.run("euler", 64, scene=Scene.free_expansion(), out=tmp_path / "r", positivity="off")   # fails at t = 5.5
    assert rec.meta["status"] == "unstable" and "negative internal energy" in rec.meta["message"]
    assert (tmp_path / "r" / "history.csv").exists()
