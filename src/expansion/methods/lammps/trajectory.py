"""The binary trajectory of a particle run: H5MD written through MDAnalysis's own H5MD writer (h5py).

Each frame holds the step, the time, the box and every atom's position and velocity by atom ID.
The writer keeps positions and velocities in single precision (its datasets are float32: K from
them is off by about 1e-5 of K_max, measured), so the frame also carries x, y, vx, vy in double
precision as H5MD observables named as the text dump's columns (``v_xd v_yd v_vxd v_vyd``), which
MDAnalysis's H5MD reader hands back in ``ts.data``: K from them is the in-situ K to round-off. The
writer's units are MDAnalysis's base units (Angstrom, ps), so that MDAnalysis reads the numbers back
unconverted; they are the run's own units. The run's dt, h and L in double precision are attributes of the file's ``expansion``
group (the text dump's ``DUMP.info``), for :func:`expansion.analysis.dumps.ke_history`.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from expansion.core import folders


class H5mdTrajectory:
    """Frames into ``path``; :meth:`write` one frame, :meth:`close` at the end (a context manager)."""

    def __init__(self, path: str | Path, N: int, L: float, dt: float, h: float, Lz: float = 1.0):
        import MDAnalysis as mda      # deferred: a second to import, and only a dumping run needs it
        from MDAnalysis.coordinates.H5MD import H5MDWriter
        self.path, self.N, self.attrs = Path(path), N, dict(dt=dt, h=h, L=L, format="expansion.h5md/1")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.u = mda.Universe.empty(N, trajectory=True, velocities=True)
        self.u.dimensions = [L, L, Lz, 90.0, 90.0, 90.0]
        self.ts = self.u.trajectory.ts
        self.pos = np.zeros((N, 3), dtype=np.float32)
        self.vel = np.zeros((N, 3), dtype=np.float32)
        self.writer = H5MDWriter(str(self.path), N, positions=True, velocities=True, forces=False,
                                 lengthunit="Angstrom", timeunit="ps", velocityunit="Angstrom/ps",
                                 author="expansion")
        self.frames = 0

    def write(self, step: int, t: float, x: np.ndarray, v: np.ndarray) -> None:
        """One frame: positions ``x`` and velocities ``v`` (N, 2) by atom ID at ``step`` (time ``t``)."""
        self.pos[:, :2] = x[:, :2]
        self.vel[:, :2] = v[:, :2]
        self.ts.positions, self.ts.velocities = self.pos, self.vel
        for i, key in enumerate(folders.DOUBLE_COLUMNS):
            self.ts.data[key] = np.ascontiguousarray((x if i < 2 else v)[:, i % 2], dtype=np.float64)
        self.ts.frame = self.frames
        self.ts.data["step"], self.ts.data["time"] = int(step), float(t)
        self.writer.write(self.u)
        self.frames += 1

    def close(self) -> None:
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None
        import h5py   # deferred with MDAnalysis: only a run writing H5MD needs it
        with h5py.File(self.path, "a") as f:
            g = f.require_group("expansion")
            for k, val in self.attrs.items():
                g.attrs[k] = val

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
