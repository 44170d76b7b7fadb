"""The periodic quadrilateral mesh: connectivity, areas, area gradients and the Flanagan-Belytschko
hourglass vectors. The Lagrange solver moves it; the drawings show it (so it lives in core).

Zone (i, j) has corners 1..4 = nodes (i, j), (i+1, j), (i+1, j+1), (i, j+1), counter-clockwise;
arrays of corner values have shape (4, n, n, d).
"""
from __future__ import annotations

import numpy as np


class Mesh:
    """Periodic connectivity by rolls: corner k of zone (i, j) and its node."""

    def __init__(self, n: int, L: float):
        self.n, self.L = n, L

    def corners(self, X):
        """Positions of corners 1..4 of every zone, unwrapped across the periodic seam.
        X: (n, n, 2) -> (4, n, n, 2)."""
        L = self.L
        c2 = np.roll(X, -1, axis=0)
        c2[-1, :, 0] += L
        c4 = np.roll(X, -1, axis=1)
        c4[:, -1, 1] += L
        c3 = np.roll(c2, -1, axis=1)
        c3[:, -1, 1] += L
        return np.stack([X, c2, c3, c4])

    @staticmethod
    def corner_values(u):
        """Node values at corners 1..4 of every zone. (n, n, d) -> (4, n, n, d)."""
        u2 = np.roll(u, -1, axis=0)
        return np.stack([u, u2, np.roll(u2, -1, axis=1), np.roll(u, -1, axis=1)])

    @staticmethod
    def gather(f):
        """Sum corner values (4, n, n, d) onto their nodes (n, n, d)."""
        return (f[0] + np.roll(f[1], 1, axis=0) + np.roll(np.roll(f[2], 1, axis=0), 1, axis=1)
                + np.roll(f[3], 1, axis=1))


def area_and_gradient(C):
    """Zone areas A (n, n) and dA/dx at each corner, B (4, n, n, 2), for corners C (4, n, n, 2).

    Shoelace: A = sum_k (x_k y_{k+1} - x_{k+1} y_k)/2, so
    dA/dx_k = (y_{k+1} - y_{k-1})/2, dA/dy_k = (x_{k-1} - x_{k+1})/2.
    """
    nxt = np.roll(C, -1, axis=0)
    prv = np.roll(C, 1, axis=0)
    A = 0.5 * np.sum(C[..., 0] * nxt[..., 1] - nxt[..., 0] * C[..., 1], axis=0)
    B = np.stack([0.5 * (nxt[..., 1] - prv[..., 1]), 0.5 * (prv[..., 0] - nxt[..., 0])], axis=-1)
    return A, B


HG = np.array([1.0, -1.0, 1.0, -1.0])  # the hourglass pattern over corners 1..4


def hourglass_vectors(C, A, B):
    """Flanagan & Belytschko's (1981) hourglass base vectors gamma (4, n, n) of every zone:
    gamma = (h - (h . x) b_x / A - (h . y) b_y / A) / 4 with h = (1, -1, 1, -1) over the corners,
    b = dA/dx (B), x, y the corner coordinates (C). gamma . u vanishes for every linear velocity
    field u = a + G x on any quadrilateral and not for the hourglass pattern h."""
    hx = np.tensordot(HG, C[..., 0], axes=1)
    hy = np.tensordot(HG, C[..., 1], axes=1)
    return 0.25 * (HG[:, None, None] - (hx / A)[None] * B[..., 0] - (hy / A)[None] * B[..., 1])


def corner_quality(C):
    """Per zone, kappa (n, n): the largest condition number (|a|^2 + |b|^2) / (2 a x b) of its four
    corners (a, b the corner's two edges; Knupp's quadrilateral condition number: 1 for a square,
    (r + 1/r)/2 for an r:1 rectangle, infinite where a corner is re-entrant or the zone inverted);
    jac (n, n): the smallest corner Jacobian a x b over the zone's area (1 for a parallelogram,
    <= 0 where a corner is re-entrant). C: corners (4, n, n, 2)."""
    A, _ = area_and_gradient(C)
    kappa = np.zeros(A.shape)
    jac = np.full(A.shape, np.inf)
    for k in range(4):
        a = C[(k + 1) % 4] - C[k]
        b = C[(k - 1) % 4] - C[k]
        J = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            kk = np.where(J > 0, (np.sum(a * a, axis=-1) + np.sum(b * b, axis=-1)) / (2.0 * J), np.inf)
        kappa = np.maximum(kappa, kk)
        jac = np.minimum(jac, J / A)
    return np.where(A > 0, kappa, np.inf), np.where(A > 0, jac, -np.inf)
