"""`expansion stress --part envelope`: every method beyond the paper's sizes and times, one row per run.

Two kinds of row, each with the conserved totals and the method's checks recorded:

* ``first-min``: the Table I scene (K(t) to its first minimum) at every Table I size and beyond,
  grids 12^2 ... 384^2 zones, particles 32^2 ... 256^2;
* ``10 tau`` (and Lagrange at 96^2 to ``5 tau``): long runs, grids <= 96^2, particles <= 64^2;
* ``riemann`` and ``free-expansion``: the scenes with discontinuities (the double shock tube to
  0.2 L, the free expansion to 2 tau), every method at 64^2 and 128^2.

A row records its status, where and why it stopped, the steps, the wall time, the total-energy
drift, the mass and momentum drift (grids), and for Lagrange the worst zone quality over the run
(smallest corner Jacobian over its zone's area, largest aspect ratio, smallest e) and what the ALE step did.
The default is a quick subset (a couple of minutes); ``--full`` runs every row. Each run is saved in
``results/envelope[-long]/<tag>-n<N>``, and a finished row of the same parameters, scene and code is
reused, as Table I's rows are.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core import pool, text
from expansion.core.provenance import stamp
from expansion.core.record import Record, atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.core.text import cell

log = logging.getLogger(__name__)

QUANTITIES = ("K", "K_particles", "energy", "momentum", "mass", "health", "dissipation")
GRID_SIZES = (12, 24, 48, 96, 192, 384)
PARTICLE_SIZES = (32, 64, 128, 256)
LONG = {"grid": (24, 48, 96), "particles": (32, 64)}
QUICK = {"first-min": {"grid": 96, "particles": 32}, "10tau": {"grid": 24, "particles": 32}, "5tau": {"grid": 96},
         "riemann": {"grid": 64, "particles": 64}, "free-expansion": {"grid": 64, "particles": 64}}
DISCONTINUOUS = {"riemann": (64, 128), "free-expansion": (64, 128)}   # the scenes of discontinuities, their sizes
FIELDS = ("method", "params", "n", "run", "status", "stopped", "steps", "wall_s", "energy_drift", "mass_drift",
          "momentum_max", "K_max/M", "t_max/L", "jac_min", "aspect_max", "e_min", "ale_events", "ale_mass",
          "W_ale", "folder")


def scene(kind: str) -> Scene:
    """The scene of a row kind: ``first-min``, or ``Ntau`` (a run to N tau)."""
    if kind == "first-min":
        return Scene(name="envelope", quantities=QUANTITIES, k_every=4)
    if kind == "riemann":
        return Scene.riemann().with_(name="envelope-riemann", quantities=QUANTITIES)
    if kind == "free-expansion":
        return Scene.free_expansion().with_(name="envelope-free-expansion", quantities=QUANTITIES + ("entropy",),
                                            images=())
    tau = float(kind.removesuffix("tau"))
    return Scene(name=f"envelope-{kind}", stop="t-end", t_end_tau=tau, sample_every_tau=1 / 50,
                 quantities=QUANTITIES, k_every=4)


def rows(full: bool = False, methods: tuple = ()) -> list[dict]:
    """Every row of the envelope (``full``) or its quick subset; ``methods``: only these methods' rows,
    a plugin's (with its defaults) among them."""
    out = []
    for _, method, params in api.series(methods, main_only=True):
        layout = api.layout(method)
        sizes = PARTICLE_SIZES if layout == "particles" else GRID_SIZES
        kinds = [("first-min", n) for n in sizes] + [("10tau", n) for n in LONG[layout]]
        if method == "lagrange":
            kinds.append(("5tau", 96))
        kinds += [(kind, n) for kind, sizes in DISCONTINUOUS.items() for n in sizes]
        for kind, n in kinds:
            if full or n <= QUICK[kind][layout]:
                out.append(dict(method=method, params=params, n=n, kind=kind, layout=layout,
                                weight=api.weight(method)))
    return out


def folder(root: Path, row: dict) -> Path:
    return api.default_out(row["method"], row["n"], scene(row["kind"]), root, **row["params"])


def _run_row(row: dict, root: str, threads: int | None = None) -> dict:
    extra = api.threads(row["method"], threads)
    rec = api.run(row["method"], row["n"], scene=scene(row["kind"]), out=folder(Path(root), row),
                  **row["params"], **extra)
    return summarize(rec)


def _drift(col) -> float | None:
    col = np.asarray(col, dtype=float)
    return float(np.ptp(col) / abs(col[0])) if len(col) and col[0] != 0 else None


def summarize(rec) -> dict:
    """The envelope's columns of one finished (or stopped) run."""
    m, cols = rec.meta, rec.columns
    out = dict(status=m["status"], stopped=_stopped(rec), steps=m.get("steps"), wall_s=m.get("wall_s"),
               energy_drift=m.get("energy_drift"),
               mass_drift=_drift(rec["mass"]) if "mass" in cols else None,
               momentum_max=float(max(np.abs(rec["px"]).max(), np.abs(rec["py"]).max()))
               if "px" in cols and len(rec.t) else None,
               **{"K_max/M": m["K_max"] / m["M"] if m.get("K_max") is not None else None,
                  "t_max/L": m["t_max"] / m["L"] if m.get("t_max") is not None else None})
    for key in ("jac_min", "aspect_max", "e_min", "ale_events", "ale_mass", "W_ale"):
        out[key] = m.get(key)
    return out


