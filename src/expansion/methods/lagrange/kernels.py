"""Compiled (numba) kernels of the Lagrange solver: the same arithmetic as its NumPy forms.

:func:`lagrange_forces` computes ``solver.LagrangeSolver.forces_numpy`` (pressure, edge or zone
viscosity with or without Christensen's limiter, Flanagan-Belytschko hourglass control) in one loop
over zones, after a pass for the limiter's neighbour data, with the per-zone quantities the time step
and the diagnostics need; :func:`gather_corners` and :func:`corner_work` are the node gather and the
compatible energy update's work; :func:`predictor`, :func:`corrector` and :func:`stable_dt` are the
rest of ``LagrangeSolver.advance`` and ``max_dt``. Tests hold them to 1e-12 of the NumPy values, and
whole runs to 1e-11 of K.

The zone loop stays one long function on purpose: splitting it into calls per force term costs
numba's loop fusion and about a third of the step (measured on the previous version). Speed, one
kernel call at 192^2 with the edge viscosity and its limiter: the outputs live in a
:class:`Workspace` (fresh arrays cost 1100 page faults per call: 18-21 -> 12 ms); the zone loops are
compiled with the fast-math flags that reorder and contract arithmetic but keep NaN and inf
semantics (``FAST``; 12.6 -> 7.9 ms; all flags, 6.7 ms, would let a NaN turn into a number); the zone
loop keeps its corners in scalars, so they stay in registers (8.5 -> 5.5 ms); the rest of the step is
compiled too (its NumPy temporaries cost 5 of the step's 45 ms). Two threads (a parallel zone loop)
gave 1.1-1.3 times with both cores free, so the kernels stay serial and Table I runs two grid rows
side by side instead.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from expansion.core.problem import GAMMA

VISC_NONE, VISC_EDGE, VISC_ZONE = 0, 1, 2   # the order of solver.VISCOSITIES
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}   # fast-math that keeps NaN and inf (module docstring)


@nb.njit(cache=True, inline="always")
def _mc(rl, rr):
    """Christensen's monotonic limiter: max(0, min((r_l + r_r)/2, 2 r_l, 2 r_r, 1))."""
    return max(0.0, min(0.5 * (rl + rr), 2.0 * rl, 2.0 * rr, 1.0))


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def _edge_psi(X, u, L, gi, gj, psi_i, psi_j):
    """psi on every mesh edge (``solver.edge_limiter``), into psi_i (n, n) on edge (i, j)-(i+1, j)
    and psi_j on edge (i, j)-(i, j+1), from the velocity gradients along the mesh lines (into the
    scratch gi, gj (n, n, 2))."""
    n = X.shape[0]
    for i in range(n):
        ip = (i + 1) % n
        sx = L if i == n - 1 else 0.0
        for j in range(n):
            jp = (j + 1) % n
            sy = L if j == n - 1 else 0.0
            dxi = math.sqrt((X[ip, j, 0] + sx - X[i, j, 0]) ** 2 + (X[ip, j, 1] - X[i, j, 1]) ** 2)
            dxj = math.sqrt((X[i, jp, 0] - X[i, j, 0]) ** 2 + (X[i, jp, 1] + sy - X[i, j, 1]) ** 2)
            for d in range(2):
                gi[i, j, d] = (u[ip, j, d] - u[i, j, d]) / dxi
                gj[i, j, d] = (u[i, jp, d] - u[i, j, d]) / dxj
    for i in range(n):
        im, ip = (i - 1) % n, (i + 1) % n
        for j in range(n):
            jm, jp = (j - 1) % n, (j + 1) % n
            g2 = gi[i, j, 0] * gi[i, j, 0] + gi[i, j, 1] * gi[i, j, 1]
            if g2 > 0:
                rl = (gi[im, j, 0] * gi[i, j, 0] + gi[im, j, 1] * gi[i, j, 1]) / g2
                rr = (gi[ip, j, 0] * gi[i, j, 0] + gi[ip, j, 1] * gi[i, j, 1]) / g2
            else:
                rl = rr = 1.0
            psi_i[i, j] = _mc(rl, rr)
            g2 = gj[i, j, 0] * gj[i, j, 0] + gj[i, j, 1] * gj[i, j, 1]
            if g2 > 0:
                rl = (gj[i, jm, 0] * gj[i, j, 0] + gj[i, jm, 1] * gj[i, j, 1]) / g2
                rr = (gj[i, jp, 0] * gj[i, j, 0] + gj[i, jp, 1] * gj[i, j, 1]) / g2
            else:
                rl = rr = 1.0
            psi_j[i, j] = _mc(rl, rr)


