"""Lucy's weight function and the compiled pair loops shared by all particle code.

Lucy's weight function in two dimensions (SPEC.md section 3)::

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


def lucy_w(r, h: float = 6.0):
    """Lucy's w(r) for an array (or scalar) of distances r >= 0."""
    x = np.asarray(r, dtype=float) / h
    return np.where(x < 1.0, 5.0 / (math.pi * h * h) * (1.0 + 3.0 * x) * (1.0 - x) ** 3, 0.0)


def lucy_dwdr(r, h: float = 6.0):
    """dw/dr = -(60 / (pi h^3)) x (1 - x)^2 for x = r/h < 1, else 0."""
    x = np.asarray(r, dtype=float) / h
    return np.where(x < 1.0, -60.0 / (math.pi * h ** 3) * x * (1.0 - x) ** 2, 0.0)


def lucy_expression(h: float = 6.0) -> str:
    """w(r) as a Lepton expression in r, numerically identical to :func:`lucy_w`."""
    return f"{5.0 / (math.pi * h * h):.17g}*(1+3*r/{h:.17g})*(1-r/{h:.17g})^3"


def _check_box(L: float, h: float) -> None:
    if L < 2.0 * h:
        raise ValueError(f"box side L = {L:g} must be at least 2 h = {2 * h:g} for the minimum image")


@nb.njit(cache=True)
def _w(r, h):
    x = r / h
    if x >= 1.0:
        return 0.0
    return 5.0 / (math.pi * h * h) * (1.0 + 3.0 * x) * (1.0 - x) ** 3


@nb.njit(cache=True)
def _dwdr(r, h):
    x = r / h
    if x >= 1.0:
        return 0.0
    return -60.0 / (math.pi * h * h * h) * x * (1.0 - x) ** 2


@nb.njit(cache=True)
def _cells(x, L, rc):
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
    nc, head, nxt, cx, cy = _cells(x, L, rc)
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