def _stopped(rec) -> str:
    """Where and why the run stopped, in words."""
    m = rec.meta
    t = float(rec.t[-1]) if len(rec.t) else 0.0
    where = f"t = {t:.4g} ({t / m['L']:.3g} tau)"
    if m["status"] != "ok":
        return f"{where}: {m.get('message') or m['status']}"
    if m.get("t_min") is not None and m.get("scene") == "envelope":
        return f"{where}: first minimum confirmed"
    return f"{where}: end time reached"


def _read_row(row: dict, out: Path) -> dict:
    return summarize(Record.load(out))


ROWS = pool.Rows(run=_run_row, folder=folder, read=_read_row)


def run_envelope(root: str = "results", full: bool = False, jobs: int = 2, force: bool = False,
                 stale: bool = False, methods: tuple = (), scheduler: str | None = None) -> Path:
    """Run (or reuse) the rows, write results/stress/ENVELOPE.md and envelope.csv."""
    root_p = Path(root)
    todo = rows(full, methods)
    start = time.perf_counter()
    done = []

    def report(row, summary, reused=False):
        row.update(summary, run="reused" if reused else "ran", folder=str(folder(root_p, row)))
        done.append(row)
        log.info(f"[{len(done)}/{len(todo)}] {row['method']} n = {row['n']} {row['kind']}: {row['status']}, "
                 f"{row['steps']} steps, {'reused' if reused else cell(row['wall_s']) + ' s'}; {row['stopped']}")

    pending = pool.unfinished(todo, lambda r: None if force else api.finished(
        folder(root_p, r), r["method"], scene(r["kind"]), stale=stale, **r["params"]),
        lambda r, rec: report(r, summarize(rec), True))
    failures = pool.run_rows(pending, ROWS, root, report, jobs=max(1, jobs), scheduler=scheduler,
                             failed=lambda row, exc: report(row, _failed(row, exc)))
    pool.in_order(done, todo)
    wall = time.perf_counter() - start
    path = _write(done, root_p / "stress", wall, full, f"--scheduler {scheduler}" if scheduler else f"--jobs {jobs}")
    pool.raise_failures(failures, len(todo))
    return path


def _failed(row: dict, exc) -> dict:
    """The envelope's columns of a row whose plugin method raised."""
    return dict({k: None for k in FIELDS if k not in ("method", "n", "params", "run")},
                status="failed", stopped=f"failed: {exc}")


def _write(done: list[dict], folder: Path, wall: float, full: bool, where: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    table = [dict({k: r.get(k) for k in FIELDS}, params=api.get(r["method"]).tag(api.make_params(r["method"],
                                                                                             **r["params"])),
                  run=f"{r['kind']}/{r['run']}") for r in done]
    write_csv(folder / "envelope.csv", table, list(FIELDS))
    command = "expansion stress --part envelope" + (" --full" if full else "")
    md = ["# The envelope: every method beyond Table I's sizes and times", "",
          f"{stamp(command)} Rows: first-min = the Table I scene to its first minimum; riemann = the double shock tube to 0.2 L; free-expansion = the free expansion to 2 tau; "
          "Ntau = to N sound traversal times. Drifts: (max - min) / initial over the samples; "
          "jac_min: the smallest corner Jacobian over its zone's area, over the run (1 for a parallelogram, <= 0 at a "
          "re-entrant corner); "
          "aspect_max: the largest zone aspect ratio (longest edge^2 / area); ale_mass: mass moved by the "
          "remap; W_ale: kinetic energy the remap turned into internal energy.", ""]
    md += text.table(["method", "n", "run", "status", "where and why it stopped", "steps", "wall s", "energy drift",
                      "mass drift", "max abs momentum", "K_max/M", "t_max/L", "jac_min", "aspect_max", "e_min", "ALE events",
                      "ALE mass", "W_ale"],
                     [[cell(r[k]).replace("|", "/") for k in ("params", "n", "run", "status", "stopped", "steps", "wall_s",
                                                              "energy_drift", "mass_drift", "momentum_max", "K_max/M",
                                                              "t_max/L", "jac_min", "aspect_max", "e_min", "ale_events",
                                                              "ale_mass", "W_ale")]
                      for r in table])
    bad = [r for r in table if r["status"] != "ok"]
    md += ["", f"{len(table) - len(bad)} of {len(table)} rows ok"
           + (": stopped " + "; ".join(f"{r['params']} n = {r['n']} {r['run']}" for r in bad) if bad else "") + ".",
           f"Wall time of this invocation: {wall:.0f} s with {where} (reused rows count nothing)."]
    path = atomic_write(folder / "ENVELOPE.md", lambda f: f.write("\n".join(md) + "\n"))
    log.info(f"wrote {path} and {folder / 'envelope.csv'} ({wall:.0f} s)")
    return path
