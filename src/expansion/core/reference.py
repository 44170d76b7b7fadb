"""Table I of Hoover, Posch, Castillo and Hoover (2000), as given in docs/physics.md section 5.

Keys are (method, n): n particles per side (N = n^2) for SPAM and SPAM_M, grid
zones per side (V = n^2) for the grid methods. Values: t_max, K_max, t_min,
K_min, total hydrodynamic kinetic energy. The paper's Lagrange times sit about
a quarter earlier than its Euler and SPAM_M times (docs/physics.md 5); they are kept
as printed.
"""
from __future__ import annotations

import csv
import functools
import json
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data"     # the continuum reference shipped with the package
KEYS_L = ("t_max_L", "K_max_M", "t_min_L", "K_min_M")  # the extrema per unit L and M
# how the continuum is built and compared with (expansion reference; the bench's errors use the same)
DS = 1.0 / 200.0     # spacing in s = t/L of the reference's curve
S_END = 1.0
WINDOW = 0.9         # s range of the history norms (past every method's first minimum)
EARLY = 0.3          # the smooth part: before the shocks the levels converge at second order
FIT_WINDOW = 0.06    # half-width (in s) of the quartic fitted around each extremum
FIT_DEGREE = 4

TABLE1 = {
    ("spam", 32): (19.9, 104.78, 47.7, 6.38),
    ("spam", 64): (39.1, 442.60, 93.2, 37.22),
    ("spam_m", 32): (17.9, 94.27, 45.7, 7.47),
    ("spam_m", 64): (39.2, 413.22, 93.6, 50.27),
    ("euler-0.05", 12): (4.0, 2.98, 9.5, 0.16),
    ("euler-0.05", 24): (8.0, 14.40, 18.9, 1.58),
    ("euler-0.05", 48): (16.1, 63.60, 38.3, 9.46),
    ("euler-0.10", 12): (3.7, 2.26, 9.5, 0.02),
    ("euler-0.10", 24): (7.7, 12.18, 18.6, 0.56),
    ("euler-0.10", 48): (15.8, 57.64, 37.8, 5.82),
    ("lagrange", 12): (2.7, 4.13, 8.0, 0.38),
    ("lagrange", 24): (5.5, 17.31, 16.0, 2.27),
    ("lagrange", 48): (11.8, 70.71, 32.3, 11.15),
}
KEYS = ("t_max", "K_max", "t_min", "K_min")


def paper_row(key: str, n: int) -> dict | None:
    """{'t_max': ..., ...} for a Table I row, or None if the paper has no such row."""
    row = TABLE1.get((key, n))
    return None if row is None else dict(zip(KEYS, row))


def paper_comparison(key: str, n: int, scene, meta: dict) -> dict | None:
    """The paper's Table I row for a run and our extrema's relative differences from it
    (``diff_t_max``, ...), or None. The paper's rows are the first extrema of K on the sinusoidal
    problem: a run compares with them when its scene is that problem followed to K's first minimum
    (whatever the scene's name); ``meta`` holds the run's extrema (None where not confirmed)."""
    ref = paper_row(key, n) if scene.problem == "sinusoid" and scene.stop == "first-min" else None
    if ref is None:
        return None
    return dict(ref, **{f"diff_{k}": (meta[k] - ref[k]) / ref[k] if meta.get(k) is not None else None for k in KEYS})


def comparison_lines(meta: dict, key: str) -> list[str]:
    """Our extrema beside the paper's, with relative differences, as text lines."""
    ref = paper_row(key, meta["n"])
    lines = [f"{key}  n = {meta['n']}  (N = {meta['N']}, L = {meta['L']:g})",
             f"{'':8s}{'ours':>12s}{'paper':>12s}{'diff':>9s}"]
    for k in KEYS:
        ours = meta.get(k)
        o = f"{ours:12.4g}" if ours is not None else f"{'-':>12s}"
        if ref is None:
            lines.append(f"{k:8s}{o}{'-':>12s}")
        else:
            d = f"{(ours - ref[k]) / ref[k]:+8.1%}" if ours is not None else "       -"
            lines.append(f"{k:8s}{o}{ref[k]:12.4g} {d}")
    return lines


@functools.lru_cache(maxsize=None)
def continuum(folder: str | None = None) -> dict:
    """The continuum reference (``expansion reference``): s = t/L, k = K/M and its uncertainty
    k_err (arrays), and ``meta`` (continuum.json: extrema with uncertainties, orders, levels,
    provenance). Default: the copy shipped in the package (``core/data``)."""
    folder = Path(folder) if folder is not None else DATA
    with open(folder / "continuum.csv") as f:
        rows = list(csv.reader(f))[1:]
    a = np.array(rows, dtype=float)
    meta = json.loads((folder / "continuum.json").read_text())
    return dict(s=a[:, 0], k=a[:, 1], k_err=a[:, 2], meta=meta)


def continuum_extrema() -> dict | None:
    """The shipped continuum reference's extrema (``t_max_L``, ``K_max_M``, ... each with its value
    and uncertainty), or None if the shipped files cannot be read."""
    try:
        return continuum()["meta"]["extrema"]
    except (OSError, KeyError, ValueError):
        return None
