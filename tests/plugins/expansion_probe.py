"""A probe plugin for the method interface's tests: each Method here breaks or strains one promise
of docs/writing-a-method.md (tests/test_plugin_contract.py installs them as entry points).

All are the worked Rusanov solver (examples/plugins/rusanov) with one thing changed:

* ``PROBE``: counts every call of its observers and of ``energy`` (they must come at sample times only);
* ``LEAKY``: loses a thousandth of its total energy at every step (the drift guard must stop it);
* ``OBJECT``: keeps its state in a dataclass (a checkpoint must store it and a resume continue it);
* ``UNPICKLABLE``: a state that holds a lambda (refused at the first checkpoint, in one line);
* ``BROKEN``: raises ZeroDivisionError at its fifth step (reported as this plugin's, its rows failed);
* ``MISNAMED``: its mass observer names its column ``M`` (an error listing the known columns);
* ``ZERO``: reports its energy relative to the start, so E0 = 0 (the guard must not divide by it).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np
from expansion_rusanov import Params, RusanovSolver

from expansion.methods.plugin import grid_method

CALLS = Counter()   # ('observer', quantity) or ('member', name) -> calls, for the tests to read


class Probe(RusanovSolver):
    def __init__(self, problem, params):
        super().__init__(problem, params)
        self.observers = {q: self._counted(q, f) for q, f in self.observers.items()}

    def _counted(self, q, f):
        def observe(U):
            CALLS["observer", q] += 1
            return f(U)
        return observe

    def energy(self, U):
        CALLS["member", "energy"] += 1
        return super().energy(U)

    def advance(self, U, dt):
        CALLS["member", "advance"] += 1
        return super().advance(U, dt)


class Leaky(RusanovSolver):
    def advance(self, U, dt):
        U, n = super().advance(U, dt)
        U = U.copy()
        U[3] *= 1.0 - 1e-3          # heat lost through a wall the box does not have
        return U, n


@dataclass
class State:
    U: np.ndarray
    steps: int = 0


class Object:
    """The Rusanov solver behind a dataclass state (composition: its observers take arrays)."""

    def __init__(self, problem, params):
        self.inner = RusanovSolver(problem, params)
        self.observers = {q: (lambda s, f=f: f(s.U)) for q, f in self.inner.observers.items()}

    def init(self):
        return State(self.inner.init())

    def max_dt(self, s):
        return self.inner.max_dt(s.U)

    def advance(self, s, dt):
        U, n = self.inner.advance(s.U, dt)
        return type(s)(**dict(vars(s), U=U, steps=s.steps + 1)), n

    def check(self, s):
        return self.inner.check(s.U)

    def energy(self, s):
        return self.inner.energy(s.U)


@dataclass
class Unpicklable(State):
    hook: object = None


class Unpickled(Object):
    def init(self):
        return Unpicklable(self.inner.init(), hook=lambda: None)


class Broken(RusanovSolver):
    steps = 0

    def advance(self, U, dt):
        self.steps += 1
        left = 5 - self.steps
        return super().advance(U, dt * (left / left))   # ZeroDivisionError at the fifth step


class Misnamed(RusanovSolver):
    def __init__(self, problem, params):
        super().__init__(problem, params)
        self.observers["mass"] = lambda U: dict(M=float(U[0].sum()))


class Zero(RusanovSolver):
    def init(self):
        U = super().init()
        self.E_start = float(U[3].sum())
        return U

    def energy(self, U):
        return float(U[3].sum()) - self.E_start     # 0 at t = 0


PROBE = grid_method("probe", "Probe", Params, Probe, "counts its observers' calls")
LEAKY = grid_method("leaky", "Leaky", Params, Leaky, "loses energy at every step")
OBJECT = grid_method("object", "Object", Params, Object, "a dataclass state")
UNPICKLABLE = grid_method("unpicklable", "Unpicklable", Params, Unpickled, "a state pickle cannot store")
BROKEN = grid_method("broken", "Broken", Params, Broken, "raises at its fifth step")
MISNAMED = grid_method("misnamed", "Misnamed", Params, Misnamed, "a mass column named M")
ZERO = grid_method("zero", "Zero", Params, Zero, "energy relative to the start: E0 = 0")
