"""ALE for the Lagrange solver: a Winslow rezone of the zones whose quality fails, and a conservative
second-order remap of the state onto the rezoned mesh (docs/methods/lagrange.md, "ALE").

Why (measured, docs/methods/lagrange.md): the pure Lagrangian mesh of this flow degenerates where
the gas from the four sides collides, along the periodic seams and at the box corners: zones become
slivers and darts (aspect ratios of thousands at 384^2 before the first minimum). The flow there is
fine; the mesh is not: the steps shrink with the zones, and the hourglass control's stiffness grows
with their distortion. ALE moves only the nodes of zones whose quality fails and carries the state
across by a remap that conserves what the Lagrangian step conserves.

Stages (the split of BookLeaf's and PENNANT's ALE: mesh status, mesh motion, flux volumes, advection):

* status: the zone's condition number kappa (``core.mesh.corner_quality``; 1 for a square,
  (r + 1/r)/2 for an r:1 rectangle, infinite for a re-entrant corner), computed by the force loop
  of every step; a zone with kappa above the threshold is flagged.
* motion (:func:`rezone`): the nodes of the flagged zones and of ``halo`` rings of zones around
  them take Gauss-Seidel sweeps of Winslow's equipotential smoothing (Winslow, J. Comput. Phys. 1,
  149, 1967). A node's move is kept only if the worst corner quality of its four zones stays at
  least the threshold's (1/kappa) or, where it is below already, does not drop (else half of it, a
  quarter, or none): the rezone never makes a zone flagged, nor a flagged one worse. Where no share
  of Winslow's move is kept, a compass search moves the node to raise that worst quality without
  shrinking the smallest of its zones (:func:`_climb`).
* flux volumes and advection (:func:`remap`): each edge's swept region (its old and new positions)
  is exactly the area its two zones exchange. Density and specific internal energy are
  reconstructed in each zone with a least-squares gradient limited by Barth and Jespersen; the
  donor zone's reconstruction at the swept region's centre gives the mass and energy in it. Node
  momentum moves through the dual mesh: the mass crossing each half of a zone's median line is a
  quarter of the sum of the zone's two opposite edge fluxes (BookLeaf's dual fluxes, which keep
  every node's mass a quarter of its four zones'), carrying the donor node's limited velocity.
  Mass, momentum and internal energy are conserved to round-off by construction. The kinetic
  energy the remapped momentum no longer holds (per node, the advected kinetic energy minus
  |p|^2 / 2m) goes into the internal energy of the node's four zones, a quarter each, so the total
  is conserved to round-off as well; the amount is reported.
* the remap is done in as many equal sub-moves as keep every zone's outflow within half its area
  (:func:`step`); a result with a zone of non-positive area, mass or energy is done again with half
  the move, up to four times, and otherwise dropped (the step stays Lagrangian).

Every loop visits only the nodes that move and the zones around them, and the remap's scratch arrays
are kept for the process (asv's ``AleEvent``: a 6 x 6 patch at 768^2 took 139 ms with fresh arrays,
13 ms with kept ones). What still grows with the mesh is copying the state and scanning it for the
nodes that moved: the same patch takes 0.5 ms at 96^2.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from expansion.core.mesh import Mesh

MAX_OUTFLOW = 0.5      # a sub-move may take at most this fraction of a zone's area from it
MAX_SUBCYCLES = 16     # a move that needs more sub-moves is shortened
_DI = np.array([1, -1, 0, 0])   # the four logical neighbours: +i, -i, +j, -j
_DJ = np.array([0, 0, 1, -1])
_CI = np.array([0, 1, 1, 0])    # a zone's corners, counter-clockwise
_CJ = np.array([0, 0, 1, 1])
JIT = dict(cache=True, error_model="numpy")   # no numba-level inlining: LLVM inlines the small helpers
# itself; forcing it (inline="always") doubled the ALE's compile time (24 -> 13 s on a fresh clone)
# for the same speed, and without fast-math the results are the same to the bit (measured)


@nb.njit(**JIT)
def _wrap(i, n):
    """(i mod n, the number of wraps) for -n <= i < 2n, without integer division."""
    if i < 0:
        return i + n, -1.0
    if i >= n:
        return i - n, 1.0
    return i, 0.0


@nb.njit(**JIT)
def _at(X, i, j, L):
    """Position of node (i, j) of the periodic mesh X (n, n, 2) for -n <= i, j < 2n: node
    (i mod n, j mod n) shifted by L for each wrap."""
    n = X.shape[0]
    ii, si = _wrap(i, n)
    jj, sj = _wrap(j, n)
    return X[ii, jj, 0] + L * si, X[ii, jj, 1] + L * sj


@nb.njit(**JIT)
def _corners(X, i, j, L):
    """Zone (i, j)'s corners (i, j), (i+1, j), (i+1, j+1), (i, j+1), counter-clockwise, unwrapped."""
    x0, y0 = _at(X, i, j, L)
    x1, y1 = _at(X, i + 1, j, L)
    x2, y2 = _at(X, i + 1, j + 1, L)
    x3, y3 = _at(X, i, j + 1, L)
    return x0, y0, x1, y1, x2, y2, x3, y3


