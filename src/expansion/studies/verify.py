"""`expansion verify --scene riemann|free-expansion`: every method scored where an exact answer exists.

* ``riemann``, the periodic double shock tube (docs/physics.md 8): every method on a ladder of sizes
  (grids 32^2 ... 256^2, particles 32^2 ... 256^2 about), each run's L1 errors of rho, u and P at
  t = 0.2 L against the exact solution and its K(t)/M against the exact K(t)/M; the observed order
  between successive sizes and over all of them (the slope of log error against log n); the shock
  of every method's largest run against the Rankine-Hugoniot jump, with its width in units of h
  (conventional SPAM's shock rests on its particles' thermal motion); a figure of rho, u and P
  against x/L at each method's largest size beside the exact solution.
* ``free-expansion`` (section 6): every method at 64^2 and 128^2 to 2 tau: the coarse-grained
  entropy's rise by tau and 2 tau against ln 4, the energy drift, what the grids' floor gas adds
  and what their positivity and remap steps move, the front on the centre line against the exact
  rarefaction into vacuum, the steps and the wall time.

Rows run (or are reused, as Table I's) in ``results/<scene>/<tag>-n<N>/``; the pages are
``results/verify/RIEMANN.md`` (with ``riemann.csv``, ``riemann.png``) and
``results/verify/FREE_EXPANSION.md`` (``free_expansion.csv``). ``--quick``: the sizes that take
seconds. Every number on the pages is read from the runs' summaries and fields; nothing is tuned.
"""
from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import numpy as np

import expansion.api as api
import expansion.plotting as plotting
from expansion.core import convergence, exact, pool
from expansion.core.errors import InputError
from expansion.core.problem import Problem
from expansion.core.provenance import stamp
from expansion.core.record import Record, atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.core.text import cell, number, plus_minus, table

log = logging.getLogger(__name__)

SIZES = {"riemann": {"grid": (32, 64, 128, 256), "particles": (32, 64, 128, 256)},
         "free-expansion": {"grid": (64, 128), "particles": (64, 128)}}
QUICK = {"riemann": {"grid": 64, "particles": 64}, "free-expansion": {"grid": 64, "particles": 64}}
SCENES = {"riemann": Scene.riemann, "free-expansion": Scene.free_expansion}
PAGES = {"riemann": "RIEMANN.md", "free-expansion": "FREE_EXPANSION.md"}


def scene_of(name: str) -> Scene:
    if name not in SCENES:
        raise InputError(f"verify has no scene {name!r}; choose from {', '.join(SCENES)}")
    return SCENES[name]().with_(images=())


def rows(scene: str, quick: bool = False, methods: tuple = ()) -> list[dict]:
    """The runs: every method's main setting (and a plugin's, with its defaults) at the scene's sizes."""
    out = []
    for label, method, params in api.series(methods, main_only=True):
        layout = api.layout(method)
        for n in SIZES[scene][layout]:
            if quick and n > QUICK[scene][layout]:
                continue
            out.append(dict(label=label, method=method, params=params, n=n, layout=layout, scene=scene,
                            weight=api.weight(method)))
    return out


def folder(root: Path, row: dict) -> Path:
    return api.default_out(row["method"], row["n"], scene_of(row["scene"]), root, **row["params"])


def _run_row(row: dict, root: str, threads: int | None = None) -> dict:
    extra = api.threads(row["method"], threads)
    return api.run(row["method"], row["n"], scene=scene_of(row["scene"]), out=folder(Path(root), row),
                   **row["params"], **extra).meta


def _read_row(row: dict, out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


ROWS = pool.Rows(run=_run_row, folder=folder, read=_read_row)


def run_verify(root: str = "results", scene: str = "riemann", quick: bool = False, jobs: int = 2,
               force: bool = False, stale: bool = False, methods: tuple = (),
               scheduler: str | None = None) -> Path:
    """Run (or reuse) the scene's rows and write its page (module docstring); the page's path."""
    sc = scene_of(scene)
    root_p = Path(root)
    todo = rows(scene, quick, methods)
    start = time.perf_counter()
    done = []

    def report(row, meta, reused=False):
        row["meta"] = meta
        done.append(row)
        log.info(f"[{len(done)}/{len(todo)}] {row['label']} n = {row['n']}: {meta['status']}, "
                 f"{'reused' if reused else number(meta.get('wall_s'), '{:.1f}') + ' s'}")

    pending = pool.unfinished(todo, lambda r: None if force else api.finished(
        folder(root_p, r), r["method"], sc, stale=stale, **r["params"]), lambda r, rec: report(r, rec.meta, True))
    failures = pool.run_rows(pending, ROWS, root, report, jobs=max(1, jobs), scheduler=scheduler,
                             failed=lambda row, exc: report(row, pool.failed_meta(row, exc)))
    pool.in_order(done, todo)
    wall = time.perf_counter() - start
    where = f"--scheduler {scheduler}" if scheduler else f"--jobs {jobs}"
    command = f"expansion verify --scene {scene}" + (" --quick" if quick else "")
    writer = _riemann_page if scene == "riemann" else _free_page
    path = writer(done, root_p, root_p / "verify", command, wall, where)
    log.info(f"wrote {path}")
    pool.raise_failures(failures, len(todo))
    return path


def _stamp(command: str) -> str:
    return stamp(command)


# -- the double shock tube -------------------------------------------------------------------

ERRORS = ("L1_rho", "L1_u", "L1_P")


def orders(points: list[tuple[int, float]]) -> dict:
    """Observed orders of an error against size n: between successive sizes, log(e_a/e_b)/log(n_b/n_a),
    and over all of them, minus the least-squares slope of log e against log n."""
    pts = sorted((n, e) for n, e in points if e is not None and e > 0 and math.isfinite(e))
    steps = [math.log(a[1] / b[1]) / math.log(b[0] / a[0]) for a, b in zip(pts, pts[1:])]
    fit = -float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]) if len(pts) >= 2 else None
    return dict(steps=steps, fit=fit)


