"""`expansion advise --error E [--quantity history|K_max|t_max|K_min|t_min]`: the cheapest measured way there.

Reads the bench's measured points: each a run whose wall time and error against the continuum
reference were measured. With a local ``results/bench/bench.csv`` (``expansion bench --part
sweep``) those are this machine's own. Without one (a fresh clone) it reads the front the package
ships (``core/data/front.csv``, with the machine that measured it in ``front.json``) and scales its
wall times to this machine: a few seconds of fixed work per method family (a small SPAM run for
the particle methods, a small Euler run for the grids), timed here and on the measuring machine,
gives each family's factor; the timings are cached (``$EXPANSION_CACHE_DIR`` or the package's
``__pycache__``), keyed by this machine and the code. It prints the cheapest method and setting
whose error is at most E, with its wall time, and the runner-up of another method; or, if no point
reached E, the one that came closest. From measurements, not a rule of thumb: it never extrapolates.
"""
from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path

import expansion.api as api
from expansion.core import provenance
from expansion.core.errors import InputError
from expansion.core.record import atomic_write, write_csv
from expansion.core.scene import Scene
from expansion.studies.bench import riemann
from expansion.studies.bench.sweep import (CSV_FIELDS, label_of, METRICS, cheapest, load_reference, read_csv,
                                           uncertainty)

log = logging.getLogger(__name__)

QUANTITY = {v: k for k, v in METRICS.items()}    # early, history -> err_hist, K_max -> err_kmax, ...
DATA = Path(__file__).resolve().parents[2] / "core" / "data"
def family(method: str) -> str:
    """Which calibration scales a method's wall times: the particle methods' or the grids'."""
    return "particles" if api.layout(method) == "particles" else "grids"
WORK = {"particles": ("spam", 32), "grids": ("euler", 48)}   # the calibration runs, to t = L/2
REPEAT = 3                                                    # each timed this often; the least counts


def calibration() -> dict:
    """Seconds of each family's fixed work on this machine: the least of REPEAT runs (after one to warm
    the caches), to t = L/2 on the bench scene's cadence."""
    out = {}
    for family, (method, n) in WORK.items():
        scene = Scene(name="calibration", stop="t-end", t_end_tau=0.5, quantities=("K",))
        api.run(method, n, scene=scene, save=False)
        times = []
        for _ in range(REPEAT):
            t0 = time.perf_counter()
            api.run(method, n, scene=scene, save=False)
            times.append(time.perf_counter() - t0)
        out[family] = min(times)
    return out


def _cache_file() -> Path:
    env = os.environ.get("EXPANSION_CACHE_DIR")
    folder = Path(env) if env else Path(__file__).resolve().parent / "__pycache__"
    m = provenance.machine()
    key = f"{m['node']}-{m['cores']}-{provenance.code_hash()}"
    return folder / f"calibration-{key}.json"


def local_calibration() -> dict:
    """This machine's :func:`calibration`, from the cache or measured now (and cached)."""
    path = _cache_file()
    try:
        return json.loads(path.read_text())["seconds"]
    except (OSError, ValueError, KeyError):
        pass
    seconds = calibration()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: f.write(json.dumps(dict(seconds=seconds, machine=provenance.machine()), indent=2)))
    return seconds


def ship(root: str | Path) -> Path:
    """Copy ``root``'s bench csvs (the sinusoid's front, and the double shock tube's if measured) into
    the package as the shipped fronts, with the machine and this machine's calibration (``expansion
    bench --ship``)."""
    if not any((Path(root) / "bench" / FRONTS[s][0]).exists() for s in FRONTS):
        raise InputError(f"{Path(root) / 'bench'} holds no front: run `expansion bench --part sweep` (or riemann) first")
    code = provenance.git()   # before the front is written into the package's sources
    cal = calibration()
    path = None
    for scene, fields in (("table1", CSV_FIELDS), ("riemann", riemann.CSV_FIELDS)):
        name, shipped, reader, part = FRONTS[scene]
        if not (Path(root) / "bench" / name).exists():
            continue
        rows = reader(Path(root) / "bench" / name)
        meta = dict(machine=provenance.machine(), code=code, date=time.strftime("%Y-%m-%d"), calibration=cal,
                    source=f"expansion bench --part {part} (results/bench/{name})", points=len(rows))
        keep = [k for k in fields if k != "folder"]   # where the points lay on the measuring machine: not shipped
        write_csv(DATA / f"{shipped}.csv", [{k: r.get(k) for k in keep} for r in rows], keep)
        path = atomic_write(DATA / f"{shipped}.json", lambda f, meta=meta: f.write(json.dumps(meta, indent=2) + "\n"))
        log.info(f"wrote {DATA / (shipped + '.csv')} ({len(rows)} points) and {path}")
    return path


