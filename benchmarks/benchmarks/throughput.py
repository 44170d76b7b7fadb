"""Throughput: the compiled kernels, each against its NumPy definition, and the particle step against
its baselines, in asv's statistics.

* ``Kernels``: one call of Euler's right-hand side, Lagrange's forces and the particles' K deposit,
  compiled and in NumPy (the same arithmetic; tests hold them equal), on a state a little way in.
* ``ParticleStep``: 100 steps of SPAM's pair forces on the Table I lattice, by plain ``lmp`` (a whole
  process, its loop time read from its log), by the LAMMPS library in this process, and by the
  minimal compiled Lucy loop (:mod:`benchmarks.baselines`, one and two threads): atom-steps per
  second follow from the times (report.py).
* ``GridLoop``: Euler (RKL2, eta 0.05), Lagrange and fv through the package's loop to t = L/4.
* ``AleEvent``: one Lagrange ALE event on a small flagged patch, at two mesh sizes.
"""
from __future__ import annotations

import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import expansion
from expansion.core import diagnostics as dg
from expansion.core import resources
from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods.euler import kernels as euler_kernels
from expansion.methods.euler.solver import EulerSolver, Params as EP
from expansion.methods.lagrange import ale
from expansion.methods.lagrange.reference import NumpyLagrange
from expansion.methods.lagrange.solver import LagrangeSolver, Params as LP
from expansion.methods.lammps.decks import deck_variables, write_data
from expansion.methods.lammps.runner import LammpsSession

from . import baselines, support

expansion.configure()


class Kernels:
    """One call of a compiled kernel or of its NumPy form (``form``), on a state 20 steps in."""

    params = ([96, 192], ["euler_rhs", "lagrange_forces", "k_deposit"], ["compiled", "numpy"])
    param_names = ["n", "kernel", "form"]
    timeout = 300

    def setup(self, n, kernel, form):
        problem = Problem(n)
        if kernel == "euler_rhs":
            es = EulerSolver(problem, EP(eta=0.05))
            U = es.init()
            for _ in range(20):
                U, _ = es.advance(U, 0.5 * es.max_dt(U))
            self.call = (lambda: euler_kernels.euler_rhs(U, 0.05, 0.05 / 3, 0.05, True, True)) if form == "compiled" \
                else (lambda: es.rhs_numpy(U, True, True))
        elif kernel == "lagrange_forces":
            ls = LagrangeSolver(problem, LP())
            s = ls.init()
            for _ in range(20):
                s, _ = ls.advance(s, ls.max_dt(s))
            ref = NumpyLagrange(problem, LP())
            self.call = (lambda: ls.forces(s["X"], s["u"], s["e"], s["M"])) if form == "compiled" \
                else (lambda: ref.forces_numpy(s["X"], s["u"], s["e"], s["M"]))
        else:
            x, L = problem.lattice()
            v = np.random.default_rng(0).normal(size=x.shape)
            if form == "numpy":
                raise NotImplementedError("the deposit has no NumPy form")   # asv skips the combination
            self.call = lambda: dg.hydrodynamic_ke_particles(x, v, L, problem.h)
        self.call()    # compiled (or loaded) before the timing

    def time_call(self, n, kernel, form):
        self.call()


def _loop_time(log: str) -> float:
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on", log)
    if not loops:
        raise ValueError("no 'Loop time' line in the LAMMPS log")
    return float(loops[-1])


STEPS = 100


