"""SPAM_M: Monaghan's smooth particles (XSPH motion + artificial viscosity) as a
Python fix on the same LAMMPS run as SPAM (SPEC.md 3, SPAM_M).

LAMMPS integrates dv/dt with velocity Verlet (``fix nve``); its pair style is
``zero`` and every force comes from ``fix external`` (``pair_external.lmp``),
whose callback this module supplies. The callback runs at ``post_force`` of
step n+1, when LAMMPS holds x^{n+1} = x^n + dt v^{n+1/2} and v^{n+1/2}. It

1. corrects the position update for the motion equation (XSPH or the
   smoothed velocity): x^{n+1} += dt dv(x^{n+1/2}, v^{n+1/2}), with the
   midpoint x^{n+1/2} = (x^n + x^{n+1})/2. Midpoint evaluation keeps the
   update second order; XSPH's rho_ij = (rho_i + rho_j)/2 makes sum_i dv_i = 0,
   so momentum is untouched;
2. predicts e^{n+1} = e^n + dt edot^n and v^{n+1} = v^{n+1/2} + (dt/2) a^n;
3. evaluates rho (summation, self term included), then the accelerations
   a^{n+1} and rates edot^{n+1} (:func:`expansion.kernels.monaghan_rates`) with
   P = rho e and Monaghan's Pi_ij;
4. corrects e^{n+1} = e^n + (dt/2)(edot^n + edot^{n+1}) (Heun: second order),
   hands a^{n+1} to LAMMPS as the force (m = 1), and sets the fix's energy to
   sum_i e_i - N w(0)/2 so the deck's U = pe + N w(0)/2 is the internal energy.

With alpha = beta = 0, motion ``none`` and e = rho/2 this is SPAM exactly
(the energy equation then keeps e_i = rho_i/2 up to the time-step error).

Per-atom state (e, edot, a, x^n) is kept in atom-ID order, so LAMMPS's atom
sorting does not disturb it. The pair loops are compiled (numba) and shared
with the diagnostics (``kernels.py``); pairs come from a Verlet list of range
h + skin over the local atoms with the minimum image, which covers the
periodic box on one MPI rank.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from .lammps_run import LammpsSession, write_data
from .particles import run_lammps_method

MOTIONS = ("xsph", "smoothed", "none")


@dataclass(frozen=True)
class Params:
    """SPAM_M settings; every field is a CLI flag."""

    dt: float = 0.05
    alpha: float = 1.0
    beta: float = 2.0
    xsph_eps: float = 1.0
    motion: str = "xsph"
    skin: float = 1.0
    max_drift: float = 0.02

    def __post_init__(self):
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive number, got {self.dt!r}")
        if self.motion not in MOTIONS:
            raise ValueError(f"motion must be one of {', '.join(MOTIONS)}, got {self.motion!r}")
        for k in ("alpha", "beta", "xsph_eps"):
            if not getattr(self, k) >= 0:
                raise ValueError(f"{k} must be >= 0, got {getattr(self, k)!r}")
        if not self.skin > 0:
            raise ValueError(f"skin must be positive, got {self.skin!r}")
        if not self.max_drift > 0:
            raise ValueError(f"max_drift must be positive, got {self.max_drift}")


class MonaghanFix:
    """State and callback of the SPAM_M ``fix external`` (see the module docstring)."""

    FIX = "monaghan"

    def __init__(self, lmp, N: int, L: float, h: float, params: Params):
        self.lmp, self.N, self.L, self.h, self.p = lmp, N, L, h, params
        self.m = 1.0
        self.verlet = kernels.VerletList(L, h, params.skin)
        self.step = None
        self.e = self.edot = self.a = self.x_prev = None
        self.w0 = float(kernels.lucy_w(0.0, h))
        self.timing = 0.0

    def attach(self, lmp) -> None:
        lmp.set_fix_external_callback(self.FIX, self.callback)

    def _gather(self, tag, arr):
        out = np.empty((self.N, 2))
        out[tag - 1] = arr[:, :2]
        return out

    def callback(self, caller, step, nlocal, tag, x, f):
        import time
        t0 = time.perf_counter()
        if nlocal != self.N:
            raise RuntimeError("SPAM_M's fix runs on one MPI rank (all atoms local)")
        dt, h, m, p = self.p.dt, self.h, self.m, self.p
        tag = np.asarray(tag).ravel().astype(np.int64)
        X = self._gather(tag, x)
        V = self._gather(tag, self.lmp.numpy.extract_atom("v", nelem=nlocal, dim=3))
        advance = self.step is not None and step != self.step
        if advance and p.motion != "none":
            d = X - self.x_prev
            d -= self.L * np.rint(d / self.L)
            mid = self.x_prev + 0.5 * d
            pairs = self.verlet.pairs(mid)
            rho_mid = kernels.summation_density(mid, self.L, h, m, pairs=pairs)
            X = X + dt * kernels.motion_correction(pairs, V, rho_mid, p.motion, h, m, p.xsph_eps)
            x[:, :2] = X[tag - 1]
        pairs = self.verlet.pairs(X)
        rho = kernels.summation_density(X, self.L, h, m, pairs=pairs)
        if self.e is None:
            self.e = 0.5 * rho  # e = rho/2 at rest (SPEC.md 2)
        e_new = self.e + dt * self.edot if advance else self.e
        v_pred = V + 0.5 * dt * self.a if advance else V
        a, edot = kernels.monaghan_rates(pairs, v_pred, rho, e_new, h, m, p.alpha, p.beta)
        if advance:
            self.e = self.e + 0.5 * dt * (self.edot + edot)
        self.edot, self.a, self.x_prev, self.step = edot, a, X, step
        f[:, :2] = a[tag - 1] * m
        f[:, 2] = 0.0
        self.lmp.fix_external_set_energy_global(self.FIX, float(m * self.e.sum() - self.N * m * self.w0 / 2))
        self.timing += time.perf_counter() - t0


def run(problem, scene, params: Params, workdir, progress=None):
    """SPAM_M in LAMMPS with the Monaghan fix; records what ``scene`` asks for."""
    from .spam import deck_variables
    x, L = problem.lattice()
    data = str(workdir / f"spam_m-n{problem.n}.data")
    write_data(data, x, L, f"{problem.name} lattice, n = {problem.n}, L = {L:g} (expansion)")
    variables = deck_variables(problem, scene, params, data, pair="external", threads=0)
    holder = {}

    def attach(lmp):
        holder["fix"] = MonaghanFix(lmp, problem.N, L, problem.h, params)
        holder["fix"].attach(lmp)

    session = LammpsSession("in.spam", variables, workdir, before_setup=attach)
    record = run_lammps_method(session, problem, scene, params, L, progress=progress)
    fix = holder["fix"]
    record.meta.update(callback_s=fix.timing, verlet_builds=fix.verlet.builds)
    return record