@nb.njit(cache=True)
def _pair_list_open(x, rc):
    """Pairs i < j with r < rc among points in the plane, no periodicity (ghost atoms
    stand in for images). Cells of side >= rc over the points' bounding box."""
    N = x.shape[0]
    lo0, lo1 = x[:, 0].min(), x[:, 1].min()
    n0 = max(1, int((x[:, 0].max() - lo0) // rc))
    n1 = max(1, int((x[:, 1].max() - lo1) // rc))
    c0 = (x[:, 0].max() - lo0) / n0 * (1 + 1e-12) + 1e-300
    c1 = (x[:, 1].max() - lo1) / n1 * (1 + 1e-12) + 1e-300
    head = -np.ones(n0 * n1, np.int64)
    nxt = -np.ones(N, np.int64)
    cx = np.empty(N, np.int64)
    cy = np.empty(N, np.int64)
    for i in range(N):
        a = min(int((x[i, 0] - lo0) / c0), n0 - 1)
        b = min(int((x[i, 1] - lo1) / c1), n1 - 1)
        cx[i] = a
        cy[i] = b
        nxt[i] = head[a * n1 + b]
        head[a * n1 + b] = i
    rc2 = rc * rc
    counts = np.zeros(N, np.int64)
    I = np.empty(0, np.int64)
    J = np.empty(0, np.int64)
    k = 0
    for sweep in range(2):
        if sweep == 1:
            I = np.empty(counts.sum(), np.int64)
            J = np.empty(counts.sum(), np.int64)
        for i in range(N):
            for a in range(max(cx[i] - 1, 0), min(cx[i] + 2, n0)):
                for b in range(max(cy[i] - 1, 0), min(cy[i] + 2, n1)):
                    j = head[a * n1 + b]
                    while j >= 0:
                        if j > i:
                            dx = x[i, 0] - x[j, 0]
                            dy = x[i, 1] - x[j, 1]
                            if dx * dx + dy * dy < rc2:
                                if sweep == 0:
                                    counts[i] += 1
                                else:
                                    I[k] = i
                                    J[k] = j
                                    k += 1
                        j = nxt[j]
    return I, J


def pair_list(x: np.ndarray, L: float, h: float = 6.0):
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


def summation_density(x: np.ndarray, L: float, h: float = 6.0, m: float = 1.0, pairs=None) -> np.ndarray:
    """rho_i = m sum_j w(r_ij), the self term included (SPEC.md 3). Shape (N,)."""
    if pairs is None:
        pairs = pair_list(x, L, h)
    i, j, _, _, r = pairs
    return _density(x.shape[0], i, j, r, float(h), float(m))


@nb.njit(cache=True)
def _grid_fields(x, v, L, ng, h, m):
    dg = L / ng
    rho = np.zeros((ng, ng))
    px = np.zeros((ng, ng))
    py = np.zeros((ng, ng))
    reach = int(math.ceil(h / dg)) + 1
    for p in range(x.shape[0]):
        # index of the cell centre nearest below the particle
        fx = (x[p, 0] + 0.5 * L) / dg - 0.5
        fy = (x[p, 1] + 0.5 * L) / dg - 0.5
        ix0 = int(math.floor(fx))
        iy0 = int(math.floor(fy))
        for a in range(ix0 - reach + 1, ix0 + reach + 1):
            dx = (fx - a) * dg
            if abs(dx) >= h:
                continue
            ia = a % ng
            for b in range(iy0 - reach + 1, iy0 + reach + 1):
                dy = (fy - b) * dg
                r2 = dx * dx + dy * dy
                if r2 >= h * h:
                    continue
                ib = b % ng
                wv = m * _w(math.sqrt(r2), h)
                rho[ia, ib] += wv
                px[ia, ib] += wv * v[p, 0]
                py[ia, ib] += wv * v[p, 1]
    return rho, px, py


def grid_fields(x: np.ndarray, v: np.ndarray, L: float, ng: int, h: float = 6.0, m: float = 1.0):
    """Smoothed density and momentum density on an ng x ng grid of cell centres.

    rho(r) = sum_j m w(|r - r_j|), p(r) = sum_j m v_j w(|r - r_j|) at
    r = ((i + 1/2) L/ng - L/2, (k + 1/2) L/ng - L/2) (SPEC.md 4).

    Returns rho (ng, ng), px (ng, ng), py (ng, ng); index [i, k] is (x_i, y_k).
    """
    _check_box(L, h)
    x = np.ascontiguousarray(x[:, :2], dtype=float)
    x = (x + 0.5 * L) % L - 0.5 * L
    v = np.ascontiguousarray(v[:, :2], dtype=float)
    return _grid_fields(x, v, float(L), int(ng), float(h), float(m))


# -- Verlet pair lists and the SPAM_M pair loops ----------------------------------------------

@nb.njit(cache=True, parallel=True)
def _pair_geometry(x, L, I, J):
    """dx, dy, r of listed pairs; minimum image when L > 0, plain differences when L == 0."""
    P = I.shape[0]
    DX = np.empty(P)
    DY = np.empty(P)
    R = np.empty(P)
    for p in nb.prange(P):
        dx = x[I[p], 0] - x[J[p], 0]
        dy = x[I[p], 1] - x[J[p], 1]
        if L > 0.0:
            dx -= L * np.rint(dx / L)
            dy -= L * np.rint(dy / L)
        DX[p] = dx
        DY[p] = dy
        R[p] = math.sqrt(dx * dx + dy * dy)
    return DX, DY, R


def pair_geometry(x: np.ndarray, L: float, i: np.ndarray, j: np.ndarray):
    """dx, dy, r of the listed pairs at positions x (minimum image if L > 0). Shapes (P,)."""
    return _pair_geometry(np.ascontiguousarray(x, dtype=float), float(L), i, j)


class VerletList:
    """Pairs within h + skin among local and ghost atoms (no periodicity: the
    ghosts are the images), rebuilt when the atom set changes (LAMMPS
    reneighboured: ``ids`` differ) or some atom has moved skin/2.

    Between rebuilds only the pair geometry is recomputed; pairs beyond h
    contribute nothing (w = dw = 0 there), so the sums equal those over an
    exact list within h.
    """

    def __init__(self, h: float, skin: float = 1.0):
        self.h, self.skin = float(h), float(skin)
        self.x0 = self.ids = None
        self.builds = 0

    def pairs(self, x: np.ndarray, ids: np.ndarray):
        """(i, j, dx, dy, r) for positions x (N, 2) of atoms ``ids`` (N,)."""
        x = np.ascontiguousarray(x, dtype=float)
        if self.ids is None or len(ids) != len(self.ids) or not np.array_equal(ids, self.ids) \
                or _max_move(x, self.x0) > 0.5 * self.skin:
            self.i, self.j = _pair_list_open(x, self.h + self.skin)
            self.x0, self.ids = x.copy(), np.array(ids)
            self.builds += 1
        return (self.i, self.j) + pair_geometry(x, 0.0, self.i, self.j)


@nb.njit(cache=True)
def _max_move(x, x0):
    m = 0.0
    for i in range(x.shape[0]):
        d = (x[i, 0] - x0[i, 0]) ** 2 + (x[i, 1] - x0[i, 1]) ** 2
        if d > m:
            m = d
    return math.sqrt(m)


@nb.njit(cache=True)
def _xsph(N, I, J, R, v, rho, h, m, eps):
    """XSPH correction dv_i = eps m sum_j (v_j - v_i) w_ij / rho_ij, rho_ij = (rho_i + rho_j)/2."""
    dv = np.zeros((N, 2))
    for p in range(I.shape[0]):
        w = _w(R[p], h)
        if w == 0.0:
            continue
        i, j = I[p], J[p]
        c = eps * m * w / (0.5 * (rho[i] + rho[j]))
        for k in range(2):
            d = c * (v[j, k] - v[i, k])
            dv[i, k] += d
            dv[j, k] -= d
    return dv


@nb.njit(cache=True)
def _smoothed(N, I, J, R, v, h):
    """<v>_i - v_i with <v>_i = sum_j v_j w_ij / sum_j w_ij (self term included)."""
    w0 = _w(0.0, h)
    num = np.empty((N, 2))
    den = np.full(N, w0)
    for i in range(N):
        num[i, 0] = w0 * v[i, 0]
        num[i, 1] = w0 * v[i, 1]
    for p in range(I.shape[0]):
        w = _w(R[p], h)
        if w == 0.0:
            continue
        i, j = I[p], J[p]
        den[i] += w
        den[j] += w
        for k in range(2):
            num[i, k] += w * v[j, k]
            num[j, k] += w * v[i, k]
    out = np.empty((N, 2))
    for i in range(N):
        out[i, 0] = num[i, 0] / den[i] - v[i, 0]
        out[i, 1] = num[i, 1] / den[i] - v[i, 1]
    return out


@nb.njit(cache=True)
def _monaghan_rates(N, I, J, DX, DY, R, v, rho, e, h, m, alpha, beta):
    """SPAM_M accelerations and internal-energy rates (SPEC.md 3).

    dv_i/dt = -m sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i w_ij
    de_i/dt = (m/2) sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) v_ij . grad_i w_ij
    P/rho^2 = e/rho; Pi_ij = (-alpha cbar mu + beta mu^2)/rhobar for v_ij.r_ij < 0,
    mu = h v_ij.r_ij / (r^2 + 0.01 h^2), c = sqrt(2 e). Returns a (N, 2), edot (N,).
    """
    a = np.zeros((N, 2))
    edot = np.zeros(N)
    eta2 = 0.01 * h * h
    for p in range(I.shape[0]):
        r = R[p]
        if r >= h or r == 0.0:
            continue
        i, j = I[p], J[p]
        dwr = _dwdr(r, h) / r                  # grad_i w = dwr * r_ij
        vx = v[i, 0] - v[j, 0]
        vy = v[i, 1] - v[j, 1]
        vr = vx * DX[p] + vy * DY[p]
        coef = e[i] / rho[i] + e[j] / rho[j]
        if vr < 0.0 and (alpha != 0.0 or beta != 0.0):
            mu = h * vr / (r * r + eta2)
            cbar = 0.5 * (math.sqrt(2.0 * e[i]) + math.sqrt(2.0 * e[j]))
            coef += (-alpha * cbar * mu + beta * mu * mu) / (0.5 * (rho[i] + rho[j]))
        gx = coef * dwr * DX[p]
        gy = coef * dwr * DY[p]
        a[i, 0] -= m * gx
        a[i, 1] -= m * gy
        a[j, 0] += m * gx
        a[j, 1] += m * gy
        de = 0.5 * m * (vx * gx + vy * gy)     # v_ij . grad_i w_ij = v_ji . grad_j w_ji
        edot[i] += de
        edot[j] += de
    return a, edot


def monaghan_rates(pairs, v, rho, e, h=6.0, m=1.0, alpha=1.0, beta=2.0):
    """Public wrapper of the SPAM_M rates; ``pairs`` from :func:`pair_list` or :class:`VerletList`."""
    i, j, dx, dy, r = pairs
    return _monaghan_rates(len(rho), i, j, dx, dy, r, np.ascontiguousarray(v, dtype=float), rho,
                           np.ascontiguousarray(e, dtype=float), float(h), float(m), float(alpha), float(beta))


def motion_correction(pairs, v, rho, mode: str, h=6.0, m=1.0, eps=1.0):
    """dr/dt - v for the motion ``mode``: 'xsph', 'smoothed' or 'none'. Shape (N, 2)."""
    i, j, _, _, r = pairs
    v = np.ascontiguousarray(v, dtype=float)
    if mode == "xsph":
        return _xsph(len(rho), i, j, r, v, rho, float(h), float(m), float(eps))
    if mode == "smoothed":
        return _smoothed(len(rho), i, j, r, v, float(h))
    if mode == "none":
        return np.zeros_like(v)
    raise ValueError(f"unknown motion {mode!r}; choose xsph, smoothed or none")
