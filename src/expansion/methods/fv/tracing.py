"""Compiled drop-ins for three kernels of pyro-hydro's unsplit CTU solver: its characteristic tracing
(``pyro.compressible.interface.states``), its monotonised-central slope limiters
(``pyro.mesh.reconstruction.limit``) and its HLLC Riemann solver
(``pyro.compressible.riemann.riemann_hllc``). Everything else (reconstruction driver, flattening,
transverse corrections, update) stays pyro's; ``--tracing pyro`` runs pyro's own for all three.

pyro's unsplit CTU scheme predicts each cell's primitive state (rho, u, v, p and any species) to its
faces with the limited slopes, keeping only the characteristic waves that reach the face within
the step (Colella 1990; the equations are in pyro's docstring of ``states``). pyro writes the
eigenvectors into small arrays from Python lists and takes the projections with ``np.dot`` in every
cell, so the call allocates a dozen arrays per cell: half of an fv step at 96^2 (2.5 s of 4.9 s,
measured with cProfile). :func:`states` below is the same arithmetic with the eigenvectors written
out as scalars. Tests hold it to 1e-13 of pyro's own function in both directions, and whole runs
to 1e-12.

pyro's limiters build each of the 4 variables' slopes in both directions from a dozen whole-array
NumPy temporaries (``np.where`` over the grid, twice for the 4th-order limiter, which calls the
2nd-order one first): a quarter of an fv step at 96^2 (limit4 4.0 of 15.4 s under cProfile).
:func:`mc_slopes` is the same selection cell by cell, in the same order of operations, so its
slopes are pyro's bit for bit (a test compares them with ``==``); the limiter 0 (unlimited) stays
pyro's.

pyro's HLLC allocates three small arrays at every face (its flux function's result and the
temporaries of the star-state correction): a third of a step at 96^2. :func:`hllc` writes each
face's flux in place, in pyro's order of operations, calling pyro's own wave-speed estimate; its
fluxes are pyro's bit for bit (tested on states that reach all four of its regions).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
import pyro.compressible.unsplit_fluxes as uf
from pyro.compressible.riemann import estimate_wave_speed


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


@nb.njit(cache=True, inline="always")
def _mc(dc, dl, dr):
    """pyro's selection: 2 min(|dl|, |dr|) with their sign against dc, zero at an extremum (dl dr <= 0)."""
    d1 = 2.0 * (dl if abs(dl) < abs(dr) else dr)
    d = dc if abs(dc) < abs(d1) else d1
    return d if dl * dr > 0.0 else 0.0


@nb.njit(cache=True)
def mc_slopes(a, ng, idir, fourth):
    """``pyro.mesh.reconstruction.limit2`` (``fourth`` False) or ``limit4`` (True) of the 2-d array
    ``a`` (ng ghost cells per side) in direction ``idir``: limited slopes on the valid region with two
    ghost cells around it, zero elsewhere, as pyro's."""
    qx, qy = a.shape
    two = np.zeros((qx, qy))
    for i in range(ng - 2, qx - ng + 2):
        for j in range(ng - 2, qy - ng + 2):
            ap, am = (a[i + 1, j], a[i - 1, j]) if idir == 1 else (a[i, j + 1], a[i, j - 1])
            two[i, j] = _mc(0.5 * (ap - am), ap - a[i, j], a[i, j] - am)
    if not fourth:
        return two
    out = np.zeros((qx, qy))
    for i in range(ng - 2, qx - ng + 2):
        for j in range(ng - 2, qy - ng + 2):
            if idir == 1:
                ap, am, lp, lm = a[i + 1, j], a[i - 1, j], two[i + 1, j], two[i - 1, j]
            else:
                ap, am, lp, lm = a[i, j + 1], a[i, j - 1], two[i, j + 1], two[i, j - 1]
            dc = (2.0 / 3.0) * (ap - am - 0.25 * (lp + lm))
            out[i, j] = _mc(dc, ap - a[i, j], a[i, j] - am)
    return out


@nb.njit(cache=True, inline="always")
def _flux(idir, gamma, idens, ixmom, iymom, iener, U, F, i, j, S, W):
    """F[i, j] = pyro's ``consFlux`` of the state U (Cartesian), plus S (W - U) where W is given (a
    star state, the HLLC correction); written in place, the operations in pyro's order."""
    u = v = 0.0
    if U[idens] != 0.0:
        u = U[ixmom] / U[idens]
        v = U[iymom] / U[idens]
    p = (U[iener] - 0.5 * U[idens] * (u * u + v * v)) * (gamma - 1.0)
    un = u if idir == 1 else v
    for m in range(U.shape[0]):
        F[i, j, m] = U[m] * un
    if idir == 1:
        F[i, j, ixmom] += p
    else:
        F[i, j, iymom] += p
    F[i, j, iener] = (U[iener] + p) * un
    if W.shape[0] > 0:
        for m in range(U.shape[0]):
            F[i, j, m] = F[i, j, m] + S * (W[m] - U[m])


