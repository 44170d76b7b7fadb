"""Diagnostics: pure array functions shared by every method and the analysis scripts.

The one definition of the hydrodynamic kinetic energy in the code base lives
here (docs/physics.md section 4).
"""
from __future__ import annotations

import math

import numpy as np

from expansion.core import kernels


def hydrodynamic_ke_particles(x: np.ndarray, v: np.ndarray, L: float, h: float,
                              m: float = 1.0, ng: int | None = None) -> float:
    """Hydrodynamic kinetic energy of particles, fluctuations excluded (docs/physics.md 4).

    K = sum_cells dA |p(r)|^2 / (2 rho(r)) on an ng x ng grid of cells of area
    dA = (L/ng)^2 at the cell centres ((i + 1/2) L/ng - L/2, ...), with
    rho(r) = sum_j m w(|r - r_j|) and p(r) = sum_j m v_j w(|r - r_j|).

    Parameters
    ----------
    x, v : (N, 2) positions and velocities (extra columns ignored).
    L : box side; h : Lucy range; m : particle mass.
    ng : cells per side, default round(L) (unit-area cells).
    """
    ng = int(round(L)) if ng is None else int(ng)
    rho, px, py = kernels.grid_fields(x, v, L, ng, h, m)
    dA = (L / ng) ** 2
    occupied = rho > 0.0  # an empty cell carries no momentum either
    return float(0.5 * dA * np.sum((px[occupied] ** 2 + py[occupied] ** 2) / rho[occupied]))


def particle_fields(x: np.ndarray, v: np.ndarray, e: np.ndarray, L: float, h: float, m: float = 1.0,
                    ng: int | None = None) -> dict:
    """The continuum fields of particles on K's grid (ng x ng cell centres, ng = round(L), as
    :func:`hydrodynamic_ke_particles`): rho(r) = sum_j m w, u(r) = p_x / rho, v(r) = p_y / rho and
    P(r) = rho (e-bar + e_eff), e-bar = sum_j m e_j w / rho the smoothed specific internal energy
    (SPAM: e_j = rho_j/2, the pair potential's share) and e_eff = (<v^2> - |<v>|^2)/2 the thermal
    part carried by the velocity fluctuations (docs/physics.md 6 and 8: P = rho e, gamma = 2).

    Returns {name: (x, y, values, dA)} for rho, u, v, P: each an (ng, ng) array at the cell centres
    ((i + 1/2) L/ng - L/2, ...), dA = (L/ng)^2. An empty cell (rho = 0) has u = v = P = 0."""
    ng = int(round(L)) if ng is None else int(ng)
    rho, px, py, rho_e, rho_v2 = kernels.grid_moments(x, v, e, L, ng, h, m)
    full = rho > 0
    safe = np.where(full, rho, 1.0)
    u, w = np.where(full, px / safe, 0.0), np.where(full, py / safe, 0.0)
    rho_eff = np.where(full, 0.5 * np.maximum(rho_v2 - (px * px + py * py) / safe, 0.0), 0.0)
    c = (np.arange(ng) + 0.5) * L / ng - L / 2
    X, Y = np.meshgrid(c, c, indexing="ij")
    dA = np.full_like(rho, (L / ng) ** 2)
    return dict(rho=(X, Y, rho, dA), u=(X, Y, u, dA), v=(X, Y, w, dA), P=(X, Y, rho_e + rho_eff, dA))


def particle_ke(v: np.ndarray, m: float = 1.0) -> float:
    """sum_i m v_i^2 / 2: includes thermal fluctuations; reported beside K, never for it."""
    v = np.asarray(v)[:, :2]
    return float(0.5 * m * np.sum(v * v))


def grid_ke(rho: np.ndarray, vx: np.ndarray, vy: np.ndarray, dA: float = 1.0) -> float:
    """K = sum (1/2) rho |v|^2 dA over the points that carry the velocity."""
    return float(0.5 * dA * np.sum(rho * (vx * vx + vy * vy)))


def _parabola_peak(t: np.ndarray, K: np.ndarray, i: int) -> tuple[float, float]:
    """Vertex of the parabola through samples i-1, i, i+1 (any spacing).

    Falls back to the sample itself at an end of the series or when the three
    points are collinear; the vertex is kept inside [t[i-1], t[i+1]].
    """
    if i <= 0 or i >= len(t) - 1:
        return float(t[i]), float(K[i])
    t0, t1, t2 = t[i - 1], t[i], t[i + 1]
    k0, k1, k2 = K[i - 1], K[i], K[i + 1]
    # Newton divided differences: K ~ k0 + d1 (t - t0) + d2 (t - t0)(t - t1)
    d01 = (k1 - k0) / (t1 - t0)
    d12 = (k2 - k1) / (t2 - t1)
    d2 = (d12 - d01) / (t2 - t0)
    if d2 == 0.0:
        return float(t1), float(k1)
    ts = 0.5 * (t0 + t1) - d01 / (2.0 * d2)
    ts = min(max(ts, t0), t2)
    return float(ts), float(k0 + d01 * (ts - t0) + d2 * (ts - t0) * (ts - t1))


