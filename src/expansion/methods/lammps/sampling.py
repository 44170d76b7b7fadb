"""The driver of the LAMMPS particle methods, for the one loop
(:class:`expansion.methods.controller.Controller`).

LAMMPS owns the time loop; this hands it the scene's cadence. The samples are taken inside one
LAMMPS run, by the session's hook (``LammpsSession(hook_every=...)``), which calls the controller
at every sample step: it evaluates only the quantities the scene lists (:class:`Observers`), tests
the stop rule and the stability guard, and ends the run there if either says so or a checkpoint
is due. A run is broken only where LAMMPS must stand still: a snapshot, a checkpoint (a restart
file), the end. Besides the controller's guard (total-energy drift above ``scene.max_drift``,
non-finite positions or velocities), a LAMMPS ERROR during the run and a method's own ``guard``
stop the run, keep its history and say when and why in ``meta['status'] / ['message']``.

Interrupts: SIGINT and SIGTERM only note themselves while LAMMPS runs (:class:`DeferredInterrupt`);
the hook ends the run at the next hook step and the driver raises KeyboardInterrupt there. A signal
that arrived inside a ctypes callback would otherwise be printed and swallowed by ctypes, leaving a
half-finished callback behind. A Python error inside a callback (a Python fix's, or the sampler's)
is kept, ends the run at the next hook step and is raised here as the bug it is (never reported
as an instability).
"""
from __future__ import annotations

import contextlib
import math
import os

import numba
import numpy as np

from expansion.core import diagnostics as dg
from expansion.core import folders, kernels
from expansion.core.errors import LammpsError
from expansion.core.record import Record
from expansion.core.scene import COLUMNS
from expansion.methods.controller import TOL, Controller, DeferredInterrupt, NonFinite, scheduled
from expansion.methods.lammps.runner import mpi_rank
from expansion.methods.lammps.trajectory import H5mdTrajectory


class Observers:
    """The scene's quantities of a LAMMPS run, each computed only if the scene lists it.

    ``K`` (hydrodynamic, docs/physics.md 4), ``K_particles`` (sum m v^2 / 2, with the fluctuations),
    ``energy`` (U, E = K_particles + U), ``momentum`` (px, py), ``entropy`` (S, coarse-grained).
    Positions and velocities are read once per sample; on one rank, K reads LAMMPS's own arrays
    without a copy (the sum does not care about the order).
    """

    ALL = {q: COLUMNS[q] for q in ("K", "K_particles", "energy", "momentum", "entropy")}   # what a LAMMPS run offers

    def __init__(self, session, problem, scene, L: float, internal_energy=None):
        self.s, self.problem, self.L, self.h = session, problem, L, problem.h
        self.wanted = [q for q in scene.quantities if q in self.ALL]
        self.internal_energy = internal_energy
        self.single = session.ranks() == 1

    def observe(self, wanted=None, hold: bool = False) -> tuple[dict, float, tuple | None]:
        """The driver's ``observe`` (:class:`expansion.methods.protocols.Driver`): (values of the
        ``wanted`` columns now (default the scene's), total energy for the guard, held state). With
        ``hold``, K is left out of the values and the state it needs (copies of the positions and
        velocities) is returned for :meth:`k_of` to evaluate later, or never (Thinning)."""
        s = self.s
        v = s.local_velocities()[:, :2] if self.single else s.velocities()
        if not np.all(np.isfinite(v)):
            raise NonFinite("non-finite velocities")
        kp = dg.particle_ke(v)
        U = s.internal_energy()
        out, held = {}, None
        for q in (self.wanted if wanted is None else [q for q in wanted if q in self.ALL]):
            if q == "K":
                x = s.local_positions() if self.single else s.positions()
                if not np.all(np.isfinite(x[:, :2])):
                    raise NonFinite("non-finite positions")
                if hold:
                    held = (np.array(x[:, :2]), np.array(v))
                else:
                    out["K"] = self.k_of((x, v))
            elif q == "K_particles":
                out["K_particles"] = kp
            elif q == "energy":
                out["U"], out["E"] = U, kp + U
            elif q == "momentum":
                p = v.sum(axis=0)
                out["px"], out["py"] = float(p[0]), float(p[1])
            elif q == "entropy":
                e_int = self.internal_energy(s) if self.internal_energy is not None else None
                out["S"] = dg.coarse_grained_entropy(s.positions(), s.velocities(), self.L, self.h, e_internal=e_int)
        return out, kp + U, held

    def k_of(self, state) -> float:
        """K of positions and velocities (x, v)."""
        return float(dg.hydrodynamic_ke_particles(state[0], state[1], self.L, self.h))

    def fields(self) -> dict:
        """The Lucy-smoothed fields on K's grid (:func:`expansion.core.diagnostics.particle_fields`),
        with each particle's specific internal energy: SPAM_M's own e, SPAM's rho_i/2 (its pair
        potential's share; the thermal part comes from the velocity fluctuations)."""
        s = self.s
        x, v = s.positions(), s.velocities()
        e = self.internal_energy(s) if self.internal_energy is not None else \
            0.5 * kernels.summation_density(x, self.L, self.h)
        return dg.particle_fields(x, v, e, self.L, self.h)


