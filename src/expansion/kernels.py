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


# -- Verlet lists and the SPAM_M pair loops ----------------------------------------------------
#
# SPAM_M runs on local + ghost atoms (the ghosts are the periodic images), so these loops use
# plain differences, no minimum image. The list is a half list in CSR form, int32 neighbours:
# j in nbr[start[i]:start[i+1]] means j > i and r_ij < h + skin at the last build. Geometry is
# recomputed from x in every pass: positions stay in cache, while per-pair arrays would stream
# from memory (the slower resource on these machines).


@nb.njit(cache=True)
def _csr_open(x, rc):
    """Half neighbour list (start, nbr) of points in the plane within rc; cells of side >= rc."""
    N = x.shape[0]
    lo0, lo1 = x[:, 0].min(), x[:, 1].min()
    ext0, ext1 = x[:, 0].max() - lo0, x[:, 1].max() - lo1
    n0 = max(1, int(ext0 // rc))
    n1 = max(1, int(ext1 // rc))
    c0 = ext0 / n0 * (1 + 1e-12) + 1e-300
    c1 = ext1 / n1 * (1 + 1e-12) + 1e-300
    head = -np.ones(n0 * n1, np.int64)
    nxt = -np.ones(N, np.int64)
    cx = np.empty(N, np.int64)
    cy = np.empty(N, np.int64)
    for i in range(N - 1, -1, -1):  # reversed, so each cell's chain runs in increasing index
        a = min(int((x[i, 0] - lo0) / c0), n0 - 1)
        b = min(int((x[i, 1] - lo1) / c1), n1 - 1)
        cx[i] = a
        cy[i] = b
        nxt[i] = head[a * n1 + b]
        head[a * n1 + b] = i
    rc2 = rc * rc
    start = np.zeros(N + 1, np.int64)
    nbr = np.empty(0, np.int32)
    for sweep in range(2):
        if sweep == 1:
            for i in range(N):
                start[i + 1] += start[i]
            nbr = np.empty(start[N], np.int32)
        for i in range(N):
            k = start[i]
            for a in range(max(cx[i] - 1, 0), min(cx[i] + 2, n0)):
                for b in range(max(cy[i] - 1, 0), min(cy[i] + 2, n1)):
                    j = head[a * n1 + b]
                    while j >= 0:
                        if j > i:
                            dx = x[i, 0] - x[j, 0]
                            dy = x[i, 1] - x[j, 1]
                            if dx * dx + dy * dy < rc2:
                                if sweep == 0:
                                    start[i + 1] += 1
                                else:
                                    nbr[k] = j
                                    k += 1
                        j = nxt[j]
    return start, nbr


@nb.njit(cache=True)
def _max_move(x, x0):
    m = 0.0
    for i in range(x.shape[0]):
        d = (x[i, 0] - x0[i, 0]) ** 2 + (x[i, 1] - x0[i, 1]) ** 2
        if d > m:
            m = d
    return math.sqrt(m)


@nb.njit(cache=True)
def _chunks(start, nt):
    """Atom ranges [lo_t, lo_{t+1}) holding about equal numbers of pairs, for nt threads."""
    N = start.shape[0] - 1
    lo = np.empty(nt + 1, np.int64)
    lo[0], lo[nt] = 0, N
    P = start[N]
    i = 0
    for t in range(1, nt):
        while i < N and start[i] < t * P // nt:
            i += 1
        lo[t] = i
    return lo


# Each pair loop below runs on nt threads; thread t takes atoms lo[t]..lo[t+1] and adds into its
# own rows of the accumulators, which are summed at the end (no two threads write one cell).

@nb.njit(cache=True, fastmath=True, parallel=True)
def _density_csr(x, start, nbr, h, m, rho, acc):
    """rho_i = m sum_j w(r_ij), self term included, into ``rho``; acc: (nt, N) scratch."""
    nt, N = acc.shape
    c = m * 5.0 / (math.pi * h * h)
    ih, h2 = 1.0 / h, h * h
    lo = _chunks(start, nt)
    for t in nb.prange(nt):
        acc[t, :] = 0.0
        for i in range(lo[t], lo[t + 1]):
            xi, yi = x[i, 0], x[i, 1]
            s = 0.0
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                dx = xi - x[j, 0]
                dy = yi - x[j, 1]
                r2 = dx * dx + dy * dy
                if r2 < h2:
                    q = math.sqrt(r2) * ih
                    u = 1.0 - q
                    w = c * (1.0 + 3.0 * q) * u * u * u
                    s += w
                    acc[t, j] += w
            acc[t, i] += s
    for i in nb.prange(N):
        r = c
        for t in range(nt):
            r += acc[t, i]
        rho[i] = r


@nb.njit(cache=True, fastmath=True, parallel=True)
def _rates_csr(x, v, rho, e, start, nbr, h, m, alpha, beta, eps, mode, a, edot, dv, acc):
    """SPAM_M accelerations, internal-energy rates and motion correction (SPEC.md 3), one pass.

    dv_i/dt = -m sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i w_ij
    de_i/dt = (m/2) sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) v_ij . grad_i w_ij
    P/rho^2 = e/rho; Pi_ij = (-alpha cbar mu + beta mu^2)/rhobar when v_ij.r_ij < 0,
    mu = h v_ij.r_ij / (r^2 + 0.01 h^2), c = sqrt(2 e); grad_i w = (dw/dr) r_ij / r.

    dr_i/dt - v_i into ``dv``: mode 0, XSPH: eps m sum_j (v_j - v_i) w_ij / rho_ij with
    rho_ij = (rho_i + rho_j)/2 (antisymmetric: sum_i dv_i = 0); mode 1, smoothed:
    sum_j v_j w_ij / sum_j w_ij - v_i, self term included; mode 2: none (zero).
    acc: (nt, N, 6) scratch.
    """
    nt, N = acc.shape[0], acc.shape[1]
    ih, h2 = 1.0 / h, h * h
    cw = 5.0 / (math.pi * h * h)
    cd = -60.0 / (math.pi * h * h * h)  # dw/dr = cd q (1 - q)^2
    eta2 = 0.01 * h * h
    viscous = alpha != 0.0 or beta != 0.0
    lo = _chunks(start, nt)
    e_rho = np.empty(N)  # per-atom P/rho^2 = e/rho and c = sqrt(2 e), once, not per pair
    c = np.empty(N)
    for i in nb.prange(N):
        e_rho[i] = e[i] / rho[i]
        c[i] = math.sqrt(2.0 * e[i])
    for t in nb.prange(nt):
        acc[t, :, :] = 0.0
        for i in range(lo[t], lo[t + 1]):
            xi, yi = x[i, 0], x[i, 1]
            ei_rho = e_rho[i]
            ci = c[i]
            for k in range(start[i], start[i + 1]):
                j = nbr[k]
                dx = xi - x[j, 0]
                dy = yi - x[j, 1]
                r2 = dx * dx + dy * dy
                if r2 >= h2 or r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                q = r * ih
                u = 1.0 - q
                dwr = cd * ih * u * u              # (dw/dr) / r
                vx = v[i, 0] - v[j, 0]
                vy = v[i, 1] - v[j, 1]
                vr = vx * dx + vy * dy
                coef = ei_rho + e_rho[j]
                if viscous and vr < 0.0:
                    mu = h * vr / (r2 + eta2)
                    coef += (-alpha * 0.5 * (ci + c[j]) * mu + beta * mu * mu) / (0.5 * (rho[i] + rho[j]))
                gx = coef * dwr * dx
                gy = coef * dwr * dy
                de = 0.5 * m * (vx * gx + vy * gy)  # v_ij . grad_i w_ij = v_ji . grad_j w_ji
                acc[t, i, 0] -= m * gx
                acc[t, i, 1] -= m * gy
                acc[t, i, 2] += de
                acc[t, j, 0] += m * gx
                acc[t, j, 1] += m * gy
                acc[t, j, 2] += de
                if mode == 2:
                    continue
                w = cw * (1.0 + 3.0 * q) * u * u * u
                if mode == 0:
                    g = eps * m * w / (0.5 * (rho[i] + rho[j]))
                    acc[t, i, 3] -= g * vx
                    acc[t, i, 4] -= g * vy
                    acc[t, j, 3] += g * vx
                    acc[t, j, 4] += g * vy
                else:
                    acc[t, i, 3] += w * v[j, 0]
                    acc[t, i, 4] += w * v[j, 1]
                    acc[t, i, 5] += w
                    acc[t, j, 3] += w * v[i, 0]
                    acc[t, j, 4] += w * v[i, 1]
                    acc[t, j, 5] += w
    for i in nb.prange(N):
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0
        for t in range(nt):
            s0 += acc[t, i, 0]
            s1 += acc[t, i, 1]
            s2 += acc[t, i, 2]
            s3 += acc[t, i, 3]
            s4 += acc[t, i, 4]
            s5 += acc[t, i, 5]
        a[i, 0] = s0
        a[i, 1] = s1
        edot[i] = s2
        if mode == 0:
            dv[i, 0] = s3
            dv[i, 1] = s4
        elif mode == 1:
            dv[i, 0] = (cw * v[i, 0] + s3) / (cw + s5) - v[i, 0]
            dv[i, 1] = (cw * v[i, 1] + s4) / (cw + s5) - v[i, 1]
        else:
            dv[i, 0] = 0.0
            dv[i, 1] = 0.0


MOTIONS = {"xsph": 0, "smoothed": 1, "none": 2}


class VerletList:
    """A half Verlet list (range h + skin) over points in the plane, with the SPAM_M sums.

    Rebuilt when the atom set changes (``ids`` differ: LAMMPS reneighboured or
    migrated atoms) or some point has moved skin/2 since the build; pairs beyond
    h contribute nothing (w = dw = 0), so sums equal those over an exact list.
    Output arrays are reused between calls (fresh multi-MB arrays cost page
    faults): a result is valid until the next call of the same method; copy it
    to keep it.
    """

    def __init__(self, h: float, skin: float = 1.0, m: float = 1.0):
        self.h, self.skin, self.m = float(h), float(skin), float(m)
        self.x0 = self.ids = None
        self.builds = 0
        self._buf = {}

    def update(self, x: np.ndarray, ids: np.ndarray) -> None:
        """Make the list valid for positions x (N, 2) of atoms ``ids`` (N,)."""
        if self.ids is None or len(ids) != len(self.ids) or not np.array_equal(ids, self.ids) \
                or _max_move(x, self.x0) > 0.5 * self.skin:
            self.start, self.nbr = _csr_open(np.ascontiguousarray(x, dtype=float), self.h + self.skin)
            self.x0, self.ids = np.array(x, dtype=float), np.array(ids)
            self.builds += 1

    def _out(self, name, shape):
        b = self._buf.get(name)
        if b is None or b.shape != shape:
            b = self._buf[name] = np.empty(shape)
        return b

    def density(self, x: np.ndarray, name: str = "rho") -> np.ndarray:
        """Summation density (N,), self term included."""
        rho = self._out(name, (len(x),))
        _density_csr(x, self.start, self.nbr, self.h, self.m, rho, self._out("acc1", (nb.get_num_threads(), len(x))))
        return rho

    def rates(self, x, v, rho, e, alpha: float, beta: float, motion: str = "none", eps: float = 1.0):
        """SPAM_M accelerations (N, 2), internal-energy rates (N,) and dr/dt - v (N, 2)."""
        N = len(x)
        a, edot, dv = self._out("a", (N, 2)), self._out("edot", (N,)), self._out("dv", (N, 2))
        _rates_csr(x, v, rho, e, self.start, self.nbr, self.h, self.m, float(alpha), float(beta), float(eps),
                   MOTIONS[motion], a, edot, dv, self._out("acc6", (nb.get_num_threads(), N, 6)))
        return a, edot, dv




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


def smoothed_moments(x, v, L, h=6.0, pairs=None):
    """<v>_i = sum_j v_j w_ij / sum_j w_ij and <v^2>_i likewise (self term included)."""
    if pairs is None:
        pairs = pair_list(x, L, h)
    i, j, _, _, r = pairs
    return _smoothed_moments(len(x), i, j, r, np.ascontiguousarray(v[:, :2], dtype=float), float(h))
