"""The one loop of every method: :class:`Controller`.

The controller owns what a run decides the same way whatever advances it: the sample schedule, the
stop rule, the energy and finiteness guard, checkpoints, snapshots (``{t: array}``), K's thinning
(:class:`expansion.core.thinning.Thinning`) and progress. A *driver* advances one method and
answers the controller's questions about its state; two kinds exist:

* ``grid_driver.GridDriver``: a solver with its own stable dt (or its own loop, ``advance_to``);
  the controller asks it to go to each sample and snapshot time in turn and samples in between;
* ``lammps.sampling.LammpsDriver``: LAMMPS owns the steps; its run goes on in one piece to the next
  snapshot or the end, and the session's in-run hook calls :meth:`Controller.at` at every sample
  step, which says when the run must stand still (a checkpoint, the stop rule, the guard).

A driver has ``t`` (its time now), ``samples_inside`` (whether :meth:`advance_to` calls ``at``
itself), and::

    start() -> None | (loop, cols, snaps)     # a fresh state, or the checkpoint it continues
    advance_to(t_next, at) -> None | why      # go to t_next; why: the state went unstable
    observe(wanted, hold) -> (values, E, held)  # the wanted quantities' columns, the total energy;
                                              # with hold, K left out and the state it needs held
    k_of(held) -> K                           # K of a held state (Thinning evaluates it later)
    snapshot() -> array                       # the positions to keep at a snapshot time
    fields() -> None | {name: (x, y, values, dA)}   # the scored fields at a field time (None: not offered)
    checkpoint_state() -> (state, loop, write_restart)   # what a checkpoint adds to the history
    meta() -> dict                            # the driver's own counters for the Record

``observe`` raises :class:`NonFinite` for a state that is no longer finite.
"""
from __future__ import annotations

import math
import signal
import threading
import time

import numpy as np

from expansion.core import diagnostics as dg
from expansion.core.errors import InputError
from expansion.core.record import Record
from expansion.core.scene import COLUMNS
from expansion.core.thinning import Thinning

TOL = 1e-12     # relative: two times closer than this are the same time


class NonFinite(Exception):
    """A driver's state holds NaN or inf (the message says which)."""


