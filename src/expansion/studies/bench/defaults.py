"""Measurements behind the defaults: the particles' pair style and threads, time step, cadence and
cost, and Lagrange's CFL number.

``expansion bench --part defaults`` runs :func:`particle_defaults` (the time step and the sampling
cadence against the resolution error), ``--part cfl`` :func:`grid_defaults` (the same rule for
Lagrange's cfl), both into results/bench/speed.json; the pair-style and
cost measurements are functions for the tables of docs/decisions.md. Speeds are measured, never asserted; the
baseline of each table is measured in the same run, and ratios are given.
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from expansion.core import kernels
from expansion.core.problem import H, Problem
from expansion.core.scene import Scene
from expansion.methods.lammps.runner import DECKS, lammps_module
from expansion.methods.lammps.runner import LammpsSession
from expansion.studies.bench.throughput import lattice_deck
from expansion.core.diagnostics import first_extrema
from expansion.core import reference
import expansion.api as api


def pair_accuracy(style: str, table_n: int = 2000, h: float = H, points: int = 20011) -> dict:
    """Max error of a pair style's energy and force against the analytic Lucy w, dw/dr.

    LAMMPS's own ``pair_write`` evaluates the style at ``points`` distances in
    [0.01, h) that do not coincide with table knots. Errors are relative to
    max |w| = w(0) and max |dw/dr|.
    """
    lammps = lammps_module()
    with tempfile.TemporaryDirectory() as d:
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        try:
            for c in ["units lj", "dimension 2", "boundary p p p", "atom_style atomic",
                      "region box block -10 10 -10 10 -0.5 0.5", "create_box 1 box", "mass 1 1.0",
                      f"variable h index {h!r}", f"variable table_n index {table_n}",
                      f"variable table_file index {d}/lucy.table", f"variable w0 equal 5/(PI*{h!r}^2)"]:
                lmp.command(c)
            lmp.file(str(DECKS / f"pair_{style}.lmp"))
            lmp.command(f"pair_write 1 1 {points} r 0.01 {h * (1 - 1e-9)!r} {d}/check.table CHECK")
        finally:
            lmp.close()
        r, e, f = _read_table(Path(d) / "check.table")
    w, dw = kernels.lucy_w(r, h), kernels.lucy_dwdr(r, h)
    far = r >= 0.5  # closer pairs do not occur in these flows (spacing >= 1)
    return dict(style=style, energy_err=float(np.max(np.abs(e - w)) / kernels.lucy_w(0.0, h)),
                force_err=float(np.max(np.abs(f + dw)) / np.max(np.abs(dw))),
                force_err_far=float(np.max(np.abs(f + dw)[far]) / np.max(np.abs(dw))))


def _read_table(path: Path):
    rows = []
    started = False
    for line in path.read_text().splitlines():
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if parts[0] == "N":
            started = True
            continue
        if started and len(parts) == 4:
            rows.append([float(p) for p in parts[1:]])
    a = np.array(rows)
    return a[:, 0], a[:, 1], a[:, 2]


def pair_speed(style: str, threads: int, n: int, steps: int = 200, dt: float = 0.05) -> float:
    """Atom-steps per second of SPAM's deck at size n (LAMMPS's loop alone, after 20 warm-up steps)."""
    problem = Problem(n)
    with tempfile.TemporaryDirectory() as d:
        with LammpsSession("in.spam", lattice_deck(n, d, steps + 20, dt, threads, style), d) as s:
            s.run(20)
            t0 = time.perf_counter()
            s.run(steps)
            return problem.N * steps / (time.perf_counter() - t0)


def pair_styles(sizes=(64, 128), threads=(0, 1, 2)) -> list[dict]:
    rows = []
    for style in ("lepton", "table"):
        acc = pair_accuracy(style)
        for n in sizes:
            for th in threads:
                rows.append(dict(acc, n=n, threads=th, atom_steps_per_s=pair_speed(style, th, n)))
    base = {r["n"]: r["atom_steps_per_s"] for r in rows if r["style"] == "lepton" and r["threads"] == 0}
    for r in rows:
        r["speedup"] = r["atom_steps_per_s"] / base[r["n"]]
    return rows


KEYS4 = ("t_max", "K_max", "t_min", "K_min")


def _resolution_error(method: str, n: int, ext: dict, L: float, M: float) -> dict:
    """Each extremum's distance from the continuum reference (relative): the error a finer size
    would remove. (Conventional SPAM converges elsewhere; its distance includes that bias, which is
    its error as a solver of the continuum.)"""
    ref = reference.continuum()["meta"]["extrema"]
    scale = dict(t_max=("t_max_L", L), K_max=("K_max_M", M), t_min=("t_min_L", L), K_min=("K_min_M", M))
    return {k: abs(ext[k] / scale[k][1] - ref[scale[k][0]]["value"]) / ref[scale[k][0]]["value"]
            if ext.get(k) is not None else math.nan for k in KEYS4}


def particle_defaults(sizes=(64, 128, 256), dts=(0.05, 0.1, 0.2, 0.3), cadences=(1, 2, 4), root="results",
                      seeds=(7, 8, 9), out=print) -> list[dict]:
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
                    floor = {k: max(sh[k] for sh in shifts) for k in KEYS4}
                m = rec.meta
                for c in cadences:
                    shift = _shift(first_extrema(rec.t[::c], rec["K"][::c]), base)
                    row = dict(method=method, n=n, dt=dt, cadence=f"tau/{200 // c}", steps=m["steps"],
                               wall_s=m["wall_s"], drift=m["energy_drift"], status=m["status"],
                               commit=(m.get("code") or {}).get("commit"))
                    for k in KEYS4:
                        row.update({f"err_{k}": shift[k], f"res_{k}": res[k], f"floor_{k}": floor[k]})
                    row["worst_ratio"] = max(shift[k] / max(0.1 * res[k], floor[k]) for k in KEYS4)
                    rows.append(row)
                first = [r for r in rows if r["method"] == method and r["n"] == n and r["dt"] == dt][0]
                out(f"defaults: {method} n = {n} dt = {dt}: {m['steps']} steps, {m['wall_s']:.1f} s, drift "
                    f"{m['energy_drift']:.2g}; worst dt error / allowed at tau/200: {first['worst_ratio']:.3f}")
    return rows


def grid_defaults(method: str = "lagrange", sizes=(48, 96, 192), cfls=(0.15, 0.3, 0.45, 0.6, 0.8, 1.2),
                  root="results", out=print) -> list[dict]:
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
            for k in KEYS4:
                row.update({f"err_{k}": shift[k], f"res_{k}": res[k]})
            ratios = [shift[k] / (0.1 * res[k]) for k in KEYS4 if math.isfinite(shift[k]) and res[k] > 0]
            row["worst_ratio"] = max(ratios) if ratios and m["status"] == "ok" else math.inf
            rows.append(row)
            out(f"defaults: {method} n = {n} cfl = {cfl}: {m['steps']} steps, {m['wall_s']:.1f} s, {m['status']}; "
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
    return {k: abs(ext[k] / base[k] - 1) if ext.get(k) is not None and base.get(k) else math.nan for k in KEYS4}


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


def particle_cost(sizes=(64, 128), t_end_tau: float = 0.25) -> list[dict]:
    """Wall time per step of SPAM and SPAM_M in the same run, and where SPAM_M's goes.

    Both run the Table I scene to ``t_end_tau`` (sampling included); SPAM_M's
    ``callback_s`` is the time inside the Python fix (pair loops, list builds,
    array moves), the rest is LAMMPS (integration, communication, neighbour
    lists of the zero pair style) and the samples.
    """
    rows = []
    api.run("spam_m", 16, scene=Scene.table1().with_(t_end=1.0), save=False)  # compile the kernels first
    for n in sizes:
        L = Problem(n).box("particles")
        out = {}
        for method in ("spam", "spam_m"):
            rec = api.run(method, n, scene=Scene.table1().with_(t_end=t_end_tau * L), save=False)
            out[method] = rec.meta
        sp, sm = out["spam"], out["spam_m"]
        per = lambda m: m["loop_s"] / m["steps"]  # the stepping loop with its samples; no start-up
        split = {f"{k}_ms": 1e3 * v / sm["steps"] for k, v in sm["callback_split_s"].items()}
        rows.append(dict(n=n, N=n * n, spam_ms=1e3 * per(sp), spam_m_ms=1e3 * per(sm), ratio=per(sm) / per(sp),
                         callback_ms=1e3 * sm["callback_s"] / sm["steps"], **split,
                         rest_ms=1e3 * (sm["loop_s"] - sm["callback_s"]) / sm["steps"],
                         builds=sm["verlet_builds"], steps=sm["steps"]))
    return rows


def euler_integrators(sizes=(48, 96), etas=(0.05, 0.10)) -> list[dict]:
    """RK4 (diffusive limit) against RKL2 (hyperbolic limit) on the Table I scene:
    right-hand-side evaluations, wall time, and the difference in K(t) at the
    shared sample times (max |dK| / K_max) and in the extrema."""
    rows = []
    for n in sizes:
        for eta in etas:
            rec = {i: api.run("euler", n, save=False, eta=eta, integrator=i) for i in ("rk4", "rkl2")}
            a, b = rec["rk4"], rec["rkl2"]
            m = min(len(a.t), len(b.t))
            rows.append(dict(n=n, eta=eta, rk4_evals=a.meta["evaluations"], rkl2_evals=b.meta["evaluations"],
                             eval_ratio=a.meta["evaluations"] / b.meta["evaluations"],
                             rk4_s=a.meta["wall_s"], rkl2_s=b.meta["wall_s"], speedup=a.meta["wall_s"] / b.meta["wall_s"],
                             dK=float(np.max(np.abs(a["K"][:m] - b["K"][:m])) / np.max(a["K"])),
                             dK_max=b.meta["K_max"] / a.meta["K_max"] - 1, dt_min=b.meta["t_min"] - a.meta["t_min"]))
    return rows
