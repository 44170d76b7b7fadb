"""`expansion bench --part riemann`: run time against the exact error on the double shock tube.

The sinusoid's front (:mod:`expansion.studies.bench.sweep`) measures each method against an
extrapolated continuum; this one against an exact answer (docs/physics.md 8): each point runs the
``riemann`` scene (to t = 0.2 L) one at a time, timed alone, into
``results/bench/riemann-runs/<tag>-n<N>/``, and its error is the summary's ``exact_error`` (``L1_rho``
by default; ``L1_u``, ``L1_P``, or ``K_end``: |K(0.2 L)/K_exact - 1|). ``results/bench/riemann.csv``
holds the points, :func:`pareto_front` (the sweep's) gives the front, and ``expansion advise
--scene riemann --error E`` answers from it.
"""
from __future__ import annotations

import csv
import logging
import math
import time
from pathlib import Path

import expansion.api as api
from expansion.core import pool
from expansion.core.record import write_csv
from expansion.core.scene import Scene
from expansion.core import text
from expansion.core.text import table
from expansion.studies.bench.sweep import cheapest, label_of, pareto_front

log = logging.getLogger(__name__)

METRICS = ("L1_rho", "L1_u", "L1_P", "K_end")
SIZES = {"grid": (32, 64, 128, 256), "particles": (32, 64, 128)}
QUICK = {"grid": 64, "particles": 32}
CSV_FIELDS = ["method", "setting", "flags", "n", "N", "steps", "wall_s", *METRICS, "status", "reused", "threads",
              "cpu", "cores", "code", "commit", "folder"]


def points(quick: bool = False, methods: tuple = ()) -> list[dict]:
    """Every point: the methods' defaults (Euler at both viscosities) at SIZES; a plugin at its layout's sizes."""
    out = []
    for _, method, params in api.series(methods):
        setting = " ".join(f"{k} {text.setting(v)}" for k, v in params.items()) or "defaults"
        layout = api.layout(method)
        for n in SIZES[layout]:
            if not quick or n <= QUICK[layout]:
                out.append(dict(method=method, params=params, setting=setting, n=n, layout=layout,
                                weight=api.weight(method)))
    return out


def folder(root: Path, pt: dict) -> Path:
    return Path(root) / "bench" / "riemann-runs" / api.default_out(pt["method"], pt["n"], Scene.riemann(), ".",
                                                                   **pt["params"]).name


def _run(pt: dict, root, threads: int | None = None):
    return api.run(pt["method"], pt["n"], scene=Scene.riemann(), out=folder(Path(root), pt), **pt["params"],
                   **api.threads(pt["method"], threads))


POINTS = pool.Rows(run=_run, folder=folder, read=pool.read_record)


def row(pt: dict, meta: dict, reused: bool, root: Path) -> dict:
    e = meta.get("exact_error") or {}
    mach, code = meta.get("machine", {}), meta.get("code") or {}
    return dict(method=pt["method"], setting=pt["setting"],
                flags=" ".join(f"--{k.replace('_', '-')} {v}" for k, v in pt["params"].items()), n=pt["n"],
                N=meta.get("N"), steps=meta.get("steps"), wall_s=meta.get("wall_s", math.nan),
                **{k: e.get(k, math.nan) for k in METRICS[:3]},
                K_end=abs(e["K_end_rel"]) if e.get("K_end_rel") is not None else math.nan, status=meta["status"],
                reused=reused, threads=meta.get("threads"), cpu=mach.get("cpu"), cores=mach.get("cores"),
                code=code.get("hash"), commit=code.get("commit"), folder=str(folder(root, pt)))


def run_riemann_front(root: str = "results", quick: bool = False, force: bool = False, stale: bool = False,
                      methods: tuple = ()) -> list[dict]:
    """Run (or reuse) the points one at a time; write results/bench/riemann.csv; return its rows."""
    root = Path(root)
    pts = points(quick, methods)
    done = {}
    start = time.perf_counter()

    def report(pt, rec, reused=False):
        r = done[id(pt)] = row(pt, rec.meta, reused, root)
        log.info(f"[{len(done)}/{len(pts)}] {pt['method']} {pt['setting']} n = {pt['n']}: L1_rho {r['L1_rho']:.3g}, "
                 f"{r['wall_s']:.2f} s{' (reused)' if reused else ''}")

    pending = pool.unfinished(pts, lambda pt: None if force else api.finished(
        folder(root, pt), pt["method"], Scene.riemann(), stale=stale, **pt["params"]),
        lambda pt, rec: report(pt, rec, True))

    def fail(pt, exc):
        done[id(pt)] = dict({k: None for k in CSV_FIELDS}, **{k: math.nan for k in METRICS}, method=pt["method"],
                            setting=pt["setting"], n=pt["n"], wall_s=math.nan, status="failed")

    failures = pool.run_rows(pending, POINTS, root, report, jobs=1, failed=fail, ordered=True)
    rows = [done[id(pt)] for pt in pts]
    (root / "bench").mkdir(parents=True, exist_ok=True)
    write_csv(root / "bench" / "riemann.csv", rows, CSV_FIELDS)
    log.info(f"riemann front: {len(rows)} points in {time.perf_counter() - start:.0f} s -> {root / 'bench' / 'riemann.csv'}")
    pool.raise_failures(failures, len(pts))
    return rows


TARGETS = (0.05, 0.02, 0.01, 0.005)


def read_rows(path: Path) -> list[dict]:
    """riemann.csv back as rows with numbers as numbers."""
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            for k in ("n", "N", "steps", "threads", "cores"):
                r[k] = int(float(r[k])) if r.get(k) not in (None, "") else None
            for k in ("wall_s", *METRICS):
                r[k] = float(r[k]) if r.get(k) not in (None, "") else math.nan
            r["reused"] = r.get("reused") == "True"
            rows.append(r)
    return rows


def front_md(rows: list[dict], metric: str = "L1_rho") -> list[str]:
    """The riemann section of BENCH.md: the cheapest measured run per method at each target of
    ``metric`` (against the exact solution: no reference uncertainty bounds the targets), and the
    Pareto front."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    md = ["## The double shock tube: run time against the exact error", "",
          f"Each point a run of the riemann scene to t = 0.2 L ({len(rows)} points, `expansion bench --part "
          f"riemann`), its error {metric} against the exact solution (docs/physics.md 8). Cheapest measured run of "
          "each method at each target:", ""]
    lines = []
    for m in methods:
        cells = []
        for t in TARGETS:
            best = cheapest(rows, t, metric, m)
            cells.append(f"{best['wall_s']:.3g} s (n = {best['n']}{', ' + best['setting'] if best['setting'] != 'defaults' else ''})"
                         if best else "not reached")
        ok = [r for r in rows if r["method"] == m and r["status"] == "ok" and math.isfinite(r[metric])]
        least = min(ok, key=lambda r: r[metric]) if ok else None
        cells.append(f"{least[metric]:.3g} (n = {least['n']}, {least['wall_s']:.3g} s)" if least else "-")
        lines.append([label_of(m)] + cells)
    md += table(["method"] + [f"{t:.1%}" for t in TARGETS] + ["least error measured"], lines)
    front = pareto_front(rows, metric)
    md += ["", "The Pareto front (no other point is both cheaper and more accurate): " + "; ".join(
        f"{label_of(r['method'])} {r['setting']} n = {r['n']} ({r[metric]:.3g} in {r['wall_s']:.3g} s)" for r in front)
        + ".", ""]
    return md
