"""`expansion bench --part trajectory`: the post-processing path against the in-situ history.

For each case (SPAM at n, to t_end, a frame every 1.2 time units, the Table I cadence at n = 128):
the run without a trajectory (the in-situ K(t)), with LAMMPS's gzip text dump and with the driver's
H5MD file, each a fresh ``expansion run`` process; then, for each trajectory, ``ke_history`` (in this
process, MDAnalysis imported beforehand), MDAnalysis's bare read of the same frames (positions,
velocities and the double-precision columns, as ke_history reads them) and the bytes: on disk per
frame, and read per second (gunzip for the text dump; h5py reading every dataset for H5MD).
Pipeline: the run with its trajectory plus ``analysis/ke_history.py`` as a process, against the
in-situ run. Printed and stored, never asserted.
"""
from __future__ import annotations

import gzip
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from expansion.core.problem import Problem
from expansion.studies.bench.speed import timed, run_cmd

EVERY = 1.2
CASES = ((128, 47.5), (128, 190.0), (256, 47.5))
FILES = {"lammps": "traj.lammpsdump.gz", "h5md": "traj.h5md"}


def _bare_read(path: Path) -> tuple[int, float]:
    """(frames, seconds) of MDAnalysis reading every frame's positions, velocities and extra columns."""
    from expansion.analysis.dumps import EXTRA, open_trajectory   # deferred: MDAnalysis, a second to import
    u = open_trajectory(path)
    t0 = time.perf_counter()
    frames = 0
    for ts in u.trajectory:
        _ = ts.positions.sum() + ts.velocities.sum() + sum(ts.data[k].sum() for k in EXTRA)
        frames += 1
    return frames, time.perf_counter() - t0


def _bytes_rate(path: Path, folder: Path) -> tuple[float, float]:
    """(bytes read, seconds): gunzip of a text dump into ``folder``; h5py reading every dataset of H5MD."""
    t0 = time.perf_counter()
    if path.suffix == ".gz":
        with gzip.open(path, "rb") as f, open(folder / "plain", "wb") as g:
            shutil.copyfileobj(f, g, 1 << 22)
        size = (folder / "plain").stat().st_size
        (folder / "plain").unlink()
        return size, time.perf_counter() - t0
    import h5py   # deferred: the CLI loads this module for every command
    size = 0
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            nonlocal size
            if isinstance(obj, h5py.Dataset):
                size += obj[()].nbytes
        f.visititems(visit)
    return size, time.perf_counter() - t0


def measure(cases=CASES, every: float = EVERY, out=print) -> list[dict]:
    from expansion.analysis.dumps import ke_history   # deferred: MDAnalysis
    rows = []
    for n, t_end in cases:
        p = Problem(n)
        L, N = p.box("particles"), p.N
        with tempfile.TemporaryDirectory(prefix="expansion-trajectory-") as d:
            d = Path(d)
            insitu = timed(run_cmd("spam", n, t_end, str(d)), str(d))
            for fmt, name in FILES.items():
                folder = d / f"spam-{n}-{fmt}"     # a new folder for each run: none is replaced or deleted
                run = timed(run_cmd("spam", n, t_end, str(d), "--dump-every", repr(every), "--dump-format", fmt,
                                    name=folder.name), str(d))
                traj = folder / name
                t0 = time.perf_counter()
                res = ke_history(traj, 0.2, p.h, L=L)
                analysis = time.perf_counter() - t0
                frames = len(res.t)
                bare_frames, bare = _bare_read(traj)
                nbytes, bytes_s = _bytes_rate(traj, d)
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "expansion.cli", "ke-history", str(folder)], capture_output=True,
                               text=True, check=True)
                script_s = time.perf_counter() - t0
                row = dict(n=n, N=N, t_end=t_end, every=every, format=fmt, frames=frames, insitu_s=insitu, run_s=run,
                           dump_cost_s=run - insitu, ke_history_s=analysis, ke_history_s_per_frame=analysis / frames,
                           ke_history_frames_per_s=frames / analysis, bare_s_per_frame=bare / bare_frames,
                           bare_frames_per_s=bare_frames / bare, over_bare=(analysis / frames) / (bare / bare_frames),
                           file_bytes=traj.stat().st_size, bytes_per_frame=traj.stat().st_size / frames,
                           read_bytes_per_s=nbytes / bytes_s, script_s=script_s, pipeline_s=run + script_s,
                           pipeline_over_insitu=(run + script_s) / insitu)
                rows.append(row)
                out(f"trajectory: N = {N} to t = {t_end:g}, {fmt}: {frames} frames, run {run:.1f} s (in-situ {insitu:.1f} s), "
                    f"ke_history {row['ke_history_s_per_frame']:.3f} s/frame ({row['over_bare']:.2f} x MDAnalysis's bare "
                    f"read, {row['bare_s_per_frame']:.3f} s/frame), {row['bytes_per_frame'] / 1e3:.0f} kB/frame, "
                    f"pipeline {row['pipeline_s']:.1f} s = {row['pipeline_over_insitu']:.2f} x in-situ")
    return rows
