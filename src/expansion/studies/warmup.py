"""`expansion warmup`: compile the numba kernels into numba's on-disk cache once (``make setup`` runs it).

numba compiles a kernel the first time it is called and keeps the machine code in ``__pycache__``
(``cache=True``); a fresh clone would otherwise pay the compilation inside its first runs (measured:
SPAM_M's first run at n = 64 took 11.3 s against 3.5 s warm). This runs each method once at a
tiny size, without saving anything, so that every kernel and each of its type signatures is
compiled.

Two choices make a fresh clone's first run quicker (docs/decisions.md, "A quicker first run"):

* the cases run in ``jobs`` processes side by side, in groups that share no kernel (the particle
  methods and the K deposit; Lagrange's forces; its ALE; Euler and fv), so no kernel is compiled
  twice and no cache file is written by two processes;
* by default only what a first run uses (every method's defaults on the Table I scene's
  quantities, the ALE included: the Lagrange row of ``make run`` rezones); ``all_variants`` adds
  the other compiled variants (Lagrange's zone viscosity, Euler's RK4, SPAM_M's smoothed motion,
  the free expansion's entropy), which otherwise compile on their first use.
"""
from __future__ import annotations

import logging
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import expansion.api as api
from expansion.core import diagnostics, runtime
from expansion.core.scene import Scene
from expansion.methods.lagrange import ale

log = logging.getLogger(__name__)

# groups of (method, n, params) that share no compiled kernel, costliest first (a fresh clone here:
# the particle methods and the K deposit about 22 s, Lagrange's forces 21 s, its ALE 13 s, Euler and
# fv 12 s); two processes take them in turn
GROUPS = [
    [("spam", 16, {}), ("spam_m", 16, {}), ("K deposit", 0, {})],
    [("lagrange", 12, {})],
    [("lagrange ALE", 0, {})],
    [("euler", 12, {}), ("fv", 12, {})],
]
VARIANTS = [  # compiled on their first use unless asked for (``all_variants``)
    [("spam_m", 16, {"motion": "smoothed"}), ("entropy", 0, {})],
    [("lagrange", 12, {"viscosity": "zone"})],
    [],
    [("euler", 12, {"integrator": "rk4"})],
]
# the Table I scene's quantities (and the cheap conserved totals): the free expansion's entropy
# kernels wait for --all or their first use
SCENE = Scene(name="warmup", stop="t-end", t_end_tau=0.05,
              quantities=("K", "K_particles", "energy", "momentum", "mass", "health", "dissipation"))


def _case(method: str, n: int, params: dict) -> str:
    """One case, compiled; a line that says how long it took."""
    t0 = time.perf_counter()
    x = np.column_stack([np.linspace(-6.0, 6.0, 8), np.zeros(8)])
    if method == "K deposit":
        # the dump analysis's K, on plain (N, 2) arrays (the LAMMPS runs compile the same signature)
        diagnostics.hydrodynamic_ke_particles(x, np.zeros_like(x), 16.0, 3.0)
        return f"warmup: the K deposit compiled in {time.perf_counter() - t0:.1f} s"
    if method == "entropy":   # the free expansion's coarse-grained entropy (pair list, smoothed moments)
        diagnostics.coarse_grained_entropy(x, np.zeros_like(x), 16.0, 3.0)
        return f"warmup: the entropy compiled in {time.perf_counter() - t0:.1f} s"
    if method == "lagrange ALE":   # the rezone and remap, apart from the force kernels another process compiles
        ale.warm()
        return f"warmup: the Lagrange ALE compiled in {time.perf_counter() - t0:.1f} s"
    try:
        api.run(method, n, scene=SCENE, save=False, **params)
        if method == "lagrange":     # its half step has a loop of its own without the dissipation accounts
            api.run(method, n, scene=SCENE.with_(quantities=("K",)), save=False, **params)
    except api.LammpsUnavailable as exc:
        return f"warmup: {method} skipped ({exc})"
    return f"warmup: {method} {params or ''} compiled in {time.perf_counter() - t0:.1f} s"


def _group(cases: list) -> list[str]:
    runtime.configure()
    return [_case(*c) for c in cases]


def groups(all_variants: bool = False) -> list[list]:
    """The groups to compile: the defaults, and with ``all_variants`` each variant beside its method."""
    if not all_variants:
        return [list(g) for g in GROUPS]
    return [list(g) + list(v) for g, v in zip(GROUPS, VARIANTS)]


def warmup(jobs: int = 2, all_variants: bool = False) -> float:
    """Compile every group's cases, ``jobs`` groups at once (each in a fresh process: one, in this
    one); the seconds it took."""
    runtime.configure()
    start = time.perf_counter()
    todo = groups(all_variants)
    if jobs <= 1:
        for g in todo:
            for line in _group(g):
                log.info(line)
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            for lines in pool.map(_group, todo):
                for line in lines:
                    log.info(line)
    return time.perf_counter() - start
