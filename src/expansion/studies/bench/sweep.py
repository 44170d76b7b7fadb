"""Run time against error: the sweep, measured against the continuum reference, and the Pareto front.

Reference
---------
The inviscid continuum of docs/physics.md 7, K/M against s = t/L with its uncertainty and its extrema, as
``expansion reference`` computed it from a ladder of fv runs and the package ships it
(:func:`expansion.core.reference.continuum`). It is independent of the methods it measures, so a
bias they share shows. (The earlier reference, the mean of four methods' own Table I
extrapolations, is gone: its 2% spread could not resolve the targets, and it could not show a
shared bias.)

Errors of a run (M the total mass, L the box side, so particles and grids compare):

* ``err_hist`` = max |k(s_i) - k_ref(s_i)| / max k_ref over the run's samples s_i <= WINDOW (the
  rise, the first maximum and the fall to the first minimum), k_ref by the local cubic through the
  reference's points; ``err_early`` the same over s <= 0.3, before the shocks form, where the
  reference is sharpest (after them the continuum converges at order 0.5 to 1, and so is less sure);
* ``err_tmax``, ``err_kmax``, ``err_tmin``, ``err_kmin``: relative errors of the run's first
  maximum and minimum against the reference's, each found as the reference's are (a quartic
  fitted over +-0.06 L around each).

Sweep
-----
Each point runs the ``bench`` scene (K alone to t = 0.95 L) one at a time, so its wall time is not
shared with another run, into ``results/bench/runs/<tag>-n<N>/``; a finished point of the same code
is reused (``--force`` reruns). Wall time is the whole call a user makes (start-up included); each
point's summary records the machine, versions, threads and the load average when it started.
"""
from __future__ import annotations

import csv
import logging
import math
import os
import time
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core import diagnostics as dg
from expansion.core import pool
from expansion.core import reference
from expansion.core.reference import EARLY, FIT_DEGREE, FIT_WINDOW, WINDOW
from expansion.core.errors import InputError
from expansion.core.record import write_csv
from expansion.core.scene import Scene

log = logging.getLogger(__name__)

END = 0.95               # the bench runs to t = END L (the minimum's fit window needs it)
TARGETS = (0.05, 0.03, 0.02, 0.01, 0.005)
RESOLVES = 5.0   # a target is ranked only where the reference is at least this many times more accurate
METRICS = {"err_early": "early", "err_hist": "history", "err_tmax": "t_max", "err_kmax": "K_max", "err_tmin": "t_min",
           "err_kmin": "K_min"}
REF_KEYS = {"err_tmax": "t_max_L", "err_kmax": "K_max_M", "err_tmin": "t_min_L", "err_kmin": "K_min_M"}
PLUGIN_SIZES = {"grid": (12, 24, 48, 96, 192), "particles": (16, 32, 64, 128)}


def label_of(method: str) -> str:
    """A method's name in the tables: as the paper writes it (a plugin's own label)."""
    return api.get(method).label


# -- the sweep -------------------------------------------------------------------------

def sweep_points(quick: bool = False, methods: tuple = ()) -> list[dict]:
    """(method, n, params, setting) of every point; ``quick``: the sizes that take seconds;
    ``methods``: only these methods' points (a plugin's: PLUGIN_SIZES, its default settings)."""
    pts = []

    def add(method, sizes, setting, **params):
        for n in sizes:
            if not quick or n <= (32 if method in ("spam", "spam_m") else 48):
                pts.append(dict(method=method, n=n, params=params, setting=setting))

    for m in ("spam", "spam_m"):
        add(m, (16, 24, 32, 48, 64, 96, 128), "dt 0.05", dt=0.05)
        add(m, (32, 64, 128), "dt 0.1", dt=0.1)
        add(m, (32, 64, 128), "dt 0.2", dt=0.2)
    add("euler", (12, 24, 48, 96), "eta 0.05 rk4", eta=0.05, integrator="rk4")
    add("euler", (12, 24, 48, 96, 192), "eta 0.05 rkl2", eta=0.05)
    add("euler", (12, 24, 48, 96, 192), "eta 0.10 rkl2", eta=0.10)
    add("lagrange", (12, 24, 48, 96, 192), "cfl 0.6")
    add("lagrange", (24, 48, 96, 192), "cfl 0.3", cfl=0.3)
    add("lagrange", (48, 96, 192), "no limiter", limiter="none")
    add("fv", (12, 24, 48, 96, 192), "cfl 0.8")
    for name in methods:
        if not api.get(name).built_in:
            add(name, PLUGIN_SIZES[api.layout(name)], "defaults")
    if methods:
        pts = [p for p in pts if p["method"] in methods]
    return pts


def bench_scene() -> Scene:
    """K alone to t/L = END: what the errors need, nothing else."""
    return Scene(name="bench", stop="t-end", t_end_tau=END, quantities=("K",))


