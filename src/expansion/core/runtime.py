"""The process settings the package's kernels and LAMMPS want, applied by :func:`configure`, not at import.

``import expansion`` changes nothing in the importing process. The first run (``expansion.run``, the
CLI, ``ke_history``, the LAMMPS loader) calls :func:`configure`; a program that calls the compiled
kernels directly (``expansion.methods...``) calls ``expansion.configure()`` once first. Each setting
leaves a choice the user already made alone:

* numba's threading layer ``workqueue`` (unless NUMBA_THREADING_LAYER is set): numba's default
  ``omp`` layer runs the system's libgomp beside the copy the LAMMPS wheel bundles, two OpenMP
  runtimes in one process, which crashed LAMMPS's run on one OpenMP thread (SIGSEGV, ``spam
  --threads 1``). It decides no number: the threaded loops sum fixed blocks.
* ``OMP_WAIT_POLICY=PASSIVE`` (unless set): LAMMPS's OpenMP threads sleep when idle instead of
  spinning between runs against a competing process (SPAM n = 64 beside a busy loop: 9.8 s
  spinning, 5.1 s passive; alone 5.8 and 5.6 s; ``expansion bench --part busy``). Read when LAMMPS's
  libgomp loads, so it must come first.
* the LLVM option ``-vectorize-memory-check-threshold=1024``: LLVM vectorizes a loop over many
  arrays only after run-time checks that they do not overlap, and gives up beyond 128 checks; the
  Lagrange zone loop needs over 384 (192^2: 5.3 -> 1.9 ms a call). Set before any kernel compiles,
  so that every kernel is compiled under the same option.
* ``numba.np.arraymath`` loaded with scipy held back (unless scipy.linalg is loaded already): numba
  imports scipy.linalg there only to learn whether np.correlate and np.convolve may call BLAS, which
  no kernel uses; the import and first K deposit of a process took 1.06-1.16 s instead of
  1.29-1.40 s (six alternating pairs). The finder is removed again before this returns.
"""
from __future__ import annotations

import importlib.abc
import os
import sys

_DONE = False
_SET: set[str] = set()   # the environment variables configure() set (not the user)


class _HoldBackScipy(importlib.abc.MetaPathFinder):
    """Makes scipy unimportable while it is on ``sys.meta_path``."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError(f"{name} is held back while numba.np.arraymath loads", name=name)
        return None


def configure() -> None:
    """Apply the settings of the module docstring once per process (later calls do nothing)."""
    global _DONE
    if _DONE:
        return
    _DONE = True
    import numba   # deferred: importing expansion does not touch numba's configuration
    import llvmlite.binding

    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "workqueue"
    if "OMP_WAIT_POLICY" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        _SET.add("OMP_WAIT_POLICY")
    llvmlite.binding.set_option("expansion", "-vectorize-memory-check-threshold=1024")
    if "numba.np.arraymath" not in sys.modules and "scipy.linalg" not in sys.modules:
        finder = _HoldBackScipy()
        sys.meta_path.insert(0, finder)
        try:
            import numba.np.arraymath  # noqa: F401
        finally:
            sys.meta_path.remove(finder)


def configured() -> bool:
    return _DONE


def user_environ() -> dict:
    """This process's environment without what :func:`configure` set: the one to start another
    program in as the user would (plain ``lmp`` in a benchmark runs on libgomp's own defaults, not
    on this package's; an ``expansion`` child configures itself)."""
    return {k: v for k, v in os.environ.items() if k not in _SET}