@nb.njit(**JIT)
def _signed_q(ax, ay, bx, by):
    """A corner's quality 2 (a x b) / (|a|^2 + |b|^2) for its two edges a, b: 1/kappa where the corner
    is convex (1 for a right angle between equal edges), <= 0 where it is re-entrant or inverted."""
    s = ax * ax + ay * ay + bx * bx + by * by
    return 2.0 * (ax * by - ay * bx) / s if s > 0 else -1.0


@nb.njit(**JIT)
def _zone_q(Y, i, j, L):
    """The worst corner quality (:func:`_signed_q`) of zone (i, j) (any integers: wrapped)."""
    x0, y0, x1, y1, x2, y2, x3, y3 = _corners(Y, i, j, L)
    return min(_signed_q(x1 - x0, y1 - y0, x3 - x0, y3 - y0), _signed_q(x2 - x1, y2 - y1, x0 - x1, y0 - y1),
               _signed_q(x3 - x2, y3 - y2, x1 - x2, y1 - y2), _signed_q(x0 - x3, y0 - y3, x2 - x3, y2 - y3))


@nb.njit(**JIT)
def _zone_area(Y, i, j, L):
    """Zone (i, j)'s area (shoelace; any integers: wrapped)."""
    x0, y0, x1, y1, x2, y2, x3, y3 = _corners(Y, i, j, L)
    return 0.5 * ((x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1) + (x2 * y3 - x3 * y2) + (x3 * y0 - x0 * y3))


@nb.njit(**JIT)
def _node_area(Y, i, j, L):
    """The smallest area of the four zones around node (i, j)."""
    return min(_zone_area(Y, i, j, L), _zone_area(Y, i - 1, j, L), _zone_area(Y, i - 1, j - 1, L),
               _zone_area(Y, i, j - 1, L))


@nb.njit(**JIT)
def _node_q(Y, i, j, L):
    """The worst corner quality of the four zones around node (i, j)."""
    return min(_zone_q(Y, i, j, L), _zone_q(Y, i - 1, j, L), _zone_q(Y, i - 1, j - 1, L), _zone_q(Y, i, j - 1, L))


_SX = np.array([1.0, -1.0, 0.0, 0.0, 0.7071067811865476, -0.7071067811865476, 0.7071067811865476, -0.7071067811865476])
_SY = np.array([0.0, 0.0, 1.0, -1.0, 0.7071067811865476, 0.7071067811865476, -0.7071067811865476, -0.7071067811865476])
CLIMB_TRIES = 12   # candidate rounds of the fallback's compass search


@nb.njit(**JIT)
def _climb(Y, i, j, L, q0):
    """The fallback where Winslow's move would lower the node's worst corner quality: a compass search
    that raises it (Freitag & Plassmann's max-min smoothing, here by direct search). The node tries
    the eight compass moves of length h, a quarter of its shortest edge, and takes the best one that
    raises the worst quality of its four zones without shrinking the smallest of them (raising a
    quality by collapsing a zone would cut the time step); else h is halved. CLIMB_TRIES rounds leave
    node (i, j) of Y at the best position found (where it was, if none is better)."""
    x0, y0 = Y[i, j, 0], Y[i, j, 1]
    h = np.inf
    for k in range(4):
        x, y = _at(Y, i + _DI[k], j + _DJ[k], L)
        h = min(h, math.hypot(x - x0, y - y0))
    h *= 0.25
    best = q0
    a0 = _node_area(Y, i, j, L)
    for _ in range(CLIMB_TRIES):
        bx, by = x0, y0
        for d in range(8):
            Y[i, j, 0], Y[i, j, 1] = x0 + h * _SX[d], y0 + h * _SY[d]
            q = _node_q(Y, i, j, L)
            if q > best and _node_area(Y, i, j, L) >= a0:
                best, bx, by = q, Y[i, j, 0], Y[i, j, 1]
        if bx == x0 and by == y0:
            h *= 0.5
        x0, y0 = bx, by
    Y[i, j, 0], Y[i, j, 1] = x0, y0


