"""Measurements behind the defaults: the particles' time step and cadence, and Lagrange's CFL number.

``expansion bench --part defaults`` runs :func:`particle_defaults` (the time step and the sampling
cadence against the resolution error), ``--part cfl`` :func:`grid_defaults` (the same rule for
Lagrange's cfl), both into results/bench/measurements.json. (The pair-style, per-step cost and Euler
integrator measurements of docs/decisions.md were functions here until commit 788c44a.)
"""
from __future__ import annotations

import logging
import math

from expansion.core.scene import Scene
from expansion.core.diagnostics import first_extrema
from expansion.core import reference
from expansion.core.reference import KEYS
import expansion.api as api

log = logging.getLogger(__name__)


def _resolution_error(method: str, n: int, ext: dict, L: float, M: float) -> dict:
    """Each extremum's distance from the continuum reference (relative): the error a finer size
    would remove. (Conventional SPAM converges elsewhere; its distance includes that bias, which is
    its error as a solver of the continuum.)"""
    ref = reference.continuum()["meta"]["extrema"]
    scale = dict(t_max=("t_max_L", L), K_max=("K_max_M", M), t_min=("t_min_L", L), K_min=("K_min_M", M))
    return {k: abs(ext[k] / scale[k][1] - ref[scale[k][0]]["value"]) / ref[scale[k][0]]["value"]
            if ext.get(k) is not None else math.nan for k in KEYS}


def particle_defaults(sizes=(64, 128, 256), dts=(0.05, 0.1, 0.2, 0.3), cadences=(1, 2, 4), root="results",
                      seeds=(7, 8, 9)) -> list[dict]:
    """The particle time step and the sampling cadence, by the rule in docs/decisions.md: each extremum's
    time-step error (against dt = 0.05) and cadence error (against every sample at tau/200) at most
    a tenth of its resolution error (the dt = 0.05 run's distance from the continuum), or at most the
    chaos floor where that is larger: the largest shift the same run shows when its lattice is moved
    by 1e-9 of the spacing, over ``seeds`` random moves (after the first maximum the particle
    trajectories are chaotic, and a flat minimum moves with any perturbation, dt or not; one move
    is one sample of that spread, too few to bound it).

    One Table I run per method, size and dt with K at every sample (:func:`every_sample_scene`, its
    own folders, reused when finished); the coarser cadences are the same run's history taken every
    2nd or 4th sample, which is exactly what a run at that cadence records. Returns one row per (method, n, dt, cadence).
    """
    rows = []
    for method in ("spam", "spam_m"):
        for n in sizes:
            base = floor = None
            for dt in sorted(dts):
                rec = _table1_run(method, n, root, scene=every_sample_scene(), dt=dt)
                if floor is None:
                    base = first_extrema(rec.t, rec["K"])
                    res = _resolution_error(method, n, base, rec.meta["L"], rec.meta["M"])
                    shifts = [_shift(first_extrema(s.t, s["K"]), base) for s in
                              (_table1_run(method, n, root, problem=dict(jitter=1e-9, seed=seed),
                                           scene=every_sample_scene(), dt=dt)
                               for seed in seeds)]
                    floor = {k: max(sh[k] for sh in shifts) for k in KEYS}
                m = rec.meta
                for c in cadences:
                    shift = _shift(first_extrema(rec.t[::c], rec["K"][::c]), base)
                    row = dict(method=method, n=n, dt=dt, cadence=f"tau/{200 // c}", steps=m["steps"],
                               wall_s=m["wall_s"], drift=m["energy_drift"], status=m["status"],
                               commit=(m.get("code") or {}).get("commit"))
                    for k in KEYS:
                        row.update({f"err_{k}": shift[k], f"res_{k}": res[k], f"floor_{k}": floor[k]})
                    row["worst_ratio"] = max(shift[k] / max(0.1 * res[k], floor[k]) for k in KEYS)
                    rows.append(row)
                first = [r for r in rows if r["method"] == method and r["n"] == n and r["dt"] == dt][0]
                log.info(f"defaults: {method} n = {n} dt = {dt}: {m['steps']} steps, {m['wall_s']:.1f} s, drift "
                         f"{m['energy_drift']:.2g}; worst dt error / allowed at tau/200: {first['worst_ratio']:.3f}")
    return rows


