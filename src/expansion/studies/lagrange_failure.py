"""`expansion stress --part lagrange-failure`: why the pure Lagrangian mesh fails, shown on one run.

The Lagrange method as it was before ALE (``rezone none``, ``hourglass_dt off``) is stepped by hand
(the NumPy definition, with the per-zone shares of each step's heating) on the Table I problem until
a zone's internal energy turns negative or the end time comes. At the failure the study names the
zone (index, position, corner quality, aspect ratio, area, density), draws its neighbourhood on the
mesh a little before and at the failure, and plots its e(t) and the three parts of each step's
change of e: the pressure work, the viscous heating and the hourglass heating. The same problem
with the default settings (hourglass step limit and ALE) is run beside it.

Output: results/stress/lagrange-failure/FAILURE.md, failure.png.
"""
from __future__ import annotations

import logging
import time
from collections import deque
from pathlib import Path

import numpy as np

import expansion.api as api
import expansion.plotting as plotting
from expansion.core.mesh import area_and_gradient, corner_quality
from expansion.core.problem import Problem
from expansion.core.provenance import stamp
from expansion.core.record import atomic_write
from expansion.core.scene import Scene
from expansion.core.text import table
from expansion.methods.lagrange import solver as lagrange
from expansion.methods.lagrange.reference import NumpyLagrange

log = logging.getLogger(__name__)

KEEP = 400   # steps of per-zone history kept before the failure


def trace(n: int = 48, t_end_tau: float = 10.0, params: dict | None = None) -> dict:
    """Step the pure Lagrangian method (``params`` override) to t_end_tau or to the first zone with
    e <= 0; return the last KEEP steps' states and per-zone heating and how the run ended."""
    p = lagrange.Params(rezone="none", hourglass_dt=False, **(params or {}))
    s = NumpyLagrange(Problem(n), p)      # its step reports each zone's viscous and hourglass heating
    s.accounts = True
    st = s.init()
    t, steps, t_end = 0.0, 0, t_end_tau * s.L
    hist = deque(maxlen=KEEP)
    while t < t_end:
        dt = min(s.max_dt(st), t_end - t)
        new, _ = s.advance(st, dt)
        de = new["e"] - st["e"]
        de_q, de_hg = new.pop("zone_heat")
        hist.append(dict(t=t + dt, X=new["X"], e=new["e"], M=new["M"], de=de, de_q=de_q, de_hg=de_hg))
        st, t, steps = new, t + dt, steps + 1
        if not np.all(np.isfinite(st["e"])) or st["e"].min() <= 0:
            break
    return dict(solver=s, hist=list(hist), t=t, steps=steps, failed=t < t_end)


def zone_report(s, frame) -> dict:
    """The worst zone of ``frame`` (smallest e) and its shape."""
    C = s.mesh.corners(frame["X"])
    e = frame["e"]
    i, j = np.unravel_index(np.argmin(e), e.shape)
    kappa, jac = corner_quality(C)
    A, _ = area_and_gradient(C)
    edges = [np.hypot(*(C[(k + 1) % 4, i, j] - C[k, i, j])) for k in range(4)]
    centre = C[:, i, j].mean(axis=0)
    return dict(zone=(int(i), int(j)), centre=centre, e=float(e[i, j]), A=float(A[i, j]),
                rho=float(frame["M"][i, j] / A[i, j]), kappa=float(kappa[i, j]), jac=float(jac[i, j]),
                aspect=float(max(edges) ** 2 / abs(A[i, j])), edges=edges)


def run_failure(root: str = "results", n: int = 48, t_end_tau: float = 10.0) -> Path:
    """The study (module docstring) -> results/stress/lagrange-failure/FAILURE.md and failure.png."""
    start = time.perf_counter()
    res = trace(n, t_end_tau)
    folder = Path(root) / "stress" / "lagrange-failure"
    folder.mkdir(parents=True, exist_ok=True)
    s, hist = res["solver"], res["hist"]
    z = zone_report(s, hist[-1])
    i, j = z["zone"]
    png = plotting.failure_png(hist, z, s.L, folder / "failure.png")
    last = hist[-12:]
    rows = table(["t", "e", "pressure work", "viscous heating", "hourglass heating"],
                 [[f"{h['t']:.5g}", f"{h['e'][i, j]:.4g}", f"{h['de'][i, j] - h['de_q'][i, j] - h['de_hg'][i, j]:.3g}",
                   f"{h['de_q'][i, j]:.3g}", f"{h['de_hg'][i, j]:.3g}"] for h in last])
    hg = np.array([h["de_hg"][i, j] for h in hist[-40:]])
    flips = int(np.sum(np.sign(hg[1:]) != np.sign(hg[:-1])))
    default = api.run("lagrange", n, scene=Scene.table1().with_(t_end=t_end_tau * s.L), save=False).meta
    L = s.L
    md = ["# Why the pure Lagrangian mesh fails", "",
          stamp(f"expansion stress --part lagrange-failure --n {n}"), "",
          f"Lagrange at {n}^2 zones, pure Lagrangian (`--rezone none --no-hourglass-dt`), to {t_end_tau:g} tau: "
          + (f"**zone {z['zone']} reached e = {z['e']:.4g} at t = {res['t']:.5g} ({res['t'] / L:.3g} tau), "
             f"step {res['steps']}**." if res["failed"] else f"no zone failed ({res['steps']} steps)."), "",
          "The zone at the end of the run (smallest e):", "",
          f"* position: centre ({z['centre'][0]:.3g}, {z['centre'][1]:.3g}) in the box [-{L / 2:g}, {L / 2:g})^2 "
          f"(the seams where the gas from the four sides collides are at x, y = +-{L / 2:g});",
          f"* shape: aspect ratio (longest edge^2 / area) {z['aspect']:.3g}, edges "
          + ", ".join(f"{e:.3g}" for e in z["edges"]) + f", area {z['A']:.3g}, density {z['rho']:.3g};",
          f"* corner quality: largest corner condition number {z['kappa']:.3g} (1 for a square; infinite at a "
          f"re-entrant corner), smallest corner Jacobian over the area {z['jac']:.3g} (<= 0: re-entrant).", "",
          f"Its last steps (the hourglass heating changed sign {flips} times in the last {len(hg)} steps):", "",
          *rows, "",
          "![the failing zone, its e(t) and what changes it](failure.png)", "",
          f"The default settings (hourglass step limit and ALE) on the same problem to {t_end_tau:g} tau: "
          f"{default['status']}, {default['steps']} steps, {default.get('ale_events')} ALE events, "
          f"worst aspect ratio {default.get('aspect_max', float('nan')):.3g}, energy drift "
          f"{default['energy_drift']:.2g}.", "",
          f"Wall time: {time.perf_counter() - start:.0f} s."]
    path = atomic_write(folder / "FAILURE.md", lambda f: f.write("\n".join(md) + "\n"))
    log.info(f"zone {z['zone']} e = {z['e']:.4g} at t = {res['t']:.5g}; aspect {z['aspect']:.3g}, kappa {z['kappa']:.3g}, "
             f"jac {z['jac']:.3g}; hourglass heating sign changes {flips}/{len(hg) - 1}")
    log.info(f"wrote {path} and {png}")
    return path
