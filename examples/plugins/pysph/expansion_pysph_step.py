"""The integrator step of the PySPH plugin, in a module of its own: PySPH's code generator reads the
class's source, and importing PySPH (seconds) waits until a run needs it."""
from pysph.sph.integrator_step import IntegratorStep


class XSPHStep(IntegratorStep):
    """Midpoint predict-evaluate-correct for u, v, e and the positions (moved with the XSPH velocity
    ax, ay, which PySPH's XSPHCorrection leaves there)."""

    def initialize(self, d_idx, d_x0, d_y0, d_u0, d_v0, d_e0, d_x, d_y, d_u, d_v, d_e):
        d_x0[d_idx] = d_x[d_idx]
        d_y0[d_idx] = d_y[d_idx]
        d_u0[d_idx] = d_u[d_idx]
        d_v0[d_idx] = d_v[d_idx]
        d_e0[d_idx] = d_e[d_idx]

    def stage1(self, d_idx, d_x0, d_y0, d_u0, d_v0, d_e0, d_x, d_y, d_u, d_v, d_e, d_au, d_av, d_ae,
               d_ax, d_ay, dt):
        dtb2 = 0.5 * dt
        d_x[d_idx] = d_x0[d_idx] + dtb2 * d_ax[d_idx]
        d_y[d_idx] = d_y0[d_idx] + dtb2 * d_ay[d_idx]
        d_u[d_idx] = d_u0[d_idx] + dtb2 * d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dtb2 * d_av[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dtb2 * d_ae[d_idx]

    def stage2(self, d_idx, d_x0, d_y0, d_u0, d_v0, d_e0, d_x, d_y, d_u, d_v, d_e, d_au, d_av, d_ae,
               d_ax, d_ay, dt):
        d_x[d_idx] = d_x0[d_idx] + dt * d_ax[d_idx]
        d_y[d_idx] = d_y0[d_idx] + dt * d_ay[d_idx]
        d_u[d_idx] = d_u0[d_idx] + dt * d_au[d_idx]
        d_v[d_idx] = d_v0[d_idx] + dt * d_av[d_idx]
        d_e[d_idx] = d_e0[d_idx] + dt * d_ae[d_idx]
