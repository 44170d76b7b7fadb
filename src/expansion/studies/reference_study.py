"""`expansion reference`: the continuum yardstick (docs/physics.md 7) from a ladder of fv runs.

Each level runs ``fv`` (pyro-hydro, the default settings) on the ``reference`` scene: K after every
step to t = L, the steps set by the CFL limit alone, so every level uses the same scheme at the same
Courant numbers. Then:

1. Each level's K/M against s = t/L goes onto a common grid (DS = 1/200, s = 0 ... 1) by the local
   cubic through four samples (interpolation error ~ (dt/L)^4, far below the differences between
   levels).
2. Richardson extrapolation point by point with the observed order p of the three finest levels,
   p = log2(|k(n/4) - k(n/2)| / |k(n/2) - k(n)|) in the max norm over s <= WINDOW;
   k_inf = k(n) + (k(n) - k(n/2)) / (2^p - 1).
3. The uncertainty is the spread of the estimates, not a formula: at each s, the largest distance
   of k_inf from the same extrapolation done one level coarser and from the finest pair
   extrapolated with the order of the coarser triple (at least the round-off floor). Where the
   coarser triple gives no order in the asymptotic range (0.3-6), or there are only three levels,
   there is no second estimate (the coarser pair with the finest triple's own order reproduces
   k_inf exactly), and the uncertainty is the whole correction k_inf - k(n). A quantity whose
   finest triple has no order in the range is not extrapolated: the finest value, +- its last change.
4. The extrema: each level's first maximum and minimum by a least-squares quartic over
   |s - s_ext| <= 0.06: both are flat, and K(t) of a shock-capturing run carries step-scale wiggles
   there (relative 1e-6) that move the three-sample or local-cubic extremum by up to 2e-4 of t;
   the quartic smooths them without a bias from the peak's asymmetry (a parabola over +-0.04 shifts
   t_max by 1e-3). Each extrapolated with its own observed order, uncertain by the spread of the
   same three estimates.
5. The early history (s <= EARLY = 0.3, before the shocks form) converges at order 1.7-3; after the
   shocks the levels converge at order 0.5 to 1, so the uncertainty of the whole history is larger;
   both are reported. That early part of the curve is extrapolated on its own, with its own observed
   order, from every level that covers it (the order of the whole curve, set by the shocked part,
   would over-correct it), so the curve changes there by at most its band at s = EARLY.
6. ``--partial``: a level that has not finished (the 1024^2 one runs for hours) is not run; the
   history its checkpoint holds so far stands in for it. Each step depends only on the past, and a
   resumed run repeats the uninterrupted one step for step (tests), so those samples are final. Such a
   level gives an extremum once its history confirms it and covers the fit window past it (the
   first maximum at s ~ 0.34 by s = 0.40), the early history once it passes s = EARLY and the
   history through s = WINDOW once it passes that; the rest of the curve (past WINDOW) and the other
   extrema come from the finished levels, and the result names the levels behind each number.

The result is two small files, ``continuum.csv`` (s, K/M, its uncertainty) and ``continuum.json``
(extrema with uncertainties, orders, levels, wall times, library, settings, code), written to
``results/reference/`` and, with ``--install``, to the package (``core/data/``), which the tests,
Table I and the bench read.
"""
from __future__ import annotations

import csv
import io
import itertools
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core.convergence import richardson_ladder
from expansion.core import diagnostics as dg
from expansion.core import provenance
from expansion.core.errors import InputError
from expansion.core.problem import Problem
from expansion.core import pool
from expansion.core.record import atomic_write
from expansion.core import reference
from expansion.core.reference import DATA, DS, EARLY, FIT_DEGREE, FIT_WINDOW, KEYS_L, S_END, WINDOW
from expansion.core.scene import Scene

log = logging.getLogger(__name__)

LADDER = (64, 128, 256, 512, 1024)


def level_folder(root: Path, n: int) -> Path:
    return api.default_out("fv", n, Scene.reference(), root)


CHECKPOINTS = 32     # checkpoints per level (every L/32 time units: minutes apart at 1024^2)