@nb.njit(**JIT)
def _active_nodes(flagged, halo):
    """(k, 2) indices of the nodes to move: the corners of the flagged zones and of the ``halo`` rings
    of zones around them, in Gauss-Seidel (row-major) order."""
    n = flagged.shape[0]
    active = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            if flagged[i, j]:
                for di in range(-halo, halo + 2):
                    for dj in range(-halo, halo + 2):
                        active[(i + di) % n, (j + dj) % n] = True
    return np.argwhere(active)


@nb.njit(**JIT)
def rezone(X, L, flagged, sweeps, q_ok, halo):
    """The rezoned nodes (n, n, 2) and the number of nodes that moved: the nodes of the ``flagged``
    zones (n, n bool) and of ``halo`` rings of zones around them take ``sweeps`` Gauss-Seidel sweeps
    of Winslow smoothing,

        x <- [alpha (x_E + x_W) + gamma (x_N + x_S) - beta/2 (x_NE - x_NW - x_SE + x_SW)] / (2 (alpha + gamma)),
        alpha = |x_eta|^2, beta = x_xi . x_eta, gamma = |x_xi|^2 (centred differences),

    each move kept only if the worst corner quality of the node's four zones stays at least
    min(what it was, ``q_ok``) (else half the move, then a quarter; else :func:`_climb`); the other
    nodes stay where they are."""
    Y = X.copy()
    nodes = _active_nodes(flagged, halo)
    for _ in range(sweeps):
        for k in range(nodes.shape[0]):
            i, j = nodes[k, 0], nodes[k, 1]
            xe, ye = _at(Y, i + 1, j, L)
            xw, yw = _at(Y, i - 1, j, L)
            xn, yn = _at(Y, i, j + 1, L)
            xs, ys = _at(Y, i, j - 1, L)
            xne, yne = _at(Y, i + 1, j + 1, L)
            xnw, ynw = _at(Y, i - 1, j + 1, L)
            xse, yse = _at(Y, i + 1, j - 1, L)
            xsw, ysw = _at(Y, i - 1, j - 1, L)
            xxi, yxi = 0.5 * (xe - xw), 0.5 * (ye - yw)
            xet, yet = 0.5 * (xn - xs), 0.5 * (yn - ys)
            al = xet * xet + yet * yet
            be = xxi * xet + yxi * yet
            ga = xxi * xxi + yxi * yxi
            den = 2.0 * (al + ga)
            if not den > 0:
                continue
            x0, y0 = Y[i, j, 0], Y[i, j, 1]
            wx = (al * (xe + xw) + ga * (xn + xs) - 0.5 * be * (xne - xnw - xse + xsw)) / den - x0
            wy = (al * (ye + yw) + ga * (yn + ys) - 0.5 * be * (yne - ynw - yse + ysw)) / den - y0
            q0 = _node_q(Y, i, j, L)
            qok = min(q0, q_ok)
            f = 1.0
            kept = False
            for _try in range(3):
                Y[i, j, 0], Y[i, j, 1] = x0 + f * wx, y0 + f * wy
                if _node_q(Y, i, j, L) >= qok:
                    kept = True
                    break
                f *= 0.5
            if not kept:
                Y[i, j, 0], Y[i, j, 1] = x0, y0
                _climb(Y, i, j, L, q0)
    moved = 0
    for k in range(nodes.shape[0]):
        i, j = nodes[k, 0], nodes[k, 1]
        if Y[i, j, 0] != X[i, j, 0] or Y[i, j, 1] != X[i, j, 1]:
            moved += 1
    return Y, moved


# -- the remap ---------------------------------------------------------------------------------

