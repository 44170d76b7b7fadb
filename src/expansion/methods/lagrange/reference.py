"""Lagrange in NumPy: every step written as its definition, beside the compiled solver.

:class:`NumpyLagrange` is :class:`~expansion.methods.lagrange.solver.LagrangeSolver` with its
forces, time step and predictor-corrector step in plain NumPy. The package runs the compiled solver
(one driver path); this is the definition its kernels are tested against (the same numbers to
round-off: tests/unit/test_baselines.py, tests/methods/test_lagrange.py), the NumPy form the
throughput bench times, and the step the Lagrange failure study reads each zone's viscous and
hourglass heating from (``zone_heat``).
"""
from __future__ import annotations

import numpy as np

from expansion.core.mesh import area_and_gradient, corner_quality, hourglass_vectors
from expansion.core.problem import GAMMA, pressure, sound_speed
from expansion.methods.lagrange.solver import LagrangeSolver, edge_limiter, zone_limiter


class NumpyLagrange(LagrangeSolver):
    """The Lagrangian solver with its every step in NumPy (see the module docstring)."""

    def forces(self, X, u, e, M, slot: str = "half"):
        return self.forces_numpy(X, u, e, M)

    def forces_numpy(self, X, u, e, M, parts: bool = False):
        """The corner forces in NumPy: the definition (the solver's module docstring) and the
        compiled kernel's test oracle.

        Returns f (4, n, n, 2) and, per zone (n, n): A, rho, q (the largest viscous pressure),
        qhg (n, n, 2, the hourglass rate), ell (the shortest height, A over the longest edge),
        dAdt, aspect (longest edge^2 / A, 1 for a square), hg_rate (the hourglass control's
        stiffness bound, :meth:`max_dt`), kappa and jac (the zone's quality,
        :func:`expansion.core.mesh.corner_quality`); with ``parts``, f_q and f_hg.
        """
        p = self.p
        C = self.mesh.corners(X)
        A, B = area_and_gradient(C)
        rho = M / A
        c = sound_speed(e)
        U = self.mesh.corner_values(u)
        f = pressure(rho, e)[None, ..., None] * B
        f_q = np.zeros_like(f)
        q = np.zeros_like(A)
        if p.active_viscosity == "zone":
            div = np.sum(B * U, axis=(0, -1)) / A          # dA/dt / A
            l = np.sqrt(np.abs(A))
            psi = zone_limiter(div) if p.limiter == "christensen" else 0.0
            q = np.where(div < 0, (1.0 - psi) * rho * (p.c_quad * l ** 2 * div ** 2 + p.c_lin * c * l * np.abs(div)), 0.0)
            f_q = q[None, ..., None] * B
        elif p.active_viscosity == "edge":
            psi = edge_limiter(X, u, self.L) if p.limiter == "christensen" else np.zeros((4,) + A.shape)
            centre = C.mean(axis=0)
            g = 0.25 * (GAMMA + 1.0) * p.c2
            for k in range(4):
                a, b = k, (k + 1) % 4
                du = U[b] - U[a]
                dx = C[b] - C[a]
                dun = np.sqrt(np.sum(du * du, axis=-1))
                compress = np.sum(du * dx, axis=-1) < 0
                qe = np.where(compress, (1.0 - psi[k]) * rho * (g * dun + np.sqrt(g * g * dun ** 2 + (p.c1 * c) ** 2)) * dun, 0.0)
                S = np.sqrt(np.sum((0.5 * (C[a] + C[b]) - centre) ** 2, axis=-1))
                with np.errstate(invalid="ignore", divide="ignore"):
                    fe = np.where(dun[..., None] > 0, (qe * S / np.where(dun > 0, dun, 1.0))[..., None] * du, 0.0)
                f_q[a] += fe
                f_q[b] -= fe
                q = np.maximum(q, qe)
        # Flanagan-Belytschko hourglass: gamma = (h - (h.x) b_x / A - (h.y) b_y / A) / 4
        gam = hourglass_vectors(C, A, B)
        qhg = np.sum(gam[..., None] * U, axis=0)             # (n, n, 2)
        f_hg = np.zeros_like(f)
        coef = 4.0 * p.active_hourglass * rho * c * np.sqrt(np.abs(A))
        if p.active_hourglass > 0:
            f_hg = -(coef[..., None] * qhg)[None] * gam[..., None]
        f = f + f_q + f_hg
        longest = np.max(np.stack([np.sqrt(np.sum((C[(k + 1) % 4] - C[k]) ** 2, axis=-1)) for k in range(4)]), axis=0)
        kappa, jac = corner_quality(C)
        aux = dict(A=A, rho=rho, q=q, qhg=qhg, ell=np.abs(A) / longest, dAdt=np.sum(B * U, axis=(0, -1)),
                   aspect=longest ** 2 / np.abs(A),
                   hg_rate=coef * np.max(np.abs(gam), axis=0) * np.sum(np.abs(gam), axis=0), kappa=kappa, jac=jac)
        if parts:
            aux.update(f_q=f_q, f_hg=f_hg)
        return f, aux

    def max_dt(self, s) -> float:
        """The compiled solver's three limits, in NumPy."""
        _, aux = self.forces_at(s)
        hg_rate = aux["hg_rate"] if self.p.hourglass_dt else np.zeros_like(aux["A"])
        c2 = GAMMA * (GAMMA - 1.0) * np.maximum(s["e"], 0.0)
        cs = np.sqrt(c2 + 2.0 * np.abs(aux["q"]) / np.abs(aux["rho"]))
        dt = self.p.step_cfl * np.min(aux["ell"] / np.maximum(cs, 1e-300))   # ell: the zone's shortest height
        rate = np.max(np.abs(aux["dAdt"] / aux["A"]))
        if rate > 0:
            dt = min(dt, self.p.max_dvol / rate)
        lam = np.max(self.mesh.gather(np.broadcast_to(hg_rate[None, ..., None], (4, self.n, self.n, 1)))[..., 0]
                     / s["m"])
        if lam > 0:
            dt = min(dt, self.p.step_cfl * 2.0 / lam)
        return float(dt)

    def _work(self, f, u):
        """Per zone, sum_k f_k . u_k over its corners."""
        return np.sum(f * self.mesh.corner_values(u), axis=(0, -1))

    def _step(self, s, dt):
        """The predictor-corrector step (the solver's module docstring); with ``accounts``, also the
        work of the viscous and hourglass shares, and this step's share of each zone's heating."""
        X, u, e, M, m = s["X"], s["u"], s["e"], s["M"], s["m"][..., None]
        f, _ = self.forces_at(s)
        F = self.mesh.gather(f)
        # predictor: half step with the forces at t^n
        uh = u + 0.5 * dt * F / m
        Xh = X + 0.5 * dt * u
        eh = e - 0.5 * dt * self._work(f, u) / M
        fh, aux = self.forces_numpy(Xh, uh, eh, M, parts=self.accounts)
        Fh = self.mesh.gather(fh)
        u1 = u + dt * Fh / m
        ubar = 0.5 * (u + u1)
        X1 = X + dt * ubar
        e1 = e - dt * self._work(fh, ubar) / M
        out = dict(s, X=X1, u=u1, e=e1)
        if self.accounts:   # the work the controls did: heat in the zones, taken from the flow
            w_q, w_hg = self._work(aux["f_q"], ubar), self._work(aux["f_hg"], ubar)
            out["W_q"] = s["W_q"] - dt * float(np.sum(w_q))
            out["W_hg"] = s["W_hg"] - dt * float(np.sum(w_hg))
            out["zone_heat"] = (-dt * w_q / M, -dt * w_hg / M)   # this step's viscous and hourglass shares of e1 - e
        return out