class Ticker:
    """A run's progress as a line every ``every`` seconds of wall time (a log, not a bar: the long
    levels run for hours, usually in the background): simulated time reached as t/L, the rate since
    this process started on it, and the wall time that rate leaves to the expected stop.
    ``clock``: seconds (time.monotonic; a test passes its own)."""

    def __init__(self, label: str, every: float = 600.0, clock=time.monotonic):
        self.label, self.every, self.clock = label, every, clock
        self.start = self.last = None

    def __call__(self, t: float, t_total: float) -> None:
        now = self.clock()
        if self.start is None:
            self.start, self.last = (now, t), now
            return
        if now - self.last < self.every:
            return
        self.last = now
        rate = (t - self.start[1]) / max(now - self.start[0], 1e-9)       # time units per second
        left = f"about {(t_total - t) / rate / 3600:.1f} h to go" if rate > 0 else "no progress yet"
        log.info(f"{self.label}: t = {t:.6g} of {t_total:.6g} ({t / t_total:.1%}), {left}")


def run_ladder(root: Path, levels=LADDER, stale: bool = False, partial: bool = False,
               scheduler: str | None = None) -> list:
    """The ladder's Records, run where missing (finest last: the costliest), reused where finished.
    A level interrupted earlier (by this command or by ``expansion run fv --scene reference``)
    continues from its checkpoint instead of starting again: at 1024^2 that is hours of work. A
    checkpoint of other settings is refused with a message, never removed. ``partial``: an
    unfinished level is not run; the history its checkpoint holds so far stands in for it (status
    'partial'; a level with no checkpoint is left out). ``scheduler``: the missing levels run on a
    Dask cluster (:func:`expansion.core.pool.run_rows`), each from t = 0 (a checkpoint here stays
    here, untouched)."""
    recs, remote = {}, []
    for n in sorted(levels):
        folder = level_folder(root, n)
        rec = api.finished(folder, "fv", Scene.reference(), stale=stale)
        if rec is None and partial:
            rec = api.checkpointed(folder, "fv", n, Scene.reference())
            if rec is None:
                log.warning(f"reference: fv n = {n} has neither finished nor a checkpoint; left out")
                continue
            log.info(f"reference: fv n = {n} unfinished: its checkpoint's history to t/L = "
                     f"{rec.meta['t_end'] / rec.meta['L']:.4f} ({rec.meta['steps']} steps) gives the extrema it covers")
            recs[n] = rec
            continue
        if rec is None and scheduler:
            remote.append(dict(method="fv", n=n, layout="grid", weight=api.weight("fv")))
            continue
        if rec is None:
            resume = api.checkpoint_file(folder).exists()
            log.info(f"reference: {'resuming' if resume else 'running'} fv n = {n}"
                     f"{' from its checkpoint' if resume else ''} (the largest level takes hours here)")
            rec = api.run("fv", n, scene=_scene(n), out=folder, resume=resume,
                          progress=Ticker(f"reference: fv n = {n}"))
        recs[n] = rec
        log.info(f"reference: fv n = {n}: {rec.meta['steps']} steps, {rec.meta['wall_s']:.0f} s")

    def report(row, rec):
        recs[row["n"]] = rec
        log.info(f"reference: fv n = {row['n']} (on the cluster): {rec.meta['steps']} steps, {rec.meta['wall_s']:.0f} s")
    pool.run_rows(remote, LEVELS, root, report, scheduler=scheduler)
    return [recs[n] for n in sorted(recs)]


def _scene(n: int) -> Scene:
    return Scene.reference().with_(checkpoint_every=n / CHECKPOINTS)


def _run_level(row: dict, root, threads: int | None = None):
    return api.run("fv", row["n"], scene=_scene(row["n"]), out=level_folder(Path(root), row["n"]))


def _level(root: Path, row: dict) -> Path:
    return level_folder(root, row["n"])



LEVELS = pool.Rows(run=_run_level, folder=_level, read=pool.read_record)


def on_grid(rec, s: np.ndarray) -> np.ndarray:
    """K/M of a level at s = t/L (local cubics through its samples)."""
    m = rec.meta
    return dg.interp_cubic(rec.t / m["L"], rec["K"] / m["M"], s)


def is_partial(rec) -> bool:
    """A level still running or interrupted: its checkpoint's history (:func:`run_ladder`)."""
    return rec.meta.get("status") == "partial"


