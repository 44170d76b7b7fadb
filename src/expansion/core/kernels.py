"""Lucy's weight function and the compiled pair loops shared by all particle code.

Lucy's weight function in two dimensions (docs/physics.md section 3)::

    w(r) = (5 / (pi h^2)) (1 + 3 r/h) (1 - r/h)^3,   r < h;   0 otherwise
         = (5 / (pi h^2)) (1 - 6 x^2 + 8 x^3 - 3 x^4),  x = r/h

normalised so that the integral of w over the plane is 1;
dw/dr = -(60 / (pi h^3)) x (1 - x)^2.

Everything here is a pure function of arrays. Periodic boxes are squares of
side L centred on the origin; distances use the minimum image, so L >= 2 h is
required (checked).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np


def lucy_w(r, h: float):
    """Lucy's w(r) for an array (or scalar) of distances r >= 0."""
    x = np.asarray(r, dtype=float) / h
    return np.where(x < 1.0, lucy_norm(h) * (1.0 + 3.0 * x) * (1.0 - x) ** 3, 0.0)


def lucy_dwdr(r, h: float):
    """dw/dr = -12 (5 / (pi h^2)) (r/h^2) (1 - r/h)^2 for r < h, else 0."""
    x = np.asarray(r, dtype=float) / h
    return np.where(x < 1.0, -12.0 * lucy_norm(h) / h * x * (1.0 - x) ** 2, 0.0)


@nb.njit(cache=True, inline="always")
def lucy_norm(h):
    """5 / (pi h^2): Lucy's w(0), the normalisation of w in two dimensions. The one place it is written."""
    return 5.0 / (math.pi * h * h)


@nb.njit(cache=True, inline="always")
def lucy_w_q(q, norm):
    """w at q = r/h < 1, given norm = lucy_norm(h): norm (1 + 3q)(1 - q)^3. Callers test q < 1."""
    u = 1.0 - q
    return norm * (1.0 + 3.0 * q) * u * u * u


def _check_box(L: float, h: float) -> None:
    if L < 2.0 * h:
        raise ValueError(f"box side L = {L:g} must be at least 2 h = {2 * h:g} for the minimum image")


@nb.njit(cache=True, inline="always")
def _w(r, h):
    q = r / h
    return lucy_w_q(q, lucy_norm(h)) if q < 1.0 else 0.0