@nb.njit(**JIT)
def _swept(px0, py0, qx0, qy0, qx1, qy1, px1, py1):
    """Signed area of the region an edge p -> q sweeps from (p0, q0) to (p1, q1) (the quadrilateral
    p0, q0, q1, p1) and that region's centre (the mean of its corners)."""
    a = 0.5 * ((px0 * qy0 - qx0 * py0) + (qx0 * qy1 - qx1 * qy0) + (qx1 * py1 - px1 * qy1) + (px1 * py0 - px0 * py1))
    return a, 0.25 * (px0 + qx0 + qx1 + px1), 0.25 * (py0 + qy0 + qy1 + py1)


@nb.njit(**JIT)
def _xface(X0, X1, i, j, L):
    """x-face (i, j), the edge node (i, j) -> node (i, j+1) between zones (i-1, j) and (i, j): the area
    zone (i, j) gains from zone (i-1, j), and the swept region's centre."""
    px0, py0 = _at(X0, i, j, L)
    qx0, qy0 = _at(X0, i, j + 1, L)
    px1, py1 = _at(X1, i, j, L)
    qx1, qy1 = _at(X1, i, j + 1, L)
    return _swept(px0, py0, qx0, qy0, qx1, qy1, px1, py1)


@nb.njit(**JIT)
def _yface(X0, X1, i, j, L):
    """y-face (i, j), the edge node (i, j) -> node (i+1, j) between zones (i, j-1) and (i, j): the area
    zone (i, j) gains from zone (i, j-1) (minus the swept area: the zone lies left of the edge), and
    the swept region's centre."""
    px0, py0 = _at(X0, i, j, L)
    qx0, qy0 = _at(X0, i + 1, j, L)
    px1, py1 = _at(X1, i, j, L)
    qx1, qy1 = _at(X1, i + 1, j, L)
    a, sx, sy = _swept(px0, py0, qx0, qy0, qx1, qy1, px1, py1)
    return -a, sx, sy


@nb.njit(**JIT)
def _touched(X0, X1):
    """The zones with a corner that moves, as a mask (n, n) and a list (k, 2), and the moved nodes' mask."""
    n = X0.shape[0]
    moved = np.zeros((n, n), dtype=np.bool_)
    zones = np.zeros((n, n), dtype=np.bool_)
    for i in range(n):
        for j in range(n):
            if X0[i, j, 0] != X1[i, j, 0] or X0[i, j, 1] != X1[i, j, 1]:
                moved[i, j] = True
                im, jm = (i - 1) % n, (j - 1) % n
                zones[i, j] = zones[im, j] = zones[im, jm] = zones[i, jm] = True
    return zones, np.argwhere(zones), moved


@nb.njit(**JIT)
def outflow_fraction(X0, X1, L):
    """The largest fraction of its area a zone gives its neighbours when the mesh moves from X0 to X1
    (the swept areas of its edges that leave it, over its area on X0)."""
    n = X0.shape[0]
    _, zl, _ = _touched(X0, X1)
    worst = 0.0
    for k in range(zl.shape[0]):
        i, j = zl[k, 0], zl[k, 1]
        A = _zone_area(X0, i, j, L)
        out = max(-_xface(X0, X1, i, j, L)[0], 0.0) + max(_xface(X0, X1, i + 1, j, L)[0], 0.0) \
            + max(-_yface(X0, X1, i, j, L)[0], 0.0) + max(_yface(X0, X1, i, j + 1, L)[0], 0.0)
        worst = max(worst, out / A if A > 0 else np.inf)
    return worst


@nb.njit(**JIT)
def _geometry(X, L, i, j):
    """Area and area centroid of zone (i, j) (polygon formulas)."""
    x0, y0, x1, y1, x2, y2, x3, y3 = _corners(X, i, j, L)
    c01, c12, c23, c30 = x0 * y1 - x1 * y0, x1 * y2 - x2 * y1, x2 * y3 - x3 * y2, x3 * y0 - x0 * y3
    a = 0.5 * (c01 + c12 + c23 + c30)
    cx = ((x0 + x1) * c01 + (x1 + x2) * c12 + (x2 + x3) * c23 + (x3 + x0) * c30) / (6.0 * a)
    cy = ((y0 + y1) * c01 + (y1 + y2) * c12 + (y2 + y3) * c23 + (y3 + y0) * c30) / (6.0 * a)
    return a, cx, cy


