"""`expansion stress --part disorder`: when conventional SPAM's particles fall out of order.

The particle kinetic energy K_particles = sum m v^2 / 2 holds the hydrodynamic K (the kinetic
energy of the smoothed velocity field, :mod:`expansion.core.diagnostics`) plus the particles' fluctuations about it.
In an ordered flow the difference is the smoothing's alone: f = (K_particles - K) / K_particles
stays near 1% (0.9-1.5% in every run below, before the onset). Disorder is f growing beyond it.

Onset: the first time f exceeds the larger of ONSET = 3% (twice the largest smooth value seen at
64^2 and above) and twice f_smooth (the median of f over t/L in [0.05, 0.15]: the smoothing's share
is larger where h/L is, at 32^2). Growth: the e-folding time of f - f_smooth from the onset level to
the larger of 10% and three times that level, in time units and in units of L.

Runs (the Table I problem to t = 0.45 L, K at every sample): SPAM at 32^2 ... 512^2 (512^2 on 2 MPI
ranks), at 64^2 and 128^2 also with dt 0.1 and 0.05 and with the lepton pair style, at 128^2 with
the lattice jittered by 1e-9, 1e-6, 1e-3 of the spacing (seeded); SPAM_M at 64^2 ... 256^2 beside
them. ``full=False`` (the default) runs the sizes to 128^2 only.

Output: results/stress/DISORDER.md, disorder.csv, disorder.png (onset t/L against L).
"""
from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

import expansion.api as api
import expansion.plotting as plotting
from expansion.core import pool
from expansion.core.problem import Problem
from expansion.core.provenance import stamp
from expansion.core.record import Record, atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.core.text import number, table

log = logging.getLogger(__name__)

ONSET = 0.03          # f = (K_particles - K) / K_particles crossing this marks the onset
GROWN = 0.10          # ... and this, the end of the growth window
T_END_TAU = 0.45      # past every onset measured, before the first minimum
SIZES = (32, 64, 128, 256, 512)
QUICK_MAX = 128
ON_RANKS = 512        # rows this large run on pool.MPI_RANKS MPI ranks


def scene(L: float) -> Scene:
    return Scene.table1().with_(t_end=round(T_END_TAU * L, 6), k_every=1)


def rows(full: bool = False) -> list[dict]:
    """The runs: (label, method, n, params, problem) with the variant they belong to."""
    out = []

    def add(variant, method, n, params=None, problem=None):
        if full or n <= QUICK_MAX:
            out.append(dict(variant=variant, method=method, n=n, params=params or {}, problem=problem or {},
                            layout="particles", weight=api.weight(method), mpi=pool.MPI_RANKS if n >= ON_RANKS else 0))

    for n in SIZES:
        add("SPAM, dt 0.2, table", "spam", n)
    for n in (64, 128):
        for dt in (0.1, 0.05):
            add(f"SPAM, dt {dt:g}, table", "spam", n, dict(dt=dt))
        add("SPAM, dt 0.2, lepton", "spam", n, dict(pair_style="lepton"))
    for amp in (1e-9, 1e-6, 1e-3):
        add(f"SPAM, jitter {amp:g}", "spam", 128, problem=dict(jitter=amp, seed=1))
    for n in (64, 128, 256):
        add("SPAM_M", "spam_m", n)
    return out


def onset(t: np.ndarray, K: np.ndarray, Kp: np.ndarray, L: float) -> dict:
    """The onset and growth of f = (K_p - K)/K_p (module docstring); times in time units."""
    s = t / L
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(Kp > 0, (Kp - K) / Kp, 0.0)
    early = (s >= 0.05) & (s <= 0.15)
    smooth = float(np.median(f[early])) if early.any() else math.nan

    def first(level):
        hit = np.nonzero((f > level) & (s > 0.05))[0]
        if not len(hit):
            return None
        i = hit[0]
        return float(t[i - 1] + (level - f[i - 1]) * (t[i] - t[i - 1]) / (f[i] - f[i - 1]))

    level = max(ONSET, 2.0 * smooth) if math.isfinite(smooth) else ONSET
    top = max(GROWN, 3.0 * level)
    t3, t10 = first(level), first(top)
    efold = (t10 - t3) / math.log((top - smooth) / (level - smooth)) if t3 is not None and t10 is not None else None
    return dict(f_smooth=smooth, f_max=float(f.max()) if len(f) else math.nan, level=level, t_onset=t3, s_onset=t3 / L if t3 is not None else None, t_grown=t10,
                efold=efold, efold_L=efold / L if efold is not None else None)


def _folder(root: Path, row: dict) -> Path:
    L = Problem(row["n"]).box("particles")
    return api.default_out(row["method"], row["n"], scene(L), root, problem=row["problem"], **row["params"])


def _run(row: dict, root: str, threads: int | None = None) -> dict:
    L = Problem(row["n"]).box("particles")
    out = _folder(Path(root), row)
    sc = scene(L)
    if row["mpi"]:
        pool.run_on_ranks(row, out, extra=["--t-end", repr(sc.t_end), "--k-every", "1"])
        rec = api.finished(out, row["method"], sc, stale=True, **row["params"])   # the run just written
    else:
        extra = api.threads(row["method"], threads)
        rec = api.run(row["method"], row["n"], scene=sc, out=out, problem=row["problem"] or None,
                      **row["params"], **extra)
    return _summary(rec)


def _read(row: dict, out: Path) -> dict:
    return _summary(Record.load(out))


def _summary(rec) -> dict:
    if rec is None:
        return dict(status="no result", wall_s=None, L=None)
    m = rec.meta
    return dict(status=m["status"], wall_s=m["wall_s"], L=m["L"], energy_drift=m.get("energy_drift"),
                **onset(rec.t, rec["K"], rec["K_particles"], m["L"]))


