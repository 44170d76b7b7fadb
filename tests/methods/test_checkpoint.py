"""Checkpoint and restart: a run killed mid-way resumes to the uninterrupted history, bit for bit."""
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import expansion
from expansion.core import checkpoint
from expansion.core.scene import Scene

EXE = shutil.which("expansion", path=os.path.dirname(sys.executable))


def _faulted(fault: str) -> dict:
    """The environment of a run that kills or interrupts itself right after its first checkpoint
    (:data:`expansion.core.checkpoint.FAULT_ENV`): deterministic, no polling, no race with the end."""
    return dict(os.environ, **{checkpoint.FAULT_ENV: fault})


def _kill_and_resume(tmp_path, args, every, rtol=0.0):
    full, cut = tmp_path / "full", tmp_path / "cut"
    subprocess.run([EXE, "run", *args, "--quiet", "--out", str(full)], check=True, capture_output=True)
    ck = tmp_path / ".cut.checkpoint.npz"
    p = subprocess.run([EXE, "run", *args, "--quiet", "--checkpoint-every", str(every), "--out", str(cut)],
                       capture_output=True, env=_faulted("kill"))
    assert p.returncode == -signal.SIGKILL
    assert ck.exists() and not cut.exists()           # killed: a checkpoint, no result
    r = subprocess.run([EXE, "run", *args, "--quiet", "--checkpoint-every", str(every), "--resume", "--out", str(cut)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = np.loadtxt(full / "history.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(cut / "history.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape
    if rtol == 0:
        assert np.array_equal(a, b)                     # the grid loop is deterministic: bit for bit
    else:
        assert np.max(np.abs(a[:, 1] - b[:, 1])) <= rtol * np.max(np.abs(a[:, 1]))
    assert not ck.exists()                              # removed once the run finished


def test_euler_killed_and_resumed(tmp_path):
    _kill_and_resume(tmp_path, ["euler", "--n", "48", "--eta", "0.1"], every=2.0)


@pytest.mark.slow
def test_lagrange_killed_and_resumed(tmp_path):
    _kill_and_resume(tmp_path, ["lagrange", "--n", "96"], every=8.0)


def test_resume_refuses_another_runs_checkpoint(tmp_path):
    scene = Scene.table1().with_(t_end=3.0, checkpoint_every=1.0)
    from expansion.core import checkpoint
    orig = checkpoint.Checkpoint.clear
    try:
        checkpoint.Checkpoint.clear = lambda self: None   # keep the checkpoint of a finished run
        expansion.run("euler", 12, scene=scene, out=tmp_path / "r", eta=0.05)
    finally:
        checkpoint.Checkpoint.clear = orig
    with pytest.raises(ValueError, match="another run"):
        expansion.run("euler", 12, scene=scene, out=tmp_path / "r", eta=0.10, resume=True)


def test_resume_refuses_a_checkpoint_of_other_code_in_one_line(tmp_path, capsys, monkeypatch):
    # a state written by other code need not have the same arrays: one line, not a failure in the solver
    from expansion.cli import main
    from expansion.core import checkpoint, provenance
    scene = Scene.table1().with_(t_end=3.0, checkpoint_every=1.0)
    monkeypatch.setattr(checkpoint.Checkpoint, "clear", lambda self: None)   # keep a finished run's checkpoint
    expansion.run("euler", 12, scene=scene, out=tmp_path / "r")
    monkeypatch.undo()
    monkeypatch.setattr(provenance, "code_hash", lambda: "0123456789abcdef")   # as after an upgrade
    code = main(["run", "euler", "--n", "12", "--t-end", "3", "--checkpoint-every", "1", "--resume",
                 "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "was written by other code" in err[0] and "without --resume" in err[0]


@pytest.mark.lammps
@pytest.mark.parametrize("method", ["spam", "spam_m"])
def test_particles_killed_and_resumed(method, tmp_path):
    # LAMMPS rebuilds its neighbour lists after read_restart, so sums may run in another order:
    # round-off (measured 1.5e-16 of K_max over the whole n = 32 run); 1e-10 leaves room for its growth
    _kill_and_resume(tmp_path, [method, "--n", "32"], every=10.0, rtol=1e-10)


@pytest.mark.lammps
def test_writing_checkpoints_does_not_disturb_the_run():
    # write_restart re-sorts the atoms; a run continued on the old neighbour list went wrong (2e-4 energy
    # error within 100 steps) until the next chunk was made to set up anew
    L = 30.4
    # dt = 0.05: the drift bound below was measured at that step (it grows as dt^2)
    a = expansion.run("spam", 16, scene=Scene.table1().with_(t_end=L), save=False, dt=0.05)
    b = expansion.run("spam", 16, scene=Scene.table1().with_(t_end=L, checkpoint_every=3.0), save=False, dt=0.05)
    assert b.meta["energy_drift"] < 1e-5
    assert np.max(np.abs(a["K"] - b["K"])) <= 1e-10 * np.max(a["K"])


def _wait_for(path, p, seconds=120):
    deadline = time.time() + seconds
    while not path.exists() and p.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert p.poll() is None, "the run ended before its first checkpoint: make it longer"


@pytest.mark.lammps
def test_spam_m_interrupted_exits_130_and_resumes(tmp_path):
    # SIGINT right after the first checkpoint (deterministic): the run stops (exit 130, no result),
    # says where its checkpoint is, and resumes to the uninterrupted history
    args = ["spam_m", "--n", "32", "--quiet"]
    subprocess.run([EXE, "run", *args, "--out", "full"], cwd=tmp_path, check=True, capture_output=True)
    p = subprocess.run([EXE, "run", *args, "--checkpoint-every", "10", "--out", "cut"], cwd=tmp_path,
                       capture_output=True, text=True, env=_faulted("interrupt"))
    assert p.returncode == 130, p.stderr
    assert "interrupted" in p.stderr and "Exception ignored" not in p.stderr
    assert ".cut.checkpoint.npz at t = 10:" in p.stderr and "--resume continues it" in p.stderr
    assert not (tmp_path / "cut").exists()
    r = subprocess.run([EXE, "run", *args, "--checkpoint-every", "10", "--resume", "--out", "cut"], cwd=tmp_path,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = np.loadtxt(tmp_path / "full" / "history.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "cut" / "history.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape
    assert np.max(np.abs(a[:, 1] - b[:, 1])) <= 1e-10 * np.max(np.abs(a[:, 1]))


@pytest.mark.slow
@pytest.mark.lammps
def test_spam_m_ctrl_c_inside_the_fix_callback_exits_130(tmp_path):
    # a real Ctrl-C at an arbitrary moment, most likely inside the fix's ctypes callback: it must stop
    # the run, not be swallowed (timing-dependent by nature, so a slow test; the fault above is the
    # deterministic one). dt = 0.05: about 1000 steps, so the signal lands mid-run
    args = ["spam_m", "--n", "32", "--dt", "0.05", "--quiet"]
    p = subprocess.Popen([EXE, "run", *args, "--checkpoint-every", "10", "--out", "cut"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))   # not ignored (cf. test_cluster)
    _wait_for(tmp_path / ".cut.checkpoint.npz", p)
    time.sleep(0.3)
    assert p.poll() is None, "the run ended before the signal: make it longer"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted" in err and "Exception ignored" not in err and not (tmp_path / "cut").exists()


@pytest.mark.lammps
def test_particle_resume_with_a_relative_results_folder(tmp_path):
    # LAMMPS works in the staging folder: a relative restart path must not be resolved against it
    args = ["spam", "--n", "32", "--quiet", "--checkpoint-every", "10", "--out", "rel/r"]
    p = subprocess.run([EXE, "run", *args], cwd=tmp_path, capture_output=True, env=_faulted("kill"))
    assert p.returncode == -signal.SIGKILL and (tmp_path / "rel" / ".r.checkpoint.npz").exists()
    r = subprocess.run([EXE, "run", *args, "--resume"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "rel" / "r" / "history.csv").exists()


# -- the trajectory survives ------------------------------------------------------------------

_WRITER = """
import sys, numpy as np
from expansion.methods.lammps.trajectory import H5mdTrajectory
N, rng = 4096, np.random.default_rng(1)
with H5mdTrajectory(sys.argv[1], N, 100.0, 0.2, 6.0) as w:
    for i in range(100000):
        w.write(5 * i, i, rng.uniform(-50, 50, (N, 2)), rng.normal(size=(N, 2)))
        print(w.frames, flush=True)
"""


@pytest.mark.parametrize("after", [5, 23, 61])
def test_a_killed_h5md_writer_leaves_every_frame_it_flushed(tmp_path, after):
    # SIGKILL lands anywhere, mid-frame included: the file opens, and holds at least every frame the
    # writer had reported written (each is flushed before it reports)
    from expansion.analysis.dumps import DumpError, ke_history
    path = tmp_path / "traj.h5md"
    p = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, text=True)
    for _ in range(after):
        written = int(p.stdout.readline())
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    try:
        res = ke_history(path, None, None)
    except DumpError as exc:                      # killed mid-frame: the frames before it
        assert "incomplete" in str(exc)
        res = exc.results
    assert len(res.t) >= written and np.array_equal(res.t, 0.2 * 5 * np.arange(len(res.t)))


@pytest.mark.lammps
def test_a_killed_run_resumes_its_trajectory_to_the_uninterrupted_one(tmp_path):
    from expansion.analysis.dumps import ke_history
    import h5py
    args = ["spam", "--n", "16", "--t-end", "30", "--dump-every", "1", "--quiet"]
    subprocess.run([EXE, "run", *args, "--out", str(tmp_path / "full")], check=True, capture_output=True)
    p = subprocess.run([EXE, "run", *args, "--checkpoint-every", "10", "--out", str(tmp_path / "cut")],
                       capture_output=True, env=_faulted("kill"))
    assert p.returncode == -signal.SIGKILL and (tmp_path / ".cut.checkpoint.h5md").exists()
    killed = ke_history(tmp_path / ".cut.checkpoint.h5md", None, None)
    assert len(killed.t) >= 11                         # frames 0..10 were on disk when the checkpoint was made
    r = subprocess.run([EXE, "run", *args, "--checkpoint-every", "10", "--resume", "--out", str(tmp_path / "cut")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / ".cut.checkpoint.h5md").exists()
    with h5py.File(tmp_path / "full" / "traj.h5md") as a, h5py.File(tmp_path / "cut" / "traj.h5md") as b:
        steps = a["particles/trajectory/box/edges/step"][:]
        np.testing.assert_array_equal(steps, b["particles/trajectory/box/edges/step"][:])
        assert len(steps) == 31
        L = float(a["expansion"].attrs["L"])
        for key in ("v_xd", "v_yd", "v_vxd", "v_vyd"):
            # LAMMPS's restart: round-off, not bit for bit (neighbour lists rebuilt); positions as
            # periodic images (read_restart wraps the atoms into the box)
            d = a[f"observables/{key}/value"][:] - b[f"observables/{key}/value"][:]
            d = d - L * np.round(d / L) if key in ("v_xd", "v_yd") else d
            assert np.max(np.abs(d)) <= 1e-10 * L