@contextlib.contextmanager
def numba_threads(n: int | None = None):
    """The body with ``n`` numba threads (the K deposits, SPAM_M's fix; None: the body sets them), and
    the process's count restored after it: a run keeps as many cores busy as its threads say."""
    previous = numba.get_num_threads()
    try:
        if n is not None:
            numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS, int(n))))
        yield
    finally:
        numba.set_num_threads(previous)


def sample_steps(scene, L: float, dt: float) -> int:
    """Steps between samples (1: every step, for a scene without a sample interval)."""
    interval = scene.sample_interval(L)
    return max(1, int(round(interval / dt))) if interval is not None else 1


def frame_steps(scene, dt: float) -> int | None:
    """Steps between the frames of an H5MD trajectory the driver writes (None: it writes none)."""
    if scene.dump_every is None or scene.dump_format != "h5md":
        return None
    return max(1, int(round(scene.dump_every / dt)))


def hook_steps(scene, L: float, dt: float) -> int:
    """The session's hook cadence: every sample step, and every frame step of an H5MD trajectory."""
    frames = frame_steps(scene, dt)
    every = sample_steps(scene, L, dt)
    return every if frames is None else math.gcd(every, frames)


class _Frames:
    """The H5MD trajectory of a run (rank 0 writes; every rank gathers): a frame at each of its steps.

    Without a checkpoint the file is written in the run's working folder (``traj.h5md``); with one,
    beside the checkpoint (:attr:`Checkpoint.trajectory`), so that an interrupted run keeps it and
    ``--resume`` continues it after the frames its checkpoint counts (``loop["frames"]``). Every frame
    is flushed to disk (a killed run's file holds every frame before the kill). :meth:`finish` moves a
    finished run's file into the working folder, where the record's writer takes it."""

    def __init__(self, session, scene, L: float, dt: float, h: float, writer: bool, checkpoint=None,
                 resumed=None):
        self.s, self.every, self.dt, self.last = session, frame_steps(scene, dt), dt, None
        self.path = checkpoint.trajectory if checkpoint is not None else session.workdir / folders.H5MD
        keep = None
        if resumed is not None:
            keep, self.last = int(resumed[0]["frames"]), int(resumed[0]["step"])   # the checkpoint's frames, its step
        self.file = H5mdTrajectory(self.path, session.natoms(), L, dt, h, keep=keep) if writer else None
        self.count = keep or 0

    def at(self, step: int) -> None:
        if step % self.every or step == self.last:
            return
        self.last = step
        x, v = self.s.positions(), self.s.velocities()   # collective: on every rank
        self.count += 1
        if self.file is not None:
            self.file.write(step, step * self.dt, x, v)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()

    def finish(self) -> None:
        """The finished run's file into the working folder (from beside the checkpoint)."""
        self.close()
        target = self.s.workdir / folders.H5MD
        if self.file is not None and self.path != target:
            os.replace(self.path, target)