def _riemann_page(done: list[dict], root: Path, dest: Path, command: str, wall: float, where: str) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    sol = Problem(16, name="riemann").state.solution()
    lines, csv_rows = [], []
    for r in done:
        m, e = r["meta"], r["meta"].get("exact_error") or {}
        lines.append([r["label"], f"{r['n']}^2", m["status"], *(e.get(k) for k in ERRORS), e.get("K_end_over_M"),
                      e.get("K_end_over_M_exact"), e.get("K_end_rel"), e.get("K_err_max"), m.get("steps"),
                      m.get("wall_s")])
        csv_rows.append(dict(method=r["label"], n=r["n"], N=m.get("N"), status=m["status"],
                             **{k: e.get(k) for k in (*ERRORS, "K_end_over_M", "K_end_over_M_exact", "K_end_rel",
                                                      "K_err_max")}, steps=m.get("steps"), wall_s=m.get("wall_s")))
    write_csv(dest / "riemann.csv", csv_rows)
    md = ["# The double shock tube against its exact solution", "", _stamp(command), "",
          "The periodic square of side L: rho = 1 for |x| < L/4 and 1/4 elsewhere, e = rho/2 (P = rho^2/2), at rest, "
          "run to t = 0.2 L, before the waves of the two interfaces meet (t = 0.249 L). The exact solution "
          f"(`expansion reference --scene riemann --show`): p* = {sol.p_star:.6g}, u* = {sol.u_star:.6g}, "
          f"rho*_left = {sol.rho_star_left:.6g}, rho*_right = {sol.rho_star_right:.6g}, the shock at "
          f"{sol.speeds['shock_speed']:.6g} c_L, the rarefaction's head at -1 and tail at "
          f"{sol.speeds['left_tail_speed']:.6g}; K/M grows as 0.337846 t/L. Grids: L = n on unit zones; particles: "
          "spacing 1 and 2 in the two slabs, L = 4 round(n sqrt(8/5)/4), N = 5 L^2 / 8, scored on their "
          "Lucy-smoothed fields on K's unit grid. L1_q = sum |q - q_exact| dA / sum |q_exact| dA at t = 0.2 L "
          "(q_exact averaged over each point's cell along x); K_end_rel = K(0.2 L)/K_exact - 1; K_err_max = max over "
          "the samples of |K - K_exact| / K_exact(0.2 L).", ""]
    md += table(["method", "size", "status", "L1_rho", "L1_u", "L1_P", "K/M end", "exact", "K end rel",
                 "K err max", "steps", "wall s"], lines, fmt=cell)
    md += ["", "## Observed orders", "",
           "Between successive sizes, log(e_n / e_2n) / log 2 (for particles, over the ratio of their n), and over "
           "every size (minus the slope of log e against log n). A shock-capturing scheme is first order at a shock "
           "and slower at a contact; these are measured, not imposed.", ""]
    body = []
    for label in dict.fromkeys(r["label"] for r in done):
        mine = [r for r in done if r["label"] == label and r["meta"].get("status") == "ok"]
        for key in ERRORS:
            o = orders([(r["n"], (r["meta"].get("exact_error") or {}).get(key)) for r in mine])
            body.append([label, key, ", ".join(f"{s:.2f}" for s in o["steps"]) or "-", o["fit"]])
    md += table(["method", "error", "successive", "over all sizes"], body, fmt=cell)
    md += ["", "## Limits against the exact answer", "",
           "Each method's K(0.2 L)/M over its sizes, extrapolated to 1/L = 0 as Table I's limits are "
           "(`core/convergence.py`: the asymptotic range only, the form that best predicts the largest size, +- the "
           "fit's standard error and the form's out-of-sample error in quadrature), against the exact value "
           f"{_exact_k_end():.6g}.", ""]
    body = []
    for label in dict.fromkeys(r["label"] for r in done):
        mine = sorted((r for r in done if r["label"] == label and (r["meta"].get("exact_error") or {}).get("K_end_over_M")
                       is not None), key=lambda r: r["n"])
        if len(mine) < 3:
            continue
        lim = convergence.limit([1.0 / r["meta"]["L"] for r in mine],
                                [r["meta"]["exact_error"]["K_end_over_M"] for r in mine], [r["n"] for r in mine])
        if lim["value"] is None:
            body.append([label, ", ".join(map(str, lim["sizes"])), "-", lim["why"], "-", "-"])
            continue
        sigma = abs(lim["value"] - _exact_k_end()) / lim["err"] if lim["err"] else math.inf
        body.append([label, ", ".join(map(str, lim["sizes"])), lim["form"], plus_minus(lim["value"], lim["err"]),
                     f"{sigma:.1f} sigma", "yes" if sigma <= 2 else "no"])
    md += table(["method", "sizes fitted", "form", "K/M limit", "off the exact by", "within 2 sigma"], body, fmt=cell)
    md += ["", "## The shock against the Rankine-Hugoniot jump", "",
           "At each method's largest size, from its y-averaged profiles of rho and P along x > 0: the plateau behind "
           "the shock (the mean between the contact and the shock, each end h = 6 in for particles, two zones for a "
           "grid) over the undisturbed light gas, against the exact jump; the shock where the profile crosses the "
           "middle of the exact jump (the crossing nearest the exact shock), against the exact position; its width "
           "between 10% and 90% of the jump, in units of h. Conventional SPAM "
           "has no artificial viscosity: its shock is carried by the particles' thermal motion, and its pressure "
           "P = rho^2/2 + rho e_eff includes that motion (e_eff from the velocity fluctuations), as the continuum "
           "equation of state P = rho e it is measured against.", ""]
    body, series = [], []
    for label in dict.fromkeys(r["label"] for r in done):
        mine = sorted((r for r in done if r["label"] == label and r["meta"].get("status") == "ok"), key=lambda r: r["n"])
        if not mine:
            continue
        big = mine[-1]
        rec = Record.load(folder(root, big))
        if not rec.fields:
            continue
        t = max(rec.fields)
        L = rec.meta["L"]
        prof = exact.profiles(rec.fields[t], L, int(round(L)))
        series.append((f"{label} {big['n']}^2", prof, L))
        x, rho = prof["rho"]
        s = exact.shock(x, rho, prof["P"][1], Problem(big["n"], name="riemann").state, t, L, 6.0,
                        margin=6.0 if big["layout"] == "particles" else 2.0)
        body.append([label, f"{big['n']}^2", s.get("rho_jump"), s.get("rho_jump_exact"), s.get("P_jump"),
                     s.get("P_jump_exact"), s.get("ringing"), s.get("rho_ahead"), s.get("P_ahead"), s.get("x_shock"),
                     s.get("x_shock_exact"), s.get("width_over_h"), s.get("note", "")])
    md += table(["method", "size", "rho jump", "exact", "P jump", "exact", "ringing", "rho ahead", "P ahead",
                 "x shock", "exact", "width / h", ""], body, fmt=cell)
    md += ["", "The jumps are over the undisturbed light gas (rho 1/4, P 1/32); ringing: the standard deviation of "
           "rho over the plateau behind the shock, over its mean; 'ahead' is the gas just ahead of the exact shock (a "
           "margin past it, over another margin): where it differs from rho 1/4, P 1/32, a precursor runs ahead of "
           "the shock."]
    if series:
        xs = np.linspace(-0.5, 0.5, 2001)
        state = Problem(64, name="riemann").state
        ex = state.exact(xs * 64.0, 0.2 * 64.0, 64.0)
        png = plotting.riemann_profiles(series, (xs, *ex), dest / "riemann.png",
                                        "Double shock tube at t = 0.2 L: each method's largest size, averaged over y")
        md += ["", f"![rho, u and P against x/L]({png.name})"]
    md += ["", f"Wall time of this invocation: {wall:.0f} s with {where} (reused rows count nothing)."]
    return atomic_write(dest / "RIEMANN.md", lambda f: f.write("\n".join(md) + "\n"))


