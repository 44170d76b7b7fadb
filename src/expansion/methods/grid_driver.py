"""The driver of the grid methods: a solver stepped with its own stable dt, for the one loop
(:class:`expansion.methods.controller.Controller`).

A solver supplies ``init() -> state``, ``max_dt(state)``, ``advance(state, dt) -> (state,
evaluations)`` (or, a code that owns its loop, ``advance_to(state, t_from, t_to) -> (state, steps,
evaluations)`` instead of the two), ``check(state) -> None | str`` (why the state is no longer physical),
``energy(state)`` (the total, for the drift guard), ``observers`` (quantity name -> ``f(state) ->
dict of columns``: only those the scene lists are called) and optionally ``snapshot(state) ->
array``. The driver steps with the solver's stable dt, shortened to land exactly on each time the
controller names (a sample, a snapshot, the end), or one step at a time for a scene that samples
after every step; the controller does the rest.
"""
from __future__ import annotations

import math

import numpy as np

from expansion.core.record import Record
from expansion.methods.controller import Controller, TOL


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


class GridDriver:
    """A grid solver under the controller (see the module docstring)."""

    samples_inside = False

    def __init__(self, solver, checkpoint, every_step: bool, max_steps: int):
        self.solver, self.checkpoint, self.every_step, self.max_steps = solver, checkpoint, every_step, max_steps
        self.offers = solver.observers
        self.t, self.steps, self.evals, self.dts = 0.0, 0, 0, []
        self.state = None

    def start(self):
        saved = self.checkpoint.load() if self.checkpoint is not None else None
        if saved is None:
            self.state = self.solver.init()
            return None
        self.state, loop, cols, snaps = saved
        self.t, self.steps, self.evals, self.dts = loop["t"], loop["steps"], loop["evals"], loop["dts"]
        return loop, cols, snaps

    def advance_to(self, t_next: float, at=None) -> str | None:
        """Step with the stable dt, shortened to land on t_next (or one step, ``every_step``); a
        solver that owns its loop (``advance_to``) is asked to go to t_next itself. Returns None, or
        the reason the run went unstable."""
        solver = self.solver
        if hasattr(solver, "advance_to"):
            t0 = self.t
            self.state, steps, n_eval = solver.advance_to(self.state, t0, t_next)
            self.t, self.steps, self.evals = t_next, self.steps + steps, self.evals + n_eval
            self.dts += [(t_next - t0) / max(steps, 1)] * steps
            return self._verdict()
        while self.t < t_next * (1 - TOL):
            dt = solver.max_dt(self.state)
            if not (math.isfinite(dt) and dt > 0):
                return f"no stable time step (dt = {dt:g})"
            dt = min(dt, t_next - self.t)
            self.state, n_eval = solver.advance(self.state, dt)
            self.t += dt
            self.steps += 1
            self.evals += n_eval
            self.dts.append(dt)
            why = self._verdict()
            if why is not None or self.every_step:
                return why
        return None

    def _verdict(self) -> str | None:
        """Why the run must stop after this step (the solver's check, or the step cap), or None."""
        why = self.solver.check(self.state)
        if why is None and self.steps >= self.max_steps:
            why = f"{self.max_steps} steps"
        return None if why is None else f"(step {self.steps}): {why}"

    def observe(self, wanted, hold=False):
        values = {}
        for q in wanted:
            values.update(self.solver.observers[q](self.state))
        return values, self.solver.energy(self.state), None

    def k_of(self, held):
        raise AssertionError("a grid run evaluates K at every sample")

    def snapshot(self):
        return np.array(self.solver.snapshot(self.state))

    def checkpoint_state(self):
        return self.state, dict(steps=self.steps, evals=self.evals, dts=self.dts), None

    def meta(self) -> dict:
        dts = self.dts
        return dict(steps=self.steps, evaluations=self.evals, dt=float(np.median(dts)) if dts else None,
                    dt_min=float(min(dts)) if dts else None, threads=1)


def run_grid(solver, scene, L: float, progress=None, max_steps: int = 50_000_000, checkpoint=None) -> Record:
    """Advance ``solver`` through ``scene``. With a ``checkpoint``
    (:class:`expansion.core.checkpoint.Checkpoint`), the run resumes from it if one is there and
    saves one every ``scene.checkpoint_every``."""
    snapshots = hasattr(solver, "snapshot")
    ctl = Controller(scene, L, snapshot_times=None if snapshots else (), keep_ends=snapshots and "mesh" in scene.images,
                     checkpoint=checkpoint, progress=progress)
    return ctl.run(GridDriver(solver, checkpoint, scene.sample_interval(L) is None, max_steps))
