"""Stress-test machinery: the bisection, the perturbed problems, and the whole report (slow)."""
import numpy as np
import pytest

from expansion.studies import stress
from expansion.core.problem import Problem


def test_jitter_displaces_within_the_local_spacing_and_is_seeded():
    p0, p1 = Problem(32), Problem(32, jitter=0.1, seed=3)
    x0, L = p0.lattice()
    x1, _ = p1.lattice()
    q = np.unique(x0[:, 0])
    gap = np.diff(np.append(q, q[0] + L))
    assert 0 < np.abs(x1 - x0).max() <= 0.1 * gap.max()
    np.testing.assert_array_equal(x1, Problem(32, jitter=0.1, seed=3).lattice()[0])
    with pytest.raises(ValueError):
        Problem(32, jitter=0.6)


def test_bisection_brackets_the_stability_edge():
    good, bad, why = stress.largest_stable("euler", 0.1, 4.0, "cfl", iters=4)
    assert good < bad and ("negative" in why or "non-finite" in why)
    from expansion.core.scene import Scene
    scene = Scene.table1().with_(t_end=24.0, sample_every_tau=0.25)
    assert stress._stable("euler", stress._run("euler", 24, scene, cfl=good))[0]
    assert not stress._stable("euler", stress._run("euler", 24, scene, cfl=bad))[0]


