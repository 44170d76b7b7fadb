"""`expansion bench`: what a user compares the methods with, part by part, then BENCH.md from whatever
has been measured.

One table, :data:`PARTS`: a part's name -> how it measures (the figures are stored as they come, a
later failure keeps them), how it renders its section of the page from the stored files alone
(``--report-only`` redraws it), and whether ``all`` runs it. The
developers' timings (a step against plain ``lmp``, the kernels, the trajectory, the cluster's
overhead) are the timing suite's, outside the package: ``benchmarks/`` (asv), ``make benchmarks``.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from expansion.core.provenance import git, machine, versions
from expansion.core.record import atomic_write, to_json
from expansion.studies.bench import defaults, report
from expansion.studies.bench.riemann import run_riemann_front
from expansion.studies.bench.sweep import run_sweep
from expansion.studies.bench.viscosity import run_viscosity


@dataclass(frozen=True)
class Part:
    """A part of the bench: ``measure(root, opts)`` runs it and stores what it found; ``render(bench
    folder, measurements)`` its section of BENCH.md from the stored files; ``help``: one line for
    ``--help``; ``in_all``: whether ``--part all`` runs it."""

    measure: Callable
    render: Callable
    help: str
    in_all: bool = True


def _defaults(root, opts):
    rows = defaults.particle_defaults(root=root)
    save_measurements(root, dict(defaults=rows, defaults_chosen=defaults.chosen(rows)))


def _cfl(root, opts):
    rows = defaults.grid_defaults(root=root)
    save_measurements(root, dict(cfl=rows, cfl_chosen=defaults.chosen_cfl(rows)))


PARTS = {
    "sweep": Part(lambda root, o: run_sweep(root=root, quick=o["quick"], force=o["force"], stale=o["stale"],
                                            rerun=o["rerun"], methods=o["methods"], scheduler=o["scheduler"]),
                  report.render_sweep,
                  "run time against the error from the continuum, every method and setting (the Pareto front)"),
    "riemann": Part(lambda root, o: run_riemann_front(root=root, quick=o["quick"], force=o["force"], stale=o["stale"],
                                                      methods=o["methods"]),
                    report.render_riemann, "run time against the exact error (L1 of rho) on the double shock tube"),
    "defaults": Part(_defaults, report.render_defaults, "the particle time step and K's cadence, by the dt rule"),
    "cfl": Part(_cfl, report.render_cfl, "Lagrange's CFL number, by the same rule"),
    "viscosity": Part(lambda root, o: run_viscosity(root), report.render_viscosity,
                      "Lagrange's viscosity settings against the continuum"),
}


def run_bench(root: str = "results", part: str = "all", quick: bool = False, force: bool = False,
              report_only: bool = False, stale: bool = False, rerun: tuple = (), methods: tuple = (),
              scheduler: str | None = None) -> Path:
    """Run the requested part (a name of :data:`PARTS`, or ``all``: every part marked so) and write
    BENCH.md; its path."""
    if not report_only:
        opts = dict(quick=quick, force=force, stale=stale, rerun=rerun, methods=methods, scheduler=scheduler)
        for name, p in PARTS.items():
            if part == name or (part == "all" and p.in_all):
                p.measure(root, opts)
    return write_report(root)


def write_report(root="results") -> Path:
    """BENCH.md (and pareto.png) from the parts measured so far, each section its part's render."""
    return report.write_report(root, [p.render for p in PARTS.values()])


def save_measurements(root, parts: dict) -> Path:
    """Merge ``parts`` into results/bench/measurements.json (with the machine and versions), each part
    with what measured it (``measured``: the command, the commit and whether the run sources differed
    from it, the date)."""
    path = Path(root) / "bench" / "measurements.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    stamp = dict(command=" ".join(["expansion"] + sys.argv[1:]), **git(), date=time.strftime("%Y-%m-%d %H:%M"))
    data.setdefault("measured", {}).update({k: stamp for k in parts})
    data.update(parts, machine=machine(), versions=dict(versions()))
    return atomic_write(path, lambda f: f.write(to_json(data, indent=2) + "\n"))