def first_extrema(t: np.ndarray, K: np.ndarray, rise: float = 0.05) -> dict:
    """The first maximum of K(t) and the first minimum after it, refined.

    A maximum at sample i is *confirmed* once K falls below (1 - rise) K_i
    with no higher sample in between; the minimum after it is confirmed once K
    climbs above K_j + rise * max(K_j, 0.01 K_max). The floor 0.01 K_max keeps
    round-off wiggles of a nearly vanishing K from confirming a minimum. Each
    extremum is then refined by the parabola through the samples around it
    (docs/physics.md 4).

    Returns a dict with t_max, K_max, t_min, K_min (None where not found) and
    the flags max_confirmed, min_confirmed.
    """
    t = np.asarray(t, dtype=float)
    K = np.asarray(K, dtype=float)
    out = dict(t_max=None, K_max=None, t_min=None, K_min=None, max_confirmed=False, min_confirmed=False)
    if len(K) == 0:
        return out
    imax = 0
    confirmed_at = None
    for k in range(len(K)):
        if K[k] > K[imax]:
            imax = k
        elif K[k] < (1.0 - rise) * K[imax]:
            confirmed_at = k
            break
    out["t_max"], out["K_max"] = _parabola_peak(t, K, imax)
    if confirmed_at is None:
        return out
    out["max_confirmed"] = True
    floor = 0.01 * K[imax]
    imin = confirmed_at
    for k in range(confirmed_at, len(K)):
        if K[k] < K[imin]:
            imin = k
        elif K[k] > K[imin] + rise * max(K[imin], floor):
            out["min_confirmed"] = True
            break
    out["t_min"], out["K_min"] = _parabola_peak(t, K, imin)
    return out


def drift(E: float | np.ndarray, E0: float) -> float | np.ndarray:
    """|E - E0| / |E0|: a conserved quantity's change relative to its first value; where E0 = 0 (a
    quantity that starts at nothing) the absolute change |E - E0|, which a conserving method keeps
    at round-off as well. The one definition of drift (the loop's energy guard, the studies)."""
    scale = abs(E0) if E0 != 0 else 1.0
    return np.abs(np.asarray(E, dtype=float) - E0) / scale if np.ndim(E) else abs(float(E) - E0) / scale


def relative_drift(E: np.ndarray) -> float:
    """max_t :func:`drift` (E(t), E(0)) of a conserved quantity's history; NaN for an empty one."""
    E = np.asarray(E, dtype=float)
    if len(E) == 0:
        return float("nan")
    return float(np.max(drift(E, float(E[0]))))


def coarse_grained_entropy(x: np.ndarray, v: np.ndarray, L: float, h: float, m: float = 1.0,
                           e_internal: np.ndarray | None = None) -> float:
    """S/N = mean_i ln(e_i / rho_i), from smoothed local fields (docs/physics.md 6; Hoover & Posch,
    Phys. Rev. E 59, 1770, 1999), k = 1.

    rho_i is the summation density; e_i = e_int,i + e_eff,i with the thermal part
    2 e_eff = <v^2>_i - |<v>_i|^2 from kernel-weighted averages at each particle, and
    e_int = rho/2 (SPAM, whose internal energy is the pair potential) unless
    ``e_internal`` (N,) is given (SPAM_M integrates its own e_i).
    """
    pairs = kernels.pair_list(x, L, h)
    rho = kernels.summation_density(x, L, h, m, pairs=pairs)
    mean_v, mean_v2 = kernels.smoothed_moments(x, v, L, h, pairs=pairs)
    e_eff = 0.5 * np.maximum(mean_v2 - np.sum(mean_v * mean_v, axis=1), 0.0)
    e_int = 0.5 * rho if e_internal is None else np.asarray(e_internal)
    return float(np.mean(np.log((e_int + e_eff) / rho)))


def rise_times(t: np.ndarray, S: np.ndarray, fractions=(0.5, 0.9), total: float | None = None) -> dict:
    """First times at which S - S(0) reaches each fraction of ``total`` (default: of its final value),
    interpolated between samples; None if never reached."""
    t, S = np.asarray(t, float), np.asarray(S, float)
    dS = S - S[0]
    total = dS[-1] if total is None else total
    out = {}
    for f in fractions:
        hit = np.nonzero(dS >= f * total)[0]
        if len(hit) == 0 or total == 0:
            out[f] = None
            continue
        k = hit[0]
        if k == 0:
            out[f] = float(t[0])
        else:
            a, b = dS[k - 1], dS[k]
            out[f] = float(t[k - 1] + (f * total - a) / (b - a) * (t[k] - t[k - 1]))
    return out


