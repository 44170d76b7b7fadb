"""Throughput against baselines measured in the same run.

Particles, atom-steps per second on the sinusoid lattice from t = 0:

* ``lmp`` - LAMMPS's own executable on the same deck (``in.spam``, table pair
  style, 2 OpenMP threads): the loop time and its Pair share from the log;
* ``library`` - the same deck through the Python module in one ``run`` (what
  the driver adds to LAMMPS by itself);
* ``spam`` / ``spam_m`` - a real run (``expansion.run``, samples of K and E
  every tau/200 included); for SPAM_M the share inside the Python fix;
* ``numba`` - :func:`expansion.baselines.lucy_md`, pair MD over a cell list,
  one thread (half stencil) and two (full stencil).

Grids, cell-steps per second (a step: one update of every zone), on a
quarter tau of the Table I problem: Euler with RK4 and with RKL2, and
Lagrange, each run with its compiled kernels (the default) and with their
NumPy forms, beside the kernels alone (each method's ``kernels.py``: the same
arithmetic in one fused loop; a run's evaluations times the time of one
call), the floor for this arithmetic in a step-by-step code.

Every figure is the best of several repeats (particles 3, grid loops 2;
kernel calls are averaged over many), as the machine is shared.
Each project figure is divided by its best baseline. ``profile`` gives the
top functions of a cProfile run, where the rest of the time goes.
"""
from __future__ import annotations

import cProfile
import io
import os
import pstats
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from expansion.core import resources
from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods.lammps.decks import deck_variables, write_data
from expansion.methods.lammps.runner import LammpsSession
from expansion.studies.bench import baselines
from expansion.studies.bench.speed import child_env
from expansion.api import run
from expansion.methods.euler import kernels as euler_kernels
from expansion.methods.euler import EulerSolver
from expansion.methods.euler import Params as EP
from expansion.methods.lagrange import LagrangeSolver
from expansion.methods.lagrange import Params as LP
from expansion.methods.lagrange.reference import NumpyLagrange
from expansion.methods.grid_driver import run_grid
from expansion.methods.registry import get
from expansion.core.provenance import machine, versions
from expansion.core.record import atomic_write, to_json


def _scene(t_end: float) -> Scene:
    return Scene(name="throughput", stop="t-end", t_end=t_end, quantities=("K", "energy"))


def parse_lammps_log(text: str) -> dict:
    """Loop time, steps, atoms and the per-section seconds (avg column) of the last run in a LAMMPS log."""
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    if not loops:
        raise ValueError("no 'Loop time' line in the LAMMPS log")
    t, procs, steps, atoms = loops[-1]
    out = dict(loop_s=float(t), procs=int(procs), steps=int(steps), atoms=int(atoms), sections={})
    tail = text[text.rfind("MPI task timing breakdown"):]
    for m in re.finditer(r"^(\w+)\s*\|\s*([0-9.eE+-]+)\s*\|\s*([0-9.eE+-]+)\s*\|", tail, re.M):
        out["sections"][m.group(1)] = float(m.group(3))
    return out


def lmp_executable() -> str:
    exe = shutil.which("lmp", path=os.path.dirname(sys.executable)) or shutil.which("lmp")
    if not exe:
        raise FileNotFoundError("the lmp executable of the lammps wheel is not on the venv's path")
    return exe


def lattice_deck(n: int, d: str, steps: int, dt: float = 0.05, threads: int = 2, pair_style: str = "table") -> dict:
    """The ``in.spam`` variables for the size-n lattice, written to folder ``d``, with no thermo
    output during a ``steps``-step run: the setting of every SPAM speed measurement."""
    problem = Problem(n)
    x, L = problem.lattice()
    data = f"{d}/lattice.data"
    write_data(data, x, L, "throughput")
    v = deck_variables(problem, Scene.table1(), data, dt, threads, pair=pair_style, table_n=2000)
    v.update(decks=str(resources.decks()), thermo_every=10 * steps)
    return v


