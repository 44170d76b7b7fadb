"""The main job (`make run`): every method at a modest size, beside the paper.

Runs each method's overview case on the Table I scene (fv, the continuum's solver, as the fifth) (in the Table I folders, so a finished row of
the same code is reused), prints the extrema beside Table I, and draws K(t)/M against t/L for all
of them on one plot (``results/overview.png``), with the continuum reference and its band. M is the total mass: N for particles (mass 1 each),
V/3.61 for a grid of V unit zones; per unit mass, the histories of different methods and sizes are
directly comparable.
"""
from __future__ import annotations

import logging
from pathlib import Path

import expansion.api as api
import expansion.plotting as plotting
from expansion.core import reference
from expansion.core.reference import comparison_lines
from expansion.core.scene import Scene

log = logging.getLogger(__name__)

SIZES = {"particles": 64, "grid": 48}   # every built-in method's series here: a couple of minutes on 2 cores


def cases() -> list[tuple[str, int, dict]]:
    """(method, n, params) of every run the overview shows: each built-in method's series."""
    return [(method, SIZES[api.layout(method)], params) for _, method, params in api.series()]


def run_overview(root: str = "results", progress_factory=None) -> list:
    records = []
    for method, n, params in cases():
        folder = api.default_out(method, n, Scene.table1(), root, **params)
        rec = api.finished(folder, method, Scene.table1(), **params)
        reused = rec is not None
        if rec is None:
            rec = api.run(method, n, out=folder, progress=progress_factory() if progress_factory else None, **params)
        records.append(rec)
        log.info("\n".join(comparison_lines(rec.meta, api.reference_key(method, **params))))
        log.info(f"  ({rec.meta['steps']} steps, {rec.meta['wall_s']:.1f} s{', reused' if reused else ''}, "
                 f"status {rec.meta['status']}) -> {folder}\n")
    curves = [(f"{r.meta['label']}, n = {r.meta['n']}", r.t, r["K"], r.meta["L"], r.meta["M"]) for r in records]
    c = reference.continuum()
    path = plotting.histories(curves, "Sinusoidal expansion: the first maximum and minimum of K",
                              Path(root) / "overview.png", per_mass=True, x_over_L=True,
                              reference=(c["s"], c["k"], c["k_err"]))
    log.info(f"K(t)/M against t/L for all methods: {path}")
    return records
