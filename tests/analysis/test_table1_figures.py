"""Table I bookkeeping, the extrapolation, and the figure writers on small inputs."""

import numpy as np
import pytest

from expansion.studies import table1
from expansion.core import convergence, pool
from expansion import plotting
from expansion.core.scene import Scene
import expansion.api as api
from expansion.core.problem import Problem
from expansion.core.record import Record


def _meta(n, L, M, t_max, K_max):
    return dict(n=n, L=L, M=M, t_max=t_max, K_max=K_max, t_min=2 * t_max, K_min=0.1 * K_max, max_confirmed=True,
                status="ok", wall_s=1.0)


def test_extrapolation_recovers_a_linear_law():
    # K_max/M = 0.11 - 0.5/L and t_max/L = 0.33 + 0.2/L exactly: intercepts 0.11, 0.33, zero error
    done = []
    for n in (24, 48, 96, 192):
        L = float(n)
        M = n * n / 3.61
        done.append(dict(label="X", method="euler", n=n, key="x", meta=_meta(n, L, M, L * (0.33 + 0.2 / L), M * (0.11 - 0.5 / L))))
    (e,) = table1.extrapolate(done)
    assert e["sizes"] == [48, 96, 192]
    assert e["K_max/M"][0] == pytest.approx(0.11, abs=1e-12) and e["K_max/M"][1] < 1e-12
    assert e["t_max/L"][0] == pytest.approx(0.33, abs=1e-12)
    assert e["K_max/M"][2] == pytest.approx(-0.5)


def test_rows_cover_the_papers_sizes():
    r = table1.rows()
    assert {x["n"] for x in r if x["method"] == "spam_m"} == {32, 64, 128, 256}
    assert {x["n"] for x in r if x["method"] == "lagrange"} == {12, 24, 48, 96, 192}
    assert {x["n"] for x in r if x["method"] == "fv"} == {12, 24, 48, 96, 192}     # the peer, as a grid method
    assert len(r) == 28


def test_outputs_and_reuse(tmp_path):
    row = dict(label="Euler(0.05)", method="euler", n=12, params={"eta": 0.05}, key="euler-0.05", layout="grid")
    path = table1.folder(tmp_path, row)
    assert path == tmp_path / "table1" / "euler-0.05-n12"                  # the one name of the run
    assert api.finished(path, "euler", Scene.table1(), eta=0.05) is None    # nothing there
    meta = table1._run_row(row, str(tmp_path))
    assert api.finished(path, "euler", Scene.table1(), eta=0.05).meta["K_max"] == meta["K_max"]
    assert api.finished(path, "euler", Scene.table1(), eta=0.05, integrator="rk4") is None   # other settings
    table1.write_outputs([dict(row, meta=meta)], tmp_path, 1.0, quick=True)
    text = (tmp_path / "table1.md").read_text()
    assert "| Euler(0.05) | 12^2 |" in text and "(+" in text           # ours beside the paper's, with the difference
    assert (tmp_path / "table1.csv").read_text().startswith("method,size")


def test_reuse_needs_the_same_code(tmp_path, monkeypatch):
    row = dict(label="Euler(0.05)", method="euler", n=12, params={"eta": 0.05}, key="euler-0.05", layout="grid")
    table1._run_row(row, str(tmp_path))
    path = table1.folder(tmp_path, row)
    monkeypatch.setattr(api.provenance, "code_hash", lambda: "another-code")
    assert api.finished(path, "euler", Scene.table1(), eta=0.05) is None
    assert api.finished(path, "euler", Scene.table1(), eta=0.05, stale=True) is not None


def test_lagrange_clock_verdict_is_computed_from_the_rows():
    mk = lambda label, n, t_max, t_min: dict(label=label, n=n, meta=dict(t_max=t_max, t_min=t_min))
    euler_like = table1.lagrange_clock([mk("Lagrange", 48, 16.0, 38.0), mk("Euler(0.05)", 48, 16.1, 38.6)])
    assert euler_like[-1].endswith("it runs on the Euler clock.")
    early = table1.lagrange_clock([mk("Lagrange", 48, 11.9, 32.5), mk("Euler(0.05)", 48, 16.1, 38.6)])
    assert "0 of 2" in early[-1] and "Euler clock" not in early[-1]