@nb.njit(**JIT)
def _limited_gradient(f, C, L, X, i, j, at_nodes):
    """Least-squares gradient of the field f (n, n) at point (i, j) of C (n, n, 2) from its four
    logical neighbours, scaled by Barth and Jespersen's limiter so that f + g . (x - c) stays within
    f's range over the point and its neighbours at the zone's four corners (nodes X), or
    (``at_nodes``: f a node field, C = X) halfway to each of the node's four neighbours."""
    n = f.shape[0]
    cx, cy = _at(C, i, j, L)
    fi = f[i % n, j % n]
    fmin = fmax = fi
    sxx = syy = sxy = sxf = syf = 0.0
    for k in range(4):
        x, y = _at(C, i + _DI[k], j + _DJ[k], L)
        v = f[(i + _DI[k]) % n, (j + _DJ[k]) % n]
        dx, dy, df = x - cx, y - cy, v - fi
        fmin, fmax = min(fmin, v), max(fmax, v)
        sxx += dx * dx
        syy += dy * dy
        sxy += dx * dy
        sxf += dx * df
        syf += dy * df
    det = sxx * syy - sxy * sxy
    if not det > 1e-14 * (sxx * syy + 1e-300):
        return 0.0, 0.0
    gx = (syy * sxf - sxy * syf) / det
    gy = (sxx * syf - sxy * sxf) / det
    phi = 1.0
    for k in range(4):
        if at_nodes:
            x, y = _at(X, i + _DI[k], j + _DJ[k], L)
            x, y = 0.5 * (x + cx), 0.5 * (y + cy)
        else:
            x, y = _at(X, i + _CI[k], j + _CJ[k], L)
        d = gx * (x - cx) + gy * (y - cy)
        if d > 0:
            phi = min(phi, (fmax - fi) / d)
        elif d < 0:
            phi = min(phi, (fmin - fi) / d)
    return phi * gx, phi * gy


def remap(X0, X1, L, M, e, u, order):
    """The state on mesh X0 (n, n, 2) carried to mesh X1: zone masses M, specific internal energies
    e (n, n), node velocities u (n, n, 2) -> (M1, e1, u1, mass moved, kinetic energy turned into
    heat, smallest new area of a zone that changed). ``order`` 2: limited linear reconstructions;
    1: donor cell. The scheme is the module docstring's; the fluxes of x-face (i, j) (node (i, j) to
    (i, j+1)) and y-face (i, j) (node (i, j) to (i+1, j)) are what zone (i, j) gains from zone (i-1, j)
    and from zone (i, j-1): A1 - A0 = VX[i, j] - VX[i+1, j] + VY[i, j] - VY[i, j+1] exactly.

    Its scratch arrays (n, n) are the process's, one set per mesh size (:func:`_scratch`), and a call
    resets only the entries it uses (at 768^2, a fresh set of them cost more than the remap itself,
    most of it in page faults)."""
    return _remap(X0, X1, L, M, e, u, order, *_scratch(M.shape[0]))


_SCRATCH = {}


def _scratch(n):
    """The remap's scratch arrays for an n x n mesh, allocated once per process and size."""
    if n not in _SCRATCH:
        _SCRATCH[n] = (np.zeros((n, n)), np.zeros((n, n, 2)), np.zeros((n, n), dtype=np.bool_), np.zeros((n, n)),
                       np.zeros((n, n, 4)), np.zeros((4, n, n)), np.zeros((n, n, 2)), np.zeros((n, n)),
                       np.zeros((n, n, 4)), np.zeros((n, n)), np.zeros((n, n), dtype=np.bool_))
    return _SCRATCH[n]


