"""A compiled drop-in for pyro-hydro's characteristic tracing, ``pyro.compressible.interface.states``.

pyro's unsplit CTU scheme predicts each cell's primitive state (rho, u, v, p and any species) to its
faces with the limited slopes, keeping only the characteristic waves that reach the face within
the step (Colella 1990; the equations are in pyro's docstring of ``states``). pyro writes the
eigenvectors into small arrays from Python lists and takes the projections with ``np.dot`` in every
cell, so the call allocates a dozen arrays per cell: half of an fv step at 96^2 (2.5 s of 4.9 s,
measured with cProfile). :func:`states` below is the same arithmetic with the eigenvectors written
out as scalars; every other part of the scheme (reconstruction, limiter, flattening, transverse
corrections, Riemann solver, update) stays pyro's. Tests hold it to 1e-13 of pyro's own function in
both directions, and whole runs to 1e-12; ``--tracing pyro`` runs pyro's own.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, error_model="numpy")
def states(idir, ng, dx, dloga, dt, irho, iu, iv, ip, ix, nspec, gamma, qv, dqv):  # noqa: C901
    """``pyro.compressible.interface.states`` (same arguments, same result): the states q_l, q_r
    (nx + 2 ng, ny + 2 ng, nvar) predicted to the left and right of each face normal to ``idir``.
    As in pyro, the four fluid variables are rho, u, v, p in slots 0-3 and species follow."""
    qx, qy, nvar = qv.shape
    q_l = np.zeros_like(qv)
    q_r = np.zeros_like(qv)
    nx, ny = qx - 2 * ng, qy - 2 * ng
    ns = nvar - nspec
    bl = np.zeros(nvar)
    br = np.zeros(nvar)
    for i in range(ng - 2, ng + nx + 2):
        for j in range(ng - 2, ng + ny + 2):
            rho = qv[i, j, irho]
            cs = math.sqrt(gamma * qv[i, j, ip] / qv[i, j, irho])
            un = qv[i, j, iu] if idir == 1 else qv[i, j, iv]       # the velocity normal to the faces
            dn = dqv[i, j, 1] if idir == 1 else dqv[i, j, 2]       # and its slope
            dt_ = dqv[i, j, 2] if idir == 1 else dqv[i, j, 1]      # the transverse velocity's slope
            drho, dp = dqv[i, j, 0], dqv[i, j, 3]
            e0, e3 = un - cs, un + cs
            dtdx = dt / dx[i, j]
            dtdx4 = 0.25 * dtdx
            # projections on the left eigenvectors l_m . dq, m = 0..3, then the species' own slopes
            a0 = -0.5 * rho / cs * dn + 0.5 / (cs * cs) * dp
            a1 = drho - 1.0 / (cs * cs) * dp
            a2 = dt_
            a3 = 0.5 * rho / cs * dn + 0.5 / (cs * cs) * dp
            ev = (e0, un, un, e3)
            av = (a0, a1, a2, a3)
            for m in range(nvar):
                em = ev[m] if m < 4 else un
                am = av[m] if m < 4 else (dqv[i, j, m] if m >= ns else 0.0)
                s = math.copysign(1.0, em)
                bl[m] = dtdx4 * (e3 - em) * (s + 1.0) * am
                br[m] = dtdx4 * (e0 - em) * (1.0 - s) * am
            fl = 0.5 * (1.0 - dtdx * max(e3, 0.0))
            fr = 0.5 * (1.0 + dtdx * min(e0, 0.0))
            il, jl = (i + 1, j) if idir == 1 else (i, j + 1)
            for m in range(nvar):
                q_l[il, jl, m] = qv[i, j, m] + fl * dqv[i, j, m]
                q_r[i, j, m] = qv[i, j, m] - fr * dqv[i, j, m]
            # sum_k beta_k r_k[m] with the right eigenvectors r0 = (1, -c/rho n, c^2), r1 = (1, 0, 0),
            # r2 = the transverse velocity, r3 = (1, c/rho n, c^2) (n: the normal slot)
            cr = cs / rho
            c2 = cs * cs
            kn, kt = (1, 2) if idir == 1 else (2, 1)
            q_l[il, jl, 0] += (bl[0] + bl[1]) + bl[3]
            q_r[i, j, 0] += (br[0] + br[1]) + br[3]
            q_l[il, jl, kn] += -cr * bl[0] + cr * bl[3]
            q_r[i, j, kn] += -cr * br[0] + cr * br[3]
            q_l[il, jl, kt] += bl[2]
            q_r[i, j, kt] += br[2]
            q_l[il, jl, 3] += c2 * bl[0] + c2 * bl[3]
            q_r[i, j, 3] += c2 * br[0] + c2 * br[3]
            for m in range(ns, nvar):
                q_l[il, jl, m] += bl[m]
                q_r[i, j, m] += br[m]
            # the geometric source (zero on Cartesian grids)
            src = -0.5 * dt * dloga[i, j] * qv[i, j, irho] * un
            q_l[il, jl, irho] += src
            q_r[i, j, irho] += src
            q_l[il, jl, ip] += src * cs * cs
            q_r[i, j, ip] += src * cs * cs
    return q_l, q_r


class use:
    """Context: pyro's unsplit fluxes call :func:`states` instead of their own while inside."""

    def __enter__(self):
        import pyro.compressible.unsplit_fluxes as uf
        self._ifc = uf.ifc
        self._orig = uf.ifc.states
        uf.ifc.states = states
        return self

    def __exit__(self, *exc):
        self._ifc.states = self._orig
        return False
