"""The sampling loop shared by the LAMMPS particle methods.

LAMMPS owns the time loop; this hands it the scene's cadence. The samples are taken inside one
LAMMPS run, by the session's hook (``LammpsSession(hook_every=...)``) at every sample step: evaluate
only the quantities the scene lists (one observer each), test the stop rule and the stability guard,
and end the run there if either says so. A run is broken only where LAMMPS must stand still: a
snapshot, a checkpoint (a restart file), the end. The guard (total-energy drift above
``params.max_drift``, non-finite positions or velocities, a LAMMPS ERROR during the run) stops the
run, keeps its history and says when and why in ``meta['status'] / ['message']``.

Interrupts: SIGINT and SIGTERM only note themselves while LAMMPS runs (:class:`DeferredInterrupt`);
the hook ends the run at the next sample step and the loop raises KeyboardInterrupt there. A signal
that arrived inside a ctypes callback would otherwise be printed and swallowed by ctypes, leaving a
half-finished callback behind. A Python error inside a callback (a Python fix's, or the sampler's)
is kept, ends the run at the next sample step and is raised here as the bug it is (never reported
as an instability).
"""
from __future__ import annotations

import contextlib
import math
import signal
import threading
import time

import numba
import numpy as np

from expansion.core import diagnostics as dg
from expansion.core.errors import LammpsError
from expansion.core.record import Record
from expansion.core.scene import COLUMNS
from expansion.core.thinning import Thinning
from expansion.methods.controller import CheckpointClock, EnergyGuard, first_min_confirmed, report_progress
from expansion.methods.lammps.runner import mpi_rank
from expansion.methods.lammps.trajectory import H5MD_FILE, H5mdTrajectory


class DeferredInterrupt:
    """While active, SIGINT and SIGTERM set ``pending`` instead of raising; :meth:`check` raises
    KeyboardInterrupt at a point where the state is whole. Only in the main thread (signals are
    delivered there); elsewhere it does nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self):
        self.pending, self.saved = None, {}
        if threading.current_thread() is threading.main_thread():
            self.saved = {s: signal.signal(s, self._note) for s in self.SIGNALS}
        return self

    def _note(self, signum, frame):
        self.pending = signum

    def check(self) -> None:
        if self.pending is not None:
            raise KeyboardInterrupt(f"signal {signal.Signals(self.pending).name}")

    def __exit__(self, *exc):
        for s, handler in self.saved.items():
            signal.signal(s, handler)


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

    def columns(self) -> list[str]:
        return ["t"] + [c for q in self.wanted for c in self.ALL[q]]

    def sample(self, t: float, hold: bool = False) -> tuple[dict, float, tuple | None]:
        """(values of the wanted columns at time t, total energy for the guard, held state). With
        ``hold``, K is left out of the values and the state it needs (copies of the positions and
        velocities) is returned for :meth:`k_of` to evaluate later, or never (:class:`Thinning`)."""
        s = self.s
        v = s.local_velocities()[:, :2] if self.single else s.velocities()
        if not np.all(np.isfinite(v)):
            raise _NonFinite("non-finite velocities")
        kp = dg.particle_ke(v)
        U = s.internal_energy()
        out, held = {"t": t}, None
        for q in self.wanted:
            if q == "K":
                x = s.local_positions() if self.single else s.positions()
                if not np.all(np.isfinite(x[:, :2])):
                    raise _NonFinite("non-finite positions")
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


class _NonFinite(Exception):
    pass


class _History:
    """The recorded columns, the snapshots and the energy guard of one particle run. K is evaluated at
    the scene's ``k_every`` cadence and around its turns (:class:`Thinning`); every sample, kept or
    not, passes the guard."""

    def __init__(self, obs: Observers, max_drift: float, k_every: int = 1):
        self.obs = obs
        self.thin = Thinning(k_every if "K" in obs.wanted else 1, obs.k_of)
        self.snaps = {}
        self.guard = EnergyGuard(max_drift)
        self.seconds = 0.0          # time spent in the observers
        self.fresh_k = False        # the last sample evaluated K

    def sample(self, t: float) -> str | None:
        """Record the wanted quantities at time t; the reason to stop, or None."""
        t0 = time.perf_counter()
        try:
            coarse = self.thin.next_is_coarse()
            self.fresh_k = coarse and "K" in self.obs.wanted
            values, E, held = self.obs.sample(t, hold=not coarse)
            self.thin.add(values, held)
        except _NonFinite as exc:
            return str(exc)
        finally:
            self.seconds += time.perf_counter() - t0
        return self.guard.update(E)

    def min_confirmed(self, scene) -> bool:
        """Whether the samples so far confirm K's first minimum (looked at only when K is new)."""
        if not self.fresh_k:
            return False
        known = self.thin.known()
        return first_min_confirmed(scene, [r["t"] for r in known], [r["K"] for r in known])

    def finish(self) -> None:
        t0 = time.perf_counter()
        self.thin.flush()
        self.seconds += time.perf_counter() - t0

    def columns(self) -> dict:
        """The kept samples' columns."""
        return {k: np.asarray([r[k] for r in self.thin.rows], dtype=float) for k in self.obs.columns()}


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
    """The H5MD trajectory of a run (rank 0 writes; every rank gathers): a frame at each of its steps."""

    def __init__(self, session, scene, L: float, dt: float, h: float, writer: bool):
        self.s, self.every, self.dt, self.last = session, frame_steps(scene, dt), dt, None
        self.file = H5mdTrajectory(session.workdir / H5MD_FILE, session.natoms(), L, dt, h) if writer else None

    def at(self, step: int) -> None:
        if step % self.every or step == self.last:
            return
        self.last = step
        x, v = self.s.positions(), self.s.velocities()   # collective: on every rank
        if self.file is not None:
            self.file.write(step, step * self.dt, x, v)

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


