"""fv: the inviscid continuum solved by an established finite-volume code, pyro-hydro (docs/physics.md 7).

The compressible Euler equations without viscosity or heat conduction (gamma = 2, P = rho e) on
the periodic unit grid, L = n, with the paper's initial state, solved by Zingale's pyro-hydro:
by default its unsplit corner-transport-upwind scheme (Colella 1990) with piecewise-linear
reconstruction in characteristic variables, 4th-order monotonised-central slopes, Colella &
Woodward flattening at shocks and the HLLC Riemann solver; ``--solver compressible_rk`` is its
method-of-lines variant and ``compressible_fv4`` its 4th-order one. The yardstick that
``expansion reference`` extrapolates, and a peer a user would otherwise pick.

Choices:

* Initial state as exact cell averages: rho = <f(x)> <f(y)> and rho e = rho^2/2 averaged as
  <f^2(x)> <f^2(y)> / 2, so the total mass and internal energy are the continuum's (E0/M = 0.27341).
* pyro's artificial viscosity is off (cvisc = 0, not offered): in pyro-hydro 4.5.1 its face loop
  stops one face short on periodic grids, so mass and energy drift (measured 4e-5 of each at 64^2
  to t = 0.4 L); the Riemann solver's upwinding and the flattening capture the shocks. With it off,
  every offered setting conserves mass, momentum and energy to round-off (tests).
* The time step is pyro's CFL limit (cfl 0.8 of dx / max(|u| + c)), without its start-up ramp;
  steps are shortened to land on the scene's sample times, or, with ``sample_every_tau = None``,
  every step is recorded (the reference ladder: the CFL alone sets the steps at every level).
* The default solver's characteristic tracing (``pyro.compressible.interface.states``), its
  monotonised-central slope limiters (``pyro.mesh.reconstruction.limit``) and its HLLC Riemann
  solver (``pyro.compressible.riemann.riemann_hllc``) run as compiled drop-ins of the same
  equations (``tracing.py`` beside this file; ``--tracing pyro`` for pyro's own): pyro's
  tracing allocates a dozen small arrays per cell and took half of every step, its limiters a
  dozen whole-grid NumPy temporaries per variable and direction, its HLLC three small arrays per
  face. Tests hold the tracing to 1e-13 of pyro's function, the limiters and HLLC to pyro's
  numbers bit for bit, and whole runs to 1e-12 of K; the other solvers do not call them.
* pyro writes its full parameter file, ``inputs.auto``, into the working folder; it is kept
  beside the results as ``pyro-inputs.auto`` (the run's settings in pyro's own words).

K = sum over cells of (1/2) rho |v|^2 dA (dA = 1). Vacuum (the free expansion) is gas at
``rho_floor`` with e = rho/2, as for the other grid methods.
"""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from importlib import metadata

import numpy as np

from expansion.core.params import check, option
from expansion.core.problem import GAMMA
from expansion.methods.grid_driver import ConservedTotals, run_grid

SOLVERS = ("compressible", "compressible_rk", "compressible_fv4")
RIEMANN = ("HLLC", "CGF")
TRACINGS = ("compiled", "pyro")
ARTIFACT = "pyro-inputs.auto"


@dataclass(frozen=True)
class Params:
    """fv settings; every field is a CLI flag."""

    solver: str = option("compressible", "pyro solver: compressible (unsplit CTU, PLM), compressible_rk "
                         "(method of lines, RK4), compressible_fv4 (4th-order finite volume)", choices=SOLVERS)
    riemann: str = option("HLLC", "Riemann solver: HLLC, or CGF (Colella, Glaz & Ferguson's two-shock)",
                          choices=RIEMANN)
    limiter: int = option(2, "slope limiter: 0 none (unlimited), 1 2nd-order MC, 2 4th-order MC", low=0, high=2)
    flattening: bool = option(True, "flatten the reconstruction at strong shocks (Colella & Woodward)")
    cfl: float = option(0.8, "fraction of the CFL time step", low=0.0, high=1.0, low_open=True)
    rho_floor: float = option(1e-3, "density of the gas that stands in for vacuum (free expansion)",
                              low=0.0, low_open=True)
    tracing: str = option("compiled", "the CTU solver's characteristic tracing, slope limiters and HLLC solver: "
                          "compiled (expansion's drop-ins, the same equations) or pyro (pyro's own)", choices=TRACINGS,
                          run_only=True)

    def __post_init__(self):
        check(self)


@contextlib.contextmanager
def _inside(folder):
    """pyro writes inputs.auto into the working directory: keep it in the run's own folder."""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(cwd)


