"""`expansion stress`: numerical stability under stress, one row per case.

Cases, each on a small size so the whole set takes minutes:

(a) the largest stable time step, by bisection: on dt for the particles
    (stable: the run ends normally with total-energy drift below 1e-3 over one
    tau), on the CFL number for the grids (stable: no negative density or
    energy, energy conserved to 1e-10, K below the total energy; samples every
    tau/4 so that the CFL number, not the sampling, sets dt; Euler with RKL2,
    whose step the CFL number sets, and Lagrange with its 5% area limit);
(b) dissipation switched off: SPAM_M alpha = beta = 0, Euler eta = kappa = 0,
    Lagrange without viscosity and hourglass control;
(c) a long run to 10 tau: energy drift and whether K stays bounded;
(d) perturbed initial states: the lattice or mesh jittered by 10% of the
    local spacing, and the density contrast raised from 0.9 to 0.99 (a
    39601-fold contrast): does the method survive, how does K_max move;
(e) bad input at the API and the CLI: each must be a clear error.

Output: results/stress/STRESS.md and stress.csv.
"""
from __future__ import annotations

import logging
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import expansion.api as api
from expansion.core.errors import InputError
from expansion.core.problem import Problem
from expansion.core.record import atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.core.text import table
from expansion.studies import bad_input

log = logging.getLogger(__name__)

SMALL = {"particles": 16, "grid": 24}   # the stress tests' small size, by layout


def _paper() -> list:
    """The paper's four methods (:attr:`Method.paper`), in the registry's order."""
    return [m for m in api.methods().values() if m.paper]


def _run(method, n, scene, problem=None, **params):
    p = dict(api.get(method).series[0])   # its main setting (Euler's eta 0.05), then the case's own
    p.update(params)
    return api.run(method, n, scene=scene, save=False, problem=problem, **p)


def _L(method, n, problem=None):
    return Problem(n, **(problem or {})).box(api.layout(method))


def _stable(method, rec) -> tuple[bool, str]:
    m = rec.meta
    if m["status"] != "ok":
        return False, m["message"]
    if m["layout"] == "particles":
        return m["energy_drift"] < 1e-3, f"energy drift {m['energy_drift']:.2g}"
    K, E = rec["K"], rec["E"]
    if m["energy_drift"] > 1e-10:
        return False, f"energy drift {m['energy_drift']:.2g}"
    if not all(math.isfinite(k) for k in K) or max(K) > E[0]:
        return False, "K above the total energy"
    return True, f"energy drift {m['energy_drift']:.2g}"


def largest_stable(method, lo, hi, key, iters=7):
    """Bisection on ``key`` (dt or cfl) over one tau at the small size: (largest stable, first unstable, why)."""
    n = SMALL[api.layout(method)]
    scene = Scene.table1().with_(t_end=_L(method, n))
    if api.layout(method) == "grid":  # sample coarsely, or the sample spacing, not the CFL number, caps dt
        scene = scene.with_(sample_every_tau=0.25)
    ok_hi, why_hi = _stable(method, _run(method, n, scene, **{key: hi}))
    if ok_hi:
        return hi, None, f"stable at the largest value tried, {key} = {hi:g}"
    why = why_hi
    for _ in range(iters):
        mid = math.sqrt(lo * hi)  # geometric: the range spans decades
        ok, msg = _stable(method, _run(method, n, scene, **{key: mid}))
        if ok:
            lo = mid
        else:
            hi, why = mid, msg
    return lo, hi, why


def cases() -> list[dict]:
    """Every case, one row each: case, method, outcome, t_fail."""
    rows = []

    def add(case, method, outcome, t_fail=None):
        rows.append(dict(case=case, method=method, outcome=outcome, t_fail=t_fail))

    for part in (_largest_steps, _dissipation_off, _long_runs, _perturbed, _bad_input):
        part(add)
    return rows


def _largest_steps(add) -> None:
    """(a) the largest stable step of each method."""
    for method, (key, lo, hi) in ((m.name, m.stress_step) for m in _paper() if m.stress_step):
        good, bad, why = largest_stable(method, lo, hi, key)
        text = f"largest stable {key} = {good:.3g}" + (f"; {key} = {bad:.3g} fails: {why}" if bad else f" ({why})")
        add("(a) largest stable step", method, text)


def _dissipation_off(add) -> None:
    """(b) each method with its dissipation switched off."""
    for method, (n, params) in ((m.name, m.inviscid) for m in _paper() if m.inviscid):
        rec = _run(method, n, Scene.table1(), **params)
        m = rec.meta
        extra = f", hourglass energy {rec['E_hg'].max() / max(rec['K'].max(), 1e-300):.2g} of K_max" if "E_hg" in rec.columns else ""
        t_fail = float(m["message"].split("t = ")[1].split()[0]) if m["status"] == "unstable" else None
        add("(b) dissipation off", f"{method} {params}", f"{m['status']}: K_max {m['K_max']}, K_min {m['K_min']}{extra}"
            + (f"; {m['message']}" if m["message"] else ""), t_fail)


