"""SPAM_M's equations (docs/physics.md 3): the summation density and, in one pair pass, the accelerations,
internal-energy rates and the XSPH (or smoothed-velocity) motion correction, over a half Verlet list.

These are the physics of Monaghan's method; :mod:`expansion.methods.spam_m.fix` holds the time
integration that calls them from LAMMPS. See :func:`_rates_csr` for the equations.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from expansion.core.kernels import lucy_norm, lucy_w_q
from expansion.core.problem import GAMMA

# -- Verlet lists and the SPAM_M pair loops ----------------------------------------------------
#
# SPAM_M runs on local + ghost atoms (the ghosts are the periodic images), so these loops use
# plain differences, no minimum image. The list is a half list in CSR form, int32 neighbours:
# j in nbr[start[i]:start[i+1]] means j > i and r_ij < h + skin at the last build. Geometry is
# recomputed from x in every pass: positions stay in cache, while per-pair arrays would stream
# from memory (the slower resource on these machines).


@nb.njit(cache=True, parallel=True)
def _csr_open(x, rc):
    """Half neighbour list (start, nbr) of points in the plane within rc; cells of side >= rc.

    The atoms are sorted into their cells by a stable counting sort (O(N), serial), which stores
    each cell's atoms, in increasing index, and their coordinates side by side: a row scans
    contiguous memory, not a linked chain whose every step waits on a load (that chase was the
    build's cost: measured, docs/decisions.md). Counting and filling each atom's row run on the threads, each
    row written by one thread only, in the same order as a serial build: cells (a, b) in
    increasing a, then b, each cell's atoms in increasing index."""
    N = x.shape[0]
    lo0, lo1 = x[:, 0].min(), x[:, 1].min()
    ext0, ext1 = x[:, 0].max() - lo0, x[:, 1].max() - lo1
    n0 = max(1, int(ext0 // rc))
    n1 = max(1, int(ext1 // rc))
    c0 = ext0 / n0 * (1 + 1e-12) + 1e-300
    c1 = ext1 / n1 * (1 + 1e-12) + 1e-300
    cell = np.empty(N, np.int64)
    first = np.zeros(n0 * n1 + 1, np.int64)   # cell c's atoms: idx[first[c]:first[c + 1]]
    for i in range(N):
        a = min(int((x[i, 0] - lo0) / c0), n0 - 1)
        b = min(int((x[i, 1] - lo1) / c1), n1 - 1)
        cell[i] = a * n1 + b
        first[cell[i] + 1] += 1
    for c in range(n0 * n1):
        first[c + 1] += first[c]
    fill = first[:-1].copy()
    idx = np.empty(N, np.int64)
    xs = np.empty((N, 2))
    for i in range(N):   # increasing i: each cell's atoms stay in increasing index
        p = fill[cell[i]]
        idx[p] = i
        xs[p, 0], xs[p, 1] = x[i, 0], x[i, 1]
        fill[cell[i]] = p + 1
    rc2 = rc * rc
    count = np.zeros(N, np.int64)
    for p in nb.prange(N):   # in cell order: the cells a row scans are the ones the last row did
        i = idx[p]
        count[i] = _row(xs, idx, first, i, p, cell[i] // n1, cell[i] % n1, n0, n1, rc2, count, 0, False)
    start = np.zeros(N + 1, np.int64)
    for i in range(N):
        start[i + 1] = start[i] + count[i]
    nbr = np.empty(start[N], np.int32)
    for p in nb.prange(N):
        i = idx[p]
        _row(xs, idx, first, i, p, cell[i] // n1, cell[i] % n1, n0, n1, rc2, nbr, start[i], True)
    return start, nbr


@nb.njit(cache=True, inline="always")
def _row(xs, idx, first, i, p, ci, cj, n0, n1, rc2, out, k, fill):
    """The neighbours j > i of atom i = idx[p] within sqrt(rc2), from the 3 x 3 cells around (ci, cj)
    of the cell-sorted atoms (idx, xs, first; xs[q] = x[idx[q]]): written into out[k:] when
    ``fill``; their number."""
    k0 = k
    xi, yi = xs[p, 0], xs[p, 1]
    for a in range(max(ci - 1, 0), min(ci + 2, n0)):
        for b in range(max(cj - 1, 0), min(cj + 2, n1)):
            c = a * n1 + b
            for q in range(np.uint64(first[c]), np.uint64(first[c + 1])):
                j = idx[q]
                if j > i:
                    dx = xi - xs[q, 0]
                    dy = yi - xs[q, 1]
                    if dx * dx + dy * dy < rc2:
                        if fill:
                            out[k] = j
                        k += 1
    return k - k0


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
def _density_csr(x, start, nbr, h, m, rho, acc, inside, count):
    """rho_i = m sum_j w(r_ij), self term included, into ``rho``; acc: (nt, N) scratch.

    Also the pairs inside h at these positions, for the rates pass: row i's are
    inside[start[i]:start[i] + count[i]], in the list's order (the skin's pairs, 44% of the list
    at skin 2, cost the pair passes about as much as the pairs that count: measured)."""
    nt, N = acc.shape
    c = m * lucy_norm(h)
    ih, h2 = 1.0 / h, h * h
    lo = _chunks(start, nt)
    for t in nb.prange(nt):
        acc[t, :] = 0.0
        for i in range(lo[t], lo[t + 1]):
            xi, yi = x[i, 0], x[i, 1]
            s = 0.0
            q = np.uint64(start[i])
            # branch-free (a pair is inside h or not about as often as not, so a branch is mispredicted
            # half the time): w = 0 beyond h, every pair written to ``inside`` and kept only when inside
            for k in range(np.uint64(start[i]), np.uint64(start[i + 1])):
                j = np.uint64(nbr[k])
                dx = xi - x[j, 0]
                dy = yi - x[j, 1]
                r2 = dx * dx + dy * dy
                qr = math.sqrt(r2) * ih
                u = max(1.0 - qr, 0.0)
                w = c * (1.0 + 3.0 * qr) * u * u * u
                s += w
                acc[t, j] += w
                inside[q] = nbr[k]
                q += np.uint64(r2 < h2)
            count[i] = np.int64(q) - start[i]   # (unsigned minus signed would go through a float)
            acc[t, i] += s
    for i in nb.prange(N):
        r = c
        for t in range(nt):
            r += acc[t, i]
        rho[i] = r


XSPH, SMOOTHED, NO_CORRECTION = 0, 1, 2   # the motion correction: the kernel's switch


@nb.njit(cache=True, fastmath=True, parallel=True)
def _rates_csr(state, pairs, coefficients, switches, out, scratch):  # noqa: C901
    """SPAM_M accelerations, internal-energy rates and motion correction (docs/physics.md 3), one pass.

    ``state`` = (x, v, rho, e): positions and velocities (N, >= 2), densities and internal energies
    (N,) of all atoms, ghosts included; ``pairs`` = (start, count, nbr); ``coefficients`` = (h, m,
    alpha, beta, eps); ``switches`` = (motion, own): the motion correction (XSPH, SMOOTHED or
    NO_CORRECTION) and the energy split (``own`` True: each particle's own pressure);
    ``out`` = (a, edot, dv), written for the first nl = a.shape[0] atoms; ``scratch`` = (acc, A).

    dv_i/dt = -m sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) grad_i w_ij
    de_i/dt = (m/2) sum_j (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) v_ij . grad_i w_ij   (symmetric, the default)
    de_i/dt = m sum_j (P_i/rho_i^2 + Pi_ij/2) v_ij . grad_i w_ij                   (``own``)
    Both split each pair's work (P_i/rho_i^2 + P_j/rho_j^2 + Pi_ij) v_ij . grad_i w_ij between i
    and j, so both conserve the total energy the same way; the symmetric split heats or cools i by
    its neighbours' pressure too, whatever e_i, and can drive e_i through zero; in the ``own`` form
    the pressure part of de_i/dt is proportional to e_i (docs/methods/spam_m.md, "Positivity").
    P/rho^2 = e/rho; Pi_ij = (-alpha cbar mu + beta mu^2)/rhobar when v_ij.r_ij < 0,
    mu = h v_ij.r_ij / (r^2 + 0.01 h^2), c = sqrt(2 e); grad_i w = (dw/dr) r_ij / r.

    dr_i/dt - v_i into ``dv``: XSPH: eps m sum_j (v_j - v_i) w_ij / rho_ij with
    rho_ij = (rho_i + rho_j)/2 (antisymmetric: sum_i dv_i = 0); SMOOTHED:
    sum_j v_j w_ij / sum_j w_ij - v_i, self term included; NO_CORRECTION: zero.
    Row i's pairs are nbr[start[i]:start[i] + count[i]] (the density pass's pairs inside h, or the
    whole list with count = its row lengths). Only the first nl = a.shape[0] atoms (LAMMPS's local
    ones; ghosts follow them) get rates, so
    pairs of two ghosts are never visited and nothing is summed into a ghost. acc: (nt, nl, 6) and
    A: (N, 8) scratch.

    One long loop on purpose: the pair's geometry, pressure, viscosity and XSPH terms share their
    intermediates in registers; split into calls it ran 1.4 times slower (measured).
    """
    x, v, rho, e = state
    start, count, nbr = pairs
    h, m, alpha, beta, eps = coefficients
    mode, own = switches
    a, edot, dv = out
    acc, A = scratch
    nt, nl = acc.shape[0], acc.shape[1]
    N = x.shape[0]
    ih, h2 = 1.0 / h, h * h
    cw = lucy_norm(h)
    cd = -12.0 * cw / h  # dw/dr = cd q (1 - q)^2
    eta2 = 0.01 * h * h
    viscous = alpha != 0.0 or beta != 0.0
    lo = _chunks(start[:nl + 1], nt)   # balanced by the whole list's rows: close enough
    # what a pair reads of atom j, once per atom and side by side in A (one cache line per
    # neighbour, not five): x, y, v_x, v_y, P/rho^2 = e/rho, c = sqrt(2 e), rho
    for i in nb.prange(N):
        A[i, 0], A[i, 1], A[i, 2], A[i, 3] = x[i, 0], x[i, 1], v[i, 0], v[i, 1]
        A[i, 4] = (GAMMA - 1.0) * e[i] / rho[i]
        A[i, 5] = math.sqrt(GAMMA * (GAMMA - 1.0) * e[i])
        A[i, 6] = rho[i]
    for t in nb.prange(nt):
        acc[t, :, :] = 0.0
        for i in range(lo[t], lo[t + 1]):
            xi, yi = A[i, 0], A[i, 1]
            ei_rho = A[i, 4]
            ci = A[i, 5]
            vix, viy, rhoi = A[i, 2], A[i, 3], A[i, 6]   # loaded once: the compiler cannot prove acc apart from them
            # row i's sums in registers, started from what earlier rows added (the same order of
            # additions as summing in place: no pair of row i writes into i's row as its j)
            si0, si1, si2 = acc[t, i, 0], acc[t, i, 1], acc[t, i, 2]
            si3, si4, si5 = acc[t, i, 3], acc[t, i, 4], acc[t, i, 5]
            for k in range(np.uint64(start[i]), np.uint64(start[i] + count[i])):
                local_j = nbr[k] < nl
                j = np.uint64(nbr[k])   # unsigned: no test for negative indices in the loads
                dx = xi - A[j, 0]
                dy = yi - A[j, 1]
                r2 = dx * dx + dy * dy
                if r2 >= h2 or r2 == 0.0:
                    continue
                r = math.sqrt(r2)
                q = r * ih
                u = 1.0 - q
                dwr = cd * ih * u * u              # (dw/dr) / r
                vx = vix - A[j, 2]
                vy = viy - A[j, 3]
                vr = vx * dx + vy * dy
                coef = ei_rho + A[j, 4]
                piv = 0.0
                if viscous and vr < 0.0:   # a branch: neighbours in a flow mostly approach or mostly
                    # recede together (branch-free, the pass took 9.1-10.2 s against 8.0 s at n = 128)
                    mu = h * vr / (r2 + eta2)
                    piv = (-alpha * 0.5 * (ci + A[j, 5]) * mu + beta * mu * mu) / (0.5 * (rhoi + A[j, 6]))
                    coef += piv
                gx = coef * dwr * dx
                gy = coef * dwr * dy
                si0 -= m * gx
                si1 -= m * gy
                if own:
                    work = m * dwr * vr            # m v_ij . grad_i w_ij
                    de_i = (ei_rho + 0.5 * piv) * work
                    de_j = (A[j, 4] + 0.5 * piv) * work
                else:
                    de_i = de_j = 0.5 * m * (vx * gx + vy * gy)  # v_ij . grad_i w_ij = v_ji . grad_j w_ji
                si2 += de_i
                if local_j:
                    acc[t, j, 0] += m * gx
                    acc[t, j, 1] += m * gy
                    acc[t, j, 2] += de_j
                if mode == NO_CORRECTION:
                    continue
                w = lucy_w_q(q, cw)
                if mode == XSPH:
                    g = eps * m * w / (0.5 * (rhoi + A[j, 6]))
                    si3 -= g * vx
                    si4 -= g * vy
                    if local_j:
                        acc[t, j, 3] += g * vx
                        acc[t, j, 4] += g * vy
                else:
                    si3 += w * A[j, 2]
                    si4 += w * A[j, 3]
                    si5 += w
                    if local_j:
                        acc[t, j, 3] += w * vix
                        acc[t, j, 4] += w * viy
                        acc[t, j, 5] += w
            acc[t, i, 0], acc[t, i, 1], acc[t, i, 2] = si0, si1, si2
            acc[t, i, 3], acc[t, i, 4], acc[t, i, 5] = si3, si4, si5
    for i in nb.prange(nl):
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
        if mode == XSPH:
            dv[i, 0] = s3
            dv[i, 1] = s4
        elif mode == SMOOTHED:
            dv[i, 0] = (cw * v[i, 0] + s3) / (cw + s5) - v[i, 0]
            dv[i, 1] = (cw * v[i, 1] + s4) / (cw + s5) - v[i, 1]
        else:
            dv[i, 0] = 0.0
            dv[i, 1] = 0.0


MOTIONS = {"xsph": XSPH, "smoothed": SMOOTHED, "none": NO_CORRECTION}   # motion equation -> the kernel's switch
ENERGIES = ("symmetric", "own")                      # the energy equation's split of a pair's work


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
        self._inside_of = None   # (positions' address, shape, build) of the last density pass

    def update(self, x: np.ndarray, ids: np.ndarray) -> None:
        """Make the list valid for positions x (N, >= 2; LAMMPS's (N, 3) array in place) of atoms ``ids`` (N,)."""
        if self.ids is None or len(ids) != len(self.ids) or not np.array_equal(ids, self.ids) \
                or _max_move(x, self.x0) > 0.5 * self.skin:
            self.start, self.nbr = _csr_open(x, self.h + self.skin)
            self.x0, self.ids = np.array(x[:, :2], dtype=float), np.array(ids)
            self.builds += 1

    def _out(self, name, shape, dtype=np.float64):
        b = self._buf.get(name)
        if b is None or b.shape != shape or b.dtype != dtype:
            b = self._buf[name] = np.empty(shape, dtype)
        return b

    def density(self, x: np.ndarray, name: str = "rho") -> np.ndarray:
        """Summation density (N,), self term included; notes the pairs inside h at x for :meth:`rates`."""
        rho = self._out(name, (len(x),))
        inside, count = self._out("inside", self.nbr.shape, np.int32), self._out("count", (len(x),), np.int64)
        _density_csr(x, self.start, self.nbr, self.h, self.m, rho, self._out("acc1", (nb.get_num_threads(), len(x))),
                     inside, count)
        self._inside_of = (x.ctypes.data, x.shape, self.builds)
        return rho

    def rates(self, x, v, rho, e, alpha: float, beta: float, motion: str = "none", eps: float = 1.0,
              nlocal: int | None = None, inside: bool = False, energy: str = "symmetric"):
        """SPAM_M accelerations (nl, 2), internal-energy rates (nl,) and dr/dt - v (nl, 2) of the first
        ``nlocal`` atoms (default all); x, v (N, >= 2), rho, e (N,) of all atoms, ghosts included.

        ``inside``: visit only the pairs inside h that the last :meth:`density` found. The caller
        vouches that x has not moved since (the fix calls both on the same positions in one step);
        the same array and list are checked. The sums are the same, bit for bit: the skipped pairs
        add nothing. ``energy``: the energy equation's split, ``symmetric`` or ``own`` (:func:`_rates_csr`)."""
        nl = len(x) if nlocal is None else int(nlocal)
        a, edot, dv = self._out("a", (nl, 2)), self._out("edot", (nl,)), self._out("dv", (nl, 2))
        if inside:
            if self._inside_of != (x.ctypes.data, x.shape, self.builds):
                raise ValueError("rates(inside=True) needs density() of the same positions and list first")
            nbr, count = self._buf["inside"], self._buf["count"]
        else:
            nbr, count = self.nbr, np.diff(self.start)
        _rates_csr((x, v, rho, e), (self.start, count, nbr), (self.h, self.m, float(alpha), float(beta), float(eps)),
                   (MOTIONS[motion], ENERGIES.index(energy) == 1), (a, edot, dv),
                   (self._out("acc6", (nb.get_num_threads(), nl, 6)), self._out("atoms8", (len(x), 8))))
        return a, edot, dv
