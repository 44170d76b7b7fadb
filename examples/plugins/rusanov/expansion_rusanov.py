"""A method of your own, plugged into expansion: first-order finite volumes with the Rusanov flux.

The inviscid Euler equations (gamma = 2, P = rho e) on the unit grid L = n of the Table I problem,
conserved variables U = (rho, rho u, rho v, E) per cell, the Rusanov (local Lax-Friedrichs) flux
F = (F_L + F_R)/2 - a (U_R - U_L)/2 with a the larger of |u| + c on the two sides, forward Euler
in time at ``cfl`` times the stable step. Every update is a difference of face fluxes, so mass,
momentum and energy are conserved to round-off. First order in space and time: the example shows
what such a scheme costs on the bench's front, beside the paper's methods.

Installed (``pip install -e examples/plugins/rusanov``), it registers the method ``rusanov`` under
the entry-point group ``expansion.methods``: ``expansion run rusanov --n 24 --compare``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from expansion.core.params import check, option
from expansion.methods.plugin import grid_method

GAMMA = 2.0


@dataclass(frozen=True)
class Params:
    """Rusanov settings; every field is a CLI flag."""

    cfl: float = option(0.8, "fraction of the stable step (|u| + c crossing a cell)", low=0.0, low_open=True, high=1.0)

    def __post_init__(self):
        check(self)


def _flux(U, axis):
    """The physical flux of U (4, n, n) along ``axis`` (0: x, 1: y), and |velocity| + c."""
    rho, mx, my, E = U
    u, v = mx / rho, my / rho
    P = (GAMMA - 1.0) * (E - 0.5 * rho * (u * u + v * v))
    w = u if axis == 0 else v
    F = np.stack([rho * w, mx * w, my * w, (E + P) * w])
    F[1 + axis] += P
    return F, np.abs(w) + np.sqrt(GAMMA * np.maximum(P, 0.0) / rho)


class RusanovSolver:
    """State: U (4, n, n) of conserved totals per unit cell."""

    def __init__(self, problem, params: Params):
        self.p, self.n, self.L = params, problem.n, problem.box("grid")
        c = -self.L / 2 + (np.arange(self.n) + 0.5) * self.L / self.n
        X, Y = np.meshgrid(c, c, indexing="ij")
        self.rho0 = problem.density(X, Y, self.L)
        self.observers = dict(K=self._K, energy=self._energy, momentum=self._momentum, mass=self._mass)

    def init(self):
        rho = self.rho0
        return np.stack([rho, np.zeros_like(rho), np.zeros_like(rho), rho * (0.5 * rho)])   # e = rho/2

    def max_dt(self, U) -> float:
        """cfl / (max a_x + max a_y): forward Euler on the unsplit update is stable for cfl <= 1."""
        return self.p.cfl / (_flux(U, 0)[1].max() + _flux(U, 1)[1].max())

    def advance(self, U, dt):
        dU = np.zeros_like(U)
        for axis in (0, 1):
            F, a = _flux(U, axis)
            Ur, Fr, ar = np.roll(U, -1, axis=1 + axis), np.roll(F, -1, axis=1 + axis), np.roll(a, -1, axis=axis)
            face = 0.5 * (F + Fr) - 0.5 * np.maximum(a, ar) * (Ur - U)     # the face to the cell's right
            dU -= face - np.roll(face, 1, axis=1 + axis)
        return U + dt * dU, 1

    def check(self, U):
        rho, mx, my, E = U
        if not np.all(np.isfinite(U)):
            return "non-finite state"
        if rho.min() <= 0:
            return f"negative density {rho.min():.3g}"
        if (E - 0.5 * (mx * mx + my * my) / rho).min() <= 0:
            return "negative internal energy"
        return None

    def energy(self, U) -> float:
        return float(U[3].sum())

    def _K(self, U):
        return dict(K=float(0.5 * np.sum((U[1] ** 2 + U[2] ** 2) / U[0])))

    def _energy(self, U):
        E = self.energy(U)
        return dict(U=E - self._K(U)["K"], E=E)

    def _momentum(self, U):
        return dict(px=float(U[1].sum()), py=float(U[2].sum()))

    def _mass(self, U):
        return dict(mass=float(U[0].sum()))


METHOD = grid_method("rusanov", "Rusanov", Params, RusanovSolver,
                     "first-order finite volumes, Rusanov flux (a plugin: examples/plugins/rusanov)")
