"""Lagrange: the quadrilateral moving-grid solver (docs/physics.md 3, "Lagrange").

Mesh: n x n periodic nodes, mapped like the particle lattice so that every
zone holds mass (L/n)^2/(1+a)^2 = 1/3.61 (docs/physics.md 2, Fig. 3 left). Zone (i, j)
has corners 1..4 = nodes (i, j), (i+1, j), (i+1, j+1), (i, j+1),
counter-clockwise. Node mass: a quarter of each of its four zones, so every
node carries 1/3.61 too. The other initial states (the free expansion, the double
shock tube) start on a uniform mesh whose zones hold the state's exact cell
averages, vacuum as gas at ``rho_floor`` (no empty zones): :meth:`Problem.mesh`.

Compatible staggered hydrodynamics (Caramana, Burton, Shashkov & Whalen,
J. Comput. Phys. 146, 227, 1998):

* corner force of zone z on its node p: f_zp = (P_z + q_z) dA_z/dx_p, with
  A_z the zone area (shoelace), plus the edge-viscosity and hourglass forces;
* m_p du_p/dt = sum_z f_zp;  M_z de_z/dt = -sum_p f_zp . u_p;  P = rho e;
* time: predictor to the half step with the forces at t^n, then
  u^{n+1} = u^n + dt F^{n+1/2}/m, x^{n+1} = x^n + dt ubar, and
  e^{n+1} = e^n - dt sum_p f^{n+1/2}_zp . ubar / M_z with ubar = (u^n + u^{n+1})/2:
  the same forces and velocities in both updates, so kinetic + internal
  energy is conserved to round-off, and the scheme is second order;
* dt = cfl * min_z l_z / sqrt(c^2 + 2 q/rho) (the viscous sound speed; l the
  shortest zone height), also limited so no zone changes its area by more
  than ``max_dvol`` per step. cfl = 0.6 with the edge viscosity (and none), by
  the particle time step's rule (``expansion bench --part cfl``: every
  extremum's shift from cfl 0.15 at most a tenth of its distance from the
  continuum at 48^2, 96^2 and 192^2, worst 0.49 of that at 96^2; cfl 1.2 fails
  at 192^2, 0.8 runs): half the steps of the earlier 0.3. The zone viscosity
  keeps 0.3: at 96^2 it goes unstable (negative e near t = 60) from cfl 0.4
  on, with or without its limiter, and runs to its first minimum at 0.3.

Beyond the paper's sizes and times the pure Lagrangian mesh fails (docs/methods/lagrange.md,
"Why ALE"); two additions, each switchable, keep it going: the time step also respects the
stability limit of the explicit hourglass damping (``--no-hourglass-dt`` drops it), and zones
whose quality fails are rezoned and remapped (``ale.py``; ``--rezone none`` is the pure
Lagrangian method).

Dissipation, each switchable (``--viscosity``, ``--hourglass``, ``--no-controls``):

* ``edge`` viscosity (default; Caramana, Shashkov & Whalen, J. Comput. Phys. 144,
  70, 1998): for each compressing edge of a zone (du . dx < 0),
  q = rho [c2 (gamma+1)/4 |du| + sqrt((c2 (gamma+1)/4)^2 du^2 + c1^2 c^2)] |du|,
  c1 = c2 = 1, acting along du on the edge's two nodes through the median-mesh
  segment from the zone centre to the edge midpoint;
* ``zone`` viscosity (von Neumann-Richtmyer / Wilkins): an isotropic
  q = rho (c_quad l^2 d^2 + c_lin c l |d|) for d = div u < 0, l = sqrt(A),
  c_quad = 2, c_lin = 1, added to P;
* the limiter (``--limiter christensen``, default; ``none`` switches it off): both
  viscosities are multiplied by (1 - psi), psi = max(0, min((r_l + r_r)/2, 2 r_l, 2 r_r, 1))
  (Christensen's monotonic limiter, LLNL report UCRL-JC-105269, 1990, as Caramana, Shashkov &
  Whalen 1998 apply it to the edge viscosity), with r_l, r_r the ratios of the neighbouring
  velocity gradients along the mesh line to this edge's (edge viscosity) or of the neighbouring
  zones' div u to this zone's (zone viscosity): psi = 1 in uniform or smoothly varying
  compression, where q is off; psi -> 0 at a jump, where q acts in full;
* hourglass control: Flanagan & Belytschko's viscous form (Int. J. Numer.
  Meth. Eng. 17, 679, 1981): the two zero-energy modes of each quadrilateral,
  q_hg = sum_i gamma_i u_i with gamma orthogonal to every linear velocity
  field, are damped by f_i = -4 kappa rho c sqrt(A) q_hg gamma_i, kappa = 0.1.
  Chosen over subzonal pressures because it is a few lines, vanishes for
  linear flow on any quadrilateral, and heats compatibly (sum f . u <= 0).

The forces, both viscosities and the limiter run as a compiled kernel (``kernels.py`` beside
this file), the same arithmetic to round-off as their NumPy definition (``reference.py``). The scene's ``dissipation``
quantity records W_q and W_hg, the work the viscosity and the hourglass forces have done so far
(-sum_t dt sum_p f . ubar of each part: the heat each has made out of kinetic energy).

The hourglass energy E_hg = sum_z M_z |q_hg|^2 / 2 (the kinetic energy in those
modes: for a pure mode of amplitude U on a square zone it is M U^2/2) is
recorded beside K. Zones whose area turns non-positive are counted
(``inverted``); the run goes on while the state stays finite and e > 0.

K(t) = sum_p m_p |u_p|^2 / 2 over the nodes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from expansion.core import diagnostics as dg
from expansion.core.params import check, option
from expansion.methods.grid_driver import run_grid
from expansion.methods.lagrange import ale
from expansion.methods.lagrange import kernels as compiled
from expansion.core.mesh import Mesh, area_and_gradient

VISCOSITIES = ("none", "edge", "zone")   # the kernel's viscosity modes 0, 1, 2
CFL_EDGE = 0.6    # by the time-step rule (module docstring); 1.2 fails at 192^2
CFL_ZONE = 0.3    # the zone viscosity goes unstable at 96^2 from cfl 0.4 on (0.3 runs to the minimum)
LIMITERS = ("christensen", "none")
REZONES = ("auto", "winslow", "eulerian", "none")


@dataclass(frozen=True)
class Params:
    """Lagrange settings; every field is a CLI flag."""

    viscosity: str = option("edge", "artificial viscosity: edge (Caramana, Shashkov & Whalen), zone "
                            "(Wilkins), or none", choices=VISCOSITIES)
    hourglass: float = option(0.1, "Flanagan-Belytschko hourglass coefficient kappa (0: off)", low=0.0)
    controls: bool = option(True, "viscosity, hourglass control and ALE on (off: all off, the paper's Fig. 1 left)")
    c1: float = option(1.0, "edge viscosity: linear coefficient", low=0.0)
    c2: float = option(1.0, "edge viscosity: quadratic coefficient", low=0.0)
    c_lin: float = option(1.0, "zone viscosity: linear coefficient", low=0.0)
    c_quad: float = option(2.0, "zone viscosity: quadratic coefficient", low=0.0)
    limiter: str = option("christensen", "viscosity limiter: christensen (off where the velocity field is "
                          "smooth, on in shocks) or none", choices=LIMITERS)
    cfl: float = option(0.0, "fraction of the shortest zone height crossed by sound per step (0: the viscosity's "
                        f"own, {CFL_EDGE:g} for edge and none, {CFL_ZONE:g} for zone)", low=0.0, high=4.0)
    max_dvol: float = option(0.05, "largest relative area change of a zone per step", low=0.0, high=0.999,
                             low_open=True)
    rho_floor: float = option(1e-3, "density of the gas that stands in for vacuum (free expansion)",
                              low=0.0, low_open=True)
    hourglass_dt: bool = option(True, "limit the step by the stability bound of the hourglass damping (off: the "
                                "step of the code before ALE, with which distorted zones fail)")
    rezone: str = option("auto", "ALE: winslow, a Winslow rezone of the zones whose condition number exceeds "
                         "--rezone-kappa and a conservative remap; eulerian, a remap back to the initial mesh every "
                         "--rezone-every steps (ALE over a low-density background); none, the pure Lagrangian mesh; "
                         "auto, eulerian for a state that holds vacuum (the free expansion), else winslow",
                         choices=REZONES)
    rezone_every: int = option(10, "eulerian rezone: steps between remaps to the initial mesh", low=1, high=10_000)
    rezone_kappa: float = option(10.0, "condition number above which a zone is rezoned (1: square; "
                                 "the initial mesh's worst is 9.5); a rezone may distort a zone up to it, no further",
                                 low=1.0, low_open=True)
    rezone_sweeps: int = option(4, "Winslow sweeps per rezone", low=1, high=100)
    rezone_halo: int = option(4, "rings of zones around the flagged ones whose nodes the rezone moves too", low=0,
                              high=64)
    remap_order: int = option(2, "remap: 2, limited linear reconstructions; 1, donor cell", low=1, high=2)

    def __post_init__(self):
        check(self)

    @property
    def step_cfl(self) -> float:
        """The CFL number in use: ``cfl``, or with cfl = 0 the active viscosity's default."""
        return self.cfl if self.cfl > 0 else (CFL_ZONE if self.active_viscosity == "zone" else CFL_EDGE)

    @property
    def active_viscosity(self) -> str:
        return self.viscosity if self.controls else "none"

    @property
    def active_hourglass(self) -> float:
        return self.hourglass if self.controls else 0.0

    def active_rezone(self, vacuum: bool = False) -> str:
        """``rezone`` (auto: eulerian where the initial state holds ``vacuum``, else winslow), or none
        with the controls off (Fig. 1 left shows the bare Lagrangian mesh)."""
        if not self.controls:
            return "none"
        return ("eulerian" if vacuum else "winslow") if self.rezone == "auto" else self.rezone