FRONTS = {  # scene -> (the bench's csv, the shipped one, its reader, the bench part that measures it)
    "table1": ("bench.csv", "front", read_csv, "sweep"),
    "riemann": ("riemann.csv", "front_riemann", riemann.read_rows, "riemann"),
}


def _front(root: str | Path, scene: str = "table1") -> tuple[list[dict], str]:
    """(rows, where they come from): this machine's bench csv of the scene, or the shipped front
    scaled here."""
    name, shipped_name, reader, part = FRONTS[scene]
    local = Path(root) / "bench" / name
    if local.exists():
        return reader(local), f"measured on this machine ({local})"
    shipped = DATA / f"{shipped_name}.csv"
    if not shipped.exists():
        raise InputError(f"{local} is missing and the package ships no front: run `expansion bench --part {part}`")
    meta = json.loads((DATA / f"{shipped_name}.json").read_text())
    here = local_calibration()
    scale = {f: here[f] / meta["calibration"][f] for f in here}
    rows = reader(shipped)
    for r in rows:
        r["wall_s"] = r["wall_s"] * scale[family(r["method"])]
    m = meta["machine"]
    where = (f"the shipped front, measured on {m['cpu']} ({m['cores']} cores) at commit "
             f"{(meta.get('code') or {}).get('commit', '-')[:7]} on {meta.get('date', '?')}; its wall times scaled to "
             f"this machine by " + ", ".join(f"{scale[f]:.2f} ({f})" for f in sorted(scale))
             + " from a calibration run here (run `expansion bench --part sweep` for this machine's own)")
    return rows, where


def advise(root: str | Path, error: float, quantity: str | None = None, scene: str = "table1") -> str:
    """The cheapest measured run of ``scene``'s front whose ``quantity`` error is at most ``error``
    (table1: against the continuum, default quantity history; riemann: against the exact solution,
    default L1_rho)."""
    if not (isinstance(error, float) and math.isfinite(error) and error > 0):
        raise InputError(f"--error must be a positive number, got {error!r}")
    if scene not in FRONTS:
        raise InputError(f"--scene must be one of {', '.join(FRONTS)}, got {scene!r}")
    known = QUANTITY if scene == "table1" else {q: q for q in riemann.METRICS}
    quantity = quantity or ("history" if scene == "table1" else "L1_rho")
    if quantity not in known:
        raise InputError(f"--quantity for the {scene} scene must be one of {', '.join(known)}, got {quantity!r}")
    rows, where = _front(root, scene)
    metric = known[quantity]
    ref_err = uncertainty(load_reference(), metric) if scene == "table1" else 0.0   # an exact answer: no uncertainty
    what = f"{quantity} error <= {error:.3g}"
    best = cheapest(rows, error, metric)
    note = (f" (the reference itself is uncertain to {ref_err:.2%}: below about {5 * ref_err:.2%} the answer is "
            "indicative)") if ref_err > error / 5 else ""
    if best is None:
        finite = [r for r in rows if r["status"] == "ok" and math.isfinite(r[metric])]
        if not finite:
            return f"no measured point has a {quantity} error"
        close = min(finite, key=lambda r: r[metric])
        return (f"no measured run reached {what}; the closest: {_run(close)} with {close[metric]:.2%} in "
                f"{close['wall_s']:.3g} s{note}\n(points: {where})")
    lines = [f"cheapest measured run with {what}: {_run(best)}, {best[metric]:.2%} in {best['wall_s']:.3g} s{note}"]
    others = [cheapest(rows, error, metric, m) for m in dict.fromkeys(r["method"] for r in rows) if m != best["method"]]
    others = sorted((o for o in others if o is not None), key=lambda r: r["wall_s"])
    if others:
        o = others[0]
        lines.append(f"next, another method: {_run(o)}, {o[metric]:.2%} in {o['wall_s']:.3g} s "
                     f"({o['wall_s'] / best['wall_s']:.1f}x the time)")
    lines.append(f"(points: {where})")
    return "\n".join(lines)


def _run(r) -> str:
    flags = f" {r['flags']}" if r.get("flags") else ""
    return f"`expansion run {r['method']} --n {r['n']}{flags}` ({label_of(r['method'])}, {r['setting']})"