@nb.njit(cache=True, error_model="numpy")
def _corners(X, u, L, i, j, C, V):
    """Corners C (4, 2) of zone (i, j), unwrapped across the seam, and their velocities V (4, 2)."""
    n = X.shape[0]
    ip, jp = (i + 1) % n, (j + 1) % n
    sx = L if i == n - 1 else 0.0
    sy = L if j == n - 1 else 0.0
    C[0, 0], C[0, 1] = X[i, j, 0], X[i, j, 1]
    C[1, 0], C[1, 1] = X[ip, j, 0] + sx, X[ip, j, 1]
    C[2, 0], C[2, 1] = X[ip, jp, 0] + sx, X[ip, jp, 1] + sy
    C[3, 0], C[3, 1] = X[i, jp, 0], X[i, jp, 1] + sy
    for d in range(2):
        V[0, d], V[1, d], V[2, d], V[3, d] = u[i, j, d], u[ip, j, d], u[ip, jp, d], u[i, jp, d]


@nb.njit(cache=True, error_model="numpy")
def _area(C, B):
    """Shoelace area of corners C, and dA/dx of each corner into B (4, 2)."""
    A = 0.0
    for k in range(4):
        kn, kp = (k + 1) % 4, (k + 3) % 4
        A += C[k, 0] * C[kn, 1] - C[kn, 0] * C[k, 1]
        B[k, 0] = 0.5 * (C[kn, 1] - C[kp, 1])
        B[k, 1] = 0.5 * (C[kp, 0] - C[kn, 0])
    return 0.5 * A


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def _zone_psi(X, u, L, div, psi):
    """psi (n, n) of the zone viscosity (``solver.zone_limiter``), into ``psi``: Christensen's limiter
    on the neighbouring zones' div u (into the scratch ``div``) against this zone's, the smaller over
    the two logical directions."""
    n = X.shape[0]
    C = np.empty((4, 2))
    V = np.empty((4, 2))
    B = np.empty((4, 2))
    for i in range(n):
        for j in range(n):
            _corners(X, u, L, i, j, C, V)
            A = _area(C, B)
            rate = 0.0
            for k in range(4):
                rate += B[k, 0] * V[k, 0] + B[k, 1] * V[k, 1]
            div[i, j] = rate / A
    for i in range(n):
        im, ip = (i - 1) % n, (i + 1) % n
        for j in range(n):
            jm, jp = (j - 1) % n, (j + 1) % n
            d = div[i, j]
            psi[i, j] = 1.0
            if d != 0:
                psi[i, j] = min(1.0, _mc(div[im, j] / d, div[ip, j] / d), _mc(div[i, jm] / d, div[i, jp] / d))