class LagrangeSolver:
    """State: dict of node positions X, velocities u (n, n, 2), zone energies e (n, n)."""

    def __init__(self, problem, params: Params):
        self.problem, self.p = problem, params
        self._cached = None
        self.n = problem.n
        # the sinusoid's mapped mesh (every zone 1/3.61), or a uniform one whose zones hold the state's
        # mass (vacuum as gas at rho_floor: no empty zones)
        self.X0, self.M, self.L = problem.mesh(params.rho_floor)
        self.mesh = Mesh(self.n, self.L)
        self.rezone = params.active_rezone(problem.vacuum)
        self.m = ale.node_mass(self.M)
        self.observers = dict(K=self._K, energy=self._energy, momentum=self._momentum, mass=self._mass,
                              entropy=self._entropy, health=self._health, dissipation=self._dissipation)
        self.accounts = False   # keep the dissipation accounts (run() turns it on when the scene asks)
        self._workspaces = {}   # the compiled forces' arrays: "state" (forces_at) and "half" (the predictor's)
        p = params   # the compiled loops' settings: viscosity mode, c1, c2, c_lin, c_quad, kappa, limiter on
        self._kernel_args = (VISCOSITIES.index(p.active_viscosity), p.c1, p.c2, p.c_lin, p.c_quad,
                             float(p.active_hourglass), p.limiter == "christensen")

    def init(self):
        C = self.mesh.corners(self.X0)
        A, _ = area_and_gradient(C)
        rho = self.M / A
        return dict(X=self.X0.copy(), u=np.zeros_like(self.X0), e=0.5 * rho,  # e = rho/2 (docs/physics.md 2)
                    M=self.M.copy(), m=self.m.copy(), W_q=np.float64(0.0), W_hg=np.float64(0.0),
                    ale=np.zeros(4))   # ALE events, mass moved, kinetic energy turned into heat, steps since a remap

    # -- forces -------------------------------------------------------------------
    def forces(self, X, u, e, M, slot: str = "half"):
        """Corner forces f (4, n, n, 2) and per-zone quantities (see
        :meth:`expansion.methods.lagrange.reference.NumpyLagrange.forces_numpy`, the definition) for
        zone masses M, by the compiled kernel. The results live in the workspace ``slot`` and are
        valid until its next call."""
        f, A, rho, q, qhg, ell, dAdt, aspect, hg, kappa, jac = self._workspace(slot).forces(X, u, e, M, self.L,
                                                                                             *self._kernel_args)
        return f, dict(A=A, rho=rho, q=q, qhg=qhg, ell=ell, dAdt=dAdt, aspect=aspect, hg_rate=hg, kappa=kappa, jac=jac)

    def _workspace(self, slot):
        if slot not in self._workspaces:
            self._workspaces[slot] = compiled.Workspace(self.n)
        return self._workspaces[slot]

    def forces_at(self, s):
        """``forces`` of state ``s``, computed once: the time-step limit, the step's
        predictor and the diagnostics all need the forces of the same state."""
        if self._cached is None or self._cached[0] is not s:
            self._cached = (s, self.forces(s["X"], s["u"], s["e"], s["M"], slot="state"))
        return self._cached[1]

    # -- time step ----------------------------------------------------------------
    def max_dt(self, s) -> float:
        """The smallest of three limits (:func:`kernels.stable_dt`): cfl times the shortest zone
        height over the viscous sound speed; ``max_dvol`` area change per step; and cfl times the
        stability limit 2 / lambda of the hourglass control's damping, lambda bounded by Gershgorin's
        theorem (per node, the sum of its zones' hg_rate over its mass). The third binds only in
        distorted zones, whose hourglass vectors grow as the zone departs from a parallelogram: a
        step beyond it makes the damping overshoot, and the heat it makes alternates in sign and
        grows until the zone's energy turns negative (docs/methods/lagrange.md, "Why ALE")."""
        _, aux = self.forces_at(s)
        hg_rate = aux["hg_rate"] if self.p.hourglass_dt else np.zeros_like(aux["A"])
        return float(compiled.stable_dt(s["e"], aux["q"], aux["rho"], aux["ell"], aux["dAdt"], aux["A"],
                                        hg_rate, s["m"], self.p.step_cfl, self.p.max_dvol))

    def advance(self, s, dt):
        """One predictor-corrector step (module docstring), then the ALE of ``rezone``: winslow, an
        event if the new mesh has a zone whose condition number exceeds ``rezone_kappa``; eulerian, a
        remap back to the initial mesh every ``rezone_every`` steps (:mod:`ale`). The viscous and
        hourglass work of the corrector's forces on ubar is added to the state's running accounts
        W_q, W_hg; the ALE's to ``ale`` (events, mass moved, heat made, steps since a remap)."""
        out = self._step(s, dt)
        if self.rezone == "winslow":
            out = self._ale(out)
        elif self.rezone == "eulerian":
            out = self._eulerian(out)
        return out, 2

    def _eulerian(self, s):
        """``s``, or every ``rezone_every`` steps ``s`` remapped back to the initial mesh (:func:`ale.move`:
        the ALE of a gas flowing through a fixed background, as the free expansion's vacuum is)."""
        since = s["ale"][3] + 1.0
        if since < self.p.rezone_every:
            return dict(s, ale=s["ale"] + np.array([0.0, 0.0, 0.0, 1.0]))
        done = ale.move(s["X"], s["u"], s["e"], s["M"], self.L, self.X0, self.p.remap_order)
        if done is None:   # no remap kept every zone positive: Lagrangian until the next try
            return dict(s, ale=s["ale"] + np.array([0.0, 0.0, 0.0, 1.0]))
        return dict(s, X=done["X"], u=done["u"], e=done["e"], M=done["M"], m=ale.node_mass(done["M"]),
                    ale=np.array([s["ale"][0] + 1.0, s["ale"][1] + done["mass"], s["ale"][2] + done["dK"], 0.0]))

    def _ale(self, s):
        """``s``, or where its mesh quality fails, ``s`` rezoned and remapped (:func:`ale.step`). The
        quality comes from the forces of ``s``, which the next step needs anyway."""
        _, aux = self.forces_at(s)
        flagged = aux["kappa"] > self.p.rezone_kappa
        if not flagged.any():
            return s
        done = ale.step(s["X"], s["u"], s["e"], s["M"], self.L, flagged, self.p.rezone_sweeps, self.p.remap_order,
                        self.p.rezone_kappa, self.p.rezone_halo)
        if done is None:
            return s
        return dict(s, X=done["X"], u=done["u"], e=done["e"], M=done["M"], m=ale.node_mass(done["M"]),
                    ale=s["ale"] + np.array([1.0, done["mass"], done["dK"], 0.0]))

    def _step(self, s, dt):
        """The predictor-corrector step in compiled passes (:meth:`NumpyLagrange._step
        <expansion.methods.lagrange.reference.NumpyLagrange._step>` is its definition, the same
        arithmetic): the predictor reads the
        state's forces and padded velocities from the "state" workspace and writes the half step's
        nodes, padded, into the "half" one; the half step needs f alone, and the accounts only the
        work of its viscous and hourglass shares on ubar (a zone loop that stores nothing)."""
        X, u, e, M, m = s["X"], s["u"], s["e"], s["M"], s["m"]
        self.forces_at(s)
        st, half = self._workspace("state"), self._workspace("half")
        eh = compiled.predictor(X, u, e, st.F, st.P[2:], m, M, dt, self.L, half.P)
        half.half_forces(eh, M, *self._kernel_args)
        X1, u1, e1 = compiled.corrector(X, u, e, half.F, m, M, dt, half.U)
        out = dict(s, X=X1, u=u1, e=e1)
        if self.accounts:   # the half step's viscous and hourglass forces on ubar, as in advance()
            w_q, w_hg = half.work(eh, M, *self._kernel_args[:-1])   # psi: the half step's, kept
            out["W_q"], out["W_hg"] = s["W_q"] - dt * w_q, s["W_hg"] - dt * w_hg
        return out

    # -- what the scene records (one observer per quantity) ---------------------------------------
    def _K(self, s) -> dict:
        """K = sum_p m_p |u_p|^2 / 2 over the nodes."""
        return dict(K=dg.grid_ke(s["m"], s["u"][..., 0], s["u"][..., 1]))

    def energy(self, s) -> float:
        return dg.grid_ke(s["m"], s["u"][..., 0], s["u"][..., 1]) + float(np.sum(s["M"] * s["e"]))

    def _energy(self, s) -> dict:
        Ui = float(np.sum(s["M"] * s["e"]))
        return dict(U=Ui, E=self._K(s)["K"] + Ui)

    def _momentum(self, s) -> dict:
        u, m = s["u"], s["m"]
        return dict(px=float(np.sum(m * u[..., 0])), py=float(np.sum(m * u[..., 1])))

    def _mass(self, s) -> dict:
        return dict(mass=float(np.sum(s["M"])))

    def _entropy(self, s) -> dict:
        """S/M = sum_z M_z ln(e_z / rho_z) / sum_z M_z (docs/physics.md 6's s = ln(e/rho) per unit mass)."""
        _, aux = self.forces_at(s)
        M = s["M"]
        return dict(S=float(np.sum(M * np.log(np.maximum(s["e"], 1e-300) / np.abs(aux["rho"]))) / np.sum(M)))

    def _health(self, s) -> dict:
        """E_hg: kinetic energy in the zones' two zero-energy modes; inverted: zones of area <= 0;
        aspect_max: the worst zone's longest edge^2 / area (1 for a square); kappa_max: the worst
        corner condition number, jac_min: the smallest corner Jacobian over its zone's area
        (:func:`expansion.core.mesh.corner_quality`); e_min: the smallest specific internal energy."""
        _, aux = self.forces_at(s)
        qhg, kappa, jac = aux["qhg"], aux["kappa"], aux["jac"]
        return dict(E_hg=float(0.5 * np.sum(s["M"][..., None] * qhg * qhg)), inverted=float(np.sum(aux["A"] <= 0)),
                    aspect_max=float(np.max(np.where(aux["A"] > 0, aux["aspect"], np.inf))),
                    kappa_max=float(kappa.max()), jac_min=float(jac.min()), e_min=float(s["e"].min()))

    def _dissipation(self, s) -> dict:
        """W_q, W_hg: the work the artificial viscosity and the hourglass control have turned from
        flow into heat so far (>= 0: both only dissipate); ale_events, ale_mass, W_ale: the ALE events
        so far, the mass they moved between zones, and the kinetic energy their remaps turned into
        heat."""
        a = s["ale"]
        return dict(W_q=float(s["W_q"]), W_hg=float(s["W_hg"]), ale_events=float(a[0]), ale_mass=float(a[1]),
                    W_ale=float(a[2]))

    def fields(self, s) -> dict:
        """The scored fields (:attr:`Scene.fields_tau`): rho = M/A and P = rho e at the zone centres
        (the mean of each zone's corners), dA = A; the velocity (u, v) at the nodes, dA = a quarter
        of each of the node's four zones. Points wrapped into the box."""
        C = self.mesh.corners(s["X"])
        A, _ = area_and_gradient(C)
        c = _wrapped(C.mean(axis=0), self.L)
        X = _wrapped(s["X"], self.L)
        rho = s["M"] / A
        dA_nodes = ale.node_mass(A)   # the node gather of a quarter of each zone: of areas, as of masses
        return dict(rho=(c[..., 0], c[..., 1], rho, A), P=(c[..., 0], c[..., 1], rho * s["e"], A),
                    u=(X[..., 0], X[..., 1], s["u"][..., 0], dA_nodes), v=(X[..., 0], X[..., 1], s["u"][..., 1], dA_nodes))

    def snapshot(self, s):
        return s["X"]

    def check(self, s):
        if not (np.all(np.isfinite(s["X"])) and np.all(np.isfinite(s["u"])) and np.all(np.isfinite(s["e"]))):
            return "non-finite positions, velocities or energies"
        if np.min(s["e"]) <= 0:
            return f"negative internal energy {np.min(s['e']):.3g}"
        return None


