"""A minimal compiled Lucy pair-force loop, the particle throughput baseline.

Not used by a method: the smallest numba loop doing the work of a SPAM step,
to show what this machine can do per pair. Tests check it against a direct
O(N^2) sum of the analytic Lucy forces.

* :func:`lucy_md` - SPAM as pair MD: a linked-cell list rebuilt every step,
  Lucy pair forces F_ij = 12 w0/h^2 (1 - r/h)^2 (x_i - x_j) over the half
  stencil (Newton's third law), velocity Verlet. :func:`lucy_forces_parallel`
  is the full-stencil variant over ``prange`` (twice the pairs, no write races).

The grid methods' baselines are their own compiled kernels
(:mod:`expansion.methods.compiled`): the throughput report sets a grid
solver's whole step beside those kernels alone, and beside the NumPy form of
the same arithmetic.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from expansion.core.kernels import cells

# -- SPAM: Lucy pair forces over a cell list ------------------------------------------------


@nb.njit(cache=True, inline="always")
def _separation(x, i, j, L):
    """x_i - x_j by the minimum image, and its square length."""
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    dx -= L * np.rint(dx / L)
    dy -= L * np.rint(dy / L)
    return dx, dy, dx * dx + dy * dy


@nb.njit(cache=True)
def _pair(x, i, j, L, h, coef, f):
    dx, dy, r2 = _separation(x, i, j, L)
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

    Half stencil: a cell with itself (later particles only) and with 4 of its 8 neighbours,
    over the project's linked cells (``kernels.cells``, side >= h), which must be at least 3
    per side for the stencil to visit each pair once.
    """
    nc, head, nxt, _, _ = cells(x, L, h)
    if nc < 3:
        raise ValueError("the box must be at least 3 h wide")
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
    """As :func:`lucy_forces`, each particle summing its own force over all 9 cells (prange).
    """
    nc, head, nxt, cx, cy = cells(x, L, h)
    if nc < 3:
        raise ValueError("the box must be at least 3 h wide")
    coef = 12.0 * (5.0 / (math.pi * h * h)) / (h * h)
    N = x.shape[0]
    for i in nb.prange(N):
        fx = 0.0
        fy = 0.0
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                j = head[((cx[i] + ox) % nc) * nc + (cy[i] + oy) % nc]
                while j >= 0:
                    if j != i:
                        dx, dy, r2 = _separation(x, i, j, L)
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
    """``steps`` velocity-Verlet steps of unit-mass Lucy pair MD; returns (x, v) (copies).
    The box must be at least 3 h wide."""
    if L < 3 * h:
        raise ValueError(f"the baseline's half stencil needs a box of at least 3 h = {3 * h:g}, got L = {L:g}")
    return _verlet(np.array(x, float), np.array(v, float), float(L), float(h), float(dt), int(steps), parallel)
