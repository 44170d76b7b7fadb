"""expansion: particle and grid methods on the irreversible expansions of
Hoover, Posch, Castillo and Hoover, J. Stat. Phys. 100 (2000) 313.

Five nouns: Problem (physics and initial state), Method (how to advance it),
Scene (what to record, when, and when to stop), Record (what came out), and
the diagnostics, plain functions. ``expansion.run(method, n, scene=...)`` is
the one entry point (:func:`expansion.api.run`).

Importing the package changes nothing in the process: the settings its kernels and LAMMPS need
(numba's threading layer, OMP_WAIT_POLICY, an LLVM option) are applied by :func:`configure`, which
every run calls first; a program that calls the compiled kernels directly calls it once itself
(:mod:`expansion.core.runtime`). Nor does it print: the package's messages go through ``logging``
and are silent unless the program configures it (:mod:`expansion.core.log`).
"""
import logging

from expansion.api import run
from expansion.core.problem import Problem
from expansion.core.provenance import package_version
from expansion.core.record import Record
from expansion.core.runtime import configure
from expansion.core.scene import Scene

logging.getLogger("expansion").addHandler(logging.NullHandler())
__version__ = package_version()
__all__ = ["Problem", "Record", "Scene", "configure", "run", "__version__"]
