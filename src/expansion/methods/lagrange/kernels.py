"""Compiled (numba) kernels of the Lagrange solver: the same arithmetic as its NumPy forms.

One step: :func:`pad_nodes` copies the nodes into a padded array whose last row and column are the
periodic images of the first (so a zone's corners are (i, j), (i+1, j), (i+1, j+1), (i, j+1) with
no wrap-around test); the limiter's psi (:func:`_edge_psi`, :func:`_zone_psi`); the zone loop
:func:`_zone_forces` (pressure, edge or zone viscosity, Flanagan-Belytschko hourglass control, and
the per-zone quantities the time step and the diagnostics need), compiled once per viscosity and
mode by :func:`forces_kernel`; :func:`predictor` and :func:`corrector`, which sum the corner forces
on the nodes and update the zones' energies compatibly, and :func:`stable_dt`. Tests hold them to
1e-12 of the NumPy values, and whole runs to 1e-11 of K.

Speed (192^2, edge viscosity with its limiter): every loop is written to run in SIMD lanes, which
LLVM does only for a loop with no branch it cannot turn into a select, no wrap-around index, and
arrays it can prove apart with few enough run-time checks (``expansion/__init__.py`` raises that
limit). Hence: the padded nodes; corner forces stored as (4, 2, n, n) (corner, component, zone:
unit stride along a row; the (4, n, n, 2) that ``forces_numpy`` returns is a view of it); branch-free
viscosity and limiter (selects: both sides computed); each viscosity and mode its own compiled loop;
and in the predictor and corrector, each row's first column, whose neighbour wraps round, done apart.
Measured, one zone loop: 5.3 ms scalar, 1.9 ms in SIMD lanes; a whole Table I run at 192^2 to the
first minimum: 40.9-42.7 s -> 22.6-24.2 s, alternating with the scalar code on one core. The
dissipation accounts are a zone loop of their own that stores nothing: storing the viscous and
hourglass shares of every corner force (16 more output rows) cost more than recomputing them (the
run at 192^2: 26-27 s with the stored shares, 23-24 s with the recomputed ones). The outputs live
in a :class:`Workspace` (fresh arrays cost a page fault per 4 kB: 1100 a call). The zone loops use
the fast-math flags that reorder and contract arithmetic but keep NaN and inf semantics (``FAST``).
Two threads (a parallel zone loop) gave 1.1-1.3 times with both cores free (scalar code), so the
kernels stay serial and Table I runs two grid rows side by side instead.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from expansion.core.problem import GAMMA

VISC_NONE, VISC_EDGE, VISC_ZONE = 0, 1, 2   # the order of solver.VISCOSITIES
STATE, HALF, WORK = 0, 1, 2                 # what a zone loop stores or sums (_zone_forces)
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}   # fast-math that keeps NaN and inf (module docstring)


@nb.njit(cache=True, inline="always")
def _mc(rl, rr):
    """Christensen's monotonic limiter: max(0, min((r_l + r_r)/2, 2 r_l, 2 r_r, 1))."""
    return max(0.0, min(0.5 * (rl + rr), 2.0 * rl, 2.0 * rr, 1.0))


@nb.njit(cache=True, error_model="numpy")
def pad_nodes(X, u, L, P):
    """The nodes' x, y, u, v into P (4, n+1, n+1), with row and column n the periodic images of row and
    column 0 (x + L, y + L): every zone's corners are then (i, j), (i+1, j), (i+1, j+1), (i, j+1)."""
    n = X.shape[0]
    for i in range(n):
        for j in range(n):
            P[0, i, j], P[1, i, j], P[2, i, j], P[3, i, j] = X[i, j, 0], X[i, j, 1], u[i, j, 0], u[i, j, 1]
    _wrap(P, L)


