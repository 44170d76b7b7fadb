"""SPAM in LAMMPS: physics asserted, not numbers copied."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import expansion
from expansion.methods.lammps.decks import write_data
from expansion.core.problem import Problem
from expansion.core.reference import paper_row
from expansion.core.scene import Scene

pytestmark = pytest.mark.lammps
REPO = Path(__file__).resolve().parents[2]
DECKS = REPO / "lammps_inputs"      # the decks as a plain-lmp user runs them


def test_import_and_load_lammps_with_a_clean_environment():
    env = {k: v for k, v in os.environ.items() if k not in ("LD_LIBRARY_PATH", "LD_PRELOAD")}
    code = "import expansion.methods.lammps.runner as m; print(m.lammps_version())"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().isdigit()


def test_short_run_conserves_energy_and_momentum():
    L = Problem(16).box("particles")
    rec = expansion.run("spam", 16, scene=Scene.table1().with_(t_end=0.5 * L, quantities=("K", "K_particles", "energy", "momentum")),
                        save=False, dt=0.05)
    assert rec.meta["status"] == "ok"
    # velocity Verlet at dt = 0.05 (not the default 0.2: the bound is for the bookkeeping, not the step): drift ~1e-6 measured; 1e-5 leaves room, still catches a wrong U
    assert rec.meta["energy_drift"] < 1e-5
    # pair forces are equal and opposite: the total momentum stays at round-off
    assert np.max(np.abs(rec["px"])) < 1e-10 and np.max(np.abs(rec["py"])) < 1e-10
    # the internal energy is the SPH sum_i rho_i/2 of the lattice
    from expansion.core import kernels
    x, _ = Problem(16).lattice()
    assert rec["U"][0] == pytest.approx(kernels.summation_density(x, L, Problem(16).h).sum() / 2, rel=1e-9)
    # hydrodynamic K excludes fluctuations: never above the particle KE
    assert np.all(rec["K"] <= rec["K_particles"] * (1 + 1e-6))


def test_n32_reproduces_table1_row(tmp_path):
    # the agreement with the paper asked of SPAM: times and K_max within 2%, K_min within 20%
    rec = expansion.run("spam", 32, out=tmp_path / "r")
    m, ref = rec.meta, paper_row("spam", 32)
    assert m["status"] == "ok" and m["min_confirmed"]
    assert m["t_max"] == pytest.approx(ref["t_max"], rel=0.02)
    assert m["K_max"] == pytest.approx(ref["K_max"], rel=0.02)
    assert m["t_min"] == pytest.approx(ref["t_min"], rel=0.02)
    assert m["K_min"] == pytest.approx(ref["K_min"], rel=0.20)
    assert sorted(os.listdir(tmp_path / "r")) == [".expansion-results.json", "history.csv", "log.lammps", "summary.json"]
    assert m["E0_per_N"] == pytest.approx(0.27341, rel=5e-3)


@pytest.mark.slow
def test_n64_reproduces_table1_row():
    rec = expansion.run("spam", 64, save=False)
    m, ref = rec.meta, paper_row("spam", 64)
    for k in ("t_max", "K_max", "t_min"):
        assert m[k] == pytest.approx(ref[k], rel=0.02)
    assert m["K_min"] == pytest.approx(ref["K_min"], rel=0.20)


def test_unstable_time_step_stops_and_keeps_history(tmp_path):
    rec = expansion.run("spam", 16, out=tmp_path / "r", dt=10.0)  # dt = 3 is still stable
    assert rec.meta["status"] == "unstable"
    assert "t = " in rec.meta["message"]
    assert len(rec.t) >= 2 and (tmp_path / "r" / "history.csv").exists()


def _lmp():
    exe = shutil.which("lmp", path=os.path.dirname(sys.executable))
    assert exe, "the lammps wheel ships an lmp executable in the venv"
    return exe


def test_lmp_executable_runs_the_same_trajectory(tmp_path):
    """`lmp -in lammps_inputs/in.spam` on the driver's data file, with the deck's own defaults
    (threads, pair style, dt), and the Python driver write identical dumps."""
    from expansion.methods.spam import Params
    n, dt, t_end, every = 16, Params().dt, 6.0, 1.0     # the deck's default dt is the driver's
    x, L = Problem(n).lattice()
    write_data(tmp_path / "spam-n16.data", x, L, "test")
    subprocess.run([_lmp(), "-in", str(DECKS / "in.spam"), "-var", "decks", str(DECKS), "-var", "n", str(n),
                    "-var", "lattice", "0",
                    "-var", "data", str(tmp_path / "spam-n16.data"), "-var", "t_end", str(t_end),
                    "-var", "dump_every", str(every), "-var", "dump_file", str(tmp_path / "lmp.lammpsdump.gz"),
                    "-var", "table_file", str(tmp_path / "lucy.table"), "-log", str(tmp_path / "log.lammps"),
                    "-screen", "none"], cwd=tmp_path, check=True)
    rec = expansion.run("spam", n, out=tmp_path / "py", dt=dt,
                        scene=Scene.table1().with_(t_end=t_end, dump_every=every, dump_format="lammps",
                                                  sample_every_tau=every / L))
    import gzip
    a = gzip.open(tmp_path / "lmp.lammpsdump.gz", "rt").read()
    b = gzip.open(tmp_path / "py" / "traj.lammpsdump.gz", "rt").read()
    assert a == b
    # and the MDAnalysis path gives the in-situ K(t) to round-off (double-precision columns)
    from expansion.analysis.dumps import ke_history
    res = ke_history(tmp_path / "lmp.lammpsdump.gz", dt, Problem(n).h, L=L)
    assert res.precision == "double"
    np.testing.assert_allclose(res.t, rec.t, rtol=1e-12)
    np.testing.assert_allclose(res.K, rec["K"], rtol=1e-8, atol=1e-12 * rec["K"].max())


@pytest.mark.parametrize("n", [32, 33])
def test_the_deck_builds_the_mapped_lattice_itself(n, tmp_path):
    """With no data file, in.spam maps the lattice with Newton steps in LAMMPS: the same positions
    as Problem.lattice() to round-off (even and odd n), so a LAMMPS user needs no Python."""
    (tmp_path / "in.dump").write_text(f"include {DECKS / 'in.spam'}\nwrite_dump all custom lat.dump id x y "
                                      "modify format float %.17g sort id\n")
    subprocess.run([_lmp(), "-in", "in.dump", "-var", "n", str(n), "-var", "decks", str(DECKS), "-var", "threads", "0",
                    "-screen", "none", "-log", "none"], cwd=tmp_path, check=True)
    got = np.loadtxt(tmp_path / "lat.dump", skiprows=9)[:, 1:3]
    want, L = Problem(n).lattice()
    key = lambda a: a[np.lexsort((a[:, 1], a[:, 0]))]
    assert got.shape == want.shape
    assert np.max(np.abs(key(got) - key(want))) < 1e-12 * L


@pytest.mark.lammps
def test_one_openmp_thread_runs(tmp_path):
    # numba's 'omp' layer beside the LAMMPS wheel's own libgomp crashed this run (SIGSEGV in LAMMPS's
    # run); the package selects numba's workqueue layer. A fresh process: the layer is chosen once.
    exe = shutil.which("expansion", path=os.path.dirname(sys.executable))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    r = subprocess.run([exe, "run", "spam", "--n", "16", "--t-end", "5", "--threads", "1", "--quiet",
                        "--out", str(tmp_path / "r")], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    # and the one-thread run is the run: its history equals an in-process two-thread run's
    got = np.loadtxt(tmp_path / "r" / "history.csv", delimiter=",", skiprows=1)
    ref = expansion.run("spam", 16, scene=Scene.table1().with_(t_end=5.0), save=False)
    assert got.shape[0] == len(ref.t)
    np.testing.assert_allclose(got[:, 1], ref["K"], rtol=1e-10, atol=1e-12 * ref["K"].max())


@pytest.mark.parametrize("method", ["spam", "spam_m"])
def test_the_k_samples_run_on_the_runs_threads_and_the_count_is_restored(method, monkeypatch):
    # a one-thread run keeps one core busy (table1 --jobs 2 runs two side by side): the numba K
    # deposits too, and an in-process caller's thread count is back after the run
    import numba
    from expansion.core import kernels
    seen = []
    deposit = kernels.grid_fields
    monkeypatch.setattr(kernels, "grid_fields", lambda *a, **k: seen.append(numba.get_num_threads()) or deposit(*a, **k))
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one core: a one-thread run cannot be told from the default")
    previous = numba.get_num_threads()
    numba.set_num_threads(2)                                     # a caller's own count, not the machine's
    before = numba.get_num_threads()
    meta = expansion.run(method, 16, scene=Scene.table1().with_(t_end=5.0), save=False, threads=1).meta
    assert seen and set(seen) == {1} and meta["threads"] == 1
    assert numba.get_num_threads() == before == 2
    numba.set_num_threads(previous)


def test_lucy_table_is_written_once_into_the_cache_and_reused(tmp_path, monkeypatch):
    """The cache holds one whole table per (h, points, LAMMPS build), renamed into place, no stage
    left behind; asking again returns the same file untouched, and a different h is another file."""
    from expansion.methods.lammps import tables
    monkeypatch.setenv(tables.CACHE_ENV, str(tmp_path / "cache"))
    (tmp_path / "cache").mkdir()
    mine = tmp_path / "cache" / "my-notes.txt"      # a user's file in the folder pointed at
    mine.write_text("keep me")
    path = tables.lucy_table(6.0, 200)
    assert path.parent == tmp_path / "cache" and path.is_file()
    stat = path.stat()
    assert tables.lucy_table(6.0, 200) == path
    assert path.stat().st_mtime_ns == stat.st_mtime_ns and path.stat().st_ino == stat.st_ino
    text = path.read_text()
    assert text.count("\nLUCY\n") == 1 and "N 200 R 1e-06 6" in text
    other = tables.lucy_table(5.0, 200)
    assert other != path and "N 200 R 1e-06 5" in other.read_text()
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == sorted([path.name, other.name, mine.name])
    assert mine.read_text() == "keep me"


def test_a_failed_table_write_removes_only_what_it_made(tmp_path, monkeypatch):
    """LAMMPS fails mid-write: the half table and the empty stage go; the user's files stay."""
    from expansion.methods.lammps import tables
    folder = tmp_path / "cache"
    folder.mkdir()
    (folder / "mine.txt").write_text("keep me")
    monkeypatch.setenv(tables.CACHE_ENV, str(folder))

    def broken(target, h, points):
        target.write_text("half a table")
        raise RuntimeError("LAMMPS died")
    monkeypatch.setattr(tables, "_write", broken)
    with pytest.raises(RuntimeError, match="died"):
        tables.lucy_table(6.0, 200)
    assert [p.name for p in folder.iterdir()] == ["mine.txt"] and (folder / "mine.txt").read_text() == "keep me"