@nb.njit(cache=True)
def cells(x, L, rc):
    """Linked cells of side >= rc: (nc, head, nxt, cx, cy)."""
    N = x.shape[0]
    nc = max(1, int(L // rc))
    cs = L / nc
    head = -np.ones(nc * nc, np.int64)
    nxt = -np.ones(N, np.int64)
    cx = np.empty(N, np.int64)
    cy = np.empty(N, np.int64)
    for i in range(N):
        a = int((x[i, 0] + 0.5 * L) // cs) % nc
        b = int((x[i, 1] + 0.5 * L) // cs) % nc
        cx[i] = a
        cy[i] = b
        nxt[i] = head[a * nc + b]
        head[a * nc + b] = i
    return nc, head, nxt, cx, cy


@nb.njit(cache=True)
def _pair_sweep(x, L, rc, nc, head, nxt, cx, cy, fill, I, J, DX, DY, R):
    """Visit pairs i < j with r < rc in the 9 cells around i's; count, or fill."""
    rc2 = rc * rc
    span = min(3, nc)  # a box of fewer than 3 cells has fewer distinct neighbours
    count = 0
    for i in range(x.shape[0]):
        for da in range(span):
            a = (cx[i] + da - 1) % nc
            for db in range(span):
                b = (cy[i] + db - 1) % nc
                j = head[a * nc + b]
                while j >= 0:
                    if j > i:
                        dx = x[i, 0] - x[j, 0]
                        dy = x[i, 1] - x[j, 1]
                        dx -= L * np.rint(dx / L)
                        dy -= L * np.rint(dy / L)
                        r2 = dx * dx + dy * dy
                        if r2 < rc2:
                            if fill:
                                I[count] = i
                                J[count] = j
                                DX[count] = dx
                                DY[count] = dy
                                R[count] = math.sqrt(r2)
                            count += 1
                    j = nxt[j]
    return count


@nb.njit(cache=True)
def _pair_list(x, L, rc):
    nc, head, nxt, cx, cy = cells(x, L, rc)
    e_i = np.empty(0, np.int64)
    e_f = np.empty(0)
    P = _pair_sweep(x, L, rc, nc, head, nxt, cx, cy, False, e_i, e_i, e_f, e_f, e_f)
    I = np.empty(P, np.int64)
    J = np.empty(P, np.int64)
    DX = np.empty(P)
    DY = np.empty(P)
    R = np.empty(P)
    _pair_sweep(x, L, rc, nc, head, nxt, cx, cy, True, I, J, DX, DY, R)
    return I, J, DX, DY, R


def pair_list(x: np.ndarray, L: float, h: float):
    """Neighbour pairs within h in a periodic square box.

    Parameters
    ----------
    x : (N, 2) float array of positions in [-L/2, L/2) (wrapped here anyway).
    L, h : box side and cut-off.

    Returns
    -------
    i, j : (P,) int arrays, i < j;  dx, dy : (P,) x_i - x_j (minimum image);
    r : (P,) distances, all < h.
    """
    _check_box(L, h)
    x = np.ascontiguousarray(x[:, :2], dtype=float)
    x = (x + 0.5 * L) % L - 0.5 * L
    return _pair_list(x, float(L), float(h))


@nb.njit(cache=True)
def _density(N, i, j, r, h, m):
    rho = np.full(N, m * _w(0.0, h))
    for p in range(i.shape[0]):
        wij = m * _w(r[p], h)
        rho[i[p]] += wij
        rho[j[p]] += wij
    return rho


def summation_density(x: np.ndarray, L: float, h: float, m: float = 1.0, pairs=None) -> np.ndarray:
    """rho_i = m sum_j w(r_ij), the self term included (docs/physics.md 3). Shape (N,)."""
    if pairs is None:
        pairs = pair_list(x, L, h)
    i, j, _, _, r = pairs
    return _density(x.shape[0], i, j, r, float(h), float(m))


@nb.njit(cache=True, parallel=True)
def _deposit(x, q, L, ng, h, m, nt):
    """rho and the densities of q's columns (1 + k, ng, ng) at the cell centres: each particle adds
    m w and m w q_c to the cells within h of it (q = v gives rho, px, py). Positions (N, 2) and q
    (N, k), C-contiguous float64 (one compiled signature for every k: :func:`grid_fields`,
    :func:`grid_moments`); the positions are wrapped into the box here. nt threads each deposit a
    block of particles into their own grids, summed at the end (no two threads write one cell; with
    nt = 1 the sums run over the particles in order).

    The inner loop runs along a row of cells (contiguous in memory) with the squared distances of
    the row's cells to the particle known in advance, and takes the square root only inside h:
    3.6 times the speed of the plain double loop on one thread here, 6 times on two (measured).
    """
    dg = L / ng
    inv = 1.0 / dg
    h2, ih, norm = h * h, 1.0 / h, m * lucy_norm(h)
    reach = int(math.ceil(h * inv)) + 1
    nq = q.shape[1]
    acc = np.zeros((nt, 1 + nq, ng, ng))
    N = x.shape[0]
    for t in nb.prange(nt):
        dy2 = np.empty(2 * reach + 1)
        iby = np.empty(2 * reach + 1, np.int64)
        for p in range(t * N // nt, (t + 1) * N // nt):
            px_, py_ = x[p, 0] + 0.5 * L, x[p, 1] + 0.5 * L
            px_ -= L * math.floor(px_ / L)
            py_ -= L * math.floor(py_ / L)
            fx = px_ * inv - 0.5          # in cell units, cell centres at integers
            fy = py_ * inv - 0.5
            a0, b0 = int(math.floor(fx)) - reach + 1, int(math.floor(fy)) - reach + 1
            nb_ = 0
            for b in range(b0, b0 + 2 * reach):
                d = (fy - b) * dg
                if d * d < h2:
                    dy2[nb_] = d * d
                    iby[nb_] = b % ng
                    nb_ += 1
            qp = q[p]
            q0, q1 = qp[0], qp[1 % nq]     # the velocity's two components in K's deposit (nq = 2), spelled
            for a in range(a0, a0 + 2 * reach):   # out there: a loop over two columns cost it a third
                d = (fx - a) * dg
                dx2 = d * d
                if dx2 >= h2:
                    continue
                row = acc[t, :, a % ng]
                for k in range(nb_):
                    r2 = dx2 + dy2[k]
                    if r2 < h2:
                        w = lucy_w_q(math.sqrt(r2) * ih, norm)
                        ib = iby[k]
                        row[0, ib] += w
                        if nq == 2:
                            row[1, ib] += w * q0
                            row[2, ib] += w * q1
                        else:
                            for c in range(nq):
                                row[1 + c, ib] += w * qp[c]
    out = np.empty((1 + nq, ng, ng))
    for i in nb.prange(ng):
        for c in range(1 + nq):
            for j in range(ng):
                s = 0.0
                for t in range(nt):
                    s += acc[t, c, i, j]
                out[c, i, j] = s
    return out


def grid_fields(x: np.ndarray, v: np.ndarray, L: float, ng: int, h: float, m: float = 1.0):
    """Smoothed density and momentum density on an ng x ng grid of cell centres.

    rho(r) = sum_j m w(|r - r_j|), p(r) = sum_j m v_j w(|r - r_j|) at
    r = ((i + 1/2) L/ng - L/2, (k + 1/2) L/ng - L/2) (docs/physics.md 4).

    x, v : (N, >= 2) positions (wrapped into the box here) and velocities, LAMMPS's (N, 3) views
    among them: their first two columns are copied into contiguous (N, 2) arrays first, so the
    deposit has one compiled signature for every caller (a second one cost 4-5 s of compilation in a
    fresh clone; the copy costs about 1/50 of the deposit, and the sums are the same to the bit).
    Returns rho (ng, ng), px (ng, ng), py (ng, ng); index [i, k] is (x_i, y_k).
    """
    _check_box(L, h)
    x = np.ascontiguousarray(x[:, :2], dtype=np.float64)
    v = np.ascontiguousarray(v[:, :2], dtype=np.float64)
    out = _deposit(x, v, float(L), int(ng), float(h), float(m), nb.get_num_threads())
    return out[0], out[1], out[2]


def grid_moments(x: np.ndarray, v: np.ndarray, e: np.ndarray, L: float, ng: int, h: float, m: float = 1.0):
    """The smoothed fields of :func:`grid_fields` and two more, on the same ng x ng cell centres:
    rho, p_x, p_y, sum_j m e_j w and sum_j m |v_j|^2 w (e: the particles' specific internal energy),
    each (ng, ng)."""
    _check_box(L, h)
    x = np.ascontiguousarray(x[:, :2], dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)[:, :2]
    q = np.ascontiguousarray(np.column_stack([v, np.asarray(e, dtype=np.float64), (v * v).sum(axis=1)]))
    out = _deposit(x, q, float(L), int(ng), float(h), float(m), 1)   # one thread: the particles in order (a few calls a run)
    return tuple(out[k] for k in range(5))


@nb.njit(cache=True)
def _smoothed_moments(N, I, J, R, v, h):
    """Kernel-weighted <v> (N, 2) and <v^2> (N,), self term included."""
    w0 = _w(0.0, h)
    den = np.full(N, w0)
    m1 = np.empty((N, 2))
    m2 = np.empty(N)
    for i in range(N):
        m1[i, 0] = w0 * v[i, 0]
        m1[i, 1] = w0 * v[i, 1]
        m2[i] = w0 * (v[i, 0] ** 2 + v[i, 1] ** 2)
    for p in range(I.shape[0]):
        w = _w(R[p], h)
        i, j = I[p], J[p]
        den[i] += w
        den[j] += w
        vi2 = v[i, 0] ** 2 + v[i, 1] ** 2
        vj2 = v[j, 0] ** 2 + v[j, 1] ** 2
        m2[i] += w * vj2
        m2[j] += w * vi2
        for k in range(2):
            m1[i, k] += w * v[j, k]
            m1[j, k] += w * v[i, k]
    for i in range(N):
        m1[i, 0] /= den[i]
        m1[i, 1] /= den[i]
        m2[i] /= den[i]
    return m1, m2


def smoothed_moments(x, v, L, h, pairs=None):
    """<v>_i = sum_j v_j w_ij / sum_j w_ij and <v^2>_i likewise (self term included)."""
    if pairs is None:
        pairs = pair_list(x, L, h)
    i, j, _, _, r = pairs
    return _smoothed_moments(len(x), i, j, r, np.ascontiguousarray(v[:, :2], dtype=float), float(h))
