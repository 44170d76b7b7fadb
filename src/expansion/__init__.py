"""expansion: particle and grid methods on the irreversible expansions of
Hoover, Posch, Castillo and Hoover, J. Stat. Phys. 100 (2000) 313.

Five nouns: Problem (physics and initial state), Method (how to advance it),
Scene (what to record, when, and when to stop), Record (what came out), and
the diagnostics, plain functions. ``expansion.run(method, n, scene=...)`` is
the one entry point (:func:`expansion.api.run`).
"""
import os

import numba

# numba's default 'omp' layer runs the system's libgomp beside the copy the LAMMPS wheel bundles: two
# OpenMP runtimes in one process, which crashed LAMMPS's run on one OpenMP thread (SIGSEGV, spam
# --threads 1). The workqueue layer is numba's own; set before any parallel loop runs, unless the
# user chose a layer (NUMBA_THREADING_LAYER). It decides no number: the threaded loops sum fixed blocks.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"
# OpenMP threads that sleep when idle, not spin: LAMMPS's pair threads otherwise spin between runs and
# fight a competing process for the cores (SPAM n = 64 beside a busy loop: 9.8 s spinning, 5.1 s
# passive; alone 5.8 and 5.6 s; `expansion bench --part busy`). Read when LAMMPS's libgomp loads,
# after this; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
# LLVM vectorizes a loop over many arrays only after run-time checks that they do not overlap, and
# gives up beyond 128 such checks: the Lagrange zone loop (4 input rows, 16 output rows) needs over
# 384. 1024 lets it run in SIMD lanes (192^2: 5.3 -> 1.9 ms a call; ``lagrange/kernels.py``). Set here,
# before any kernel compiles, so every kernel of the package is compiled under the same option.
import llvmlite.binding  # noqa: E402

llvmlite.binding.set_option("expansion", "-vectorize-memory-check-threshold=1024")

from expansion.api import run  # noqa: E402
from expansion.core.problem import Problem  # noqa: E402
from expansion.core.provenance import package_version  # noqa: E402
from expansion.core.record import Record  # noqa: E402
from expansion.core.scene import Scene  # noqa: E402

__version__ = package_version()
__all__ = ["Problem", "Record", "Scene", "run", "__version__"]