def lmp_binary(n: int, steps: int, dt: float = 0.05, threads: int = 2) -> dict:
    """``lmp -in in.spam`` for ``steps`` steps: loop time and sections from its log."""
    with tempfile.TemporaryDirectory() as d:
        v = lattice_deck(n, d, steps, dt, threads)
        v["t_end"] = repr(steps * dt)
        cmd = [lmp_executable(), "-in", str(resources.decks() / "in.spam"), "-log", f"{d}/log.lammps", "-screen", "none", "-nocite"]
        for k, val in v.items():
            cmd += ["-var", k, str(val)]
        env = child_env(threads)   # lmp on libgomp's defaults, as a user's
        subprocess.run(cmd, cwd=d, env=env, check=True, capture_output=True, text=True)
        return parse_lammps_log(Path(d, "log.lammps").read_text())


def library_run(n: int, steps: int, dt: float = 0.05, threads: int = 2) -> dict:
    """The same deck through the Python module, one ``run`` of ``steps`` steps (wall time around it too)."""
    with tempfile.TemporaryDirectory() as d:
        v = lattice_deck(n, d, steps, dt, threads)
        with LammpsSession("in.spam", v, d) as s:
            t0 = time.perf_counter()
            s.lmp.command(f"run {steps} pre no post yes")
            wall = time.perf_counter() - t0
        out = parse_lammps_log(Path(d, "log.lammps").read_text())
    out["wall_s"] = wall
    return out


def _best(measure, repeat: int) -> dict:
    """The fastest (least ``loop_s``) of ``repeat`` measurements: the machine is shared and noisy."""
    return min((measure() for _ in range(max(1, repeat))), key=lambda m: m["loop_s"])


def particle_rows(sizes=(64, 128), steps: int = 400, dt: float = 0.05, repeat: int = 3) -> list[dict]:
    rows = []
    warm = Problem(16).lattice()[0]
    baselines.lucy_md(warm, np.zeros_like(warm), Problem(16).box("particles"), 6.0, dt, 2)
    baselines.lucy_md(warm, np.zeros_like(warm), Problem(16).box("particles"), 6.0, dt, 2, parallel=True)
    run("spam_m", 16, scene=_scene(1.0), save=False)     # compile (or load) the fix's kernels
    for n in sizes:
        problem = Problem(n)
        N, L = problem.N, problem.box("particles")
        x, _ = problem.lattice()
        b = _best(lambda: lmp_binary(n, steps, dt), repeat)
        lib = _best(lambda: library_run(n, steps, dt), repeat)
        recs = {m: _best(lambda: run(m, n, scene=_scene(steps * dt), save=False).meta, repeat)
                for m in ("spam", "spam_m")}
        nb = {}
        for par in (False, True):
            def md():
                t0 = time.perf_counter()
                baselines.lucy_md(x, np.zeros_like(x), L, problem.h, dt, steps, parallel=par)
                return dict(loop_s=time.perf_counter() - t0)
            nb[par] = _best(md, repeat)["loop_s"]
        rate = lambda s, k=steps: N * k / s
        base = dict(lmp=rate(b["loop_s"]), numba_1thread=rate(nb[False]), numba_2threads=rate(nb[True]))
        best = max(base.values())
        sp, sm = recs["spam"], recs["spam_m"]
        rows.append(dict(n=n, N=N, steps=steps,
                         lmp_atom_steps_per_s=base["lmp"], lmp_pair_share=b["sections"].get("Pair", 0) / b["loop_s"],
                         library_atom_steps_per_s=rate(lib["loop_s"]), library_pair_share=lib["sections"].get("Pair", 0) / lib["loop_s"],
                         numba_1thread_atom_steps_per_s=base["numba_1thread"], numba_2threads_atom_steps_per_s=base["numba_2threads"],
                         spam_atom_steps_per_s=rate(sp["loop_s"], sp["steps"]),
                         spam_m_atom_steps_per_s=rate(sm["loop_s"], sm["steps"]),
                         spam_m_fix_share=sm["callback_s"] / sm["loop_s"],
                         spam_m_split=sm["callback_split_s"], spam_m_loop_s=sm["loop_s"],
                         best_baseline=max(base, key=base.get), best_baseline_atom_steps_per_s=best,
                         spam_vs_lmp=base["lmp"] / rate(sp["loop_s"], sp["steps"]),
                         spam_vs_best=best / rate(sp["loop_s"], sp["steps"]),
                         spam_m_vs_best=best / rate(sm["loop_s"], sm["steps"])))
    return rows