def test_figure_writers_draw_the_data_they_are_given(tmp_path, figures):
    x, L = Problem(16).lattice()
    snaps = {t * L: x for t in (0.125, 0.25, 0.5, 1.0, 2.0)}
    t, K = np.linspace(0, 60, 30), np.linspace(0, 1, 30)
    plotting.snapshot_panels(snaps, L, (0.125, 1.0), "t", tmp_path / "a.png")
    titles = [ax.get_title() for ax in figures[-1].axes]
    assert titles == [f"t/tau = {0.125:.3g}", f"t/tau = {1.0:.3g}"]
    plotting.histories([("a", t, K, L, 256.0)], "t", tmp_path / "b.png", per_mass=True, x_over_L=True)
    (line,) = figures[-1].axes[0].get_lines()
    np.testing.assert_allclose(line.get_xdata(), t / L)
    np.testing.assert_allclose(line.get_ydata(), K / 256.0)
    nodes, Lg = Problem(12).mapped_mesh()
    X = np.stack(np.meshgrid(nodes, nodes, indexing="ij"), axis=-1)
    plotting.mesh_png(X, Lg, tmp_path / "m.png", "mesh")
    ax = figures[-1].axes[0]
    assert ax.get_xlim() == (-Lg / 2, Lg / 2) and ax.get_ylim() == (-Lg / 2, Lg / 2)   # the box, not past it
    assert sum(len(c.get_paths()) for c in ax.collections) >= 144                     # every zone drawn
    plotting.density_surfaces(snaps, L, [("max", 0.5 * L), ("min", L)], tmp_path / "c.png", Problem(16).h)
    plotting.lattice_png(x, L, tmp_path / "d.png", "t")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png", "c.png", "d.png", "m.png"]  # no temp files


def _sleepy(row, root=None, threads=None):
    import time as _t
    start = _t.time()
    if "barrier" in row:   # returns only once the other row holding it runs too
        row["barrier"].wait(timeout=60)
    _t.sleep(row["sleep"])
    return dict(start=start, end=_t.time(), threads=threads)


def _rows():
    return [dict(label="P", method="spam", n=64, layout="particles", params={}, sleep=0.3, weight=8.0),
            dict(label="P", method="spam", n=128, layout="particles", params={}, sleep=0.3, weight=8.0),
            dict(label="G", method="euler", n=192, layout="grid", params={}, sleep=0.3, weight=1.0),
            dict(label="G", method="euler", n=96, layout="grid", params={}, sleep=0.3, weight=1.0),
            dict(label="G", method="euler", n=48, layout="grid", params={}, sleep=0.3, weight=1.0)]


_SLEEPY = pool.Rows(run=_sleepy, folder=None, read=None)


def test_schedule_runs_one_row_per_core_costliest_first_particle_rows_on_one_thread():
    import multiprocessing
    rows = _rows()
    with multiprocessing.Manager() as manager:
        # the two costliest rows meet at a barrier: if the schedule ran them one after the other,
        # the first would wait for the second in vain (a broken barrier fails its row and the test)
        barrier = manager.Barrier(2)
        for r in rows:
            if (r["label"], r["n"]) in {("P", 128), ("G", 192)}:
                r["barrier"] = barrier
        got = []
        pool.run_rows(rows, _SLEEPY, None, lambda r, meta: got.append((r, meta)), jobs=2)
    assert len(got) == 5
    spans = {(r["label"], r["n"]): (m["start"], m["end"]) for r, m in got}
    costliest = [spans[("P", 128)][0], spans[("G", 192)][0]]
    others = [a for k, (a, _) in spans.items() if k not in {("P", 128), ("G", 192)}]
    assert max(costliest) < min(others)                          # the costliest rows start first

    def running(t):
        return sum(a <= t < b for a, b in spans.values())
    assert max(running(a) for a, _ in spans.values()) <= 2       # never more than two rows: one per core
    assert {(r["layout"], m["threads"]) for r, m in got} == {("particles", 1), ("grid", None)}


def test_schedule_with_one_job_runs_the_rows_in_turn_with_their_default_threads():
    got = []
    pool.run_rows(_rows(), _SLEEPY, None, lambda r, meta: got.append((r, meta)), jobs=1)
    assert [r["n"] for r, _ in got] == [128, 192, 64, 96, 48]   # costliest first
    assert all(m["threads"] is None for _, m in got)
    spans = [(m["start"], m["end"]) for _, m in got]
    assert all(b[0] >= a[1] for a, b in zip(spans, spans[1:]))


def test_reuse_needs_the_same_problem(tmp_path):
    # a perturbed problem is another run: its own folder, and never reused as the unperturbed one
    jittered = api.default_out("lagrange", 12, Scene.table1(), tmp_path, problem=dict(jitter=0.1, seed=1))
    assert jittered.name == "lagrange-n12-jitter_0.1-seed_1"
    api.run("lagrange", 12, scene=Scene.table1(), out=jittered, problem=dict(jitter=0.1, seed=1))
    assert api.finished(jittered, "lagrange", Scene.table1(), problem=dict(jitter=0.1, seed=1)) is not None
    assert api.finished(jittered, "lagrange", Scene.table1()) is None


# -- the asymptotic range and --extended --------------------------------------------------------

def _series(values, sizes=(12, 24, 48, 96, 192, 384)):
    """Points whose K_max/M are ``values`` (t_max/L = the same numbers, for simplicity)."""
    out = []
    for n, v in zip(sizes, values):
        L, M = float(n), n * n / 3.61
        out.append(_meta(n, L, M, v * L, v * M))
    return out