@nb.njit(**JIT)
def _remap(X0, X1, L, M, e, u, order, A, C, need, rho, G, F, P, Kadv, Gu, dKn, nmask):
    """:func:`remap` with its scratch arrays: A, C, need, rho (zone geometry and density), G (zone
    gradients), F (the faces' fluxes MX, MY, EX, EY), P, Kadv, Gu, dKn (node momentum, advected kinetic
    energy, velocity gradients, heat), nmask (the nodes in play). Only the entries of the touched
    zones, their neighbours and their corners are read; they are reset first."""
    n = M.shape[0]
    zmask, zl, moved = _touched(X0, X1)
    nz = zl.shape[0]
    M1, e1, u1 = M.copy(), e.copy(), u.copy()
    if nz == 0:
        return M1, e1, u1, 0.0, 0.0, np.inf
    # reset the entries in play: the touched zones and their neighbours (geometry, fluxes), their corners (nodes)
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        for d in range(5):
            a, b = (i + _DI[d]) % n if d < 4 else i, (j + _DJ[d]) % n if d < 4 else j
            need[a, b] = False
            A[a, b] = C[a, b, 0] = C[a, b, 1] = rho[a, b] = 0.0
            for c in range(4):
                G[a, b, c] = F[c, a, b] = 0.0
        for c in range(4):
            a, b = (i + _CI[c]) % n, (j + _CJ[c]) % n
            nmask[a, b] = False
            P[a, b, 0] = P[a, b, 1] = Kadv[a, b] = dKn[a, b] = 0.0
            for d in range(4):
                Gu[a, b, d] = 0.0
    # zone geometry and reconstructions where needed: the touched zones (the only donors) and their neighbours
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        for d in range(5):
            a, b = (i + _DI[d]) % n if d < 4 else i, (j + _DJ[d]) % n if d < 4 else j
            if not need[a, b]:
                need[a, b] = True
                A[a, b], C[a, b, 0], C[a, b, 1] = _geometry(X0, L, a, b)
                rho[a, b] = M[a, b] / A[a, b]
    # G: zone gradients of rho (0, 1) and e (2, 3)
    if order == 2:
        for k in range(nz):
            i, j = zl[k, 0], zl[k, 1]
            G[i, j, 0], G[i, j, 1] = _limited_gradient(rho, C, L, X0, i, j, False)
            G[i, j, 2], G[i, j, 3] = _limited_gradient(e, C, L, X0, i, j, False)
    # face fluxes: a face moves iff one of its nodes does; both its zones are touched
    MX, MY, EX, EY = F[0], F[1], F[2], F[3]
    mass = 0.0
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        if moved[i, j] or moved[i, (j + 1) % n]:
            v, sx, sy = _xface(X0, X1, i, j, L)
            MX[i, j], EX[i, j] = _flux(v, sx, sy, i - 1 if v > 0 else i, j, rho, e, G, C, L)
            mass += abs(MX[i, j])
        if moved[i, j] or moved[(i + 1) % n, j]:
            v, sx, sy = _yface(X0, X1, i, j, L)
            MY[i, j], EY[i, j] = _flux(v, sx, sy, i, j - 1 if v > 0 else j, rho, e, G, C, L)
            mass += abs(MY[i, j])
    # (a face whose two zones are touched but whose own index zone is not: impossible, the index zone holds it)
    amin = np.inf
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        ip, jp = (i + 1) % n, (j + 1) % n
        M1[i, j] = M[i, j] + (MX[i, j] - MX[ip, j]) + (MY[i, j] - MY[i, jp])
        e1[i, j] = M[i, j] * e[i, j] + (EX[i, j] - EX[ip, j]) + (EY[i, j] - EY[i, jp])   # M e, for now
        amin = min(amin, _zone_area(X1, i, j, L))
    # node momentum and kinetic energy through the dual mesh, on the corners of the touched zones
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        for c in range(4):
            nmask[(i + _CI[c]) % n, (j + _CJ[c]) % n] = True
    nl = np.argwhere(nmask)
    for k in range(nl.shape[0]):     # the mask is scanned whole: leave it clear for the next call
        nmask[nl[k, 0], nl[k, 1]] = False
    # Gu: node gradients of u (0, 1) and v (2, 3)
    for k in range(nl.shape[0]):
        i, j = nl[k, 0], nl[k, 1]
        m0 = _node_mass_at(M, i, j)
        P[i, j, 0], P[i, j, 1] = m0 * u[i, j, 0], m0 * u[i, j, 1]
        Kadv[i, j] = 0.5 * m0 * (u[i, j, 0] ** 2 + u[i, j, 1] ** 2)
        if order == 2:
            Gu[i, j, 0], Gu[i, j, 1] = _limited_gradient(u[:, :, 0], X0, L, X0, i, j, True)
            Gu[i, j, 2], Gu[i, j, 3] = _limited_gradient(u[:, :, 1], X0, L, X0, i, j, True)
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        ip, jp = i + 1, j + 1
        cx, cy = _at(C, i, j, L)
        dxf = 0.25 * (MX[i, j] + MX[ip % n, j])    # across each of the zone's two x-half-medians
        dyf = 0.25 * (MY[i, j] + MY[i, jp % n])    # across each of its two y-half-medians
        bx, by = _mid(X0, i, j, ip, j, L)          # x-dual, lower half: node (i, j) -> (i+1, j)
        _dual(dxf, i, j, ip, j, 0.5 * (cx + bx), 0.5 * (cy + by), u, Gu, X0, L, P, Kadv)
        bx, by = _mid(X0, i, jp, ip, jp, L)        # upper half: (i, j+1) -> (i+1, j+1)
        _dual(dxf, i, jp, ip, jp, 0.5 * (cx + bx), 0.5 * (cy + by), u, Gu, X0, L, P, Kadv)
        bx, by = _mid(X0, i, j, i, jp, L)          # y-dual, left half: (i, j) -> (i, j+1)
        _dual(dyf, i, j, i, jp, 0.5 * (cx + bx), 0.5 * (cy + by), u, Gu, X0, L, P, Kadv)
        bx, by = _mid(X0, ip, j, ip, jp, L)        # right half: (i+1, j) -> (i+1, j+1)
        _dual(dyf, ip, j, ip, jp, 0.5 * (cx + bx), 0.5 * (cy + by), u, Gu, X0, L, P, Kadv)
    dK = 0.0
    for k in range(nl.shape[0]):
        i, j = nl[k, 0], nl[k, 1]
        m1 = _node_mass_at(M1, i, j)
        u1[i, j, 0], u1[i, j, 1] = P[i, j, 0] / m1, P[i, j, 1] / m1
        dKn[i, j] = Kadv[i, j] - 0.5 * (P[i, j, 0] ** 2 + P[i, j, 1] ** 2) / m1
        dK += dKn[i, j]
    for k in range(nz):
        i, j = zl[k, 0], zl[k, 1]
        ip, jp = (i + 1) % n, (j + 1) % n
        heat = 0.25 * ((dKn[i, j] + dKn[ip, j]) + (dKn[ip, jp] + dKn[i, jp]))
        e1[i, j] = (e1[i, j] + heat) / M1[i, j]
    # a zone that is not touched but has a touched corner node gets that node's heat share too
    for k in range(nl.shape[0]):
        i, j = nl[k, 0], nl[k, 1]
        for a, b in ((i, j), (i - 1, j), (i - 1, j - 1), (i, j - 1)):
            a, b = a % n, b % n
            if not zmask[a, b]:
                e1[a, b] += 0.25 * dKn[i, j] / M1[a, b]
    return M1, e1, u1, 0.5 * mass, dK, amin