class _Pairs:
    """The Table I lattice at n and what runs STEPS steps of the Lucy pair forces on it, by ``how``."""

    param_names = ["n", "how"]
    number, repeat, warmup_time = 1, (3, 8, 60.0), 0.0
    timeout = 600

    def setup(self, n, how):
        self.tmp = tempfile.TemporaryDirectory(prefix="expansion-bench-pair-")
        d = self.tmp.name
        problem = Problem(n)
        self.x, self.L, self.h = *problem.lattice(), problem.h
        data = f"{d}/lattice.data"
        write_data(data, self.x, self.L, "benchmark")
        self.v = deck_variables(problem, Scene.table1(), data, 0.05, 2, pair="table", table_n=2000)
        self.v.update(decks=str(resources.decks()), thermo_every=10 * STEPS, table_file=f"{d}/lucy.table")
        if how == "library":
            self.session = LammpsSession("in.spam", self.v, d)
            self.session.lmp.command(f"run {STEPS} pre no post no")   # untimed
        elif how.startswith("numba"):
            baselines.lucy_md(self.x, np.zeros_like(self.x), self.L, self.h, 0.05, 2, parallel=how == "numba_2")
        else:
            self._lmp(0)   # Lucy's table into the folder, untimed

    def teardown(self, n, how):
        if how == "library":
            self.session.close()
        self.tmp.cleanup()

    def _lmp(self, steps: int) -> float:
        d = self.tmp.name
        cmd = [support.exe("lmp"), "-in", str(resources.decks() / "in.spam"), "-log", f"{d}/log.lammps",
               "-screen", "none", "-nocite"]
        for k, val in dict(self.v, t_end=repr(steps * 0.05)).items():
            cmd += ["-var", k, str(val)]
        subprocess.run(cmd, cwd=d, env=support.child_env(2), check=True, capture_output=True)
        return _loop_time(Path(d, "log.lammps").read_text()) if steps else 0.0


class ParticleStep(_Pairs):
    """STEPS steps of the Lucy pair forces at n, by ``how`` (module docstring), the whole call timed."""

    params = ([64, 128], ["lmp", "library", "numba_1", "numba_2"])

    def time_steps(self, n, how):
        if how == "lmp":
            self._lmp(STEPS)
        elif how == "library":
            self.session.lmp.command(f"run {STEPS} pre no post no")
        else:
            baselines.lucy_md(self.x, np.zeros_like(self.x), self.L, self.h, 0.05, STEPS, parallel=how == "numba_2")


class LmpLoop(_Pairs):
    """plain lmp's own loop time for STEPS steps, from its log (start-up excluded): the one engine that
    reports it, so a class of its own (a track_ that raised for the other engines counted as failed)."""

    params = ([64, 128], ["lmp"])

    def track_loop_s(self, n, how):
        return self._lmp(STEPS)


class GridLoop:
    """A grid method through the package's loop on the Table I problem to t = L/4."""

    params = ([96, 192], ["euler", "lagrange", "fv"])
    param_names = ["n", "method"]
    number, repeat, warmup_time = 1, (3, 6, 60.0), 0.0
    timeout = 600

    def setup(self, n, method):
        self.scene = Scene(name="benchmark", stop="t-end", t_end_tau=0.25, quantities=("K", "energy"))
        expansion.run(method, 8, scene=self.scene, save=False)   # kernels compiled or loaded

    def time_loop(self, n, method):
        expansion.run(method, n, scene=self.scene, save=False)


class AleEvent:
    """One ALE event of the Lagrange solver (rezone and remap, :func:`expansion.methods.lagrange.ale.step`)
    on the Table I mesh with one 6 x 6 patch of zones flagged and jostled: its cost should follow the
    patch, not the mesh (report.py gives the 768^2 / 96^2 ratio)."""

    params = ([96, 768],)
    param_names = ["n"]
    timeout = 300

    def setup(self, n):
        ls = LagrangeSolver(Problem(n), LP())
        s = ls.init()
        X = s["X"].copy()
        a = n // 3
        X[a:a + 6, a:a + 6] += np.random.default_rng(0).uniform(-0.15, 0.15, size=(6, 6, 2))
        flagged = np.zeros((n, n), dtype=bool)
        flagged[a:a + 6, a:a + 6] = True
        p = ls.p   # the solver's own rezone settings
        self.args = (X, np.zeros_like(X), s["e"], s["M"], ls.L, flagged, p.rezone_sweeps, p.remap_order, p.rezone_kappa,
                     p.rezone_halo)
        self.time_event(n)   # compiled (or loaded), the scratch arrays allocated

    def time_event(self, n):
        ale.step(*self.args)