def memory_bytes(problem, params) -> float:
    """Peak memory: ~180 MB of libraries and ~80 (n, n) float arrays (corner forces, two states, the
    ALE remap's scratch)."""
    return 2.5e8 + 80 * 8.0 * problem.N


def run(problem, scene, params: Params, workdir=None, progress=None, checkpoint=None):
    """The Lagrangian solver through the shared grid loop."""
    solver = LagrangeSolver(problem, params)
    solver.accounts = "dissipation" in scene.quantities
    record = run_grid(solver, scene, solver.L, progress=progress, checkpoint=checkpoint)
    if problem.vacuum:
        record.meta["vacuum"] = f"density floor {params.rho_floor:g} (e = rho/2 there)"
    record.meta.update(viscosity=params.active_viscosity, hourglass=params.active_hourglass,
                       limiter=params.limiter if params.active_viscosity != "none" else None, cfl=params.step_cfl,
                       rezone=solver.rezone, **({"rezone_every": params.rezone_every} if solver.rezone == "eulerian" else {}))
    if "aspect_max" in record.columns and len(record.t):
        record.meta.update(aspect_max=float(np.max(record["aspect_max"])), kappa_max=float(np.max(record["kappa_max"])),
                           jac_min=float(np.min(record["jac_min"])), e_min=float(np.min(record["e_min"])))
    if "ale_events" in record.columns and len(record.t):
        record.meta.update(ale_events=int(record["ale_events"][-1]), ale_mass=float(record["ale_mass"][-1]),
                           W_ale=float(record["W_ale"][-1]))
    if "inverted" in record.columns:
        inv = record["inverted"]
        hit = np.nonzero(inv > 0)[0]
        record.meta.update(inverted_max=int(inv.max()) if len(inv) else 0,
                           first_inverted_t=float(record.t[hit[0]]) if len(hit) else None)
    return record


