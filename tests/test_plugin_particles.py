"""A particle method of a user's own (particle_method): the loop, the box and the mass of particles;
and the PySPH plugin (examples/plugins/pysph), when PySPH is installed (a slow test)."""
from dataclasses import dataclass

import numpy as np
import pytest

import expansion.api as api
from expansion.core import diagnostics as dg
from expansion.core.params import check, option
from expansion.core.scene import Scene
from expansion.methods import registry as methods
from expansion.methods.registry import all_methods
from expansion.methods.plugin import particle_method


@dataclass(frozen=True)
class Params:
    dt: float = option(0.5, "time step", low=0.0, low_open=True)

    def __post_init__(self):
        check(self)


class Drift:
    """Particles on the lattice, each moving at a fixed velocity: K is constant, momentum too."""

    def __init__(self, problem, params):
        self.p, self.problem, self.L = params, problem, problem.box("particles")
        self.observers = dict(K=lambda s: dict(K=float(dg.hydrodynamic_ke_particles(s[0], s[1], self.L, problem.h))),
                              momentum=lambda s: dict(px=float(s[1][:, 0].sum()), py=float(s[1][:, 1].sum())))

    def init(self):
        x, _ = self.problem.lattice()
        return x, np.tile([0.1, -0.05], (len(x), 1))

    def max_dt(self, s):
        return self.p.dt

    def advance(self, s, dt):
        x = (s[0] + dt * s[1] + self.L / 2) % self.L - self.L / 2
        return (x, s[1]), 1

    def check(self, s):
        return None

    def energy(self, s):
        return dg.particle_ke(s[1])


def test_a_particle_method_runs_in_the_particle_box_with_the_particle_mass(monkeypatch, tmp_path):
    m = particle_method("drift", "Drift", Params, Drift, "uniform drift")
    monkeypatch.setattr(methods, "_entry_points", lambda group: [_Entry()] if group == methods.GROUP else [])
    methods._plugins.cache_clear()
    monkeypatch.setattr(_Entry, "load", lambda self: m, raising=False)
    rec = api.run("drift", 16, scene=Scene.table1().with_(t_end=5.0, quantities=("K", "momentum")),
                  out=tmp_path / "r")
    assert rec.meta["layout"] == "particles" and rec.meta["N"] == 256 and rec.meta["M"] == 256
    assert rec.meta["L"] == pytest.approx(16 * 1.9)
    from expansion.core.problem import Problem
    x0, L = Problem(16).lattice()
    v = np.tile([0.1, -0.05], (len(x0), 1))
    assert rec["K"][0] == pytest.approx(dg.hydrodynamic_ke_particles(x0, v, L, 6.0), rel=1e-12)   # the box and h
    # a uniform flow: p/rho = v at every cell, so K is |v|^2/2 times the unit-cell quadrature of the
    # smoothed mass, which is N to 2e-5 and moves that little as the lattice drifts
    np.testing.assert_allclose(rec["K"], 0.5 * 256 * (0.1 ** 2 + 0.05 ** 2), rtol=1e-4)
    np.testing.assert_allclose(rec["px"], 25.6, rtol=1e-12)


class _Dist:
    name, version = "expansion-drift", "0.1.0"


class _Entry:
    name, value, dist = "drift", "drift_module:METHOD", _Dist()


@pytest.fixture(autouse=True)
def _forget_plugins():
    yield
    methods._plugins.cache_clear()


@pytest.mark.slow
def test_pysph_plugin_gives_spam_m_s_table1_row_at_32(tmp_path):
    pytest.importorskip("pysph", reason="PySPH is optional: pip install -e examples/plugins/pysph")
    if "pysph" not in all_methods():
        pytest.skip("the expansion-pysph plugin is not installed")
    ours = api.run("pysph", 32, out=tmp_path / "pysph")
    ref = api.run("spam_m", 32, out=tmp_path / "spam_m")
    assert ours.meta["status"] == "ok" and ours.meta["origin"].startswith("expansion-pysph ")
    assert ours.meta["energy_drift"] < 1e-3
    # the same equations, another integrator: the extrema agree far inside their resolution error
    # (a wrong kernel normalisation or equation of state moves them by tens of percent)
    for key in ("t_max", "K_max", "t_min"):
        assert ours.meta[key] == pytest.approx(ref.meta[key], rel=0.01), key



class OwnLoop(Drift):
    """The drifting lattice as a code that owns its loop: it goes to a time itself, in steps of at
    most dt that land on it, and reports them (no max_dt, no advance)."""

    def __getattribute__(self, name):
        if name in ("max_dt", "advance"):
            raise AttributeError(name)
        return super().__getattribute__(name)

    def advance_to(self, s, t_from, t_to):
        steps = max(1, int(np.ceil((t_to - t_from) / self.p.dt - 1e-9)))
        x, v = s
        for _ in range(steps):
            x = (x + (t_to - t_from) / steps * v + self.L / 2) % self.L - self.L / 2
        return (x, v), steps, steps


def test_a_code_that_owns_its_loop_advances_to_each_sample_time(monkeypatch, tmp_path):
    m = particle_method("drift", "Drift", Params, OwnLoop, "the drift, advanced to each time")
    monkeypatch.setattr(methods, "_entry_points", lambda group: [_Entry()] if group == methods.GROUP else [])
    methods._plugins.cache_clear()
    monkeypatch.setattr(_Entry, "load", lambda self: m, raising=False)
    scene = Scene.table1().with_(t_end=5.0, quantities=("K", "momentum"))
    own = api.run("drift", 16, scene=scene, out=tmp_path / "own", dt=0.05)
    L = own.meta["L"]
    want = np.append(np.arange(len(own.t) - 1) * L / 200, 5.0)          # every sample time, then the end
    np.testing.assert_allclose(own.t, want, rtol=1e-9, atol=1e-12)
    assert own.meta["steps"] == sum(int(np.ceil(d / 0.05 - 1e-9)) for d in np.diff(want))   # its own steps, reported
    stepped = particle_method("drift", "Drift", Params, Drift, "the drift, stepped by the loop")
    monkeypatch.setattr(_Entry, "load", lambda self: stepped, raising=False)
    methods._plugins.cache_clear()
    ref = api.run("drift", 16, scene=scene, save=False, dt=0.05)
    np.testing.assert_allclose(own["K"], ref["K"], rtol=1e-12)            # the same motion either way
    np.testing.assert_allclose(own["px"], 25.6, rtol=1e-12)
