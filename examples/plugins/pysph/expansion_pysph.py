"""SPAM_M's scheme run by PySPH, an external SPH code, through expansion's public method interface.

The same particles as SPAM_M (the Table I lattice, unit masses, e = rho/2 at rest), Lucy's weight
function with h = 6 (a kernel class written here in PySPH's kernel form: PySPH has none), the same
equations, all of them PySPH's own: summation density, the ideal-gas EOS with gamma = 2 (P = rho e,
c = sqrt(2 e)), Monaghan's 1992 accelerations (pressure, artificial viscosity alpha = 1, beta = 2
with mu = h v.r / (r^2 + 0.01 h^2), the symmetric energy equation) and the XSPH correction of the
motion (epsilon = 1), in a periodic box (PySPH's DomainManager). K, the internal and the total
energy are the project's own diagnostics of the particle state.

What differs from SPAM_M: the integrator. PySPH's predict-evaluate-correct (midpoint) step moves
velocities, positions (with the XSPH velocity) and e together, two evaluations of the rates per
step; SPAM_M is velocity Verlet for the velocities (one evaluation), Heun's rule for e and an
Adams-Bashforth XSPH correction of the positions. The step is the loop's: dt = 0.2, shortened
where needed to land on each sample time.

Installed (``pip install -e examples/plugins/pysph``, which builds PySPH from its sdist), it
registers the method ``pysph``: ``expansion run pysph --n 32 --compare``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from expansion.core import diagnostics as dg
from expansion.core import kernels
from expansion.core.errors import InputError
from expansion.core.params import check, option
from expansion.methods.plugin import particle_method

GAMMA = 2.0


@dataclass(frozen=True)
class Params:
    """PySPH settings; every field is a CLI flag."""

    dt: float = option(0.2, "time step (PySPH's predict-evaluate-correct integrator)", low=0.0, low_open=True)
    alpha: float = option(1.0, "Monaghan's linear viscosity coefficient", low=0.0)
    beta: float = option(2.0, "Monaghan's quadratic viscosity coefficient", low=0.0)
    xsph_eps: float = option(1.0, "XSPH coefficient epsilon of the motion correction", low=0.0)

    def __post_init__(self):
        check(self)


class Lucy:
    """Lucy's weight function in two dimensions, w(r) = 5/(pi h^2) (1 + 3 r/h)(1 - r/h)^3 for r < h,
    in the form PySPH's code generator takes (its kernels' methods, plain arithmetic)."""

    def __init__(self, dim=2):
        self.radius_scale = 1.0
        self.dim = dim
        self.fac = 5.0 / math.pi

    def get_deltap(self):
        return 0.5

    def kernel(self, xij=[0.0, 0, 0], rij=1.0, h=1.0):
        h1 = 1.0 / h
        q = rij * h1
        val = 0.0
        if q < 1.0:
            tmp = 1.0 - q
            val = (1.0 + 3.0 * q) * tmp * tmp * tmp
        return val * self.fac * h1 * h1

    def dwdq(self, rij=1.0, h=1.0):
        h1 = 1.0 / h
        q = rij * h1
        val = 0.0
        if q < 1.0:
            tmp = 1.0 - q
            val = -12.0 * q * tmp * tmp
        return val * self.fac * h1 * h1

    def gradient(self, xij=[0.0, 0, 0], rij=1.0, h=1.0, grad=[0, 0, 0]):
        h1 = 1.0 / h
        tmp = 0.0
        if rij > 1e-12:
            tmp = self.dwdq(rij, h) * h1 / rij
        grad[0] = tmp * xij[0]
        grad[1] = tmp * xij[1]
        grad[2] = tmp * xij[2]

    def gradient_h(self, xij=[0.0, 0, 0], rij=1.0, h=1.0):
        h1 = 1.0 / h
        q = rij * h1
        w = 0.0
        dw = 0.0
        if q < 1.0:
            tmp = 1.0 - q
            w = (1.0 + 3.0 * q) * tmp * tmp * tmp
            dw = -12.0 * q * tmp * tmp
        return -self.fac * h1 * h1 * h1 * (dw * q + w * self.dim)


class PySPHSolver:
    """State: PySPH's particle array ``fluid`` (advanced in place) and the time."""

    def __init__(self, problem, params: Params):
        self.p, self.problem = params, problem
        self.L, self.h = problem.box("particles"), problem.h
        self.observers = dict(K=self._K, K_particles=self._K_particles, energy=self._energy, momentum=self._momentum)

    def init(self):
        from pysph.base.nnps import DomainManager, LinkedListNNPS
        from pysph.base.utils import get_particle_array
        from pysph.sph.acceleration_eval import make_acceleration_evals
        from pysph.sph.basic_equations import SummationDensity, XSPHCorrection
        from pysph.sph.equation import Group
        from pysph.sph.gas_dynamics.basic import IdealGasEOS, Monaghan92Accelerations
        from pysph.sph.integrator import PECIntegrator
        from pysph.sph.sph_compiler import SPHCompiler

        from expansion_pysph_step import XSPHStep   # PySPH's code generator reads its source
        x, L = self.problem.lattice()
        N = len(x)
        rho0 = kernels.summation_density(x, L, self.h)
        fluid = get_particle_array(name="fluid", x=x[:, 0].copy(), y=x[:, 1].copy(), m=np.ones(N),
                                   h=np.full(N, self.h), rho=rho0.copy(), e=0.5 * rho0,
                                   additional_props=["e", "cs", "ae", "ax", "ay", "az", "x0", "y0", "u0", "v0", "e0"])
        eqs = [Group(equations=[SummationDensity(dest="fluid", sources=["fluid"])], real=False),
               Group(equations=[IdealGasEOS(dest="fluid", sources=None, gamma=GAMMA)], real=False),
               Group(equations=[Monaghan92Accelerations(dest="fluid", sources=["fluid"], alpha=self.p.alpha,
                                                        beta=self.p.beta),
                                XSPHCorrection(dest="fluid", sources=["fluid"], eps=self.p.xsph_eps)])]
        kernel = Lucy(dim=2)
        integrator = PECIntegrator(fluid=XSPHStep())
        evals = make_acceleration_evals([fluid], eqs, kernel, "serial")
        SPHCompiler(evals, integrator).compile()
        domain = DomainManager(xmin=-L / 2, xmax=L / 2, ymin=-L / 2, ymax=L / 2,
                               periodic_in_x=True, periodic_in_y=True)
        nnps = LinkedListNNPS(dim=2, particles=[fluid], radius_scale=kernel.radius_scale, domain=domain,
                              cache=True)
        for ev in evals:
            ev.set_nnps(nnps)
        integrator.set_nnps(nnps)
        integrator.initial_acceleration(0.0, self.p.dt)
        self.fluid, self.integrator = fluid, integrator
        return dict(t=0.0)

    def max_dt(self, state) -> float:
        return self.p.dt

    def advance(self, state, dt):
        self.integrator.step(state["t"], dt)
        return dict(t=state["t"] + dt), 2

    def _arrays(self):
        f = self.fluid
        n = f.get_number_of_particles(real=True)
        return (np.column_stack([f.x[:n], f.y[:n]]), np.column_stack([f.u[:n], f.v[:n]]), f.e[:n])

    def check(self, state):
        x, v, e = self._arrays()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v)) and np.all(np.isfinite(e))):
            return "non-finite positions, velocities or energies"
        if np.any(e <= 0.0):
            return f"internal energy of particle {int(np.argmin(e))} turned negative"
        return None   # the energy drift: the loop's guard (--max-drift), at sample times

    def energy(self, state) -> float:
        _, v, e = self._arrays()
        return dg.particle_ke(v) + float(e.sum())

    def _K(self, state) -> dict:
        x, v, _ = self._arrays()
        return dict(K=float(dg.hydrodynamic_ke_particles(x, v, self.L, self.h)))

    def _K_particles(self, state) -> dict:
        return dict(K_particles=dg.particle_ke(self._arrays()[1]))

    def _energy(self, state) -> dict:
        _, v, e = self._arrays()
        return dict(U=float(e.sum()), E=dg.particle_ke(v) + float(e.sum()))

    def _momentum(self, state) -> dict:
        v = self._arrays()[1]
        return dict(px=float(v[:, 0].sum()), py=float(v[:, 1].sum()))


def _validate(problem, scene, params) -> None:
    """PySPH keeps the particles in its own arrays, not in the loop's state: a checkpoint could not
    hold them, so a checkpointed run is refused before any work."""
    if scene.checkpoint_every is not None:
        raise InputError("pysph keeps its particles in PySPH's own arrays, which a checkpoint cannot hold; "
                         "run without --checkpoint-every")


def _libraries() -> dict:
    import pysph
    return dict(pysph=pysph.__version__)


METHOD = particle_method("pysph", "PySPH", Params, PySPHSolver,
                         "SPAM_M's scheme (Lucy h = 6, Monaghan alpha 1 beta 2, XSPH) run by PySPH",
                         libraries=_libraries, validate=_validate)
