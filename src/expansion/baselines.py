"""Minimal compiled loops that do the methods' arithmetic, as throughput baselines (issue 7, part 2).

None of these is used by a method: each is the smallest numba loop doing the
same work as a step of the project's code, to show what this machine can do
per pair or per cell. Tests check each against the project's arithmetic.

* :func:`lucy_md` - SPAM as pair MD: a linked-cell list rebuilt every step,
  Lucy pair forces F_ij = 12 w0/h^2 (1 - r/h)^2 (x_i - x_j) over the half
  stencil (Newton's third law), velocity Verlet. :func:`lucy_forces_parallel`
  is the full-stencil variant over ``prange`` (twice the pairs, no write races).
* :func:`euler_rhs` - Euler's right-hand side in three fused periodic loops
  (nodes -> centres -> nodes), additions in the NumPy code's order.
* :func:`lagrange_forces` - Lagrange's corner forces (pressure, edge viscosity,
  Flanagan-Belytschko hourglass) in one loop over zones.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

# -- SPAM: Lucy pair forces over a cell list ------------------------------------------------


@nb.njit(cache=True)
def cell_list(x, L, nc):
    """Linked cells: head[c] the first particle of cell c, nxt[i] the next one (-1 ends)."""
    N = x.shape[0]
    head = -np.ones(nc * nc, np.int64)
    nxt = np.empty(N, np.int64)
    s = nc / L
    for i in range(N):
        cx = int(math.floor((x[i, 0] + 0.5 * L) * s)) % nc
        cy = int(math.floor((x[i, 1] + 0.5 * L) * s)) % nc
        c = cx * nc + cy
        nxt[i] = head[c]
        head[c] = i
    return head, nxt


@nb.njit(cache=True)
def _pair(x, i, j, L, h, coef, f):
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    dx -= L * np.rint(dx / L)
    dy -= L * np.rint(dy / L)
    r2 = dx * dx + dy * dy
    if r2 < h * h:
        u = 1.0 - math.sqrt(r2) / h
        g = coef * u * u
        f[i, 0] += g * dx
        f[i, 1] += g * dy
        f[j, 0] -= g * dx
        f[j, 1] -= g * dy
        return 1
    return 0


@nb.njit(cache=True)
def lucy_forces(x, L, h, f):
    """Forces on every particle (into f, zeroed here) from pairs closer than h; returns the pair count.

    Half stencil: a cell with itself (later particles only) and with 4 of its 8 neighbours.
    """
    nc = max(3, int(L // h))
    head, nxt = cell_list(x, L, nc)
    coef = 12.0 * (5.0 / (math.pi * h * h)) / (h * h)
    f[:] = 0.0
    pairs = 0
    for cx in range(nc):
        for cy in range(nc):
            c = cx * nc + cy
            i = head[c]
            while i >= 0:
                j = nxt[i]
                while j >= 0:
                    pairs += _pair(x, i, j, L, h, coef, f)
                    j = nxt[j]
                for (ox, oy) in ((1, -1), (1, 0), (1, 1), (0, 1)):
                    d = ((cx + ox) % nc) * nc + (cy + oy) % nc
                    j = head[d]
                    while j >= 0:
                        pairs += _pair(x, i, j, L, h, coef, f)
                        j = nxt[j]
                i = nxt[i]
    return pairs


@nb.njit(cache=True, parallel=True)
def lucy_forces_parallel(x, L, h, f):
    """As :func:`lucy_forces`, each particle summing its own force over all 9 cells (prange)."""
    nc = max(3, int(L // h))
    head, nxt = cell_list(x, L, nc)
    coef = 12.0 * (5.0 / (math.pi * h * h)) / (h * h)
    N = x.shape[0]
    for i in nb.prange(N):
        cx = int(math.floor((x[i, 0] + 0.5 * L) * nc / L)) % nc
        cy = int(math.floor((x[i, 1] + 0.5 * L) * nc / L)) % nc
        fx = 0.0
        fy = 0.0
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                j = head[((cx + ox) % nc) * nc + (cy + oy) % nc]
                while j >= 0:
                    if j != i:
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dx -= L * np.rint(dx / L)
                        dy -= L * np.rint(dy / L)
                        r2 = dx * dx + dy * dy
                        if r2 < h * h:
                            u = 1.0 - math.sqrt(r2) / h
                            g = coef * u * u
                            fx += g * dx
                            fy += g * dy
                    j = nxt[j]
        f[i, 0] = fx
        f[i, 1] = fy
    return 0


@nb.njit(cache=True)
def _verlet(x, v, L, h, dt, steps, parallel):
    f = np.zeros_like(x)
    if parallel:
        lucy_forces_parallel(x, L, h, f)
    else:
        lucy_forces(x, L, h, f)
    for _ in range(steps):
        v += 0.5 * dt * f
        x += dt * v
        x -= L * np.rint(x / L)          # wrap into [-L/2, L/2)
        if parallel:
            lucy_forces_parallel(x, L, h, f)
        else:
            lucy_forces(x, L, h, f)
        v += 0.5 * dt * f
    return x, v


def lucy_md(x, v, L, h, dt, steps, parallel=False):
    """``steps`` velocity-Verlet steps of unit-mass Lucy pair MD; returns (x, v) (copies)."""
    return _verlet(np.array(x, float), np.array(v, float), float(L), float(h), float(dt), int(steps), parallel)


# -- Euler: the right-hand side in fused loops ---------------------------------------------


@nb.njit(cache=True)
def euler_rhs(U, eta, hyperbolic, parabolic):
    """Euler's d/dt (rho_c, m_x, m_y, E) as ``EulerSolver.rhs`` (same formulas, same order)."""
    rho_c, mx, my, E = U[0], U[1], U[2], U[3]
    n = rho_c.shape[0]
    out = np.zeros_like(U)
    vx = np.empty((n, n))
    vy = np.empty((n, n))
    en = np.empty((n, n))
    for i in range(n):
        im = (i - 1) % n
        for j in range(n):
            jm = (j - 1) % n
            rn = 0.25 * ((rho_c[i, j] + rho_c[im, j]) + (rho_c[i, jm] + rho_c[im, jm]))
            vx[i, j] = mx[i, j] / rn
            vy[i, j] = my[i, j] / rn
            en[i, j] = E[i, j] / rn - 0.5 * (vx[i, j] * vx[i, j] + vy[i, j] * vy[i, j])
    fxx = np.zeros((n, n))
    fxy = np.zeros((n, n))
    fyy = np.zeros((n, n))
    fex = np.zeros((n, n))
    fey = np.zeros((n, n))
    visc = parabolic and eta > 0
    lam = eta / 3.0 - eta
    for i in range(n):
        ip = (i + 1) % n
        for j in range(n):
            jp = (j + 1) % n
            vxc = 0.25 * ((vx[i, j] + vx[ip, j]) + (vx[i, jp] + vx[ip, jp]))
            vyc = 0.25 * ((vy[i, j] + vy[ip, j]) + (vy[i, jp] + vy[ip, jp]))
            if hyperbolic:
                r = rho_c[i, j]
                P = r * (0.25 * ((en[i, j] + en[ip, j]) + (en[i, jp] + en[ip, jp])))
                dmx = 0.5 * ((mx[ip, j] - mx[i, j]) + (mx[ip, jp] - mx[i, jp]))
                dmy = 0.5 * ((my[i, jp] - my[i, j]) + (my[ip, jp] - my[ip, j]))
                out[0, i, j] = -(dmx + dmy)
                rv = r * vxc
                fxx[i, j] = rv * vxc + P
                fxy[i, j] = rv * vyc
                fyy[i, j] = r * vyc * vyc + P
                H = 0.25 * ((E[i, j] + E[ip, j]) + (E[i, jp] + E[ip, jp])) + P
                fex[i, j] = H * vxc
                fey[i, j] = H * vyc
            if visc:
                ux = 0.5 * ((vx[ip, j] - vx[i, j]) + (vx[ip, jp] - vx[i, jp]))
                uy = 0.5 * ((vx[i, jp] - vx[i, j]) + (vx[ip, jp] - vx[ip, j]))
                wx = 0.5 * ((vy[ip, j] - vy[i, j]) + (vy[ip, jp] - vy[i, jp]))
                wy = 0.5 * ((vy[i, jp] - vy[i, j]) + (vy[ip, jp] - vy[ip, j]))
                tx = 0.5 * ((en[ip, j] - en[i, j]) + (en[ip, jp] - en[i, jp]))
                ty = 0.5 * ((en[i, jp] - en[i, j]) + (en[ip, jp] - en[ip, j]))
                div = ux + wy
                sxx = 2 * eta * ux + lam * div
                syy = 2 * eta * wy + lam * div
                sxy = eta * (uy + wx)
                fxx[i, j] = fxx[i, j] - sxx
                fxy[i, j] = fxy[i, j] - sxy
                fyy[i, j] = fyy[i, j] - syy
                fex[i, j] = fex[i, j] - (sxx * vxc + sxy * vyc) - eta * tx
                fey[i, j] = fey[i, j] - (sxy * vxc + syy * vyc) - eta * ty
    if hyperbolic or visc:
        for i in range(n):
            im = (i - 1) % n
            for j in range(n):
                jm = (j - 1) % n
                for k in range(3):
                    if k == 0:
                        gx, gy = fxx, fxy
                    elif k == 1:
                        gx, gy = fxy, fyy
                    else:
                        gx, gy = fex, fey
                    hx0 = gx[i, j] - gx[im, j]
                    hx1 = gx[i, jm] - gx[im, jm]
                    hy0 = gy[i, j] - gy[i, jm]
                    hy1 = gy[im, j] - gy[im, jm]
                    out[k + 1, i, j] = -(0.5 * (hx0 + hx1) + 0.5 * (hy0 + hy1))
    return out