@nb.njit(cache=True, error_model="numpy")
def _wrap(P, L):
    """Row and column n of the padded nodes P from row and column 0 (positions shifted by L)."""
    n = P.shape[1] - 1
    for j in range(n + 1):
        jj = j if j < n else 0
        sy = L if j == n else 0.0
        P[0, n, j], P[1, n, j] = P[0, 0, jj] + L, P[1, 0, jj] + sy
        P[2, n, j], P[3, n, j] = P[2, 0, jj], P[3, 0, jj]
    for i in range(n):
        P[0, i, n], P[1, i, n], P[2, i, n], P[3, i, n] = P[0, i, 0], P[1, i, 0] + L, P[2, i, 0], P[3, i, 0]


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def _edge_psi(P, G, S):
    """psi on every mesh edge (``solver.edge_limiter``) from the padded nodes P: S[0] (n+1, n+1) on edge
    (i, j)-(i+1, j), S[1] on edge (i, j)-(i, j+1), each with row and column n the images of 0. G
    (4, n+2, n+2) is scratch: the velocity gradients along the mesh lines, g_i at [i+1, j] and g_j at
    [i, j+1], with one periodic ghost on each side of their line."""
    n = P.shape[1] - 1
    for i in range(n):
        for j in range(n):
            dxi = math.sqrt((P[0, i + 1, j] - P[0, i, j]) ** 2 + (P[1, i + 1, j] - P[1, i, j]) ** 2)
            dxj = math.sqrt((P[0, i, j + 1] - P[0, i, j]) ** 2 + (P[1, i, j + 1] - P[1, i, j]) ** 2)
            G[0, i + 1, j] = (P[2, i + 1, j] - P[2, i, j]) / dxi
            G[1, i + 1, j] = (P[3, i + 1, j] - P[3, i, j]) / dxi
            G[2, i, j + 1] = (P[2, i, j + 1] - P[2, i, j]) / dxj
            G[3, i, j + 1] = (P[3, i, j + 1] - P[3, i, j]) / dxj
    for j in range(n):
        for d in range(2):
            G[d, 0, j], G[d, n + 1, j] = G[d, n, j], G[d, 1, j]
    for i in range(n):
        for d in range(2, 4):
            G[d, i, 0], G[d, i, n + 1] = G[d, i, n], G[d, i, 1]
    for i in range(n):
        for j in range(n):      # branch-free (selects), so the loop runs in SIMD lanes
            ax, ay = G[0, i + 1, j], G[1, i + 1, j]
            g2 = ax * ax + ay * ay
            inv = 1.0 / (g2 if g2 > 0 else 1.0)
            rl = (G[0, i, j] * ax + G[1, i, j] * ay) * inv if g2 > 0 else 1.0
            rr = (G[0, i + 2, j] * ax + G[1, i + 2, j] * ay) * inv if g2 > 0 else 1.0
            S[0, i, j] = _mc(rl, rr)
            bx, by = G[2, i, j + 1], G[3, i, j + 1]
            g2 = bx * bx + by * by
            inv = 1.0 / (g2 if g2 > 0 else 1.0)
            rl = (G[2, i, j] * bx + G[3, i, j] * by) * inv if g2 > 0 else 1.0
            rr = (G[2, i, j + 2] * bx + G[3, i, j + 2] * by) * inv if g2 > 0 else 1.0
            S[1, i, j] = _mc(rl, rr)
    for j in range(n):
        S[1, n, j] = S[1, 0, j]
    for i in range(n):
        S[0, i, n] = S[0, i, 0]


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def _zone_psi(P, D, S):
    """psi (n, n) of the zone viscosity (``solver.zone_limiter``) into S[0]: Christensen's limiter on
    the neighbouring zones' div u against this zone's, the smaller over the two logical directions.
    D (n+2, n+2) is scratch: div u of zone (i, j) at [i+1, j+1], with periodic ghosts."""
    n = P.shape[1] - 1
    for i in range(n):
        for j in range(n):
            x0, y0, x1, y1 = P[0, i, j], P[1, i, j], P[0, i + 1, j], P[1, i + 1, j]
            x2, y2, x3, y3 = P[0, i + 1, j + 1], P[1, i + 1, j + 1], P[0, i, j + 1], P[1, i, j + 1]
            A = 0.5 * ((x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1) + (x2 * y3 - x3 * y2) + (x3 * y0 - x0 * y3))
            rate = 0.5 * (((y1 - y3) * P[2, i, j] + (x3 - x1) * P[3, i, j])
                          + ((y2 - y0) * P[2, i + 1, j] + (x0 - x2) * P[3, i + 1, j])
                          + ((y3 - y1) * P[2, i + 1, j + 1] + (x1 - x3) * P[3, i + 1, j + 1])
                          + ((y0 - y2) * P[2, i, j + 1] + (x2 - x0) * P[3, i, j + 1]))
            D[i + 1, j + 1] = rate / A
    for j in range(1, n + 1):
        D[0, j], D[n + 1, j] = D[n, j], D[1, j]
    for i in range(1, n + 1):
        D[i, 0], D[i, n + 1] = D[i, n], D[i, 1]
    for i in range(n):
        for j in range(n):
            d = D[i + 1, j + 1]
            inv = 1.0 / (d if d != 0 else 1.0)
            psi = min(1.0, _mc(D[i, j + 1] * inv, D[i + 2, j + 1] * inv), _mc(D[i + 1, j] * inv, D[i + 1, j + 2] * inv))
            S[0, i, j] = psi if d != 0 else 1.0


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _edge_q(xa, ya, xb, yb, ua, va, ub, vb, cx, cy, psi, rho, g, c1c):
    """The edge viscosity of edge a -> b (Caramana, Shashkov & Whalen; ``forces_numpy``): (q, the
    force on node a (x, y)); node b gets minus it. Zero unless the edge compresses (a select, not a
    branch: both sides are computed)."""
    dux, duy = ub - ua, vb - va
    dun = math.sqrt(dux * dux + duy * duy)
    on = (dux * (xb - xa) + duy * (yb - ya) < 0) and (dun > 0)
    qe = (1.0 - psi) * rho * (g * dun + math.sqrt(g * g * dun * dun + c1c * c1c)) * dun
    mx, my = 0.5 * (xa + xb) - cx, 0.5 * (ya + yb) - cy
    w = qe * math.sqrt(mx * mx + my * my) / (dun if dun > 0 else 1.0)
    return (qe if on else 0.0), (w * dux if on else 0.0), (w * duy if on else 0.0)


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _zone_forces(visc, mode, P, e, M, c1, c2, c_lin, c_quad, kappa, S, F, Z, U):  # noqa: C901
    """``NumpyLagrange.forces_numpy`` (reference.py) from the padded nodes P and the limiter's psi S (zeros: no
    limiter). ``mode`` STATE: f into F (4, 2, n, n: corner k, component d, zone) and the zone rows
    into Z (11, n, n: A, rho, q, ell, dA/dt, aspect, the hourglass rate qhg x, y, the hourglass
    control's stiffness bound ``hg_rate`` (see :func:`stable_dt`), and the zone's quality kappa and
    jac, ``core.mesh.corner_quality``); HALF: F alone
    (the predictor's forces); WORK: nothing stored, returns the work of the viscous and of the
    hourglass forces on the padded node velocities U (2, n+1, n+1), sum f . u over all corners (the
    dissipation accounts; (0, 0) in the other modes). ``visc`` and ``mode`` are constants of each
    compiled caller (:func:`forces_kernel`), so each caller is one branch-free loop."""
    n = e.shape[0]
    wq = wh = 0.0
    g = 0.25 * (GAMMA + 1.0) * c2          # (gamma + 1)/4 c2
    # Corner k = 0..3 of zone (i, j): nodes (i, j), (i+1, j), (i+1, j+1), (i, j+1) of P. Scalars, not
    # small scratch arrays: the compiler keeps them in registers.
    for i in range(n):
        for j in range(n):
            x0, y0, u0, v0 = P[0, i, j], P[1, i, j], P[2, i, j], P[3, i, j]
            x1, y1, u1, v1 = P[0, i + 1, j], P[1, i + 1, j], P[2, i + 1, j], P[3, i + 1, j]
            x2, y2, u2, v2 = P[0, i + 1, j + 1], P[1, i + 1, j + 1], P[2, i + 1, j + 1], P[3, i + 1, j + 1]
            x3, y3, u3, v3 = P[0, i, j + 1], P[1, i, j + 1], P[2, i, j + 1], P[3, i, j + 1]
            # shoelace area and dA/dx_k = (y_{k+1} - y_{k-1}, x_{k-1} - x_{k+1}) / 2
            A = 0.5 * ((x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1) + (x2 * y3 - x3 * y2) + (x3 * y0 - x0 * y3))
            bx0, by0 = 0.5 * (y1 - y3), 0.5 * (x3 - x1)
            bx1, by1 = 0.5 * (y2 - y0), 0.5 * (x0 - x2)
            bx2, by2 = 0.5 * (y3 - y1), 0.5 * (x1 - x3)
            bx3, by3 = 0.5 * (y0 - y2), 0.5 * (x2 - x0)
            ez = e[i, j]
            rho = M[i, j] / A
            rate = (bx0 * u0 + by0 * v0) + (bx1 * u1 + by1 * v1) + (bx2 * u2 + by2 * v2) + (bx3 * u3 + by3 * v3)
            # the longest edge: one square root of the largest square (sqrt is monotonic and rounded
            # correctly, so this is the largest of the four roots exactly)
            l2 = max((x1 - x0) ** 2 + (y1 - y0) ** 2, (x2 - x1) ** 2 + (y2 - y1) ** 2,
                     (x3 - x2) ** 2 + (y3 - y2) ** 2, (x0 - x3) ** 2 + (y0 - y3) ** 2)
            c = math.sqrt(GAMMA * (GAMMA - 1.0) * max(ez, 0.0))
            Pr = (GAMMA - 1.0) * rho * ez
            qx0 = qy0 = qx1 = qy1 = qx2 = qy2 = qx3 = qy3 = 0.0     # viscous corner forces
            qmax = 0.0
            if visc == VISC_ZONE:
                div = rate / A
                lz = math.sqrt(abs(A))
                qz = (1.0 - S[0, i, j]) * rho * (c_quad * lz * lz * div * div + c_lin * c * lz * abs(div))
                qmax = qz if div < 0 else 0.0
                qx0, qy0, qx1, qy1 = qmax * bx0, qmax * by0, qmax * bx1, qmax * by1
                qx2, qy2, qx3, qy3 = qmax * bx2, qmax * by2, qmax * bx3, qmax * by3
            elif visc == VISC_EDGE:
                cx = (((x0 + x1) + x2) + x3) / 4.0
                cy = (((y0 + y1) + y2) + y3) / 4.0
                c1c = c1 * c
                # edges 0->1, 1->2, 2->3, 3->0: i-edge (i, j), j-edge (i+1, j), i-edge (i, j+1), j-edge (i, j)
                qa, fxa, fya = _edge_q(x0, y0, x1, y1, u0, v0, u1, v1, cx, cy, S[0, i, j], rho, g, c1c)
                qb, fxb, fyb = _edge_q(x1, y1, x2, y2, u1, v1, u2, v2, cx, cy, S[1, i + 1, j], rho, g, c1c)
                qc, fxc, fyc = _edge_q(x2, y2, x3, y3, u2, v2, u3, v3, cx, cy, S[0, i, j + 1], rho, g, c1c)
                qd, fxd, fyd = _edge_q(x3, y3, x0, y0, u3, v3, u0, v0, cx, cy, S[1, i, j], rho, g, c1c)
                qmax = max(qa, qb, qc, qd)
                qx0, qy0, qx1, qy1 = fxa - fxd, fya - fyd, fxb - fxa, fyb - fya
                qx2, qy2, qx3, qy3 = fxc - fxb, fyc - fyb, fxd - fxc, fyd - fyc
            # the hourglass rate (a diagnostic even without its control):
            # gamma_k = (h_k - (h.x) b_x,k / A - (h.y) b_y,k / A) / 4, h = (1, -1, 1, -1)
            ax, ay = (((x0 - x1) + x2) - x3) / A, (((y0 - y1) + y2) - y3) / A
            g0 = 0.25 * (1.0 - ax * bx0 - ay * by0)
            g1 = 0.25 * (-1.0 - ax * bx1 - ay * by1)
            g2 = 0.25 * (1.0 - ax * bx2 - ay * by2)
            g3 = 0.25 * (-1.0 - ax * bx3 - ay * by3)
            hgx = ((g0 * u0 + g1 * u1) + g2 * u2) + g3 * u3
            hgy = ((g0 * v0 + g1 * v1) + g2 * v2) + g3 * v3
            coef = 4.0 * kappa * rho * c * math.sqrt(abs(A))      # kappa = 0: no hourglass force
            kx, ky = -(coef * hgx), -(coef * hgy)
            # the control's stiffness on a node: coef |gamma_k| sum_l |gamma_l|, at most (stable_dt)
            gmax = max(abs(g0), abs(g1), abs(g2), abs(g3))
            hg_rate = coef * gmax * (((abs(g0) + abs(g1)) + abs(g2)) + abs(g3))
            if mode == WORK:
                u0, v0, u1, v1 = U[0, i, j], U[1, i, j], U[0, i + 1, j], U[1, i + 1, j]
                u2, v2, u3, v3 = U[0, i + 1, j + 1], U[1, i + 1, j + 1], U[0, i, j + 1], U[1, i, j + 1]
                wq += ((qx0 * u0 + qy0 * v0) + (qx1 * u1 + qy1 * v1)) + ((qx2 * u2 + qy2 * v2) + (qx3 * u3 + qy3 * v3))
                wh += kx * ((g0 * u0 + g1 * u1) + (g2 * u2 + g3 * u3)) + ky * ((g0 * v0 + g1 * v1) + (g2 * v2 + g3 * v3))
            else:
                F[0, 0, i, j] = (Pr * bx0 + qx0) + kx * g0
                F[0, 1, i, j] = (Pr * by0 + qy0) + ky * g0
                F[1, 0, i, j] = (Pr * bx1 + qx1) + kx * g1
                F[1, 1, i, j] = (Pr * by1 + qy1) + ky * g1
                F[2, 0, i, j] = (Pr * bx2 + qx2) + kx * g2
                F[2, 1, i, j] = (Pr * by2 + qy2) + ky * g2
                F[3, 0, i, j] = (Pr * bx3 + qx3) + kx * g3
                F[3, 1, i, j] = (Pr * by3 + qy3) + ky * g3
            if mode == STATE:
                Z[0, i, j] = A
                Z[1, i, j] = rho
                Z[2, i, j] = qmax
                Z[3, i, j] = abs(A) / math.sqrt(l2)
                Z[4, i, j] = rate
                Z[5, i, j] = l2 / abs(A)
                Z[6, i, j] = hgx
                Z[7, i, j] = hgy
                Z[8, i, j] = hg_rate
                # mesh quality (core.mesh.corner_quality): the worst corner condition number and the
                # smallest corner Jacobian over the area
                J0 = (x1 - x0) * (y3 - y0) - (y1 - y0) * (x3 - x0)
                J1 = (x2 - x1) * (y0 - y1) - (y2 - y1) * (x0 - x1)
                J2 = (x3 - x2) * (y1 - y2) - (y3 - y2) * (x1 - x2)
                J3 = (x0 - x3) * (y2 - y3) - (y0 - y3) * (x2 - x3)
                e01 = (x1 - x0) ** 2 + (y1 - y0) ** 2
                e12 = (x2 - x1) ** 2 + (y2 - y1) ** 2
                e23 = (x3 - x2) ** 2 + (y3 - y2) ** 2
                e30 = (x0 - x3) ** 2 + (y0 - y3) ** 2
                jmin = min(J0, J1, J2, J3)
                kap = max((e01 + e30) / (2.0 * J0), (e12 + e01) / (2.0 * J1), (e23 + e12) / (2.0 * J2),
                          (e30 + e23) / (2.0 * J3))
                Z[9, i, j] = kap if (jmin > 0 and A > 0) else np.inf
                Z[10, i, j] = jmin / A if A > 0 else -np.inf
    return wq, wh


