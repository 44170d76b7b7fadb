"""Euler: the staggered fixed-grid solver with viscosity and heat conduction (docs/physics.md 3).

Unknowns on a periodic n x n grid of unit spacing (L = n). Node (i, j) sits
at (-L/2 + i, -L/2 + j); zone (i, j) is the unit square between nodes i, i+1
and j, j+1, centred at (-L/2 + i + 1/2, -L/2 + j + 1/2).

* zone centres: density rho_c (the zone's mass); there too the pressure
  P = rho_c e_c, the stress sigma, the heat flux Q and every flux are formed;
* nodes: momentum m = rho_n v and total energy E = rho_n (e + v^2/2), with the
  node density rho_n the mean of the four zones around the node.

Two four-point stencils connect the grids: node -> centre (mean A, and
differences Dx, Dy over the zone), centre -> node (mean a, differences dx,
dy over the dual cell). The equations, in conservation form::

    d rho_c/dt = -(Dx m_x + Dy m_y)
    d m/dt     = -div_n(rho_c vbar vbar + P I - sigma)
    d E/dt     = -div_n((Ebar + P) vbar - sigma . vbar + Q)

with vbar = A v, Ebar = A E at the centres, sigma = eta (grad v + grad v^T)
+ (eta_V - eta)(div v) I, eta_V = eta/3, Q = -kappa grad T, T = e, kappa = eta
(docs/physics.md 3). Each node update is a difference of centre fluxes, so total
mass, momentum and energy are conserved to round-off.

A four-point stencil cannot see the nodal checkerboard (-1)^(i+j): its
differences vanish at every centre, so neither pressure nor viscosity acts on
it. ``K_cb`` reports the kinetic energy in that mode (the zone-wise
combination (v_00 - v_10 - v_01 + v_11)/4).

The right-hand side runs as a compiled kernel (``kernels.py`` beside this file, the
same arithmetic as ``rhs_numpy`` to round-off, 2.3 to 3.3 times faster per call
as measured by ``expansion bench``).

Time integration: ``rk4`` (classical, dt from the sound-speed CFL limit and
the diffusive limit) or ``rkl2`` (Strang split: RKL2 super-time-stepping of
the viscous and conductive terms, Meyer, Balsara & Aslam 2014, around an RK4
step of the rest, at the hyperbolic dt alone).

K(t) = sum over nodes of |m|^2 / (2 rho_n), the kinetic energy of the
velocities the scheme carries, each node with the mass of its dual cell.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from expansion.core import diagnostics as dg
from expansion.core.params import check, option
from expansion.core.problem import pressure, sound_speed
from expansion.methods.euler import kernels as compiled
from expansion.methods.grid_driver import ConservedTotals, run_grid

INTEGRATORS = ("rkl2", "rk4")
POSITIVITY = ("auto", "cap", "off")
RK4_REAL = 2.785   # RK4's stability interval on the negative real axis
RK4_IMAG = 2.828   # ... and on the imaginary axis


@dataclass(frozen=True)
class Params:
    """Euler settings; every field is a CLI flag. kappa = eta and eta_V = eta/3 (docs/physics.md 3) follow."""

    eta: float = option(0.05, "shear viscosity; heat conductivity kappa = eta, bulk viscosity eta/3", low=0.0)
    integrator: str = option("rkl2", "rkl2: RKL2 super-steps for viscosity and conduction around RK4; "
                             "rk4: classical RK4 at the diffusive limit", choices=INTEGRATORS)
    cfl: float = option(0.5, "fraction of RK4's stable step for the sound waves (above 1 for stress tests)",
                        low=0.0, high=4.0, low_open=True)
    diffusive_safety: float = option(0.9, "fraction of the diffusive stability limit", low=0.0, high=1.0,
                                     low_open=True)
    rho_floor: float = option(1e-3, "density of the gas that stands in for vacuum (free expansion)",
                              low=0.0, low_open=True)
    positivity: str = option("auto", "the floor gas's bounds during the run: cap, a zone's density is kept at least "
                             "rho_floor (the mass tallied) and a node whose e falls below rho_floor/2 gets the deficit "
                             "from its own kinetic energy (total energy kept, the heat tallied as W_cap); off: neither, "
                             "a negative e or density stops the run as unstable; auto: cap for a state that holds "
                             "vacuum (the free expansion), off otherwise (so an inviscid run of the sinusoid still "
                             "says it is unstable)", choices=POSITIVITY)
    compiled: bool = option(True, "compiled (numba) right-hand side; off: the NumPy definition", run_only=True)

    def __post_init__(self):
        check(self)

    @property
    def eta_v(self) -> float:
        """Bulk viscosity eta_V = eta / 3 (docs/physics.md 3)."""
        return self.eta / 3.0

    @property
    def kappa(self) -> float:
        """Heat conductivity kappa = eta (docs/physics.md 3)."""
        return self.eta


# -- the two four-point stencils (periodic) -------------------------------------------------

def _up(f, axis):      # f[i+1]
    return np.roll(f, -1, axis=axis)


def _down(f, axis):    # f[i-1]
    return np.roll(f, 1, axis=axis)


def node_to_centre(f):
    """A f: mean of the four nodes of each zone. (n, n) -> (n, n)."""
    g = f + _up(f, 0)
    return 0.25 * (g + _up(g, 1))


def node_diff(f):
    """(Dx f, Dy f) at zone centres from the four nodes (unit spacing)."""
    gx = _up(f, 0) - f
    gy = _up(f, 1) - f
    return 0.5 * (gx + _up(gx, 1)), 0.5 * (gy + _up(gy, 0))


def centre_to_node(g):
    """a g: mean of the four zones around each node."""
    f = g + _down(g, 0)
    return 0.25 * (f + _down(f, 1))


def centre_div(gx, gy):
    """dx gx + dy gy at nodes: the flux divergence over each node's dual cell."""
    hx = gx - _down(gx, 0)
    hy = gy - _down(gy, 1)
    return 0.5 * (hx + _down(hx, 1)) + 0.5 * (hy + _down(hy, 0))


