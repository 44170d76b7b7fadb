"""Trajectories (LAMMPS dumps, the driver's H5MD files) -> K(t) through MDAnalysis (docs/design.md).

:class:`KineticEnergyHistory` is an ``AnalysisBase`` whose ``_single_frame`` calls the package's one
hydrodynamic-KE function, :func:`expansion.core.diagnostics.hydrodynamic_ke_particles`, on each frame.

The project's dumps (``lammps_inputs/output.lmp``, gzip-compressed, named ``*.lammpsdump.gz`` so that
``MDAnalysis.Universe(path)`` recognises them without ``format=``) hold ``id type x y z vx vy vz``
and the same x, y, vx, vy again as atom variables ``v_xd v_yd v_vxd v_vyd``. MDAnalysis keeps its
coordinates and box in single precision, which limits K to about 1e-6 relative; the extra columns,
read as ``additional_columns`` into ``ts.data``, are double precision, and the box side is read from
the dump's own header in double precision, so the in-situ K(t) is reproduced to round-off. A dump
without the extra columns falls back to the single-precision ones (``results.precision`` says which).

Damage: the dump is scanned first (:func:`scan`). A truncated or corrupt gzip stream (the writer was
killed), a cut-short last frame or a bad line is reported as one :class:`DumpError` naming the first
bad frame, with ``results`` holding the frames before it. MDAnalysis reads a temporary plain copy
of a gzip dump (its whole frames, if the stream is damaged): it reaches frames by seeking, which in
a gzip stream restarts the decompression, so the cost of a frame grew with the length of the dump.
"""
from __future__ import annotations

import gzip
import multiprocessing
import os
import shutil
import tempfile
import warnings
import zlib
from dataclasses import dataclass
from pathlib import Path

import h5py
import MDAnalysis as mda
import numpy as np
from MDAnalysis.analysis.backends import BackendMultiprocessing
from MDAnalysis.analysis.base import AnalysisBase
from MDAnalysis.analysis.results import Results, ResultsGroup

from expansion.core import diagnostics as dg
from expansion.core import folders, runtime
from expansion.core.errors import InputError
from expansion.core.h5md import complete_frames

EXTRA = list(folders.DOUBLE_COLUMNS)   # the deck's dump columns and the H5MD observables


class DumpError(InputError):
    """A dump that cannot be read (missing, truncated, corrupt); ``results`` holds what was read."""

    def __init__(self, message, results=None):
        super().__init__(message)
        self.results = results


@dataclass
class Scan:
    """What a pass over the dump's text found."""

    frames: int                  # frames begun
    complete: int                # whole frames before any damage
    damage: str | None           # None, or what is wrong after ``complete`` frames
    stream_broken: bool          # the gzip stream itself is damaged: MDAnalysis cannot read it
    natoms: int | None
    L: float | None              # box side of the first frame, in double precision


def _opener(path):
    return gzip.open if str(path).endswith(".gz") else open


def scan(path) -> Scan:
    """One pass over the dump's text: frames begun, whole frames, the first damage, the box side."""
    frames = complete = 0
    natoms = L = None
    state, after, expect = None, 0, None
    damage, broken = None, False
    try:
        with _opener(path)(path, "rt") as f:
            for line in f:
                if line.startswith("ITEM: TIMESTEP"):
                    if state == "atoms" and after < expect:
                        damage = f"frame {frames - 1} ends after {after} of {expect} atoms"
                        break
                    frames += 1
                    state, after = "head", 0
                elif line.startswith("ITEM: NUMBER OF ATOMS"):
                    state = "natoms"
                elif state == "natoms":
                    expect = int(line)
                    natoms = natoms if natoms is not None else expect
                    state = "head"
                elif line.startswith("ITEM: BOX BOUNDS"):
                    state = "box"
                elif state == "box":
                    lo, hi = (float(v) for v in line.split()[:2])
                    L = hi - lo if L is None else L
                    state = "box-y"
                elif line.startswith("ITEM: ATOMS"):
                    state, after = "atoms", 0
                elif state == "atoms":
                    after += 1
                    if after == expect:
                        complete = frames
    except (EOFError, OSError, zlib.error) as exc:   # gzip.BadGzipFile is an OSError
        broken = str(path).endswith(".gz")
        damage = f"the file is damaged after {complete} whole frames ({str(exc).strip() or type(exc).__name__})"
    except ValueError as exc:
        damage = f"frame {frames - 1} has a bad header line ({exc})"
    if damage is None and state == "atoms" and expect is not None and after < expect:
        damage = f"frame {frames - 1} ends after {after} of {expect} atoms"
    return Scan(frames, complete, damage, broken, natoms, L)