ROWS = pool.Rows(run=_run, folder=_folder, read=_read)


def run_disorder(root: str = "results", full: bool = False, jobs: int = 2, stale: bool = False,
                 scheduler: str | None = None) -> Path:
    """Run (or reuse) the rows; write results/stress/DISORDER.md, disorder.csv, disorder.png."""
    root_p = Path(root)
    todo = rows(full)
    start = time.perf_counter()
    done = []

    def report(row, summary, reused=False):
        row.update(summary, run="reused" if reused else "ran")
        done.append(row)
        log.info(f"[{len(done)}/{len(todo)}] {row['variant']} n = {row['n']}: onset t/L "
                 f"{number(row.get('s_onset'))}, e-folding {number(row.get('efold'))} ({row['run']})")

    pending = pool.unfinished(todo, lambda r: api.finished(
        _folder(root_p, r), r["method"], scene(Problem(r["n"]).box("particles")), stale=stale,
        problem=r["problem"] or None, **r["params"]), lambda r, rec: report(r, _summary(rec), True))
    pool.run_rows(pending, ROWS, root, report, jobs=max(1, jobs), scheduler=scheduler)
    pool.in_order(done, todo)
    return _write(done, root_p / "stress", time.perf_counter() - start, full)


def _write(done, folder: Path, wall: float, full: bool) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    fields = ["variant", "method", "n", "L", "status", "f_smooth", "f_max", "level", "t_onset", "s_onset", "t_grown", "efold",
              "efold_L", "energy_drift", "wall_s", "run"]
    write_csv(folder / "disorder.csv", [{k: r.get(k) for k in fields} for r in done], fields)
    series = {}
    for r in done:
        if r.get("s_onset") is not None and not r["problem"]:
            series.setdefault(r["variant"], []).append((r["L"], r["s_onset"]))
    png = plotting.onset_png(series, folder / "disorder.png")
    cmd = "expansion stress --part disorder" + (" --full" if full else "")
    md = ["# The onset of particle disorder in SPAM", "",
          stamp(cmd), "",
          f"f = (K_particles - K) / K_particles; f_smooth its median over t/L in [0.05, 0.15] (the smoothing's "
          f"share in an ordered flow); onset: f crosses the level, the larger of {ONSET:g} and 2 f_smooth; "
          f"e-folding: of f - f_smooth from the level to the larger of {GROWN:g} and three times it. "
          f"Runs to t = {T_END_TAU:g} L.", ""]
    md += table(["variant", "n", "L", "status", "f_smooth", "largest f", "level", "onset t", "onset t/L", "e-folding time",
                 "e-folding / L"],
                [[r["variant"], r["n"], number(r.get("L")), r["status"], number(r.get("f_smooth"), "{:.3g}"),
                  number(r.get("f_max"), "{:.3g}"), number(r.get("level"), "{:.3g}"), number(r.get("t_onset")),
                  number(r.get("s_onset"), "{:.3f}"), number(r.get("efold")), number(r.get("efold_L"), "{:.3f}")]
                 for r in done])
    md += ["", "![onset t/L against L](disorder.png)", ""] + _findings(done) + \
          ["", f"Wall time of this invocation: {wall:.0f} s (reused rows count nothing)."]
    path = atomic_write(folder / "DISORDER.md", lambda f: f.write("\n".join(md) + "\n"))
    log.info(f"wrote {path}, {folder / 'disorder.csv'} and {png}")
    return path


def _findings(done) -> list[str]:
    """Statements computed from the rows above (none is written unless its rows exist)."""
    lines = []
    base = sorted((r for r in done if r["variant"] == "SPAM, dt 0.2, table" and r.get("t_onset") is not None),
                  key=lambda r: r["n"])
    if len(base) >= 2:
        a, b = base[0], base[-1]
        lines.append(f"- From n = {a['n']} to {b['n']} the onset moves from t/L = {a['s_onset']:.3f} to "
                     f"{b['s_onset']:.3f} (t = {a['t_onset']:.4g} to {b['t_onset']:.4g}); the e-folding time from "
                     f"{number(a.get('efold'))} to {number(b.get('efold'))} time units ({number(a.get('efold_L'), '{:.3f}')} to "
                     f"{number(b.get('efold_L'), '{:.3f}')} L).")
    for n in (64, 128):
        ref = next((r for r in base if r["n"] == n), None)
        var = [r for r in done if r["n"] == n and r["method"] == "spam" and r["variant"] != "SPAM, dt 0.2, table"
               and not r["problem"] and r.get("s_onset") is not None]
        if ref and var:
            lines.append(f"- n = {n}: onset t/L {ref['s_onset']:.3f} at dt 0.2 with the table; "
                         + ", ".join(f"{r['variant'].removeprefix('SPAM, ')} {r['s_onset']:.3f}" for r in var) + ".")
    jit = [r for r in done if r["problem"] and r.get("s_onset") is not None]
    ref = next((r for r in base if r["n"] == 128), None)
    if jit and ref:
        lines.append("- n = 128, jittered lattice: " + ", ".join(f"{r['variant'].removeprefix('SPAM, ')} "
                     f"{r['s_onset']:.3f}" for r in jit) + f", against {ref['s_onset']:.3f} unperturbed.")
    sm = [r for r in done if r["method"] == "spam_m"]
    if sm:
        lines.append("- SPAM_M: " + ", ".join(f"n = {r['n']} onset t/L {number(r.get('s_onset'), '{:.3f}')}"
                                              for r in sm) + " ('-': f never reached the threshold).")
    return lines