def finished_levels(recs: list) -> list:
    """The levels that ran to t = L (the ones the whole curve comes from)."""
    return [r for r in recs if not is_partial(r)]


def level_extrema(rec) -> dict:
    """t_max/L, K_max/M, t_min/L, K_min/M by the quartic over +-FIT_WINDOW in s (module docstring).
    A partial level gives an extremum only once its history is confirmed and covers the whole fit
    window past it; the others are None."""
    m = rec.meta
    s = rec.t / m["L"]
    e = dg.refined_extrema(s, rec["K"] / m["M"], window=FIT_WINDOW, degree=FIT_DEGREE)
    for kind in ("max", "min"):
        if is_partial(rec) and e[f"t_{kind}"] is not None and s[-1] < e[f"t_{kind}"] + FIT_WINDOW:
            e[f"t_{kind}"] = e[f"K_{kind}"] = None
    return dict(t_max_L=e["t_max"], K_max_M=e["K_max"], t_min_L=e["t_min"], K_min_M=e["K_min"])


def build(recs: list) -> dict:
    """The continuum curve and extrema from the ladder's Records (coarse to fine, doubling). The
    curve comes from the finished levels; each extremum from the consecutive levels that give it,
    from the coarsest that does, partial ones included (the levels must stay a doubling sequence)."""
    full = finished_levels(recs)
    if len(full) < 3:
        raise InputError("the reference needs at least three finished levels of the ladder")
    if any(is_partial(r) for r in recs[:len(full)]):
        raise InputError("only the finest levels of the ladder may be unfinished")
    s = np.arange(0.0, S_END + 0.5 * DS, DS)
    curves = [on_grid(r, s) for r in full]
    if any(np.any(np.isnan(c)) for c in curves):
        raise InputError("a reference level ends before t = L")
    inside = s <= WINDOW
    orders = richardson_ladder([c[inside] for c in curves])
    curve = richardson_ladder(curves, floor=1e-12, orders=(orders["order"], orders["order_prev"]))
    k, k_err = curve["value"], curve["err"]
    p = curve["order"]
    ext = [level_extrema(r) for r in recs]
    extrema = {}
    for key in KEYS_L:
        given = [e[key] for e in ext]
        first = next((i for i, v in enumerate(given) if v is not None), len(given))   # coarse levels may lack it
        vals = list(itertools.takewhile(lambda v: v is not None, given[first:]))
        sizes = [r.meta["n"] for r in recs[first:first + len(vals)]]
        if len(vals) < 3:
            extrema[key] = dict(value=None, err=None, order=None, levels=vals, sizes=sizes)
            continue
        r = richardson_ladder(vals)
        extrema[key] = dict(value=float(r["value"]), err=float(r["err"]), order=r["order"],
                            order_prev=r["order_prev"], asymptotic=r["asymptotic"], levels=vals, sizes=sizes)
    k, k_err = k.copy(), k_err.copy()
    # The history through t/L = WINDOW, from every level that covers it, an unfinished one too (the
    # rest of the curve, past WINDOW, stays with the finished levels).
    window_extra = _covering(recs[len(full):], WINDOW)
    history_order, history_prev, history_asym = p, curve["order_prev"], curve["asymptotic"]
    if window_extra:
        fit = richardson_ladder([c[inside] for c in curves] + [on_grid(r, s[inside]) for r in window_extra], floor=1e-12)
        k[inside], k_err[inside] = fit["value"], fit["err"]
        history_order, history_prev, history_asym = fit["order"], fit["order_prev"], fit["asymptotic"]
    # Before the shocks the levels converge at their own, higher order: that part of the curve is
    # extrapolated on its own, from every level whose history covers it (an unfinished one too).
    early = s <= EARLY
    extra = _covering(recs[len(full):], EARLY)
    covering = full + extra
    early_curves = [c[early] for c in curves] + [on_grid(r, s[early]) for r in extra]
    early_fit = richardson_ladder(early_curves, floor=1e-12)
    k[early], k_err[early] = early_fit["value"], early_fit["err"]
    scale = float(np.max(k))
    return dict(s=s, k=k, k_err=k_err, history_order=history_order, history_order_prev=history_prev,
                history_asymptotic=history_asym, history_sizes=[r.meta["n"] for r in full + window_extra],
                history_err=float(np.max(k_err[inside]) / scale), early_order=early_fit["order"],
                early_order_prev=early_fit["order_prev"], early_sizes=[r.meta["n"] for r in covering],
                early_err=float(np.max(early_fit["err"]) / scale), extrema=extrema,
                levels=[r.meta["n"] for r in full], wall_s=[r.meta.get("wall_s") for r in full],
                steps=[r.meta.get("steps") for r in full], curves=curves,
                partial=[dict(n=r.meta["n"], t_end_L=r.meta["t_end"] / r.meta["L"], steps=r.meta["steps"])
                         for r in recs if is_partial(r)])


