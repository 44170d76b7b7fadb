"""fv (pyro-hydro's finite volumes): every offered setting conserves mass, momentum and energy to
round-off on the periodic grid, and the run behaves like the other methods."""
import numpy as np
import pytest

import expansion
from expansion.core.problem import Problem
from expansion.core.scene import Scene

QUANTITIES = ("K", "energy", "momentum", "mass")
SETTINGS = [
    {},                                                   # the default: CTU, PLM, HLLC, flattening
    {"riemann": "CGF"},
    {"flattening": False},
    {"limiter": 1},
    {"solver": "compressible_rk"},
    {"tracing": "pyro"},                                  # pyro's own characteristic tracing
]


@pytest.mark.parametrize("settings", SETTINGS, ids=lambda s: ",".join(f"{k}={v}" for k, v in s.items()) or "default")
def test_every_setting_conserves_to_round_off(settings):
    # pyro 4.5.1's artificial viscosity skips the last face of a periodic grid (a 4e-5 drift at 64^2);
    # it is off here, and with it off every one of these must hold mass, momentum and energy exactly
    n = 16
    rec = expansion.run("fv", n, scene=Scene.table1().with_(t_end=0.5 * n, quantities=QUANTITIES), save=False,
                        **settings)
    mass, E = np.asarray(rec["mass"]), np.asarray(rec["E"])
    assert rec.meta["status"] == "ok"
    assert np.max(np.abs(mass - mass[0])) <= 1e-13 * mass[0]
    assert np.max(np.abs(E - E[0])) <= 1e-13 * E[0]
    scale = np.sqrt(2 * mass[0] * np.max(rec["K"]))      # a momentum of the flow's size
    assert np.max(np.abs(rec["px"])) <= 1e-12 * scale and np.max(np.abs(rec["py"])) <= 1e-12 * scale
    assert np.max(rec["K"]) > 0.05 * E[0]                 # the gas did expand


def test_initial_totals_are_the_continuum_ones():
    # cell averages of the exact rho and rho e: M and E0 of the continuum, E0/M = 0.27341
    n = 16
    rec = expansion.run("fv", n, scene=Scene.table1().with_(t_end=1.0, quantities=QUANTITIES), save=False)
    M = Problem(n).mass("grid")
    assert rec["mass"][0] == pytest.approx(M, rel=1e-12)
    assert rec["E"][0] / rec["mass"][0] == pytest.approx(0.27341, abs=5e-6)


def test_reaches_its_first_minimum_with_the_other_methods_options():
    rec = expansion.run("fv", 24, scene=Scene.table1(), save=False)
    m = rec.meta
    assert m["status"] == "ok" and m["t_min"] > m["t_max"] > 0 and m["K_min"] < m["K_max"]


@pytest.mark.parametrize("idir", [1, 2])
def test_compiled_tracing_equals_pyros_own(idir):
    # the drop-in for pyro.compressible.interface.states: the same face states, both directions,
    # on a state with flow in both directions and a non-zero geometric source term
    import pyro.compressible.interface as ifc
    from expansion.methods.fv import tracing
    rng = np.random.default_rng(3)
    ng, n = 4, 20
    qv = rng.uniform(0.2, 2.0, size=(n + 2 * ng, n + 2 * ng, 4))
    qv[..., 1:3] = rng.normal(size=(n + 2 * ng, n + 2 * ng, 2))
    dqv = 0.1 * rng.normal(size=qv.shape)
    dx = rng.uniform(0.9, 1.1, size=qv.shape[:2])
    dloga = 0.01 * rng.normal(size=qv.shape[:2])
    args = (idir, ng, dx, dloga, 0.3, 0, 1, 2, 3, 4, 0, 2.0, qv, dqv)
    for want, got in zip(ifc.states(*args), tracing.states(*args)):
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))