def forces_kernel(visc: int, mode: int):
    """The compiled zone loop for one viscosity and mode (:func:`_zone_forces`), made once. Constant
    flags let LLVM drop the other branches and run the loop in SIMD lanes; it does not vectorize a
    loop that tests them at run time (measured: 5.3 against 1.9 ms a call at 192^2)."""
    key = (visc, mode)
    if key not in _KERNELS:
        @nb.njit(cache=True, error_model="numpy", fastmath=FAST)
        def kernel(P, e, M, c1, c2, c_lin, c_quad, kappa, S, F, Z, U):
            return _zone_forces(visc, mode, P, e, M, c1, c2, c_lin, c_quad, kappa, S, F, Z, U)
        _KERNELS[key] = kernel
    return _KERNELS[key]


_KERNELS: dict = {}


class Workspace:
    """The inputs, outputs and scratch of the compiled forces for an n x n mesh, allocated once.

    Fresh arrays in every call cost a page fault per 4 kB they cover: 1100 faults per call at 192^2,
    and the call took 11 ms instead of the 6 ms its arithmetic needed (measured). A result is valid
    until the next call of the same workspace."""

    def __init__(self, n: int):
        self.n = n
        self.P = np.zeros((4, n + 1, n + 1))                    # the padded nodes (pad_nodes)
        self.S = np.zeros((2, n + 1, n + 1))                    # the limiter's psi (zeros: none)
        self.G = self.D = None                                  # the limiter's scratch: made when first needed
        self.F = np.zeros((4, 2, n, n))
        self.Z = np.zeros((11, n, n))
        self.U = np.zeros((2, n + 1, n + 1))                    # the corrector's padded ubar
        self.limited = False                                    # S holds a limiter's psi

    def _run(self, mode, e, M, visc, c1, c2, c_lin, c_quad, kappa, limit):
        """The limiter's psi and the zone loop of ``mode`` on the nodes in :attr:`P`."""
        n = self.n
        if limit and visc == VISC_EDGE:
            if self.G is None:
                self.G = np.zeros((4, n + 2, n + 2))
            _edge_psi(self.P, self.G, self.S)
        elif limit and visc == VISC_ZONE:
            if self.D is None:
                self.D = np.zeros((n + 2, n + 2))
            _zone_psi(self.P, self.D, self.S)
        elif self.limited:
            self.S[:] = 0.0
        self.limited = bool(limit and visc != VISC_NONE)
        forces_kernel(visc, mode)(self.P, e, M, c1, c2, c_lin, c_quad, kappa, self.S, self.F, self.Z, self.U)

    def forces(self, X, u, e, M, L, visc, c1, c2, c_lin, c_quad, kappa, limit):
        """The compiled ``forces_numpy`` into this workspace: f (4, n, n, 2; a view of its (4, 2, n, n)
        array), A, rho, q, qhg (n, n, 2; a view), ell, dAdt, aspect, hg_rate, kappa, jac."""
        pad_nodes(X, u, L, self.P)
        self._run(STATE, e, M, visc, c1, c2, c_lin, c_quad, kappa, limit)
        Z = self.Z
        return self.F.transpose(_VIEW), Z[0], Z[1], Z[2], Z[6:8].transpose(1, 2, 0), Z[3], Z[4], Z[5], Z[8], Z[9], Z[10]

    def half_forces(self, e, M, visc, c1, c2, c_lin, c_quad, kappa, limit):
        """f alone (the predictor's forces: none of the zone rows) into :attr:`F` (4, 2, n, n), on
        the nodes the predictor wrote, padded, into :attr:`P`."""
        self._run(HALF, e, M, visc, c1, c2, c_lin, c_quad, kappa, limit)

    def work(self, e, M, visc, c1, c2, c_lin, c_quad, kappa):
        """(W_q, W_hg): the work of the viscous and hourglass forces of the last :meth:`half_forces`
        (its nodes in :attr:`P`, its psi in :attr:`S`, energies ``e``) on the velocities in
        :attr:`U` (the corrector leaves ubar there): sum f . u over all corners."""
        return forces_kernel(visc, WORK)(self.P, e, M, c1, c2, c_lin, c_quad, kappa, self.S, self.F, self.Z, self.U)