def _covering(unfinished: list, s_end: float) -> list:
    """The unfinished levels (coarse to fine) whose histories reach past s = s_end, up to the first
    that does not (the levels must stay a doubling sequence)."""
    return list(itertools.takewhile(lambda r: r.t[-1] / r.meta["L"] >= s_end + DS, unfinished))


def provenance_of(ref: dict, recs: list) -> dict:
    full = finished_levels(recs)
    m = full[-1].meta
    return dict(description="K/M against s = t/L of the inviscid continuum (docs/physics.md 7), Richardson-extrapolated "
                "from fv levels; see expansion.studies.reference_study", library=dict(pyro=m["versions"].get("pyro")),
                scheme=m.get("scheme"), params=m["params"], scene=m["scene_settings"], levels=ref["levels"],
                partial_levels=ref["partial"],
                steps=ref["steps"], wall_s=ref["wall_s"], history_order=ref["history_order"],
                history_order_prev=ref["history_order_prev"], history_err=ref["history_err"],
                history_sizes=ref["history_sizes"],
                early=EARLY, early_order=ref["early_order"], early_order_prev=ref["early_order_prev"],
                early_sizes=ref["early_sizes"], early_err=ref["early_err"],
                extrema={k: {kk: vv for kk, vv in v.items()} for k, v in ref["extrema"].items()},
                ds=DS, window=WINDOW, fit_window=FIT_WINDOW, fit_degree=FIT_DEGREE,
                code=dict(runs=[r.meta.get("code") for r in full], built_by=dict(provenance.git(), hash=provenance.code_hash())),
                machine=m.get("machine"), created=time.strftime("%Y-%m-%d %H:%M:%S"))