def entropy_summary(t: np.ndarray, S: np.ndarray, L: float) -> dict:
    """The free expansion's entropy figures (docs/physics.md 6): S(0), the rise of S/N by tau and by 2 tau
    (against the expected ln 4), and when 50% and 90% of ln 4 has arrived (in tau)."""
    t, S = np.asarray(t, float), np.asarray(S, float)
    rise = rise_times(t, S, total=math.log(4.0))
    return dict(S0=float(S[0]), dS_tau=float(np.interp(L, t, S) - S[0]) if t[-1] >= L * (1 - 1e-9) else None,
                dS_2tau=float(np.interp(2 * L, t, S) - S[0]) if t[-1] >= 2 * L * (1 - 1e-9) else None,
                dS_expected=math.log(4.0), t50_tau=None if rise[0.5] is None else rise[0.5] / L,
                t90_tau=None if rise[0.9] is None else rise[0.9] / L)


def refined_extrema(t: np.ndarray, K: np.ndarray, rise: float = 0.05, window: float | None = None,
                    degree: int = 2) -> dict:
    """The first maximum and the first minimum after it, refined from a dense history.

    The samples around each extremum (as :func:`first_extrema` finds them) are refined either by
    the local cubics through four consecutive samples (``window`` None: O(dt^4) for an every-step
    history), or by a least-squares polynomial of ``degree`` over the samples within ``window`` (time
    units) of the sample extremum, which smooths the small wiggles a shock-capturing run's K(t)
    carries at flat extrema (a quartic over +-0.06 L: no visible bias from the peak's asymmetry).
    Returns t_max, K_max, t_min, K_min (None where not confirmed).
    """
    t, K = np.asarray(t, float), np.asarray(K, float)
    if len(t) > 1:
        keep = np.concatenate([[True], np.diff(t) > 1e-9 * max(t[-1] - t[0], 1e-300)])   # as interp_cubic
        t, K = t[keep], K[keep]
    coarse = first_extrema(t, K, rise)
    out = dict(t_max=None, K_max=None, t_min=None, K_min=None)
    for kind in ("max", "min"):
        if coarse[f"t_{kind}"] is None or (kind == "min" and not coarse["min_confirmed"]) \
                or (kind == "max" and not coarse["max_confirmed"]):
            continue
        i = int(np.argmin(np.abs(t - coarse[f"t_{kind}"])))
        out[f"t_{kind}"], out[f"K_{kind}"] = (_spline_extremum(t, K, i, kind) if window is None
                                              else _window_extremum(t, K, i, window, degree, kind))
    return out


def _spline_extremum(t, K, i, kind):
    """The extremum of the cubics through four consecutive samples around sample i (O(dt^4) on a
    smooth history): each cubic's stationary point inside its middle interval, the best of them."""
    best = (float(t[i]), float(K[i]))
    for j in range(max(0, i - 2), min(len(t) - 3, i + 1)):
        tt, kk = t[j:j + 4] - t[i], K[j:j + 4]
        c = np.polyfit(tt, kk, 3)
        d = np.polyder(c)
        for r in np.roots(d) if np.any(d) else []:
            if np.isreal(r) and tt[1] <= r.real <= tt[2]:
                v = float(np.polyval(c, r.real))
                if (v > best[1]) if kind == "max" else (v < best[1]):
                    best = (float(r.real + t[i]), v)
    return best


def interp_cubic(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """y(xq) by the cubic through the four samples around each query (x increasing, not uniform; a
    sample within 1e-9 of the span after its predecessor, such as a run's last, shortened step, is
    dropped); NaN outside [x[0], x[-1]]."""
    x, y, xq = np.asarray(x, float), np.asarray(y, float), np.asarray(xq, float)
    keep = np.concatenate([[True], np.diff(x) > 1e-9 * max(x[-1] - x[0], 1e-300)])   # drop near-repeated samples
    x, y = x[keep], y[keep]
    j = np.clip(np.searchsorted(x, xq) - 2, 0, max(0, len(x) - 4))
    out = np.zeros_like(xq)
    for a in range(4):
        term = y[np.minimum(j + a, len(x) - 1)].copy()
        for b in range(4):
            if b != a:
                xa, xb = x[np.minimum(j + a, len(x) - 1)], x[np.minimum(j + b, len(x) - 1)]
                term *= (xq - xb) / np.where(xa != xb, xa - xb, 1.0)
        out += term
    out[(xq < x[0]) | (xq > x[-1])] = np.nan
    return out


def _window_extremum(t, K, i, window, degree=2, kind="max"):
    near = np.abs(t - t[i]) <= window
    if near.sum() < degree + 2:
        return _parabola_peak(t, K, i)
    c = np.polyfit(t[near] - t[i], K[near], degree)
    lo, hi = t[near][0] - t[i], t[near][-1] - t[i]
    cands = [r.real for r in np.roots(np.polyder(c)) if abs(r.imag) < 1e-12 and lo <= r.real <= hi]
    if not cands:
        return float(t[i]), float(K[i])
    best = (max if kind == "max" else min)(cands, key=lambda r: np.polyval(c, r))
    return float(best + t[i]), float(np.polyval(c, best))