_VIEW = (0, 2, 3, 1)   # (4, 2, n, n) -> the (4, n, n, 2) of forces_numpy


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _node_force(F, d, i, im, j, jm):
    """Component d of the force on node (i, j) from its four zones' corners (``core.mesh.Mesh.gather``);
    im, jm: the previous row and column, periodic."""
    return ((F[0, d, i, j] + F[1, d, im, j]) + F[2, d, im, jm]) + F[3, d, i, jm]


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _zone_work(F, U, i, j):
    """Sum over the corners of zone (i, j) of f_k . u(node of corner k), U (2, n+1, n+1) the padded node
    velocities: the compatible energy update's work."""
    return (((F[0, 0, i, j] * U[0, i, j] + F[0, 1, i, j] * U[1, i, j])
             + (F[1, 0, i, j] * U[0, i + 1, j] + F[1, 1, i, j] * U[1, i + 1, j]))
            + (F[2, 0, i, j] * U[0, i + 1, j + 1] + F[2, 1, i, j] * U[1, i + 1, j + 1])) \
        + (F[3, 0, i, j] * U[0, i, j + 1] + F[3, 1, i, j] * U[1, i, j + 1])


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _predict_node(X, u, F, m, dt, i, im, j, jm, Ph):
    for d in range(2):
        Ph[2 + d, i, j] = u[i, j, d] + 0.5 * dt * _node_force(F, d, i, im, j, jm) / m[i, j]
        Ph[d, i, j] = X[i, j, d] + 0.5 * dt * u[i, j, d]


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def predictor(X, u, e, F, U, m, M, dt, L, Ph):
    """The half step of ``LagrangeSolver.advance`` with the forces F (4, 2, n, n) at t^n, U (2, n+1,
    n+1) the padded velocities u: X + dt u/2 and u + dt F/(2m) into Ph (4, n+1, n+1), padded as
    :func:`pad_nodes` does, for the half step's forces; returns e - dt W/(2M) (F summed on the nodes,
    W the zones' work f . u). Each row's first column, whose neighbour wraps round, is done apart, so
    the rest runs in SIMD lanes."""
    n = u.shape[0]
    eh = np.empty_like(e)
    for i in range(n):
        im = i - 1 if i > 0 else n - 1
        _predict_node(X, u, F, m, dt, i, im, 0, n - 1, Ph)
        for j in range(1, n):
            _predict_node(X, u, F, m, dt, i, im, j, j - 1, Ph)
        for j in range(n):
            eh[i, j] = e[i, j] - 0.5 * dt * _zone_work(F, U, i, j) / M[i, j]
    _wrap(Ph, L)
    return eh