def point_folder(root: Path, pt: dict) -> Path:
    return Path(root) / "bench" / "runs" / api.default_out(pt["method"], pt["n"], bench_scene(), ".", **pt["params"]).name


def _run(pt: dict, root, threads: int | None = None):
    extra = api.threads(pt["method"], threads)
    return api.run(pt["method"], pt["n"], scene=bench_scene(), out=point_folder(Path(root), pt), **pt["params"], **extra)



POINTS = pool.Rows(run=_run, folder=point_folder, read=pool.read_record)


# -- the reference and the errors ----------------------------------------------------------

def load_reference(folder=None) -> dict:
    """The continuum reference (shipped, or ``folder``'s): s, k, k_err, extrema, history_err."""
    try:
        c = reference.continuum(None if folder is None else str(folder))
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"no continuum reference ({exc}); run `expansion reference --install`") from None
    meta = c["meta"]
    return dict(s=c["s"], k=c["k"], k_err=c["k_err"], extrema={k: v["value"] for k, v in meta["extrema"].items()},
                extrema_err={k: v["err"] for k, v in meta["extrema"].items()}, history_err=meta["history_err"],
                early_err=meta["early_err"], levels=meta["levels"], scheme=meta.get("scheme"),
                history_sizes=meta.get("history_sizes", meta["levels"]), early_sizes=meta.get("early_sizes", meta["levels"]),
                sizes={k: v.get("sizes", meta["levels"]) for k, v in meta["extrema"].items()})


def uncertainty(ref: dict, metric: str) -> float:
    """The reference's own relative uncertainty for ``metric``."""
    if metric == "err_hist":
        return ref["history_err"]
    if metric == "err_early":
        return ref["early_err"]
    key = REF_KEYS[metric]
    return ref["extrema_err"][key] / abs(ref["extrema"][key])


def extrema_of(rec) -> dict:
    """A run's t_max/L, K_max/M, t_min/L, K_min/M, found as the reference's are."""
    m = rec.meta
    e = dg.refined_extrema(rec.t / m["L"], rec["K"] / m["M"], window=FIT_WINDOW, degree=FIT_DEGREE)
    return dict(t_max_L=e["t_max"], K_max_M=e["K_max"], t_min_L=e["t_min"], K_min_M=e["K_min"])


def errors(rec, ref: dict) -> dict:
    """The five errors of one run against the reference (see the module docstring); NaN if not measurable."""
    m = rec.meta
    s, k = rec.t / m["L"], rec["K"] / m["M"]
    out = {metric: math.nan for metric in METRICS}
    inside = s <= WINDOW * (1 + 1e-9)
    scale = np.max(ref["k"][ref["s"] <= WINDOW])
    if s[-1] >= WINDOW * (1 - 1e-9):
        kref = dg.interp_cubic(ref["s"], ref["k"], s[inside])
        out["err_hist"] = float(np.max(np.abs(k[inside] - kref)) / scale)
        early = s <= EARLY * (1 + 1e-9)
        out["err_early"] = float(np.max(np.abs(k[early] - dg.interp_cubic(ref["s"], ref["k"], s[early]))) / scale)
    ext = extrema_of(rec)
    for metric, key in REF_KEYS.items():
        if ext[key] is not None and ref["extrema"].get(key):
            out[metric] = abs(ext[key] - ref["extrema"][key]) / abs(ref["extrema"][key])
    return out


# -- the front -------------------------------------------------------------------------------

def cheapest(rows: list[dict], target: float, metric: str = "err_hist", method: str | None = None) -> dict | None:
    """The row of least wall time whose ``metric`` is at most ``target`` (of ``method``, if given)."""
    ok = [r for r in rows if (method is None or r["method"] == method) and r["status"] == "ok"
          and math.isfinite(r[metric]) and r[metric] <= target]
    return min(ok, key=lambda r: r["wall_s"]) if ok else None


def pareto_front(rows: list[dict], metric: str = "err_hist") -> list[dict]:
    """The points no other point beats on both wall time and error, cheapest first."""
    pts = sorted((r for r in rows if r["status"] == "ok" and math.isfinite(r[metric])),
                 key=lambda r: (r["wall_s"], r[metric]))
    front, best = [], math.inf
    for r in pts:
        if r[metric] < best:
            front.append(r)
            best = r[metric]
    return front


# -- the whole part --------------------------------------------------------------------------

CSV_FIELDS = ["method", "setting", "flags", "n", "N", "dt", "steps", "evaluations", "wall_s", "loop_s", *METRICS,
              "K_max_over_M", "t_max_over_L", "status", "reused", "threads", "load1_at_start", "cpu", "cores",
              "expansion", "lammps", "pyro", "numpy", "numba", "python", "code", "commit", "folder"]