def test_the_limit_is_fitted_on_the_asymptotic_range_and_recovers_a_known_order():
    # a + b L^-2 from 48 on, preceded by two sizes that do not follow it: the tail is 48..384 and the
    # limit is a to round-off
    sizes = (12, 24, 48, 96, 192, 384)
    vals = [0.05, 0.12] + [0.11 - 40.0 / n ** 2 for n in sizes[2:]]
    assert convergence.asymptotic_tail(vals) == 4
    lim = table1.continuum_limit(_series(vals, sizes), "K_max/M")
    assert lim["sizes"] == [48, 96, 192, 384]
    assert lim["value"] == pytest.approx(0.11, abs=1e-6)


def test_a_sequence_that_turns_over_claims_no_limit():
    # conventional SPAM's K_max/M rises to 256^2 and falls at 512^2: no continuum limit is claimed
    pts = _series([0.1031, 0.1082, 0.11052, 0.11157, 0.10869], (32, 64, 128, 256, 512))
    lim = table1.continuum_limit(pts, "K_max/M")
    assert lim["value"] is None and "turns down at 512^2" in lim["why"] and lim["sizes"] == [256, 512]
    assert convergence.asymptotic_tail([1.0, 2.0, 3.0]) == 2      # changes that do not shrink: no range


def test_extended_rows_add_384_grids_and_512_particles_on_mpi():
    r = table1.rows(extended=True)
    assert {x["n"] for x in r if x["method"] == "lagrange"} == {12, 24, 48, 96, 192, 384}
    big = [x for x in r if x["n"] == 512]
    assert {x["method"] for x in big} == {"spam", "spam_m"} and all(x["mpi"] for x in big)
    assert not any(x["mpi"] for x in table1.rows())


@pytest.mark.lammps
def test_an_mpi_row_runs_on_two_ranks_and_reads_its_summary_back(tmp_path):
    row = dict(label="SPAM", method="spam", n=16, params={}, layout="particles", key="spam", mpi=2)
    meta = pool.run_on_ranks(row, tmp_path / "spam-n16")
    assert meta["status"] == "ok" and meta["n"] == 16 and meta["versions"]
    one = api.run("spam", 16, save=False).meta
    assert meta["K_max"] == pytest.approx(one["K_max"], rel=1e-12)


def test_the_results_table_is_pasted_between_the_markers_only(tmp_path):
    done = []
    for n in (12, 24, 48, 96):
        L, M = float(n), n * n / 3.61
        done.append(dict(label="Euler(0.05)", method="euler", n=n, key="euler-0.05",
                         meta=_meta(n, L, M, L * (0.33 + 0.2 / L), M * (0.11 - 0.5 / L))))
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\nbefore\n{table1.BEGIN}\nold table\n{table1.END}\nafter\n")
    table1.paste(done, readme, table1.command_line(extended=True))
    text = readme.read_text()
    assert "Generated by `expansion table1 --extended`" in text   # the stamp names the rows' command
    assert text.startswith("# x\nbefore\n") and text.endswith(f"{table1.END}\nafter\n") and "old table" not in text
    row48 = next(line for line in text.splitlines() if line.startswith("| Euler(0.05) | 48^2"))
    assert f"{0.33 + 0.2 / 48:.4g}" in row48 and "%" in row48       # ours, and the difference from the paper's row
    assert "| Euler(0.05) | 96^2" in text and "limit 1/L -> 0" in text
    bare = tmp_path / "NOTES.md"
    bare.write_text("no markers\n")
    with pytest.raises(table1.InputError, match="no"):
        table1.paste(done, bare)
    assert bare.read_text() == "no markers\n"


def test_the_convergence_plot_shows_the_maximum_against_one_over_L(tmp_path, figures):
    # convergence.png was once a near-copy of the overview; it now draws K_max/M and t_max/L
    # against 1/L with the continuum band
    series = {"Euler(0.05)": [(1 / 48, 0.100, 0.3356), (1 / 96, 0.106, 0.3373), (1 / 24, 0.0915, 0.3345)]}
    ref = {"K_max_M": dict(value=0.1135, err=6e-5), "t_max_L": dict(value=0.3382, err=3e-4)}
    path = plotting.convergence_png(series, ref, tmp_path / "convergence.png")
    assert path.stat().st_size > 10_000
    for k, ax in enumerate(figures[-1].axes):                # K_max/M, then t_max/L, against 1/L, sorted
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "Euler(0.05)"]
        pts = sorted(series["Euler(0.05)"])
        np.testing.assert_allclose(line.get_xdata(), [p[0] for p in pts])
        np.testing.assert_allclose(line.get_ydata(), [p[1 + k] for p in pts])