def _wrapped(X, L):
    """Positions (..., 2) into the box [-L/2, L/2)."""
    return X - L * np.floor((X + 0.5 * L) / L)


# -- Christensen's monotonic limiter ---------------------------------------------------------

def mc_limiter(r_left, r_right):
    """psi = max(0, min((r_l + r_r)/2, 2 r_l, 2 r_r, 1)) (Christensen 1990): 1 where the ratios of
    the neighbours' velocity gradients to this one are near 1 (smooth flow), 0 at a jump."""
    return np.maximum(0.0, np.minimum.reduce([0.5 * (r_left + r_right), 2.0 * r_left, 2.0 * r_right,
                                              np.ones_like(r_left)]))


def _ratios(g, axis):
    """(r_left, r_right): the neighbours' gradients along ``axis`` projected on this one, g (n, n, 2)."""
    g2 = np.sum(g * g, axis=-1)
    safe = np.where(g2 > 0, g2, 1.0)
    rl = np.where(g2 > 0, np.sum(np.roll(g, 1, axis=axis) * g, axis=-1) / safe, 1.0)
    rr = np.where(g2 > 0, np.sum(np.roll(g, -1, axis=axis) * g, axis=-1) / safe, 1.0)
    return rl, rr


def edge_gradients(X, u, L):
    """Velocity gradients along the mesh lines: g_i (n, n, 2) on the edge from node (i, j) to
    (i+1, j), g_j on the edge from (i, j) to (i, j+1): du / |dx| (periodic, unwrapped)."""
    Xi = np.roll(X, -1, axis=0)
    Xi[-1, :, 0] += L
    Xj = np.roll(X, -1, axis=1)
    Xj[:, -1, 1] += L
    gi = (np.roll(u, -1, axis=0) - u) / np.sqrt(np.sum((Xi - X) ** 2, axis=-1))[..., None]
    gj = (np.roll(u, -1, axis=1) - u) / np.sqrt(np.sum((Xj - X) ** 2, axis=-1))[..., None]
    return gi, gj