class Workspace:
    """The outputs and scratch of :func:`lagrange_forces` for an n x n mesh, allocated once.

    Fresh arrays in every call cost a page fault per 4 kB they cover: 1100 faults per call at 192^2,
    and the call took 11 ms instead of the 6 ms its arithmetic needs (measured). A result is valid
    until the next :meth:`forces` of the same workspace."""

    def __init__(self, n: int):
        z = (n, n)
        self.f = np.zeros((4, n, n, 2))
        self.f_q = self.f_hg = np.zeros((4, 1, 1, 2))   # the force's parts: made when first asked for
        self.zone = {k: np.zeros(z) for k in ("A", "rho", "q", "ell", "dAdt", "aspect")}
        self.qhg = np.zeros((n, n, 2))
        self.g = (np.zeros((n, n, 2)), np.zeros((n, n, 2)))   # the limiter's scratch
        self.psi = (np.zeros(z), np.zeros(z))

    def forces(self, X, u, e, M, L, visc, c1, c2, c_lin, c_quad, kappa, limit, parts):
        """:func:`lagrange_forces` into this workspace: f, f_q, f_hg, A, rho, q, qhg, ell, dAdt, aspect."""
        zn = self.zone
        if parts and self.f_q.shape != self.f.shape:
            self.f_q, self.f_hg = np.zeros_like(self.f), np.zeros_like(self.f)
        lagrange_forces(X, u, e, M, L, visc, c1, c2, c_lin, c_quad, kappa, limit, parts,
                        self.f, self.f_q, self.f_hg, zn["A"], zn["rho"], zn["q"], self.qhg, zn["ell"], zn["dAdt"],
                        zn["aspect"], self.g[0], self.g[1], self.psi[0], self.psi[1])
        return (self.f, self.f_q, self.f_hg, zn["A"], zn["rho"], zn["q"], self.qhg, zn["ell"], zn["dAdt"],
                zn["aspect"])


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def lagrange_forces(X, u, e, M, L, visc, c1, c2, c_lin, c_quad, kappa, limit, parts,  # noqa: C901
                    f, f_q, f_hg, Az, rhoz, qz, qhg, ell, dAdt, aspect, gi, gj, psi_i, psi_j):
    """``LagrangeSolver.forces_numpy`` into the given arrays (a :class:`Workspace`'s): ``visc`` 0 none,
    1 edge (c1, c2), 2 zone (c_lin, c_quad); ``limit``: Christensen's limiter; kappa: hourglass
    coefficient; ``parts``: fill f_q, f_hg (4, n, n, 2; untouched otherwise).

    Writes f (4, n, n, 2) and per zone: A, rho, q (the largest viscous pressure), the hourglass rate
    qhg (n, n, 2), ell (A over the longest edge), dA/dt = sum_k dA/dx_k . u_k and aspect (longest
    edge^2 / A); gi, gj (n, n, 2) and psi_i, psi_j (n, n) are the limiter's scratch.
    """
    n = X.shape[0]
    g = 0.25 * (GAMMA + 1.0) * c2          # (gamma + 1)/4 c2
    if limit and visc == VISC_EDGE:
        _edge_psi(X, u, L, gi, gj, psi_i, psi_j)
    elif limit and visc == VISC_ZONE:
        _zone_psi(X, u, L, psi_j, psi_i)       # psi_i: the zones' psi
    # Scalars, not small scratch arrays: the compiler keeps them in registers (1.5 times faster).
    # Corner k = 0..3 of zone (i, j): nodes (i, j), (i+1, j), (i+1, j+1), (i, j+1), unwrapped.
    for i in range(n):
        ip = i + 1 if i + 1 < n else 0
        sx = L if i == n - 1 else 0.0
        for j in range(n):
            jp = j + 1 if j + 1 < n else 0
            sy = L if j == n - 1 else 0.0
            x0, y0 = X[i, j, 0], X[i, j, 1]
            x1, y1 = X[ip, j, 0] + sx, X[ip, j, 1]
            x2, y2 = X[ip, jp, 0] + sx, X[ip, jp, 1] + sy
            x3, y3 = X[i, jp, 0], X[i, jp, 1] + sy
            u0, v0 = u[i, j, 0], u[i, j, 1]
            u1, v1 = u[ip, j, 0], u[ip, j, 1]
            u2, v2 = u[ip, jp, 0], u[ip, jp, 1]
            u3, v3 = u[i, jp, 0], u[i, jp, 1]
            # shoelace area and dA/dx_k = (y_{k+1} - y_{k-1}, x_{k-1} - x_{k+1}) / 2
            A = 0.5 * ((x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1) + (x2 * y3 - x3 * y2) + (x3 * y0 - x0 * y3))
            bx0, by0 = 0.5 * (y1 - y3), 0.5 * (x3 - x1)
            bx1, by1 = 0.5 * (y2 - y0), 0.5 * (x0 - x2)
            bx2, by2 = 0.5 * (y3 - y1), 0.5 * (x1 - x3)
            bx3, by3 = 0.5 * (y0 - y2), 0.5 * (x2 - x0)
            rho = M[i, j] / A
            Az[i, j] = A
            rhoz[i, j] = rho
            rate = (bx0 * u0 + by0 * v0) + (bx1 * u1 + by1 * v1) + (bx2 * u2 + by2 * v2) + (bx3 * u3 + by3 * v3)
            longest = max(math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2), math.sqrt((x2 - x1) ** 2 + (y2 - y1) ** 2),
                          math.sqrt((x3 - x2) ** 2 + (y3 - y2) ** 2), math.sqrt((x0 - x3) ** 2 + (y0 - y3) ** 2))
            dAdt[i, j] = rate
            ell[i, j] = abs(A) / longest
            aspect[i, j] = longest * longest / abs(A)
            c = math.sqrt(GAMMA * (GAMMA - 1.0) * max(e[i, j], 0.0))
            P = (GAMMA - 1.0) * rho * e[i, j]
            qx0 = qy0 = qx1 = qy1 = qx2 = qy2 = qx3 = qy3 = 0.0     # viscous corner forces
            qmax = 0.0
            if visc == VISC_ZONE:
                div = rate / A
                if div < 0:
                    lz = math.sqrt(abs(A))
                    psi = psi_i[i, j] if limit else 0.0
                    qmax = (1.0 - psi) * rho * (c_quad * lz ** 2 * div ** 2 + c_lin * c * lz * abs(div))
                    qx0, qy0, qx1, qy1 = qmax * bx0, qmax * by0, qmax * bx1, qmax * by1
                    qx2, qy2, qx3, qy3 = qmax * bx2, qmax * by2, qmax * bx3, qmax * by3
            elif visc == VISC_EDGE:
                p0 = p1 = p2 = p3 = 0.0
                if limit:
                    p0, p1, p2, p3 = psi_i[i, j], psi_j[ip, j], psi_i[i, jp], psi_j[i, j]
                cx = (((x0 + x1) + x2) + x3) / 4.0
                cy = (((y0 + y1) + y2) + y3) / 4.0
                c1c = c1 * c
                q, fx, fy = _edge_q(x0, y0, x1, y1, u0, v0, u1, v1, cx, cy, p0, rho, g, c1c)
                qmax = max(qmax, q)
                qx0, qy0, qx1, qy1 = qx0 + fx, qy0 + fy, qx1 - fx, qy1 - fy
                q, fx, fy = _edge_q(x1, y1, x2, y2, u1, v1, u2, v2, cx, cy, p1, rho, g, c1c)
                qmax = max(qmax, q)
                qx1, qy1, qx2, qy2 = qx1 + fx, qy1 + fy, qx2 - fx, qy2 - fy
                q, fx, fy = _edge_q(x2, y2, x3, y3, u2, v2, u3, v3, cx, cy, p2, rho, g, c1c)
                qmax = max(qmax, q)
                qx2, qy2, qx3, qy3 = qx2 + fx, qy2 + fy, qx3 - fx, qy3 - fy
                q, fx, fy = _edge_q(x3, y3, x0, y0, u3, v3, u0, v0, cx, cy, p3, rho, g, c1c)
                qmax = max(qmax, q)
                qx3, qy3, qx0, qy0 = qx3 + fx, qy3 + fy, qx0 - fx, qy0 - fy
            qz[i, j] = qmax
            # the hourglass rate (a diagnostic even without its control):
            # gamma_k = (h_k - (h.x) b_x,k / A - (h.y) b_y,k / A) / 4, h = (1, -1, 1, -1)
            hx = ((x0 - x1) + x2) - x3
            hy = ((y0 - y1) + y2) - y3
            ax, ay = hx / A, hy / A
            g0 = 0.25 * (1.0 - ax * bx0 - ay * by0)
            g1 = 0.25 * (-1.0 - ax * bx1 - ay * by1)
            g2 = 0.25 * (1.0 - ax * bx2 - ay * by2)
            g3 = 0.25 * (-1.0 - ax * bx3 - ay * by3)
            hgx = ((g0 * u0 + g1 * u1) + g2 * u2) + g3 * u3
            hgy = ((g0 * v0 + g1 * v1) + g2 * v2) + g3 * v3
            qhg[i, j, 0] = hgx
            qhg[i, j, 1] = hgy
            kx = ky = 0.0
            if kappa > 0:
                coef = 4.0 * kappa * rho * c * math.sqrt(abs(A))
                kx, ky = -(coef * hgx), -(coef * hgy)
            f[0, i, j, 0] = (P * bx0 + qx0) + kx * g0
            f[0, i, j, 1] = (P * by0 + qy0) + ky * g0
            f[1, i, j, 0] = (P * bx1 + qx1) + kx * g1
            f[1, i, j, 1] = (P * by1 + qy1) + ky * g1
            f[2, i, j, 0] = (P * bx2 + qx2) + kx * g2
            f[2, i, j, 1] = (P * by2 + qy2) + ky * g2
            f[3, i, j, 0] = (P * bx3 + qx3) + kx * g3
            f[3, i, j, 1] = (P * by3 + qy3) + ky * g3
            if parts:
                f_q[0, i, j, 0], f_q[0, i, j, 1], f_q[1, i, j, 0], f_q[1, i, j, 1] = qx0, qy0, qx1, qy1
                f_q[2, i, j, 0], f_q[2, i, j, 1], f_q[3, i, j, 0], f_q[3, i, j, 1] = qx2, qy2, qx3, qy3
                f_hg[0, i, j, 0], f_hg[0, i, j, 1], f_hg[1, i, j, 0], f_hg[1, i, j, 1] = kx * g0, ky * g0, kx * g1, ky * g1
                f_hg[2, i, j, 0], f_hg[2, i, j, 1], f_hg[3, i, j, 0], f_hg[3, i, j, 1] = kx * g2, ky * g2, kx * g3, ky * g3