def _row(pt: dict, rec, reused: bool, ref: dict, root: Path) -> dict:
    m = rec.meta
    mach, v = m.get("machine", {}), m.get("versions", {})
    ext = extrema_of(rec)
    flags = " ".join(f"--{k.replace('_', '-')} {v}" for k, v in pt["params"].items())
    return dict(method=pt["method"], setting=pt["setting"], flags=flags, n=pt["n"], N=m["N"], dt=m.get("dt"), steps=m.get("steps"),
                evaluations=m.get("evaluations"), wall_s=m["wall_s"], loop_s=m.get("loop_s"), **errors(rec, ref),
                K_max_over_M=ext["K_max_M"], t_max_over_L=ext["t_max_L"], status=m["status"], reused=reused,
                threads=m.get("threads"), load1_at_start=m.get("load1_at_start"), cpu=mach.get("cpu"),
                cores=mach.get("cores"), expansion=v.get("expansion"), lammps=v.get("lammps"), pyro=v.get("pyro"),
                numpy=v.get("numpy"), numba=v.get("numba"), python=v.get("python"),
                code=(m.get("code") or {}).get("hash"), commit=(m.get("code") or {}).get("commit"),
                folder=str(point_folder(root, pt)))


def run_sweep(root: str | os.PathLike = "results", quick: bool = False, force: bool = False,
              reference_data: dict | None = None, points: list[dict] | None = None, stale: bool = False,
              rerun: tuple = (), methods: tuple = (), scheduler: str | None = None) -> tuple[list[dict], dict]:
    """Run (or reuse) the sweep; write bench.csv; return (rows, reference). Every row's errors are
    computed here, against the reference of now, reused runs included; ``stale``: reuse finished points of other code too (each row names the commit that ran it);
    ``rerun``: methods whose points run again (``force`` for them alone); ``scheduler``: run the
    points on a Dask cluster (:func:`expansion.core.pool.run_rows`; each point's wall time is then its
    worker's, a particle point on one thread)."""
    unknown = set(rerun) - set(api.methods())
    if unknown:
        raise InputError(f"unknown method(s) to rerun: {', '.join(sorted(unknown))}; choose from {', '.join(api.methods())}")
    root = Path(root)
    ref = reference_data if reference_data is not None else load_reference()
    log.info(f"reference: the continuum from fv levels {ref['levels']}; its uncertainty: history "
             f"{ref['history_err']:.3%} of max K/M, K_max/M {uncertainty(ref, 'err_kmax'):.3%}, "
             f"t_max/L {uncertainty(ref, 'err_tmax'):.3%}")
    for name in methods:
        api.get(name)                  # an unknown or broken method: one line, before any run
    pts = [dict(pt, layout=api.layout(pt["method"]), weight=api.weight(pt["method"])) for pt in
           (points if points is not None else sweep_points(quick, methods))]
    done = {}
    start = time.perf_counter()

    def report(pt, rec, reused=False):
        row = done[id(pt)] = _row(pt, rec, reused, ref, root)
        log.info(f"[{len(done)}/{len(pts)}] {label_of(pt['method'])} {pt['setting']} n = {pt['n']}: "
                 f"history {row['err_hist']:.2%}, K_max {row['err_kmax']:.2%}, t_max {row['err_tmax']:.2%}, "
                 f"{row['wall_s']:.1f} s{' (reused)' if reused else ''}")

    pending = pool.unfinished(pts, lambda pt: None if force or pt["method"] in rerun else api.finished(
        point_folder(root, pt), pt["method"], bench_scene(), stale=stale, **pt["params"]),
        lambda pt, rec: report(pt, rec, True))
    def fail(pt, exc):
        done[id(pt)] = dict({k: None for k in CSV_FIELDS}, **{k: math.nan for k in METRICS}, method=pt["method"],
                            setting=pt["setting"], n=pt["n"], wall_s=math.nan, status="failed",
                            folder=str(point_folder(root, pt)))

    # here: one at a time, in order, each timed alone
    failures = pool.run_rows(pending, POINTS, root, report, jobs=1, scheduler=scheduler, failed=fail,
                             ordered=True)
    rows = [done[id(pt)] for pt in pts]
    bench = root / "bench"
    bench.mkdir(parents=True, exist_ok=True)
    write_csv(bench / "bench.csv", rows, CSV_FIELDS)
    log.info(f"sweep: {len(rows)} points in {time.perf_counter() - start:.0f} s -> {bench / 'bench.csv'}")
    pool.raise_failures(failures, len(pts))
    return rows, ref


def read_csv(path: Path) -> list[dict]:
    """bench.csv back as rows with numbers as numbers."""
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            for k in ("n", "N", "steps", "evaluations", "threads", "cores"):
                r[k] = int(float(r[k])) if r.get(k) not in (None, "") else None
            for k in ("dt", "wall_s", "loop_s", *METRICS, "K_max_over_M", "t_max_over_L", "load1_at_start"):
                r[k] = float(r[k]) if r.get(k) not in (None, "") else math.nan
            r["reused"] = r.get("reused") == "True"
            rows.append(r)
    return rows
