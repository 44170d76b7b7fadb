"""The contracts of the one loop, as ``typing.Protocol`` classes: a solver (what a grid or particle
method of one's own supplies, :mod:`expansion.methods.plugin`) and a driver (what the controller,
:class:`expansion.methods.controller.Controller`, drives: ``grid_driver.GridDriver`` and
``lammps.sampling.LammpsDriver``).

A plugin's solver class is checked against :class:`SteppingSolver` or :class:`LoopOwningSolver`
when the plugin loads (:func:`missing`), and its ``observers`` when the solver is built: a missing
member is named in one line. The members, their units and the columns each observer returns are
tabled in docs/writing-a-method.md.
"""
from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from expansion.core.errors import ContractError  # noqa: F401 (the contract's error, re-exported)


@runtime_checkable
class Solver(Protocol):
    """What every solver offers, whichever way it steps.

    ``observers`` maps a scene quantity (:data:`expansion.core.scene.QUANTITIES`) to ``f(state) ->
    {column: value}``; ``K`` is required, and the columns of ``K``, ``energy``, ``momentum``,
    ``mass`` and ``entropy`` are fixed (:data:`expansion.core.scene.COLUMNS`). The loop calls an
    observer only at the scene's sample times, and only for the quantities the scene lists.
    """

    observers: dict[str, Callable[[Any], dict]]

    def init(self) -> Any:
        """The state at t = 0 (any object the other members understand; a checkpoint stores it)."""

    def check(self, state) -> str | None:
        """None, or why ``state`` is no longer physical (the run stops as unstable, history kept).
        Called after every step: keep it cheap (a NaN or sign test)."""

    def energy(self, state) -> float:
        """The total energy (kinetic + internal) in the box: the loop's drift guard, at sample times."""


@runtime_checkable
class SteppingSolver(Solver, Protocol):
    """A solver the loop steps with its own stable time step."""

    def max_dt(self, state) -> float:
        """The largest stable step from ``state`` (positive and finite, else the run stops)."""

    def advance(self, state, dt: float) -> tuple[Any, int]:
        """(the state a step dt later, the right-hand sides evaluated)."""


@runtime_checkable
class LoopOwningSolver(Solver, Protocol):
    """A solver whose code owns its time loop (an external engine)."""

    def advance_to(self, state, t_from: float, t_to: float) -> tuple[Any, int, int]:
        """(the state at t_to, steps taken, right-hand sides evaluated)."""


@runtime_checkable
class OffersSnapshots(Protocol):
    """A solver that can show where its points are (particles, mesh nodes): snapshots, mesh pictures."""

    def snapshot(self, state) -> np.ndarray:
        """The positions to keep at a snapshot time."""


@runtime_checkable
class OffersFields(Protocol):
    """A solver that offers its fields for scoring against an exact answer (:meth:`Driver.fields`)."""

    def fields(self, state) -> dict:
        """{name: (x, y, values, dA)} of rho, u, v, P at its own points."""


@runtime_checkable
class Driver(Protocol):
    """What the controller drives (one per method kind): see :mod:`expansion.methods.controller`."""

    t: float                 # the driver's time now
    samples_inside: bool     # advance_to calls the controller's ``at`` at sample times itself
    offers: dict             # quantity -> whatever computes it (only the keys are read)

    def start(self) -> None | tuple:
        """A fresh state (None), or the (loop, cols, snaps) of the checkpoint it continues."""

    def advance_to(self, t_next: float, at: Callable[[float], bool]) -> str | None:
        """Go to ``t_next`` (``at(t)`` at sample times if ``samples_inside``); why it went unstable, or None."""

    def observe(self, wanted, hold: bool = False) -> tuple[dict, float, Any]:
        """(the wanted quantities' columns, the total energy, a held state for :meth:`k_of` or None);
        with ``hold``, K is left out and the state it needs is held."""

    def k_of(self, held) -> float:
        """K of a state :meth:`observe` held."""

    def snapshot(self) -> np.ndarray:
        """The positions (particles, mesh nodes) to keep at a snapshot time."""

    def fields(self) -> dict | None:
        """{name: (x, y, values, dA)} of rho, u, v, P at the method's own points, at a field time of a
        scene with an exact answer; None if the method offers none."""

    def checkpoint_state(self) -> tuple:
        """(state, the driver's loop counters, a restart writer or None) for a checkpoint."""

    def meta(self) -> dict:
        """The driver's own counters for the Record (steps, dt, ...)."""


def members(proto: type) -> tuple[str, ...]:
    """The public members a protocol class asks for (its methods and annotated attributes, its
    bases' included), in a stable order."""
    names: dict[str, None] = {}
    for cls in reversed(proto.__mro__):
        if cls in (object, Protocol, Any) or cls.__module__ == "typing":
            continue
        for name in list(getattr(cls, "__annotations__", {})) + list(vars(cls)):
            if not name.startswith("_"):
                names[name] = None
    return tuple(names)


def missing(proto: type, obj, attributes: bool = True) -> list[str]:
    """The members of ``proto`` that ``obj`` (a class or an instance) lacks; with ``attributes``
    False, only its methods are asked for (a class sets its data attributes when it is built)."""
    wanted = members(proto)
    if not attributes:
        wanted = tuple(m for m in wanted if callable(getattr(proto, m, None)))
    return [m for m in wanted if not hasattr(obj, m)]


def solver_protocol(obj) -> type:
    """:class:`LoopOwningSolver` for a solver with ``advance_to``, else :class:`SteppingSolver`."""
    return LoopOwningSolver if hasattr(obj, "advance_to") else SteppingSolver