class LammpsDriver:
    """A running LAMMPS session under the controller (module docstring): its runs go on to the
    controller's next break, with the controller's sample call in the session's hook."""

    samples_inside = True

    def __init__(self, session, obs: Observers, dt: float, resumed, frames, interrupt, raise_if_failed, guard):
        self.s, self.obs, self.dt, self.resumed, self.frames = session, obs, dt, resumed, frames
        self.interrupt, self.raise_if_failed, self.guard = interrupt, raise_if_failed, guard
        self.offers = Observers.ALL
        self.k_of = obs.k_of

    @property
    def t(self) -> float:
        return self.s.step * self.dt

    def start(self):
        if self.resumed is None:
            return None
        loop = self.resumed[0]
        if self.s.step != loop["step"]:
            raise ValueError(f"the restart is of step {self.s.step}, its checkpoint of step {loop['step']}")
        return self.resumed

    def advance_to(self, t_next: float, at) -> str | None:
        s = self.s

        def hook(step: int) -> bool:
            if self.raise_if_failed is not None:
                self.raise_if_failed()       # a Python fix's error ends the run at the next hook step
            if self.frames is not None:
                self.frames.at(step)
            return at(step * self.dt) or self.interrupt.pending is not None

        s.on_step = hook
        try:
            s.run(int(round(t_next / self.dt)) - s.step)
        except LammpsError as exc:
            return f"LAMMPS: {exc}"
        finally:
            s.on_step = None
        why = self.guard(s) if self.guard is not None else None
        if why is not None:
            return why
        self.interrupt.check()
        if self.raise_if_failed is not None:
            self.raise_if_failed()
        if self.frames is not None:
            self.frames.at(s.step)
        return None

    def observe(self, wanted, hold=False):
        return self.obs.observe(wanted, hold)

    def snapshot(self):
        return self.s.positions()

    def fields(self):
        return self.obs.fields()

    def checkpoint_state(self):
        loop = dict(step=self.s.step, steps=self.s.step)
        if self.frames is not None:   # the trajectory's frames so far, on disk before the checkpoint names them
            self.frames.file is not None and self.frames.file.flush()
            loop["frames"] = self.frames.count
        return {}, loop, self.s.write_restart

    def meta(self) -> dict:
        return dict(steps=self.s.step, dt=self.dt, lammps_runs=self.s.runs)


def run_lammps_method(session, problem, scene, params, L, progress=None, internal_energy=None,
                      checkpoint=None, resumed=None, raise_if_failed=None, guard=None) -> Record:
    """Sample the running ``session`` until ``scene`` is satisfied; return a Record.

    The session must have been made with ``hook_every = hook_steps(scene, L, dt)``: the samples
    (and the frames of an H5MD trajectory, ``scene.dump_format``) are taken inside LAMMPS's run,
    which goes on in one piece to the next snapshot, checkpoint or stop. ``internal_energy(session)``,
    if given, returns the per-particle internal energy by atom ID, for the entropy (SPAM_M); SPAM's
    is rho/2. ``checkpoint`` saves a LAMMPS restart and the history every ``scene.checkpoint_every``;
    ``resumed`` = (loop, cols, snaps) continues one (the session was started from its restart file).
    ``raise_if_failed()`` re-raises an error a Python fix met inside LAMMPS. ``guard(session)``,
    called on every rank whenever a run returns, says why the state can go no further (a deck's
    ``fix halt`` stopped it), or None.
    """
    dt = params.dt
    every = sample_steps(scene, L, dt)
    if session.hook_every != hook_steps(scene, L, dt):
        raise ValueError(f"the session's hook runs every {session.hook_every} steps, the scene's every "
                         f"{hook_steps(scene, L, dt)}")
    nmax = int(math.ceil(scene.end_time(L) / dt * (1 - TOL)))
    end = scene.end_time(L)
    ctl = Controller(scene, L, every=every * dt, t_end=nmax * dt, snapshot_times=scheduled(scene.snapshots_tau, L, end, dt),
                     field_times=scheduled(scene.fields_tau, L, end, dt),
                     max_drift=scene.max_drift, k_every=scene.k_every, checkpoint=checkpoint, progress=progress)
    obs = Observers(session, problem, scene, L, internal_energy)
    frames = _Frames(session, scene, L, dt, problem.h, mpi_rank() == 0, checkpoint, resumed) \
        if frame_steps(scene, dt) else None
    with DeferredInterrupt() as interrupt, session, contextlib.ExitStack() as stack:
        if frames is not None:
            stack.callback(frames.close)
            frames.at(session.step)
        record = ctl.run(LammpsDriver(session, obs, dt, resumed, frames, interrupt, raise_if_failed, guard))
        if frames is not None:
            frames.finish()
    record.meta["sample_every_steps"] = every
    return record