def write(ref: dict, meta: dict, folder: Path) -> tuple[Path, Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t_over_L", "K_over_M", "K_over_M_err"])
    for a, b, c in zip(ref["s"], ref["k"], ref["k_err"]):
        w.writerow([f"{a:.6g}", f"{b:.10g}", f"{c:.3g}"])
    csv_path = atomic_write(folder / "continuum.csv", lambda f: f.write(buf.getvalue()))
    json_path = atomic_write(folder / "continuum.json", lambda f: f.write(json.dumps(_clean(meta), indent=2) + "\n"))
    return csv_path, json_path


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def run_reference(root: str = "results", levels=LADDER, install: bool = False, stale: bool = False,
                  partial: bool = False, scheduler: str | None = None) -> dict:
    """Run (or reuse) the ladder, build the continuum, write it (and, with ``install``, ship it);
    ``partial``: unfinished levels give what their checkpoints hold instead of being run."""
    root = Path(root)
    recs = run_ladder(root, levels, stale=stale, partial=partial, scheduler=scheduler)
    ref = build(recs)
    meta = provenance_of(ref, recs)
    paths = write(ref, meta, root / "reference")
    log.info(f"reference: {paths[0]} and {paths[1]}")
    if install:
        paths = write(ref, meta, DATA)
        log.info(f"reference: installed as {paths[0]} and {paths[1]}")
    for key, e in ref["extrema"].items():
        if e["value"] is not None:
            log.info(f"  {key} = {e['value']:.6g} +- {e['err']:.2g} ({e['err'] / abs(e['value']):.2%}), observed order "
                     f"{e['order']:.2f} (levels {', '.join(map(str, e['sizes']))})")
    log.info(f"  history to t/L = {WINDOW}: observed order {ref['history_order']:.2f}, uncertainty {ref['history_err']:.3%} "
             f"of max K/M; to t/L = {EARLY}: order {ref['early_order']:.2f}, {ref['early_err']:.3%}")
    return ref


def show_exact(scene: str, as_json: bool = False) -> str:
    """The exact answer of a scene that has one (``riemann``): the star state and the wave speeds of
    the interface at x = +L/4, in units rho_L = 1, c_L = 1, and the exact K/M's growth rate."""
    problem = Problem(16, name=Scene.named(scene).problem)
    state = problem.state
    if state.exact_until_tau <= 0:
        raise InputError(f"scene {scene!r} has no exact answer; `expansion reference --show` gives the continuum")
    sol = state.solution()
    flat = sol.as_dict()
    rate = float(state.exact_K(1.0, 1.0)) / problem.mass("grid") * problem.n ** 2   # K/M per unit t/L
    flat.update(units="rho_L = 1, c_L = 1 (the dense slab; P = rho^2/2, gamma = 2)", interface="x = +L/4",
                valid_until_t_over_L=state.exact_until_tau, K_over_M_per_t_over_L=rate)
    if as_json:
        return json.dumps(_clean(flat))
    speeds = ", ".join(f"{k.replace('_speed', '')} {v:.6g}" for k, v in sol.speeds.items())
    return "\n".join([
        f"exact solution of the {scene} scene: the interface at x = +L/4 (dense gas on its left), units rho_L = 1, c_L = 1:",
        f"  p* = {sol.p_star:.6g}, u* = {sol.u_star:.6g}, rho*_left = {sol.rho_star_left:.6g}, "
        f"rho*_right = {sol.rho_star_right:.6g} ({sol.left_wave} to the left, {sol.right_wave} to the right)",
        f"  wave speeds (x/t): {speeds}",
        f"  K/M = {rate:.6g} t/L until the waves of the two interfaces meet at t = {state.exact_until_tau:.4f} L"])


def show(as_json: bool = False, folder=None) -> str:
    """The shipped (or ``folder``'s) reference: its extrema with uncertainties and its provenance."""
    try:
        meta = reference.continuum(None if folder is None else str(folder))["meta"]
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"no continuum reference at {folder or reference.DATA}: {exc}; run `expansion reference`") from None
    ext = meta["extrema"]
    flat = {k: ext[k]["value"] for k in KEYS_L}
    flat.update({f"{k}_err": ext[k]["err"] for k in KEYS_L})
    flat.update(history_err=meta["history_err"], early_err=meta["early_err"], levels=meta["levels"],
                history_sizes=meta.get("history_sizes", meta["levels"]), early_sizes=meta.get("early_sizes", meta["levels"]),
                library=meta["library"], scheme=meta["scheme"],
                orders={k: ext[k]["order"] for k in KEYS_L}, history_order=meta["history_order"], created=meta["created"],
                sizes={k: ext[k].get("sizes", meta["levels"]) for k in KEYS_L}, partial_levels=meta.get("partial_levels", []))
    if as_json:
        return json.dumps(_clean(flat))
    lines = [f"continuum reference ({meta['scheme']}, pyro {meta['library'].get('pyro')}; levels {meta['levels']}):"]
    for p in meta.get("partial_levels", []):
        lines.append(f"  and n = {p['n']} unfinished, to t/L = {p['t_end_L']:.4f} ({p['steps']} steps): the extrema it covers")
    for k in KEYS_L:
        v, e = ext[k]["value"], ext[k]["err"]
        lines.append(f"  {k:8s} = {v:.6g} +- {e:.2g} ({e / abs(v):.2%}), observed order {ext[k]['order']:.2f}, "
                     f"levels {', '.join(map(str, ext[k].get('sizes', meta['levels'])))}")
    lines.append(f"  history: K/M(t/L) to +- {meta['history_err']:.3%} of its maximum up to t/L = {meta['window']} "
                 f"(observed order {meta['history_order']:.2f}, levels "
                 f"{', '.join(map(str, meta.get('history_sizes', meta['levels'])))}); before the shocks, to t/L = "
                 f"{meta['early']}: +- "
                 f"{meta['early_err']:.3%} (order {meta['early_order']:.2f}, levels "
                 f"{', '.join(map(str, meta.get('early_sizes', meta['levels'])))})")
    return "\n".join(lines)
