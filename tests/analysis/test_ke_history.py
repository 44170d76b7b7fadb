"""The MDAnalysis path: dumps of SPAM and SPAM_M runs give the in-situ K(t); bad dumps are one line."""
import gzip
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import expansion
from expansion.analysis.dumps import DumpError, ke_history
from expansion.core.problem import H, Problem
from expansion.core.scene import Scene

pytestmark = pytest.mark.lammps
SCRIPT = Path(__file__).resolve().parents[2] / "analysis" / "ke_history.py"


@pytest.fixture(scope="module", params=["spam", "spam_m"])
def dumped_run(request, tmp_path_factory):
    n, dt = 16, 0.05
    L = Problem(n).box("particles")
    out = tmp_path_factory.mktemp(request.param) / "run"
    every = 10 * dt
    # K at every sample (k_every 1), so that every frame has its in-situ value to compare with
    rec = expansion.run(request.param, n, out=out, dt=dt, scene=Scene.table1().with_(
        t_end=30 * every, dump_every=every, dump_format="lammps", sample_every_tau=every / L, k_every=1))
    return out, rec


def test_dump_reproduces_the_in_situ_history(dumped_run):
    out, rec = dumped_run
    res = ke_history(out / "traj.lammpsdump.gz", rec.meta["dt"], H, L=rec.meta["L"])
    assert res.precision == "double"
    np.testing.assert_allclose(res.t, rec.t, rtol=1e-12)
    # to 1e-8 relative (the agreement asked of the analysis path); the same positions in double precision give round-off
    assert np.max(np.abs(res.K - rec["K"])) <= 1e-8 * np.max(rec["K"])
    np.testing.assert_allclose(res.K_particles, rec["K_particles"], rtol=1e-10)


def test_parallel_workers_after_openmp_give_the_serial_history(dumped_run):
    # this process has run LAMMPS and numba's parallel deposit (OpenMP) by now: MDAnalysis's own
    # forked pool was killed by libgomp here; the spawned workers must give the serial numbers
    out, rec = dumped_run
    serial = ke_history(out / "traj.lammpsdump.gz", rec.meta["dt"], H, L=rec.meta["L"])
    two = ke_history(out / "traj.lammpsdump.gz", rec.meta["dt"], H, L=rec.meta["L"],
                     backend="multiprocessing", n_workers=2)
    np.testing.assert_array_equal(two.t, serial.t)
    np.testing.assert_allclose(two.K, serial.K, rtol=1e-12)


