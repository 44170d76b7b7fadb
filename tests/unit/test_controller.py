"""The one loop (methods/controller.py) with toy drivers: both kinds of driver get the same
schedule, history, snapshots, stop and guard from it."""
import math

import numpy as np
import pytest

from expansion.core.scene import Scene
from expansion.methods.controller import Controller, NonFinite

L = 10.0
DT = 0.01


T0 = 0.13    # the extrema off the sample times, so that no two samples tie


def K_of(t):
    return 2.0 - math.cos(2 * math.pi * (t - T0) / L)    # first maximum at L/2 + T0, first minimum at L + T0


class Toy:
    """A state that is its own time; K(t) known; E constant unless ``blow_up`` is passed."""

    offers = {"K": None, "energy": None}

    def __init__(self, blow_up=math.inf):
        self.t, self.blow_up, self.n_steps = 0.0, blow_up, 0

    def start(self):
        return None

    def observe(self, wanted, hold=False):
        if self.t > self.blow_up:
            raise NonFinite("non-finite velocities")
        values = {}
        if "K" in wanted and not hold:
            values["K"] = K_of(self.t)
        if "energy" in wanted:
            values.update(U=1.0, E=3.0)
        return values, 3.0, self.t if hold else None

    def k_of(self, held):
        return K_of(held)

    def snapshot(self):
        return np.array([[self.t, 0.0]])

    def checkpoint_state(self):
        return None, {}, None

    def meta(self):
        return dict(steps=self.n_steps)


class Stepping(Toy):
    """A grid-like driver: goes to the time the controller names."""

    samples_inside = False

    def advance_to(self, t_next, at):
        self.n_steps += 1
        self.t = t_next


class Inside(Toy):
    """A LAMMPS-like driver: fixed steps, the controller called at every step inside the run."""

    samples_inside = True

    def advance_to(self, t_next, at):
        k = round(self.t / DT)
        while k < round(t_next / DT):
            k += 1
            self.n_steps += 1
            self.t = k * DT
            if at(self.t):
                return None


def scene(**kw):
    return Scene(name="toy", sample_every_tau=0.01, quantities=("K", "energy"), snapshots_tau=(0.25, 0.5), **kw)


@pytest.mark.parametrize("k_every", [1, 4])
def test_both_kinds_of_driver_get_the_same_history_snapshots_and_stop(k_every):
    a = Controller(scene(), L, k_every=k_every).run(Stepping())
    b = Controller(scene(), L, every=10 * DT, t_end=3 * L, snapshot_times=[25 * DT * 10, 50 * DT * 10],
                   k_every=k_every).run(Inside())
    assert a.meta["status"] == b.meta["status"] == "ok"
    assert list(a.columns) == ["t", "K", "U", "E"]
    np.testing.assert_allclose(a["t"], b["t"], rtol=1e-12)
    np.testing.assert_allclose(a["K"], b["K"], rtol=1e-12)
    assert sorted(a.snapshots) == sorted(b.snapshots) == [2.5, 5.0]
    # the stop rule: K's first minimum (t = L) confirmed by a 5% rise, long before the cap 3 L
    assert L < a.meta["t_end"] < 1.5 * L
    assert a["t"][0] == 0.0 and np.all(np.diff(a["t"]) > 0)


def test_thinning_keeps_fewer_samples_with_the_same_extrema():
    full = Controller(scene(), L).run(Stepping())
    thin = Controller(scene(), L, k_every=4).run(Stepping())
    assert thin.meta["samples_kept"] < full.meta["samples_kept"]
    for t in (L / 2 + T0, L + T0):             # the samples around each extremum are kept
        i = np.argmin(abs(full["t"] - t))
        assert set(np.round(full["t"][i - 1:i + 2], 9)) <= set(np.round(thin["t"], 9))


def test_a_non_finite_state_stops_the_run_with_its_time_and_keeps_the_history():
    rec = Controller(scene(stop="t-end"), L).run(Stepping(blow_up=3.05))
    assert rec.meta["status"] == "unstable"
    assert rec.meta["message"] == "stopped at t = 3.1: non-finite velocities"
    assert rec["t"][-1] == pytest.approx(3.0) and len(rec["t"]) == 31


def test_the_energy_guard_stops_a_drifting_run():
    class Drifting(Stepping):
        def observe(self, wanted, hold=False):
            values, _, held = super().observe(wanted, hold)
            return values, 3.0 * (1 + 0.013 * self.t), held

    rec = Controller(scene(stop="t-end"), L, max_drift=0.02).run(Drifting())
    assert rec.meta["status"] == "unstable" and "energy drift" in rec.meta["message"]
    assert rec.meta["t_end"] == pytest.approx(1.6)          # the first sample past a drift of 2%