@nb.njit(**JIT)
def _flux(v, sx, sy, i, j, rho, e, G, C, L):
    """(mass, internal energy) in a swept region of area v (signed) centred at (sx, sy), from donor
    zone (i, j)'s reconstructions (its indices may wrap)."""
    n = rho.shape[0]
    ii, jj = i % n, j % n
    cx, cy = _at(C, i, j, L)
    r = rho[ii, jj] + G[ii, jj, 0] * (sx - cx) + G[ii, jj, 1] * (sy - cy)
    s = e[ii, jj] + G[ii, jj, 2] * (sx - cx) + G[ii, jj, 3] * (sy - cy)
    m = r * v
    return m, m * s


@nb.njit(**JIT)
def _mid(X, i1, j1, i2, j2, L):
    x1, y1 = _at(X, i1, j1, L)
    x2, y2 = _at(X, i2, j2, L)
    return 0.5 * (x1 + x2), 0.5 * (y1 + y2)


@nb.njit(**JIT)
def _dual(D, ia, ja, ib, jb, fx, fy, u, Gu, X, L, P, Kadv):
    """Mass D from node a to node b across a half-median at (fx, fy) (negative: from b to a): the
    donor's limited velocity there carries momentum and kinetic energy."""
    n = u.shape[0]
    i, j = (ia, ja) if D >= 0 else (ib, jb)
    ii, jj = i % n, j % n
    x, y = _at(X, i, j, L)
    uf = u[ii, jj, 0] + Gu[ii, jj, 0] * (fx - x) + Gu[ii, jj, 1] * (fy - y)
    vf = u[ii, jj, 1] + Gu[ii, jj, 2] * (fx - x) + Gu[ii, jj, 3] * (fy - y)
    a0, a1, b0, b1 = ia % n, ja % n, ib % n, jb % n
    P[a0, a1, 0] -= D * uf
    P[a0, a1, 1] -= D * vf
    P[b0, b1, 0] += D * uf
    P[b0, b1, 1] += D * vf
    k = 0.5 * D * (uf * uf + vf * vf)
    Kadv[a0, a1] -= k
    Kadv[b0, b1] += k