@nb.njit(cache=True, error_model="numpy", fastmath=FAST)
def _edge_q(xa, ya, xb, yb, ua, va, ub, vb, cx, cy, psi, rho, g, c1c):
    """The edge viscosity of edge a -> b (Caramana, Shashkov & Whalen; ``forces_numpy``): (q, the
    force on node a (x, y)); node b gets minus it. Zero unless the edge compresses."""
    dux, duy = ub - ua, vb - va
    ddx, ddy = xb - xa, yb - ya
    dun = math.sqrt(dux * dux + duy * duy)
    if dux * ddx + duy * ddy < 0 and dun > 0:
        qe = (1.0 - psi) * rho * (g * dun + math.sqrt(g * g * dun ** 2 + c1c ** 2)) * dun
        mx, my = 0.5 * (xa + xb) - cx, 0.5 * (ya + yb) - cy
        w = qe * math.sqrt(mx * mx + my * my) / dun
        return qe, w * dux, w * duy
    return 0.0, 0.0, 0.0


@nb.njit(cache=True, error_model="numpy")
def gather_corners(f):
    """Corner values f (4, n, n, d) summed onto their nodes (``core.mesh.Mesh.gather``, same order)."""
    n, d = f.shape[1], f.shape[3]
    out = np.empty((n, n, d))
    for i in range(n):
        im = (i - 1) % n
        for j in range(n):
            jm = (j - 1) % n
            for k in range(d):
                out[i, j, k] = f[0, i, j, k] + f[1, im, j, k] + f[2, im, jm, k] + f[3, i, jm, k]
    return out


