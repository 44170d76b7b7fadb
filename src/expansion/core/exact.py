"""Scores against an exact answer (docs/physics.md 8): pure array functions.

A run of a scene whose initial state has an exact solution (the double shock tube, until its
waves meet) is scored by

* the relative L1 error of each field at the scene's field time,
  L1_q = sum |q - q_exact| dA / sum |q_exact| dA over the method's own points (grids: their zones
  or nodes; Lagrange: its moving zones and nodes, weighted by their areas; particles: the
  Lucy-smoothed fields on K's grid), for q = rho, u (the x-velocity) and P. The exact field at a
  point is its average over the point's cell along x, [x - dx/2, x + dx/2] with dx = sqrt(dA)
  (16 sub-points): a zone that a shock crosses is held to the shock's share of it, as a finite
  volume holds it; for a smooth field this is the point value to O(dx^2);
* K(t) against the exact K(t) (linear in t before the waves meet): K_end_rel, the relative error
  at the end, and K_err_max, the largest |K(t) - K_exact(t)| over the samples relative to
  K_exact at the end (K_exact(0) = 0, so a relative error at each sample would divide by nothing).
"""
from __future__ import annotations

import numpy as np

SUB = 16          # sub-points of the exact field's average over a cell
FIELDS = {"rho": 0, "u": 1, "P": 2}


def cell_mean(state, x: np.ndarray, dx: np.ndarray, t: float, L: float, k: int) -> np.ndarray:
    """The exact field k (0 rho, 1 u, 2 P) averaged over [x - dx/2, x + dx/2] (SUB midpoints)."""
    x, dx = np.asarray(x, dtype=float), np.broadcast_to(np.asarray(dx, dtype=float), np.shape(x))
    total = np.zeros_like(x)
    for j in range(SUB):
        xs = x + dx * ((j + 0.5) / SUB - 0.5)
        xs = xs - L * np.floor((xs + 0.5 * L) / L)          # periodic
        total += state.exact(xs, t, L)[k]
    return total / SUB


def l1(values, exact, dA) -> float:
    """sum |values - exact| dA / sum |exact| dA."""
    values, exact, dA = (np.asarray(a, dtype=float) for a in (values, exact, dA))
    return float(np.sum(np.abs(values - exact) * dA) / np.sum(np.abs(exact) * dA))


def field_errors(state, fields: dict, t: float, L: float) -> dict:
    """{L1_rho, L1_u, L1_P} of a method's fields {name: (x, y, values, dA)} at time t."""
    out = {}
    for name, k in FIELDS.items():
        if name not in fields:
            continue
        x, _, q, dA = fields[name]
        out[f"L1_{name}"] = l1(q, cell_mean(state, x, np.sqrt(dA), t, L, k), dA)
    return out


def k_errors(state, t: np.ndarray, K: np.ndarray, L: float, M: float) -> dict:
    """K(t) against the exact K(t): K_end_over_M and its exact value, K_end_rel, K_err_max."""
    t, K = np.asarray(t, dtype=float), np.asarray(K, dtype=float)
    exact = state.exact_K(t, L)
    scale = float(exact[-1])
    return dict(K_end_over_M=float(K[-1] / M), K_end_over_M_exact=scale / M,
                K_end_rel=float((K[-1] - exact[-1]) / scale), K_err_max=float(np.max(np.abs(K - exact)) / scale))


def profiles(fields: dict, L: float, bins: int) -> dict:
    """Each field averaged over y in ``bins`` strips along x (weighted by dA): {name: (x centres,
    means)}, for the figure of rho, u, P against x/L."""
    edges = np.linspace(-L / 2, L / 2, bins + 1)
    centres = 0.5 * (edges[1:] + edges[:-1])
    out = {}
    for name, (x, _, q, dA) in fields.items():
        xw = np.asarray(x, dtype=float).ravel()
        xw = xw - L * np.floor((xw + 0.5 * L) / L)
        idx = np.clip(np.searchsorted(edges, xw, side="right") - 1, 0, bins - 1)
        w = np.asarray(dA, dtype=float).ravel()
        num = np.bincount(idx, weights=w * np.asarray(q, dtype=float).ravel(), minlength=bins)
        den = np.bincount(idx, weights=w, minlength=bins)
        out[name] = (centres, np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan))
    return out