def _time_calls(f, repeat: int) -> float:
    f()
    t0 = time.perf_counter()
    for _ in range(repeat):
        f()
    return (time.perf_counter() - t0) / repeat


def grid_rows(sizes=(96, 192), t_end_tau: float = 0.25, repeat: int = 2) -> list[dict]:
    """Per grid method and size: the whole loop with the compiled kernels and with the NumPy
    forms, and the kernels alone (their evaluations times the time of one call)."""
    rows = []

    def loops(method, L, **params):
        out = {}
        for numpy_form in (True, False):
            if method == "lagrange" and numpy_form:   # the NumPy definition of every step, through the same loop
                out[True] = _best(lambda: run_grid(NumpyLagrange(Problem(n), LP(**params)), _scene(t_end_tau * L),
                                                   L).meta, repeat)
                continue
            out[numpy_form] = _best(lambda: run(method, n, scene=_scene(t_end_tau * L), save=False,
                                                **({"compiled": False} if numpy_form else {}), **params).meta, repeat)
        return out[True], out[False]

    def row(method, m_np, m, kernel_s):
        return dict(method=method, n=n, cells=cells, steps=m["steps"], evaluations=m["evaluations"],
                    loop_s=m["loop_s"], numpy_loop_s=m_np["loop_s"],
                    cell_steps_per_s=cells * m["steps"] / m["loop_s"],
                    numpy_cell_steps_per_s=cells * m_np["steps"] / m_np["loop_s"],
                    kernel_s=kernel_s, kernel_cell_steps_per_s=cells * m["steps"] / kernel_s,
                    kernel_share=kernel_s / m["loop_s"], speedup_vs_numpy=m_np["loop_s"] / m["loop_s"],
                    ratio=m["loop_s"] / kernel_s)

    for n in sizes:
        problem = Problem(n)
        cells = n * n
        L = problem.box("grid")
        es = EulerSolver(problem, EP(eta=0.05))
        U = es.init()
        for _ in range(20):   # a state a little way in, where the flow has started
            U, _ = es.advance(U, 0.5 * es.max_dt(U))
        rep = max(3, int(2e6 // cells))
        t = {(h, p): _time_calls(lambda: euler_kernels.euler_rhs(U, 0.05, 0.05 / 3, 0.05, h, p), rep)
             for h, p in ((True, True), (True, False), (False, True))}
        t_np = {(h, p): _time_calls(lambda: es.rhs_numpy(U, h, p), rep)
                for h, p in ((True, True), (True, False), (False, True))}
        m_np, m = loops("euler", L, eta=0.05, integrator="rk4")
        r = row("euler-rk4", m_np, m, m["evaluations"] * t[True, True])
        r.update(eval_ms=1e3 * t[True, True], numpy_eval_ms=1e3 * t_np[True, True])
        rows.append(r)
        m_np, m = loops("euler", L, eta=0.05, integrator="rkl2")
        hyp, par = 4 * m["steps"], m["evaluations"] - 4 * m["steps"]   # RK4 of the rest, RKL2 stages
        r = row("euler-rkl2", m_np, m, hyp * t[True, False] + par * t[False, True])
        r.update(eval_ms=1e3 * t[True, True], numpy_eval_ms=1e3 * t_np[True, True])
        rows.append(r)
        ls = LagrangeSolver(problem, LP())
        s = ls.init()
        for _ in range(20):
            s, _ = ls.advance(s, ls.max_dt(s))
        tk = _time_calls(lambda: ls.forces(s["X"], s["u"], s["e"], s["M"]), rep)
        ref = NumpyLagrange(problem, LP())
        tk_np = _time_calls(lambda: ref.forces_numpy(s["X"], s["u"], s["e"], s["M"]), max(3, rep // 4))
        m_np, m = loops("lagrange", L)
        r = row("lagrange", m_np, m, m["evaluations"] * tk)
        r.update(eval_ms=1e3 * tk, numpy_eval_ms=1e3 * tk_np)
        rows.append(r)
    return rows


def fv_rows(sizes=(96, 192), t_end_tau: float = 0.25, repeat: int = 2) -> list[dict]:
    """fv (pyro-hydro) against the project's Euler (RKL2, eta 0.05) at the same n in the same run:
    cell-steps per second of the whole loop, and wall time per unit of simulated time (each method
    takes its own steps, shortened to land on the scene's sample times), with fv's compiled tracing
    and with pyro's own."""
    rows = []
    for params in ({}, dict(tracing="pyro")):   # load the compiled kernels before anything is timed
        run("fv", 8, scene=_scene(2.0), save=False, **params)
    run("euler", 8, scene=_scene(2.0), save=False)
    for n in sizes:
        L, cells = Problem(n).box("grid"), n * n
        scene = _scene(t_end_tau * L)
        m = {name: _best(lambda: run(method, n, scene=scene, save=False, **params).meta, repeat)
             for name, method, params in (("fv", "fv", {}), ("fv_pyro", "fv", dict(tracing="pyro")),
                                          ("euler", "euler", dict(eta=0.05)))}
        rate = {k: cells * v["steps"] / v["loop_s"] for k, v in m.items()}
        rows.append(dict(n=n, cells=cells, t_end=t_end_tau * L, **{f"{k}_steps": v["steps"] for k, v in m.items()},
                         **{f"{k}_loop_s": v["loop_s"] for k, v in m.items()},
                         **{f"{k}_cell_steps_per_s": r for k, r in rate.items()},
                         fv_over_euler_rate=rate["fv"] / rate["euler"],
                         fv_over_euler_time=m["fv"]["loop_s"] / m["euler"]["loop_s"],   # both to the same t_end
                         tracing_speedup=m["fv_pyro"]["loop_s"] / m["fv"]["loop_s"]))
    return rows


def profile(method: str, n: int, t_end_tau: float = 0.25, top: int = 8, **params) -> list[dict]:
    """The ``top`` functions by own time of a short run (cProfile): name, calls, seconds, share."""
    L = Problem(n).box(get(method).layout)
    pr = cProfile.Profile()
    pr.enable()
    run(method, n, scene=_scene(t_end_tau * L), save=False, **params)
    pr.disable()
    st = pstats.Stats(pr, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values())
    items = sorted(st.stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    return [dict(function=f"{Path(k[0]).name}:{k[1]}({k[2]})", calls=v[1], own_s=v[2], share=v[2] / total)
            for k, v in items]


def run_throughput(root="results", particle_sizes=(64, 128), grid_sizes=(96, 192), repeat: int = 3,
                   out=print) -> dict:
    """Measure, write results/bench/throughput.json, return it."""
    t0 = time.perf_counter()
    out("throughput: particles (lmp, library, driver, numba) ...")
    prow = particle_rows(particle_sizes, repeat=repeat)
    out("throughput: grids (Euler RK4 / RKL2, Lagrange, numba) ...")
    grow = grid_rows(grid_sizes, repeat=max(1, repeat - 1))
    out("throughput: fv against Euler ...")
    frow = fv_rows(grid_sizes, repeat=max(1, repeat - 1))
    out("throughput: profiles ...")
    prof = {"euler-rkl2": profile("euler", max(grid_sizes), eta=0.05, integrator="rkl2"),
            "lagrange": profile("lagrange", max(grid_sizes)), "fv": profile("fv", max(grid_sizes)),
            "spam_m": profile("spam_m", max(particle_sizes), t_end_tau=0.1)}
    res = dict(particles=prow, grids=grow, fv=frow, profiles=prof, machine=machine(), versions=dict(versions()),
               numba_threads=numba.get_num_threads(), omp_threads_lammps=2, repeat=repeat,
               load1_at_end=os.getloadavg()[0], wall_s=time.perf_counter() - t0)
    bench = Path(root) / "bench"
    bench.mkdir(parents=True, exist_ok=True)
    atomic_write(bench / "throughput.json", lambda f: f.write(to_json(res, indent=2) + "\n"))
    out(f"throughput: {res['wall_s']:.0f} s -> {bench / 'throughput.json'}")
    return res