def test_script_writes_ke_history(dumped_run):
    out, _ = dumped_run
    r = subprocess.run([sys.executable, str(SCRIPT), str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "max |dK| / K_max" in r.stdout and (out / "ke_history.csv").exists()
    # the new file is the program's: the folder may still be replaced by a later run
    assert "ke_history.csv" in json.loads((out / ".expansion-results.json").read_text())["files"]


def test_truncated_dump_reports_the_frame_and_keeps_the_rest(dumped_run, tmp_path):
    out, rec = dumped_run
    text = gzip.open(out / "traj.lammpsdump.gz", "rt").read()
    lines = text.splitlines(keepends=True)
    per = len(lines) // len(rec.t)                      # lines per frame
    bad = tmp_path / "traj.lammpsdump.gz"
    cut = lines[: 3 * per + per // 2]                   # three whole frames, then half of one
    cut[3 * per + 12] = "garbage here\n"
    with gzip.open(bad, "wt") as f:
        f.writelines(cut)
    with pytest.raises(DumpError, match="frame") as err:
        ke_history(bad, rec.meta["dt"], H, L=rec.meta["L"])
    kept = err.value.results
    assert kept is not None and len(kept.t) == 3
    np.testing.assert_allclose(kept.K, rec["K"][:3], rtol=1e-8)


def test_missing_dump_is_one_line(tmp_path):
    (tmp_path / "summary.json").write_text('{"dt": 0.05}')
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_corrupt_frame_reports_the_frame(dumped_run, tmp_path):
    out, rec = dumped_run
    lines = gzip.open(out / "traj.lammpsdump.gz", "rt").read().splitlines(keepends=True)
    per = len(lines) // len(rec.t)
    lines[5 * per + 20] = "1 1 not-a-number 0 0 0 0 0 0 0 0 0\n"   # a whole dump, one bad line in frame 5
    bad = tmp_path / "traj.lammpsdump.gz"
    with gzip.open(bad, "wt") as f:
        f.writelines(lines)
    with pytest.raises(DumpError, match="frame 5") as err:
        ke_history(bad, rec.meta["dt"], H, L=rec.meta["L"])
    assert len(err.value.results.t) == 5


def test_gzip_cut_short_keeps_the_frames_before_the_damage(dumped_run, tmp_path):
    # the realistic case: the writer was killed, the compressed stream ends early
    out, rec = dumped_run
    raw = (out / "traj.lammpsdump.gz").read_bytes()
    bad = tmp_path / "traj.lammpsdump.gz"
    bad.write_bytes(raw[: int(0.6 * len(raw))])
    with pytest.raises(DumpError, match="frame") as err:
        ke_history(bad, rec.meta["dt"], H, L=rec.meta["L"])
    kept = err.value.results
    assert kept is not None and 0 < len(kept.t) < len(rec.t)
    np.testing.assert_allclose(kept.K, rec["K"][: len(kept.t)], rtol=1e-8)
    assert f"frame {len(kept.t)}" in str(err.value)


def test_plain_lmp_dump_gets_its_times_from_the_decks_info_file(tmp_path):
    # the script once assumed dt = 0.05 for a dump alone while in.spam steps at 0.2, so the
    # README's own plain-lmp command got times four times too short; now the deck says its dt
    DECKS = Path(__file__).resolve().parents[2] / "lammps_inputs"
    lmp = shutil.which("lmp", path=str(Path(sys.executable).parent))
    r = subprocess.run([lmp, "-in", str(DECKS / "in.spam"), "-var", "decks", str(DECKS), "-var", "n", "16",
                        "-var", "t_end", "6", "-var", "dump_every", "2", "-var", "threads", "0", "-log", "none",
                        "-screen", "none"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    dump = tmp_path / "spam-n16.lammpsdump.gz"
    assert (tmp_path / "spam-n16.lammpsdump.gz.info").read_text().split() == ["dt", "0.2", "h", "6.0"]
    r = subprocess.run([sys.executable, str(SCRIPT), str(dump)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    t = np.loadtxt(tmp_path / "spam-n16.ke_history.csv", delimiter=",", skiprows=1, usecols=0)
    np.testing.assert_allclose(t, [0.0, 2.0, 4.0, 6.0], rtol=1e-12)
    (tmp_path / "spam-n16.lammpsdump.gz.info").unlink()
    (tmp_path / "spam-n16.ke_history.csv").unlink()
    r = subprocess.run([sys.executable, str(SCRIPT), str(dump)], capture_output=True, text=True)
    assert r.returncode == 2 and "no time step" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "spam-n16.ke_history.csv").exists()


def test_frames_are_never_reached_by_seeking_in_the_gzip_stream(dumped_run, monkeypatch):
    # MDAnalysis seeks to each frame; in a gzip stream a seek restarts the decompression,
    # so a frame's cost grew with the length of the dump (0.19 s a frame of seeking at 64^2, 101
    # frames). The analysis now reads a plain copy: no gzip seek at all, the same numbers.
    out, rec = dumped_run
    seeks = []
    original = gzip.GzipFile.seek

    def counted(self, *args, **kw):
        seeks.append(args)
        return original(self, *args, **kw)

    monkeypatch.setattr(gzip.GzipFile, "seek", counted)
    res = ke_history(out / "traj.lammpsdump.gz", rec.meta["dt"], H, L=rec.meta["L"])
    assert seeks == [] and len(res.t) == len(rec.t)
    assert np.max(np.abs(res.K - rec["K"])) <= 1e-8 * np.max(rec["K"])


# -- the driver's H5MD trajectory ---------------------------------------------------------------

@pytest.fixture(scope="module", params=["spam", "spam_m"])
def h5md_run(request, tmp_path_factory):
    n, dt = 16, 0.05
    L = Problem(n).box("particles")
    every = 10 * dt
    out = tmp_path_factory.mktemp(request.param + "-h5md") / "run"
    # frames every 10 steps, samples every 4: the hook runs at both cadences (their gcd)
    rec = expansion.run(request.param, n, out=out, dt=dt, scene=Scene.table1().with_(
        t_end=30 * every, dump_every=every, dump_format="h5md", sample_every_tau=4 * dt / L, k_every=1))
    return out, rec, every


def test_h5md_holds_positions_velocities_time_and_box_and_gives_the_in_situ_history(h5md_run):
    import MDAnalysis as mda
    out, rec, every = h5md_run
    assert not (out / "traj.lammpsdump.gz").exists()          # LAMMPS wrote no text dump beside it
    u = mda.Universe(str(out / "traj.h5md"), format="H5MD")
    assert u.trajectory.n_frames == 31 and u.atoms.n_atoms == rec.meta["N"]
    ts = u.trajectory[7]
    assert ts.has_velocities and ts.data["step"] == 70 and ts.time == pytest.approx(7 * every, rel=1e-6)
    assert ts.dimensions[0] == pytest.approx(rec.meta["L"], rel=1e-6)
    res = ke_history(out / "traj.h5md", None, None)             # dt, h and L from the file
    assert res.precision == "double"
    np.testing.assert_allclose(res.t, every * np.arange(31), rtol=1e-12)
    insitu = dict(zip(np.round(rec.t, 9), rec["K"]))
    shared = [(k, insitu[t]) for t, k in zip(np.round(res.t, 9), res.K) if t in insitu]
    assert len(shared) >= 6                                       # every 20 steps a frame meets a sample
    got, want = np.array(shared).T
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(rec["K"])  # the same doubles: round-off
    two = ke_history(out / "traj.h5md", None, None, backend="multiprocessing", n_workers=2)
    np.testing.assert_allclose(two.K, res.K, rtol=1e-12)


def test_h5md_run_has_its_own_folder_name_and_the_script_reads_it(h5md_run, tmp_path):
    out, rec, every = h5md_run
    scene = Scene.table1().with_(dump_every=every, dump_format="h5md")
    assert expansion.api.default_out("spam", 16, scene, tmp_path).name == f"spam-n16-h5md{every:g}"
    r = subprocess.run([sys.executable, str(SCRIPT), str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "31 frames (double precision" in r.stdout and "max |dK| / K_max" in r.stdout


def test_a_damaged_h5md_file_is_one_line(h5md_run, tmp_path):
    out, _, _ = h5md_run
    bad = tmp_path / "traj.h5md"
    bad.write_bytes((out / "traj.h5md").read_bytes()[:5000])   # the writer killed early
    r = subprocess.run([sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "cannot read" in r.stderr and not (tmp_path / "traj.ke_history.csv").exists()


def test_a_text_dump_cannot_be_resumed_and_says_why_and_a_format_needs_a_spacing(tmp_path):
    from expansion.core.errors import InputError
    for asked in (dict(resume=True), dict()):
        with pytest.raises(InputError, match="a LAMMPS text dump cannot be resumed .* use --dump-format h5md"):
            expansion.api.plan("spam", 16, Scene.table1().with_(dump_every=1.0, dump_format="lammps",
                                                                checkpoint_every=10.0), out=tmp_path / "r", **asked)
    expansion.api.plan("spam", 16, Scene.table1().with_(dump_every=1.0, checkpoint_every=10.0), out=tmp_path / "r")
    with pytest.raises(InputError, match="unknown dump format"):
        Scene.table1().with_(dump_every=1.0, dump_format="xyz")
    r = subprocess.run([sys.executable, "-m", "expansion.cli", "run", "spam", "--n", "16", "--dump-format", "h5md",
                        "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert r.returncode == 2 and "--dump-format needs --dump-every" in r.stderr and not (tmp_path / "x").exists()
