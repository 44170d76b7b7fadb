"""The public interface for a method of your own: a solver class becomes a Method (grid_method,
particle_method).

A plugin package registers its Method under the entry-point group ``expansion.methods``
(``docs/writing-a-method.md`` walks through one, ``examples/plugins/rusanov/`` is a complete one).
The smallest method is a frozen ``Params`` dataclass and a solver class::

    @dataclass(frozen=True)
    class Params:
        cfl: float = option(0.5, "fraction of the stable step", low=0.0, low_open=True)

    class Solver:
        def __init__(self, problem, params): ...        # the Problem: problem.n, box("grid"), density(x, y, L)
        def init(self): return state                      # any object the other methods understand
        def max_dt(self, state) -> float: ...             # the stable step
        def advance(self, state, dt): return state, 1     # the new state and the right-hand sides evaluated
        # or, for a code that owns its loop, instead of max_dt and advance:
        # def advance_to(self, state, t_from, t_to): return state, steps, evaluations
        def check(self, state): return None               # or why the state is no longer physical
        def energy(self, state) -> float: ...             # the total energy (the drift guard)
        observers = {"K": ..., "energy": ...}             # quantity -> f(state) -> {column: value}

    METHOD = grid_method("mine", "Mine", Params, Solver, "what it is")

The package's loop does the rest: the sample schedule, the stop rule, the energy and finiteness
guard, checkpoints, progress, provenance, results folders and reuse; ``expansion run mine``,
``table1``-style comparisons and ``--compare`` then work as for a built-in method. The observer
``K`` is required (the quantity every scene records); ``energy`` (columns ``U``, ``E``),
``momentum`` (``px``, ``py``) and ``mass`` are the others a scene asks for.
"""
from __future__ import annotations

import dataclasses
import math

from expansion.methods import Method
from expansion.methods.grid_driver import run_grid


def grid_method(name: str, label: str, Params: type, Solver: type, summary: str, **declared) -> Method:
    """A Method whose runs go through the package's loop with ``Solver(problem, params)`` on the
    unit grid L = n (see the module docstring); ``declared``: further Method fields (``identity``,
    ``memory_bytes``, ``libraries``)."""
    return _method(name, label, "grid", Params, Solver, summary, **declared)


def particle_method(name: str, label: str, Params: type, Solver: type, summary: str, **declared) -> Method:
    """The same for a particle method: N = n^2 unit masses in the box L = problem.box("particles"),
    K the particles' hydrodynamic K (:func:`expansion.core.diagnostics.hydrodynamic_ke_particles`)."""
    return _method(name, label, "particles", Params, Solver, summary, **declared)


def _method(name, label, layout, Params, Solver, summary, **declared) -> Method:
    if not dataclasses.is_dataclass(Params):
        raise TypeError(f"Params of {name!r} must be a frozen dataclass")

    def run(problem, scene, params, workdir=None, progress=None, checkpoint=None):
        solver = Solver(problem, params)
        stepping = ("advance_to",) if hasattr(solver, "advance_to") else ("max_dt", "advance")
        missing = [a for a in ("init", *stepping, "check", "energy", "observers") if not hasattr(solver, a)]
        if missing or "K" not in solver.observers:
            raise TypeError(f"the solver of {name!r} lacks {', '.join(missing) or 'the K observer'}")
        return run_grid(_Guarded(solver), scene, problem.box(layout), progress=progress, checkpoint=checkpoint)

    return Method(name, label, layout, Params, run, summary, **declared)


class _Guarded:
    """A user's solver, with the guard that its state stays finite: a NaN or inf in the total energy
    or in K ends the run as unstable, at its time and with the history so far, as for a built-in
    method."""

    def __init__(self, solver):
        self._s = solver
        self.observers = solver.observers
        if hasattr(solver, "snapshot"):
            self.snapshot = solver.snapshot
        if hasattr(solver, "advance_to"):
            self.advance_to = solver.advance_to

    def init(self):
        return self._s.init()

    def max_dt(self, state):
        return self._s.max_dt(state)

    def advance(self, state, dt):
        return self._s.advance(state, dt)

    def check(self, state):
        why = self._s.check(state)
        if why is None and not math.isfinite(float(self._s.energy(state))):
            why = "non-finite total energy"
        if why is None and not math.isfinite(float(self._s.observers["K"](state)["K"])):
            why = "non-finite K"
        return why

    def energy(self, state):
        return self._s.energy(state)
