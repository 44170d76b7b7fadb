"""`expansion bench --part viscosity`: where Lagrange's dissipation goes, for every viscosity setting.

For the edge and zone viscosities, each with and without Christensen's limiter, at V = 12^2 ...
192^2 on the Table I scene: the extrema, K_max/M and its error against the continuum reference,
the work of the viscosity and of the hourglass control by the first maximum and by the first minimum (per
unit mass; the Table I scene stops there), inverted zones and the worst zone aspect ratio, and the wall time. Written to
``results/bench/viscosity.csv`` and ``VISCOSITY.md``. Every run is an ordinary Table I run in its
own folder (``results/table1/lagrange-...``), reused when finished with the same code.
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core import reference
from expansion.core.provenance import stamp
from expansion.core.record import atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.core.text import number, table

log = logging.getLogger(__name__)

SIZES = (12, 24, 48, 96, 192)
SETTINGS = [("edge, limiter", dict(viscosity="edge", limiter="christensen")),
            ("edge, no limiter", dict(viscosity="edge", limiter="none")),
            ("zone, limiter", dict(viscosity="zone", limiter="christensen")),
            ("zone, no limiter", dict(viscosity="zone", limiter="none"))]


def _at(rec, t: float, col: str) -> float | None:
    if col not in rec.columns or rec.t[-1] < t * (1 - 1e-9):
        return None
    return float(np.interp(t, rec.t, rec[col]))


def measure(root: Path, sizes=SIZES, settings=SETTINGS) -> list[dict]:
    """Run (or reuse) every setting at every size; one row each."""
    ext = reference.continuum_extrema()
    K_inf = ext["K_max_M"]["value"] if ext is not None else None
    rows = []
    for label, params in settings:
        for n in sizes:
            folder = api.default_out("lagrange", n, Scene.table1(), root, **params)
            rec = api.finished(folder, "lagrange", Scene.table1(), **params) \
                or api.run("lagrange", n, out=folder, **params)
            m = rec.meta
            k = m["K_max"] / m["M"] if m.get("K_max") is not None else None
            row = dict(setting=label, n=n, status=m["status"], t_max=m.get("t_max"), K_max=m.get("K_max"),
                       t_min=m.get("t_min"), K_min=m.get("K_min"), K_max_M=k,
                       err_K_max=(k - K_inf) / K_inf if k is not None and K_inf else None,
                       W_q_tmax_M=_at(rec, m["t_max"], "W_q") / m["M"] if m.get("t_max") else None,
                       W_hg_tmax_M=_at(rec, m["t_max"], "W_hg") / m["M"] if m.get("t_max") else None,
                       W_q_tmin_M=_at(rec, m["t_min"], "W_q") / m["M"] if m.get("t_min") else None,
                       W_hg_tmin_M=_at(rec, m["t_min"], "W_hg") / m["M"] if m.get("t_min") else None,
                       inverted_max=m.get("inverted_max"), aspect_max=m.get("aspect_max"), wall_s=m["wall_s"],
                       message=m.get("message", ""))
            rows.append(row)
            log.info(f"{label:18s} n = {n:3d}: K_max/M {number(k)}, error {number(row['err_K_max'], '{:+.2%}')}, "
                     f"W_q(t_max)/M {number(row['W_q_tmax_M'])}, inverted {row['inverted_max']}, aspect {number(row['aspect_max'])}, "
                     f"{row['wall_s']:.1f} s, {m['status']}")
    return rows


def write(rows: list[dict], root: Path) -> Path:
    bench = Path(root) / "bench"
    bench.mkdir(parents=True, exist_ok=True)
    write_csv(bench / "viscosity.csv", rows)
    md = ["# Lagrange: the viscosity settings", "",
          "Table I scene, default settings but the viscosity. K_max/M against the continuum reference; W_q and W_hg: "
          "the work of the artificial viscosity and of the hourglass control per unit mass, by the first maximum and by "
          "the first minimum (where the Table I scene stops). " + stamp("expansion bench --part viscosity"), ""]
    md += table(["setting", "V", "t_max", "K_max", "t_min", "K_min", "K_max/M", "vs continuum", "W_q(t_max)/M",
                 "W_hg(t_max)/M", "W_q(t_min)/M", "inverted", "worst aspect", "wall s", "status"],
                [[r["setting"], f"{r['n']}^2", number(r["t_max"]), number(r["K_max"]), number(r["t_min"]),
                  number(r["K_min"]), number(r["K_max_M"]), number(r["err_K_max"], "{:+.2%}"),
                  number(r["W_q_tmax_M"], "{:.3g}"), number(r["W_hg_tmax_M"], "{:.2g}"), number(r["W_q_tmin_M"], "{:.3g}"),
                  r["inverted_max"], number(r["aspect_max"], "{:.3g}"), f"{r['wall_s']:.1f}", r["status"]] for r in rows])
    return atomic_write(bench / "VISCOSITY.md", lambda f: f.write("\n".join(md) + "\n"))


def run_viscosity(root: str = "results") -> Path:
    return write(measure(Path(root)), root)