@nb.njit(**JIT)
def _node_mass_at(M, i, j):
    """A node's mass: a quarter of each of its four zones, summed in :func:`node_mass`'s order."""
    n = M.shape[0]
    im, jm = (i - 1) % n, (j - 1) % n
    return 0.25 * M[i, j] + 0.25 * M[im, j] + 0.25 * M[im, jm] + 0.25 * M[i, jm]


def node_mass(M: np.ndarray) -> np.ndarray:
    """Node masses (n, n) from zone masses M (n, n): the mesh's own gather of a quarter of each zone."""
    n = M.shape[0]
    return Mesh.gather(np.broadcast_to(0.25 * M[None, ..., None], (4, n, n, 1)))[..., 0]


def step(X, u, e, M, L, flagged, sweeps, order, kappa, halo):
    """One ALE event on the ``flagged`` zones (n, n bool; condition number above ``kappa``): rezone
    (:func:`rezone`, ``sweeps`` over them and ``halo`` rings; a move may lower a zone's quality down
    to 1/``kappa``, no further), then remap (``order``) in as many equal
    sub-moves as keep every zone's outflow within MAX_OUTFLOW of its area (at most MAX_SUBCYCLES; a
    larger move is shortened). Returns None (no node moved, or no remap kept every zone's area,
    mass and energy positive) or dict(X, u, e, M, moved (nodes), mass (moved between zones), dK
    (kinetic energy turned into heat), subcycles)."""
    target, moved = rezone(X, L, flagged, sweeps, 1.0 / kappa, halo)
    if moved == 0:
        return None
    return move(X, u, e, M, L, target, order, moved)


def move(X, u, e, M, L, target, order=2, moved=None):
    """The state carried from mesh X to ``target`` by the remap, in as many equal sub-moves as keep
    every zone's outflow within MAX_OUTFLOW of its area (at most MAX_SUBCYCLES; a larger move is
    shortened); a move whose remap leaves a zone of non-positive area, mass or energy is halved, up
    to four times. The rezone of :func:`step`, and the Eulerian rezone (``target`` the initial mesh).
    Returns None (no remap kept every zone positive) or dict(X, u, e, M, mass, dK, moved, subcycles)."""
    D = target - X
    k = max(1, math.ceil(outflow_fraction(X, target, L) / MAX_OUTFLOW))
    if k > MAX_SUBCYCLES:
        D *= MAX_SUBCYCLES / k
        k = MAX_SUBCYCLES
    for _ in range(5):
        got = _subcycled(X, u, e, M, L, D, k, order)
        if got is not None:
            return dict(zip(("X", "u", "e", "M", "mass", "dK"), got), moved=moved, subcycles=k)
        D = 0.5 * D
    return None


def _subcycled(X, u, e, M, L, D, k, order):
    """The remap of the move X -> X + D in k equal sub-moves; None if a sub-mesh has a zone of
    non-positive area or a remap leaves a zone with non-positive mass or energy."""
    mass = dK = 0.0
    Xa = X
    for s in range(1, k + 1):
        Xb = X + (s / k) * D
        M, e, u, dm, dk, amin = remap(Xa, Xb, L, M, e, u, order)
        if not (amin > 0 and np.all(M > 0) and np.all(e > 0)):
            return None
        mass, dK, Xa = mass + dm, dK + dk, Xb
    return Xa, u, e, M, mass, dK


def warm(n: int = 8) -> None:
    """Compile the rezone and the remap (``expansion warmup``): one event on a tiny periodic mesh with
    a displaced node, with the argument types of the solver's calls, so the cache holds the very
    signatures a run needs."""
    q = np.arange(n) - n / 2.0
    X = np.stack(np.meshgrid(q, q, indexing="ij"), axis=-1)
    X[n // 2, n // 2] += 0.3
    flagged = np.zeros((n, n), dtype=np.bool_)
    flagged[n // 2 - 1:n // 2 + 1, n // 2 - 1:n // 2 + 1] = True
    step(X, np.zeros((n, n, 2)), np.full((n, n), 0.5), np.ones((n, n)), float(n), flagged, 2, 2, 20.0, 1)