def grid_defaults(method: str = "lagrange", sizes=(48, 96, 192), cfls=(0.15, 0.3, 0.45, 0.6, 0.8, 1.2),
                  root="results") -> list[dict]:
    """A grid method's CFL number by the particle time step's rule: each extremum's shift from the
    smallest ``cfls`` run at most a tenth of that run's distance from the continuum. The grid runs
    are deterministic, so there is no chaos floor; one Table I run per size and cfl (reused like the
    particle runs). Returns one row per (n, cfl), with the largest zone aspect ratio and the inverted
    zones where the method reports them."""
    rows = []
    for n in sizes:
        base = res = None
        for cfl in sorted(cfls):
            rec = _table1_run(method, n, root, cfl=cfl)
            m = rec.meta
            ext = first_extrema(rec.t, rec["K"])
            if base is None:
                base, res = ext, _resolution_error(method, n, ext, m["L"], m["M"])
            shift = _shift(ext, base)
            row = dict(method=method, n=n, cfl=cfl, steps=m["steps"], wall_s=m["wall_s"], status=m["status"],
                       aspect=m.get("aspect_max"), inverted=m.get("inverted_max"),
                       commit=(m.get("code") or {}).get("commit"))
            for k in KEYS:
                row.update({f"err_{k}": shift[k], f"res_{k}": res[k]})
            ratios = [shift[k] / (0.1 * res[k]) for k in KEYS if math.isfinite(shift[k]) and res[k] > 0]
            row["worst_ratio"] = max(ratios) if ratios and m["status"] == "ok" else math.inf
            rows.append(row)
            log.info(f"defaults: {method} n = {n} cfl = {cfl}: {m['steps']} steps, {m['wall_s']:.1f} s, {m['status']}; "
                     f"worst shift / allowed: {row['worst_ratio']:.3g}")
    return rows


def chosen_cfl(rows: list[dict], limit: float = 1.0) -> float | None:
    """The largest cfl that meets the rule at every size while the next larger one tried still runs
    (so the default is not at the edge of what is stable)."""
    cfls = sorted({r["cfl"] for r in rows})
    runs = lambda c: all(r["status"] == "ok" for r in rows if r["cfl"] == c)
    meets = lambda c: runs(c) and all(r["worst_ratio"] is not None and r["worst_ratio"] <= limit
                                      for r in rows if r["cfl"] == c)
    good = [c for i, c in enumerate(cfls) if meets(c) and i + 1 < len(cfls) and runs(cfls[i + 1])]
    return max(good) if good else None


def every_sample_scene() -> Scene:
    """The Table I scene with K at every sample (``k_every`` 1), in a folder of its own: the cadence
    measurement takes its coarser cadences from these histories."""
    return Scene.table1().with_(name="table1-every-sample", k_every=1)


def _table1_run(method, n, root, problem=None, scene=None, **params):
    """A Table I run in its folder (``scene``, the Table I scene by default; a perturbed problem gets
    a folder of its own). Finished runs of other code versions are reused (the rows say which
    commit ran them): these runs are long, and the dt and cadence they measure are the physics
    code's, not the studies'."""
    scene = scene or Scene.table1()
    folder = api.default_out(method, n, scene, root, problem=problem, **params)
    return api.finished(folder, method, scene, problem=problem, stale=True, **params) \
        or api.run(method, n, scene=scene, out=folder, problem=problem, **params)


def _shift(ext: dict, base: dict) -> dict:
    return {k: abs(ext[k] / base[k] - 1) if ext.get(k) is not None and base.get(k) else math.nan for k in KEYS}


def chosen(rows: list[dict], cadence: str = "tau/200", limit: float = 1.0) -> dict:
    """Per method, the largest dt whose every extremum at every size meets the rule at ``cadence``
    (``worst_ratio`` is already the shift over what the rule allows, so the rule is ratio <= 1)."""
    out = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        ok = [dt for dt in sorted({r["dt"] for r in rows if r["method"] == method})
              if all(r["worst_ratio"] <= limit and r["status"] == "ok"
                     for r in rows if r["method"] == method and r["dt"] == dt and r["cadence"] == cadence)]
        out[method] = max(ok) if ok else None
    return out