@nb.njit(cache=True, error_model="numpy", fastmath=FAST, inline="always")
def _correct_node(X, u, F, m, dt, i, im, j, jm, X1, u1, U):
    for d in range(2):
        v = u[i, j, d] + dt * _node_force(F, d, i, im, j, jm) / m[i, j]
        ub = 0.5 * (u[i, j, d] + v)
        u1[i, j, d] = v
        X1[i, j, d] = X[i, j, d] + dt * ub
        U[d, i, j] = ub


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def corrector(X, u, e, F, m, M, dt, U):
    """The full step with the half-step forces F (4, 2, n, n): u1 = u + dt F/m, ubar = (u + u1)/2,
    X1 = X + dt ubar, e1 = e - dt W(F, ubar)/M. Returns X1, u1, e1; U (2, n+1, n+1) is left holding
    ubar, padded (for :meth:`Workspace.work`)."""
    n = u.shape[0]
    X1, u1, e1 = np.empty_like(X), np.empty_like(u), np.empty_like(e)
    for i in range(n):
        im = i - 1 if i > 0 else n - 1
        _correct_node(X, u, F, m, dt, i, im, 0, n - 1, X1, u1, U)
        for j in range(1, n):
            _correct_node(X, u, F, m, dt, i, im, j, j - 1, X1, u1, U)
    for d in range(2):
        for j in range(n):
            U[d, n, j] = U[d, 0, j]
        for i in range(n + 1):
            U[d, i, n] = U[d, i, 0]
    for i in range(n):
        for j in range(n):
            e1[i, j] = e[i, j] - dt * _zone_work(F, U, i, j) / M[i, j]
    return X1, u1, e1


