"""The driver loop shared by the grid methods (PyClaw's Controller, in small).

A solver supplies ``init() -> state``, ``max_dt(state)``, ``advance(state, dt) -> (state,
evaluations)`` (or, a code that owns its loop, ``advance_to(state, t_from, t_to) -> (state, steps,
evaluations)`` instead of the two), ``check(state) -> None | str`` (why the state is no longer physical),
``energy(state)`` (the total, for the drift guard), ``observers`` (quantity name -> ``f(state) ->
dict of columns``: only those the scene lists are called) and optionally ``snapshot(state) ->
array``. The loop steps with the solver's stable dt, shortened to land exactly on each sample and
snapshot time (or, with ``scene.sample_every_tau = None``, records after every step), records only
at sample times, applies the scene's stop rule, and stops an unstable
run with the time and cause, keeping the history so far.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from expansion.core.record import Record
from expansion.methods.controller import CheckpointClock, EnergyGuard, first_min_confirmed, report_progress


class ConservedTotals:
    """Observers of a state U (4, n, n) of conserved sums (rho, m_x, m_y, E), as Euler and fv keep
    theirs: the totals each cell or node carries. A solver provides ``_K(U)``."""

    def energy(self, U) -> float:
        return float(U[3].sum())

    def _energy(self, U) -> dict:
        E = self.energy(U)
        return dict(U=E - self._K(U)["K"], E=E)

    def _momentum(self, U) -> dict:
        return dict(px=float(U[1].sum()), py=float(U[2].sum()))

    def _mass(self, U) -> dict:
        return dict(mass=float(U[0].sum()))


class _History:
    """The recorded columns and snapshots of a grid run, and the energy guard's state."""

    def __init__(self, solver, scene, L):
        self.solver, self.scene = solver, scene
        self.wanted = [q for q in scene.quantities if q in solver.observers]
        self.cols: dict[str, list] = {}
        self.snaps: dict[float, np.ndarray] = {}
        self.guard = EnergyGuard()
        keep = scene.snapshots_tau if hasattr(solver, "snapshot") else ()
        self.snap_times = sorted(x * L for x in keep if x * L <= scene.end_time(L))
        self.keep_ends = "mesh" in scene.images and hasattr(solver, "snapshot")

    def record(self, t, state):
        self.cols.setdefault("t", []).append(float(f"{t:.12g}"))
        for q in self.wanted:
            for k, v in self.solver.observers[q](state).items():
                self.cols.setdefault(k, []).append(v)
        self.guard.update(self.solver.energy(state))

    def keep(self, t, state):
        self.snaps[float(f"{t:.12g}")] = np.array(self.solver.snapshot(state))


@dataclass
class _Clock:
    """The loop's counters (what a checkpoint keeps besides the state and the history)."""

    t: float = 0.0
    steps: int = 0
    evals: int = 0
    k: int = 0                   # samples taken after t = 0
    dts: list = field(default_factory=list)


def _step_to(solver, state, clock: _Clock, t_next: float, every_step: bool, max_steps: int):
    """Advance with the stable dt, shortened to land on t_next (or one step, ``every_step``); a solver
    that owns its loop (``advance_to``) is asked to go to t_next itself. Returns (state, why): why is
    None, or the reason the run went unstable."""
    if hasattr(solver, "advance_to"):
        t0 = clock.t
        state, steps, n_eval = solver.advance_to(state, t0, t_next)
        clock.t, clock.steps, clock.evals = t_next, clock.steps + steps, clock.evals + n_eval
        clock.dts += [(t_next - t0) / max(steps, 1)] * steps
        return state, _verdict(solver, state, clock, max_steps)
    while clock.t < t_next * (1 - 1e-12):
        dt = solver.max_dt(state)
        if not (math.isfinite(dt) and dt > 0):
            return state, f"no stable time step (dt = {dt:g})"
        dt = min(dt, t_next - clock.t)
        state, n_eval = solver.advance(state, dt)
        clock.t += dt
        clock.steps += 1
        clock.evals += n_eval
        clock.dts.append(dt)
        why = _verdict(solver, state, clock, max_steps)
        if why is not None or every_step:
            return state, why
    return state, None


def _verdict(solver, state, clock: _Clock, max_steps: int) -> str | None:
    """Why the run must stop after this step (the solver's check, or the step cap), or None."""
    why = solver.check(state)
    if why is None and clock.steps >= max_steps:
        why = f"{max_steps} steps"
    return None if why is None else f"(step {clock.steps}): {why}"


def run_grid(solver, scene, L: float, progress=None, max_steps: int = 50_000_000, checkpoint=None) -> Record:
    """Advance ``solver`` through ``scene``. With a ``checkpoint``
    (:class:`expansion.core.checkpoint.Checkpoint`), the run resumes from it if one is there and
    saves one every ``scene.checkpoint_every``."""
    h = _History(solver, scene, L)
    state, clock = solver.init(), _Clock()
    t_stop, every = scene.end_time(L), scene.sample_interval(L)
    status, message = "ok", ""
    start = time.perf_counter()
    saved = checkpoint.load() if checkpoint is not None else None
    if saved is not None:
        state, loop, loaded, h.snaps = saved
        h.cols.update(loaded)
        clock = _Clock(loop["t"], loop["steps"], loop["evals"], loop["k"], loop["dts"])
        h.guard.restore(loop["E0"], loop["drift"])
    else:
        h.record(0.0, state)
        if h.keep_ends or 0.0 in h.snap_times:
            h.keep(0.0, state)
    ck = CheckpointClock(scene.checkpoint_every if checkpoint is not None else None, clock.t)
    while clock.t < t_stop * (1 - 1e-12):
        t_sample = min((clock.k + 1) * every, t_stop) if every is not None else t_stop
        t_next = min([t_sample] + [ts for ts in h.snap_times if ts > clock.t * (1 + 1e-12)])
        if t_next >= t_sample * (1 - 1e-12):
            clock.k += 1
        state, why = _step_to(solver, state, clock, t_next, every is None, max_steps)
        if why is not None:
            status, message = "unstable", f"stopped at t = {clock.t:.6g} {why}" if why.startswith("(") \
                else f"stopped at t = {clock.t:.6g}: {why}"
            break
        if every is None:
            t_sample = clock.t     # a sample after every step
        if any(abs(clock.t - ts) <= 1e-9 * max(1.0, ts) for ts in h.snap_times):
            h.keep(clock.t, state)
        if clock.t < t_sample * (1 - 1e-12):
            continue  # a snapshot time between samples
        h.record(clock.t, state)
        if ck.due(clock.t):
            checkpoint.save(state, dict(t=clock.t, steps=clock.steps, evals=clock.evals, k=clock.k, dts=clock.dts,
                                        E0=h.guard.E0, drift=h.guard.drift), h.cols, h.snaps)
            ck.advance()
        report_progress(progress, scene, L, clock.t)
        if first_min_confirmed(scene, h.cols["t"], h.cols["K"]):
            break
    if h.keep_ends:
        h.keep(clock.t, state)
    columns = {name: np.asarray(v, dtype=float) for name, v in h.cols.items()}
    dts = clock.dts
    meta = dict(status=status, message=message, steps=clock.steps, evaluations=clock.evals, t_end=clock.t,
                dt=float(np.median(dts)) if dts else None, dt_min=float(min(dts)) if dts else None,
                loop_s=time.perf_counter() - start, threads=1, E0=h.guard.E0, energy_drift=h.guard.drift)
    return Record(columns, meta, h.snaps)
