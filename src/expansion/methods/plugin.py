"""The public interface for a method of your own: a solver class becomes a Method (grid_method,
particle_method).

A plugin package registers its Method under the entry-point group ``expansion.methods``
(``docs/writing-a-method.md`` walks through one and tables every member and column with its units,
``examples/plugins/rusanov/`` is a complete one). The smallest method is a frozen ``Params``
dataclass and a solver class::

    @dataclass(frozen=True)
    class Params:
        cfl: float = option(0.5, "fraction of the stable step", low=0.0, low_open=True)

    class Solver:
        def __init__(self, problem, params): ...        # the Problem and your Params
        def init(self): return state                      # any picklable object
        def max_dt(self, state) -> float: ...             # the stable step
        def advance(self, state, dt): return state, 1     # the new state and the right-hand sides evaluated
        # or, for a code that owns its loop, instead of max_dt and advance:
        # def advance_to(self, state, t_from, t_to): return state, steps, evaluations
        def check(self, state): return None               # or why the state is no longer physical
        def energy(self, state) -> float: ...             # the total energy (the drift guard)
        observers = {"K": ..., "energy": ...}             # quantity -> f(state) -> {column: value}

    METHOD = grid_method("mine", "Mine", Params, Solver, "what it is")

The contract is :class:`expansion.methods.protocols.SteppingSolver` (or ``LoopOwningSolver``): the
class is checked when the plugin loads, its ``observers`` when it is built, and a missing member is
named in one line. The package's loop does the rest: the sample schedule, the stop rule, the
energy-drift and finiteness guard, checkpoints, progress, provenance, results folders and reuse.
"""
from __future__ import annotations

import dataclasses

from expansion.methods import protocols
from expansion.methods.grid_driver import check_observers, run_grid
from expansion.methods.method import Method


def grid_method(name: str, label: str, Params: type, Solver: type, summary: str, **declared) -> Method:
    """A Method whose runs go through the package's loop with ``Solver(problem, params)`` on the
    unit grid L = n (see the module docstring); ``declared``: further Method fields (``identity``,
    ``memory_bytes``, ``libraries``, ``cost``)."""
    return _method(name, label, "grid", Params, Solver, summary, **declared)


def particle_method(name: str, label: str, Params: type, Solver: type, summary: str, **declared) -> Method:
    """The same for a particle method: N = n^2 unit masses in the box L = problem.box("particles"),
    K the particles' hydrodynamic K (:func:`expansion.core.diagnostics.hydrodynamic_ke_particles`)."""
    return _method(name, label, "particles", Params, Solver, summary, **declared)


def _method(name, label, layout, Params, Solver, summary, **declared) -> Method:
    if not (dataclasses.is_dataclass(Params) and isinstance(Params, type)):
        raise TypeError(f"Params of {name!r} must be a frozen dataclass")
    lacking = protocols.missing(protocols.solver_protocol(Solver), Solver, attributes=False)
    if lacking:
        raise TypeError(f"the solver class {Solver.__name__} of {name!r} lacks {', '.join(lacking)} "
                        "(docs/writing-a-method.md tables the members)")

    def run(problem, scene, params, workdir=None, progress=None, checkpoint=None):
        solver = Solver(problem, params)
        check_observers(solver)
        return run_grid(solver, scene, problem.box(layout), progress=progress, checkpoint=checkpoint)

    return Method(name, label, layout, Params, run, summary, **declared)
