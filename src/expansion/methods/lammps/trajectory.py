"""The binary trajectory of a particle run: H5MD written through MDAnalysis's own H5MD writer (h5py).

Each frame holds the step, the time, the box and every atom's position and velocity by atom ID.
The writer keeps positions and velocities in single precision (its datasets are float32: K from
them is off by about 1e-5 of K_max, measured), so the frame also carries x, y, vx, vy in double
precision as H5MD observables named as the text dump's columns (``v_xd v_yd v_vxd v_vyd``), which
MDAnalysis's H5MD reader hands back in ``ts.data``: K from them is the in-situ K to round-off. The
writer's units are MDAnalysis's base units (Angstrom, ps), so that MDAnalysis reads the numbers back
unconverted; they are the run's own units. The run's dt, h and L in double precision are attributes
of the file's ``expansion`` group (the text dump's ``DUMP.info``), for
:func:`expansion.analysis.dumps.ke_history`.

Surviving a kill: after each frame (every ``flush_every`` frames) the writer marks the frame whole
in ``expansion/complete`` (one int8 per frame, 0 until its frame is written) and flushes the file
to disk, so a writer killed at any moment (SIGKILL included) leaves a file that opens and holds
every frame up to the last flush; the reader keeps the frames marked whole
(:func:`expansion.core.h5md.complete_frames`). Measured: ``benchmarks/`` (the flush against none).

Continuing: ``keep=k`` opens an existing file and continues it after its first k frames (the
frames a checkpoint holds: those written after it are dropped), so a resumed run's file holds the
frames of an uninterrupted one.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from expansion.core import folders
from expansion.core.errors import InputError
from expansion.core.h5md import FORMAT, complete_frames

class H5mdTrajectory:
    """Frames into ``path``; :meth:`write` one frame, :meth:`close` at the end (a context manager).
    ``keep``: continue the file at ``path`` after its first ``keep`` frames (None: a new file)."""

    def __init__(self, path: str | Path, N: int, L: float, dt: float, h: float, Lz: float = 1.0,
                 keep: int | None = None, flush_every: int = 1):
        import MDAnalysis as mda      # deferred: a second to import, and only a dumping run needs it
        self.path, self.N, self.flush_every = Path(path), N, max(1, int(flush_every))
        if keep is not None:
            _can_continue(self.path, keep)
        self.attrs = dict(dt=dt, h=h, L=L, format=FORMAT)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.u = mda.Universe.empty(N, trajectory=True, velocities=True)
        self.u.dimensions = [L, L, Lz, 90.0, 90.0, 90.0]
        self.ts = self.u.trajectory.ts
        self.pos = np.zeros((N, 3), dtype=np.float32)
        self.vel = np.zeros((N, 3), dtype=np.float32)
        self.writer = _writer_class()(str(self.path), N, keep=keep, attrs=self.attrs, positions=True,
                                      velocities=True, forces=False, lengthunit="Angstrom", timeunit="ps",
                                      velocityunit="Angstrom/ps", author="expansion")
        self.frames = keep or 0

    def write(self, step: int, t: float, x: np.ndarray, v: np.ndarray) -> None:
        """One frame: positions ``x`` and velocities ``v`` (N, 2) by atom ID at ``step`` (time ``t``),
        marked whole and flushed to disk (every ``flush_every`` frames)."""
        self.pos[:, :2] = x[:, :2]
        self.vel[:, :2] = v[:, :2]
        self.ts.positions, self.ts.velocities = self.pos, self.vel
        for i, key in enumerate(folders.DOUBLE_COLUMNS):
            self.ts.data[key] = np.ascontiguousarray((x if i < 2 else v)[:, i % 2], dtype=np.float64)
        self.ts.frame = self.frames
        self.ts.data["step"], self.ts.data["time"] = int(step), float(t)
        self.writer.write(self.u)
        self.frames += 1
        self.writer.mark_complete(self.frames)
        if self.frames % self.flush_every == 0:
            self.writer.h5md_file.flush()

    def flush(self) -> None:
        """Everything written so far onto the disk (a checkpoint calls it before it records the count)."""
        if self.writer is not None and self.writer.h5md_file is not None:
            self.writer.h5md_file.flush()

    def close(self) -> None:
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _can_continue(path: Path, keep: int) -> None:
    """InputError, before the run, if the trajectory to continue is missing, cannot be opened for
    writing (another program holds it) or holds fewer whole frames than its checkpoint counts."""
    import h5py   # deferred with MDAnalysis
    try:
        with h5py.File(path, "r+") as f:
            have = complete_frames(f)
    except (OSError, KeyError) as exc:
        raise InputError(f"cannot continue the trajectory {path}: {str(exc).splitlines()[0]} (is another program "
                         "reading it?)") from None
    if have < keep:
        raise InputError(f"cannot continue the trajectory {path}: it holds {have} whole frames, its checkpoint "
                         f"counts {keep}")


_WRITER = None


def _writer_class():
    """MDAnalysis's H5MDWriter, taught to mark whole frames and to continue an existing file
    (defined on first use: MDAnalysis is imported only by a run that writes a trajectory)."""
    global _WRITER
    if _WRITER is not None:
        return _WRITER
    import h5py   # deferred with MDAnalysis: only a run writing H5MD needs it
    from MDAnalysis.coordinates.H5MD import H5MDWriter

    class Writer(H5MDWriter):
        def __init__(self, filename, n_atoms, keep=None, attrs=None, **kwargs):
            super().__init__(filename, n_atoms, **kwargs)
            self._keep, self._attrs = keep, dict(attrs or {})

        def _open_file(self):
            if self._keep is None:
                super()._open_file()
            else:   # continue the file: its metadata is there; the datasets are cut back below
                self.h5md_file = h5py.File(name=self.filename, mode="r+", driver=self._driver)
            g = self.h5md_file.require_group("expansion")
            for k, val in self._attrs.items():
                g.attrs[k] = val
            self._complete = g.require_dataset("complete", shape=(0,), maxshape=(None,), dtype=np.int8,
                                               fillvalue=0)

        def _initialize_hdf5_datasets(self, ts):
            super()._initialize_hdf5_datasets(ts)   # require_dataset: the existing ones, when continuing
            if self._keep is None:
                return
            have = complete_frames(self.h5md_file)
            if have < self._keep:
                raise ValueError(f"{self.filename} holds {have} whole frames; its checkpoint counts {self._keep}")
            for d in self._frame_datasets():
                d.resize(self._keep, axis=0)
            self._counter = self._keep

        def _frame_datasets(self):
            out = [self._step, self._time, self._complete]
            out += [getattr(self, a) for a in ("_edges", "_pos", "_vel") if hasattr(self, a)]
            out += [self._obsv[f"{k}/value"] for k in self.data_keys] if self.data_keys else []
            return out

        def mark_complete(self, frames: int) -> None:
            self._complete.resize(frames, axis=0)
            self._complete[frames - 1] = 1

    _WRITER = Writer
    return Writer