@nb.njit(cache=True, error_model="numpy")
def corner_work(f, u):
    """Per zone, sum over its corners of f_k . u(node of corner k): the compatible energy update's work."""
    n = u.shape[0]
    out = np.empty((n, n))
    for i in range(n):
        ip = (i + 1) % n
        for j in range(n):
            jp = (j + 1) % n
            out[i, j] = (f[0, i, j, 0] * u[i, j, 0] + f[0, i, j, 1] * u[i, j, 1]
                         + f[1, i, j, 0] * u[ip, j, 0] + f[1, i, j, 1] * u[ip, j, 1]
                         + f[2, i, j, 0] * u[ip, jp, 0] + f[2, i, j, 1] * u[ip, jp, 1]
                         + f[3, i, j, 0] * u[i, jp, 0] + f[3, i, j, 1] * u[i, jp, 1])
    return out


@nb.njit(cache=True, error_model="numpy")
def predictor(X, u, e, f, m, M, dt):
    """The half step of ``LagrangeSolver.advance`` with the forces f at t^n: u + dt F/(2m),
    X + dt u/2, e - dt W/(2M) (F the node sums of f, W the zones' work f . u)."""
    F = gather_corners(f)
    W = corner_work(f, u)
    n = u.shape[0]
    Xh, uh, eh = np.empty_like(X), np.empty_like(u), np.empty_like(e)
    for i in range(n):
        for j in range(n):
            for d in range(2):
                uh[i, j, d] = u[i, j, d] + 0.5 * dt * F[i, j, d] / m[i, j, 0]
                Xh[i, j, d] = X[i, j, d] + 0.5 * dt * u[i, j, d]
            eh[i, j] = e[i, j] - 0.5 * dt * W[i, j] / M[i, j]
    return Xh, uh, eh


