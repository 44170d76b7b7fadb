"""`expansion bench`: the parts in order, then BENCH.md from whatever has been measured."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from expansion.core.provenance import git, machine, versions
from expansion.core.record import atomic_write, to_json
from expansion.studies.bench import cluster, defaults, speed, step_parts, trajectory
from expansion.studies.bench.report import write_report
from expansion.studies.bench.riemann import run_riemann_front
from expansion.studies.bench.sweep import run_sweep
from expansion.studies.bench.throughput import run_throughput
from expansion.studies.bench.viscosity import run_viscosity


def run_bench(root: str = "results", part: str = "all", quick: bool = False, force: bool = False,
              report_only: bool = False, stale: bool = False, rerun: tuple = (), methods: tuple = (),
              scheduler: str | None = None, rounds: int = 3):
    """Run the requested parts (``sweep``, ``throughput``, ``viscosity``, ``speed``, ``mdanalysis`` (the
    last of speed's measurements alone), ``busy``, ``defaults`` (the particle time step and cadence), ``cfl`` (Lagrange's CFL number), ``step-parts`` (where SPAM's step goes, inside one process;
    also in ``per-step``), ``trajectory`` (the dump and H5MD
    paths against the in-situ history), ``cluster`` (Table I on
    the process pool against Dask; not part of ``all``) or ``all``)
    and write BENCH.md; its path. ``rounds``: the per-step measurement's alternating rounds."""
    if not report_only:
        if part in ("all", "speed"):   # each measurement saved as it finishes: a later failure keeps it
            for key, measure in (("per_step", lambda: speed.per_step(repeat=rounds)), ("spam_vs_lmp", speed.spam_vs_lmp),
                                 ("spam_m_vs_spam", speed.spam_m_vs_spam),
                                 ("cold_start", speed.cold_start), ("skin", speed.skin_scan)):
                save_speed(root, {key: measure()})
        if part == "per-step":
            save_speed(root, dict(per_step=speed.per_step(repeat=rounds)))
        if part in ("all", "speed", "per-step", "step-parts"):
            save_speed(root, dict(step_parts=step_parts.measure()))
        if part in ("all", "speed", "mdanalysis"):
            save_speed(root, dict(mdanalysis=speed.mdanalysis_rates()))
        if part in ("all", "trajectory"):
            save_speed(root, dict(trajectory=trajectory.measure()))
        if part in ("all", "busy"):
            save_speed(root, dict(busy=speed.busy()))
        if part in ("all", "defaults"):
            rows = defaults.particle_defaults(root=root)
            save_speed(root, dict(defaults=rows, defaults_chosen=defaults.chosen(rows)))
        if part in ("all", "cfl"):
            rows = defaults.grid_defaults(root=root)
            save_speed(root, dict(cfl=rows, cfl_chosen=defaults.chosen_cfl(rows)))
        if part == "cluster":   # not in "all": it runs Table I three times over
            save_speed(root, dict(cluster=cluster.measure(quick=quick)))
        if part in ("all", "sweep"):
            run_sweep(root=root, quick=quick, force=force, stale=stale, rerun=rerun, methods=methods, scheduler=scheduler)
        if part in ("all", "riemann"):
            run_riemann_front(root=root, quick=quick, force=force, stale=stale, methods=methods)
        if part in ("all", "throughput"):
            sizes = dict(particle_sizes=(32,), grid_sizes=(48,)) if quick else {}
            run_throughput(root=root, **sizes)
        if part in ("all", "viscosity"):
            print(f"viscosity: {run_viscosity(root)}")
    return write_report(root)


def save_speed(root, parts: dict) -> Path:
    """Merge ``parts`` into results/bench/speed.json (with the machine and versions), each part with
    what measured it (``measured``: the command, the commit and whether the run sources differed
    from it, the date)."""
    path = Path(root) / "bench" / "speed.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    data = json.loads(path.read_text()) if path.exists() else {}
    stamp = dict(command=" ".join(["expansion"] + sys.argv[1:]), **git(), date=time.strftime("%Y-%m-%d %H:%M"))
    data.setdefault("measured", {}).update({k: stamp for k in parts})
    data.update(parts, machine=machine(), versions=dict(versions()))
    return atomic_write(path, lambda f: f.write(to_json(data, indent=2) + "\n"))