class FVSolver(ConservedTotals):
    """State: conserved (rho, m_x, m_y, E) on the n x n cells, shape (4, n, n); pyro holds a copy with ghosts."""

    def __init__(self, problem, params: Params, workdir):
        self.problem, self.p = problem, params
        self.n, self.L = problem.n, problem.box("grid")
        self.workdir = workdir
        self.refused = None
        self.sim = self._pyro()
        self.observers = dict(K=self._K, energy=self._energy, momentum=self._momentum, mass=self._mass,
                              entropy=self._entropy)

    def _pyro(self):
        from pyro import Pyro   # deferred: importing pyro compiles (or loads) its numba kernels
        n, L, p = self.n, self.L, self.p
        settings = {"mesh.nx": n, "mesh.ny": n, "mesh.xmin": -L / 2, "mesh.xmax": L / 2, "mesh.ymin": -L / 2,
                    "mesh.ymax": L / 2, "eos.gamma": GAMMA, "driver.tmax": 1e300, "driver.max_steps": 2 ** 62,
                    "driver.cfl": p.cfl, "compressible.cvisc": 0.0, "compressible.riemann": p.riemann,
                    "compressible.limiter": p.limiter, "compressible.use_flattening": int(p.flattening)}
        for side in ("xlboundary", "xrboundary", "ylboundary", "yrboundary"):
            settings[f"mesh.{side}"] = "periodic"
        solver = Pyro(p.solver)
        solver.add_problem("expansion", lambda data, rp: None)   # the state is set from init()
        with _inside(self.workdir):
            solver.initialize_problem("expansion", inputs_dict=settings)
        if os.path.exists(os.path.join(self.workdir, "inputs.auto")):
            os.replace(os.path.join(self.workdir, "inputs.auto"), os.path.join(self.workdir, ARTIFACT))
        return solver.sim

    # -- state ---------------------------------------------------------------------------------
    def init(self) -> np.ndarray:
        """Exact cell averages of the initial state (:meth:`Problem.cell_averages`: see the module
        docstring); vacuum as gas at rho_floor with e = rho_floor/2. Every state starts at rest."""
        rho, rho_e = self.problem.cell_averages(self.p.rho_floor)
        return np.stack([rho, np.zeros_like(rho), np.zeros_like(rho), rho_e])

    def _load(self, U) -> None:
        d = self.sim.cc_data
        for k, name in enumerate(("density", "x-momentum", "y-momentum", "energy")):
            d.get_var(name).v()[:, :] = U[k]
        d.fill_BC_all()

    def _read(self) -> np.ndarray:
        d = self.sim.cc_data
        return np.stack([np.array(d.get_var(name).v()) for name in ("density", "x-momentum", "y-momentum", "energy")])

    def max_dt(self, U) -> float:
        self._load(U)
        self.sim.method_compute_timestep()
        return float(self.sim.dt)

    def advance(self, U, dt):
        self._load(U)
        self.sim.dt = dt
        try:
            compiled = self.p.tracing == "compiled" and self.p.solver == "compressible"
            if compiled:
                from expansion.methods.fv import tracing   # deferred: it imports pyro (1 s with matplotlib)
            with tracing.use() if compiled else contextlib.nullcontext():
                self.sim.evolve()
        except AssertionError as exc:   # pyro asserts rho > 0 and e > 0 on the state it starts from
            self.refused = f"pyro refused the state: {exc}"
            return np.full_like(U, np.nan), 1
        return self._read(), 1

    def check(self, U):
        if self.refused:
            return self.refused
        if not np.all(np.isfinite(U)):
            return "non-finite density, momentum or energy"
        if np.min(U[0]) <= 0:
            return f"negative density {np.min(U[0]):.3g}"
        e = self._e(U)
        if np.min(e) <= 0:
            return f"negative internal energy {np.min(e):.3g}"
        return None

    def _e(self, U):
        return (U[3] - 0.5 * (U[1] ** 2 + U[2] ** 2) / U[0]) / U[0]

    # -- observers -------------------------------------------------------------------------------
    def _K(self, U) -> dict:
        """K = sum over cells of |m|^2 / (2 rho) (dA = 1)."""
        return dict(K=float(0.5 * np.sum((U[1] ** 2 + U[2] ** 2) / U[0])))

    def _entropy(self, U) -> dict:
        """S/M = sum rho ln(e / rho) / sum rho (docs/physics.md 6's s = ln(e/rho) per unit mass)."""
        return dict(S=float(np.sum(U[0] * np.log(np.maximum(self._e(U), 1e-300) / U[0])) / np.sum(U[0])))

    def fields(self, U) -> dict:
        """The scored fields (:attr:`Scene.fields_tau`) at the cell centres, dA = 1: rho, u, v and
        P = (gamma - 1) rho e."""
        xc, _ = self.problem.grid_points(staggered=True)
        X, Y = np.meshgrid(xc, xc, indexing="ij")
        one = np.ones_like(U[0])
        P = (GAMMA - 1.0) * U[0] * self._e(U)
        return dict(rho=(X, Y, U[0], one), u=(X, Y, U[1] / U[0], one), v=(X, Y, U[2] / U[0], one), P=(X, Y, P, one))

    def snapshot(self, U):
        return U[0]


def memory_bytes(problem, params) -> float:
    """Peak memory: ~250 MB of libraries and pyro's ~100 (n + 8)^2 float arrays (states, interface
    states, fluxes, scratch), measured ~60 at 256^2."""
    return 3.0e8 + 100 * 8.0 * (problem.n + 8) ** 2


def libraries() -> dict:
    try:
        return dict(pyro=metadata.version("pyro-hydro"))
    except metadata.PackageNotFoundError:
        return dict(pyro=None)


def run(problem, scene, params: Params, workdir, progress=None, checkpoint=None):
    """pyro through the shared grid loop; records what the scene lists."""
    solver = FVSolver(problem, params, workdir)
    record = run_grid(solver, scene, solver.L, progress=progress, checkpoint=checkpoint)
    record.meta.update(artifacts=[ARTIFACT] if os.path.exists(os.path.join(workdir, ARTIFACT)) else [],
                       scheme=f"pyro {params.solver}, {params.riemann}, limiter {params.limiter}, "
                       f"flattening {'on' if params.flattening else 'off'}, cfl {params.cfl:g}",
                       tracing=params.tracing if params.solver == "compressible" else None)
    if problem.vacuum:
        record.meta["vacuum"] = f"density floor {params.rho_floor:g} (e = rho/2 there)"
    return record