def _long_runs(add) -> None:
    """(c) each method to 10 tau."""
    for method in (m.name for m in _paper()):
        n = SMALL[api.layout(method)]
        L = _L(method, n)
        # K at every sample (k_every 1): "bounded" is a statement about all of them, not the extrema
        rec = _run(method, n, Scene.table1().with_(t_end=10 * L, sample_every_tau=1 / 50, k_every=1))
        m = rec.meta
        bounded = max(rec["K"]) <= rec["E"][0]
        add("(c) 10 tau", method, f"{m['status']}: energy drift {m['energy_drift']:.2g}, K bounded: {bounded}, "
            f"{m['steps']} steps in {m['wall_s']:.1f} s" + (f"; {m['message']}" if m["message"] else ""))


def _perturbed(add) -> None:
    """(d) jittered lattices and meshes, and a 0.99 contrast."""
    for method in (m.name for m in _paper()):
        n = SMALL[api.layout(method)] * 2
        base = _run(method, n, Scene.table1()).meta
        for label, prob in (("jitter 10%", dict(jitter=0.1, seed=1)), ("contrast 0.99", dict(amplitude=0.99))):
            if "jitter" in prob and not api.get(method).jitters:
                continue  # a fixed grid has no lattice to jitter
            rec = _run(method, n, Scene.table1(), problem=prob)
            m = rec.meta
            shift = f"K_max/M {m['K_max'] / m['M']:.4g} against {base['K_max'] / base['M']:.4g} unperturbed" \
                if m.get("K_max") is not None else "no maximum"
            add(f"(d) {label}", f"{method} n = {n}", f"{m['status']}: {shift}" + (f"; {m['message']}" if m["message"] else ""))


def _bad_input(add) -> None:
    """(e) bad input at the API and the CLI: each must be a clear error."""
    for label, call in (("n < 4", lambda: _run("euler", 3, Scene.table1())),
                        ("unknown method", lambda: _run("nope", 12, Scene.table1())),
                        ("negative dt", lambda: _run("spam", 16, Scene.table1(), dt=-1.0)),
                        ("unknown parameter", lambda: _run("euler", 12, Scene.table1(), colour=1)),
                        ("bad scene", lambda: Scene(name="x", stop="never"))):
        try:
            call()
            add("(e) bad input, API", label, "NOT REFUSED")
        except InputError as exc:
            add("(e) bad input, API", label, f"InputError: {exc}")
    with tempfile.TemporaryDirectory(prefix="expansion-stress-") as tmp:
        blocker = Path(tmp) / "a-file"
        blocker.write_text("not a folder\n")
        for args in (["run", "spam", "--n", "abc"], ["run", "euler", "--n", "12", "--eta", "-1"],
                     ["run", "lagrange", "--n", "12", "--cfl", "9"], ["run", "euler", "--n", "12", "--t-end", "inf"],
                     ["run", "spam", "--n", "32", "--out", str(blocker / "r")]):
            r = subprocess.run([sys.executable, "-m", "expansion.cli", *args], capture_output=True, text=True, cwd=tmp)
            ok = r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
            shown = " ".join(a.replace(tmp, "TMP") for a in args)
            add("(e) bad input, CLI", shown, f"exit {r.returncode}{'' if ok else ' (NOT CLEAN)'}: "
                + r.stderr.strip().replace(tmp, "TMP"))


def run_input(root: str = "results") -> Path:
    """The bad-input table alone (``expansion stress --part input``) -> results/stress/INPUT.md."""
    start = time.perf_counter()
    rows = bad_input.run_all()
    folder = Path(root) / "stress"
    folder.mkdir(parents=True, exist_ok=True)
    md = ["# Bad and odd input", "", "Generated by `expansion stress --part input`: each command a fresh process in a "
          "temporary folder holding a user's files; 'left behind' is everything the command added.", ""]
    md += bad_input.markdown(rows) + ["", f"Wall time: {time.perf_counter() - start:.0f} s."]
    path = atomic_write(folder / "INPUT.md", lambda f: f.write("\n".join(md) + "\n"))
    log.info(f"wrote {path}")
    return path


def run_stress(root: str = "results", part: str = "all") -> Path:
    if part == "input":
        return run_input(root)
    start = time.perf_counter()
    rows = cases()
    folder = Path(root) / "stress"
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(folder / "stress.csv", rows)
    md = ["# Stress tests", "", "Generated by `expansion stress` (small sizes; see `expansion/studies/stress.py` for the "
          "criteria).", ""]
    md += table(["case", "method", "outcome", "time of failure"],
                [[r["case"], r["method"], r["outcome"].replace("|", "/"), "" if r["t_fail"] is None else f"{r['t_fail']:.4g}"]
                 for r in rows])
    md += ["", f"Wall time: {time.perf_counter() - start:.0f} s."]
    atomic_write(folder / "STRESS.md", lambda f: f.write("\n".join(md) + "\n"))
    for r in rows:
        log.info(f"{r['case']:24s} {r['method']:30s} {r['outcome']}")
    log.info(f"wrote {folder / 'STRESS.md'}")
    return folder / "STRESS.md"