@nb.njit(cache=True, error_model="numpy")
def corrector(X, u, e, fh, m, M, dt):
    """The full step with the half-step forces fh: u1 = u + dt F/m, ubar = (u + u1)/2,
    X1 = X + dt ubar, e1 = e - dt W(fh, ubar)/M. Returns X1, u1, e1, ubar."""
    F = gather_corners(fh)
    n = u.shape[0]
    X1, u1, ubar, e1 = np.empty_like(X), np.empty_like(u), np.empty_like(u), np.empty_like(e)
    for i in range(n):
        for j in range(n):
            for d in range(2):
                u1[i, j, d] = u[i, j, d] + dt * F[i, j, d] / m[i, j, 0]
                ubar[i, j, d] = 0.5 * (u[i, j, d] + u1[i, j, d])
                X1[i, j, d] = X[i, j, d] + dt * ubar[i, j, d]
    W = corner_work(fh, ubar)
    for i in range(n):
        for j in range(n):
            e1[i, j] = e[i, j] - dt * W[i, j] / M[i, j]
    return X1, u1, e1, ubar


@nb.njit(cache=True, error_model="numpy")
def stable_dt(e, q, rho, ell, dAdt, A, cfl, max_dvol):
    """``LagrangeSolver.max_dt``: cfl min ell / sqrt(c^2 + 2|q|/|rho|), and at most max_dvol / max |dA/dt / A|."""
    n = e.shape[0]
    best = np.inf
    rate = 0.0
    for i in range(n):
        for j in range(n):
            cs = math.sqrt(GAMMA * (GAMMA - 1.0) * max(e[i, j], 0.0) + 2.0 * abs(q[i, j]) / abs(rho[i, j]))
            best = min(best, ell[i, j] / max(cs, 1e-300))
            rate = max(rate, abs(dAdt[i, j] / A[i, j]))
    dt = cfl * best
    if rate > 0:
        dt = min(dt, max_dvol / rate)
    return dt
