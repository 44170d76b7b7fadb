"""SPAM_M: Monaghan's smooth particles (XSPH motion + artificial viscosity) as a
Python fix on the same LAMMPS run as SPAM (docs/physics.md 3, SPAM_M).

LAMMPS integrates dv/dt with velocity Verlet (``fix nve``); its pair style is
``none`` (LAMMPS builds no neighbour list; ``comm_modify cutoff`` sets the ghost
shell) and every force comes from ``fix external`` (``pair_external.lmp``),
whose callback this module supplies. The callback runs at ``post_force`` of
step n+1, when LAMMPS holds x* = x^n + dt v^{n+1/2} and v^{n+1/2}. It

1. completes the motion equation dr/dt = v + dv (XSPH, or the smoothed
   velocity): x^{n+1} = x* + dt (3 dv^n - dv^{n-1}) / 2. The second-order
   Adams-Bashforth extrapolation of dv to n + 1/2 keeps the position update
   second order, and lets dv be summed in the same pair pass as the forces.
   XSPH's rho_ij = (rho_i + rho_j)/2 makes sum_i dv_i = 0: momentum is untouched;
2. predicts e^{n+1} = e^n + dt edot^n and v^{n+1} = v^{n+1/2} + (dt/2) a^n;
3. sums rho^{n+1} (self term included), then, in one pass, a^{n+1},
   edot^{n+1} and dv^{n+1} (:meth:`expansion.methods.spam_m.equations.VerletList.rates`) with
   P = rho e and Monaghan's Pi_ij;
4. corrects e^{n+1} = e^n + (dt/2)(edot^n + edot^{n+1}) (Heun: second order)
   and hands a^{n+1} to LAMMPS as the force (m = 1).

The first step starts the extrapolation with dv^{-1} = dv^0. With
alpha = beta = 0, motion ``none`` and e = rho/2 this is SPAM (the energy
equation keeps e_i = rho_i/2 up to the time-step error).

Domain decomposition: the run uses ``atom_style sph``, whose per-atom
``esph``, ``rho`` and ``vest`` LAMMPS sends to ghost atoms every step; they
carry the predicted e, the position correction and a (see
``pair_external.lmp``). Per-atom state that must travel with an atom from
rank to rank (e, edot, dv) lives in ``fix property/atom``. Ghosts reach
2h + skin, so the densities of all neighbours of local atoms are exact. Every
rank runs the same code on its local + ghost atoms (a compiled cell list, no
periodic images: the ghosts are the images), so one rank and many give the
same physics.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np

import numba

from expansion.core import kernels
from expansion.core.errors import InputError
from expansion.core.params import check, option
from expansion.methods.lammps.decks import deck_variables, resume_from, write_data
from expansion.methods.lammps.runner import LammpsSession
from expansion.methods.lammps.sampling import numba_threads, hook_steps, run_lammps_method
from expansion.methods.spam_m import equations
from expansion.methods.spam_m.equations import ENERGIES, MOTIONS


@dataclass(frozen=True)
class Params:
    """SPAM_M settings; every field is a CLI flag."""

    dt: float = option(0.2, "time step (the rule in docs/decisions.md; bench --part defaults)", low=0.0, low_open=True)
    alpha: float = option(1.0, "Monaghan's linear viscosity coefficient", low=0.0)
    beta: float = option(2.0, "Monaghan's quadratic viscosity coefficient", low=0.0)
    xsph_eps: float = option(1.0, "XSPH coefficient epsilon of the motion correction", low=0.0)
    motion: str = option("xsph", "motion equation: XSPH, the smoothed velocity <v>, or dr/dt = v",
                         choices=tuple(MOTIONS))
    energy: str = option("symmetric", "energy equation: symmetric (each pair's work split equally: the paper's "
                         "and the default) or own (each particle heated by its own P/rho^2 and half the viscosity: "
                         "the same total energy, and e stays positive)", choices=ENERGIES)
    skin: float = option(2.0, "Verlet-list skin (the list reaches h + skin; docs/decisions.md)",
                         low=0.0, low_open=True)
    threads: int = option(2, "numba threads of the fix's pair loops and the K samples", low=1, run_only=True)

    def __post_init__(self):
        check(self)


def validate(problem, scene, params) -> None:
    """Before any work: the box must exceed 2 h + skin (the ghost shell of the fix)."""
    L = problem.box("particles")
    if L < 2 * problem.h + params.skin:
        raise InputError(f"n = {problem.n} is too small for SPAM_M: the box L = {L:g} must exceed "
                         f"2 h + skin = {2 * problem.h + params.skin:g}")


def memory_bytes(problem, params) -> float:
    """Peak memory: ~190 MB of libraries, ~1.5 KB per atom measured at n = 128 (ghosts, the half
    Verlet list, per-thread accumulators); 2 KB per atom leaves a margin."""
    return 2.5e8 + 2.0e3 * problem.particles()


class MonaghanFix:
    """The SPAM_M ``fix external`` callback (see the module docstring)."""

    FIX = "monaghan"

    def __init__(self, lmp, h: float, params: Params, resumed: bool = False):
        self.lmp, self.h, self.p = lmp, h, params
        self.resumed = resumed
        self.m = 1.0
        self.verlet = equations.VerletList(h, params.skin, self.m)
        ranks = lmp.extract_setting("world_size")
        cores = max(1, (os.cpu_count() or 1) // ranks)  # ranks share the cores: oversubscribed threads spin
        numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS, params.threads, cores)))
        self.error = None
        self.buffers = {}
        self.step = None
        self.seconds = 0.0
        self.split = dict(list=0.0, density=0.0, rates=0.0)  # the rest of ``seconds``: array moves

    def attach(self, lmp) -> None:
        lmp.set_fix_external_callback(self.FIX, self.callback)

    def callback(self, caller, step, nlocal, tag, x, f):
        """LAMMPS's post_force hook. An exception here would be printed and dropped by ctypes and the
        run would go on from a half-finished step: it is kept instead, later steps do nothing, and the
        sampler raises it at the next sample step, which ends the run (:meth:`raise_if_failed`)."""
        if self.error is not None:
            return
        try:
            self._advance(step, nlocal, f)
        except BaseException as exc:  # KeyboardInterrupt too: the loop re-raises it at a whole state
            self.error = exc

    def raise_if_failed(self) -> None:
        if self.error is not None:
            raise self.error

    def _advance(self, step, nlocal, f):
        if step == self.step:  # a second set-up on the same step: the forces stand
            return
        t0 = time.perf_counter()
        lmp, dt, m, p = self.lmp, self.p.dt, self.m, self.p
        nall = nlocal + lmp.extract_setting("nghost")
        get = lmp.numpy.extract_atom   # views of LAMMPS's own arrays: read and written in place
        X = get("x", nelem=nall, dim=3)
        V = get("v", nelem=nall, dim=3)
        ids = get("id", nelem=nall)
        fw = Forwarded.of(get, nall)
        # travelling with the local atoms
        e, edot_old = get("d_e", nelem=nlocal), get("d_edot", nelem=nlocal)
        dv_now, dv_old = get("d2_dv", nelem=nlocal, dim=2), get("d2_dvold", nelem=nlocal, dim=2)
        first = self.step is None
        if first and self.resumed:
            # after read_restart: the state of this step is complete (e, de/dt, dv and a, the
            # force, are all in the restart); hand LAMMPS the force and advance nothing
            f[:, :2] = m * fw.accel[:nlocal]
            f[:, 2] = 0.0
            self.step = step
            return
        v_pred = self._buffer("v_pred", (nall, 2))
        _predict(X, V, fw.accel, fw.shift_x, fw.shift_y, dt, first, v_pred)   # x^{n+1}; v^{n+1} predicted
        vl = self.verlet
        t1 = time.perf_counter()
        vl.update(X, ids)
        t2 = time.perf_counter()
        rho = vl.density(X)
        t3 = time.perf_counter()
        a, edot, dv = vl.rates(X, v_pred, rho, fw.e_pred, p.alpha, p.beta, p.motion, p.xsph_eps, nlocal=nlocal,
                               inside=True, energy=p.energy)   # the pairs inside h the density pass just found
        t4 = time.perf_counter()
        self.split["list"] += t2 - t1
        self.split["density"] += t3 - t2
        self.split["rates"] += t4 - t3
        _finish(a, edot, dv, e, edot_old, dv_now, dv_old, fw.e_pred, fw.shift_x, fw.shift_y, fw.accel, f, dt, m, first)
        self.step = step
        self.seconds += time.perf_counter() - t0

    def _buffer(self, name, shape):
        b = self.buffers.get(name)
        if b is None or b.shape != shape:
            b = self.buffers[name] = np.empty(shape)
        return b


@dataclass(frozen=True)
class Forwarded:
    """What a step hands the next one through the per-atom slots that ``atom_style sph`` sends to
    ghost atoms every step (only those travel to ghosts; ``pair_external.lmp``), under their
    meanings. Views of LAMMPS's own arrays, local + ghost rows (nall):

    e_pred   ``esph``        the predicted e^{n+1}
    shift_x  ``rho``         the position correction dt^{-1} (x^{n+1} - x*): (3 dv^n - dv^{n-1})/2, x
    shift_y  ``vest[:, 2]``  the same, y
    accel    ``vest[:, :2]`` a^n
    """

    e_pred: np.ndarray
    shift_x: np.ndarray
    shift_y: np.ndarray
    accel: np.ndarray

    @classmethod
    def of(cls, get, nall: int) -> "Forwarded":
        vest = get("vest", nelem=nall, dim=3)
        return cls(get("esph", nelem=nall), get("rho", nelem=nall), vest[:, 2], vest[:, :2])


@numba.njit(cache=True)
def _predict(X, V, accel, shift_x, shift_y, dt, first, v_pred):
    """Steps 1-2 of the module docstring, in place on LAMMPS's arrays (local + ghost rows):
    x += dt (3 dv^n - dv^(n-1))/2 (the shift) and v_pred = v + dt a^n / 2."""
    for i in range(X.shape[0]):
        if first:
            v_pred[i, 0], v_pred[i, 1] = V[i, 0], V[i, 1]
        else:
            X[i, 0] += dt * shift_x[i]
            X[i, 1] += dt * shift_y[i]
            v_pred[i, 0] = V[i, 0] + 0.5 * dt * accel[i, 0]
            v_pred[i, 1] = V[i, 1] + 0.5 * dt * accel[i, 1]


@numba.njit(cache=True)
def _finish(a, edot, dv, e, edot_old, dv_now, dv_old, e_pred, shift_x, shift_y, accel, f, dt, m, first):
    """Step 4 and the hand-over, for the local atoms: Heun's e^{n+1}, the stored rates, what the
    ghosts need next step (:class:`Forwarded`) and the force m a^{n+1}."""
    for i in range(e.shape[0]):
        if first:
            e[i] = e_pred[i]
            dv_old[i, 0], dv_old[i, 1] = dv[i, 0], dv[i, 1]
        else:
            e[i] += 0.5 * dt * (edot_old[i] + edot[i])
            dv_old[i, 0], dv_old[i, 1] = dv_now[i, 0], dv_now[i, 1]
        edot_old[i] = edot[i]
        dv_now[i, 0], dv_now[i, 1] = dv[i, 0], dv[i, 1]
        e_pred[i] = e[i] + dt * edot_old[i]
        shift_x[i] = 1.5 * dv_now[i, 0] - 0.5 * dv_old[i, 0]
        shift_y[i] = 1.5 * dv_now[i, 1] - 0.5 * dv_old[i, 1]
        accel[i, 0], accel[i, 1] = a[i, 0], a[i, 1]
        f[i, 0], f[i, 1], f[i, 2] = m * a[i, 0], m * a[i, 1], 0.0


def energy_guard(session, L: float, h: float) -> str | None:
    """Why the run must stop, if the deck's positivity guard halted it (``pair_external.lmp``: some
    particle's predicted e^(n+1) <= 0), else None; on every rank (the gathers are collective). Names
    the particle, its neighbours within h and its speed against theirs: the energy equation's
    neighbour term cools a particle that runs ahead of a few neighbours whatever its own e, so e
    crosses zero in the equations themselves, not by the time step (docs/methods/spam_m.md)."""
    if float(session.lmp.extract_variable("e_floor")) > 0.0:
        return None
    e = session.gather_scalar("esph")
    x, v = session.positions(), session.velocities()
    i = int(np.argmin(e))
    d = x - x[i]
    d -= L * np.round(d / L)
    r = np.hypot(d[:, 0], d[:, 1])
    near = (r < h) & (r > 0)
    speed = float(np.hypot(*v[i]))
    theirs = float(np.hypot(*v[near].mean(axis=0))) if near.any() else math.nan
    return (f"particle {i + 1}'s internal energy would fall to {e[i]:.3g} at ({x[i, 0]:.5g}, {x[i, 1]:.5g}): "
            f"{int(near.sum())} neighbours within h, speed {speed:.3g} against their mean velocity's {theirs:.3g} "
            "(the energy equation cools a particle that outruns its neighbours by their pressure, "
            "whatever its own e)")


def open_session(problem, scene, params: Params, workdir, checkpoint=None, hooked: bool = True):
    """(session, resumed, fix): LAMMPS set up on the lattice (or the checkpoint's restart) with the
    Monaghan fix attached and the sampling hook at the scene's cadence (``hooked``; without it a
    caller steps and reads between runs)."""
    x, L = problem.lattice()
    e = 0.5 * kernels.summation_density(x, L, problem.h)  # e = rho/2 at rest (docs/physics.md 2)
    data = str(workdir / f"spam_m-n{problem.n}.data")
    write_data(data, x, L, f"{problem.name} lattice, n = {problem.n}, L = {L:g} (expansion)", e=e)
    variables = deck_variables(problem, scene, data, params.dt, 0, skin=repr(params.skin))
    resumed, variables = resume_from(checkpoint, variables)
    holder = {}

    def attach(lmp):
        holder["fix"] = MonaghanFix(lmp, problem.h, params, resumed=resumed is not None)
        holder["fix"].attach(lmp)

    hook = hook_steps(scene, L, params.dt) if hooked else None
    session = LammpsSession("in.spam_m", variables, workdir, before_setup=attach, hook_every=hook)
    return session, resumed, holder["fix"]


def run(problem, scene, params: Params, workdir, progress=None, checkpoint=None):
    """SPAM_M in LAMMPS with the Monaghan fix; records what ``scene`` asks for."""
    with numba_threads():   # the fix sets them (its threads, fewer if ranks share the cores)
        session, resumed, fix = open_session(problem, scene, params, workdir, checkpoint)
        L = problem.box("particles")
        record = run_lammps_method(session, problem, scene, params, L, progress=progress,
                                   internal_energy=lambda s: s.gather_scalar("d_e"), checkpoint=checkpoint,
                                   resumed=resumed, raise_if_failed=fix.raise_if_failed,
                                   guard=lambda s: energy_guard(s, L, problem.h))
        threads = numba.get_num_threads()
    record.meta.update(threads=threads, callback_s=fix.seconds, verlet_builds=fix.verlet.builds,
                       callback_split_s={**fix.split, "moves": fix.seconds - sum(fix.split.values())})
    return record