@nb.njit(cache=True)
def hllc(idir, ng, idens, ixmom, iymom, iener, irhoX, nspec, lower_solid, upper_solid, gamma, U_l, U_r):
    """``pyro.compressible.riemann.riemann_hllc`` (same arguments, same fluxes bit for bit): Toro's
    HLLC with pyro's wave-speed estimate (``estimate_wave_speed``, called as it is), without the
    three small arrays pyro's flux function allocates at every face."""
    qx, qy, nvar = U_l.shape
    F = np.zeros((qx, qy, nvar))
    smallc = smallp = 1.e-10
    star = np.zeros(nvar)
    none = np.zeros(0)
    for i in range(ng - 1, qx - ng + 1):
        for j in range(ng - 1, qy - ng + 1):
            rho_l = U_l[i, j, idens]
            un_l = U_l[i, j, ixmom] / rho_l if idir == 1 else U_l[i, j, iymom] / rho_l
            ut_l = U_l[i, j, iymom] / rho_l if idir == 1 else U_l[i, j, ixmom] / rho_l
            rhoe_l = U_l[i, j, iener] - 0.5 * rho_l * (un_l**2 + ut_l**2)
            p_l = max(rhoe_l * (gamma - 1.0), smallp)
            rho_r = U_r[i, j, idens]
            un_r = U_r[i, j, ixmom] / rho_r if idir == 1 else U_r[i, j, iymom] / rho_r
            ut_r = U_r[i, j, iymom] / rho_r if idir == 1 else U_r[i, j, ixmom] / rho_r
            rhoe_r = U_r[i, j, iener] - 0.5 * rho_r * (un_r**2 + ut_r**2)
            p_r = max(rhoe_r * (gamma - 1.0), smallp)
            c_l = max(smallc, np.sqrt(gamma * p_l / rho_l))
            c_r = max(smallc, np.sqrt(gamma * p_r / rho_r))
            S_l, S_r = estimate_wave_speed(rho_l, un_l, p_l, c_l, rho_r, un_r, p_r, c_r, gamma)
            S_c = (p_r - p_l + rho_l * un_l * (S_l - un_l) - rho_r * un_r * (S_r - un_r)) / \
                (rho_l * (S_l - un_l) - rho_r * (S_r - un_r))
            if S_r <= 0.0:
                _flux(idir, gamma, idens, ixmom, iymom, iener, U_r[i, j], F, i, j, 0.0, none)
            elif S_c <= 0.0 < S_r or S_l < 0.0 < S_c:
                # the star state on the face's side of the contact: R* (pyro's test first), else L*
                right = S_c <= 0.0 < S_r
                U, rho, un, ut, p, S = (U_r[i, j], rho_r, un_r, ut_r, p_r, S_r) if right else \
                    (U_l[i, j], rho_l, un_l, ut_l, p_l, S_l)
                f = rho * (S - un) / (S - S_c)
                star[idens] = f
                star[ixmom] = f * S_c if idir == 1 else f * ut
                star[iymom] = f * ut if idir == 1 else f * S_c
                star[iener] = f * (U[iener] / rho + (S_c - un) * (S_c + p / (rho * (S - un))))
                for m in range(irhoX, irhoX + nspec):
                    star[m] = f * U[m] / rho
                _flux(idir, gamma, idens, ixmom, iymom, iener, U, F, i, j, S, star)
            else:
                _flux(idir, gamma, idens, ixmom, iymom, iener, U_l[i, j], F, i, j, 0.0, none)
    return F


class use:
    """Context: pyro's unsplit fluxes call :func:`states`, :func:`mc_slopes` and :func:`hllc`
    instead of their own while inside."""

    def __enter__(self):
        self._orig = uf.ifc.states, uf.reconstruction.limit, uf.riemann.riemann_hllc
        pyro_limit = self._orig[1]

        def limit(data, myg, idir, limiter):
            if limiter not in (1, 2):
                return pyro_limit(data, myg, idir, limiter)
            return mc_slopes(np.asarray(data), myg.ng, idir, limiter == 2)

        uf.ifc.states, uf.reconstruction.limit, uf.riemann.riemann_hllc = states, limit, hllc
        return self

    def __exit__(self, *exc):
        uf.ifc.states, uf.reconstruction.limit, uf.riemann.riemann_hllc = self._orig
        return False