def edge_limiter(X, u, L):
    """psi (4, n, n) of every zone's four edges (corners k -> k+1), from Christensen's limiter on the
    velocity gradients along each edge's mesh line (the edge before and after it on that line), as
    Caramana, Shashkov & Whalen (1998) apply it to the edge viscosity: q_edge (1 - psi). A velocity
    field linear in x gives equal gradients, psi = 1: no viscosity in uniform compression."""
    gi, gj = edge_gradients(X, u, L)
    psi_i = mc_limiter(*_ratios(gi, 0))
    psi_j = mc_limiter(*_ratios(gj, 1))
    # zone (i, j): edge 1->2 is i-edge (i, j); 2->3 j-edge (i+1, j); 3->4 i-edge (i, j+1); 4->1 j-edge (i, j)
    return np.stack([psi_i, np.roll(psi_j, -1, axis=0), np.roll(psi_i, -1, axis=1), psi_j])


def zone_limiter(div):
    """psi (n, n) for the zone viscosity: Christensen's limiter on the ratio of the neighbouring
    zones' compression rates div u to this zone's, along each logical direction, the smaller of the
    two: q (1 - psi). Uniform compression (equal div u) gives psi = 1, q = 0."""
    safe = np.where(div != 0, div, 1.0)
    out = np.ones_like(div)
    for axis in (0, 1):
        rl = np.where(div != 0, np.roll(div, 1, axis=axis) / safe, 1.0)
        rr = np.where(div != 0, np.roll(div, -1, axis=axis) / safe, 1.0)
        out = np.minimum(out, mc_limiter(rl, rr))
    return out