# -- Lagrange: corner forces in one zone loop --------------------------------------------------


@nb.njit(cache=True)
def lagrange_forces(X, u, e, M, L, c1, c2, kappa):
    """Corner forces f (4, n, n, 2) of ``LagrangeSolver.forces`` with edge viscosity and hourglass control."""
    n = X.shape[0]
    f = np.zeros((4, n, n, 2))
    C = np.empty((4, 2))
    V = np.empty((4, 2))
    B = np.empty((4, 2))
    HG = (1.0, -1.0, 1.0, -1.0)
    g = 0.25 * 3.0 * c2          # (gamma + 1)/4 c2, gamma = 2
    for i in range(n):
        ip = (i + 1) % n
        sx = L if i == n - 1 else 0.0
        for j in range(n):
            jp = (j + 1) % n
            sy = L if j == n - 1 else 0.0
            C[0, 0], C[0, 1] = X[i, j, 0], X[i, j, 1]
            C[1, 0], C[1, 1] = X[ip, j, 0] + sx, X[ip, j, 1]
            C[2, 0], C[2, 1] = X[ip, jp, 0] + sx, X[ip, jp, 1] + sy
            C[3, 0], C[3, 1] = X[i, jp, 0], X[i, jp, 1] + sy
            for d in range(2):
                V[0, d], V[1, d], V[2, d], V[3, d] = u[i, j, d], u[ip, j, d], u[ip, jp, d], u[i, jp, d]
            A = 0.0
            for k in range(4):
                kn, kp = (k + 1) % 4, (k + 3) % 4
                A += C[k, 0] * C[kn, 1] - C[kn, 0] * C[k, 1]
                B[k, 0] = 0.5 * (C[kn, 1] - C[kp, 1])
                B[k, 1] = 0.5 * (C[kp, 0] - C[kn, 0])
            A *= 0.5
            rho = M[i, j] / A
            c = math.sqrt(2.0 * max(e[i, j], 0.0))
            P = rho * e[i, j]
            for k in range(4):
                f[k, i, j, 0] = P * B[k, 0]
                f[k, i, j, 1] = P * B[k, 1]
            cx = (((C[0, 0] + C[1, 0]) + C[2, 0]) + C[3, 0]) / 4.0
            cy = (((C[0, 1] + C[1, 1]) + C[2, 1]) + C[3, 1]) / 4.0
            for k in range(4):
                b = (k + 1) % 4
                dux, duy = V[b, 0] - V[k, 0], V[b, 1] - V[k, 1]
                ddx, ddy = C[b, 0] - C[k, 0], C[b, 1] - C[k, 1]
                dun = math.sqrt(dux * dux + duy * duy)
                if dux * ddx + duy * ddy < 0 and dun > 0:
                    qe = rho * (g * dun + math.sqrt(g * g * dun ** 2 + (c1 * c) ** 2)) * dun
                    mx, my = 0.5 * (C[k, 0] + C[b, 0]) - cx, 0.5 * (C[k, 1] + C[b, 1]) - cy
                    w = qe * math.sqrt(mx * mx + my * my) / dun
                    f[k, i, j, 0] += w * dux
                    f[k, i, j, 1] += w * duy
                    f[b, i, j, 0] -= w * dux
                    f[b, i, j, 1] -= w * duy
            if kappa > 0:
                hx = 0.0
                hy = 0.0
                for k in range(4):
                    hx += HG[k] * C[k, 0]
                    hy += HG[k] * C[k, 1]
                qx = 0.0
                qy = 0.0
                gam = np.empty(4)
                for k in range(4):
                    gam[k] = 0.25 * (HG[k] - (hx / A) * B[k, 0] - (hy / A) * B[k, 1])
                    qx += gam[k] * V[k, 0]
                    qy += gam[k] * V[k, 1]
                coef = 4.0 * kappa * rho * c * math.sqrt(abs(A))
                for k in range(4):
                    f[k, i, j, 0] -= coef * qx * gam[k]
                    f[k, i, j, 1] -= coef * qy * gam[k]
    return f