class EulerSolver(ConservedTotals):
    """State (rho_c, m_x, m_y, E) as a (4, n, n) array; see the module docstring."""

    def __init__(self, problem, params: Params):
        self.problem, self.p = problem, params
        self.n = problem.n
        self.tallies = dict(mass_added=0.0, W_cap=0.0, capped=0)   # the floors' accounts (checkpointed)
        self.floors = params.positivity == "cap" or (params.positivity == "auto" and problem.vacuum)
        self.eta, self.eta_v, self.kappa = params.eta, params.eta_v, params.kappa
        self.observers = dict(K=self._K, energy=self._energy, momentum=self._momentum, mass=self._mass,
                              entropy=self._entropy, health=self._checkerboard)

    # -- state -------------------------------------------------------------
    def init(self) -> np.ndarray:
        """Fields sampled from the formula (the Problem's initial state): rho at the centres, the
        specific energy e (= rho/2) and the velocity at the nodes; m = rho_n v, E = rho_n (e + v^2/2).

        Vacuum (the free expansion) is a gas of density ``rho_floor`` with
        e = rho_floor/2: the scheme has no empty zones. The sinusoid's least
        density, 0.0028, lies above the default floor, which then does nothing.
        A node on a jump (a slab's or the square's edge) takes the mean of its two sides.
        """
        xn, L = self.problem.grid_points(staggered=False)
        xc, _ = self.problem.grid_points(staggered=True)
        floor = self.p.rho_floor
        rho_c = np.maximum(self.problem.density(xc[:, None], xc[None, :], L), floor)
        e_n = np.maximum(self.problem.specific_energy(xn[:, None], xn[None, :], L), 0.5 * floor)
        vx, vy = self.problem.velocity(xn[:, None], xn[None, :], L)
        rho_n = centre_to_node(rho_c)
        return np.stack([rho_c, rho_n * vx, rho_n * vy, rho_n * (e_n + 0.5 * (vx * vx + vy * vy))])

    def primitives(self, U):
        rho_c, mx, my, E = U
        rho_n = centre_to_node(rho_c)
        vx, vy = mx / rho_n, my / rho_n
        e_n = E / rho_n - 0.5 * (vx * vx + vy * vy)
        return rho_c, rho_n, vx, vy, e_n

    # -- right-hand sides -----------------------------------------------------
    def rhs(self, U, hyperbolic=True, parabolic=True):
        """dU/dt: the compiled kernel (``params.compiled``, the default) or :meth:`rhs_numpy`."""
        if self.p.compiled:
            return compiled.euler_rhs(U, self.eta, self.eta_v, self.kappa, hyperbolic, parabolic)
        return self.rhs_numpy(U, hyperbolic, parabolic)

    def rhs_numpy(self, U, hyperbolic=True, parabolic=True):
        """The right-hand side in NumPy: the definition (module docstring) and the kernel's test oracle."""
        rho_c, mx, my, E = U
        rho_n = centre_to_node(rho_c)
        vx, vy = mx / rho_n, my / rho_n
        vxc, vyc = node_to_centre(vx), node_to_centre(vy)
        out = np.zeros_like(U)
        Fxx = Fxy = Fyy = FEx = FEy = 0.0
        if hyperbolic:
            e_n = E / rho_n - 0.5 * (vx * vx + vy * vy)
            P = pressure(rho_c, node_to_centre(e_n))
            dmx, dmy = node_diff(mx)[0], node_diff(my)[1]
            out[0] = -(dmx + dmy)
            rv = rho_c * vxc
            Fxx, Fxy, Fyy = rv * vxc + P, rv * vyc, rho_c * vyc * vyc + P
            H = node_to_centre(E) + P
            FEx, FEy = H * vxc, H * vyc
        if parabolic and self.eta > 0:
            ux, uy = node_diff(vx)
            wx, wy = node_diff(vy)
            div = ux + wy
            lam = self.eta_v - self.eta
            sxx = 2 * self.eta * ux + lam * div
            syy = 2 * self.eta * wy + lam * div
            sxy = self.eta * (uy + wx)
            if not hyperbolic:
                e_n = E / rho_n - 0.5 * (vx * vx + vy * vy)
            Tx, Ty = node_diff(e_n)
            Fxx = Fxx - sxx
            Fxy = Fxy - sxy
            Fyy = Fyy - syy
            FEx = FEx - (sxx * vxc + sxy * vyc) - self.kappa * Tx
            FEy = FEy - (sxy * vxc + syy * vyc) - self.kappa * Ty
        if hyperbolic or (parabolic and self.eta > 0):
            out[1] = -centre_div(Fxx, Fxy)
            out[2] = -centre_div(Fxy, Fyy)
            out[3] = -centre_div(FEx, FEy)
        return out

    # -- time steps -------------------------------------------------------------
    def hyperbolic_dt(self, U) -> float:
        """CFL: RK4's imaginary-axis bound over the largest centred-difference
        frequency, |lambda| <= (|v_x| + c) + (|v_y| + c) on a unit grid."""
        _, rho_n, vx, vy, e_n = self.primitives(U)
        c = sound_speed(e_n)
        speed = np.max(np.abs(vx) + np.abs(vy) + 2 * c)
        return self.p.cfl * RK4_IMAG / speed

    def parabolic_rate(self, U) -> float:
        """Largest decay rate of the viscous / conductive operator: the
        node-centre-node Laplacian has eigenvalues down to -4 on a unit grid;
        the longitudinal viscosity acts with (eta + eta_V) = 4 eta / 3, the
        conduction with kappa / (rho c_v), c_v = 1."""
        if self.eta == 0:
            return 0.0
        rho_min = float(np.min(centre_to_node(U[0])))
        return 4.0 * max(self.eta + self.eta_v, self.kappa) / rho_min

    def max_dt(self, U) -> float:
        dt_h = self.hyperbolic_dt(U)
        if self.p.integrator == "rkl2":
            return dt_h
        rate = self.parabolic_rate(U)
        dt_p = self.p.diffusive_safety * RK4_REAL / rate if rate > 0 else math.inf
        return min(dt_h, dt_p)

    def advance(self, U, dt):
        U, evals = self._integrate(U, dt)
        return self._floors(U), evals

    def _integrate(self, U, dt):
        if self.p.integrator == "rk4":
            return _rk4(lambda V: self.rhs(V), U, dt), 4
        rate = self.parabolic_rate(U)
        if rate == 0:
            return _rk4(lambda V: self.rhs(V, parabolic=False), U, dt), 4
        par = lambda V: self.rhs(V, hyperbolic=False)
        stage = compiled.rkl2_stage if self.p.compiled else _rkl2_stage_numpy
        U, n1 = _rkl2(par, U, 0.5 * dt, self.p.diffusive_safety * 2.0 / rate, stage)
        U = _rk4(lambda V: self.rhs(V, parabolic=False), U, dt)
        U, n2 = _rkl2(par, U, 0.5 * dt, self.p.diffusive_safety * 2.0 / rate, stage)
        return U, n1 + n2 + 4

    def _floors(self, U):
        """The floor gas's bounds, after each step, each tallied (:attr:`tallies`): a zone's density
        below ``rho_floor`` is raised to it (mass added), and with ``positivity`` cap a node whose
        specific internal energy falls below the floor gas's, rho_floor/2, gets it back from its own
        kinetic energy: |v| scaled so that E/rho_n - |v|^2/2 = rho_floor/2, E unchanged (the kinetic
        energy turned into heat tallied as W_cap; momentum changes at that node only, by symmetry
        not in total). A state above both bounds is returned untouched: the sinusoid never reaches
        them (Table I unchanged). Only with :attr:`floors` on (``positivity``)."""
        if not self.floors:
            return U
        floor = self.p.rho_floor
        if np.min(U[0]) < floor:
            low = U[0] < floor
            U = U.copy()
            self.tallies["mass_added"] += float(np.sum(floor - U[0][low]))
            U[0][low] = floor
        if not np.all(np.isfinite(U)):
            return U
        _, rho_n, vx, vy, e_n = self.primitives(U)
        e_min = 0.5 * floor
        bad = e_n < e_min
        if not bad.any():
            return U
        k_old = 0.5 * (vx * vx + vy * vy)
        k_new = np.maximum(U[3] / rho_n - e_min, 0.0)
        if np.any(bad & (k_new <= 0)):   # not even the whole kinetic energy makes up the deficit
            return U                      # (check() then stops the run)
        scale = np.sqrt(np.where(bad & (k_old > 0), k_new / np.where(k_old > 0, k_old, 1.0), 1.0))
        U = U.copy()
        self.tallies["W_cap"] += float(np.sum(rho_n[bad] * (k_old[bad] - k_new[bad])))
        self.tallies["capped"] += int(bad.sum())
        U[1] *= scale
        U[2] *= scale
        return U

    # -- what the scene records (one observer per quantity) -------------------------------------
    def _K(self, U) -> dict:
        """K = sum over nodes of |m|^2 / (2 rho_n): each node with the mass of its dual cell."""
        _, rho_n, vx, vy, _ = self.primitives(U)
        return dict(K=dg.grid_ke(rho_n, vx, vy))

    def _entropy(self, U) -> dict:
        """S/M = sum_n rho_n ln(e_n / rho_n) / sum_n rho_n, the grid's form of docs/physics.md 6's
        s = ln(e / rho) per unit mass (no fluctuations on a grid)."""
        _, rho_n, _, _, e_n = self.primitives(U)
        return dict(S=float(np.sum(rho_n * np.log(np.maximum(e_n, 1e-300) / rho_n)) / np.sum(rho_n)))

    def fields(self, U) -> dict:
        """The fields a scene with an exact answer scores (:attr:`Scene.fields_tau`): {name: (x, y,
        values, dA)}: rho and P = rho_c e_c (as the scheme forms it) at the zone centres, the
        velocity (u, v) at the nodes; dA = 1."""
        rho_c, _, vx, vy, e_n = self.primitives(U)
        xn, _ = self.problem.grid_points(staggered=False)
        xc, _ = self.problem.grid_points(staggered=True)
        Xc, Yc = np.meshgrid(xc, xc, indexing="ij")
        Xn, Yn = np.meshgrid(xn, xn, indexing="ij")
        one = np.ones_like(rho_c)
        P = pressure(rho_c, node_to_centre(e_n))
        return dict(rho=(Xc, Yc, rho_c, one), u=(Xn, Yn, vx, one), v=(Xn, Yn, vy, one), P=(Xc, Yc, P, one))

    def _checkerboard(self, U) -> dict:
        """K_cb: the kinetic energy of the nodal checkerboard, which the stencils cannot see."""
        rho_c, _, vx, vy, _ = self.primitives(U)
        cbx = 0.25 * (vx - _up(vx, 0) - _up(vx, 1) + _up(_up(vx, 0), 1))
        cby = 0.25 * (vy - _up(vy, 0) - _up(vy, 1) + _up(_up(vy, 0), 1))
        return dict(K_cb=dg.grid_ke(rho_c, cbx, cby))

    def check(self, U):
        if not np.all(np.isfinite(U)):
            return "non-finite density, momentum or energy"
        rho_c, rho_n, vx, vy, e_n = self.primitives(U)
        if np.min(rho_c) <= 0:
            return f"negative density {np.min(rho_c):.3g}"
        if np.min(e_n) <= 0:
            return f"negative internal energy {np.min(e_n):.3g}"
        return None