@pytest.mark.parametrize("limiter", [1, 2])
@pytest.mark.parametrize("idir", [1, 2])
def test_compiled_limiters_are_pyros_bit_for_bit(limiter, idir):
    # the drop-in for pyro.mesh.reconstruction.limit2 / limit4: the same operations cell by cell,
    # so the same numbers (==), on a strided view as pyro passes it, with ties and flat stretches
    import pyro.mesh.reconstruction as rec
    from pyro.mesh import patch
    from expansion.methods.fv import tracing
    g = patch.Grid2d(20, 20, ng=4)
    q = g.scratch_array(nvar=4)
    q[:, :, :] = np.round(np.random.default_rng(4).normal(size=q.shape), 1)
    want = np.asarray(rec.limit(q[:, :, 2], g, idir, limiter))
    got = tracing.mc_slopes(np.asarray(q[:, :, 2]), g.ng, idir, limiter == 2)
    assert np.count_nonzero(want) > 100 and np.array_equal(got, want)


@pytest.mark.parametrize("idir", [1, 2])
def test_compiled_hllc_is_pyros_bit_for_bit(idir):
    # the drop-in for pyro.compressible.riemann.riemann_hllc, on states that reach all four of its
    # regions (L, L*, R*, R) and both branches of the wave-speed estimate
    import pyro.compressible.riemann as riemann
    from expansion.methods.fv import tracing
    rng = np.random.default_rng(5)
    ng, q = 4, 28

    def state():
        rho, p = rng.uniform(0.01, 2.0, (q, q)), rng.uniform(1e-3, 2.0, (q, q))
        u, v = rng.normal(0.0, 1.5, (q, q)), rng.normal(0.0, 1.5, (q, q))
        return np.stack([rho, rho * u, rho * v, p + 0.5 * rho * (u * u + v * v)], axis=-1)   # gamma = 2

    args = (idir, ng, 0, 1, 2, 3, -1, 0, 0, 0, 2.0, state(), state())
    want, got = riemann.riemann_hllc(*args), tracing.hllc(*args)
    assert np.array_equal(got, want)
    regions = set()
    for U_L, U_R in zip(args[-2].reshape(-1, 4), args[-1].reshape(-1, 4)):
        prim = [(U[0], U[idir] / U[0], max(U[3] - 0.5 * (U[1] ** 2 + U[2] ** 2) / U[0], 1e-10)) for U in (U_L, U_R)]
        (rl, ul, pl), (rr, ur, pr) = prim
        S_l, S_r = riemann.estimate_wave_speed(rl, ul, pl, np.sqrt(2 * pl / rl), rr, ur, pr, np.sqrt(2 * pr / rr), 2.0)
        S_c = (pr - pl + rl * ul * (S_l - ul) - rr * ur * (S_r - ur)) / (rl * (S_l - ul) - rr * (S_r - ur))
        regions.add("R" if S_r <= 0 else "R*" if S_c <= 0 else "L*" if S_l < 0 else "L")
    assert regions == {"L", "L*", "R*", "R"}


def test_compiled_tracing_runs_like_pyros_own():
    # a whole run with the drop-ins and one with pyro's own: the same steps and K(t) to round-off,
    # and pyro's functions are back in place after the run
    import pyro.compressible.interface as ifc
    import pyro.compressible.riemann as riemann
    import pyro.mesh.reconstruction as rec
    own = ifc.states, riemann.riemann_hllc, rec.limit
    scene = Scene.table1().with_(t_end=10.0)
    fast = expansion.run("fv", 24, scene=scene, save=False)
    slow = expansion.run("fv", 24, scene=scene, save=False, tracing="pyro")
    assert fast.meta["steps"] == slow.meta["steps"] and fast.meta["tracing"] == "compiled"
    assert np.max(np.abs(fast["K"] - slow["K"])) <= 1e-12 * np.max(slow["K"])
    assert (ifc.states, riemann.riemann_hllc, rec.limit) == own
