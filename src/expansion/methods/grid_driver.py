"""The driver of the grid methods: a solver stepped with its own stable dt, for the one loop
(:class:`expansion.methods.controller.Controller`).

A solver is a :class:`expansion.methods.protocols.SteppingSolver` (``init``, ``max_dt``,
``advance``, ``check``, ``energy``, ``observers``) or a ``LoopOwningSolver`` (``advance_to``
instead of ``max_dt`` and ``advance``), optionally with ``snapshot(state) -> array``. The driver
steps with the solver's stable dt, shortened to land exactly on each time the controller names (a
sample, a snapshot, the end), or one step at a time for a scene that samples after every step, and
asks the solver's ``check`` after every step. The observers and ``energy`` are called only at
sample times and only for the quantities the scene lists: a non-finite value there stops the run
as unstable (the finiteness guard), a column of the wrong name is a :class:`ContractError`.
"""
from __future__ import annotations

import copy
import math

import numpy as np

from expansion.core.record import Record
from expansion.core.scene import COLUMNS, FIXED_COLUMNS, QUANTITIES
from expansion.methods.controller import Controller, DeferredInterrupt, NonFinite, TOL
from expansion.core.errors import ContractError
from expansion.methods.protocols import LoopOwningSolver, OffersFields, OffersSnapshots, solver_protocol


def check_observers(solver) -> None:
    """The solver's ``observers``: a dict of known quantities, ``K`` among them; ContractError otherwise."""
    obs = getattr(solver, "observers", None)
    if not isinstance(obs, dict):
        raise ContractError(f"{type(solver).__name__} has no observers dict (quantity -> f(state) -> columns)")
    unknown = sorted(set(obs) - set(QUANTITIES))
    if unknown:
        raise ContractError(f"{type(solver).__name__}.observers has no quantity {', '.join(map(repr, unknown))}; "
                            f"the quantities are {', '.join(QUANTITIES)}")
    if "K" not in obs:
        raise ContractError(f"{type(solver).__name__}.observers lacks K, the quantity every scene records")


def checked_columns(q: str, values: dict) -> dict:
    """An observer's columns for quantity ``q``, as floats. For a quantity of fixed columns
    (:data:`expansion.core.scene.FIXED_COLUMNS`): ContractError if they are not its own, NonFinite
    for a NaN or inf (the finiteness guard). A method's own checks (``health``, ``dissipation``) may
    be infinite (a re-entrant corner's condition number)."""
    if not isinstance(values, dict):
        raise ContractError(f"the {q} observer returned a {type(values).__name__}, not a dict of columns")
    fixed = q in FIXED_COLUMNS
    if fixed and set(values) != set(COLUMNS[q]):
        raise ContractError(f"the {q} observer returned the columns {', '.join(map(repr, values)) or 'none'}; "
                            f"{q} has the columns {', '.join(map(repr, COLUMNS[q]))}")
    out = {k: float(v) for k, v in values.items()}
    bad = [k for k, v in out.items() if fixed and not math.isfinite(v)]
    if bad:
        raise NonFinite(f"non-finite {bad[0]}")
    return out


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

    def __init__(self, solver, checkpoint, every_step: bool, max_steps: int, interrupt=None):
        self.solver, self.checkpoint, self.every_step, self.max_steps = solver, checkpoint, every_step, max_steps
        self.interrupt = interrupt    # a DeferredInterrupt: Ctrl-C and SIGTERM act between two steps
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
        if "tallies" in loop:
            self.solver.tallies.update(loop["tallies"])
        return loop, cols, snaps

    def advance_to(self, t_next: float, at=None) -> str | None:
        """Step with the stable dt, shortened to land on t_next (or one step, ``every_step``); a
        solver that owns its loop (``advance_to``) is asked to go to t_next itself. Returns None, or
        the reason the run went unstable."""
        solver = self.solver
        if solver_protocol(solver) is LoopOwningSolver:
            t0 = self.t
            self.state, steps, n_eval = solver.advance_to(self.state, t0, t_next)
            self.t, self.steps, self.evals = t_next, self.steps + steps, self.evals + n_eval
            self.dts += [(t_next - t0) / max(steps, 1)] * steps
            if self.interrupt is not None:
                self.interrupt.check()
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
            if self.interrupt is not None:
                self.interrupt.check()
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
        """The wanted quantities' columns and the total energy now; with ``hold``, K is left out and
        a copy of the state is held for :meth:`k_of` (a scene with ``k_every`` > 1)."""
        values = {}
        for q in wanted:
            if q != "K" or not hold:
                values.update(checked_columns(q, self.solver.observers[q](self.state)))
        E = float(self.solver.energy(self.state))
        if not math.isfinite(E):
            raise NonFinite("non-finite total energy")
        return values, E, copy.deepcopy(self.state) if hold and "K" in wanted else None

    def k_of(self, held):
        return checked_columns("K", self.solver.observers["K"](held))["K"]

    def snapshot(self):
        return np.array(self.solver.snapshot(self.state))

    def fields(self):
        """The solver's ``fields(state)`` (optional: None if it has none)."""
        return self.solver.fields(self.state) if isinstance(self.solver, OffersFields) else None

    def checkpoint_state(self):
        """The state and the loop's counters, and a solver's running ``tallies`` (a dict of numbers it
        keeps beside the state, such as Euler's floors' accounts), if it has them."""
        loop = dict(steps=self.steps, evals=self.evals, dts=self.dts)
        if isinstance(getattr(self.solver, "tallies", None), dict):
            loop["tallies"] = dict(self.solver.tallies)
        return self.state, loop, None

    def meta(self) -> dict:
        dts = self.dts
        return dict(steps=self.steps, evaluations=self.evals, dt=float(np.median(dts)) if dts else None,
                    dt_min=float(min(dts)) if dts else None, threads=1)


def run_grid(solver, scene, L: float, progress=None, max_steps: int = 50_000_000, checkpoint=None) -> Record:
    """Advance ``solver`` through ``scene``, the energy guarded by ``scene.max_drift``, K taken at
    every sample. With a ``checkpoint`` (:class:`expansion.core.checkpoint.Checkpoint`), the run
    resumes from it if one is there and saves one every ``scene.checkpoint_every``."""
    snapshots = isinstance(solver, OffersSnapshots)
    ctl = Controller(scene, L, snapshot_times=None if snapshots else (), keep_ends=snapshots and "mesh" in scene.images,
                     max_drift=scene.max_drift, checkpoint=checkpoint, progress=progress)
    with DeferredInterrupt(insist=True) as interrupt:
        return ctl.run(GridDriver(solver, checkpoint, scene.sample_interval(L) is None, max_steps, interrupt))
