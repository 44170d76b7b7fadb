"""What every method's loop decides the same way: the energy guard, the stop rule, when a checkpoint
is due, and progress.

The two loops (``grid_driver.run_grid``, which steps a solver with its own stable dt, and
``lammps.sampling.run_lammps_method``, where LAMMPS owns the steps and calls back at sample steps)
differ in how they advance and sample; these decisions they share, so a rule changes in one place.
"""
from __future__ import annotations

import math

from expansion.core import diagnostics as dg


class EnergyGuard:
    """The total energy's drift from its first value, max_t |E(t) - E0| / |E0| (a non-finite E makes
    it infinite); with ``max_drift``, :meth:`update` says why the run must stop once it is exceeded."""

    def __init__(self, max_drift: float | None = None):
        self.max_drift = max_drift
        self.E0, self.drift = None, 0.0

    def restore(self, E0, drift) -> None:
        self.E0, self.drift = E0, drift

    def update(self, E: float) -> str | None:
        self.E0 = E if self.E0 is None else self.E0
        drift = abs(E - self.E0) / abs(self.E0)
        self.drift = max(self.drift, drift) if math.isfinite(drift) else math.inf
        if self.max_drift is not None and (not math.isfinite(drift) or drift > self.max_drift):
            return f"energy drift {drift:.3g} exceeds {self.max_drift:g}"
        return None


class CheckpointClock:
    """Checkpoints every ``every`` time units (None: never), the first after time ``t``."""

    def __init__(self, every: float | None, t: float = 0.0):
        self.every = every
        self.next = (math.floor(t / every + 1e-9) + 1) * every if every else math.inf

    def due(self, t: float) -> bool:
        return t >= self.next * (1 - 1e-12)

    def advance(self) -> None:
        self.next += self.every


def first_min_confirmed(scene, t, K) -> bool:
    """The scene's stop rule ``first-min``: the samples (t, K) confirm K's first minimum."""
    return scene.stop == "first-min" and dg.first_extrema(t, K, scene.rise)["min_confirmed"]


def report_progress(progress, scene, L: float, t: float) -> None:
    """``progress(t, expected stop)`` if the caller asked for progress."""
    if progress is not None:
        progress(t, scene.progress_total(L, t))
