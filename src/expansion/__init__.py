"""expansion: particle and grid methods on the irreversible expansions of
Hoover, Posch, Castillo and Hoover, J. Stat. Phys. 100 (2000) 313.

Five nouns: Problem (physics and initial state), Method (how to advance it),
Scene (what to record, when, and when to stop), Record (what came out), and
the diagnostics, plain functions. ``expansion.run(method, n, scene=...)`` is
the one entry point (:func:`expansion.api.run`).
"""
import importlib.abc
import os
import sys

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


class _HoldBackScipy(importlib.abc.MetaPathFinder):
    """Makes scipy unimportable while it is on ``sys.meta_path``."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError(f"{name} is held back while numba.np.arraymath loads", name=name)
        return None


# numba's first compile or cache load imports numba.np.arraymath, which imports scipy.linalg only to
# learn whether np.correlate and np.convolve may call BLAS. No kernel of the package uses either; np.dot
# and np.linalg ask for scipy again when they compile, so they are unaffected. Loading arraymath here
# without scipy (unless scipy.linalg is loaded already) took the import and first K deposit of a process
# from 1.29-1.40 s to 1.06-1.16 s (six alternating pairs; tests/unit/test_layers.py checks it).
if "numba.np.arraymath" not in sys.modules and "scipy.linalg" not in sys.modules:
    _finder = _HoldBackScipy()
    sys.meta_path.insert(0, _finder)
    try:
        import numba.np.arraymath  # noqa: E402,F401
    finally:
        sys.meta_path.remove(_finder)

from expansion.api import run  # noqa: E402
from expansion.core.problem import Problem  # noqa: E402
from expansion.core.provenance import package_version  # noqa: E402
from expansion.core.record import Record  # noqa: E402
from expansion.core.scene import Scene  # noqa: E402

__version__ = package_version()
__all__ = ["Problem", "Record", "Scene", "run", "__version__"]
