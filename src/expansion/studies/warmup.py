"""`expansion warmup`: compile every numba kernel into numba's on-disk cache once (``make setup`` runs it).

numba compiles a kernel the first time it is called and keeps the machine code in ``__pycache__``
(``cache=True``); a fresh clone would otherwise pay the compilation inside its first runs (measured:
SPAM_M's first run at n = 64 took 11.3 s against 3.5 s warm). This runs each method once at a
tiny size, without saving anything, so every kernel and each of its type signatures is compiled.
"""
from __future__ import annotations

import time

import numpy as np

import expansion.api as api
from expansion.core import diagnostics, runtime
from expansion.core.scene import Scene

CASES = [("spam", 16, {}), ("spam_m", 16, {}), ("spam_m", 16, {"motion": "smoothed"}), ("euler", 12, {}),
         ("euler", 12, {"integrator": "rk4"}), ("lagrange", 12, {}), ("lagrange", 12, {"viscosity": "zone"}),
         ("fv", 12, {})]


def warmup(out=print) -> float:
    """Run every case briefly (the entropy and dissipation observers too); the seconds it took."""
    runtime.configure()
    start = time.perf_counter()
    scene = Scene(name="warmup", stop="t-end", t_end_tau=0.05,
                  quantities=("K", "K_particles", "energy", "momentum", "mass", "entropy", "health", "dissipation"))
    for method, n, params in CASES:
        t0 = time.perf_counter()
        try:
            api.run(method, n, scene=scene, save=False, **params)
            if method == "lagrange":     # its half step has a loop of its own without the dissipation accounts
                api.run(method, n, scene=scene.with_(quantities=("K",)), save=False, **params)
                # and the ALE's rezone and remap, which act only once a zone is distorted enough
                api.run(method, n, scene=scene.with_(t_end_tau=1.0, quantities=("K",)), save=False,
                        rezone_kappa=2.0, **params)
        except api.LammpsUnavailable as exc:
            out(f"warmup: {method} skipped ({exc})")
            continue
        out(f"warmup: {method} {params or ''} compiled in {time.perf_counter() - t0:.1f} s")
    # the dump analysis and the held samples of a thinned K cadence hand the K deposit plain (N, 2)
    # arrays, another type than LAMMPS's (N, 3) views: a signature of its own (uncompiled, a first
    # analysis took 8.1 s for 6 frames, then 0.6 s)
    t0 = time.perf_counter()
    x = np.column_stack([np.linspace(-6.0, 6.0, 8), np.zeros(8)])
    diagnostics.hydrodynamic_ke_particles(x, np.zeros_like(x), 16.0, 3.0)
    out(f"warmup: the dump analysis's K compiled in {time.perf_counter() - t0:.1f} s")
    return time.perf_counter() - start