def front_position(rho_field, L: float, threshold: float = 0.01, edge: float | None = None) -> float:
    """Where a run's density along the centre line (the points within half a unit of y = 0) falls
    below ``threshold`` going outward along +x, interpolated between unit bins of x; the search
    starts at ``edge`` minus a unit (the gas's initial face: L/4). NaN where no crossing is seen."""
    x, y, q, _ = (np.asarray(a, dtype=float).ravel() for a in rho_field)
    x = x - L * np.floor((x + 0.5 * L) / L)
    y = y - L * np.floor((y + 0.5 * L) / L)
    line = (np.abs(y) <= 0.5 + 1e-9) & (x > 0)
    if not line.any():
        return float("nan")
    bins = int(np.floor(L / 2))
    idx = np.clip(np.floor(x[line]).astype(int), 0, bins - 1)
    num = np.bincount(idx, weights=q[line], minlength=bins)
    den = np.bincount(idx, minlength=bins)
    centres = np.arange(bins) + 0.5
    have = den > 0
    c, r = centres[have], num[have] / den[have]
    start = np.searchsorted(c, (edge if edge is not None else L / 4) - 1.0)
    for i in range(max(start, 1), len(c)):
        if r[i] < threshold <= r[i - 1]:
            return float(c[i - 1] + (r[i - 1] - threshold) / (r[i - 1] - r[i]) * (c[i] - c[i - 1]))
    return float("nan")


def front_errors(state, fields: dict, L: float, threshold: float = 0.01) -> dict:
    """The free expansion's front on the centre line at each field time before L/8, against the
    face's exact rarefaction: {threshold, t, x, x_exact, speed (a straight line's slope through the
    points), speed_exact (of the threshold point: 1.7 c0 for 1%), front_speed_exact (2 c0)}."""
    times = sorted(t for t in fields if 0 < t <= state.face_until_tau * L * (1 + 1e-9))
    xi = state.front_xi(threshold)
    xs = [front_position(fields[t]["rho"], L, threshold) for t in times]
    out = dict(threshold=threshold, t=times, x=xs, x_exact=[L / 4 + xi * t for t in times], speed_exact=xi,
               front_speed_exact=state.face().speeds["front_speed"])
    ok = [(t, x) for t, x in zip(times, xs) if np.isfinite(x)]
    out["speed"] = float(np.polyfit(*zip(*ok), 1)[0]) if len(ok) >= 2 else None
    return out


def shock(profile_x: np.ndarray, rho: np.ndarray, P: np.ndarray, state, t: float, L: float, h: float,
          margin: float | None = None) -> dict:
    """The right-running shock of the interface at +L/4 in y-averaged profiles (x > 0), against the
    exact Rankine-Hugoniot jump.

    The state behind it is the mean over the star region between the contact and the shock, each
    end ``margin`` in (h for particles, two zones for a grid); the jump is that over the undisturbed
    light gas (rho 1/4, P 1/32), the state the Rankine-Hugoniot relations start from, and the gas
    just ahead (from the shock plus ``margin`` over another ``margin``) is reported beside it: a
    precursor shows there. The shock sits where the profile crosses the middle of the exact jump,
    the crossing nearest the exact shock (an oscillating profile crosses more than once); its
    width runs between the crossings of 10% and 90% of the jump nearest it, in units of the
    smoothing length h = 6 (one yardstick for particles and grids). ``ringing``: the standard
    deviation of rho over the plateau, relative to its mean (the oscillations behind the shock)."""
    margin = h if margin is None else margin
    sol = state.solution()
    x_contact, x_shock = L / 4 + sol.u_star * t, L / 4 + sol.speeds["shock_speed"] * t
    x, r, p = (np.asarray(a, dtype=float) for a in (profile_x, rho, P))
    behind = (x > x_contact + margin) & (x < x_shock - margin)
    ahead = (x > x_shock + margin) & (x < min(x_shock + 2 * margin, L / 2))
    if not behind.any() or not ahead.any():
        return dict(note=f"the star region ({x_shock - x_contact:.3g} long) is shorter than twice the margin {margin:g}")
    r0, p0 = sol.right.rho, sol.right.p
    r1, p1 = r[behind].mean(), p[behind].mean()
    span = (x > x_contact + margin) & (x < L / 2)
    xs, rs = x[span], r[span]

    def crossing(level):
        found = [xs[i - 1] + (rs[i - 1] - level) / (rs[i - 1] - rs[i]) * (xs[i] - xs[i - 1])
                 for i in range(1, len(xs)) if rs[i - 1] >= level > rs[i]]
        return min(found, key=lambda c: abs(c - x_shock)) if found else float("nan")

    r_star = sol.rho_star_right
    width = crossing(r0 + 0.1 * (r_star - r0)) - crossing(r0 + 0.9 * (r_star - r0))
    return dict(rho_jump=float(r1 / r0), rho_jump_exact=float(r_star / r0), P_jump=float(p1 / p0),
                ringing=float(r[behind].std() / r1),
                P_jump_exact=float(sol.p_star / p0), rho_post=float(r1), rho_post_exact=float(r_star),
                rho_ahead=float(r[ahead].mean()), P_ahead=float(p[ahead].mean()),
                x_shock=float(crossing(0.5 * (r0 + r_star))), x_shock_exact=float(x_shock), width=float(width),
                width_over_h=float(width / h))