@pytest.mark.slow
@pytest.mark.lammps
def test_stress_report(tmp_path):
    path = stress.run_stress(root=str(tmp_path))
    text = path.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| (")]
    assert len(rows) >= 25
    assert sum(r.startswith("| (a) largest stable step") for r in rows) == 4
    api = [r for r in rows if r.startswith("| (e) bad input, API")]
    cli = [r for r in rows if r.startswith("| (e) bad input, CLI")]
    assert len(api) == 5 and all("InputError:" in r for r in api)          # every bad call refused ...
    assert len(cli) == 5 and all("exit 2:" in r and "NOT CLEAN" not in r for r in cli)   # ... in one clean line
    assert (tmp_path / "stress" / "stress.csv").exists()


# -- the envelope --------------------------------------------------------------------------------

def test_envelope_rows_cover_the_sizes_and_the_quick_subset_is_a_subset():
    from expansion.studies import envelope
    full, quick = envelope.rows(full=True), envelope.rows()
    key = lambda r: (r["method"], r["n"], r["kind"])
    assert {key(r) for r in quick} < {key(r) for r in full}
    grid = {r["n"] for r in full if r["method"] == "lagrange" and r["kind"] == "first-min"}
    assert max(grid) == 384 and min(grid) == 12
    assert max(r["n"] for r in full if r["method"] == "spam" and r["kind"] == "first-min") == 256
    assert ("lagrange", 96, "5tau") in {key(r) for r in quick}
    assert all(r["n"] <= 96 for r in full if r["kind"] == "10tau" and r["layout"] == "grid")
    assert all(r["n"] <= 64 for r in full if r["kind"] == "10tau" and r["layout"] == "particles")
    for kind in ("riemann", "free-expansion"):   # the scenes of discontinuities: every method at two sizes
        for method in ("spam", "spam_m", "euler", "lagrange", "fv"):
            assert {r["n"] for r in full if r["kind"] == kind and r["method"] == method} == {64, 128}
            assert {r["n"] for r in quick if r["kind"] == kind and r["method"] == method} == {64}


def test_envelope_writes_its_table_from_the_runs_and_reuses_finished_rows(tmp_path, monkeypatch, said):
    from expansion.studies import envelope
    small = [dict(method="lagrange", params={}, n=12, kind="first-min", layout="grid"),
             dict(method="euler", params={"eta": 0.05}, n=12, kind="10tau", layout="grid")]
    monkeypatch.setattr(envelope, "rows", lambda full=False, methods=(): [dict(r) for r in small])
    path = envelope.run_envelope(root=str(tmp_path), jobs=1)
    text = path.read_text()
    assert "2 of 2 rows ok" in text and "first minimum confirmed" in text and "end time reached" in text
    import csv
    got = list(csv.DictReader(open(tmp_path / "stress" / "envelope.csv")))
    lag = next(r for r in got if r["params"] == "lagrange")
    summary = __import__("json").loads((tmp_path / "envelope" / "lagrange-n12" / "summary.json").read_text())
    assert float(lag["K_max/M"]) == summary["K_max"] / summary["M"] and float(lag["aspect_max"]) > 1
    assert abs(float(lag["mass_drift"])) < 1e-14 and float(lag["energy_drift"]) < 1e-14
    before = len(said())
    envelope.run_envelope(root=str(tmp_path), jobs=1)
    assert sum("reused" in line for line in said()[before:]) == 2


def test_lagrange_failure_study_finds_the_hourglass_instability_in_a_seam_zone(tmp_path):
    # 24^2 pure Lagrangian fails near 4.6 tau: a zone on a seam, its last step's change of e led by
    # the hourglass term, which grows step over step before it
    from expansion.studies import lagrange_failure as lf
    res = lf.trace(24, 5.0)
    assert res["failed"]
    s, hist = res["solver"], res["hist"]
    z = lf.zone_report(s, hist[-1])
    assert z["e"] <= 0
    assert max(abs(z["centre"][0]), abs(z["centre"][1])) > 0.35 * s.L       # near a seam, not the middle
    i, j = z["zone"]
    h = hist[-1]
    pressure = h["de"][i, j] - h["de_q"][i, j] - h["de_hg"][i, j]
    assert abs(h["de_hg"][i, j]) > max(abs(pressure), abs(h["de_q"][i, j]))
    grow = [abs(x["de_hg"][i, j]) for x in hist[-6:]]
    assert grow[-1] > 10 * grow[0]
    path = lf.run_failure(root=str(tmp_path), n=24, t_end_tau=5.0)
    text = path.read_text()
    assert f"zone {z['zone']} reached e =" in text and "default settings" in text and ": ok," in text
    assert (path.parent / "failure.png").stat().st_size > 10_000


# -- the disorder study --------------------------------------------------------------------------

def test_disorder_onset_and_growth_are_recovered_from_a_manufactured_history():
    from expansion.studies import disorder
    L = 100.0
    t = np.linspace(0, 45, 4501)
    f = 0.01 + np.where(t > 20, 1e-4 * np.exp((t - 20) / 2.5), 1e-4)   # e-folds every 2.5 time units
    Kp = np.ones_like(t)
    res = disorder.onset(t, Kp * (1 - f), Kp, L)
    assert res["f_smooth"] == pytest.approx(0.0101, rel=1e-3) and res["level"] == pytest.approx(0.03)
    assert res["t_onset"] == pytest.approx(20 + 2.5 * np.log((0.03 - 0.01) / 1e-4), abs=0.02)
    assert res["efold"] == pytest.approx(2.5, rel=0.01) and res["s_onset"] == pytest.approx(res["t_onset"] / L)
    flat = disorder.onset(t, Kp * 0.99, Kp, L)
    assert flat["t_onset"] is None and flat["efold"] is None


def test_disorder_rows_quick_and_full():
    from expansion.studies import disorder
    quick, full = disorder.rows(), disorder.rows(full=True)
    assert max(r["n"] for r in quick) == 128 and all(not r["mpi"] for r in quick)
    big = [r for r in full if r["n"] == 512]
    assert len(big) == 1 and big[0]["mpi"] and big[0]["method"] == "spam"
    assert {r["variant"] for r in full if r["problem"]} == {"SPAM, jitter 1e-09", "SPAM, jitter 1e-06", "SPAM, jitter 0.001"}


def test_docs_publishes_the_generated_pages_with_their_pictures(tmp_path):
    from expansion.studies import publish
    root, docs = tmp_path / "results", tmp_path / "docs"
    (root / "stress" / "lagrange-failure").mkdir(parents=True)
    docs.mkdir()
    (root / "table1.md").write_text("# Table I\n\nGenerated by `expansion table1`.\n")
    (root / "stress" / "ENVELOPE.md").write_text("# The envelope\n\nrows\n")
    (root / "stress" / "lagrange-failure" / "FAILURE.md").write_text("# Why\n\n![f](failure.png)\n")
    (root / "stress" / "lagrange-failure" / "failure.png").write_bytes(b"\x89PNG fake")
    (docs / "physics.md").write_text("mine\n")
    publish.publish(str(root), str(docs))
    assert "## Table I" in (docs / "validation.md").read_text()
    rel = (docs / "reliability.md").read_text()
    assert "## The envelope" in rel and "](img/lagrange-failure-failure.png)" in rel
    assert (docs / "img" / "lagrange-failure-failure.png").read_bytes() == b"\x89PNG fake"
    assert (docs / "physics.md").read_text() == "mine\n"
    with pytest.raises(publish.InputError):
        publish.publish(str(tmp_path / "empty"), str(docs))


def test_docs_regenerates_each_method_pages_options_table_between_its_markers(tmp_path):
    from expansion.studies import publish
    docs = tmp_path / "docs"
    (docs / "methods").mkdir(parents=True)
    (docs / "methods" / "euler.md").write_text(f"# Euler\n\nprose\n\n{publish.OPTIONS_BEGIN}\nstale\n{publish.OPTIONS_END}\n\nafter\n")
    (docs / "methods" / "fv.md").write_text("# fv, no markers: left alone\n")
    publish.method_pages(docs)
    euler = (docs / "methods" / "euler.md").read_text()
    assert euler.startswith("# Euler\n\nprose\n") and euler.endswith("\n\nafter\n") and "stale" not in euler
    assert "| `--eta` | 0.05 |" in euler and "| `--integrator` | rkl2 | rkl2, rk4 |" in euler
    assert (docs / "methods" / "fv.md").read_text() == "# fv, no markers: left alone\n"
    assert "| `--rezone` | auto |" in (docs / "methods" / "lagrange.md").read_text()   # created with its table