@nb.njit(cache=True, error_model="numpy")
def stable_dt(e, q, rho, ell, dAdt, A, hg_rate, m, cfl, max_dvol):
    """``LagrangeSolver.max_dt``: cfl min ell / sqrt(c^2 + 2|q|/|rho|); at most max_dvol / max |dA/dt / A|;
    and at most cfl 2 / lambda, lambda the largest damping rate of the hourglass control, bounded by
    Gershgorin's theorem: lambda <= max_p sum_{z at p} hg_rate_z / m_p (hg_rate_z = coef |gamma|_max
    sum |gamma|, the largest row sum of zone z's damping matrix coef gamma gamma^T)."""
    n = e.shape[0]
    best = np.inf
    rate = 0.0
    lam = 0.0
    for i in range(n):
        im = i - 1 if i > 0 else n - 1
        for j in range(n):
            jm = j - 1 if j > 0 else n - 1
            cs = math.sqrt(GAMMA * (GAMMA - 1.0) * max(e[i, j], 0.0) + 2.0 * abs(q[i, j]) / abs(rho[i, j]))
            best = min(best, ell[i, j] / max(cs, 1e-300))
            rate = max(rate, abs(dAdt[i, j] / A[i, j]))
            lam = max(lam, ((hg_rate[i, j] + hg_rate[im, j]) + (hg_rate[im, jm] + hg_rate[i, jm])) / m[i, j])
    dt = cfl * best
    if rate > 0:
        dt = min(dt, max_dvol / rate)
    if lam > 0:
        dt = min(dt, cfl * 2.0 / lam)
    return dt