def _rk4(f, U, dt):
    k1 = f(U)
    k2 = f(U + 0.5 * dt * k1)
    k3 = f(U + 0.5 * dt * k2)
    k4 = f(U + dt * k3)
    return U + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def rkl2_stages(dt: float, dt_fe: float) -> int:
    """Smallest s with RKL2's stable step dt_fe (s^2 + s - 2)/4 >= dt (MBA 2014, eq. 21)."""
    return max(2, math.ceil(0.5 * (math.sqrt(9.0 + 16.0 * dt / dt_fe) - 1.0)))


def _rkl2_stage_numpy(Yp, Yp2, U, F, L0, mu, nu, mut_dt, gt_dt):
    """One RKL2 stage, the definition of ``kernels.rkl2_stage``."""
    return mu * Yp + nu * Yp2 + (1.0 - mu - nu) * U + mut_dt * F + gt_dt * L0


def _rkl2(f, U, dt, dt_fe, stage=_rkl2_stage_numpy):
    """One RKL2 super-step of length dt for dU/dt = f(U) (Meyer, Balsara & Aslam 2014).

    dt_fe is the forward-Euler limit 2/|lambda_max|; ``stage`` does one stage update.
    Returns (U, evaluations).
    """
    s = rkl2_stages(dt, dt_fe)
    w1 = 4.0 / (s * s + s - 2.0)
    b = [1.0 / 3.0] * 3 + [(j * j + j - 2.0) / (2.0 * j * (j + 1.0)) for j in range(3, s + 1)]
    L0 = f(U)
    Y_prev2 = U
    Y_prev = U + (b[1] * w1) * dt * L0   # mu~_1 = b_1 w1 = w1 / 3
    for j in range(2, s + 1):
        mu = (2.0 * j - 1.0) / j * b[j] / b[j - 1]
        nu = -(j - 1.0) / j * b[j] / b[j - 2]
        mut = mu * w1
        gt = -(1.0 - b[j - 1]) * mut
        Y = stage(Y_prev, Y_prev2, U, f(Y_prev), L0, mu, nu, mut * dt, gt * dt)
        Y_prev2, Y_prev = Y_prev, Y
    return Y_prev, s


def memory_bytes(problem, params) -> float:
    """Peak memory: ~180 MB of libraries and ~30 (n, n) float arrays of state, stages and temporaries."""
    return 2.5e8 + 30 * 8.0 * problem.N


def run(problem, scene, params: Params, workdir=None, progress=None, checkpoint=None):
    """The Euler solver through the shared grid loop; records what the scene lists."""
    solver = EulerSolver(problem, params)
    record = run_grid(solver, scene, problem.box("grid"), progress=progress, checkpoint=checkpoint)
    record.meta.update(eta=params.eta, eta_v=params.eta_v, kappa=params.kappa)
    t = solver.tallies
    if problem.vacuum or t["capped"] or t["mass_added"]:
        E0 = record.meta.get("E0") or 1.0
        record.meta["vacuum"] = dict(treatment=f"density floor {params.rho_floor:g} (e = rho/2 there); positivity "
                                     f"{'cap' if solver.floors else 'off'}", mass_added=t["mass_added"],
                                     mass_added_over_M=t["mass_added"] / problem.mass("grid"), energy_added=0.0,
                                     W_cap=t["W_cap"], W_cap_over_E0=t["W_cap"] / E0, capped_node_steps=t["capped"])
    return record