def open_dump(path, dt: float):
    """An MDAnalysis Universe of a LAMMPS dump (plain or .gz); frame times are step * dt."""
    if not os.path.exists(path):
        raise DumpError(f"no dump file {path}")
    return _universe(path, format="LAMMPSDUMP", topology_format="LAMMPSDUMP", dt=dt, additional_columns=EXTRA)


def open_trajectory(path, dt: float = 1.0):
    """An MDAnalysis Universe of either trajectory: the driver's H5MD file (``*.h5md``) or a LAMMPS
    dump (:func:`open_dump`, frame times step * dt)."""
    return _universe(path, format="H5MD") if str(path).endswith(".h5md") else open_dump(path, dt)


def _universe(path, **kw):
    """MDAnalysis's Universe of ``path``; DumpError (one line) if MDAnalysis cannot read it."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # masses guessed, no topology: nothing K uses
            return mda.Universe(str(path), **kw)
    except Exception as exc:
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DumpError(f"cannot read dump {path}: {text}") from None


class KineticEnergyHistory(AnalysisBase):
    """K(t) (hydrodynamic) and the particle kinetic energy of every dump frame.

    Parameters
    ----------
    universe : from :func:`open_dump`.
    h : Lucy range; m : particle mass.
    L : box side (double precision; :func:`scan` reads it from the dump's header). Default: the
        Universe's box, which MDAnalysis keeps in single precision.
    dt : the run's time step (a frame's time is its step times dt); default: the trajectory's.

    Results
    -------
    results.t, results.K, results.K_particles : (n_frames,) arrays.
    results.precision : "double" (the extra columns) or "single".
    """

    _analysis_algorithm_is_parallelizable = True

    @classmethod
    def get_supported_backends(cls):
        return ("serial", "multiprocessing", "dask")

    def __init__(self, universe, h: float, m: float = 1.0, L: float | None = None, dt: float | None = None,
                 **kwargs):
        super().__init__(universe.trajectory, **kwargs)
        self.u, self.h, self.m, self.L, self.dt = universe, h, m, L, dt

    def _prepare(self):
        self.results.t = np.zeros(self.n_frames)
        self.results.K = np.zeros(self.n_frames)
        self.results.K_particles = np.zeros(self.n_frames)
        self.results.precision = np.empty(self.n_frames, dtype=object)
        self.frames_done = 0

    def _single_frame(self):
        ts = self._ts
        if not ts.has_velocities:
            raise ValueError("no velocities (need vx vy vz)")
        L = self.L if self.L is not None else float(ts.dimensions[0])
        if all(k in ts.data for k in EXTRA):
            x = np.column_stack([ts.data["v_xd"], ts.data["v_yd"]])
            v = np.column_stack([ts.data["v_vxd"], ts.data["v_vyd"]])
            precision = "double"
        else:  # MDAnalysis shifts its coordinates into [0, L); K does not care
            x = ts.positions[:, :2].astype(float) - L / 2
            v = ts.velocities[:, :2].astype(float)
            precision = "single"
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
            raise ValueError("non-finite positions or velocities")
        i = self._frame_index
        self.results.t[i] = ts.data["step"] * (self.dt if self.dt is not None else self._trajectory.dt)
        self.results.K[i] = dg.hydrodynamic_ke_particles(x, v, L, self.h, self.m)
        self.results.K_particles[i] = dg.particle_ke(v, self.m)
        self.results.precision[i] = precision
        self.frames_done = i + 1

    def _conclude(self):
        # every frame is done here; with parallel workers the frames were counted in their copies
        self.frames_done = len(self.results.t)
        kinds = {p for p in self.results.precision if p is not None}
        self.results.precision = kinds.pop() if len(kinds) == 1 else ("mixed" if kinds else None)

    def _get_aggregator(self):
        return ResultsGroup(lookup={"t": ResultsGroup.ndarray_hstack, "K": ResultsGroup.ndarray_hstack,
                                    "K_particles": ResultsGroup.ndarray_hstack,
                                    "precision": ResultsGroup.ndarray_hstack})


def _plain_copy(path, folder: str) -> str:
    """A decompressed copy of a (whole) gzip dump in ``folder``."""
    out = os.path.join(folder, "plain.lammpsdump")
    with gzip.open(path, "rb") as f, open(out, "wb") as g:
        shutil.copyfileobj(f, g, 1 << 22)
    return out


def _whole_frames_copy(path, frames: int, folder: str) -> str:
    """A plain-text copy of the first ``frames`` whole frames of a damaged (gzip) dump."""
    out = os.path.join(folder, "whole.lammpsdump")
    seen = 0
    with _opener(path)(path, "rt") as f, open(out, "w") as g:
        try:
            for line in f:
                if line.startswith("ITEM: TIMESTEP"):
                    seen += 1
                    if seen > frames:
                        break
                g.write(line)
        except (EOFError, OSError, zlib.error):
            pass
    return out


class SpawnedWorkers(BackendMultiprocessing):
    """MDAnalysis's multiprocessing backend on freshly spawned worker processes.

    MDAnalysis's own forks its workers; a fork of a process that has already run OpenMP threads
    (LAMMPS's OpenMP styles, numba's parallel loops, the K deposit among them) is killed by libgomp
    ("fork() called from a process already using GNU OpenMP, this is unsafe") and the pool hangs.
    Spawned workers start clean (each imports the package once; the kernels load from the cache)."""

    def apply(self, func, computations: list) -> list:
        with multiprocessing.get_context("spawn").Pool(processes=self.n_workers, initializer=runtime.configure) as pool:
            return pool.map(func, computations)


def _run_kwargs(backend: str, n_workers) -> dict:
    if backend == "serial":
        return {}
    if backend == "multiprocessing":
        return dict(backend=SpawnedWorkers(n_workers=n_workers or os.cpu_count() or 1), unsupported_backend=True)
    return dict(backend=backend, n_workers=n_workers)


def ke_history(path, dt: float | None, h: float | None, L: float | None = None, backend: str = "serial",
               n_workers=None):
    """K(t) of every frame of a trajectory (``results.t, .K, .K_particles, .precision``): a LAMMPS
    dump (``*.lammpsdump[.gz]``; L from its header if not given) or the driver's H5MD file
    (``*.h5md``; dt, h and L from the file where not given). ``backend``/``n_workers``: MDAnalysis's
    parallel analysis (``multiprocessing`` on spawned workers, :class:`SpawnedWorkers`; ``dask``).

    Raises DumpError, with ``results`` holding the frames before the first bad one, when the dump is
    truncated, its gzip stream damaged or a frame corrupt.
    """
    if not os.path.exists(path):
        raise DumpError(f"no dump file {path}")
    runtime.configure()   # before the K deposit's compiled kernel
    if str(path).endswith(".h5md"):
        return _h5md_history(path, dt, h, L, backend, n_workers)
    if dt is None or h is None:
        raise DumpError(f"{path}: a LAMMPS dump's frames hold steps, not times: give dt and h")
    with tempfile.TemporaryDirectory(prefix="expansion-dump-") as tmp:
        # MDAnalysis reaches each frame by seeking to its offset; in a gzip text stream a seek behind the
        # read-ahead decompresses from the start again, so each frame cost more than the one before
        # (0.19 s a frame of seeking alone at 64^2, 101 frames). A plain copy, decompressed once, seeks
        # in constant time, and parallel workers read their frames from it directly; the scan for
        # damage reads the copy too. A damaged gzip stream is scanned as it is, and its whole frames
        # copied.
        source = path
        if str(path).endswith(".gz"):
            try:
                source = _plain_copy(path, tmp)
            except (EOFError, OSError, zlib.error):
                source = None
        sc = scan(path if source is None else source)
        if sc.frames == 0:
            raise DumpError(f"{path}: no frame found (not a LAMMPS dump?)")
        L = sc.L if L is None else L
        if source is None:
            source = _whole_frames_copy(path, sc.complete, tmp)
        if sc.stream_broken and sc.complete == 0:
            raise DumpError(f"{path}: frame 0 is damaged ({sc.damage}); no whole frame to keep",
                            _empty_results())
        a = _analysed(KineticEnergyHistory(open_dump(source, dt), h=h, L=L), path, backend, n_workers)
    kept = len(a.results.t)
    if sc.damage is not None or kept < sc.frames:
        keep = min(kept, sc.complete)
        for key in ("t", "K", "K_particles"):
            a.results[key] = a.results[key][:keep]
        raise DumpError(f"{path}: frame {keep} is damaged ({sc.damage or 'incomplete'}); kept the {keep} "
                        "frames before it", a.results)
    return a.results


def h5md_settings(path) -> dict:
    """dt, h and L (double precision) of the driver's H5MD file, {} for one without them, and
    ``complete``: its frames written whole (a file whose writer was killed holds every frame up to
    its last flush: :func:`expansion.core.h5md.complete_frames`)."""
    try:
        with h5py.File(path, "r") as f:
            g = f.get("expansion")
            out = {k: float(g.attrs[k]) for k in ("dt", "h", "L") if g is not None and k in g.attrs}
            out["complete"] = complete_frames(f)
            return out
    except (OSError, KeyError) as exc:
        raise DumpError(f"cannot read {path}: {str(exc).splitlines()[0]}") from None


def _h5md_history(path, dt, h, L, backend, n_workers):
    got = h5md_settings(path)
    dt, h, L = (dt if dt is not None else got.get("dt")), (h if h is not None else got.get("h")), \
        (L if L is not None else got.get("L"))
    if dt is None or h is None:
        raise DumpError(f"{path}: no dt or h in the file (not written by expansion?); give them")
    u = open_trajectory(path)
    try:
        frames, whole = u.trajectory.n_frames, got["complete"]
        if frames == 0 or whole == 0:
            raise DumpError(f"{path}: no {'whole ' if frames else ''}frame found", _empty_results())
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Reader has no dt")   # the times are step * dt
            results = _analysed(KineticEnergyHistory(u, h=h, L=L, dt=dt), path, backend, n_workers,
                                stop=whole).results
    finally:
        u.trajectory.close()   # the file is free again (a resumed run continues it)
    if whole < frames:
        raise DumpError(f"{path}: frame {whole} is incomplete (its writer stopped mid-frame); kept the {whole} "
                        "frames before it", results)
    return results


def _analysed(a, path, backend, n_workers, stop=None):
    """``a`` run (MDAnalysis's backend ``backend``) on the frames before ``stop`` (all: None); DumpError
    with the frames before the first one that could not be read."""
    try:
        a.run(stop=stop, **_run_kwargs(backend, n_workers))
    except Exception as exc:
        k = getattr(a, "frames_done", 0)  # frames before the one MDAnalysis could not read
        for key in ("t", "K", "K_particles"):
            a.results[key] = a.results[key][:k]
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        a.results.precision = None
        raise DumpError(f"{path}: frame {k} cannot be read ({text}); kept the {k} frames before it",
                        a.results) from None
    return a


def _empty_results():
    return Results(t=np.zeros(0), K=np.zeros(0), K_particles=np.zeros(0), precision=None)


def dump_of(run_dir) -> Path:
    """The trajectory of a results folder: its H5MD file if it has one, else its LAMMPS dump."""
    h5 = Path(run_dir) / folders.H5MD
    return h5 if h5.exists() else Path(run_dir) / folders.DUMP
