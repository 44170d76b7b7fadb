"""The double shock tube (docs/physics.md 8) on every method: status ok, scored against the exact
solution, and the grids' errors falling with resolution."""
import numpy as np
import pytest

import expansion
from expansion.core.scene import Scene
from expansion.cli import main


@pytest.mark.parametrize("method", ["euler", "lagrange", "fv"])
def test_a_grid_method_converges_to_the_exact_solution(method):
    got = {n: expansion.run(method, n, scene=Scene.riemann(), save=False) for n in (32, 64)}
    for n, r in got.items():
        e = r.meta["exact_error"]
        assert r.meta["status"] == "ok" and r.meta["energy_drift"] < 1e-12 and e["fields_t"] == pytest.approx(0.2 * n)
        assert set(e) >= {"L1_rho", "L1_u", "L1_P", "K_end_rel", "K_err_max"}
    # first order at the shock, slower at the contact: each error at least a third smaller from 32 to 64
    for key in ("L1_rho", "L1_u", "L1_P"):
        assert got[64].meta["exact_error"][key] < 0.75 * got[32].meta["exact_error"][key], key
    assert abs(got[64].meta["exact_error"]["K_end_rel"]) < abs(got[32].meta["exact_error"]["K_end_rel"])
    assert got[64].fields and set(got[64].fields[max(got[64].fields)]) >= {"rho", "u", "P"}


@pytest.mark.lammps
@pytest.mark.parametrize("method", ["spam", "spam_m"])
def test_a_particle_method_is_scored_on_its_smoothed_fields(method):
    r = expansion.run(method, 32, scene=Scene.riemann(), save=False)
    e = r.meta["exact_error"]
    assert r.meta["status"] == "ok" and r.meta["N"] == 1000 and r.meta["L"] == 40      # N = 5 L^2 / 8
    # the smoothed fields on K's 40 x 40 grid; at 32^2 (h = 6 over a box of 40) errors of tens of percent
    assert 0 < e["L1_rho"] < 0.3 and 0 < e["L1_P"] < 0.4 and -0.4 < e["K_end_rel"] < 0
    x, _, rho, _ = r.fields[max(r.fields)]["rho"]
    # the deposit holds the mass, to the unit cells' quadrature of w (measured 2.6e-5 at h = 6)
    assert rho.shape == (40, 40) and abs(rho.sum() - r.meta["M"]) < 1e-4 * r.meta["M"]


def test_the_scene_is_a_cli_choice_and_its_line_names_the_errors(tmp_path, capsys):
    assert main(["run", "euler", "--n", "16", "--scene", "riemann", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "L1 errors rho" in out and "exact" in out
    assert (tmp_path / "r" / "fields.npz").exists()
    rec = expansion.Record.load(tmp_path / "r")
    assert rec.fields and rec.meta["exact_error"]["L1_rho"] > 0
