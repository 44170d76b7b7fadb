"""SPAM_M: the Monaghan fix on the LAMMPS run."""
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import expansion
from expansion.core.problem import Problem
from expansion.core.reference import paper_row
from expansion.core.scene import Scene

pytestmark = pytest.mark.lammps


def _short(n=16, tau=0.5, **kw):
    L = Problem(n).box("particles")
    scene = Scene.table1().with_(t_end=tau * L, quantities=("K", "energy", "momentum"))
    return expansion.run("spam_m", n, scene=scene, save=False, **kw)


def test_conserves_momentum_and_energy():
    rec = _short(dt=0.05)     # the bound below is for dt = 0.05 (the drift grows as dt^2)
    assert rec.meta["status"] == "ok"
    assert np.max(np.abs(rec["px"])) < 1e-10 and np.max(np.abs(rec["py"])) < 1e-10
    # kinetic + internal: the viscosity converts, never loses; the drift is the time-step error (~1e-6)
    assert rec.meta["energy_drift"] < 1e-5


def test_without_viscosity_and_xsph_it_is_spam():
    # Both integrate the same equations to O(dt^2); at dt = 0.05 SPAM's own dt error in K is ~1e-5
    # of K_max (docs/decisions.md), so 1e-4 allows both errors and still catches any wrong force term.
    n, L = 16, Problem(16).box("particles")
    scene = Scene.table1().with_(t_end=1.5 * L)
    a = expansion.run("spam_m", n, scene=scene, save=False, alpha=0.0, beta=0.0, motion="none", dt=0.05)
    b = expansion.run("spam", n, scene=scene, save=False, dt=0.05)
    np.testing.assert_allclose(a.t, b.t)
    assert np.max(np.abs(a["K"] - b["K"])) < 1e-4 * np.max(b["K"])
    np.testing.assert_allclose(a["U"], b["U"], rtol=1e-4)  # e_i stays rho_i/2


def test_second_order_in_dt():
    # K(t) differences between successive halvings of dt shrink about fourfold
    n, L = 16, Problem(16).box("particles")
    scene = Scene.table1().with_(t_end=16.0, sample_every_tau=0.8 / L)
    K = {dt: expansion.run("spam_m", n, scene=scene, save=False, dt=dt)["K"] for dt in (0.2, 0.1, 0.05)}
    d1 = np.max(np.abs(K[0.2] - K[0.1]))
    d2 = np.max(np.abs(K[0.1] - K[0.05]))
    assert 3.0 < d1 / d2 < 5.5, (d1, d2)


@pytest.mark.parametrize("motion", ["xsph", "smoothed"])
def test_n32_reproduces_table1_row(motion):
    # the agreement with the paper asked of SPAM_M: times and K_max within 3%, K_min within 25%
    m, ref = expansion.run("spam_m", 32, save=False, motion=motion).meta, paper_row("spam_m", 32)
    assert m["status"] == "ok" and m["min_confirmed"]
    for k in ("t_max", "K_max", "t_min"):
        assert m[k] == pytest.approx(ref[k], rel=0.03), k
    assert m["K_min"] == pytest.approx(ref["K_min"], rel=0.25)


@pytest.mark.slow
def test_n64_reproduces_table1_row():
    m, ref = expansion.run("spam_m", 64, save=False).meta, paper_row("spam_m", 64)
    for k in ("t_max", "K_max", "t_min"):
        assert m[k] == pytest.approx(ref[k], rel=0.03), k
    assert m["K_min"] == pytest.approx(ref["K_min"], rel=0.25)


def test_two_ranks_give_one_ranks_history(tmp_path):
    # Forces come from the same pair sums on each rank's local + ghost atoms; only the order of
    # the per-thread partial sums can differ, so K(t) agrees to round-off (1e-12 allows 1e4 ulps).
    mpirun = shutil.which("mpirun", path=os.path.dirname(sys.executable))
    exe = shutil.which("expansion", path=os.path.dirname(sys.executable))
    hist = {}
    for np_ in (1, 2):
        out = tmp_path / f"np{np_}"
        subprocess.run([mpirun, "-np", str(np_), exe, "run", "spam_m", "--n", "24", "--t-end", "30",
                        "--quiet", "--out", str(out)], check=True, capture_output=True)
        hist[np_] = np.loadtxt(out / "history.csv", delimiter=",", skiprows=1)
    a, b = hist[1], hist[2]
    assert a.shape == b.shape
    assert np.max(np.abs(a[:, 1] - b[:, 1])) < 1e-12 * np.max(a[:, 1])


def test_too_small_box_is_refused():
    with pytest.raises(ValueError, match="too small"):
        expansion.run("spam_m", 6, save=False)


def test_a_particle_whose_energy_would_turn_negative_stops_the_run_as_unstable_and_names_it(monkeypatch):
    # at 512^2 a particle's e once crossed zero and LAMMPS stopped with "Variable U:
    # Non-numeric variable value"; the deck's guard now halts at the step whose predicted e <= 0,
    # before anything is non-finite, and the run says which particle and why, its history kept
    from expansion.methods.spam_m import fix as smfix
    original = smfix.MonaghanFix._advance

    def cold(self, step, nlocal, f):
        original(self, step, nlocal, f)
        if step == 40:   # particle 40's energy set below zero: the next prediction is negative
            ids = self.lmp.numpy.extract_atom("id", nelem=nlocal)
            self.lmp.numpy.extract_atom("d_e", nelem=nlocal)[ids == 40] = -1e-3

    monkeypatch.setattr(smfix.MonaghanFix, "_advance", cold)
    rec = expansion.run("spam_m", 16, scene=Scene.table1(), save=False)
    m = rec.meta
    assert m["status"] == "unstable" and "particle 40's internal energy would fall to" in m["message"]
    assert m["steps"] == 41 and len(rec.t) > 0 and np.all(np.isfinite(rec["E"]))