class DeferredInterrupt:
    """While active, SIGINT and SIGTERM set ``pending`` instead of raising; :meth:`check` raises
    KeyboardInterrupt at a point where the state is whole (between two steps, at a hook step).
    Only in the main thread (signals are delivered there); elsewhere it does nothing.

    A KeyboardInterrupt raised by the signal itself would land wherever Python happens to be: inside
    a ctypes callback of LAMMPS (printed and swallowed by ctypes), or inside numba's dispatch of a
    compiled kernel, which returns it as "SystemError: ... returned a result with an exception set".
    ``insist``: a second signal while one is pending raises at once (a step that takes long)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, insist: bool = False):
        self.insist = insist

    def __enter__(self):
        self.pending, self.saved = None, {}
        if threading.current_thread() is threading.main_thread():
            self.saved = {s: signal.signal(s, self._note) for s in self.SIGNALS}
        return self

    def _note(self, signum, frame):
        if self.insist and self.pending is not None:
            raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}, twice")
        self.pending = signum

    def check(self) -> None:
        if self.pending is not None:
            raise KeyboardInterrupt(f"signal {signal.Signals(self.pending).name}")

    def __exit__(self, *exc):
        for s, handler in self.saved.items():
            signal.signal(s, handler)


class EnergyGuard:
    """The total energy's drift from its first value, max_t :func:`expansion.core.diagnostics.drift`
    (|E(t) - E0| / |E0|, the absolute change where E0 = 0; a non-finite E makes it infinite); with
    ``max_drift``, :meth:`update` says why the run must stop once it is exceeded."""

    def __init__(self, max_drift: float | None = None):
        self.max_drift = max_drift
        self.E0, self.drift = None, 0.0

    def restore(self, E0, drift) -> None:
        self.E0, self.drift = E0, drift

    def update(self, E: float) -> str | None:
        self.E0 = E if self.E0 is None else self.E0
        drift = dg.drift(E, self.E0) if math.isfinite(E) else math.inf
        self.drift = max(self.drift, drift) if math.isfinite(drift) else math.inf
        if self.max_drift is not None and (not math.isfinite(drift) or drift > self.max_drift):
            return f"energy drift {drift:.3g} exceeds {self.max_drift:g}"
        return None


class CheckpointClock:
    """Checkpoints every ``every`` time units (None: never), the first after time ``t``."""

    def __init__(self, every: float | None, t: float = 0.0):
        self.every = every
        self.next = (math.floor(t / every * (1 + TOL)) + 1) * every if every else math.inf

    def due(self, t: float) -> bool:
        return t >= self.next * (1 - TOL)

    def advance(self) -> None:
        self.next += self.every


def same_time(a: float, b: float) -> bool:
    """Whether ``a`` and ``b`` are the same time (within TOL of the larger of 1 and ``b``)."""
    return abs(a - b) <= TOL * max(1.0, abs(b))


def scheduled(taus, L: float, t_end: float, dt: float | None = None) -> list[float]:
    """The times ``x * L`` of the fractions ``taus`` of the traversal time that fall within the run
    (up to ``t_end``, to TOL), sorted; with ``dt``, each on the driver's clock (the nearest multiple
    of ``dt``: a LAMMPS run stands still only between steps). Every scheduled time (snapshots,
    fields) comes from here."""
    times = [x * L for x in taus if x * L <= t_end * (1 + TOL)]
    return sorted({round(t / dt) * dt for t in times} if dt else set(times))


def stamp(t: float) -> float:
    """A sample's or snapshot's time as recorded (12 digits: the same time from any clock)."""
    return float(f"{t:.12g}")


class Controller:
    """One run of ``scene`` in the box ``L`` through a driver (module docstring).

    ``every``: time between samples (default the scene's; None: after every step); ``t_end``: the
    last sample's time (default the scene's end; a stepping driver passes its last step's time);
    ``snapshot_times``: when to keep positions (default the scene's, on the driver's clock);
    ``keep_ends``: also keep them at the start and the end (a mesh picture); ``max_drift``: the energy
    guard's bound (None: recorded, never a stop); ``k_every``: K's cadence in samples (Thinning).
    """

    def __init__(self, scene, L: float, *, every=..., t_end: float | None = None, snapshot_times=None,
                 field_times=None, keep_ends: bool = False, max_drift: float | None = None, k_every: int = 1,
                 checkpoint=None, progress=None):
        self.scene, self.L, self.progress, self.checkpoint = scene, L, progress, checkpoint
        self.every = scene.sample_interval(L) if every is ... else every
        self.t_end = scene.end_time(L) if t_end is None else t_end
        if snapshot_times is None:
            snapshot_times = scheduled(scene.snapshots_tau, L, self.t_end)
        self.snap_times, self.keep_ends = sorted(snapshot_times), keep_ends
        if field_times is None:
            field_times = scheduled(scene.fields_tau, L, self.t_end)
        self.field_times = sorted(field_times)
        self.fields: dict[float, dict] = {}
        self.guard = EnergyGuard(max_drift)
        self.k_every = k_every
        self.thin = None
        self.snaps: dict[float, np.ndarray] = {}
        self.k = 0                   # samples taken after the first
        self.seen = None             # the time of the last sample
        self.why = None              # why the run went unstable
        self.done = False            # the stop rule is satisfied
        self.checkpoint_due = False
        self.fresh_k = False         # the last sample evaluated K
        self.seconds = 0.0           # in the driver's observers
        self.ck = CheckpointClock(None)

    # -- the schedule -------------------------------------------------------------------------
    def next_sample(self) -> float:
        return self.t_end if self.every is None else min((self.k + 1) * self.every, self.t_end)

    def next_break(self, t: float, samples_inside: bool) -> float:
        """Where the driver must stand still next: the next snapshot or the end, and, for a driver
        that does not sample inside its advance, the next sample."""
        later = [ts for ts in self.snap_times + self.field_times if ts > t * (1 + TOL)]
        return min([self.t_end if samples_inside else self.next_sample()] + later)

    def due(self, t: float) -> bool:
        if t == self.seen:
            return False
        return self.every is None or t >= self.next_sample() * (1 - TOL)

    # -- what happens at a sample --------------------------------------------------------------
    def at(self, t: float) -> bool:
        """A sample at time ``t`` if one is due: the wanted quantities, the guard, the checkpoint's
        and the stop rule's verdicts. Returns whether the driver must stand still now."""
        if self.due(t):
            if self.seen is not None:
                self.k += 1
            self.seen = t
            self.why = self._sample(t)
            if self.why is None:
                self.checkpoint_due = self.ck.due(t)
                if self.progress is not None:
                    self.progress(t, self.scene.progress_total(self.L, t))
                self.done = self._min_confirmed()
        return self.why is not None or self.done or self.checkpoint_due

    def _sample(self, t: float) -> str | None:
        t0 = time.perf_counter()
        try:
            coarse = self.thin.next_is_coarse()
            self.fresh_k = coarse and "K" in self.wanted
            values, E, held = self.driver.observe(self.wanted, not coarse)
            self.thin.add({"t": stamp(t), **values}, held)
        except NonFinite as exc:
            return str(exc)
        finally:
            self.seconds += time.perf_counter() - t0
        return self.guard.update(E)

    def _min_confirmed(self) -> bool:
        """The stop rule ``first-min``: the samples so far confirm K's first minimum (looked at only
        when K is new)."""
        if self.scene.stop != "first-min" or not self.fresh_k:
            return False
        known = self.thin.known()
        return dg.first_extrema([r["t"] for r in known], [r["K"] for r in known], self.scene.rise)["min_confirmed"]

    def pause(self, t: float) -> None:
        """The driver stands still at ``t``: the snapshot, the sample and the checkpoint due there."""
        if any(same_time(t, ts) for ts in self.snap_times):
            self.snaps[stamp(t)] = self.driver.snapshot()
        if any(same_time(t, ts) for ts in self.field_times):
            got = self.driver.fields()
            if got is not None:
                self.fields[stamp(t)] = got
        self.at(t)
        if self.checkpoint_due and self.why is None:
            state, loop, write_restart = self.driver.checkpoint_state()
            loop = dict(loop, t=t, k=self.k, seen=self.seen, E0=self.guard.E0, drift=self.guard.drift,
                        thinning=self.thin.state())
            self.checkpoint.save(state, loop, self.columns(), self.snaps, write_restart=write_restart)
            self.checkpoint_due = False
            self.ck.advance()

    # -- the run --------------------------------------------------------------------------------
    def run(self, driver) -> Record:
        """Advance ``driver`` through the scene; the Record of what it asked for."""
        self.driver, start = driver, time.perf_counter()
        self.wanted = [q for q in self.scene.quantities if q in driver.offers]
        self.thin = Thinning(self.k_every if "K" in self.wanted else 1, driver.k_of)
        resumed = driver.start()
        if resumed is None:
            if self.keep_ends or 0.0 in self.snap_times:
                self.snaps[0.0] = driver.snapshot()
            self.seen, self.why = driver.t, self._sample(driver.t)
        else:
            self._restore(*resumed)
        self.ck = CheckpointClock(self.scene.checkpoint_every if self.checkpoint is not None else None, driver.t)
        while self.why is None and not self.done and driver.t < self.t_end * (1 - TOL):
            why = driver.advance_to(self.next_break(driver.t, driver.samples_inside), self.at)
            if why is not None:
                self.why = why
                break
            self.pause(driver.t)
        if self.keep_ends:
            self.snaps[stamp(driver.t)] = driver.snapshot()
        t0 = time.perf_counter()
        self.thin.flush()
        self.seconds += time.perf_counter() - t0
        status, message = "ok", ""
        if self.why is not None:
            status = "unstable"
            message = f"stopped at t = {driver.t:.6g}" + (f" {self.why}" if self.why.startswith("(") else f": {self.why}")
        meta = dict(status=status, message=message, t_end=driver.t, loop_s=time.perf_counter() - start,
                    sample_s=self.seconds, E0=self.guard.E0, energy_drift=self.guard.drift,
                    samples_taken=self.thin.count, samples_kept=len(self.thin.rows), **driver.meta())
        return Record(self.columns(), meta, self.snaps, self.fields)

    def columns(self) -> dict:
        """The kept samples' columns, in the order the observers gave them."""
        rows = self.thin.rows
        names = list(dict.fromkeys(k for r in rows for k in r)) or ["t"] + [c for q in self.wanted for c in COLUMNS[q]]
        return {k: np.asarray([r.get(k, math.nan) for r in rows], dtype=float) for k in names}

    def _restore(self, loop: dict, cols: dict, snaps: dict) -> None:
        """Continue a checkpoint's history: its kept samples, the held ones, the guard, the clock."""
        if not {"k", "seen", "thinning"} <= set(loop):
            raise InputError("the checkpoint was written by an older version of expansion; run without --resume")
        keys = list(cols)
        rows = [{k: float(cols[k][i]) for k in keys} for i in range(min((len(cols[k]) for k in keys), default=0))]
        self.thin.restore(rows, loop["thinning"])
        self.snaps.update(snaps)
        self.guard.restore(loop["E0"], loop["drift"])
        self.k, self.seen = loop["k"], loop["seen"]