class _Loop:
    """What happens at a sample step: the sample, the stability guard, the checkpoint's and the stop
    rule's verdicts. It runs inside LAMMPS's run (the session's hook) and, for a run's last step that
    is no hook step, after it; :meth:`at` returns whether the run must end at this step."""

    def __init__(self, h: _History, scene, L, dt, every, nmax, progress, interrupt):
        self.h, self.scene, self.L, self.dt, self.every, self.nmax = h, scene, L, dt, every, nmax
        self.progress, self.interrupt = progress, interrupt
        self.next_sample, self.ck, self.why = every, CheckpointClock(None), None
        self.seen = None            # the last step sampled
        self.checkpoint_due = self.done = False

    def clock(self, step: int) -> float:
        return float(f"{step * self.dt:.12g}")

    def due(self, step: int) -> bool:
        return step != self.seen and (step == self.next_sample or step == self.nmax)

    def at(self, step: int) -> bool:
        if not self.due(step):
            return self.interrupt.pending is not None
        self.seen = step
        self.next_sample = (step // self.every + 1) * self.every
        self.why = self.h.sample(self.clock(step))
        if self.why is not None:
            return True
        if self.ck.due(step * self.dt):
            self.checkpoint_due = True      # LAMMPS writes restarts between runs only
        report_progress(self.progress, self.scene, self.L, step * self.dt)
        self.done = self.h.min_confirmed(self.scene)
        return self.done or self.checkpoint_due or self.interrupt.pending is not None


def run_lammps_method(session, problem, scene, params, L, progress=None, internal_energy=None,
                      checkpoint=None, resumed=None, raise_if_failed=None, guard=None) -> Record:
    """Sample the running ``session`` until ``scene`` is satisfied; return a Record.

    The session must have been made with ``hook_every = hook_steps(scene, L, dt)``: the samples
    (and the frames of an H5MD trajectory, ``scene.dump_format``) are taken inside LAMMPS's run, which goes on in one piece to the next snapshot, checkpoint or
    stop. ``internal_energy(session)``, if given, returns the per-particle internal energy by atom ID,
    for the entropy (SPAM_M); SPAM's is rho/2. ``checkpoint`` saves a LAMMPS restart and the
    history every ``scene.checkpoint_every``; ``resumed`` = (loop, cols, snaps) continues one (the
    session was started from its restart file). ``raise_if_failed()`` re-raises an error a Python
    fix met inside LAMMPS. ``guard(session)``, called on every rank whenever a run returns, says why
    the state can go no further (a deck's ``fix halt`` stopped it), or None.
    """
    dt = params.dt
    every = sample_steps(scene, L, dt)
    if session.hook_every != hook_steps(scene, L, dt):
        raise ValueError(f"the session's hook runs every {session.hook_every} steps, the scene's every "
                         f"{hook_steps(scene, L, dt)}")
    t_stop = scene.end_time(L)
    nmax = int(math.ceil(t_stop / dt - 1e-9))
    h = _History(Observers(session, problem, scene, L, internal_energy), params.max_drift, scene.k_every)
    snap_steps = sorted({int(round(x * L / dt)) for x in scene.snapshots_tau if x * L <= t_stop + 1e-9})
    loop_start = time.perf_counter()
    ck_every = scene.checkpoint_every if checkpoint is not None else None
    frames = _Frames(session, scene, L, dt, problem.h, mpi_rank() == 0) if frame_steps(scene, dt) else None
    with DeferredInterrupt() as interrupt, session, contextlib.ExitStack() as stack:
        if frames is not None:
            stack.callback(frames.close)
            frames.at(session.step)
        loop = _Loop(h, scene, L, dt, every, nmax, progress, interrupt)
        if resumed is None:
            loop.seen, loop.why = session.step, h.sample(loop.clock(session.step))
            if 0 in snap_steps:
                h.snaps[0.0] = session.positions()
        else:
            loop.next_sample = _resume(session, h, resumed)
        loop.ck = CheckpointClock(ck_every, session.step * dt)

        def hook(step: int) -> bool:
            if raise_if_failed is not None:
                raise_if_failed()       # a Python fix's error ends the run at the next sample step
            if frames is not None:
                frames.at(step)
            return loop.at(step)

        session.on_step = hook
        while loop.why is None and not loop.done and session.step < nmax:
            target = min([nmax] + [k for k in snap_steps if k > session.step])
            try:
                session.run(target - session.step)
            except LammpsError as exc:
                loop.why = f"LAMMPS: {exc}"
                break
            if guard is not None:
                loop.why = guard(session)
                if loop.why is not None:
                    break
            interrupt.check()
            if raise_if_failed is not None:
                raise_if_failed()
            if session.step in snap_steps:
                h.snaps[loop.clock(session.step)] = session.positions()
            if frames is not None:
                frames.at(session.step)
            loop.at(session.step)       # the run's last step, if it is a sample the hook did not see
            if loop.checkpoint_due and loop.why is None:
                checkpoint.save({}, dict(step=session.step, next_sample=loop.next_sample, E0=h.guard.E0, drift=h.guard.drift,
                                         thinning=h.thin.state()),
                                h.columns(), h.snaps, write_restart=session.write_restart)
                loop.checkpoint_due = False
                loop.ck.advance()
        session.on_step = None
    h.finish()
    why = loop.why
    status, message = ("ok", "") if why is None else ("unstable", f"stopped at t = {session.step * dt:.6g}: {why}")
    meta = dict(status=status, message=message, steps=session.step, dt=dt, t_end=session.step * dt,
                sample_every_steps=every, loop_s=time.perf_counter() - loop_start, sample_s=h.seconds,
                E0=h.guard.E0, energy_drift=h.guard.drift, samples_taken=h.thin.count, samples_kept=len(h.thin.rows),
                lammps_runs=session.runs)
    return Record(h.columns(), meta, h.snaps)


def _resume(session, h: _History, resumed) -> int:
    """Load a checkpoint's history into ``h``; the step of the next sample."""
    loop, loaded, snaps = resumed
    if session.step != loop["step"]:
        raise ValueError(f"the restart is of step {session.step}, its checkpoint of step {loop['step']}")
    keys = [k for k in h.obs.columns() if k in loaded]
    rows = [{k: float(loaded[k][i]) for k in keys} for i in range(min((len(loaded[k]) for k in keys), default=0))]
    h.thin.restore(rows, loop["thinning"])
    h.snaps.update(snaps)
    h.guard.restore(loop["E0"], loop["drift"])
    return loop["next_sample"]