def _exact_k_end() -> float:
    """The exact K/M at t = 0.2 L (the same for every L)."""
    p = Problem(64, name="riemann")
    return float(p.state.exact_K(0.2 * 64.0, 64.0) / p.mass("grid"))


# -- the free expansion ----------------------------------------------------------------------

def _free_page(done: list[dict], root: Path, dest: Path, command: str, wall: float, where: str) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    ln4 = math.log(4.0)
    lines, csv_rows, fronts, curves = [], [], [], []
    for r in done:
        m = r["meta"]
        va, vac = m.get("vacuum_added") or {}, m.get("vacuum")
        during = vac if isinstance(vac, dict) else {}
        moved = during.get("W_cap_over_E0")
        if m.get("W_ale") is not None and m.get("E0"):
            moved = m["W_ale"] / m["E0"]
        f = m.get("front") or {}
        lines.append([r["label"], f"{r['n']}^2", m["status"], m.get("dS_tau"), m.get("dS_2tau"),
                      m["dS_2tau"] / ln4 if m.get("dS_2tau") is not None else None, m.get("energy_drift"),
                      va.get("mass_over_M"), va.get("energy_over_E0"), moved, f.get("speed"), f.get("speed_exact"),
                      m.get("steps"), m.get("wall_s")])
        csv_rows.append(dict(method=r["label"], n=r["n"], status=m["status"], dS_tau=m.get("dS_tau"),
                             dS_2tau=m.get("dS_2tau"), energy_drift=m.get("energy_drift"),
                             floor_mass_over_M=va.get("mass_over_M"), floor_energy_over_E0=va.get("energy_over_E0"),
                             moved_over_E0=moved, front_speed=f.get("speed"), front_speed_exact=f.get("speed_exact"),
                             steps=m.get("steps"), wall_s=m.get("wall_s")))
        if f.get("t"):
            L = m["L"]
            fronts.append([r["label"], f"{r['n']}^2", ", ".join(f"{t / L:.4f}" for t in f["t"]),
                           ", ".join(number(x - L / 4, "{:.2f}") for x in f["x"]),
                           ", ".join(f"{x - L / 4:.2f}" for x in f["x_exact"])])
        if m.get("status") == "ok" and r["n"] == max(q["n"] for q in done if q["label"] == r["label"]):
            rec = Record.load(folder(root, r))
            if "S" in rec.columns:
                curves.append((f"{r['label']} {r['n']}^2", rec.t, rec["S"], m["L"]))
    write_csv(dest / "free_expansion.csv", csv_rows)
    md = ["# The free expansion on every method", "", _stamp(command), "",
          "A square of gas at rest (rho0 = 1, e = rho/2) of side L/2 expands fourfold into the periodic box of side L "
          "(docs/physics.md 6), to t = 2 tau. dS: the rise of the coarse-grained entropy per unit mass, S/N = mean "
          "ln(e/rho) (particles: smoothed fields with the fluctuations' e_eff; grids: their own fields, mass-weighted), "
          f"against ln 4 = {ln4:.4f}. The grids fill the vacuum with a floor gas (rho 1e-3, e = rho/2): 'floor mass' "
          "and 'floor energy' are what it adds to the state at the start, as fractions of M and E0; 'moved' is the "
          "kinetic energy a method's vacuum treatment turns into heat during the run (Euler's positivity cap, "
          "Lagrange's remap onto its initial mesh), over E0 (the total is conserved: see the drift). The front: "
          "where the density on the centre line falls to 1% of rho0 going outward, at t/tau = 1/64 ... 1/16 "
          "(before it reaches the box's edge at 1/8), fitted by a line; the exact 1-D rarefaction into vacuum "
          "puts that point at 1.7 c0 (its front at 2 c0).", ""]
    md += table(["method", "size", "status", "dS by tau", "dS by 2 tau", "/ ln 4", "energy drift", "floor mass",
                 "floor energy", "moved", "front speed", "exact", "steps", "wall s"], lines, fmt=cell)
    md += ["", "The front's distance from the gas's initial face, x - L/4:", ""]
    md += table(["method", "size", "t/tau", "measured", "exact (1% of rho0)"], fronts, fmt=cell)
    if curves:
        png = plotting.entropy_histories(curves, ln4, dest / "free_expansion_entropy.png",
                                         "Free expansion: S/N(t) - S/N(0), each method's largest size")
        md += ["", f"![S/N against t/tau]({png.name})"]
    ok = [r for r in done if r["meta"].get("status") == "ok"]
    def at_least(key, bound):
        return sum(1 for r in ok if r["meta"].get(key) is not None and r["meta"][key] >= bound)

    def at_most(key, bound):
        return sum(1 for r in ok if r["meta"].get(key) is not None and r["meta"][key] <= bound)

    md += ["", f"{len(ok)} of {len(done)} runs ok; the rise by 2 tau at least 0.7 ln 4 in {at_least('dS_2tau', 0.7 * ln4)} "
           f"of them; energy drift at most 5e-3 in {at_most('energy_drift', 5e-3)}.",
           f"Wall time of this invocation: {wall:.0f} s with {where} (reused rows count nothing)."]
    return atomic_write(dest / "FREE_EXPANSION.md", lambda f: f.write("\n".join(md) + "\n"))
