"""LAMMPS dumps -> K(t) through MDAnalysis (DESIGN.md, "The MDAnalysis path").

:class:`KineticEnergyHistory` is an ``AnalysisBase`` whose ``_single_frame``
calls the package's one hydrodynamic-KE function,
:func:`expansion.diagnostics.hydrodynamic_ke_particles`, on each frame.

The dump must hold ``id type x y z vx vy vz`` (``lammps_inputs/output.lmp``
writes that). MDAnalysis stores coordinates in single precision and shifts
them into [0, L); K does not depend on the shift, and single precision limits
the agreement with the in-situ K(t) to about 1e-6 relative.
"""
from __future__ import annotations

import warnings

import numpy as np

from . import diagnostics as dg


def open_dump(path: str, dt: float):
    """An MDAnalysis Universe of a LAMMPS dump; frame times are step * dt."""
    import MDAnalysis as mda
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # masses guessed, dt unknown: both set here
        u = mda.Universe(str(path), format="LAMMPSDUMP", topology_format="LAMMPSDUMP", dt=dt)
    return u


def _analysis_base():
    from MDAnalysis.analysis.base import AnalysisBase
    return AnalysisBase


class KineticEnergyHistory(_analysis_base()):
    """K(t) (hydrodynamic) and the particle kinetic energy of every dump frame.

    Parameters
    ----------
    universe : from :func:`open_dump`.
    h : Lucy range; m : particle mass.

    Results
    -------
    results.t, results.K, results.K_particles : arrays, one entry per frame.
    """

    def __init__(self, universe, h: float = 6.0, m: float = 1.0, **kwargs):
        super().__init__(universe.trajectory, **kwargs)
        self.u, self.h, self.m = universe, h, m

    def _prepare(self):
        self.results.t = np.zeros(self.n_frames)
        self.results.K = np.zeros(self.n_frames)
        self.results.K_particles = np.zeros(self.n_frames)

    def _single_frame(self):
        ts = self._ts
        if not ts.has_velocities:
            raise ValueError(f"dump frame {ts.frame} has no velocities (need vx vy vz)")
        L = float(ts.dimensions[0])
        x = ts.positions[:, :2].astype(float)
        v = ts.velocities[:, :2].astype(float)
        self.results.t[self._frame_index] = ts.data["step"] * self.u.trajectory.dt
        self.results.K[self._frame_index] = dg.hydrodynamic_ke_particles(x - L / 2, v, L, self.h, self.m)
        self.results.K_particles[self._frame_index] = dg.particle_ke(v, self.m)
