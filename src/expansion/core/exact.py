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
