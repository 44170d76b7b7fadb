"""SPAM_M: Monaghan's smooth particles (XSPH motion + artificial viscosity) as a
Python fix on the same LAMMPS run as SPAM (SPEC.md 3, SPAM_M).

LAMMPS integrates dv/dt with velocity Verlet (``fix nve``); its pair style is
``zero`` and every force comes from ``fix external`` (``pair_external.lmp``),
whose callback this module supplies. The callback runs at ``post_force`` of
step n+1, when LAMMPS holds x^{n+1} = x^n + dt v^{n+1/2} and v^{n+1/2}. It

1. corrects the position update for the motion equation (XSPH or the
   smoothed velocity): x^{n+1} += dt dv(x^{n+1/2}, v^{n+1/2}), at the
   midpoint x^{n+1/2} = x^{n+1} - (dt/2) v^{n+1/2}. Midpoint evaluation keeps
   the update second order; XSPH's rho_ij = (rho_i + rho_j)/2 makes
   sum_i dv_i = 0, so momentum is untouched;
2. predicts e^{n+1} = e^n + dt edot^n and v^{n+1} = v^{n+1/2} + (dt/2) a^n;
3. evaluates rho (summation, self term included), then the accelerations
   a^{n+1} and rates edot^{n+1} (:func:`expansion.kernels.monaghan_rates`) with
   P = rho e and Monaghan's Pi_ij;
4. corrects e^{n+1} = e^n + (dt/2)(edot^n + edot^{n+1}) (Heun: second order)
   and hands a^{n+1} to LAMMPS as the force (m = 1).

With alpha = beta = 0, motion ``none`` and e = rho/2 this is SPAM (the energy
equation then keeps e_i = rho_i/2 up to the time-step error).

Domain decomposition: the run uses ``atom_style sph``, whose per-atom
``esph``, ``rho`` and ``vest`` LAMMPS sends to ghost atoms every step; they
carry e^n, edot^n and a^n. Ghosts reach 3h + skin (``comm_modify cutoff``):
the XSPH correction is exact for atoms within 2h of the sub-domain, the
density within h, so forces on local atoms are exact. Every rank runs the same
code on its local + ghost atoms (a compiled cell list, no periodic images:
the ghosts are the images), so one rank and many give the same physics.
"""
from __future__ import annotations

import math
import time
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
    """The SPAM_M ``fix external`` callback (see the module docstring)."""

    FIX = "monaghan"

    def __init__(self, lmp, h: float, params: Params):
        self.lmp, self.h, self.p = lmp, h, params
        self.m = 1.0
        self.verlet = kernels.VerletList(h, params.skin)
        self.step = None
        self.seconds = 0.0

    def attach(self, lmp) -> None:
        lmp.set_fix_external_callback(self.FIX, self.callback)

    def callback(self, caller, step, nlocal, tag, x, f):
        t0 = time.perf_counter()
        lmp, dt, h, m, p = self.lmp, self.p.dt, self.h, self.m, self.p
        nall = nlocal + lmp.extract_setting("nghost")
        X = lmp.numpy.extract_atom("x", nelem=nall, dim=3)
        V = np.ascontiguousarray(lmp.numpy.extract_atom("v", nelem=nall, dim=3)[:, :2])
        ids = lmp.numpy.extract_atom("id", nelem=nall)
        e_old = lmp.numpy.extract_atom("esph", nelem=nall)      # e^n (ghosts: forwarded)
        edot_old = lmp.numpy.extract_atom("rho", nelem=nall)    # edot^n, kept in the rho slot
        a_old = lmp.numpy.extract_atom("vest", nelem=nall, dim=3)  # a^n, kept in vest
        advance = self.step is not None and step != self.step
        if advance and p.motion != "none":
            mid = X[:, :2] - 0.5 * dt * V
            pairs = self.verlet.pairs(mid, ids)
            rho_mid = kernels.summation_density(mid, 0.0, h, m, pairs=pairs)
            X[:, :2] += dt * kernels.motion_correction(pairs, V, rho_mid, p.motion, h, m, p.xsph_eps)
        pairs = self.verlet.pairs(X[:, :2], ids)
        rho = kernels.summation_density(X[:, :2], 0.0, h, m, pairs=pairs)
        if advance:
            e_pred = e_old + dt * edot_old
            v_pred = V + 0.5 * dt * a_old[:, :2]
        else:
            e_pred, v_pred = np.array(e_old), V
        a, edot = kernels.monaghan_rates(pairs, v_pred, rho, e_pred, h, m, p.alpha, p.beta)
        if advance:
            e_old[:nlocal] += 0.5 * dt * (edot_old[:nlocal] + edot[:nlocal])
        edot_old[:nlocal] = edot[:nlocal]
        a_old[:nlocal, :2] = a[:nlocal]
        f[:, :2] = m * a[:nlocal]
        f[:, 2] = 0.0
        self.step = step
        self.seconds += time.perf_counter() - t0


def run(problem, scene, params: Params, workdir, progress=None):
    """SPAM_M in LAMMPS with the Monaghan fix; records what ``scene`` asks for."""
    from .spam import deck_variables
    x, L = problem.lattice()
    if L < 3 * problem.h + params.skin:
        raise ValueError(f"n = {problem.n} is too small for SPAM_M: the box L = {L:g} must exceed "
                         f"3 h + skin = {3 * problem.h + params.skin:g}")
    e = 0.5 * kernels.summation_density(x, L, problem.h)  # e = rho/2 at rest (SPEC.md 2)
    data = str(workdir / f"spam_m-n{problem.n}.data")
    write_data(data, x, L, f"{problem.name} lattice, n = {problem.n}, L = {L:g} (expansion)", e=e)
    variables = deck_variables(problem, scene, params, data, pair="external", threads=0, atom_style="sph")
    holder = {}

    def attach(lmp):
        holder["fix"] = MonaghanFix(lmp, problem.h, params)
        holder["fix"].attach(lmp)

    session = LammpsSession("in.spam", variables, workdir, before_setup=attach)
    record = run_lammps_method(session, problem, scene, params, L, progress=progress)
    fix = holder["fix"]
    record.meta.update(callback_s=fix.seconds, verlet_builds=fix.verlet.builds)
    return record