def test_the_deck_writes_its_table_only_when_missing(tmp_path):
    """pair_write appends to an existing file; the deck must leave an existing table alone."""
    table = tmp_path / "lucy.table"
    for _ in range(2):
        subprocess.run([_lmp(), "-in", str(DECKS / "in.spam"), "-var", "decks", str(DECKS), "-var", "n", "16",
                        "-var", "t_end", "0", "-var", "table_n", "200", "-var", "table_file", str(table),
                        "-log", "none", "-screen", "none"], cwd=tmp_path, check=True)
    assert table.read_text().count("\nLUCY\n") == 1


def test_without_a_writable_cache_the_run_writes_its_own_table(tmp_path, monkeypatch):
    from expansion.methods.lammps import tables
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(tables.CACHE_ENV, str(blocker / "cache"))
    assert tables.lucy_table(6.0, 200) is None
    rec = expansion.run("spam", 16, scene=Scene.table1().with_(t_end=2.0), save=False, table_n=200)
    assert rec.meta["status"] == "ok" and blocker.read_text() == "not a folder"


@pytest.mark.parametrize("method", ["spam", "spam_m"])
def test_table1_k_at_every_fourth_sample_gives_the_extrema_of_every_sample(method):
    # the Table I scene evaluates K at every 4th sample and around its turns (core.thinning); the
    # samples it keeps are the full cadence's, number for number, and so are the extrema
    full = expansion.run(method, 16, scene=Scene.table1().with_(k_every=1), save=False)
    thin = expansion.run(method, 16, save=False)
    assert thin.meta["samples_kept"] < 0.5 * full.meta["samples_kept"] == 0.5 * len(full.t)
    for k in ("t_max", "K_max", "t_min", "K_min"):
        assert thin.meta[k] == full.meta[k]
    assert thin.meta["min_confirmed"] and 0 <= thin.meta["samples_taken"] - full.meta["samples_taken"] < 4
    within = thin.t <= full.t[-1]
    at = np.searchsorted(full.t, thin.t[within])
    assert np.array_equal(full.t[at], thin.t[within])
    for col in ("K", "K_particles", "E"):
        assert np.array_equal(full[col][at], thin[col][within])
